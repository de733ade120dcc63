// svla tools — a reader of GGUF files (ggml's model format, versions 2 and 3): metadata key/values
// and the tensor table, with every count, length, offset and size checked against the file.
//
// Layout: "GGUF", u32 version, u64 tensor_count, u64 kv_count; kv_count × (string key, u32 type,
// value); tensor_count × (string name, u32 n_dims, u64 ne[n_dims], u32 ggml_type, u64 offset);
// padding to general.alignment (default 32); tensor data. Strings are u64 length + bytes. ne[0] is
// the contiguous dimension, so svla's shape (outermost first) is ne reversed.
#pragma once

#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "kernels/base/status.h"
#include "runtime/tensor.h"
#include "tools/convert/mapped_file.h"

namespace svla::tools {

enum class GgufType : uint32_t {
    kU8 = 0, kI8 = 1, kU16 = 2, kI16 = 3, kU32 = 4, kI32 = 5, kF32 = 6, kBool = 7, kString = 8, kArray = 9,
    kU64 = 10, kI64 = 11, kF64 = 12, kCount
};

// ggml tensor types svla knows by name (the numbers are ggml's).
enum class GgmlType : uint32_t { kF32 = 0, kF16 = 1, kQ4_0 = 2, kQ4_1 = 3, kQ8_0 = 8, kBF16 = 30 };
const char* ggml_type_name(uint32_t type);

struct GgufKv {
    std::string_view key;
    GgufType type;
    GgufType element_type = GgufType::kU8;  // arrays
    uint64_t count = 1;                     // arrays
    const uint8_t* value = nullptr;         // scalar bytes, string bytes, or the array's first element
    uint64_t value_size = 0;
};

struct GgufTensor {
    std::string_view name;
    uint32_t ggml_type = 0;
    int n_dims = 0;
    uint64_t ne[4] = {1, 1, 1, 1};
    uint64_t offset = 0;           // from the start of the data section
    const uint8_t* data = nullptr;
    uint64_t size = 0;             // 0 for ggml types svla cannot size (it refuses them anyway)
};

class GgufFile {
public:
    static Result<GgufFile> open(const std::string& path);
    // Parses bytes that outlive the object (the fuzz target uses this).
    static Result<GgufFile> parse(const uint8_t* data, uint64_t size);

    uint32_t version() const { return version_; }
    uint32_t alignment() const { return alignment_; }
    const std::vector<GgufKv>& kvs() const { return kvs_; }
    const std::vector<GgufTensor>& tensors() const { return tensors_; }
    const GgufKv* find(std::string_view key) const;
    const GgufTensor* find_tensor(std::string_view name) const;

    // Typed reads; integers of any width and signedness are accepted when the value fits.
    Result<uint64_t> get_uint(std::string_view key) const;
    Result<double> get_float(std::string_view key) const;  // f32 or f64
    Result<std::string_view> get_string(std::string_view key) const;
    Result<std::vector<std::string_view>> get_string_array(std::string_view key) const;
    Result<std::vector<float>> get_f32_array(std::string_view key) const;
    Result<std::vector<int32_t>> get_i32_array(std::string_view key) const;

    // svla's spec for a tensor of a type svla represents (F32, F16, BF16, Q8_0), else an error.
    Result<runtime::TensorSpec> spec_of(const GgufTensor& t) const;

private:
    Status parse_all(const uint8_t* data, uint64_t size);
    MappedFile file_;
    uint32_t version_ = 0, alignment_ = 32;
    std::vector<GgufKv> kvs_;
    std::vector<GgufTensor> tensors_;
};

}  // namespace svla::tools
