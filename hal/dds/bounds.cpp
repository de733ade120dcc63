// svla DDS — bounds check of serialised samples. See bounds.h. The layouts follow svla_msgs.idl
// (XCDR1 / plain CDR, OMG DDS-XTypes 1.3 §7.4.3: primitives aligned to their size from the start of the
// data after the 4-byte encapsulation header; strings: uint32 length with the NUL, then the bytes;
// sequences: uint32 count, then the elements; arrays: the elements only).
#include "hal/dds/bounds.h"

#include "hal/dds/messages.h"

namespace svla::hal::dds {
namespace {

class CdrWalk {
public:
    CdrWalk(const std::uint8_t* data, std::size_t size) : data_(data), size_(size) {}

    // The encapsulation header: CDR_BE (0x0000) or CDR_LE (0x0001), which @final types use.
    bool header() {
        if (size_ < 4 || data_[0] != 0 || data_[1] > 1) return false;
        little_ = data_[1] == 1;
        data_ += 4, size_ -= 4;
        return true;
    }
    bool primitive(std::size_t bytes, std::size_t count = 1) {
        if (count == 0) return true;  // Fast CDR does not align for an empty sequence (found by the fuzz target)
        if (!align(bytes)) return false;
        if (count > (size_ - pos_) / bytes) return false;
        pos_ += bytes * count;
        return true;
    }
    bool u32(std::uint32_t* v) {
        if (!align(4) || size_ - pos_ < 4) return false;
        const std::uint8_t* b = data_ + pos_;
        *v = little_ ? (b[0] | b[1] << 8 | b[2] << 16 | std::uint32_t(b[3]) << 24) : (std::uint32_t(b[0]) << 24 | b[1] << 16 | b[2] << 8 | b[3]);
        pos_ += 4;
        return true;
    }
    // A string of at most `bound` characters (the length on the wire counts the NUL).
    bool string(std::size_t bound) {
        std::uint32_t n = 0;
        if (!u32(&n)) return false;
        if (n > bound + 1 || n > size_ - pos_) return false;
        pos_ += n;
        return true;
    }
    // A boolean: one byte, 0 or 1 (Fast CDR throws on anything else).
    bool boolean() {
        if (pos_ >= size_ || data_[pos_] > 1) return false;
        ++pos_;
        return true;
    }
    // A sequence count of at most `bound`.
    bool count(std::size_t bound, std::uint32_t* n) { return u32(n) && *n <= bound; }

private:
    bool align(std::size_t a) {
        const std::size_t aligned = (pos_ + a - 1) & ~(a - 1);
        if (aligned > size_) return false;
        pos_ = aligned;
        return true;
    }
    const std::uint8_t* data_;
    std::size_t size_;
    std::size_t pos_ = 0;
    bool little_ = true;
};

bool time(CdrWalk& w) { return w.primitive(4, 2); }
bool header(CdrWalk& w) { return time(w) && w.string(kMaxFrameId); }

bool joint_state(CdrWalk& w) {
    std::uint32_t n = 0;
    if (!header(w) || !w.count(kMaxJoints, &n)) return false;
    for (std::uint32_t i = 0; i < n; ++i)
        if (!w.string(kMaxJointName)) return false;
    for (int seq = 0; seq < 3; ++seq)
        if (!w.count(kMaxJoints, &n) || !w.primitive(8, n)) return false;
    return true;
}

bool compressed_image(CdrWalk& w) {
    std::uint32_t n = 0;
    return header(w) && w.string(kMaxImageFormat) && w.count(kDefaultMaxImageBytes, &n) && w.primitive(1, n);
}

bool action_chunk(CdrWalk& w) {
    std::uint32_t n = 0;
    if (!header(w) || !w.primitive(8, 2) || !time(w) || !w.primitive(4, 2)) return false;  // ids, stamp, steps, dims
    if (!w.count(kMaxChunkValues, &n) || !w.primitive(4, n)) return false;
    if (!w.count(kMaxChunkTokens, &n) || !w.primitive(4, n)) return false;
    return w.primitive(8, 3) && w.primitive(4) && w.string(kMaxFallbackReason);  // prefill, decode, total; fallback, reason
}

bool executed_action(CdrWalk& w) {
    return header(w) && w.primitive(8) && w.primitive(4) && w.primitive(4, 7) && w.primitive(8, 7) && w.primitive(8, 7) && w.primitive(8);
}

bool executive_status(CdrWalk& w) {
    return header(w) && w.primitive(1) && w.string(32) && w.primitive(8, 5) && w.primitive(8, 2) && w.string(kMaxErrorText);
}

bool infer_request(CdrWalk& w) {
    std::uint32_t n = 0;
    if (!w.primitive(8, 2) || !time(w) || !w.string(kMaxInstruction)) return false;  // session, request, deadline
    if (!w.count(kMaxRequestFrames, &n)) return false;
    for (std::uint32_t i = 0; i < n; ++i)
        if (!compressed_image(w)) return false;
    if (!w.count(kMaxRequestHistory, &n)) return false;
    for (std::uint32_t i = 0; i < n; ++i)
        if (!action_chunk(w)) return false;
    return true;
}

bool boolean(CdrWalk& w) { return w.boolean(); }

bool infer_response(CdrWalk& w) { return w.primitive(8, 2) && w.primitive(4) && w.string(kMaxErrorText) && action_chunk(w); }

template <bool (*Walk)(CdrWalk&)>
bool walk(const std::uint8_t* data, std::size_t size) {
    if (!data) return false;
    CdrWalk w(data, size);
    return w.header() && Walk(w);
}

}  // namespace

template <>
bool within_bounds<BoolMsg>(const std::uint8_t* data, std::size_t size) {
    return walk<boolean>(data, size);
}
template <>
bool within_bounds<JointStateMsg>(const std::uint8_t* data, std::size_t size) { return walk<joint_state>(data, size); }
template <>
bool within_bounds<CompressedImageMsg>(const std::uint8_t* data, std::size_t size) { return walk<compressed_image>(data, size); }
template <>
bool within_bounds<ActionChunkMsg>(const std::uint8_t* data, std::size_t size) { return walk<action_chunk>(data, size); }
template <>
bool within_bounds<ExecutedActionMsg>(const std::uint8_t* data, std::size_t size) { return walk<executed_action>(data, size); }
template <>
bool within_bounds<ExecutiveStatusMsg>(const std::uint8_t* data, std::size_t size) { return walk<executive_status>(data, size); }
template <>
bool within_bounds<InferPolicyRequestMsg>(const std::uint8_t* data, std::size_t size) { return walk<infer_request>(data, size); }
template <>
bool within_bounds<InferPolicyResponseMsg>(const std::uint8_t* data, std::size_t size) { return walk<infer_response>(data, size); }

}  // namespace svla::hal::dds
