/* The baked bearing's packed kernel parameters (see vfs_fmu_internal.h): the file
 * resources/vfs_kernel_params.txt written by build.py --bearing (fmu_src/packed.py, which
 * documents the format), checked for its format, version and CRC-32, read field by field into
 * inst->pk and checked against the kernel's invariants (vfs_check_params). The bearing was
 * validated in Python; nothing here converts or re-validates a friction law. */
#include "vfs_fmu_internal.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define MAX_PACKED (256L * 1024) /* far more than VFS_MAX_RINGS rings need */

/* CRC-32 of zlib (reflected polynomial 0xEDB88320), bitwise: the file is small. */
static uint32_t crc32_of(const unsigned char *p, size_t n) {
    uint32_t c = 0xFFFFFFFFu;
    size_t i;
    int k;
    for (i = 0; i < n; i++) {
        c ^= p[i];
        for (k = 0; k < 8; k++) c = (c >> 1) ^ (0xEDB88320u & (0u - (c & 1u)));
    }
    return c ^ 0xFFFFFFFFu;
}

/* the fields of fmu_src/packed.py FIELDS, in its order */
enum { F_R, F_R0, F_TOL, F_KC, F_KT, F_FLAT, F_NRINGS, F_VERTICAL, F_MAXITER, F_NDEP, F_KINIT,
       F_KINIT_MU, F_KINIT_D, F_TUNABLE, NF };
static const char *const FIELD[NF] = {"R", "r0", "tol", "kc", "kt", "flat", "n_rings",
                                      "vertical", "max_iter", "n_dep", "k_init", "k_init_mu",
                                      "k_init_d", "tunable"};

/* up to `max` numbers separated by blanks into v (s is cut up in place; re-entrant, unlike
 * strtok); the count, or -1 on a bad number or more than `max` */
static int numbers(char *s, double *v, int max) {
    int n = 0;
    for (;;) {
        char *e;
        while (*s == ' ' || *s == '\t') s++;
        if (*s == 0) return n;
        for (e = s; *e && *e != ' ' && *e != '\t'; e++) {}
        if (*e) *e++ = 0;
        if (n >= max || vfs_fmu_parse_number(s, &v[n])) return -1;
        n++;
        s = e;
    }
}

/* 8 lower- or upper-case hex digits; 0 on success */
static int hex32(const char *s, uint32_t *out) {
    uint32_t v = 0;
    int i;
    for (i = 0; i < 8; i++) {
        int c = s[i], d = c >= '0' && c <= '9' ? c - '0'
                          : c >= 'a' && c <= 'f' ? c - 'a' + 10
                          : c >= 'A' && c <= 'F' ? c - 'A' + 10 : -1;
        if (d < 0) return -1;
        v = v * 16u + (uint32_t)d;
    }
    *out = v;
    return s[8] == 0 ? 0 : -1;
}

typedef struct {
    double field[NF];
    int seen[NF];
    int ring_seen[VFS_MAX_RINGS][3]; /* radius, kind, p */
    int law0_seen;
} parse_state;

