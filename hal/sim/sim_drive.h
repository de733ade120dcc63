// svla HAL — a simulated CiA 402 drive that answers on a CAN bus like a real one.
//
// CiA 301 side: object dictionary, SDO server, NMT slave (boot-up message, pre-operational,
// operational, stopped, reset node / communication), heartbeat producer (0x1017), EMCY producer,
// 4 RPDOs and 4 TPDOs with run-time mapping (0x1400/0x1600/0x1800/0x1A00, CiA 301 rules: a
// mapping changes only while its PDO is invalid and its count is 0), synchronous PDOs (RPDOs
// applied and TPDOs sampled on SYNC), a SYNC watchdog.
//
// CiA 402 side: the power state machine (controlword/statusword, fault reset on the rising edge of
// bit 7) with the reactions the option codes choose (CiA 402 / IEC 61800-7-201 §6.3 objects
// 0x605A..0x605E): quick stop 0x605A (0 disable at once; 1..4 stop on the slow-down ramp 0x6084, the
// quick-stop ramp 0x6085, at the current limit, at the voltage limit, then Switch on disabled; 5..8
// the same and stay in Quick stop active), shutdown 0x605B (transition 8) and disable operation
// 0x605C (transition 5) (0 disable the drive function at once: the brake holds; 1 slow down on the
// slow-down ramp first, the drive staying Operation Enabled — not following its target — until at
// rest), fault reaction 0x605E (0 disable at once; 1 slow-down ramp, 2 quick-stop ramp, 3 current
// limit, 4 voltage limit; then Fault); the motor torque limited to 0x6072 (per mille of the rated
// torque 0x6076) in every state that drives the motor. The simulated power stage has no electrical
// model: "current limit" and "voltage limit" both brake at the drive's own acceleration limit within
// 0x6072. Cyclic synchronous position mode (0x6060 = 8) with
// the target interpolated over the interpolation period 0x60C2, a second-order joint (position
// loop of natural frequency ω and damping ζ, velocity feed-forward, acceleration and velocity
// limits, a brake when not enabled), software position limits (0x607D, target clamped, bit 11),
// following-error detection (0x6065 window, 0x6066 time-out → Fault, EMCY 0x8611, bit 13).
//
// The drive never blocks and never allocates: on_frame() and poll() do all the work and send
// through the CanBus they are given.
#pragma once

#include <atomic>
#include <cstdint>

#include "hal/can/can_bus.h"
#include "hal/canopen/cia402.h"
#include "hal/canopen/object_dictionary.h"
#include "hal/canopen/pdo.h"
#include "hal/canopen/protocol.h"

