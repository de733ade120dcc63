// svla HAL — fault injection for the simulated robot and bus.
//
// Drive faults (thread-safe; the drive takes them up at its next poll): heartbeat loss, a silent
// (dead) node, its stop input, undervoltage, an EMCY with a given code, a blocked joint (→ following error), a drive that never
// leaves Fault. Bus faults (need the SimBus): bus-off and restart of an endpoint's controller,
// error-passive and ACK error frames, frame drop / delay / corruption by COB-ID, and raw frames
// that no real controller would send (wrong DLC, garbage, unexpected COB-IDs).
#pragma once

#include <cstdint>

#include "hal/can/sim_bus.h"
#include "hal/sim/sim_robot.h"

namespace svla::hal::sim {

class FaultInjector {
public:
    explicit FaultInjector(SimRobot& robot, can::SimBus* bus = nullptr) : robot_(robot), bus_(bus) {}

    // --- Drives, by node id.
    Status heartbeat_loss(uint8_t node, bool on = true);
    Status silence(uint8_t node, bool on = true);
    Status emergency(uint8_t node, uint16_t emcy_code, uint8_t error_register = 0x01);
    Status block_joint(uint8_t node, bool on = true);  // the drive reports a following error
    Status stop_input(uint8_t node, bool on = true);    // the drive's own quick stop input
    Status undervoltage(uint8_t node, bool on = true);  // DC link lost: Switch on disabled, bit 4 clear
    Status stuck_in_fault(uint8_t node, bool on = true);
    void clear_drive_faults();

    // --- The bus, by SimBus endpoint index.
    Status bus_off(int endpoint);
    Status restart(int endpoint);
    // Error counters over 127: an error frame with TX/RX passive reaches the endpoint.
    Status error_passive(int endpoint);
    // Transmissions of `endpoint` are lost (no ACK): ACK error frames reach it.
    Status ack_error(int endpoint);
    // Drop, delay or corrupt the frames an endpoint sends (all, or those of one node id when
    // node > 0: any function code of that node).
    Status drop_frames(int endpoint, uint32_t per_million, uint8_t node = 0);
    Status delay_frames(int endpoint, int64_t delay_ns, uint8_t node = 0);
    Status corrupt_frames(int endpoint, uint32_t per_million, uint8_t node = 0);
    Status clear_link_faults(int endpoint);
    // A frame from nowhere, exactly as given (may be malformed).
    Status inject(const can::CanFrame& f);

private:
    Status with_drive(uint8_t node, SimDrive*& d);
    Status need_bus() const;
    Status set_rule(int endpoint, const can::LinkFault& rule);
    // A rule for every frame (node 0) or for the frames of one node id, any function code.
    static can::LinkFault rule_for(uint8_t node);

    SimRobot& robot_;
    can::SimBus* bus_;
};

}  // namespace svla::hal::sim
