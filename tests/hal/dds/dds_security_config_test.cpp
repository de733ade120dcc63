// The dds.security / dds.insecure keys of the deployment configuration: a real arm (CAN HAL) with DDS
// on does not start without DDS-Security unless `dds.insecure: true` is written out; a security block
// needs all six files. (The secured network itself: tests/peers/dds_security_test.cpp.)
#include <gtest/gtest.h>

#include <string>

#include "firmware/config.h"

namespace svla::firmware {
namespace {

bool contains(const char* haystack, const char* needle) { return std::string(haystack).find(needle) != std::string::npos; }

constexpr const char* kCanArm = "hal: {kind: can, arm_config: /etc/svla/arm.yaml}\npolicy: {backend: replay, replay: {episodes: e.json}}\n";
constexpr const char* kSecurity =
    "  security: {identity_ca: ca/identity_ca.pem, certificate: robot/cert.pem, private_key: robot/key.pem,\n"
    "             permissions_ca: ca/permissions_ca.pem, governance: governance.p7s, permissions: robot/permissions.p7s}\n";

TEST(DdsSecurityConfig, ACanArmOnOpenDdsIsRefused) {
    const std::string text = std::string(kCanArm) + "dds:\n  enabled: true\n";
    auto c = parse_executive_config(text.c_str(), "arm.yaml", "/etc/svla");
    ASSERT_FALSE(c.ok());
    EXPECT_TRUE(contains(c.message(), "needs dds.security")) << c.message();
    EXPECT_TRUE(contains(c.message(), "dds.insecure: true")) << c.message();
}

TEST(DdsSecurityConfig, WrittenOutInsecureIsAccepted) {
    const std::string text = std::string(kCanArm) + "dds:\n  enabled: true\n  insecure: true\n";
    auto c = parse_executive_config(text.c_str(), "arm.yaml", "/etc/svla");
    ASSERT_TRUE(c.ok()) << c.message();
    EXPECT_TRUE(c->dds_insecure);
    EXPECT_FALSE(c->dds_security.given());
}

TEST(DdsSecurityConfig, ASecurityBlockIsReadWithPathsFromTheFilesDirectory) {
    const std::string text = std::string(kCanArm) + "dds:\n  enabled: true\n" + kSecurity;
    auto c = parse_executive_config(text.c_str(), "arm.yaml", "/etc/svla/pki");
    ASSERT_TRUE(c.ok()) << c.message();
    EXPECT_EQ(c->dds_security.identity_ca, "/etc/svla/pki/ca/identity_ca.pem");
    EXPECT_EQ(c->dds_security.certificate, "/etc/svla/pki/robot/cert.pem");
    EXPECT_EQ(c->dds_security.private_key, "/etc/svla/pki/robot/key.pem");
    EXPECT_EQ(c->dds_security.permissions_ca, "/etc/svla/pki/ca/permissions_ca.pem");
    EXPECT_EQ(c->dds_security.governance, "/etc/svla/pki/governance.p7s");
    EXPECT_EQ(c->dds_security.permissions, "/etc/svla/pki/robot/permissions.p7s");
}

TEST(DdsSecurityConfig, AnIncompleteBlockOrBothAreRefused) {
    std::string text = std::string(kCanArm) + "dds:\n  enabled: true\n  security: {identity_ca: ca.pem, certificate: c.pem}\n";
    auto c = parse_executive_config(text.c_str(), "arm.yaml", "/etc/svla");
    ASSERT_FALSE(c.ok());
    EXPECT_TRUE(contains(c.message(), "dds.security.private_key is missing")) << c.message();
    text = std::string(kCanArm) + "dds:\n  enabled: true\n  insecure: true\n" + kSecurity;
    c = parse_executive_config(text.c_str(), "arm.yaml", "/etc/svla");
    ASSERT_FALSE(c.ok());
    EXPECT_TRUE(contains(c.message(), "choose one")) << c.message();
    text = std::string(kCanArm) + "dds:\n  enabled: true\n  security: {identity_ca: a.pem, passphrase: x}\n";
    c = parse_executive_config(text.c_str(), "arm.yaml", "/etc/svla");
    ASSERT_FALSE(c.ok());
    EXPECT_TRUE(contains(c.message(), "passphrase")) << c.message();
}

TEST(DdsSecurityConfig, TheSimulatedRobotNeedsNoSecurity) {
    auto c = parse_executive_config("policy: {backend: replay, replay: {episodes: e.json}}\ndds: {enabled: true}\n", "sim.yaml", ".");
    EXPECT_TRUE(c.ok()) << c.message();
}

}  // namespace
}  // namespace svla::firmware
