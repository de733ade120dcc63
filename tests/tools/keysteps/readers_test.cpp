// The episode readers: the three bundled forms of the BridgeData episodes (JSON, .npz, TFRecord) must
// give the same episodes; CSV round-trips; deflated and zip64 .npz members; every framing and CRC
// check refuses damaged input with a message that names the place.
#include <gtest/gtest.h>

#include <fstream>
#include <sstream>

#include "tests/support/test_paths.h"
#include "tools/keysteps/episode.h"
#include "tools/keysteps/pyformat.h"
#include "tools/keysteps/textio.h"

namespace svla::tools::keysteps {
namespace {

const std::string kBridge = "bridge_v1_octo_debug/";
const std::string kTfrecord = kBridge + "bridge_dataset-train.tfrecord-00000-of-00001";

std::vector<Episode> read_all(const std::string& path, ReadOptions o = {}) {
    std::vector<Episode> eps;
    Status s = read_episodes(path, o, [&](Episode& e) {
        eps.push_back(e);
        return Status();
    });
    EXPECT_TRUE(s.ok()) << s.message();
    return eps;
}

Status read_bytes(const std::string& bytes, InputFormat fmt, int* count = nullptr) {
    auto src = memory_source(bytes.data(), bytes.size(), "test");
    ReadOptions o;
    o.format = fmt;
    int n = 0;
    Status s = read_episodes(*src, o, [&](Episode&) {
        ++n;
        return Status();
    });
    if (count) *count = n;
    return s;
}

std::string slurp(const std::string& path) { return read_file(path, 64u << 20).value(); }

TEST(Readers, BridgeFormsAgree) {
    auto json = read_all(test::data_path(kBridge + "episodes.json"));
    auto npz = read_all(test::data_path(kBridge + "episodes.npz"));
    ReadOptions with_images;
    with_images.load_image_bytes = true;
    auto tfr = read_all(test::data_path(kTfrecord), with_images);
    ASSERT_EQ(json.size(), 25u);
    ASSERT_EQ(npz.size(), 25u);
    ASSERT_EQ(tfr.size(), 25u);
    for (size_t i = 0; i < json.size(); ++i) {
        SCOPED_TRACE(i);
        EXPECT_EQ(json[i].index, static_cast<int64_t>(i));
        EXPECT_EQ(json[i].steps, 10);
        EXPECT_EQ(json[i].dims, 7);
        EXPECT_EQ(json[i].action, npz[i].action);  // float32 widened exactly in all three
        EXPECT_EQ(json[i].action, tfr[i].action);
        EXPECT_EQ(json[i].instruction, npz[i].instruction);
        EXPECT_EQ(json[i].instruction, tfr[i].instruction);
        EXPECT_EQ(json[i].source_id, npz[i].source_id);
        EXPECT_EQ(json[i].source_id, tfr[i].source_id);
        ASSERT_EQ(json[i].image_paths.size(), 10u);
        ASSERT_EQ(tfr[i].image_jpeg.size(), 10u);
        // The TFRecord's JPEG bytes are the frames/ files.
        EXPECT_EQ(tfr[i].image_jpeg[3], slurp(test::data_path(kBridge + json[i].image_paths[3])));
    }
    EXPECT_EQ(json[0].instruction, "put cup from counter or drying rack into sink");
}

TEST(Readers, LimitStopsEarly) {
    ReadOptions o;
    o.limit = 3;
    for (const std::string f : {"episodes.json", "episodes.npz", "bridge_dataset-train.tfrecord-00000-of-00001"})
        EXPECT_EQ(read_all(test::data_path(kBridge + f), o).size(), 3u) << f;
}

TEST(Readers, CompressedAndZip64Npz) {
    auto json = read_all(test::data_path(kBridge + "episodes.json"));
    auto deflated = read_all(test::data_path("keysteps/bridge_first3_compressed.npz"));
    ASSERT_EQ(deflated.size(), 3u);
    EXPECT_EQ(deflated[0].action, json[0].action);
    EXPECT_EQ(deflated[1].steps, 7);  // lengths = [10, 7, 10]
    EXPECT_EQ(deflated[1].action, std::vector<double>(json[1].action.begin(), json[1].action.begin() + 49));
    EXPECT_EQ(deflated[2].image_paths, json[2].image_paths);
    EXPECT_EQ(deflated[2].instruction, json[2].instruction);
    auto zip64 = read_all(test::data_path("keysteps/bridge_first3_zip64.npz"));
    ASSERT_EQ(zip64.size(), 3u);
    EXPECT_EQ(zip64[2].action, json[2].action);
    EXPECT_EQ(zip64[1].instruction, json[1].instruction);  // |S strings
}

TEST(Readers, NpzDamageIsReported) {
    std::string z = slurp(test::data_path(kBridge + "episodes.npz"));
    std::string bad = z;
    bad[200] ^= 0x40;  // inside action.npy's data
    Status s = read_bytes(bad, InputFormat::kNpz);
    EXPECT_EQ(s.code(), ErrorCode::kCorrupt);
    EXPECT_NE(std::string(s.message()).find("CRC-32"), std::string::npos) << s.message();
    s = read_bytes(z.substr(0, z.size() / 2), InputFormat::kNpz);
    EXPECT_EQ(s.code(), ErrorCode::kCorrupt) << s.message();
    std::string deflated = slurp(test::data_path("keysteps/bridge_first3_compressed.npz"));
    deflated[60] ^= 0xFF;  // inside the first deflate stream
    EXPECT_FALSE(read_bytes(deflated, InputFormat::kNpz).ok());
}

TEST(Readers, Crc32cKnownValue) {
    EXPECT_EQ(crc32c("123456789", 9), 0xE3069283u);  // RFC 3720 check value
}

TEST(Readers, TfrecordDamageIsReported) {
    std::string t = slurp(test::data_path(kTfrecord));
    std::string data_flip = t;
    data_flip[5000] ^= 1;
    Status s = read_bytes(data_flip, InputFormat::kTfrecord);
    EXPECT_NE(std::string(s.message()).find("record 0 at byte 0: data CRC-32C mismatch"), std::string::npos) << s.message();
    std::string len_flip = t;
    len_flip[2] ^= 1;
    s = read_bytes(len_flip, InputFormat::kTfrecord);
    EXPECT_NE(std::string(s.message()).find("length CRC-32C mismatch"), std::string::npos) << s.message();
    int n = 0;
    s = read_bytes(t.substr(0, t.size() - 10), InputFormat::kTfrecord, &n);
    EXPECT_EQ(s.code(), ErrorCode::kCorrupt);
    EXPECT_EQ(n, 24);  // every complete record before the damage was delivered
    EXPECT_NE(std::string(s.message()).find("record 24"), std::string::npos) << s.message();
}

std::string bridge_as_csv(const std::vector<Episode>& eps) {
    std::string csv = "episode_id,step,language_instruction,image";
    for (int d = 0; d < 7; ++d) csv += ",action_" + std::to_string(d);
    csv += "\n";
    for (const Episode& e : eps)
        for (int t = 0; t < e.steps; ++t) {
            csv += "ep" + std::to_string(e.index) + "," + std::to_string(t) + ",";
            append_csv_field(csv, e.instruction + ", quoted");
            csv += "," + e.image_paths[static_cast<size_t>(t)];
            for (int d = 0; d < 7; ++d) {
                csv += ",";
                append_py_repr(csv, e.at(t, d));
            }
            csv += "\r\n";
        }
    return csv;
}

TEST(Readers, CsvRoundTrip) {
    auto json = read_all(test::data_path(kBridge + "episodes.json"));
    std::string csv = bridge_as_csv(json);
    auto src = memory_source(csv.data(), csv.size(), "bridge.csv");
    std::vector<Episode> back;
    ASSERT_TRUE(read_episodes(*src, {}, [&](Episode& e) {
                    back.push_back(e);
                    return Status();
                }).ok());
    ASSERT_EQ(back.size(), json.size());
    for (size_t i = 0; i < back.size(); ++i) {
        EXPECT_EQ(back[i].action, json[i].action);  // repr round-trips exactly
        EXPECT_EQ(back[i].instruction, json[i].instruction + ", quoted");
        EXPECT_EQ(back[i].image_paths, json[i].image_paths);
        EXPECT_EQ(back[i].source_id, "ep" + std::to_string(i));
    }
}

TEST(Readers, CsvErrorsNameTheLine) {
    const std::string head = "episode_id,step,action_0,action_1\n";
    struct Case {
        std::string body, needle;
    } cases[] = {
        {"a,0,1,2\nb,0,1,2\na,1,1,2\n", "not contiguous"},
        {"a,0,1,x\n", "is not a number"},
        {"a,0,1\n", "has 3 fields"},
        {"a,0,1,2\na,2,1,2\n", "should be 1"},
        {"a,0,\"1,2\n", "unterminated"},
    };
    for (const Case& c : cases) {
        Status s = read_bytes(head + c.body, InputFormat::kCsv);
        EXPECT_FALSE(s.ok()) << c.body;
        EXPECT_NE(std::string(s.message()).find(c.needle), std::string::npos) << s.message();
    }
    EXPECT_NE(std::string(read_bytes("x,y\n1,2\n", InputFormat::kCsv).message()).find("episode_id"), std::string::npos);
}

TEST(Readers, JsonErrorsAreClear) {
    struct Case {
        std::string text, needle;
    } cases[] = {
        {"{\"episodes\": [{\"action\": [[1,2],[3]]}]}", "row 1 has 1 values"},
        {"{\"episodes\": [{\"language_instruction\": \"x\"}]}", "has no 'action'"},
        {"{\"episodes\": [{\"action\": [[1,\"a\"]]}]}", "is not a number"},
        {"{\"episodes\": {}}", "must be a list"},
        {"{\"episodes\": [{\"action\": [[1]]}", "JSON error"},
        {"[1, 2]", "must be an object"},
        {"{\"other\": 1}", "no 'episodes' list"},
        {"{\"episodes\": [{\"action\": [[1]], \"image_0_files\": [\"a\", \"b\"], \"x\": {\"y\": [1]}}]}", ""},
    };
    for (const Case& c : cases) {
        Status s = read_bytes(c.text, InputFormat::kJson);
        if (c.needle.empty()) {
            EXPECT_TRUE(s.ok()) << s.message();  // extra paths are cut to T; unknown keys skipped
            continue;
        }
        EXPECT_FALSE(s.ok()) << c.text;
        EXPECT_NE(std::string(s.message()).find(c.needle), std::string::npos) << s.message();
    }
}

TEST(Readers, FormatGuess) {
    const uint8_t zip[4] = {'P', 'K', 3, 4};
    EXPECT_EQ(guess_format("x.bin", zip, 4), InputFormat::kNpz);
    const uint8_t js[3] = {' ', '\n', '{'};
    EXPECT_EQ(guess_format("x.bin", js, 3), InputFormat::kJson);
    EXPECT_EQ(guess_format("a/bridge.tfrecord-00000-of-00001", js, 0), InputFormat::kTfrecord);
    EXPECT_EQ(guess_format("a.csv", zip, 4), InputFormat::kCsv);
}

}  // namespace
}  // namespace svla::tools::keysteps
