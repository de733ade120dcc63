// svla HAL — the configuration of a CAN-driven arm: bus, SYNC period, heartbeats, PDO mapping,
// and per joint the node id and encoder scale. Read from YAML (libyaml-cpp); every error names the
// file and line. hal/arm/config/*.yaml are the shipped examples; docs/hal.md explains each key.
#pragma once

#include <array>
#include <cstdint>

#include "hal/arm/arm.h"
#include "hal/arm/franka_limits.h"
#include "hal/canopen/master.h"
#include "hal/canopen/pdo.h"

namespace svla::hal::arm {

struct JointDriveConfig {
    char name[16] = {};
    uint8_t node_id = 0;
    double counts_per_rad = 0;            // position: 0x6064 / 0x607A counts per joint radian
    double velocity_counts_per_rad_s = 0; // 0x606C counts per rad/s (default: counts_per_rad)
    double rated_torque_nm = 87.0;        // 0x6076; 0x6077 is per mille of it
    double following_error_window_rad = 0.05;   // 0x6065
    uint16_t following_error_timeout_ms = 10;   // 0x6066
};

struct GripperDriveConfig {
    bool present = false;
    char name[16] = "gripper";
    uint8_t node_id = 8;
    double counts_per_m = 1e6;   // 1 count = 1 µm
    double max_width_m = kHandMaxWidth;              // Franka Hand: two fingers of 0 .. 0.04 m
    double max_speed_m_s = kHandFingerMaxVelocity;   // opening speed; the URDF finger limit (conservative)
    double following_error_window_m = 0.005;
};

struct CanArmConfig {
    char source[200] = "(built-in)";  // file the configuration came from
    char interface[16] = "can0";
    uint32_t bitrate = 1'000'000;     // bit/s; 0 = not modelled (simulation), no bus-load check
    bool fd = false;
    int64_t sync_period_ns = 1'000'000;
    int64_t feedback_deadline_ns = 700'000;  // after SYNC, how long to wait for the TPDOs
    int max_missed_feedback = 3;
    int64_t sdo_timeout_ns = 50'000'000;
    int64_t boot_timeout_ns = 2'000'000'000;
    int64_t enable_timeout_ns = 500'000'000;
    uint16_t heartbeat_producer_ms = 10;
    uint16_t heartbeat_consumer_ms = 35;
    int16_t quick_stop_option_code = 6;  // 0x605A: 6 = quick stop ramp, stay in Quick stop active
    int n_rpdo = 0, n_tpdo = 0;
    canopen::PdoConfig rpdo[canopen::kMaxPdos];
    canopen::PdoConfig tpdo[canopen::kMaxPdos];
    std::array<JointDriveConfig, kNumJoints> joints;
    GripperDriveConfig gripper;
};

// The built-in defaults: 7 joints on nodes 1..7 (20-bit absolute encoder per joint revolution),
// the hand on node 8, SYNC 1 ms, RPDO1 = controlword + target, TPDO1 = statusword + position,
// TPDO2 = velocity + torque. The files in hal/arm/config/ spell the same values out.
CanArmConfig default_franka_config();

// Reads a YAML file; keys not given keep the built-in defaults. Unknown keys are errors.
Result<CanArmConfig> load_can_arm_config(const char* path);
// The same from text (`name` is used in error messages in place of a file name).
Result<CanArmConfig> parse_can_arm_config(const char* yaml_text, const char* name);

// Consistency: node ids, scales, mapping (must carry 0x6040/0x607A out and 0x6041/0x6064 in),
// SYNC period, and the bus load at the configured bitrate (refused above 90 %).
Status validate_can_arm_config(const CanArmConfig& c);
// Share of the bus one SYNC cycle occupies (worst-case bit stuffing); 0 when bitrate is 0.
double bus_load(const CanArmConfig& c);

// The CANopen master's view: nodes, PDOs, the SDO writes of bring-up (CSP mode, 0x60C2 = SYNC
// period, 0x1006, quick stop option, following error window/time-out, software position limits).
// `drive_limits` (may be null) become each joint drive's software position limits 0x607D.
canopen::MasterConfig make_master_config(const CanArmConfig& c, const JointLimits* drive_limits);

}  // namespace svla::hal::arm
