// svla HAL — a simulated CAN bus for hosts without SocketCAN.
//
// One SimBus is a broadcast medium with many endpoints (each a CanBus), in one process or shared by
// several processes. Every frame sent on an endpoint is seen by every other endpoint, in order, as
// on a real bus; like a CAN_RAW socket an endpoint does not see its own frames, and applies its own
// receive filters and error-frame mask.
//
// The medium is one ring of frame slots, published by sequence number (multi-writer, every reader
// keeps its own position). In one process the ring lives in memory and the bus may run on a
// SimClock; across processes it lives in a file mapped MAP_SHARED (e.g. /dev/shm/svla-bus) and
// readers block on a futex in the ring, with CLOCK_MONOTONIC as the shared time base.
//
// Each frame carries the time it becomes visible: send time + latency (+ jitter), and with a
// bitrate the time the frame occupies the wire (frames queue behind each other, so a bus that is
// too slow for the configured cycle shows it). An endpoint's TX queue holds kTxQueueLength frames
// in flight, as a CAN interface's default qlen of 10; a full queue is the same back-pressure error
// as ENOBUFS on SocketCAN. Fault injection per endpoint: drop, corrupt or delay frames (all of them
// or those matching an id/mask), bus-off and restart of the endpoint's controller, and arbitrary
// error frames (error passive, ACK errors). Delayed frames wait in the sender's TX queue and go out
// when any endpoint of the sender's process is next used, so they hold up no other node.
#pragma once

#include <atomic>
#include <cstdint>

#include "hal/can/can_bus.h"

namespace svla::hal::can {

struct SimBusConfig {
    int64_t latency_ns = 50'000;  // send → visible at every other endpoint
    int64_t jitter_ns = 0;        // plus uniform 0..jitter
    uint32_t bitrate = 0;         // bit/s on the wire (0: frames take no wire time)
    uint32_t slots = 4096;        // ring capacity (power of two); a reader lapped by the ring loses frames
    uint64_t seed = 1;            // for jitter, drops and corruption: runs are reproducible
};

// A fault rule on one endpoint's transmissions; frames match when (ident & mask) == (id & mask).
struct LinkFault {
    uint32_t id = 0;
    uint32_t mask = 0;                 // 0: every frame
    uint32_t drop_per_million = 0;     // frames lost on the wire
    uint32_t corrupt_per_million = 0;  // a payload bit flipped, or the length changed
    int64_t extra_delay_ns = 0;        // added latency
};

class SimBus;

// One station on a SimBus; a CanBus. Open it from the bus (SimBus::open_endpoint).
class SimBusEndpoint final : public CanBus {
public:
    static constexpr int kTxQueueLength = 10;

    SimBusEndpoint() = default;
    ~SimBusEndpoint() override;
    SimBusEndpoint(const SimBusEndpoint&) = delete;
    SimBusEndpoint& operator=(const SimBusEndpoint&) = delete;

    Status send(const CanFrame& f) override;
    Result<bool> receive(CanFrame& f) override;
    Result<bool> wait_readable(int64_t deadline_ns) override;
    Status set_filters(const CanFilter* filters, int n) override;
    Status set_error_mask(uint32_t classes) override;
    const BusErrorState& error_state() const override { return state_; }
    Clock& clock() override;
    const char* name() const override;

    bool is_open() const { return bus_ != nullptr; }
    int index() const { return index_; }
    void close();
    // Frames this endpoint lost because the ring lapped it.
    uint64_t overruns() const { return overruns_; }

private:
    friend class SimBus;
    bool accepts(const CanFrame& f) const;
    // The next frame at read_: 1 one for us (consumed only when `consume`), 0 none yet
    // (next_visible_ns set when one waits for its delivery time), -1 skipped one not for us, -2 lost.
    int peek(CanFrame& f, int64_t now, int64_t& next_visible_ns, bool consume);
    // Puts a frame on the wire from TX queue slot `slot` at time `at`.
    void transmit(const CanFrame& f, int64_t at, int slot);
    // Transmits the delayed frames whose time has come; returns the next release time (or INT64_MAX).
    int64_t release_delayed(int64_t now);

