// svla-test: cross-first-cpu (a planner run per test; the kernels it runs are covered per CPU elsewhere)
// The executive's planner worker (planner.enabled, firmware/planner_worker.h) with a small synthetic
// StructVLA model that carries a random VQ decoder (`svla-convert --synthetic bridge-tiny
// --vq-decoder`), real BridgeData frames, the simulated robot, in simulated time:
//   * the foresight is produced (a JPEG of the decoder's size), logged as a trace event, and received
//     by a second DDS participant on rt/svla/foresight as sensor_msgs/CompressedImage;
//   * the control loop does exactly what it does without the planner: the same cycles, chunks,
//     actions, zero deadline misses and the same final joint positions, run for run;
//   * a model without the VQ decoder is refused with the command that makes one;
//   * the planner: block is read and checked like the others.
// Timing (jitter with and without the planner in real time) is measured by
// tests/firmware/planner_run_test.sh and reported, never asserted.
#include <gtest/gtest.h>

#include <atomic>
#include <cstdlib>
#include <fstream>
#include <mutex>
#include <sstream>
#include <vector>

#include "hal/camera/frame.h"
#include "hal/dds/messages.h"
#include "hal/dds/names.h"
#include "hal/dds/participant.h"
#include "tests/firmware/executive_world.h"
#include "tests/support/netns.h"

