#include "hal/sim/sim_drive.h"

#include <cmath>
#include <cstring>

namespace svla::hal::sim {

using can::CanFrame;
using namespace canopen;

namespace {
constexpr int64_t kResetNodeTimeNs = 5'000'000;      // NMT reset node → boot-up
constexpr int64_t kResetCommTimeNs = 1'000'000;      // NMT reset communication → boot-up
constexpr int64_t kMaxMotionStepNs = 100'000;        // integration step of the joint model
constexpr double kStoppedVelocity = 1e-3;            // [counts/s]: "stopped" for the quick stop ramp
}  // namespace

// ---------------------------------------------------------------------------------------------
// Set-up

void SimDrive::init(const SimDriveConfig& config) {
    config_ = config;
    faults_.clear();
    powered_ = false;
    booting_ = false;
    reset_application();
    build_dictionary();
    sdo_.init(od_, config_.node_id);
}

void SimDrive::build_dictionary() {
    od_ = ObjectDictionary{};
    od_.set_hook(this);
    bool ok = true;
    auto add = [&](uint16_t i, uint8_t s, OdType t, uint8_t a, void* v) { ok &= od_.add(i, s, t, a, v); };
    using namespace access;
    add(od::kDeviceType, 0, OdType::kU32, kRead, &device_type_);
    add(od::kErrorRegister, 0, OdType::kU8, kRead | kMappable, &error_register_);
    add(od::kCobIdSync, 0, OdType::kU32, kReadWrite, &cob_id_sync_);
    add(od::kCommunicationCyclePeriod, 0, OdType::kU32, kReadWrite, &comm_cycle_period_us_);
    ok &= od_.add_string(od::kManufacturerDeviceName, 0, kRead, device_name_, sizeof device_name_, &device_name_len_);
    add(od::kCobIdEmcy, 0, OdType::kU32, kRead, &cob_id_emcy_);
    add(od::kProducerHeartbeatTime, 0, OdType::kU16, kReadWrite, &producer_heartbeat_ms_);
    add(od::kConsumerHeartbeatTime, 0, OdType::kU8, kRead, &consumer_count_);
    add(od::kConsumerHeartbeatTime, 1, OdType::kU32, kReadWrite, &consumer_heartbeat_);
    add(od::kIdentity, 0, OdType::kU8, kRead, &identity_count_);
    add(od::kIdentity, 1, OdType::kU32, kRead, &vendor_id_);
    add(od::kIdentity, 2, OdType::kU32, kRead, &product_code_);
    add(od::kIdentity, 3, OdType::kU32, kRead, &revision_);
    add(od::kIdentity, 4, OdType::kU32, kRead, &serial_);
    ok &= od_.add_string(0x2000, 0, kReadWrite, label_, sizeof label_, &label_len_);
    for (int k = 0; k < kMaxPdos; k++) {
        const uint16_t rc = static_cast<uint16_t>(od::kRpdoCommunication + k), tc = static_cast<uint16_t>(od::kTpdoCommunication + k);
        const uint16_t rm = static_cast<uint16_t>(od::kRpdoMapping + k), tm = static_cast<uint16_t>(od::kTpdoMapping + k);
        add(rc, 0, OdType::kU8, kRead, &pdo_comm_count_[0][k]);
        add(rc, 1, OdType::kU32, kReadWrite, &rpdo_cob_[k]);
        add(rc, 2, OdType::kU8, kReadWrite, &rpdo_type_[k]);
        add(tc, 0, OdType::kU8, kRead, &pdo_comm_count_[1][k]);
        add(tc, 1, OdType::kU32, kReadWrite, &tpdo_cob_[k]);
        add(tc, 2, OdType::kU8, kReadWrite, &tpdo_type_[k]);
        add(rm, 0, OdType::kU8, kReadWrite, &rpdo_map_count_[k]);
        add(tm, 0, OdType::kU8, kReadWrite, &tpdo_map_count_[k]);
        for (int s = 0; s < kMaxMappedObjects; s++) {
            add(rm, static_cast<uint8_t>(s + 1), OdType::kU32, kReadWrite, &rpdo_map_[k][s]);
            add(tm, static_cast<uint8_t>(s + 1), OdType::kU32, kReadWrite, &tpdo_map_[k][s]);
        }
    }
    add(od402::kErrorCode, 0, OdType::kU16, kRead | kMappable, &error_code_);
    add(od402::kControlword, 0, OdType::kU16, kReadWrite | kMappable, &controlword_);
    add(od402::kStatusword, 0, OdType::kU16, kRead | kMappable, &statusword_);
    add(od402::kAbortConnectionOptionCode, 0, OdType::kI16, kReadWrite, &abort_connection_option_);
    add(od402::kQuickStopOptionCode, 0, OdType::kI16, kReadWrite, &quick_stop_option_);
    add(od402::kShutdownOptionCode, 0, OdType::kI16, kReadWrite, &shutdown_option_);
    add(od402::kDisableOperationOptionCode, 0, OdType::kI16, kReadWrite, &disable_operation_option_);
    add(od402::kFaultReactionOptionCode, 0, OdType::kI16, kReadWrite, &fault_reaction_option_);
    add(od402::kMaxTorque, 0, OdType::kU16, kReadWrite, &max_torque_);
    add(od402::kModesOfOperation, 0, OdType::kI8, kReadWrite | kMappable, &mode_);
    add(od402::kModesOfOperationDisplay, 0, OdType::kI8, kRead | kMappable, &mode_display_);
    add(od402::kPositionActualValue, 0, OdType::kI32, kRead | kMappable, &position_actual_);
    add(od402::kFollowingErrorWindow, 0, OdType::kU32, kReadWrite, &following_error_window_);
    add(od402::kFollowingErrorTimeOut, 0, OdType::kU16, kReadWrite, &following_error_timeout_ms_);
    add(od402::kVelocityActualValue, 0, OdType::kI32, kRead | kMappable, &velocity_actual_);
    add(od402::kRatedTorque, 0, OdType::kU32, kRead, &rated_torque_mnm_);
    add(od402::kTorqueActualValue, 0, OdType::kI16, kRead | kMappable, &torque_actual_);
    add(od402::kTargetPosition, 0, OdType::kI32, kReadWrite | kMappable, &target_position_);
    add(od402::kSoftwarePositionLimit, 0, OdType::kU8, kRead, &position_limit_count_);
    add(od402::kSoftwarePositionLimit, 1, OdType::kI32, kReadWrite, &position_limit_min_);
    add(od402::kSoftwarePositionLimit, 2, OdType::kI32, kReadWrite, &position_limit_max_);
    add(od402::kProfileDeceleration, 0, OdType::kU32, kReadWrite, &profile_deceleration_);
    add(od402::kQuickStopDeceleration, 0, OdType::kU32, kReadWrite, &quick_stop_deceleration_);
    add(od402::kInterpolationTimePeriod, 0, OdType::kU8, kRead, &ip_count_);
    add(od402::kInterpolationTimePeriod, 1, OdType::kU8, kReadWrite, &ip_units_);
    add(od402::kInterpolationTimePeriod, 2, OdType::kI8, kReadWrite, &ip_index_);
    add(od402::kFollowingErrorActualValue, 0, OdType::kI32, kRead | kMappable, &following_error_actual_);
    add(od402::kSupportedDriveModes, 0, OdType::kU32, kRead, &supported_modes_);
    if (!ok) std::snprintf(device_name_, sizeof device_name_, "OD FULL");  // caught by tests reading 0x1008
}

void SimDrive::reset_communication() {
    device_type_ = config_.device_type;
    error_register_ = 0;
    cob_id_sync_ = cob::kSync;
    comm_cycle_period_us_ = 0;
    std::snprintf(device_name_, sizeof device_name_, "%s", config_.device_name ? config_.device_name : "");
    device_name_len_ = static_cast<uint16_t>(std::strlen(device_name_));
    cob_id_emcy_ = cob::kEmcy + config_.node_id;
    producer_heartbeat_ms_ = 0;
    vendor_id_ = config_.vendor_id;
    product_code_ = config_.product_code;
    serial_ = 1000u + config_.node_id;
    for (int k = 0; k < kMaxPdos; k++) {
        pdo_comm_count_[0][k] = 2;
        pdo_comm_count_[1][k] = 2;
        // Like many drives: RPDO1 (controlword) and TPDO1 (statusword) valid out of the box, the
        // rest invalid. A master has to switch off what it does not want.
        rpdo_cob_[k] = cob::rpdo(k + 1, config_.node_id) | (k == 0 ? 0 : kPdoCobIdInvalid);
        tpdo_cob_[k] = cob::tpdo(k + 1, config_.node_id) | (k == 0 ? 0 : kPdoCobIdInvalid);
        rpdo_type_[k] = 0xFF;
        tpdo_type_[k] = 0xFF;
        rpdo_map_count_[k] = 0;
        tpdo_map_count_[k] = 0;
        for (int s = 0; s < kMaxMappedObjects; s++) rpdo_map_[k][s] = tpdo_map_[k][s] = 0;
        rpdo_has_pending_[k] = false;
        sync_counter_[k] = 0;
    }
    consumer_heartbeat_ = 0;
    consumer_last_ns_ = -1;
    consumer_timed_out_ = false;
    rpdo_map_count_[0] = 1;
    rpdo_map_[0][0] = pdo_map_entry(od402::kControlword, 0, 16);
    tpdo_map_count_[0] = 1;
    tpdo_map_[0][0] = pdo_map_entry(od402::kStatusword, 0, 16);
    for (int k = 0; k < kMaxPdos; k++) {
        load_mapping(false, k, rpdo_mapping_[k]);
        load_mapping(true, k, tpdo_mapping_[k]);
    }
    sdo_.reset();
}

void SimDrive::reset_application() {
    reset_communication();
    label_len_ = 0;
    error_code_ = 0;
    controlword_ = prev_controlword_ = 0;
    quick_stop_option_ = 2;
    abort_connection_option_ = 1;
    shutdown_option_ = 0;
    disable_operation_option_ = 1;
    fault_reaction_option_ = 2;
    max_torque_ = 1000;
    mode_ = mode_display_ = 0;
    following_error_window_ = config_.following_error_window;
    following_error_timeout_ms_ = config_.following_error_timeout_ms;
    rated_torque_mnm_ = static_cast<uint32_t>(config_.rated_torque * 1000.0 + 0.5);
    position_limit_min_ = config_.position_min;
    position_limit_max_ = config_.position_max;
    quick_stop_deceleration_ = config_.quick_stop_deceleration
                                   ? config_.quick_stop_deceleration
                                   : static_cast<uint32_t>(config_.max_acceleration * config_.counts_per_unit);
    profile_deceleration_ = static_cast<uint32_t>(config_.max_acceleration * config_.counts_per_unit);
    ip_units_ = 1;
    ip_index_ = -3;
    state_ = DriveState::kNotReadyToSwitchOn;
    slowing_ = false;
    following_error_ = internal_limit_ = false;
    following_error_since_ns_ = -1;
    syncs_ = 0;
    // The encoder is absolute: the joint stays where it was across resets.
    if (!powered_) pos_ = config_.initial_position;
    vel_ = acc_ = 0.0;
    from_target_ = to_target_ = pos_;
    target_position_ = static_cast<int32_t>(std::lround(pos_));
    update_actual_values();
    update_statusword();
}

void SimDrive::power_on(int64_t now) {
    powered_ = false;
    reset_application();
    powered_ = true;
    booting_ = true;
    boot_at_ns_ = now + config_.boot_time_ns;
    nmt_ = NmtState::kInitializing;
    last_sync_ns_ = now;
}

void SimDrive::power_off() {
    powered_ = false;
    booting_ = false;
}

void SimDrive::load_mapping(bool tpdo, int k, PdoMapping& m) const {
    m = PdoMapping{};
    const uint8_t n = tpdo ? tpdo_map_count_[k] : rpdo_map_count_[k];
    for (int s = 0; s < n && s < kMaxMappedObjects; s++)
        m.entries[m.count++] = PdoMapEntry::from_raw(tpdo ? tpdo_map_[k][s] : rpdo_map_[k][s]);
}

// ---------------------------------------------------------------------------------------------
// Object dictionary hook: what a real drive refuses.

uint32_t SimDrive::before_write(const OdEntry& e, uint64_t v) {
    auto abort = [](SdoAbort a) { return static_cast<uint32_t>(a); };
    for (int k = 0; k < kMaxPdos; k++) {
        for (int dir = 0; dir < 2; dir++) {
            const bool tpdo = dir == 1;
            const uint16_t comm = static_cast<uint16_t>((tpdo ? od::kTpdoCommunication : od::kRpdoCommunication) + k);
            const uint16_t map = static_cast<uint16_t>((tpdo ? od::kTpdoMapping : od::kRpdoMapping) + k);
            if (e.index == comm && e.sub == 1) {
                const uint32_t cur = tpdo ? tpdo_cob_[k] : rpdo_cob_[k];
                const uint32_t nv = static_cast<uint32_t>(v);
                if (nv & 0x20000000u) return abort(SdoAbort::kInvalidValue);  // 29-bit ids: not here
                // CiA 301: the COB-ID of a valid PDO cannot change; invalidate it first.
                if (!(cur & kPdoCobIdInvalid) && !(nv & kPdoCobIdInvalid) && (cur & 0x7FF) != (nv & 0x7FF))
                    return abort(SdoAbort::kInvalidValue);
                if (!(nv & kPdoCobIdInvalid)) {
                    PdoMapping m;
                    load_mapping(tpdo, k, m);
                    if (m.count == 0) return abort(SdoAbort::kInvalidValue);  // nothing mapped
                }
                return 0;
            }
            if (e.index == comm && e.sub == 2) {
                if (v > kPdoTransmissionSyncMax && v < kPdoTransmissionEventManufacturer) return abort(SdoAbort::kInvalidValue);
                return 0;
            }
            if (e.index == map) {
                if (pdo_valid(tpdo, k)) return abort(SdoAbort::kDataDeviceState);
                const uint8_t count = tpdo ? tpdo_map_count_[k] : rpdo_map_count_[k];
                if (e.sub != 0) return count == 0 ? 0 : abort(SdoAbort::kDataDeviceState);
                if (v > kMaxMappedObjects) return abort(SdoAbort::kMapLength);
                int bits = 0;
                for (uint64_t s = 0; s < v; s++) {
                    const PdoMapEntry m = PdoMapEntry::from_raw(tpdo ? tpdo_map_[k][s] : rpdo_map_[k][s]);
                    const OdEntry* target = od_.find(m.index, m.sub);
                    if (!target || !(target->access & access::kMappable)) return abort(SdoAbort::kNoMap);
                    if (!(target->access & (tpdo ? access::kRead : access::kWrite))) return abort(SdoAbort::kNoMap);
                    if (od_type_size(target->type) * 8 != m.bits) return abort(SdoAbort::kNoMap);
                    bits += m.bits;
                }
                if (bits > 64) return abort(SdoAbort::kMapLength);
                return 0;
            }
        }
    }
    switch (e.index) {
        case od402::kModesOfOperation: {
            const int8_t m = static_cast<int8_t>(v);
            if (m != 0 && m != static_cast<int8_t>(Mode::kCyclicSynchronousPosition)) return abort(SdoAbort::kInvalidValue);
            return 0;
        }
        case od402::kInterpolationTimePeriod:
            if (e.sub == 1 && v == 0) return abort(SdoAbort::kValueLow);
            if (e.sub == 2) {
                const int8_t idx = static_cast<int8_t>(v);
                if (idx < -6) return abort(SdoAbort::kValueLow);
                if (idx > 0) return abort(SdoAbort::kValueHigh);
            }
            return 0;
        case od402::kSoftwarePositionLimit: {
            const int32_t nv = static_cast<int32_t>(static_cast<uint32_t>(v));
            if (e.sub == 1 && nv > position_limit_max_) return abort(SdoAbort::kMaxLessMin);
            if (e.sub == 2 && nv < position_limit_min_) return abort(SdoAbort::kMaxLessMin);
            return 0;
        }
        case od402::kQuickStopOptionCode: {
            const int16_t c = static_cast<int16_t>(v);
            if (c < 0 || c > 8) return abort(SdoAbort::kInvalidValue);
            return 0;
        }
        case od402::kQuickStopDeceleration:
        case od402::kProfileDeceleration:
            return v == 0 ? abort(SdoAbort::kValueLow) : 0;
        case od402::kAbortConnectionOptionCode: {
            const int16_t c = static_cast<int16_t>(v);
            return c < 0 || c > 3 ? abort(SdoAbort::kInvalidValue) : 0;
        }
        case od402::kShutdownOptionCode:
        case od402::kDisableOperationOptionCode: {
            const int16_t c = static_cast<int16_t>(v);
            return c < 0 || c > 1 ? abort(SdoAbort::kInvalidValue) : 0;
        }
        case od402::kFaultReactionOptionCode: {
            const int16_t c = static_cast<int16_t>(v);
            return c < 0 || c > 4 ? abort(SdoAbort::kInvalidValue) : 0;
        }
        case od::kConsumerHeartbeatTime: {
            // CiA 301: the node id must not be our own; 0 (or time 0) switches the entry off.
            const uint32_t node = static_cast<uint32_t>(v) >> 16 & 0xFF;
            if (node > kMaxNodeId || (node == config_.node_id && (v & 0xFFFF))) return abort(SdoAbort::kInvalidValue);
            return 0;
        }
        default: return 0;
    }
}

void SimDrive::after_write(const OdEntry& e) {
    for (int k = 0; k < kMaxPdos; k++) {
        if (e.index == od::kRpdoMapping + k || e.index == od::kRpdoCommunication + k) load_mapping(false, k, rpdo_mapping_[k]);
        if (e.index == od::kTpdoMapping + k || e.index == od::kTpdoCommunication + k) load_mapping(true, k, tpdo_mapping_[k]);
    }
    if (e.index == od402::kModesOfOperation) mode_display_ = mode_;
    if (e.index == od::kConsumerHeartbeatTime) {  // a new entry starts when its first heartbeat comes
        consumer_last_ns_ = -1;
        consumer_timed_out_ = false;
    }
}

// ---------------------------------------------------------------------------------------------
// Sending

void SimDrive::send(const CanFrame& f, can::CanBus& out) {
    if (faults_.silent || !powered_) return;
    (void)out.send(f);  // a full TX queue loses the frame, as on a real controller
}

void SimDrive::send_bootup(can::CanBus& out) { send(encode_heartbeat(config_.node_id, NmtState::kInitializing), out); }

void SimDrive::send_emcy(uint16_t code, uint8_t reg, can::CanBus& out) {
    Emergency e;
    e.node = config_.node_id;
    e.code = code;
    e.error_register = reg;
    e.manufacturer[0] = static_cast<uint8_t>(state_);
    send(encode_emcy(e), out);
}

// ---------------------------------------------------------------------------------------------
// Receiving

void SimDrive::on_frame(const CanFrame& f, int64_t now, can::CanBus& out) {
    if (!powered_ || booting_ || f.is_error() || f.is_extended() || f.is_remote() || f.is_fd()) return;
    const uint32_t id = f.ident();
    if (id == cob::kNmt) {
        Result<NmtMessage> m = decode_nmt(f);
        if (!m.ok()) {
            malformed_++;
            return;
        }
        if (m->node == 0 || m->node == config_.node_id) on_nmt(*m, now, out);
        return;
    }
    if ((id & 0x780) == cob::kHeartbeat) {
        on_consumed_heartbeat(f, now);
        return;
    }
    if (nmt_ == NmtState::kStopped) return;  // only NMT (and our heartbeat) in Stopped
    if (id == (cob_id_sync_ & 0x7FF)) {
        Result<uint8_t> s = decode_sync(f);
        if (!s.ok()) {
            malformed_++;
            send_emcy(emcy::kSyncDataLength, error_register_ | emcy::kRegCommunication, out);
            return;
        }
        if (nmt_ == NmtState::kOperational) on_sync(now, out);
        return;
    }
    if (id == static_cast<uint32_t>(cob::kSdoRx + config_.node_id)) {
        CanFrame response;
        if (sdo_.handle(f, response)) send(response, out);
        if (controlword_ != prev_controlword_) apply_controlword(now, out);  // written by SDO
        return;
    }
    if (nmt_ != NmtState::kOperational) return;
    for (int k = 0; k < kMaxPdos; k++) {
        if (!pdo_valid(false, k) || (rpdo_cob_[k] & 0x7FF) != id) continue;
        if (f.len != rpdo_mapping_[k].bytes()) {
            malformed_++;
            send_emcy(emcy::kPdoLength, error_register_ | emcy::kRegCommunication, out);
            return;
        }
        rpdo_pending_[k] = f;  // synchronous RPDO: applied at the next SYNC
        rpdo_has_pending_[k] = true;
        return;
    }
}

void SimDrive::on_nmt(const NmtMessage& m, int64_t now, can::CanBus& out) {
    switch (m.command) {
        case NmtCommand::kStart: nmt_ = NmtState::kOperational; break;
        case NmtCommand::kStop: nmt_ = NmtState::kStopped; break;
        case NmtCommand::kEnterPreOperational: nmt_ = NmtState::kPreOperational; break;
        case NmtCommand::kResetNode:
            reset_application();
            booting_ = true;
            boot_at_ns_ = now + kResetNodeTimeNs;
            nmt_ = NmtState::kInitializing;
            break;
        case NmtCommand::kResetCommunication:
            reset_communication();
            booting_ = true;
            boot_at_ns_ = now + kResetCommTimeNs;
            nmt_ = NmtState::kInitializing;
            break;
    }
    (void)out;
}

int64_t SimDrive::sync_period_ns() const {
    if (comm_cycle_period_us_) return static_cast<int64_t>(comm_cycle_period_us_) * 1000;
    const int64_t p = interpolation_period_ns(ip_units_, ip_index_);
    return p > 0 ? p : 1'000'000;
}

void SimDrive::on_sync(int64_t now, can::CanBus& out) {
    // The joint moved toward the target of the last period; then the RPDOs received before this
    // SYNC take effect (controlword, new target), then the TPDOs sample the result.
    poll(now, out);
    syncs_++;
    last_sync_ns_ = now;
    for (int k = 0; k < kMaxPdos; k++) {
        if (!rpdo_has_pending_[k]) continue;
        rpdo_has_pending_[k] = false;
        (void)unpack_pdo(rpdo_mapping_[k], rpdo_pending_[k], [&](const PdoMapEntry& m, uint64_t raw) {
            const OdEntry* e = od_.find(m.index, m.sub);
            if (e) (void)od_.write_from_pdo(*e, raw);
        });
    }
    // A real drive may take the target of this SYNC into its interpolator before its state machine
    // acts on the controlword of the same RPDO: a drive enabled at the SYNC latches the target even
    // when the same frame quick-stops or disables it. (A drive enabled by this controlword holds
    // where it is: enter_state.)
    const bool enabled_at_sync = state_ == DriveState::kOperationEnabled && !slowing_;
    apply_controlword(now, out);
    from_target_ = to_target_;
    if ((enabled_at_sync || (state_ == DriveState::kOperationEnabled && !slowing_)) &&
        mode_ == static_cast<int8_t>(Mode::kCyclicSynchronousPosition)) {
        int32_t t = target_position_;
        internal_limit_ = t < position_limit_min_ || t > position_limit_max_;
        if (t < position_limit_min_) t = position_limit_min_;
        if (t > position_limit_max_) t = position_limit_max_;
        to_target_ = t;
    }
    update_actual_values();
    update_statusword();
    pos_at_sync_ = pos_;
    for (int k = 0; k < kMaxPdos; k++) {
        if (!pdo_valid(true, k) || tpdo_mapping_[k].count == 0) continue;
        const uint8_t type = tpdo_type_[k];
        if (type >= 1 && type <= kPdoTransmissionSyncMax) {
            if (++sync_counter_[k] < type) continue;
            sync_counter_[k] = 0;
        }
        uint8_t d[8];
        const uint8_t n = pack_pdo(tpdo_mapping_[k], d, [&](const PdoMapEntry& m) -> uint64_t {
            const OdEntry* e = od_.find(m.index, m.sub);
            return e ? od_.get(*e) : 0;
        });
        send(CanFrame::make(tpdo_cob_[k] & 0x7FF, d, n), out);
    }
}

// ---------------------------------------------------------------------------------------------
// CiA 402 state machine

void SimDrive::enter_state(DriveState s, int64_t now) {
    if (s == state_) return;
    slowing_ = false;
    if (s == DriveState::kOperationEnabled) {
        // Hold where we are: the first target comes with the next SYNC.
        from_target_ = to_target_ = pos_;
        target_position_ = static_cast<int32_t>(std::lround(pos_));
        following_error_since_ns_ = -1;
        last_sync_ns_ = now;
    }
    state_ = s;
}

void SimDrive::apply_controlword(int64_t now, can::CanBus& out) {
    const DriveState before = state_;
    DriveState next = next_drive_state(state_, controlword_, prev_controlword_);
    if (before == DriveState::kFault && next != DriveState::kFault) {
        if (faults_.stuck_in_fault) {
            next = DriveState::kFault;
        } else {
            error_code_ = 0;
            error_register_ = 0;
            following_error_ = false;
            send_emcy(emcy::kNoError, 0, out);  // the fault is reset
        }
    }
    // A stop input or a missing DC link keeps the drive out of the states that need them.
    if (faults_.stop_input && next == DriveState::kOperationEnabled) next = before;
    if (faults_.undervoltage && before == DriveState::kSwitchOnDisabled) next = before;
    prev_controlword_ = controlword_;
    if (before == DriveState::kOperationEnabled && next == DriveState::kSwitchedOn) {
        leave_operation_enabled(next, disable_operation_option_, now);  // transition 5
    } else if (before == DriveState::kOperationEnabled && next == DriveState::kReadyToSwitchOn) {
        leave_operation_enabled(next, shutdown_option_, now);  // transition 8
    } else if (slowing_ && next == DriveState::kOperationEnabled) {
        // Enable operation again while slowing down: hold where the joint is now.
        slowing_ = false;
        from_target_ = to_target_ = pos_;
        target_position_ = static_cast<int32_t>(std::lround(pos_));
        following_error_since_ns_ = -1;
    } else {
        enter_state(next, now);
    }
}

void SimDrive::leave_operation_enabled(DriveState to, int16_t option, int64_t now) {
    if (option == 1) {
        // Slow down on the slow-down ramp (0x6084), then disable the drive function (poll()).
        slowing_ = true;
        slowing_to_ = to;
        return;
    }
    enter_state(to, now);  // 0: at once; the power stage is off and the brake holds
}

SimDrive::Ramp SimDrive::ramp_of_quick_stop(int16_t option) {
    switch (option) {
        case 1: case 5: return Ramp::kSlowDown;
        case 2: case 6: return Ramp::kQuickStop;
        case 3: case 4: case 7: case 8: return Ramp::kLimit;
        default: return Ramp::kAtOnce;
    }
}

SimDrive::Ramp SimDrive::ramp_of_fault_reaction(int16_t option) {
    switch (option) {
        case 1: return Ramp::kSlowDown;
        case 2: return Ramp::kQuickStop;
        case 3: case 4: return Ramp::kLimit;
        default: return Ramp::kAtOnce;
    }
}

void SimDrive::apply_inputs(int64_t now) {
    if (faults_.stop_input && state_ == DriveState::kOperationEnabled) enter_state(DriveState::kQuickStopActive, now);
    const bool powered_stage = state_ == DriveState::kReadyToSwitchOn || state_ == DriveState::kSwitchedOn ||
                               state_ == DriveState::kOperationEnabled || state_ == DriveState::kQuickStopActive;
    if (faults_.undervoltage && powered_stage) enter_state(DriveState::kSwitchOnDisabled, now);
}

void SimDrive::raise_fault(uint16_t code, uint8_t reg, int64_t now, can::CanBus& out) {
    if (state_ == DriveState::kFault || state_ == DriveState::kFaultReactionActive) return;
    error_code_ = code;
    error_register_ = static_cast<uint8_t>(error_register_ | reg | emcy::kRegGeneric);
    send_emcy(code, error_register_, out);
    enter_state(DriveState::kFaultReactionActive, now);
    update_statusword();
}

void SimDrive::update_statusword() {
    uint16_t s = statusword_bits(state_);
    if (state_ == DriveState::kReadyToSwitchOn || state_ == DriveState::kSwitchedOn ||
        state_ == DriveState::kOperationEnabled || state_ == DriveState::kQuickStopActive ||
        state_ == DriveState::kFaultReactionActive)
        s |= sw::kVoltageEnabled;
    if (faults_.undervoltage) s &= static_cast<uint16_t>(~sw::kVoltageEnabled);
    s |= sw::kRemote;
    if (faults_.warning) s |= sw::kWarning;
    if (internal_limit_ || (faults_.internal_limit && state_ == DriveState::kOperationEnabled)) s |= sw::kInternalLimitActive;
    if (following_error_) s |= sw::kFollowingError;
    if (state_ == DriveState::kOperationEnabled && !slowing_ && mode_display_ == static_cast<int8_t>(Mode::kCyclicSynchronousPosition))
        s |= sw::kDriveFollowsCommand;
    statusword_ = s;
}

void SimDrive::update_actual_values() {
    position_actual_ = static_cast<int32_t>(std::lround(pos_));
    velocity_actual_ = static_cast<int32_t>(std::lround(vel_));
    following_error_actual_ = static_cast<int32_t>(std::lround(to_target_ - pos_));
    const double cpu = config_.counts_per_unit;
    const double torque = config_.inertia * acc_ / cpu + config_.viscous_friction * vel_ / cpu;  // [Nm]
    double per_mille = config_.rated_torque > 0 ? torque / config_.rated_torque * 1000.0 : 0.0;
    if (per_mille > 32767) per_mille = 32767;
    if (per_mille < -32768) per_mille = -32768;
    torque_actual_ = static_cast<int16_t>(std::lround(per_mille));
}

// ---------------------------------------------------------------------------------------------
// Motion

double SimDrive::braking_acceleration(Ramp ramp, double dt) const {
    double decel = config_.max_acceleration * config_.counts_per_unit;  // kLimit: as hard as the drive can
    if (ramp == Ramp::kSlowDown) decel = static_cast<double>(profile_deceleration_);
    if (ramp == Ramp::kQuickStop) decel = static_cast<double>(quick_stop_deceleration_);
    if (std::fabs(vel_) <= decel * dt) return -vel_ / dt;
    return vel_ > 0 ? -decel : decel;
}

double SimDrive::torque_limited(double a) const {
    // torque = inertia·a + friction·v (per count: / counts_per_unit) within ±0x6072 · rated torque.
    if (!(config_.inertia > 0)) return a;
    const double cpu = config_.counts_per_unit;
    const double t_max = static_cast<double>(max_torque_) * 1e-3 * config_.rated_torque * cpu;  // [Nm·counts/unit]
    const double friction = config_.viscous_friction * vel_;
    const double hi = (t_max - friction) / config_.inertia, lo = (-t_max - friction) / config_.inertia;
    return a > hi ? hi : (a < lo ? lo : a);
}

double SimDrive::torque_exact() const {
    return (config_.inertia * acc_ + config_.viscous_friction * vel_) / config_.counts_per_unit;
}

void SimDrive::step_motion(double dt) {
    const double amax = config_.max_acceleration * config_.counts_per_unit;
    const double vmax = config_.max_velocity * config_.counts_per_unit;
    double a = 0.0;
    Ramp ramp = Ramp::kAtOnce;
    switch (state_) {
        case DriveState::kOperationEnabled: {
            if (slowing_) {
                a = braking_acceleration(Ramp::kSlowDown, dt);
                break;
            }
            // CSP: the target moves linearly from the last to the newest latched target over one
            // interpolation period; velocity feed-forward is that slope.
            const double w = 2.0 * M_PI * config_.natural_frequency_hz;
            a = w * w * (interp_target_ - pos_) + 2.0 * config_.damping_ratio * w * (interp_velocity_ - vel_);
            break;
        }
        case DriveState::kQuickStopActive:
            ramp = ramp_of_quick_stop(quick_stop_option_);
            if (ramp == Ramp::kAtOnce) break;
            a = braking_acceleration(ramp, dt);
            break;
        case DriveState::kFaultReactionActive:
            ramp = ramp_of_fault_reaction(fault_reaction_option_);
            if (ramp == Ramp::kAtOnce) break;
            a = braking_acceleration(ramp, dt);
            break;
        default:
            break;
    }
    const bool drives_motor = state_ == DriveState::kOperationEnabled ||
                              ((state_ == DriveState::kQuickStopActive || state_ == DriveState::kFaultReactionActive) && ramp != Ramp::kAtOnce);
    if (!drives_motor) {
        // Power stage off (or a reaction that disables it at once): the brake holds the joint.
        vel_ = 0.0;
        acc_ = 0.0;
        return;
    }
    if (a > amax) a = amax;
    if (a < -amax) a = -amax;
    a = torque_limited(a);
    if (faults_.blocked) {
        acc_ = a;  // the motor pushes; the joint does not move
        vel_ = 0.0;
        return;
    }
    vel_ += a * dt;
    if (vel_ > vmax) vel_ = vmax;
    if (vel_ < -vmax) vel_ = -vmax;
    pos_ += vel_ * dt;
    acc_ = a;
}

void SimDrive::poll(int64_t now, can::CanBus& out) {
    if (!powered_) return;
    if (booting_) {
        if (now < boot_at_ns_) return;
        booting_ = false;
        nmt_ = NmtState::kPreOperational;
        enter_state(DriveState::kSwitchOnDisabled, now);  // transitions 0 and 1
        update_statusword();
        send_bootup(out);
        last_motion_ns_ = now;
        next_heartbeat_ns_ = now;
        return;
    }

    // The joint model, in steps of at most 100 µs up to now.
    const int64_t period_ns = sync_period_ns();
    while (last_motion_ns_ < now) {
        const int64_t step = now - last_motion_ns_ > kMaxMotionStepNs ? kMaxMotionStepNs : now - last_motion_ns_;
        const int64_t t = last_motion_ns_ + step;
        const double frac = t - last_sync_ns_ >= period_ns ? 1.0 : static_cast<double>(t - last_sync_ns_) / period_ns;
        interp_target_ = from_target_ + (to_target_ - from_target_) * frac;
        interp_velocity_ = frac < 1.0 ? (to_target_ - from_target_) / (static_cast<double>(period_ns) * 1e-9) : 0.0;
        step_motion(static_cast<double>(step) * 1e-9);
        last_motion_ns_ = t;
    }

    switch (state_) {
        case DriveState::kQuickStopActive:
            // Option codes 0..4: once stopped, on to Switch on disabled; 5..8 stay.
            if (std::fabs(vel_) < kStoppedVelocity && quick_stop_option_ >= 0 && quick_stop_option_ <= 4)
                enter_state(DriveState::kSwitchOnDisabled, now);
            break;
        case DriveState::kFaultReactionActive:
            if (std::fabs(vel_) < kStoppedVelocity) enter_state(DriveState::kFault, now);  // transition 14
            break;
        case DriveState::kOperationEnabled: {
            if (slowing_) {
                // Transition 5 or 8 after the slow-down ramp: at rest, the drive function is disabled.
                if (std::fabs(vel_) < kStoppedVelocity) enter_state(slowing_to_, now);
                break;
            }
            // Following error: outside the window for longer than the time-out → Fault.
            const double fe = std::fabs(interp_target_ - pos_);
            if (fe > following_error_window_) {
                if (following_error_since_ns_ < 0) following_error_since_ns_ = now;
                if (now - following_error_since_ns_ >= static_cast<int64_t>(following_error_timeout_ms_) * 1'000'000) {
                    following_error_ = true;
                    raise_fault(emcy::kFollowingError, emcy::kRegDeviceProfile, now, out);
                }
            } else {
                following_error_since_ns_ = -1;
            }
            // SYNC watchdog: a master that went away must not leave the joint enabled.
            if (now - last_sync_ns_ > config_.sync_loss_periods * period_ns)
                raise_fault(emcy::kCommunication, emcy::kRegCommunication, now, out);
            break;
        }
        default: break;
    }
    check_consumer(now, out);
    apply_inputs(now);
    update_actual_values();
    update_statusword();

    if (producer_heartbeat_ms_ > 0 && now >= next_heartbeat_ns_) {
        if (!faults_.heartbeat_suppressed) send(encode_heartbeat(config_.node_id, nmt_), out);
        const int64_t p = static_cast<int64_t>(producer_heartbeat_ms_) * 1'000'000;
        next_heartbeat_ns_ += p;
        if (next_heartbeat_ns_ <= now) next_heartbeat_ns_ = now + p;
    }
}

// ---------------------------------------------------------------------------------------------
// Heartbeat consumer (CiA 301 §7.2.8.3.2.2): monitoring of an entry starts with the first heartbeat
// of its node; a heartbeat event (none within the consumer time) sends EMCY 0x8130 and, while the
// drive is Operation Enabled, takes the reaction of 0x6007 (CiA 402 abort connection option code).

void SimDrive::on_consumed_heartbeat(const CanFrame& f, int64_t now) {
    if ((consumer_heartbeat_ & 0xFFFF) == 0 || f.ident() != (cob::kHeartbeat | consumed_node())) return;
    Result<Heartbeat> hb = decode_heartbeat(f);
    if (!hb.ok()) {
        malformed_++;
        return;
    }
    consumer_last_ns_ = now;
    consumer_timed_out_ = false;
}

void SimDrive::check_consumer(int64_t now, can::CanBus& out) {
    const int64_t time_ns = static_cast<int64_t>(consumer_heartbeat_ & 0xFFFF) * 1'000'000;
    if (time_ns == 0 || consumer_last_ns_ < 0 || consumer_timed_out_ || now - consumer_last_ns_ <= time_ns) return;
    // Nothing moves outside Operation Enabled: the event is taken if the drive gets enabled without
    // its master's heartbeat coming back.
    if (state_ != DriveState::kOperationEnabled) return;
    consumer_timed_out_ = true;
    consumer_timeouts_++;
    send_emcy(emcy::kHeartbeat, error_register_ | emcy::kRegCommunication, out);
    switch (abort_connection_option_) {
        case 1: raise_fault(emcy::kHeartbeat, emcy::kRegCommunication, now, out); break;
        case 2: enter_state(DriveState::kSwitchOnDisabled, now); break;  // disable voltage: the brake holds
        case 3: enter_state(DriveState::kQuickStopActive, now); break;   // quick stop on the 0x6085 ramp
        default: break;                                                  // 0: no action
    }
}

}  // namespace svla::hal::sim
