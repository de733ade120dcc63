// svla executive — the planner worker. See planner_worker.h.
#include "firmware/planner_worker.h"

#include <sched.h>
#include <sys/resource.h>
#include <sys/syscall.h>
#include <turbojpeg.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <optional>

#include "runtime/image/frame_preprocessor.h"
#include "runtime/model_image.h"
#include "runtime/planner.h"
#include "runtime/policy_config.h"
#include "runtime/thread_pool.h"
#include "runtime/vq/vq_decoder.h"
#include "runtime/vq/vq_encoder.h"

namespace svla::firmware {

namespace vq = runtime::vq;

namespace {

// The foreseen frame's JPEG: quality 90, no chroma subsampling (a small frame keeps its colour
// edges; a viewer, not a model, reads it).
constexpr int kJpegQuality = 90;
constexpr TJSAMP kJpegSubsampling = TJSAMP_444;

double ms_since(std::chrono::steady_clock::time_point t0) {
    return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}

// The policy's frame path of view `v` (runtime/policy.cpp): its size, the wrapper's resize, its crop.
runtime::image::FrameConfig view_frame_config(const runtime::PolicyConfig& pc, int v) {
    runtime::image::FrameConfig fc;
    fc.width = pc.view_width[v];
    fc.height = pc.view_height[v];
    fc.max_input_width = std::max(fc.max_input_width, fc.width);
    fc.max_input_height = std::max(fc.max_input_height, fc.height);
    if (pc.resize_width[v] > 0 && (pc.resize_width[v] != fc.width || pc.resize_height[v] != fc.height)) {
        fc.pre_width = pc.resize_width[v];
        fc.pre_height = pc.resize_height[v];
    }
    const int* cb = pc.crop[v];
    if (cb[0] || cb[1] || cb[2] || cb[3]) {
        fc.has_crop = true;
        for (int k = 0; k < 4; k++) fc.crop[k] = cb[k];
    }
    return fc;
}

}  // namespace

struct PlannerWorker::Impl {
    std::optional<runtime::ModelImage> image;
    std::optional<vq::VqConfig> vq_config;
    std::optional<vq::ModelImageTensors> tensors;
    std::optional<vq::VqEncoderWeights> encoder_weights;
    std::optional<vq::VqDecoderWeights> decoder_weights;
    std::unique_ptr<runtime::ThreadPool> pool;  // planner.threads > 1 only
    std::optional<runtime::image::FramePreprocessor> frames;
    std::optional<vq::VqEncoder> encoder;
    std::optional<vq::VqDecoder> decoder;
    std::optional<runtime::Planner> planner;
    std::vector<float> chw;
    std::vector<std::int32_t> context, foreseen;
    std::vector<std::uint8_t> rgb;
    // The front-view JPEGs seen last (the context), a ring: kept[newest] is the newest.
    struct KeptFrame {
        std::vector<std::uint8_t> jpeg;  // memory.frame_kb, reserved at start-up
        std::size_t bytes = 0;
        std::uint64_t id = 0;            // its frame set's id (0: empty slot)
    };
    std::vector<KeptFrame> kept;
    int newest = -1;
    std::vector<const std::int32_t*> context_ptrs;
    std::vector<std::uint64_t> context_ids;  // the frame sets of the last plan's context, oldest first
    tjhandle jpeg = nullptr;
    unsigned char* jpeg_buffer = nullptr;  // tjBufSize bytes, reused (TJFLAG_NOREALLOC)
    unsigned long jpeg_bytes = 0;

