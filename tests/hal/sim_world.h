// svla tests — a whole simulated CAN world in one process, on a SimClock: a SimBus, the arm's master
// endpoint, one endpoint per simulated drive (separate controllers, as on a real bus), a sniffer
// endpoint for candump logs, the SimRobot (7 joints + hand), the fault injector, and the
// FrankaCanArm under test, configured from hal/arm/config/franka_sim.yaml.
#pragma once

#include <gtest/gtest.h>

#include <sys/stat.h>

#include <string>

#include "hal/arm/can_arm_config.h"
#include "hal/arm/franka_can_arm.h"
#include "hal/can/candump.h"
#include "hal/can/sim_bus.h"
#include "hal/sim/fault_injector.h"
#include "hal/sim/sim_robot.h"
#include "tests/support/test_paths.h"

namespace svla::test {

// Franka's "ready" pose (franka_ros / libfranka examples), well inside the Panda limits.
inline hal::arm::JointPositions ready_pose() {
    hal::arm::JointPositions p;
    p.q = {0.0, -0.785398, 0.0, -2.356194, 0.0, 1.570796, 0.785398};
    return p;
}

// A file under hal-logs/ (created) in the test's temporary folder, for candump logs the tests write.
// gtest's TempDir() reads TEST_TMPDIR, which tests/run.sh sets per job: the same binary runs once
// per emulated CPU at the same time, and each run keeps its own logs.
inline std::string hal_log_path(const std::string& name) {
    const std::string dir = ::testing::TempDir() + "hal-logs";
    ::mkdir(dir.c_str(), 0755);
    return dir + "/" + name;
}

inline std::string sim_config_path() { return repo_root() + "/hal/arm/config/franka_sim.yaml"; }

inline hal::arm::CanArmConfig load_sim_config() {
    auto c = hal::arm::load_can_arm_config(sim_config_path().c_str());
    EXPECT_TRUE(c.ok()) << c.message();
    return c.ok() ? *c : hal::arm::default_franka_config();
}

// Passes everything through and counts what the arm tried to send (sent or not).
class CountingBus final : public hal::can::CanBus {
public:
    explicit CountingBus(hal::can::CanBus& inner) : inner_(inner) {}
    Status send(const hal::can::CanFrame& f) override {
        attempts++;
        if ((f.ident() & 0x780) >= 0x200 && (f.ident() & 0x780) <= 0x500) rpdo_attempts++;
        return inner_.send(f);
    }
    Result<bool> receive(hal::can::CanFrame& f) override { return inner_.receive(f); }
    Result<bool> wait_readable(int64_t deadline_ns) override { return inner_.wait_readable(deadline_ns); }
    Status set_filters(const hal::can::CanFilter* filters, int n) override { return inner_.set_filters(filters, n); }
    Status set_error_mask(uint32_t classes) override { return inner_.set_error_mask(classes); }
    const hal::can::BusErrorState& error_state() const override { return inner_.error_state(); }
    hal::can::Clock& clock() override { return inner_.clock(); }
    const char* name() const override { return inner_.name(); }
    uint64_t attempts = 0;       // every send() call
    uint64_t rpdo_attempts = 0;  // … of RPDOs (targets and controlwords)

private:
    hal::can::CanBus& inner_;
};

struct SimWorld {
    static constexpr int kMaxDrives = hal::sim::SimRobotConfig::kMaxDrives;

    hal::can::SimClock clock{20'000};
    hal::can::SimBus bus;
    hal::can::SimBusEndpoint master_ep;
    CountingBus master_bus{master_ep};  // what the arm talks through
    hal::can::SimBusEndpoint drive_ep[kMaxDrives];
    hal::can::SimBusEndpoint sniffer_ep;
    hal::arm::CanArmConfig config;
    hal::sim::SimRobot robot;
    hal::sim::FaultInjector faults{robot, &bus};
    hal::arm::FrankaCanArm arm;
    hal::can::CandumpWriter log;
    hal::can::BusRecorder recorder{sniffer_ep, log};
    bool recording = false;

    // Builds everything; the robot is powered on at t = 0. With log_path, a sniffer writes every
    // frame on the bus to a candump log.
    Status setup(const hal::arm::CanArmConfig& cfg, const hal::can::SimBusConfig& bus_cfg = {},
                 const char* log_path = nullptr, hal::arm::JointPositions start = ready_pose()) {
        config = cfg;
        SVLA_TRY(bus.create(clock, bus_cfg));
        SVLA_TRY(bus.open_endpoint(master_ep, "sim0"));
        hal::sim::SimRobotConfig rc = hal::sim::sim_robot_config(cfg, start, hal::arm::panda::kJointLimits);
        hal::can::CanBus* eps[kMaxDrives];
        for (int i = 0; i < rc.n_drives; i++) {
            SVLA_TRY(bus.open_endpoint(drive_ep[i], "sim0"));
            eps[i] = &drive_ep[i];
        }
        if (log_path) {
            SVLA_TRY(bus.open_endpoint(sniffer_ep, "sim0"));
            SVLA_TRY(sniffer_ep.set_error_mask(hal::can::err::kAll));
            SVLA_TRY(log.open(log_path));
            clock.add_process(&recorder);
            recording = true;
        }
        SVLA_TRY(robot.init(rc, eps, rc.n_drives));
        clock.add_process(&robot);
        robot.power_on();
        SVLA_TRY(arm.init(master_bus, cfg, hal::arm::RobotModel::kPanda));
        return {};
    }
    Status setup_default(const char* log_path = nullptr) { return setup(load_sim_config(), {}, log_path); }

    // Endpoint index of drive i on the SimBus (for bus-level faults).
    int drive_endpoint(int i) const { return drive_ep[i].index(); }
    int drive_index_of_node(int node) {
        for (int i = 0; i < robot.drive_count(); i++)
            if (robot.drive(i).node_id() == node) return i;
        return -1;
    }
    // Runs `n` arm cycles, failing the test on the first error.
    void cycles(int n) {
        for (int k = 0; k < n; k++) {
            Status s = arm.cycle();
            ASSERT_TRUE(s.ok()) << "cycle " << k << ": " << s.message();
        }
    }
    hal::arm::ArmState state() const {
        hal::arm::ArmState s;
        arm.read_state(s);
        return s;
    }
    // Moves from `from` to `to` in n cycles along a minimum-jerk quintic, one command then one cycle
    // each: a stream whose velocity, acceleration and jerk stay inside the limits, as the HAL's
    // limit check requires of every command stream (a step of a millirad from rest is a jerk of
    // 10⁶ rad/s³ at 1 ms, refused like Franka Control's discontinuity errors). The first refusal
    // or cycle error, or ok.
    Status move_smoothly(const hal::arm::JointPositions& from, const hal::arm::JointPositions& to, int n) {
        for (int k = 1; k <= n; k++) {
            const double t = static_cast<double>(k) / n, s = t * t * t * (10 - 15 * t + 6 * t * t);
            hal::arm::JointPositions q = to;
            for (int j = 0; j < 7; j++) q.q[j] = from.q[j] + s * (to.q[j] - from.q[j]);
            SVLA_TRY(arm.write_command(q));
            SVLA_TRY(arm.cycle());
        }
        return Status();
    }
    ~SimWorld() {
        clock.remove_process(&robot);
        if (recording) clock.remove_process(&recorder);
    }
};

}  // namespace svla::test
