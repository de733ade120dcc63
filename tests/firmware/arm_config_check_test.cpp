// svla-run's arm configuration check (issue 14 item 4): the arm configuration is checked at the
// SYNC rate svla-run will use (control.rate_hz), so a bus the configuration cannot carry is refused
// by --check-config and at start, naming the highest rate that fits; the shipped files pass.
#include <gtest/gtest.h>

#include <string>

#include "firmware/arm_hal.h"
#include "firmware/config.h"
#include "tests/support/test_paths.h"

namespace svla::test {
namespace {

bool contains(const char* haystack, const char* needle) { return std::string(haystack).find(needle) != std::string::npos; }

TEST(ArmConfigCheck, ShippedRobotConfigurationsFitTheirBus) {
    for (const char* name : {"demo.yaml", "remote-robot.yaml", "franka-can0.yaml"}) {
        auto c = firmware::load_executive_config((repo_root() + "/firmware/config/" + name).c_str());
        ASSERT_TRUE(c.ok()) << name << ": " << c.message();
        auto arm = firmware::arm_hal_config(*c, /*simulated_time=*/false);
        EXPECT_TRUE(arm.ok()) << name << ": " << arm.message();
        if (arm.ok() && c->hal == firmware::HalKind::kCan) {
            EXPECT_LE(hal::arm::bus_load(*arm), hal::arm::kMaxBusLoad) << name;
        }
    }
}

TEST(ArmConfigCheck, OneKilohertzOnOneClassicBusIsRefused) {
    auto c = firmware::load_executive_config((repo_root() + "/firmware/config/franka-can0.yaml").c_str());
    ASSERT_TRUE(c.ok()) << c.message();
    c->control_rate_hz = 1000;
    auto arm = firmware::arm_hal_config(*c, false);
    ASSERT_FALSE(arm.ok()) << "1 kHz with the default PDO mapping is ~270 % of 1 Mbit/s";
    EXPECT_TRUE(contains(arm.message(), "the highest rate that fits is 280 Hz")) << arm.message();
    EXPECT_TRUE(contains(arm.message(), "control.rate_hz 1000")) << arm.message();
}

TEST(ArmConfigCheck, RealBusWithoutABitrateIsRefused) {
    auto c = firmware::load_executive_config((repo_root() + "/firmware/config/franka-can0.yaml").c_str());
    ASSERT_TRUE(c.ok()) << c.message();
    c->arm_config = repo_root() + "/hal/arm/config/franka_sim.yaml";  // bitrate 0: the simulated wire
    auto arm = firmware::arm_hal_config(*c, false);
    ASSERT_FALSE(arm.ok());
    EXPECT_TRUE(contains(arm.message(), "bus.bitrate 0")) << arm.message();
}

}  // namespace
}  // namespace svla::test