    ~Impl() {
        if (jpeg_buffer) tjFree(jpeg_buffer);
        if (jpeg) tjDestroy(jpeg);
    }
};

PlannerWorker::PlannerWorker(const ExecutiveConfig& config, EventLog& log, svla::LatestValue<FrameSet>* frames, ForesightSink* sink)
    : config_(config),
      log_(log),
      frames_(frames),
      sink_(sink),
      impl_(std::make_unique<Impl>()),
      every_ns_(static_cast<std::int64_t>(config.planner_every_s * 1e9)) {}

PlannerWorker::~PlannerWorker() = default;

Result<std::unique_ptr<PlannerWorker>> PlannerWorker::create(const ExecutiveConfig& c, EventLog& log, svla::LatestValue<FrameSet>* frames,
                                                             ForesightSink* sink) {
    if (!frames) return Error(ErrorCode::kInvalidArgument, "planner.enabled needs a camera (it foresees from the newest frame)");
    std::unique_ptr<PlannerWorker> w(new PlannerWorker(c, log, frames, sink));
    Impl& m = *w->impl_;
    const std::string& model = c.planner_model.empty() ? c.model : c.planner_model;
    auto in_model = [&](const Error& e) { return e.with_context("planner (%s)", model.c_str()); };
    {
        auto image = runtime::ModelImage::open(model);
        if (!image.ok()) return in_model(image.error());
        m.image.emplace(std::move(*image));
    }
    auto pc = runtime::PolicyConfig::from_image(*m.image);
    if (!pc.ok()) return in_model(pc.error());
    auto vq_config = vq::VqConfig::from_model_image(*m.image);
    if (!vq_config.ok()) return in_model(vq_config.error());
    m.vq_config.emplace(*vq_config);
    m.tensors.emplace(*m.image, "vq.");
    auto enc_weights = vq::bind_vq_encoder_weights(*m.vq_config, *m.tensors);
    if (!enc_weights.ok()) return in_model(enc_weights.error());
    m.encoder_weights.emplace(std::move(*enc_weights));
    auto dec_weights = vq::bind_vq_decoder_weights(*m.vq_config, *m.tensors);
    if (!dec_weights.ok())
        return Error::make(ErrorCode::kUnsupported,
                           "planner.enabled: no VQ decoder in %s, so it cannot draw what it foresees (make one with svla-convert "
                           "--policy ... --vq DIR --vq-decoder, or set planner.enabled: false): %s",
                           model.c_str(), dec_weights.message());
    m.decoder_weights.emplace(std::move(*dec_weights));

    runtime::ParallelFor parallel;
    if (c.planner_threads > 1) {
        auto pool = runtime::ThreadPool::create(c.planner_threads);
        if (!pool.ok()) return pool.error().with_context("planner.threads %d", c.planner_threads);
        m.pool = std::move(*pool);
        parallel = m.pool->as_parallel_for();
    }
    auto frame_path = runtime::image::FramePreprocessor::create(view_frame_config(*pc, 0));
    if (!frame_path.ok()) return in_model(frame_path.error());
    m.frames.emplace(std::move(*frame_path));
    vq::VqEncoderOptions eo;
    eo.width = pc->view_width[0];
    eo.height = pc->view_height[0];
    eo.parallel = parallel;
    auto encoder = vq::VqEncoder::create(*m.vq_config, *m.encoder_weights, eo);
    if (!encoder.ok()) return in_model(encoder.error());
    m.encoder.emplace(std::move(*encoder));
    vq::VqDecoderOptions dopt;
    dopt.code_width = m.encoder->code_width();
    dopt.code_height = m.encoder->code_height();
    dopt.parallel = parallel;
    auto decoder = vq::VqDecoder::create(*m.vq_config, *m.decoder_weights, dopt);
    if (!decoder.ok()) return in_model(decoder.error());
    m.decoder.emplace(std::move(*decoder));

    runtime::PlannerOptions po;
    po.code_width = m.encoder->code_width();
    po.code_height = m.encoder->code_height();
    po.max_context_frames = c.planner_context_frames;
    po.max_frames = c.planner_frames;
    po.sampling.greedy = c.planner_greedy;
    po.sampling.seed = c.planner_seed;
    po.parallel = parallel;
    auto planner = runtime::Planner::create(*m.image, po);
    if (!planner.ok()) return in_model(planner.error());
    m.planner.emplace(std::move(*planner));
    if (Status s = m.planner->set_instruction(c.instruction); !s.ok()) return in_model(s.error());

    const std::size_t hw = m.encoder->code_count();
    m.chw.resize(m.frames->output_floats());
    m.context.resize(hw * static_cast<std::size_t>(c.planner_context_frames));
    m.context_ptrs.resize(static_cast<std::size_t>(c.planner_context_frames));
    m.context_ids.reserve(static_cast<std::size_t>(c.planner_context_frames));
    m.kept.resize(static_cast<std::size_t>((c.planner_context_frames - 1) * c.planner_context_stride + 1));
    for (Impl::KeptFrame& k : m.kept) k.jpeg.resize(c.frame_bytes);
    m.foreseen.resize(hw * static_cast<std::size_t>(c.planner_frames));
    const int W = m.decoder->width(), H = m.decoder->height();
    m.rgb.resize(static_cast<std::size_t>(W) * H * 3);
    m.jpeg = tjInitCompress();
    if (!m.jpeg) return Error(ErrorCode::kInternal, "planner: TurboJPEG cannot create a compressor");
    m.jpeg_bytes = tjBufSize(W, H, kJpegSubsampling);
    m.jpeg_buffer = tjAlloc(static_cast<int>(m.jpeg_bytes));
    if (!m.jpeg_buffer) return Error(ErrorCode::kInternal, "planner: TurboJPEG cannot reserve its output buffer");
    if (!c.planner_save_dir.empty()) {
        std::error_code ec;
        std::filesystem::create_directories(c.planner_save_dir, ec);
        if (ec) return Error::make(ErrorCode::kIo, "planner.save_dir %s: %s", c.planner_save_dir.c_str(), ec.message().c_str());
    }
    std::snprintf(w->description_, sizeof w->description_,
                  "%d frame(s) of %dx%d codes (%dx%d px) per plan from %d context frame(s)%s, every >= %.1f s, %s%s%s",
                  c.planner_frames, po.code_width, po.code_height, W, H, c.planner_context_frames,
                  c.planner_context_frames > 1 && c.planner_context_stride > 1 ? " (every few frame sets)" : "", c.planner_every_s,
                  c.planner_greedy ? "greedy" : "sampled (top-k 1024, T 0.7)", c.planner_model.empty() ? "" : "; model ",
                  c.planner_model.empty() ? "" : std::filesystem::path(c.planner_model).filename().c_str());
    return w;
}

const std::uint8_t* PlannerWorker::last_jpeg() const { return impl_->jpeg_buffer; }
const std::int32_t* PlannerWorker::last_prompt() const { return impl_->planner->prompt_ids(); }
int PlannerWorker::last_prompt_length() const { return impl_->planner->prompt_length(); }
const std::uint64_t* PlannerWorker::last_context_frame_sets() const { return impl_->context_ids.data(); }
int PlannerWorker::image_width() const { return impl_->decoder->width(); }
int PlannerWorker::image_height() const { return impl_->decoder->height(); }
int PlannerWorker::code_width() const { return impl_->encoder->code_width(); }
int PlannerWorker::code_height() const { return impl_->encoder->code_height(); }

// Every frame set's front view is kept (a copy into the ring), so that the context can reach back
// past the frames that arrived while a plan ran... as far as the ring holds; a bad view is skipped
// (the policy worker reports it).
void PlannerWorker::keep(const FrameSet& set) {
    Impl& m = *impl_;
    if (set.n_views < 1 || set.views[0].size() == 0 || !set.status[0].ok()) return;
    if (set.views[0].size() > m.kept[0].jpeg.size()) return;  // cannot happen: the camera's buffers are the same size
    m.newest = (m.newest + 1) % static_cast<int>(m.kept.size());
    Impl::KeptFrame& k = m.kept[static_cast<std::size_t>(m.newest)];
    std::copy(set.views[0].data(), set.views[0].data() + set.views[0].size(), k.jpeg.begin());
    k.bytes = set.views[0].size();
    k.id = set.id;
}

// The context, oldest first: the newest kept frame and, for j = 1 … context_frames − 1, the newest
// kept frame at least j·context_stride frame sets older. Fewer at the start (as the policy's window).
static int choose_context(const PlannerWorker::Impl& m, int context_frames, int context_stride, const PlannerWorker::Impl::KeptFrame** out) {
    const int n = static_cast<int>(m.kept.size());
    const std::uint64_t newest_id = m.kept[static_cast<std::size_t>(m.newest)].id;
    int count = 0;
    std::uint64_t bound = newest_id;  // the next context frame's id is at most this
    for (int j = 0; j < context_frames; ++j) {
        const PlannerWorker::Impl::KeptFrame* best = nullptr;
        for (int back = 0; back < n; ++back) {
            const PlannerWorker::Impl::KeptFrame& k = m.kept[static_cast<std::size_t>((m.newest - back + n) % n)];
            if (k.id == 0 || k.id > bound) continue;
            if (!best || k.id > best->id) best = &k;
        }
        if (!best || (count > 0 && best->id >= out[count - 1]->id)) break;
        out[count++] = best;
        const std::uint64_t stride = static_cast<std::uint64_t>(context_stride);
        if (best->id <= stride) break;
        bound = best->id - stride;
    }
    std::reverse(out, out + count);
    return count;
}

bool PlannerWorker::poll(std::int64_t now_ns) {
    if (const FrameSet* set = frames_->take()) keep(*set);
    if (planned_ && now_ns - last_plan_ns_ < every_ns_) return false;
    if (impl_->newest < 0) return false;
    const std::uint64_t newest_id = impl_->kept[static_cast<std::size_t>(impl_->newest)].id;
    if (planned_ && newest_id == stats_.last_frame_set) return false;  // nothing newer than the last plan's frame set
    last_plan_ns_ = now_ns;
    planned_ = true;
    struct rusage before {}, after {};
    (void)getrusage(RUSAGE_THREAD, &before);
    const std::uint64_t n = stats_.plans + stats_.failures;
    const auto started = std::chrono::steady_clock::now();
    Status s = plan_once(now_ns);
    const auto took_ns = std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::steady_clock::now() - started).count();
    (void)getrusage(RUSAGE_THREAD, &after);
    const std::int64_t minor = after.ru_minflt - before.ru_minflt;
    if (n == 0) stats_.first_plan_minor_faults = minor;
    stats_.minor_faults += minor;
    stats_.major_faults += after.ru_majflt - before.ru_majflt;
    if (n < PlannerStats::kPlansTimed) {
        stats_.plan_start_ns[n] = now_ns;
        stats_.plan_end_ns[n] = now_ns + static_cast<std::int64_t>(took_ns);
    }
    if (s.ok()) return true;
    ++stats_.failures;
    std::snprintf(stats_.last_error, sizeof stats_.last_error, "%.199s", s.message());
    log_.post(EventLog::kPlanner, EventKind::kInfo, now_ns, 0, "planner: %s", s.message());
    return false;
}

