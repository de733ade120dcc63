// svla-keysteps — the .npz episode form: a zip archive (stored or deflate, zip64 aware) of .npy arrays.
//
// Arrays read (by member name without ".npy"):
//   action                [E, T, D] (or [T, D]: one episode), any float/int dtype   required
//   lengths | length | episode_length | num_steps  [E] ints: valid steps per episode (<= T)
//   language_instruction  [E] (or a scalar for [T, D]) unicode or bytes strings
//   episode_id            [E] ints or strings (kept as the source id)
//   episode_name, task_name, task, name   [E] strings
//   image_0_files         [E, T] strings (paths)
// Each array is read through its own sequential stream, one episode at a time; deflated members
// are inflated incrementally (zlib) and every member's CRC-32 is checked when it has been read.
#include <zlib.h>

#include <cstring>
#include <memory>

#include "tools/keysteps/episode.h"

namespace svla::tools::keysteps {

namespace {

uint16_t le16(const uint8_t* p) { return static_cast<uint16_t>(p[0] | (p[1] << 8)); }
uint32_t le32(const uint8_t* p) { return static_cast<uint32_t>(p[0]) | (static_cast<uint32_t>(p[1]) << 8) | (static_cast<uint32_t>(p[2]) << 16) | (static_cast<uint32_t>(p[3]) << 24); }
uint64_t le64(const uint8_t* p) { return static_cast<uint64_t>(le32(p)) | (static_cast<uint64_t>(le32(p + 4)) << 32); }

struct ZipEntry {
    std::string name;
    uint16_t method = 0;
    uint16_t flags = 0;
    uint32_t crc = 0;
    uint64_t compressed = 0, size = 0, local_offset = 0;
};

constexpr size_t kMaxEntries = 4096;

Status zip_error(const ByteSource& src, const char* what) {
    return Error::make(ErrorCode::kCorrupt, "%s: not a valid .npz (zip): %s", src.name().c_str(), what);
}

// The central directory (end-of-central-directory record, zip64 when its fields overflow).
Result<std::vector<ZipEntry>> list_entries(const ByteSource& src) {
    const uint64_t size = src.size();
    if (size < 22) return zip_error(src, "too short for an end-of-central-directory record");
    const uint64_t tail_len = std::min<uint64_t>(size, 22 + 65535);
    std::vector<uint8_t> tail(static_cast<size_t>(tail_len));
    SVLA_TRY(src.read_at(size - tail_len, tail.data(), tail.size()));
    int64_t eocd = -1;
    for (int64_t i = static_cast<int64_t>(tail_len) - 22; i >= 0; --i)
        if (le32(&tail[static_cast<size_t>(i)]) == 0x06054b50u) {
            eocd = i;
            break;
        }
    if (eocd < 0) return zip_error(src, "no end-of-central-directory record");
    const uint8_t* e = &tail[static_cast<size_t>(eocd)];
    uint64_t count = le16(e + 10), cd_size = le32(e + 12), cd_offset = le32(e + 16);
    const uint64_t eocd_abs = size - tail_len + static_cast<uint64_t>(eocd);
    if (count == 0xFFFF || cd_size == 0xFFFFFFFFu || cd_offset == 0xFFFFFFFFu) {
        if (eocd_abs < 20) return zip_error(src, "zip64 locator missing");
        uint8_t loc[20];
        SVLA_TRY(src.read_at(eocd_abs - 20, loc, 20));
        if (le32(loc) != 0x07064b50u) return zip_error(src, "zip64 locator missing");
        uint64_t rec = le64(loc + 8);
        uint8_t z[56];
        SVLA_TRY(src.read_at(rec, z, 56));
        if (le32(z) != 0x06064b50u) return zip_error(src, "bad zip64 end-of-central-directory record");
        count = le64(z + 32);
        cd_size = le64(z + 40);
        cd_offset = le64(z + 48);
    }
    if (count > kMaxEntries) return zip_error(src, "more than 4096 members");
    if (cd_offset > size || cd_size > size - cd_offset) return zip_error(src, "central directory outside the file");
    std::vector<uint8_t> cd(static_cast<size_t>(cd_size));
    SVLA_TRY(src.read_at(cd_offset, cd.data(), cd.size()));
    std::vector<ZipEntry> entries;
    size_t p = 0;
    for (uint64_t i = 0; i < count; ++i) {
        if (p + 46 > cd.size() || le32(&cd[p]) != 0x02014b50u) return zip_error(src, "truncated central directory");
        const uint8_t* h = &cd[p];
        ZipEntry z;
        z.flags = le16(h + 8);
        z.method = le16(h + 10);
        z.crc = le32(h + 16);
        z.compressed = le32(h + 20);
        z.size = le32(h + 24);
        const size_t name_len = le16(h + 28), extra_len = le16(h + 30), comment_len = le16(h + 32);
        z.local_offset = le32(h + 42);
        if (p + 46 + name_len + extra_len + comment_len > cd.size()) return zip_error(src, "truncated central directory entry");
        z.name.assign(reinterpret_cast<const char*>(h + 46), name_len);
        // Zip64 extended information: the 64-bit values of the fields that read 0xFFFFFFFF, in order.
        const uint8_t* x = h + 46 + name_len;
        size_t xo = 0;
        while (xo + 4 <= extra_len) {
            uint16_t id = le16(x + xo), len = le16(x + xo + 2);
            if (xo + 4 + len > extra_len) break;
            if (id == 0x0001) {
                size_t q = xo + 4, end = xo + 4 + len;
                if (z.size == 0xFFFFFFFFu && q + 8 <= end) { z.size = le64(x + q); q += 8; }
                if (z.compressed == 0xFFFFFFFFu && q + 8 <= end) { z.compressed = le64(x + q); q += 8; }
                if (z.local_offset == 0xFFFFFFFFu && q + 8 <= end) { z.local_offset = le64(x + q); q += 8; }
            }
            xo += 4 + len;
        }
        entries.push_back(std::move(z));
        p += 46 + name_len + extra_len + comment_len;
    }
    return entries;
}

// Sequential bytes of one member, inflated on the fly; CRC-32 checked at the end.
class MemberStream {
public:
    MemberStream(const ByteSource& src, const ZipEntry& e) : src_(src), e_(e) {}
    ~MemberStream() {
        if (z_open_) inflateEnd(&z_);
    }
    MemberStream(const MemberStream&) = delete;
    MemberStream& operator=(const MemberStream&) = delete;

