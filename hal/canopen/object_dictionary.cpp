#include "hal/canopen/object_dictionary.h"

#include <cstring>

#include "hal/canopen/protocol.h"

namespace svla::hal::canopen {

using can::CanFrame;

size_t od_type_size(OdType t) {
    switch (t) {
        case OdType::kU8: case OdType::kI8: return 1;
        case OdType::kU16: case OdType::kI16: return 2;
        case OdType::kU32: case OdType::kI32: return 4;
        case OdType::kString: return 0;
    }
    return 0;
}

bool ObjectDictionary::add(uint16_t index, uint8_t sub, OdType type, uint8_t acc, void* value) {
    if (count_ >= kMaxEntries || type == OdType::kString) return false;
    entries_[count_++] = OdEntry{index, sub, type, acc, value, 0, nullptr};
    return true;
}

bool ObjectDictionary::add_string(uint16_t index, uint8_t sub, uint8_t acc, char* buffer, uint16_t capacity,
                                  uint16_t* length) {
    if (count_ >= kMaxEntries) return false;
    entries_[count_++] = OdEntry{index, sub, OdType::kString, acc, buffer, capacity, length};
    return true;
}

const OdEntry* ObjectDictionary::find(uint16_t index, uint8_t sub) const {
    for (int i = 0; i < count_; i++)
        if (entries_[i].index == index && entries_[i].sub == sub) return &entries_[i];
    return nullptr;
}

bool ObjectDictionary::has_index(uint16_t index) const {
    for (int i = 0; i < count_; i++)
        if (entries_[i].index == index) return true;
    return false;
}

uint64_t ObjectDictionary::get(const OdEntry& e) const {
    switch (od_type_size(e.type)) {
        case 1: { uint8_t v; std::memcpy(&v, e.value, 1); return v; }
        case 2: { uint16_t v; std::memcpy(&v, e.value, 2); return v; }
        case 4: { uint32_t v; std::memcpy(&v, e.value, 4); return v; }
        default: return 0;
    }
}

void ObjectDictionary::set(const OdEntry& e, uint64_t raw) const {
    switch (od_type_size(e.type)) {
        case 1: { uint8_t v = static_cast<uint8_t>(raw); std::memcpy(e.value, &v, 1); break; }
        case 2: { uint16_t v = static_cast<uint16_t>(raw); std::memcpy(e.value, &v, 2); break; }
        case 4: { uint32_t v = static_cast<uint32_t>(raw); std::memcpy(e.value, &v, 4); break; }
        default: break;
    }
}

uint32_t ObjectDictionary::locate(uint16_t index, uint8_t sub, const OdEntry*& e) const {
    e = find(index, sub);
    if (e) return 0;
    return static_cast<uint32_t>(has_index(index) ? SdoAbort::kSubUnknown : SdoAbort::kNotExist);
}

uint32_t ObjectDictionary::read(uint16_t index, uint8_t sub, uint8_t* out, size_t cap, size_t& n) const {
    const OdEntry* e;
    if (uint32_t a = locate(index, sub, e)) return a;
    if (!(e->access & access::kRead)) return static_cast<uint32_t>(SdoAbort::kWriteOnly);
    if (e->type == OdType::kString) {
        n = *e->length;
        if (n > cap) return static_cast<uint32_t>(SdoAbort::kOutOfMemory);
        std::memcpy(out, e->value, n);
        return 0;
    }
    n = od_type_size(e->type);
    if (n > cap) return static_cast<uint32_t>(SdoAbort::kOutOfMemory);
    const uint64_t v = get(*e);
    for (size_t i = 0; i < n; i++) out[i] = static_cast<uint8_t>(v >> (8 * i));
    return 0;
}

uint32_t ObjectDictionary::write(uint16_t index, uint8_t sub, const uint8_t* data, size_t n) {
    const OdEntry* e;
    if (uint32_t a = locate(index, sub, e)) return a;
    if (!(e->access & access::kWrite)) return static_cast<uint32_t>(SdoAbort::kReadOnly);
    if (e->type == OdType::kString) {
        if (n > e->capacity) return static_cast<uint32_t>(SdoAbort::kDataLong);
        if (hook_) {
            if (uint32_t a = hook_->before_write(*e, n)) return a;
        }
        std::memcpy(e->value, data, n);
        *e->length = static_cast<uint16_t>(n);
        if (hook_) hook_->after_write(*e);
        return 0;
    }
    const size_t size = od_type_size(e->type);
    if (n > size) return static_cast<uint32_t>(SdoAbort::kDataLong);
    if (n < size) return static_cast<uint32_t>(SdoAbort::kDataShort);
    uint64_t v = 0;
    for (size_t i = 0; i < n; i++) v |= static_cast<uint64_t>(data[i]) << (8 * i);
    if (hook_) {
        if (uint32_t a = hook_->before_write(*e, v)) return a;
    }
    set(*e, v);
    if (hook_) hook_->after_write(*e);
    return 0;
}

uint32_t ObjectDictionary::write_from_pdo(const OdEntry& e, uint64_t raw) {
    if (!(e.access & access::kMappable)) return static_cast<uint32_t>(SdoAbort::kNoMap);
    if (hook_) {
        if (uint32_t a = hook_->before_write(e, raw)) return a;
    }
    set(e, raw);
    if (hook_) hook_->after_write(e);
    return 0;
}

// ---------------------------------------------------------------------------------------------

bool SdoServer::abort(uint16_t index, uint8_t sub, uint32_t code, CanFrame& response) {
    state_ = State::kIdle;
    response = encode_sdo(sdo_abort_message(node_, index, sub, code), true);
    return true;
}

bool SdoServer::handle(const CanFrame& request, CanFrame& response) {
    if (!od_) return false;
    Result<SdoMessage> decoded = decode_sdo(request, false);
    if (!decoded.ok()) {
        if (request.len != 8) return false;  // not an SDO frame at all: no answer
        return abort(get_u16(request.data + 1), request.data[3], static_cast<uint32_t>(SdoAbort::kCommand), response);
    }
    const SdoMessage& q = *decoded;
    if (q.node != node_) return false;
    SdoMessage r;
    r.node = node_;
    switch (q.kind) {
        case SdoKind::kAbort:
            state_ = State::kIdle;
            return false;

        case SdoKind::kInitiateDownload: {
            state_ = State::kIdle;
            if (q.expedited) {
                if (uint32_t a = od_->write(q.index, q.sub, q.data, q.n)) return abort(q.index, q.sub, a, response);
            } else {
                const OdEntry* e = od_->find(q.index, q.sub);
                if (!e) {
                    const uint32_t a = static_cast<uint32_t>(od_->has_index(q.index) ? SdoAbort::kSubUnknown : SdoAbort::kNotExist);
                    return abort(q.index, q.sub, a, response);
                }
                if (!(e->access & access::kWrite)) return abort(q.index, q.sub, static_cast<uint32_t>(SdoAbort::kReadOnly), response);
                if (q.size_indicated && q.size > kBufferBytes)
                    return abort(q.index, q.sub, static_cast<uint32_t>(SdoAbort::kOutOfMemory), response);
                state_ = State::kDownloading;
                index_ = q.index;
                sub_ = q.sub;
                toggle_ = false;
                size_known_ = q.size_indicated;
                size_ = q.size;
                done_ = 0;
            }
            r.kind = SdoKind::kInitiateDownload;
            r.index = q.index;
            r.sub = q.sub;
            response = encode_sdo(r, true);
            return true;
        }

        case SdoKind::kDownloadSegment: {
            if (state_ != State::kDownloading) return abort(index_, sub_, static_cast<uint32_t>(SdoAbort::kCommand), response);
            if (q.toggle != toggle_) return abort(index_, sub_, static_cast<uint32_t>(SdoAbort::kToggleBit), response);
            if (done_ + q.n > kBufferBytes || (size_known_ && done_ + q.n > size_))
                return abort(index_, sub_, static_cast<uint32_t>(SdoAbort::kDataLong), response);
            std::memcpy(buffer_ + done_, q.data, q.n);
            done_ += q.n;
            r.kind = SdoKind::kDownloadSegment;
            r.toggle = toggle_;
            toggle_ = !toggle_;
            if (q.last) {
                if (size_known_ && done_ != size_) return abort(index_, sub_, static_cast<uint32_t>(SdoAbort::kDataShort), response);
                state_ = State::kIdle;
                if (uint32_t a = od_->write(index_, sub_, buffer_, done_)) return abort(index_, sub_, a, response);
            }
            response = encode_sdo(r, true);
            return true;
        }

        case SdoKind::kInitiateUpload: {
            state_ = State::kIdle;
            size_t n = 0;
            if (uint32_t a = od_->read(q.index, q.sub, buffer_, sizeof buffer_, n)) return abort(q.index, q.sub, a, response);
            r = sdo_message(SdoKind::kInitiateUpload, node_, q.index, q.sub);
            sdo_set_payload(r, buffer_, n);
            if (!r.expedited) {
                state_ = State::kUploading;
                index_ = q.index;
                sub_ = q.sub;
                toggle_ = false;
                size_ = n;
                done_ = 0;
            }
            response = encode_sdo(r, true);
            return true;
        }

        case SdoKind::kUploadSegment: {
            if (state_ != State::kUploading) return abort(index_, sub_, static_cast<uint32_t>(SdoAbort::kCommand), response);
            if (q.toggle != toggle_) return abort(index_, sub_, static_cast<uint32_t>(SdoAbort::kToggleBit), response);
            const size_t chunk = size_ - done_ > 7 ? 7 : size_ - done_;
            r.kind = SdoKind::kUploadSegment;
            r.toggle = toggle_;
            r.n = static_cast<uint8_t>(chunk);
            std::memcpy(r.data, buffer_ + done_, chunk);
            done_ += chunk;
            r.last = done_ == size_;
            toggle_ = !toggle_;
            if (r.last) state_ = State::kIdle;
            response = encode_sdo(r, true);
            return true;
        }
    }
    return false;
}

}  // namespace svla::hal::canopen