Status PlannerWorker::plan_once(std::int64_t now_ns) {
    Impl& m = *impl_;
    const auto t0 = std::chrono::steady_clock::now();
    const std::size_t hw = m.encoder->code_count();
    const Impl::KeptFrame* chosen[kMaxPlannerContextFrames];
    const int n_context = choose_context(m, config_.planner_context_frames, config_.planner_context_stride, chosen);
    stats_.last_frame_set = chosen[n_context - 1]->id;  // tried once, even when it fails
    m.context_ids.clear();
    for (int j = 0; j < n_context; ++j) {
        std::int32_t* codes = m.context.data() + hw * static_cast<std::size_t>(j);
        SVLA_TRY(m.frames->from_jpeg(chosen[j]->jpeg.data(), chosen[j]->bytes, m.chw.data(), m.chw.size()));
        SVLA_TRY(m.encoder->encode(m.chw.data(), m.chw.size(), codes, hw));
        m.context_ptrs[static_cast<std::size_t>(j)] = codes;
        m.context_ids.push_back(chosen[j]->id);
    }
    const auto t_plan = std::chrono::steady_clock::now();
    SVLA_TRY(m.planner->plan(m.context_ptrs.data(), n_context, config_.planner_frames, m.foreseen.data(), m.foreseen.size()));
    stats_.plan_ms.record(ms_since(t_plan));
    ++index_;
    const int W = m.decoder->width(), H = m.decoder->height();
    if (!config_.planner_save_dir.empty()) SVLA_TRY(write_saved("context", 0, chosen[n_context - 1]->jpeg.data(), chosen[n_context - 1]->bytes));
    for (int f = 0; f < config_.planner_frames; ++f) {
        SVLA_TRY(m.decoder->decode(m.foreseen.data() + hw * static_cast<std::size_t>(f), hw));
        stats_.decode_ms.record(m.decoder->timing().total_ms);
        vq::emu3_postprocess_rgb8(m.decoder->image(), W, H, m.rgb.data());
        unsigned long bytes = m.jpeg_bytes;
        if (tjCompress2(m.jpeg, m.rgb.data(), W, W * 3, H, TJPF_RGB, &m.jpeg_buffer, &bytes, kJpegSubsampling, kJpegQuality,
                        TJFLAG_NOREALLOC) != 0)
            return Error::make(ErrorCode::kInternal, "planner: TurboJPEG: %s", tjGetErrorStr2(m.jpeg));
        if (sink_) SVLA_TRY(sink_->publish(m.jpeg_buffer, bytes, index_, f + 1));
        if (!config_.planner_save_dir.empty()) SVLA_TRY(write_saved("foresight", f + 1, m.jpeg_buffer, bytes));
        stats_.last_jpeg_bytes = bytes;
        ++stats_.frames;
        log_.post(EventLog::kPlanner, EventKind::kForesight, now_ns, 0,
                  "foresight %llu frame %d/%d: %dx%d JPEG %lu bytes from frame set %llu (%d context frame(s))%s%s", (unsigned long long)index_,
                  f + 1, config_.planner_frames, W, H, bytes, (unsigned long long)stats_.last_frame_set, n_context, config_.planner_save_dir.empty() ? "" : " -> ",
                  config_.planner_save_dir.empty() ? "" : config_.planner_save_dir.c_str());
    }
    const runtime::PlannerTiming& pt = m.planner->timing();
    stats_.prompt_tokens = pt.prompt_tokens;
    stats_.generated_tokens = pt.tokens;
    stats_.context_frames = n_context;
    stats_.total_ms.record(ms_since(t0));
    ++stats_.plans;
    return Status();
}

