// svla-can-bringup — bring a CANopen arm up from power-on to Operation Enabled, on a real SocketCAN
// interface or on the simulated robot, and optionally move it a little and record a candump log.
//
//   svla-can-bringup --config hal/arm/config/franka_can0.yaml            real bus (bus.interface)
//   svla-can-bringup --config F --interface can1 --enable                 … and enable the drives
//   svla-can-bringup --sim --enable --move 0.2 --seconds 2 --log b.log    simulated robot, simulated time
//   svla-can-bringup --sim-realtime --enable --move 0.2 --seconds 2       simulated robot, real time
//
//   svla-can-bringup --config F --enable --move 0.1 --exec-config firmware/config/franka-can0.yaml
//
// It prints what each step found (node, device type, vendor, name, NMT state, drive state), then a
// summary line per figure. Motion (--move A) takes every joint A rad away from where it stands and
// back, in --seconds: only ever give it to a real arm with room around it. The motion goes through
// the same checks as svla-run's: the whole path is checked against the joint limits of the profile
// and the workspace box (of --exec-config's safety.workspace, or --workspace) before the drives are
// enabled, and every command then goes through svla-run's safety filter (firmware/safety_filter.h:
// jerk-limited trajectory, workspace box including the braking run). A real bus needs a box.
//
// The configuration is refused when the bus cannot carry it (hal/arm: kMaxBusLoad, the message
// names the highest SYNC rate that fits).
#include <atomic>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <thread>

#include "firmware/config.h"
#include "firmware/safety_filter.h"
#include "hal/arm/can_arm_config.h"
#include "hal/arm/franka_can_arm.h"
#include "hal/can/candump.h"
#include "hal/can/sim_bus.h"
#include "hal/can/socketcan_bus.h"
#include "hal/sim/sim_robot.h"
#include "kernels/base/args.h"

using namespace svla;
using namespace svla::hal;

