// svla DDS — request/reply over two topics, the way ROS 2 services travel over DDS.
//
// rmw_fastrtps writes a request on "rq/<service>Request"; the server answers on "rr/<service>Reply"
// with the reply's related_sample_identity set to the request's sample identity, and the client
// matches replies by it (ros2/rmw_fastrtps rmw_fastrtps_shared_cpp/src/rmw_response.cpp,
// rmw_request.cpp). svla does the same with Fast DDS's WriteParams, so the ids ride in the RTPS
// header and need no field in the payload.
//
//   Requester: one call at a time, blocking with a timeout (the policy worker's thread, never the
//              control loop). A reply that arrives after its call timed out is dropped and counted.
//              Replies are pinned to one replier: the first whose reply is taken, until it
//              unmatches; replies from any other writer are dropped (foreign_replies()). The caller
//              adds a session id to its payload (InferPolicy: session_id_) and checks it.
//   Replier:   take_request() with a timeout, then send_reply() for that request's id.
#pragma once

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <functional>
#include <mutex>
#include <thread>
#include <string>

#include "hal/dds/names.h"
#include "hal/dds/topic.h"

namespace svla::hal::dds {

using RequestId = eprosima::fastrtps::rtps::SampleIdentity;

inline std::string request_topic(const std::string& service) { return kRequestTopicPrefix + service + kRequestTopicSuffix; }
inline std::string reply_topic(const std::string& service) { return kReplyTopicPrefix + service + kReplyTopicSuffix; }

template <class ReqPubSub, class RepPubSub>
class Requester : private fdds::DataReaderListener {
public:
    using Request = typename ReqPubSub::type;
    using Reply = typename RepPubSub::type;

    static Result<std::unique_ptr<Requester>> create(Participant& participant, const std::string& service) {
        std::unique_ptr<Requester> r(new Requester(participant, service));
        SVLA_ASSIGN_OR_RETURN(r->writer_, Publisher<ReqPubSub>::create(participant, request_topic(service), QosProfile::kServices));
        SVLA_ASSIGN_OR_RETURN(fdds::Topic * topic, participant.topic(reply_topic(service), fdds::TypeSupport(new Checked<RepPubSub>())));
        Reserve<Reply>::reserve(r->incoming_);
        r->reader_ = participant.subscriber()->create_datareader(topic, reader_qos(QosProfile::kServices), r.get());
        if (!r->reader_) return Error::make(ErrorCode::kIo, "DDS: could not create the reply reader of '%s'", service.c_str());
        return r;
    }
    ~Requester() override {
        if (reader_) {
            reader_->set_listener(nullptr);
            participant_.subscriber()->delete_datareader(reader_);
        }
    }

    // True once a replier is matched both ways (requests reach it, its replies reach us).
    bool service_available() const {
        fdds::SubscriptionMatchedStatus status;
        reader_->get_subscription_matched_status(status);
        return writer_->matched_readers() > 0 && status.current_count > 0;
    }
    // Waits up to `timeout` for service_available(), then kDiscoverySettle more. Discovery is
    // asymmetric: we can match the replier's request reader before it has matched our request writer,
    // and a VOLATILE reader skips what a writer sent before it matched, so a request sent at once can
    // be lost (seen over UDP: the first of 30 calls). The replier processes our endpoints' SEDP
    // announcements within a few ms of us processing its own on loopback; the settle covers that.
    Status wait_for_service(std::chrono::milliseconds timeout) const {
        const auto until = std::chrono::steady_clock::now() + timeout;
        while (!service_available()) {
            if (std::chrono::steady_clock::now() >= until) {
                return Error::make(ErrorCode::kTimeout, "DDS service '%s': no replier matched within %lld ms",
                                   service_.c_str(), static_cast<long long>(timeout.count()));
            }
            std::this_thread::sleep_for(std::chrono::milliseconds(5));
        }
        std::this_thread::sleep_for(kDiscoverySettle);
        return Status();
    }
    static constexpr std::chrono::milliseconds kDiscoverySettle{200};

    // Sends `request` and waits for its reply until `timeout`; kTimeout when none came in time.
    Status call(const Request& request, Reply* reply, std::chrono::nanoseconds timeout) {
        eprosima::fastrtps::rtps::WriteParams params;
        {
            std::lock_guard<std::mutex> lock(mutex_);
            pending_ = reply;
            answered_ = false;
        }
        SVLA_TRY(writer_->write(request, params));
        std::unique_lock<std::mutex> lock(mutex_);
        pending_id_ = params.sample_identity();
        has_pending_id_ = true;
        matched_early();
        const bool ok = cv_.wait_for(lock, timeout, [&] { return answered_; });
        pending_ = nullptr;
        has_pending_id_ = false;
        if (!ok) {
            ++timeouts_;
            return Error::make(ErrorCode::kTimeout, "DDS service '%s': no reply within %.1f ms", service_.c_str(),
                               std::chrono::duration<double, std::milli>(timeout).count());
        }
        return Status();
    }

    std::uint64_t timeouts() const { return timeouts_; }
    std::uint64_t stale_replies() const { return stale_.load(std::memory_order_relaxed); }
    std::uint64_t foreign_replies() const { return foreign_.load(std::memory_order_relaxed); }
    // A check every reply must pass before it can answer a call (e.g. its session id); one that fails
    // is dropped like a foreign reply and the call keeps waiting. Set before the first call.
    void set_reply_filter(std::function<bool(const Reply&)> accept) { accept_ = std::move(accept); }

private:
    Requester(Participant& participant, std::string service) : participant_(participant), service_(std::move(service)) {}

