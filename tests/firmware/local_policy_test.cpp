// svla-test: cross-first-cpu (long under qemu; the kernels it runs are covered per CPU elsewhere)
// The executive with the local runtime Policy: a small synthetic StructVLA-architecture model made by
// `svla-convert --synthetic bridge-tiny` (random weights: its actions carry no skill), camera frames
// replayed from real BridgeData, the simulated robot, in simulated time. Checks that chunks come from
// the model through the whole chain (JPEG decode → VQ → prompt → decoder → FAST → adapter → IK →
// safety filter → CAN), that every command stays inside the limits and the box, that the model's
// profile sets the action convention (action.convention: from_model), and that neither the policy
// steps nor the control loop allocate after start-up.
#include <gtest/gtest.h>

#include <cstdlib>

#include "firmware/local_backend.h"
#include "tests/firmware/executive_world.h"
#include "tests/support/alloc_counter.h"

namespace svla::test {
namespace {

// How much the test runs. On the host: the bridge profile's own 256×256 view, 4 chunks executed
// before counting, then 4000 cycles with at least 3 steps. Under emulation (tests/run.sh's cross
// runs set SVLA_TOOL_PREFIX: qemu-user, where one 256×256 step took 37 s and the test 5.5 min) the
// same chain, checks and allocation count with less work: the one view at the processor's minimum
// 80×80 (svla-convert --view-size; a tenth of the pixels for the VQ and of the prompt's image
// tokens), 2 chunks executed before counting (the first step warms every path), then 2000 cycles
// with at least 1 step. The kernels themselves are covered per emulated CPU by their own tests.
// ThreadSanitizer (make SAN=thread test) takes the emulated workload too: its interest is the threads
// around the step, not the arithmetic inside it, which TSan slows several times over.
struct Workload {
    const char* view_size;  // svla-convert --view-size, or nullptr for the profile's
    std::uint64_t warm_chunks;
    int counted_cycles;
    std::uint64_t min_counted_steps;
};
const Workload& workload() {
    static const Workload host{nullptr, 4, 4000, 3}, emulated{"80x80", 2, 2000, 1};
#if defined(__SANITIZE_THREAD__)
    return emulated;
#else
    return std::getenv("SVLA_TOOL_PREFIX") ? emulated : host;
#endif
}

// Makes the synthetic model once per process.
const std::string& synthetic_model() {
    static const std::string path = [] {
        const std::string out = ::testing::TempDir() + "svla-bridge-tiny.svm";
        const std::string view = workload().view_size ? std::string(" --view-size ") + workload().view_size : std::string();
        const std::string cmd = "SVLA_ROOT='" + repo_root() + "' " + tool_command("svla-convert") + " --synthetic bridge-tiny" + view +
                                " --data '" + data_path("") + "' -o '" + out + "' > '" + out + ".log' 2>&1";
        return std::system(cmd.c_str()) == 0 ? out : std::string();
    }();
    return path;
}

ExecutiveConfig local_config(const std::string& model) {
    ExecutiveConfig c = sim_config();
    c.backend = firmware::PolicyBackendKind::kLocal;
    c.model = model;
    c.instruction = "put carrot on plate";
    c.convention_from_model = true;
    std::snprintf(c.convention.name, sizeof c.convention.name, "unset");
    firmware::CameraConfig cam;
    cam.kind = firmware::CameraKind::kDirectory;
    cam.path = bridge_frames();
    cam.fps = 5;
    c.cameras.push_back(cam);
    c.chunk_max_age_ms = 5000;
    return c;
}

TEST(LocalPolicy, SyntheticModelDrivesTheSimulatedArmWithinTheLimits) {
    const std::string& model = synthetic_model();
    ASSERT_FALSE(model.empty()) << "svla-convert --synthetic bridge-tiny failed";
    SimExecutive w;
    Status s = w.create(local_config(model));
    ASSERT_TRUE(s.ok()) << s.message();
    ASSERT_TRUE(w.boot().ok());
    EXPECT_STREQ(w.ex->config().convention.name, "bridge") << "the model's profile did not set the convention";
    ASSERT_TRUE(w.run_until([&] { return w.ex->controller().stats().chunks_executed >= workload().warm_chunks; }, 20000))
        << w.checker->first_violation() << "; policy: " << w.ex->worker().stats().last_error;
    const firmware::PolicyStats& ps = w.ex->worker().stats();
    // Every step from here on, and the control loop around it, without an allocation.
    const std::uint64_t steps0 = ps.steps;
    std::int64_t allocations = 0;
    {
        AllocCounter counter;
        ASSERT_TRUE(w.run(workload().counted_cycles)) << w.checker->first_violation();
        allocations = counter.count();
    }
    const std::uint64_t steps = ps.steps - steps0;
    EXPECT_GE(steps, workload().min_counted_steps);
    EXPECT_EQ(allocations, 0) << "the policy step or the control loop allocated";
    EXPECT_EQ(w.checker->violations(), 0);
    EXPECT_EQ(w.ex->controller().filter().stats().violations, 0);
    bool prefill = false, decode = false;
    for (int i = 0; i < ps.n_stages; ++i) {
        prefill |= ps.stages[i] == firmware::Stage::kPrefill;
        decode |= ps.stages[i] == firmware::Stage::kDecode;
    }
    EXPECT_TRUE(prefill && decode);
    std::string stages;
    for (int i = 0; i < ps.n_stages; ++i) {
        char b[64];
        std::snprintf(b, sizeof b, " %s %.2f", firmware::stage_name(ps.stages[i]), ps.stage_ms[i].percentile(0.5));
        stages += b;
    }
    std::printf("[ figures  ] synthetic bridge-tiny through the runtime Policy: %llu steps, %llu failed, %llu chunks executed; "
                "%lld allocations over %llu steps + %d cycles; view %s; stage p50 [ms]:%s\n",
                (unsigned long long)ps.steps, (unsigned long long)ps.failures,
                (unsigned long long)w.ex->controller().stats().chunks_executed, (long long)allocations, (unsigned long long)steps,
                workload().counted_cycles, workload().view_size ? workload().view_size : "256x256", stages.c_str());
}

TEST(LocalPolicy, ViewCountMustMatchTheModel) {
    const std::string& model = synthetic_model();
    ASSERT_FALSE(model.empty());
    ExecutiveConfig c = local_config(model);
    c.cameras.push_back(c.cameras[0]);
    std::snprintf(c.cameras[1].name, sizeof c.cameras[1].name, "wrist");
    SimExecutive w;
    Status s = w.create(c);
    ASSERT_FALSE(s.ok());
    EXPECT_NE(std::string(s.message()).find("view"), std::string::npos) << s.message();
}

}  // namespace
}  // namespace svla::test