    SimBus* bus_ = nullptr;
    int index_ = -1;
    uint64_t read_ = 0;
    BusErrorState state_;
    CanFilter filters_[kMaxFilters];
    int n_filters_ = 1;  // default: one filter that passes everything (as a fresh CAN_RAW socket)
    uint32_t error_mask_ = 0;
    int64_t in_flight_[kTxQueueLength] = {};  // until when each TX queue slot is taken
    // Frames a fault rule delays wait here, in the sender's TX queue, so that they hold up nobody
    // else's frames (as a slow node on a real bus would).
    CanFrame delayed_[kTxQueueLength];
    int64_t delayed_until_[kTxQueueLength] = {};
    bool delayed_used_[kTxQueueLength] = {};
    uint64_t overruns_ = 0;
    uint64_t rng_ = 0;
};

class SimBus {
public:
    static constexpr int kMaxEndpoints = 16;
    static constexpr int kMaxFaults = 4;

    SimBus() = default;
    ~SimBus();
    SimBus(const SimBus&) = delete;
    SimBus& operator=(const SimBus&) = delete;

    // A bus in this process's memory, on `clock` (a SimClock or the monotonic clock). Not owned.
    Status create(Clock& clock, const SimBusConfig& config = {});
    // A bus in a shared file (created, or replaced): other processes attach() to the same path.
    Status create_shared(const char* path, const SimBusConfig& config = {});
    // Attaches to a bus another process created with create_shared.
    Status attach_shared(const char* path);
    // Removes the shared file (the mapping stays valid for processes that have it).
    static void unlink_shared(const char* path);

    // Claims an endpoint slot; `name` is what candump logs show as the interface.
    Status open_endpoint(SimBusEndpoint& ep, const char* name = "sim0");

    // --- Fault injection (any process attached to the bus may call these).
    // Transmission faults of one endpoint (replaces its rules; n = 0 clears them).
    Status set_link_faults(int endpoint, const LinkFault* rules, int n);
    // The endpoint's controller goes bus-off: an error frame (CAN_ERR_BUSOFF) reaches it, its sends
    // fail, and it receives nothing until restart.
    Status set_bus_off(int endpoint);
    // Controller restart after bus-off: an error frame with CAN_ERR_RESTARTED reaches it.
    Status restart(int endpoint);
    // Delivers an error frame to one endpoint (-1: all), e.g. error passive or ACK errors.
    Status inject_error_frame(int endpoint, const CanFrame& error_frame);
    // Changes the wire's bitrate (0: frames take no wire time) for every endpoint, from now on.
    Status set_bitrate(uint32_t bitrate);
    // Puts a raw frame on the wire as if sent by no endpoint: every endpoint sees it, even a frame
    // a real controller would have refused (used to test malformed traffic).
    Status inject_raw(const CanFrame& f);

    Clock& clock() { return *clock_; }
    bool is_open() const { return shared_ != nullptr; }
    // Frames published since creation.
    uint64_t frames_published() const;
    // Frames dropped / corrupted by fault rules, total.
    uint64_t frames_dropped() const;
    uint64_t frames_corrupted() const;

    struct Shared;  // the layout in (shared) memory, see sim_bus.cpp

private:
    friend class SimBusEndpoint;
    Status init_layout(const SimBusConfig& config);
    // Publishes a frame: visible at visible_ns, from `sender` (-1: nobody), to `target` (-1: all).
    void publish(const CanFrame& f, int64_t visible_ns, int sender, int target);
    void wake_readers();
    void wait_for_change(uint32_t seen, int64_t deadline_ns);
    int64_t wire_time_ns(const CanFrame& f) const;

    // Endpoints of this process on this bus: any of them, when used, sends the others' delayed
    // frames whose time has come (a controller transmits on its own; here somebody must call in).
    void release_local(int64_t now);
    SimBusEndpoint* local_[kMaxEndpoints] = {};

    Shared* shared_ = nullptr;
    size_t mapped_bytes_ = 0;
    bool owns_memory_ = false;  // in-process: free on destruction; shared: munmap
    Clock* clock_ = nullptr;
};

}  // namespace svla::hal::can
