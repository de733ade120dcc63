// svla executive — the Arm HAL the executive runs on, built from the deployment configuration.
//
//   hal.kind sim   the simulated robot: 7 CiA 402 joint drives and the Franka Hand (hal/sim) on a
//                  SimBus, driven by the real CANopen master and FrankaCanArm — the same code as on a
//                  robot, below the CAN frames. In simulated time (tests) the bus runs on a SimClock
//                  and the drives are polled as the clock moves; in real time (svla-run) they run in a
//                  thread of their own and the control loop sleeps on CLOCK_MONOTONIC.
//   hal.kind can   SocketCAN on hal.interface (or the arm configuration's bus.interface) with the node
//                  table of hal.arm_config.
// The arm configuration's SYNC period follows control.rate_hz, and its feedback and heartbeat
// watchdogs follow safety.feedback_timeout_ms and safety.heartbeat_timeout_ms.
#pragma once

#include <atomic>
#include <memory>
#include <thread>

#include "firmware/config.h"
#include "hal/arm/franka_can_arm.h"
#include "hal/can/sim_bus.h"
#include "hal/can/socketcan_bus.h"
#include "hal/sim/fault_injector.h"
#include "hal/sim/sim_robot.h"

namespace svla::firmware {

// The arm configuration the HAL runs with: hal.arm_config (or the built-in one), its SYNC period from
// control.rate_hz, its watchdogs from safety.*, relaxed for a real-time simulation on a host that
// is not real-time; validated, bus load included (svla-run --check-config calls this too, so a
// configuration the bus cannot carry is refused before anything starts). hal.kind can needs a
// modelled bus (bus.bitrate > 0); only the simulated wire (hal.kind sim) may leave it 0.
Result<hal::arm::CanArmConfig> arm_hal_config(const ExecutiveConfig& config, bool simulated_time);

class ArmHal {
public:
    static constexpr int kMaxDrives = hal::sim::SimRobotConfig::kMaxDrives;

    // simulated_time: the sim HAL on a SimClock (tick_ns), for tests; ignored for hal.kind can.
    static Result<std::unique_ptr<ArmHal>> create(const ExecutiveConfig& config, bool simulated_time, std::int64_t tick_ns = 20'000);
    ~ArmHal();

    hal::arm::Arm& arm() { return arm_; }
    hal::can::Clock& clock() { return *clock_; }
    const hal::arm::CanArmConfig& arm_config() const { return arm_config_; }
    bool simulated() const { return robot_ != nullptr; }
    bool simulated_time() const { return sim_clock_ != nullptr; }
    // Only for hal.kind sim:
    hal::sim::SimRobot* robot() { return robot_.get(); }
    hal::sim::FaultInjector* faults() { return faults_.get(); }
    hal::can::SimBus* bus() { return sim_bus_.get(); }
    int drive_endpoint(int i) const { return drive_ep_[i].index(); }
    int master_endpoint() const { return master_ep_.index(); }
    // A one-line description for the start-up report.
    const char* description() const { return description_; }

    // Real-time simulation: the drives' thread (started by create, stopped here or by the destructor).
    void stop();

private:
    ArmHal() = default;
    hal::arm::CanArmConfig arm_config_;
    std::unique_ptr<hal::can::SimClock> sim_clock_;
    hal::can::Clock* clock_ = nullptr;
    std::unique_ptr<hal::can::SimBus> sim_bus_;
    hal::can::SimBusEndpoint master_ep_;
    hal::can::SimBusEndpoint drive_ep_[kMaxDrives];
    hal::can::SocketCanBus socketcan_;
    std::unique_ptr<hal::sim::SimRobot> robot_;
    std::unique_ptr<hal::sim::FaultInjector> faults_;
    hal::arm::FrankaCanArm arm_;
    std::atomic<bool> stop_{false};
    std::thread robot_thread_;
    char description_[300] = {};
};

}  // namespace svla::firmware
