#include "hal/arm/franka_can_arm.h"

#include <cmath>
#include <cstring>

#include "hal/canopen/cia402.h"

namespace svla::hal::arm {

using canopen::DriveGoal;
using canopen::NodeStatus;

// ---------------------------------------------------------------------------------------------
// Set-up

Status FrankaCanArm::init(can::CanBus& bus, const CanArmConfig& config, RobotModel model, const JointLimitCheck* check) {
    SVLA_TRY(validate_can_arm_config(config));
    bus_ = &bus;
    config_ = config;
    model_ = FrankaModel(model);
    franka_check_ = FrankaLimitCheck(model);
    check_ = check ? check : &franka_check_;
    canopen::MasterConfig mc = make_master_config(config, &joint_limits(model));
    SVLA_TRY(master_.init(bus, mc));
    state_ = ArmState{};
    state_.gripper.present = config.gripper.present;
    state_.gripper.max_width = config.gripper.max_width_m;
    for (int i = 0; i < canopen::kMaxNodes; i++) {
        goal_[i] = Goal::kDisabled;
        fault_reset_phase_[i] = 0;
    }
    started_ = false;
    stats_ = CycleStats{};
    last_error_ = Error();
    return {};
}

int32_t FrankaCanArm::to_counts(int i, double value) const {
    if (!gripper_index(i)) return joint_to_counts(config_.joints[i], value);  // with the joint's calibration
    double c = std::round(value * config_.gripper.counts_per_m);
    if (c > 2147483647.0) c = 2147483647.0;
    if (c < -2147483648.0) c = -2147483648.0;
    return static_cast<int32_t>(c);
}

Status FrankaCanArm::bring_up() {
    if (!bus_) return Error(ErrorCode::kState, "FrankaCanArm: init() first");
    state_.robot_mode = RobotMode::kOff;
    Status s = master_.bring_up();
    if (!s.ok()) {
        last_error_ = s.error();
        return s;
    }
    started_ = true;
    start_ns_ = bus_->clock().now_ns();
    next_cycle_ns_ = start_ns_;
    for (int i = 0; i < drive_count(); i++) goal_[i] = Goal::kDisabled;
    state_.robot_mode = RobotMode::kIdle;
    // A few cycles so that the state holds real feedback before anybody looks at it.
    for (int k = 0; k < 3; k++) SVLA_TRY(cycle());
    for (int j = 0; j < kJoints; j++) target_.q[j] = sent_.q[j] = sent_before_.q[j] = state_.robot.q[j];
    accepted_.reset(target_.q);
    gripper_goal_ = gripper_target_ = state_.gripper.width;
    return {};
}

// ---------------------------------------------------------------------------------------------
// The cycle

void FrankaCanArm::stop_all(const Error& why) {
    last_error_ = why;
    for (int i = 0; i < drive_count(); i++)
        if (goal_[i] != Goal::kFaultReset) goal_[i] = Goal::kQuickStop;
    state_.robot_mode = RobotMode::kFault;
}

Status FrankaCanArm::check_events() {
    ArmErrors& e = state_.current_errors;
    const bool in_move = state_.robot_mode == RobotMode::kMove;
    Status first;
    auto raise = [&](const Error& err) {
        if (first.ok()) first = err;
        stop_all(err);
    };
    const can::BusErrorState& bs = bus_->error_state();
    if (bs.state == can::BusState::kBusOff && !e.bus_off) {
        e.bus_off = true;
        raise(Error::make(ErrorCode::kDevice, "CAN %s is bus-off: nothing is sent until the controller restarts "
                          "(ip link set %s type can restart, or restart-ms); then recover()", bus_->name(), bus_->name()));
    }
    if (bs.state == can::BusState::kErrorPassive && !e.bus_error_passive) {
        e.bus_error_passive = true;  // a warning: the bus still works, but something is wrong with it
        last_error_ = Error::make(ErrorCode::kDevice, "CAN %s is error-passive (TX errors %u, RX errors %u)", bus_->name(),
                                  bs.tx_error_counter, bs.rx_error_counter);
    }
    for (int i = 0; i < drive_count(); i++) {
        NodeStatus& n = master_.node(i);
        const canopen::NodeSetup& s = master_.setup(i);
        const uint8_t bit = static_cast<uint8_t>(1u << i);
        if ((n.heartbeat_lost || n.rebooted || n.left_operational) && !(e.lost_nodes & bit)) {
            e.lost_nodes |= bit;
            e.heartbeat_lost = true;
            if (n.rebooted)
                raise(Error::make(ErrorCode::kDevice, "%s (node %u) rebooted (boot-up message while running); all drives "
                                  "quick-stopped", s.name, s.id));
            else if (n.left_operational)
                raise(Error::make(ErrorCode::kDevice, "%s (node %u) left NMT operational (heartbeat says %s); all drives "
                                  "quick-stopped", s.name, s.id, canopen::nmt_state_name(n.nmt)));
            else
                raise(Error::make(ErrorCode::kTimeout, "heartbeat of %s (node %u) lost: none for more than %u ms; all drives "
                                  "quick-stopped", s.name, s.id, s.heartbeat_consumer_ms));
        }
        if (n.feedback_lost && !(e.lost_nodes & bit)) {
            e.lost_nodes |= bit;
            e.communication_constraints_violation = true;
            raise(Error::make(ErrorCode::kTimeout, "%s (node %u): no TPDOs for %d SYNCs in a row; all drives quick-stopped",
                              s.name, s.id, master_.config().max_missed_feedback));
        }
        if (n.emcy_pending) {
            n.emcy_pending = false;
            if (n.last_emcy.code != canopen::emcy::kNoError) {
                e.emergency = true;
                e.emcy_code[i] = n.last_emcy.code;
                e.error_register[i] = n.last_emcy.error_register;
                raise(Error::make(ErrorCode::kDevice, "EMCY from %s (node %u): 0x%04X %s, error register 0x%02X; all drives "
                                  "quick-stopped", s.name, s.id, n.last_emcy.code, canopen::emcy_code_text(n.last_emcy.code),
                                  n.last_emcy.error_register));
            }
        }
        if (n.pd.statusword == 0 && n.tpdo_sync[0] == 0) continue;  // no feedback yet
        const canopen::DriveState ds = canopen::decode_statusword(n.pd.statusword);
        if ((ds == canopen::DriveState::kFault || ds == canopen::DriveState::kFaultReactionActive) &&
            goal_[i] != Goal::kFaultReset && !e.drive_fault) {
            e.drive_fault = true;
            raise(Error::make(ErrorCode::kDevice, "%s (node %u) is in %s (statusword 0x%04X, last EMCY 0x%04X); all drives "
                              "quick-stopped", s.name, s.id, drive_state_name(ds), n.pd.statusword, n.last_emcy.code));
        }
        if ((n.pd.statusword & canopen::sw::kFollowingError) && !e.following_error) {
            e.following_error = true;
            raise(Error::make(ErrorCode::kDevice, "%s (node %u) reports a following error (statusword 0x%04X); all drives "
                              "quick-stopped", s.name, s.id, n.pd.statusword));
        }
        check_statusword(i, ds, in_move, raise);
    }
    return first;
}

template <typename Raise>
void FrankaCanArm::check_statusword(int i, canopen::DriveState ds, bool in_move, Raise& raise) {
    ArmErrors& e = state_.current_errors;
    const NodeStatus& n = master_.node(i);
    const canopen::NodeSetup& s = master_.setup(i);
    const uint16_t sw = n.pd.statusword;
    const uint8_t bit = static_cast<uint8_t>(1u << i);
    const bool faulted = ds == canopen::DriveState::kFault || ds == canopen::DriveState::kFaultReactionActive;
    // Bit 7 (warning): the drive still works; reported once per node, never a stop.
    if ((sw & canopen::sw::kWarning) && !(e.warning_nodes & bit)) {
        e.warning_nodes |= bit;
        e.drive_warning = true;
        if (!e.any_stop())  // a warning never hides the error that stopped the arm
            last_error_ = Error::make(ErrorCode::kDevice, "%s (node %u) sets the warning bit 7 (statusword 0x%04X, last "
                                      "EMCY 0x%04X)", s.name, s.id, sw, n.last_emcy.code);
    }
    if (!in_move || goal_[i] != Goal::kEnabled || faulted) return;
    // In move mode every drive was asked to be, and was, Operation Enabled. Anything else came from
    // the drive (its stop input, STO, undervoltage): stop all and latch; never walk it back.
    if (ds != canopen::DriveState::kOperationEnabled) {
        if (e.left_enabled_nodes & bit) return;
        e.left_enabled_nodes |= bit;
        e.drive_left_operation_enabled = true;
        raise(Error::make(ErrorCode::kDevice, "%s (node %u) left Operation enabled unasked, now %s (statusword 0x%04X, last "
                          "EMCY 0x%04X); all drives quick-stopped, recover() to continue", s.name, s.id, drive_state_name(ds), sw,
                          n.last_emcy.code));
        return;
    }
    if (!(sw & canopen::sw::kVoltageEnabled) && !e.voltage_lost) {
        e.voltage_lost = true;
        raise(Error::make(ErrorCode::kDevice, "%s (node %u) is Operation enabled without voltage (statusword 0x%04X, bit 4 "
                          "clear: main power lost?); all drives quick-stopped", s.name, s.id, sw));
    }
    if ((sw & canopen::sw::kInternalLimitActive) && !(e.limit_nodes & bit)) {
        e.limit_nodes |= bit;
        e.internal_limit_active = true;
        raise(Error::make(ErrorCode::kDevice, "%s (node %u) reports internal limit active (statusword 0x%04X, bit 11): it no "
                          "longer follows the command (a target outside 0x607D: check the joint calibration); all drives "
                          "quick-stopped", s.name, s.id, sw));
    }
}

void FrankaCanArm::stage_outputs() {
    const double period_s = static_cast<double>(config_.sync_period_ns) * 1e-9;
    if (state_.robot_mode == RobotMode::kMove && config_.gripper.present) {
        // Ramp the gripper target toward its goal at the commanded speed.
        const double step = gripper_speed_ * period_s;
        const double d = gripper_goal_ - gripper_target_;
        gripper_target_ += d > step ? step : (d < -step ? -step : d);
    }
    for (int i = 0; i < drive_count(); i++) {
        NodeStatus& n = master_.node(i);
        const canopen::DriveState ds = canopen::decode_statusword(n.pd.statusword);
        uint16_t cw;
        switch (goal_[i]) {
            case Goal::kFaultReset:
                // The reset acts on a rising edge of bit 7: one cycle low, then high until the
                // drive has left Fault, then low again.
                if (fault_reset_phase_[i] == 0) {
                    cw = canopen::cw::kDisableVoltage;
                    fault_reset_phase_[i] = 1;
                } else if (ds == canopen::DriveState::kFault && fault_reset_phase_[i] == 1) {
                    cw = canopen::cw::kFaultResetCmd;
                } else {
                    cw = canopen::cw::kDisableVoltage;
                    if (ds != canopen::DriveState::kFault) goal_[i] = Goal::kDisabled;
                }
                break;
            case Goal::kEnabled:
                // The enable sequence runs only inside enable(). In move mode a drive that is not
                // Operation Enabled is quick-stopped (check_events has latched why), never re-enabled.
                if (state_.robot_mode == RobotMode::kMove && ds != canopen::DriveState::kOperationEnabled)
                    cw = canopen::controlword_toward(DriveGoal::kQuickStop, ds);
                else
                    cw = canopen::controlword_toward(DriveGoal::kEnabled, ds);
                break;
            case Goal::kQuickStop: cw = canopen::controlword_toward(DriveGoal::kQuickStop, ds); break;
            default: cw = canopen::controlword_toward(DriveGoal::kDisabled, ds); break;
        }
        n.pd.controlword = cw;
        n.pd.modes_of_operation = static_cast<int8_t>(canopen::Mode::kCyclicSynchronousPosition);
        const bool enabled = ds == canopen::DriveState::kOperationEnabled;
        const bool following = state_.robot_mode == RobotMode::kMove && enabled && goal_[i] == Goal::kEnabled;
        // Not following (enabling, stopping, faulted): a disabled drive ignores its target, so it
        // tracks the measured position and the moment the drive is enabled nothing jumps; once
        // enabled the hold target is frozen at the last target sent (cycle() keeps it), so the
        // RPDO that carries a quick stop or disable also carries where the drive was going, never
        // an older position (a drive may apply the target of that SYNC before the controlword).
        if (!enabled) hold_counts_[i] = n.pd.position_actual_value;
        if (!following) {
            n.pd.target_position = hold_counts_[i];
        } else if (gripper_index(i)) {
            n.pd.target_position = to_counts(i, gripper_target_);
        } else if (i < kJoints) {
            n.pd.target_position = to_counts(i, target_.q[i]);
        }
    }
}

void FrankaCanArm::update_state() {
    ArmState& s = state_;
    RobotState& r = s.robot;
    for (int i = 0; i < drive_count(); i++) {
        const NodeStatus& n = master_.node(i);
        const canopen::DriveState ds = canopen::decode_statusword(n.pd.statusword);
        if (gripper_index(i)) {
            s.gripper.width = n.pd.position_actual_value / config_.gripper.counts_per_m;
            s.gripper.width_d = gripper_target_;
            s.gripper.drive_state = ds;
            continue;
        }
        if (i >= kJoints) continue;
        const JointDriveConfig& d = config_.joints[i];
        r.q[i] = counts_to_joint(d, n.pd.position_actual_value);
        r.dq[i] = velocity_from_drive(d, n.pd.velocity_actual_value);
        r.tau_J[i] = torque_from_drive(d, n.pd.torque_actual_value);
        s.drive_state[i] = ds;
        s.statusword[i] = n.pd.statusword;
        s.q_followed[i] = sent_before_.q[i];
    }
    r.q_d = sent_.q;
    r.O_T_EE = to_pose16(model_.forward(to_vector7(r.q)));
    s.sync_count = master_.sync_count();
    r.time_s = static_cast<double>(master_.last_sync_ns() - start_ns_) * 1e-9;
    int ok = 0;
    for (uint64_t w : feedback_history_) ok += __builtin_popcountll(w);
    s.control_command_success_rate =
        window_cycles_ ? static_cast<double>(ok) / static_cast<double>(window_cycles_) : 0.0;
}

Status FrankaCanArm::cycle() {
    if (!started_) return Error(ErrorCode::kState, "FrankaCanArm: bring_up() first");
    can::Clock& clock = bus_->clock();
    const int64_t period = config_.sync_period_ns;
    if (clock.now_ns() > next_cycle_ns_ + period) {  // a missed boundary: start a new grid from now
        stats_.overruns++;
        late_in_a_row_++;
        next_cycle_ns_ = clock.now_ns();
    } else {
        late_in_a_row_ = 0;
    }
    clock.sleep_until(next_cycle_ns_);
    const int64_t boundary = next_cycle_ns_;
    next_cycle_ns_ += period;

    master_.process_received();
    master_.check_heartbeats(clock.now_ns());
    Status first = check_events();
    Status timing = check_deadlines();
    if (first.ok()) first = timing;
    stage_outputs();

    bool complete = false;
    if (!master_.bus_off()) {
        Status sent = master_.produce_heartbeat(clock.now_ns());
        if (sent.ok()) sent = master_.send_rpdos();
        if (sent.ok()) sent = master_.send_sync();
        if (!sent.ok()) {
            if (!state_.current_errors.send_failed && sent.code() == ErrorCode::kIo) {
                state_.current_errors.send_failed = true;
                stop_all(sent.error());
                if (first.ok()) first = sent;
            }
        } else {
            // What went out is what an enabled drive holds when it stops following (stage_outputs).
            for (int i = 0; i < drive_count(); i++)
                if (canopen::decode_statusword(master_.node(i).pd.statusword) == canopen::DriveState::kOperationEnabled)
                    hold_counts_[i] = master_.node(i).pd.target_position;
            sent_before_ = sent_;
            const double period_s = static_cast<double>(period) * 1e-9;
            for (int j = 0; j < kJoints; j++) {
                sent_.q[j] = counts_to_joint(config_.joints[j], master_.node(j).pd.target_position);
                // libfranka's q_d, dq_d, ddq_d: the command and its backward differences.
                const double dq = (sent_.q[j] - sent_before_.q[j]) / period_s;
                state_.robot.ddq_d[j] = (dq - dq_sent_[j]) / period_s;
                state_.robot.dq_d[j] = dq_sent_[j] = dq;
            }
            const int64_t jitter = std::llabs(master_.last_sync_ns() - boundary);
            if (jitter > stats_.max_sync_jitter_ns) stats_.max_sync_jitter_ns = jitter;
            stats_.sum_sync_jitter_ns += static_cast<double>(jitter);
            Result<int> missing = master_.collect_feedback(master_.last_sync_ns() + config_.feedback_deadline_ns);
            complete = missing.ok() && *missing == 0;
            if (complete) {
                const int64_t waited = clock.now_ns() - master_.last_sync_ns();
                if (waited > stats_.max_feedback_ns) stats_.max_feedback_ns = waited;
            } else {
                stats_.incomplete_feedback++;
            }
        }
    }
    stats_.cycles++;
    if (window_cycles_ < kSuccessWindow) window_cycles_++;
    const int bit = feedback_pos_ % 100;
    uint64_t& word = feedback_history_[bit / 64];
    const uint64_t mask = uint64_t{1} << (bit % 64);
    word = complete ? (word | mask) : (word & ~mask);
    feedback_pos_ = (feedback_pos_ + 1) % 100;

    Status second = check_events();
    update_state();
    if (second.ok()) second = check_success_rate();
    return first.ok() ? second : first;
}

Status FrankaCanArm::check_deadlines() {
    ArmErrors& e = state_.current_errors;
    // Already stopping for another reason: that reason stays the one last_error() names.
    if (config_.max_missed_deadlines <= 0 || late_in_a_row_ < config_.max_missed_deadlines || e.missed_deadlines ||
        state_.robot_mode == RobotMode::kFault)
        return {};
    e.missed_deadlines = true;
    Error err = Error::make(ErrorCode::kTimeout, "%d control cycles in a row started more than one SYNC period (%lld us) late "
                            "(limit sync.max_missed_deadlines = %d): the control thread does not keep up; all drives "
                            "quick-stopped", late_in_a_row_, static_cast<long long>(config_.sync_period_ns / 1000),
                            config_.max_missed_deadlines);
    stop_all(err);
    return err;
}

Status FrankaCanArm::check_success_rate() {
    ArmErrors& e = state_.current_errors;
    // Judged over a full window only: a rate over a handful of cycles says nothing.
    // (A fault already latched stops the arm; its lost node's missing feedback says nothing new.)
    if (config_.min_command_success_rate <= 0 || window_cycles_ < kSuccessWindow || e.low_command_success_rate ||
        !master_.monitoring() || state_.robot_mode == RobotMode::kFault)
        return {};
    if (state_.control_command_success_rate >= config_.min_command_success_rate) return {};
    e.low_command_success_rate = true;
    Error err = Error::make(ErrorCode::kTimeout, "control command success rate %.2f over the last %d cycles is under the limit "
                            "%.2f (sync.min_command_success_rate): feedback keeps missing its deadline; all drives "
                            "quick-stopped", state_.control_command_success_rate, kSuccessWindow,
                            config_.min_command_success_rate);
    stop_all(err);
    return err;
}

// ---------------------------------------------------------------------------------------------
// Mode changes

bool FrankaCanArm::all_enabled() const {
    for (int i = 0; i < drive_count(); i++)
        if (canopen::decode_statusword(master_.node(i).pd.statusword) != canopen::DriveState::kOperationEnabled) return false;
    return true;
}

bool FrankaCanArm::all_disabled() const {
    for (int i = 0; i < drive_count(); i++)
        if (canopen::decode_statusword(master_.node(i).pd.statusword) != canopen::DriveState::kSwitchOnDisabled) return false;
    return true;
}

bool FrankaCanArm::none_in_fault() const {
    for (int i = 0; i < drive_count(); i++) {
        const canopen::DriveState ds = canopen::decode_statusword(master_.node(i).pd.statusword);
        if (ds == canopen::DriveState::kFault || ds == canopen::DriveState::kFaultReactionActive) return false;
        if (goal_[i] == Goal::kFaultReset) return false;
    }
    return true;
}

Error FrankaCanArm::describe_drives(ErrorCode code, const char* what, DriveState want) const {
    char list[200] = {};
    size_t used = 0;
    for (int i = 0; i < drive_count(); i++) {
        const NodeStatus& n = master_.node(i);
        const DriveState ds = canopen::decode_statusword(n.pd.statusword);
        if (ds == want) continue;
        const int w = std::snprintf(list + used, sizeof list - used, "%s%s in %s (statusword 0x%04X, error 0x%04X)",
                                    used ? ", " : "", master_.setup(i).name, drive_state_name(ds), n.pd.statusword,
                                    n.last_emcy.code);
        if (w < 0 || static_cast<size_t>(w) >= sizeof list - used) break;
        used += static_cast<size_t>(w);
    }
    return Error::make(code, "%s: %s", what, list);
}

Status FrankaCanArm::run_until(bool (FrankaCanArm::*done)() const, int64_t timeout_ns, const char* what,
                               DriveState want) {
    const int64_t deadline = bus_->clock().now_ns() + timeout_ns;
    for (;;) {
        Status s = cycle();
        if (!s.ok()) return s.error().with_context("%s", what);
        if ((this->*done)()) return {};
        if (bus_->clock().now_ns() >= deadline) {
            char w[96];
            std::snprintf(w, sizeof w, "%s: not done within %lld ms", what, static_cast<long long>(timeout_ns / 1'000'000));
            return describe_drives(ErrorCode::kTimeout, w, want);
        }
    }
}

Status FrankaCanArm::enable() {
    if (!started_) return Error(ErrorCode::kState, "FrankaCanArm: bring_up() first");
    if (state_.current_errors.any_stop())
        return Error::make(ErrorCode::kState, "enable: errors are latched, recover() first (last: %s)", last_error_.message());
    for (int i = 0; i < drive_count(); i++) goal_[i] = Goal::kEnabled;
    state_.robot_mode = RobotMode::kEnabling;
    Status s = run_until(&FrankaCanArm::all_enabled, config_.enable_timeout_ns, "enable (0x06 → 0x07 → 0x0F)",
                         DriveState::kOperationEnabled);
    if (!s.ok()) {
        last_error_ = s.error();
        if (state_.robot_mode == RobotMode::kEnabling) {
            for (int i = 0; i < drive_count(); i++) goal_[i] = Goal::kDisabled;
            state_.robot_mode = RobotMode::kIdle;
        }
        return s;
    }
    for (int j = 0; j < kJoints; j++) target_.q[j] = state_.robot.q[j];
    dq_sent_ = JointVector{};
    accepted_.reset(target_.q);
    gripper_goal_ = gripper_target_ = state_.gripper.width;
    gripper_speed_ = 0;
    state_.robot_mode = RobotMode::kMove;
    return {};
}

Status FrankaCanArm::disable() {
    if (!started_) return Error(ErrorCode::kState, "FrankaCanArm: bring_up() first");
    for (int i = 0; i < drive_count(); i++)
        if (goal_[i] != Goal::kFaultReset) goal_[i] = Goal::kDisabled;
    if (state_.robot_mode != RobotMode::kFault) state_.robot_mode = RobotMode::kIdle;
    Status s = run_until(&FrankaCanArm::all_disabled, config_.enable_timeout_ns, "disable", DriveState::kSwitchOnDisabled);
    if (!s.ok()) last_error_ = s.error();
    return s;
}

Status FrankaCanArm::quick_stop() {
    if (!started_) return Error(ErrorCode::kState, "FrankaCanArm: bring_up() first");
    for (int i = 0; i < drive_count(); i++)
        if (goal_[i] != Goal::kFaultReset) goal_[i] = Goal::kQuickStop;
    if (state_.robot_mode != RobotMode::kFault) state_.robot_mode = RobotMode::kQuickStop;
    return {};
}

Status FrankaCanArm::recover() {
    if (!started_) return Error(ErrorCode::kState, "FrankaCanArm: bring_up() first");
    if (master_.bus_off())
        return Error::make(ErrorCode::kState, "recover: %s is still bus-off; restart the controller first", bus_->name());
    master_.clear_errors();
    state_.current_errors = ArmErrors{};
    // The success-rate window starts again: the misses that caused the fault are behind us.
    feedback_history_[0] = feedback_history_[1] = 0;
    feedback_pos_ = 0;
    window_cycles_ = 0;
    late_in_a_row_ = 0;
    for (int i = 0; i < drive_count(); i++) {
        const canopen::DriveState ds = canopen::decode_statusword(master_.node(i).pd.statusword);
        const bool faulted = ds == canopen::DriveState::kFault || ds == canopen::DriveState::kFaultReactionActive;
        goal_[i] = faulted ? Goal::kFaultReset : Goal::kDisabled;
        fault_reset_phase_[i] = 0;
    }
    state_.robot_mode = RobotMode::kIdle;
    Status s = run_until(&FrankaCanArm::none_in_fault, config_.enable_timeout_ns, "recover (fault reset, bit 7 rising edge)",
                         DriveState::kSwitchOnDisabled);
    if (!s.ok()) {
        last_error_ = s.error();
        state_.current_errors.drive_fault = true;
        state_.robot_mode = RobotMode::kFault;
        return s;
    }
    // Watch for a while (one heartbeat consumer time and a few cycles) that nothing comes back.
    const int64_t watch_ns = static_cast<int64_t>(config_.heartbeat_consumer_ms) * 1'000'000 + 5 * config_.sync_period_ns;
    const int64_t until = bus_->clock().now_ns() + watch_ns;
    while (bus_->clock().now_ns() < until) {
        Status c = cycle();
        if (!c.ok()) return c.error().with_context("recover: the fault came back");
    }
    return {};
}

Status FrankaCanArm::write_command(const JointPositions& command) {
    if (state_.robot_mode != RobotMode::kMove) {
        state_.refused_commands++;
        return Error::make(ErrorCode::kState, "write_command: the arm is in mode '%s', not 'move' (enable() first; after a "
                           "fault, recover())", robot_mode_name(state_.robot_mode));
    }
    for (int j = 0; j < kJoints; j++) {
        if (!std::isfinite(command.q[j])) {
            state_.refused_commands++;
            return Error::make(ErrorCode::kInvalidArgument, "write_command: joint %d is not a finite number; target held", j + 1);
        }
    }
    const double dt_s = static_cast<double>(config_.sync_period_ns) * 1e-9;
    Status s = check_->check(command, accepted_, dt_s);
    if (!s.ok()) {
        state_.refused_commands++;
        state_.current_errors.joint_position_limits_violation = true;
        last_error_ = s.error().with_context("write_command refused, target held");
        return last_error_;
    }
    target_ = command;
    accepted_.accept(command, dt_s);
    return {};
}

Status FrankaCanArm::write_gripper(const GripperCommand& c) {
    if (!config_.gripper.present) return Error(ErrorCode::kUnsupported, "write_gripper: no gripper configured");
    if (state_.robot_mode != RobotMode::kMove) {
        state_.refused_commands++;
        return Error::make(ErrorCode::kState, "write_gripper: the arm is in mode '%s', not 'move'", robot_mode_name(state_.robot_mode));
    }
    if (!std::isfinite(c.width) || !std::isfinite(c.speed) || c.width < 0 || c.width > config_.gripper.max_width_m ||
        c.speed <= 0 || c.speed > config_.gripper.max_speed_m_s) {
        state_.refused_commands++;
        return Error::make(ErrorCode::kInvalidArgument, "write_gripper: width %.4f m (0..%.3f) at %.3f m/s (0..%.3f) refused",
                           c.width, config_.gripper.max_width_m, c.speed, config_.gripper.max_speed_m_s);
    }
    gripper_goal_ = c.width;
    gripper_speed_ = c.speed;
    return {};
}

}  // namespace svla::hal::arm