/* one `name = value` line of the body; 0, or 1 with msg set */
static int body_line(vfs_inst *inst, parse_state *ps, char *name, char *val, const char **msg) {
    double v[VFS_LAW_STATE_MAX > VFS_LAW_PARAM_MAX ? VFS_LAW_STATE_MAX : VFS_LAW_PARAM_MAX];
    int k, ring, n;
    char tail[32];
    for (k = 0; k < NF; k++)
        if (strcmp(name, FIELD[k]) == 0) {
            if (ps->seen[k]++) return (*msg = "a field is given twice", 1);
            if (numbers(val, v, 1) != 1) return (*msg = "a field is not one number", 1);
            ps->field[k] = v[0];
            return 0;
        }
    if (strcmp(name, "law_state0") == 0) {
        if (ps->law0_seen++) return (*msg = "law_state0 is given twice", 1);
        if (numbers(val, inst->pk_law0, VFS_LAW_STATE_MAX) != VFS_LAW_STATE_MAX)
            return (*msg = "law_state0 is not VFS_LAW_STATE_MAX numbers", 1);
        return 0;
    }
    if (sscanf(name, "ring[%d].%31s", &ring, tail) != 2 || ring < 1 || ring > VFS_MAX_RINGS)
        return (*msg = "an unknown field", 1);
    ring--;
    if (strcmp(tail, "radius") == 0) k = 0;
    else if (strcmp(tail, "kind") == 0) k = 1;
    else if (strcmp(tail, "p") == 0) k = 2;
    else return (*msg = "an unknown ring field", 1);
    if (ps->ring_seen[ring][k]++) return (*msg = "a ring field is given twice", 1);
    n = numbers(val, v, k == 2 ? VFS_LAW_PARAM_MAX : 1);
    if (n != (k == 2 ? VFS_LAW_PARAM_MAX : 1))
        return (*msg = "a ring field has the wrong count of numbers", 1);
    if (k == 0) inst->pk.radii[ring] = v[0];
    if (k == 1) {
        if (!(v[0] == floor(v[0]) && fabs(v[0]) < 1e6)) return (*msg = "a law kind is no integer", 1);
        inst->pk.law[ring].kind = (int)v[0];
    }
    if (k == 2) memcpy(inst->pk.law[ring].p, v, sizeof inst->pk.law[ring].p);
    return 0;
}

static int as_int(double x, int *out) {
    if (!(x == floor(x) && fabs(x) <= 1e6)) return -1;
    *out = (int)x;
    return 0;
}

/* the parsed body into inst->pk; 0, or 1 with msg set */
static int finish(vfs_inst *inst, const parse_state *ps, const char **msg, int *where) {
    vfs_params *p = &inst->pk;
    int k, j;
    for (k = 0; k < NF; k++)
        if (!ps->seen[k]) return (*msg = "a field is missing", 1);
    if (!ps->law0_seen) return (*msg = "law_state0 is missing", 1);
    p->R = ps->field[F_R];
    p->r0 = ps->field[F_R0];
    p->tol = ps->field[F_TOL];
    p->kc = ps->field[F_KC];
    p->kt = ps->field[F_KT];
    if (as_int(ps->field[F_FLAT], &p->flat) || as_int(ps->field[F_NRINGS], &p->n_rings) ||
        as_int(ps->field[F_VERTICAL], &p->vertical) ||
        as_int(ps->field[F_MAXITER], &p->max_iter) || as_int(ps->field[F_NDEP], &p->n_dep) ||
        as_int(ps->field[F_TUNABLE], &inst->pk_tunable) ||
        (inst->pk_tunable != 0 && inst->pk_tunable != 1))
        return (*msg = "an integer field is not an integer", 1);
    if (p->n_rings < 1 || p->n_rings > VFS_FMU_RINGS)
        return (*msg = "n_rings is not 1..the FMU's rings", 1);
    for (k = 0; k < VFS_MAX_RINGS; k++)
        for (j = 0; j < 3; j++)
            if ((k < p->n_rings) != (ps->ring_seen[k][j] != 0))
                return (*msg = "the ring fields do not match n_rings", 1);
    if (p->vertical != VFS_VERTICAL_LOAD)
        return (*msg = "the FMU's vertical behaviour is load-controlled (vertical = 0)", 1);
    inst->pk_k_init = ps->field[F_KINIT];
    inst->pk_k_init_mu = ps->field[F_KINIT_MU];
    inst->pk_k_init_d = ps->field[F_KINIT_D];
    if (!isfinite(inst->pk_k_init) ||
        !(inst->pk_k_init > 0 || (inst->pk_k_init == 0 && inst->pk_k_init_mu > 0 &&
                                  isfinite(inst->pk_k_init_mu) && inst->pk_k_init_d > 0 &&
                                  isfinite(inst->pk_k_init_d))))
        return (*msg = "k_init is not > 0, nor k_init_mu and k_init_d > 0", 1);
    for (k = 0; k < VFS_LAW_STATE_MAX; k++)
        if (!isfinite(inst->pk_law0[k])) return (*msg = "law_state0 is not finite", 1);
    p->ke = inst->pk_k_init > 0 ? inst->pk_k_init : 1.0; /* for the check; set at rebuild */
    if (vfs_check_params(p, where) != VFS_OK)
        return (*msg = "the kernel's invariants do not hold (vfs_check_params)", 1);
    return 0;
}

