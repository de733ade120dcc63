#include "hal/sim/fault_injector.h"

namespace svla::hal::sim {

Status FaultInjector::with_drive(uint8_t node, SimDrive*& d) {
    d = robot_.find(node);
    if (!d) return Error::make(ErrorCode::kNotFound, "fault injector: no simulated drive with node id %u", node);
    return {};
}

Status FaultInjector::need_bus() const {
    if (!bus_ || !bus_->is_open()) return Error(ErrorCode::kState, "fault injector: bus faults need the SimBus");
    return {};
}

Status FaultInjector::heartbeat_loss(uint8_t node, bool on) {
    SimDrive* d;
    SVLA_TRY(with_drive(node, d));
    d->faults().heartbeat_suppressed = on;
    return {};
}

Status FaultInjector::silence(uint8_t node, bool on) {
    SimDrive* d;
    SVLA_TRY(with_drive(node, d));
    d->faults().silent = on;
    return {};
}

Status FaultInjector::emergency(uint8_t node, uint16_t code, uint8_t reg) { return robot_.raise_fault(node, code, reg); }

Status FaultInjector::stop_input(uint8_t node, bool on) {
    SimDrive* d;
    SVLA_TRY(with_drive(node, d));
    d->faults().stop_input = on;
    return {};
}

Status FaultInjector::undervoltage(uint8_t node, bool on) {
    SimDrive* d;
    SVLA_TRY(with_drive(node, d));
    d->faults().undervoltage = on;
    return {};
}

Status FaultInjector::block_joint(uint8_t node, bool on) {
    SimDrive* d;
    SVLA_TRY(with_drive(node, d));
    d->faults().blocked = on;
    return {};
}

Status FaultInjector::stuck_in_fault(uint8_t node, bool on) {
    SimDrive* d;
    SVLA_TRY(with_drive(node, d));
    d->faults().stuck_in_fault = on;
    return {};
}

void FaultInjector::clear_drive_faults() {
    for (int i = 0; i < robot_.drive_count(); i++) robot_.drive(i).faults().clear();
}

Status FaultInjector::bus_off(int endpoint) {
    SVLA_TRY(need_bus());
    return bus_->set_bus_off(endpoint);
}

Status FaultInjector::restart(int endpoint) {
    SVLA_TRY(need_bus());
    return bus_->restart(endpoint);
}

Status FaultInjector::error_passive(int endpoint) {
    SVLA_TRY(need_bus());
    uint8_t d[8] = {0, can::err::kCtrlTxPassive | can::err::kCtrlRxPassive, 0, 0, 0, 0, 136, 130};
    return bus_->inject_error_frame(endpoint, can::make_error_frame(can::err::kCtrl | can::err::kCnt, d));
}

Status FaultInjector::ack_error(int endpoint) {
    SVLA_TRY(need_bus());
    return bus_->inject_error_frame(endpoint, can::make_error_frame(can::err::kAck));
}

Status FaultInjector::set_rule(int endpoint, const can::LinkFault& rule) {
    SVLA_TRY(need_bus());
    return bus_->set_link_faults(endpoint, &rule, 1);
}

can::LinkFault FaultInjector::rule_for(uint8_t node) {
    can::LinkFault r;
    r.id = node;
    r.mask = node ? 0x7F : 0;
    return r;
}

Status FaultInjector::drop_frames(int endpoint, uint32_t per_million, uint8_t node) {
    can::LinkFault r = rule_for(node);
    r.drop_per_million = per_million;
    return set_rule(endpoint, r);
}

Status FaultInjector::delay_frames(int endpoint, int64_t delay_ns, uint8_t node) {
    can::LinkFault r = rule_for(node);
    r.extra_delay_ns = delay_ns;
    return set_rule(endpoint, r);
}

Status FaultInjector::corrupt_frames(int endpoint, uint32_t per_million, uint8_t node) {
    can::LinkFault r = rule_for(node);
    r.corrupt_per_million = per_million;
    return set_rule(endpoint, r);
}

Status FaultInjector::clear_link_faults(int endpoint) {
    SVLA_TRY(need_bus());
    return bus_->set_link_faults(endpoint, nullptr, 0);
}

Status FaultInjector::inject(const can::CanFrame& f) {
    SVLA_TRY(need_bus());
    return bus_->inject_raw(f);
}

}  // namespace svla::hal::sim
