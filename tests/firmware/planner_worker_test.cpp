// svla-test: cross-first-cpu (a planner run per test; the kernels it runs are covered per CPU elsewhere)
// The executive's planner worker (planner.enabled, firmware/planner_worker.h) with a small synthetic
// StructVLA model that carries a random VQ decoder (`svla-convert --synthetic bridge-tiny
// --vq-decoder`), real BridgeData frames, the simulated robot, in simulated time:
//   * the foresight is produced (a JPEG of the decoder's size), logged as a trace event, and received
//     by a second DDS participant on rt/svla/foresight as sensor_msgs/CompressedImage;
//   * the control loop does exactly what it does without the planner: the same cycles, chunks,
//     actions, zero deadline misses and the same final joint positions, run for run;
//   * the context is the frames the worker has seen (planner.context_frames, planner.context_stride):
//     the prompt carries exactly their codes, oldest first, and keeping them allocates nothing;
//   * a model without the VQ decoder is refused with the command that makes one;
//   * the planner: block is read and checked like the others.
// Timing (jitter with and without the planner in real time) is measured by
// tests/firmware/planner_run_test.sh and reported, never asserted.
#include <gtest/gtest.h>

#include <algorithm>
#include <atomic>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <mutex>
#include <sstream>
#include <vector>

#include "hal/camera/frame.h"
#include "hal/dds/messages.h"
#include "hal/dds/names.h"
#include "hal/dds/participant.h"
#include "firmware/planner_worker.h"
#include "tests/firmware/executive_world.h"
#include "tests/support/alloc_counter.h"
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

// Emu3's visual ids (VocabLayout: visual_base 151 854, 32 768 of them): the prompt's frame codes.
std::vector<std::int32_t> visual_ids(const firmware::PlannerWorker& w) {
    constexpr std::int32_t kVisualBase = 151854, kVisualCount = 32768;
    std::vector<std::int32_t> out;
    for (int i = 0; i < w.last_prompt_length(); ++i) {
        const std::int32_t id = w.last_prompt()[i];
        if (id >= kVisualBase && id < kVisualBase + kVisualCount) out.push_back(id);
    }
    return out;
}

std::vector<std::string> bridge_frame_files() {
    std::vector<std::string> files;
    for (const auto& e : std::filesystem::directory_iterator(bridge_frames()))
        if (e.path().extension() == ".jpg") files.push_back(e.path().string());
    std::sort(files.begin(), files.end());
    return files;
}

// Publishes file `path` as frame set `id` into the worker's handoff.
void publish_frame(svla::LatestValue<firmware::FrameSet>& frames, const std::string& path, std::uint64_t id) {
    std::ifstream in(path, std::ios::binary);
    const std::vector<std::uint8_t> bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    firmware::FrameSet& set = frames.back();
    set.n_views = 1;
    ASSERT_TRUE(set.views[0].assign(bytes.data(), bytes.size(), path.c_str()).ok());
    set.status[0] = Status();
    set.id = id;
    frames.publish();
}

struct DirectWorker {
    firmware::EventLog log;
    svla::LatestValue<firmware::FrameSet> frames;
    std::unique_ptr<firmware::PlannerWorker> worker;
    Status create(const ExecutiveConfig& c) {
        for (firmware::FrameSet& set : frames.slots()) set.reserve(1, c.frame_bytes);
        auto w = firmware::PlannerWorker::create(c, log, &frames, nullptr);
        if (!w.ok()) return w.status();
        worker = std::move(*w);
        return Status();
    }
};

constexpr std::int64_t kSecond = 1'000'000'000;