static int parse(vfs_inst *inst, char *text, size_t size, const char *path) {
    char *line = text, *next, *body = NULL;
    int hdr = 0, no = 0, where = -1;
    uint32_t want = 0;
    const char *msg = NULL;
    parse_state *ps = (parse_state *)calloc(1, sizeof *ps);
    if (ps == NULL) return vfs_fmu_fail(inst, "instantiate: out of memory");
    memset(&inst->pk, 0, sizeof inst->pk);
    for (; line != NULL && line < text + size && msg == NULL; line = next) {
        char *eq, *name, *val, *e;
        no++;
        next = strchr(line, '\n');
        if (next) *next++ = 0;
        if (line[0] == '#' || line[0] == 0) continue;
        eq = strchr(line, '=');
        if (eq == NULL || eq == line || eq[-1] != ' ' || eq[1] != ' ') {
            msg = "a line is not 'name = value'";
            break;
        }
        eq[-1] = 0;
        name = line;
        val = eq + 2;
        for (e = val + strlen(val); e > val && (e[-1] == '\r' || e[-1] == ' '); e--) e[-1] = 0;
        if (hdr == 0) {
            if (strcmp(name, "format") != 0 || strcmp(val, VFS_PACKED_FORMAT) != 0)
                msg = "not a packed kernel parameter file (format)";
            hdr = 1;
        } else if (hdr == 1) {
            if (strcmp(name, "version") != 0 || strcmp(val, VFS_PACKED_VERSION_TEXT) != 0) {
                free(ps);
                return vfs_fmu_fail(inst, "instantiate: %s line %d: version '%s' of the packed "
                                    "kernel parameters, this FMU reads version %s (rebake the "
                                    "bearing with this build.py)", path, no, val,
                                    VFS_PACKED_VERSION_TEXT);
            }
            hdr = 2;
        } else if (hdr == 2) {
            if (strcmp(name, "crc32") != 0 || hex32(val, &want) != 0) {
                msg = "no crc32 line after the version";
                break;
            }
            body = next ? next : text + size;
            if (crc32_of((const unsigned char *)body, (size_t)(text + size - body)) != want) {
                free(ps);
                return vfs_fmu_fail(inst, "instantiate: %s: checksum mismatch (crc32 of the "
                                    "body is not %08lx): the packed kernel parameters were "
                                    "changed or damaged; rebake the bearing", path, (unsigned long)want);
            }
            hdr = 3;
        } else if (body_line(inst, ps, name, val, &msg)) {
            break;
        }
    }
    if (msg == NULL && hdr < 3) msg = "the header (format, version, crc32) is incomplete";
    if (msg == NULL && finish(inst, ps, &msg, &where) == 0) {
        free(ps);
        inst->packed = 1;
        return VFS_OK;
    }
    free(ps);
    if (where >= 0)
        return vfs_fmu_fail(inst, "instantiate: %s: ring[%d]: %s", path, where + 1, msg);
    return vfs_fmu_fail(inst, "instantiate: %s line %d: %s", path, no, msg);
}

int vfs_fmu_read_packed(vfs_inst *inst, const char *path) {
    int r = 0;
    size_t n = 0;
    char *text;
    FILE *f = vfs_fmu_open_regular(inst, path, "instantiate", &r);
    inst->packed = 0;
    if (f == NULL) return r;
    text = (char *)malloc(MAX_PACKED + 2);
    if (text == NULL) {
        fclose(f);
        return vfs_fmu_fail(inst, "instantiate: out of memory");
    }
    /* line by line (a NUL byte cuts its line short: then the checksum fails) */
    while (n <= (size_t)MAX_PACKED && fgets(text + n, (int)(MAX_PACKED + 2 - n), f) != NULL)
        n += strlen(text + n);
    fclose(f);
    if (n > (size_t)MAX_PACKED) {
        free(text);
        return vfs_fmu_fail(inst, "instantiate: %s is larger than %ld bytes: not a packed "
                            "kernel parameter file", path, MAX_PACKED);
    }
    text[n] = 0;
    r = parse(inst, text, n, path);
    free(text);
    return r;
}
