// svla HAL — a CANopen master for a handful of CiA 402 drives on one bus.
//
// Bring-up (blocking, at start-up): NMT reset node → boot-up of every node → per node over SDO:
// device type check, heartbeat producer time (0x1017), every RPDO/TPDO disabled, the configured
// ones mapped (COB-ID invalid → transmission type → count 0 → entries → count → COB-ID valid),
// then the node's own writes (mode of operation, 0x60C2, limits, …) → everything read back and
// compared → NMT start → every heartbeat says operational.
//
// The cycle (no allocation, nothing blocks except collect_feedback up to its deadline):
//   process_received()      frames that came in since the last cycle (late TPDOs, heartbeats, EMCY)
//   check_heartbeats(now)   consumer timeouts (0x1016 semantics, on the master side)
//   produce_heartbeat(now)  the master's own heartbeat, which each drive's 0x1016 watches
//   send_rpdos(); send_sync()
//   collect_feedback(deadline)   every configured TPDO of this SYNC, or the deadline
// The master only reports what it sees (NodeStatus); what to do about it is the arm's business.
#pragma once

#include <cstdint>

#include "hal/can/can_bus.h"
#include "hal/canopen/cia402.h"
#include "hal/canopen/pdo.h"
#include "hal/canopen/protocol.h"
#include "hal/canopen/sdo_client.h"

namespace svla::hal::canopen {

constexpr int kMaxNodes = 8;
constexpr int kMaxInitWrites = 24;

// One SDO write the master makes at bring-up (and reads back).
struct SdoInit {
    uint16_t index = 0;
    uint8_t sub = 0;
    uint8_t size = 0;  // 1, 2 or 4 bytes
    uint32_t value = 0;
};

struct NodeSetup {
    uint8_t id = 0;
    char name[16] = {};
    bool cia402 = true;                 // check device type 0x1000 for profile 402
    uint16_t heartbeat_producer_ms = 10;  // written to the node's 0x1017
    uint16_t heartbeat_consumer_ms = 35;  // the master declares the node lost after this (0: not watched)
    int n_rpdo = 0;
    int n_tpdo = 0;
    PdoConfig rpdo[kMaxPdos];
    PdoConfig tpdo[kMaxPdos];
    int n_init = 0;
    SdoInit init[kMaxInitWrites];
    bool add_init(uint16_t index, uint8_t sub, uint8_t size, uint32_t value) {
        if (n_init >= kMaxInitWrites) return false;
        init[n_init++] = {index, sub, size, value};
        return true;
    }
};

struct MasterConfig {
    int64_t sync_period_ns = 1'000'000;
    int64_t sdo_timeout_ns = 50'000'000;
    int64_t boot_timeout_ns = 2'000'000'000;
    int max_missed_feedback = 3;  // cycles in a row without a node's TPDOs → feedback_lost
    int sdo_retries = 1;          // initiate requests repeated once when unanswered
    // The master's own heartbeat (CiA 301 0x1017 on the master: producer time), sent from the
    // cycle (produce_heartbeat) once the nodes are started; each drive's 0x1016 consumes it.
    uint8_t node_id = 127;
    uint16_t heartbeat_producer_ms = 0;  // 0: the master sends no heartbeat
    int n_nodes = 0;
    NodeSetup nodes[kMaxNodes];
};

// What the master knows about one node. The *_lost / rebooted / left_operational flags latch
// until clear_errors().
struct NodeStatus {
    NmtState nmt = NmtState::kUnknown;
    bool booted = false;            // boot-up seen since the last NMT reset
    uint32_t boot_count = 0;        // boot-up messages seen in all
    int64_t last_heartbeat_ns = 0;  // master clock
    bool heartbeat_lost = false;
    bool rebooted = false;          // a boot-up message after start
    bool left_operational = false;  // a heartbeat with another state after start
    bool feedback_lost = false;     // TPDOs missing max_missed_feedback cycles in a row
    int missed_feedback = 0;
    uint64_t tpdo_sync[kMaxPdos] = {};  // SYNC count when each TPDO arrived last
    Emergency last_emcy;
    uint32_t emcy_count = 0;
    bool emcy_pending = false;      // an EMCY arrived that nobody has looked at (take_emcy())
    uint32_t malformed_frames = 0;  // frames from this node refused by a decoder
    DriveProcessData pd;            // RPDO values to send, TPDO values received
};

class Master final : public FrameHandler {
public:
    Master() = default;
    Master(const Master&) = delete;
    Master& operator=(const Master&) = delete;

