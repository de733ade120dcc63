// The model image loader: map, then check every field before trusting any. The checks run in file
// order (header, metadata, blob table, tensor table, the regions in the data section, checksums)
// and the first failure is returned with the object and value at fault.
#include "runtime/model_image.h"

#include <fcntl.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cstring>

#include "runtime/sha256.h"

namespace svla::runtime {

const char* meta_type_name(MetaType t) {
    switch (t) {
        case MetaType::kI32: return "i32";
        case MetaType::kI64: return "i64";
        case MetaType::kU32: return "u32";
        case MetaType::kU64: return "u64";
        case MetaType::kF32: return "f32";
        case MetaType::kF64: return "f64";
        case MetaType::kBool: return "bool";
        case MetaType::kString: return "string";
        case MetaType::kArray: return "array";
        case MetaType::kCount: break;
    }
    return "?";
}

bool valid_object_name(std::string_view s) {
    if (s.empty() || s.size() > kMaxNameLength) return false;
    for (unsigned char c : s)
        if (c <= 0x20 || c >= 0x7f) return false;
    return true;
}

bool valid_meta_key(std::string_view s) {
    if (s.empty() || s.size() > kMaxNameLength) return false;
    for (char c : s)
        if (!((c >= 'a' && c <= 'z') || (c >= '0' && c <= '9') || c == '_' || c == '.')) return false;
    return true;
}

namespace {

// Little-endian reads at any alignment.
template <class T>
T load(const uint8_t* p) {
    T v;
    std::memcpy(&v, p, sizeof v);
    return v;
}

uint64_t align_up(uint64_t v, uint64_t a) { return (v + a - 1) / a * a; }

// Size of one scalar of a metadata type; 0 for strings and arrays.
uint64_t scalar_size(MetaType t) {
    switch (t) {
        case MetaType::kI32: case MetaType::kU32: case MetaType::kF32: return 4;
        case MetaType::kI64: case MetaType::kU64: case MetaType::kF64: return 8;
        case MetaType::kBool: return 1;
        default: return 0;
    }
}

bool valid_utf8(const uint8_t* s, uint64_t n) {
    uint64_t i = 0;
    while (i < n) {
        const uint8_t c = s[i];
        int extra;
        uint32_t cp;
        if (c < 0x80) { i++; continue; }
        if (c >= 0xc2 && c <= 0xdf) { extra = 1; cp = c & 0x1f; }
        else if (c >= 0xe0 && c <= 0xef) { extra = 2; cp = c & 0x0f; }
        else if (c >= 0xf0 && c <= 0xf4) { extra = 3; cp = c & 0x07; }
        else return false;
        if (n - i <= static_cast<uint64_t>(extra)) return false;
        for (int k = 1; k <= extra; k++) {
            if ((s[i + k] & 0xc0) != 0x80) return false;
            cp = cp << 6 | (s[i + k] & 0x3f);
        }
        if ((extra == 2 && cp < 0x800) || (extra == 3 && (cp < 0x10000 || cp > 0x10ffff)) ||
            (cp >= 0xd800 && cp <= 0xdfff))
            return false;
        i += extra + 1;
    }
    return true;
}

// Bounds-checked reading of one table section. Every read reports failure instead of reading past
// the end; the caller turns that into an error naming the entry.
class Cursor {
public:
    Cursor(const uint8_t* base, uint64_t begin, uint64_t size) : base_(base), end_(begin + size), pos_(begin) {}
    uint64_t pos() const { return pos_; }
    uint64_t remaining() const { return end_ - pos_; }
    bool take(uint64_t n, const uint8_t** out) {
        if (n > remaining()) return false;
        *out = base_ + pos_;
        pos_ += n;
        return true;
    }
    template <class T>
    bool read(T* v) {
        const uint8_t* p;
        if (!take(sizeof(T), &p)) return false;
        *v = load<T>(p);
        return true;
    }
    // u16 length then that many bytes.
    bool read_name(std::string_view* s) {
        uint16_t len;
        const uint8_t* p;
        if (!read(&len) || !take(len, &p)) return false;
        *s = std::string_view(reinterpret_cast<const char*>(p), len);
        return true;
    }

private:
    const uint8_t* base_;
    uint64_t end_, pos_;
};

// A piece of the data section, for the overlap check.
struct Region {
    uint64_t offset, size;
    const char* kind;
    std::string_view owner;
};

}  // namespace

int32_t MetaEntry::i32_at(uint64_t i) const { return load<int32_t>(payload + 4 * i); }
float MetaEntry::f32_at(uint64_t i) const { return load<float>(payload + 4 * i); }

std::vector<std::string_view> MetaEntry::strings() const {
    std::vector<std::string_view> out;
    out.reserve(static_cast<size_t>(count));
    const uint8_t* p = payload;
    for (uint64_t i = 0; i < count; i++) {
        const uint32_t len = load<uint32_t>(p);
        out.emplace_back(reinterpret_cast<const char*>(p + 4), len);
        p += 4 + len;
    }
    return out;
}

// ---------------------------------------------------------------------------------------------------
// Opening.

ModelImage::ModelImage(ModelImage&& o) noexcept { *this = std::move(o); }

ModelImage& ModelImage::operator=(ModelImage&& o) noexcept {
    if (this == &o) return *this;
    if (mapped_ && base_) munmap(const_cast<uint8_t*>(base_), map_size_);
    base_ = o.base_;
    size_ = o.size_;
    mapped_ = o.mapped_;
    map_size_ = o.map_size_;
    metadata_offset_ = o.metadata_offset_; metadata_size_ = o.metadata_size_;
    metadata_count_ = o.metadata_count_; blob_count_ = o.blob_count_; tensor_count_ = o.tensor_count_;
    blob_table_offset_ = o.blob_table_offset_; blob_table_size_ = o.blob_table_size_;
    tensor_table_offset_ = o.tensor_table_offset_; tensor_table_size_ = o.tensor_table_size_;
    data_offset_ = o.data_offset_; data_size_ = o.data_size_;
    std::memcpy(index_sha256_, o.index_sha256_, 32);
    std::memcpy(data_sha256_, o.data_sha256_, 32);
    verify_seconds_ = o.verify_seconds_;
    metadata_ = std::move(o.metadata_);
    blobs_ = std::move(o.blobs_);
    tensors_ = std::move(o.tensors_);
    tensor_by_name_ = std::move(o.tensor_by_name_);
    o.base_ = nullptr;
    o.mapped_ = false;
    return *this;
}

ModelImage::~ModelImage() {
    if (mapped_ && base_) munmap(const_cast<uint8_t*>(base_), map_size_);
}

Result<Residency> parse_residency(std::string_view name) {
    if (name == "mapped") return Residency::kMapped;
    if (name == "huge-pages") return Residency::kHugePages;
    return Error::make(ErrorCode::kInvalidArgument, "model residency '%.*s': mapped or huge-pages", static_cast<int>(name.size()),
                       name.data());
}

namespace {

// The whole file read into anonymous memory advised for transparent huge pages, made read-only.
Result<void*> read_into_huge_pages(int fd, const std::string& path, size_t size, size_t* map_size) {
    constexpr size_t kHugePage = size_t{2} << 20;
    *map_size = (size + kHugePage - 1) / kHugePage * kHugePage;
    // One huge page more than needed, so the start can be aligned to 2 MiB.
    const size_t reserve = *map_size + kHugePage;
    void* raw = mmap(nullptr, reserve, PROT_READ | PROT_WRITE, MAP_PRIVATE | MAP_ANONYMOUS | MAP_NORESERVE, -1, 0);
    if (raw == MAP_FAILED)
        return Error::make(ErrorCode::kIo, "model image %s: cannot reserve %zu bytes: %s", path.c_str(), reserve, std::strerror(errno));
    const uintptr_t start = (reinterpret_cast<uintptr_t>(raw) + kHugePage - 1) & ~(kHugePage - 1);
    const size_t head = start - reinterpret_cast<uintptr_t>(raw);
    if (head > 0) munmap(raw, head);
    if (reserve - head > *map_size) munmap(reinterpret_cast<void*>(start + *map_size), reserve - head - *map_size);
    void* p = reinterpret_cast<void*>(start);
    (void)madvise(p, *map_size, MADV_HUGEPAGE);  // advice: without THP the pages are 4 KiB
    size_t done = 0;
    while (done < size) {
        const ssize_t n = ::pread(fd, static_cast<uint8_t*>(p) + done, std::min<size_t>(size - done, size_t{1} << 30),
                                  static_cast<off_t>(done));
        if (n < 0 && errno == EINTR) continue;
        if (n <= 0) {
            const int e = n < 0 ? errno : EIO;
            munmap(p, *map_size);
            return Error::make(ErrorCode::kIo, "model image %s: read failed at byte %zu of %zu: %s", path.c_str(), done, size,
                               std::strerror(e));
        }
        done += static_cast<size_t>(n);
    }
    if (mprotect(p, *map_size, PROT_READ) != 0) {
        const int e = errno;
        munmap(p, *map_size);
        return Error::make(ErrorCode::kIo, "model image %s: mprotect failed: %s", path.c_str(), std::strerror(e));
    }
    return p;
}

}  // namespace

Result<ModelImage> ModelImage::open(const std::string& path, const OpenOptions& options) {
    const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
    if (fd < 0)
        return Error::make(errno == ENOENT ? ErrorCode::kNotFound : ErrorCode::kIo, "model image %s: cannot open: %s",
                           path.c_str(), std::strerror(errno));
    struct stat st;
    if (fstat(fd, &st) != 0) {
        const int e = errno;
        ::close(fd);
        return Error::make(ErrorCode::kIo, "model image %s: cannot stat: %s", path.c_str(), std::strerror(e));
    }
    if (!S_ISREG(st.st_mode)) {
        ::close(fd);
        return Error::make(ErrorCode::kInvalidArgument, "model image %s: not a regular file", path.c_str());
    }
    if (st.st_size < static_cast<off_t>(kImageHeaderSize)) {
        ::close(fd);
        return Error::make(ErrorCode::kCorrupt, "model image %s: file is %lld bytes, shorter than the %u-byte header",
                           path.c_str(), static_cast<long long>(st.st_size), kImageHeaderSize);
    }
    const size_t size = static_cast<size_t>(st.st_size);
    void* p = nullptr;
    size_t map_size = size;
    if (options.residency == Residency::kHugePages) {
        auto copied = read_into_huge_pages(fd, path, size, &map_size);
        ::close(fd);
        if (!copied.ok()) return copied.error();
        p = *copied;
    } else {
        p = mmap(nullptr, size, PROT_READ, MAP_PRIVATE, fd, 0);
        const int e = errno;
        ::close(fd);
        if (p == MAP_FAILED) return Error::make(ErrorCode::kIo, "model image %s: mmap failed: %s", path.c_str(), std::strerror(e));
    }
    ModelImage img;
    img.base_ = static_cast<const uint8_t*>(p);
    img.size_ = static_cast<uint64_t>(size);
    img.map_size_ = map_size;
    img.mapped_ = true;
    if (Status s = img.parse(options); !s.ok()) return s.error().with_context("model image %s", path.c_str());
    return img;
}

Result<ModelImage> ModelImage::from_memory(const uint8_t* data, size_t size, const OpenOptions& options) {
    ModelImage img;
    img.base_ = data;
    img.size_ = size;
    if (Status s = img.parse(options); !s.ok()) return s.error().with_context("model image");
    return img;
}

Status ModelImage::parse(const OpenOptions& options) {
    SVLA_TRY(parse_header());
    SVLA_TRY(parse_metadata());
    SVLA_TRY(parse_blobs());
    SVLA_TRY(parse_tensors());
    SVLA_TRY(check_regions());
    if (options.verify_checksums) SVLA_TRY(check_checksums());
    return {};
}

Status ModelImage::parse_header() {
    const uint8_t* h = base_;
    if (size_ < kImageHeaderSize)
        return Error::make(ErrorCode::kCorrupt, "file is %llu bytes, shorter than the %u-byte header",
                           static_cast<unsigned long long>(size_), kImageHeaderSize);
    if (std::memcmp(h, kImageMagic, sizeof kImageMagic) != 0)
        return Error::make(ErrorCode::kCorrupt, "bad magic: not an svla model image (expected \"SVLAIMG\\0\")");
    const uint32_t version = load<uint32_t>(h + 8);
    if (version != kImageVersion)
        return Error::make(ErrorCode::kUnsupported, "format version %u, this build reads version %u", version, kImageVersion);
    const uint32_t header_size = load<uint32_t>(h + 12);
    if (header_size != kImageHeaderSize)
        return Error::make(ErrorCode::kCorrupt, "header size field is %u, expected %u", header_size, kImageHeaderSize);
    const uint64_t file_size = load<uint64_t>(h + 16);
    if (file_size != size_)
        return Error::make(ErrorCode::kCorrupt, "header says the file is %llu bytes but it is %llu (truncated or appended to)",
                           static_cast<unsigned long long>(file_size), static_cast<unsigned long long>(size_));
    metadata_offset_ = load<uint64_t>(h + 24);
    metadata_size_ = load<uint64_t>(h + 32);
    metadata_count_ = load<uint32_t>(h + 40);
    blob_count_ = load<uint32_t>(h + 44);
    blob_table_offset_ = load<uint64_t>(h + 48);
    blob_table_size_ = load<uint64_t>(h + 56);
    tensor_count_ = load<uint32_t>(h + 64);
    const uint32_t flags = load<uint32_t>(h + 68);
    tensor_table_offset_ = load<uint64_t>(h + 72);
    tensor_table_size_ = load<uint64_t>(h + 80);
    data_offset_ = load<uint64_t>(h + 88);
    data_size_ = load<uint64_t>(h + 96);
    std::memcpy(index_sha256_, h + 104, 32);
    std::memcpy(data_sha256_, h + 136, 32);
    if (flags != 0) return Error::make(ErrorCode::kUnsupported, "header flags 0x%x are set; version 1 defines none", flags);
    for (uint32_t i = 168; i < kImageHeaderSize; i++)
        if (h[i] != 0) return Error::make(ErrorCode::kCorrupt, "reserved header byte %u is 0x%02x, not 0", i, h[i]);
    if (metadata_count_ > kMaxTableEntries || blob_count_ > kMaxTableEntries || tensor_count_ > kMaxTableEntries)
        return Error::make(ErrorCode::kCorrupt, "absurd entry counts: %u metadata, %u blobs, %u tensors (at most %u each)",
                           metadata_count_, blob_count_, tensor_count_, kMaxTableEntries);

    // The sections follow each other without gaps, each inside the file.
    struct Section { const char* name; uint64_t offset, size; };
    const Section sections[3] = {{"metadata", metadata_offset_, metadata_size_},
                                 {"blob table", blob_table_offset_, blob_table_size_},
                                 {"tensor table", tensor_table_offset_, tensor_table_size_}};
    uint64_t expected = kImageHeaderSize;
    for (const Section& s : sections) {
        if (s.offset != expected)
            return Error::make(ErrorCode::kCorrupt, "%s starts at byte %llu, expected %llu (right after the previous section)",
                               s.name, static_cast<unsigned long long>(s.offset), static_cast<unsigned long long>(expected));
        if (s.size > size_ - s.offset)
            return Error::make(ErrorCode::kCorrupt, "%s of %llu bytes at byte %llu runs past the end of the %llu-byte file",
                               s.name, static_cast<unsigned long long>(s.size), static_cast<unsigned long long>(s.offset),
                               static_cast<unsigned long long>(size_));
        expected = s.offset + s.size;
    }
    if (data_offset_ % kImageAlignment != 0)
        return Error::make(ErrorCode::kCorrupt, "data section offset %llu is not a multiple of %u",
                           static_cast<unsigned long long>(data_offset_), kImageAlignment);
    if (data_offset_ != align_up(expected, kImageAlignment))
        return Error::make(ErrorCode::kCorrupt, "data section starts at byte %llu, expected %llu (the tables end at %llu)",
                           static_cast<unsigned long long>(data_offset_),
                           static_cast<unsigned long long>(align_up(expected, kImageAlignment)),
                           static_cast<unsigned long long>(expected));
    if (data_offset_ > size_ || data_size_ != size_ - data_offset_)
        return Error::make(ErrorCode::kCorrupt, "data section of %llu bytes at byte %llu does not end at the end of the %llu-byte file",
                           static_cast<unsigned long long>(data_size_), static_cast<unsigned long long>(data_offset_),
                           static_cast<unsigned long long>(size_));
    for (uint64_t i = expected; i < data_offset_; i++)
        if (base_[i] != 0)
            return Error::make(ErrorCode::kCorrupt, "padding byte %llu before the data section is 0x%02x, not 0",
                               static_cast<unsigned long long>(i), base_[i]);
    return {};
}

Status ModelImage::parse_metadata() {
    Cursor c(base_, metadata_offset_, metadata_size_);
    metadata_.reserve(metadata_count_);
    for (uint32_t i = 0; i < metadata_count_; i++) {
        const uint64_t at = c.pos();
        MetaEntry e;
        uint8_t type;
        if (!c.read_name(&e.key) || !c.read(&type))
            return Error::make(ErrorCode::kCorrupt, "metadata entry %u at byte %llu is cut off by the end of the section", i,
                               static_cast<unsigned long long>(at));
        if (!valid_meta_key(e.key))
            return Error::make(ErrorCode::kCorrupt, "metadata entry %u: key '%.*s' is not 1..255 characters of [a-z0-9_.]", i,
                               static_cast<int>(std::min<size_t>(e.key.size(), 64)), e.key.data());
        if (type >= uint8_t(MetaType::kCount))
            return Error::make(ErrorCode::kCorrupt, "metadata '%.*s': unknown value type %u", static_cast<int>(e.key.size()),
                               e.key.data(), type);
        e.type = MetaType(type);
        const int klen = static_cast<int>(e.key.size());
        const uint64_t payload_begin = c.pos();
        // Reads one value of type t (scalar or string) and checks it.
        auto read_value = [&](MetaType t) -> Status {
            const uint8_t* p;
            if (t == MetaType::kString) {
                uint32_t len;
                if (!c.read(&len) || !c.take(len, &p))
                    return Error::make(ErrorCode::kCorrupt, "metadata '%.*s': string runs past the end of the metadata section",
                                       klen, e.key.data());
                if (!valid_utf8(p, len))
                    return Error::make(ErrorCode::kCorrupt, "metadata '%.*s': string is not valid UTF-8", klen, e.key.data());
                return {};
            }
            if (!c.take(scalar_size(t), &p))
                return Error::make(ErrorCode::kCorrupt, "metadata '%.*s': %s value runs past the end of the metadata section",
                                   klen, e.key.data(), meta_type_name(t));
            if (t == MetaType::kBool && *p > 1)
                return Error::make(ErrorCode::kCorrupt, "metadata '%.*s': bool byte is %u, not 0 or 1", klen, e.key.data(), *p);
            return {};
        };
        if (e.type == MetaType::kArray) {
            uint8_t et;
            uint64_t count;
            if (!c.read(&et) || !c.read(&count))
                return Error::make(ErrorCode::kCorrupt, "metadata '%.*s': array header runs past the end of the metadata section",
                                   klen, e.key.data());
            if (et >= uint8_t(MetaType::kCount) || MetaType(et) == MetaType::kArray)
                return Error::make(ErrorCode::kCorrupt, "metadata '%.*s': array element type %u is not a scalar or string type",
                                   klen, e.key.data(), et);
            e.element_type = MetaType(et);
            e.count = count;
            // Each element takes at least one byte (strings four), so a count larger than what is left is
            // refused before the loop runs.
            const uint64_t min_size = e.element_type == MetaType::kString ? 4 : scalar_size(e.element_type);
            if (count > c.remaining() / min_size)
                return Error::make(ErrorCode::kCorrupt, "metadata '%.*s': array of %llu %s elements cannot fit in the %llu bytes left",
                                   klen, e.key.data(), static_cast<unsigned long long>(count), meta_type_name(e.element_type),
                                   static_cast<unsigned long long>(c.remaining()));
            const uint64_t elements_begin = c.pos();
            for (uint64_t k = 0; k < count; k++) SVLA_TRY(read_value(e.element_type));
            e.payload = base_ + elements_begin;
            e.payload_size = c.pos() - elements_begin;
        } else {
            SVLA_TRY(read_value(e.type));
            const uint64_t skip = e.type == MetaType::kString ? 4 : 0;  // the payload of a string is its bytes
            e.payload = base_ + payload_begin + skip;
            e.payload_size = c.pos() - payload_begin - skip;
        }
        metadata_.push_back(e);
    }
    if (c.remaining() != 0)
        return Error::make(ErrorCode::kCorrupt, "metadata section has %llu bytes left over after its %u entries",
                           static_cast<unsigned long long>(c.remaining()), metadata_count_);
    std::sort(metadata_.begin(), metadata_.end(), [](const MetaEntry& a, const MetaEntry& b) { return a.key < b.key; });
    for (size_t i = 1; i < metadata_.size(); i++)
        if (metadata_[i].key == metadata_[i - 1].key)
            return Error::make(ErrorCode::kCorrupt, "metadata key '%.*s' appears twice", static_cast<int>(metadata_[i].key.size()),
                               metadata_[i].key.data());
    return {};
}

// A region of the data section [offset, offset + size) must lie inside it and be aligned.
static Status check_in_data(uint64_t offset, uint64_t size, uint64_t data_size, const char* kind, std::string_view owner) {
    if (offset % kImageAlignment != 0)
        return Error::make(ErrorCode::kCorrupt, "%s '%.*s': offset %llu is not a multiple of %u", kind,
                           static_cast<int>(owner.size()), owner.data(), static_cast<unsigned long long>(offset), kImageAlignment);
    if (offset > data_size || size > data_size - offset)
        return Error::make(ErrorCode::kCorrupt, "%s '%.*s': bytes [%llu, +%llu) run past the end of the %llu-byte data section",
                           kind, static_cast<int>(owner.size()), owner.data(), static_cast<unsigned long long>(offset),
                           static_cast<unsigned long long>(size), static_cast<unsigned long long>(data_size));
    return {};
}

Status ModelImage::parse_blobs() {
    Cursor c(base_, blob_table_offset_, blob_table_size_);
    blobs_.reserve(blob_count_);
    for (uint32_t i = 0; i < blob_count_; i++) {
        const uint64_t at = c.pos();
        BlobView b;
        uint64_t offset, size;
        if (!c.read_name(&b.name) || !c.read(&offset) || !c.read(&size))
            return Error::make(ErrorCode::kCorrupt, "blob entry %u at byte %llu is cut off by the end of the blob table", i,
                               static_cast<unsigned long long>(at));
        if (!valid_object_name(b.name))
            return Error::make(ErrorCode::kCorrupt, "blob entry %u: name is not 1..255 printable ASCII characters", i);
        SVLA_TRY(check_in_data(offset, size, data_size_, "blob", b.name));
        b.data = base_ + data_offset_ + offset;
        b.size = size;
        blobs_.push_back(b);
    }
    if (c.remaining() != 0)
        return Error::make(ErrorCode::kCorrupt, "blob table has %llu bytes left over after its %u entries",
                           static_cast<unsigned long long>(c.remaining()), blob_count_);
    for (size_t i = 0; i < blobs_.size(); i++)
        for (size_t j = 0; j < i; j++)
            if (blobs_[i].name == blobs_[j].name)
                return Error::make(ErrorCode::kCorrupt, "blob name '%.*s' appears twice", static_cast<int>(blobs_[i].name.size()),
                                   blobs_[i].name.data());
    return {};
}

Status ModelImage::parse_tensors() {
    Cursor c(base_, tensor_table_offset_, tensor_table_size_);
    tensors_.reserve(tensor_count_);
    for (uint32_t i = 0; i < tensor_count_; i++) {
        const uint64_t at = c.pos();
        TensorView t;
        uint8_t dtype, scheme, packing, n_dims;
        uint32_t group_size;
        uint64_t dims[kMaxDims], offset, size, aux_offset, aux_size;
        bool ok = c.read_name(&t.name) && c.read(&dtype) && c.read(&scheme) && c.read(&packing) && c.read(&n_dims) &&
                  c.read(&group_size);
        for (int d = 0; d < kMaxDims && ok; d++) ok = c.read(&dims[d]);
        ok = ok && c.read(&offset) && c.read(&size) && c.read(&aux_offset) && c.read(&aux_size);
        if (!ok)
            return Error::make(ErrorCode::kCorrupt, "tensor entry %u at byte %llu is cut off by the end of the tensor table", i,
                               static_cast<unsigned long long>(at));
        if (!valid_object_name(t.name))
            return Error::make(ErrorCode::kCorrupt, "tensor entry %u: name is not 1..255 printable ASCII characters", i);
        const int nlen = static_cast<int>(t.name.size());
        char what[300];
        std::snprintf(what, sizeof what, "tensor '%.*s'", nlen, t.name.data());
        for (int d = 0; d < kMaxDims; d++)
            if (dims[d] > static_cast<uint64_t>(kMaxDim))
                return Error::make(ErrorCode::kCorrupt, "%s: dimension %d is %llu, absurdly large", what, d,
                                   static_cast<unsigned long long>(dims[d]));
        t.spec.dtype = DType(dtype);
        t.spec.scheme = QuantScheme(scheme);
        t.spec.packing = Packing(packing);
        t.spec.group_size = group_size;
        t.spec.shape.n_dims = n_dims;
        for (int d = 0; d < kMaxDims; d++) t.spec.shape.dims[d] = static_cast<int64_t>(dims[d]);
        SVLA_TRY(validate_spec(t.spec, what));
        const uint64_t expected = tensor_data_size(t.spec), expected_aux = tensor_aux_size(t.spec);
        if (size != expected)
            return Error::make(ErrorCode::kCorrupt, "%s: %llu data bytes, but %s %s of %lld elements takes %llu", what,
                               static_cast<unsigned long long>(size), dtype_name(t.spec.dtype), packing_name(t.spec.packing),
                               static_cast<long long>(t.spec.shape.elements()), static_cast<unsigned long long>(expected));
        if (aux_size != expected_aux)
            return Error::make(ErrorCode::kCorrupt, "%s: %llu auxiliary bytes, but scheme %s needs %llu", what,
                               static_cast<unsigned long long>(aux_size), scheme_name(t.spec.scheme),
                               static_cast<unsigned long long>(expected_aux));
        if (aux_size == 0 && aux_offset != 0)
            return Error::make(ErrorCode::kCorrupt, "%s: auxiliary offset %llu given without auxiliary data", what,
                               static_cast<unsigned long long>(aux_offset));
        SVLA_TRY(check_in_data(offset, size, data_size_, "tensor", t.name));
        if (aux_size) SVLA_TRY(check_in_data(aux_offset, aux_size, data_size_, "auxiliary data of tensor", t.name));
        t.data = base_ + data_offset_ + offset;
        t.size = size;
        t.aux = aux_size ? base_ + data_offset_ + aux_offset : nullptr;
        t.aux_size = aux_size;
        tensors_.push_back(t);
    }
    if (c.remaining() != 0)
        return Error::make(ErrorCode::kCorrupt, "tensor table has %llu bytes left over after its %u entries",
                           static_cast<unsigned long long>(c.remaining()), tensor_count_);
    tensor_by_name_.resize(tensors_.size());
    for (uint32_t i = 0; i < tensors_.size(); i++) tensor_by_name_[i] = i;
    std::sort(tensor_by_name_.begin(), tensor_by_name_.end(),
              [&](uint32_t a, uint32_t b) { return tensors_[a].name < tensors_[b].name; });
    for (size_t i = 1; i < tensor_by_name_.size(); i++) {
        const std::string_view n = tensors_[tensor_by_name_[i]].name;
        if (n == tensors_[tensor_by_name_[i - 1]].name)
            return Error::make(ErrorCode::kCorrupt, "tensor name '%.*s' appears twice", static_cast<int>(n.size()), n.data());
    }
    return {};
}

Status ModelImage::check_regions() {
    std::vector<Region> regions;
    regions.reserve(blobs_.size() + 2 * tensors_.size());
    const uint8_t* data = base_ + data_offset_;
    for (const BlobView& b : blobs_)
        if (b.size) regions.push_back({static_cast<uint64_t>(b.data - data), b.size, "blob", b.name});
    for (const TensorView& t : tensors_) {
        regions.push_back({static_cast<uint64_t>(t.data - data), t.size, "tensor", t.name});
        if (t.aux_size) regions.push_back({static_cast<uint64_t>(t.aux - data), t.aux_size, "auxiliary data of tensor", t.name});
    }
    std::sort(regions.begin(), regions.end(), [](const Region& a, const Region& b) {
        return a.offset != b.offset ? a.offset < b.offset : a.size < b.size;
    });
    for (size_t i = 1; i < regions.size(); i++) {
        const Region &a = regions[i - 1], &b = regions[i];
        if (a.offset + a.size > b.offset)
            return Error::make(ErrorCode::kCorrupt, "%s '%.*s' [%llu, %llu) overlaps %s '%.*s' starting at %llu", a.kind,
                               static_cast<int>(a.owner.size()), a.owner.data(), static_cast<unsigned long long>(a.offset),
                               static_cast<unsigned long long>(a.offset + a.size), b.kind, static_cast<int>(b.owner.size()),
                               b.owner.data(), static_cast<unsigned long long>(b.offset));
    }
    return {};
}

Status ModelImage::check_checksums() {
    const auto start = std::chrono::steady_clock::now();
    uint8_t digest[32];
    char want[65], got[65];
    Sha256::digest(base_ + kImageHeaderSize, data_offset_ - kImageHeaderSize, digest);
    if (std::memcmp(digest, index_sha256_, 32) != 0) {
        sha256_hex(index_sha256_, want);
        sha256_hex(digest, got);
        return Error::make(ErrorCode::kCorrupt, "index checksum mismatch (metadata or tables damaged): header %.16s…, computed %.16s…",
                           want, got);
    }
    Sha256::digest(base_ + data_offset_, data_size_, digest);
    if (std::memcmp(digest, data_sha256_, 32) != 0) {
        sha256_hex(data_sha256_, want);
        sha256_hex(digest, got);
        return Error::make(ErrorCode::kCorrupt, "data checksum mismatch (tensor or blob bytes damaged): header %.16s…, computed %.16s…",
                           want, got);
    }
    verify_seconds_ = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    return {};
}

// ---------------------------------------------------------------------------------------------------
// Lookups.

const MetaEntry* ModelImage::find_meta(std::string_view key) const {
    auto it = std::lower_bound(metadata_.begin(), metadata_.end(), key,
                               [](const MetaEntry& e, std::string_view k) { return e.key < k; });
    return it != metadata_.end() && it->key == key ? &*it : nullptr;
}

namespace {
Result<const MetaEntry*> typed(const ModelImage& img, std::string_view key, MetaType type) {
    const MetaEntry* e = img.find_meta(key);
    if (!e)
        return Error::make(ErrorCode::kNotFound, "metadata key '%.*s' is missing", static_cast<int>(key.size()), key.data());
    if (e->type != type)
        return Error::make(ErrorCode::kCorrupt, "metadata '%.*s' is %s, expected %s", static_cast<int>(key.size()), key.data(),
                           meta_type_name(e->type), meta_type_name(type));
    return e;
}
}  // namespace

#define SVLA_SCALAR_GETTER(name, T, type)                                   \
    Result<T> ModelImage::name(std::string_view key) const {                \
        SVLA_ASSIGN_OR_RETURN(const MetaEntry* e, typed(*this, key, type)); \
        return load<T>(e->payload);                                         \
    }
SVLA_SCALAR_GETTER(get_i32, int32_t, MetaType::kI32)
SVLA_SCALAR_GETTER(get_i64, int64_t, MetaType::kI64)
SVLA_SCALAR_GETTER(get_u32, uint32_t, MetaType::kU32)
SVLA_SCALAR_GETTER(get_u64, uint64_t, MetaType::kU64)
SVLA_SCALAR_GETTER(get_f32, float, MetaType::kF32)
SVLA_SCALAR_GETTER(get_f64, double, MetaType::kF64)
#undef SVLA_SCALAR_GETTER

Result<bool> ModelImage::get_bool(std::string_view key) const {
    SVLA_ASSIGN_OR_RETURN(const MetaEntry* e, typed(*this, key, MetaType::kBool));
    return *e->payload != 0;
}

Result<std::string_view> ModelImage::get_string(std::string_view key) const {
    SVLA_ASSIGN_OR_RETURN(const MetaEntry* e, typed(*this, key, MetaType::kString));
    return std::string_view(reinterpret_cast<const char*>(e->payload), e->payload_size);
}

Result<const MetaEntry*> ModelImage::get_array(std::string_view key, MetaType element_type) const {
    SVLA_ASSIGN_OR_RETURN(const MetaEntry* e, typed(*this, key, MetaType::kArray));
    if (e->element_type != element_type)
        return Error::make(ErrorCode::kCorrupt, "metadata '%.*s' is an array of %s, expected %s", static_cast<int>(key.size()),
                           key.data(), meta_type_name(e->element_type), meta_type_name(element_type));
    return e;
}

Result<BlobView> ModelImage::blob(std::string_view name) const {
    for (const BlobView& b : blobs_)
        if (b.name == name) return b;
    return Error::make(ErrorCode::kNotFound, "blob '%.*s' is not in the model image", static_cast<int>(name.size()), name.data());
}

const TensorView* ModelImage::find_tensor(std::string_view name) const {
    auto it = std::lower_bound(tensor_by_name_.begin(), tensor_by_name_.end(), name,
                               [&](uint32_t i, std::string_view n) { return tensors_[i].name < n; });
    return it != tensor_by_name_.end() && tensors_[*it].name == name ? &tensors_[*it] : nullptr;
}

Result<const TensorView*> ModelImage::tensor(std::string_view name) const {
    if (const TensorView* t = find_tensor(name)) return t;
    return Error::make(ErrorCode::kNotFound, "tensor '%.*s' is not in the model image", static_cast<int>(name.size()), name.data());
}

uint64_t ModelImage::tensor_bytes() const {
    uint64_t n = 0;
    for (const TensorView& t : tensors_) n += t.size + t.aux_size;
    return n;
}

}  // namespace svla::runtime
