// svla executive — the trace: a CSV of commanded and measured joints, end-effector positions,
// gripper, executive state and policy events, written by the observer thread from the control
// thread's rings (the control loop never touches the file). `svla-run --plot` renders it (plot.h).
//
// Format: comment lines start with '#' (the first says the robot, control rate and workspace box);
// then a header, then one row per sample or event:
//   t_s,kind,state,chunk,q_cmd_1..7,q_meas_1..7,ee_cmd_x,ee_cmd_y,ee_cmd_z,ee_meas_x,ee_meas_y,ee_meas_z,
//   gripper_cmd,gripper_meas,text
// kind is "sample" for the periodic rows; events (transition, chunk, chunk refused, policy, hal, info,
// action) fill t_s, kind, state, chunk and text and leave the numbers empty.
#pragma once

#include <cstdio>
#include <memory>
#include <string>

#include "firmware/config.h"
#include "firmware/controller.h"
#include "firmware/state_machine.h"

namespace svla::firmware {

class TraceWriter {
public:
    ~TraceWriter();
    // Opens (truncates) the file and writes the header; the stdio buffer is reserved here.
    Status open(const std::string& path, const ExecutiveConfig& config, std::int64_t t0_ns);
    bool is_open() const { return file_ != nullptr; }
    void sample(const TraceRecord& r);
    void event(const Event& e, ExecState state);
    void executed(const ExecutedRecord& r);
    void flush();
    void close();
    std::uint64_t rows() const { return rows_; }
    const std::string& path() const { return path_; }

private:
    std::FILE* file_ = nullptr;
    std::unique_ptr<char[]> buffer_;
    std::string path_;
    std::int64_t t0_ns_ = 0;
    std::uint64_t rows_ = 0;
};

}  // namespace svla::firmware