    Status open() {
        if (e_.flags & 1) return err("is encrypted");
        if (e_.method != 0 && e_.method != 8) return err("uses a compression method other than stored/deflate");
        uint8_t lh[30];
        SVLA_TRY(src_.read_at(e_.local_offset, lh, 30));
        if (le32(lh) != 0x04034b50u) return err("has no local header");
        data_ = e_.local_offset + 30 + le16(lh + 26) + le16(lh + 28);
        if (data_ > src_.size() || e_.compressed > src_.size() - data_) return err("passes the end of the file");
        if (e_.method == 0 && e_.compressed != e_.size) return err("is stored with differing sizes");
        if (e_.method == 8) {
            std::memset(&z_, 0, sizeof z_);
            if (inflateInit2(&z_, -MAX_WBITS) != Z_OK) return err("cannot start inflating");
            z_open_ = true;
            in_.resize(1 << 16);
        }
        return Status();
    }

    uint64_t remaining() const { return e_.size - produced_; }

    Status read(void* dst, size_t n) {
        if (n > remaining()) return err("is shorter than its array header says");
        if (n == 0) return Status();
        if (e_.method == 0) {
            SVLA_TRY(src_.read_at(data_ + produced_, dst, n));
        } else {
            z_.next_out = static_cast<Bytef*>(dst);
            z_.avail_out = static_cast<uInt>(n);
            while (z_.avail_out > 0) {
                if (z_.avail_in == 0) {
                    uint64_t left = e_.compressed - consumed_;
                    if (left == 0) return err("ends inside its deflate stream");
                    size_t k = static_cast<size_t>(std::min<uint64_t>(left, in_.size()));
                    SVLA_TRY(src_.read_at(data_ + consumed_, in_.data(), k));
                    consumed_ += k;
                    z_.next_in = in_.data();
                    z_.avail_in = static_cast<uInt>(k);
                }
                int r = inflate(&z_, Z_NO_FLUSH);
                if (r == Z_STREAM_END && z_.avail_out > 0) return err("inflates to fewer bytes than recorded");
                if (r != Z_OK && r != Z_STREAM_END && !(r == Z_BUF_ERROR && z_.avail_in == 0))
                    return err("has a corrupt deflate stream");
            }
        }
        crc_ = static_cast<uint32_t>(::crc32(crc_, static_cast<const Bytef*>(dst), static_cast<uInt>(n)));
        produced_ += n;
        if (produced_ == e_.size && crc_ != e_.crc) return err("fails its CRC-32 check");
        return Status();
    }

