/* The native FMU's states (see vfs_fmu_internal.h): getFMUState / setFMUState on an opaque
 * object owning a validated blob, and its (de)serialization. */
#include "vfs_fmu_internal.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

typedef struct {
    uint64_t reserved_[2];
    uint32_t magic;
    uint32_t size;
    unsigned char blob[1];
} state_obj;

/* ---- FMU state --------------------------------------------------------------------------- */

/* Blob: header (magic, version, layout hash of the variable table, sizes, FNV-1a checksum of
 * the payload), then the payload: mode, flags, time, weight, previous inputs, the whole
 * vfs_state (plastic state and friction-law state), every variable value, the strings. */
typedef struct {
    char magic[8];
    uint32_t version, layout, n_vars, kstate_size, payload_size, checksum;
} blob_head;

typedef struct {
    int32_t mode, built, dirty, pad_;
    double time, weight, prev[NIN];
    vfs_state st;
    double real[VFS_NV];
    int32_t integer[VFS_NV], boolean[VFS_NV];
} blob_body;

static uint32_t fnv1a(const unsigned char *p, size_t n) {
    uint32_t h = 2166136261u;
    size_t i;
    for (i = 0; i < n; i++) h = (h ^ p[i]) * 16777619u;
    return h;
}

static size_t strings_size(const vfs_inst *inst) {
    size_t n = 0;
    int i;
    for (i = 0; i < VFS_NV; i++)
        if (VFS_VARS[i].type == VFS_T_STRING) n += 4 + strlen(inst->string[i] ? inst->string[i] : "");
    return n;
}

/* The live state object of a handle (vfs_fmu_registry.c), or NULL after logging: a NULL,
 * freed, stale or forged handle is refused without being dereferenced. */
static state_obj *live_state(vfs_inst *inst, const char *fn, const void *state) {
    state_obj *s;
    if (state == NULL) {
        vfs_error(inst, fn, "NULL FMU state");
        return NULL;
    }
    s = (state_obj *)vfs_reg_get(state, VFS_KIND_STATE);
    if (s == NULL || s->magic != STATE_MAGIC) {
        vfs_error(inst, fn, "not a live FMU state of this FMU (freed, or never made by "
                  "getFMUState/deserializeFMUState)");
        return NULL;
    }
    return s;
}

/* The address of the host's state variable, taken by getFMUState, deserializeFMUState and
 * freeFMUState (fmi2FMUstate * / fmi3FMUState *), checked before it is dereferenced: NULL, a
 * handle of ours (the state itself where its address belongs: fmusim 0.0.39's freeFMUState
 * does that; dereferenced, a handle is an invalid address and the host would crash) or an
 * address not aligned for a pointer is refused after logging. */
static int bad_state_ptr(vfs_inst *inst, const char *fn, void **state) {
    if (state == NULL) return vfs_error(inst, fn, "NULL state pointer");
    if (vfs_reg_get(state, VFS_KIND_STATE) != NULL || vfs_reg_get(state, VFS_KIND_INST) != NULL)
        return vfs_error(inst, fn, "got an FMU state (or instance) where the address of the "
                         "host's state variable belongs: nothing done");
    if ((uintptr_t)state % sizeof(void *) != 0)
        return vfs_error(inst, fn, "state pointer not aligned for a pointer: nothing done");
    return VFS_OK;
}

/* A new state object of `total` blob bytes, registered; its handle in *handle. */
static state_obj *new_state(vfs_inst *inst, const char *fn, size_t total, void **handle) {
    state_obj *s = (state_obj *)calloc(1, offsetof(state_obj, blob) + total);
    if (s == NULL || (*handle = vfs_reg_add(s, VFS_KIND_STATE, inst)) == NULL) {
        free(s);
        vfs_error(inst, fn, "out of memory");
        return NULL;
    }
    s->magic = STATE_MAGIC;
    return s;
}

void vfs_fmu_free_states(vfs_inst *inst) {
    state_obj *s;
    while ((s = (state_obj *)vfs_reg_take_owned(inst, VFS_KIND_STATE)) != NULL) {
        KILL(s);
        free(s);
    }
}

