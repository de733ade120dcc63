#include "hal/canopen/sdo_client.h"

namespace svla::hal::canopen {

using can::CanFrame;

Status SdoClient::abort_transfer(uint8_t node, uint16_t index, uint8_t sub, SdoAbort code) {
    last_abort_ = static_cast<uint32_t>(code);
    return bus_->send(encode_sdo(sdo_abort_message(node, index, sub, last_abort_), false));
}

Error SdoClient::protocol_error(const SdoMessage& req, const SdoMessage& resp, SdoAbort code, const char* what) {
    (void)abort_transfer(req.node, req.index, req.sub, code);  // best effort: the error below says it all
    return Error::make(ErrorCode::kCorrupt, "SDO 0x%04X:%02X with node %u: %s (response kind %d); aborted with 0x%08X (%s)",
                       req.index, req.sub, req.node, what, static_cast<int>(resp.kind), static_cast<uint32_t>(code),
                       sdo_abort_text(static_cast<uint32_t>(code)));
}

Result<SdoMessage> SdoClient::exchange(const SdoMessage& request, const char* what) {
    if (!bus_) return Error(ErrorCode::kState, "SDO client: not initialised");
    SVLA_TRY(bus_->send(encode_sdo(request, false)));
    int64_t deadline = bus_->clock().now_ns() + timeout_ns_;
    const uint32_t response_id = cob::kSdoTx + request.node;
    const bool may_repeat = request.kind == SdoKind::kInitiateUpload || request.kind == SdoKind::kInitiateDownload;
    int retries = may_repeat ? retries_ : 0;
    CanFrame f;
    for (;;) {
        Result<bool> got = bus_->receive(f);
        if (!got.ok()) return got.error();
        if (!*got) {
            if (bus_->clock().now_ns() >= deadline && retries > 0) {
                retries--;
                SVLA_TRY(bus_->send(encode_sdo(request, false)));
                deadline = bus_->clock().now_ns() + timeout_ns_;
                continue;
            }
            if (bus_->clock().now_ns() >= deadline) {
                (void)abort_transfer(request.node, request.index, request.sub, SdoAbort::kTimeout);
                return Error::make(ErrorCode::kTimeout, "SDO %s 0x%04X:%02X with node %u: no response within %lld ms "
                                   "(%d attempt%s; sent abort 0x%08X)", what, request.index, request.sub, request.node,
                                   static_cast<long long>(timeout_ns_ / 1'000'000), (may_repeat ? retries_ : 0) + 1,
                                   (may_repeat && retries_) ? "s" : "", static_cast<uint32_t>(SdoAbort::kTimeout));
            }
            Result<bool> ready = bus_->wait_readable(deadline);
            if (!ready.ok()) return ready.error();
            continue;
        }
        if (f.is_error() || f.is_extended() || f.ident() != response_id) {
            if (others_) others_->on_frame(f);
            continue;
        }
        Result<SdoMessage> m = decode_sdo(f, true);
        if (!m.ok()) {
            if (f.len != 8) {  // CANopenNode ignores SDO frames of the wrong length
                ignored_++;
                continue;
            }
            SdoMessage none;
            return protocol_error(request, none, SdoAbort::kCommand, m.message());
        }
        if (m->kind == SdoKind::kAbort) {
            last_abort_ = m->abort_code;
            return Error::make(ErrorCode::kDevice, "SDO %s 0x%04X:%02X: node %u aborted with 0x%08X (%s)", what,
                               request.index, request.sub, request.node, m->abort_code, sdo_abort_text(m->abort_code));
        }
        return m;
    }
}

Status SdoClient::download(uint8_t node, uint16_t index, uint8_t sub, const uint8_t* data, size_t n) {
    last_abort_ = 0;
    SdoMessage req = sdo_message(SdoKind::kInitiateDownload, node, index, sub);
    sdo_set_payload(req, data, n);
    SVLA_ASSIGN_OR_RETURN(SdoMessage resp, exchange(req, "download"));
    if (resp.kind != SdoKind::kInitiateDownload) return protocol_error(req, resp, SdoAbort::kCommand, "not a download response");
    if (resp.index != index || resp.sub != sub)
        return protocol_error(req, resp, SdoAbort::kParameterIncompatible, "response names another object");
    if (req.expedited) return {};

    // Segmented: 7 bytes per segment, the toggle bit alternating from 0.
    size_t done = 0;
    bool toggle = false;
    while (done < n || n == 0) {
        SdoMessage seg = sdo_message(SdoKind::kDownloadSegment, node, index, sub);
        seg.toggle = toggle;
        const size_t chunk = n - done > 7 ? 7 : n - done;
        seg.n = static_cast<uint8_t>(chunk);
        std::memcpy(seg.data, data + done, chunk);
        seg.last = done + chunk == n;
        SVLA_ASSIGN_OR_RETURN(SdoMessage ack, exchange(seg, "download segment"));
        if (ack.kind != SdoKind::kDownloadSegment)
            return protocol_error(seg, ack, SdoAbort::kCommand, "not a download segment response");
        if (ack.toggle != toggle) return protocol_error(seg, ack, SdoAbort::kToggleBit, "toggle bit not alternated");
        done += chunk;
        toggle = !toggle;
        if (seg.last) break;
    }
    return {};
}

Result<size_t> SdoClient::upload(uint8_t node, uint16_t index, uint8_t sub, uint8_t* buf, size_t cap) {
    last_abort_ = 0;
    const SdoMessage req = sdo_message(SdoKind::kInitiateUpload, node, index, sub);
    SVLA_ASSIGN_OR_RETURN(SdoMessage resp, exchange(req, "upload"));
    if (resp.kind != SdoKind::kInitiateUpload) return protocol_error(req, resp, SdoAbort::kCommand, "not an upload response");
    if (resp.index != index || resp.sub != sub)
        return protocol_error(req, resp, SdoAbort::kParameterIncompatible, "response names another object");
    if (resp.expedited) {
        if (resp.n > cap) {
            return Error::make(ErrorCode::kOutOfMemory, "SDO upload 0x%04X:%02X from node %u: %u bytes, buffer holds %zu",
                               index, sub, node, resp.n, cap);
        }
        std::memcpy(buf, resp.data, resp.n);
        return static_cast<size_t>(resp.n);
    }
    if (resp.size_indicated && resp.size > cap) {
        (void)abort_transfer(node, index, sub, SdoAbort::kOutOfMemory);
        return Error::make(ErrorCode::kOutOfMemory, "SDO upload 0x%04X:%02X from node %u: %u bytes, buffer holds %zu "
                           "(aborted)", index, sub, node, resp.size, cap);
    }
    size_t got = 0;
    bool toggle = false;
    for (;;) {
        SdoMessage seg = sdo_message(SdoKind::kUploadSegment, node, index, sub);
        seg.toggle = toggle;
        SVLA_ASSIGN_OR_RETURN(SdoMessage part, exchange(seg, "upload segment"));
        if (part.kind != SdoKind::kUploadSegment) return protocol_error(seg, part, SdoAbort::kCommand, "not an upload segment");
        if (part.toggle != toggle) return protocol_error(seg, part, SdoAbort::kToggleBit, "toggle bit not alternated");
        if (got + part.n > cap || (resp.size_indicated && got + part.n > resp.size))
            return protocol_error(seg, part, SdoAbort::kDataLong, "more data than announced or than the buffer holds");
        std::memcpy(buf + got, part.data, part.n);
        got += part.n;
        toggle = !toggle;
        if (part.last) break;
    }
    if (resp.size_indicated && got != resp.size) {
        SdoMessage none;
        return protocol_error(req, none, SdoAbort::kDataShort, "fewer bytes than announced");
    }
    return got;
}

}  // namespace svla::hal::canopen
