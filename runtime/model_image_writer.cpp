// The model image writer. The layout is computed first (every table entry and data offset is known
// before a byte of data is produced), then the data is streamed region by region while its SHA-256
// is taken, and the header is written last.
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <algorithm>

#include "runtime/model_image.h"
#include "runtime/sha256.h"

namespace svla::runtime {
namespace {

uint64_t align_up(uint64_t v, uint64_t a) { return (v + a - 1) / a * a; }

template <class T>
void put(std::vector<uint8_t>& out, T v) {
    const size_t at = out.size();
    out.resize(at + sizeof v);
    std::memcpy(out.data() + at, &v, sizeof v);
}

void put_name(std::vector<uint8_t>& out, std::string_view s) {
    put<uint16_t>(out, static_cast<uint16_t>(s.size()));
    out.insert(out.end(), s.begin(), s.end());
}

void put_string(std::vector<uint8_t>& out, std::string_view s) {
    put<uint32_t>(out, static_cast<uint32_t>(s.size()));
    out.insert(out.end(), s.begin(), s.end());
}

std::vector<uint8_t> scalar(MetaType t, const void* v, size_t n) {
    std::vector<uint8_t> out{uint8_t(t)};
    out.insert(out.end(), static_cast<const uint8_t*>(v), static_cast<const uint8_t*>(v) + n);
    return out;
}

}  // namespace

// Where the bytes go: a file (the header is rewritten at the end) or memory.
class ModelImageWriter::Sink {
public:
    virtual ~Sink() = default;
    virtual Status append(const void* p, size_t n) = 0;
    virtual Status rewrite_header(const uint8_t* header) = 0;
};

namespace {

class FileSink : public ModelImageWriter::Sink {
public:
    explicit FileSink(const std::string& path) : path_(path) {}
    ~FileSink() override {
        if (f_) std::fclose(f_);
    }
    Status open() {
        f_ = std::fopen(path_.c_str(), "wb");
        if (!f_) return Error::make(ErrorCode::kIo, "cannot create %s: %s", path_.c_str(), std::strerror(errno));
        return {};
    }
    Status append(const void* p, size_t n) override {
        if (n && std::fwrite(p, 1, n, f_) != n)
            return Error::make(ErrorCode::kIo, "writing %s failed: %s", path_.c_str(), std::strerror(errno));
        return {};
    }
    Status rewrite_header(const uint8_t* header) override {
        if (std::fseek(f_, 0, SEEK_SET) != 0 || std::fwrite(header, 1, kImageHeaderSize, f_) != kImageHeaderSize)
            return Error::make(ErrorCode::kIo, "writing the header of %s failed: %s", path_.c_str(), std::strerror(errno));
        return {};
    }
    Status close() {
        const int rc = std::fclose(f_);
        f_ = nullptr;
        if (rc != 0) return Error::make(ErrorCode::kIo, "closing %s failed: %s", path_.c_str(), std::strerror(errno));
        return {};
    }

private:
    std::string path_;
    FILE* f_ = nullptr;
};

class MemorySink : public ModelImageWriter::Sink {
public:
    Status append(const void* p, size_t n) override {
        bytes.insert(bytes.end(), static_cast<const uint8_t*>(p), static_cast<const uint8_t*>(p) + n);
        return {};
    }
    Status rewrite_header(const uint8_t* header) override {
        std::memcpy(bytes.data(), header, kImageHeaderSize);
        return {};
    }
    std::vector<uint8_t> bytes;
};

}  // namespace

void ModelImageWriter::set_meta(std::string key, std::vector<uint8_t> encoded) {
    for (Meta& m : meta_)
        if (m.key == key) {
            m.encoded = std::move(encoded);
            return;
        }
    meta_.push_back({std::move(key), std::move(encoded)});
}

void ModelImageWriter::set_i32(std::string key, int32_t v) { set_meta(std::move(key), scalar(MetaType::kI32, &v, 4)); }
void ModelImageWriter::set_i64(std::string key, int64_t v) { set_meta(std::move(key), scalar(MetaType::kI64, &v, 8)); }
void ModelImageWriter::set_u32(std::string key, uint32_t v) { set_meta(std::move(key), scalar(MetaType::kU32, &v, 4)); }
void ModelImageWriter::set_u64(std::string key, uint64_t v) { set_meta(std::move(key), scalar(MetaType::kU64, &v, 8)); }
void ModelImageWriter::set_f32(std::string key, float v) { set_meta(std::move(key), scalar(MetaType::kF32, &v, 4)); }
void ModelImageWriter::set_f64(std::string key, double v) { set_meta(std::move(key), scalar(MetaType::kF64, &v, 8)); }
void ModelImageWriter::set_bool(std::string key, bool v) {
    const uint8_t b = v ? 1 : 0;
    set_meta(std::move(key), scalar(MetaType::kBool, &b, 1));
}
void ModelImageWriter::set_string(std::string key, std::string_view v) {
    std::vector<uint8_t> e{uint8_t(MetaType::kString)};
    put_string(e, v);
    set_meta(std::move(key), std::move(e));
}
void ModelImageWriter::set_i32_array(std::string key, const std::vector<int32_t>& v) {
    std::vector<uint8_t> e{uint8_t(MetaType::kArray), uint8_t(MetaType::kI32)};
    put<uint64_t>(e, v.size());
    for (int32_t x : v) put(e, x);
    set_meta(std::move(key), std::move(e));
}
void ModelImageWriter::set_f32_array(std::string key, const std::vector<float>& v) {
    std::vector<uint8_t> e{uint8_t(MetaType::kArray), uint8_t(MetaType::kF32)};
    put<uint64_t>(e, v.size());
    for (float x : v) put(e, x);
    set_meta(std::move(key), std::move(e));
}
void ModelImageWriter::set_string_array(std::string key, const std::vector<std::string>& v) {
    std::vector<uint8_t> e{uint8_t(MetaType::kArray), uint8_t(MetaType::kString)};
    put<uint64_t>(e, v.size());
    for (const std::string& s : v) put_string(e, s);
    set_meta(std::move(key), std::move(e));
}

Status ModelImageWriter::add_blob(std::string name, const void* data, uint64_t size) {
    if (!valid_object_name(name))
        return Error::make(ErrorCode::kInvalidArgument, "blob name '%.64s' is not 1..255 printable ASCII characters", name.c_str());
    for (const Blob& b : blobs_)
        if (b.name == name) return Error::make(ErrorCode::kInvalidArgument, "blob '%s' is added twice", name.c_str());
    const uint8_t* p = static_cast<const uint8_t*>(data);
    blobs_.push_back({std::move(name), std::vector<uint8_t>(p, p + size)});
    return {};
}

bool ModelImageWriter::has_tensor(std::string_view name) const {
    for (const Tensor& t : tensors_)
        if (t.name == name) return true;
    return false;
}

Status ModelImageWriter::add_tensor(std::string name, const TensorSpec& spec, Fill fill_data, Fill fill_aux) {
    if (!valid_object_name(name))
        return Error::make(ErrorCode::kInvalidArgument, "tensor name '%.64s' is not 1..255 printable ASCII characters", name.c_str());
    if (has_tensor(name)) return Error::make(ErrorCode::kInvalidArgument, "tensor '%s' is added twice", name.c_str());
    char what[300];
    std::snprintf(what, sizeof what, "tensor '%s'", name.c_str());
    SVLA_TRY(validate_spec(spec, what));
    if (!fill_data) return Error::make(ErrorCode::kInvalidArgument, "%s: no data", what);
    if ((tensor_aux_size(spec) != 0) != static_cast<bool>(fill_aux))
        return Error::make(ErrorCode::kInvalidArgument, "%s: scheme %s %s auxiliary data", what, scheme_name(spec.scheme),
                           tensor_aux_size(spec) ? "needs" : "takes no");
    tensors_.push_back({std::move(name), spec, std::move(fill_data), std::move(fill_aux)});
    return {};
}

Status ModelImageWriter::add_tensor_copy(std::string name, const TensorSpec& spec, const void* data, uint64_t size,
                                         const void* aux, uint64_t aux_size) {
    char what[300];
    std::snprintf(what, sizeof what, "tensor '%s'", name.c_str());
    SVLA_TRY(validate_spec(spec, what));
    if (size != tensor_data_size(spec))
        return Error::make(ErrorCode::kInvalidArgument, "%s: %llu data bytes given, its spec takes %llu", what,
                           static_cast<unsigned long long>(size), static_cast<unsigned long long>(tensor_data_size(spec)));
    if (aux_size != tensor_aux_size(spec))
        return Error::make(ErrorCode::kInvalidArgument, "%s: %llu auxiliary bytes given, its spec takes %llu", what,
                           static_cast<unsigned long long>(aux_size), static_cast<unsigned long long>(tensor_aux_size(spec)));
    auto copy = [](const void* p, uint64_t n) {
        auto bytes = std::make_shared<std::vector<uint8_t>>(static_cast<const uint8_t*>(p), static_cast<const uint8_t*>(p) + n);
        return [bytes](uint8_t* dst, uint64_t) -> Status {
            std::memcpy(dst, bytes->data(), bytes->size());
            return {};
        };
    };
    return add_tensor(std::move(name), spec, copy(data, size), aux_size ? Fill(copy(aux, aux_size)) : Fill());
}

Status ModelImageWriter::add_f32(std::string name, std::initializer_list<int64_t> shape, const float* values) {
    TensorSpec spec;
    spec.dtype = DType::kF32;
    for (int64_t d : shape) {
        if (spec.shape.n_dims == kMaxDims)
            return Error::make(ErrorCode::kInvalidArgument, "tensor '%s': more than %d dimensions", name.c_str(), kMaxDims);
        spec.shape.dims[spec.shape.n_dims++] = d;
    }
    char what[300];
    std::snprintf(what, sizeof what, "tensor '%s'", name.c_str());
    SVLA_TRY(validate_spec(spec, what));
    return add_tensor_copy(std::move(name), spec, values, tensor_data_size(spec));
}

Status ModelImageWriter::write_to(Sink& sink) const {
    for (const Meta& m : meta_)
        if (!valid_meta_key(m.key))
            return Error::make(ErrorCode::kInvalidArgument, "metadata key '%.64s' is not 1..255 characters of [a-z0-9_.]",
                               m.key.c_str());
    // Index: metadata sorted by key (so equal inputs give equal files), then the tables.
    std::vector<const Meta*> sorted;
    for (const Meta& m : meta_) sorted.push_back(&m);
    std::sort(sorted.begin(), sorted.end(), [](const Meta* a, const Meta* b) { return a->key < b->key; });
    std::vector<uint8_t> metadata, blob_table, tensor_table;
    for (const Meta* m : sorted) {
        put_name(metadata, m->key);
        metadata.insert(metadata.end(), m->encoded.begin(), m->encoded.end());
    }
    // Data layout: blobs, then each tensor's data and auxiliary data, each at a multiple of 64.
    struct Placed { uint64_t offset, size; };
    uint64_t cursor = 0;
    auto place = [&](uint64_t size) {
        const uint64_t at = align_up(cursor, kImageAlignment);
        cursor = at + size;
        return Placed{at, size};
    };
    std::vector<Placed> blob_at, data_at, aux_at;
    for (const Blob& b : blobs_) {
        blob_at.push_back(place(b.bytes.size()));
        put_name(blob_table, b.name);
        put<uint64_t>(blob_table, blob_at.back().offset);
        put<uint64_t>(blob_table, blob_at.back().size);
    }
    for (const Tensor& t : tensors_) {
        data_at.push_back(place(tensor_data_size(t.spec)));
        const uint64_t aux_size = tensor_aux_size(t.spec);
        aux_at.push_back(aux_size ? place(aux_size) : Placed{0, 0});
        put_name(tensor_table, t.name);
        put<uint8_t>(tensor_table, uint8_t(t.spec.dtype));
        put<uint8_t>(tensor_table, uint8_t(t.spec.scheme));
        put<uint8_t>(tensor_table, uint8_t(t.spec.packing));
        put<uint8_t>(tensor_table, uint8_t(t.spec.shape.n_dims));
        put<uint32_t>(tensor_table, t.spec.group_size);
        for (int d = 0; d < kMaxDims; d++) put<uint64_t>(tensor_table, static_cast<uint64_t>(t.spec.shape.dims[d]));
        put<uint64_t>(tensor_table, data_at.back().offset);
        put<uint64_t>(tensor_table, data_at.back().size);
        put<uint64_t>(tensor_table, aux_at.back().offset);
        put<uint64_t>(tensor_table, aux_at.back().size);
    }
    const uint64_t data_size = cursor;

    std::vector<uint8_t> index;
    index.insert(index.end(), metadata.begin(), metadata.end());
    index.insert(index.end(), blob_table.begin(), blob_table.end());
    index.insert(index.end(), tensor_table.begin(), tensor_table.end());
    const uint64_t data_offset = align_up(kImageHeaderSize + index.size(), kImageAlignment);
    index.resize(data_offset - kImageHeaderSize, 0);

    uint8_t header[kImageHeaderSize] = {};
    auto set = [&](size_t at, auto v) { std::memcpy(header + at, &v, sizeof v); };
    std::memcpy(header, kImageMagic, sizeof kImageMagic);
    set(8, kImageVersion);
    set(12, kImageHeaderSize);
    set(16, uint64_t(data_offset + data_size));
    set(24, uint64_t(kImageHeaderSize));
    set(32, uint64_t(metadata.size()));
    set(40, uint32_t(meta_.size()));
    set(44, uint32_t(blobs_.size()));
    set(48, uint64_t(kImageHeaderSize + metadata.size()));
    set(56, uint64_t(blob_table.size()));
    set(64, uint32_t(tensors_.size()));
    set(68, uint32_t(0));
    set(72, uint64_t(kImageHeaderSize + metadata.size() + blob_table.size()));
    set(80, uint64_t(tensor_table.size()));
    set(88, uint64_t(data_offset));
    set(96, uint64_t(data_size));
    Sha256::digest(index.data(), index.size(), header + 104);

    SVLA_TRY(sink.append(header, kImageHeaderSize));  // rewritten with the data checksum at the end
    SVLA_TRY(sink.append(index.data(), index.size()));
    Sha256 data_hash;
    uint64_t written = 0;
    std::vector<uint8_t> buffer;
    static const uint8_t kZeros[kImageAlignment] = {};
    auto emit = [&](Placed at, const uint8_t* bytes) -> Status {
        const uint64_t pad = at.offset - written;
        data_hash.update(kZeros, pad);
        SVLA_TRY(sink.append(kZeros, pad));
        data_hash.update(bytes, at.size);
        SVLA_TRY(sink.append(bytes, at.size));
        written = at.offset + at.size;
        return {};
    };
    auto emit_fill = [&](Placed at, const Fill& fill, const std::string& name, const char* part) -> Status {
        buffer.assign(at.size, 0);
        if (Status s = fill(buffer.data(), at.size); !s.ok()) return s.error().with_context("tensor '%s' %s", name.c_str(), part);
        return emit(at, buffer.data());
    };
    for (size_t i = 0; i < blobs_.size(); i++) SVLA_TRY(emit(blob_at[i], blobs_[i].bytes.data()));
    for (size_t i = 0; i < tensors_.size(); i++) {
        SVLA_TRY(emit_fill(data_at[i], tensors_[i].fill_data, tensors_[i].name, "data"));
        if (aux_at[i].size) SVLA_TRY(emit_fill(aux_at[i], tensors_[i].fill_aux, tensors_[i].name, "auxiliary data"));
    }
    data_hash.finish(header + 136);
    return sink.rewrite_header(header);
}

Status ModelImageWriter::write(const std::string& path) const {
    const std::string tmp = path + ".tmp";
    FileSink sink(tmp);
    SVLA_TRY(sink.open());
    Status s = write_to(sink);
    if (s.ok()) s = sink.close();
    if (s.ok() && std::rename(tmp.c_str(), path.c_str()) != 0)
        s = Error::make(ErrorCode::kIo, "cannot rename %s to %s: %s", tmp.c_str(), path.c_str(), std::strerror(errno));
    if (!s.ok()) std::remove(tmp.c_str());
    return s;
}

Result<std::vector<uint8_t>> ModelImageWriter::write_to_memory() const {
    MemorySink sink;
    SVLA_TRY(write_to(sink));
    return std::move(sink.bytes);
}

}  // namespace svla::runtime