    const std::string& name() const { return e_.name; }

private:
    Status err(const char* what) const {
        return Error::make(ErrorCode::kCorrupt, "%s: member '%s' %s", src_.name().c_str(), e_.name.c_str(), what);
    }
    const ByteSource& src_;
    ZipEntry e_;
    uint64_t data_ = 0, produced_ = 0, consumed_ = 0;
    uint32_t crc_ = 0;
    z_stream z_{};
    bool z_open_ = false;
    std::vector<uint8_t> in_;
};

// One .npy array read element by element.
class NpyArray {
public:
    NpyArray(const ByteSource& src, const ZipEntry& e) : stream_(src, e), src_name_(src.name()) {}

    Status open() {
        SVLA_TRY(stream_.open());
        uint8_t magic[8];
        SVLA_TRY(stream_.read(magic, 8));
        if (std::memcmp(magic, "\x93NUMPY", 6) != 0) return err("is not a .npy array");
        uint32_t header_len = 0;
        if (magic[6] == 1) {
            uint8_t b[2];
            SVLA_TRY(stream_.read(b, 2));
            header_len = le16(b);
        } else if (magic[6] == 2 || magic[6] == 3) {
            uint8_t b[4];
            SVLA_TRY(stream_.read(b, 4));
            header_len = le32(b);
        } else {
            return err("has an unknown .npy version");
        }
        if (header_len > 65536) return err("has an over-long .npy header");
        std::string header(header_len, '\0');
        SVLA_TRY(stream_.read(header.data(), header_len));
        SVLA_TRY(parse_header(header));
        uint64_t count = 1;
        for (uint64_t d : shape_) {
            if (d != 0 && count > UINT64_MAX / d) return err("has an impossible shape");
            count *= d;
        }
        if (itemsize_ == 0 || count > stream_.remaining() / itemsize_ || count * itemsize_ != stream_.remaining())
            return err("holds a different number of bytes than its shape and dtype say");
        count_ = count;
        return Status();
    }

    const std::vector<uint64_t>& shape() const { return shape_; }
    bool is_string() const { return kind_ == 'U' || kind_ == 'S'; }
    bool is_number() const { return kind_ == 'f' || kind_ == 'i' || kind_ == 'u' || kind_ == 'b'; }

