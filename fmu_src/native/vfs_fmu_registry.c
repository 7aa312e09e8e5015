/* The registry of the native FMU's live objects (see vfs_fmu_internal.h): instances and FMU
 * states are handed to the host as handles, never as addresses. A handle is a number that this
 * library issues once (a 64-bit counter: a freed handle is never issued again, even when the
 * allocator hands the freed object's memory to a new object), so that every FMI call looks its
 * handle up here before touching memory: a freed, stale, forged or foreign handle is simply not
 * found, and a second free can never free another object.
 *
 * One table per process, an open-addressing hash set (linear probing, backward-shift deletion)
 * that grows as needed, behind a spin lock (the critical sections are a few probes long; the
 * lock is the compiler's __atomic builtins, so gcc, clang, zig and mingw need no thread
 * library). Lookups of different instances from different threads are safe; FMI forbids calls
 * on one instance from two threads at once, and the registry makes even that fail cleanly for a
 * free racing a call (the free wins or the call does, the object is never used after free by
 * the registry itself). */
#include "vfs_fmu_internal.h"

#include <stdlib.h>
#include <string.h>

typedef struct {
    uintptr_t handle; /* 0: empty slot */
    void *obj;
    const void *owner; /* a state's instance (NULL for an instance) */
    int kind;
} slot;

static slot *table_;
static size_t cap_, used_;
static uint64_t next_ = 1;
static char lock_;

static void lock(void) {
    while (__atomic_test_and_set(&lock_, __ATOMIC_ACQUIRE)) {
    }
}

static void unlock(void) { __atomic_clear(&lock_, __ATOMIC_RELEASE); }

/* handles: (counter << 4) | 8 | kind -- never NULL, never an aligned address of ours */
static size_t home(uintptr_t h) { return (size_t)(h >> 4) & (cap_ - 1); }

static size_t find(uintptr_t h) {
    size_t i;
    if (cap_ == 0 || h == 0) return (size_t)-1;
    for (i = home(h); table_[i].handle != 0; i = (i + 1) & (cap_ - 1))
        if (table_[i].handle == h) return i;
    return (size_t)-1;
}

static void put(slot s) {
    size_t i = home(s.handle);
    while (table_[i].handle != 0) i = (i + 1) & (cap_ - 1);
    table_[i] = s;
    used_++;
}

static int grow(void) {
    slot *old = table_;
    size_t n = cap_, i, want = cap_ ? cap_ * 2 : 64;
    slot *t = (slot *)calloc(want, sizeof *t);
    if (t == NULL) return -1;
    table_ = t;
    cap_ = want;
    used_ = 0;
    for (i = 0; i < n; i++)
        if (old[i].handle != 0) put(old[i]);
    free(old);
    return 0;
}

static void erase(size_t i) {
    size_t j = i;
    table_[i].handle = 0;
    used_--;
    for (;;) { /* backward shift: move later entries of the run into the hole */
        size_t k;
        j = (j + 1) & (cap_ - 1);
        if (table_[j].handle == 0) return;
        k = home(table_[j].handle);
        /* entry j may move to i if its home is not cyclically in (i, j] */
        if ((j > i && (k <= i || k > j)) || (j < i && (k <= i && k > j))) {
            table_[i] = table_[j];
            table_[j].handle = 0;
            i = j;
        }
    }
}

void *vfs_reg_add(void *obj, int kind, const void *owner) {
    uintptr_t h = 0;
    lock();
    if ((used_ + 1) * 2 > cap_ && grow() != 0) {
        unlock();
        return NULL;
    }
    do { /* after a (32-bit) wrap-around, skip the handles still live */
        h = (uintptr_t)((next_++ << 4) | 8u | (unsigned)kind);
    } while (h == 0 || find(h) != (size_t)-1);
    {
        slot s;
        s.handle = h;
        s.obj = obj;
        s.owner = owner;
        s.kind = kind;
        put(s);
    }
    unlock();
    return (void *)h;
}

/* The object of a live handle of this kind (removed from the table when `take`), else NULL. */
static void *lookup(const void *handle, int kind, int take) {
    size_t i;
    void *obj = NULL;
    lock();
    i = find((uintptr_t)handle);
    if (i != (size_t)-1 && table_[i].kind == kind) {
        obj = table_[i].obj;
        if (take) erase(i);
    }
    unlock();
    return obj;
}

void *vfs_reg_get(const void *handle, int kind) { return lookup(handle, kind, 0); }

void *vfs_reg_take(const void *handle, int kind) { return lookup(handle, kind, 1); }

void *vfs_reg_take_owned(const void *owner, int kind) {
    size_t i;
    void *obj = NULL;
    lock();
    for (i = 0; i < cap_ && obj == NULL; i++)
        if (table_[i].handle != 0 && table_[i].kind == kind && table_[i].owner == owner) {
            obj = table_[i].obj;
            erase(i);
        }
    unlock();
    return obj;
}
