// svla executive — trace CSV. See trace.h.
#include "firmware/trace.h"

#include <cerrno>
#include <cstring>

namespace svla::firmware {
namespace {

constexpr std::size_t kBufferBytes = 1 << 20;

// Copies text into a CSV field: quoted, quotes doubled, newlines flattened.
void csv_text(std::FILE* f, const char* s) {
    std::fputc('"', f);
    for (; *s; ++s) {
        if (*s == '"') std::fputc('"', f);
        std::fputc(*s == '\n' || *s == '\r' ? ' ' : *s, f);
    }
    std::fputc('"', f);
}

}  // namespace

TraceWriter::~TraceWriter() { close(); }

Status TraceWriter::open(const std::string& path, const ExecutiveConfig& c, std::int64_t t0_ns) {
    close();
    file_ = std::fopen(path.c_str(), "w");
    if (!file_) return Error::make(ErrorCode::kIo, "trace '%s': %s", path.c_str(), std::strerror(errno));
    buffer_.reset(new char[kBufferBytes]);
    std::setvbuf(file_, buffer_.get(), _IOFBF, kBufferBytes);
    path_ = path;
    t0_ns_ = t0_ns;
    std::fprintf(file_, "# svla-run trace; robot %s; control %.0f Hz; chunk_execute %d; action_period_ms %g; workspace %g %g %g %g %g %g\n",
                 hal::arm::robot_model_name(c.robot_model), c.control_rate_hz, c.chunk_execute, c.action_period_ms, c.workspace_min[0],
                 c.workspace_min[1], c.workspace_min[2], c.workspace_max[0], c.workspace_max[1], c.workspace_max[2]);
    std::fprintf(file_, "t_s,kind,state,chunk");
    for (int j = 1; j <= 7; ++j) std::fprintf(file_, ",q_cmd_%d", j);
    for (int j = 1; j <= 7; ++j) std::fprintf(file_, ",q_meas_%d", j);
    std::fprintf(file_, ",ee_cmd_x,ee_cmd_y,ee_cmd_z,ee_meas_x,ee_meas_y,ee_meas_z,gripper_cmd,gripper_meas,text\n");
    return Status();
}

void TraceWriter::sample(const TraceRecord& r) {
    if (!file_) return;
    std::fprintf(file_, "%.4f,sample,%s,%llu", (r.t_ns - t0_ns_) * 1e-9, exec_state_name(r.state), (unsigned long long)r.chunk_id);
    for (float v : r.q_cmd) std::fprintf(file_, ",%.6f", v);
    for (float v : r.q_meas) std::fprintf(file_, ",%.6f", v);
    for (float v : r.ee_cmd) std::fprintf(file_, ",%.5f", v);
    for (float v : r.ee_meas) std::fprintf(file_, ",%.5f", v);
    std::fprintf(file_, ",%.5f,%.5f,\n", r.gripper_cmd, r.gripper_meas);
    ++rows_;
}

void TraceWriter::event(const Event& e, ExecState state) {
    if (!file_) return;
    const ExecState s = e.kind == EventKind::kTransition ? e.to : state;
    std::fprintf(file_, "%.4f,%s,%s,%llu", (e.t_ns - t0_ns_) * 1e-9, event_kind_name(e.kind), exec_state_name(s),
                 (unsigned long long)e.chunk_id);
    for (int i = 0; i < 22; ++i) std::fputc(',', file_);
    std::fputc(',', file_);
    if (e.kind == EventKind::kTransition) {
        char text[260];
        std::snprintf(text, sizeof text, "%s -> %s: %s", exec_state_name(e.from), exec_state_name(e.to), e.text);
        csv_text(file_, text);
    } else {
        csv_text(file_, e.text);
    }
    std::fputc('\n', file_);
    ++rows_;
}

void TraceWriter::executed(const ExecutedRecord& r) {
    if (!file_) return;
    char text[200];
    std::snprintf(text, sizeof text, "step %d action [%.4f %.4f %.4f %.4f %.4f %.4f %.3f] gripper %.4f m", r.step, r.action[0], r.action[1],
                  r.action[2], r.action[3], r.action[4], r.action[5], r.action[6], r.gripper_width);
    std::fprintf(file_, "%.4f,action,RUNNING,%llu", (r.t_ns - t0_ns_) * 1e-9, (unsigned long long)r.chunk_id);
    for (int i = 0; i < 23; ++i) std::fputc(',', file_);
    csv_text(file_, text);
    std::fputc('\n', file_);
    ++rows_;
}

void TraceWriter::flush() {
    if (file_) std::fflush(file_);
}

void TraceWriter::close() {
    if (file_) std::fclose(file_);
    file_ = nullptr;
}

}  // namespace svla::firmware