// planner.save_dir/foresight_<plan>_<frame>.jpg, and context_<plan>.jpg: the camera frame it foresaw from.
Status PlannerWorker::write_saved(const char* what, int frame, const std::uint8_t* jpeg, std::size_t bytes) {
    char path[1200];
    if (frame > 0)
        std::snprintf(path, sizeof path, "%s/%s_%06llu_%d.jpg", config_.planner_save_dir.c_str(), what, (unsigned long long)index_, frame);
    else
        std::snprintf(path, sizeof path, "%s/%s_%06llu.jpg", config_.planner_save_dir.c_str(), what, (unsigned long long)index_);
    std::FILE* f = std::fopen(path, "wb");
    if (!f) return Error::make(ErrorCode::kIo, "planner.save_dir: cannot write %s", path);
    const bool ok = std::fwrite(jpeg, 1, bytes, f) == bytes;
    if (std::fclose(f) != 0 || !ok) return Error::make(ErrorCode::kIo, "planner.save_dir: cannot write %s", path);
    return Status();
}

// The planner's thread runs after the control loop and the policy worker: nice +10 (Linux: per
// thread), and, when the control thread is pinned (control.cpu), on every other CPU only, so that it
// never shares the control loop's core. Best effort: a refusal leaves it as it was.
void lower_planner_thread_priority(int control_cpu) {
    (void)setpriority(PRIO_PROCESS, static_cast<id_t>(syscall(SYS_gettid)), 10);
    if (control_cpu < 0) return;
    cpu_set_t allowed;
    if (sched_getaffinity(0, sizeof allowed, &allowed) != 0 || !CPU_ISSET(control_cpu, &allowed) || CPU_COUNT(&allowed) < 2) return;
    CPU_CLR(control_cpu, &allowed);
    (void)sched_setaffinity(0, sizeof allowed, &allowed);
}

}  // namespace svla::firmware
