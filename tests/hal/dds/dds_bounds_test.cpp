// Bounded inputs: what svla reads is checked against the IDL's bounds before Fast CDR deserialises
// (allocates) it, readers hold a bounded history, each input topic is pinned to one writer, and
// request/reply drops replies that fail the caller's check (the session id). The network tests run
// in a private network namespace (tests/support/netns.h).
#include <gtest/gtest.h>

#include <fastcdr/exceptions/BadParamException.h>
#include <fastdds/dds/topic/TopicDataType.hpp>

#include <cstring>
#include <fstream>
#include <iterator>
#include <thread>
#include <vector>

#include "hal/dds/bounds.h"
#include "hal/dds/messages.h"
#include "hal/dds/names.h"
#include "hal/dds/service.h"
#include "tests/support/netns.h"
#include "tests/support/test_paths.h"

namespace svla::hal::dds {
namespace {

using namespace std::chrono_literals;
using eprosima::fastrtps::rtps::SerializedPayload_t;
using test::wait_until;

// Plain little-endian CDR, written by hand so that lengths can lie.
class CdrBuilder {
public:
    CdrBuilder() { bytes = {0x00, 0x01, 0x00, 0x00}; }  // CDR_LE encapsulation
    CdrBuilder& u32(std::uint32_t v) {
        align(4);
        for (int i = 0; i < 4; ++i) bytes.push_back(static_cast<std::uint8_t>(v >> (8 * i)));
        return *this;
    }
    CdrBuilder& string(const std::string& s) {
        u32(static_cast<std::uint32_t>(s.size() + 1));
        bytes.insert(bytes.end(), s.begin(), s.end());
        bytes.push_back(0);
        return *this;
    }
    CdrBuilder& raw(std::size_t n, std::uint8_t fill = 0xAB) {
        bytes.insert(bytes.end(), n, fill);
        return *this;
    }
    CdrBuilder& header(const std::string& frame_id = "front") { return u32(1).u32(2).string(frame_id); }
    std::vector<std::uint8_t> bytes;

private:
    void align(std::size_t a) {
        while ((bytes.size() - 4) % a) bytes.push_back(0);
    }
};

// A CompressedImage_ whose data_ sequence claims `count` bytes and carries `actual`.
std::vector<std::uint8_t> image_bytes(std::uint32_t count, std::size_t actual, const std::string& format = "jpeg") {
    CdrBuilder b;
    b.header().string(format).u32(count).raw(actual);
    return b.bytes;
}

template <class PubSubT>
std::vector<std::uint8_t> serialize(const typename PubSubT::type& sample) {
    PubSubT type;
    SerializedPayload_t payload(type.getSerializedSizeProvider(const_cast<typename PubSubT::type*>(&sample))());
    EXPECT_TRUE(type.serialize(const_cast<typename PubSubT::type*>(&sample), &payload));
    return std::vector<std::uint8_t>(payload.data, payload.data + payload.length);
}

TEST(DdsBounds, WhatSvlaWritesIsWithinTheBoundsUpToTheBound) {
    CompressedImageMsg image;
    image.format_("jpeg");
    image.data_().assign(kDefaultMaxImageBytes, 0x55);  // exactly the bound
    auto bytes = serialize<CompressedImageType>(image);
    EXPECT_TRUE(within_bounds<CompressedImageMsg>(bytes.data(), bytes.size()));
    // The hand-written CDR below is what Fast CDR writes (so the refusals test real layouts).
    CompressedImageMsg small;
    small.header_().stamp_().sec_(1);
    small.header_().stamp_().nanosec_(2);
    small.header_().frame_id_("front");
    small.format_("jpeg");
    small.data_().assign(10, 0xAB);
    EXPECT_EQ(serialize<CompressedImageType>(small), image_bytes(10, 10));

    JointStateMsg joints;
    fill_joint_state(arm::RobotModel::kFr3, arm::RobotState{}, std::chrono::system_clock::now(), &joints);
    bytes = serialize<JointStateType>(joints);
    EXPECT_TRUE(within_bounds<JointStateMsg>(bytes.data(), bytes.size()));

    InferPolicyRequestMsg request;
    request.session_id_(0x1234);
    request.instruction_(std::string(kMaxInstruction, 'x'));
    request.frames_().resize(kMaxRequestFrames);
    for (auto& f : request.frames_()) f.data_().assign(1000, 1), f.format_("jpeg");
    request.history_().resize(kMaxRequestHistory);
    for (auto& h : request.history_()) h.actions_().assign(kMaxChunkValues, 0.5f), h.action_token_ids_().assign(kMaxChunkTokens, 7);
    bytes = serialize<InferPolicyRequestType>(request);
    EXPECT_TRUE(within_bounds<InferPolicyRequestMsg>(bytes.data(), bytes.size()));

    InferPolicyResponseMsg reply;
    reply.error_(std::string(kMaxErrorText, 'e'));
    reply.chunk_().actions_().assign(35, 0.25f);
    bytes = serialize<InferPolicyResponseType>(reply);
    EXPECT_TRUE(within_bounds<InferPolicyResponseMsg>(bytes.data(), bytes.size()));

    BoolMsg stop;
    stop.data_(true);
    bytes = serialize<BoolType>(stop);
    EXPECT_TRUE(within_bounds<BoolMsg>(bytes.data(), bytes.size()));
    // Big-endian CDR is read too.
    std::vector<std::uint8_t> be = {0x00, 0x00, 0x00, 0x00, 0x01};
    EXPECT_TRUE(within_bounds<BoolMsg>(be.data(), be.size()));
}

// The fuzz target's seeds (tests/fuzz/corpus/dds_samples: a type byte, then the payload) are samples
// of today's types: within the bounds, deserialised, and serialised again to the same bytes — so a
// changed IDL (ActionChunk_.fallback_) is caught here, not by a fuzz run that starts from refused seeds.
template <class PubSubT>
void expect_seed_round_trips(const std::vector<std::uint8_t>& seed, const char* name) {
    using T = typename PubSubT::type;
    const std::uint8_t* data = seed.data() + 1;
    const std::size_t size = seed.size() - 1;
    EXPECT_TRUE(within_bounds<T>(data, size)) << name;
    Checked<PubSubT> type;
    SerializedPayload_t payload(static_cast<std::uint32_t>(size));
    std::memcpy(payload.data, data, size);
    payload.length = static_cast<std::uint32_t>(size);
    T sample;
    ASSERT_TRUE(type.deserialize(&payload, &sample)) << name;
    EXPECT_EQ(serialize<PubSubT>(sample), std::vector<std::uint8_t>(data, data + size)) << name;
}

TEST(DdsBounds, TheFuzzSeedsAreSamplesOfTheCurrentTypes) {
    for (int i = 0; i <= 8; ++i) {
        const std::string name = "seed0" + std::to_string(i);
        std::ifstream f(test::repo_root() + "/tests/fuzz/corpus/dds_samples/" + name, std::ios::binary);
        const std::vector<std::uint8_t> seed((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
        ASSERT_GT(seed.size(), 1u) << name;
        switch (seed[0]) {
            case 0: expect_seed_round_trips<BoolType>(seed, name.c_str()); break;
            case 1: expect_seed_round_trips<JointStateType>(seed, name.c_str()); break;
            case 2: expect_seed_round_trips<CompressedImageType>(seed, name.c_str()); break;
            case 3: expect_seed_round_trips<ActionChunkType>(seed, name.c_str()); break;
            case 4: expect_seed_round_trips<ExecutedActionType>(seed, name.c_str()); break;
            case 5: expect_seed_round_trips<ExecutiveStatusType>(seed, name.c_str()); break;
            case 6: expect_seed_round_trips<InferPolicyRequestType>(seed, name.c_str()); break;
            case 7: expect_seed_round_trips<InferPolicyResponseType>(seed, name.c_str()); break;
            default: ADD_FAILURE() << name << ": type byte " << int(seed[0]);
        }
    }
}

TEST(DdsBounds, OverTheBoundOrLyingLengthsAreRefusedBeforeDeserialising) {
    auto ok = image_bytes(10, 10);
    EXPECT_TRUE(within_bounds<CompressedImageMsg>(ok.data(), ok.size()));
    // One byte over the 1 MiB bound, all bytes present.
    auto over = image_bytes(kDefaultMaxImageBytes + 1, kDefaultMaxImageBytes + 1);
    EXPECT_FALSE(within_bounds<CompressedImageMsg>(over.data(), over.size()));
    // A count the payload does not carry.
    auto lying = image_bytes(1000, 10);
    EXPECT_FALSE(within_bounds<CompressedImageMsg>(lying.data(), lying.size()));
    // A format string over string<64>, a frame id over string<128>.
    auto format = image_bytes(4, 4, std::string(65, 'j'));
    EXPECT_FALSE(within_bounds<CompressedImageMsg>(format.data(), format.size()));
    CdrBuilder frame_id;
    frame_id.header(std::string(129, 'f')).string("jpeg").u32(0);
    EXPECT_FALSE(within_bounds<CompressedImageMsg>(frame_id.bytes.data(), frame_id.bytes.size()));
    // The allocation bomb: a 60-byte request claiming 4 M frames. Fast CDR alone would resize the
    // frames vector to 4 M CompressedImage_ (hundreds of MB) before finding the bytes missing.
    CdrBuilder bomb;
    bomb.u32(0).u32(0).u32(0).u32(0).u32(1).u32(2).string("go").u32(4'000'000).raw(16);
    EXPECT_FALSE(within_bounds<InferPolicyRequestMsg>(bomb.bytes.data(), bomb.bytes.size()));
    CdrBuilder five;  // one frame over the bound of 4
    five.u32(0).u32(0).u32(0).u32(0).u32(1).u32(2).string("go").u32(5);
    for (int i = 0; i < 5; ++i) five.header().string("jpeg").u32(0);
    five.u32(0);
    EXPECT_FALSE(within_bounds<InferPolicyRequestMsg>(five.bytes.data(), five.bytes.size()));
    // JointState: 17 names.
    CdrBuilder names;
    names.header("base").u32(17);
    for (int i = 0; i < 17; ++i) names.string("j");
    names.u32(0).u32(0).u32(0);
    EXPECT_FALSE(within_bounds<JointStateMsg>(names.bytes.data(), names.bytes.size()));
    // Not CDR at all, truncated, empty.
    std::vector<std::uint8_t> pl_cdr = {0x00, 0x03, 0x00, 0x00, 0x01};
    EXPECT_FALSE(within_bounds<BoolMsg>(pl_cdr.data(), pl_cdr.size()));
    EXPECT_FALSE(within_bounds<BoolMsg>(pl_cdr.data(), 4));
    EXPECT_FALSE(within_bounds<BoolMsg>(nullptr, 0));

    // Checked<> refuses them in deserialize() and counts them; a good one passes.
    Checked<CompressedImageType> checked;
    CompressedImageMsg out;
    const std::uint64_t before = oversized_samples<CompressedImageMsg>().load();
    SerializedPayload_t payload(static_cast<std::uint32_t>(over.size()));
    std::memcpy(payload.data, lying.data(), lying.size());
    payload.length = static_cast<std::uint32_t>(lying.size());
    EXPECT_FALSE(checked.deserialize(&payload, &out));
    std::memcpy(payload.data, ok.data(), ok.size());
    payload.length = static_cast<std::uint32_t>(ok.size());
    EXPECT_TRUE(checked.deserialize(&payload, &out));
    EXPECT_EQ(out.data_().size(), 10u);
    EXPECT_EQ(oversized_samples<CompressedImageMsg>().load(), before + 1);
}

TEST(DdsBounds, ABooleanOtherThanZeroOrOneIsRefusedNotThrown) {
    // Fast CDR throws BadParamException for it and fastddsgen's deserialize() does not catch that: one
    // such e-stop sample used to std::terminate svla-run from Fast DDS's listener thread.
    const std::vector<std::uint8_t> two = {0x00, 0x01, 0x00, 0x00, 0x02};
    EXPECT_FALSE(within_bounds<BoolMsg>(two.data(), two.size()));
    SerializedPayload_t payload(8);
    std::memcpy(payload.data, two.data(), two.size());
    payload.length = static_cast<std::uint32_t>(two.size());
    BoolMsg out;
    EXPECT_THROW((void)BoolType().deserialize(&payload, &out), eprosima::fastcdr::exception::BadParamException) << "Fast CDR as found";
    EXPECT_FALSE(Checked<BoolType>().deserialize(&payload, &out));
}

TEST(DdsBounds, AnEmptySequenceIsNotAligned) {
    // As Fast CDR writes it: no padding before the (absent) doubles of an empty sequence.
    JointStateMsg m;
    m.header_().frame_id_("base");
    m.name_().resize(1);
    m.name_()[0] = "j";
    m.position_() = {1.0, 2.0, 3.0};  // ends 4 bytes short of an 8-byte boundary before velocity's count
    auto bytes = serialize<JointStateType>(m);
    EXPECT_TRUE(within_bounds<JointStateMsg>(bytes.data(), bytes.size()));
    m.position_().clear();
    bytes = serialize<JointStateType>(m);
    EXPECT_TRUE(within_bounds<JointStateMsg>(bytes.data(), bytes.size()));
}

// A writer of raw bytes under a real type name: what a hostile or buggy peer can put on the wire.
struct RawSample {
    std::vector<std::uint8_t> bytes;
};
class RawType final : public eprosima::fastdds::dds::TopicDataType {
public:
    RawType(const char* type_name, std::uint32_t max_size) {
        setName(type_name);
        m_typeSize = max_size;
        m_isGetKeyDefined = false;
    }
    bool serialize(void* data, SerializedPayload_t* payload) override {
        const auto& b = static_cast<RawSample*>(data)->bytes;
        if (b.size() > payload->max_size) return false;
        std::memcpy(payload->data, b.data(), b.size());
        payload->length = static_cast<std::uint32_t>(b.size());
        payload->encapsulation = CDR_LE;
        return true;
    }
    bool deserialize(SerializedPayload_t*, void*) override { return false; }
    std::function<std::uint32_t()> getSerializedSizeProvider(void* data) override {
        return [data] { return static_cast<std::uint32_t>(static_cast<RawSample*>(data)->bytes.size()); };
    }
    void* createData() override { return new RawSample(); }
    void deleteData(void* data) override { delete static_cast<RawSample*>(data); }
    bool getKey(void*, eprosima::fastrtps::rtps::InstanceHandle_t*, bool) override { return false; }
};

TEST(DdsBounds, AnOversizedOrLyingFrameOnTheWireNeverReachesTheReader) {
    SVLA_REQUIRE_PRIVATE_NETWORK();
    SVLA_SKIP_TWO_PARTICIPANTS_UNDER_EMULATION();
    auto robot = Participant::create({.name = "robot", .udp_only = true});
    auto peer = Participant::create({.name = "hostile-camera", .udp_only = true});
    ASSERT_TRUE(robot.ok() && peer.ok());
    auto camera = Subscriber<CompressedImageType>::create(**robot, kFrontCameraTopic);
    ASSERT_TRUE(camera.ok()) << camera.message();
    const std::string type_name = CompressedImageType().getName();
    fdds::TypeSupport raw(new RawType(type_name.c_str(), 4u << 20));
    ASSERT_EQ(raw.register_type((*peer)->raw()), ReturnCode_t::RETCODE_OK);
    fdds::Topic* topic = (*peer)->raw()->create_topic(kFrontCameraTopic, type_name, fdds::TOPIC_QOS_DEFAULT);
    ASSERT_NE(topic, nullptr);
    fdds::DataWriter* writer = (*peer)->publisher()->create_datawriter(topic, writer_qos(QosProfile::kDefault));
    ASSERT_NE(writer, nullptr);
    ASSERT_TRUE(wait_until([&] { return (*camera)->matched_writers() > 0; }, 5s));
    std::this_thread::sleep_for(Requester<InferPolicyRequestType, InferPolicyResponseType>::kDiscoverySettle);

    const std::uint64_t dropped_before = oversized_samples<CompressedImageMsg>().load();
    RawSample over{image_bytes(kDefaultMaxImageBytes + 4096, kDefaultMaxImageBytes + 4096)};  // 1 MiB + 4 KiB, fragmented
    RawSample lying{image_bytes(1'000'000, 16)};
    RawSample good{image_bytes(16, 16)};
    ASSERT_TRUE(writer->write(&over));
    ASSERT_TRUE(writer->write(&lying));
    ASSERT_TRUE(writer->write(&good));
    const bool got_good = wait_until([&] { return (*camera)->received() > 0; }, 5s);
    std::this_thread::sleep_for(100ms);
    const CompressedImageMsg* latest = (*camera)->latest().take();
    std::printf("[ figures  ] hostile frames: %llu delivered (the good one: %s), %llu refused by the bounds check\n",
                (unsigned long long)(*camera)->received(), got_good ? "yes" : "no",
                (unsigned long long)(oversized_samples<CompressedImageMsg>().load() - dropped_before));
    EXPECT_TRUE(got_good);
    EXPECT_EQ((*camera)->received(), 1u) << "only the good frame may arrive";
    ASSERT_NE(latest, nullptr);
    EXPECT_EQ(latest->data_().size(), 16u);
    EXPECT_GE(oversized_samples<CompressedImageMsg>().load() - dropped_before, 1u) << "the lying frame is refused by the check";
    (*peer)->publisher()->delete_datawriter(writer);
}

TEST(DdsBounds, AnInputTopicIsPinnedToItsFirstWriter) {
    SVLA_REQUIRE_PRIVATE_NETWORK();
    SVLA_SKIP_TWO_PARTICIPANTS_UNDER_EMULATION();
    auto robot = Participant::create({.name = "robot"});
    auto first = Participant::create({.name = "camera"});
    auto second = Participant::create({.name = "another-camera"});
    ASSERT_TRUE(robot.ok() && first.ok() && second.ok());
    auto sub = Subscriber<CompressedImageType>::create(**robot, kFrontCameraTopic);
    auto pub1 = Publisher<CompressedImageType>::create(**first, kFrontCameraTopic);
    auto pub2 = Publisher<CompressedImageType>::create(**second, kFrontCameraTopic);
    ASSERT_TRUE(sub.ok() && pub1.ok() && pub2.ok());
    ASSERT_TRUE(wait_until([&] { return (*sub)->matched_writers() == 2 && (*pub1)->matched_readers() && (*pub2)->matched_readers(); }, 5s));
    std::this_thread::sleep_for(Requester<InferPolicyRequestType, InferPolicyResponseType>::kDiscoverySettle);
    CompressedImageMsg m;
    m.format_("jpeg");
    m.data_() = {1, 2, 3};
    m.header_().frame_id_("first");
    ASSERT_TRUE((*pub1)->write(m).ok());
    ASSERT_TRUE(wait_until([&] { return (*sub)->received() == 1; }, 5s));
    m.header_().frame_id_("second");
    for (int i = 0; i < 5; ++i) ASSERT_TRUE((*pub2)->write(m).ok());
    ASSERT_TRUE(wait_until([&] { return (*sub)->foreign_samples() == 5; }, 5s))
        << (*sub)->foreign_samples() << " foreign, " << (*sub)->received() << " received";
    EXPECT_EQ((*sub)->received(), 1u);
    EXPECT_STREQ((*sub)->latest().take()->header_().frame_id_().c_str(), "first");
    // The pinned writer goes: the next writer to deliver is pinned.
    pub1->reset();
    ASSERT_TRUE(wait_until([&] { return (*sub)->matched_writers() == 1; }, 5s));
    ASSERT_TRUE((*pub2)->write(m).ok());
    ASSERT_TRUE(wait_until([&] { return (*sub)->received() == 2; }, 5s));
    EXPECT_STREQ((*sub)->latest().take()->header_().frame_id_().c_str(), "second");
}

TEST(DdsBounds, RepliesThatFailTheSessionCheckAreDroppedAndTheCallWaits) {
    SVLA_REQUIRE_PRIVATE_NETWORK();
    SVLA_SKIP_TWO_PARTICIPANTS_UNDER_EMULATION();
    auto robot = Participant::create({.name = "robot"});
    auto server = Participant::create({.name = "server"});
    ASSERT_TRUE(robot.ok() && server.ok());
    using Req = Requester<InferPolicyRequestType, InferPolicyResponseType>;
    using Rep = Replier<InferPolicyRequestType, InferPolicyResponseType>;
    auto requester = Req::create(**robot, kInferPolicyService);
    auto replier = Rep::create(**server, kInferPolicyService);
    ASSERT_TRUE(requester.ok() && replier.ok());
    constexpr std::uint64_t kSession = 0xC0FFEE;
    (*requester)->set_reply_filter([](const InferPolicyResponseMsg& r) { return r.session_id_() == kSession; });
    ASSERT_TRUE((*requester)->wait_for_service(5s).ok());
    std::thread server_thread([&] {
        InferPolicyRequestMsg request;
        RequestId id;
        if (!(*replier)->take_request(&request, &id, 5s).ok()) return;
        InferPolicyResponseMsg reply;
        reply.request_id_(request.request_id_());
        reply.session_id_(request.session_id_() + 1);  // another session's reply for the same request id
        (void)(*replier)->send_reply(id, reply);
        std::this_thread::sleep_for(50ms);
        reply.session_id_(request.session_id_());
        reply.status_(42);
        (void)(*replier)->send_reply(id, reply);
    });
    InferPolicyRequestMsg request;
    request.session_id_(kSession);
    request.request_id_(1);
    InferPolicyResponseMsg reply;
    const Status s = (*requester)->call(request, &reply, 3s);
    server_thread.join();
    ASSERT_TRUE(s.ok()) << s.message();
    EXPECT_EQ(reply.session_id_(), kSession);
    EXPECT_EQ(reply.status_(), 42);
    EXPECT_EQ((*requester)->foreign_replies(), 1u);
}

}  // namespace
}  // namespace svla::hal::dds