namespace {

struct Options {
    const char* config = nullptr;
    const char* interface = nullptr;
    const char* log = nullptr;
    const char* model = "panda";
    const char* exec_config = nullptr;  // svla-run configuration: robot model and safety.workspace
    const char* workspace = nullptr;    // "xmin,ymin,zmin,xmax,ymax,zmax" [m]
    bool sim = false;
    bool sim_realtime = false;
    bool enable = false;
    double move = 0.0;
    double seconds = 2.0;
};

void usage() {
    std::fprintf(stderr,
                 "usage: svla-can-bringup [--config FILE] [--interface IFACE] [--sim | --sim-realtime]\n"
                 "                        [--enable] [--move RAD] [--seconds S] [--log FILE] [--model panda|fr3]\n"
                 "                        [--exec-config SVLA_RUN_YAML | --workspace XMIN,YMIN,ZMIN,XMAX,YMAX,ZMAX]\n");
}

// False (after saying why) for an argument it does not know or a missing or malformed value.
bool parse(int argc, char** argv, Options& o) {
    svla::Args a(argc, argv);
    while (a.more()) {
        if (a.option("config", &o.config)) {}
        else if (a.option("interface", &o.interface)) {}
        else if (a.option("log", &o.log)) {}
        else if (a.option("model", &o.model)) {}
        else if (a.option("exec-config", &o.exec_config)) {}
        else if (a.option("workspace", &o.workspace)) {}
        else if (a.flag("sim")) o.sim = true;
        else if (a.flag("sim-realtime")) o.sim_realtime = true;
        else if (a.flag("enable")) o.enable = true;
        else if (a.option("move", &o.move)) {}
        else if (a.option("seconds", &o.seconds)) {}
        else (void)a.unexpected();  // recorded: a.ok() is false now
        if (!a.ok()) {
            std::fprintf(stderr, "svla-can-bringup: %s\n", a.status().message());
            return false;
        }
    }
    return true;
}

int fail(const char* what, const Status& s) {
    std::fprintf(stderr, "svla-can-bringup: %s: %s\n", what, s.message());
    return 1;
}

void print_nodes(arm::FrankaCanArm& a) {
    canopen::Master& m = a.master();
    for (int i = 0; i < m.node_count(); i++) {
        const canopen::NodeSetup& s = m.setup(i);
        char name[48] = {};
        auto n = m.sdo().upload(s.id, canopen::od::kManufacturerDeviceName, 0, reinterpret_cast<uint8_t*>(name), sizeof name - 1);
        auto type = m.sdo().read<uint32_t>(s.id, canopen::od::kDeviceType, 0);
        auto vendor = m.sdo().read<uint32_t>(s.id, canopen::od::kIdentity, 1);
        std::printf("  %-8s node %3u  device type 0x%08X  vendor 0x%08X  NMT %-15s  \"%s\"\n", s.name, s.id,
                    type.ok() ? *type : 0, vendor.ok() ? *vendor : 0, canopen::nmt_state_name(m.node(i).nmt),
                    n.ok() ? name : "(no 0x1008)");
    }
}

void print_drives(const arm::ArmState& st) {
    for (int j = 0; j < arm::kJoints; j++)
        std::printf("  joint%d  %-22s statusword 0x%04X  q %+.5f rad\n", j + 1, arm::drive_state_name(st.drive_state[j]),
                    st.statusword[j], st.robot.q[j]);
    if (st.gripper.present)
        std::printf("  gripper %-22s width %.5f m\n", arm::drive_state_name(st.gripper.drive_state), st.gripper.width);
}

// What the motion is checked against: svla-run's limits profile and workspace box.
struct MotionGuard {
    arm::RobotModel model = arm::RobotModel::kPanda;
    firmware::WorkspaceBox box;
    bool have_box = false;
};

// Out and back in `seconds`, at rest at both ends with zero acceleration there, so the jerk stays
// finite: A·64·u³(1 − u)³, u = t/T (the HAL checks velocity, acceleration and jerk; A·(1 − cos 2πu)/2
// would start with a step of acceleration). Alternate joints opposite (joints 2 and 4 forward: from
// the ready pose the hand moves away from the base, into the box).
arm::JointPositions move_target(const arm::JointPositions& start, const Options& o, double t) {
    arm::JointPositions q = start;
    const double u = t / o.seconds;
    const double phase = u < 1 ? 64 * u * u * u * (1 - u) * (1 - u) * (1 - u) : 0;
    for (int j = 0; j < arm::kJoints; j++) q.q[j] = start.q[j] + o.move * phase * ((j % 2) ? 1 : -1);
    return q;
}

// The whole path, before anything moves: inside the joint limits (position, and the velocity, acceleration and jerk of each cycle,
// the arm's own FrankaLimitCheck) and with the TCP inside the workspace box.
Status check_path(const arm::JointPositions& start, const Options& o, const MotionGuard& g, double dt) {
    const arm::FrankaLimitCheck limits(g.model);
    const arm::FrankaModel kinematics(g.model);
    arm::CommandHistory previous;
    previous.reset(start.q);
    const int cycles = static_cast<int>(o.seconds / dt);
    for (int k = 1; k <= cycles; k++) {
        const arm::JointPositions q = move_target(start, o, k * dt);
        Status s = limits.check(q, previous, dt);
        if (!s.ok()) return s.error().with_context("--move %.3f rad at t = %.3f s", o.move, k * dt);
        const Eigen::Vector3d p = kinematics.forward(arm::to_vector7(q.q)).translation();
        if (!g.box.contains(p))
            return Error::make(ErrorCode::kInvalidArgument, "--move %.3f rad at t = %.3f s: the end effector at (%.3f, %.3f, "
                               "%.3f) m leaves the workspace box [%.2f..%.2f, %.2f..%.2f, %.2f..%.2f]", o.move, k * dt, p[0], p[1],
                               p[2], g.box.min[0], g.box.max[0], g.box.min[1], g.box.max[1], g.box.min[2], g.box.max[2]);
        previous.accept(q, dt);
    }
    return {};
}

// Bring-up, enable, move, disable on an arm whose bus is ready.
int run(arm::FrankaCanArm& a, const Options& o, const MotionGuard& guard) {
    std::printf("bring-up: NMT reset, boot-up, SDO configuration, PDO mapping read back, NMT start ...\n");
    Status up = a.bring_up();
    if (!up.ok()) return fail("bring-up", up);
    print_nodes(a);
    arm::ArmState st;
    a.read_state(st);
    print_drives(st);
    if (!o.enable) return 0;
    const double dt = std::chrono::duration<double>(a.cycle_period()).count();
    if (o.move > 0) {
        arm::JointPositions here;
        here.q = st.robot.q;
        Status path = check_path(here, o, guard, dt);
        if (!path.ok()) return fail("move refused before enabling", path);
    }
    std::printf("enable: 0x06 -> 0x07 -> 0x0F on every drive ...\n");
    Status en = a.enable();
    if (!en.ok()) return fail("enable", en);
    a.read_state(st);
    print_drives(st);
    if (o.move > 0) {
        const arm::JointPositions start = [&] {
            arm::JointPositions p;
            p.q = st.robot.q;
            return p;
        }();
        // svla-run's safety filter between the path and the arm: the same limits and box.
        firmware::SafetyFilter filter(a, guard.model, dt, guard.box, a.config().gripper.max_width_m, 0.1);
        Status started = filter.start(st.robot.q);
        if (!started.ok()) return fail("safety filter", started);
        const int cycles = static_cast<int>(o.seconds / dt);
        double max_err = 0, sum_sq = 0;
        long n = 0;
        for (int k = 1; k <= cycles; k++) {
            Status c = a.cycle();
            if (!c.ok()) return fail("cycle", c);
            a.read_state(st);
            for (int j = 0; j < arm::kJoints && k > 2; j++) {
                const double e = st.robot.q[j] - st.q_followed[j];
                max_err = std::fmax(max_err, std::fabs(e));
                sum_sq += e * e;
                n++;
            }
            Status w = filter.track(move_target(start, o, k * dt).q);
            if (!w.ok()) return fail("safety filter", w);
        }
        for (int k = 0; k < 100 || !filter.settled(); k++) {  // let the joints settle on the last target
            Status c = a.cycle();
            if (!c.ok()) return fail("cycle", c);
            Status h = filter.track(start.q);
            if (!h.ok()) return fail("safety filter", h);
            if (k > 10000) return fail("settle", Error(ErrorCode::kTimeout, "the safety filter did not settle"));
        }
        std::printf("safety filter: %lld commands, %lld braked at the workspace box, %lld clamped\n",
                    static_cast<long long>(filter.stats().commands), static_cast<long long>(filter.stats().workspace_brakes),
                    static_cast<long long>(filter.stats().clamped_targets));
        const auto& s = a.stats();
        std::printf("move: %d cycles of %.3f ms; tracking error max %.2f urad rms %.2f urad; SYNC jitter max %.1f us "
                    "mean %.2f us; feedback in %.1f us after SYNC at most; %llu overruns, %llu incomplete cycles\n",
                    cycles, dt * 1e3, max_err * 1e6, n ? std::sqrt(sum_sq / n) * 1e6 : 0.0, s.max_sync_jitter_ns / 1e3,
                    s.sum_sync_jitter_ns / 1e3 / static_cast<double>(s.cycles), s.max_feedback_ns / 1e3,
                    static_cast<unsigned long long>(s.overruns), static_cast<unsigned long long>(s.incomplete_feedback));
    }
    std::printf("disable ...\n");
    Status dis = a.disable();
    if (!dis.ok()) return fail("disable", dis);
    a.read_state(st);
    print_drives(st);
    std::printf("done: %llu SYNCs\n", static_cast<unsigned long long>(st.sync_count));
    return 0;
}

}  // namespace

