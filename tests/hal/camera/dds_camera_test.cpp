// The DDS camera source: JPEG frames published as sensor_msgs/CompressedImage reach newest() intact;
// oversized, corrupt and non-JPEG images are refused with a clear error and the next good frame
// follows. Runs in a private network namespace.
#include <gtest/gtest.h>

#include <fstream>
#include <iterator>
#include <thread>

#include "hal/camera/dds_source.h"
#include "hal/camera/file_source.h"
#include "hal/dds/names.h"
#include "tests/support/netns.h"
#include "tests/support/test_paths.h"

namespace svla::hal::camera {
namespace {

using namespace std::chrono_literals;
using test::wait_until;

std::vector<std::uint8_t> read_all(const std::string& path) {
    std::ifstream f(path, std::ios::binary);
    return {std::istreambuf_iterator<char>(f), std::istreambuf_iterator<char>()};
}

TEST(DdsImageSource, DeliversNewestFramesAndRefusesBadOnes) {
    SVLA_REQUIRE_PRIVATE_NETWORK();
    auto participant = dds::Participant::create({.name = "svla-camera"});
    ASSERT_TRUE(participant.ok()) << participant.message();
    auto source = DdsImageSource::create(**participant, dds::kWristCameraTopic, 16 * 1024, dds::QosProfile::kDefault);
    ASSERT_TRUE(source.ok()) << source.message();
    auto pub = dds::Publisher<dds::CompressedImageType>::create(**participant, dds::kWristCameraTopic);
    ASSERT_TRUE(pub.ok());
    ASSERT_TRUE(wait_until([&] { return (*pub)->matched_readers() > 0; }, 5s));

    const std::string episode = test::data_path("bridge_v1_octo_debug/frames/ep11_put_carrot_on_plate_5/");
    dds::CompressedImageMsg msg;
    msg.format_("jpeg");
    auto send = [&](const std::vector<std::uint8_t>& bytes, int sec) {
        msg.header_().stamp_().sec_(sec);
        msg.data_() = bytes;
        ASSERT_TRUE((*pub)->write(msg).ok());
    };
    Frame frame(16 * 1024);
    auto next = [&]() -> Result<bool> {
        Result<bool> r = false;
        wait_until([&] { r = (*source)->newest(&frame, hal::camera::steady_now_ns()); return !r.ok() || *r; }, 2s);
        return r;
    };

    const auto jpeg0 = read_all(episode + "image_0_t00.jpg");
    send(jpeg0, 100);
    auto r = next();
    ASSERT_TRUE(r.ok() && *r) << r.message();
    EXPECT_EQ(std::vector<std::uint8_t>(frame.data(), frame.data() + frame.size()), jpeg0);
    EXPECT_EQ(frame.info.stamp_ns, 100'000'000'000LL);
    EXPECT_EQ(frame.info.width, 64);

    send(std::vector<std::uint8_t>(20000, 0xFF), 101);  // bigger than the 16 KiB buffers
    r = next();
    ASSERT_FALSE(r.ok());
    EXPECT_EQ(r.error().code(), ErrorCode::kOutOfMemory) << r.message();

    send(std::vector<std::uint8_t>(jpeg0.begin(), jpeg0.begin() + 1500), 102);  // truncated
    r = next();
    ASSERT_FALSE(r.ok());
    EXPECT_EQ(r.error().code(), ErrorCode::kCorrupt) << r.message();
    EXPECT_NE(std::string(r.message()).find(dds::kWristCameraTopic), std::string::npos) << r.message();

    msg.format_("png");
    send(jpeg0, 103);
    r = next();
    ASSERT_FALSE(r.ok());
    EXPECT_EQ(r.error().code(), ErrorCode::kUnsupported) << r.message();

    // Several good frames quickly: the reader gets the newest.
    msg.format_("rgb8; jpeg compressed bgr8");
    for (int t = 1; t <= 5; ++t) send(read_all(episode + "image_0_t0" + std::to_string(t) + ".jpg"), 200 + t);
    ASSERT_TRUE(wait_until([&] { return (*source)->received() >= 9; }, 2s));
    r = (*source)->newest(&frame, hal::camera::steady_now_ns());
    ASSERT_TRUE(r.ok() && *r) << r.message();
    EXPECT_EQ(frame.info.stamp_ns, 205'000'000'000LL);
    EXPECT_EQ(std::vector<std::uint8_t>(frame.data(), frame.data() + frame.size()), read_all(episode + "image_0_t05.jpg"));
    EXPECT_EQ((*source)->rejected(), 3u);
}

}  // namespace
}  // namespace svla::hal::camera
