// svla tools — a reader of safetensors files and Hugging Face checkpoint folders.
//
// safetensors: u64 header length N (little-endian), N bytes of JSON
//   {"name": {"dtype": "BF16", "shape": [4096, 4096], "data_offsets": [begin, end]}, ...,
//    "__metadata__": {"k": "v"}}
// then the data; offsets are relative to the end of the header. The reader checks every entry
// (known dtype, shape, offsets inside the data, size = elements × dtype size, no overlaps) and maps
// the file, so tensors are read where they lie.
//
// A checkpoint folder is config.json plus model.safetensors, or shards listed in
// model.safetensors.index.json ("weight_map": name → file), or else every *.safetensors file in it.
// Tensors of any rank are read; svla's model image takes up to 4 dimensions (spec_of says so).
#pragma once

#include <cstdint>
#include <map>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "kernels/base/status.h"
#include "runtime/tensor.h"
#include "tools/convert/mapped_file.h"

namespace svla::tools {

enum class StDtype { kBool, kU8, kI8, kI16, kU16, kF16, kBF16, kI32, kU32, kF32, kF64, kI64, kU64, kF8E5M2, kF8E4M3 };
const char* st_dtype_name(StDtype t);
size_t st_dtype_size(StDtype t);

struct SafeTensor {
    std::string name;
    StDtype dtype = StDtype::kF32;
    std::vector<int64_t> shape;  // outermost first, as PyTorch
    const uint8_t* data = nullptr;
    uint64_t size = 0;
    int64_t elements() const;
};

class SafetensorsFile {
public:
    static Result<SafetensorsFile> open(const std::string& path);
    // Parses bytes that outlive the object (the fuzz target uses this).
    static Result<SafetensorsFile> parse(const uint8_t* data, uint64_t size);

    const std::vector<SafeTensor>& tensors() const { return tensors_; }
    const SafeTensor* find(const std::string& name) const;
    const std::map<std::string, std::string>& metadata() const { return metadata_; }
    const std::string& path() const { return file_.path(); }

private:
    Status parse_all(const uint8_t* data, uint64_t size);
    MappedFile file_;
    std::vector<SafeTensor> tensors_;
    std::map<std::string, std::string> metadata_;
};

// svla's spec for a safetensors tensor: F32, F16, BF16, I8 and I32, 1 to 4 dimensions.
Result<runtime::TensorSpec> spec_of(const SafeTensor& t);

class HfCheckpoint {
public:
    static Result<HfCheckpoint> open(const std::string& dir);

    const nlohmann::json& config() const { return *config_; }
    const std::string& dir() const { return dir_; }
    // Every tensor of every shard, in file then header order.
    std::vector<const SafeTensor*> tensors() const;
    const SafeTensor* find(const std::string& name) const;

private:
    std::string dir_;
    std::unique_ptr<nlohmann::json> config_;
    std::vector<std::unique_ptr<SafetensorsFile>> shards_;
};

}  // namespace svla::tools
