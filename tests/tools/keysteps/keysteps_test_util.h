// Helpers shared by the svla-keysteps tests: scratch folders and a quick extraction run.
#pragma once

#include <gtest/gtest.h>

#include <cstdlib>
#include <filesystem>
#include <string>

#include "tests/support/test_paths.h"
#include "tools/keysteps/pipeline.h"
#include "tools/keysteps/textio.h"

namespace svla::tools::keysteps::testing {

// A fresh folder under the system temp dir, removed with the object.
class ScratchDir {
public:
    ScratchDir() {
        std::string tmpl = (std::filesystem::temp_directory_path() / "svla-keysteps-XXXXXX").string();
        char* p = ::mkdtemp(tmpl.data());
        path_ = p ? p : "";
    }
    ~ScratchDir() {
        std::error_code ec;
        if (!path_.empty()) std::filesystem::remove_all(path_, ec);
    }
    std::string operator/(const std::string& name) const { return path_ + "/" + name; }
    const std::string& path() const { return path_; }

private:
    std::string path_;
};

inline std::string slurp(const std::string& path) {
    auto r = read_file(path, 256u << 20);
    EXPECT_TRUE(r.ok()) << r.message();
    return r.ok() ? r.value() : std::string();
}

// Runs `extract` with a preset on a file under tests/data into `out`.
inline ExtractStats extract(const std::string& preset, const std::string& data_rel, const std::string& out,
                            const std::string& norm_rel = "") {
    ExtractOptions o;
    o.params = preset_params(preset).value();
    o.input = svla::test::data_path(data_rel);
    o.out_dir = out;
    if (!norm_rel.empty()) o.norm = load_norm_stats(svla::test::data_path(norm_rel)).value();
    auto r = run_extract(o);
    EXPECT_TRUE(r.ok()) << r.message();
    return r.ok() ? r.value() : ExtractStats{};
}

}  // namespace svla::tools::keysteps::testing
