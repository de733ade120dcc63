#include "hal/arm/can_arm_config.h"

#include <yaml-cpp/yaml.h>

#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <sstream>
#include <string>

#include "kernels/base/yaml_reader.h"
#include "hal/canopen/cia402.h"

namespace svla::hal::arm {

using canopen::PdoConfig;
using canopen::PdoMapping;

CanArmConfig default_franka_config() {
    CanArmConfig c;
    // 20-bit absolute encoder on each joint's output: 2^20 counts per revolution.
    const double counts_per_rad = 1048576.0 / (2.0 * M_PI);
    for (int j = 0; j < kJoints; j++) {
        JointDriveConfig& d = c.joints[j];
        std::snprintf(d.name, sizeof d.name, "joint%c", static_cast<char>('1' + j));  // joint1 … joint7
        d.node_id = static_cast<uint8_t>(j + 1);
        d.counts_per_rad = counts_per_rad;
        d.velocity_counts_per_rad_s = counts_per_rad;
        d.rated_torque_nm = panda::kJointLimits.tau_max[j];  // the drive's rated torque = τ_max of the joint
    }
    c.gripper.present = true;
    c.n_rpdo = 1;
    c.rpdo[0].number = 1;
    c.rpdo[0].mapping.add(canopen::od402::kControlword, 0, 16);
    c.rpdo[0].mapping.add(canopen::od402::kTargetPosition, 0, 32);
    c.n_tpdo = 2;
    c.tpdo[0].number = 1;
    c.tpdo[0].mapping.add(canopen::od402::kStatusword, 0, 16);
    c.tpdo[0].mapping.add(canopen::od402::kPositionActualValue, 0, 32);
    c.tpdo[1].number = 2;
    c.tpdo[1].mapping.add(canopen::od402::kVelocityActualValue, 0, 32);
    c.tpdo[1].mapping.add(canopen::od402::kTorqueActualValue, 0, 16);
    return c;
}

// ---------------------------------------------------------------------------------------------
// YAML reading. yaml-cpp reports errors by exception; they are caught here and become Errors that
// name the file and line (Mark lines are 0-based).

namespace {

using Reader = YamlReader;

// "0x6041:00/16" → entry.
bool map_entry(Reader& r, const YAML::Node& n, canopen::PdoMapEntry& e) {
    std::string s;
    if (!r.scalar(n, "map entry", s)) return false;
    unsigned index = 0, sub = 0, bits = 0;
    char tail = 0;
    if (std::sscanf(s.c_str(), "%x:%x/%u%c", &index, &sub, &bits, &tail) != 3 || index > 0xFFFF || sub > 0xFF ||
        bits > 64)
        return r.fail(n, "map entry '%s': expected INDEX:SUB/BITS in hex, e.g. 0x6041:00/16", s.c_str());
    e = {static_cast<uint16_t>(index), static_cast<uint8_t>(sub), static_cast<uint8_t>(bits)};
    return true;
}

bool read_pdos(Reader& r, const YAML::Node& list, const char* what, PdoConfig* out, int& n) {
    if (!list.IsSequence()) return r.fail(list, "%s: expected a list of PDOs", what);
    n = 0;
    for (const YAML::Node& item : list) {
        if (n >= canopen::kMaxPdos) return r.fail(item, "%s: at most 4 PDOs", what);
        PdoConfig p;
        p.number = static_cast<uint8_t>(n + 1);
        bool have_map = false;
        if (!r.each(item, what, [&](const std::string& k, const YAML::Node& v) {
                if (k == "number") return r.integer(v, "number", 1, 4, p.number);
                if (k == "transmission_type") return r.integer(v, "transmission_type", 0, 255, p.transmission_type);
                if (k == "map") {
                    if (!v.IsSequence()) return r.fail(v, "%s: map must be a list of INDEX:SUB/BITS", what);
                    have_map = true;
                    for (const YAML::Node& e : v) {
                        canopen::PdoMapEntry entry;
                        if (!map_entry(r, e, entry)) return false;
                        if (!p.mapping.add(entry.index, entry.sub, entry.bits)) return r.fail(e, "%s: at most 8 mapped objects", what);
                    }
                    return true;
                }
                return false;
            }))
            return false;
        if (!have_map) return r.fail(item, "%s: PDO without a map", what);
        out[n++] = p;
    }
    return true;
}

bool read_config(Reader& r, const YAML::Node& root, CanArmConfig& c) {
    int joints_seen = 0;
    return r.each(root, "configuration", [&](const std::string& k, const YAML::Node& v) -> bool {
        if (k == "bus") {
            return r.each(v, "bus", [&](const std::string& bk, const YAML::Node& bv) -> bool {
                if (bk == "interface") return r.fixed_text(bv, "bus.interface", c.interface, sizeof c.interface);
                if (bk == "bitrate") return r.integer(bv, "bus.bitrate", 0, 8'000'000, c.bitrate);
                if (bk == "fd") return r.boolean(bv, "bus.fd", c.fd);
                return false;
            });
        }
        if (k == "sync") {
            return r.each(v, "sync", [&](const std::string& sk, const YAML::Node& sv) -> bool {
                long long us;
                if (sk == "period_us") {
                    if (!r.integer(sv, "sync.period_us", 100, 1'000'000, us)) return false;
                    c.sync_period_ns = us * 1000;
                    return true;
                }
                if (sk == "feedback_deadline_us") {
                    if (!r.integer(sv, "sync.feedback_deadline_us", 10, 1'000'000, us)) return false;
                    c.feedback_deadline_ns = us * 1000;
                    return true;
                }
                if (sk == "max_missed_cycles") return r.integer(sv, "sync.max_missed_cycles", 1, 1000, c.max_missed_feedback);
                if (sk == "max_missed_deadlines")
                    return r.integer(sv, "sync.max_missed_deadlines", 0, 100000, c.max_missed_deadlines);
                if (sk == "min_command_success_rate")
                    return r.number(sv, "sync.min_command_success_rate", c.min_command_success_rate);
                return false;
            });
        }
        if (k == "heartbeat") {
            return r.each(v, "heartbeat", [&](const std::string& hk, const YAML::Node& hv) -> bool {
                if (hk == "producer_ms") return r.integer(hv, "heartbeat.producer_ms", 1, 65535, c.heartbeat_producer_ms);
                if (hk == "consumer_ms") return r.integer(hv, "heartbeat.consumer_ms", 0, 65535, c.heartbeat_consumer_ms);
                if (hk == "master_node_id") return r.integer(hv, "heartbeat.master_node_id", 1, 127, c.master_node_id);
                if (hk == "master_producer_ms")
                    return r.integer(hv, "heartbeat.master_producer_ms", 1, 65535, c.master_heartbeat_ms);
                if (hk == "drive_consumer_ms")
                    return r.integer(hv, "heartbeat.drive_consumer_ms", 0, 65535, c.drive_heartbeat_consumer_ms);
                return false;
            });
        }
        long long ms;
        if (k == "sdo_timeout_ms") {
            if (!r.integer(v, "sdo_timeout_ms", 1, 60'000, ms)) return false;
            c.sdo_timeout_ns = ms * 1'000'000;
            return true;
        }
        if (k == "boot_timeout_ms") {
            if (!r.integer(v, "boot_timeout_ms", 1, 600'000, ms)) return false;
            c.boot_timeout_ns = ms * 1'000'000;
            return true;
        }
        if (k == "enable_timeout_ms") {
            if (!r.integer(v, "enable_timeout_ms", 1, 60'000, ms)) return false;
            c.enable_timeout_ns = ms * 1'000'000;
            return true;
        }
        if (k == "quick_stop_option_code") return r.integer(v, "quick_stop_option_code", 0, 8, c.quick_stop_option_code);
        if (k == "abort_connection_option_code")
            return r.integer(v, "abort_connection_option_code", 0, 3, c.abort_connection_option_code);
        if (k == "shutdown_option_code") return r.integer(v, "shutdown_option_code", 0, 1, c.shutdown_option_code);
        if (k == "disable_operation_option_code")
            return r.integer(v, "disable_operation_option_code", 0, 1, c.disable_operation_option_code);
        if (k == "fault_reaction_option_code")
            return r.integer(v, "fault_reaction_option_code", 0, 4, c.fault_reaction_option_code);
        if (k == "pdo") {
            return r.each(v, "pdo", [&](const std::string& pk, const YAML::Node& pv) -> bool {
                if (pk == "rpdo") return read_pdos(r, pv, "pdo.rpdo", c.rpdo, c.n_rpdo);
                if (pk == "tpdo") return read_pdos(r, pv, "pdo.tpdo", c.tpdo, c.n_tpdo);
                return false;
            });
        }
        if (k == "joints") {
            if (!v.IsSequence()) return r.fail(v, "joints: expected a list of %s joints", "7");
            for (const YAML::Node& item : v) {
                if (joints_seen >= kJoints) return r.fail(item, "joints: more than %s", "7");
                JointDriveConfig& d = c.joints[joints_seen];
                bool have_scale = false, have_vscale = false;
                double counts_per_rev = 0, gear = 1;
                if (!r.each(item, "joint", [&](const std::string& jk, const YAML::Node& jv) -> bool {
                        if (jk == "name") return r.fixed_text(jv, "name", d.name, sizeof d.name);
                        if (jk == "node_id") return r.integer(jv, "node_id", 1, 127, d.node_id);
                        if (jk == "counts_per_rad") return have_scale = r.number(jv, "counts_per_rad", d.counts_per_rad);
                        if (jk == "encoder_counts_per_rev") return have_scale = r.number(jv, "encoder_counts_per_rev", counts_per_rev);
                        if (jk == "gear_ratio") return r.number(jv, "gear_ratio", gear);
                        if (jk == "velocity_counts_per_rad_s")
                            return have_vscale = r.number(jv, "velocity_counts_per_rad_s", d.velocity_counts_per_rad_s);
                        if (jk == "rated_torque_nm") return r.number(jv, "rated_torque_nm", d.rated_torque_nm);
                        if (jk == "following_error_window_rad")
                            return r.number(jv, "following_error_window_rad", d.following_error_window_rad);
                        if (jk == "following_error_timeout_ms")
                            return r.integer(jv, "following_error_timeout_ms", 0, 65535, d.following_error_timeout_ms);
                        if (jk == "zero_offset_rad") return r.number(jv, "zero_offset_rad", d.zero_offset_rad);
                        if (jk == "direction") return r.integer(jv, "direction", -1, 1, d.direction);
                        if (jk == "quick_stop_deceleration_rad_s2")
                            return r.number(jv, "quick_stop_deceleration_rad_s2", d.quick_stop_deceleration_rad_s2);
                        if (jk == "max_torque_nm") return r.number(jv, "max_torque_nm", d.max_torque_nm);
                        return false;
                    }))
                    return false;
                if (counts_per_rev > 0) d.counts_per_rad = counts_per_rev * gear / (2.0 * M_PI);
                if (have_scale && !have_vscale) d.velocity_counts_per_rad_s = d.counts_per_rad;
                if (d.counts_per_rad <= 0) return r.fail(item, "joint %s: counts_per_rad must be positive", d.name);
                joints_seen++;
            }
            if (joints_seen != kJoints) return r.fail(v, "joints: expected 7 joints, got %s", std::to_string(joints_seen).c_str());
            return true;
        }
        if (k == "gripper") {
            if (v.IsNull()) {
                c.gripper.present = false;
                return true;
            }
            c.gripper.present = true;
            return r.each(v, "gripper", [&](const std::string& gk, const YAML::Node& gv) -> bool {
                if (gk == "present") return r.boolean(gv, "gripper.present", c.gripper.present);
                if (gk == "name") return r.fixed_text(gv, "gripper.name", c.gripper.name, sizeof c.gripper.name);
                if (gk == "node_id") return r.integer(gv, "gripper.node_id", 1, 127, c.gripper.node_id);
                if (gk == "counts_per_m") return r.number(gv, "gripper.counts_per_m", c.gripper.counts_per_m);
                if (gk == "max_width_m") return r.number(gv, "gripper.max_width_m", c.gripper.max_width_m);
                if (gk == "max_speed_m_s") return r.number(gv, "gripper.max_speed_m_s", c.gripper.max_speed_m_s);
                if (gk == "following_error_window_m")
                    return r.number(gv, "gripper.following_error_window_m", c.gripper.following_error_window_m);
                return false;
            });
        }
        return false;
    });
}

}  // namespace

Result<CanArmConfig> parse_can_arm_config(const char* text, const char* name) {
    CanArmConfig c = default_franka_config();
    std::snprintf(c.source, sizeof c.source, "%s", name);
    Reader r{name};
    try {
        YAML::Node root = YAML::Load(text);
        if (root.IsNull()) return Error::make(ErrorCode::kInvalidArgument, "%s: empty configuration", name);
        if (!read_config(r, root, c)) return r.error;
    } catch (const YAML::Exception& e) {
        return Error::make(ErrorCode::kInvalidArgument, "%s:%d: %s", name, e.mark.line + 1, e.msg.c_str());
    }
    Status s = validate_can_arm_config(c);
    if (!s.ok()) return s.error().with_context("%s", name);
    return c;
}

Result<CanArmConfig> load_can_arm_config(const char* path) {
    std::ifstream in(path);
    if (!in) return Error::make(ErrorCode::kNotFound, "%s: cannot open: %s", path, std::strerror(errno));
    std::stringstream ss;
    ss << in.rdbuf();
    return parse_can_arm_config(ss.str().c_str(), path);
}

// ---------------------------------------------------------------------------------------------

namespace {
bool maps(const PdoConfig* pdos, int n, uint16_t index) {
    for (int k = 0; k < n; k++)
        for (int e = 0; e < pdos[k].mapping.count; e++)
            if (pdos[k].mapping.entries[e].index == index) return true;
    return false;
}

int frame_bits(int bytes) { return 8 * bytes + 44 + (34 + 8 * bytes - 1) / 4; }  // SFF, worst-case stuffing
}  // namespace

namespace {
// The cyclic traffic: bits per SYNC cycle (SYNC, RPDOs, TPDOs) and bits per second that do not
// depend on the cycle (the drives' heartbeats and the master's).
double bits_per_cycle(const CanArmConfig& c) {
    const int nodes = kJoints + (c.gripper.present ? 1 : 0);
    double bits = frame_bits(0);  // SYNC
    for (int k = 0; k < c.n_rpdo; k++) bits += nodes * frame_bits(c.rpdo[k].mapping.bytes());
    for (int k = 0; k < c.n_tpdo; k++) bits += nodes * frame_bits(c.tpdo[k].mapping.bytes());
    return bits;
}
double heartbeat_bits_per_s(const CanArmConfig& c) {
    const int nodes = kJoints + (c.gripper.present ? 1 : 0);
    double bps = nodes * frame_bits(1) * (1000.0 / c.heartbeat_producer_ms);
    if (c.master_heartbeat_ms) bps += frame_bits(1) * (1000.0 / c.master_heartbeat_ms);
    return bps;
}
}  // namespace

double bus_load(const CanArmConfig& c) {
    if (c.bitrate == 0) return 0.0;
    const double rate_hz = 1e9 / static_cast<double>(c.sync_period_ns);
    return (bits_per_cycle(c) * rate_hz + heartbeat_bits_per_s(c)) / c.bitrate;
}

double max_sync_rate_hz(const CanArmConfig& c) {
    if (c.bitrate == 0) return HUGE_VAL;
    const double spare = kMaxBusLoad * c.bitrate - heartbeat_bits_per_s(c);
    return spare > 0 ? spare / bits_per_cycle(c) : 0.0;
}

int32_t joint_to_counts(const JointDriveConfig& d, double q_rad) {
    double c = std::round(d.direction * (q_rad - d.zero_offset_rad) * d.counts_per_rad);
    if (!(c < 2147483647.0)) c = 2147483647.0;  // also NaN: callers refuse non-finite values first
    if (c < -2147483648.0) c = -2147483648.0;
    return static_cast<int32_t>(c);
}

double counts_to_joint(const JointDriveConfig& d, double counts) {
    return d.direction * counts / d.counts_per_rad + d.zero_offset_rad;
}

double velocity_from_drive(const JointDriveConfig& d, double counts_per_s) {
    return d.direction * counts_per_s / d.velocity_counts_per_rad_s;
}

double torque_from_drive(const JointDriveConfig& d, double per_mille) {
    return d.direction * per_mille * 1e-3 * d.rated_torque_nm;
}

void drive_position_limits(const JointDriveConfig& d, double q_min, double q_max, int32_t& lo, int32_t& hi) {
    const double a = d.direction * (q_min - d.zero_offset_rad) * d.counts_per_rad;
    const double b = d.direction * (q_max - d.zero_offset_rad) * d.counts_per_rad;
    lo = static_cast<int32_t>(std::floor(std::fmin(a, b)));
    hi = static_cast<int32_t>(std::ceil(std::fmax(a, b)));
}

Status check_bus_load(const CanArmConfig& c) {
    const double load = bus_load(c);
    if (load <= kMaxBusLoad) return {};
    const double fits = max_sync_rate_hz(c);
    const double rate = 1e9 / static_cast<double>(c.sync_period_ns);
    if (fits < 1)
        return Error::make(ErrorCode::kInvalidArgument, "bus load %.0f %% at %u bit/s (limit %.0f %%): the heartbeats alone "
                           "leave no room for the cyclic PDOs; lengthen heartbeat.producer_ms", load * 100, c.bitrate,
                           kMaxBusLoad * 100);
    return Error::make(ErrorCode::kInvalidArgument, "bus load %.0f %% at %u bit/s with a %lld us SYNC period (%.0f Hz) is over "
                       "the limit %.0f %%: the highest rate that fits is %d Hz (sync.period_us >= %lld, or control.rate_hz "
                       "<= %d in svla-run); or map less, or split the drives over several buses",
                       load * 100, c.bitrate, static_cast<long long>(c.sync_period_ns / 1000), rate, kMaxBusLoad * 100,
                       static_cast<int>(std::floor(fits)), static_cast<long long>(std::ceil(1e6 / std::floor(fits))),
                       static_cast<int>(std::floor(fits)));
}

Status validate_can_arm_config(const CanArmConfig& c) {
    bool used[canopen::kMaxNodeId + 1] = {};
    for (int j = 0; j < kJoints; j++) {
        const JointDriveConfig& d = c.joints[j];
        if (d.node_id < 1 || d.node_id > canopen::kMaxNodeId)
            return Error::make(ErrorCode::kInvalidArgument, "joint %d: node id %u (1..127)", j + 1, d.node_id);
        if (used[d.node_id]) return Error::make(ErrorCode::kInvalidArgument, "node id %u is used twice", d.node_id);
        used[d.node_id] = true;
        if (!(d.counts_per_rad > 0) || !(d.velocity_counts_per_rad_s > 0))
            return Error::make(ErrorCode::kInvalidArgument, "%s: encoder scales must be positive", d.name);
        if (!(d.rated_torque_nm > 0) || !(d.following_error_window_rad > 0))
            return Error::make(ErrorCode::kInvalidArgument, "%s: rated torque and following error window must be positive",
                               d.name);
        if (!std::isfinite(d.zero_offset_rad) || std::fabs(d.zero_offset_rad) > kMaxZeroOffsetRad)
            return Error::make(ErrorCode::kInvalidArgument, "%s: zero_offset_rad %g must be finite and within ±%.4f (one "
                               "revolution)", d.name, d.zero_offset_rad, kMaxZeroOffsetRad);
        if (d.direction != 1 && d.direction != -1)
            return Error::make(ErrorCode::kInvalidArgument, "%s: direction %d must be 1 or -1", d.name, d.direction);
        if (!std::isfinite(d.quick_stop_deceleration_rad_s2) || d.quick_stop_deceleration_rad_s2 < 0 ||
            !std::isfinite(d.max_torque_nm) || d.max_torque_nm < 0)
            return Error::make(ErrorCode::kInvalidArgument, "%s: quick_stop_deceleration_rad_s2 and max_torque_nm must be "
                               "finite and >= 0 (0: from the limits profile)", d.name);
        // Position targets are i32 counts: ±π·(a few turns) plus the zero offset must fit.
        if (d.counts_per_rad * (4 * M_PI + std::fabs(d.zero_offset_rad)) > 2147483647.0)
            return Error::make(ErrorCode::kInvalidArgument, "%s: %.0f counts/rad overflows 32-bit positions", d.name,
                               d.counts_per_rad);
    }
    if (c.gripper.present) {
        if (used[c.gripper.node_id])
            return Error::make(ErrorCode::kInvalidArgument, "gripper node id %u is used twice", c.gripper.node_id);
        if (!(c.gripper.counts_per_m > 0) || !(c.gripper.max_width_m > 0) || !(c.gripper.max_speed_m_s > 0))
            return Error(ErrorCode::kInvalidArgument, "gripper: counts_per_m, max_width_m, max_speed_m_s must be positive");
    }
    for (int k = 0; k < c.n_rpdo; k++) SVLA_TRY(canopen::validate_master_mapping(c.rpdo[k].mapping, true));
    for (int k = 0; k < c.n_tpdo; k++) SVLA_TRY(canopen::validate_master_mapping(c.tpdo[k].mapping, false));
    if (!maps(c.rpdo, c.n_rpdo, canopen::od402::kControlword) || !maps(c.rpdo, c.n_rpdo, canopen::od402::kTargetPosition))
        return Error(ErrorCode::kInvalidArgument, "pdo.rpdo must map the controlword 0x6040 and the target position 0x607A");
    if (!maps(c.tpdo, c.n_tpdo, canopen::od402::kStatusword) || !maps(c.tpdo, c.n_tpdo, canopen::od402::kPositionActualValue))
        return Error(ErrorCode::kInvalidArgument, "pdo.tpdo must map the statusword 0x6041 and the position actual value 0x6064");
    if (c.feedback_deadline_ns >= c.sync_period_ns)
        return Error::make(ErrorCode::kInvalidArgument, "sync.feedback_deadline_us (%lld) must be shorter than the period (%lld)",
                           static_cast<long long>(c.feedback_deadline_ns / 1000), static_cast<long long>(c.sync_period_ns / 1000));
    if (c.heartbeat_consumer_ms && c.heartbeat_consumer_ms <= c.heartbeat_producer_ms)
        return Error::make(ErrorCode::kInvalidArgument, "heartbeat.consumer_ms (%u) must be longer than producer_ms (%u)",
                           c.heartbeat_consumer_ms, c.heartbeat_producer_ms);
    if (c.master_node_id < 1 || c.master_node_id > canopen::kMaxNodeId || used[c.master_node_id])
        return Error::make(ErrorCode::kInvalidArgument, "heartbeat.master_node_id %u must be 1..127 and not a drive's node id",
                           c.master_node_id);
    if (c.drive_heartbeat_consumer_ms && (c.master_heartbeat_ms == 0 || c.drive_heartbeat_consumer_ms <= c.master_heartbeat_ms))
        return Error::make(ErrorCode::kInvalidArgument, "heartbeat.drive_consumer_ms (%u) must be longer than "
                           "master_producer_ms (%u)", c.drive_heartbeat_consumer_ms, c.master_heartbeat_ms);
    if (!std::isfinite(c.min_command_success_rate) || c.min_command_success_rate < 0 || c.min_command_success_rate > 1)
        return Error::make(ErrorCode::kInvalidArgument, "sync.min_command_success_rate %g must be within 0..1",
                           c.min_command_success_rate);
    return check_bus_load(c);
}

canopen::MasterConfig make_master_config(const CanArmConfig& c, const JointLimits* drive_limits) {
    using namespace canopen;
    MasterConfig m;
    m.sync_period_ns = c.sync_period_ns;
    m.sdo_timeout_ns = c.sdo_timeout_ns;
    m.boot_timeout_ns = c.boot_timeout_ns;
    m.max_missed_feedback = c.max_missed_feedback;
    m.node_id = c.master_node_id;
    m.heartbeat_producer_ms = c.master_heartbeat_ms;
    const uint32_t period_us = static_cast<uint32_t>(c.sync_period_ns / 1000);
    const InterpolationPeriod ip = interpolation_period_from_us(period_us);
    auto common = [&](NodeSetup& n, uint8_t id, const char* name, double window_counts, uint16_t fe_timeout_ms) {
        n.id = id;
        std::snprintf(n.name, sizeof n.name, "%s", name);
        n.cia402 = true;
        n.heartbeat_producer_ms = c.heartbeat_producer_ms;
        n.heartbeat_consumer_ms = c.heartbeat_consumer_ms;
        n.n_rpdo = c.n_rpdo;
        n.n_tpdo = c.n_tpdo;
        for (int k = 0; k < c.n_rpdo; k++) n.rpdo[k] = c.rpdo[k];
        for (int k = 0; k < c.n_tpdo; k++) n.tpdo[k] = c.tpdo[k];
        n.add_init(od402::kModesOfOperation, 0, 1, static_cast<uint8_t>(Mode::kCyclicSynchronousPosition));
        n.add_init(od402::kInterpolationTimePeriod, 1, 1, ip.units);
        n.add_init(od402::kInterpolationTimePeriod, 2, 1, static_cast<uint8_t>(ip.index));
        n.add_init(od::kCommunicationCyclePeriod, 0, 4, period_us);
        n.add_init(od402::kQuickStopOptionCode, 0, 2, static_cast<uint16_t>(c.quick_stop_option_code));
        n.add_init(od402::kShutdownOptionCode, 0, 2, static_cast<uint16_t>(c.shutdown_option_code));
        n.add_init(od402::kDisableOperationOptionCode, 0, 2, static_cast<uint16_t>(c.disable_operation_option_code));
        n.add_init(od402::kFaultReactionOptionCode, 0, 2, static_cast<uint16_t>(c.fault_reaction_option_code));
        n.add_init(od402::kAbortConnectionOptionCode, 0, 2, static_cast<uint16_t>(c.abort_connection_option_code));
        // The drive watches the master's heartbeat (CiA 301 0x1016 sub1: node id << 16 | time in ms).
        if (c.drive_heartbeat_consumer_ms)
            n.add_init(od::kConsumerHeartbeatTime, 1, 4,
                       static_cast<uint32_t>(c.master_node_id) << 16 | c.drive_heartbeat_consumer_ms);
        n.add_init(od402::kFollowingErrorWindow, 0, 4, static_cast<uint32_t>(std::lround(window_counts)));
        n.add_init(od402::kFollowingErrorTimeOut, 0, 2, fe_timeout_ms);
    };
    m.n_nodes = 0;
    for (int j = 0; j < kJoints; j++) {
        const JointDriveConfig& d = c.joints[j];
        NodeSetup& n = m.nodes[m.n_nodes++];
        common(n, d.node_id, d.name, d.following_error_window_rad * d.counts_per_rad, d.following_error_timeout_ms);
        if (drive_limits) {
            // A drive just reset allows its full range, so writing min then max always works.
            int32_t lo, hi;
            drive_position_limits(d, drive_limits->q_min[j], drive_limits->q_max[j], lo, hi);
            n.add_init(od402::kSoftwarePositionLimit, 1, 4, static_cast<uint32_t>(lo));
            n.add_init(od402::kSoftwarePositionLimit, 2, 4, static_cast<uint32_t>(hi));
        }
        // Quick stop deceleration 0x6085 [counts/s²] and max torque 0x6072 [per mille of 0x6076]:
        // the configured values, else the limits profile's ddq_max and tau_max.
        const double decel = d.quick_stop_deceleration_rad_s2 > 0 ? d.quick_stop_deceleration_rad_s2
                                                                  : (drive_limits ? drive_limits->ddq_max[j] : 0.0);
        if (decel > 0)
            n.add_init(od402::kQuickStopDeceleration, 0, 4,
                       static_cast<uint32_t>(std::fmin(std::lround(decel * d.counts_per_rad), 4294967295.0)));
        const double tau = d.max_torque_nm > 0 ? d.max_torque_nm : (drive_limits ? drive_limits->tau_max[j] : 0.0);
        if (tau > 0)
            n.add_init(od402::kMaxTorque, 0, 2,
                       static_cast<uint16_t>(std::fmin(std::lround(tau / d.rated_torque_nm * 1000.0), 65535.0)));
    }
    if (c.gripper.present) {
        NodeSetup& n = m.nodes[m.n_nodes++];
        common(n, c.gripper.node_id, c.gripper.name, c.gripper.following_error_window_m * c.gripper.counts_per_m, 10);
        n.add_init(od402::kSoftwarePositionLimit, 1, 4, 0);
        n.add_init(od402::kSoftwarePositionLimit, 2, 4,
                   static_cast<uint32_t>(static_cast<int32_t>(std::lround(c.gripper.max_width_m * c.gripper.counts_per_m))));
    }
    return m;
}

}  // namespace svla::hal::arm
