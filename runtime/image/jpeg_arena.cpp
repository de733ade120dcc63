// The fixed-arena libjpeg memory manager (see jpeg_arena.h).
#include "runtime/image/jpeg_arena.h"

#include <cstring>

#include <jerror.h>

// libjpeg declares these structs but leaves them to the memory manager, which defines their
// contents; this manager keeps its virtual arrays entirely in memory.
struct jvirt_sarray_control {
    JSAMPARRAY rows;
    JDIMENSION rows_in_array;
    JDIMENSION samples_per_row;
    JDIMENSION max_access;
    boolean pre_zero;
    jvirt_sarray_control* next;
};
struct jvirt_barray_control {
    JBLOCKARRAY rows;
    JDIMENSION rows_in_array;
    JDIMENSION blocks_per_row;
    JDIMENSION max_access;
    boolean pre_zero;
    jvirt_barray_control* next;
};

namespace svla::runtime::image::detail {
namespace {

// Every piece is 64-byte aligned (libjpeg-turbo's SIMD code asks for 32).
constexpr size_t kAlign = 64;
// libjpeg-turbo's SIMD upsamplers and colour converters may touch samples past the end of a row of
// a sample array; its own manager pads rows to a multiple of 2·ALIGN_SIZE (64 bytes). Pad to 128.
constexpr size_t kSampleRowPad = 128;

size_t round_up(size_t n, size_t to) { return (n + to - 1) / to * to; }

#if defined(__SANITIZE_ADDRESS__)
#define SVLA_JPEG_GUARDS 1
#elif defined(__has_feature)
#if __has_feature(address_sanitizer)
#define SVLA_JPEG_GUARDS 1
#endif
#endif
#ifndef SVLA_JPEG_GUARDS
#define SVLA_JPEG_GUARDS 0
#endif
constexpr size_t kGuardBytes = SVLA_JPEG_GUARDS ? kAlign : 0;
constexpr uint8_t kGuardByte = 0xa5;

void check_guards(JpegArena* a) {
    for (int i = 0; i < a->n_guards; i++)
        for (size_t b = 0; b < kGuardBytes; b++)
            if (a->guards[i][b] != kGuardByte) __builtin_trap();  // libjpeg wrote past a piece it was given
    a->n_guards = 0;
}

JpegArena* arena_of(j_common_ptr cinfo) { return static_cast<JpegArena*>(cinfo->client_data); }

void* arena_alloc(j_common_ptr cinfo, int pool_id, size_t bytes) {
    JpegArena* a = arena_of(cinfo);
    // Refuse sizes whose rounding would wrap before comparing with what is left.
    if (bytes > a->capacity) {
        a->exhausted = true;
        ERREXIT1(cinfo, JERR_OUT_OF_MEMORY, 0);
    }
    const size_t n = round_up(bytes ? bytes : 1, kAlign) + kGuardBytes;
    const size_t free_bytes = a->image_bottom - a->permanent_top;
    if (n > free_bytes) {
        a->exhausted = true;
        ERREXIT1(cinfo, JERR_OUT_OF_MEMORY, 0);
    }
    void* p = nullptr;
    if (pool_id == JPOOL_PERMANENT) {
        p = a->base + a->permanent_top;
        a->permanent_top += n;
    } else if (pool_id == JPOOL_IMAGE) {
        a->image_bottom -= n;
        p = a->base + a->image_bottom;
    } else {
        ERREXIT1(cinfo, JERR_BAD_POOL_ID, pool_id);
    }
    if (a->in_use() > a->peak) a->peak = a->in_use();
    if (kGuardBytes && p && a->n_guards < JpegArena::kMaxGuards) {
        uint8_t* guard = static_cast<uint8_t*>(p) + n - kGuardBytes;
        std::memset(guard, kGuardByte, kGuardBytes);
        a->guards[a->n_guards++] = guard;
    }
    return p;
}

void* alloc_small(j_common_ptr cinfo, int pool_id, size_t bytes) { return arena_alloc(cinfo, pool_id, bytes); }
void* alloc_large(j_common_ptr cinfo, int pool_id, size_t bytes) { return arena_alloc(cinfo, pool_id, bytes); }

// Rows of `row_bytes` each, one block for all rows, plus the row-pointer array.
template <class Row>
Row* alloc_rows(j_common_ptr cinfo, int pool_id, size_t row_bytes, JDIMENSION num_rows) {
    if (num_rows != 0 && row_bytes > arena_of(cinfo)->capacity / num_rows) {
        arena_of(cinfo)->exhausted = true;
        ERREXIT1(cinfo, JERR_OUT_OF_MEMORY, 1);
    }
    auto* rows = static_cast<Row*>(arena_alloc(cinfo, pool_id, num_rows * sizeof(Row)));
    auto* data = static_cast<uint8_t*>(arena_alloc(cinfo, pool_id, row_bytes * num_rows));
    for (JDIMENSION r = 0; r < num_rows; r++) rows[r] = reinterpret_cast<Row>(data + r * row_bytes);
    return rows;
}

JSAMPARRAY alloc_sarray(j_common_ptr cinfo, int pool_id, JDIMENSION samples_per_row, JDIMENSION num_rows) {
    return alloc_rows<JSAMPROW>(cinfo, pool_id, round_up(samples_per_row * sizeof(JSAMPLE), kSampleRowPad), num_rows);
}

JBLOCKARRAY alloc_barray(j_common_ptr cinfo, int pool_id, JDIMENSION blocks_per_row, JDIMENSION num_rows) {
    return alloc_rows<JBLOCKROW>(cinfo, pool_id, round_up(blocks_per_row * sizeof(JBLOCK), kAlign), num_rows);
}

jvirt_sarray_ptr request_virt_sarray(j_common_ptr cinfo, int pool_id, boolean pre_zero, JDIMENSION samples_per_row,
                                     JDIMENSION num_rows, JDIMENSION max_access) {
    if (pool_id != JPOOL_IMAGE) ERREXIT1(cinfo, JERR_BAD_POOL_ID, pool_id);
    auto* v = static_cast<jvirt_sarray_control*>(arena_alloc(cinfo, pool_id, sizeof(jvirt_sarray_control)));
    *v = {nullptr, num_rows, samples_per_row, max_access, pre_zero, arena_of(cinfo)->sarrays};
    arena_of(cinfo)->sarrays = v;
    return v;
}

jvirt_barray_ptr request_virt_barray(j_common_ptr cinfo, int pool_id, boolean pre_zero, JDIMENSION blocks_per_row,
                                     JDIMENSION num_rows, JDIMENSION max_access) {
    if (pool_id != JPOOL_IMAGE) ERREXIT1(cinfo, JERR_BAD_POOL_ID, pool_id);
    auto* v = static_cast<jvirt_barray_control*>(arena_alloc(cinfo, pool_id, sizeof(jvirt_barray_control)));
    *v = {nullptr, num_rows, blocks_per_row, max_access, pre_zero, arena_of(cinfo)->barrays};
    arena_of(cinfo)->barrays = v;
    return v;
}

// Whole arrays in memory; pre-zeroed arrays are zeroed here once rather than row by row on first
// access as libjpeg's own manager does (the decoder reads no row it has not written or pre-zeroed).
void realize_virt_arrays(j_common_ptr cinfo) {
    for (jvirt_sarray_control* v = arena_of(cinfo)->sarrays; v; v = v->next) {
        if (v->rows) continue;
        v->rows = alloc_sarray(cinfo, JPOOL_IMAGE, v->samples_per_row, v->rows_in_array);
        if (v->pre_zero)
            for (JDIMENSION r = 0; r < v->rows_in_array; r++) std::memset(v->rows[r], 0, v->samples_per_row * sizeof(JSAMPLE));
    }
    for (jvirt_barray_control* v = arena_of(cinfo)->barrays; v; v = v->next) {
        if (v->rows) continue;
        v->rows = alloc_barray(cinfo, JPOOL_IMAGE, v->blocks_per_row, v->rows_in_array);
        if (v->pre_zero)
            for (JDIMENSION r = 0; r < v->rows_in_array; r++) std::memset(v->rows[r], 0, v->blocks_per_row * sizeof(JBLOCK));
    }
}

template <class Control>
auto access_rows(j_common_ptr cinfo, Control* v, JDIMENSION start_row, JDIMENSION num_rows) {
    if (!v->rows || num_rows > v->max_access || start_row > v->rows_in_array ||
        num_rows > v->rows_in_array - start_row)
        ERREXIT(cinfo, JERR_BAD_VIRTUAL_ACCESS);
    return v->rows + start_row;
}

JSAMPARRAY access_virt_sarray(j_common_ptr cinfo, jvirt_sarray_ptr v, JDIMENSION start_row, JDIMENSION num_rows,
                              boolean /*writable*/) {
    return access_rows(cinfo, v, start_row, num_rows);
}

JBLOCKARRAY access_virt_barray(j_common_ptr cinfo, jvirt_barray_ptr v, JDIMENSION start_row, JDIMENSION num_rows,
                               boolean /*writable*/) {
    return access_rows(cinfo, v, start_row, num_rows);
}

// libjpeg frees the image pool after every image (jpeg_finish_decompress, jpeg_abort). The permanent
// pool is only freed by jpeg_destroy, through libjpeg's own self_destruct, which does not come here.
void free_pool(j_common_ptr cinfo, int pool_id) {
    JpegArena* a = arena_of(cinfo);
    if (pool_id == JPOOL_IMAGE) {
        if (kGuardBytes) check_guards(a);
        a->image_bottom = a->capacity;
        a->sarrays = nullptr;
        a->barrays = nullptr;
    } else if (pool_id != JPOOL_PERMANENT) {
        ERREXIT1(cinfo, JERR_BAD_POOL_ID, pool_id);
    }
}

}  // namespace

void install_jpeg_arena(j_decompress_ptr cinfo, JpegArena* arena, uint8_t* block, size_t bytes) {
    *arena = JpegArena{};
    arena->base = block;
    arena->capacity = bytes;
    arena->image_bottom = bytes;
    cinfo->client_data = arena;
    jpeg_memory_mgr* m = cinfo->mem;
    m->alloc_small = alloc_small;
    m->alloc_large = alloc_large;
    m->alloc_sarray = alloc_sarray;
    m->alloc_barray = alloc_barray;
    m->request_virt_sarray = request_virt_sarray;
    m->request_virt_barray = request_virt_barray;
    m->realize_virt_arrays = realize_virt_arrays;
    m->access_virt_sarray = access_virt_sarray;
    m->access_virt_barray = access_virt_barray;
    m->free_pool = free_pool;
}

}  // namespace svla::runtime::image::detail
