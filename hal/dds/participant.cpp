// svla DDS — participant and QoS. See participant.h.
#include "hal/dds/participant.h"

#include <fastdds/dds/publisher/Publisher.hpp>
#include <fastdds/dds/subscriber/Subscriber.hpp>
#include <fastdds/dds/topic/TopicDescription.hpp>
#include <fastdds/rtps/transport/UDPv4TransportDescriptor.h>
#include <fastdds/rtps/transport/shared_mem/SharedMemTransportDescriptor.h>
#include <unistd.h>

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

struct SecurityFile {
    const char* key;   // the config key, for messages
    const std::string* path;
};

// The Fast DDS participant properties of the three built-in plugins (Fast DDS 2.9 docs, "Security";
// property names as the library reads them: dds.sec.auth.builtin.PKI-DH.identity_ca etc.).
void add_security_properties(const SecurityOptions& s, fdds::DomainParticipantQos& qos) {
    auto& props = qos.properties().properties();
    // Fast DDS takes "file://<path>" and opens <path>; config paths are absolute.
    auto file = [](const std::string& path) { return "file://" + path; };
    props.emplace_back("dds.sec.auth.plugin", "builtin.PKI-DH");
    props.emplace_back("dds.sec.auth.builtin.PKI-DH.identity_ca", file(s.identity_ca));
    props.emplace_back("dds.sec.auth.builtin.PKI-DH.identity_certificate", file(s.certificate));
    props.emplace_back("dds.sec.auth.builtin.PKI-DH.private_key", file(s.private_key));
    props.emplace_back("dds.sec.access.plugin", "builtin.Access-Permissions");
    props.emplace_back("dds.sec.access.builtin.Access-Permissions.permissions_ca", file(s.permissions_ca));
    props.emplace_back("dds.sec.access.builtin.Access-Permissions.governance", file(s.governance));
    props.emplace_back("dds.sec.access.builtin.Access-Permissions.permissions", file(s.permissions));
    props.emplace_back("dds.sec.crypto.plugin", "builtin.AES-GCM-GMAC");
}

}  // namespace

Status check_security_files(const SecurityOptions& s) {
    const SecurityFile files[] = {{"identity_ca", &s.identity_ca},       {"certificate", &s.certificate},
                                  {"private_key", &s.private_key},       {"permissions_ca", &s.permissions_ca},
                                  {"governance", &s.governance},         {"permissions", &s.permissions}};
    for (const SecurityFile& f : files) {
        if (f.path->empty())
            return Error::make(ErrorCode::kInvalidArgument, "DDS security: %s is missing (all six are needed; tools/dds-pki/make-pki.sh makes them)", f.key);
        if (::access(f.path->c_str(), R_OK) != 0)
            return Error::make(ErrorCode::kNotFound, "DDS security: %s '%s' cannot be read", f.key, f.path->c_str());
    }
    return Status();
}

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
    // The history holds at most `depth` samples (one instance: svla's types have no key); the pool
    // starts with one payload and grows up to that, instead of Fast DDS's default 100 preallocated.
    qos.resource_limits().max_instances = 1;
    qos.resource_limits().max_samples_per_instance = p.depth;
    qos.resource_limits().max_samples = p.depth;
    qos.resource_limits().allocated_samples = 1;
    qos.resource_limits().extra_samples = 1;
    // Writers' samples are svla's own: payloads are preallocated and may grow.
    qos.endpoint().history_memory_policy = eprosima::fastrtps::rtps::PREALLOCATED_WITH_REALLOC_MEMORY_MODE;
    return qos;
}

fdds::DataWriterQos writer_qos(QosProfile profile) { return endpoint_qos(fdds::DataWriterQos(fdds::DATAWRITER_QOS_DEFAULT), profile); }
fdds::DataReaderQos reader_qos(QosProfile profile) {
    fdds::DataReaderQos qos = endpoint_qos(fdds::DataReaderQos(fdds::DATAREADER_QOS_DEFAULT), profile);
    // Readers take what others send: every payload buffer is the type's maximum serialised size (known:
    // every type is bounded) and never grows, so Fast DDS drops a larger sample on arrival, before any
    // buffer is allocated for it; hal/dds/bounds.h then checks the lengths inside before deserialising.
    qos.endpoint().history_memory_policy = eprosima::fastrtps::rtps::PREALLOCATED_MEMORY_MODE;
    return qos;
}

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
    if (options.security.enabled()) {
        SVLA_TRY(check_security_files(options.security));
        add_security_properties(options.security, qos);
    }
    std::unique_ptr<Participant> p(new Participant());
    p->options_ = options;
    p->participant_ = factory->create_participant(options.domain_id, qos);
    if (!p->participant_ && options.security.enabled()) {
        // Fast DDS validates the identity (certificate chain, key) and the signed documents here.
        return Error::make(ErrorCode::kInvalidArgument,
                           "DDS security: Fast DDS refused the participant on domain %d (certificate not from identity_ca, key "
                           "mismatch, expired, or governance/permissions not signed by permissions_ca or not for this domain)",
                           options.domain_id);
    }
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
