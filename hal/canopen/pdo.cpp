#include "hal/canopen/pdo.h"

#include <cstring>

#include "hal/canopen/cia402.h"

namespace svla::hal::canopen {

Status validate_mapping(const PdoMapping& m) {
    if (m.count < 0 || m.count > kMaxMappedObjects)
        return Error::make(ErrorCode::kInvalidArgument, "PDO mapping: %d objects (at most %d)", m.count, kMaxMappedObjects);
    int bits = 0;
    for (int i = 0; i < m.count; i++) {
        const PdoMapEntry& e = m.entries[i];
        if (e.bits != 8 && e.bits != 16 && e.bits != 32)
            return Error::make(ErrorCode::kInvalidArgument, "PDO mapping entry %d (0x%04X:%02X): %u bits; this HAL maps "
                               "whole 8-, 16- or 32-bit objects", i + 1, e.index, e.sub, e.bits);
        bits += e.bits;
    }
    if (bits > 64)
        return Error::make(ErrorCode::kInvalidArgument, "PDO mapping: %d bits, a classic CAN PDO holds 64", bits);
    return {};
}

namespace {
#define SVLA_PO(index, sub, bits, to_drive, field, name) \
    ProcessObject{index, sub, bits, to_drive, offsetof(DriveProcessData, field), name}
const ProcessObject kProcessObjects[] = {
    SVLA_PO(od402::kControlword, 0, 16, true, controlword, "controlword"),
    SVLA_PO(od402::kModesOfOperation, 0, 8, true, modes_of_operation, "modes of operation"),
    SVLA_PO(od402::kTargetPosition, 0, 32, true, target_position, "target position"),
    SVLA_PO(od402::kTargetVelocity, 0, 32, true, target_velocity, "target velocity"),
    SVLA_PO(od402::kTargetTorque, 0, 16, true, target_torque, "target torque"),
    SVLA_PO(od402::kStatusword, 0, 16, false, statusword, "statusword"),
    SVLA_PO(od402::kModesOfOperationDisplay, 0, 8, false, modes_of_operation_display, "modes of operation display"),
    SVLA_PO(od402::kPositionActualValue, 0, 32, false, position_actual_value, "position actual value"),
    SVLA_PO(od402::kVelocityActualValue, 0, 32, false, velocity_actual_value, "velocity actual value"),
    SVLA_PO(od402::kTorqueActualValue, 0, 16, false, torque_actual_value, "torque actual value"),
    SVLA_PO(od402::kFollowingErrorActualValue, 0, 32, false, following_error_actual_value, "following error actual value"),
    SVLA_PO(od402::kErrorCode, 0, 16, false, error_code, "error code"),
};
#undef SVLA_PO
}  // namespace

const ProcessObject* find_process_object(uint16_t index, uint8_t sub) {
    for (const ProcessObject& o : kProcessObjects)
        if (o.index == index && o.sub == sub) return &o;
    return nullptr;
}

uint64_t read_process_object(const DriveProcessData& d, const ProcessObject& o) {
    const auto* p = reinterpret_cast<const uint8_t*>(&d) + o.offset;
    switch (o.bits) {
        case 8: { uint8_t v; std::memcpy(&v, p, 1); return v; }
        case 16: { uint16_t v; std::memcpy(&v, p, 2); return v; }
        default: { uint32_t v; std::memcpy(&v, p, 4); return v; }
    }
}

void write_process_object(DriveProcessData& d, const ProcessObject& o, uint64_t raw) {
    auto* p = reinterpret_cast<uint8_t*>(&d) + o.offset;
    switch (o.bits) {
        case 8: { uint8_t v = static_cast<uint8_t>(raw); std::memcpy(p, &v, 1); break; }
        case 16: { uint16_t v = static_cast<uint16_t>(raw); std::memcpy(p, &v, 2); break; }
        default: { uint32_t v = static_cast<uint32_t>(raw); std::memcpy(p, &v, 4); break; }
    }
}

Status validate_master_mapping(const PdoMapping& m, bool to_drive) {
    SVLA_TRY(validate_mapping(m));
    for (int i = 0; i < m.count; i++) {
        const PdoMapEntry& e = m.entries[i];
        const ProcessObject* o = find_process_object(e.index, e.sub);
        if (!o)
            return Error::make(ErrorCode::kInvalidArgument, "PDO mapping: 0x%04X:%02X is not a process object the master "
                               "knows (controlword, targets, statusword, actual values, error code)", e.index, e.sub);
        if (o->bits != e.bits)
            return Error::make(ErrorCode::kInvalidArgument, "PDO mapping: 0x%04X:%02X (%s) has %u bits, not %u",
                               e.index, e.sub, o->name, o->bits, e.bits);
        for (int k = 0; k < i; k++)
            if (m.entries[k].index == e.index && m.entries[k].sub == e.sub)
                return Error::make(ErrorCode::kInvalidArgument, "PDO mapping: 0x%04X:%02X (%s) is mapped twice", e.index,
                                   e.sub, o->name);
        if (o->to_drive != to_drive)
            return Error::make(ErrorCode::kInvalidArgument, "PDO mapping: 0x%04X:%02X (%s) goes %s, it cannot be in a%s",
                               e.index, e.sub, o->name, o->to_drive ? "to the drive" : "from the drive",
                               to_drive ? "n RPDO" : " TPDO");
    }
    return {};
}

uint8_t pack_rpdo(const PdoMapping& m, const DriveProcessData& d, uint8_t* out) {
    return pack_pdo(m, out, [&](const PdoMapEntry& e) -> uint64_t {
        const ProcessObject* o = find_process_object(e.index, e.sub);
        return o ? read_process_object(d, *o) : 0;
    });
}

Status unpack_tpdo(const PdoMapping& m, const can::CanFrame& f, DriveProcessData& d) {
    // Unpack into a copy first: a frame that fails half-way must not leave a half-updated image.
    DriveProcessData next = d;
    SVLA_TRY(unpack_pdo(m, f, [&](const PdoMapEntry& e, uint64_t raw) {
        const ProcessObject* o = find_process_object(e.index, e.sub);
        if (o && !o->to_drive) write_process_object(next, *o, raw);
    }));
    d = next;
    return {};
}

}  // namespace svla::hal::canopen
