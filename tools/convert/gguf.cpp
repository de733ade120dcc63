#include "tools/convert/gguf.h"

#include <cstring>

namespace svla::tools {

using namespace svla::runtime;

const char* ggml_type_name(uint32_t type) {
    switch (type) {
        case 0: return "F32";
        case 1: return "F16";
        case 2: return "Q4_0";
        case 3: return "Q4_1";
        case 6: return "Q5_0";
        case 7: return "Q5_1";
        case 8: return "Q8_0";
        case 9: return "Q8_1";
        case 10: return "Q2_K";
        case 11: return "Q3_K";
        case 12: return "Q4_K";
        case 13: return "Q5_K";
        case 14: return "Q6_K";
        case 15: return "Q8_K";
        case 24: return "I8";
        case 25: return "I16";
        case 26: return "I32";
        case 27: return "I64";
        case 28: return "F64";
        case 30: return "BF16";
        default: return "an unknown ggml type";
    }
}

namespace {

class Reader {
public:
    Reader(const uint8_t* p, uint64_t n) : p_(p), n_(n) {}
    uint64_t pos() const { return at_; }
    uint64_t left() const { return n_ - at_; }
    bool skip(uint64_t k) {
        if (k > left()) return false;
        at_ += k;
        return true;
    }
    template <class T>
    bool read(T* v) {
        if (sizeof(T) > left()) return false;
        std::memcpy(v, p_ + at_, sizeof(T));
        at_ += sizeof(T);
        return true;
    }
    bool string(std::string_view* s) {
        uint64_t len;
        if (!read(&len) || len > left()) return false;
        *s = std::string_view(reinterpret_cast<const char*>(p_ + at_), static_cast<size_t>(len));
        at_ += len;
        return true;
    }
    const uint8_t* here() const { return p_ + at_; }

private:
    const uint8_t* p_;
    uint64_t n_, at_ = 0;
};

uint64_t scalar_size(GgufType t) {
    switch (t) {
        case GgufType::kU8: case GgufType::kI8: case GgufType::kBool: return 1;
        case GgufType::kU16: case GgufType::kI16: return 2;
        case GgufType::kU32: case GgufType::kI32: case GgufType::kF32: return 4;
        case GgufType::kU64: case GgufType::kI64: case GgufType::kF64: return 8;
        default: return 0;
    }
}

}  // namespace

Result<GgufFile> GgufFile::open(const std::string& path) {
    GgufFile g;
    SVLA_ASSIGN_OR_RETURN(g.file_, MappedFile::open(path));
    if (Status s = g.parse_all(g.file_.data(), g.file_.size()); !s.ok()) return s.error().with_context("%s", path.c_str());
    return g;
}

Result<GgufFile> GgufFile::parse(const uint8_t* data, uint64_t size) {
    GgufFile g;
    SVLA_TRY(g.parse_all(data, size));
    return g;
}

Status GgufFile::parse_all(const uint8_t* data, uint64_t size) {
    Reader r(data, size);
    char magic[4];
    uint64_t n_tensors, n_kv;
    if (!r.read(&magic) || std::memcmp(magic, "GGUF", 4) != 0)
        return Error::make(ErrorCode::kCorrupt, "not a GGUF file (no \"GGUF\" magic)");
    if (!r.read(&version_)) return Error::make(ErrorCode::kCorrupt, "GGUF header cut off");
    if (version_ != 2 && version_ != 3)
        return Error::make(ErrorCode::kUnsupported, "GGUF version %u; svla reads versions 2 and 3", version_);
    if (!r.read(&n_tensors) || !r.read(&n_kv)) return Error::make(ErrorCode::kCorrupt, "GGUF header cut off");
    // Each key/value takes at least 13 bytes and each tensor info at least 24: bounds the counts.
    if (n_kv > r.left() / 13 || n_tensors > r.left() / 24)
        return Error::make(ErrorCode::kCorrupt, "GGUF claims %llu key/values and %llu tensors, more than the file can hold",
                           static_cast<unsigned long long>(n_kv), static_cast<unsigned long long>(n_tensors));
    kvs_.reserve(static_cast<size_t>(n_kv));
    for (uint64_t i = 0; i < n_kv; i++) {
        GgufKv kv;
        uint32_t type;
        if (!r.string(&kv.key) || !r.read(&type))
            return Error::make(ErrorCode::kCorrupt, "GGUF key/value %llu cut off", static_cast<unsigned long long>(i));
        if (type >= uint32_t(GgufType::kCount))
            return Error::make(ErrorCode::kCorrupt, "GGUF key '%.*s' has unknown type %u", static_cast<int>(kv.key.size()),
                               kv.key.data(), type);
        kv.type = GgufType(type);
        const int klen = static_cast<int>(kv.key.size());
        GgufType et = kv.type;
        uint64_t count = 1;
        if (kv.type == GgufType::kArray) {
            uint32_t e;
            if (!r.read(&e) || !r.read(&count))
                return Error::make(ErrorCode::kCorrupt, "GGUF array '%.*s' header cut off", klen, kv.key.data());
            if (e >= uint32_t(GgufType::kCount) || GgufType(e) == GgufType::kArray)
                return Error::make(ErrorCode::kUnsupported, "GGUF array '%.*s' has element type %u", klen, kv.key.data(), e);
            et = GgufType(e);
            kv.element_type = et;
            kv.count = count;
        }
        kv.value = r.here();
        const uint64_t start = r.pos();
        if (et == GgufType::kString) {
            if (count > r.left() / 8)
                return Error::make(ErrorCode::kCorrupt, "GGUF '%.*s': %llu strings cannot fit", klen, kv.key.data(),
                                   static_cast<unsigned long long>(count));
            for (uint64_t k = 0; k < count; k++) {
                std::string_view s;
                if (!r.string(&s)) return Error::make(ErrorCode::kCorrupt, "GGUF '%.*s': string %llu runs past the end", klen,
                                                      kv.key.data(), static_cast<unsigned long long>(k));
            }
        } else {
            const uint64_t es = scalar_size(et);
            if (count > r.left() / es || !r.skip(count * es))
                return Error::make(ErrorCode::kCorrupt, "GGUF '%.*s': value runs past the end", klen, kv.key.data());
        }
        kv.value_size = r.pos() - start;
        kvs_.push_back(kv);
    }
    if (const GgufKv* a = find("general.alignment")) {
        SVLA_ASSIGN_OR_RETURN(uint64_t align, get_uint("general.alignment"));
        (void)a;
        if (align == 0 || align > 4096 || (align & (align - 1)) != 0)
            return Error::make(ErrorCode::kCorrupt, "GGUF general.alignment %llu is not a power of two up to 4096",
                               static_cast<unsigned long long>(align));
        alignment_ = static_cast<uint32_t>(align);
    }
    tensors_.reserve(static_cast<size_t>(n_tensors));
    for (uint64_t i = 0; i < n_tensors; i++) {
        GgufTensor t;
        uint32_t n_dims;
        if (!r.string(&t.name) || !r.read(&n_dims))
            return Error::make(ErrorCode::kCorrupt, "GGUF tensor info %llu cut off", static_cast<unsigned long long>(i));
        const int nlen = static_cast<int>(t.name.size());
        if (n_dims < 1 || n_dims > 4)
            return Error::make(ErrorCode::kUnsupported, "GGUF tensor '%.*s' has %u dimensions", nlen, t.name.data(), n_dims);
        t.n_dims = static_cast<int>(n_dims);
        for (uint32_t d = 0; d < n_dims; d++)
            if (!r.read(&t.ne[d]))
                return Error::make(ErrorCode::kCorrupt, "GGUF tensor '%.*s' info cut off", nlen, t.name.data());
        if (!r.read(&t.ggml_type) || !r.read(&t.offset))
            return Error::make(ErrorCode::kCorrupt, "GGUF tensor '%.*s' info cut off", nlen, t.name.data());
        for (uint32_t d = 0; d < n_dims; d++)
            if (t.ne[d] < 1 || t.ne[d] > static_cast<uint64_t>(kMaxDim))
                return Error::make(ErrorCode::kCorrupt, "GGUF tensor '%.*s' dimension %u is %llu", nlen, t.name.data(), d,
                                   static_cast<unsigned long long>(t.ne[d]));
        tensors_.push_back(t);
    }
    const uint64_t data_start = (r.pos() + alignment_ - 1) / alignment_ * alignment_;
    if (data_start > size) return Error::make(ErrorCode::kCorrupt, "GGUF data section starts past the end of the file");
    const uint64_t data_size = size - data_start;
    for (GgufTensor& t : tensors_) {
        const int nlen = static_cast<int>(t.name.size());
        if (t.offset % alignment_ != 0)
            return Error::make(ErrorCode::kCorrupt, "GGUF tensor '%.*s' offset %llu is not aligned to %u", nlen, t.name.data(),
                               static_cast<unsigned long long>(t.offset), alignment_);
        auto spec = spec_of(t);
        if (!spec.ok()) continue;  // a type svla does not read: sized only if it is ever used (it is refused then)
        t.size = tensor_data_size(*spec);
        if (t.offset > data_size || t.size > data_size - t.offset)
            return Error::make(ErrorCode::kCorrupt, "GGUF tensor '%.*s' (%llu bytes at %llu) runs past the end of the file", nlen,
                               t.name.data(), static_cast<unsigned long long>(t.size), static_cast<unsigned long long>(t.offset));
        t.data = data + data_start + t.offset;
    }
    return {};
}

const GgufKv* GgufFile::find(std::string_view key) const {
    for (const GgufKv& kv : kvs_)
        if (kv.key == key) return &kv;
    return nullptr;
}

const GgufTensor* GgufFile::find_tensor(std::string_view name) const {
    for (const GgufTensor& t : tensors_)
        if (t.name == name) return &t;
    return nullptr;
}

namespace {
Result<const GgufKv*> need(const GgufFile& g, std::string_view key) {
    const GgufKv* kv = g.find(key);
    if (!kv) return Error::make(ErrorCode::kNotFound, "GGUF key '%.*s' is missing", static_cast<int>(key.size()), key.data());
    return kv;
}
template <class T>
T load(const uint8_t* p) {
    T v;
    std::memcpy(&v, p, sizeof v);
    return v;
}
}  // namespace

Result<uint64_t> GgufFile::get_uint(std::string_view key) const {
    SVLA_ASSIGN_OR_RETURN(const GgufKv* kv, need(*this, key));
    int64_t s = 0;
    switch (kv->type) {
        case GgufType::kU8: return uint64_t(load<uint8_t>(kv->value));
        case GgufType::kU16: return uint64_t(load<uint16_t>(kv->value));
        case GgufType::kU32: return uint64_t(load<uint32_t>(kv->value));
        case GgufType::kU64: return load<uint64_t>(kv->value);
        case GgufType::kI8: s = load<int8_t>(kv->value); break;
        case GgufType::kI16: s = load<int16_t>(kv->value); break;
        case GgufType::kI32: s = load<int32_t>(kv->value); break;
        case GgufType::kI64: s = load<int64_t>(kv->value); break;
        default:
            return Error::make(ErrorCode::kCorrupt, "GGUF key '%.*s' is not an integer", static_cast<int>(key.size()), key.data());
    }
    if (s < 0) return Error::make(ErrorCode::kCorrupt, "GGUF key '%.*s' is negative", static_cast<int>(key.size()), key.data());
    return static_cast<uint64_t>(s);
}

Result<double> GgufFile::get_float(std::string_view key) const {
    SVLA_ASSIGN_OR_RETURN(const GgufKv* kv, need(*this, key));
    if (kv->type == GgufType::kF32) return double(load<float>(kv->value));
    if (kv->type == GgufType::kF64) return load<double>(kv->value);
    return Error::make(ErrorCode::kCorrupt, "GGUF key '%.*s' is not a float", static_cast<int>(key.size()), key.data());
}

Result<std::string_view> GgufFile::get_string(std::string_view key) const {
    SVLA_ASSIGN_OR_RETURN(const GgufKv* kv, need(*this, key));
    if (kv->type != GgufType::kString)
        return Error::make(ErrorCode::kCorrupt, "GGUF key '%.*s' is not a string", static_cast<int>(key.size()), key.data());
    return std::string_view(reinterpret_cast<const char*>(kv->value + 8), kv->value_size - 8);
}

Result<std::vector<std::string_view>> GgufFile::get_string_array(std::string_view key) const {
    SVLA_ASSIGN_OR_RETURN(const GgufKv* kv, need(*this, key));
    if (kv->type != GgufType::kArray || kv->element_type != GgufType::kString)
        return Error::make(ErrorCode::kCorrupt, "GGUF key '%.*s' is not an array of strings", static_cast<int>(key.size()), key.data());
    std::vector<std::string_view> out;
    out.reserve(static_cast<size_t>(kv->count));
    const uint8_t* p = kv->value;
    for (uint64_t i = 0; i < kv->count; i++) {
        const uint64_t len = load<uint64_t>(p);
        out.emplace_back(reinterpret_cast<const char*>(p + 8), static_cast<size_t>(len));
        p += 8 + len;
    }
    return out;
}

Result<std::vector<float>> GgufFile::get_f32_array(std::string_view key) const {
    SVLA_ASSIGN_OR_RETURN(const GgufKv* kv, need(*this, key));
    if (kv->type != GgufType::kArray || kv->element_type != GgufType::kF32)
        return Error::make(ErrorCode::kCorrupt, "GGUF key '%.*s' is not an array of f32", static_cast<int>(key.size()), key.data());
    std::vector<float> out(static_cast<size_t>(kv->count));
    if (!out.empty()) std::memcpy(out.data(), kv->value, out.size() * 4);
    return out;
}

Result<std::vector<int32_t>> GgufFile::get_i32_array(std::string_view key) const {
    SVLA_ASSIGN_OR_RETURN(const GgufKv* kv, need(*this, key));
    if (kv->type != GgufType::kArray || kv->element_type != GgufType::kI32)
        return Error::make(ErrorCode::kCorrupt, "GGUF key '%.*s' is not an array of i32", static_cast<int>(key.size()), key.data());
    std::vector<int32_t> out(static_cast<size_t>(kv->count));
    if (!out.empty()) std::memcpy(out.data(), kv->value, out.size() * 4);
    return out;
}

Result<TensorSpec> GgufFile::spec_of(const GgufTensor& t) const {
    TensorSpec s;
    switch (t.ggml_type) {
        case uint32_t(GgmlType::kF32): s.dtype = DType::kF32; break;
        case uint32_t(GgmlType::kF16): s.dtype = DType::kF16; break;
        case uint32_t(GgmlType::kBF16): s.dtype = DType::kBF16; break;
        case uint32_t(GgmlType::kQ8_0): s.dtype = DType::kQ8_0; break;
        default:
            return Error::make(ErrorCode::kUnsupported, "GGUF tensor '%.*s' is %s; svla reads F32, F16, BF16 and Q8_0",
                               static_cast<int>(t.name.size()), t.name.data(), ggml_type_name(t.ggml_type));
    }
    s.shape.n_dims = t.n_dims;
    for (int d = 0; d < t.n_dims; d++) s.shape.dims[d] = static_cast<int64_t>(t.ne[t.n_dims - 1 - d]);
    char what[300];
    std::snprintf(what, sizeof what, "GGUF tensor '%.*s'", static_cast<int>(t.name.size()), t.name.data());
    SVLA_TRY(validate_spec(s, what));
    return s;
}

}  // namespace svla::tools
