// svla DDS — typed publisher and subscriber over a Participant, for any fastddsgen PubSubType.
//
//   auto pub = Publisher<sensor_msgs::msg::dds_::JointState_PubSubType>::create(*participant, kJointStatesTopic);
//   pub->write(sample);
//
//   auto sub = Subscriber<sensor_msgs::msg::dds_::CompressedImage_PubSubType>::create(*participant, topic,
//                                                                                  QosProfile::kSensorData);
//   if (const auto* image = sub->latest().take()) { ... }   // newest sample, lock-free, no allocation
//
// The Fast DDS listener thread takes each sample straight into the back slot of a LatestValue triple
// buffer (no copy); a Reserve hook sizes the slots' sequences up front so that samples within the
// IDL's bounds deserialise without allocating. An optional callback sees every sample in the
// listener thread (the camera source copies frames into its own fixed buffers there).
#pragma once

#include <fastdds/dds/publisher/DataWriter.hpp>
#include <fastdds/dds/publisher/Publisher.hpp>
#include <fastdds/dds/subscriber/DataReader.hpp>
#include <fastdds/dds/subscriber/DataReaderListener.hpp>
#include <fastdds/dds/subscriber/SampleInfo.hpp>
#include <fastdds/dds/subscriber/Subscriber.hpp>
#include <atomic>
#include <functional>
#include <memory>
#include <mutex>
#include <string>

#include "hal/dds/bounds.h"
#include "kernels/base/latest_value.h"
#include "hal/dds/participant.h"

namespace svla::hal::dds {

// Which writers a Subscriber hears. kFirst pins the topic to the first writer whose sample arrives:
// samples of any other writer are dropped (counted in foreign_samples()) until the pinned writer
// unmatches (gone, or its lease expired), after which the next writer to deliver is pinned. With
// DDS-Security the permissions already restrict who may write; the pin also keeps two authorised
// writers (two camera nodes started by mistake) from interleaving. kAny hears every writer — for the
// e-stop, which only ever stops the robot.
enum class WriterPin : std::uint8_t { kFirst, kAny };

// Reserve<T>::reserve(sample) may preallocate a sample's sequences; the default does nothing.
template <class T>
struct Reserve {
    static void reserve(T&) {}
};

template <class PubSubT>
class Publisher {
public:
    using Sample = typename PubSubT::type;

    static Result<std::unique_ptr<Publisher>> create(Participant& participant, const std::string& topic_name,
                                                     QosProfile profile = QosProfile::kDefault) {
        SVLA_ASSIGN_OR_RETURN(fdds::Topic * topic, participant.topic(topic_name, fdds::TypeSupport(new Checked<PubSubT>())));
        fdds::DataWriter* writer = participant.publisher()->create_datawriter(topic, writer_qos(profile));
        if (!writer) return Error::make(ErrorCode::kIo, "DDS: Fast DDS could not create a writer on '%s'", topic_name.c_str());
        return std::unique_ptr<Publisher>(new Publisher(participant, writer, topic_name));
    }
    ~Publisher() { participant_.publisher()->delete_datawriter(writer_); }
    Publisher(const Publisher&) = delete;
    Publisher& operator=(const Publisher&) = delete;

    Status write(const Sample& sample) {
        if (!writer_->write(const_cast<Sample*>(&sample))) return Error::make(ErrorCode::kIo, "DDS write on '%s' failed", topic_.c_str());
        written_.fetch_add(1, std::memory_order_relaxed);
        return Status();
    }
    // Write with RTPS write parameters (request/reply identities).
    Status write(const Sample& sample, eprosima::fastrtps::rtps::WriteParams& params) {
        if (!writer_->write(const_cast<Sample*>(&sample), params)) {
            return Error::make(ErrorCode::kIo, "DDS write on '%s' failed", topic_.c_str());
        }
        written_.fetch_add(1, std::memory_order_relaxed);
        return Status();
    }

