// svla executive — Arm HAL set-up. See arm_hal.h.
#include "firmware/arm_hal.h"

#include <cmath>
#include <cstdio>

#include "firmware/realtime.h"

namespace svla::firmware {

namespace {
// The simulated drives' SYNC watchdog in a real-time simulation (hal.kind sim, real clock): how long
// a drive stays enabled without a SYNC before it faults (EMCY 0x8100). The SYNCs come from the
// control thread of a host that is not real-time and may be shared: the watchdog is as relaxed as
// the heartbeats (500 ms, below). At 200 ms it fired on a loaded 2-core host (load average 12-15) in
// one soak run out of three, 0.4-0.5 s after boot, while the control thread took over the SYNC from
// the boot sequence (docs/executive.md, 8a). A real drive keeps its own configured watchdog.
constexpr double kRealtimeSimSyncLossMs = 500.0;
}  // namespace

Result<hal::arm::CanArmConfig> arm_hal_config(const ExecutiveConfig& c, bool simulated_time) {
    hal::arm::CanArmConfig a;
    if (!c.arm_config.empty()) {
        SVLA_ASSIGN_OR_RETURN(a, hal::arm::load_can_arm_config(c.arm_config.c_str()));
    } else {
        a = hal::arm::default_franka_config();
        std::snprintf(a.interface, sizeof a.interface, "%s", c.hal == HalKind::kSim ? "sim0" : "can0");
        a.bitrate = c.hal == HalKind::kSim ? 0 : a.bitrate;
    }
    if (!c.interface.empty()) std::snprintf(a.interface, sizeof a.interface, "%s", c.interface.c_str());
    a.sync_period_ns = static_cast<std::int64_t>(std::llround(1e9 / c.control_rate_hz));
    a.feedback_deadline_ns = a.sync_period_ns * 7 / 10;
    a.max_missed_feedback = std::max(1, static_cast<int>(std::ceil(c.feedback_timeout_ms * 1e6 / static_cast<double>(a.sync_period_ns))));
    if (c.heartbeat_timeout_ms > 0) a.heartbeat_consumer_ms = static_cast<std::uint16_t>(c.heartbeat_timeout_ms);
    const bool realtime_sim = c.hal == HalKind::kSim && !simulated_time;
    if (realtime_sim) {
        // The drives run in a thread of a host that is not real-time (and may be shared): tolerate a
        // descheduled control or drive thread instead of stopping on it. The real bus keeps the
        // configured watchdogs.
        a.max_missed_feedback = std::max(a.max_missed_feedback, 200);
        a.heartbeat_consumer_ms = std::max<std::uint16_t>(a.heartbeat_consumer_ms, 500);
        a.drive_heartbeat_consumer_ms = std::max<std::uint16_t>(a.drive_heartbeat_consumer_ms, 500);
        a.max_missed_deadlines = 0;        // a descheduled control thread is the host, not the arm
        a.min_command_success_rate = 0.0;  // likewise for feedback that a descheduled drive thread sent late
        a.enable_timeout_ns = std::max<std::int64_t>(a.enable_timeout_ns, 5'000'000'000);
        a.sdo_timeout_ns = std::max<std::int64_t>(a.sdo_timeout_ns, 500'000'000);
        a.boot_timeout_ns = std::max<std::int64_t>(a.boot_timeout_ns, 5'000'000'000);
        // A drive thread descheduled for tens of milliseconds lags its target: widen the following
        // error windows so that host scheduling is not mistaken for a blocked joint.
        for (auto& j : a.joints) {
            j.following_error_window_rad = std::max(j.following_error_window_rad, 0.2);
            j.following_error_timeout_ms = std::max<std::uint16_t>(j.following_error_timeout_ms, 100);
        }
        a.gripper.following_error_window_m = std::max(a.gripper.following_error_window_m, 0.03);
    }
    if (c.hal == HalKind::kCan && a.bitrate == 0)
        return Error::make(ErrorCode::kInvalidArgument, "%s: bus.bitrate 0 (a simulated wire) on hal.kind can: give the real "
                           "bus's bitrate, so that its load can be checked", a.source);
    Status valid = hal::arm::validate_can_arm_config(a);
    if (!valid.ok()) return valid.error().with_context("%s at control.rate_hz %g", a.source, c.control_rate_hz);
    return a;
}

Result<std::unique_ptr<ArmHal>> ArmHal::create(const ExecutiveConfig& c, bool simulated_time, std::int64_t tick_ns) {
    std::unique_ptr<ArmHal> h(new ArmHal());
    SVLA_ASSIGN_OR_RETURN(h->arm_config_, arm_hal_config(c, simulated_time));
    hal::arm::CanArmConfig& a = h->arm_config_;
    const bool realtime_sim = c.hal == HalKind::kSim && !simulated_time;

    if (c.hal == HalKind::kCan) {
        h->clock_ = &hal::can::monotonic_clock();
        hal::can::SocketCanOptions so;
        so.fd = a.fd;
        SVLA_TRY(h->socketcan_.open(a.interface, so));
        SVLA_TRY(h->arm_.init(h->socketcan_, a, c.robot_model));
        std::snprintf(h->description_, sizeof h->description_, "CAN bus %s, %d joint drives%s, SYNC %.3f ms, %s limits", a.interface,
                      hal::arm::kJoints, a.gripper.present ? " + hand" : "", a.sync_period_ns * 1e-6,
                      hal::arm::robot_model_name(c.robot_model));
        return h;
    }

    // The simulated robot.
    if (simulated_time) {
        h->sim_clock_ = std::make_unique<hal::can::SimClock>(tick_ns);
        h->clock_ = h->sim_clock_.get();
    } else {
        h->clock_ = &hal::can::monotonic_clock();
    }
    h->sim_bus_ = std::make_unique<hal::can::SimBus>();
    SVLA_TRY(h->sim_bus_->create(*h->clock_));
    SVLA_TRY(h->sim_bus_->open_endpoint(h->master_ep_, a.interface));
    hal::arm::JointPositions start;
    start.q = c.sim_start;
    hal::sim::SimRobotConfig rc = hal::sim::sim_robot_config(a, start, hal::arm::joint_limits(c.robot_model), c.sim_gripper_width);
    h->robot_ = std::make_unique<hal::sim::SimRobot>();
    if (simulated_time) {
        // One endpoint per drive: separate controllers, as on a real bus (bus-off per drive).
        hal::can::CanBus* eps[kMaxDrives];
        for (int i = 0; i < rc.n_drives; ++i) {
            SVLA_TRY(h->sim_bus_->open_endpoint(h->drive_ep_[i], a.interface));
            eps[i] = &h->drive_ep_[i];
        }
        SVLA_TRY(h->robot_->init(rc, eps, rc.n_drives));
        h->sim_clock_->add_process(h->robot_.get());
    } else {
        const int sync_loss_periods = static_cast<int>(std::ceil(kRealtimeSimSyncLossMs * 1e6 / static_cast<double>(a.sync_period_ns)));
        for (int i = 0; i < rc.n_drives; ++i) rc.drives[i].sync_loss_periods = sync_loss_periods;
        SVLA_TRY(h->sim_bus_->open_endpoint(h->drive_ep_[0], a.interface));
        SVLA_TRY(h->robot_->init(rc, h->drive_ep_[0]));
    }
    h->faults_ = std::make_unique<hal::sim::FaultInjector>(*h->robot_, h->sim_bus_.get());
    h->robot_->power_on();
    if (!simulated_time) {
        ArmHal* self = h.get();
        const int priority = c.realtime ? c.realtime_priority : 0;
        h->robot_thread_ = std::thread([self, priority] {
            // The simulated drives stand for hardware: as real-time as the control thread when permitted.
            if (priority > 0) (void)make_thread_realtime(priority, -1);
            (void)self->robot_->run(self->stop_);
        });
    }
    SVLA_TRY(h->arm_.init(h->master_ep_, a, c.robot_model));
    std::snprintf(h->description_, sizeof h->description_,
                  "simulated robot: %d CiA 402 drives (7 joints%s) on a SimBus, %s time, SYNC %.3f ms, %s limits%s", rc.n_drives,
                  a.gripper.present ? " + hand" : "", simulated_time ? "simulated" : "real", a.sync_period_ns * 1e-6,
                  hal::arm::robot_model_name(c.robot_model),
                  realtime_sim ? "; watchdogs relaxed for a non-real-time host (feedback 200 cycles, heartbeats and drive SYNC 500 ms, following error 0.2 rad / 30 mm, "
                                 "no deadline or success-rate stop)" : "");
    return h;
}

void ArmHal::stop() {
    stop_.store(true, std::memory_order_release);
    if (robot_thread_.joinable()) robot_thread_.join();
}

ArmHal::~ArmHal() {
    stop();
    if (sim_clock_ && robot_) sim_clock_->remove_process(robot_.get());
}

}  // namespace svla::firmware
