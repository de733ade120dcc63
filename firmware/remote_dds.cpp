// svla executive — remote inference over DDS request/reply (ROS 2 service /svla/infer_policy):
// the robot side (a PolicyBackend that asks a server for each chunk, with a deadline) and the server
// side (svla-run --role policy-server). See telemetry.h.
//
// Robot: each step sends the newest frames (JPEG bytes as sensor_msgs/CompressedImage, one per view)
// and the instruction, with an absolute deadline = now + policy.remote.deadline_ms, and waits until
// then. No reply in time (server late, busy or gone) → kTimeout: the worker reports it and no chunk
// comes, so the control loop's watchdog finishes the current chunk and holds — the same behaviour as
// a late local policy. A server that is not matched at all fails at once with the same error kind.
// The robot numbers the chunks itself, so a restarted server cannot replay old ids.
//
// Server: takes requests, drops those already past their deadline, checks each frame is a JPEG,
// runs its backend (the local runtime Policy, or replay) and replies with the chunk and its timings.
// The request carries no history: the server's policy keeps its own (one robot per server).
#include <chrono>
#include <cstring>
#include <random>
#include <thread>

#include "firmware/telemetry.h"
#include "hal/dds/messages.h"
#include "hal/dds/service.h"

namespace svla::firmware {
namespace {

using namespace hal::dds;
using InferRequester = Requester<InferPolicyRequestType, InferPolicyResponseType>;
using InferReplier = Replier<InferPolicyRequestType, InferPolicyResponseType>;

std::int64_t steady_ns() {
    return std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

class RemoteBackend final : public PolicyBackend {
public:
    Status init(const ExecutiveConfig& c, Participant& p) {
        deadline_ns_ = static_cast<std::int64_t>(c.remote_deadline_ms * 1e6);
        instruction_ = c.instruction;
        SVLA_ASSIGN_OR_RETURN(requester_, InferRequester::create(p, c.remote_service));
        if (c.remote_connect_ms > 0) {
            Status s = requester_->wait_for_service(std::chrono::milliseconds(static_cast<long>(c.remote_connect_ms)));
            if (!s.ok()) return s.error().with_context("remote policy (start svla-run --role policy-server)");
        }
        // Reserve the request's frames and the reply's chunk once.
        request_.frames_().resize(c.cameras.size());
        for (std::size_t i = 0; i < c.cameras.size(); ++i) {
            Reserve<CompressedImageMsg>::reserve(request_.frames_()[i]);
            request_.frames_()[i].data_().reserve(c.frame_bytes);
            request_.frames_()[i].header_().frame_id_() = c.cameras[i].name;
            request_.frames_()[i].format_() = "jpeg";
        }
        request_.instruction_() = instruction_;
        // A fresh random session per robot start: a reply must carry it, so no reply of an earlier run,
        // another robot or a replay of recorded traffic is ever executed.
        std::random_device entropy;
        session_id_ = (std::uint64_t(entropy()) << 32 | entropy()) | 1;
        request_.session_id_(session_id_);
        requester_->set_reply_filter([session = session_id_](const InferPolicyResponseMsg& r) { return r.session_id_() == session; });
        Reserve<InferPolicyResponseMsg>::reserve(reply_);
        return Status();
    }

    const char* name() const override { return "remote"; }
    int chunk_steps() const override { return steps_; }
    const char* instruction() const override { return instruction_.c_str(); }

    Status step(const Observation& obs, ActionChunk* out) override {
        if (!requester_->service_available())
            return Error(ErrorCode::kTimeout, "remote policy: no policy server matched on DDS (gone, or not started)");
        const std::int64_t t0 = steady_ns();
        request_.request_id_(++request_id_);
        request_.deadline_(to_ros_time(std::chrono::system_clock::now() + std::chrono::nanoseconds(deadline_ns_)));
        const int views = obs.frames ? obs.frames->n_views : 0;
        if (static_cast<std::size_t>(views) != request_.frames_().size())
            return Error::make(ErrorCode::kInternal, "remote policy: %d views, %zu reserved", views, request_.frames_().size());
        for (int i = 0; i < views; ++i) {
            const hal::camera::Frame& f = obs.frames->views[i];
            CompressedImageMsg& m = request_.frames_()[i];
            m.header_().stamp_(to_ros_time(std::chrono::system_clock::now()));
            m.data_().assign(f.data(), f.data() + f.size());
        }
        Status s = requester_->call(request_, &reply_, std::chrono::nanoseconds(deadline_ns_));
        if (!s.ok()) return s.error().with_context("remote policy");
        if (reply_.session_id_() != session_id_)
            return Error::make(ErrorCode::kCorrupt, "remote policy: reply of session %016llx, this robot's is %016llx (dropped)",
                               (unsigned long long)reply_.session_id_(), (unsigned long long)session_id_);
        if (reply_.request_id_() != request_id_)
            return Error::make(ErrorCode::kCorrupt, "remote policy: reply for request %llu, expected %llu",
                               (unsigned long long)reply_.request_id_(), (unsigned long long)request_id_);
        if (reply_.status_() != 0)
            return Error::make(ErrorCode::kDevice, "remote policy server: %s", reply_.error_().c_str());
        const ActionChunkMsg& c = reply_.chunk_();
        if (c.dims_() != kActionDims || c.steps_() < 1 || c.steps_() > kMaxChunkSteps || c.actions_().size() != c.steps_() * c.dims_())
            return Error::make(ErrorCode::kCorrupt, "remote policy: chunk of %u x %u with %zu values", c.steps_(), c.dims_(),
                               c.actions_().size());
        out->steps = static_cast<int>(c.steps_());
        steps_ = out->steps;
        for (int st = 0; st < out->steps; ++st)
            for (int d = 0; d < kActionDims; ++d) out->actions[st][d] = c.actions_()[st * kActionDims + d];
        out->chunk_id = ++chunk_id_;
        out->n_stages = 0;
        out->n_tokens = static_cast<int>(c.action_token_ids_().size());
        // The server's decode fell back: the chunk is flagged here as a local one would be, so
        // policy.on_fallback_chunk decides for remote chunks too (hold by default).
        out->fallback = c.fallback_();
        if (out->fallback == 0) out->fallback_reason[0] = '\0';
        else if (c.fallback_reason_().size() == 0)
            std::snprintf(out->fallback_reason, sizeof out->fallback_reason, "remote flags 0x%x", out->fallback);
        else std::snprintf(out->fallback_reason, sizeof out->fallback_reason, "%s", c.fallback_reason_().c_str());
        if (c.prefill_ms_() > 0) out->add_stage(Stage::kServerPrefill, c.prefill_ms_());
        if (c.decode_ms_() > 0) out->add_stage(Stage::kServerDecode, c.decode_ms_());
        out->add_stage(Stage::kServer, c.total_ms_());
        out->add_stage(Stage::kRoundtrip, (steady_ns() - t0) * 1e-6);
        std::snprintf(out->source, sizeof out->source, "remote #%llu", (unsigned long long)request_id_);
        return Status();
    }

private:
    std::unique_ptr<InferRequester> requester_;
    InferPolicyRequestMsg request_;
    InferPolicyResponseMsg reply_;
    std::string instruction_;
    std::int64_t deadline_ns_ = 0;
    std::uint64_t session_id_ = 0, request_id_ = 0, chunk_id_ = 0;
    int steps_ = 0;
};

}  // namespace

Result<std::unique_ptr<PolicyBackend>> create_remote_backend(const ExecutiveConfig& c, Participant& participant) {
    std::unique_ptr<RemoteBackend> b(new RemoteBackend());
    SVLA_TRY(b->init(c, participant));
    return std::unique_ptr<PolicyBackend>(std::move(b));
}

Status serve_policy(const ExecutiveConfig& c, Participant& participant, PolicyBackend& backend, const std::atomic<bool>& stop,
                    std::FILE* out) {
    SVLA_ASSIGN_OR_RETURN(auto replier, InferReplier::create(participant, c.remote_service));
    InferPolicyRequestMsg request;
    InferPolicyResponseMsg reply;
    Reserve<InferPolicyResponseMsg>::reserve(reply);
    FrameSet frames;
    frames.reserve(kMaxViews, c.frame_bytes);
    ActionChunk chunk;
    std::uint64_t served = 0, expired = 0, failed = 0;
    double total_ms = 0;
    std::fprintf(out, "svla-run policy server: %s backend (K = %d) on DDS service /%s (rq/%sRequest, rr/%sReply), domain %d\n",
                 backend.name(), backend.chunk_steps(), c.remote_service.c_str(), c.remote_service.c_str(), c.remote_service.c_str(),
                 c.dds_domain);
    std::fflush(out);
    auto next_report = std::chrono::steady_clock::now() + std::chrono::seconds(5);
    while (!stop.load(std::memory_order_acquire)) {
        RequestId id;
        Status got = replier->take_request(&request, &id, std::chrono::milliseconds(100));
        if (std::chrono::steady_clock::now() > next_report) {
            next_report += std::chrono::seconds(5);
            std::fprintf(out, "policy server: %llu served, %llu expired, %llu failed; mean %.2f ms\n", (unsigned long long)served,
                         (unsigned long long)expired, (unsigned long long)failed, served ? total_ms / served : 0.0);
            std::fflush(out);
        }
        if (!got.ok()) continue;
        if (from_ros_time(request.deadline_()) < std::chrono::system_clock::now()) {
            ++expired;  // the robot has given up on it already
            continue;
        }
        const std::int64_t t0 = steady_ns();
        reply.session_id_(request.session_id_());  // the robot drops replies of any other session
        reply.request_id_(request.request_id_());
        reply.status_(0);
        reply.error_() = "";
        Status s;
        frames.n_views = static_cast<int>(std::min<std::size_t>(request.frames_().size(), kMaxViews));
        for (int i = 0; i < frames.n_views && s.ok(); ++i) {
            const CompressedImageMsg& m = request.frames_()[i];
            s = frames.views[i].assign(m.data_().data(), m.data_().size(), m.header_().frame_id_().c_str());
            if (s.ok()) {
                auto h = hal::camera::check_jpeg(frames.views[i].data(), frames.views[i].size());
                if (!h.ok()) s = h.error().with_context("frame %d ('%s')", i, m.header_().frame_id_().c_str());
            }
            frames.status[i] = s;
        }
        Observation obs;
        obs.id = request.request_id_();
        obs.stamp_ns = t0;
        obs.frames = &frames;
        if (s.ok()) s = backend.step(obs, &chunk);
        ActionChunkMsg& m = reply.chunk_();
        if (s.ok()) {
            m.chunk_id_(chunk.chunk_id);
            m.observation_id_(request.request_id_());
            m.steps_(static_cast<std::uint32_t>(chunk.steps));
            m.dims_(kActionDims);
            m.actions_().clear();
            for (int st = 0; st < chunk.steps; ++st)
                for (int d = 0; d < kActionDims; ++d) m.actions_().push_back(chunk.actions[st][d]);
            m.prefill_ms_(chunk.prefill_ms());
            m.decode_ms_(chunk.decode_ms());
            m.total_ms_((steady_ns() - t0) * 1e-6);
            m.fallback_(chunk.fallback);
            m.fallback_reason_() = chunk.fallback ? chunk.fallback_reason : "";
            ++served;
            total_ms += m.total_ms_();
        } else {
            ++failed;
            reply.status_(static_cast<std::int32_t>(s.code()));
            reply.error_() = s.message();  // fixed_string<256> keeps the first 256 characters
            m.steps_(0);
            m.actions_().clear();
            m.fallback_(0);
            m.fallback_reason_() = "";
        }
        Status sent = replier->send_reply(id, reply);
        if (!sent.ok()) std::fprintf(out, "policy server: reply: %s\n", sent.message());
    }
    std::fprintf(out, "policy server: stopped; %llu served, %llu expired, %llu failed; mean %.2f ms\n", (unsigned long long)served,
                 (unsigned long long)expired, (unsigned long long)failed, served ? total_ms / served : 0.0);
    return Status();
}

}  // namespace svla::firmware
