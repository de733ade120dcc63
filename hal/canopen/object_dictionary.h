// svla HAL — an object dictionary for a CANopen device (used by the simulated drives), and the SDO
// server that serves it (expedited and segmented, both directions, with the standard's aborts).
//
// Entries point at the device's own variables, so the device reads and writes them directly and
// the dictionary only adds index/sub, type, access and a write hook (CANopenNode's OD functions).
#pragma once

#include <cstddef>
#include <cstdint>

#include "hal/can/can_frame.h"
#include "hal/canopen/cia301.h"

namespace svla::hal::canopen {

enum class OdType : uint8_t { kU8, kI8, kU16, kI16, kU32, kI32, kString };
size_t od_type_size(OdType t);  // 0 for strings

namespace access {
constexpr uint8_t kRead = 0x01;
constexpr uint8_t kWrite = 0x02;
constexpr uint8_t kReadWrite = 0x03;
constexpr uint8_t kMappable = 0x04;  // may be mapped into a PDO
}  // namespace access

struct OdEntry {
    uint16_t index = 0;
    uint8_t sub = 0;
    OdType type = OdType::kU8;
    uint8_t access = access::kRead;
    void* value = nullptr;
    uint16_t capacity = 0;      // strings: bytes available at value
    uint16_t* length = nullptr; // strings: current length
};

// Called before a write lands: return 0 to accept, or an SDO abort code to refuse.
class OdWriteHook {
public:
    virtual ~OdWriteHook() = default;
    virtual uint32_t before_write(const OdEntry& e, uint64_t new_value) = 0;
    virtual void after_write(const OdEntry& e) = 0;
};

class ObjectDictionary {
public:
    static constexpr int kMaxEntries = 160;

    // Adds an entry; false when full (a programming error the device checks at start).
    bool add(uint16_t index, uint8_t sub, OdType type, uint8_t access, void* value);
    bool add_string(uint16_t index, uint8_t sub, uint8_t access, char* buffer, uint16_t capacity, uint16_t* length);
    void set_hook(OdWriteHook* hook) { hook_ = hook; }

    const OdEntry* find(uint16_t index, uint8_t sub) const;
    bool has_index(uint16_t index) const;

    // Raw value of a numeric entry (zero-extended bits).
    uint64_t get(const OdEntry& e) const;
    // Stores a numeric value without access checks or hook (the device itself, PDO reception
    // calls through write_from_pdo).
    void set(const OdEntry& e, uint64_t raw) const;

    // SDO access: 0 or an abort code. read copies at most cap bytes and sets n.
    uint32_t read(uint16_t index, uint8_t sub, uint8_t* out, size_t cap, size_t& n) const;
    uint32_t write(uint16_t index, uint8_t sub, const uint8_t* data, size_t n);
    // A value arriving in an RPDO: the hook is asked too, but no access check beyond mappable.
    uint32_t write_from_pdo(const OdEntry& e, uint64_t raw);

private:
    uint32_t locate(uint16_t index, uint8_t sub, const OdEntry*& e) const;
    OdEntry entries_[kMaxEntries];
    int count_ = 0;
    OdWriteHook* hook_ = nullptr;
};

// SDO server of one node: handle() takes a request (0x600 + node) and gives the response.
class SdoServer {
public:
    static constexpr size_t kBufferBytes = 64;  // longest object served segmented

    void init(ObjectDictionary& od, uint8_t node) {
        od_ = &od;
        node_ = node;
        state_ = State::kIdle;
    }
    // true when `response` should be sent. Requests with a DLC other than 8 get no answer.
    bool handle(const can::CanFrame& request, can::CanFrame& response);
    void reset() { state_ = State::kIdle; }

private:
    enum class State : uint8_t { kIdle, kDownloading, kUploading };
    bool abort(uint16_t index, uint8_t sub, uint32_t code, can::CanFrame& response);

    ObjectDictionary* od_ = nullptr;
    uint8_t node_ = 0;
    State state_ = State::kIdle;
    uint16_t index_ = 0;
    uint8_t sub_ = 0;
    bool toggle_ = false;
    bool size_known_ = false;
    size_t size_ = 0;
    size_t done_ = 0;
    uint8_t buffer_[kBufferBytes] = {};
};

}  // namespace svla::hal::canopen