    // A reply can overtake the write() call's return on the same host; keep it until the id is known.
    void matched_early() {
        if (early_ && early_id_ == pending_id_ && pending_) {
            std::swap(*pending_, early_reply_);
            answered_ = true;
        }
        early_ = false;
    }

    void on_subscription_matched(fdds::DataReader*, const fdds::SubscriptionMatchedStatus& status) override {
        if (status.current_count_change >= 0) return;
        std::lock_guard<std::mutex> lock(mutex_);
        if (pinned_ && status.last_publication_handle == fdds::InstanceHandle_t(replier_)) pinned_ = false;
    }

    void on_data_available(fdds::DataReader* reader) override {
        fdds::SampleInfo info;
        while (reader->take_next_sample(&incoming_, &info) == ReturnCode_t::RETCODE_OK) {
            if (!info.valid_data) continue;
            std::lock_guard<std::mutex> lock(mutex_);
            const eprosima::fastrtps::rtps::GUID_t writer = info.sample_identity.writer_guid();
            if (!pinned_) replier_ = writer, pinned_ = true;
            if (writer != replier_ || (accept_ && !accept_(incoming_))) {
                ++foreign_;
                continue;
            }
            if (pending_ && has_pending_id_ && info.related_sample_identity == pending_id_) {
                std::swap(*pending_, incoming_);
                answered_ = true;
                cv_.notify_all();
            } else if (pending_ && !has_pending_id_) {
                std::swap(early_reply_, incoming_);
                early_id_ = info.related_sample_identity;
                early_ = true;
            } else {
                ++stale_;
            }
        }
    }

    Participant& participant_;
    std::string service_;
    std::unique_ptr<Publisher<ReqPubSub>> writer_;
    fdds::DataReader* reader_ = nullptr;
    std::mutex mutex_;
    std::condition_variable cv_;
    Reply incoming_{}, early_reply_{};
    Reply* pending_ = nullptr;
    RequestId pending_id_, early_id_;
    bool has_pending_id_ = false, answered_ = false, early_ = false;
    std::function<bool(const Reply&)> accept_;
    eprosima::fastrtps::rtps::GUID_t replier_;  // the pinned replier's reply writer
    bool pinned_ = false;
    std::uint64_t timeouts_ = 0;                          // the caller's thread only
    std::atomic<std::uint64_t> stale_{0}, foreign_{0};   // the listener's, read by anyone
};

template <class ReqPubSub, class RepPubSub>
class Replier {
public:
    using Request = typename ReqPubSub::type;
    using Reply = typename RepPubSub::type;

    static Result<std::unique_ptr<Replier>> create(Participant& participant, const std::string& service) {
        std::unique_ptr<Replier> r(new Replier(participant, service));
        SVLA_ASSIGN_OR_RETURN(fdds::Topic * topic, participant.topic(request_topic(service), fdds::TypeSupport(new Checked<ReqPubSub>())));
        r->reader_ = participant.subscriber()->create_datareader(topic, reader_qos(QosProfile::kServices));
        if (!r->reader_) return Error::make(ErrorCode::kIo, "DDS: could not create the request reader of '%s'", service.c_str());
        SVLA_ASSIGN_OR_RETURN(r->writer_, Publisher<RepPubSub>::create(participant, reply_topic(service), QosProfile::kServices));
        return r;
    }
    ~Replier() {
        if (reader_) participant_.subscriber()->delete_datareader(reader_);
    }

    // The next request and its id, waiting up to `timeout`; kTimeout when none arrived.
    Status take_request(Request* request, RequestId* id, std::chrono::nanoseconds timeout) {
        const auto until = std::chrono::steady_clock::now() + timeout;
        for (;;) {
            fdds::SampleInfo info;
            if (reader_->take_next_sample(request, &info) == ReturnCode_t::RETCODE_OK) {
                if (!info.valid_data) continue;
                *id = info.sample_identity;
                return Status();
            }
            const auto left = until - std::chrono::steady_clock::now();
            if (left <= std::chrono::nanoseconds(0)) {
                return Error::make(ErrorCode::kTimeout, "DDS service '%s': no request", service_.c_str());
            }
            const auto ns = std::chrono::duration_cast<std::chrono::nanoseconds>(left).count();
            reader_->wait_for_unread_message(eprosima::fastrtps::Duration_t(static_cast<int32_t>(ns / 1000000000),
                                                                             static_cast<uint32_t>(ns % 1000000000)));
        }
    }

    Status send_reply(const RequestId& id, const Reply& reply) {
        eprosima::fastrtps::rtps::WriteParams params;
        params.related_sample_identity(id);
        return writer_->write(reply, params);
    }

    bool client_available() const { return writer_->matched_readers() > 0; }

private:
    Replier(Participant& participant, std::string service) : participant_(participant), service_(std::move(service)) {}
    Participant& participant_;
    std::string service_;
    fdds::DataReader* reader_ = nullptr;
    std::unique_ptr<Publisher<RepPubSub>> writer_;
};

}  // namespace svla::hal::dds
