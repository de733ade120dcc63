// Zero heap allocations after start-up in the control loop and the policy step, counted over whole
// runs of the executive with svla::test::AllocCounter (which counts every thread of the process):
//  * in simulated time: camera polls (real Bridge JPEGs from a directory), policy steps (replay of
//    real BridgeData actions), control cycles on the simulated CAN robot, and the observer writing
//    the trace CSV;
//  * in real time: the executive's own threads (control, policy worker, camera, the simulated drives)
//    and the observer, counted for a second of steady running.
// DDS is off here: Fast DDS allocates in its own threads (docs/dds.md); the executive keeps DDS in the
// observer, outside the control loop and the policy step.
#include <gtest/gtest.h>

#include <chrono>
#include <thread>

#include "tests/firmware/executive_world.h"
#include "tests/support/alloc_counter.h"

namespace svla::test {
namespace {

ExecutiveConfig alloc_config() {
    ExecutiveConfig c = sim_config();
    firmware::CameraConfig cam;
    cam.kind = firmware::CameraKind::kDirectory;
    cam.path = bridge_frames();
    cam.fps = 10;
    c.cameras.push_back(cam);
    c.trace_path = ::testing::TempDir() + "svla-alloc-trace.csv";
    return c;
}

TEST(ExecutiveAlloc, SimulatedTimeRunAllocatesNothingAfterStartUp) {
    SimExecutive w;
    ASSERT_TRUE(w.create(alloc_config()).ok());
    ASSERT_TRUE(w.boot().ok());
    ASSERT_TRUE(w.run(1500));  // warm-up: first chunks, first IK solves, every code path once
    const auto& st = w.ex->controller().stats();
    const std::uint64_t chunks0 = st.chunks_executed, steps0 = w.ex->worker().stats().steps;
    std::int64_t allocations = 0;
    {
        AllocCounter counter;
        ASSERT_TRUE(w.run(6000));
        allocations = counter.count();
    }
    EXPECT_EQ(allocations, 0) << "the executive allocated after start-up";
    EXPECT_GT(st.chunks_executed - chunks0, 10u);
    EXPECT_GT(w.ex->worker().stats().steps - steps0, 10u);
    EXPECT_GT(w.ex->cameras()->stats().frames[0], 30u);
    EXPECT_EQ(w.ex->controller().state(), ExecState::kRunning);
    std::printf("[ figures  ] simulated time: 6000 cycles, %llu chunks, %llu policy steps, %llu camera frames, %llu trace rows: %lld "
                "allocations (malloc interposed: %s)\n",
                (unsigned long long)(st.chunks_executed - chunks0), (unsigned long long)(w.ex->worker().stats().steps - steps0),
                (unsigned long long)w.ex->cameras()->stats().frames[0], (unsigned long long)w.ex->trace().rows(), (long long)allocations,
                AllocCounter::counts_malloc() ? "yes" : "no");
}

TEST(ExecutiveAlloc, RealTimeThreadsAllocateNothingAfterStartUp) {
    ExecutiveConfig c = alloc_config();
    c.duration_s = 0;  // until request_stop()
    ExecutiveOptions o;
    o.quiet = true;
    auto ex = Executive::create(c, std::move(o));
    ASSERT_TRUE(ex.ok()) << ex.message();
    ASSERT_TRUE((*ex)->boot().ok());
    std::thread runner([&] { (void)(*ex)->run(); });
    // Steady state: the threads are up and the first chunks are running.
    const auto until = std::chrono::steady_clock::now() + std::chrono::seconds(20);
    // The control thread's counters are read through its published copy (progress()): stats() is
    // the control thread's own while it runs (a data race from here; ThreadSanitizer reports it).
    while ((*ex)->controller().progress().chunks_executed < 2 && std::chrono::steady_clock::now() < until)
        std::this_thread::sleep_for(std::chrono::milliseconds(20));
    std::this_thread::sleep_for(std::chrono::milliseconds(300));
    const std::uint64_t cycles0 = (*ex)->controller().progress().cycles;
    std::int64_t allocations = 0;
    {
        AllocCounter counter;
        std::this_thread::sleep_for(std::chrono::milliseconds(1200));
        allocations = counter.count();
    }
    const std::uint64_t cycles = (*ex)->controller().progress().cycles - cycles0;
    (*ex)->request_stop();
    runner.join();
    EXPECT_EQ(allocations, 0) << "allocations in the executive's threads after start-up";
    EXPECT_GT(cycles, 100u);
    std::printf("[ figures  ] real time, 5 threads, %.1f s: %llu control cycles, %lld allocations\n", 1.2, (unsigned long long)cycles,
                (long long)allocations);
}

}  // namespace
}  // namespace svla::test
