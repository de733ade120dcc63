// svla DDS — message helpers. See messages.h.
#include "hal/dds/messages.h"

#include "hal/dds/names.h"

namespace svla::hal::dds {

TimeMsg to_ros_time(std::chrono::system_clock::time_point t) {
    const auto ns = std::chrono::duration_cast<std::chrono::nanoseconds>(t.time_since_epoch()).count();
    long long sec = ns / 1000000000;
    long long nsec = ns % 1000000000;
    if (nsec < 0) nsec += 1000000000, sec -= 1;  // nanosec stays in [0, 1e9) before 1970 too
    TimeMsg m;
    m.sec_(static_cast<int32_t>(sec));
    m.nanosec_(static_cast<uint32_t>(nsec));
    return m;
}

std::chrono::system_clock::time_point from_ros_time(const TimeMsg& t) {
    return std::chrono::system_clock::time_point(std::chrono::duration_cast<std::chrono::system_clock::duration>(
        std::chrono::seconds(t.sec_()) + std::chrono::nanoseconds(t.nanosec_())));
}

// Bounded strings are fixed_string<N> (fixed capacity, never allocate); sequences are std::vector,
// reserved here to their IDL bound.
void Reserve<JointStateMsg>::reserve(JointStateMsg& m) {
    m.name_().reserve(kMaxJoints);
    m.position_().reserve(kMaxJoints);
    m.velocity_().reserve(kMaxJoints);
    m.effort_().reserve(kMaxJoints);
}

void Reserve<CompressedImageMsg>::reserve(CompressedImageMsg& m) { m.data_().reserve(kDefaultMaxImageBytes); }

void Reserve<ActionChunkMsg>::reserve(ActionChunkMsg& m) {
    m.actions_().reserve(kMaxChunkValues);
    m.action_token_ids_().reserve(kMaxChunkTokens);
}

void Reserve<InferPolicyResponseMsg>::reserve(InferPolicyResponseMsg& m) {
    Reserve<ActionChunkMsg>::reserve(m.chunk_());
}

void fill_joint_state(arm::RobotModel model, const arm::RobotState& state, std::chrono::system_clock::time_point stamp,
                      JointStateMsg* msg) {
    msg->header_().stamp_(to_ros_time(stamp));
    msg->header_().frame_id_() = model == arm::RobotModel::kFr3 ? "fr3_link0" : "panda_link0";
    const char* const* names = model == arm::RobotModel::kFr3 ? kFr3JointNames : kPandaJointNames;
    auto& n = msg->name_();
    n.resize(arm::kNumJoints);
    for (std::size_t i = 0; i < arm::kNumJoints; ++i) n[i] = names[i];
    msg->position_().assign(state.q.begin(), state.q.end());
    msg->velocity_().assign(state.dq.begin(), state.dq.end());
    msg->effort_().assign(state.tau_J.begin(), state.tau_J.end());
}

}  // namespace svla::hal::dds
