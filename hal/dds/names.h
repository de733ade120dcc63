// svla DDS — topic, service and type names, in ROS 2's conventions.
//
// ROS 2 maps a topic /a/b to the DDS topic "rt/a/b" and a service /s to the request topic
// "rq/sRequest" and the reply topic "rr/sReply" (ros2/rmw_fastrtps @ 87cf5d95:
// rmw_fastrtps_shared_cpp/src/namespace_prefix.cpp, rmw_fastrtps_cpp/src/rmw_client.cpp). Type names
// are "<pkg>::msg::dds_::<Name>_" (rmw_fastrtps_cpp type_support_common.hpp). The generated
// PubSubTypes register exactly these type names (hal/dds/svla_msgs.idl).
#pragma once

namespace svla::hal::dds {

// ROS 2 topic names as DDS sees them.
inline constexpr const char* kJointStatesTopic = "rt/joint_states";                      // sensor_msgs/JointState
inline constexpr const char* kFrontCameraTopic = "rt/camera/front/image/compressed";     // sensor_msgs/CompressedImage
inline constexpr const char* kWristCameraTopic = "rt/camera/wrist/image/compressed";     // sensor_msgs/CompressedImage
inline constexpr const char* kActionChunkTopic = "rt/svla/action_chunk";                 // svla_msgs/ActionChunk
inline constexpr const char* kExecutedActionTopic = "rt/svla/executed_action";           // svla_msgs/ExecutedAction
inline constexpr const char* kExecutiveStatusTopic = "rt/svla/status";                   // svla_msgs/ExecutiveStatus
inline constexpr const char* kForesightTopic = "rt/svla/foresight";                     // sensor_msgs/CompressedImage (planner)
inline constexpr const char* kEstopTopic = "rt/svla/estop";                              // std_msgs/Bool (true: e-stop)
// The remote-inference service /svla/infer_policy (svla_msgs/InferPolicy).
inline constexpr const char* kInferPolicyService = "svla/infer_policy";
inline constexpr const char* kRequestTopicPrefix = "rq/";
inline constexpr const char* kReplyTopicPrefix = "rr/";
inline constexpr const char* kRequestTopicSuffix = "Request";
inline constexpr const char* kReplyTopicSuffix = "Reply";

// ROS 2's joint names for a Franka (franka_description: <arm_id>_joint1..7).
inline constexpr const char* kPandaJointNames[7] = {"panda_joint1", "panda_joint2", "panda_joint3", "panda_joint4",
                                                    "panda_joint5", "panda_joint6", "panda_joint7"};
inline constexpr const char* kFr3JointNames[7] = {"fr3_joint1", "fr3_joint2", "fr3_joint3", "fr3_joint4",
                                                  "fr3_joint5", "fr3_joint6", "fr3_joint7"};

}  // namespace svla::hal::dds
