// svla DDS wrappers on Fast DDS, inside a private network namespace: the newest-value handoff,
// typed publish/subscribe of ROS 2 types, QoS (a BEST_EFFORT writer does not match a RELIABLE
// reader, as in ROS 2), type conflicts, and request/reply with timeouts.
// (Interoperability with Cyclone DDS and across processes: tests/peers/dds_cyclone_test.cpp.)
#include <gtest/gtest.h>

#include <atomic>
#include <thread>

#include "hal/dds/messages.h"
#include "hal/dds/names.h"
#include "hal/dds/service.h"
#include "tests/support/netns.h"

namespace svla::hal::dds {
namespace {

using namespace std::chrono_literals;
using test::wait_until;

TEST(LatestValueTest, ConsumerSeesOnlyNewerValuesAndTheLastOne) {
    svla::LatestValue<std::uint64_t> latest;
    constexpr std::uint64_t kValues = 200000;
    std::thread producer([&] {
        for (std::uint64_t v = 1; v <= kValues; ++v) {
            latest.back() = v;
            latest.publish();
        }
    });
    std::uint64_t last = 0, takes = 0;
    while (last < kValues) {
        if (const std::uint64_t* v = latest.take()) {
            ASSERT_GT(*v, last);  // never an old or torn value
            last = *v;
            ++takes;
        }
    }
    producer.join();
    EXPECT_EQ(last, kValues);
    EXPECT_EQ(latest.published(), kValues);
    EXPECT_EQ(latest.take(), nullptr);  // nothing new
    std::printf("LatestValue: %llu published, %llu taken, %llu overwritten unread\n", (unsigned long long)kValues,
                (unsigned long long)takes, (unsigned long long)latest.overwritten());
}

TEST(Dds, JointStatesArriveIntactThroughFastDds) {
    SVLA_REQUIRE_PRIVATE_NETWORK();
    auto participant = Participant::create({.name = "svla-test"});
    ASSERT_TRUE(participant.ok()) << participant.message();
    auto pub = Publisher<JointStateType>::create(**participant, kJointStatesTopic);
    auto sub = Subscriber<JointStateType>::create(**participant, kJointStatesTopic);
    ASSERT_TRUE(pub.ok()) << pub.message();
    ASSERT_TRUE(sub.ok()) << sub.message();
    ASSERT_TRUE(wait_until([&] { return (*pub)->matched_readers() > 0; }, 5s));

    arm::RobotState state;
    JointStateMsg msg;
    Reserve<JointStateMsg>::reserve(msg);
    const auto stamp = std::chrono::system_clock::time_point(std::chrono::nanoseconds(1700000000123456789LL));
    for (int k = 0; k < 20; ++k) {
        for (std::size_t i = 0; i < 7; ++i) state.q[i] = 0.1 * k + 0.01 * i, state.dq[i] = -0.5 * i, state.tau_J[i] = 1e-3 * k;
        fill_joint_state(arm::RobotModel::kFr3, state, stamp + std::chrono::milliseconds(k), &msg);
        ASSERT_TRUE((*pub)->write(msg).ok());
    }
    ASSERT_TRUE(wait_until([&] { return (*sub)->received() >= 20; }, 5s)) << (*sub)->received() << " of 20";
    const JointStateMsg* got = (*sub)->latest().take();
    ASSERT_NE(got, nullptr);
    EXPECT_STREQ(got->header_().frame_id_().c_str(), "fr3_link0");
    ASSERT_EQ(got->name_().size(), 7u);
    EXPECT_EQ(got->name_()[6], "fr3_joint7");
    EXPECT_EQ(got->position_(), msg.position_());  // bit-exact doubles
    EXPECT_EQ(got->effort_(), msg.effort_());
    EXPECT_EQ(got->header_().stamp_().sec_(), 1700000000);
    EXPECT_EQ(got->header_().stamp_().nanosec_(), 123456789u + 19000000u);
}

TEST(Dds, BestEffortWriterDoesNotMatchReliableReaderAsInRos2) {
    SVLA_REQUIRE_PRIVATE_NETWORK();
    auto participant = Participant::create({.name = "svla-qos"});
    ASSERT_TRUE(participant.ok()) << participant.message();
    auto pub = Publisher<CompressedImageType>::create(**participant, kFrontCameraTopic, QosProfile::kSensorData);
    auto reliable = Subscriber<CompressedImageType>::create(**participant, kFrontCameraTopic, QosProfile::kDefault);
    auto best_effort = Subscriber<CompressedImageType>::create(**participant, kFrontCameraTopic, QosProfile::kSensorData);
    ASSERT_TRUE(pub.ok() && reliable.ok() && best_effort.ok());
    ASSERT_TRUE(wait_until([&] { return (*best_effort)->matched_writers() > 0; }, 5s));
    std::this_thread::sleep_for(200ms);
    EXPECT_EQ((*reliable)->matched_writers(), 0);
    EXPECT_EQ((*pub)->matched_readers(), 1);
}

TEST(Dds, ATopicKeepsItsType) {
    SVLA_REQUIRE_PRIVATE_NETWORK();
    auto participant = Participant::create({.name = "svla-types"});
    ASSERT_TRUE(participant.ok());
    auto pub = Publisher<JointStateType>::create(**participant, "rt/mixed");
    ASSERT_TRUE(pub.ok());
    auto wrong = Subscriber<CompressedImageType>::create(**participant, "rt/mixed");
    ASSERT_FALSE(wrong.ok());
    EXPECT_EQ(wrong.error().code(), ErrorCode::kInvalidArgument);
    EXPECT_NE(std::string(wrong.message()).find("sensor_msgs::msg::dds_::JointState_"), std::string::npos) << wrong.message();
}

// In one process (Fast DDS delivers intra-process); the two-process run is in tests/peers.
TEST(Dds, RequestReplyMatchesRepliesToRequestsAndTimesOut) {
    SVLA_REQUIRE_PRIVATE_NETWORK();
    auto participant = Participant::create({.name = "svla-service"});
    ASSERT_TRUE(participant.ok());
    auto replier = Replier<InferPolicyRequestType, InferPolicyResponseType>::create(**participant, kInferPolicyService);
    auto requester = Requester<InferPolicyRequestType, InferPolicyResponseType>::create(**participant, kInferPolicyService);
    ASSERT_TRUE(replier.ok()) << replier.message();
    ASSERT_TRUE(requester.ok()) << requester.message();
    ASSERT_TRUE((*requester)->wait_for_service(5s).ok());

    std::atomic<bool> stop{false};
    std::thread server([&] {
        InferPolicyRequestMsg request;
        RequestId id;
        InferPolicyResponseMsg reply;
        while (!stop) {
            if (!(*replier)->take_request(&request, &id, 50ms).ok()) continue;
            if (request.instruction_() == "ignore me") continue;  // a replier that never answers
            reply.request_id_(request.request_id_());
            reply.status_(0);
            reply.chunk_().steps_(2);
            reply.chunk_().dims_(7);
            reply.chunk_().actions_().assign(14, static_cast<float>(request.request_id_()));
            ASSERT_TRUE((*replier)->send_reply(id, reply).ok());
        }
    });
    InferPolicyRequestMsg request;
    InferPolicyResponseMsg reply;
    Reserve<InferPolicyResponseMsg>::reserve(reply);
    for (std::uint64_t n = 1; n <= 20; ++n) {
        request.request_id_(n);
        request.instruction_("put the carrot on the plate");
        const Status s = (*requester)->call(request, &reply, 2s);
        ASSERT_TRUE(s.ok()) << s.message();
        EXPECT_EQ(reply.request_id_(), n);
        ASSERT_EQ(reply.chunk_().actions_().size(), 14u);
        EXPECT_EQ(reply.chunk_().actions_()[13], static_cast<float>(n));
    }
    request.request_id_(99);
    request.instruction_("ignore me");
    const Status late = (*requester)->call(request, &reply, 100ms);
    EXPECT_EQ(late.code(), ErrorCode::kTimeout) << late.message();
    EXPECT_EQ((*requester)->timeouts(), 1u);
    stop = true;
    server.join();
}

}  // namespace
}  // namespace svla::hal::dds