    Status read_numbers(double* out, size_t n) {
        if (!is_number()) return err("is not numeric");
        buf_.resize(n * itemsize_);
        SVLA_TRY(stream_.read(buf_.data(), buf_.size()));
        for (size_t i = 0; i < n; ++i) out[i] = to_double(&buf_[i * itemsize_]);
        return Status();
    }
    Status skip(uint64_t n) {
        while (n > 0) {
            size_t k = static_cast<size_t>(std::min<uint64_t>(n, 4096));
            buf_.resize(k * itemsize_);
            SVLA_TRY(stream_.read(buf_.data(), buf_.size()));
            n -= k;
        }
        return Status();
    }
    Status read_string(std::string& out) {
        if (!is_string()) return err("is not a string array");
        buf_.resize(itemsize_);
        SVLA_TRY(stream_.read(buf_.data(), buf_.size()));
        out.clear();
        if (kind_ == 'S') {
            size_t len = itemsize_;
            while (len > 0 && buf_[len - 1] == 0) --len;
            out.assign(reinterpret_cast<const char*>(buf_.data()), len);
            return Status();
        }
        // 'U': UCS-4 code points, NUL padded; written out as UTF-8.
        size_t chars = itemsize_ / 4;
        while (chars > 0 && code_point(chars - 1) == 0) --chars;
        for (size_t i = 0; i < chars; ++i) {
            uint32_t c = code_point(i);
            if (c > 0x10FFFF || (c >= 0xD800 && c <= 0xDFFF)) return err("holds an invalid code point");
            if (c < 0x80) {
                out.push_back(static_cast<char>(c));
            } else if (c < 0x800) {
                out.push_back(static_cast<char>(0xC0 | (c >> 6)));
                out.push_back(static_cast<char>(0x80 | (c & 0x3F)));
            } else if (c < 0x10000) {
                out.push_back(static_cast<char>(0xE0 | (c >> 12)));
                out.push_back(static_cast<char>(0x80 | ((c >> 6) & 0x3F)));
                out.push_back(static_cast<char>(0x80 | (c & 0x3F)));
            } else {
                out.push_back(static_cast<char>(0xF0 | (c >> 18)));
                out.push_back(static_cast<char>(0x80 | ((c >> 12) & 0x3F)));
                out.push_back(static_cast<char>(0x80 | ((c >> 6) & 0x3F)));
                out.push_back(static_cast<char>(0x80 | (c & 0x3F)));
            }
        }
        return Status();
    }
    Status err(const char* what) const {
        return Error::make(ErrorCode::kCorrupt, "%s: array '%s' %s", src_name_.c_str(), stream_.name().c_str(), what);
    }

private:
    uint32_t code_point(size_t i) const {
        const uint8_t* p = &buf_[i * 4];
        return big_ ? (static_cast<uint32_t>(p[0]) << 24 | static_cast<uint32_t>(p[1]) << 16 | static_cast<uint32_t>(p[2]) << 8 | p[3]) : le32(p);
    }

    double to_double(const uint8_t* p) const {
        uint8_t b[8];
        for (size_t i = 0; i < itemsize_; ++i) b[i] = big_ ? p[itemsize_ - 1 - i] : p[i];
        switch (kind_) {
            case 'f':
                if (itemsize_ == 4) {
                    float f;
                    std::memcpy(&f, b, 4);
                    return f;
                } else {
                    double d;
                    std::memcpy(&d, b, 8);
                    return d;
                }
            case 'b': return b[0] ? 1.0 : 0.0;
            case 'u': {
                uint64_t v = 0;
                std::memcpy(&v, b, itemsize_);
                return static_cast<double>(v);
            }
            case 'i': {
                uint64_t v = 0;
                std::memcpy(&v, b, itemsize_);
                if (itemsize_ < 8 && (v >> (itemsize_ * 8 - 1)) & 1) v |= ~0ull << (itemsize_ * 8);
                return static_cast<double>(static_cast<int64_t>(v));
            }
        }
        return 0;
    }

