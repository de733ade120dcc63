// Camera frame sources from files: the structural JPEG check on every bundled Bridge frame and on
// broken ones, the file list, the directory replayed at a rate with newest-frame semantics, and the
// errors for missing, oversized and corrupt input. Reading frames does not allocate.
#include <gtest/gtest.h>

#include <dirent.h>

#include <algorithm>
#include <cstdio>
#include <fstream>
#include <iterator>
#include <vector>

#include "hal/camera/file_source.h"
#include "tests/support/alloc_counter.h"
#include "tests/support/test_paths.h"

namespace svla::hal::camera {
namespace {

const std::string kEpisode = "bridge_v1_octo_debug/frames/ep04_put_carrot_on_plate_2";

std::vector<std::uint8_t> read_all(const std::string& path) {
    std::ifstream f(path, std::ios::binary);
    return {std::istreambuf_iterator<char>(f), std::istreambuf_iterator<char>()};
}

std::string temp_dir(const char* name) {
    const std::string dir = test::build_dir() + "/test-tmp/" + name;
    std::system(("rm -rf '" + dir + "' && mkdir -p '" + dir + "'").c_str());
    return dir;
}

void write_file(const std::string& path, const std::vector<std::uint8_t>& bytes) {
    std::ofstream(path, std::ios::binary).write(reinterpret_cast<const char*>(bytes.data()), std::streamsize(bytes.size()));
}

TEST(JpegCheck, AcceptsEveryBundledBridgeFrame) {
    const std::string root = test::data_path("bridge_v1_octo_debug/frames");
    int checked = 0;
    DIR* top = opendir(root.c_str());
    ASSERT_NE(top, nullptr);
    while (dirent* ep = readdir(top)) {
        if (ep->d_name[0] == '.') continue;
        for (int t = 0; t < 10; ++t) {
            char name[32];
            std::snprintf(name, sizeof name, "/image_0_t%02d.jpg", t);
            const auto bytes = read_all(root + "/" + ep->d_name + name);
            ASSERT_FALSE(bytes.empty());
            auto h = check_jpeg(bytes.data(), bytes.size());
            ASSERT_TRUE(h.ok()) << ep->d_name << name << ": " << h.message();
            EXPECT_EQ(h->width, 64);  // the bundled Bridge frames are 64×64 RGB (Pillow reads all 250 so)
            EXPECT_EQ(h->height, 64);
            EXPECT_EQ(h->components, 3);
            ++checked;
        }
    }
    closedir(top);
    EXPECT_EQ(checked, 250);
}

TEST(JpegCheck, RefusesBrokenFramesWithTheReason) {
    const auto good = read_all(test::data_path(kEpisode + "/image_0_t00.jpg"));
    auto expect_corrupt = [](const std::vector<std::uint8_t>& b, const char* says) {
        auto h = check_jpeg(b.data(), b.size());
        ASSERT_FALSE(h.ok()) << says;
        EXPECT_EQ(h.error().code(), ErrorCode::kCorrupt);
        EXPECT_NE(std::string(h.message()).find(says), std::string::npos) << h.message();
    };
    expect_corrupt(std::vector<std::uint8_t>(good.begin(), good.begin() + good.size() / 2), "EOI");      // truncated
    expect_corrupt(std::vector<std::uint8_t>(good.begin(), good.begin() + 100), "claims");               // cut in a segment
    expect_corrupt(read_all(test::data_path("robot_camera_images/simpler_bridge_sink.png")), "PNG");     // a PNG
    expect_corrupt({0xFF, 0xD8, 0xFF, 0xD9}, "EOI before any scan");
    expect_corrupt({}, "only 0 bytes");
    std::vector<std::uint8_t> zero_size = good;
    for (std::size_t i = 2; i + 8 < zero_size.size(); ++i) {
        if (zero_size[i] == 0xFF && zero_size[i + 1] == 0xC0) {  // SOF0: zero the width
            zero_size[i + 7] = zero_size[i + 8] = 0;
            break;
        }
    }
    expect_corrupt(zero_size, "frame header says");
    // Zero padding after EOI is accepted (some cameras pad to a word).
    std::vector<std::uint8_t> padded = good;
    padded.insert(padded.end(), 3, 0);
    EXPECT_TRUE(check_jpeg(padded.data(), padded.size()).ok());
}

TEST(FileListSource, ReadsInOrderAndReportsMissingOversizedAndCorruptFiles) {
    const std::string dir = temp_dir("file_list");
    const auto good = read_all(test::data_path(kEpisode + "/image_0_t03.jpg"));
    write_file(dir + "/truncated.jpg", std::vector<std::uint8_t>(good.begin(), good.begin() + 2000));
    FileListSource source({test::data_path(kEpisode + "/image_0_t00.jpg"), test::data_path(kEpisode + "/image_0_t03.jpg"),
                           dir + "/missing.jpg", dir + "/truncated.jpg", test::data_path(kEpisode + "/image_0_t01.jpg")});
    Frame frame(64 * 1024);
    auto r = source.newest(&frame, 0);
    ASSERT_TRUE(r.ok() && *r) << r.message();
    EXPECT_STREQ(frame.info.origin, "image_0_t00.jpg");
    EXPECT_EQ(frame.info.sequence, 1u);
    r = source.newest(&frame, 0);
    ASSERT_TRUE(r.ok());
    EXPECT_EQ(std::vector<std::uint8_t>(frame.data(), frame.data() + frame.size()), good);
    r = source.newest(&frame, 0);
    EXPECT_EQ(r.error().code(), ErrorCode::kNotFound);
    EXPECT_NE(std::string(r.message()).find("missing.jpg"), std::string::npos) << r.message();
    r = source.newest(&frame, 0);
    EXPECT_EQ(r.error().code(), ErrorCode::kCorrupt);
    EXPECT_NE(std::string(r.message()).find("truncated.jpg"), std::string::npos) << r.message();
    EXPECT_EQ(frame.size(), 0u);  // a refused frame leaves nothing behind to be used by mistake
    Frame small(1000);
    r = source.newest(&small, 0);
    EXPECT_EQ(r.error().code(), ErrorCode::kOutOfMemory);
    EXPECT_NE(std::string(r.message()).find("1000-byte frame buffer"), std::string::npos) << r.message();
    r = source.newest(&frame, 0);
    EXPECT_EQ(r.error().code(), ErrorCode::kNotFound);  // end of the list
}

// A file list paces itself at its frame rate on the caller's clock (the executive's, possibly
// simulated): one file per period from the first call, stamped with that clock.
TEST(FileListSource, PacesItselfAtItsRateOnTheCallersClock) {
    FileListSource source({test::data_path(kEpisode + "/image_0_t00.jpg"), test::data_path(kEpisode + "/image_0_t01.jpg")},
                          /*loop=*/true, /*fps=*/5.0);
    Frame frame(64 * 1024);
    const std::int64_t t0 = 7'000'000'000LL;
    auto r = source.newest(&frame, t0);
    ASSERT_TRUE(r.ok() && *r) << r.message();
    EXPECT_EQ(frame.info.arrival_ns, t0);
    r = source.newest(&frame, t0 + 199'000'000);
    ASSERT_TRUE(r.ok());
    EXPECT_FALSE(*r);  // not due yet
    r = source.newest(&frame, t0 + 200'000'000);
    ASSERT_TRUE(r.ok() && *r);
    EXPECT_STREQ(frame.info.origin, "image_0_t01.jpg");
    EXPECT_EQ(frame.info.arrival_ns, t0 + 200'000'000);
    r = source.newest(&frame, t0 + 400'000'000);
    ASSERT_TRUE(r.ok() && *r);
    EXPECT_STREQ(frame.info.origin, "image_0_t00.jpg");  // looped
}

TEST(DirectoryReplaySource, ReplaysAtTheRateWithNewestFrameSemantics) {
    auto opened = DirectoryReplaySource::open(test::data_path(kEpisode), 5.0);
    ASSERT_TRUE(opened.ok()) << opened.message();
    auto& source = **opened;
    EXPECT_EQ(source.frame_count(), 10u);
    Frame frame(64 * 1024);
    const std::int64_t t0 = 1'000'000'000;
    auto r = source.newest(&frame, t0);
    ASSERT_TRUE(r.ok() && *r);
    EXPECT_STREQ(frame.info.origin, "image_0_t00.jpg");
    EXPECT_EQ(frame.info.stamp_ns, t0);
    // Nothing new until 200 ms later.
    r = source.newest(&frame, t0 + 199'000'000);
    ASSERT_TRUE(r.ok());
    EXPECT_FALSE(*r);
    r = source.newest(&frame, t0 + 200'000'000);
    ASSERT_TRUE(r.ok() && *r);
    EXPECT_STREQ(frame.info.origin, "image_0_t01.jpg");
    // A slow reader gets the newest frame, not the backlog.
    r = source.newest(&frame, t0 + 1'000'000'000);
    ASSERT_TRUE(r.ok() && *r);
    EXPECT_STREQ(frame.info.origin, "image_0_t05.jpg");
    EXPECT_EQ(frame.info.stamp_ns, t0 + 1'000'000'000);
    EXPECT_EQ(source.skipped(), 3u);
    // Past the end the last frame stays (no loop).
    r = source.newest(&frame, t0 + 10'000'000'000LL);
    ASSERT_TRUE(r.ok() && *r);
    EXPECT_STREQ(frame.info.origin, "image_0_t09.jpg");
    r = source.newest(&frame, t0 + 20'000'000'000LL);
    ASSERT_TRUE(r.ok());
    EXPECT_FALSE(*r);
}

TEST(DirectoryReplaySource, LoopsAndReadsWithoutAllocating) {
    auto opened = DirectoryReplaySource::open(test::data_path(kEpisode), 10.0, /*loop=*/true);
    ASSERT_TRUE(opened.ok());
    Frame frame(64 * 1024);
    int frames = 0;
    test::AllocCounter counter;
    for (std::int64_t t = 0; t < 3'000'000'000LL; t += 50'000'000) {
        auto r = (*opened)->newest(&frame, t);
        ASSERT_TRUE(r.ok()) << r.message();
        frames += *r;
    }
    EXPECT_EQ(counter.count(), 0);
    EXPECT_EQ(frames, 30);
    EXPECT_STREQ(frame.info.origin, "image_0_t09.jpg");
}

TEST(DirectoryReplaySource, RefusesMissingOrEmptyDirectoriesAndBadRates) {
    EXPECT_EQ(DirectoryReplaySource::open("/nonexistent/frames", 5).error().code(), ErrorCode::kNotFound);
    const std::string empty = temp_dir("empty_frames");
    auto r = DirectoryReplaySource::open(empty, 5);
    EXPECT_EQ(r.error().code(), ErrorCode::kNotFound);
    EXPECT_NE(std::string(r.message()).find("no .jpg"), std::string::npos);
    EXPECT_EQ(DirectoryReplaySource::open(test::data_path(kEpisode), 0).error().code(), ErrorCode::kInvalidArgument);
}

}  // namespace
}  // namespace svla::hal::camera