int vfs_get_state(vfs_inst *inst, void **state) {
    blob_head hd;
    blob_body *b;
    size_t ns = strings_size(inst), total = sizeof hd + sizeof *b + ns, off;
    state_obj *s;
    int i;
    if (bad_state_ptr(inst, "getFMUState", state)) return VFS_ERROR;
    if (total > 0x7fffffffu) return vfs_error(inst, "getFMUState", "state too large");
    if (*state != NULL) {
        /* FMI: a previous state is overwritten (reallocated when it is too small) */
        if ((s = live_state(inst, "getFMUState", *state)) == NULL) return VFS_ERROR;
        if (s->size < total) {
            void *h = NULL;
            state_obj *n = new_state(inst, "getFMUState", total, &h);
            if (n == NULL) return VFS_ERROR;
            s = (state_obj *)vfs_reg_take(*state, VFS_KIND_STATE);
            if (s != NULL) {
                KILL(s);
                free(s);
            }
            s = n;
            *state = h;
        }
    } else {
        void *h = NULL;
        if ((s = new_state(inst, "getFMUState", total, &h)) == NULL) return VFS_ERROR;
        *state = h;
    }
    b = (blob_body *)calloc(1, sizeof *b);
    if (b == NULL) return vfs_error(inst, "getFMUState", "out of memory");
    b->mode = inst->mode;
    b->built = inst->built;
    b->dirty = inst->dirty;
    b->time = inst->time;
    b->weight = inst->weight;
    memcpy(b->prev, inst->prev, sizeof b->prev);
    b->st = inst->st;
    memcpy(b->real, inst->real, sizeof b->real);
    for (i = 0; i < VFS_NV; i++) {
        b->integer[i] = inst->integer[i];
        b->boolean[i] = inst->boolean[i];
    }
    memset(&hd, 0, sizeof hd);
    memcpy(hd.magic, BLOB_MAGIC, 8);
    hd.version = BLOB_VERSION;
    hd.layout = VFS_LAYOUT_HASH;
    hd.n_vars = VFS_NV;
    hd.kstate_size = (uint32_t)sizeof(vfs_state);
    hd.payload_size = (uint32_t)(sizeof *b + ns);
    off = sizeof hd;
    memcpy(s->blob + off, b, sizeof *b);
    off += sizeof *b;
    for (i = 0; i < VFS_NV; i++) {
        if (VFS_VARS[i].type == VFS_T_STRING) {
            const char *str = inst->string[i] ? inst->string[i] : "";
            uint32_t len = (uint32_t)strlen(str);
            memcpy(s->blob + off, &len, 4);
            memcpy(s->blob + off + 4, str, len);
            off += 4 + len;
        }
    }
    hd.checksum = fnv1a(s->blob + sizeof hd, hd.payload_size);
    memcpy(s->blob, &hd, sizeof hd);
    s->size = (uint32_t)total;
    free(b);
    return VFS_OK;
}

/* Validate a blob; 0 or an error naming what is wrong. */
static int check_blob(vfs_inst *inst, const char *fn, const unsigned char *p, size_t size) {
    blob_head hd;
    size_t off, end;
    int i;
    if (p == NULL) return vfs_error(inst, fn, "NULL serialized state");
    if (size < sizeof hd) return vfs_error(inst, fn, "serialized state too short (%lu bytes)",
                                           (unsigned long)size);
    memcpy(&hd, p, sizeof hd);
    if (memcmp(hd.magic, BLOB_MAGIC, 8) != 0)
        return vfs_error(inst, fn, "not a serialized state of this FMU (bad magic)");
    if (hd.version != BLOB_VERSION)
        return vfs_error(inst, fn, "serialized state of version %u, this FMU reads %u",
                         hd.version, BLOB_VERSION);
    if (hd.layout != VFS_LAYOUT_HASH || hd.n_vars != VFS_NV ||
        hd.kstate_size != sizeof(vfs_state))
        return vfs_error(inst, fn, "serialized state of another FMU build (variable layout)");
    if ((size_t)hd.payload_size != size - sizeof hd || hd.payload_size < sizeof(blob_body))
        return vfs_error(inst, fn, "serialized state has %lu bytes, its header says %lu",
                         (unsigned long)size, (unsigned long)(sizeof hd + hd.payload_size));
    if (fnv1a(p + sizeof hd, hd.payload_size) != hd.checksum)
        return vfs_error(inst, fn, "serialized state is corrupt (checksum)");
    off = sizeof hd + sizeof(blob_body);
    end = size;
    for (i = 0; i < VFS_NV; i++) {
        if (VFS_VARS[i].type == VFS_T_STRING) {
            uint32_t len;
            if (off + 4 > end) return vfs_error(inst, fn, "serialized state is truncated");
            memcpy(&len, p + off, 4);
            if (len > end - off - 4) return vfs_error(inst, fn, "serialized state is truncated");
            off += 4 + len;
        }
    }
    {
        blob_body b;
        memcpy(&b, p + sizeof hd, sizeof b);
        if (b.mode != VFS_MODE_INSTANTIATED && b.mode != VFS_MODE_INIT &&
            b.mode != VFS_MODE_STEP && b.mode != VFS_MODE_TERMINATED)
            return vfs_error(inst, fn, "serialized state has an invalid FMI state");
        if ((b.built != 0 && b.built != 1) || (b.dirty != 0 && b.dirty != 1) ||
            !isfinite(b.time) || !isfinite(b.weight))
            return vfs_error(inst, fn, "serialized state is invalid (flags, time or load)");
        if ((b.mode & (VFS_MODE_STEP | VFS_MODE_TERMINATED)) &&
            !(b.weight > 0 && b.weight <= VFS_MAX_LOAD))
            return vfs_error(inst, fn, "serialized state is invalid (nominal load)");
    }
    return VFS_OK;
}

