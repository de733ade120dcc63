// svla-keysteps — small file helpers shared by the writers: buffered output with errors as values,
// whole-file reads with a size limit, directories, paths.
#pragma once

#include <cstdio>
#include <string>
#include <string_view>

#include "kernels/base/status.h"
#include "tools/cli/files.h"

namespace svla::tools::keysteps {

// Appends to an in-memory buffer and writes it out in large blocks.
class OutFile {
public:
    OutFile() = default;
    ~OutFile();
    OutFile(const OutFile&) = delete;
    OutFile& operator=(const OutFile&) = delete;

    Status open(const std::string& path);
    std::string& buffer() { return buf_; }       // append freely, then call maybe_flush()
    Status maybe_flush() { return buf_.size() >= (1u << 20) ? flush() : Status(); }
    Status write(std::string_view s) {
        buf_.append(s);
        return maybe_flush();
    }
    Status flush();
    Status close();  // flushes; an error here means the file is incomplete
    const std::string& path() const { return path_; }
    bool is_open() const { return f_ != nullptr; }

private:
    std::FILE* f_ = nullptr;
    std::string path_;
    std::string buf_;
};

using cli::read_file;  // tools/cli/files.h
Status make_dirs(const std::string& path);
std::string join_path(const std::string& dir, const std::string& name);
std::string parent_dir(const std::string& path);  // "." for a bare file name
bool file_exists(const std::string& path);

}  // namespace svla::tools::keysteps
