// svla runtime — the model image (.svm): one self-contained, mmap-able file per model.
//
//   header (192 bytes) | metadata | blob table | tensor table | zero padding to 64 | data
//
// All numbers are little-endian. Metadata is typed key → value; blobs are named raw bytes (tokenizer
// files); tensors are named, typed, shaped views into the data section, each 64-byte aligned. The
// header holds a SHA-256 of the index (metadata and tables) and of the data. The exact byte layout,
// every check the loader makes and the metadata keys are in docs/model-image.md.
//
// ModelImage::open maps a file and validates all of it before any of it is used; a corrupt file
// gives one clear error naming the field, object and value at fault. ModelImageWriter builds a file
// from metadata, blobs and tensors whose bytes are produced while writing, so a converter never
// holds a whole model in memory.
#pragma once

#include <cstddef>
#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include "kernels/base/status.h"
#include "runtime/tensor.h"

namespace svla::runtime {

// ---------------------------------------------------------------------------------------------------
// The on-disk constants (see docs/model-image.md).

inline constexpr char kImageMagic[8] = {'S', 'V', 'L', 'A', 'I', 'M', 'G', '\0'};
inline constexpr uint32_t kImageVersion = 1;
inline constexpr uint32_t kImageHeaderSize = 192;
inline constexpr uint32_t kImageAlignment = 64;
inline constexpr size_t kMaxNameLength = 255;   // tensor, blob and metadata key names
inline constexpr uint32_t kMaxTableEntries = 1u << 20;

// Metadata value types (on-disk codes).
enum class MetaType : uint8_t {
    kI32 = 0, kI64 = 1, kU32 = 2, kU64 = 3, kF32 = 4, kF64 = 5, kBool = 6, kString = 7,
    kArray = 8,  // of one scalar or string type; no nested arrays
    kCount
};
const char* meta_type_name(MetaType t);

// One metadata entry, pointing into the image. Scalars are read through the typed getters of
// ModelImage; arrays through element accessors.
struct MetaEntry {
    std::string_view key;
    MetaType type = MetaType::kI32;
    MetaType element_type = MetaType::kI32;  // kArray only
    uint64_t count = 1;                      // elements of an array; 1 for a scalar
    const uint8_t* payload = nullptr;        // scalar bytes, string bytes, or array elements
    uint64_t payload_size = 0;

    // Array element i (the caller checks i < count and the element type).
    int32_t i32_at(uint64_t i) const;
    float f32_at(uint64_t i) const;
    // String arrays: the elements in order (allocates; for start-up).
    std::vector<std::string_view> strings() const;
};

struct BlobView {
    std::string_view name;
    const uint8_t* data = nullptr;
    uint64_t size = 0;
};

// Where the image's bytes live once opened.
enum class Residency {
    // mmap of the file: no copy, pages shared with the page cache, 4 KiB pages.
    kMapped,
    // One read into anonymous memory advised for transparent huge pages (2 MiB), then read-only.
    // Costs the file's size in RAM and a read at start-up; decode streams the weights about twice
    // as fast on machines where 4 KiB TLB misses are expensive (measured in docs/kernels.md §8).
    // Falls back to 4 KiB pages where the kernel gives no huge pages; the data is the same.
    kHugePages,
};

struct OpenOptions {
    // Verify both SHA-256 sums (the index and the data). Off only for fuzzing and for tools that
    // want to show a damaged file's tables.
    bool verify_checksums = true;
    Residency residency = Residency::kMapped;
};

// "mapped" / "huge-pages" (command lines and configs).
Result<Residency> parse_residency(std::string_view name);

class ModelImage {
public:
    // Maps the file read-only and validates it.
    static Result<ModelImage> open(const std::string& path, const OpenOptions& options = {});
    // Validates an image in memory; the bytes must outlive the ModelImage (nothing is copied).
    static Result<ModelImage> from_memory(const uint8_t* data, size_t size, const OpenOptions& options = {});

    ModelImage(ModelImage&&) noexcept;
    ModelImage& operator=(ModelImage&&) noexcept;
    ~ModelImage();

    uint64_t file_size() const { return size_; }
    const uint8_t* bytes() const { return base_; }
    uint64_t data_offset() const { return data_offset_; }
    uint64_t data_size() const { return data_size_; }
    const uint8_t* index_sha256() const { return index_sha256_; }
    const uint8_t* data_sha256() const { return data_sha256_; }
    // Wall time the SHA-256 verification took at open (0 when it was not asked for): start-up
    // budgets and svla-inspect report it beside the bytes hashed.
    double verify_seconds() const { return verify_seconds_; }

    // Metadata.
    const std::vector<MetaEntry>& metadata() const { return metadata_; }
    const MetaEntry* find_meta(std::string_view key) const;
    bool has(std::string_view key) const { return find_meta(key) != nullptr; }
    // Strict getters: the entry must exist and have exactly this type.
    Result<int32_t> get_i32(std::string_view key) const;
    Result<int64_t> get_i64(std::string_view key) const;
    Result<uint32_t> get_u32(std::string_view key) const;
    Result<uint64_t> get_u64(std::string_view key) const;
    Result<float> get_f32(std::string_view key) const;
    Result<double> get_f64(std::string_view key) const;
    Result<bool> get_bool(std::string_view key) const;
    Result<std::string_view> get_string(std::string_view key) const;
    // An array entry of the given element type.
    Result<const MetaEntry*> get_array(std::string_view key, MetaType element_type) const;

