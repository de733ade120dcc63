// `extract` end to end as a library call: the CSV input form gives the reference's rows too,
// summary.json holds the reference's keys and svla's counts, bad input stops with a clear error, and
// --plot writes an SVG and a JPEG contact sheet per episode.
#include <gtest/gtest.h>
#include <turbojpeg.h>

#include <nlohmann/json.hpp>

#include "tests/tools/keysteps/keysteps_test_util.h"
#include "tools/keysteps/pyformat.h"

namespace svla::tools::keysteps {
namespace {

using testing::ScratchDir;
using testing::slurp;

// The BridgeData episodes written as the CSV form (values printed with repr: exact round trip).
std::string bridge_csv() {
    std::string csv = "episode_id,step";
    for (int d = 0; d < 7; ++d) csv += ",action_" + std::to_string(d);
    csv += ",image\n";
    Status s = read_episodes(svla::test::data_path("bridge_v1_octo_debug/episodes.json"), {}, [&](Episode& e) {
        for (int t = 0; t < e.steps; ++t) {
            csv += std::to_string(e.index) + "," + std::to_string(t);
            for (int d = 0; d < e.dims; ++d) {
                csv += ",";
                append_py_repr(csv, e.at(t, d));
            }
            csv += "," + e.image_paths[static_cast<size_t>(t)] + "\n";
        }
        return Status();
    });
    EXPECT_TRUE(s.ok()) << s.message();
    return csv;
}

TEST(Extract, CsvFormMatchesTheReference) {
    ScratchDir dir;
    OutFile f;
    ASSERT_TRUE(f.open(dir / "bridge.csv").ok());
    ASSERT_TRUE(f.write(bridge_csv()).ok());
    ASSERT_TRUE(f.close().ok());
    for (const char* preset : {"simpler", "libero", "real"}) {
        ExtractOptions o;
        o.params = preset_params(preset).value();
        o.input = dir / "bridge.csv";
        o.out_dir = dir / preset;
        o.norm = load_norm_stats(svla::test::data_path("fast_tokenizers/norm_stats/bridge.json")).value();
        auto st = run_extract(o);
        ASSERT_TRUE(st.ok()) << st.message();
        const std::string name = std::string(preset) == "real" ? "keysteps.csv" : "triplets_manifest.csv";
        EXPECT_EQ(slurp(dir / (std::string(preset) + "/" + name)),
                  slurp(svla::test::data_path("keysteps/golden/bridge_" + std::string(preset) + "_norm/" + name)))
            << preset;
    }
}

TEST(Extract, SummaryHasReferenceKeysAndCounts) {
    ScratchDir dir;
    ExtractStats st = testing::extract("simpler", "keysteps/synthetic_episodes.json", dir.path());
    auto s = nlohmann::json::parse(slurp(dir / "summary.json"));
    for (const char* k : {"datasets", "logic_profile", "dataset", "episodes_detected", "triplets", "out_root", "test_mode"})
        EXPECT_TRUE(s.contains(k)) << k;
    EXPECT_EQ(s["datasets"], "simpler");
    EXPECT_EQ(s["logic_profile"], "bridge");
    EXPECT_EQ(s["triplets"], st.rows);
    EXPECT_EQ(s["episodes_detected"], 42);
    const auto& c = s["counts"];
    EXPECT_EQ(c["flip"].get<int64_t>() + c["still"].get<int64_t>() + c["backfill"].get<int64_t>(), st.rows);
    ASSERT_EQ(s["episodes"].size(), 42u);
    int64_t per_episode = 0;
    for (const auto& e : s["episodes"]) per_episode += e["flip"].get<int64_t>() + e["still"].get<int64_t>() + e["backfill"].get<int64_t>();
    EXPECT_EQ(per_episode, st.rows);
    EXPECT_EQ(s["params"]["still_min_gap"], 10);
    EXPECT_GT(s["rules_fired"]["still_accepted"].get<int>(), 0);

    ScratchDir real;
    testing::extract("real", "keysteps/synthetic_episodes.json", real.path());
    auto r = nlohmann::json::parse(slurp(real / "summary.json"));
    for (const char* k : {"total_episodes", "total_extracted_frames", "breakdown", "params"}) EXPECT_TRUE(r.contains(k)) << k;
    EXPECT_EQ(r["breakdown"]["end"], r["counts"]["end"]);
}

TEST(Extract, BadInputStopsWithAClearError) {
    ScratchDir dir;
    OutFile f;
    ASSERT_TRUE(f.open(dir / "six.json").ok());
    ASSERT_TRUE(f.write("{\"episodes\": [{\"action\": [[0,0,0,0,0,1],[0,0,0,0,0,1]]}]}").ok());
    ASSERT_TRUE(f.close().ok());
    ExtractOptions o;
    o.params = preset_params("simpler").value();
    o.input = dir / "six.json";
    o.out_dir = dir / "out";
    auto r = run_extract(o);
    ASSERT_FALSE(r.ok());
    EXPECT_NE(std::string(r.message()).find("needs [T, >= 7]"), std::string::npos) << r.message();
    o.params = preset_params("real").value();  // the real-robot script accepts 6 columns
    r = run_extract(o);
    ASSERT_TRUE(r.ok()) << r.message();
    o.input = svla::test::data_path("bridge_v1_octo_debug/episodes.json");
    NormStats wrong;
    wrong.key = "wrong";
    wrong.q01 = {0, 0, 0};
    wrong.q99 = {1, 1, 1};
    o.norm = wrong;
    r = run_extract(o);
    ASSERT_FALSE(r.ok());
    EXPECT_NE(std::string(r.message()).find("3 dimensions, the actions 7"), std::string::npos) << r.message();
    o.norm.reset();
    o.input = dir / "missing.json";
    EXPECT_EQ(run_extract(o).status().code(), ErrorCode::kNotFound);
    o.params = preset_params("simpler").value();
    o.params.flip_pos_pctl = 101;
    EXPECT_EQ(run_extract(o).status().code(), ErrorCode::kInvalidArgument);
}

TEST(Extract, NormStatsFormats) {
    auto ns = load_norm_stats(svla::test::data_path("fast_tokenizers/norm_stats/bridge.json"));
    ASSERT_TRUE(ns.ok()) << ns.message();
    EXPECT_EQ(ns->key, "bridge_robot");
    EXPECT_EQ(ns->q01.size(), 7u);
    EXPECT_EQ(ns->q99[6], 0.99980000009996);
    std::vector<double> a = {ns->q01[0], 0, 0, 0, 0, 0, 2.0};
    ASSERT_TRUE(normalize_actions(a, 1, 7, *ns).ok());
    EXPECT_EQ(a[0], -1.0);
    EXPECT_EQ(a[6], 1.0);  // clipped
    EXPECT_FALSE(load_norm_stats(svla::test::data_path("fast_tokenizers/norm_stats/bridge.json"), "libero").ok());
}

TEST(Extract, PlotsPerEpisode) {
    ScratchDir dir;
    for (const char* input : {"bridge_v1_octo_debug/episodes.json", "bridge_v1_octo_debug/bridge_dataset-train.tfrecord-00000-of-00001"}) {
        ExtractOptions o;
        o.params = preset_params("real").value();
        o.input = svla::test::data_path(input);
        o.out_dir = dir / "out";
        o.plot_dir = dir / "plots";
        o.plot_limit = 3;
        o.norm = load_norm_stats(svla::test::data_path("fast_tokenizers/norm_stats/bridge.json")).value();
        auto st = run_extract(o);
        ASSERT_TRUE(st.ok()) << st.message();
        EXPECT_EQ(st->plots, 3);
        std::string svg = slurp(dir / "plots/episode_2.svg");
        EXPECT_EQ(svg.rfind("<svg", 0), 0u);
        EXPECT_NE(svg.find("translational speed"), std::string::npos);
        EXPECT_NE(svg.find("flip 9"), std::string::npos);  // episode 2's flip at step 9
        EXPECT_FALSE(file_exists(dir / "plots/episode_3.svg"));
        // Episode 2 has two keysteps (gap_fill, flip): two frames in 128-pixel cells (64-pixel JPEGs are
        // decoded at TurboJPEG's 2/1 scale), 4-pixel gaps, an 8-pixel type bar.
        std::string jpg = slurp(dir / "plots/episode_2_keysteps.jpg");
        tjhandle h = tjInitDecompress();
        int w = 0, ht = 0, ss = 0, cs = 0;
        ASSERT_EQ(tjDecompressHeader3(h, reinterpret_cast<const unsigned char*>(jpg.data()), jpg.size(), &w, &ht, &ss, &cs), 0);
        tjDestroy(h);
        EXPECT_EQ(w, 2 * (128 + 4) + 4);
        EXPECT_EQ(ht, 128 + 8 + 8);
    }
}

}  // namespace
}  // namespace svla::tools::keysteps
