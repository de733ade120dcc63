#include "hal/canopen/master.h"

#include <cstring>

namespace svla::hal::canopen {

using can::CanFrame;

Error Master::node_error(int i, const Error& e) const {
    return e.with_context("%s (node %u)", config_.nodes[i].name, config_.nodes[i].id);
}

int Master::index_of_node(int node_id) const {
    if (node_id < 1 || node_id > kMaxNodeId) return -1;
    return index_by_id_[node_id];
}

Status Master::init(can::CanBus& bus, const MasterConfig& config) {
    if (config.n_nodes < 1 || config.n_nodes > kMaxNodes)
        return Error::make(ErrorCode::kInvalidArgument, "CANopen master: %d nodes (1..%d)", config.n_nodes, kMaxNodes);
    if (config.sync_period_ns < 100'000 || config.sync_period_ns > 1'000'000'000)
        return Error::make(ErrorCode::kInvalidArgument, "CANopen master: SYNC period %lld us (100 us .. 1 s)",
                           static_cast<long long>(config.sync_period_ns / 1000));
    for (int& v : index_by_id_) v = -1;
    for (int i = 0; i < config.n_nodes; i++) {
        const NodeSetup& n = config.nodes[i];
        if (n.id < 1 || n.id > kMaxNodeId)
            return Error::make(ErrorCode::kInvalidArgument, "CANopen master: %s has node id %u (1..127)", n.name, n.id);
        if (index_by_id_[n.id] >= 0)
            return Error::make(ErrorCode::kInvalidArgument, "CANopen master: node id %u is used twice (%s and %s)", n.id,
                               config.nodes[index_by_id_[n.id]].name, n.name);
        index_by_id_[n.id] = i;
        for (int k = 0; k < n.n_rpdo + n.n_tpdo; k++) {
            const bool tpdo = k >= n.n_rpdo;
            const PdoConfig& p = tpdo ? n.tpdo[k - n.n_rpdo] : n.rpdo[k];
            if (p.number < 1 || p.number > kMaxPdos)
                return Error::make(ErrorCode::kInvalidArgument, "CANopen master: %s %cPDO number %u (1..4)", n.name,
                                   tpdo ? 'T' : 'R', p.number);
            Status s = validate_master_mapping(p.mapping, !tpdo);
            if (!s.ok()) return s.error().with_context("%s %cPDO%u", n.name, tpdo ? 'T' : 'R', p.number);
        }
    }
    if (config.heartbeat_producer_ms && (config.node_id < 1 || config.node_id > kMaxNodeId || index_by_id_[config.node_id] >= 0))
        return Error::make(ErrorCode::kInvalidArgument, "CANopen master: its own node id %u must be 1..127 and no node's",
                           config.node_id);
    bus_ = &bus;
    config_ = config;
    next_heartbeat_ns_ = 0;
    heartbeats_sent_ = 0;
    for (auto& n : nodes_) n = NodeStatus{};
    sdo_.init(bus, this, config.sdo_timeout_ns);
    sdo_.set_retries(config.sdo_retries);
    sync_count_ = 0;
    monitoring_ = false;
    unexpected_ = 0;

    // One filter per node id (any function code, 11-bit data frames only): frames of other nodes
    // never reach us, frames of our nodes with unexpected function codes are seen and counted.
    can::CanFilter filters[kMaxNodes];
    for (int i = 0; i < config.n_nodes; i++)
        filters[i] = {config.nodes[i].id, 0x7Fu | CanFrame::kEffFlag | CanFrame::kRtrFlag};
    SVLA_TRY(bus.set_filters(filters, config.n_nodes));
    SVLA_TRY(bus.set_error_mask(can::err::kDefaultMask));
    return {};
}

// ---------------------------------------------------------------------------------------------
// Receiving

void Master::on_frame(const CanFrame& f) {
    if (f.is_error()) return;  // folded into the bus's error state by the bus itself
    if (f.is_extended() || f.is_remote() || f.is_fd()) {
        unexpected_++;
        return;
    }
    const uint32_t id = f.ident();
    const uint16_t function = static_cast<uint16_t>(id & 0x780);
    const int node_id = static_cast<int>(id & 0x7F);
    const int i = index_of_node(node_id);
    if (i < 0) {
        unexpected_++;
        return;
    }
    NodeStatus& st = nodes_[i];
    const NodeSetup& setup = config_.nodes[i];
    switch (function) {
        case cob::kHeartbeat: {
            Result<Heartbeat> hb = decode_heartbeat(f);
            if (!hb.ok()) {
                st.malformed_frames++;
                return;
            }
            if (hb->state == NmtState::kInitializing) {
                st.booted = true;
                st.boot_count++;
                if (monitoring_) st.rebooted = true;  // a node that resets itself has lost its setup
            } else if (monitoring_ && hb->state != NmtState::kOperational) {
                st.left_operational = true;
            }
            st.nmt = hb->state;
            st.last_heartbeat_ns = bus_->clock().now_ns();
            return;
        }
        case cob::kEmcy: {  // 0x080 + node
            Result<Emergency> e = decode_emcy(f);
            if (!e.ok()) {
                st.malformed_frames++;
                return;
            }
            st.last_emcy = *e;
            st.emcy_count++;
            st.emcy_pending = true;
            return;
        }
        case 0x180: case 0x280: case 0x380: case 0x480: {
            const int number = (function - 0x180) / 0x100 + 1;
            for (int k = 0; k < setup.n_tpdo; k++) {
                if (setup.tpdo[k].number != number) continue;
                if (!unpack_tpdo(setup.tpdo[k].mapping, f, st.pd).ok()) {
                    st.malformed_frames++;
                    return;
                }
                st.tpdo_sync[k] = sync_count_;
                return;
            }
            unexpected_++;  // a TPDO we did not configure
            return;
        }
        default:
            // SDO responses outside a transfer, RPDOs or SDO requests from another master, …
            unexpected_++;
            return;
    }
}

void Master::process_received() {
    CanFrame f;
    for (int n = 0; n < 4096; n++) {  // bounded: a babbling bus cannot hold the cycle forever
        Result<bool> got = bus_->receive(f);
        if (!got.ok() || !*got) return;
        on_frame(f);
    }
}

int Master::check_heartbeats(int64_t now) {
    if (!monitoring_) return 0;
    int newly = 0;
    for (int i = 0; i < config_.n_nodes; i++) {
        const uint16_t t = config_.nodes[i].heartbeat_consumer_ms;
        if (t == 0 || nodes_[i].heartbeat_lost) continue;
        if (now - nodes_[i].last_heartbeat_ns > static_cast<int64_t>(t) * 1'000'000) {
            nodes_[i].heartbeat_lost = true;
            newly++;
        }
    }
    return newly;
}

bool Master::feedback_complete(int i) const {
    const NodeSetup& s = config_.nodes[i];
    for (int k = 0; k < s.n_tpdo; k++)
        if (nodes_[i].tpdo_sync[k] != sync_count_) return false;
    return true;
}

Result<int> Master::collect_feedback(int64_t deadline_ns) {
    auto incomplete = [&] {
        int n = 0;
        for (int i = 0; i < config_.n_nodes; i++)
            if (!nodes_[i].heartbeat_lost && !nodes_[i].feedback_lost && !feedback_complete(i)) n++;
        return n;
    };
    for (;;) {
        process_received();
        if (incomplete() == 0) break;
        Result<bool> ready = bus_->wait_readable(deadline_ns);
        if (!ready.ok()) return ready.error();
        if (!*ready) {
            process_received();
            break;
        }
    }
    int missing = 0;
    for (int i = 0; i < config_.n_nodes; i++) {
        NodeStatus& st = nodes_[i];
        if (feedback_complete(i)) {
            st.missed_feedback = 0;
            continue;
        }
        missing++;
        if (monitoring_ && ++st.missed_feedback >= config_.max_missed_feedback) st.feedback_lost = true;
    }
    return missing;
}

// ---------------------------------------------------------------------------------------------
// Sending

Status Master::send_nmt(NmtCommand command, uint8_t node) {
    if (bus_off()) return Error(ErrorCode::kDevice, "CANopen master: bus-off, NMT not sent");
    return bus_->send(encode_nmt(command, node));
}

Status Master::send_rpdos() {
    if (bus_off()) return Error(ErrorCode::kDevice, "CANopen master: bus-off, RPDOs not sent");
    for (int i = 0; i < config_.n_nodes; i++) {
        const NodeSetup& s = config_.nodes[i];
        for (int k = 0; k < s.n_rpdo; k++) {
            uint8_t d[8];
            const uint8_t n = pack_rpdo(s.rpdo[k].mapping, nodes_[i].pd, d);
            Status st = bus_->send(CanFrame::make(cob::rpdo(s.rpdo[k].number, s.id), d, n));
            if (!st.ok()) return node_error(i, st.error());
        }
    }
    return {};
}

Status Master::send_sync() {
    if (bus_off()) return Error(ErrorCode::kDevice, "CANopen master: bus-off, SYNC not sent");
    sync_count_++;
    last_sync_ns_ = bus_->clock().now_ns();
    return bus_->send(encode_sync());
}

Status Master::produce_heartbeat(int64_t now) {
    if (config_.heartbeat_producer_ms == 0 || !monitoring_ || now < next_heartbeat_ns_) return {};
    if (bus_off()) return Error(ErrorCode::kDevice, "CANopen master: bus-off, heartbeat not sent");
    const int64_t p = static_cast<int64_t>(config_.heartbeat_producer_ms) * 1'000'000;
    next_heartbeat_ns_ = next_heartbeat_ns_ + p > now ? next_heartbeat_ns_ + p : now + p;
    heartbeats_sent_++;
    return bus_->send(encode_heartbeat(config_.node_id, NmtState::kOperational));
}

void Master::clear_errors() {
    for (auto& n : nodes_) {
        n.heartbeat_lost = n.rebooted = n.left_operational = n.feedback_lost = false;
        n.missed_feedback = 0;
        n.emcy_pending = false;
        n.last_heartbeat_ns = bus_ ? bus_->clock().now_ns() : 0;
    }
}

void Master::set_monitoring(bool on) {
    if (on && !monitoring_) {
        const int64_t now = bus_->clock().now_ns();
        for (auto& n : nodes_) n.last_heartbeat_ns = now;
    }
    monitoring_ = on;
}

// ---------------------------------------------------------------------------------------------
// Bring-up

Status Master::wait_until(int64_t deadline_ns, bool (Master::*done)() const) {
    for (;;) {
        process_received();
        if ((this->*done)()) return {};
        Result<bool> ready = bus_->wait_readable(deadline_ns);
        if (!ready.ok()) return ready.error();
        if (!*ready && bus_->clock().now_ns() >= deadline_ns) {
            process_received();
            if ((this->*done)()) return {};
            return Error(ErrorCode::kTimeout, "timeout");
        }
    }
}

bool Master::all_booted() const {
    for (int i = 0; i < config_.n_nodes; i++)
        if (!nodes_[i].booted) return false;
    return true;
}

bool Master::all_operational() const {
    for (int i = 0; i < config_.n_nodes; i++)
        if (nodes_[i].nmt != NmtState::kOperational) return false;
    return true;
}

Status Master::reset_and_wait_boot() {
    monitoring_ = false;
    process_received();  // boot-ups from before the reset do not count
    for (auto& n : nodes_) {
        n.booted = false;
        n.nmt = NmtState::kUnknown;
    }
    SVLA_TRY(send_nmt(NmtCommand::kResetNode, 0));
    Status s = wait_until(bus_->clock().now_ns() + config_.boot_timeout_ns, &Master::all_booted);
    if (s.ok()) return {};
    char missing[160] = {};
    size_t used = 0;
    for (int i = 0; i < config_.n_nodes; i++) {
        if (nodes_[i].booted) continue;
        int n = std::snprintf(missing + used, sizeof missing - used, "%s%s (node %u)", used ? ", " : "",
                              config_.nodes[i].name, config_.nodes[i].id);
        if (n < 0 || static_cast<size_t>(n) >= sizeof missing - used) break;
        used += static_cast<size_t>(n);
    }
    return Error::make(ErrorCode::kTimeout, "bring-up: no boot-up message within %lld ms after NMT reset node from: %s",
                       static_cast<long long>(config_.boot_timeout_ns / 1'000'000), missing);
}

Status Master::disable_pdo(int i, bool tpdo, int number) {
    const NodeSetup& s = config_.nodes[i];
    const uint16_t comm = static_cast<uint16_t>((tpdo ? od::kTpdoCommunication : od::kRpdoCommunication) + number - 1);
    const uint32_t cob_id = tpdo ? cob::tpdo(number, s.id) : cob::rpdo(number, s.id);
    return sdo_.write<uint32_t>(s.id, comm, 1, cob_id | kPdoCobIdInvalid);
}

Status Master::configure_pdo(int i, bool tpdo, const PdoConfig& p) {
    const NodeSetup& s = config_.nodes[i];
    const uint16_t comm = static_cast<uint16_t>((tpdo ? od::kTpdoCommunication : od::kRpdoCommunication) + p.number - 1);
    const uint16_t map = static_cast<uint16_t>((tpdo ? od::kTpdoMapping : od::kRpdoMapping) + p.number - 1);
    const uint32_t cob_id = tpdo ? cob::tpdo(p.number, s.id) : cob::rpdo(p.number, s.id);
    // CiA 301: a mapping may only change while the PDO is invalid and its count is 0.
    SVLA_TRY(sdo_.write<uint32_t>(s.id, comm, 1, cob_id | kPdoCobIdInvalid));
    SVLA_TRY(sdo_.write<uint8_t>(s.id, comm, 2, p.transmission_type));
    SVLA_TRY(sdo_.write<uint8_t>(s.id, map, 0, 0));
    for (int k = 0; k < p.mapping.count; k++)
        SVLA_TRY(sdo_.write<uint32_t>(s.id, map, static_cast<uint8_t>(k + 1), p.mapping.entries[k].raw()));
    SVLA_TRY(sdo_.write<uint8_t>(s.id, map, 0, static_cast<uint8_t>(p.mapping.count)));
    SVLA_TRY(sdo_.write<uint32_t>(s.id, comm, 1, cob_id));
    return {};
}

Status Master::configure_node(int i) {
    const NodeSetup& s = config_.nodes[i];
    Status st = [&]() -> Status {
        SVLA_ASSIGN_OR_RETURN(uint32_t device_type, sdo_.read<uint32_t>(s.id, od::kDeviceType, 0));
        if (s.cia402 && (device_type & 0xFFFF) != 402)
            return Error::make(ErrorCode::kUnsupported, "device type 0x%08X is not a CiA 402 drive (profile %u)",
                               device_type, device_type & 0xFFFF);
        SVLA_TRY(sdo_.write<uint16_t>(s.id, od::kProducerHeartbeatTime, 0, s.heartbeat_producer_ms));
        // Every PDO off first: a drive may come with default PDOs we do not want on the bus.
        for (int n = 1; n <= kMaxPdos; n++) {
            SVLA_TRY(disable_pdo(i, false, n));
            SVLA_TRY(disable_pdo(i, true, n));
        }
        for (int k = 0; k < s.n_rpdo; k++) SVLA_TRY(configure_pdo(i, false, s.rpdo[k]));
        for (int k = 0; k < s.n_tpdo; k++) SVLA_TRY(configure_pdo(i, true, s.tpdo[k]));
        for (int k = 0; k < s.n_init; k++) {
            const SdoInit& w = s.init[k];
            uint8_t b[4];
            put_u32(b, w.value);
            Status ws = sdo_.download(s.id, w.index, w.sub, b, w.size);
            if (!ws.ok()) return ws;
        }
        return {};
    }();
    if (!st.ok()) return node_error(i, st.error().with_context("configuring"));
    return {};
}

Status Master::verify_pdo(int i, bool tpdo, const PdoConfig& p) {
    const NodeSetup& s = config_.nodes[i];
    const uint16_t comm = static_cast<uint16_t>((tpdo ? od::kTpdoCommunication : od::kRpdoCommunication) + p.number - 1);
    const uint16_t map = static_cast<uint16_t>((tpdo ? od::kTpdoMapping : od::kRpdoMapping) + p.number - 1);
    const uint32_t cob_id = tpdo ? cob::tpdo(p.number, s.id) : cob::rpdo(p.number, s.id);
    const char kind = tpdo ? 'T' : 'R';
    SVLA_ASSIGN_OR_RETURN(uint32_t got_cob, sdo_.read<uint32_t>(s.id, comm, 1));
    if ((got_cob & (kPdoCobIdInvalid | 0x7FF)) != cob_id)
        return Error::make(ErrorCode::kDevice, "%cPDO%u COB-ID reads 0x%08X, configured 0x%08X", kind, p.number, got_cob, cob_id);
    SVLA_ASSIGN_OR_RETURN(uint8_t got_type, sdo_.read<uint8_t>(s.id, comm, 2));
    if (got_type != p.transmission_type)
        return Error::make(ErrorCode::kDevice, "%cPDO%u transmission type reads %u, configured %u", kind, p.number, got_type,
                           p.transmission_type);
    SVLA_ASSIGN_OR_RETURN(uint8_t got_count, sdo_.read<uint8_t>(s.id, map, 0));
    if (got_count != p.mapping.count)
        return Error::make(ErrorCode::kDevice, "%cPDO%u maps %u objects, configured %d", kind, p.number, got_count,
                           p.mapping.count);
    for (int k = 0; k < p.mapping.count; k++) {
        SVLA_ASSIGN_OR_RETURN(uint32_t got, sdo_.read<uint32_t>(s.id, map, static_cast<uint8_t>(k + 1)));
        if (got != p.mapping.entries[k].raw())
            return Error::make(ErrorCode::kDevice, "%cPDO%u mapping entry %d reads 0x%08X, configured 0x%08X", kind,
                               p.number, k + 1, got, p.mapping.entries[k].raw());
    }
    return {};
}

Status Master::verify_node(int i) {
    const NodeSetup& s = config_.nodes[i];
    Status st = [&]() -> Status {
        SVLA_ASSIGN_OR_RETURN(uint16_t hb, sdo_.read<uint16_t>(s.id, od::kProducerHeartbeatTime, 0));
        if (hb != s.heartbeat_producer_ms)
            return Error::make(ErrorCode::kDevice, "producer heartbeat time reads %u ms, configured %u", hb,
                               s.heartbeat_producer_ms);
        for (int k = 0; k < s.n_rpdo; k++) SVLA_TRY(verify_pdo(i, false, s.rpdo[k]));
        for (int k = 0; k < s.n_tpdo; k++) SVLA_TRY(verify_pdo(i, true, s.tpdo[k]));
        for (int k = 0; k < s.n_init; k++) {
            const SdoInit& w = s.init[k];
            uint8_t b[8] = {};
            SVLA_ASSIGN_OR_RETURN(size_t n, sdo_.upload(s.id, w.index, w.sub, b, sizeof b));
            const uint32_t got = get_u32(b);
            const uint32_t mask = w.size >= 4 ? 0xFFFFFFFFu : (1u << (8 * w.size)) - 1;
            if (n != w.size || (got & mask) != (w.value & mask))
                return Error::make(ErrorCode::kDevice, "0x%04X:%02X reads 0x%X (%zu bytes), configured 0x%X (%u bytes)",
                                   w.index, w.sub, got & mask, n, w.value & mask, w.size);
        }
        return {};
    }();
    if (!st.ok()) return node_error(i, st.error().with_context("verifying by SDO read-back"));
    return {};
}

Status Master::start_nodes() {
    SVLA_TRY(send_nmt(NmtCommand::kStart, 0));
    Status s = wait_until(bus_->clock().now_ns() + config_.boot_timeout_ns, &Master::all_operational);
    if (!s.ok()) {
        for (int i = 0; i < config_.n_nodes; i++)
            if (nodes_[i].nmt != NmtState::kOperational)
                return Error::make(ErrorCode::kTimeout, "bring-up: %s (node %u) not operational after NMT start (heartbeat "
                                   "says %s)", config_.nodes[i].name, config_.nodes[i].id, nmt_state_name(nodes_[i].nmt));
    }
    set_monitoring(true);
    return {};
}

Status Master::bring_up() {
    SVLA_TRY(reset_and_wait_boot());
    for (int i = 0; i < config_.n_nodes; i++) {
        // A boot-up that was already on its way when the reset went out looks like the answer to
        // it; the node then reboots under our first SDO requests and forgets what they wrote. If
        // a node boots again while it is being configured, configure it again (once).
        for (int attempt = 0;; attempt++) {
            const uint32_t boots = nodes_[i].boot_count;
            SVLA_TRY(configure_node(i));
            SVLA_TRY(verify_node(i));
            process_received();
            if (nodes_[i].boot_count == boots) break;
            if (attempt == 1)
                return Error::make(ErrorCode::kDevice, "bring-up: %s (node %u) keeps rebooting while it is configured",
                                   config_.nodes[i].name, config_.nodes[i].id);
        }
    }
    return start_nodes();
}

}  // namespace svla::hal::canopen