/* All or nothing: the whole blob is checked, then applied to the instance; when the saved
 * model cannot be compiled again (its parameters, a bearing_file gone since), the instance is
 * restored as it was before the call. */
int vfs_set_state(vfs_inst *inst, const void *state) {
    const state_obj *s;
    blob_body b;
    size_t off;
    int i;
    char *strs[VFS_NV];
    vfs_inst *save;
    if ((s = live_state(inst, "setFMUState", state)) == NULL) return VFS_ERROR;
    if (check_blob(inst, "setFMUState", s->blob, s->size)) return VFS_ERROR;
    memcpy(&b, s->blob + sizeof(blob_head), sizeof b);
    off = sizeof(blob_head) + sizeof b;
    memset(strs, 0, sizeof strs);
    save = (vfs_inst *)malloc(sizeof *save);
    if (save == NULL) return vfs_error(inst, "setFMUState", "out of memory");
    for (i = 0; i < VFS_NV; i++) {
        if (VFS_VARS[i].type == VFS_T_STRING) {
            uint32_t len;
            memcpy(&len, s->blob + off, 4);
            strs[i] = (char *)malloc((size_t)len + 1);
            if (strs[i] == NULL) {
                int j;
                for (j = 0; j < i; j++) free(strs[j]);
                free(save);
                return vfs_error(inst, "setFMUState", "out of memory");
            }
            memcpy(strs[i], s->blob + off + 4, len);
            strs[i][len] = 0;
            off += 4 + len;
        }
    }
    *save = *inst; /* owns the old strings until the state is in */
    inst->mode = b.mode;
    inst->time = b.time;
    inst->weight = b.weight;
    memcpy(inst->prev, b.prev, sizeof b.prev);
    memset(inst->has_der, 0, sizeof inst->has_der); /* derivatives are set for one step */
    inst->st = b.st;
    memcpy(inst->real, b.real, sizeof b.real);
    for (i = 0; i < VFS_NV; i++) {
        inst->integer[i] = b.integer[i];
        inst->boolean[i] = b.boolean[i];
        if (VFS_VARS[i].type == VFS_T_STRING) inst->string[i] = strs[i];
    }
    inst->built = 0;
    inst->dirty = 1;
    if (b.built && !b.dirty && vfs_fmu_rebuild(inst)) {
        /* the kernel parameters of the saved model could not be compiled again */
        for (i = 0; i < VFS_NV; i++) free(strs[i]);
        *inst = *save;
        free(save);
        return vfs_error(inst, "setFMUState", "the state's parameters are invalid: the "
                         "instance is unchanged");
    }
    for (i = 0; i < VFS_NV; i++)
        if (VFS_VARS[i].type == VFS_T_STRING) free(save->string[i]);
    free(save);
    return VFS_OK;
}

int vfs_free_state(vfs_inst *inst, void **state) {
    state_obj *s;
    if (state == NULL) return VFS_OK;
    if (bad_state_ptr(inst, "freeFMUState", state)) return VFS_ERROR;
    if (*state == NULL) return VFS_OK;
    s = (state_obj *)vfs_reg_take(*state, VFS_KIND_STATE);
    if (s == NULL)
        return vfs_error(inst, "freeFMUState", "not a live FMU state (freed already, or never "
                         "made by getFMUState/deserializeFMUState): nothing freed");
    KILL(s);
    free(s);
    *state = NULL;
    return VFS_OK;
}

int vfs_state_size(vfs_inst *inst, const void *state, size_t *size) {
    const state_obj *s = live_state(inst, "serializedFMUStateSize", state);
    if (s == NULL) return VFS_ERROR;
    if (size == NULL) return vfs_error(inst, "serializedFMUStateSize", "NULL size");
    *size = s->size;
    return VFS_OK;
}

int vfs_serialize(vfs_inst *inst, const void *state, unsigned char *out, size_t size) {
    const state_obj *s = live_state(inst, "serializeFMUState", state);
    if (s == NULL) return VFS_ERROR;
    if (out == NULL || size < s->size)
        return vfs_error(inst, "serializeFMUState", "buffer of %lu bytes%s, the state needs %lu",
                         (unsigned long)size, out == NULL ? " (NULL)" : "",
                         (unsigned long)s->size);
    memcpy(out, s->blob, s->size);
    return VFS_OK;
}

int vfs_deserialize(vfs_inst *inst, const unsigned char *in, size_t size, void **state) {
    state_obj *s;
    void *h = NULL;
    if (bad_state_ptr(inst, "deserializeFMUState", state)) return VFS_ERROR;
    if (check_blob(inst, "deserializeFMUState", in, size)) return VFS_ERROR;
    if ((s = new_state(inst, "deserializeFMUState", size, &h)) == NULL) return VFS_ERROR;
    s->size = (uint32_t)size;
    memcpy(s->blob, in, size);
    *state = h;
    return VFS_OK;
}
