// svla HAL — a simulated robot: CiA 402 drives (7 joints, node ids 1–7, and the Franka Hand,
// node 8) answering on a CAN bus like the real ones.
//
// The drives can share one bus handle (a SocketCAN socket in the VM test, one SimBus endpoint) or
// each have their own (one SimBus endpoint per drive: separate controllers, separate TX queues,
// as on a real bus). On a SimClock the robot is a SimProcess: register it with the clock and it
// runs whenever anybody waits. On a real clock, run() serves the bus from its own thread or
// process.
#pragma once

#include <atomic>
#include <cstdint>

#include "hal/arm/can_arm_config.h"
#include "hal/can/can_bus.h"
#include "hal/sim/sim_drive.h"
#include "kernels/base/status.h"

namespace svla::hal::sim {

struct SimRobotConfig {
    static constexpr int kMaxDrives = 8;
    int n_drives = 0;
    SimDriveConfig drives[kMaxDrives];
};

// Simulated drives that match an arm configuration: node ids and encoder scales from `c`, joints
// starting at `start` [rad], position limits and velocity limits (×1.25: a drive allows a little
// more than a command may ask) from `limits`, the hand (if configured) at `gripper_width` [m].
SimRobotConfig sim_robot_config(const arm::CanArmConfig& c, const arm::JointPositions& start,
                                const arm::JointLimits& limits, double gripper_width = 0.04);

class SimRobot final : public can::SimProcess {
public:
    SimRobot() = default;
    SimRobot(const SimRobot&) = delete;
    SimRobot& operator=(const SimRobot&) = delete;

    // n_buses == 1: every drive on buses[0]; n_buses == n_drives: drive i on buses[i].
    // Sets each bus's receive filters (NMT, SYNC and the drives' node ids).
    Status init(const SimRobotConfig& config, can::CanBus* const* buses, int n_buses);
    Status init(const SimRobotConfig& config, can::CanBus& bus) {
        can::CanBus* b = &bus;
        return init(config, &b, 1);
    }

    // Power-on now: every drive boots and sends its boot-up message.
    void power_on();
    // Serve every bus: frames in, timers, frames out.
    void poll(int64_t now_ns) override;
    // On a real clock: serve until `stop` (from a thread or a separate process).
    Status run(const std::atomic<bool>& stop);

    // Raise a drive fault with an EMCY code (fault injection). Thread-safe: the fault is taken
    // up at the robot's next poll.
    Status raise_fault(uint8_t node_id, uint16_t emcy_code, uint8_t error_register);

    int drive_count() const { return config_.n_drives; }
    SimDrive& drive(int i) { return drives_[i]; }
    SimDrive* find(uint8_t node_id);
    can::CanBus& bus_of(int i) { return *bus_of_[i]; }
    can::Clock& clock() { return buses_[0]->clock(); }

private:
    SimRobotConfig config_;
    SimDrive drives_[SimRobotConfig::kMaxDrives];
    can::CanBus* buses_[SimRobotConfig::kMaxDrives] = {};
    int n_buses_ = 0;
    can::CanBus* bus_of_[SimRobotConfig::kMaxDrives] = {};
    // Per drive: 1<<31 | error register << 16 | EMCY code, or 0.
    std::atomic<uint32_t> pending_fault_[SimRobotConfig::kMaxDrives] = {};
};

}  // namespace svla::hal::sim