    // Readers currently matched (discovery is asynchronous: wait for this before the first write when
    // the first samples matter — a VOLATILE writer does not keep samples for late readers).
    int matched_readers() const {
        fdds::PublicationMatchedStatus status;
        writer_->get_publication_matched_status(status);
        return status.current_count;
    }
    // Any thread may read the count while another writes (telemetry writes on the observer's thread).
    std::uint64_t written() const { return written_.load(std::memory_order_relaxed); }
    const std::string& topic() const { return topic_; }
    fdds::DataWriter* raw() { return writer_; }

private:
    Publisher(Participant& participant, fdds::DataWriter* writer, std::string topic)
        : participant_(participant), writer_(writer), topic_(std::move(topic)) {}
    Participant& participant_;
    fdds::DataWriter* writer_;
    std::string topic_;
    std::atomic<std::uint64_t> written_{0};
};

template <class PubSubT>
class Subscriber : private fdds::DataReaderListener {
public:
    using Sample = typename PubSubT::type;
    // Called in the Fast DDS listener thread for every valid sample, before it is handed off.
    using Callback = std::function<void(const Sample&, const fdds::SampleInfo&)>;

    static Result<std::unique_ptr<Subscriber>> create(Participant& participant, const std::string& topic_name,
                                                      QosProfile profile = QosProfile::kDefault, Callback callback = {},
                                                      WriterPin pin = WriterPin::kFirst) {
        SVLA_ASSIGN_OR_RETURN(fdds::Topic * topic, participant.topic(topic_name, fdds::TypeSupport(new Checked<PubSubT>())));
        std::unique_ptr<Subscriber> s(new Subscriber(participant, topic_name, std::move(callback)));
        s->pin_ = pin;
        for (Sample& slot : s->latest_.slots()) Reserve<Sample>::reserve(slot);
        s->reader_ = participant.subscriber()->create_datareader(topic, reader_qos(profile), s.get());
        if (!s->reader_) return Error::make(ErrorCode::kIo, "DDS: Fast DDS could not create a reader on '%s'", topic_name.c_str());
        return s;
    }
    ~Subscriber() override {
        if (reader_) {
            reader_->set_listener(nullptr);
            participant_.subscriber()->delete_datareader(reader_);
        }
    }
    Subscriber(const Subscriber&) = delete;
    Subscriber& operator=(const Subscriber&) = delete;

    // Newest sample handoff (consumer side: latest().take()).
    LatestValue<Sample>& latest() { return latest_; }
    std::uint64_t received() const { return received_.load(std::memory_order_relaxed); }
    // Samples dropped because another writer holds the pin (WriterPin::kFirst).
    std::uint64_t foreign_samples() const { return foreign_.load(std::memory_order_relaxed); }
    int matched_writers() const {
        fdds::SubscriptionMatchedStatus status;
        reader_->get_subscription_matched_status(status);
        return status.current_count;
    }
    const std::string& topic() const { return topic_; }

private:
    Subscriber(Participant& participant, std::string topic, Callback callback)
        : participant_(participant), topic_(std::move(topic)), callback_(std::move(callback)) {}

    // Listener threads: true when `writer` holds (or now takes) the pin.
    bool pinned_to(const eprosima::fastrtps::rtps::GUID_t& writer) {
        if (pin_ == WriterPin::kAny) return true;
        std::lock_guard<std::mutex> lock(pin_mutex_);
        if (!pinned_) pinned_writer_ = writer, pinned_ = true;
        return writer == pinned_writer_;
    }
    void on_subscription_matched(fdds::DataReader*, const fdds::SubscriptionMatchedStatus& status) override {
        if (status.current_count_change >= 0) return;
        std::lock_guard<std::mutex> lock(pin_mutex_);
        if (pinned_ && status.last_publication_handle == fdds::InstanceHandle_t(pinned_writer_)) pinned_ = false;
    }

    void on_data_available(fdds::DataReader* reader) override {
        fdds::SampleInfo info;
        while (reader->take_next_sample(&latest_.back(), &info) == ReturnCode_t::RETCODE_OK) {
            if (!info.valid_data) continue;
            if (!pinned_to(info.sample_identity.writer_guid())) {
                foreign_.fetch_add(1, std::memory_order_relaxed);
                continue;
            }
            received_.fetch_add(1, std::memory_order_relaxed);
            if (callback_) callback_(latest_.back(), info);
            latest_.publish();
        }
    }

    Participant& participant_;
    std::string topic_;
    Callback callback_;
    fdds::DataReader* reader_ = nullptr;
    LatestValue<Sample> latest_;
    std::atomic<std::uint64_t> received_{0}, foreign_{0};
    WriterPin pin_ = WriterPin::kFirst;
    std::mutex pin_mutex_;
    eprosima::fastrtps::rtps::GUID_t pinned_writer_;
    bool pinned_ = false;
};

}  // namespace svla::hal::dds
