#include "hal/canopen/protocol.h"

namespace svla::hal::canopen {

namespace {
// A frame that may carry CANopen at all: classic, 11-bit, data (not remote, not error).
bool is_plain_sff(const CanFrame& f) { return !f.is_extended() && !f.is_remote() && !f.is_error() && !f.is_fd(); }

Error corrupt(const char* what, const CanFrame& f) {
    return Error::make(ErrorCode::kCorrupt, "%s (COB-ID 0x%03X, DLC %u)", what, f.ident(), f.len);
}
}  // namespace

int node_of(uint32_t ident, uint16_t base) {
    if (ident <= base || ident > static_cast<uint32_t>(base) + kMaxNodeId) return 0;
    return static_cast<int>(ident - base);
}

CanFrame encode_nmt(NmtCommand command, uint8_t node) {
    const uint8_t d[2] = {static_cast<uint8_t>(command), node};
    return CanFrame::make(cob::kNmt, d, 2);
}

Result<NmtMessage> decode_nmt(const CanFrame& f) {
    if (!is_plain_sff(f) || f.ident() != cob::kNmt) return corrupt("not an NMT frame", f);
    if (f.len != 2) return corrupt("NMT frame must have 2 bytes", f);
    switch (static_cast<NmtCommand>(f.data[0])) {
        case NmtCommand::kStart:
        case NmtCommand::kStop:
        case NmtCommand::kEnterPreOperational:
        case NmtCommand::kResetNode:
        case NmtCommand::kResetCommunication: break;
        default: return corrupt("unknown NMT command", f);
    }
    if (f.data[1] > kMaxNodeId) return corrupt("NMT node id above 127", f);
    return NmtMessage{static_cast<NmtCommand>(f.data[0]), f.data[1]};
}

CanFrame encode_sync(uint8_t counter) {
    CanFrame f = CanFrame::make(cob::kSync, &counter, counter ? 1 : 0);
    return f;
}

Result<uint8_t> decode_sync(const CanFrame& f) {
    if (!is_plain_sff(f) || f.ident() != cob::kSync) return corrupt("not a SYNC frame", f);
    if (f.len == 0) return uint8_t{0};
    if (f.len == 1 && f.data[0] >= 1 && f.data[0] <= 240) return f.data[0];
    return corrupt("SYNC must have no data or a counter 1..240", f);
}

CanFrame encode_heartbeat(uint8_t node, NmtState state) {
    const uint8_t d = static_cast<uint8_t>(state);
    return CanFrame::make(cob::kHeartbeat + node, &d, 1);
}

Result<Heartbeat> decode_heartbeat(const CanFrame& f) {
    const int node = node_of(f.ident(), cob::kHeartbeat);
    if (!is_plain_sff(f) || node == 0) return corrupt("not a heartbeat frame", f);
    if (f.len != 1) return corrupt("heartbeat must have 1 byte", f);
    // Bit 7 is the node guarding toggle bit, which a heartbeat never sets.
    switch (static_cast<NmtState>(f.data[0])) {
        case NmtState::kInitializing:
        case NmtState::kStopped:
        case NmtState::kOperational:
        case NmtState::kPreOperational: break;
        default: return corrupt("heartbeat carries no valid NMT state", f);
    }
    return Heartbeat{static_cast<uint8_t>(node), static_cast<NmtState>(f.data[0])};
}

CanFrame encode_emcy(const Emergency& e) {
    uint8_t d[8];
    put_u16(d, e.code);
    d[2] = e.error_register;
    for (int i = 0; i < 5; i++) d[3 + i] = e.manufacturer[i];
    return CanFrame::make(cob::kEmcy + e.node, d, 8);
}

Result<Emergency> decode_emcy(const CanFrame& f) {
    const int node = node_of(f.ident(), cob::kEmcy);
    if (!is_plain_sff(f) || node == 0) return corrupt("not an EMCY frame", f);
    if (f.len != 8) return corrupt("EMCY must have 8 bytes", f);
    Emergency e;
    e.node = static_cast<uint8_t>(node);
    e.code = get_u16(f.data);
    e.error_register = f.data[2];
    for (int i = 0; i < 5; i++) e.manufacturer[i] = f.data[3 + i];
    return e;
}

SdoMessage sdo_message(SdoKind kind, uint8_t node, uint16_t index, uint8_t sub) {
    SdoMessage m;
    m.kind = kind;
    m.node = node;
    m.index = index;
    m.sub = sub;
    return m;
}

SdoMessage sdo_abort_message(uint8_t node, uint16_t index, uint8_t sub, uint32_t code) {
    SdoMessage m = sdo_message(SdoKind::kAbort, node, index, sub);
    m.abort_code = code;
    return m;
}

void sdo_set_payload(SdoMessage& m, const uint8_t* data, size_t n) {
    if (n >= 1 && n <= 4) {
        m.expedited = true;
        m.n = static_cast<uint8_t>(n);
        for (size_t i = 0; i < n; i++) m.data[i] = data[i];
    } else {
        m.size_indicated = true;
        m.size = static_cast<uint32_t>(n);
    }
}

Result<SdoMessage> decode_sdo(const CanFrame& f, bool from_server) {
    const int node = node_of(f.ident(), from_server ? cob::kSdoTx : cob::kSdoRx);
    if (!is_plain_sff(f) || node == 0) return corrupt(from_server ? "not an SDO response" : "not an SDO request", f);
    if (f.len != 8) return corrupt("SDO frame must have 8 bytes", f);
    SdoMessage m;
    m.node = static_cast<uint8_t>(node);
    const uint8_t b0 = f.data[0];
    const uint8_t cs = b0 & sdo::kCsMask;
    auto initiate_fields = [&] {
        m.index = get_u16(f.data + 1);
        m.sub = f.data[3];
    };
    auto segment_fields = [&] {
        m.toggle = b0 & sdo::kToggle;
        m.last = b0 & sdo::kLastSegment;
        m.n = static_cast<uint8_t>(7 - ((b0 >> 1) & 7));
        for (int i = 0; i < m.n; i++) m.data[i] = f.data[1 + i];
    };
    auto expedited_or_size = [&] {
        m.expedited = b0 & sdo::kExpedited;
        m.size_indicated = b0 & sdo::kSizeIndicated;
        if (m.expedited) {
            m.n = static_cast<uint8_t>(m.size_indicated ? 4 - ((b0 >> 2) & 3) : 4);
            for (int i = 0; i < m.n; i++) m.data[i] = f.data[4 + i];
        } else if (m.size_indicated) {
            m.size = get_u32(f.data + 4);
        }
    };
    if (cs == sdo::kCsAbort) {
        m.kind = SdoKind::kAbort;
        initiate_fields();
        m.abort_code = get_u32(f.data + 4);
        return m;
    }
    if (cs == 0xA0 || cs == 0xC0) {
        return Error::make(ErrorCode::kUnsupported, "SDO block transfer (command 0x%02X, COB-ID 0x%03X) is not supported",
                           b0, f.ident());
    }
    if (from_server) {
        switch (cs) {
            case sdo::kScsUploadSegment: m.kind = SdoKind::kUploadSegment; segment_fields(); return m;
            case sdo::kScsDownloadSegment: m.kind = SdoKind::kDownloadSegment; m.toggle = b0 & sdo::kToggle; return m;
            case sdo::kScsUploadInitiate: m.kind = SdoKind::kInitiateUpload; initiate_fields(); expedited_or_size(); return m;
            case sdo::kScsDownloadInitiate: m.kind = SdoKind::kInitiateDownload; initiate_fields(); return m;
            default: break;
        }
    } else {
        switch (cs) {
            case sdo::kCcsDownloadSegment: m.kind = SdoKind::kDownloadSegment; segment_fields(); return m;
            case sdo::kCcsDownloadInitiate: m.kind = SdoKind::kInitiateDownload; initiate_fields(); expedited_or_size(); return m;
            case sdo::kCcsUploadInitiate: m.kind = SdoKind::kInitiateUpload; initiate_fields(); return m;
            case sdo::kCcsUploadSegment: m.kind = SdoKind::kUploadSegment; m.toggle = b0 & sdo::kToggle; return m;
            default: break;
        }
    }
    return corrupt("SDO command specifier not valid", f);
}

CanFrame encode_sdo(const SdoMessage& m, bool from_server) {
    uint8_t d[8] = {};
    auto put_initiate = [&] {
        put_u16(d + 1, m.index);
        d[3] = m.sub;
    };
    auto put_segment = [&](uint8_t cs) {
        const uint8_t n = m.n > 7 ? 7 : m.n;
        d[0] = static_cast<uint8_t>(cs | (m.toggle ? sdo::kToggle : 0) | ((7 - n) << 1) | (m.last ? sdo::kLastSegment : 0));
        for (int i = 0; i < n; i++) d[1 + i] = m.data[i];
    };
    auto put_expedited_or_size = [&](uint8_t cs) {
        if (m.expedited) {
            const uint8_t n = m.n < 1 ? 1 : (m.n > 4 ? 4 : m.n);
            d[0] = static_cast<uint8_t>(cs | ((4 - n) << 2) | sdo::kExpedited | sdo::kSizeIndicated);
            for (int i = 0; i < n; i++) d[4 + i] = m.data[i];
        } else {
            d[0] = static_cast<uint8_t>(cs | (m.size_indicated ? sdo::kSizeIndicated : 0));
            if (m.size_indicated) put_u32(d + 4, m.size);
        }
        put_initiate();
    };
    switch (m.kind) {
        case SdoKind::kAbort:
            d[0] = sdo::kCsAbort;
            put_initiate();
            put_u32(d + 4, m.abort_code);
            break;
        case SdoKind::kInitiateDownload:
            if (from_server) {
                d[0] = sdo::kScsDownloadInitiate;
                put_initiate();
            } else {
                put_expedited_or_size(sdo::kCcsDownloadInitiate);
            }
            break;
        case SdoKind::kInitiateUpload:
            if (from_server) {
                put_expedited_or_size(sdo::kScsUploadInitiate);
            } else {
                d[0] = sdo::kCcsUploadInitiate;
                put_initiate();
            }
            break;
        case SdoKind::kDownloadSegment:
            if (from_server) d[0] = static_cast<uint8_t>(sdo::kScsDownloadSegment | (m.toggle ? sdo::kToggle : 0));
            else put_segment(sdo::kCcsDownloadSegment);
            break;
        case SdoKind::kUploadSegment:
            if (from_server) put_segment(sdo::kScsUploadSegment);
            else d[0] = static_cast<uint8_t>(sdo::kCcsUploadSegment | (m.toggle ? sdo::kToggle : 0));
            break;
    }
    return CanFrame::make((from_server ? cob::kSdoTx : cob::kSdoRx) + m.node, d, 8);
}

}  // namespace svla::hal::canopen
