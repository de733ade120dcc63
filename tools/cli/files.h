// svla tools — whole files in, for the tools (the runtime maps its large inputs instead).
#pragma once

#include <cstddef>
#include <string>

#include "kernels/base/status.h"

namespace svla::tools::cli {

// The bytes of `path`; refuses a file larger than max_bytes (the default: 1 GiB) rather than
// exhausting memory on a wrong path.
Result<std::string> read_file(const std::string& path, size_t max_bytes = size_t{1} << 30);

}  // namespace svla::tools::cli
