// svla DDS — a serialised sample's lengths checked against the IDL's bounds before Fast CDR reads it.
//
// Fast CDR 1.0 deserialises a sequence by resizing the vector to the count on the wire as long as the
// count does not exceed the bytes left (Cdr::deserialize(std::vector&)), so a 1 MiB payload that
// claims 1 M elements of a 150-byte struct makes it allocate 150 MB before anything is checked, and
// nothing enforces an IDL bound. within_bounds<T>() walks the XCDR1 bytes of T (encapsulation header,
// alignment, string lengths, sequence counts) without allocating and says whether every string and
// sequence is within its bound and inside the payload. Checked<PubSubT> runs it in deserialize():
// an out-of-bounds sample is dropped (counted in oversized_samples<T>()) and never reaches svla.
//
// Checked<> also catches every Fast CDR exception: fastddsgen 2.3's deserialize() catches only
// NotEnoughMemoryException, and Fast CDR throws BadParamException for a boolean byte other than 0 or
// 1 — one such std_msgs/Bool on rt/svla/estop would otherwise escape Fast DDS's listener thread and
// std::terminate svla-run (found by tests/fuzz/dds_samples_fuzz.cpp).
#pragma once

#include <atomic>
#include <cstddef>
#include <cstdint>
#include <fastcdr/exceptions/Exception.h>

#include "hal/dds/svla_msgs.h"
#include "hal/dds/svla_msgsPubSubTypes.h"

namespace svla::hal::dds {

// True when `data` (a SerializedPayload: 4-byte encapsulation header, then plain CDR, big- or
// little-endian) is a T whose strings and sequences all lie within T's IDL bounds and the payload.
template <class T>
bool within_bounds(const std::uint8_t* data, std::size_t size);

template <> bool within_bounds<std_msgs::msg::dds_::Bool_>(const std::uint8_t*, std::size_t);
template <> bool within_bounds<sensor_msgs::msg::dds_::JointState_>(const std::uint8_t*, std::size_t);
template <> bool within_bounds<sensor_msgs::msg::dds_::CompressedImage_>(const std::uint8_t*, std::size_t);
template <> bool within_bounds<svla_msgs::msg::dds_::ActionChunk_>(const std::uint8_t*, std::size_t);
template <> bool within_bounds<svla_msgs::msg::dds_::ExecutedAction_>(const std::uint8_t*, std::size_t);
template <> bool within_bounds<svla_msgs::msg::dds_::ExecutiveStatus_>(const std::uint8_t*, std::size_t);
template <> bool within_bounds<svla_msgs::srv::dds_::InferPolicy_Request_>(const std::uint8_t*, std::size_t);
template <> bool within_bounds<svla_msgs::srv::dds_::InferPolicy_Response_>(const std::uint8_t*, std::size_t);

// Samples of T dropped by Checked<> because they broke the bounds (process-wide, for reports/tests).
template <class T>
std::atomic<std::uint64_t>& oversized_samples() {
    static std::atomic<std::uint64_t> count{0};
    return count;
}

// A fastddsgen PubSubType whose deserialize() first checks the bounds (and the type's maximum size).
template <class PubSubT>
class Checked final : public PubSubT {
public:
    using Sample = typename PubSubT::type;
    bool deserialize(eprosima::fastrtps::rtps::SerializedPayload_t* payload, void* data) override {
        if (payload->length > this->m_typeSize || !within_bounds<Sample>(payload->data, payload->length)) {
            oversized_samples<Sample>().fetch_add(1, std::memory_order_relaxed);
            return false;
        }
        try {
            return PubSubT::deserialize(payload, data);
        } catch (const eprosima::fastcdr::exception::Exception&) {
            oversized_samples<Sample>().fetch_add(1, std::memory_order_relaxed);
            return false;
        }
    }
};

}  // namespace svla::hal::dds
