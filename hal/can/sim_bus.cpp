#include "hal/can/sim_bus.h"

#include <fcntl.h>
#include <linux/futex.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <sys/syscall.h>
#include <unistd.h>

#include <cerrno>
#include <climits>
#include <cstring>
#include <type_traits>
#include <new>

namespace svla::hal::can {

namespace {
constexpr uint64_t kMagic = 0x53564c4153494d42ull;  // "SVLASIMB"
constexpr uint32_t kVersion = 2;  // 2: slot payloads as atomic words

struct alignas(64) EndpointShared {
    std::atomic<uint32_t> in_use;
    std::atomic<uint32_t> bus_off;
    // Frames published in [off_from, off_until) never reach this endpoint: its controller was
    // bus-off while they were on the wire.
    std::atomic<uint64_t> off_from;
    std::atomic<uint64_t> off_until;
    uint32_t n_faults;
    char name[16];
    LinkFault faults[SimBus::kMaxFaults];
};

// What a slot carries: one frame on the wire and who may see it when.
struct SlotPayload {
    int64_t visible_ns;
    int32_t sender;  // endpoint index, -1 for injected frames
    int32_t target;  // endpoint index, -1 for everybody
    CanFrame frame;
};
constexpr size_t kPayloadWords = (sizeof(SlotPayload) + 7) / 8;

// A seqlock slot. The payload is held in relaxed atomic words, not plain fields: a reader may copy
// a slot while a writer that lapped the ring overwrites it (it then sees seq change and drops the
// copy), and with plain memory that overlap is a data race — undefined behaviour, and what
// ThreadSanitizer reported (SimBus::publish against SimBusEndpoint::peek).
struct alignas(64) Slot {
    std::atomic<uint64_t> seq;  // 2*pos+2 once frame `pos` is in; odd while it is being written
    std::atomic<uint64_t> words[kPayloadWords];

    void store(const SlotPayload& p) {
        uint64_t w[kPayloadWords] = {};
        std::memcpy(w, &p, sizeof p);
        for (size_t i = 0; i < kPayloadWords; ++i) words[i].store(w[i], std::memory_order_relaxed);
    }
    SlotPayload load() const {
        uint64_t w[kPayloadWords];
        for (size_t i = 0; i < kPayloadWords; ++i) w[i] = words[i].load(std::memory_order_relaxed);
        SlotPayload p;
        std::memcpy(&p, w, sizeof p);
        return p;
    }
};
static_assert(std::is_trivially_copyable_v<SlotPayload>, "a slot's payload is copied as words");
static_assert(std::atomic<uint64_t>::is_always_lock_free, "slots live in shared memory");

// splitmix64: small, fast, good enough for fault injection.
uint64_t next_random(uint64_t& s) {
    uint64_t z = (s += 0x9E3779B97F4A7C15ull);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    return z ^ (z >> 31);
}

long futex(std::atomic<uint32_t>* addr, int op, uint32_t val, const timespec* ts) {
    return syscall(SYS_futex, reinterpret_cast<uint32_t*>(addr), op, val, ts, nullptr, 0);
}
}  // namespace

struct alignas(64) SimBus::Shared {
    uint64_t magic;
    uint32_t version;
    uint32_t slots;
    SimBusConfig config;
    std::atomic<uint64_t> head;
    std::atomic<uint32_t> futex_word;  // bumped after every publish; readers sleep on it
    std::atomic<uint32_t> waiters;
    std::atomic<int64_t> wire_free_ns;  // when the wire is free again (bitrate model)
    std::atomic<uint64_t> dropped;
    std::atomic<uint64_t> corrupted;
    std::atomic<uint32_t> fault_lock;  // guards EndpointShared::faults against concurrent updates
    EndpointShared endpoints[SimBus::kMaxEndpoints];

