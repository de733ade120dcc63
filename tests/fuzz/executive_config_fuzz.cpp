// The YAML configuration loaders, fed hostile text: svla-run's deployment configuration
// (firmware/config.h) and the CAN arm configuration it names (hal/arm/can_arm_config.h). Whatever the
// bytes — broken YAML, anchors and aliases, huge numbers, wrong types, deep nesting, NUL bytes — each
// returns a configuration or an error that names the file and line, and a configuration that parses
// is then validated: never a crash, a hang or an exception out of yaml-cpp. The first byte picks the
// loader; the seeds are the shipped configurations and a few broken ones (corpus/executive_config/).
#include <cstddef>
#include <cstdint>
#include <string>

#include "firmware/config.h"
#include "hal/arm/can_arm_config.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
    if (size == 0 || size > 64 * 1024) return 0;
    const std::string text(reinterpret_cast<const char*>(data) + 1, size - 1);
    if (data[0] & 1) {
        auto c = svla::hal::arm::parse_can_arm_config(text.c_str(), "fuzz.yaml");
        if (c.ok()) (void)svla::hal::arm::validate_can_arm_config(*c);
    } else {
        // A base directory that does not exist: relative paths resolve against it, nothing is opened.
        auto c = svla::firmware::parse_executive_config(text.c_str(), "fuzz.yaml", "/nonexistent-svla-fuzz");
        if (c.ok()) (void)svla::firmware::validate_executive_config(*c);
    }
    return 0;
}
