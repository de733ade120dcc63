// svla DDS — participant and QoS. See participant.h.
#include "hal/dds/participant.h"

#include <fastdds/dds/publisher/Publisher.hpp>
#include <fastdds/dds/subscriber/Subscriber.hpp>
#include <fastdds/dds/topic/TopicDescription.hpp>
#include <fastdds/rtps/transport/UDPv4TransportDescriptor.h>
#include <fastdds/rtps/transport/shared_mem/SharedMemTransportDescriptor.h>

namespace svla::hal::dds {
namespace {

const char* return_code_name(const ReturnCode_t& rc) {
    switch (rc()) {
        case ReturnCode_t::RETCODE_OK: return "OK";
        case ReturnCode_t::RETCODE_ERROR: return "ERROR";
        case ReturnCode_t::RETCODE_UNSUPPORTED: return "UNSUPPORTED";
        case ReturnCode_t::RETCODE_BAD_PARAMETER: return "BAD_PARAMETER";
        case ReturnCode_t::RETCODE_PRECONDITION_NOT_MET: return "PRECONDITION_NOT_MET";
        case ReturnCode_t::RETCODE_OUT_OF_RESOURCES: return "OUT_OF_RESOURCES";
        case ReturnCode_t::RETCODE_NOT_ENABLED: return "NOT_ENABLED";
        case ReturnCode_t::RETCODE_IMMUTABLE_POLICY: return "IMMUTABLE_POLICY";
        case ReturnCode_t::RETCODE_INCONSISTENT_POLICY: return "INCONSISTENT_POLICY";
        case ReturnCode_t::RETCODE_ALREADY_DELETED: return "ALREADY_DELETED";
        case ReturnCode_t::RETCODE_TIMEOUT: return "TIMEOUT";
        case ReturnCode_t::RETCODE_NO_DATA: return "NO_DATA";
        case ReturnCode_t::RETCODE_ILLEGAL_OPERATION: return "ILLEGAL_OPERATION";
        default: return "unknown return code";
    }
}

struct QosParts {
    fdds::ReliabilityQosPolicyKind reliability;
    fdds::DurabilityQosPolicyKind durability;
    int depth;
};
QosParts qos_parts(QosProfile profile) {
    switch (profile) {
        case QosProfile::kSensorData: return {fdds::BEST_EFFORT_RELIABILITY_QOS, fdds::VOLATILE_DURABILITY_QOS, 5};
        case QosProfile::kLatched: return {fdds::RELIABLE_RELIABILITY_QOS, fdds::TRANSIENT_LOCAL_DURABILITY_QOS, 1};
        case QosProfile::kServices:
        case QosProfile::kDefault: break;
    }
    return {fdds::RELIABLE_RELIABILITY_QOS, fdds::VOLATILE_DURABILITY_QOS, 10};
}

}  // namespace

const char* qos_profile_name(QosProfile profile) {
    switch (profile) {
        case QosProfile::kDefault: return "default (RELIABLE, KEEP_LAST 10, VOLATILE)";
        case QosProfile::kSensorData: return "sensor data (BEST_EFFORT, KEEP_LAST 5, VOLATILE)";
        case QosProfile::kLatched: return "latched (RELIABLE, KEEP_LAST 1, TRANSIENT_LOCAL)";
        case QosProfile::kServices: return "services (RELIABLE, KEEP_LAST 10, VOLATILE)";
    }
    return "unknown";
}

// Readers and writers take the same policies; both QoS classes have the same accessors.
template <class EndpointQos>
EndpointQos endpoint_qos(EndpointQos qos, QosProfile profile) {
    const QosParts p = qos_parts(profile);
    qos.reliability().kind = p.reliability;
    qos.durability().kind = p.durability;
    qos.history().kind = fdds::KEEP_LAST_HISTORY_QOS;
    qos.history().depth = p.depth;
    // Samples are reused in place; the endpoint's history keeps its payloads preallocated.
    qos.endpoint().history_memory_policy = eprosima::fastrtps::rtps::PREALLOCATED_WITH_REALLOC_MEMORY_MODE;
    return qos;
}

fdds::DataWriterQos writer_qos(QosProfile profile) { return endpoint_qos(fdds::DataWriterQos(fdds::DATAWRITER_QOS_DEFAULT), profile); }
fdds::DataReaderQos reader_qos(QosProfile profile) { return endpoint_qos(fdds::DataReaderQos(fdds::DATAREADER_QOS_DEFAULT), profile); }

Status dds_status(const ReturnCode_t& rc, const char* what, const std::string& topic) {
    if (rc == ReturnCode_t::RETCODE_OK) return Status();
    const ErrorCode code = rc == ReturnCode_t::RETCODE_TIMEOUT ? ErrorCode::kTimeout : ErrorCode::kIo;
    return Error::make(code, "DDS %s on '%s': Fast DDS said %s", what, topic.c_str(), return_code_name(rc));
}

Result<std::unique_ptr<Participant>> Participant::create(const ParticipantOptions& options) {
    // Start from the factory's default, which honours a Fast DDS XML profile named by
    // FASTRTPS_DEFAULT_PROFILES_FILE (transports, discovery): the deployment's knob, not ours.
    auto* factory = fdds::DomainParticipantFactory::get_instance();
    (void)factory->load_profiles();
    fdds::DomainParticipantQos qos;
    (void)factory->get_default_participant_qos(qos);
    qos.name(options.name.c_str());
    if (options.udp_only || options.loopback_only) {
        qos.transport().use_builtin_transports = false;
        qos.transport().user_transports.clear();  // what a default XML profile had set
        auto udp = std::make_shared<eprosima::fastdds::rtps::UDPv4TransportDescriptor>();
        if (options.loopback_only) udp->interfaceWhiteList.emplace_back("127.0.0.1");
        qos.transport().user_transports.push_back(udp);
        if (!options.udp_only) {
            qos.transport().user_transports.push_back(std::make_shared<eprosima::fastdds::rtps::SharedMemTransportDescriptor>());
        }
    }
    std::unique_ptr<Participant> p(new Participant());
    p->options_ = options;
    p->participant_ = factory->create_participant(options.domain_id, qos);
    if (!p->participant_) {
        return Error::make(ErrorCode::kIo, "DDS: Fast DDS could not create a participant on domain %d", options.domain_id);
    }
    p->publisher_ = p->participant_->create_publisher(fdds::PUBLISHER_QOS_DEFAULT);
    p->subscriber_ = p->participant_->create_subscriber(fdds::SUBSCRIBER_QOS_DEFAULT);
    if (!p->publisher_ || !p->subscriber_) {
        return Error(ErrorCode::kIo, "DDS: Fast DDS could not create the publisher/subscriber of the participant");
    }
    return p;
}

Participant::~Participant() {
    if (!participant_) return;
    // Endpoints must be gone before their topics and the participant (Fast DDS refuses otherwise).
    participant_->delete_contained_entities();
    fdds::DomainParticipantFactory::get_instance()->delete_participant(participant_);
}

Result<fdds::Topic*> Participant::topic(const std::string& name, fdds::TypeSupport support) {
    if (fdds::TopicDescription* existing = participant_->lookup_topicdescription(name)) {
        if (existing->get_type_name() != support.get_type_name()) {
            return Error::make(ErrorCode::kInvalidArgument, "DDS: topic '%s' already has type %s, not %s", name.c_str(),
                               existing->get_type_name().c_str(), support.get_type_name().c_str());
        }
        return static_cast<fdds::Topic*>(existing);
    }
    const ReturnCode_t rc = support.register_type(participant_);
    if (rc != ReturnCode_t::RETCODE_OK && rc != ReturnCode_t::RETCODE_PRECONDITION_NOT_MET) {
        return dds_status(rc, "register_type", name).error();
    }
    fdds::Topic* t = participant_->create_topic(name, support.get_type_name(), fdds::TOPIC_QOS_DEFAULT);
    if (!t) return Error::make(ErrorCode::kIo, "DDS: Fast DDS could not create topic '%s'", name.c_str());
    return t;
}

}  // namespace svla::hal::dds
