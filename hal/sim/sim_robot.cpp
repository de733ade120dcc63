#include "hal/sim/sim_robot.h"

#include <cmath>
#include <cstdio>

#include "hal/canopen/cia301.h"

namespace svla::hal::sim {

using can::CanFrame;

SimRobotConfig sim_robot_config(const arm::CanArmConfig& c, const arm::JointPositions& start,
                                const arm::JointLimits& limits, double gripper_width) {
    // Rough link inertias seen by each joint [kg·m²] (for the torque estimate; no gravity model).
    static const double kInertia[arm::kNumJoints] = {1.0, 1.0, 0.6, 0.6, 0.15, 0.15, 0.05};
    SimRobotConfig r;
    r.n_drives = 0;
    for (int j = 0; j < arm::kJoints; j++) {
        const arm::JointDriveConfig& d = c.joints[j];
        SimDriveConfig& s = r.drives[r.n_drives++];
        s.node_id = d.node_id;
        std::snprintf(s.name, sizeof s.name, "%s", d.name);
        s.counts_per_unit = d.counts_per_rad;
        // The drive counts in its own frame: the joint's calibration (zero offset, direction) maps it.
        s.initial_position = arm::joint_to_counts(d, start.q[j]);
        arm::drive_position_limits(d, limits.q_min[j], limits.q_max[j], s.position_min, s.position_max);
        s.max_velocity = limits.dq_max[j] * 1.25;
        s.max_acceleration = 50.0;
        s.inertia = kInertia[j];
        s.rated_torque = d.rated_torque_nm;
        s.following_error_window = static_cast<uint32_t>(std::lround(d.following_error_window_rad * d.counts_per_rad));
        s.following_error_timeout_ms = d.following_error_timeout_ms;
    }
    if (c.gripper.present) {
        SimDriveConfig& s = r.drives[r.n_drives++];
        s.node_id = c.gripper.node_id;
        std::snprintf(s.name, sizeof s.name, "%s", c.gripper.name);
        s.counts_per_unit = c.gripper.counts_per_m;
        s.initial_position = static_cast<int32_t>(std::lround(gripper_width * c.gripper.counts_per_m));
        s.position_min = 0;
        s.position_max = static_cast<int32_t>(std::lround(c.gripper.max_width_m * c.gripper.counts_per_m));
        s.natural_frequency_hz = 15.0;
        s.max_velocity = c.gripper.max_speed_m_s * 1.25;
        s.max_acceleration = 4.0;
        s.inertia = 0.2;  // [kg], the moving finger mass and mechanism
        s.viscous_friction = 5.0;
        s.rated_torque = 70.0;  // [N] rated grasp force (unsourced figure; docs/robot-io.md §6 item 1)
        s.following_error_window = static_cast<uint32_t>(std::lround(c.gripper.following_error_window_m * c.gripper.counts_per_m));
        s.device_name = "svla simulated Franka Hand (CiA 402)";
    }
    return r;
}

Status SimRobot::init(const SimRobotConfig& config, can::CanBus* const* buses, int n_buses) {
    if (config.n_drives < 1 || config.n_drives > SimRobotConfig::kMaxDrives)
        return Error::make(ErrorCode::kInvalidArgument, "SimRobot: %d drives (1..%d)", config.n_drives,
                           SimRobotConfig::kMaxDrives);
    if (n_buses != 1 && n_buses != config.n_drives)
        return Error::make(ErrorCode::kInvalidArgument, "SimRobot: %d buses for %d drives (give 1, or one per drive)",
                           n_buses, config.n_drives);
    config_ = config;
    n_buses_ = n_buses;
    for (auto& p : pending_fault_) p.store(0);
    for (int i = 0; i < n_buses; i++) buses_[i] = buses[i];
    for (int i = 0; i < config.n_drives; i++) {
        drives_[i].init(config.drives[i]);
        bus_of_[i] = n_buses == 1 ? buses[0] : buses[i];
    }
    // Each bus: NMT and SYNC for everybody, then every node id of the drives on it (any function
    // code: RPDOs and SDO requests; our own TPDOs, EMCY and heartbeats never come back to us).
    for (int b = 0; b < n_buses; b++) {
        can::CanFilter f[3 + SimRobotConfig::kMaxDrives];
        int n = 0;
        f[n++] = {canopen::cob::kNmt, can::CanFrame::kSffMask | CanFrame::kEffFlag | CanFrame::kRtrFlag};
        f[n++] = {canopen::cob::kSync, can::CanFrame::kSffMask | CanFrame::kEffFlag | CanFrame::kRtrFlag};
        // Every heartbeat (0x700..0x77F): each drive consumes the one its 0x1016 names (the master's).
        f[n++] = {canopen::cob::kHeartbeat, 0x780u | CanFrame::kEffFlag | CanFrame::kRtrFlag};
        for (int i = 0; i < config.n_drives; i++)
            if (bus_of_[i] == buses[b]) f[n++] = {config.drives[i].node_id, 0x7Fu | CanFrame::kEffFlag | CanFrame::kRtrFlag};
        SVLA_TRY(buses[b]->set_filters(f, n));
        SVLA_TRY(buses[b]->set_error_mask(0));
    }
    return {};
}

void SimRobot::power_on() {
    const int64_t now = clock().now_ns();
    for (int i = 0; i < config_.n_drives; i++) drives_[i].power_on(now);
}

SimDrive* SimRobot::find(uint8_t node_id) {
    for (int i = 0; i < config_.n_drives; i++)
        if (drives_[i].node_id() == node_id) return &drives_[i];
    return nullptr;
}

void SimRobot::poll(int64_t now) {
    for (int b = 0; b < n_buses_; b++) {
        CanFrame f;
        for (int guard = 0; guard < 4096; guard++) {
            Result<bool> got = buses_[b]->receive(f);
            if (!got.ok() || !*got) break;
            for (int i = 0; i < config_.n_drives; i++)
                if (bus_of_[i] == buses_[b]) drives_[i].on_frame(f, now, *buses_[b]);
        }
    }
    for (int i = 0; i < config_.n_drives; i++) {
        const uint32_t f = pending_fault_[i].exchange(0, std::memory_order_acq_rel);
        if (f) drives_[i].raise_fault(static_cast<uint16_t>(f), static_cast<uint8_t>(f >> 16), now, *bus_of_[i]);
        drives_[i].poll(now, *bus_of_[i]);
    }
}

Status SimRobot::run(const std::atomic<bool>& stop) {
    if (n_buses_ < 1) return Error(ErrorCode::kState, "SimRobot: not initialised");
    can::Clock& c = clock();
    if (c.simulated()) return Error(ErrorCode::kState, "SimRobot::run is for real clocks; on a SimClock add it as a process");
    while (!stop.load(std::memory_order_acquire)) {
        // Wake on a frame, or every 200 µs for the timers (heartbeat, joint model, watchdog).
        Result<bool> r = buses_[0]->wait_readable(c.now_ns() + 200'000);
        if (!r.ok()) return r.error();
        poll(c.now_ns());
    }
    return {};
}

Status SimRobot::raise_fault(uint8_t node_id, uint16_t emcy_code, uint8_t error_register) {
    for (int i = 0; i < config_.n_drives; i++) {
        if (drives_[i].node_id() != node_id) continue;
        pending_fault_[i].store(0x80000000u | static_cast<uint32_t>(error_register) << 16 | emcy_code,
                                std::memory_order_release);
        return {};
    }
    return Error::make(ErrorCode::kNotFound, "SimRobot: no drive with node id %u", node_id);
}

}  // namespace svla::hal::sim
