// svla runtime — what a tensor in a model image is: element type, quantisation scheme, packing,
// shape, and where its bytes are. Also the conversions every consumer needs: half floats and one
// row of any dtype to fp32.
//
// Shapes are written outermost first (PyTorch / NumPy order): a linear weight that maps k inputs to
// n outputs has shape {n, k}, one output channel per row, the last dimension contiguous.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string_view>

#include "kernels/base/status.h"
#include "kernels/int8.h"

namespace svla::runtime {

// Element types. The numbers are the on-disk codes of the model image; never renumber.
enum class DType : uint8_t {
    kF32 = 0,
    kF16 = 1,    // IEEE 754 binary16
    kBF16 = 2,   // bfloat16: the top half of an fp32
    kI8 = 3,     // int8; what a value means is the tensor's QuantScheme
    kQ8_0 = 4,   // ggml's Q8_0: blocks of 32 along the last dimension, each an fp16 scale then 32 int8
    kI32 = 5,
    kCount
};

// How int8 values become real numbers. Scales live in the tensor's auxiliary bytes.
enum class QuantScheme : uint8_t {
    kNone = 0,          // values are what they are (q8_0 carries its own scales inline)
    kPerRowSymmetric = 1,   // value = q · scale[row]; aux = fp32 scale per row (rows = all dims but the last)
    kGroupSymmetric = 2,    // value = q · scale[row][col / group]; aux = fp32 [rows][cols / group_size]
    kCount
};

// How the bytes are arranged. kRowMajor is the plain layout the shape describes; kernel-specific
// layouts (interleaved column panels for VNNI / dotprod GEMM) get their own numbers and a size rule
// in tensor_data_size().
enum class Packing : uint8_t {
    kRowMajor = 0,
    // int8 for the int8 kernels (kernels/int8.h, "panel16x4"): dtype i8, scheme per_row_symmetric
    // (per output channel) or group_symmetric with group 32/64/128 along the input; data =
    // int8_n_pad(rows) · int8_k_pad(cols, group) bytes, aux = the scales in panel order. The last
    // group may be partial (zero-padded), so group_size need not divide cols.
    kInt8Panel16x4 = 1,
    kCount
};

constexpr int kMaxDims = 4;
// The largest dimension svla accepts: kernels take int sizes.
constexpr int64_t kMaxDim = (int64_t(1) << 31) - 1;
// The largest element count of one tensor (2^40: far above any model this runtime targets, far below
// the point where byte counts overflow).
constexpr int64_t kMaxElements = int64_t(1) << 40;
constexpr int kQ8_0BlockSize = 32;
constexpr size_t kQ8_0BlockBytes = 2 + kQ8_0BlockSize;

// ggml's block_q8_0 as a plain struct (its layout is the on-disk layout).
struct BlockQ8_0 {
    uint16_t scale_f16;
    int8_t q[kQ8_0BlockSize];
};
static_assert(sizeof(BlockQ8_0) == kQ8_0BlockBytes, "q8_0 blocks are 34 bytes");

const char* dtype_name(DType t);
const char* scheme_name(QuantScheme s);
const char* packing_name(Packing p);
// Parses "f32", "f16", "bf16", "i8", "q8_0", "i32"; false when unknown.
bool dtype_from_name(std::string_view name, DType* out);

struct TensorShape {
    int n_dims = 0;
    int64_t dims[kMaxDims] = {};

    int64_t elements() const;
    int64_t last() const { return n_dims > 0 ? dims[n_dims - 1] : 0; }
    int64_t rows() const;  // product of all dimensions but the last (1 for a vector)
};

// A tensor's description, without its bytes.
struct TensorSpec {
    DType dtype = DType::kF32;
    QuantScheme scheme = QuantScheme::kNone;
    Packing packing = Packing::kRowMajor;
    uint32_t group_size = 0;  // kGroupSymmetric only
    TensorShape shape;
};

// Checks that a spec is one svla can represent (shape limits, dtype/scheme/packing combinations,
// block and group divisibility); the message names what is wrong, prefixed by `what`.
Status validate_spec(const TensorSpec& spec, const char* what);
// Bytes of the tensor's data and of its auxiliary data (scales), for a spec that validate_spec accepts.
uint64_t tensor_data_size(const TensorSpec& spec);
uint64_t tensor_aux_size(const TensorSpec& spec);

// A tensor as the runtime sees it: spec, name and bytes (inside a mapped model image).
struct TensorView {
    std::string_view name;
    TensorSpec spec;
    const uint8_t* data = nullptr;
    uint64_t size = 0;
    const uint8_t* aux = nullptr;
    uint64_t aux_size = 0;

    int64_t rows() const { return spec.shape.rows(); }
    int64_t cols() const { return spec.shape.last(); }
    const float* f32() const { return reinterpret_cast<const float*>(data); }
};

// The int8 kernels' view of a kInt8Panel16x4 tensor (the caller checked the spec).
kernels::Int8Weights int8_weights(const TensorView& t);

float f16_to_f32(uint16_t h);
uint16_t f32_to_f16(float f);  // round to nearest even
float bf16_to_f32(uint16_t b);
uint16_t f32_to_bf16(float f);  // round to nearest even; NaN stays NaN

// Whether dequantize_rows can read this tensor (row-major f32, f16, bf16, i8 with a scale scheme, q8_0).
bool can_dequantize(const TensorSpec& spec);
// out[r][c] (r < n_rows) = the real values of rows [row0, row0 + n_rows) of a 2-D view of t
// (rows() × cols()). For i8 with QuantScheme::kNone the values are the integers themselves.
void dequantize_rows(const TensorView& t, int64_t row0, int64_t n_rows, float* out);

}  // namespace svla::runtime
