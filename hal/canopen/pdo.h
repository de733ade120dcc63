// svla HAL — PDOs: mappings (0x1600/0x1A00), packing and unpacking, and the master's process image
// of one CiA 402 drive.
//
// A mapping lists up to 8 objects (index, sub, bits), byte-aligned, at most 64 bits in total. The
// same pack/unpack code serves the master (over DriveProcessData) and the simulated drives (over
// their object dictionary): each passes how to get or set one mapped object.
#pragma once

#include <cstddef>
#include <cstdint>

#include "hal/can/can_frame.h"
#include "hal/canopen/cia301.h"
#include "kernels/base/status.h"

namespace svla::hal::canopen {

struct PdoMapEntry {
    uint16_t index = 0;
    uint8_t sub = 0;
    uint8_t bits = 0;
    uint32_t raw() const { return pdo_map_entry(index, sub, bits); }
    static PdoMapEntry from_raw(uint32_t v) {
        return {static_cast<uint16_t>(v >> 16), static_cast<uint8_t>(v >> 8), static_cast<uint8_t>(v)};
    }
    bool operator==(const PdoMapEntry& o) const { return index == o.index && sub == o.sub && bits == o.bits; }
};

struct PdoMapping {
    int count = 0;
    PdoMapEntry entries[kMaxMappedObjects];
    int bytes() const {
        int b = 0;
        for (int i = 0; i < count; i++) b += entries[i].bits / 8;
        return b;
    }
    bool add(uint16_t index, uint8_t sub, uint8_t bits) {
        if (count >= kMaxMappedObjects) return false;
        entries[count++] = {index, sub, bits};
        return true;
    }
};

// One PDO of a node: RPDO or TPDO number 1..4 with its transmission type and mapping.
struct PdoConfig {
    uint8_t number = 1;
    uint8_t transmission_type = 1;  // 1: on every SYNC
    PdoMapping mapping;
};

// Byte-aligned entries of 8/16/32 bits, at most 8 bytes in total: what this HAL maps.
Status validate_mapping(const PdoMapping& m);

// Packs the mapped values little-endian; get(entry) returns the value's raw bits. Returns the length.
template <class Get>
uint8_t pack_pdo(const PdoMapping& m, uint8_t* out, Get&& get) {
    int pos = 0;
    for (int i = 0; i < m.count; i++) {
        const uint64_t v = get(m.entries[i]);
        const int n = m.entries[i].bits / 8;
        for (int b = 0; b < n && pos < 8; b++) out[pos++] = static_cast<uint8_t>(v >> (8 * b));
    }
    return static_cast<uint8_t>(pos);
}

// Unpacks a received PDO; the DLC must equal the mapped length (else kCorrupt, nothing is set:
// CiA 301 "PDO not processed due to length error", EMCY 0x8210). set(entry, raw) stores a value.
template <class Set>
Status unpack_pdo(const PdoMapping& m, const can::CanFrame& f, Set&& set) {
    if (f.is_remote() || f.is_error() || f.is_fd() || f.is_extended())
        return Error::make(ErrorCode::kCorrupt, "PDO 0x%03X: not a classic data frame", f.ident());
    const int want = m.bytes();
    if (f.len != want)
        return Error::make(ErrorCode::kCorrupt, "PDO 0x%03X: DLC %u, mapping says %d bytes", f.ident(), f.len, want);
    int pos = 0;
    for (int i = 0; i < m.count; i++) {
        const int n = m.entries[i].bits / 8;
        uint64_t v = 0;
        for (int b = 0; b < n; b++) v |= static_cast<uint64_t>(f.data[pos++]) << (8 * b);
        set(m.entries[i], v);
    }
    return {};
}

// The master's copy of one CiA 402 drive's process data.
struct DriveProcessData {
    // master → drive (RPDOs)
    uint16_t controlword = 0;
    int8_t modes_of_operation = 0;
    int32_t target_position = 0;
    int32_t target_velocity = 0;
    int16_t target_torque = 0;
    // drive → master (TPDOs)
    uint16_t statusword = 0;
    int8_t modes_of_operation_display = 0;
    int32_t position_actual_value = 0;
    int32_t velocity_actual_value = 0;
    int16_t torque_actual_value = 0;
    int32_t following_error_actual_value = 0;
    uint16_t error_code = 0;
};

// An object the master can carry in a PDO, where it lives in DriveProcessData and which way it goes.
struct ProcessObject {
    uint16_t index;
    uint8_t sub;
    uint8_t bits;
    bool to_drive;   // RPDO (master → drive) or TPDO
    size_t offset;   // in DriveProcessData
    const char* name;
};
// The table entry for (index, sub), or null.
const ProcessObject* find_process_object(uint16_t index, uint8_t sub);
uint64_t read_process_object(const DriveProcessData& d, const ProcessObject& o);
void write_process_object(DriveProcessData& d, const ProcessObject& o, uint64_t raw);
// Checks that every entry of a master-side mapping is a known process object of the right size
// and direction (`to_drive` for RPDOs). kInvalidArgument naming the entry.
Status validate_master_mapping(const PdoMapping& m, bool to_drive);

// Master side: pack an RPDO from the image / unpack a TPDO into it.
uint8_t pack_rpdo(const PdoMapping& m, const DriveProcessData& d, uint8_t* out);
Status unpack_tpdo(const PdoMapping& m, const can::CanFrame& f, DriveProcessData& d);

}  // namespace svla::hal::canopen
