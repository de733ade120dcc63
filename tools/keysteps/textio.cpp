// svla-keysteps — file helpers (see textio.h).
#include "tools/keysteps/textio.h"

#include <sys/stat.h>

#include <cerrno>
#include <cstring>

namespace svla::tools::keysteps {

OutFile::~OutFile() {
    if (f_) std::fclose(f_);
}

Status OutFile::open(const std::string& path) {
    if (f_) std::fclose(f_);
    path_ = path;
    buf_.clear();
    f_ = std::fopen(path.c_str(), "wb");
    if (!f_) return Error::make(ErrorCode::kIo, "%s: cannot create: %s", path.c_str(), std::strerror(errno));
    return Status();
}

Status OutFile::flush() {
    if (!f_) return Error::make(ErrorCode::kState, "%s: not open", path_.c_str());
    if (!buf_.empty() && std::fwrite(buf_.data(), 1, buf_.size(), f_) != buf_.size())
        return Error::make(ErrorCode::kIo, "%s: write failed: %s", path_.c_str(), std::strerror(errno));
    buf_.clear();
    return Status();
}

Status OutFile::close() {
    if (!f_) return Status();
    Status s = flush();
    if (std::fclose(f_) != 0 && s.ok())
        s = Error::make(ErrorCode::kIo, "%s: close failed: %s", path_.c_str(), std::strerror(errno));
    f_ = nullptr;
    return s;
}

Status make_dirs(const std::string& path) {
    if (path.empty()) return Status();
    std::string cur;
    for (size_t i = 0; i <= path.size(); ++i) {
        if (i == path.size() || path[i] == '/') {
            if (!cur.empty() && cur != "/" && ::mkdir(cur.c_str(), 0755) != 0 && errno != EEXIST)
                return Error::make(ErrorCode::kIo, "%s: cannot create directory: %s", cur.c_str(), std::strerror(errno));
        }
        if (i < path.size()) cur.push_back(path[i]);
    }
    struct stat st {};
    if (::stat(path.c_str(), &st) != 0 || !S_ISDIR(st.st_mode))
        return Error::make(ErrorCode::kIo, "%s: not a directory", path.c_str());
    return Status();
}

std::string join_path(const std::string& dir, const std::string& name) {
    if (dir.empty() || (!name.empty() && name[0] == '/')) return name;
    if (dir.back() == '/') return dir + name;
    return dir + "/" + name;
}

std::string parent_dir(const std::string& path) {
    size_t slash = path.rfind('/');
    if (slash == std::string::npos) return ".";
    if (slash == 0) return "/";
    return path.substr(0, slash);
}

bool file_exists(const std::string& path) {
    struct stat st {};
    return ::stat(path.c_str(), &st) == 0;
}

}  // namespace svla::tools::keysteps
