/* CPython's object arenas on transparent huge pages.
 *
 * pymalloc takes its small objects from 1 MiB arenas, each its own mmap(),
 * on 4 KiB pages.  A simulated fleet of 10,000 robots keeps ~1 GB of small
 * objects and reads them in no order a cache can follow, so most reads miss
 * the TLB too (its reach: ~2,000 pages, 8 MB).  These functions hand
 * pymalloc its arenas from one region madvise(MADV_HUGEPAGE)d instead:
 * 2 MiB pages, a 512th of the page walks.  Loaded with ctypes by
 * dirac/sim/arenas.py, which installs them with PyObject_SetArenaAllocator;
 * nothing here needs Python's headers (the struct below is
 * PyObjectArenaAllocator's layout, Include/cpython/objimpl.h).
 *
 * Arenas pymalloc frees go on a free list for the next request, their
 * memory kept (giving back part of a huge page would split it).  A request
 * of another size, or past the region's end, goes to the allocator that was
 * installed before, as does the freeing of an arena it made.  Every call
 * comes with the GIL held (pymalloc's own rule): no locking.
 */
#include <stddef.h>
#include <stdint.h>
#include <sys/mman.h>

typedef struct {
    void *ctx;
    void *(*alloc)(void *ctx, size_t size);
    void (*free)(void *ctx, void *ptr, size_t size);
} arena_allocator;

#define HUGE_PAGE ((size_t)2 << 20)

static arena_allocator previous;
static char *base, *top, *end;
static void *free_list;       /* freed arenas, linked through their first word */
static size_t arena_size;
static size_t made, reused, released, passed;  /* counters: hugearena_stats */

static void *arena_alloc(void *ctx, size_t size) {
    (void)ctx;
    if (size == arena_size) {
        if (free_list != NULL) {
            void *p = free_list;
            free_list = *(void **)p;
            reused++;
            return p;
        }
        if ((size_t)(end - top) >= size) {
            void *p = top;
            top += size;
            made++;
            return p;
        }
    }
    passed++;
    return previous.alloc(previous.ctx, size);
}

static void arena_free(void *ctx, void *ptr, size_t size) {
    (void)ctx;
    if ((char *)ptr >= base && (char *)ptr < end) {
        *(void **)ptr = free_list;
        free_list = ptr;
        released++;
        return;
    }
    previous.free(previous.ctx, ptr, size);
}

/* Reserve ``reserve`` bytes (address space only: MAP_NORESERVE) on a huge-page
 * boundary, advise huge pages, and fill ``mine`` with this allocator, which
 * falls back on ``prev``.  0 on success; 1: already installed; -1: mmap
 * failed; -2: madvise failed (the region is released again). */
int hugearena_install(const arena_allocator *prev, arena_allocator *mine, size_t reserve, size_t arena) {
    if (base != NULL)
        return 1;
    if (arena == 0 || reserve < arena)
        return -1;
    char *p = mmap(NULL, reserve + HUGE_PAGE, PROT_READ | PROT_WRITE,
                   MAP_PRIVATE | MAP_ANONYMOUS | MAP_NORESERVE, -1, 0);
    if (p == MAP_FAILED)
        return -1;
    char *aligned = (char *)(((uintptr_t)p + HUGE_PAGE - 1) & ~(uintptr_t)(HUGE_PAGE - 1));
    if (madvise(aligned, reserve, MADV_HUGEPAGE) != 0) {
        munmap(p, reserve + HUGE_PAGE);
        return -2;
    }
    previous = *prev;
    base = top = aligned;
    end = aligned + reserve;
    arena_size = arena;
    mine->ctx = NULL;
    mine->alloc = arena_alloc;
    mine->free = arena_free;
    return 0;
}

/* [arenas made, arenas reused from the free list, arenas freed to it,
 * requests passed to the previous allocator, region start, region end]. */
void hugearena_stats(size_t out[6]) {
    out[0] = made;
    out[1] = reused;
    out[2] = released;
    out[3] = passed;
    out[4] = (size_t)(uintptr_t)base;
    out[5] = (size_t)(uintptr_t)end;
}