namespace svla::hal::sim {

using canopen::DriveState;
using canopen::NmtState;

struct SimDriveConfig {
    uint8_t node_id = 1;
    char name[16] = "drive";
    double counts_per_unit = 166886.05;  // encoder counts per rad (or per m for a linear axis)
    int32_t position_min = -2'000'000'000;  // software position limits 0x607D defaults [counts]
    int32_t position_max = 2'000'000'000;
    int32_t initial_position = 0;           // [counts]
    double natural_frequency_hz = 40.0;     // position loop bandwidth
    double damping_ratio = 1.0;
    double max_velocity = 5.0;              // [unit/s]
    double max_acceleration = 50.0;         // [unit/s²]
    double inertia = 0.5;                   // [kg·m²] (or kg), for the torque estimate
    double viscous_friction = 2.0;          // [N·m·s/rad]
    double rated_torque = 87.0;             // [Nm] (0x6076 holds mNm); 0x6077 is per mille of it
    uint32_t following_error_window = 8000;    // 0x6065 [counts]
    uint16_t following_error_timeout_ms = 10;  // 0x6066
    uint32_t quick_stop_deceleration = 0;      // 0x6085 [counts/s²]; 0: from max_acceleration
    int64_t boot_time_ns = 20'000'000;      // power-on (or reset node) → boot-up message
    int sync_loss_periods = 10;             // no SYNC for this many periods while enabled → fault
    uint32_t device_type = 0x00020192;      // 0x1000: CiA 402, servo drive
    uint32_t vendor_id = 0x0053564C;        // 0x1018:1 ("SVL", not a registered vendor)
    uint32_t product_code = 402;
    const char* device_name = "svla simulated CiA 402 drive";  // 0x1008 (read segmented)
};

// Faults a test can switch on (hal/sim/fault_injector.h drives these). Atomic: a test thread may
// set them while the robot runs in its own thread.
struct SimDriveFaults {
    std::atomic<bool> heartbeat_suppressed{false};  // stop producing heartbeats (PDOs, SDO go on)
    std::atomic<bool> silent{false};                // send nothing at all (a dead node)
    std::atomic<bool> stuck_in_fault{false};        // Fault is never left (fault reset ignored)
    std::atomic<bool> blocked{false};               // the joint cannot move (collision): following error
    // The drive's own stop input (a hardware quick stop): Operation Enabled → Quick stop active, and
    // no way back to Operation Enabled while it is asserted.
    std::atomic<bool> stop_input{false};
    // The DC link is gone (STO, undervoltage): the power stage drops to Switch on disabled, bit 4
    // (voltage enabled) clear, and the drive cannot be switched on while it lasts.
    std::atomic<bool> undervoltage{false};
    std::atomic<bool> warning{false};               // statusword bit 7 (e.g. temperature warning)
    std::atomic<bool> internal_limit{false};        // statusword bit 11 while enabled (a limit the drive enforces)
    void clear() {
        heartbeat_suppressed = silent = stuck_in_fault = blocked = false;
        stop_input = undervoltage = warning = internal_limit = false;
    }
};

class SimDrive final : public canopen::OdWriteHook {
public:
    SimDrive() = default;
    SimDrive(const SimDrive&) = delete;
    SimDrive& operator=(const SimDrive&) = delete;

    void init(const SimDriveConfig& config);
    // Power-on at now_ns: the drive boots and sends its boot-up message after boot_time_ns.
    void power_on(int64_t now_ns);
    void power_off();

    // A frame from the bus (any COB-ID; the drive takes what is addressed to it).
    void on_frame(const can::CanFrame& f, int64_t now_ns, can::CanBus& out);
    // Timers: boot, heartbeat, SYNC watchdog, fault reaction. Call often (every tick).
    void poll(int64_t now_ns, can::CanBus& out);

    // Raise a drive fault now: EMCY with this code and error register, Fault reaction → Fault.
    void raise_fault(uint16_t emcy_code, uint8_t error_register, int64_t now_ns, can::CanBus& out);

    SimDriveFaults& faults() { return faults_; }
    const SimDriveConfig& config() const { return config_; }
    uint8_t node_id() const { return config_.node_id; }
    DriveState state() const { return state_; }
    NmtState nmt_state() const { return nmt_; }
    uint16_t statusword() const { return statusword_; }
    // Slowing down on the slow-down ramp before leaving Operation Enabled (0x605B / 0x605C = 1).
    bool slowing_down() const { return slowing_; }
    double velocity_exact() const { return vel_; }      // [counts/s], now
    double acceleration_exact() const { return acc_; }  // [counts/s²], the last step's
    // The motor torque of the last step [Nm] (the joint model's estimate: inertia·q̈ + friction·q̇).
    double torque_exact() const;
    int32_t position() const { return position_actual_; }
    int32_t target() const { return target_position_; }
    // The set-point the interpolator latched at the last SYNC [counts] (what the drive moves to).
    double setpoint() const { return to_target_; }
    // Heartbeat consumer (0x1016 sub1): the watched node, and whether its heartbeat timed out.
    uint8_t consumed_node() const { return static_cast<uint8_t>(consumer_heartbeat_ >> 16 & 0x7F); }
    bool consumer_timed_out() const { return consumer_timed_out_; }
    uint32_t consumer_timeouts() const { return consumer_timeouts_; }
    double position_exact() const { return pos_; }  // [counts], unquantised, now
    double position_at_last_sync() const { return pos_at_sync_; }  // [counts], what the TPDOs sampled
    uint16_t error_code() const { return error_code_; }
    uint64_t syncs_seen() const { return syncs_; }
    uint32_t malformed_frames() const { return malformed_; }
    int64_t last_sync_ns() const { return last_sync_ns_; }
    canopen::ObjectDictionary& od() { return od_; }

