// Every DDS type svla reads (and writes), deserialised from arbitrary bytes the way a Fast DDS reader
// does: through Checked<PubSubT>::deserialize (hal/dds/bounds.h). Input: one byte that picks the
// type, then the serialised payload (encapsulation header + CDR). Invariants:
//   - within_bounds() refuses ⇒ deserialize() refuses (nothing out of bounds is ever deserialised);
//   - a deserialised sample has every sequence within its IDL bound;
//   - it serialises again into a payload that within_bounds() accepts;
//   - svla's consumers of it (the JPEG check of a frame, the remote reply's chunk checks) return a
//     Status, never crash.
// Seeds: tests/fuzz/corpus/dds_samples/ (real samples of each type, as svla writes them).
#include <cstdlib>
#include <cstring>

#include "hal/camera/frame.h"
#include "hal/dds/bounds.h"
#include "hal/dds/messages.h"

using namespace svla::hal::dds;
using eprosima::fastrtps::rtps::SerializedPayload_t;

namespace {

bool sequences_within_bounds(const BoolMsg&) { return true; }
bool sequences_within_bounds(const JointStateMsg& m) {
    return m.name_().size() <= kMaxJoints && m.position_().size() <= kMaxJoints && m.velocity_().size() <= kMaxJoints &&
           m.effort_().size() <= kMaxJoints;
}
bool sequences_within_bounds(const CompressedImageMsg& m) { return m.data_().size() <= kDefaultMaxImageBytes; }
bool sequences_within_bounds(const ActionChunkMsg& m) {
    return m.actions_().size() <= kMaxChunkValues && m.action_token_ids_().size() <= kMaxChunkTokens;
}
bool sequences_within_bounds(const ExecutedActionMsg&) { return true; }
bool sequences_within_bounds(const ExecutiveStatusMsg&) { return true; }
bool sequences_within_bounds(const InferPolicyRequestMsg& m) {
    if (m.frames_().size() > kMaxRequestFrames || m.history_().size() > kMaxRequestHistory) return false;
    for (const auto& f : m.frames_())
        if (!sequences_within_bounds(f)) return false;
    for (const auto& h : m.history_())
        if (!sequences_within_bounds(h)) return false;
    return true;
}
bool sequences_within_bounds(const InferPolicyResponseMsg& m) { return sequences_within_bounds(m.chunk_()); }

// What svla does with a sample once it has it.
void consume(const CompressedImageMsg& m) { (void)svla::hal::camera::check_jpeg(m.data_().data(), m.data_().size()); }
void consume(const InferPolicyRequestMsg& m) {
    for (const auto& f : m.frames_()) consume(f);
}
void consume(const InferPolicyResponseMsg& m) {
    const ActionChunkMsg& c = m.chunk_();
    volatile bool usable = c.dims_() == 7 && c.steps_() >= 1 && c.steps_() <= 64 && c.actions_().size() == std::size_t(c.steps_()) * c.dims_();
    (void)usable;
}
template <class T>
void consume(const T&) {}

template <class PubSubT>
void one(const std::uint8_t* data, std::size_t size) {
    using T = typename PubSubT::type;
    Checked<PubSubT> type;
    SerializedPayload_t payload(static_cast<std::uint32_t>(size));
    if (size) std::memcpy(payload.data, data, size);
    payload.length = static_cast<std::uint32_t>(size);
    const bool bounded = within_bounds<T>(data, size);
    T sample;
    Reserve<T>::reserve(sample);
    const bool taken = type.deserialize(&payload, &sample);
    if (taken && !bounded) std::abort();
    if (!taken) return;
    if (!sequences_within_bounds(sample)) std::abort();
    consume(sample);
    PubSubT plain;
    SerializedPayload_t again(plain.getSerializedSizeProvider(&sample)());
    if (!plain.serialize(&sample, &again)) std::abort();
    if (!within_bounds<T>(again.data, again.length)) std::abort();
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
    if (size < 1) return 0;
    const std::uint8_t which = data[0] % 8;
    ++data, --size;
    switch (which) {
        case 0: one<BoolType>(data, size); break;
        case 1: one<JointStateType>(data, size); break;
        case 2: one<CompressedImageType>(data, size); break;
        case 3: one<ActionChunkType>(data, size); break;
        case 4: one<ExecutedActionType>(data, size); break;
        case 5: one<ExecutiveStatusType>(data, size); break;
        case 6: one<InferPolicyRequestType>(data, size); break;
        default: one<InferPolicyResponseType>(data, size); break;
    }
    return 0;
}
