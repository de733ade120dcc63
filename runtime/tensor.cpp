// Tensor specs, sizes and conversions to fp32.
#include "runtime/tensor.h"

#include <cstring>

#include "kernels/ref/int8_ref.h"

namespace svla::runtime {

const char* dtype_name(DType t) {
    switch (t) {
        case DType::kF32: return "f32";
        case DType::kF16: return "f16";
        case DType::kBF16: return "bf16";
        case DType::kI8: return "i8";
        case DType::kQ8_0: return "q8_0";
        case DType::kI32: return "i32";
        case DType::kCount: break;
    }
    return "?";
}

const char* scheme_name(QuantScheme s) {
    switch (s) {
        case QuantScheme::kNone: return "none";
        case QuantScheme::kPerRowSymmetric: return "per_row_symmetric";
        case QuantScheme::kGroupSymmetric: return "group_symmetric";
        case QuantScheme::kCount: break;
    }
    return "?";
}

const char* packing_name(Packing p) {
    switch (p) {
        case Packing::kRowMajor: return "row_major";
        case Packing::kInt8Panel16x4: return "int8_panel16x4";
        case Packing::kCount: break;
    }
    return "?";
}

bool dtype_from_name(std::string_view name, DType* out) {
    for (int i = 0; i < int(DType::kCount); i++)
        if (name == dtype_name(DType(i))) {
            *out = DType(i);
            return true;
        }
    return false;
}

int64_t TensorShape::elements() const {
    int64_t n = 1;
    for (int i = 0; i < n_dims; i++) n *= dims[i];
    return n;
}

int64_t TensorShape::rows() const {
    int64_t n = 1;
    for (int i = 0; i + 1 < n_dims; i++) n *= dims[i];
    return n;
}

namespace {
size_t element_bytes(DType t) {
    switch (t) {
        case DType::kF32: case DType::kI32: return 4;
        case DType::kF16: case DType::kBF16: return 2;
        case DType::kI8: return 1;
        default: return 0;
    }
}
}  // namespace

namespace {
// --- kInt8Panel16x4 (the int8 kernels' packing) ---------------------------------------------------
int packed_group(const TensorSpec& s) { return s.scheme == QuantScheme::kGroupSymmetric ? static_cast<int>(s.group_size) : 0; }

Status validate_int8_packed(const TensorSpec& s, const char* what) {
    if (s.dtype != DType::kI8 || s.shape.n_dims != 2)
        return Error::make(ErrorCode::kCorrupt, "%s: packing int8_panel16x4 needs a 2-D i8 tensor, not %d-D %s", what,
                           s.shape.n_dims, dtype_name(s.dtype));
    if (s.scheme == QuantScheme::kPerRowSymmetric) {
        if (s.group_size != 0) return Error::make(ErrorCode::kCorrupt, "%s: group size %u given for per-row scales", what, s.group_size);
    } else if (s.scheme == QuantScheme::kGroupSymmetric) {
        if (!kernels::int8_group_ok(static_cast<int>(s.group_size)) || s.group_size == 0)
            return Error::make(ErrorCode::kUnsupported, "%s: int8 group size %u (32, 64 or 128)", what, s.group_size);
    } else {
        return Error::make(ErrorCode::kCorrupt, "%s: packing int8_panel16x4 needs scales (scheme %s)", what, scheme_name(s.scheme));
    }
    if (s.shape.dims[1] > 131072)
        return Error::make(ErrorCode::kUnsupported, "%s: %lld inputs per channel (int8 sums need at most 131072)", what,
                           static_cast<long long>(s.shape.dims[1]));
    return {};
}
}  // namespace

kernels::Int8Weights int8_weights(const TensorView& t) {
    kernels::Int8Weights w;
    w.q = reinterpret_cast<const int8_t*>(t.data);
    w.scale = reinterpret_cast<const float*>(t.aux);
    w.n = static_cast<int32_t>(t.spec.shape.dims[0]);
    w.k = static_cast<int32_t>(t.spec.shape.dims[1]);
    w.group = packed_group(t.spec);
    w.k_pad = kernels::int8_k_pad(w.k, w.group);
    return w;
}

Status validate_spec(const TensorSpec& s, const char* what) {
    if (uint8_t(s.dtype) >= uint8_t(DType::kCount))
        return Error::make(ErrorCode::kUnsupported, "%s: unknown dtype code %u", what, unsigned(s.dtype));
    if (uint8_t(s.scheme) >= uint8_t(QuantScheme::kCount))
        return Error::make(ErrorCode::kUnsupported, "%s: unknown quantisation scheme code %u", what, unsigned(s.scheme));
    if (uint8_t(s.packing) >= uint8_t(Packing::kCount))
        return Error::make(ErrorCode::kUnsupported, "%s: unknown packing code %u", what, unsigned(s.packing));
    if (s.shape.n_dims < 1 || s.shape.n_dims > kMaxDims)
        return Error::make(ErrorCode::kCorrupt, "%s: %d dimensions (1 to %d allowed)", what, s.shape.n_dims, kMaxDims);
    int64_t elements = 1;
    for (int i = 0; i < s.shape.n_dims; i++) {
        const int64_t d = s.shape.dims[i];
        if (d < 1 || d > kMaxDim)
            return Error::make(ErrorCode::kCorrupt, "%s: dimension %d is %lld (1 to %lld allowed)", what, i,
                               static_cast<long long>(d), static_cast<long long>(kMaxDim));
        elements *= d;  // cannot overflow: checked against kMaxElements after each step
        if (elements > kMaxElements)
            return Error::make(ErrorCode::kCorrupt, "%s: more than 2^40 elements", what);
    }
    for (int i = s.shape.n_dims; i < kMaxDims; i++)
        if (s.shape.dims[i] != 0)
            return Error::make(ErrorCode::kCorrupt, "%s: unused dimension %d is %lld, not 0", what, i,
                               static_cast<long long>(s.shape.dims[i]));
    if (s.packing == Packing::kInt8Panel16x4) return validate_int8_packed(s, what);
    const bool int8 = s.dtype == DType::kI8;
    if (s.scheme != QuantScheme::kNone && !int8)
        return Error::make(ErrorCode::kCorrupt, "%s: scheme %s needs dtype i8, not %s", what, scheme_name(s.scheme),
                           dtype_name(s.dtype));
    if (s.scheme == QuantScheme::kGroupSymmetric) {
        if (s.group_size == 0 || s.shape.last() % s.group_size != 0)
            return Error::make(ErrorCode::kCorrupt, "%s: group size %u does not divide the last dimension %lld", what,
                               s.group_size, static_cast<long long>(s.shape.last()));
    } else if (s.group_size != 0) {
        return Error::make(ErrorCode::kCorrupt, "%s: group size %u given for scheme %s", what, s.group_size,
                           scheme_name(s.scheme));
    }
    if (s.dtype == DType::kQ8_0 && s.shape.last() % kQ8_0BlockSize != 0)
        return Error::make(ErrorCode::kCorrupt, "%s: q8_0 needs the last dimension (%lld) to be a multiple of 32", what,
                           static_cast<long long>(s.shape.last()));
    return {};
}

uint64_t tensor_data_size(const TensorSpec& s) {
    if (s.packing == Packing::kInt8Panel16x4)
        return static_cast<uint64_t>(kernels::int8_n_pad(static_cast<int>(s.shape.dims[0]))) *
               kernels::int8_k_pad(static_cast<int>(s.shape.dims[1]), packed_group(s));
    const uint64_t n = static_cast<uint64_t>(s.shape.elements());
    if (s.dtype == DType::kQ8_0) return n / kQ8_0BlockSize * kQ8_0BlockBytes;
    return n * element_bytes(s.dtype);
}

uint64_t tensor_aux_size(const TensorSpec& s) {
    if (s.packing == Packing::kInt8Panel16x4) {
        const int g = packed_group(s);
        return static_cast<uint64_t>(kernels::int8_n_pad(static_cast<int>(s.shape.dims[0]))) *
               kernels::int8_groups(kernels::int8_k_pad(static_cast<int>(s.shape.dims[1]), g), g) * sizeof(float);
    }
    const uint64_t rows = static_cast<uint64_t>(s.shape.rows());
    switch (s.scheme) {
        case QuantScheme::kPerRowSymmetric: return rows * sizeof(float);
        case QuantScheme::kGroupSymmetric:
            return rows * (static_cast<uint64_t>(s.shape.last()) / s.group_size) * sizeof(float);
        default: return 0;
    }
}

float f16_to_f32(uint16_t h) {
    const uint32_t sign = uint32_t(h & 0x8000) << 16;
    uint32_t exponent = (h >> 10) & 0x1f;
    uint32_t mantissa = h & 0x3ff;
    uint32_t bits;
    if (exponent == 0x1f) {
        bits = sign | 0x7f800000u | (mantissa << 13);  // inf / NaN
    } else if (exponent != 0) {
        bits = sign | ((exponent + 112) << 23) | (mantissa << 13);
    } else if (mantissa == 0) {
        bits = sign;
    } else {
        // Subnormal: normalise the mantissa.
        exponent = 113;
        while (!(mantissa & 0x400)) {
            mantissa <<= 1;
            exponent--;
        }
        bits = sign | (exponent << 23) | ((mantissa & 0x3ff) << 13);
    }
    float f;
    std::memcpy(&f, &bits, 4);
    return f;
}

uint16_t f32_to_f16(float f) {
    uint32_t x;
    std::memcpy(&x, &f, 4);
    const uint16_t sign = uint16_t((x >> 16) & 0x8000);
    const uint32_t abs = x & 0x7fffffffu;
    if (abs >= 0x7f800000u) return uint16_t(sign | 0x7c00 | (abs > 0x7f800000u ? 0x200 : 0));
    if (abs >= 0x477ff000u) return uint16_t(sign | 0x7c00);  // rounds to ≥ 65520: overflow to inf
    if (abs < 0x38800000u) {
        // Result is subnormal (or zero): shift the mantissa with its implicit bit, round to nearest even.
        if (abs < 0x33000000u) return sign;  // below half the smallest subnormal
        const uint32_t e = abs >> 23;
        const uint32_t m = (abs & 0x7fffff) | 0x800000;
        const int shift = int(126 - e);  // 14 .. 24
        uint32_t r = m >> shift;
        const uint32_t rem = m & ((1u << shift) - 1), half = 1u << (shift - 1);
        if (rem > half || (rem == half && (r & 1))) r++;
        return uint16_t(sign | r);
    }
    uint32_t r = abs - 0x38000000u;  // rebias exponent 127 → 15
    r = (r + 0xfff + ((r >> 13) & 1)) >> 13;
    return uint16_t(sign | r);
}

float bf16_to_f32(uint16_t b) {
    const uint32_t bits = uint32_t(b) << 16;
    float f;
    std::memcpy(&f, &bits, 4);
    return f;
}

uint16_t f32_to_bf16(float f) {
    uint32_t x;
    std::memcpy(&x, &f, 4);
    if ((x & 0x7fffffffu) > 0x7f800000u) return uint16_t((x >> 16) | 0x40);  // quiet NaN
    return uint16_t((x + 0x7fff + ((x >> 16) & 1)) >> 16);
}

bool can_dequantize(const TensorSpec& s) {
    if (s.packing == Packing::kInt8Panel16x4) return true;
    if (s.packing != Packing::kRowMajor) return false;
    switch (s.dtype) {
        case DType::kF32: case DType::kF16: case DType::kBF16: case DType::kQ8_0: case DType::kI8: return true;
        default: return false;
    }
}

void dequantize_rows(const TensorView& t, int64_t row0, int64_t n_rows, float* out) {
    const int64_t cols = t.cols();
    if (t.spec.packing == Packing::kInt8Panel16x4) {  // an embedding row of a packed int8 table, say
        const kernels::Int8Weights w = int8_weights(t);
        const int gk = w.group == 0 ? w.k_pad : w.group;
        for (int64_t r = 0; r < n_rows; r++) {
            const int j = static_cast<int>(row0 + r);
            for (int k = 0; k < w.k; k++)
                out[r * cols + k] = kernels::ref::int8_scale_at(w, j, k / gk) * static_cast<float>(kernels::ref::int8_weight_at(w, j, k));
        }
        return;
    }
    const int64_t n = n_rows * cols;
    const int64_t first = row0 * cols;
    switch (t.spec.dtype) {
        case DType::kF32:
            std::memcpy(out, t.data + first * 4, static_cast<size_t>(n) * 4);
            return;
        case DType::kF16:
        case DType::kBF16: {
            const bool f16 = t.spec.dtype == DType::kF16;
            const uint8_t* p = t.data + first * 2;
            for (int64_t i = 0; i < n; i++) {
                uint16_t h;
                std::memcpy(&h, p + 2 * i, 2);
                out[i] = f16 ? f16_to_f32(h) : bf16_to_f32(h);
            }
            return;
        }
        case DType::kQ8_0: {
            const uint8_t* p = t.data + first / kQ8_0BlockSize * kQ8_0BlockBytes;
            for (int64_t b = 0; b < n / kQ8_0BlockSize; b++) {
                BlockQ8_0 block;
                std::memcpy(&block, p + b * kQ8_0BlockBytes, sizeof block);
                const float d = f16_to_f32(block.scale_f16);
                for (int i = 0; i < kQ8_0BlockSize; i++) out[b * kQ8_0BlockSize + i] = float(block.q[i]) * d;
            }
            return;
        }
        case DType::kI8: {
            const int8_t* q = reinterpret_cast<const int8_t*>(t.data) + first;
            const int64_t groups = t.spec.scheme == QuantScheme::kGroupSymmetric ? cols / t.spec.group_size : 1;
            const int64_t group = cols / groups;
            for (int64_t r = 0; r < n_rows; r++) {
                for (int64_t g = 0; g < groups; g++) {
                    float scale = 1.0f;
                    if (t.spec.scheme != QuantScheme::kNone)
                        std::memcpy(&scale, t.aux + ((row0 + r) * groups + g) * 4, 4);
                    for (int64_t c = g * group; c < (g + 1) * group; c++)
                        out[r * cols + c] = float(q[r * cols + c]) * scale;
                }
            }
            return;
        }
        default:
            return;  // callers check can_dequantize first
    }
}

}  // namespace svla::runtime
