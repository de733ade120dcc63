// svla HAL — file and directory JPEG sources. See file_source.h.
#include "hal/camera/file_source.h"

#include <dirent.h>
#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstring>

namespace svla::hal::camera {
namespace {

const char* base_name(const std::string& path) {
    const std::size_t slash = path.rfind('/');
    return path.c_str() + (slash == std::string::npos ? 0 : slash + 1);
}

bool has_jpeg_extension(const char* name) {
    const char* dot = std::strrchr(name, '.');
    return dot && (strcasecmp(dot, ".jpg") == 0 || strcasecmp(dot, ".jpeg") == 0);
}

}  // namespace

std::int64_t steady_now_ns() {
    return std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

Status read_jpeg_file(const std::string& path, Frame* out) {
    out->set_size(0);
    const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
    if (fd < 0) {
        const ErrorCode code = errno == ENOENT ? ErrorCode::kNotFound : ErrorCode::kIo;
        return Error::make(code, "camera frame '%s': %s", path.c_str(), std::strerror(errno));
    }
    struct stat st {};
    if (fstat(fd, &st) != 0 || !S_ISREG(st.st_mode)) {
        ::close(fd);
        return Error::make(ErrorCode::kIo, "camera frame '%s' is not a regular file", path.c_str());
    }
    const std::size_t size = static_cast<std::size_t>(st.st_size);
    if (size > out->capacity()) {
        ::close(fd);
        return Error::make(ErrorCode::kOutOfMemory,
                           "camera frame '%s' has %zu bytes, more than the %zu-byte frame buffer (raise max_frame_bytes)",
                           path.c_str(), size, out->capacity());
    }
    std::size_t got = 0;
    while (got < size) {
        const ssize_t r = ::read(fd, out->buffer() + got, size - got);
        if (r < 0 && errno == EINTR) continue;
        if (r <= 0) {
            ::close(fd);
            return Error::make(ErrorCode::kIo, "camera frame '%s': read stopped at byte %zu of %zu", path.c_str(), got, size);
        }
        got += static_cast<std::size_t>(r);
    }
    ::close(fd);
    auto header = check_jpeg(out->buffer(), size);
    if (!header.ok()) return header.error().with_context("camera frame '%s'", path.c_str());
    out->set_size(size);
    out->info.width = header->width;
    out->info.height = header->height;
    out->info.components = header->components;
    std::strncpy(out->info.origin, base_name(path), sizeof out->info.origin - 1);
    out->info.origin[sizeof out->info.origin - 1] = '\0';
    return Status();
}

FileListSource::FileListSource(std::vector<std::string> paths, bool loop, double fps)
    : paths_(std::move(paths)), loop_(loop), period_ns_(fps > 0 ? static_cast<std::int64_t>(1e9 / fps) : 0) {}

Result<bool> FileListSource::newest(Frame* out, std::int64_t now_ns) {
    if (paths_.empty()) return Error(ErrorCode::kNotFound, "camera file list is empty");
    if (period_ns_ > 0) {  // one file per frame period, from the first call
        if (started_ && now_ns < next_due_ns_) return false;
        next_due_ns_ = (started_ ? next_due_ns_ : now_ns) + period_ns_;
        started_ = true;
    }
    if (next_ >= paths_.size()) {
        if (!loop_) return Error::make(ErrorCode::kNotFound, "camera file list: end of the list (%zu frames)", paths_.size());
        next_ = 0;
    }
    const std::string& path = paths_[next_++];
    SVLA_TRY(read_jpeg_file(path, out));
    out->info.sequence = ++sequence_;
    out->info.arrival_ns = out->info.stamp_ns = now_ns;
    return true;
}

Result<std::unique_ptr<DirectoryReplaySource>> DirectoryReplaySource::open(const std::string& directory, double fps, bool loop) {
    if (!(fps > 0 && fps <= 1000)) return Error::make(ErrorCode::kInvalidArgument, "camera replay: frame rate %g Hz", fps);
    DIR* dir = opendir(directory.c_str());
    if (!dir) {
        const ErrorCode code = errno == ENOENT ? ErrorCode::kNotFound : ErrorCode::kIo;
        return Error::make(code, "camera replay directory '%s': %s", directory.c_str(), std::strerror(errno));
    }
    std::unique_ptr<DirectoryReplaySource> s(new DirectoryReplaySource());
    s->directory_ = directory;
    s->fps_ = fps;
    s->loop_ = loop;
    while (dirent* e = readdir(dir)) {
        if (has_jpeg_extension(e->d_name)) s->paths_.push_back(directory + "/" + e->d_name);
    }
    closedir(dir);
    if (s->paths_.empty()) return Error::make(ErrorCode::kNotFound, "camera replay directory '%s' has no .jpg files", directory.c_str());
    std::sort(s->paths_.begin(), s->paths_.end());
    return s;
}

Result<bool> DirectoryReplaySource::newest(Frame* out, std::int64_t now_ns) {
    if (!started_) {
        started_ = true;
        start_ns_ = now_ns;
    }
    const double period_ns = 1e9 / fps_;
    std::int64_t due = static_cast<std::int64_t>(std::floor(double(now_ns - start_ns_) / period_ns));
    const std::int64_t count = static_cast<std::int64_t>(paths_.size());
    if (!loop_ && due >= count) due = count - 1;  // the last frame stays
    if (due <= last_index_) return false;
    if (last_index_ >= 0) skipped_ += static_cast<std::uint64_t>(due - last_index_ - 1);
    last_index_ = due;
    SVLA_TRY(read_jpeg_file(paths_[static_cast<std::size_t>(due % count)], out));
    out->info.sequence = static_cast<std::uint64_t>(due) + 1;
    out->info.stamp_ns = start_ns_ + static_cast<std::int64_t>(double(due) * period_ns);
    out->info.arrival_ns = now_ns;
    return true;
}

}  // namespace svla::hal::camera