    // Checks the configuration, sets the bus's receive filters (only COB-IDs of configured nodes)
    // and error mask. No frames are sent.
    Status init(can::CanBus& bus, const MasterConfig& config);

    // The whole bring-up described above.
    Status bring_up();
    Status reset_and_wait_boot();
    Status configure_node(int i);
    Status verify_node(int i);
    Status start_nodes();

    // --- The cycle.
    void process_received();
    // Marks nodes whose heartbeat is overdue; returns how many were newly lost.
    int check_heartbeats(int64_t now_ns);
    Status send_rpdos();
    Status send_sync();
    // The master's heartbeat (0x700 + node_id, NMT state operational) when its producer time is due.
    Status produce_heartbeat(int64_t now_ns);
    uint64_t heartbeats_sent() const { return heartbeats_sent_; }
    // Waits until every watched node's TPDOs of the current SYNC are in, or deadline_ns; then
    // updates the missed-feedback counts. Returns how many nodes were incomplete.
    Result<int> collect_feedback(int64_t deadline_ns);
    bool feedback_complete(int i) const;

    // Sends NMT to one node (0 = all).
    Status send_nmt(NmtCommand command, uint8_t node);
    // Clears the latched flags of every node (after the cause is gone).
    void clear_errors();
    // Starts/stops heartbeat and feedback monitoring (on after start_nodes()).
    void set_monitoring(bool on);

    int node_count() const { return config_.n_nodes; }
    const NodeSetup& setup(int i) const { return config_.nodes[i]; }
    NodeStatus& node(int i) { return nodes_[i]; }
    const NodeStatus& node(int i) const { return nodes_[i]; }
    int index_of_node(int node_id) const;
    const MasterConfig& config() const { return config_; }
    can::CanBus& bus() { return *bus_; }
    SdoClient& sdo() { return sdo_; }
    uint64_t sync_count() const { return sync_count_; }
    int64_t last_sync_ns() const { return last_sync_ns_; }
    bool bus_off() const { return bus_ && bus_->error_state().state == can::BusState::kBusOff; }
    uint32_t unexpected_frames() const { return unexpected_; }
    bool monitoring() const { return monitoring_; }

    // FrameHandler: every received frame goes through here.
    void on_frame(const can::CanFrame& f) override;

private:
    Status configure_pdo(int i, bool tpdo, const PdoConfig& pdo);
    Status disable_pdo(int i, bool tpdo, int number);
    Status verify_pdo(int i, bool tpdo, const PdoConfig& pdo);
    Status wait_until(int64_t deadline_ns, bool (Master::*done)() const);
    bool all_booted() const;
    bool all_operational() const;
    Error node_error(int i, const Error& e) const;

    can::CanBus* bus_ = nullptr;
    MasterConfig config_;
    NodeStatus nodes_[kMaxNodes];
    int index_by_id_[kMaxNodeId + 1];
    SdoClient sdo_;
    uint64_t sync_count_ = 0;
    int64_t last_sync_ns_ = 0;
    bool monitoring_ = false;
    uint32_t unexpected_ = 0;
    int64_t next_heartbeat_ns_ = 0;
    uint64_t heartbeats_sent_ = 0;
};

}  // namespace svla::hal::canopen
