// svla tools — a read-only memory map of an input file (checkpoints are read where they lie, never
// copied whole into memory).
#pragma once

#include <cstdint>
#include <string>

#include "kernels/base/status.h"

namespace svla::tools {

class MappedFile {
public:
    static Result<MappedFile> open(const std::string& path);
    MappedFile() = default;
    MappedFile(MappedFile&& o) noexcept { *this = static_cast<MappedFile&&>(o); }
    MappedFile& operator=(MappedFile&& o) noexcept;
    MappedFile(const MappedFile&) = delete;
    MappedFile& operator=(const MappedFile&) = delete;
    ~MappedFile();

    const uint8_t* data() const { return data_; }
    uint64_t size() const { return size_; }
    const std::string& path() const { return path_; }

private:
    const uint8_t* data_ = nullptr;
    uint64_t size_ = 0;
    std::string path_;
};

}  // namespace svla::tools