TEST(PlannerWorker, TheContextIsTheFramesItHasSeen) {
    const std::string& model = model_with_decoder();
    ASSERT_FALSE(model.empty()) << "svla-convert --synthetic bridge-tiny --vq-decoder failed";
    const std::vector<std::string> files = bridge_frame_files();
    ASSERT_GE(files.size(), 6u);
    ExecutiveConfig c = planner_config(model, true);
    c.dds = false;
    c.planner_greedy = true;
    c.planner_context_frames = 3;
    c.planner_context_stride = 2;
    DirectWorker many;
    ASSERT_TRUE(many.create(c).ok());

    // Frame set 1 alone: the first plan has one context frame (the window grows, as the policy's).
    publish_frame(many.frames, files[0], 1);
    ASSERT_TRUE(many.worker->poll(0)) << many.worker->stats().last_error;
    EXPECT_EQ(many.worker->stats().context_frames, 1);
    // Frame sets 2..6 arrive before the next plan is due: kept, without allocating.
    for (std::uint64_t id = 2; id <= 6; ++id) {
        publish_frame(many.frames, files[id - 1], id);
        AllocCounter allocations;
        EXPECT_FALSE(many.worker->poll(kSecond / 10)) << "a plan before planner.every_s";
        if (AllocCounter::counts_malloc()) {
            EXPECT_EQ(allocations.count(), 0) << "keeping frame set " << id << " allocated";
        }
    }
    ASSERT_TRUE(many.worker->poll(2 * kSecond)) << many.worker->stats().last_error;
    ASSERT_EQ(many.worker->stats().context_frames, 3);
    const std::uint64_t* sets = many.worker->last_context_frame_sets();
    EXPECT_EQ(sets[0], 2u);
    EXPECT_EQ(sets[1], 4u);
    EXPECT_EQ(sets[2], 6u);
    EXPECT_EQ(many.worker->stats().last_frame_set, 6u);

    // Each context frame's codes, as a one-frame worker (the reference's default) sees that frame alone.
    c.planner_context_frames = 1;
    c.planner_context_stride = 1;
    std::vector<std::int32_t> expected;
    for (std::uint64_t id : {2, 4, 6}) {
        DirectWorker one;
        ASSERT_TRUE(one.create(c).ok());
        publish_frame(one.frames, files[id - 1], id);
        ASSERT_TRUE(one.worker->poll(0)) << one.worker->stats().last_error;
        EXPECT_EQ(one.worker->stats().context_frames, 1);
        const std::vector<std::int32_t> codes = visual_ids(*one.worker);
        ASSERT_EQ(codes.size(), static_cast<std::size_t>(one.worker->code_width() * one.worker->code_height()));
        expected.insert(expected.end(), codes.begin(), codes.end());
    }
    EXPECT_EQ(visual_ids(*many.worker), expected) << "the prompt's context is not frame sets 2, 4, 6 in that order";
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
    EXPECT_EQ(c->planner_context_frames, 1) << "inference_vision.py's --context_frames default";
    EXPECT_EQ(c->planner_context_stride, 1);
    EXPECT_TRUE(c->planner_model.empty()) << "the policy's image by default";
    auto ctx = firmware::parse_executive_config(
        (base + "planner: {enabled: true, context_frames: 4, context_stride: 5, model: p.svm}\n").c_str(), "t.yaml", "/base");
    ASSERT_TRUE(ctx.ok()) << ctx.message();
    EXPECT_EQ(ctx->planner_context_frames, 4);
    EXPECT_EQ(ctx->planner_context_stride, 5);
    EXPECT_EQ(ctx->planner_model, "/base/p.svm");
    auto too_far = firmware::parse_executive_config((base + "planner: {enabled: true, context_frames: 8, context_stride: 20}\n").c_str(), "t.yaml");
    ASSERT_FALSE(too_far.ok());
    EXPECT_NE(std::string(too_far.message()).find("keeps 141 frames"), std::string::npos) << too_far.message();
    auto only_planner_model = firmware::parse_executive_config(
        "policy: {backend: replay, replay: {episodes: e.json}}\ncameras:\n  - {name: front, source: files, files: [a.jpg]}\n"
        "planner: {enabled: true, model: p.svm}\n", "t.yaml");
    EXPECT_TRUE(only_planner_model.ok()) << "planner.model alone is enough: " << only_planner_model.message();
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