namespace svla::test {
namespace {

std::string convert(const char* name, const char* extra) {
    const std::string out = ::testing::TempDir() + name;
    const std::string cmd = "SVLA_ROOT='" + repo_root() + "' " + tool_command("svla-convert") + " --synthetic bridge-tiny " + extra +
                            " --data '" + data_path("") + "' -o '" + out + "' > '" + out + ".log' 2>&1";
    return std::system(cmd.c_str()) == 0 ? out : std::string();
}

// Made once per process.
const std::string& model_with_decoder() {
    static const std::string path = convert("svla-bridge-tiny-vqdec.svm", "--vq-decoder");
    return path;
}

ExecutiveConfig planner_config(const std::string& model, bool planner) {
    ExecutiveConfig c = sim_config();
    c.backend = firmware::PolicyBackendKind::kLocal;
    c.model = model;
    c.instruction = "put carrot on plate";
    std::snprintf(c.convention.name, sizeof c.convention.name, "bridge");
    action_convention_preset("bridge", &c.convention);
    firmware::CameraConfig cam;
    cam.kind = firmware::CameraKind::kDirectory;
    cam.path = bridge_frames();
    cam.fps = 5;
    c.cameras.push_back(cam);
    c.chunk_max_age_ms = 5000;
    c.planner = planner;
    c.planner_frames = 1;
    c.planner_every_s = 1.0;
    c.dds = true;
    c.dds_loopback_only = true;
    return c;
}

struct RunResult {
    firmware::ControlStats control;
    hal::arm::JointVector q{};
    std::uint64_t plans = 0;
};

constexpr int kCycles = 2500;  // 2.5 s of simulated time at 1 kHz: two or three plans, a few policy steps

TEST(PlannerWorker, PublishesTheForesightAndLeavesTheControlLoopAsItIs) {
    SVLA_REQUIRE_PRIVATE_NETWORK();
    SVLA_SKIP_TWO_PARTICIPANTS_UNDER_EMULATION();
    const std::string& model = model_with_decoder();
    ASSERT_FALSE(model.empty()) << "svla-convert --synthetic bridge-tiny --vq-decoder failed";

    // A viewer on rt/svla/foresight (its own participant, as a ROS 2 node would be).
    auto viewer = hal::dds::Participant::create({.name = "svla-foresight-viewer"});
    ASSERT_TRUE(viewer.ok()) << viewer.message();
    std::mutex mu;
    std::vector<std::uint8_t> received;
    std::string format, frame_id;
    std::atomic<int> samples{0};
    auto sub = hal::dds::Subscriber<hal::dds::CompressedImageType>::create(
        **viewer, hal::dds::kForesightTopic, hal::dds::QosProfile::kLatched,
        [&](const hal::dds::CompressedImageMsg& m, const hal::dds::fdds::SampleInfo&) {
            std::lock_guard<std::mutex> lock(mu);
            received.assign(m.data_().begin(), m.data_().end());
            format = m.format_().c_str();
            frame_id = m.header_().frame_id_().c_str();
            samples.fetch_add(1);
        });
    ASSERT_TRUE(sub.ok()) << sub.message();

    RunResult runs[2];
    const std::string trace = ::testing::TempDir() + "svla-planner-trace.csv";
    for (int planner = 0; planner < 2; ++planner) {
        ExecutiveConfig c = planner_config(model, planner == 1);
        if (planner) c.trace_path = trace;
        SimExecutive w;
        Status s = w.create(c);
        ASSERT_TRUE(s.ok()) << s.message();
        ASSERT_EQ(w.ex->planner() != nullptr, planner == 1);
        ASSERT_TRUE(w.boot().ok());
        ASSERT_TRUE(w.run(kCycles)) << w.checker->first_violation();
        runs[planner].control = w.ex->controller().stats();
        runs[planner].q = w.ex->controller().filter().last_command().q;
        if (planner) {
            const firmware::PlannerStats& ps = w.ex->planner()->stats();
            runs[planner].plans = ps.plans;
            EXPECT_GE(ps.plans, 2u) << ps.last_error;
            EXPECT_EQ(ps.failures, 0u) << ps.last_error;
            EXPECT_EQ(ps.frames, ps.plans);
            ASSERT_GT(ps.last_jpeg_bytes, 0u);
            auto header = hal::camera::check_jpeg(w.ex->planner()->last_jpeg(), ps.last_jpeg_bytes);
            ASSERT_TRUE(header.ok()) << header.message();
            EXPECT_EQ(header->width, w.ex->planner()->image_width());
            EXPECT_EQ(header->height, w.ex->planner()->image_height());
            EXPECT_EQ(header->width, 8 * w.ex->planner()->code_width());
            // The newest foresight reaches the viewer (latched: even when it matched late).
            ASSERT_TRUE(wait_until([&] { return samples.load() >= 1; }, std::chrono::milliseconds(10000))) << "nothing on rt/svla/foresight";
            ASSERT_TRUE(wait_until(
                [&] {
                    std::lock_guard<std::mutex> lock(mu);
                    return received.size() == ps.last_jpeg_bytes;
                },
                std::chrono::milliseconds(5000)));
            std::lock_guard<std::mutex> lock(mu);
            EXPECT_EQ(format, "jpeg");
            EXPECT_EQ(frame_id, "svla_foresight");
            EXPECT_TRUE(std::equal(received.begin(), received.end(), w.ex->planner()->last_jpeg())) << "the viewer got another image";
            std::printf("[ figures  ] planner on bridge-tiny (32x32 codes, 256x256 px): %llu plans in %d simulated cycles, plan p50 %.0f ms, "
                        "VQ decode p50 %.0f ms, JPEG %zu bytes; %d sample(s) on rt/svla/foresight\n",
                        (unsigned long long)ps.plans, kCycles, ps.plan_ms.percentile(0.5), ps.decode_ms.percentile(0.5), ps.last_jpeg_bytes,
                        samples.load());
        }
    }
    // The control loop is the same with the planner as without it.
    const firmware::ControlStats& off = runs[0].control;
    const firmware::ControlStats& on = runs[1].control;
    EXPECT_EQ(on.cycles, off.cycles);
    EXPECT_EQ(off.deadline_misses, 0u);
    EXPECT_EQ(on.deadline_misses, 0u);
    EXPECT_GE(off.chunks_executed, 1u);
    EXPECT_EQ(on.chunks_received, off.chunks_received);
    EXPECT_EQ(on.chunks_executed, off.chunks_executed);
    EXPECT_EQ(on.actions_executed, off.actions_executed);
    EXPECT_EQ(on.refused(), off.refused());
    for (int j = 0; j < 7; ++j) EXPECT_EQ(runs[1].q[j], runs[0].q[j]) << "joint " << j + 1 << " differs with the planner on";

    // Each foresight is a trace event.
    std::ifstream in(trace);
    std::stringstream text;
    text << in.rdbuf();
    std::size_t rows = 0;
    for (std::size_t at = text.str().find(",foresight,"); at != std::string::npos; at = text.str().find(",foresight,", at + 1)) ++rows;
    EXPECT_EQ(rows, runs[1].plans) << "foresight rows in " << trace;
}

TEST(PlannerWorker, AModelWithoutTheVqDecoderIsRefused) {
    const std::string model = convert("svla-bridge-tiny-novq.svm", "");
    ASSERT_FALSE(model.empty());
    ExecutiveConfig c = planner_config(model, true);
    c.dds = false;
    SimExecutive w;
    Status s = w.create(c);
    ASSERT_FALSE(s.ok());
    EXPECT_NE(std::string(s.message()).find("no VQ decoder"), std::string::npos) << s.message();
    EXPECT_NE(std::string(s.message()).find("--vq-decoder"), std::string::npos) << s.message();
}

TEST(PlannerWorker, TheConfigBlockIsReadAndChecked) {
    const std::string base =
        "policy: {backend: local, model: m.svm}\n"
        "cameras:\n  - {name: front, source: files, files: [a.jpg]}\n";
    auto c = firmware::parse_executive_config(
        (base + "planner: {enabled: true, frames: 2, every_s: 3.5, sampling: greedy, threads: 2, save_dir: out}\n").c_str(), "t.yaml", "/base");
    ASSERT_TRUE(c.ok()) << c.message();
    EXPECT_TRUE(c->planner);
    EXPECT_EQ(c->planner_frames, 2);
    EXPECT_DOUBLE_EQ(c->planner_every_s, 3.5);
    EXPECT_TRUE(c->planner_greedy);
    EXPECT_EQ(c->planner_threads, 2);
    EXPECT_EQ(c->planner_save_dir, "/base/out");
    auto d = firmware::parse_executive_config(base.c_str(), "t.yaml");
    ASSERT_TRUE(d.ok());
    EXPECT_FALSE(d->planner) << "the planner is off by default";
    EXPECT_FALSE(d->planner_greedy) << "the reference samples";

    auto bad = firmware::parse_executive_config((base + "planner: {enabled: true, sampling: beam}\n").c_str(), "t.yaml");
    ASSERT_FALSE(bad.ok());
    EXPECT_NE(std::string(bad.message()).find("planner.sampling"), std::string::npos) << bad.message();
    auto frames = firmware::parse_executive_config((base + "planner: {enabled: true, frames: 0}\n").c_str(), "t.yaml");
    ASSERT_FALSE(frames.ok());
    EXPECT_NE(std::string(frames.message()).find("planner.frames"), std::string::npos) << frames.message();
    auto unknown = firmware::parse_executive_config((base + "planner: {enable: true}\n").c_str(), "t.yaml");
    EXPECT_FALSE(unknown.ok());
    auto no_camera = firmware::parse_executive_config("policy: {backend: replay, replay: {episodes: e.json}}\nplanner: {enabled: true}\n", "t.yaml");
    ASSERT_FALSE(no_camera.ok());
    EXPECT_NE(std::string(no_camera.message()).find("planner.enabled needs"), std::string::npos) << no_camera.message();
}

}  // namespace
}  // namespace svla::test
