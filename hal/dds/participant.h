// svla DDS — a Fast DDS 2.9 domain participant with svla's defaults, and the QoS profiles svla uses.
//
// Fast DDS objects are created at start-up (creation allocates); what runs later — write(), the
// listener handoff — works on preallocated samples. Errors are values: every Fast DDS return code
// becomes a Status naming the topic and the call.
#pragma once

#include <fastdds/dds/domain/DomainParticipant.hpp>
#include <fastdds/dds/domain/DomainParticipantFactory.hpp>
#include <fastdds/dds/publisher/qos/DataWriterQos.hpp>
#include <fastdds/dds/subscriber/qos/DataReaderQos.hpp>
#include <fastdds/dds/topic/Topic.hpp>
#include <fastdds/dds/topic/TypeSupport.hpp>
#include <memory>
#include <string>

#include "kernels/base/status.h"

namespace svla::hal::dds {

namespace fdds = eprosima::fastdds::dds;
using ReturnCode_t = eprosima::fastrtps::types::ReturnCode_t;

// ROS 2's QoS profiles (ros2/rmw @ 041f02c1 rmw/include/rmw/qos_profiles.h) plus a latched one.
enum class QosProfile {
    kDefault,     // RELIABLE, KEEP_LAST 10, VOLATILE — rmw_qos_profile_default
    kSensorData,  // BEST_EFFORT, KEEP_LAST 5, VOLATILE — rmw_qos_profile_sensor_data (cameras)
    kLatched,     // RELIABLE, KEEP_LAST 1, TRANSIENT_LOCAL — status: late joiners get the last sample
    kServices,    // RELIABLE, KEEP_LAST 10, VOLATILE — rmw_qos_profile_services_default
};
const char* qos_profile_name(QosProfile profile);
fdds::DataWriterQos writer_qos(QosProfile profile);
fdds::DataReaderQos reader_qos(QosProfile profile);

// DDS-Security with Fast DDS's built-in plugins (OMG DDS-Security 1.1 §9): PKI-DH authentication,
// Access-Permissions access control, AES-GCM-GMAC cryptography. Paths to PEM / S/MIME files (as made
// by tools/dds-pki/make-pki.sh); all six are needed, none may be empty. docs/dds.md §6.
struct SecurityOptions {
    std::string identity_ca;      // PEM: the CA that signed every participant's identity certificate
    std::string certificate;      // PEM: this participant's identity certificate
    std::string private_key;      // PEM: its private key (keep it 0600)
    std::string permissions_ca;   // PEM: the CA that signed the governance and permissions documents
    std::string governance;       // S/MIME-signed governance XML (domain-wide protection rules)
    std::string permissions;      // S/MIME-signed permissions XML (what this identity may publish/subscribe)
    bool enabled() const { return !identity_ca.empty() || !certificate.empty() || !private_key.empty() ||
                                  !permissions_ca.empty() || !governance.empty() || !permissions.empty(); }
};

struct ParticipantOptions {
    int domain_id = 0;            // = ROS_DOMAIN_ID
    std::string name = "svla";
    // Builtin transports are UDPv4 + shared memory. udp_only drops shared memory (e.g. to be seen by a
    // tcpdump, or when /dev/shm is not shared); loopback_only binds UDP to 127.0.0.1 alone, for hosts
    // where nothing may leave the machine.
    bool udp_only = false;
    bool loopback_only = false;
    SecurityOptions security;     // empty: an unsecured participant (anyone on the domain may talk to it)
};

// Checks that every file of `security` is given and readable; the Fast DDS property list follows.
Status check_security_files(const SecurityOptions& security);

class Participant {
public:
    static Result<std::unique_ptr<Participant>> create(const ParticipantOptions& options = {});
    ~Participant();
    Participant(const Participant&) = delete;
    Participant& operator=(const Participant&) = delete;

    // The topic `name` of the type `support` registers; created on first use, shared afterwards.
    Result<fdds::Topic*> topic(const std::string& name, fdds::TypeSupport support);

    fdds::DomainParticipant* raw() { return participant_; }
    fdds::Publisher* publisher() { return publisher_; }
    fdds::Subscriber* subscriber() { return subscriber_; }
    const ParticipantOptions& options() const { return options_; }
    bool secured() const { return options_.security.enabled(); }

private:
    Participant() = default;
    ParticipantOptions options_;
    fdds::DomainParticipant* participant_ = nullptr;
    fdds::Publisher* publisher_ = nullptr;
    fdds::Subscriber* subscriber_ = nullptr;
};

// "what: Fast DDS said <code name>" for a failed ReturnCode_t.
Status dds_status(const ReturnCode_t& rc, const char* what, const std::string& topic);

}  // namespace svla::hal::dds
