// svla HAL — the Franka arm over CANopen: 7 CiA 402 joint drives in cyclic synchronous position mode
// (and the hand as an eighth drive) behind the Arm interface.
//
// Each cycle (Arm::cycle): sleep to the period boundary → take in late frames → check heartbeats,
// EMCY, drive faults, following errors and the bus → stage the controlword of every drive (the
// CiA 402 step toward its goal: enabled, disabled, quick stop, fault reset) and the targets
// (encoder counts = rad × counts_per_rad) → RPDOs + SYNC → collect the TPDOs → RobotState.
// A stop error on any node (heartbeat lost, EMCY, drive fault, following error, missing
// feedback, bus-off, TX queue full, a drive leaving Operation Enabled unasked, statusword bit 4
// lost or bit 11 set in move mode, N late cycles in a row, a low command success rate)
// quick-stops every drive in the same cycle and puts the arm in kFault until recover(). The
// master produces its own heartbeat from the cycle; each drive's 0x1016 watches it and quick-stops
// on its own (0x6007) when the cycle stops. docs/hal.md §5a lists every guard.
#pragma once

#include <cstdint>

#include "hal/arm/arm.h"
#include "hal/arm/can_arm_config.h"
#include "hal/arm/franka_limit_check.h"
#include "hal/arm/franka_model.h"
#include "hal/can/can_bus.h"
#include "hal/canopen/master.h"

namespace svla::hal::arm {

class FrankaCanArm final : public Arm {
public:
    FrankaCanArm() = default;
    FrankaCanArm(const FrankaCanArm&) = delete;
    FrankaCanArm& operator=(const FrankaCanArm&) = delete;

    // `model` picks the limits: commands are checked against FrankaLimitCheck(model) (or `check`,
    // when given; not owned), the drives get the documented position limits as 0x607D.
    Status init(can::CanBus& bus, const CanArmConfig& config, RobotModel model = RobotModel::kPanda,
                const JointLimitCheck* check = nullptr);

    Status bring_up() override;
    Status enable() override;
    Status disable() override;
    Status recover() override;
    Status quick_stop() override;
    Status cycle() override;
    void read_state(ArmState& state) const override { state = state_; }
    Status write_command(const JointPositions& command) override;
    Status write_gripper(const GripperCommand& command) override;
    Duration cycle_period() const override { return Duration(config_.sync_period_ns); }
    const Error& last_error() const override { return last_error_; }

    canopen::Master& master() { return master_; }
    const CanArmConfig& config() const { return config_; }

    // Timing of the cycles so far (simulation figures: SYNC jitter, feedback wait).
    struct CycleStats {
        uint64_t cycles = 0;
        uint64_t overruns = 0;          // boundary already past when cycle() was called
        int64_t max_sync_jitter_ns = 0; // |SYNC send time − boundary|
        double sum_sync_jitter_ns = 0;
        int64_t max_feedback_ns = 0;    // SYNC → last TPDO in
        uint64_t incomplete_feedback = 0;
    };
    const CycleStats& stats() const { return stats_; }

private:
    enum class Goal : uint8_t { kDisabled, kEnabled, kQuickStop, kFaultReset };
    int drive_count() const { return master_.node_count(); }
    bool gripper_index(int i) const { return config_.gripper.present && i == kJoints; }
    // Events since the last look: latches errors, reacts; returns the first new one.
    Status check_events();
    // Statusword bits beyond the state: 7 (warning, reported), and in move mode the state itself
    // (left Operation Enabled unasked), 4 (voltage enabled) and 11 (internal limit active).
    template <typename Raise>
    void check_statusword(int i, canopen::DriveState ds, bool in_move, Raise& raise);
    // sync.max_missed_deadlines cycles in a row that started a period late → stop and latch.
    Status check_deadlines();
    // control_command_success_rate under sync.min_command_success_rate → stop and latch.
    Status check_success_rate();
    void stop_all(const Error& why);
    void stage_outputs();
    void update_state();
    // Cycles until done() or the time-out; on time-out the error lists the drives not in `want`.
    Status run_until(bool (FrankaCanArm::*done)() const, int64_t timeout_ns, const char* what, DriveState want);
    bool all_enabled() const;
    bool all_disabled() const;
    bool none_in_fault() const;
    Error describe_drives(ErrorCode code, const char* what, DriveState want) const;
    int32_t to_counts(int i, double value) const;

    can::CanBus* bus_ = nullptr;
    CanArmConfig config_;
    canopen::Master master_;
    FrankaModel model_;
    FrankaLimitCheck franka_check_;
    const JointLimitCheck* check_ = nullptr;

    ArmState state_;
    Goal goal_[canopen::kMaxNodes] = {};
    int fault_reset_phase_[canopen::kMaxNodes] = {};
    // The target of a drive that is enabled but not following commands: its position when it
    // became enabled, frozen, so that no feedback sample (real, corrupt or forged) moves it.
    int32_t hold_counts_[canopen::kMaxNodes] = {};
    JointPositions target_;         // last accepted command [rad]
    CommandHistory accepted_;       // … and its backward differences, for the limit check
    JointPositions sent_;           // targets sent with the last SYNC
    JointPositions sent_before_;    // … and with the SYNC before (what the drives have reached)
    JointVector dq_sent_{};         // backward difference of the sent targets
    double gripper_goal_ = 0, gripper_speed_ = 0, gripper_target_ = 0;
    int64_t next_cycle_ns_ = 0;
    int64_t start_ns_ = 0;
    bool started_ = false;
    uint64_t feedback_history_[2] = {};  // last 100 cycles (bit set: all feedback in)
    int feedback_pos_ = 0;
    static constexpr int kSuccessWindow = 100;  // cycles, as libfranka's control_command_success_rate
    int window_cycles_ = 0;                      // cycles in the window so far (reset by recover())
    int late_in_a_row_ = 0;                      // cycles in a row that started a period late
    Error last_error_;
    CycleStats stats_;
};

}  // namespace svla::hal::arm
