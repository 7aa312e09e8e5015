/* Internal to the native FMU's core, not an FMU interface (the glue fmi2.c / fmi3.c sees only
 * vfs_fmu.h): the instance layout and the helpers its translation units share.
 *
 *   vfs_fmu.c         messages, instances (lifecycle, FMI modes), stepping, variable access;
 *   vfs_fmu_params.c  strings, resource URIs, parameter files (baked start values, bearing_file),
 *                     the FMU parameters checked and compiled into the kernel's vfs_params;
 *   vfs_fmu_packed.c  the baked bearing's packed kernel parameters (vfs_kernel_params.txt);
 *   vfs_fmu_state.c   FMU states: get/set, the validated blob, (de)serialization;
 *   vfs_fmu_registry.c the live instances and states by handle (never an address).
 *
 * Needs the generated vfs_fmu_vars.h with VFS_FMU_TABLE defined (fmu_src/native_fmu.py). */
#ifndef VFS_FMU_INTERNAL_H
#define VFS_FMU_INTERNAL_H

#include <stddef.h>
#include <stdint.h>
#include <stdio.h>

#include "vfs_element.h"
#include "vfs_fmu.h"
#include "vfs_fmu_vars.h" /* generated: VFS_VARS, VFS_VR_*, VFS_TOKEN, VFS_LAYOUT_HASH */

/* Magic numbers, kept away from the first 16 bytes (the allocator's free-list links there). */
#define INST_MAGIC 0x56465342u  /* "VFSB" live instance */
#define STATE_MAGIC 0x56465353u /* "VFSS" live state object */
#define DEAD_MAGIC 0xDEADBEEFu
#define BLOB_MAGIC "VFSSTATE"
#define BLOB_VERSION 1u
#define PARAM_FILE "vfs_parameters.txt"
#define NIN VFS_ADVANCE_INPUTS /* ux uy vx vy W: the kernel's vfs_advance inputs */
/* a store the compiler may not drop as dead before free() */
#define KILL(p) (*(volatile uint32_t *)&(p)->magic = DEAD_MAGIC)

struct vfs_inst {
    uint64_t reserved_[2];
    uint32_t magic;
    int fmi_version;
    int mode;
    int logging;
    vfs_log_fn log;
    void *ctx;
    char name[128];
    char resources[2048];       /* resources directory (path), "" when unknown */
    /* variable values by value reference (only the slot of the variable's type is used) */
    double real[VFS_NV];
    int integer[VFS_NV];
    int boolean[VFS_NV];
    char *string[VFS_NV];
    /* start values (the generated table, then the FMU's baked vfs_parameters.txt) */
    double start_real[VFS_NV];
    int start_int[VFS_NV];
    char *start_string[VFS_NV];
    /* the model */
    int built;       /* kernel parameters compiled from the current parameters */
    int dirty;       /* a parameter changed since */
    double weight;   /* nominal vertical load [N] (W at the end of initialization) */
    double prev[NIN];/* the inputs the element last reached */
    /* input derivatives set (fmi2SetRealInputDerivatives, order 1) for the next doStep, which
     * consumes them; not part of an FMU state */
    double der[NIN];
    int has_der[NIN];
    double time;     /* current communication point [s] */
    vfs_params kp;
    vfs_state st;    /* committed element state (plastic displacement, slip, work, law) */
    /* the baked bearing (resources/vfs_kernel_params.txt, fmu_src/packed.py), when packed: the
     * kernel parameters but ke, which is k_init > 0, else k_init_mu W / k_init_d */
    int packed;
    int pk_tunable; /* 1: the FMU parameters describe it (a change rebuilds from them) */
    vfs_params pk;
    double pk_k_init, pk_k_init_mu, pk_k_init_d;
    double pk_law0[VFS_LAW_STATE_MAX];
};

/* ---- helpers shared by the core's files (not exported: the FMU builds hide every symbol but
 * the fmi2* / fmi3* functions) ------------------------------------------------------------- */

/* vfs_fmu.c: a number as Python's repr would show it (buf: 40 chars); vfs_fmu_fail: log an
 * error (printf style, no function name) and return VFS_ERROR. */
const char *vfs_fmu_num(char *buf, double v);
#define vfs_fmu_fail(inst, ...) vfs_error((inst), NULL, __VA_ARGS__)

/* vfs_fmu_params.c: a malloc'ed copy of s (NULL: ""), NULL when out of memory; a file URI (or
 * a path) as a path; the baked start values of resources/vfs_parameters.txt at `path` into
 * inst->start_* (token: receives a baked token, 128 chars) -- 0, VFS_ERROR after logging, or -2
 * when the file cannot be opened; (re)build inst->kp from the current parameters (or the
 * bearing_file), keeping the committed element state. */
char *vfs_fmu_dup(const char *s);
void vfs_fmu_uri_to_path(const char *uri, char *out, size_t size);
int vfs_fmu_resources_dir(const char *loc, int is_uri, char *out, size_t size);
int vfs_fmu_read_starts(vfs_inst *inst, const char *path, char *token);
int vfs_fmu_rebuild(vfs_inst *inst);
/* vfs_fmu_params.c, for vfs_fmu_packed.c: a decimal number in the C locale (0 on success); a
 * regular file of at most 16 MiB opened for reading (see vfs_fmu_params.c: NULL with *err = -2
 * when absent, VFS_ERROR after logging when not a regular file) */
int vfs_fmu_parse_number(const char *s, double *v);
FILE *vfs_fmu_open_regular(vfs_inst *inst, const char *path, const char *where, int *err);

/* vfs_fmu_packed.c: read the packed kernel parameters at `path` into inst->pk (inst->packed =
 * 1): 0, -2 when there is no such file (an unbaked FMU), VFS_ERROR after logging when the file
 * is not a valid packed file (format, version, checksum, fields, the kernel's invariants). */
int vfs_fmu_read_packed(vfs_inst *inst, const char *path);

/* vfs_fmu_registry.c: the process's live objects by handle. add: a new handle for obj (NULL
 * when out of memory); get: the object of a live handle of that kind, else NULL; take: the
 * same, and the handle is dead from then on (exactly one caller gets the object); take_owned:
 * one live object of that kind owned by `owner`, unregistered, or NULL when there is none. */
#define VFS_KIND_INST 1
#define VFS_KIND_STATE 2
void *vfs_reg_add(void *obj, int kind, const void *owner);
void *vfs_reg_get(const void *handle, int kind);
void *vfs_reg_take(const void *handle, int kind);
void *vfs_reg_take_owned(const void *owner, int kind);
/* vfs_fmu_state.c: free every state the instance still owns (at vfs_release) */
void vfs_fmu_free_states(vfs_inst *inst);

#endif /* VFS_FMU_INTERNAL_H */
