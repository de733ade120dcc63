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

// --- Named limits and defaults of the guards (docs/hal.md, "Guards").

// Highest share of the bus the cyclic traffic (SYNC, PDOs, heartbeats) may take. Classic CAN
// arbitrates by priority: the SDO, EMCY and NMT traffic that must still get through, and the
// retransmissions after an error frame, need the rest; above ~80 % the lowest-priority cyclic frames
// (the last TPDOs) start to miss their deadline under worst-case bit stuffing.
inline constexpr double kMaxBusLoad = 0.80;
// Cycles in a row that may start more than one SYNC period late before the arm stops (the drives'
// own SYNC watchdog waits 10 periods; 3 ms at 1 kHz is libfranka's order of tolerance).
inline constexpr int kDefaultMaxMissedDeadlines = 3;
// control_command_success_rate (share of the last 100 cycles with every drive's feedback in time)
// under which the arm stops: more than 1 cycle in 10 would act on stale feedback.
inline constexpr double kDefaultMinCommandSuccessRate = 0.90;
// The master's own node id for its heartbeat (0x700 + id) and each drive's consumer entry 0x1016.
// 127 is the highest node id (CiA 301), out of the way of drives numbered from 1.
inline constexpr uint8_t kDefaultMasterNodeId = 127;
// A joint's zero offset is within one revolution of its output.
inline constexpr double kMaxZeroOffsetRad = 2.0 * 3.14159265358979323846;
// CiA 402 option codes written at bring-up (CiA 402-2 §6.5 / docs/robot-io.md §2.3).
inline constexpr int16_t kAbortConnectionQuickStop = 3;      // 0x6007: on heartbeat/SYNC loss → quick stop
inline constexpr int16_t kShutdownOptionSlowDown = 1;        // 0x605B: slow down with the slow-down ramp
inline constexpr int16_t kDisableOperationSlowDown = 1;      // 0x605C: slow down, then disable
inline constexpr int16_t kFaultReactionQuickStopRamp = 2;    // 0x605E: stop on the quick stop ramp (0x6085)

struct JointDriveConfig {
    char name[16] = {};
    uint8_t node_id = 0;
    double counts_per_rad = 0;            // position: 0x6064 / 0x607A counts per joint radian
    double velocity_counts_per_rad_s = 0; // 0x606C counts per rad/s (default: counts_per_rad)
    double rated_torque_nm = 87.0;        // 0x6076; 0x6077 is per mille of it
    double following_error_window_rad = 0.05;   // 0x6065
    uint16_t following_error_timeout_ms = 10;   // 0x6066
    // Calibration: q_joint = direction · counts / counts_per_rad + zero_offset_rad (and back).
    double zero_offset_rad = 0.0;         // joint angle at drive position 0, |offset| ≤ kMaxZeroOffsetRad
    int direction = 1;                    // +1, or −1 when the drive counts against the joint's sense
    double quick_stop_deceleration_rad_s2 = 0;  // 0x6085; 0: the limits profile's ddq_max
    double max_torque_nm = 0;             // 0x6072 (per mille of rated); 0: the profile's tau_max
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
    int max_missed_deadlines = kDefaultMaxMissedDeadlines;  // 0: not checked
    double min_command_success_rate = kDefaultMinCommandSuccessRate;  // 0: not checked
    int64_t sdo_timeout_ns = 50'000'000;
    int64_t boot_timeout_ns = 2'000'000'000;
    int64_t enable_timeout_ns = 500'000'000;
    uint16_t heartbeat_producer_ms = 10;
    uint16_t heartbeat_consumer_ms = 35;
    uint8_t master_node_id = kDefaultMasterNodeId;
    uint16_t master_heartbeat_ms = 10;          // the master's heartbeat producer time
    uint16_t drive_heartbeat_consumer_ms = 35;  // each drive's 0x1016 entry for the master (0: off)
    int16_t quick_stop_option_code = 6;  // 0x605A: 6 = quick stop ramp, stay in Quick stop active
    int16_t abort_connection_option_code = kAbortConnectionQuickStop;  // 0x6007
    int16_t shutdown_option_code = kShutdownOptionSlowDown;            // 0x605B
    int16_t disable_operation_option_code = kDisableOperationSlowDown; // 0x605C
    int16_t fault_reaction_option_code = kFaultReactionQuickStopRamp;  // 0x605E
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

// Consistency: node ids, scales, calibration, mapping (must carry 0x6040/0x607A out and
// 0x6041/0x6064 in), SYNC period, watchdogs, and the bus load at the configured bitrate (refused
// above kMaxBusLoad, naming the highest rate that fits).
Status validate_can_arm_config(const CanArmConfig& c);
// Share of the bus the cyclic traffic occupies (worst-case bit stuffing); 0 when bitrate is 0.
double bus_load(const CanArmConfig& c);
// The highest SYNC rate [Hz] whose bus load stays within kMaxBusLoad (0 when none; infinity when the
// bitrate is 0, i.e. a simulated wire).
double max_sync_rate_hz(const CanArmConfig& c);

// Calibration: joint angle [rad] ↔ drive counts (position), and the same for velocity and torque.
int32_t joint_to_counts(const JointDriveConfig& d, double q_rad);
double counts_to_joint(const JointDriveConfig& d, double counts);
double velocity_from_drive(const JointDriveConfig& d, double counts_per_s);
double torque_from_drive(const JointDriveConfig& d, double per_mille);
// The software position limits 0x607D [counts] for joint limits q_min..q_max (swapped for direction −1).
void drive_position_limits(const JointDriveConfig& d, double q_min, double q_max, int32_t& lo, int32_t& hi);
// The bus-load part of validate_can_arm_config (svla-run and svla-can-bringup check it after they
// set the SYNC period from their own rate).
Status check_bus_load(const CanArmConfig& c);

// The CANopen master's view: nodes, PDOs, the SDO writes of bring-up (CSP mode, 0x60C2 = SYNC
// period, 0x1006, quick stop option, following error window/time-out, software position limits).
// `drive_limits` (may be null) become each joint drive's software position limits 0x607D.
canopen::MasterConfig make_master_config(const CanArmConfig& c, const JointLimits* drive_limits);

}  // namespace svla::hal::arm