    // The header is a Python dict literal: {'descr': '<f4', 'fortran_order': False, 'shape': (25, 10, 7), }
    Status parse_header(const std::string& h) {
        auto find_value = [&](const char* key) -> size_t {
            std::string k = std::string("'") + key + "'";
            size_t at = h.find(k);
            if (at == std::string::npos) return std::string::npos;
            at = h.find(':', at + k.size());
            if (at == std::string::npos) return std::string::npos;
            ++at;
            while (at < h.size() && h[at] == ' ') ++at;
            return at;
        };
        size_t d = find_value("descr");
        if (d == std::string::npos || d >= h.size() || h[d] != '\'') return err("has no simple 'descr' (structured dtypes are not supported)");
        size_t d_end = h.find('\'', d + 1);
        if (d_end == std::string::npos) return err("has a malformed 'descr'");
        std::string descr = h.substr(d + 1, d_end - d - 1);
        if (descr.size() < 3) return err("has an unknown dtype");
        char order = descr[0];
        kind_ = descr[1];
        big_ = order == '>';
        if (order != '<' && order != '>' && order != '|' && order != '=') return err("has an unknown byte order");
        unsigned long n = 0;
        for (size_t i = 2; i < descr.size(); ++i) {
            if (descr[i] < '0' || descr[i] > '9' || n > 1000000) return err("has an unknown dtype");
            n = n * 10 + static_cast<unsigned long>(descr[i] - '0');
        }
        if (kind_ == 'U') {
            itemsize_ = n * 4;
        } else if (kind_ == 'S') {
            itemsize_ = n;
        } else if (kind_ == 'f' && (n == 4 || n == 8)) {
            itemsize_ = n;
        } else if ((kind_ == 'i' || kind_ == 'u') && (n == 1 || n == 2 || n == 4 || n == 8)) {
            itemsize_ = n;
        } else if (kind_ == 'b' && n == 1) {
            itemsize_ = 1;
        } else {
            return Error::make(ErrorCode::kUnsupported, "%s: array '%s' has dtype '%s' (supported: f4 f8 i1-i8 u1-u8 b1 U S)",
                               src_name_.c_str(), stream_.name().c_str(), descr.c_str());
        }
        if (itemsize_ == 0 && (kind_ == 'U' || kind_ == 'S')) itemsize_ = 0;  // zero-width strings: caught below
        size_t f = find_value("fortran_order");
        if (f == std::string::npos) return err("has no 'fortran_order'");
        if (h.compare(f, 4, "True") == 0) return Error::make(ErrorCode::kUnsupported, "%s: array '%s' is Fortran-ordered", src_name_.c_str(), stream_.name().c_str());
        size_t s = find_value("shape");
        if (s == std::string::npos || h[s] != '(') return err("has no 'shape'");
        size_t s_end = h.find(')', s);
        if (s_end == std::string::npos) return err("has a malformed 'shape'");
        shape_.clear();
        uint64_t cur = 0;
        bool in_num = false;
        for (size_t i = s + 1; i < s_end; ++i) {
            char c = h[i];
            if (c >= '0' && c <= '9') {
                if (cur > (1ull << 40)) return err("has an impossible shape");
                cur = cur * 10 + static_cast<uint64_t>(c - '0');
                in_num = true;
            } else if (c == ',' || c == ' ' || c == 'L') {
                if (c == ',' && in_num) {
                    shape_.push_back(cur);
                    cur = 0;
                    in_num = false;
                }
            } else {
                return err("has a malformed 'shape'");
            }
        }
        if (in_num) shape_.push_back(cur);
        if (shape_.size() > 8) return err("has more than 8 dimensions");
        return Status();
    }

