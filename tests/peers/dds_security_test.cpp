// Who may speak to the robot: DDS-Security (Fast DDS's built-in PKI-DH, Access-Permissions and
// AES-GCM-GMAC plugins) with the PKI and signed documents tools/dds-pki/make-pki.sh makes, in a
// private network namespace on loopback (tests/support/netns.h). Host only (tests/peers): netns and
// Cyclone DDS.
//   1. the deployment's nodes talk: operator → e-stop, camera-front → frames, policy-server → replies,
//      all reach the robot; the operator reads the robot's joint states;
//   2. an unauthenticated Fast DDS participant and an unauthenticated Cyclone DDS participant publish
//      e-stops, frames and replies for two seconds: none reaches the robot, and they read no joint state;
//   3. authenticated identities with the wrong permissions: refused locally (a camera may not write the
//      e-stop, the operator may not write frames) and, with permissions signed by a CA the deployment
//      does not trust (intruder-forged), refused by the robot.
#include <gtest/gtest.h>

#include <atomic>
#include <cstring>
#include <thread>
#include <vector>

#include "hal/dds/messages.h"
#include "hal/dds/names.h"
#include "hal/dds/service.h"
#include "tests/peers/dds_pki.h"
#include "tests/support/netns.h"

extern "C" {
#include <dds/dds.h>

#include "tests/peers/cyclone/svla_msgs.h"
}

namespace svla::hal::dds {
namespace {

using namespace std::chrono_literals;
using test::pki_security;
using test::wait_until;

// How long an intruder keeps trying. Long enough for discovery and a handshake to have happened many
// times over on loopback (a secured pair matches in well under a second here).
constexpr auto kIntruderWindow = 2s;

const std::string kReplyTopic = reply_topic(kInferPolicyService);

Result<std::unique_ptr<Participant>> participant_for(const std::string& pki, const char* node) {
    ParticipantOptions o;
    o.name = node;
    if (!pki.empty()) o.security = pki_security(pki, node);
    return Participant::create(o);
}

// The robot's side of the graph: its inputs (e-stop, front camera, inference replies) and its
// joint-state output, published at 100 Hz while it lives.
class Robot {
public:
    static std::unique_ptr<Robot> create(const std::string& pki, std::string* error) {
        std::unique_ptr<Robot> r(new Robot());
        auto p = participant_for(pki, "robot");
        if (!p.ok()) return *error = p.message(), nullptr;
        r->participant = std::move(*p);
        auto estop = Subscriber<BoolType>::create(*r->participant, kEstopTopic);
        auto camera = Subscriber<CompressedImageType>::create(*r->participant, kFrontCameraTopic, QosProfile::kSensorData);
        auto replies = Subscriber<InferPolicyResponseType>::create(*r->participant, kReplyTopic, QosProfile::kServices);
        auto joints = Publisher<JointStateType>::create(*r->participant, kJointStatesTopic);
        for (const Status& s : {estop.status(), camera.status(), replies.status(), joints.status()})
            if (!s.ok()) return *error = s.message(), nullptr;
        r->estop = std::move(*estop), r->camera = std::move(*camera), r->replies = std::move(*replies), r->joints = std::move(*joints);
        r->thread = std::thread([raw = r.get()] { raw->publish_joint_states(); });
        return r;
    }
    ~Robot() {
        stop = true;
        if (thread.joinable()) thread.join();
    }
    std::uint64_t inputs_received() const { return estop->received() + camera->received() + replies->received(); }
    int inputs_matched() const { return estop->matched_writers() + camera->matched_writers() + replies->matched_writers(); }

