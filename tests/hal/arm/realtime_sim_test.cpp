// The simulated robot in real time: the drives in their own thread (and, second test, in their own
// process on a shared SimBus), the arm's cycle paced by clock_nanosleep. Reports the SYNC jitter of
// the simulation on this host; asserts only that the arm comes up and follows — a shared build host
// is not a real-time system, so the timing limits are relaxed (see figures in the output).
#include <gtest/gtest.h>

#include <algorithm>

#include <sys/wait.h>
#include <unistd.h>

#include <atomic>
#include <cmath>
#include <cstdio>
#include <thread>

#include "tests/hal/sim_world.h"

namespace svla::test {
namespace {

using namespace hal;

arm::CanArmConfig relaxed_config() {
    arm::CanArmConfig c = load_sim_config();
    c.max_missed_feedback = 200;
    c.heartbeat_consumer_ms = 1000;
    c.enable_timeout_ns = 5'000'000'000;
    c.sdo_timeout_ns = 500'000'000;
    // As svla-run's real-time simulation does (firmware/arm_hal.cpp): on a shared or emulated host a
    // descheduled thread is the host, not the arm, so the deadline and success-rate guards are off and
    // the drives' heartbeat consumer is generous.
    c.drive_heartbeat_consumer_ms = std::max<std::uint16_t>(c.drive_heartbeat_consumer_ms, 500);
    c.max_missed_deadlines = 0;
    c.min_command_success_rate = 0.0;
    return c;
}

sim::SimRobotConfig relaxed_robot(const arm::CanArmConfig& c) {
    sim::SimRobotConfig rc = sim::sim_robot_config(c, ready_pose(), arm::panda::kJointLimits);
    for (int i = 0; i < rc.n_drives; i++) rc.drives[i].sync_loss_periods = 500;
    return rc;
}

void run_and_report(arm::FrankaCanArm& a, const char* what) {
    ASSERT_TRUE(a.bring_up().ok());
    Status en = a.enable();
    ASSERT_TRUE(en.ok()) << en.message();
    arm::ArmState s;
    a.read_state(s);
    arm::JointPositions q;
    q.q = s.robot.q;
    const arm::JointPositions q0 = q;
    for (int k = 1; k <= 1000; k++) {
        ASSERT_TRUE(a.cycle().ok());
        for (int j = 0; j < 7; j++) q.q[j] = q0.q[j] + 0.05 * (1 - std::cos(2 * M_PI * k / 1000.0)) / 2;
        ASSERT_TRUE(a.write_command(q).ok());
    }
    for (int k = 0; k < 50; k++) ASSERT_TRUE(a.cycle().ok());
    a.read_state(s);
    for (int j = 0; j < 7; j++) EXPECT_NEAR(s.robot.q[j], q0.q[j], 1e-3);
    const auto& st = a.stats();
    double load[3] = {};
    (void)getloadavg(load, 3);
    std::printf("[ figures  ] %s, 1 kHz real time, %llu cycles: SYNC jitter max %.1f us mean %.1f us; feedback in %.1f "
                "us after SYNC at most; %llu overruns, %llu incomplete; success rate %.2f; host load average %.1f\n",
                what, static_cast<unsigned long long>(st.cycles), st.max_sync_jitter_ns / 1e3,
                st.sum_sync_jitter_ns / 1e3 / static_cast<double>(st.cycles), st.max_feedback_ns / 1e3,
                static_cast<unsigned long long>(st.overruns), static_cast<unsigned long long>(st.incomplete_feedback),
                s.control_command_success_rate, load[0]);
}

TEST(RealtimeSim, DrivesInAThread) {
    can::SimBus bus;
    ASSERT_TRUE(bus.create(can::monotonic_clock()).ok());
    can::SimBusEndpoint arm_ep, robot_ep;
    ASSERT_TRUE(bus.open_endpoint(arm_ep).ok());
    ASSERT_TRUE(bus.open_endpoint(robot_ep).ok());
    const arm::CanArmConfig c = relaxed_config();
    sim::SimRobot robot;
    ASSERT_TRUE(robot.init(relaxed_robot(c), robot_ep).ok());
    robot.power_on();
    std::atomic<bool> stop{false};
    std::thread t([&] { (void)robot.run(stop); });
    arm::FrankaCanArm a;
    ASSERT_TRUE(a.init(arm_ep, c).ok());
    run_and_report(a, "SimBus in one process, drives in a thread");
    stop = true;
    t.join();
}

TEST(RealtimeSim, DrivesInAnotherProcess) {
    const std::string path = hal_log_path("realtime-simbus");
    can::SimBus bus;
    ASSERT_TRUE(bus.create_shared(path.c_str()).ok());
    can::SimBusEndpoint arm_ep;
    ASSERT_TRUE(bus.open_endpoint(arm_ep).ok());
    const arm::CanArmConfig c = relaxed_config();
    const pid_t child = fork();
    ASSERT_GE(child, 0);
    if (child == 0) {
        can::SimBus mine;
        can::SimBusEndpoint ep;
        if (!mine.attach_shared(path.c_str()).ok() || !mine.open_endpoint(ep).ok()) _exit(2);
        sim::SimRobot robot;
        if (!robot.init(relaxed_robot(c), ep).ok()) _exit(3);
        robot.power_on();
        std::atomic<bool> stop{false};
        // Serve until the parent is done: it sends NMT stop-all (0x02, node 0) at the end.
        std::thread watch([&] {
            while (getppid() != 1 && !stop) usleep(20'000);
            stop = true;
        });
        const int64_t deadline = mine.clock().now_ns() + 60'000'000'000;
        while (!stop && mine.clock().now_ns() < deadline) {
            robot.poll(mine.clock().now_ns());
            (void)ep.wait_readable(mine.clock().now_ns() + 200'000);
            if (robot.drive(0).nmt_state() == canopen::NmtState::kStopped) stop = true;
        }
        stop = true;
        watch.join();
        _exit(0);
    }
    arm::FrankaCanArm a;
    ASSERT_TRUE(a.init(arm_ep, c).ok());
    run_and_report(a, "SimBus shared by two processes");
    ASSERT_TRUE(a.master().send_nmt(canopen::NmtCommand::kStop, 0).ok());
    int status = 0;
    ASSERT_EQ(waitpid(child, &status, 0), child);
    EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0) << status;
    can::SimBus::unlink_shared(path.c_str());
}

}  // namespace
}  // namespace svla::test
