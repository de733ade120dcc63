// The VLM filter step: request files per episode, and the validation of responses, which must refuse
// every malformed kind with a clear message and never let a non-candidate row into the output.
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include <random>
#include <set>

#include "tests/tools/keysteps/keysteps_test_util.h"
#include "tools/keysteps/csv.h"
#include "tools/keysteps/vlm.h"

namespace svla::tools::keysteps {
namespace {

using testing::ScratchDir;
using testing::slurp;

TEST(VlmPrompt, StatesTheSixRules) {
    const std::string& p = vlm_system_prompt();
    for (const char* phrase : {"You may only delete", "noise in the controller, jitter of the hardware", "If you are not sure, keep",
                               "never cut an ordinary episode down to a single frame", "keep the earliest",
                               "original time order", "Apply no other criteria", "filtered_ok", "kept_rows"})
        EXPECT_NE(p.find(phrase), std::string::npos) << phrase;
}

TEST(VlmRequest, OneFilePerEpisodeWithImages) {
    ScratchDir dir;
    testing::extract("simpler", "bridge_v1_octo_debug/episodes.json", dir / "ks", "fast_tokenizers/norm_stats/bridge.json");
    VlmRequestOptions o;
    o.csv = dir / "ks/triplets_manifest.csv";
    o.episodes = svla::test::data_path("bridge_v1_octo_debug/episodes.json");
    o.out_dir = dir / "req";
    o.images = ImageMode::kBase64;
    auto st = write_vlm_requests(o);
    ASSERT_TRUE(st.ok()) << st.message();
    EXPECT_EQ(st->episodes, 25);
    EXPECT_EQ(st->candidates, 25);
    EXPECT_EQ(st->images_embedded, 25);
    auto req = nlohmann::json::parse(slurp(dir / "req/episode_2.json"));
    EXPECT_EQ(req["episode_id"], "2");
    EXPECT_EQ(req["instruction"], "flip pot upright which is in sink");
    EXPECT_EQ(req["system_prompt"], vlm_system_prompt());
    ASSERT_EQ(req["candidates"].size(), 1u);
    EXPECT_EQ(req["candidates"][0]["row"], 2);  // CSV row 2 is episode 2's flip at step 9
    EXPECT_EQ(req["candidates"][0]["step_keystep"], 9);
    EXPECT_EQ(req["candidates"][0]["keystep_type"], "flip");
    const auto& content = req["user_content"];
    ASSERT_EQ(content.size(), 3u);  // intro, candidate line, image
    EXPECT_EQ(content[2]["type"], "image");
    EXPECT_EQ(content[2]["base64"], base64_encode(slurp(svla::test::data_path(
                                        "bridge_v1_octo_debug/frames/ep02_flip_pot_upright_which_is_in_sink_1/image_0_t09.jpg"))));
    EXPECT_EQ(req["response_schema"]["additionalProperties"], false);

    // From the TFRecord the images are the records' own JPEG bytes; downscaled when larger than max_side.
    o.episodes = svla::test::data_path("bridge_v1_octo_debug/bridge_dataset-train.tfrecord-00000-of-00001");
    o.out_dir = dir / "req2";
    o.max_side = 32;
    st = write_vlm_requests(o);
    ASSERT_TRUE(st.ok()) << st.message();
    auto req2 = nlohmann::json::parse(slurp(dir / "req2/episode_2.json"));
    const std::string b64 = req2["user_content"][2]["base64"];
    EXPECT_EQ(b64.rfind("/9j/", 0), 0u);  // FF D8 FF: a JPEG
    EXPECT_LT(b64.size(), content[2]["base64"].get<std::string>().size());
}

TEST(Base64, Rfc4648Vectors) {
    EXPECT_EQ(base64_encode(""), "");
    EXPECT_EQ(base64_encode("f"), "Zg==");
    EXPECT_EQ(base64_encode("fo"), "Zm8=");
    EXPECT_EQ(base64_encode("foo"), "Zm9v");
    EXPECT_EQ(base64_encode("foobar"), "Zm9vYmFy");
}

// Candidates of one episode, in temporal order.
const std::vector<int64_t> kCands = {3, 4, 7};

TEST(VlmResponse, RefusesEveryMalformedKind) {
    struct Case {
        const char* text;
        ResponseError error;
    } cases[] = {
        {"{\"filtered_ok\": true, \"problems\": [], \"kept_rows\": [3, 4", ResponseError::kNotJson},
        {"kept: 3, 4", ResponseError::kNotJson},
        {"[3, 4, 7]", ResponseError::kNotObject},
        {"{\"filtered_ok\": true, \"problems\": [], \"kept_rows\": [3], \"kept_rows\": [3, 4, 7]}", ResponseError::kDuplicateKey},
        {"{\"filtered_ok\": true, \"problems\": []}", ResponseError::kMissingField},
        {"{\"filtered_ok\": true, \"kept_rows\": [3]}", ResponseError::kMissingField},
        {"{\"filtered_ok\": true, \"problems\": [], \"kept_rows\": [3], \"added_rows\": [9]}", ResponseError::kUnknownField},
        {"{\"filtered_ok\": \"yes\", \"problems\": [], \"kept_rows\": [3]}", ResponseError::kFilteredOkType},
        {"{\"filtered_ok\": true, \"problems\": \"none\", \"kept_rows\": [3]}", ResponseError::kProblemsType},
        {"{\"filtered_ok\": true, \"problems\": [42], \"kept_rows\": [3]}", ResponseError::kProblemsType},
        {"{\"filtered_ok\": true, \"problems\": [], \"kept_rows\": \"3,4\"}", ResponseError::kKeptRowsType},
        {"{\"filtered_ok\": true, \"problems\": [], \"kept_rows\": {\"3\": true}}", ResponseError::kKeptRowsType},
        {"{\"filtered_ok\": true, \"problems\": [], \"kept_rows\": [3.5]}", ResponseError::kNonIntegerRow},
        {"{\"filtered_ok\": true, \"problems\": [], \"kept_rows\": [3.0]}", ResponseError::kNonIntegerRow},
        {"{\"filtered_ok\": true, \"problems\": [], \"kept_rows\": [\"3\"]}", ResponseError::kNonIntegerRow},
        {"{\"filtered_ok\": true, \"problems\": [], \"kept_rows\": [true]}", ResponseError::kNonIntegerRow},
        {"{\"filtered_ok\": true, \"problems\": [], \"kept_rows\": [null]}", ResponseError::kNonIntegerRow},
        {"{\"filtered_ok\": true, \"problems\": [], \"kept_rows\": [-3]}", ResponseError::kNegativeRow},
        {"{\"filtered_ok\": true, \"problems\": [], \"kept_rows\": [3, 5]}", ResponseError::kNotACandidate},
        {"{\"filtered_ok\": true, \"problems\": [], \"kept_rows\": [18446744073709551615]}", ResponseError::kNotACandidate},
        {"{\"filtered_ok\": true, \"problems\": [], \"kept_rows\": [1e30]}", ResponseError::kNonIntegerRow},
        {"{\"filtered_ok\": true, \"problems\": [], \"kept_rows\": [3, 3]}", ResponseError::kDuplicateRow},
        {"{\"filtered_ok\": true, \"problems\": [], \"kept_rows\": [7, 3]}", ResponseError::kOutOfOrder},
        {"{\"filtered_ok\": true, \"problems\": [], \"kept_rows\": []}", ResponseError::kEmptyKeptRows},
        {"{\"filtered_ok\": false, \"problems\": [\"blurry\"], \"kept_rows\": [3]}", ResponseError::kFilteredOkFalse},
    };
    std::set<ResponseError> kinds;
    for (const Case& c : cases) {
        ResponseCheck r = check_vlm_response(c.text, kCands, false);
        EXPECT_EQ(r.error, c.error) << c.text << " -> " << response_error_name(r.error) << ": " << r.message;
        EXPECT_FALSE(r.message.empty());
        EXPECT_TRUE(r.kept_rows.empty());
        kinds.insert(c.error);
    }
    EXPECT_GE(kinds.size(), 10u);
    EXPECT_EQ(check_vlm_response("{\"filtered_ok\": true, \"problems\": [], \"kept_rows\": []}", kCands, true).error,
              ResponseError::kNone);
}

TEST(VlmResponse, AcceptsDeletionOnlySubsets) {
    ResponseCheck r = check_vlm_response(
        "\xEF\xBB\xBF{\"kept_rows\": [3, 7], \"problems\": [\"4 is a duplicate of 3\"], \"filtered_ok\": true}", kCands, false);
    ASSERT_EQ(r.error, ResponseError::kNone) << r.message;
    EXPECT_EQ(r.kept_rows, (std::vector<int64_t>{3, 7}));
    EXPECT_EQ(r.problems, (std::vector<std::string>{"4 is a duplicate of 3"}));
}

// Data rows of a CSV, raw.
std::vector<std::string> csv_rows(const std::string& path, std::string* header = nullptr) {
    auto src = open_file_source(path).value();
    CsvReader reader(*src);
    std::vector<std::string> fields, rows;
    std::string raw;
    bool first = true;
    while (reader.next(fields, &raw).value()) {
        if (first && header) *header = raw;
        if (!first) rows.push_back(raw);
        first = false;
    }
    return rows;
}

void write(const std::string& path, const std::string& text) {
    OutFile f;
    ASSERT_TRUE(f.open(path).ok());
    ASSERT_TRUE(f.write(text).ok());
    ASSERT_TRUE(f.close().ok());
}

TEST(VlmApply, FiltersValidResponsesAndKeepsTheRest) {
    ScratchDir dir;
    testing::extract("simpler", "keysteps/synthetic_episodes.json", dir / "ks");
    const std::string csv = dir / "ks/triplets_manifest.csv";
    std::string header;
    std::vector<std::string> rows = csv_rows(csv, &header);
    ASSERT_GT(rows.size(), 100u);
    // Episode 0's rows are 0..k-1 (pick_place_basic). Keep the first and the last; refuse episode 1;
    // no response for the others.
    auto ep0 = nlohmann::json::parse(slurp(dir / "ks/summary.json"))["episodes"][0];
    const int n0 = ep0["flip"].get<int>() + ep0["still"].get<int>() + ep0["backfill"].get<int>();
    ASSERT_GE(n0, 3);
    ASSERT_TRUE(make_dirs(dir / "resp").ok());
    write(dir / "resp/episode_0.json",
          "{\"filtered_ok\": true, \"problems\": [], \"kept_rows\": [0, " + std::to_string(n0 - 1) + "]}");
    write(dir / "resp/episode_1.json", "{\"filtered_ok\": true, \"problems\": [], \"kept_rows\": [0]}");  // row 0 is episode 0's
    VlmApplyOptions o;
    o.csv = csv;
    o.responses_dir = dir / "resp";
    o.out_csv = dir / "filtered.csv";
    auto st = apply_vlm_responses(o);
    ASSERT_TRUE(st.ok()) << st.message();
    EXPECT_EQ(st->applied, 1);
    EXPECT_EQ(st->refused, 1);
    EXPECT_EQ(st->rows_out, static_cast<int64_t>(rows.size()) - (n0 - 2));
    std::string out_header;
    std::vector<std::string> out = csv_rows(o.out_csv, &out_header);
    EXPECT_EQ(out_header, header);
    ASSERT_EQ(out.size(), rows.size() - static_cast<size_t>(n0 - 2));
    EXPECT_EQ(out[0], rows[0]);
    EXPECT_EQ(out[1], rows[static_cast<size_t>(n0 - 1)]);
    EXPECT_TRUE(std::equal(out.begin() + 2, out.end(), rows.begin() + n0));
    auto report = nlohmann::json::parse(slurp(o.out_csv + ".report.json"));
    EXPECT_EQ(report["per_episode"][1]["status"], "refused");
    EXPECT_EQ(report["per_episode"][1]["error"], "row_not_a_candidate");
    EXPECT_EQ(report["per_episode"][2]["status"], "no_response");
}

// Random responses, valid and broken: every output row is an input row, refused episodes keep every
// row, applied ones exactly the rows asked for.
TEST(VlmApply, NeverWritesARowThatWasNotACandidate) {
    ScratchDir dir;
    testing::extract("libero", "keysteps/synthetic_episodes.json", dir / "ks");
    const std::string csv = dir / "ks/triplets_manifest.csv";
    std::vector<std::string> rows = csv_rows(csv);
    std::mt19937 rng(11);
    ASSERT_TRUE(make_dirs(dir / "resp").ok());
    const int episodes = 42;
    for (int e = 0; e < episodes; ++e) {
        std::string list;
        int n = static_cast<int>(rng() % 6);
        for (int i = 0; i < n; ++i) list += (i ? "," : "") + std::to_string(static_cast<int>(rng() % (rows.size() + 5)) - 2);
        const char* shapes[] = {"{\"filtered_ok\": true, \"problems\": [], \"kept_rows\": [%s]}",
                                "{\"filtered_ok\": %s, \"problems\": [], \"kept_rows\": []}",
                                "{\"kept_rows\": [%s]}", "{\"filtered_ok\": true, \"problems\": [], \"kept_rows\": [%s, 1.5]}"};
        char buf[512];
        std::snprintf(buf, sizeof buf, shapes[rng() % 4], list.c_str());
        write(dir / ("resp/episode_" + std::to_string(e) + ".json"), buf);
    }
    VlmApplyOptions o;
    o.csv = csv;
    o.responses_dir = dir / "resp";
    o.out_csv = dir / "filtered.csv";
    auto st = apply_vlm_responses(o);
    ASSERT_TRUE(st.ok()) << st.message();
    std::vector<std::string> out = csv_rows(o.out_csv);
    std::multiset<std::string> in(rows.begin(), rows.end());
    for (const std::string& r : out) EXPECT_TRUE(in.count(r)) << r;
    auto report = nlohmann::json::parse(slurp(o.out_csv + ".report.json"));
    int64_t kept = 0;
    for (const auto& ep : report["per_episode"]) {
        if (ep["status"] != "applied") {
            EXPECT_EQ(ep["dropped"], 0);
        }
        kept += ep["kept"].get<int64_t>();
    }
    EXPECT_EQ(kept, static_cast<int64_t>(out.size()));
    EXPECT_GT(st->refused, 0);
}

}  // namespace
}  // namespace svla::tools::keysteps
