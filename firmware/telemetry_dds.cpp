// svla executive — DDS telemetry and e-stop input (ROS 2 names and types). See telemetry.h.
//
//   rt/joint_states          sensor_msgs/JointState       measured q, dq, tau_J (dds.joint_state_rate_hz)
//   rt/svla/executed_action  svla_msgs/ExecutedAction     each action when it starts executing
//   rt/svla/action_chunk     svla_msgs/ActionChunk        each chunk the policy produced
//   rt/svla/status           svla_msgs/ExecutiveStatus    once per status period, latched
//   rt/svla/estop            std_msgs/Bool (in)           true → e-stop
// All run in the observer thread, never in the control loop.
#include <cstring>

#include "firmware/telemetry.h"
#include "hal/dds/messages.h"
#include "hal/dds/names.h"

namespace svla::firmware {
namespace {

using namespace hal::dds;

class DdsTelemetry final : public Telemetry {
public:
    Status init(const ExecutiveConfig& c, Participant& p, std::atomic<bool>* estop) {
        model_ = c.robot_model;
        SVLA_ASSIGN_OR_RETURN(joints_, Publisher<JointStateType>::create(p, kJointStatesTopic));
        SVLA_ASSIGN_OR_RETURN(executed_, Publisher<ExecutedActionType>::create(p, kExecutedActionTopic));
        SVLA_ASSIGN_OR_RETURN(chunks_, Publisher<ActionChunkType>::create(p, kActionChunkTopic));
        SVLA_ASSIGN_OR_RETURN(status_, Publisher<ExecutiveStatusType>::create(p, kExecutiveStatusTopic, QosProfile::kLatched));
        if (c.estop_dds && estop) {
            SVLA_ASSIGN_OR_RETURN(estop_, Subscriber<BoolType>::create(p, kEstopTopic, QosProfile::kDefault,
                                                                       [estop](const BoolMsg& m, const fdds::SampleInfo&) {
                                                                           if (m.data_()) estop->store(true, std::memory_order_release);
                                                                       },
                                                                       WriterPin::kAny));  // any authorised writer may stop it
        }
        Reserve<JointStateMsg>::reserve(joint_msg_);
        Reserve<ActionChunkMsg>::reserve(chunk_msg_);
        return Status();
    }

    void joint_state(const hal::arm::ArmState& arm, std::int64_t) override {
        fill_joint_state(model_, arm.robot, std::chrono::system_clock::now(), &joint_msg_);
        (void)joints_->write(joint_msg_);
    }
    void executed(const ExecutedRecord& r) override {
        ExecutedActionMsg m;
        m.header_().stamp_(to_ros_time(std::chrono::system_clock::now()));
        m.chunk_id_(r.chunk_id);
        m.step_index_(static_cast<std::uint32_t>(r.step));
        for (int d = 0; d < 7; ++d) m.action_()[d] = r.action[d];
        for (int j = 0; j < 7; ++j) m.q_command_()[j] = r.q_target[j], m.q_measured_()[j] = r.q_measured[j];
        m.gripper_width_(r.gripper_width);
        (void)executed_->write(m);
    }
    void chunk(const ActionChunk& c) override {
        ActionChunkMsg& m = chunk_msg_;
        m.header_().stamp_(to_ros_time(std::chrono::system_clock::now()));
        m.chunk_id_(c.chunk_id);
        m.observation_id_(c.observation_id);
        m.steps_(static_cast<std::uint32_t>(c.steps));
        m.dims_(kActionDims);
        m.actions_().clear();
        for (int s = 0; s < c.steps; ++s)
            for (int d = 0; d < kActionDims; ++d) m.actions_().push_back(c.actions[s][d]);
        m.prefill_ms_(c.prefill_ms());
        m.decode_ms_(c.decode_ms());
        m.total_ms_(c.total_ms);
        m.fallback_(c.fallback);
        m.fallback_reason_() = c.fallback ? c.fallback_reason : "";
        (void)chunks_->write(m);
    }
    void status(const ControlStatus& s, const char* last_error, double policy_ms, double jitter_us) override {
        ExecutiveStatusMsg m;
        m.header_().stamp_(to_ros_time(std::chrono::system_clock::now()));
        m.state_(static_cast<std::uint8_t>(s.state));
        m.state_name_() = exec_state_name(s.state);
        m.control_cycles_(s.cycles);
        m.missed_deadlines_(s.deadline_misses);
        m.chunks_received_(s.chunks_received);
        m.actions_executed_(s.actions_executed);
        m.rejected_inputs_(s.chunks_refused);
        m.policy_latency_ms_(policy_ms);
        m.control_jitter_us_(jitter_us);
        m.last_error_() = last_error;
        (void)status_->write(m);
    }

private:
    hal::arm::RobotModel model_ = hal::arm::RobotModel::kPanda;
    std::unique_ptr<Publisher<JointStateType>> joints_;
    std::unique_ptr<Publisher<ExecutedActionType>> executed_;
    std::unique_ptr<Publisher<ActionChunkType>> chunks_;
    std::unique_ptr<Publisher<ExecutiveStatusType>> status_;
    std::unique_ptr<Subscriber<BoolType>> estop_;
    JointStateMsg joint_msg_;
    ActionChunkMsg chunk_msg_;
};

}  // namespace

Result<std::unique_ptr<Participant>> create_participant(const ExecutiveConfig& c, const char* name) {
    ParticipantOptions o;
    o.domain_id = c.dds_domain;
    o.name = name;
    o.loopback_only = c.dds_loopback_only;
    o.udp_only = c.dds_udp_only;
    const DdsSecurityFiles& f = c.dds_security;
    o.security = {f.identity_ca, f.certificate, f.private_key, f.permissions_ca, f.governance, f.permissions};
    return Participant::create(o);
}

Result<std::unique_ptr<Telemetry>> create_dds_telemetry(const ExecutiveConfig& c, Participant& participant, std::atomic<bool>* estop) {
    std::unique_ptr<DdsTelemetry> t(new DdsTelemetry());
    SVLA_TRY(t->init(c, participant, estop));
    return std::unique_ptr<Telemetry>(std::move(t));
}

}  // namespace svla::firmware
