// svla executive — the fault schedule file. See fault_schedule.h.
#include "firmware/fault_schedule.h"

#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <sstream>
#include <string>

namespace svla::firmware {
namespace {

struct KindName {
    FaultKind kind;
    const char* name;
};
constexpr KindName kKinds[] = {
    {FaultKind::kPolicyLate, "policy_late"},     {FaultKind::kPolicyDead, "policy_dead"},   {FaultKind::kFramesCorrupt, "frames_corrupt"},
    {FaultKind::kHeartbeatLoss, "heartbeat_loss"}, {FaultKind::kEmcy, "emcy"},               {FaultKind::kStopInput, "stop_input"},
    {FaultKind::kUndervoltage, "undervoltage"},  {FaultKind::kBusOff, "bus_off"},           {FaultKind::kEstop, "estop"},
};

bool parse_number(const std::string& s, double* out) {
    char* end = nullptr;
    *out = std::strtod(s.c_str(), &end);
    return end && *end == '\0' && !s.empty();
}

}  // namespace

const char* fault_kind_name(FaultKind k) {
    for (const KindName& n : kKinds)
        if (n.kind == k) return n.name;
    return "?";
}

Result<FaultSchedule> load_fault_schedule(const char* path) {
    std::ifstream in(path);
    if (!in) return Error::make(ErrorCode::kNotFound, "fault schedule %s: cannot open it", path);
    FaultSchedule schedule;
    std::string line;
    int line_no = 0;
    while (std::getline(in, line)) {
        ++line_no;
        if (const auto hash = line.find('#'); hash != std::string::npos) line.erase(hash);
        std::istringstream words(line);
        std::string word;
        std::vector<std::string> w;
        while (words >> word) w.push_back(word);
        if (w.empty()) continue;
        auto bad = [&](const char* why) {
            return Error::make(ErrorCode::kInvalidArgument, "fault schedule %s:%d: %s (format: AT_S KIND [DURATION_S [SETTLE_S]] "
                               "[node=N] [code=0xHHHH] [late_ms=MS])", path, line_no, why);
        };
        ScheduledFault f;
        if (w.size() < 2 || !parse_number(w[0], &f.at_s) || f.at_s < 0) return bad("a time in seconds >= 0 first");
        bool known = false;
        for (const KindName& n : kKinds)
            if (w[1] == n.name) f.kind = n.kind, known = true;
        if (!known) return bad("unknown fault kind (policy_late, policy_dead, frames_corrupt, heartbeat_loss, emcy, stop_input, undervoltage, bus_off, estop)");
        int positional = 0;
        for (std::size_t i = 2; i < w.size(); ++i) {
            const std::string& a = w[i];
            double v = 0;
            if (a.rfind("node=", 0) == 0) {
                if (!parse_number(a.substr(5), &v) || v < 1 || v > 127) return bad("node=N: a CANopen node id 1..127");
                f.node = static_cast<int>(v);
            } else if (a.rfind("code=", 0) == 0) {
                char* end = nullptr;
                const unsigned long code = std::strtoul(a.c_str() + 5, &end, 0);
                if (!end || *end || code == 0 || code > 0xFFFF) return bad("code=: an EMCY error code 0x0001..0xFFFF");
                f.emcy_code = static_cast<std::uint16_t>(code);
            } else if (a.rfind("late_ms=", 0) == 0) {
                if (!parse_number(a.substr(8), &v) || v <= 0) return bad("late_ms=: milliseconds > 0");
                f.late_ms = v;
            } else if (parse_number(a, &v) && v >= 0 && positional < 2) {
                (positional++ == 0 ? f.duration_s : f.settle_s) = v;
            } else {
                return bad("unknown field");
            }
        }
        schedule.push_back(f);
    }
    return schedule;
}

}  // namespace svla::firmware