    // Blobs.
    const std::vector<BlobView>& blobs() const { return blobs_; }
    Result<BlobView> blob(std::string_view name) const;

    // Tensors, in table order.
    const std::vector<TensorView>& tensors() const { return tensors_; }
    const TensorView* find_tensor(std::string_view name) const;
    Result<const TensorView*> tensor(std::string_view name) const;
    // Total bytes of tensor data and auxiliary data (the weights' share of memory).
    uint64_t tensor_bytes() const;

private:
    ModelImage() = default;
    Status parse(const OpenOptions& options);
    Status parse_header();
    Status parse_metadata();
    Status parse_blobs();
    Status parse_tensors();
    Status check_regions();
    Status check_checksums();

    const uint8_t* base_ = nullptr;
    uint64_t size_ = 0;
    bool mapped_ = false;
    uint64_t map_size_ = 0;  // bytes of the mapping (>= size_: huge-page copies are rounded up)

    uint64_t metadata_offset_ = 0, metadata_size_ = 0;
    uint32_t metadata_count_ = 0, blob_count_ = 0, tensor_count_ = 0;
    uint64_t blob_table_offset_ = 0, blob_table_size_ = 0;
    uint64_t tensor_table_offset_ = 0, tensor_table_size_ = 0;
    uint64_t data_offset_ = 0, data_size_ = 0;
    uint8_t index_sha256_[32] = {};
    uint8_t data_sha256_[32] = {};
    double verify_seconds_ = 0;

    std::vector<MetaEntry> metadata_;   // sorted by key for lookup
    std::vector<BlobView> blobs_;
    std::vector<TensorView> tensors_;
    std::vector<uint32_t> tensor_by_name_;  // indices into tensors_, sorted by name
};

// ---------------------------------------------------------------------------------------------------
// Writing.

class ModelImageWriter {
public:
    class Sink;  // where write() puts the bytes (a file or memory)

    // Produces exactly `size` bytes into dst while the image is written.
    using Fill = std::function<Status(uint8_t* dst, uint64_t size)>;

    // Metadata. Setting a key twice replaces its value. Keys: 1..255 characters of [a-z0-9_.].
    void set_i32(std::string key, int32_t v);
    void set_i64(std::string key, int64_t v);
    void set_u32(std::string key, uint32_t v);
    void set_u64(std::string key, uint64_t v);
    void set_f32(std::string key, float v);
    void set_f64(std::string key, double v);
    void set_bool(std::string key, bool v);
    void set_string(std::string key, std::string_view v);
    void set_i32_array(std::string key, const std::vector<int32_t>& v);
    void set_f32_array(std::string key, const std::vector<float>& v);
    void set_string_array(std::string key, const std::vector<std::string>& v);

    // A named blob (copied now).
    Status add_blob(std::string name, const void* data, uint64_t size);
    // A tensor whose data (tensor_data_size(spec) bytes) and auxiliary data (tensor_aux_size(spec)
    // bytes; fill_aux is required exactly when that is non-zero) are produced while writing.
    Status add_tensor(std::string name, const TensorSpec& spec, Fill fill_data, Fill fill_aux = {});
    // The same with bytes that are copied now (small tensors, tests).
    Status add_tensor_copy(std::string name, const TensorSpec& spec, const void* data, uint64_t size,
                           const void* aux = nullptr, uint64_t aux_size = 0);
    // An fp32 tensor from values (copied now).
    Status add_f32(std::string name, std::initializer_list<int64_t> shape, const float* values);

    bool has_tensor(std::string_view name) const;
    size_t tensor_count() const { return tensors_.size(); }

    // Writes the image to path (via path + ".tmp", renamed when complete).
    Status write(const std::string& path) const;
    // The image as bytes (for tests and fuzz seeds).
    Result<std::vector<uint8_t>> write_to_memory() const;

private:
    struct Meta {
        std::string key;
        std::vector<uint8_t> encoded;  // type code onwards, exactly as on disk
    };
    struct Blob {
        std::string name;
        std::vector<uint8_t> bytes;
    };
    struct Tensor {
        std::string name;
        TensorSpec spec;
        Fill fill_data, fill_aux;
    };
    void set_meta(std::string key, std::vector<uint8_t> encoded);
    Status write_to(Sink& sink) const;

    std::vector<Meta> meta_;
    std::vector<Blob> blobs_;
    std::vector<Tensor> tensors_;
};

// Whether s is a valid tensor / blob name (1..255 printable ASCII, no spaces) or metadata key.
bool valid_object_name(std::string_view s);
bool valid_meta_key(std::string_view s);

}  // namespace svla::runtime
