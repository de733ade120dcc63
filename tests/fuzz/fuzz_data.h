// svla fuzz targets — reading the bundled test data ($SVLA_ROOT/tests/data, which run-fuzzers.sh sets).
#pragma once

#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <sstream>
#include <string>

namespace svla::fuzz {

inline std::string read_data(const std::string& rel) {
    const char* root = std::getenv("SVLA_ROOT");
    std::string path = std::string(root ? root : SVLA_SOURCE_DIR) + "/tests/data/" + rel;
    std::ifstream in(path, std::ios::binary);
    if (!in) {
        std::fprintf(stderr, "fuzz: cannot read %s (set SVLA_ROOT)\n", path.c_str());
        std::abort();
    }
    std::ostringstream s;
    s << in.rdbuf();
    return s.str();
}

}  // namespace svla::fuzz
