// See quant/int8.h. The packing formula lives in kernels/int8.h (and kernels/ref/int8_ref.h reads
// it back); here it is written once, in pack_value().
#include "quant/int8.h"

#include <cmath>
#include <cstring>

#include "kernels/ref/int8_ref.h"

namespace svla::quant {

using kernels::Int8Weights;

const char* scheme_name(Scheme s) {
    switch (s) {
        case Scheme::kF32: return "f32";
        case Scheme::kInt8: return "int8";
        case Scheme::kInt8G32: return "int8-g32";
        case Scheme::kInt8G64: return "int8-g64";
        case Scheme::kInt8G128: return "int8-g128";
        case Scheme::kInt8A32: return "int8-a32";
        case Scheme::kInt8G32A32: return "int8-g32-a32";
        case Scheme::kInt8G64A32: return "int8-g64-a32";
        case Scheme::kInt8G128A32: return "int8-g128-a32";
    }
    return "?";
}

Result<Scheme> parse_scheme(const char* name) {
    for (int i = 0; i < kSchemeCount; i++)
        if (std::strcmp(name, scheme_name(static_cast<Scheme>(i))) == 0) return static_cast<Scheme>(i);
    return Error::make(ErrorCode::kInvalidArgument,
                       "unknown quantisation '%s' (f32, int8, int8-g32, int8-g64, int8-g128; with activations per 32 inputs: "
                       "int8-a32, int8-g32-a32, int8-g64-a32, int8-g128-a32)",
                       name);
}

int scheme_group(Scheme s) {
    switch (s) {
        case Scheme::kF32: return -1;
        case Scheme::kInt8: return 0;
        case Scheme::kInt8G32: return 32;
        case Scheme::kInt8G64: return 64;
        case Scheme::kInt8G128: return 128;
        case Scheme::kInt8A32: return 0;
        case Scheme::kInt8G32A32: return 32;
        case Scheme::kInt8G64A32: return 64;
        case Scheme::kInt8G128A32: return 128;
    }
    return -1;
}

int scheme_activation_block(Scheme s) {
    switch (s) {
        case Scheme::kInt8A32:
        case Scheme::kInt8G32A32:
        case Scheme::kInt8G64A32:
        case Scheme::kInt8G128A32: return kernels::kInt8ActBlock;
        default: return 0;
    }
}

Result<Scheme> scheme_for_group(int group, int activation_block) {
    for (int i = 1; i < kSchemeCount; i++)
        if (scheme_group(static_cast<Scheme>(i)) == group && scheme_activation_block(static_cast<Scheme>(i)) == activation_block)
            return static_cast<Scheme>(i);
    if (!kernels::int8_act_block_ok(activation_block))
        return Error::make(ErrorCode::kUnsupported, "int8 activation block of %d (svla has per-row (0) and %d)", activation_block,
                           kernels::kInt8ActBlock);
    return Error::make(ErrorCode::kUnsupported, "int8 group size %d (svla has per-channel (0), 32, 64, 128)", group);
}

Result<Int8Shape> int8_shape(int n, int k, int group) {
    if (n <= 0 || k <= 0) return Error::make(ErrorCode::kInvalidArgument, "int8 matrix shape %d×%d", n, k);
    if (!kernels::int8_group_ok(group)) return scheme_for_group(group).status();
    // |acc| ≤ k · 127² and the vpdpbusd offset 128 · 127 · k must fit int32.
    if (k > 131072) return Error::make(ErrorCode::kUnsupported, "int8 matrix with k = %d inputs (int32 sums need k ≤ 131072)", k);
    Int8Shape s;
    s.n = n;
    s.k = k;
    s.group = group;
    s.k_pad = kernels::int8_k_pad(k, group);
    s.q_bytes = static_cast<size_t>(kernels::int8_n_pad(n)) * s.k_pad;
    s.scale_count = static_cast<size_t>(kernels::int8_n_pad(n)) * kernels::int8_groups(s.k_pad, group);
    return s;
}

namespace {

size_t pack_index(const Int8Shape& s, int j, int k) {
    using namespace kernels;
    return static_cast<size_t>(j / kInt8PanelCols) * s.k_pad * kInt8PanelCols +
           static_cast<size_t>(k / kInt8StepK) * kInt8StepBytes + (j % kInt8PanelCols) * kInt8StepK + k % kInt8StepK;
}

size_t scale_index(const Int8Shape& s, int j, int g) {
    if (s.group == 0) return static_cast<size_t>(j);
    const int groups = s.k_pad / s.group;
    return (static_cast<size_t>(j / kernels::kInt8PanelCols) * groups + g) * kernels::kInt8PanelCols + j % kernels::kInt8PanelCols;
}

Int8Weights view(const Int8Shape& s, const int8_t* q, const float* scale) {
    Int8Weights w;
    w.q = q;
    w.scale = scale;
    w.n = s.n;
    w.k = s.k;
    w.k_pad = s.k_pad;
    w.group = s.group;
    return w;
}

// Groups of channel j as [k0, k1) ranges over the real k (the last may be short).
int real_groups(const Int8Shape& s) { return s.group == 0 ? 1 : (s.k + s.group - 1) / s.group; }

}  // namespace

size_t panel_q_bytes(const Int8Shape& shape) { return static_cast<size_t>(shape.k_pad) * kernels::kInt8PanelCols; }
size_t panel_scale_count(const Int8Shape& shape) {
    return static_cast<size_t>(kernels::kInt8PanelCols) * kernels::int8_groups(shape.k_pad, shape.group);
}

// Within one panel: byte of (channel c, input k) and float of (channel c, group g).
namespace {
size_t in_panel(int c, int k) {
    return static_cast<size_t>(k / kernels::kInt8StepK) * kernels::kInt8StepBytes + c * kernels::kInt8StepK + k % kernels::kInt8StepK;
}
size_t scale_in_panel(const Int8Shape& s, int c, int g) {
    return s.group == 0 ? static_cast<size_t>(c) : static_cast<size_t>(g) * kernels::kInt8PanelCols + c;
}
}  // namespace

Status quantize_panel(const float* rows, int n_rows, const Int8Shape& shape, int row0, int8_t* q_panel, float* scale_panel) {
    std::memset(q_panel, 0, panel_q_bytes(shape));
    std::memset(scale_panel, 0, panel_scale_count(shape) * sizeof(float));
    const int gk = shape.group == 0 ? shape.k : shape.group;
    for (int c = 0; c < n_rows; c++) {
        const float* row = rows + static_cast<size_t>(c) * shape.k;
        for (int g = 0; g < real_groups(shape); g++) {
            const int k0 = g * gk, k1 = k0 + gk < shape.k ? k0 + gk : shape.k;
            float amax = 0.0f;
            for (int k = k0; k < k1; k++) {
                if (!std::isfinite(row[k]))
                    return Error::make(ErrorCode::kCorrupt, "weight [%d][%d] is %f: cannot quantise", row0 + c, k,
                                       static_cast<double>(row[k]));
                amax = std::fmax(amax, std::fabs(row[k]));
            }
            const float inv = amax > 0.0f ? 127.0f / amax : 0.0f;
            scale_panel[scale_in_panel(shape, c, g)] = amax / 127.0f;
            for (int k = k0; k < k1; k++) {
                const float v = std::fmin(std::fmax(row[k] * inv, -127.0f), 127.0f);
                q_panel[in_panel(c, k)] = static_cast<int8_t>(std::nearbyint(v));
            }
        }
    }
    return {};
}

Status quantize_weights(const float* w, const Int8Shape& shape, int8_t* q, float* scale, Int8Weights* out) {
    const int panels = kernels::int8_n_pad(shape.n) / kernels::kInt8PanelCols;
    for (int p = 0; p < panels; p++) {
        const int row0 = p * kernels::kInt8PanelCols;
        const int n_rows = shape.n - row0 < kernels::kInt8PanelCols ? shape.n - row0 : kernels::kInt8PanelCols;
        SVLA_TRY(quantize_panel(w + static_cast<size_t>(row0) * shape.k, n_rows, shape, row0, q + p * panel_q_bytes(shape),
                                scale + p * panel_scale_count(shape)));
    }
    *out = view(shape, q, scale);
    return {};
}

Status pack_int8(const int8_t* values, const float* scales, const Int8Shape& shape, int8_t* q, float* scale, Int8Weights* out) {
    std::memset(q, 0, shape.q_bytes);
    std::memset(scale, 0, shape.scale_count * sizeof(float));
    const int groups = real_groups(shape);
    for (int j = 0; j < shape.n; j++) {
        for (int k = 0; k < shape.k; k++) {
            const int8_t v = values[static_cast<size_t>(j) * shape.k + k];
            if (v == -128)
                return Error::make(ErrorCode::kUnsupported,
                                   "int8 value -128 at [%d][%d]: svla's int8 range is symmetric [-127, 127]", j, k);
            q[pack_index(shape, j, k)] = v;
        }
        for (int g = 0; g < groups; g++) {
            const float s = scales[static_cast<size_t>(j) * groups + g];
            if (!std::isfinite(s)) return Error::make(ErrorCode::kCorrupt, "int8 scale [%d][%d] is not finite", j, g);
            scale[scale_index(shape, j, g)] = s;
        }
    }
    *out = view(shape, q, scale);
    return {};
}

float fp16_to_fp32(uint16_t h) {
    const uint32_t sign = static_cast<uint32_t>(h & 0x8000) << 16;
    const uint32_t exp = (h >> 10) & 0x1F, mant = h & 0x3FF;
    uint32_t bits;
    if (exp == 0) {
        if (mant == 0) {
            bits = sign;
        } else {  // subnormal: normalise
            int e = -1;
            uint32_t m = mant;
            do {
                e++;
                m <<= 1;
            } while ((m & 0x400) == 0);
            bits = sign | static_cast<uint32_t>(127 - 15 - e) << 23 | (m & 0x3FF) << 13;
        }
    } else if (exp == 31) {
        bits = sign | 0x7F800000u | mant << 13;
    } else {
        bits = sign | (exp + 127 - 15) << 23 | mant << 13;
    }
    float f;
    std::memcpy(&f, &bits, sizeof f);
    return f;
}

Status pack_q8_0_panel(const BlockQ8_0* blocks, int n_rows, const Int8Shape& shape, int row0, int8_t* q_panel,
                       float* scale_panel) {
    if (shape.group != 32) return Error::make(ErrorCode::kInvalidArgument, "Q8_0 import needs group 32, not %d", shape.group);
    if (shape.k % 32 != 0) return Error::make(ErrorCode::kCorrupt, "Q8_0 tensor rows of %d values (not a multiple of 32)", shape.k);
    std::memset(q_panel, 0, panel_q_bytes(shape));
    std::memset(scale_panel, 0, panel_scale_count(shape) * sizeof(float));
    const int per_row = shape.k / 32;
    for (int c = 0; c < n_rows; c++)
        for (int b = 0; b < per_row; b++) {
            const BlockQ8_0& blk = blocks[static_cast<size_t>(c) * per_row + b];
            const float d = fp16_to_fp32(blk.d);
            if (!std::isfinite(d))
                return Error::make(ErrorCode::kCorrupt, "Q8_0 block %d of row %d has scale %f", b, row0 + c, static_cast<double>(d));
            scale_panel[scale_in_panel(shape, c, b)] = d;
            for (int i = 0; i < 32; i++) {
                if (blk.qs[i] == -128)
                    return Error::make(ErrorCode::kUnsupported,
                                       "Q8_0 row %d block %d holds -128: svla's int8 range is symmetric [-127, 127] "
                                       "(ggml's own quantiser never writes -128)", row0 + c, b);
                q_panel[in_panel(c, b * 32 + i)] = blk.qs[i];
            }
        }
    return {};
}

Status import_q8_0(const BlockQ8_0* blocks, size_t n_blocks, const Int8Shape& shape, int8_t* q, float* scale, Int8Weights* out) {
    const size_t per_row = static_cast<size_t>(shape.k) / 32;
    if (shape.group == 32 && shape.k % 32 == 0 && n_blocks != per_row * shape.n)
        return Error::make(ErrorCode::kCorrupt, "Q8_0 tensor %d×%d needs %zu blocks, has %zu", shape.n, shape.k,
                           per_row * shape.n, n_blocks);
    const int panels = kernels::int8_n_pad(shape.n) / kernels::kInt8PanelCols;
    for (int p = 0; p < panels; p++) {
        const int row0 = p * kernels::kInt8PanelCols;
        const int n_rows = shape.n - row0 < kernels::kInt8PanelCols ? shape.n - row0 : kernels::kInt8PanelCols;
        SVLA_TRY(pack_q8_0_panel(blocks + static_cast<size_t>(row0) * per_row, n_rows, shape, row0,
                                 q + p * panel_q_bytes(shape), scale + p * panel_scale_count(shape)));
    }
    *out = view(shape, q, scale);
    return {};
}

void dequantize_weights(const Int8Weights& w, float* out) {
    const int gk = w.group == 0 ? w.k_pad : w.group;
    for (int j = 0; j < w.n; j++)
        for (int k = 0; k < w.k; k++)
            out[static_cast<size_t>(j) * w.k + k] =
                kernels::ref::int8_scale_at(w, j, k / gk) * static_cast<float>(kernels::ref::int8_weight_at(w, j, k));
}

namespace {
constexpr size_t align64(size_t v) { return (v + 63) & ~static_cast<size_t>(63); }
}  // namespace

size_t int8_rows_bytes(int max_m, int k) {
    const int k_pad = kernels::int8_rows_k_pad(k);
    return align64(kernels::int8_rows_q_bytes(max_m, k_pad)) + align64(sizeof(float) * max_m * (k_pad / kernels::kInt8ActBlock)) +
           align64(sizeof(int32_t) * kernels::int8_rows_sum_count(max_m, k_pad)) + 64;
}

Result<kernels::Int8Rows> bind_int8_rows(void* memory, size_t bytes, int max_m, int k, int block) {
    if (max_m <= 0 || k <= 0) return Error::make(ErrorCode::kInvalidArgument, "int8 rows %d×%d", max_m, k);
    if (!kernels::int8_act_block_ok(block))
        return Error::make(ErrorCode::kInvalidArgument, "int8 activation block of %d (0: one scale per row, or %d)", block,
                           kernels::kInt8ActBlock);
    if (bytes < int8_rows_bytes(max_m, k))
        return Error::make(ErrorCode::kOutOfMemory, "int8 rows %d×%d need %zu bytes, have %zu", max_m, k,
                           int8_rows_bytes(max_m, k), bytes);
    const int k_pad = kernels::int8_rows_k_pad(k);
    uintptr_t p = align64(reinterpret_cast<uintptr_t>(memory));
    kernels::Int8Rows r;
    r.q = reinterpret_cast<int8_t*>(p);
    p += align64(kernels::int8_rows_q_bytes(max_m, k_pad));
    r.scale = reinterpret_cast<float*>(p);
    p += align64(sizeof(float) * max_m * (k_pad / kernels::kInt8ActBlock));
    r.sum = reinterpret_cast<int32_t*>(p);
    r.m = 0;
    r.k = k;
    r.k_pad = k_pad;
    r.block = block;
    return r;
}

}  // namespace svla::quant
