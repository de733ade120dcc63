#include "tools/convert/safetensors.h"

#include <dirent.h>

#include <algorithm>
#include <cstring>
#include <set>

#include "tools/cli/files.h"

namespace svla::tools {

using nlohmann::json;
using namespace svla::runtime;

namespace {
struct DtypeName { StDtype t; const char* name; size_t size; };
constexpr DtypeName kDtypes[] = {
    {StDtype::kBool, "BOOL", 1}, {StDtype::kU8, "U8", 1},      {StDtype::kI8, "I8", 1},     {StDtype::kI16, "I16", 2},
    {StDtype::kU16, "U16", 2},   {StDtype::kF16, "F16", 2},    {StDtype::kBF16, "BF16", 2}, {StDtype::kI32, "I32", 4},
    {StDtype::kU32, "U32", 4},   {StDtype::kF32, "F32", 4},    {StDtype::kF64, "F64", 8},   {StDtype::kI64, "I64", 8},
    {StDtype::kU64, "U64", 8},   {StDtype::kF8E5M2, "F8_E5M2", 1}, {StDtype::kF8E4M3, "F8_E4M3", 1},
};
constexpr uint64_t kMaxHeader = 100u << 20;  // the safetensors reference implementation's limit
}  // namespace

const char* st_dtype_name(StDtype t) {
    for (const DtypeName& d : kDtypes)
        if (d.t == t) return d.name;
    return "?";
}
size_t st_dtype_size(StDtype t) {
    for (const DtypeName& d : kDtypes)
        if (d.t == t) return d.size;
    return 0;
}

int64_t SafeTensor::elements() const {
    int64_t n = 1;
    for (int64_t d : shape) n *= d;
    return n;
}

Result<SafetensorsFile> SafetensorsFile::open(const std::string& path) {
    SafetensorsFile f;
    SVLA_ASSIGN_OR_RETURN(f.file_, MappedFile::open(path));
    if (Status s = f.parse_all(f.file_.data(), f.file_.size()); !s.ok()) return s.error().with_context("%s", path.c_str());
    return f;
}

Result<SafetensorsFile> SafetensorsFile::parse(const uint8_t* data, uint64_t size) {
    SafetensorsFile f;
    SVLA_TRY(f.parse_all(data, size));
    return f;
}

Status SafetensorsFile::parse_all(const uint8_t* data, uint64_t size) {
    if (size < 8) return Error::make(ErrorCode::kCorrupt, "safetensors: %llu bytes, no header length", static_cast<unsigned long long>(size));
    uint64_t n;
    std::memcpy(&n, data, 8);
    if (n > kMaxHeader || n > size - 8)
        return Error::make(ErrorCode::kCorrupt, "safetensors: header of %llu bytes does not fit in the %llu-byte file",
                           static_cast<unsigned long long>(n), static_cast<unsigned long long>(size));
    const char* text = reinterpret_cast<const char*>(data + 8);
    const json header = json::parse(text, text + n, nullptr, /*allow_exceptions=*/false);
    if (header.is_discarded() || !header.is_object()) return Error::make(ErrorCode::kCorrupt, "safetensors: header is not a JSON object");
    const uint8_t* buffer = data + 8 + n;
    const uint64_t buffer_size = size - 8 - n;
    for (auto it = header.begin(); it != header.end(); ++it) {
        const std::string& name = it.key();
        const json& e = it.value();
        if (name == "__metadata__") {
            if (!e.is_object()) return Error::make(ErrorCode::kCorrupt, "safetensors: __metadata__ is not an object");
            for (auto m = e.begin(); m != e.end(); ++m)
                if (m.value().is_string()) metadata_[m.key()] = m.value().get<std::string>();
            continue;
        }
        const char* nm = name.c_str();
        if (!e.is_object()) return Error::make(ErrorCode::kCorrupt, "safetensors: entry '%.100s' is not an object", nm);
        const auto dt = e.find("dtype"), sh = e.find("shape"), off = e.find("data_offsets");
        if (dt == e.end() || !dt->is_string() || sh == e.end() || !sh->is_array() || off == e.end() || !off->is_array() ||
            off->size() != 2)
            return Error::make(ErrorCode::kCorrupt, "safetensors: '%.100s' needs dtype, shape and data_offsets [begin, end]", nm);
        SafeTensor t;
        t.name = name;
        const std::string dts = dt->get<std::string>();
        bool known = false;
        for (const DtypeName& d : kDtypes)
            if (dts == d.name) {
                t.dtype = d.t;
                known = true;
            }
        if (!known) return Error::make(ErrorCode::kUnsupported, "safetensors: '%.100s' has unknown dtype '%.20s'", nm, dts.c_str());
        uint64_t elements = 1;
        for (const json& d : *sh) {
            if (!d.is_number_unsigned() || d.get<uint64_t>() > static_cast<uint64_t>(kMaxDim))
                return Error::make(ErrorCode::kCorrupt, "safetensors: '%.100s' has a dimension that is not an integer in 0..2^31", nm);
            const uint64_t v = d.get<uint64_t>();
            t.shape.push_back(static_cast<int64_t>(v));
            elements *= v;
            if (elements > static_cast<uint64_t>(kMaxElements))
                return Error::make(ErrorCode::kCorrupt, "safetensors: '%.100s' has more than 2^40 elements", nm);
        }
        if (!(*off)[0].is_number_unsigned() || !(*off)[1].is_number_unsigned())
            return Error::make(ErrorCode::kCorrupt, "safetensors: '%.100s' data_offsets are not unsigned integers", nm);
        const uint64_t begin = (*off)[0].get<uint64_t>(), end = (*off)[1].get<uint64_t>();
        if (begin > end || end > buffer_size)
            return Error::make(ErrorCode::kCorrupt, "safetensors: '%.100s' data [%llu, %llu) is outside the %llu-byte data", nm,
                               static_cast<unsigned long long>(begin), static_cast<unsigned long long>(end),
                               static_cast<unsigned long long>(buffer_size));
        if (end - begin != elements * st_dtype_size(t.dtype))
            return Error::make(ErrorCode::kCorrupt, "safetensors: '%.100s' holds %llu bytes; %llu %s elements take %llu", nm,
                               static_cast<unsigned long long>(end - begin), static_cast<unsigned long long>(elements), dts.c_str(),
                               static_cast<unsigned long long>(elements * st_dtype_size(t.dtype)));
        t.data = buffer + begin;
        t.size = end - begin;
        tensors_.push_back(std::move(t));
    }
    // No two tensors share bytes (the format packs them without overlap).
    std::vector<const SafeTensor*> by_offset;
    for (const SafeTensor& t : tensors_) by_offset.push_back(&t);
    std::sort(by_offset.begin(), by_offset.end(), [](const SafeTensor* a, const SafeTensor* b) { return a->data < b->data; });
    for (size_t i = 1; i < by_offset.size(); i++)
        if (by_offset[i - 1]->data + by_offset[i - 1]->size > by_offset[i]->data && by_offset[i]->size > 0)
            return Error::make(ErrorCode::kCorrupt, "safetensors: '%.100s' overlaps '%.100s'", by_offset[i - 1]->name.c_str(),
                               by_offset[i]->name.c_str());
    return {};
}

const SafeTensor* SafetensorsFile::find(const std::string& name) const {
    for (const SafeTensor& t : tensors_)
        if (t.name == name) return &t;
    return nullptr;
}

Result<TensorSpec> spec_of(const SafeTensor& t) {
    TensorSpec s;
    switch (t.dtype) {
        case StDtype::kF32: s.dtype = DType::kF32; break;
        case StDtype::kF16: s.dtype = DType::kF16; break;
        case StDtype::kBF16: s.dtype = DType::kBF16; break;
        case StDtype::kI8: s.dtype = DType::kI8; break;
        case StDtype::kI32: s.dtype = DType::kI32; break;
        default:
            return Error::make(ErrorCode::kUnsupported, "tensor '%.100s' is %s; svla takes F32, F16, BF16, I8 and I32", t.name.c_str(),
                               st_dtype_name(t.dtype));
    }
    if (t.shape.empty() || t.shape.size() > static_cast<size_t>(kMaxDims))
        return Error::make(ErrorCode::kUnsupported, "tensor '%.100s' has %zu dimensions; a model image takes 1 to %d", t.name.c_str(),
                           t.shape.size(), kMaxDims);
    s.shape.n_dims = static_cast<int>(t.shape.size());
    for (size_t i = 0; i < t.shape.size(); i++) s.shape.dims[i] = t.shape[i];
    char what[160];
    std::snprintf(what, sizeof what, "tensor '%.100s'", t.name.c_str());
    SVLA_TRY(validate_spec(s, what));
    return s;
}

Result<HfCheckpoint> HfCheckpoint::open(const std::string& dir) {
    HfCheckpoint c;
    c.dir_ = dir;
    SVLA_ASSIGN_OR_RETURN(std::string config_text, cli::read_file(dir + "/config.json"));
    c.config_ = std::make_unique<json>(json::parse(config_text, nullptr, false));
    if (c.config_->is_discarded() || !c.config_->is_object())
        return Error::make(ErrorCode::kCorrupt, "%s/config.json is not a JSON object", dir.c_str());
    // Which files: the index's weight map, else model.safetensors, else every *.safetensors.
    std::vector<std::string> files;
    auto index_text = cli::read_file(dir + "/model.safetensors.index.json");
    if (index_text.ok()) {
        const json index = json::parse(*index_text, nullptr, false);
        const auto wm = index.is_object() ? index.find("weight_map") : index.end();
        if (index.is_discarded() || wm == index.end() || !wm->is_object())
            return Error::make(ErrorCode::kCorrupt, "%s/model.safetensors.index.json has no weight_map object", dir.c_str());
        std::set<std::string> unique;
        for (auto it = wm->begin(); it != wm->end(); ++it) {
            if (!it.value().is_string()) return Error::make(ErrorCode::kCorrupt, "weight_map entry '%.100s' is not a file name", it.key().c_str());
            const std::string f = it.value().get<std::string>();
            if (f.find('/') != std::string::npos)
                return Error::make(ErrorCode::kCorrupt, "weight_map names a file outside the folder: '%.100s'", f.c_str());
            unique.insert(f);
        }
        files.assign(unique.begin(), unique.end());
    } else if (auto single = MappedFile::open(dir + "/model.safetensors"); single.ok()) {
        files.push_back("model.safetensors");
    } else {
        DIR* d = opendir(dir.c_str());
        if (!d) return Error::make(ErrorCode::kNotFound, "cannot read the folder %s", dir.c_str());
        while (dirent* e = readdir(d)) {
            const std::string n = e->d_name;
            if (n.size() > 12 && n.compare(n.size() - 12, 12, ".safetensors") == 0) files.push_back(n);
        }
        closedir(d);
        std::sort(files.begin(), files.end());
    }
    if (files.empty()) return Error::make(ErrorCode::kNotFound, "%s holds no .safetensors file", dir.c_str());
    std::set<std::string> seen;
    for (const std::string& f : files) {
        SVLA_ASSIGN_OR_RETURN(SafetensorsFile shard, SafetensorsFile::open(dir + "/" + f));
        for (const SafeTensor& t : shard.tensors())
            if (!seen.insert(t.name).second)
                return Error::make(ErrorCode::kCorrupt, "tensor '%.100s' appears in more than one shard", t.name.c_str());
        c.shards_.push_back(std::make_unique<SafetensorsFile>(std::move(shard)));
    }
    return c;
}

std::vector<const SafeTensor*> HfCheckpoint::tensors() const {
    std::vector<const SafeTensor*> out;
    for (const auto& s : shards_)
        for (const SafeTensor& t : s->tensors()) out.push_back(&t);
    return out;
}

const SafeTensor* HfCheckpoint::find(const std::string& name) const {
    for (const auto& s : shards_)
        if (const SafeTensor* t = s->find(name)) return t;
    return nullptr;
}

}  // namespace svla::tools
