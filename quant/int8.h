// svla quant — int8 schemes: quantising fp32 weights, packing already-quantised values (GGUF Q8_0),
// dequantising for checks, and binding activation rows to arena memory.
//
// The numbers and the packing are defined in kernels/int8.h; this is the offline side (svla-convert)
// and the glue the decoder uses at start-up. Nothing here allocates: callers pass the memory.
#pragma once

#include <cstddef>
#include <cstdint>

#include "kernels/base/status.h"
#include "kernels/int8.h"

namespace svla::quant {

// What svla-convert --quant accepts.
enum class Scheme : uint8_t {
    kF32 = 0,       // no quantisation
    kInt8 = 1,      // int8, one scale per output channel (the int32 accumulator spans all of K)
    kInt8G32 = 2,   // int8, one scale per 32 inputs of each channel (what GGUF Q8_0 holds)
    kInt8G64 = 3,
    kInt8G128 = 4,
    // The same weights with activations quantised per block of 32 inputs (ggml's Q8_0 × Q8_0 for
    // -g32-a32) instead of one scale per row: metadata quant.activation_block = 32.
    kInt8A32 = 5,
    kInt8G32A32 = 6,
    kInt8G64A32 = 7,
    kInt8G128A32 = 8,
};
constexpr int kSchemeCount = 9;

const char* scheme_name(Scheme s);                 // "f32", "int8", "int8-g32", …, "int8-g32-a32"
Result<Scheme> parse_scheme(const char* name);     // the inverse; lists the choices on error
int scheme_group(Scheme s);                        // 0 for per-channel; 32/64/128; -1 for f32
int scheme_activation_block(Scheme s);             // 0: one activation scale per row; 32: per 32 inputs
Result<Scheme> scheme_for_group(int group, int activation_block = 0);  // (0, 0) → kInt8, (32, 32) → kInt8G32A32, …

// Where a packed matrix's two arrays go, and how big they are.
struct Int8Shape {
    int n = 0, k = 0, group = 0, k_pad = 0;
    size_t q_bytes = 0;       // packed int8 values
    size_t scale_count = 0;   // fp32 scales
};
Result<Int8Shape> int8_shape(int n, int k, int group);

// Quantises W[n][k] (fp32, row-major, one output channel per row): per channel or per group,
// scale = amax / 127, q = round-to-nearest-even(w · 127 / amax). q and scale must hold
// shape.q_bytes and shape.scale_count; *out views them.
Status quantize_weights(const float* w, const Int8Shape& shape, int8_t* q, float* scale, kernels::Int8Weights* out);

// Packs values that are already int8 (row-major [n][k]) with their scales (row-major
// [n][groups], groups = ceil(k / group), or [n] for per-channel). Values keep their bits; -128 is
// refused (the kernels' range is [-127, 127]).
Status pack_int8(const int8_t* values, const float* scales, const Int8Shape& shape, int8_t* q, float* scale,
                 kernels::Int8Weights* out);

// GGUF Q8_0 (ggml's block_q8_0: an fp16 scale d, then 32 int8; a row of k values is k/32 blocks),
// re-packed without re-quantising: the result is group-32 int8 with scale = (float)d, the same values.
struct BlockQ8_0 {
    uint16_t d;      // IEEE fp16 bits
    int8_t qs[32];
};
static_assert(sizeof(BlockQ8_0) == 34, "GGUF Q8_0 block is 34 bytes");
Status import_q8_0(const BlockQ8_0* blocks, size_t n_blocks, const Int8Shape& shape, int8_t* q, float* scale,
                   kernels::Int8Weights* out);

float fp16_to_fp32(uint16_t h);  // exact

// The same, one panel (16 output channels) at a time, for converters that stream a matrix into a
// file: rows holds up to 16 channels (n_rows) of shape.k fp32 values; q_panel receives
// shape.k_pad · 16 bytes and scale_panel 16 · groups floats (the panel's slice of the packed arrays,
// panel p at q + p · k_pad · 16 and scale + p · 16 · groups). quantize_weights is this over all panels.
Status quantize_panel(const float* rows, int n_rows, const Int8Shape& shape, int row0, int8_t* q_panel, float* scale_panel);
// Q8_0 rows (n_rows · k/32 blocks) into one panel, values and scales kept exactly.
Status pack_q8_0_panel(const BlockQ8_0* blocks, int n_rows, const Int8Shape& shape, int row0, int8_t* q_panel,
                       float* scale_panel);
// Bytes of one packed panel and floats of its scales.
size_t panel_q_bytes(const Int8Shape& shape);
size_t panel_scale_count(const Int8Shape& shape);

// w[j][k] ≈ scale · q as fp32, row-major [n][k] (for accuracy checks and tests).
void dequantize_weights(const kernels::Int8Weights& w, float* out);

// Activation rows in caller memory: the bytes an Int8Rows of up to max_m rows of k needs (room for
// either activation block), and a view of that memory (64-byte aligned inside) whose rows are
// quantised per row (block 0) or per block of 32 k (kernels::kInt8ActBlock). quantize_rows_s8 fills it.
size_t int8_rows_bytes(int max_m, int k);
Result<kernels::Int8Rows> bind_int8_rows(void* memory, size_t bytes, int max_m, int k, int block = 0);

}  // namespace svla::quant
