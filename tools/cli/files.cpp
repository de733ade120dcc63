// Whole files in (see files.h).
#include "tools/cli/files.h"

#include <cerrno>
#include <cstdio>
#include <cstring>

namespace svla::tools::cli {

Result<std::string> read_file(const std::string& path, size_t max_bytes) {
    std::FILE* f = std::fopen(path.c_str(), "rb");
    if (!f)
        return Error::make(errno == ENOENT ? ErrorCode::kNotFound : ErrorCode::kIo, "%s: cannot open: %s", path.c_str(),
                           std::strerror(errno));
    std::string out;
    char buf[1 << 16];
    size_t n;
    while ((n = std::fread(buf, 1, sizeof buf, f)) > 0) {
        if (out.size() + n > max_bytes) {
            std::fclose(f);
            return Error::make(ErrorCode::kUnsupported, "%s: larger than %zu bytes", path.c_str(), max_bytes);
        }
        out.append(buf, n);
    }
    bool bad = std::ferror(f);
    std::fclose(f);
    if (bad) return Error::make(ErrorCode::kIo, "%s: read failed", path.c_str());
    return out;
}

}  // namespace svla::tools::cli
