// svla runtime — a fixed-arena memory manager for libjpeg (internal to runtime/image).
//
// libjpeg routes every allocation through the method table cinfo->mem (jpeglib.h, struct
// jpeg_memory_mgr). After jpeg_create_decompress has set up libjpeg's own manager, install_jpeg_arena
// replaces the allocation methods with ones that carve pieces out of one block reserved at start-up:
// the permanent pool grows from the bottom of the block, the per-image pool from the top, and
// free_pool(JPOOL_IMAGE), which libjpeg calls at the end (or abort) of every image, resets the top.
// Virtual arrays (the whole-image coefficient buffer of progressive JPEGs) live in memory in full.
//
// libjpeg's own manager keeps what it handed out before the swap (the master records made by
// jpeg_create_decompress) and frees it in jpeg_destroy_decompress through its self_destruct, which
// is left in place.
#pragma once

#include <cstddef>
#include <cstdint>
#include <cstdio>

#include <jpeglib.h>

namespace svla::runtime::image::detail {

struct JpegArena {
    uint8_t* base = nullptr;
    size_t capacity = 0;
    size_t permanent_top = 0;  // [0, permanent_top) is the permanent pool
    size_t image_bottom = 0;   // [image_bottom, capacity) is the image pool
    size_t peak = 0;           // most bytes in use at once
    bool exhausted = false;    // an allocation did not fit (reported by the decoder)
    struct jvirt_sarray_control* sarrays = nullptr;  // virtual arrays of the current image
    struct jvirt_barray_control* barrays = nullptr;
    // Sanitizer builds put a guard zone after every piece and check them all when the image pool is
    // freed: libjpeg-turbo is not instrumented, so this is how an overrun into the arena shows.
    static constexpr int kMaxGuards = 1024;
    uint8_t* guards[kMaxGuards] = {};
    int n_guards = 0;

    size_t in_use() const { return permanent_top + (capacity - image_bottom); }
};

// `arena` must outlive cinfo; cinfo->client_data is set to it.
void install_jpeg_arena(j_decompress_ptr cinfo, JpegArena* arena, uint8_t* block, size_t bytes);

}  // namespace svla::runtime::image::detail
