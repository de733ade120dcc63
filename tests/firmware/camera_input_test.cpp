// svla tests — the executive's camera input: a recorded episode replayed one file per policy step
// (cameras[].advance: step) hands over each file once, in order, only when asked, then says the
// episode ended; a time-paced replay keeps its frame-rate semantics.
#include <gtest/gtest.h>

#include <cstring>
#include <string>

#include "firmware/camera_input.h"
#include "tests/support/test_paths.h"

namespace svla::firmware {
namespace {

const char* kEpisode = "bridge_v1_octo_debug/frames/ep17_put_carrot_on_plate_6";

ExecutiveConfig one_camera(bool per_step) {
    ExecutiveConfig c;
    CameraConfig cam;
    cam.kind = CameraKind::kDirectory;
    cam.path = test::data_path(kEpisode);
    cam.loop = false;
    cam.advance_per_step = per_step;
    c.cameras.push_back(cam);
    return c;
}

std::string file_of(const FrameSet& s) {
    const std::string origin = s.views[0].info.origin;
    return origin.substr(origin.find_last_of('/') + 1);
}

TEST(CameraInput, PerStepReplayHandsOverEachFileOnceInOrderWhenAsked) {
    auto in = CameraInput::create(one_camera(true), nullptr);
    ASSERT_TRUE(in.ok()) << in.message();
    CameraInput& cams = **in;
    EXPECT_TRUE(cams.steps_frames());
    std::string seen[10];
    for (int step = 0; step < 10; ++step) {
        // Many polls, far apart in time: still exactly one set per request.
        for (int p = 0; p < 5; ++p) cams.poll(std::int64_t(step * 5 + p) * 1'000'000'000);
        const FrameSet* set = cams.frames().take();
        ASSERT_NE(set, nullptr) << "step " << step;
        ASSERT_TRUE(set->status[0].ok()) << set->status[0].message();
        seen[step] = file_of(*set);
        EXPECT_EQ(cams.frames().take(), nullptr) << "a second set without a request at step " << step;
        cams.request_frame();
    }
    for (int step = 1; step < 10; ++step) EXPECT_LT(seen[step - 1], seen[step]) << "files in name order, none repeated";
    EXPECT_EQ(seen[0], "image_0_t00.jpg");
    EXPECT_EQ(seen[9], "image_0_t09.jpg");
    // The next request meets the end of the episode: an error in the view's slot, not a frame.
    cams.poll(100'000'000'000);
    const FrameSet* end = cams.frames().take();
    ASSERT_NE(end, nullptr);
    EXPECT_FALSE(end->status[0].ok());
}

TEST(CameraInput, TimePacedReplayIgnoresRequests) {
    auto in = CameraInput::create(one_camera(false), nullptr);
    ASSERT_TRUE(in.ok()) << in.message();
    CameraInput& cams = **in;
    EXPECT_FALSE(cams.steps_frames());
    cams.poll(0);
    const FrameSet* first = cams.frames().take();
    ASSERT_NE(first, nullptr);
    EXPECT_EQ(file_of(*first), "image_0_t00.jpg");
    cams.poll(1'000'000);  // 1 ms later at 5 fps: no new frame, asked or not
    EXPECT_EQ(cams.frames().take(), nullptr);
    cams.poll(1'000'000'000);  // 1 s later: frame 5 (newest-frame semantics skip 1-4)
    const FrameSet* later = cams.frames().take();
    ASSERT_NE(later, nullptr);
    EXPECT_EQ(file_of(*later), "image_0_t05.jpg");
}

}  // namespace
}  // namespace svla::firmware