    Slot* ring() { return reinterpret_cast<Slot*>(this + 1); }
    void lock() { while (fault_lock.exchange(1, std::memory_order_acquire)) {} }
    void unlock() { fault_lock.store(0, std::memory_order_release); }
};

static size_t layout_bytes(uint32_t slots) { return sizeof(SimBus::Shared) + size_t{slots} * sizeof(Slot); }

// ---------------------------------------------------------------------------------------------
// SimBus

SimBus::~SimBus() {
    if (!shared_) return;
    if (owns_memory_) {
        shared_->~Shared();
        ::operator delete(static_cast<void*>(shared_), std::align_val_t{64});
    } else {
        munmap(shared_, mapped_bytes_);
    }
    shared_ = nullptr;
}

Status SimBus::init_layout(const SimBusConfig& config) {
    new (shared_) Shared();
    Shared& s = *shared_;
    s.slots = config.slots;
    s.config = config;
    s.head.store(0);
    s.futex_word.store(0);
    s.waiters.store(0);
    s.wire_free_ns.store(0);
    s.dropped.store(0);
    s.corrupted.store(0);
    s.fault_lock.store(0);
    for (auto& e : s.endpoints) {
        e.in_use.store(0);
        e.bus_off.store(0);
        e.off_from.store(0);
        e.off_until.store(0);
        e.n_faults = 0;
        e.name[0] = '\0';
    }
    for (uint32_t i = 0; i < config.slots; i++) {
        Slot* slot = new (&s.ring()[i]) Slot();
        slot->seq.store(0);
    }
    s.version = kVersion;
    std::atomic_thread_fence(std::memory_order_release);
    s.magic = kMagic;
    return {};
}

static Status check_config(const SimBusConfig& c) {
    if (c.slots < 64 || (c.slots & (c.slots - 1)) != 0 || c.slots > (1u << 20))
        return Error::make(ErrorCode::kInvalidArgument, "SimBus: slots must be a power of two in 64..2^20, got %u", c.slots);
    if (c.latency_ns < 0 || c.jitter_ns < 0)
        return Error(ErrorCode::kInvalidArgument, "SimBus: latency and jitter must not be negative");
    return {};
}

Status SimBus::create(Clock& clock, const SimBusConfig& config) {
    if (shared_) return Error(ErrorCode::kState, "SimBus: already open");
    SVLA_TRY(check_config(config));
    void* mem = ::operator new(layout_bytes(config.slots), std::align_val_t{64});
    shared_ = static_cast<Shared*>(mem);
    owns_memory_ = true;
    clock_ = &clock;
    return init_layout(config);
}

Status SimBus::create_shared(const char* path, const SimBusConfig& config) {
    if (shared_) return Error(ErrorCode::kState, "SimBus: already open");
    SVLA_TRY(check_config(config));
    ::unlink(path);
    int fd = ::open(path, O_RDWR | O_CREAT | O_EXCL | O_CLOEXEC, 0600);
    if (fd < 0) return Error::make(ErrorCode::kIo, "SimBus: create %s: %s", path, std::strerror(errno));
    const size_t bytes = layout_bytes(config.slots);
    if (ftruncate(fd, static_cast<off_t>(bytes)) < 0) {
        Error e = Error::make(ErrorCode::kIo, "SimBus: size %s to %zu bytes: %s", path, bytes, std::strerror(errno));
        ::close(fd);
        return e;
    }
    void* mem = mmap(nullptr, bytes, PROT_READ | PROT_WRITE, MAP_SHARED, fd, 0);
    ::close(fd);
    if (mem == MAP_FAILED) return Error::make(ErrorCode::kIo, "SimBus: mmap %s: %s", path, std::strerror(errno));
    shared_ = static_cast<Shared*>(mem);
    mapped_bytes_ = bytes;
    owns_memory_ = false;
    clock_ = &monotonic_clock();  // the only time base two processes share
    return init_layout(config);
}

Status SimBus::attach_shared(const char* path) {
    if (shared_) return Error(ErrorCode::kState, "SimBus: already open");
    int fd = ::open(path, O_RDWR | O_CLOEXEC);
    if (fd < 0) return Error::make(ErrorCode::kNotFound, "SimBus: open %s: %s", path, std::strerror(errno));
    struct stat st;
    if (fstat(fd, &st) < 0 || st.st_size < static_cast<off_t>(sizeof(Shared))) {
        ::close(fd);
        return Error::make(ErrorCode::kCorrupt, "SimBus: %s is too small to be a bus", path);
    }
    const size_t bytes = static_cast<size_t>(st.st_size);
    void* mem = mmap(nullptr, bytes, PROT_READ | PROT_WRITE, MAP_SHARED, fd, 0);
    ::close(fd);
    if (mem == MAP_FAILED) return Error::make(ErrorCode::kIo, "SimBus: mmap %s: %s", path, std::strerror(errno));
    Shared* s = static_cast<Shared*>(mem);
    if (s->magic != kMagic || s->version != kVersion || layout_bytes(s->slots) != bytes) {
        munmap(mem, bytes);
        return Error::make(ErrorCode::kCorrupt, "SimBus: %s is not a svla SimBus v%u (or not initialised yet)", path, kVersion);
    }
    shared_ = s;
    mapped_bytes_ = bytes;
    owns_memory_ = false;
    clock_ = &monotonic_clock();
    return {};
}

void SimBus::unlink_shared(const char* path) { ::unlink(path); }

void SimBus::release_local(int64_t now) {
    for (SimBusEndpoint* ep : local_)
        if (ep) (void)ep->release_delayed(now);
}

Status SimBus::open_endpoint(SimBusEndpoint& ep, const char* name) {
    if (!shared_) return Error(ErrorCode::kState, "SimBus: not open");
    ep.close();
    for (int i = 0; i < kMaxEndpoints; i++) {
        uint32_t expected = 0;
        EndpointShared& e = shared_->endpoints[i];
        if (!e.in_use.compare_exchange_strong(expected, 1)) continue;
        e.bus_off.store(0);
        e.off_from.store(0);
        e.off_until.store(0);
        shared_->lock();
        e.n_faults = 0;
        shared_->unlock();
        std::snprintf(e.name, sizeof e.name, "%s", name ? name : "sim0");
        ep.bus_ = this;
        ep.index_ = i;
        ep.read_ = shared_->head.load(std::memory_order_acquire);  // sees what is sent from now on
        ep.state_ = BusErrorState{};
        ep.n_filters_ = 1;
        ep.filters_[0] = CanFilter{0, 0};
        ep.error_mask_ = 0;
        for (auto& t : ep.in_flight_) t = 0;
        for (bool& d : ep.delayed_used_) d = false;
        ep.overruns_ = 0;
        ep.rng_ = shared_->config.seed * 0x100000001B3ull + static_cast<uint64_t>(i) + 1;
        local_[i] = &ep;
        return {};
    }
    return Error::make(ErrorCode::kOutOfMemory, "SimBus: all %d endpoints are in use", kMaxEndpoints);
}

int64_t SimBus::wire_time_ns(const CanFrame& f) const {
    const uint32_t bitrate = shared_->config.bitrate;
    if (bitrate == 0) return 0;
    // Worst-case bit count with stuffing (the classic formula for CAN 2.0): SFF 8n+44 plus
    // (34+8n-1)/4 stuff bits, EFF 8n+64 plus (54+8n-1)/4. FD frames are timed the same way at
    // the nominal bitrate (no bit-rate switch model).
    const int n = f.is_remote() ? 0 : f.len;
    const int bits = f.is_extended() ? 8 * n + 64 + (54 + 8 * n - 1) / 4 : 8 * n + 44 + (34 + 8 * n - 1) / 4;
    return static_cast<int64_t>(bits) * 1'000'000'000 / bitrate;
}

void SimBus::publish(const CanFrame& f, int64_t visible_ns, int sender, int target) {
    Shared& s = *shared_;
    const uint64_t pos = s.head.fetch_add(1, std::memory_order_acq_rel);
    Slot& slot = s.ring()[pos & (s.slots - 1)];
    slot.seq.store(2 * pos + 1, std::memory_order_relaxed);
    std::atomic_thread_fence(std::memory_order_release);
    slot.store(SlotPayload{visible_ns, sender, target, f});
    slot.seq.store(2 * pos + 2, std::memory_order_release);
    wake_readers();
}

void SimBus::wake_readers() {
    shared_->futex_word.fetch_add(1, std::memory_order_release);
    if (shared_->waiters.load(std::memory_order_acquire) > 0) futex(&shared_->futex_word, FUTEX_WAKE, INT_MAX, nullptr);
}

void SimBus::wait_for_change(uint32_t seen, int64_t deadline_ns) {
    Clock& c = *clock_;
    const int64_t now = c.now_ns();
    if (deadline_ns <= now) return;
    if (c.simulated()) {
        // Simulated time: move one tick (running the simulated processes), then look again.
        const int64_t tick = static_cast<SimClock&>(c).tick_ns();
        const int64_t next = (now / tick + 1) * tick;
        c.sleep_until(next < deadline_ns ? next : deadline_ns);
        return;
    }
    const int64_t left = deadline_ns - now;
    timespec ts{static_cast<time_t>(left / 1'000'000'000), static_cast<long>(left % 1'000'000'000)};
    shared_->waiters.fetch_add(1, std::memory_order_acq_rel);
    if (shared_->futex_word.load(std::memory_order_acquire) == seen) futex(&shared_->futex_word, FUTEX_WAIT, seen, &ts);
    shared_->waiters.fetch_sub(1, std::memory_order_acq_rel);
}

Status SimBus::set_link_faults(int endpoint, const LinkFault* rules, int n) {
    if (!shared_) return Error(ErrorCode::kState, "SimBus: not open");
    if (endpoint < 0 || endpoint >= kMaxEndpoints || n < 0 || n > kMaxFaults)
        return Error::make(ErrorCode::kInvalidArgument, "SimBus: fault rules for endpoint %d: %d rules (at most %d)",
                           endpoint, n, kMaxFaults);
    EndpointShared& e = shared_->endpoints[endpoint];
    shared_->lock();
    for (int i = 0; i < n; i++) e.faults[i] = rules[i];
    e.n_faults = static_cast<uint32_t>(n);
    shared_->unlock();
    return {};
}

Status SimBus::set_bus_off(int endpoint) {
    if (!shared_) return Error(ErrorCode::kState, "SimBus: not open");
    if (endpoint < 0 || endpoint >= kMaxEndpoints) return Error(ErrorCode::kInvalidArgument, "SimBus: no such endpoint");
    EndpointShared& e = shared_->endpoints[endpoint];
    if (e.bus_off.exchange(1, std::memory_order_acq_rel)) return {};  // already bus-off
    e.off_until.store(UINT64_MAX, std::memory_order_release);
    e.off_from.store(shared_->head.load(std::memory_order_acquire), std::memory_order_release);
    uint8_t data[8] = {0, 0, 0, 0, 0, 0, 255, 0};  // TX error counter saturated
    publish(make_error_frame(err::kBusOff | err::kCnt, data), clock_->now_ns(), -1, endpoint);
    return {};
}

Status SimBus::restart(int endpoint) {
    if (!shared_) return Error(ErrorCode::kState, "SimBus: not open");
    if (endpoint < 0 || endpoint >= kMaxEndpoints) return Error(ErrorCode::kInvalidArgument, "SimBus: no such endpoint");
    // The error frame goes out first: the endpoint must not see frames of the restarted bus before
    // it knows it restarted.
    EndpointShared& e = shared_->endpoints[endpoint];
    if (!e.bus_off.load(std::memory_order_acquire)) return {};
    e.off_until.store(shared_->head.load(std::memory_order_acquire), std::memory_order_release);
    publish(make_error_frame(err::kRestarted), clock_->now_ns(), -1, endpoint);
    e.bus_off.store(0, std::memory_order_release);
    return {};
}

Status SimBus::inject_error_frame(int endpoint, const CanFrame& error_frame) {
    if (!shared_) return Error(ErrorCode::kState, "SimBus: not open");
    if (!error_frame.is_error() || error_frame.len != 8)
        return Error(ErrorCode::kInvalidArgument, "SimBus: inject_error_frame needs an error frame (kErrFlag, len 8)");
    if (endpoint < -1 || endpoint >= kMaxEndpoints) return Error(ErrorCode::kInvalidArgument, "SimBus: no such endpoint");
    publish(error_frame, clock_->now_ns(), -1, endpoint);
    return {};
}

Status SimBus::set_bitrate(uint32_t bitrate) {
    if (!shared_) return Error(ErrorCode::kState, "SimBus: not open");
    shared_->config.bitrate = bitrate;
    return {};
}

Status SimBus::inject_raw(const CanFrame& f) {
    if (!shared_) return Error(ErrorCode::kState, "SimBus: not open");
    CanFrame g = f;
    if (g.len > CanFrame::kMaxFdLen) g.len = CanFrame::kMaxFdLen;
    publish(g, clock_->now_ns() + shared_->config.latency_ns, -1, -1);
    return {};
}

uint64_t SimBus::frames_published() const { return shared_ ? shared_->head.load() : 0; }
uint64_t SimBus::frames_dropped() const { return shared_ ? shared_->dropped.load() : 0; }
uint64_t SimBus::frames_corrupted() const { return shared_ ? shared_->corrupted.load() : 0; }

// ---------------------------------------------------------------------------------------------
// SimBusEndpoint

SimBusEndpoint::~SimBusEndpoint() { close(); }

void SimBusEndpoint::close() {
    if (bus_) bus_->local_[index_] = nullptr;
    if (bus_ && bus_->shared_) bus_->shared_->endpoints[index_].in_use.store(0, std::memory_order_release);
    bus_ = nullptr;
    index_ = -1;
}

Clock& SimBusEndpoint::clock() { return bus_ ? bus_->clock() : monotonic_clock(); }

const char* SimBusEndpoint::name() const { return bus_ ? bus_->shared_->endpoints[index_].name : "sim?"; }

Status SimBusEndpoint::set_filters(const CanFilter* filters, int n) {
    if (n < 0 || n > kMaxFilters)
        return Error::make(ErrorCode::kInvalidArgument, "SimBus %s: %d filters (at most %d)", name(), n, kMaxFilters);
    for (int i = 0; i < n; i++) filters_[i] = filters[i];
    n_filters_ = n;
    return {};
}

Status SimBusEndpoint::set_error_mask(uint32_t classes) {
    error_mask_ = classes & err::kAll;
    return {};
}

bool SimBusEndpoint::accepts(const CanFrame& f) const {
    if (f.is_error()) return (f.id & error_mask_ & err::kAll) != 0;
    for (int i = 0; i < n_filters_; i++)
        if (filter_matches(filters_[i], f.id)) return true;
    return false;
}

Status SimBusEndpoint::send(const CanFrame& f) {
    if (!bus_) return Error(ErrorCode::kState, "SimBus: endpoint not open");
    if (!is_well_formed(f) || f.is_error())
        return Error::make(ErrorCode::kInvalidArgument, "SimBus %s: malformed frame id 0x%X len %u", name(), f.id, f.len);
    SimBus::Shared& s = *bus_->shared_;
    EndpointShared& me = s.endpoints[index_];
    if (me.bus_off.load(std::memory_order_acquire))
        return Error::make(ErrorCode::kDevice, "SimBus %s: controller is bus-off; frame 0x%X not sent", name(), f.ident());

    const int64_t now = bus_->clock().now_ns();
    bus_->release_local(now);
    // TX queue: frames still on the wire (or held back by a delay rule) occupy it, as the qlen of
    // a CAN interface.
    int free_slot = -1;
    for (int i = 0; i < kTxQueueLength; i++)
        if (in_flight_[i] <= now) { free_slot = i; break; }
    if (free_slot < 0) {
        state_.tx_backpressure++;
        return Error::make(ErrorCode::kIo, "SimBus %s: TX queue full (ENOBUFS): %d frames on the wire; frame 0x%X not sent",
                           name(), kTxQueueLength, f.ident());
    }

    CanFrame out = f;
    out.timestamp_ns = 0;
    int64_t extra_delay = 0;
    bool drop = false, corrupt = false;
    s.lock();
    for (uint32_t i = 0; i < me.n_faults; i++) {
        const LinkFault& r = me.faults[i];
        if ((f.ident() & r.mask) != (r.id & r.mask)) continue;
        if (r.drop_per_million && next_random(rng_) % 1'000'000 < r.drop_per_million) drop = true;
        if (r.corrupt_per_million && next_random(rng_) % 1'000'000 < r.corrupt_per_million) corrupt = true;
        extra_delay += r.extra_delay_ns;
    }
    s.unlock();
    if (drop) {
        s.dropped.fetch_add(1, std::memory_order_relaxed);
        return {};  // lost on the wire: the sender does not know
    }
    if (corrupt) {
        s.corrupted.fetch_add(1, std::memory_order_relaxed);
        const uint64_t r = next_random(rng_);
        if (out.len > 0 && (r & 1)) {
            out.data[(r >> 8) % out.len] ^= static_cast<uint8_t>(1u << ((r >> 16) % 8));
        } else {
            out.len = static_cast<uint8_t>((r >> 24) % 9);  // a wrong DLC
        }
    }

    if (extra_delay > 0) {
        delayed_[free_slot] = out;
        delayed_until_[free_slot] = now + extra_delay;
        delayed_used_[free_slot] = true;
        in_flight_[free_slot] = INT64_MAX;  // taken until transmitted
        return {};
    }
    transmit(out, now, free_slot);
    return {};
}

void SimBusEndpoint::transmit(const CanFrame& out, int64_t at, int slot) {
    SimBus::Shared& s = *bus_->shared_;
    // The wire: frames occupy it one after another.
    const int64_t wire = bus_->wire_time_ns(out);
    int64_t wire_end = at;
    if (wire > 0) {
        int64_t free_at = s.wire_free_ns.load(std::memory_order_acquire);
        do {
            wire_end = (free_at > at ? free_at : at) + wire;
        } while (!s.wire_free_ns.compare_exchange_weak(free_at, wire_end, std::memory_order_acq_rel));
    }
    in_flight_[slot] = wire_end;
    int64_t jitter = 0;
    if (s.config.jitter_ns > 0) jitter = static_cast<int64_t>(next_random(rng_) % static_cast<uint64_t>(s.config.jitter_ns + 1));
    bus_->publish(out, wire_end + s.config.latency_ns + jitter, index_, -1);
}

int64_t SimBusEndpoint::release_delayed(int64_t now) {
    for (;;) {  // oldest first, so one node's frames keep their order
        int oldest = -1;
        for (int i = 0; i < kTxQueueLength; i++)
            if (delayed_used_[i] && (oldest < 0 || delayed_until_[i] < delayed_until_[oldest])) oldest = i;
        if (oldest < 0) return INT64_MAX;
        if (delayed_until_[oldest] > now) return delayed_until_[oldest];
        delayed_used_[oldest] = false;
        transmit(delayed_[oldest], delayed_until_[oldest], oldest);
    }
}

int SimBusEndpoint::peek(CanFrame& f, int64_t now, int64_t& next_visible_ns, bool consume) {
    SimBus::Shared& s = *bus_->shared_;
    const uint64_t head = s.head.load(std::memory_order_acquire);
    if (read_ >= head) return 0;
    if (head - read_ > s.slots) {  // lapped: the oldest frames are gone
        overruns_ += head - s.slots - read_;
        state_.rx_overflows++;
        read_ = head - s.slots;
    }
    Slot& slot = s.ring()[read_ & (s.slots - 1)];
    const uint64_t want = 2 * read_ + 2;
    const uint64_t seq = slot.seq.load(std::memory_order_acquire);
    if (seq < want) return 0;  // still being written
    if (seq > want) {
        overruns_++;
        state_.rx_overflows++;
        read_++;
        return -2;
    }
    const SlotPayload copy = slot.load();
    const int64_t visible = copy.visible_ns;
    const int sender = copy.sender, target = copy.target;
    f = copy.frame;
    std::atomic_thread_fence(std::memory_order_acquire);
    if (slot.seq.load(std::memory_order_relaxed) != seq) {  // overwritten while we copied
        overruns_++;
        state_.rx_overflows++;
        read_++;
        return -2;
    }
    if (visible > now) {
        next_visible_ns = visible;
        return 0;
    }
    const uint64_t pos = read_++;
    if (sender == index_ || (target >= 0 && target != index_)) return -1;
    const EndpointShared& me = s.endpoints[index_];
    if (!f.is_error() && pos >= me.off_from.load(std::memory_order_acquire) &&
        pos < me.off_until.load(std::memory_order_acquire))
        return -1;
    if (!is_well_formed(f)) {
        // Only injected frames can be malformed; a SocketCAN socket would never return them, so
        // the endpoint drops them the same way and counts them.
        state_.malformed_frames++;
        return -1;
    }
    if (!accepts(f)) return -1;
    f.timestamp_ns = visible;
    if (!consume) read_ = pos;
    return 1;
}

Result<bool> SimBusEndpoint::receive(CanFrame& f) {
    if (!bus_) return Error(ErrorCode::kState, "SimBus: endpoint not open");
    const int64_t now = bus_->clock().now_ns();
    bus_->release_local(now);
    for (;;) {
        int64_t next_visible = 0;
        const int r = peek(f, now, next_visible, true);
        if (r == 1) {
            if (f.is_error()) apply_error_frame(state_, f);
            return true;
        }
        if (r == 0) return false;
    }
}

Result<bool> SimBusEndpoint::wait_readable(int64_t deadline_ns) {
    if (!bus_) return Error(ErrorCode::kState, "SimBus: endpoint not open");
    SimBus::Shared& s = *bus_->shared_;
    for (;;) {
        const uint32_t seen = s.futex_word.load(std::memory_order_acquire);
        const int64_t now = bus_->clock().now_ns();
        bus_->release_local(now);
        const int64_t release = release_delayed(now);
        // Look without consuming: skip what is not for us, stop at the first frame we accept.
        int64_t next_visible = INT64_MAX;
        for (;;) {
            CanFrame f;
            const int r = peek(f, now, next_visible, false);  // leaves an accepted frame for receive()
            if (r == 1) return true;
            if (r == 0) break;
        }
        if (now >= deadline_ns) return false;
        int64_t until = next_visible < deadline_ns ? next_visible : deadline_ns;
        if (release < until) until = release;  // wake to send our own delayed frames
        bus_->wait_for_change(seen, until);
    }
}

}  // namespace svla::hal::can
