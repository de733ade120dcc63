// SocketCAN on the build host: the Debian 12 build machines have no CAN in their kernel
// (docs/robot-io.md §3.1), so open() must say so plainly; where the kernel has CAN, a missing interface
// is a clear kNotFound. The backend itself is exercised on a real kernel in tests/vm/.
#include <gtest/gtest.h>

#include <string>

#include "hal/can/socketcan_bus.h"

namespace svla::hal::can {
namespace {

TEST(SocketCanHost, OpenSaysWhatIsMissing) {
    SocketCanBus bus;
    Status s = bus.open("svlanocan0");
    ASSERT_FALSE(s.ok());
    if (s.code() == ErrorCode::kUnsupported) {
        EXPECT_NE(std::string(s.message()).find("no CAN support"), std::string::npos) << s.message();
    } else {
        EXPECT_EQ(s.code(), ErrorCode::kNotFound) << s.message();
        EXPECT_NE(std::string(s.message()).find("svlanocan0"), std::string::npos) << s.message();
    }
    EXPECT_FALSE(bus.is_open());
    CanFrame f;
    EXPECT_EQ(bus.send(f).code(), ErrorCode::kState);
    EXPECT_FALSE(bus.receive(f).ok());
    EXPECT_EQ(bus.open("an-interface-name-far-too-long").code(), ErrorCode::kInvalidArgument);
}

}  // namespace
}  // namespace svla::hal::can