    MemberStream stream_;
    std::string src_name_;
    std::vector<uint64_t> shape_;
    uint64_t count_ = 0;
    size_t itemsize_ = 0;
    char kind_ = 0;
    bool big_ = false;
    std::vector<uint8_t> buf_;
};

}  // namespace

Status read_npz_episodes(const ByteSource& src, const ReadOptions& options, const EpisodeSink& sink) {
    SVLA_ASSIGN_OR_RETURN(std::vector<ZipEntry> entries, list_entries(src));
    auto open = [&](std::initializer_list<const char*> names) -> Result<std::unique_ptr<NpyArray>> {
        for (const char* n : names)
            for (const ZipEntry& e : entries)
                if (e.name == std::string(n) + ".npy") {
                    if (e.size > options.max_record_bytes)
                        return Error::make(ErrorCode::kUnsupported, "%s: array '%s' is larger than %llu bytes",
                                           src.name().c_str(), e.name.c_str(),
                                           static_cast<unsigned long long>(options.max_record_bytes));
                    auto a = std::make_unique<NpyArray>(src, e);
                    SVLA_TRY(a->open());
                    return a;
                }
        return std::unique_ptr<NpyArray>();
    };
    SVLA_ASSIGN_OR_RETURN(std::unique_ptr<NpyArray> action, open({"action", "actions"}));
    if (!action) return Error::make(ErrorCode::kCorrupt, "%s: no 'action' array", src.name().c_str());
    if (!action->is_number()) return action->err("is not numeric");
    const auto& shape = action->shape();
    uint64_t E = 0, T = 0, D = 0;
    if (shape.size() == 3) {
        E = shape[0];
        T = shape[1];
        D = shape[2];
    } else if (shape.size() == 2) {
        E = 1;
        T = shape[0];
        D = shape[1];
    } else {
        return action->err("must be [episodes, steps, dims] or [steps, dims]");
    }
    if (T > options.max_steps) return action->err("has more steps per episode than the limit");
    if (E > 0 && T > 0 && (D == 0 || D > static_cast<uint64_t>(options.max_dims))) return action->err("has an unsupported number of dimensions");

    // Optional per-episode arrays; each must have E entries (E x T for the image paths).
    SVLA_ASSIGN_OR_RETURN(std::unique_ptr<NpyArray> lengths, open({"lengths", "length", "episode_length", "num_steps"}));
    SVLA_ASSIGN_OR_RETURN(std::unique_ptr<NpyArray> instr, open({"language_instruction", "instruction"}));
    SVLA_ASSIGN_OR_RETURN(std::unique_ptr<NpyArray> ids, open({"episode_id"}));
    SVLA_ASSIGN_OR_RETURN(std::unique_ptr<NpyArray> images, open({"image_0_files"}));
    std::unique_ptr<NpyArray> names[4];
    const char* name_keys[4] = {"episode_name", "task_name", "task", "name"};
    for (int i = 0; i < 4; ++i) {
        SVLA_ASSIGN_OR_RETURN(names[i], open({name_keys[i]}));
    }
    const bool single = shape.size() == 2;
    auto per_episode = [&](NpyArray* a, bool strings) -> Status {
        if (!a) return Status();
        if (strings ? !a->is_string() && !a->is_number() : !a->is_number()) return a->err("has the wrong dtype");
        uint64_t n = 1;
        for (uint64_t d : a->shape()) n *= d;
        if (n != E && !(single && n == 1)) return a->err("does not have one entry per episode");
        return Status();
    };
    SVLA_TRY(per_episode(lengths.get(), false));
    SVLA_TRY(per_episode(instr.get(), true));
    SVLA_TRY(per_episode(ids.get(), true));
    for (auto& n : names) SVLA_TRY(per_episode(n.get(), true));
    if (images) {
        if (!images->is_string()) return images->err("must hold strings");
        uint64_t n = 1;
        for (uint64_t d : images->shape()) n *= d;
        if (n != E * T) return images->err("must be [episodes, steps]");
    }

    Episode ep;
    std::string text;
    std::vector<double> row;
    for (uint64_t e = 0; e < E; ++e) {
        if (options.limit >= 0 && static_cast<int64_t>(e) >= options.limit) break;
        ep.clear();
        ep.index = static_cast<int64_t>(e);
        uint64_t valid = T;
        if (lengths) {
            double v = 0;
            SVLA_TRY(lengths->read_numbers(&v, 1));
            if (!(v >= 0 && v <= static_cast<double>(T)))
                return lengths->err("holds a length outside [0, steps]");
            valid = static_cast<uint64_t>(v);
        }
        ep.steps = static_cast<int>(valid);
        ep.dims = static_cast<int>(D);
        ep.action.resize(static_cast<size_t>(valid * D));
        SVLA_TRY(action->read_numbers(ep.action.data(), ep.action.size()));
        SVLA_TRY(action->skip((T - valid) * D));
        if (instr) {
            if (instr->is_string()) {
                SVLA_TRY(instr->read_string(ep.instruction));
            } else {
                double v;
                SVLA_TRY(instr->read_numbers(&v, 1));
            }
        }
        if (ids) {
            if (ids->is_string()) {
                SVLA_TRY(ids->read_string(ep.source_id));
            } else {
                double v;
                SVLA_TRY(ids->read_numbers(&v, 1));
                ep.source_id = std::to_string(static_cast<long long>(v));
            }
        }
        std::optional<std::string>* name_fields[4] = {&ep.episode_name, &ep.task_name, &ep.task, &ep.name};
        for (int i = 0; i < 4; ++i) {
            if (!names[i]) continue;
            if (!names[i]->is_string()) return names[i]->err("must hold strings");
            SVLA_TRY(names[i]->read_string(text));
            *name_fields[i] = text;
        }
        if (images) {
            ep.image_paths.resize(static_cast<size_t>(valid));
            for (uint64_t t = 0; t < T; ++t) {
                SVLA_TRY(images->read_string(text));
                if (t < valid) ep.image_paths[static_cast<size_t>(t)] = text;
            }
        }
        SVLA_TRY(check_episode_shape(ep, options, src.name() + ": episode " + std::to_string(e)));
        SVLA_TRY(sink(ep));
    }
    return Status();
}

}  // namespace svla::tools::keysteps
