#include "hal/can/candump.h"

#include <cerrno>
#include <cstring>

namespace svla::hal::can {

namespace {
constexpr char kHex[] = "0123456789ABCDEF";

int hex_value(char c) {
    if (c >= '0' && c <= '9') return c - '0';
    if (c >= 'a' && c <= 'f') return c - 'a' + 10;
    if (c >= 'A' && c <= 'F') return c - 'A' + 10;
    return -1;
}

Error bad(size_t col, const char* what) {
    return Error::make(ErrorCode::kCorrupt, "candump: column %zu: %s", col + 1, what);
}

// A bounded writer into a char buffer.
struct Out {
    char* p;
    size_t cap, n = 0;
    void put(char c) {
        if (n + 1 < cap) p[n] = c;
        n++;
    }
    void hex(uint32_t v, int digits) {
        for (int i = digits - 1; i >= 0; i--) put(kHex[(v >> (4 * i)) & 0xF]);
    }
};
}  // namespace

size_t format_canframe(const CanFrame& f, char* out, size_t cap) {
    Out o{out, cap};
    // sprint_canframe: error and extended ids with 8 digits, standard ids with 3.
    if (f.is_error()) {
        o.hex(f.id & (CanFrame::kErrMask | CanFrame::kErrFlag), 8);
    } else if (f.is_extended()) {
        o.hex(f.id & CanFrame::kEffMask, 8);
    } else {
        o.hex(f.id & CanFrame::kSffMask, 3);
    }
    o.put('#');
    const uint8_t len = f.len > CanFrame::kMaxFdLen ? CanFrame::kMaxFdLen : f.len;
    if (!f.is_fd() && f.is_remote()) {
        o.put('R');
        if (len > 0 && len <= 8) o.put(kHex[len]);
    } else {
        if (f.is_fd()) {
            o.put('#');
            o.put(kHex[f.flags & (CanFrame::kBrs | CanFrame::kEsi)]);
        }
        for (int i = 0; i < len; i++) o.hex(f.data[i], 2);
    }
    if (cap) out[o.n < cap ? o.n : cap - 1] = '\0';
    return o.n;
}

size_t format_candump_line(const CanFrame& f, int64_t time_ns, const char* iface, char* out, size_t cap) {
    if (time_ns < 0) time_ns = 0;
    const unsigned long long sec = static_cast<unsigned long long>(time_ns / 1'000'000'000);
    const unsigned long usec = static_cast<unsigned long>((time_ns % 1'000'000'000) / 1000);
    int n = std::snprintf(out, cap, "(%010llu.%06lu) %s ", sec, usec, iface);
    if (n < 0 || static_cast<size_t>(n) >= cap) return 0;
    size_t m = format_canframe(f, out + n, cap - static_cast<size_t>(n));
    if (n + m + 2 > cap) return 0;
    out[n + m] = '\n';
    out[n + m + 1] = '\0';
    return static_cast<size_t>(n) + m + 1;
}

Status parse_canframe(const char* s, size_t len, CanFrame& f) {
    f = CanFrame{};
    size_t i = 0;
    // Identifier: 3 hex digits (SFF) or 8 (EFF, or an error frame when CAN_ERR_FLAG is set).
    size_t digits = 0;
    while (digits < len && digits < 9 && hex_value(s[digits]) >= 0) digits++;
    if (digits >= len || s[digits] != '#') return bad(digits, "expected '#' after a 3- or 8-digit hex identifier");
    if (digits != 3 && digits != 8) return bad(0, "identifier must have 3 (standard) or 8 (extended) hex digits");
    uint32_t id = 0;
    for (size_t k = 0; k < digits; k++) id = (id << 4) | static_cast<uint32_t>(hex_value(s[k]));
    if (digits == 3) {
        if (id > CanFrame::kSffMask) return bad(0, "standard identifier above 0x7FF");
        f.id = id;
    } else if (id & CanFrame::kErrFlag) {
        if (id & (CanFrame::kEffFlag | CanFrame::kRtrFlag)) return bad(0, "error frame id with EFF/RTR bits");
        f.id = id;
    } else {
        if (id & ~CanFrame::kEffMask) return bad(0, "extended identifier above 0x1FFFFFFF");
        f.id = id | CanFrame::kEffFlag;
    }
    i = digits + 1;

    size_t max_len = CanFrame::kMaxClassicLen;
    if (i < len && (s[i] == 'R' || s[i] == 'r')) {
        if (f.is_error()) return bad(i, "an error frame cannot be a remote frame");
        f.id |= CanFrame::kRtrFlag;
        i++;
        if (i < len) {
            int v = hex_value(s[i]);
            if (v < 0 || v > 8) return bad(i, "remote frame length must be one digit 0..8");
            f.len = static_cast<uint8_t>(v);
            i++;
        }
        if (i != len) return bad(i, "unexpected text after a remote frame");
        return {};
    }
    if (i < len && s[i] == '#') {  // CAN FD: '##' then one hex digit of flags
        if (f.is_error()) return bad(i, "an error frame cannot be CAN FD");
        i++;
        int fl = i < len ? hex_value(s[i]) : -1;
        if (fl < 0 || (fl & ~(CanFrame::kBrs | CanFrame::kEsi))) return bad(i, "CAN FD flags must be one hex digit 0..3");
        f.flags = static_cast<uint8_t>(CanFrame::kFd | fl);
        i++;
        max_len = CanFrame::kMaxFdLen;
    }
    size_t n = 0;
    while (i < len) {
        if (s[i] == '.') {
            i++;
            continue;
        }
        if (n == max_len) return bad(i, max_len == 8 ? "more than 8 data bytes in a classic frame" : "more than 64 data bytes");
        int hi = hex_value(s[i]);
        int lo = i + 1 < len ? hex_value(s[i + 1]) : -1;
        if (hi < 0 || lo < 0) return bad(i, "data must be pairs of hex digits");
        f.data[n++] = static_cast<uint8_t>(hi << 4 | lo);
        i += 2;
    }
    f.len = static_cast<uint8_t>(n);
    if (f.is_fd() && !is_valid_fd_len(f.len)) return bad(len, "CAN FD length must be 0..8, 12, 16, 20, 24, 32, 48 or 64");
    if (f.is_error() && f.len != 8) return bad(len, "an error frame has exactly 8 data bytes");
    return {};
}

Status parse_candump_line(const char* line, size_t len, CandumpRecord& out) {
    out = CandumpRecord{};
    while (len > 0 && (line[len - 1] == '\n' || line[len - 1] == '\r')) len--;
    size_t i = 0;
    if (i >= len || line[i] != '(') return bad(i, "a line starts with '(' and the time");
    i++;
    uint64_t sec = 0;
    size_t start = i;
    while (i < len && line[i] >= '0' && line[i] <= '9') {
        if (i - start >= 11) return bad(i, "seconds have too many digits");
        sec = sec * 10 + static_cast<uint64_t>(line[i] - '0');
        i++;
    }
    if (i == start || i >= len || line[i] != '.') return bad(i, "expected seconds, '.' and microseconds");
    if (sec > 9'000'000'000ull) return bad(start, "seconds out of range (after the year 2255)");
    i++;
    uint64_t usec = 0;
    start = i;
    while (i < len && line[i] >= '0' && line[i] <= '9') {
        if (i - start >= 6) return bad(i, "microseconds have more than 6 digits");
        usec = usec * 10 + static_cast<uint64_t>(line[i] - '0');
        i++;
    }
    // canplayer reads the part after '.' as an integer number of microseconds; so do we.
    if (i == start || i >= len || line[i] != ')') return bad(i, "expected microseconds and ')'");
    i++;
    out.time_ns = static_cast<int64_t>(sec) * 1'000'000'000 + static_cast<int64_t>(usec) * 1000;
    if (i >= len || line[i] != ' ') return bad(i, "expected a space after the time");
    while (i < len && line[i] == ' ') i++;
    start = i;
    while (i < len && line[i] != ' ' && line[i] != '\t') {
        if (line[i] < 0x21 || line[i] > 0x7E) return bad(i, "interface names are printable characters");
        i++;
    }
    if (i == start) return bad(i, "missing interface name");
    if (i - start >= sizeof out.iface) return bad(start, "interface name longer than 15 characters");
    std::memcpy(out.iface, line + start, i - start);
    out.iface[i - start] = '\0';
    while (i < len && line[i] == ' ') i++;
    start = i;
    while (i < len && line[i] != ' ' && line[i] != '\t') i++;
    if (i == start) return bad(i, "missing frame");
    Status st = parse_canframe(line + start, i - start, out.frame);
    if (!st.ok()) return Error::make(ErrorCode::kCorrupt, "frame at column %zu: %s", start + 1, st.message());
    // Optional direction mark of candump -x, then nothing.
    while (i < len && (line[i] == ' ' || line[i] == '\t')) i++;
    if (i < len && (line[i] == 'R' || line[i] == 'T')) {
        i++;
        while (i < len && (line[i] == ' ' || line[i] == '\t')) i++;
    }
    if (i != len) return bad(i, "unexpected text after the frame");
    out.frame.timestamp_ns = out.time_ns;
    return {};
}

// ---------------------------------------------------------------------------------------------

CandumpWriter::~CandumpWriter() { close(); }

Status CandumpWriter::open(const char* path) {
    close();
    std::snprintf(path_, sizeof path_, "%s", path);
    file_ = std::fopen(path, "w");
    if (!file_) return Error::make(ErrorCode::kIo, "candump log %s: %s", path, std::strerror(errno));
    std::setvbuf(file_, buffer_, _IOFBF, sizeof buffer_);
    frames_ = 0;
    return {};
}

Status CandumpWriter::write(const CanFrame& f, int64_t time_ns, const char* iface) {
    if (!file_) return Error(ErrorCode::kState, "candump log: not open");
    char line[kMaxCandumpLine];
    size_t n = format_candump_line(f, time_ns, iface, line, sizeof line);
    if (n == 0) return Error::make(ErrorCode::kInvalidArgument, "candump log %s: line too long", path_);
    if (std::fwrite(line, 1, n, file_) != n) return Error::make(ErrorCode::kIo, "candump log %s: write failed", path_);
    frames_++;
    return {};
}

Status CandumpWriter::flush() {
    if (file_ && std::fflush(file_) != 0) return Error::make(ErrorCode::kIo, "candump log %s: %s", path_, std::strerror(errno));
    return {};
}

void CandumpWriter::close() {
    if (file_) std::fclose(file_);
    file_ = nullptr;
}

CandumpReader::~CandumpReader() { close(); }

Status CandumpReader::open(const char* path) {
    close();
    std::snprintf(path_, sizeof path_, "%s", path);
    file_ = std::fopen(path, "r");
    if (!file_) return Error::make(ErrorCode::kNotFound, "candump log %s: %s", path, std::strerror(errno));
    line_ = 0;
    return {};
}

void CandumpReader::close() {
    if (file_) std::fclose(file_);
    file_ = nullptr;
}

Result<bool> CandumpReader::next(CandumpRecord& out) {
    if (!file_) return Error(ErrorCode::kState, "candump log: not open");
    char buf[kMaxCandumpLine + 2];
    for (;;) {
        if (!std::fgets(buf, sizeof buf, file_)) {
            if (std::ferror(file_)) return Error::make(ErrorCode::kIo, "candump log %s: read error", path_);
            return false;
        }
        line_++;
        size_t n = std::strlen(buf);
        if (n == sizeof buf - 1 && buf[n - 1] != '\n') {
            return Error::make(ErrorCode::kCorrupt, "%s:%d: line longer than %zu characters", path_, line_, kMaxCandumpLine);
        }
        size_t k = 0;
        while (k < n && (buf[k] == ' ' || buf[k] == '\t' || buf[k] == '\n' || buf[k] == '\r')) k++;
        if (k == n) continue;  // blank line
        Status st = parse_candump_line(buf, n, out);
        if (!st.ok()) return Error::make(ErrorCode::kCorrupt, "%s:%d: %s", path_, line_, st.message());
        return true;
    }
}

// ---------------------------------------------------------------------------------------------

Status RecordingBus::send(const CanFrame& f) {
    Status s = inner_.send(f);
    if (s.ok()) SVLA_TRY(log_.write(f, inner_.clock().now_ns(), inner_.name()));
    return s;
}

Result<bool> RecordingBus::receive(CanFrame& f) {
    Result<bool> r = inner_.receive(f);
    if (r.ok() && *r) SVLA_TRY(log_.write(f, f.timestamp_ns, inner_.name()));
    return r;
}

void BusRecorder::poll(int64_t) {
    CanFrame f;
    for (;;) {
        Result<bool> r = bus_.receive(f);
        if (!r.ok()) {
            error_ = r.error();
            return;
        }
        if (!*r) return;
        Status s = log_.write(f, f.timestamp_ns, bus_.name());
        if (!s.ok()) error_ = s.error();
    }
}

Result<uint64_t> replay_candump(CandumpReader& log, CanBus& bus, const ReplayOptions& options) {
    CandumpRecord rec;
    uint64_t sent = 0;
    bool first = true;
    int64_t log_start = 0, bus_start = 0;
    for (;;) {
        Result<bool> got = log.next(rec);
        if (!got.ok()) return got.error();
        if (!*got) return sent;
        if (options.only_iface && std::strcmp(options.only_iface, rec.iface) != 0) continue;
        if (rec.frame.is_error() && options.skip_error_frames) continue;
        if (options.filter && !options.filter(rec.frame)) continue;
        if (first) {
            log_start = rec.time_ns;
            bus_start = bus.clock().now_ns();
            first = false;
        }
        if (options.paced) bus.clock().sleep_until(bus_start + (rec.time_ns - log_start));
        CanFrame f = rec.frame;
        f.timestamp_ns = 0;
        Status s = bus.send(f);
        if (!s.ok()) return s.error().with_context("replaying line %d", log.line());
        sent++;
    }
}

}  // namespace svla::hal::can
