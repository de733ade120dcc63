// The arm configuration: the shipped YAML files load, the simulation file spells out the built-in
// defaults, and every mistake is refused with the file and line.
#include <gtest/gtest.h>

#include <string>

#include "hal/arm/can_arm_config.h"
#include "tests/hal/sim_world.h"

namespace svla::hal::arm {
namespace {

std::string config_dir() { return svla::test::repo_root() + "/hal/arm/config/"; }

TEST(ArmConfig, ShippedFilesLoad) {
    auto sim = load_can_arm_config((config_dir() + "franka_sim.yaml").c_str());
    ASSERT_TRUE(sim.ok()) << sim.message();
    auto can0 = load_can_arm_config((config_dir() + "franka_can0.yaml").c_str());
    ASSERT_TRUE(can0.ok()) << can0.message();
    EXPECT_STREQ(can0->interface, "can0");
    EXPECT_EQ(can0->sync_period_ns, 4'000'000);
    EXPECT_NEAR(can0->joints[0].counts_per_rad, 1048576.0 / (2 * M_PI), 1e-6);  // encoder_counts_per_rev
    EXPECT_GT(bus_load(*can0), 0.6);
    EXPECT_LT(bus_load(*can0), 0.9);
}

TEST(ArmConfig, SimulationFileIsTheBuiltInDefaults) {
    auto f = load_can_arm_config((config_dir() + "franka_sim.yaml").c_str());
    ASSERT_TRUE(f.ok());
    const CanArmConfig d = default_franka_config();
    const CanArmConfig& c = *f;
    EXPECT_EQ(c.sync_period_ns, d.sync_period_ns);
    EXPECT_EQ(c.feedback_deadline_ns, d.feedback_deadline_ns);
    EXPECT_EQ(c.heartbeat_producer_ms, d.heartbeat_producer_ms);
    EXPECT_EQ(c.heartbeat_consumer_ms, d.heartbeat_consumer_ms);
    EXPECT_EQ(c.quick_stop_option_code, d.quick_stop_option_code);
    ASSERT_EQ(c.n_rpdo, d.n_rpdo);
    ASSERT_EQ(c.n_tpdo, d.n_tpdo);
    for (int k = 0; k < c.n_tpdo; k++) {
        ASSERT_EQ(c.tpdo[k].mapping.count, d.tpdo[k].mapping.count);
        for (int e = 0; e < c.tpdo[k].mapping.count; e++) EXPECT_EQ(c.tpdo[k].mapping.entries[e], d.tpdo[k].mapping.entries[e]);
    }
    for (int j = 0; j < kJoints; j++) {
        EXPECT_EQ(c.joints[j].node_id, d.joints[j].node_id);
        EXPECT_NEAR(c.joints[j].counts_per_rad, d.joints[j].counts_per_rad, 1e-3);
        EXPECT_EQ(c.joints[j].rated_torque_nm, d.joints[j].rated_torque_nm);
    }
    EXPECT_EQ(c.gripper.node_id, 8);
    EXPECT_DOUBLE_EQ(c.gripper.max_width_m, kHandMaxWidth);
}

// Each broken variant of a small valid file, and the line the error must name.
struct Broken {
    const char* yaml;
    int line;
    const char* says;
};

TEST(ArmConfig, ErrorsNameFileAndLine) {
    const std::string joints =
        "joints:\n"
        "  - {name: j1, node_id: 1, counts_per_rad: 1000}\n"
        "  - {name: j2, node_id: 2, counts_per_rad: 1000}\n"
        "  - {name: j3, node_id: 3, counts_per_rad: 1000}\n"
        "  - {name: j4, node_id: 4, counts_per_rad: 1000}\n"
        "  - {name: j5, node_id: 5, counts_per_rad: 1000}\n"
        "  - {name: j6, node_id: 6, counts_per_rad: 1000}\n"
        "  - {name: j7, node_id: 7, counts_per_rad: 1000}\n";
    ASSERT_TRUE(parse_can_arm_config(("bus: {bitrate: 0}\n" + joints).c_str(), "ok.yaml").ok());
    const Broken cases[] = {
        {"bus: {bitrate: 0}\nsync:\n  perod_us: 1000\n", 3, "unknown key 'perod_us'"},
        {"bus: {bitrate: 0}\nsync:\n  period_us: fast\n", 3, "expected an integer, got 'fast'"},
        {"bus: {bitrate: 0}\nsync:\n  period_us: 50\n", 3, "out of range"},
        {"bus: {bitrate: 0}\nheartbeat: {producer_ms: 0}\n", 2, "out of range"},
        {"bus: {bitrate: 0}\npdo:\n  tpdo:\n    - map: [\"6041/16\"]\n", 4, "INDEX:SUB/BITS"},
        {"bus: {bitrate: 0}\npdo:\n  tpdo:\n    - number: 9\n      map: []\n", 4, "out of range"},
        {"bus: {bitrate: 0}\nquick_stop_option_code: 12\n", 2, "out of range"},
        {"bus: {bitrate: 0}\nbus: [1, 2\n", 3, "end of sequence"},  // YAML syntax: yaml-cpp's words, where it noticed
    };
    for (const Broken& b : cases) {
        const std::string text = std::string(b.yaml) + joints;
        auto r = parse_can_arm_config(text.c_str(), "arm.yaml");
        ASSERT_FALSE(r.ok()) << b.yaml;
        const std::string msg = r.message();
        EXPECT_NE(msg.find("arm.yaml:" + std::to_string(b.line) + ":"), std::string::npos) << msg;
        EXPECT_NE(msg.find(b.says), std::string::npos) << msg;
    }
    // Whole-file checks name the file.
    auto six = parse_can_arm_config(joints.substr(0, joints.rfind("  - {name: j7")).c_str(), "six.yaml");
    ASSERT_FALSE(six.ok());
    EXPECT_NE(std::string(six.message()).find("six.yaml:2: joints: expected 7 joints, got 6"), std::string::npos)
        << six.message();
    std::string dup = joints;
    dup.replace(dup.find("node_id: 7"), 10, "node_id: 1");
    auto twice = parse_can_arm_config(("bus: {bitrate: 0}\n" + dup).c_str(), "dup.yaml");
    ASSERT_FALSE(twice.ok());
    EXPECT_NE(std::string(twice.message()).find("dup.yaml: node id 1 is used twice"), std::string::npos) << twice.message();
    auto nomap = parse_can_arm_config(("bus: {bitrate: 0}\npdo:\n  tpdo:\n    - map: [\"0x6064:00/32\"]\n" + joints).c_str(), "m.yaml");
    ASSERT_FALSE(nomap.ok());
    EXPECT_NE(std::string(nomap.message()).find("0x6041"), std::string::npos) << nomap.message();
    // 1 ms at 1 Mbit/s: the bus cannot carry it.
    auto load = parse_can_arm_config(("bus: {bitrate: 1000000}\nsync: {period_us: 1000}\n" + joints).c_str(), "load.yaml");
    ASSERT_FALSE(load.ok());
    EXPECT_NE(std::string(load.message()).find("bus load"), std::string::npos) << load.message();
    auto missing = load_can_arm_config("/nonexistent/arm.yaml");
    EXPECT_EQ(missing.error().code(), ErrorCode::kNotFound);
    EXPECT_NE(std::string(missing.message()).find("/nonexistent/arm.yaml"), std::string::npos);
}

TEST(ArmConfig, MasterConfigCarriesTheBringUpWrites) {
    const CanArmConfig c = default_franka_config();
    const canopen::MasterConfig m = make_master_config(c, &panda::kJointLimits);
    ASSERT_EQ(m.n_nodes, 8);
    const canopen::NodeSetup& j4 = m.nodes[3];
    bool mode = false, limit_max = false, period = false;
    for (int k = 0; k < j4.n_init; k++) {
        const canopen::SdoInit& w = j4.init[k];
        if (w.index == 0x6060) mode = w.value == 8;
        if (w.index == 0x607D && w.sub == 2)
            limit_max = static_cast<int32_t>(w.value) == static_cast<int32_t>(std::ceil(-0.0698 * c.joints[3].counts_per_rad));
        if (w.index == 0x1006) period = w.value == 1000;
    }
    EXPECT_TRUE(mode);
    EXPECT_TRUE(limit_max);
    EXPECT_TRUE(period);
}

}  // namespace
}  // namespace svla::hal::arm