    // OdWriteHook
    uint32_t before_write(const canopen::OdEntry& e, uint64_t v) override;
    void after_write(const canopen::OdEntry& e) override;

private:
    void build_dictionary();
    void reset_application();    // NMT reset node: everything back to power-on values
    void reset_communication();  // NMT reset communication: 0x1000..0x1FFF back to defaults
    void send(const can::CanFrame& f, can::CanBus& out);
    void send_bootup(can::CanBus& out);
    void send_emcy(uint16_t code, uint8_t reg, can::CanBus& out);
    void on_nmt(const canopen::NmtMessage& m, int64_t now_ns, can::CanBus& out);
    void on_sync(int64_t now_ns, can::CanBus& out);
    void apply_controlword(int64_t now_ns, can::CanBus& out);
    void enter_state(DriveState s, int64_t now_ns);
    // The drive's own inputs (stop input, DC link) acting on the state machine.
    void apply_inputs(int64_t now_ns);
    // How the drive brings the joint to rest when an option code says so.
    enum class Ramp : uint8_t { kAtOnce, kSlowDown, kQuickStop, kLimit };
    static Ramp ramp_of_quick_stop(int16_t option);
    static Ramp ramp_of_fault_reaction(int16_t option);
    // Transition 5 or 8 from Operation Enabled: at once, or after slowing down (0x605C / 0x605B = 1).
    void leave_operation_enabled(DriveState to, int16_t option, int64_t now_ns);
    // The acceleration that brakes along `ramp` this step (before the torque limit).
    double braking_acceleration(Ramp ramp, double dt) const;
    // The acceleration the motor can give within 0x6072, for the wanted one, at the velocity now.
    double torque_limited(double a) const;
    void step_motion(double dt);
    void update_statusword();
    void update_actual_values();
    // CiA 301 heartbeat consumer: a heartbeat of the watched node, and the time-out check with the
    // reaction of 0x6007 (abort connection option code) while Operation Enabled.
    void on_consumed_heartbeat(const can::CanFrame& f, int64_t now_ns);
    void check_consumer(int64_t now_ns, can::CanBus& out);
    int64_t sync_period_ns() const;
    bool pdo_valid(bool tpdo, int k) const { return !((tpdo ? tpdo_cob_[k] : rpdo_cob_[k]) & canopen::kPdoCobIdInvalid); }
    void load_mapping(bool tpdo, int k, canopen::PdoMapping& m) const;

    SimDriveConfig config_;
    SimDriveFaults faults_;
    canopen::ObjectDictionary od_;
    canopen::SdoServer sdo_;

    // Power and NMT.
    bool powered_ = false;
    bool booting_ = false;
    int64_t boot_at_ns_ = 0;
    NmtState nmt_ = NmtState::kInitializing;
    int64_t next_heartbeat_ns_ = 0;

