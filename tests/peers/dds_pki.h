// svla tests — a DDS-Security PKI made at test time by tools/dds-pki/make-pki.sh into the test's
// temp dir (no private key is committed): certificates valid for one day, the deployment's nodes
// (robot, policy-server, camera-front, operator) and the two test intruders (--test-intruders).
#pragma once

#include <gtest/gtest.h>

#include <cstdlib>
#include <string>

#include "hal/dds/participant.h"
#include "tests/support/test_paths.h"

namespace svla::test {

// Makes the PKI once per process; empty string and *why when the script failed.
inline std::string make_test_pki(std::string* why) {
    static std::string dir, error;
    static bool done = false;
    if (!done) {
        done = true;
        dir = ::testing::TempDir() + "svla-dds-pki";
        const std::string cmd = repo_root() + "/tools/dds-pki/make-pki.sh --out " + dir +
                                " --deployment svla-test --domain 0 --days 1 --cameras front --test-intruders > " + dir + ".log 2>&1";
        if (std::system(("rm -rf " + dir).c_str()) != 0 || std::system(cmd.c_str()) != 0) {
            error = "tools/dds-pki/make-pki.sh failed (log: " + dir + ".log)";
            dir.clear();
        }
    }
    if (why) *why = error;
    return dir;
}

// The six security files of `node` in the PKI at `dir`, as the script lays them out.
inline hal::dds::SecurityOptions pki_security(const std::string& dir, const std::string& node) {
    hal::dds::SecurityOptions s;
    const bool forged = node == "intruder-forged";  // trusts its own rogue CA for permissions
    s.identity_ca = dir + "/ca/identity_ca.pem";
    s.certificate = dir + "/" + node + "/cert.pem";
    s.private_key = dir + "/" + node + "/key.pem";
    s.permissions_ca = dir + (forged ? "/ca/rogue_ca.pem" : "/ca/permissions_ca.pem");
    s.governance = dir + (forged ? "/intruder-forged/governance.p7s" : "/governance.p7s");
    s.permissions = dir + "/" + node + "/permissions.p7s";
    return s;
}

}  // namespace svla::test

// In a GoogleTest body: the test PKI's directory into `var`, or fail (the script is part of svla).
#define SVLA_TEST_PKI(var)                                             \
    std::string var;                                                   \
    do {                                                               \
        std::string svla_pki_why;                                      \
        var = ::svla::test::make_test_pki(&svla_pki_why);              \
        ASSERT_FALSE(var.empty()) << svla_pki_why;                     \
    } while (0)
