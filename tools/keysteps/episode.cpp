// svla-keysteps — episode basics, byte sources and format dispatch (see episode.h).
#include "tools/keysteps/episode.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>

namespace svla::tools::keysteps {

void Episode::clear() {
    index = 0;
    steps = dims = 0;
    action.clear();
    instruction.clear();
    source_id.clear();
    episode_name.reset();
    task_name.reset();
    task.reset();
    name.reset();
    image_paths.clear();
    image_jpeg.clear();
}

const char* format_name(InputFormat format) {
    switch (format) {
        case InputFormat::kAuto: return "auto";
        case InputFormat::kJson: return "json";
        case InputFormat::kNpz: return "npz";
        case InputFormat::kCsv: return "csv";
        case InputFormat::kTfrecord: return "tfrecord";
    }
    return "?";
}

Result<InputFormat> parse_format(const std::string& name) {
    for (InputFormat f : {InputFormat::kAuto, InputFormat::kJson, InputFormat::kNpz, InputFormat::kCsv,
                          InputFormat::kTfrecord})
        if (name == format_name(f)) return f;
    return Error::make(ErrorCode::kInvalidArgument, "unknown input format '%s' (json, npz, csv, tfrecord, auto)",
                       name.c_str());
}

namespace {

bool ends_with(const std::string& s, const char* suffix) {
    size_t n = std::strlen(suffix);
    return s.size() >= n && s.compare(s.size() - n, n, suffix) == 0;
}

class FileSource final : public ByteSource {
public:
    FileSource(int fd, uint64_t size, std::string name) : fd_(fd), size_(size), name_(std::move(name)) {}
    ~FileSource() override { ::close(fd_); }
    uint64_t size() const override { return size_; }
    const std::string& name() const override { return name_; }
    Status read_at(uint64_t offset, void* dst, size_t n) const override {
        if (offset > size_ || n > size_ - offset)
            return Error::make(ErrorCode::kCorrupt, "%s: read of %zu bytes at offset %llu passes the end (%llu bytes)",
                               name_.c_str(), n, static_cast<unsigned long long>(offset),
                               static_cast<unsigned long long>(size_));
        auto* p = static_cast<uint8_t*>(dst);
        while (n > 0) {
            ssize_t r = ::pread(fd_, p, n, static_cast<off_t>(offset));
            if (r < 0 && errno == EINTR) continue;
            if (r <= 0)
                return Error::make(ErrorCode::kIo, "%s: read failed at offset %llu: %s", name_.c_str(),
                                   static_cast<unsigned long long>(offset), r < 0 ? std::strerror(errno) : "end of file");
            p += r;
            n -= static_cast<size_t>(r);
            offset += static_cast<uint64_t>(r);
        }
        return Status();
    }

private:
    int fd_;
    uint64_t size_;
    std::string name_;
};

class MemorySource final : public ByteSource {
public:
    MemorySource(const void* data, size_t size, std::string name)
        : data_(static_cast<const uint8_t*>(data)), size_(size), name_(std::move(name)) {}
    uint64_t size() const override { return size_; }
    const std::string& name() const override { return name_; }
    Status read_at(uint64_t offset, void* dst, size_t n) const override {
        if (offset > size_ || n > size_ - offset)
            return Error::make(ErrorCode::kCorrupt, "%s: read of %zu bytes at offset %llu passes the end (%zu bytes)",
                               name_.c_str(), n, static_cast<unsigned long long>(offset), size_);
        if (n) std::memcpy(dst, data_ + offset, n);
        return Status();
    }

private:
    const uint8_t* data_;
    size_t size_;
    std::string name_;
};

}  // namespace

Result<std::unique_ptr<ByteSource>> open_file_source(const std::string& path) {
    int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
    if (fd < 0)
        return Error::make(errno == ENOENT ? ErrorCode::kNotFound : ErrorCode::kIo, "%s: cannot open: %s",
                           path.c_str(), std::strerror(errno));
    struct stat st {};
    if (::fstat(fd, &st) != 0 || !S_ISREG(st.st_mode)) {
        ::close(fd);
        return Error::make(ErrorCode::kInvalidArgument, "%s: not a regular file", path.c_str());
    }
    return std::unique_ptr<ByteSource>(new FileSource(fd, static_cast<uint64_t>(st.st_size), path));
}

std::unique_ptr<ByteSource> memory_source(const void* data, size_t size, std::string name) {
    return std::unique_ptr<ByteSource>(new MemorySource(data, size, std::move(name)));
}

InputFormat guess_format(const std::string& path, const uint8_t* head, size_t n) {
    if (ends_with(path, ".json")) return InputFormat::kJson;
    if (ends_with(path, ".npz")) return InputFormat::kNpz;
    if (ends_with(path, ".csv")) return InputFormat::kCsv;
    if (ends_with(path, ".tfrecord") || ends_with(path, ".tfrec") || path.find(".tfrecord-") != std::string::npos)
        return InputFormat::kTfrecord;
    if (n >= 4 && head[0] == 'P' && head[1] == 'K' && head[2] == 3 && head[3] == 4) return InputFormat::kNpz;
    size_t i = 0;
    while (i < n && (head[i] == ' ' || head[i] == '\n' || head[i] == '\r' || head[i] == '\t')) ++i;
    if (i < n && (head[i] == '{' || head[i] == '[')) return InputFormat::kJson;
    if (n >= 12) {
        uint32_t crc;
        std::memcpy(&crc, head + 8, 4);
        if (tfrecord_mask_crc(crc32c(head, 8)) == crc) return InputFormat::kTfrecord;
    }
    return InputFormat::kCsv;
}

Status check_episode_shape(const Episode& ep, const ReadOptions& options, const std::string& where) {
    if (ep.steps < 0 || static_cast<uint64_t>(ep.steps) > options.max_steps)
        return Error::make(ErrorCode::kUnsupported, "%s: %d steps (limit %llu)", where.c_str(), ep.steps,
                           static_cast<unsigned long long>(options.max_steps));
    if (ep.steps > 0 && (ep.dims <= 0 || ep.dims > options.max_dims))
        return Error::make(ErrorCode::kUnsupported, "%s: action has %d dimensions (limit %d)", where.c_str(), ep.dims,
                           options.max_dims);
    if (ep.action.size() != static_cast<size_t>(ep.steps) * static_cast<size_t>(ep.dims))
        return Error::make(ErrorCode::kCorrupt, "%s: %zu action values for %d steps x %d dims", where.c_str(),
                           ep.action.size(), ep.steps, ep.dims);
    if (!ep.image_paths.empty() && ep.image_paths.size() != static_cast<size_t>(ep.steps))
        return Error::make(ErrorCode::kCorrupt, "%s: %zu image paths for %d steps", where.c_str(), ep.image_paths.size(),
                           ep.steps);
    return Status();
}

Status read_episodes(const ByteSource& src, const ReadOptions& options, const EpisodeSink& sink) {
    InputFormat fmt = options.format;
    if (fmt == InputFormat::kAuto) {
        uint8_t head[64];
        size_t n = static_cast<size_t>(std::min<uint64_t>(sizeof head, src.size()));
        SVLA_TRY(src.read_at(0, head, n));
        fmt = guess_format(src.name(), head, n);
    }
    switch (fmt) {
        case InputFormat::kJson: return read_json_episodes(src, options, sink);
        case InputFormat::kNpz: return read_npz_episodes(src, options, sink);
        case InputFormat::kCsv: return read_csv_episodes(src, options, sink);
        case InputFormat::kTfrecord: return read_tfrecord_episodes(src, options, sink);
        case InputFormat::kAuto: break;
    }
    return Error(ErrorCode::kInternal, "unresolved input format");
}

Status read_episodes(const std::string& path, const ReadOptions& options, const EpisodeSink& sink) {
    SVLA_ASSIGN_OR_RETURN(std::unique_ptr<ByteSource> src, open_file_source(path));
    return read_episodes(*src, options, sink);
}

}  // namespace svla::tools::keysteps