    // CiA 301 objects.
    uint32_t device_type_ = 0;
    uint8_t error_register_ = 0;
    uint32_t cob_id_sync_ = canopen::cob::kSync;
    uint32_t comm_cycle_period_us_ = 0;
    char device_name_[40] = {};
    uint16_t device_name_len_ = 0;
    uint32_t cob_id_emcy_ = 0;
    uint16_t producer_heartbeat_ms_ = 0;
    uint8_t consumer_count_ = 1;          // 0x1016 sub0: one consumer entry
    uint32_t consumer_heartbeat_ = 0;     // 0x1016 sub1: node id << 16 | time [ms]; 0 = off
    int64_t consumer_last_ns_ = -1;       // last heartbeat of the watched node (−1: none yet)
    bool consumer_timed_out_ = false;
    uint32_t consumer_timeouts_ = 0;
    uint8_t identity_count_ = 4;
    uint32_t vendor_id_ = 0, product_code_ = 0, revision_ = 0x00010000, serial_ = 0;
    char label_[32] = {};  // 0x2000: a writable string (segmented download)
    uint16_t label_len_ = 0;
    uint8_t pdo_comm_count_[2][canopen::kMaxPdos] = {};
    uint32_t rpdo_cob_[canopen::kMaxPdos] = {};
    uint8_t rpdo_type_[canopen::kMaxPdos] = {};
    uint32_t tpdo_cob_[canopen::kMaxPdos] = {};
    uint8_t tpdo_type_[canopen::kMaxPdos] = {};
    uint8_t rpdo_map_count_[canopen::kMaxPdos] = {};
    uint32_t rpdo_map_[canopen::kMaxPdos][canopen::kMaxMappedObjects] = {};
    uint8_t tpdo_map_count_[canopen::kMaxPdos] = {};
    uint32_t tpdo_map_[canopen::kMaxPdos][canopen::kMaxMappedObjects] = {};
    canopen::PdoMapping rpdo_mapping_[canopen::kMaxPdos];
    canopen::PdoMapping tpdo_mapping_[canopen::kMaxPdos];
    can::CanFrame rpdo_pending_[canopen::kMaxPdos];
    bool rpdo_has_pending_[canopen::kMaxPdos] = {};
    uint8_t sync_counter_[canopen::kMaxPdos] = {};

    // CiA 402 objects.
    uint16_t error_code_ = 0;
    uint16_t controlword_ = 0;
    uint16_t prev_controlword_ = 0;
    uint16_t statusword_ = 0;
    int16_t quick_stop_option_ = 2;
    int16_t abort_connection_option_ = 1;   // 0x6007 (CiA 402 default: fault signal)
    int16_t shutdown_option_ = 0;           // 0x605B: transition 8 (0 at once, 1 slow-down ramp first)
    int16_t disable_operation_option_ = 1;  // 0x605C: transition 5 (likewise)
    int16_t fault_reaction_option_ = 2;     // 0x605E: the Fault reaction's stop (Ramp below)
    uint16_t max_torque_ = 1000;            // 0x6072 [per mille of rated torque]: the motor's torque limit
    uint32_t profile_deceleration_ = 0;     // 0x6084 [counts/s²]: the slow-down ramp
    int8_t mode_ = 0;
    int8_t mode_display_ = 0;
    int32_t position_actual_ = 0;
    uint32_t following_error_window_ = 0;
    uint16_t following_error_timeout_ms_ = 0;
    int32_t velocity_actual_ = 0;
    uint32_t rated_torque_mnm_ = 0;
    int16_t torque_actual_ = 0;
    int32_t target_position_ = 0;
    uint8_t position_limit_count_ = 2;
    int32_t position_limit_min_ = 0, position_limit_max_ = 0;
    uint32_t quick_stop_deceleration_ = 0;
    uint8_t ip_count_ = 2;
    uint8_t ip_units_ = 1;
    int8_t ip_index_ = -3;
    int32_t following_error_actual_ = 0;
    uint32_t supported_modes_ = 1u << 7;  // bit 7: cyclic synchronous position

    // Drive state and motion.
    DriveState state_ = DriveState::kNotReadyToSwitchOn;
    // Slowing down before transition 5 or 8 (0x605C / 0x605B = 1): still Operation Enabled, braking
    // on the slow-down ramp, then slowing_to_.
    bool slowing_ = false;
    DriveState slowing_to_ = DriveState::kSwitchedOn;
    bool following_error_ = false;
    bool internal_limit_ = false;
    int64_t following_error_since_ns_ = -1;
    int64_t last_sync_ns_ = 0;
    uint64_t syncs_ = 0;
    double pos_ = 0.0;   // [counts]
    double pos_at_sync_ = 0.0;
    double vel_ = 0.0;   // [counts/s]
    double acc_ = 0.0;   // [counts/s²]
    double from_target_ = 0.0;  // interpolation: previous and current latched targets [counts]
    double to_target_ = 0.0;
    double interp_target_ = 0.0;    // the interpolated set-point now [counts]
    double interp_velocity_ = 0.0;  // its slope: velocity feed-forward [counts/s]
    int64_t last_motion_ns_ = 0;
    uint32_t malformed_ = 0;
};

}  // namespace svla::hal::sim
