// svla HAL — SDO client: expedited and segmented upload and download, abort codes, timeouts.
//
// Blocking: each call sends a request and waits on the bus for the server's answer (on a SimClock
// the wait runs the simulated drives). Frames that arrive meanwhile and are not this transfer's
// (heartbeats, boot-up, EMCY, PDOs) go to the FrameHandler, so nothing is lost while a transfer
// runs. A response that breaks the protocol (wrong command, wrong object, toggle bit not
// alternated, segment longer than announced) aborts the transfer with the matching abort code and
// fails with kCorrupt; frames with a DLC other than 8 on the response COB-ID are ignored, as
// CANopenNode does, and counted. A server abort fails with kDevice and its code and text.
#pragma once

#include <cstddef>
#include <cstdint>
#include <cstring>

#include "hal/can/can_bus.h"
#include "hal/canopen/protocol.h"

namespace svla::hal::canopen {

class FrameHandler {
public:
    virtual ~FrameHandler() = default;
    virtual void on_frame(const can::CanFrame& f) = 0;
};

class SdoClient {
public:
    SdoClient() = default;
    void init(can::CanBus& bus, FrameHandler* others, int64_t timeout_ns) {
        bus_ = &bus;
        others_ = others;
        timeout_ns_ = timeout_ns;
    }
    // How often an unanswered initiate request is sent again before the transfer times out (a
    // node that was rebooting drops requests silently). Segments are never repeated: the toggle
    // bit would no longer match.
    void set_retries(int retries) { retries_ = retries < 0 ? 0 : retries; }

    // Writes n bytes (expedited up to 4, segmented above).
    Status download(uint8_t node, uint16_t index, uint8_t sub, const uint8_t* data, size_t n);
    // Reads into buf (cap bytes); returns the object's size. kOutOfMemory when it does not fit.
    Result<size_t> upload(uint8_t node, uint16_t index, uint8_t sub, uint8_t* buf, size_t cap);

    template <class T>
    Status write(uint8_t node, uint16_t index, uint8_t sub, T value) {
        uint8_t b[sizeof(T)];
        std::memcpy(b, &value, sizeof(T));  // little-endian hosts (x86-64, aarch64)
        return download(node, index, sub, b, sizeof(T));
    }
    // Reads an object of exactly sizeof(T) bytes; kCorrupt naming the sizes otherwise.
    template <class T>
    Result<T> read(uint8_t node, uint16_t index, uint8_t sub) {
        uint8_t b[8] = {};
        Result<size_t> n = upload(node, index, sub, b, sizeof b);
        if (!n.ok()) return n.error();
        if (*n != sizeof(T))
            return Error::make(ErrorCode::kCorrupt, "SDO read 0x%04X:%02X from node %u: %zu bytes, expected %zu", index, sub,
                               node, *n, sizeof(T));
        T v;
        std::memcpy(&v, b, sizeof(T));
        return v;
    }

    // The abort code of the last failed transfer (sent or received), 0 when it did not abort.
    uint32_t last_abort_code() const { return last_abort_; }
    // SDO-response frames ignored because their DLC was not 8.
    uint32_t ignored_frames() const { return ignored_; }

private:
    // Sends `request` and waits for the node's next valid response.
    Result<SdoMessage> exchange(const SdoMessage& request, const char* what);
    Status abort_transfer(uint8_t node, uint16_t index, uint8_t sub, SdoAbort code);
    Error protocol_error(const SdoMessage& request, const SdoMessage& response, SdoAbort code, const char* what);

    can::CanBus* bus_ = nullptr;
    FrameHandler* others_ = nullptr;
    int64_t timeout_ns_ = 50'000'000;
    int retries_ = 0;
    uint32_t last_abort_ = 0;
    uint32_t ignored_ = 0;
};

}  // namespace svla::hal::canopen
