// svla executive — where the observer sends what the executive does, besides the console and the
// trace: DDS topics (firmware/telemetry_dds.cpp; ROS 2 names and types: rt/joint_states,
// rt/svla/executed_action, rt/svla/action_chunk, rt/svla/status) and the DDS e-stop input
// (rt/svla/estop). An interface, so the executive builds without DDS (SVLA_DDS=0).
#pragma once

#include <atomic>
#include <memory>

#include "firmware/config.h"
#include "firmware/controller.h"
#include "firmware/policy_backend.h"

namespace svla::hal::dds {
class Participant;
}

namespace svla::firmware {

class Telemetry {
public:
    virtual ~Telemetry() = default;
    virtual void joint_state(const hal::arm::ArmState& arm, std::int64_t t_ns) = 0;
    virtual void executed(const ExecutedRecord& r) = 0;
    virtual void chunk(const ActionChunk& c) = 0;
    virtual void status(const ControlStatus& s, const char* last_error, double policy_ms, double jitter_us) = 0;
};

#ifndef SVLA_NO_DDS
// The DDS participant of the executive (one per process), made from the dds: keys.
Result<std::unique_ptr<hal::dds::Participant>> create_participant(const ExecutiveConfig& c, const char* name);
// Publishers on `participant`; with estop_dds, a subscriber that sets `estop` on a true sample.
Result<std::unique_ptr<Telemetry>> create_dds_telemetry(const ExecutiveConfig& c, hal::dds::Participant& participant,
                                                        std::atomic<bool>* estop);
// The remote policy backend (robot side of /svla/infer_policy).
Result<std::unique_ptr<PolicyBackend>> create_remote_backend(const ExecutiveConfig& c, hal::dds::Participant& participant);
// svla-run --role policy-server: serves `backend` until `stop`; prints a summary line at the end.
Status serve_policy(const ExecutiveConfig& c, hal::dds::Participant& participant, PolicyBackend& backend,
                    const std::atomic<bool>& stop, std::FILE* out);
#endif

}  // namespace svla::firmware
