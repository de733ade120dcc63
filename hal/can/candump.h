// svla HAL — candump log files: the format `candump -l` writes and `canplayer -I` / `log2asc -I` read.
//
//   (1436509052.249713) vcan0 123#DEADBEEF
//   (1436509052.250001) vcan0 12345678#0102         29-bit identifier: 8 hex digits
//   (1436509052.250100) vcan0 123#R                 remote frame (optionally #R<dlc>)
//   (1436509052.250200) vcan0 123##1112233          CAN FD: '##', one hex flags digit, data
//   (1436509052.250300) vcan0 20000040#0000000000000000   error frame (CAN_ERR_FLAG | classes)
//
// Written as can-utils 2020.11 (Debian 12) does it: candump.c prints "(%010lu.%06lu) %s %s" and
// lib.c sprint_canframe the frame in upper-case hex without separators; the reader takes what
// lib.c parse_canframe takes ('.' between bytes, either case), and an optional trailing R/T
// direction mark (candump -x). Bad lines are refused with the line and column at fault.
#pragma once

#include <cstddef>
#include <cstdint>
#include <cstdio>

#include "hal/can/can_bus.h"
#include "hal/can/clock.h"

namespace svla::hal::can {

// Longest line we write or accept (an FD frame with 64 bytes and a long interface name fits).
constexpr size_t kMaxCandumpLine = 256;

struct CandumpRecord {
    int64_t time_ns = 0;  // seconds.microseconds of the line, as ns
    char iface[16] = {};
    CanFrame frame;       // frame.timestamp_ns == time_ns
};

// The frame part ("123#DEADBEEF"): writes at most cap bytes (NUL included), returns the length.
size_t format_canframe(const CanFrame& f, char* out, size_t cap);
// A whole log line with its '\n'. Returns the length, 0 when cap is too small.
size_t format_candump_line(const CanFrame& f, int64_t time_ns, const char* iface, char* out, size_t cap);

// Parses the frame part; `text` need not be NUL-terminated. kCorrupt naming the column on error.
Status parse_canframe(const char* text, size_t len, CanFrame& f);
// Parses one line (without or with its '\n').
Status parse_candump_line(const char* line, size_t len, CandumpRecord& out);

// Appends frames to a log file. Buffered in a fixed buffer: writing allocates nothing after open().
class CandumpWriter {
public:
    CandumpWriter() = default;
    ~CandumpWriter();
    CandumpWriter(const CandumpWriter&) = delete;
    CandumpWriter& operator=(const CandumpWriter&) = delete;

    Status open(const char* path);
    Status write(const CanFrame& f, int64_t time_ns, const char* iface);
    Status flush();
    void close();
    bool is_open() const { return file_ != nullptr; }
    uint64_t frames() const { return frames_; }

private:
    FILE* file_ = nullptr;
    char path_[200] = {};
    char buffer_[1 << 16];
    uint64_t frames_ = 0;
};

// Reads a log line by line.
class CandumpReader {
public:
    CandumpReader() = default;
    ~CandumpReader();
    CandumpReader(const CandumpReader&) = delete;
    CandumpReader& operator=(const CandumpReader&) = delete;

    Status open(const char* path);
    // true and the next record, false at the end; kCorrupt naming file:line for a bad line.
    Result<bool> next(CandumpRecord& out);
    int line() const { return line_; }
    void close();

private:
    FILE* file_ = nullptr;
    char path_[200] = {};
    int line_ = 0;
};

// A CanBus that passes everything to `inner` and writes what it sends and receives to a log.
// Sent frames are stamped with the bus clock at send time.
class RecordingBus final : public CanBus {
public:
    RecordingBus(CanBus& inner, CandumpWriter& log) : inner_(inner), log_(log) {}

    Status send(const CanFrame& f) override;
    Result<bool> receive(CanFrame& f) override;
    Result<bool> wait_readable(int64_t deadline_ns) override { return inner_.wait_readable(deadline_ns); }
    Status set_filters(const CanFilter* filters, int n) override { return inner_.set_filters(filters, n); }
    Status set_error_mask(uint32_t classes) override { return inner_.set_error_mask(classes); }
    const BusErrorState& error_state() const override { return inner_.error_state(); }
    Clock& clock() override { return inner_.clock(); }
    const char* name() const override { return inner_.name(); }

private:
    CanBus& inner_;
    CandumpWriter& log_;
};

// A passive listener: drains a bus into a log whenever polled (a SimProcess on a SimClock, or
// called from a loop). The bus should be an endpoint of its own, with error frames enabled.
class BusRecorder final : public SimProcess {
public:
    BusRecorder(CanBus& bus, CandumpWriter& log) : bus_(bus), log_(log) {}
    void poll(int64_t now_ns) override;
    const Error& last_error() const { return error_; }

private:
    CanBus& bus_;
    CandumpWriter& log_;
    Error error_;
};

struct ReplayOptions {
    bool paced = true;            // keep the log's timing (relative to the first frame)
    const char* only_iface = nullptr;  // replay only lines of this interface
    bool skip_error_frames = true;     // a controller cannot send error frames
    bool (*filter)(const CanFrame&) = nullptr;  // replay only frames it accepts (e.g. the master's)
};
// Sends the frames of a log onto a bus; returns how many were sent.
Result<uint64_t> replay_candump(CandumpReader& log, CanBus& bus, const ReplayOptions& options = {});

}  // namespace svla::hal::can
