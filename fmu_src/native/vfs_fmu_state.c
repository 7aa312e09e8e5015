/* The native FMU's states (see vfs_fmu_internal.h): getFMUState / setFMUState on an opaque
 * object owning a validated blob, and its (de)serialization. */
#include "vfs_fmu_internal.h"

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

static int live_state(vfs_inst *inst, const char *fn, const void *state) {
    const state_obj *s = (const state_obj *)state;
    if (s == NULL) return vfs_error(inst, fn, "NULL FMU state");
    if (s->magic != STATE_MAGIC)
        return vfs_error(inst, fn, "not a live FMU state of this FMU (freed, or never made by "
                         "getFMUState/deserializeFMUState)");
    return VFS_OK;
}

int vfs_get_state(vfs_inst *inst, void **state) {
    blob_head hd;
    blob_body *b;
    size_t ns = strings_size(inst), total = sizeof hd + sizeof *b + ns, off;
    state_obj *s;
    int i;
    if (state == NULL) return vfs_error(inst, "getFMUState", "NULL state pointer");
    s = (state_obj *)*state;
    if (s != NULL && s->magic == STATE_MAGIC && s->size >= total) {
        /* FMI: an existing state is overwritten */
    } else {
        if (s != NULL && s->magic != STATE_MAGIC)
            return vfs_error(inst, "getFMUState", "*FMUstate is neither NULL nor a live state");
        if (s != NULL) {
            KILL(s);
            free(s);
        }
        s = (state_obj *)calloc(1, offsetof(state_obj, blob) + total);
        if (s == NULL) return vfs_error(inst, "getFMUState", "out of memory");
        s->magic = STATE_MAGIC;
        *state = s;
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
    }
    return VFS_OK;
}

int vfs_set_state(vfs_inst *inst, const void *state) {
    const state_obj *s = (const state_obj *)state;
    blob_body b;
    size_t off;
    int i, r;
    char *strs[VFS_NV];
    if (live_state(inst, "setFMUState", state)) return VFS_ERROR;
    if (check_blob(inst, "setFMUState", s->blob, s->size)) return VFS_ERROR;
    memcpy(&b, s->blob + sizeof(blob_head), sizeof b);
    off = sizeof(blob_head) + sizeof b;
    memset(strs, 0, sizeof strs);
    for (i = 0; i < VFS_NV; i++) {
        if (VFS_VARS[i].type == VFS_T_STRING) {
            uint32_t len;
            memcpy(&len, s->blob + off, 4);
            strs[i] = (char *)malloc(len + 1);
            if (strs[i] == NULL) {
                int j;
                for (j = 0; j < i; j++) free(strs[j]);
                return vfs_error(inst, "setFMUState", "out of memory");
            }
            memcpy(strs[i], s->blob + off + 4, len);
            strs[i][len] = 0;
            off += 4 + len;
        }
    }
    inst->mode = b.mode;
    inst->time = b.time;
    inst->weight = b.weight;
    memcpy(inst->prev, b.prev, sizeof b.prev);
    inst->st = b.st;
    memcpy(inst->real, b.real, sizeof b.real);
    for (i = 0; i < VFS_NV; i++) {
        inst->integer[i] = b.integer[i];
        inst->boolean[i] = b.boolean[i];
        if (VFS_VARS[i].type == VFS_T_STRING) {
            free(inst->string[i]);
            inst->string[i] = strs[i];
        }
    }
    inst->built = 0;
    inst->dirty = 1;
    if (b.built && !b.dirty) { /* the kernel parameters of the saved model, compiled again */
        r = vfs_fmu_rebuild(inst);
        if (r) return vfs_error(inst, "setFMUState", "the state's parameters are invalid");
    }
    return VFS_OK;
}

int vfs_free_state(vfs_inst *inst, void **state) {
    state_obj *s;
    if (state == NULL || *state == NULL) return VFS_OK;
    if (live_state(inst, "freeFMUState", *state)) return VFS_ERROR;
    s = (state_obj *)*state;
    KILL(s);
    free(s);
    *state = NULL;
    return VFS_OK;
}

int vfs_state_size(vfs_inst *inst, const void *state, size_t *size) {
    if (live_state(inst, "serializedFMUStateSize", state)) return VFS_ERROR;
    *size = ((const state_obj *)state)->size;
    return VFS_OK;
}

int vfs_serialize(vfs_inst *inst, const void *state, unsigned char *out, size_t size) {
    const state_obj *s = (const state_obj *)state;
    if (live_state(inst, "serializeFMUState", state)) return VFS_ERROR;
    if (out == NULL || size < s->size)
        return vfs_error(inst, "serializeFMUState", "buffer of %lu bytes, the state needs %lu",
                         (unsigned long)size, (unsigned long)s->size);
    memcpy(out, s->blob, s->size);
    return VFS_OK;
}

int vfs_deserialize(vfs_inst *inst, const unsigned char *in, size_t size, void **state) {
    state_obj *s;
    if (state == NULL) return vfs_error(inst, "deserializeFMUState", "NULL state pointer");
    if (check_blob(inst, "deserializeFMUState", in, size)) return VFS_ERROR;
    s = (state_obj *)calloc(1, offsetof(state_obj, blob) + size);
    if (s == NULL) return vfs_error(inst, "deserializeFMUState", "out of memory");
    s->magic = STATE_MAGIC;
    s->size = (uint32_t)size;
    memcpy(s->blob, in, size);
    *state = s;
    return VFS_OK;
}