int main(int argc, char** argv) {
    Options o;
    if (!parse(argc, argv, o)) {
        usage();
        return 2;
    }
    arm::CanArmConfig cfg = arm::default_franka_config();
    if (o.config) {
        auto c = arm::load_can_arm_config(o.config);
        if (!c.ok()) return fail("configuration", c.status());
        cfg = *c;
    } else if (!o.sim && !o.sim_realtime) {
        std::fprintf(stderr, "svla-can-bringup: a real bus needs --config (node ids and encoder scales of your arm)\n");
        return 2;
    }
    if (!o.config) cfg.bitrate = 0;  // the built-in configuration on the simulated wire
    if (o.interface) std::snprintf(cfg.interface, sizeof cfg.interface, "%s", o.interface);
    const bool real_bus = !o.sim && !o.sim_realtime;
    if (real_bus && cfg.bitrate == 0) {
        std::fprintf(stderr, "svla-can-bringup: %s: bus.bitrate 0 is the simulated wire; a real bus needs its bitrate "
                     "(for the bus-load check)\n", cfg.source);
        return 2;
    }
    MotionGuard guard;
    guard.model = std::strcmp(o.model, "fr3") == 0 ? arm::RobotModel::kFr3 : arm::RobotModel::kPanda;
    if (o.exec_config) {
        auto e = firmware::load_executive_config(o.exec_config);
        if (!e.ok()) return fail("--exec-config", e.status());
        guard.model = e->robot_model;
        guard.box.min = Eigen::Vector3d(e->workspace_min[0], e->workspace_min[1], e->workspace_min[2]);
        guard.box.max = Eigen::Vector3d(e->workspace_max[0], e->workspace_max[1], e->workspace_max[2]);
        guard.have_box = true;
    } else if (o.workspace) {
        double b[6];
        char tail = 0;
        if (std::sscanf(o.workspace, "%lf,%lf,%lf,%lf,%lf,%lf%c", &b[0], &b[1], &b[2], &b[3], &b[4], &b[5], &tail) != 6 ||
            !(b[0] < b[3] && b[1] < b[4] && b[2] < b[5])) {
            std::fprintf(stderr, "svla-can-bringup: --workspace %s: expected XMIN,YMIN,ZMIN,XMAX,YMAX,ZMAX [m], min < max\n",
                         o.workspace);
            return 2;
        }
        guard.box.min = Eigen::Vector3d(b[0], b[1], b[2]);
        guard.box.max = Eigen::Vector3d(b[3], b[4], b[5]);
        guard.have_box = true;
    } else {
        const firmware::ExecutiveConfig defaults;  // svla-run's default box
        guard.box.min = Eigen::Vector3d(defaults.workspace_min[0], defaults.workspace_min[1], defaults.workspace_min[2]);
        guard.box.max = Eigen::Vector3d(defaults.workspace_max[0], defaults.workspace_max[1], defaults.workspace_max[2]);
    }
    if (real_bus && o.move > 0 && !guard.have_box) {
        std::fprintf(stderr, "svla-can-bringup: --move on a real arm needs the cell's workspace box: --exec-config "
                     "SVLA_RUN_YAML (its safety.workspace) or --workspace\n");
        return 2;
    }
    if (o.sim_realtime) {
        // The simulated drives run in a thread of this process on a host that is not real-time
        // (and may be shared): tolerate late feedback and heartbeats rather than stop on them.
        cfg.max_missed_feedback = 200;
        if (cfg.heartbeat_consumer_ms < 500) cfg.heartbeat_consumer_ms = 500;
        if (cfg.drive_heartbeat_consumer_ms < 500) cfg.drive_heartbeat_consumer_ms = 500;
        cfg.max_missed_deadlines = 0;
        cfg.min_command_success_rate = 0;
        std::printf("real-time simulation: feedback may be missing up to 200 cycles, heartbeat consumers %u ms, no "
                    "deadline or success-rate stop\n", cfg.heartbeat_consumer_ms);
    }
    const arm::RobotModel model = guard.model;
    Status load = arm::check_bus_load(cfg);
    if (!load.ok()) return fail(cfg.source, load);
    std::printf("configuration %s: %d joints + %s, SYNC %.3f ms, heartbeat %u/%u ms, bus load %.0f %% at %u bit/s\n",
                cfg.source, arm::kJoints, cfg.gripper.present ? "gripper" : "no gripper", cfg.sync_period_ns / 1e6,
                cfg.heartbeat_producer_ms, cfg.heartbeat_consumer_ms, arm::bus_load(cfg) * 100, cfg.bitrate);

    can::CandumpWriter log;
    if (o.log) {
        Status s = log.open(o.log);
        if (!s.ok()) return fail("log", s);
    }

    if (real_bus) {
        can::SocketCanBus bus;
        can::SocketCanOptions so;
        so.fd = cfg.fd;
        Status s = bus.open(cfg.interface, so);
        if (!s.ok()) return fail("SocketCAN", s);
        can::RecordingBus rec(bus, log);
        arm::FrankaCanArm a;
        Status in = a.init(o.log ? static_cast<can::CanBus&>(rec) : bus, cfg, model);
        if (!in.ok()) return fail("init", in);
        return run(a, o, guard);
    }

    // The simulated robot: one SimBus, one endpoint per drive, one for the arm, one for the log.
    can::SimClock sim_clock;
    can::Clock& clock = o.sim ? static_cast<can::Clock&>(sim_clock) : can::monotonic_clock();
    can::SimBus bus;
    Status s = bus.create(clock);
    if (!s.ok()) return fail("SimBus", s);
    can::SimBusEndpoint arm_ep, log_ep, drive_ep[sim::SimRobotConfig::kMaxDrives];
    (void)bus.open_endpoint(arm_ep, "sim0");
    arm::JointPositions start;
    start.q = {0.0, -0.785398, 0.0, -2.356194, 0.0, 1.570796, 0.785398};
    sim::SimRobotConfig rc = sim::sim_robot_config(cfg, start, arm::joint_limits(model));
    if (o.sim_realtime) {
        // A shared desktop is not a real-time system: let the simulated drives tolerate a control
        // thread that is descheduled for up to 200 SYNC periods before their SYNC watchdog trips.
        for (int i = 0; i < rc.n_drives; i++) rc.drives[i].sync_loss_periods = 200;
    }
    can::CanBus* eps[sim::SimRobotConfig::kMaxDrives];
    for (int i = 0; i < rc.n_drives; i++) {
        (void)bus.open_endpoint(drive_ep[i], "sim0");
        eps[i] = &drive_ep[i];
    }
    sim::SimRobot robot;
    s = robot.init(rc, eps, rc.n_drives);
    if (!s.ok()) return fail("SimRobot", s);
    can::BusRecorder recorder(log_ep, log);
    if (o.log) {
        (void)bus.open_endpoint(log_ep, "sim0");
        (void)log_ep.set_error_mask(can::err::kAll);
    }
    std::atomic<bool> stop{false};
    std::thread robot_thread, log_thread;
    if (o.sim) {
        sim_clock.add_process(&robot);
        if (o.log) sim_clock.add_process(&recorder);
    } else {
        // Real time: the drives in a thread of their own; so is the recorder (it must keep up).
        robot_thread = std::thread([&] { (void)robot.run(stop); });
        if (o.log)
            log_thread = std::thread([&] {
                while (!stop.load()) {
                    (void)log_ep.wait_readable(clock.now_ns() + 2'000'000);
                    recorder.poll(clock.now_ns());
                }
            });
    }
    robot.power_on();
    arm::FrankaCanArm a;
    s = a.init(arm_ep, cfg, model);
    int rc_main = s.ok() ? run(a, o, guard) : fail("init", s);
    stop = true;
    if (robot_thread.joinable()) robot_thread.join();
    if (log_thread.joinable()) log_thread.join();
    if (o.log) {
        recorder.poll(clock.now_ns());
        (void)log.flush();
        std::printf("candump log: %s (%llu frames)\n", o.log, static_cast<unsigned long long>(log.frames()));
    }
    return rc_main;
}