    std::unique_ptr<Participant> participant;
    std::unique_ptr<Subscriber<BoolType>> estop;
    std::unique_ptr<Subscriber<CompressedImageType>> camera;
    std::unique_ptr<Subscriber<InferPolicyResponseType>> replies;
    std::unique_ptr<Publisher<JointStateType>> joints;

private:
    void publish_joint_states() {
        JointStateMsg m;
        arm::RobotState state;
        while (!stop) {
            fill_joint_state(arm::RobotModel::kPanda, state, std::chrono::system_clock::now(), &m);
            (void)joints->write(m);
            std::this_thread::sleep_for(10ms);
        }
    }
    std::atomic<bool> stop{false};
    std::thread thread;
};

#define SVLA_ROBOT(var, pki)                                   \
    std::string var##_error;                                   \
    auto var = Robot::create(pki, &var##_error);               \
    ASSERT_TRUE(var) << var##_error

CompressedImageMsg small_frame() {
    CompressedImageMsg m;
    m.format_("jpeg");
    m.header_().frame_id_("front");
    m.data_() = {0xFF, 0xD8, 0xFF, 0xD9};
    return m;
}

TEST(DdsSecurity, TheDeploymentsNodesTalkToTheRobot) {
    SVLA_REQUIRE_PRIVATE_NETWORK();
    SVLA_TEST_PKI(pki);
    SVLA_ROBOT(robot, pki);
    auto op = participant_for(pki, "operator");
    auto cam = participant_for(pki, "camera-front");
    auto server = participant_for(pki, "policy-server");
    ASSERT_TRUE(op.ok()) << op.message();
    ASSERT_TRUE(cam.ok()) << cam.message();
    ASSERT_TRUE(server.ok()) << server.message();
    auto estop = Publisher<BoolType>::create(**op, kEstopTopic);
    auto joints = Subscriber<JointStateType>::create(**op, kJointStatesTopic);
    auto frames = Publisher<CompressedImageType>::create(**cam, kFrontCameraTopic, QosProfile::kSensorData);
    auto replies = Publisher<InferPolicyResponseType>::create(**server, kReplyTopic, QosProfile::kServices);
    ASSERT_TRUE(estop.ok()) << estop.message();
    ASSERT_TRUE(joints.ok()) << joints.message();
    ASSERT_TRUE(frames.ok()) << frames.message();
    ASSERT_TRUE(replies.ok()) << replies.message();
    ASSERT_TRUE(wait_until([&] { return (*estop)->matched_readers() && (*frames)->matched_readers() && (*replies)->matched_readers(); }, 10s))
        << "the secured nodes did not match the robot";
    BoolMsg stop;
    stop.data_(true);
    const CompressedImageMsg frame = small_frame();
    InferPolicyResponseMsg reply;
    reply.request_id_(7);
    const bool delivered = wait_until([&] {
        (void)(*estop)->write(stop), (void)(*frames)->write(frame), (void)(*replies)->write(reply);
        std::this_thread::sleep_for(20ms);
        return robot->estop->received() && robot->camera->received() && robot->replies->received() && (*joints)->received();
    }, 10s);
    std::printf("[ figures  ] secured: robot got %llu e-stops, %llu frames, %llu replies; operator read %llu joint states\n",
                (unsigned long long)robot->estop->received(), (unsigned long long)robot->camera->received(),
                (unsigned long long)robot->replies->received(), (unsigned long long)(*joints)->received());
    EXPECT_TRUE(delivered);
}

TEST(DdsSecurity, AnUnauthenticatedFastDdsParticipantIsNotHeard) {
    SVLA_REQUIRE_PRIVATE_NETWORK();
    SVLA_TEST_PKI(pki);
    SVLA_ROBOT(robot, pki);
    auto intruder = participant_for("", "intruder");  // no security at all, same domain
    ASSERT_TRUE(intruder.ok()) << intruder.message();
    auto estop = Publisher<BoolType>::create(**intruder, kEstopTopic);
    auto frames = Publisher<CompressedImageType>::create(**intruder, kFrontCameraTopic, QosProfile::kSensorData);
    auto replies = Publisher<InferPolicyResponseType>::create(**intruder, kReplyTopic, QosProfile::kServices);
    auto joints = Subscriber<JointStateType>::create(**intruder, kJointStatesTopic);
    ASSERT_TRUE(estop.ok() && frames.ok() && replies.ok() && joints.ok());
    BoolMsg stop;
    stop.data_(true);
    const CompressedImageMsg frame = small_frame();
    InferPolicyResponseMsg reply;
    const auto until = std::chrono::steady_clock::now() + kIntruderWindow;
    int writes = 0;
    while (std::chrono::steady_clock::now() < until) {
        (void)(*estop)->write(stop), (void)(*frames)->write(frame), (void)(*replies)->write(reply);
        ++writes;
        std::this_thread::sleep_for(20ms);
    }
    std::printf("[ figures  ] unauthenticated Fast DDS: %d rounds of e-stop/frame/reply written; robot matched %d, received %llu; "
                "intruder read %llu joint states (robot wrote %llu)\n",
                writes, robot->inputs_matched(), (unsigned long long)robot->inputs_received(), (unsigned long long)(*joints)->received(),
                (unsigned long long)robot->joints->written());
    EXPECT_GT(robot->joints->written(), 50u);
    EXPECT_EQ(robot->inputs_matched(), 0);
    EXPECT_EQ(robot->inputs_received(), 0u);
    EXPECT_EQ((*joints)->matched_writers(), 0);
    EXPECT_EQ((*joints)->received(), 0u);
}

TEST(DdsSecurity, AnUnauthenticatedCycloneParticipantIsNotHeard) {
    SVLA_REQUIRE_PRIVATE_NETWORK();
    SVLA_TEST_PKI(pki);
    SVLA_ROBOT(robot, pki);
    const dds_entity_t cy = dds_create_participant(DDS_DOMAIN_DEFAULT, nullptr, nullptr);
    ASSERT_GT(cy, 0) << dds_strretcode(cy);
    dds_qos_t* rel = dds_create_qos();
    dds_qset_reliability(rel, DDS_RELIABILITY_RELIABLE, DDS_SECS(1));
    dds_qos_t* be = dds_create_qos();
    dds_qset_reliability(be, DDS_RELIABILITY_BEST_EFFORT, 0);
    const dds_entity_t estop_topic = dds_create_topic(cy, &std_msgs_msg_dds__Bool__desc, kEstopTopic, nullptr, nullptr);
    const dds_entity_t image_topic = dds_create_topic(cy, &sensor_msgs_msg_dds__CompressedImage__desc, kFrontCameraTopic, nullptr, nullptr);
    const dds_entity_t reply_t =
        dds_create_topic(cy, &svla_msgs_srv_dds__InferPolicy_Response__desc, kReplyTopic.c_str(), nullptr, nullptr);
    const dds_entity_t joints_topic = dds_create_topic(cy, &sensor_msgs_msg_dds__JointState__desc, kJointStatesTopic, nullptr, nullptr);
    const dds_entity_t estop = dds_create_writer(cy, estop_topic, rel, nullptr);
    const dds_entity_t camera = dds_create_writer(cy, image_topic, be, nullptr);
    const dds_entity_t replies = dds_create_writer(cy, reply_t, rel, nullptr);
    const dds_entity_t joints = dds_create_reader(cy, joints_topic, rel, nullptr);
    dds_delete_qos(rel);
    dds_delete_qos(be);
    ASSERT_GT(estop, 0);
    ASSERT_GT(camera, 0);
    ASSERT_GT(replies, 0);
    ASSERT_GT(joints, 0);
    std_msgs_msg_dds__Bool_ stop{};
    stop.data_ = true;
    std::uint8_t jpeg[4] = {0xFF, 0xD8, 0xFF, 0xD9};
    sensor_msgs_msg_dds__CompressedImage_ frame{};
    std::snprintf(frame.header_.frame_id_, sizeof frame.header_.frame_id_, "front");
    std::snprintf(frame.format_, sizeof frame.format_, "jpeg");
    frame.data_._length = frame.data_._maximum = 4;
    frame.data_._buffer = jpeg;
    svla_msgs_srv_dds__InferPolicy_Response_ reply{};
    const auto until = std::chrono::steady_clock::now() + kIntruderWindow;
    int writes = 0, joint_states = 0;
    void* sample[1] = {dds_alloc(sizeof(sensor_msgs_msg_dds__JointState_))};
    dds_sample_info_t info[1];
    while (std::chrono::steady_clock::now() < until) {
        dds_write(estop, &stop), dds_write(camera, &frame), dds_write(replies, &reply);
        ++writes;
        while (dds_take(joints, sample, info, 1, 1) > 0) joint_states += info[0].valid_data;
        std::this_thread::sleep_for(20ms);
    }
    dds_sample_free(sample[0], &sensor_msgs_msg_dds__JointState__desc, DDS_FREE_ALL);
    dds_subscription_matched_status_t matched{};
    dds_get_subscription_matched_status(joints, &matched);
    dds_delete(cy);
    std::printf("[ figures  ] unauthenticated Cyclone: %d rounds of e-stop/frame/reply written; robot matched %d, received %llu; "
                "Cyclone read %d joint states (robot wrote %llu)\n",
                writes, robot->inputs_matched(), (unsigned long long)robot->inputs_received(), joint_states,
                (unsigned long long)robot->joints->written());
    EXPECT_GT(robot->joints->written(), 50u);
    EXPECT_EQ(robot->inputs_matched(), 0);
    EXPECT_EQ(robot->inputs_received(), 0u);
    EXPECT_EQ(matched.current_count, 0u);
    EXPECT_EQ(joint_states, 0);
}

TEST(DdsSecurity, WrongPermissionsAreRefused) {
    SVLA_REQUIRE_PRIVATE_NETWORK();
    SVLA_TEST_PKI(pki);
    // Locally: Access-Permissions refuses to create what the signed permissions do not grant.
    auto cam = participant_for(pki, "camera-front");
    auto op = participant_for(pki, "operator");
    auto snoop = participant_for(pki, "intruder-camera");
    ASSERT_TRUE(cam.ok() && op.ok() && snoop.ok());
    EXPECT_FALSE(Publisher<BoolType>::create(**cam, kEstopTopic).ok()) << "a camera may not write the e-stop";
    EXPECT_FALSE(Publisher<CompressedImageType>::create(**op, kFrontCameraTopic, QosProfile::kSensorData).ok())
        << "the operator may not write camera frames";
    EXPECT_FALSE(Publisher<InferPolicyResponseType>::create(**cam, kReplyTopic, QosProfile::kServices).ok())
        << "only the policy server may reply";
    EXPECT_FALSE(Publisher<CompressedImageType>::create(**snoop, kFrontCameraTopic, QosProfile::kSensorData).ok());
    EXPECT_FALSE(Subscriber<JointStateType>::create(**snoop, kJointStatesTopic).ok()) << "intruder-camera may not read joint states";
    EXPECT_FALSE(Subscriber<JointStateType>::create(**cam, kJointStatesTopic).ok()) << "a camera may not read joint states";

    // Remotely: an identity from the deployment's CA whose permissions (everything) are signed by a CA
    // the deployment does not trust starts (it trusts its own CA) but the robot never matches it.
    SVLA_ROBOT(robot, pki);
    auto forged = participant_for(pki, "intruder-forged");
    ASSERT_TRUE(forged.ok()) << forged.message();
    auto estop = Publisher<BoolType>::create(**forged, kEstopTopic);
    auto frames = Publisher<CompressedImageType>::create(**forged, kFrontCameraTopic, QosProfile::kSensorData);
    auto joints = Subscriber<JointStateType>::create(**forged, kJointStatesTopic);
    ASSERT_TRUE(estop.ok()) << estop.message();
    ASSERT_TRUE(frames.ok()) << frames.message();
    ASSERT_TRUE(joints.ok()) << joints.message();
    BoolMsg stop;
    stop.data_(true);
    const CompressedImageMsg frame = small_frame();
    const auto until = std::chrono::steady_clock::now() + kIntruderWindow;
    while (std::chrono::steady_clock::now() < until) {
        (void)(*estop)->write(stop), (void)(*frames)->write(frame);
        std::this_thread::sleep_for(20ms);
    }
    std::printf("[ figures  ] forged permissions: robot matched %d, received %llu; intruder read %llu joint states (robot wrote %llu)\n",
                robot->inputs_matched(), (unsigned long long)robot->inputs_received(), (unsigned long long)(*joints)->received(),
                (unsigned long long)robot->joints->written());
    EXPECT_GT(robot->joints->written(), 50u);
    EXPECT_EQ(robot->inputs_matched(), 0);
    EXPECT_EQ(robot->inputs_received(), 0u);
    EXPECT_EQ((*joints)->received(), 0u);
}

TEST(DdsSecurity, ASecuredParticipantNeedsEveryFile) {
    SVLA_REQUIRE_PRIVATE_NETWORK();  // the last case gets as far as Fast DDS
    SVLA_TEST_PKI(pki);
    ParticipantOptions o;
    o.security = pki_security(pki, "robot");
    o.security.permissions.clear();
    auto p = Participant::create(o);
    ASSERT_FALSE(p.ok());
    EXPECT_NE(std::string(p.message()).find("permissions is missing"), std::string::npos) << p.message();
    o.security = pki_security(pki, "robot");
    o.security.private_key = pki + "/nowhere/key.pem";
    p = Participant::create(o);
    ASSERT_FALSE(p.ok());
    EXPECT_NE(std::string(p.message()).find("cannot be read"), std::string::npos) << p.message();
    // A key that is not the certificate's: Fast DDS refuses the identity.
    o.security = pki_security(pki, "robot");
    o.security.private_key = pki + "/operator/key.pem";
    p = Participant::create(o);
    ASSERT_FALSE(p.ok());
    EXPECT_NE(std::string(p.message()).find("refused the participant"), std::string::npos) << p.message();
}

}  // namespace
}  // namespace svla::hal::dds
