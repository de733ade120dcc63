// svla DDS — the generated message types (hal/dds/svla_msgs.idl → build/gen/hal/dds/svla_msgs.h) and
// the few helpers svla needs around them: ROS time, preallocated capacities, filling a JointState
// from the arm's state without allocating.
#pragma once

#include <chrono>
#include <cstddef>

#include "hal/arm/franka_types.h"
#include "hal/dds/svla_msgs.h"
#include "hal/dds/svla_msgsPubSubTypes.h"
#include "hal/dds/topic.h"

namespace svla::hal::dds {

using TimeMsg = builtin_interfaces::msg::dds_::Time_;
using BoolMsg = std_msgs::msg::dds_::Bool_;
using JointStateMsg = sensor_msgs::msg::dds_::JointState_;
using CompressedImageMsg = sensor_msgs::msg::dds_::CompressedImage_;
using ActionChunkMsg = svla_msgs::msg::dds_::ActionChunk_;
using ExecutedActionMsg = svla_msgs::msg::dds_::ExecutedAction_;
using ExecutiveStatusMsg = svla_msgs::msg::dds_::ExecutiveStatus_;
using InferPolicyRequestMsg = svla_msgs::srv::dds_::InferPolicy_Request_;
using InferPolicyResponseMsg = svla_msgs::srv::dds_::InferPolicy_Response_;

using BoolType = std_msgs::msg::dds_::Bool_PubSubType;
using JointStateType = sensor_msgs::msg::dds_::JointState_PubSubType;
using CompressedImageType = sensor_msgs::msg::dds_::CompressedImage_PubSubType;
using ActionChunkType = svla_msgs::msg::dds_::ActionChunk_PubSubType;
using ExecutedActionType = svla_msgs::msg::dds_::ExecutedAction_PubSubType;
using ExecutiveStatusType = svla_msgs::msg::dds_::ExecutiveStatus_PubSubType;
using InferPolicyRequestType = svla_msgs::srv::dds_::InferPolicy_Request_PubSubType;
using InferPolicyResponseType = svla_msgs::srv::dds_::InferPolicy_Response_PubSubType;

// The IDL's bounds, and svla's capacity for a compressed camera frame.
inline constexpr std::size_t kMaxChunkValues = 512;       // ActionChunk_.actions_
inline constexpr std::size_t kMaxChunkTokens = 1024;      // ActionChunk_.action_token_ids_
inline constexpr std::size_t kMaxRequestFrames = 4;       // InferPolicy_Request_.frames_
inline constexpr std::size_t kMaxRequestHistory = 8;      // InferPolicy_Request_.history_
inline constexpr std::size_t kDefaultMaxImageBytes = 1 << 20;   // CompressedImage_.data_
inline constexpr std::size_t kMaxJoints = 16;             // JointState_ sequences
inline constexpr std::size_t kMaxJointName = 64;          // JointState_.name_ elements
inline constexpr std::size_t kMaxFrameId = 128;           // Header_.frame_id_
inline constexpr std::size_t kMaxImageFormat = 64;        // CompressedImage_.format_
inline constexpr std::size_t kMaxInstruction = 1024;      // InferPolicy_Request_.instruction_
inline constexpr std::size_t kMaxFallbackReason = 63;    // ActionChunk_.fallback_reason_ (ActionChunk::fallback_reason)
inline constexpr std::size_t kMaxErrorText = 256;         // InferPolicy_Response_.error_, ExecutiveStatus_.last_error_

// ROS time (builtin_interfaces/Time: sec, nanosec ∈ [0, 1e9)) from and to the system clock.
TimeMsg to_ros_time(std::chrono::system_clock::time_point t);
std::chrono::system_clock::time_point from_ros_time(const TimeMsg& t);

// Capacities reserved in every subscriber slot, so samples within the bounds never allocate.
template <>
struct Reserve<JointStateMsg> {
    static void reserve(JointStateMsg& m);
};
template <>
struct Reserve<CompressedImageMsg> {
    static void reserve(CompressedImageMsg& m);
};
template <>
struct Reserve<ActionChunkMsg> {
    static void reserve(ActionChunkMsg& m);
};
template <>
struct Reserve<InferPolicyResponseMsg> {
    static void reserve(InferPolicyResponseMsg& m);
};

// A sensor_msgs/JointState of the arm: names (panda_joint1.. or fr3_joint1..), q, dq, tau_J, stamped.
// Reuses the message's capacity: after the first call it does not allocate.
void fill_joint_state(arm::RobotModel model, const arm::RobotState& state, std::chrono::system_clock::time_point stamp,
                      JointStateMsg* msg);

}  // namespace svla::hal::dds
