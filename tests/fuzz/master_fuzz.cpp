// The CANopen master's receive path in the cyclic state: any frames from any node. It never crashes,
// and nothing but a well-formed TPDO of the right length changes a drive's process image.
#include <cstdlib>
#include <cstring>

#include "hal/can/sim_bus.h"
#include "hal/canopen/cia402.h"
#include "hal/canopen/master.h"
#include "tests/fuzz/frame_input.h"

using namespace svla::hal;

namespace {
struct World {
    can::SimClock clock;
    can::SimBus bus;
    can::SimBusEndpoint ep;
    canopen::Master master;
    World() {
        (void)bus.create(clock);
        (void)bus.open_endpoint(ep);
        canopen::MasterConfig c;
        c.n_nodes = 3;
        for (int i = 0; i < 3; i++) {
            canopen::NodeSetup& n = c.nodes[i];
            n.id = static_cast<uint8_t>(i + 1);
            std::snprintf(n.name, sizeof n.name, "n%d", i + 1);
            n.n_rpdo = 1;
            n.rpdo[0].mapping.add(canopen::od402::kControlword, 0, 16);
            n.rpdo[0].mapping.add(canopen::od402::kTargetPosition, 0, 32);
            n.n_tpdo = 2;
            n.tpdo[0].mapping.add(canopen::od402::kStatusword, 0, 16);
            n.tpdo[0].mapping.add(canopen::od402::kPositionActualValue, 0, 32);
            n.tpdo[1].number = 2;
            n.tpdo[1].mapping.add(canopen::od402::kVelocityActualValue, 0, 32);
        }
        if (!master.init(ep, c).ok()) std::abort();
        master.set_monitoring(true);
    }
};
}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
    static World w;
    svla::fuzz::FrameReader in{data, size};
    can::CanFrame f;
    while (in.next(f)) {
        const int node = static_cast<int>(f.ident() & 0x7F);
        const int i = w.master.index_of_node(node);
        canopen::DriveProcessData before{};
        if (i >= 0) before = w.master.node(i).pd;
        w.master.on_frame(f);
        if (i < 0) continue;
        if (!svla::fuzz::same_image(before, w.master.node(i).pd)) {
            const uint32_t fn = f.ident() & 0x780;
            const bool tpdo1 = fn == 0x180 && f.len == 6, tpdo2 = fn == 0x280 && f.len == 4;
            if (!(tpdo1 || tpdo2) || f.is_extended() || f.is_remote() || f.is_fd()) std::abort();
        }
    }
    (void)w.master.check_heartbeats(w.clock.now_ns());
    return 0;
}
