// The Emu3 VQ decoder (see vq_decoder.h). Reading guide: plan() lays out the geometry of every level
// and the arena; the Impl methods mirror the PyTorch modules one to one (spatial_norm, res_block,
// attn_block, upsample, the temporal stack), each a few kernel calls. The plane layout, the tap
// tables, the parallel splits, the residual block and the attention are shared with vq_encoder.cpp
// (vq_ops.h).
#include "runtime/vq/vq_decoder.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstring>

#include "kernels/kernels.h"
#include "runtime/vq/vq_ops.h"

namespace svla::runtime::vq {
namespace {

using kernels::ConvTaps;
using ops::Geometry;
using ops::kAlignFloats;
using ops::ms_since;
using ops::round_up;
using ops::score_stride_for;
using ops::swish;

constexpr size_t kMargin = 64;  // floats before and after every buffer: taps read one past a plane
constexpr int kOutChannels = 3;

// The lifetimes of the arena's buffers: the temporal stage, then the 2-D stack.
enum Stage { kTemporal = 0, kSpatial = 1 };

}  // namespace

struct VqDecoder::Impl : ops::VqBlocks<VqDecoder::Impl> {
    VqConfig config;
    VqDecoderWeights weights;
    VqDecoderOptions options;
    const kernels::Table* k = nullptr;
    Geometry geo[VqConfig::kMaxLevels];  // level l: the code grid × 2^(n_levels − 1 − l)
    Geometry top;

    Arena arena;
    std::vector<PlannedBuffer> plan_;
    // Temporal stage: frame buffers of 3 frames (two causal zero frames, then frame 0) of C planes at
    // `top`, for the z and the zq streams, three each (current, scratch, next).
    float* z_frames[3] = {};
    float* zq_frames[3] = {};
    ptrdiff_t frame_stride = 0;
    // Live across both stages: frame 0 of the temporal stack's z and zq.
    float* z0 = nullptr;
    float* zq0 = nullptr;
    // 2-D stack.
    float* big[3] = {};
    float* scratch = nullptr;     // attention values and scores
    float* modulation = nullptr;  // conv_y(zq) then conv_b(zq), channels planes each at `top`
    float* output = nullptr;      // [3][H][W]

    std::vector<ptrdiff_t> taps3x3[VqConfig::kMaxLevels];
    std::vector<ptrdiff_t> taps_time, taps_post_quant;
    const ptrdiff_t tap_zero = 0;

    double flops = 0;
    VqDecodeTiming timing;

    // ---- planning -------------------------------------------------------------------------------

    Status plan() {
        const int cw = options.code_width, ch = options.code_height;
        if (cw <= 0 || ch <= 0 || cw > 512 || ch > 512)
            return Error::make(ErrorCode::kInvalidArgument, "VQ decoder: code grid %dx%d is not within 1..512 per side", cw,
                               ch);
        for (int l = config.n_levels - 1, f = 1; l >= 0; l--, f *= 2) geo[l] = Geometry::of(ch * f, cw * f);
        top = geo[config.n_levels - 1];

        size_t big_floats = 0, scratch_floats = 0, mod_floats = 0;
        auto need_big = [&](size_t n) { big_floats = std::max(big_floats, n); };
        auto attention_needs = [&](const Geometry& g, int c) {
            const size_t n = static_cast<size_t>(g.last() - g.first());
            const size_t scores = n * score_stride_for(g);
            need_big(std::max({static_cast<size_t>(c) * g.plane, n * c, scores}));
            need_big(2 * static_cast<size_t>(c) * g.plane);
            scratch_floats = std::max(scratch_floats, static_cast<size_t>(c) * g.plane + scores);
        };
        int block_in = config.top_channels();
        need_big(static_cast<size_t>(block_in) * top.plane);
        attention_needs(top, block_in);
        for (int l = config.n_levels - 1; l >= 0; l--) {
            const int c = config.level_channels(l);
            need_big(static_cast<size_t>(std::max(block_in, c)) * geo[l].plane);
            if (config.has_attention(l)) attention_needs(geo[l], c);
            if (l > 0) need_big(static_cast<size_t>(c) * geo[l - 1].plane);  // the upsampled map
            mod_floats = std::max(mod_floats, 2 * static_cast<size_t>(std::max(block_in, c)) * top.plane);
            block_in = c;
        }
        const int C = config.z_channels;
        frame_stride = static_cast<ptrdiff_t>(C) * top.plane;
        const size_t frames = 3 * static_cast<size_t>(frame_stride);
        const size_t image = static_cast<size_t>(kOutChannels) * geo[0].h * geo[0].w;

        struct Piece {
            const char* name;
            float** slot;
            size_t floats;
            int first, last;
        };
        const Piece pieces[] = {
            {"z_frames.0", &z_frames[0], frames, kTemporal, kTemporal},
            {"z_frames.1", &z_frames[1], frames, kTemporal, kTemporal},
            {"z_frames.2", &z_frames[2], frames, kTemporal, kTemporal},
            {"zq_frames.0", &zq_frames[0], frames, kTemporal, kTemporal},
            {"zq_frames.1", &zq_frames[1], frames, kTemporal, kTemporal},
            {"zq_frames.2", &zq_frames[2], frames, kTemporal, kTemporal},
            {"z0", &z0, static_cast<size_t>(frame_stride), kTemporal, kSpatial},
            {"zq0", &zq0, static_cast<size_t>(frame_stride), kTemporal, kSpatial},
            {"map.0", &big[0], big_floats, kSpatial, kSpatial},
            {"map.1", &big[1], big_floats, kSpatial, kSpatial},
            {"map.2", &big[2], big_floats, kSpatial, kSpatial},
            {"attention", &scratch, scratch_floats, kSpatial, kSpatial},
            {"modulation", &modulation, mod_floats, kSpatial, kSpatial},
            {"image", &output, image, kSpatial, kSpatial},
        };
        std::vector<BufferRequest> requests;
        for (const Piece& p : pieces)
            requests.push_back({p.name, (round_up(p.floats, kAlignFloats) + 2 * kMargin) * sizeof(float), p.first, p.last});
        const uint64_t bytes = plan_buffers(requests, &plan_);
        auto reserved = Arena::reserve(bytes);
        if (!reserved.ok())
            return Error::make(ErrorCode::kOutOfMemory, "VQ decoder: cannot reserve %llu MB of activations for a %dx%d grid",
                               static_cast<unsigned long long>(bytes >> 20), cw, ch);
        arena = std::move(*reserved);
        SVLA_ASSIGN_OR_RETURN(Arena::Carved all, arena.carve("vq_decoder", bytes));
        for (size_t i = 0; i < plan_.size(); i++) *pieces[i].slot = all.as<float>() + plan_[i].offset / sizeof(float) + kMargin;

        plan_taps();
        count_flops();
        return {};
    }

    void plan_taps() {
        for (int l = 0; l < config.n_levels; l++)
            for (int dy = -1; dy <= 1; dy++)
                for (int dx = -1; dx <= 1; dx++) taps3x3[l].push_back(dy * geo[l].row + dx);
        // Causal 3-D kernels over the window of two zero frames and frame 0: tap (kt, ky, kx).
        for (int kt = 0; kt < 3; kt++)
            for (ptrdiff_t o : taps3x3[config.n_levels - 1]) taps_time.push_back(kt * frame_stride + o);
        for (int kt = 0; kt < 3; kt++) taps_post_quant.push_back(kt * frame_stride);
    }

    void count_flops() {
        auto conv = [&](const ConvWeights& c, const Geometry& g) { flops += 2.0 * c.c_out * c.c_in * c.taps() * g.h * g.w; };
        auto norm = [&](const SpatialNormWeights& n) {
            conv(n.conv_y, top);
            conv(n.conv_b, top);
        };
        auto res = [&](const DecoderResBlockWeights& b, const Geometry& g) {
            norm(b.norm1);
            norm(b.norm2);
            conv(b.conv1, g);
            conv(b.conv2, g);
            if (b.nin_shortcut.present()) conv(b.nin_shortcut, g);
        };
        auto attn = [&](const DecoderAttnBlockWeights& a, const Geometry& g) {
            norm(a.norm);
            for (const ConvWeights* c : {&a.q, &a.k, &a.v, &a.proj_out}) conv(*c, g);
            flops += 2.0 * 2.0 * a.q.c_out * static_cast<double>(g.h * g.w) * (g.h * g.w);
        };
        conv(weights.conv_in, top);
        res(weights.mid_block_1, top);
        attn(weights.mid_attn_1, top);
        res(weights.mid_block_2, top);
        for (int l = config.n_levels - 1; l >= 0; l--) {
            for (int b = 0; b <= config.num_res_blocks; b++) {
                res(weights.level[l].block[b], geo[l]);
                if (config.has_attention(l)) attn(weights.level[l].attn[b], geo[l]);
            }
            if (l > 0) conv(weights.level[l].upsample, geo[l - 1]);
        }
        norm(weights.norm_out);
        conv(weights.conv_out, geo[0]);
    }

    // ---- kernel calls -----------------------------------------------------------------------------

    void conv3x3(const ConvWeights& cw, int l, const float* in, float* out, const float* residual = nullptr) {
        const Geometry& g = geo[l];
        conv(cw, in, g.plane, out, g.plane, taps3x3[l].data(), 9, g.first(), g.last(), residual);
    }
    // ---- the 2-D stack ------------------------------------------------------------------------------

    float* x = nullptr;  // the current feature map (one of big[])
    float* spare[2] = {};

    // Emu3VisionVQSpatialNorm (+ swish): out = GroupNorm(in)·Y↑ + B↑ with Y = conv_y(zq), B = conv_b(zq)
    // at the code grid and ↑ the nearest resize to level l (a pixel reads the code cell it lies in);
    // products and sums rounded one at a time, as PyTorch computes them. The border of out stays zero.
    void spatial_norm(const SpatialNormWeights& n, int l, const float* in, float* out, bool with_swish) {
        const Geometry& g = geo[l];
        const int c = n.norm.channels;
        float* y = modulation;
        float* b = modulation + static_cast<ptrdiff_t>(c) * top.plane;
        conv1x1(n.conv_y, top, zq0, y);
        conv1x1(n.conv_b, top, zq0, b);
        auto groups = [&](int g0, int g1) {
            k->group_norm_f32(out, in, static_cast<size_t>(g.plane), c, VqConfig::kGroups, g.h, g.w, n.norm.gamma,
                              n.norm.beta, VqConfig::kGroupNormEps, false, g0, g1);
        };
        parallel(VqConfig::kGroups, 1, groups);
        const int shift = config.n_levels - 1 - l;
        auto modulate = [&](int c0, int c1) {
            for (int ch = c0; ch < c1; ch++) {
                float* o = out + static_cast<ptrdiff_t>(ch) * g.plane;
                const float* yc = y + static_cast<ptrdiff_t>(ch) * top.plane;
                const float* bc = b + static_cast<ptrdiff_t>(ch) * top.plane;
                for (int yy = 0; yy < g.h; yy++) {
                    float* orow = o + g.at(yy, 0);
                    const float* yrow = yc + top.at(yy >> shift, 0);
                    const float* brow = bc + top.at(yy >> shift, 0);
                    for (int xx = 0; xx < g.w; xx++) {
                        const float prod = orow[xx] * yrow[xx >> shift];
                        const float v = prod + brow[xx >> shift];
                        orow[xx] = with_swish ? swish(v) : v;
                    }
                }
            }
        };
        parallel(c, 1, modulate);
    }

    // Emu3VisionVQResnetBlock and Emu3VisionVQAttnBlock with spatial norms (the blocks: vq_ops.h).
    void res_block(const DecoderResBlockWeights& b, int l) {
        residual_block(b, l, [&](const SpatialNormWeights& n, const float* in, float* out) {
            spatial_norm(n, l, in, out, true);
        });
    }
    void attn_block(const DecoderAttnBlockWeights& a, int l) {
        attention(a, geo[l], [&](const float* in, float* out) { spatial_norm(a.norm, l, in, out, false); });
    }

    // Emu3VisionVQUpsample: nearest ×2 (level l → l − 1), then a 3×3 convolution with padding 1.
    void upsample(const ConvWeights& cw, int l) {
        const Geometry& g = geo[l];
        const Geometry& u = geo[l - 1];
        float* up = spare[0];
        auto spread = [&](int c0, int c1) {
            for (int ch = c0; ch < c1; ch++) {
                const float* src = x + static_cast<ptrdiff_t>(ch) * g.plane;
                float* dst = up + static_cast<ptrdiff_t>(ch) * u.plane;
                std::memset(dst, 0, sizeof(float) * u.row);
                std::memset(dst + (u.h + 1) * u.row, 0, sizeof(float) * u.row);
                for (int y = 0; y < u.h; y++) {
                    float* drow = dst + (y + 1) * u.row;
                    const float* srow = src + g.at(y >> 1, 0);
                    drow[0] = drow[u.w + 1] = 0.0f;
                    for (int xx = 0; xx < u.w; xx++) drow[xx + 1] = srow[xx >> 1];
                }
            }
        };
        parallel(cw.c_in, 1, spread);
        conv3x3(cw, l - 1, up, spare[1]);
        take_spare_as_x(1);
    }

    void spatial_stack() {
        const int last = config.n_levels - 1;
        x = big[0];
        spare[0] = big[1];
        spare[1] = big[2];
        conv3x3(weights.conv_in, last, z0, x);
        res_block(weights.mid_block_1, last);
        attn_block(weights.mid_attn_1, last);
        res_block(weights.mid_block_2, last);
        for (int l = last; l >= 0; l--) {
            for (int b = 0; b <= config.num_res_blocks; b++) {
                res_block(weights.level[l].block[b], l);
                if (config.has_attention(l)) attn_block(weights.level[l].attn[b], l);
            }
            if (l > 0) upsample(weights.level[l].upsample, l);
        }
        spatial_norm(weights.norm_out, 0, x, spare[0], true);
        conv3x3(weights.conv_out, 0, spare[0], spare[1]);
        const Geometry& g = geo[0];
        for (int ch = 0; ch < kOutChannels; ch++)
            for (int y = 0; y < g.h; y++)
                std::memcpy(output + (static_cast<size_t>(ch) * g.h + y) * g.w, spare[1] + ch * g.plane + g.at(y, 0),
                            sizeof(float) * g.w);
    }

    // ---- the temporal stack ---------------------------------------------------------------------------

    float* frame0(float* buffer) const { return buffer + 2 * frame_stride; }

    // A causal convolution of frame 0 over its window (two zero frames, then frame 0) in `window`.
    void causal_conv(const ConvWeights& cw, const float* window, float* out, const std::vector<ptrdiff_t>& taps,
                     const float* residual = nullptr) {
        conv(cw, window, top.plane, out, top.plane, taps.data(), static_cast<int>(taps.size()), top.first(), top.last(),
             residual);
        zero_borders(out);
    }

    // time_res_stack, then the temporal upsamples, on frame 0 of one stream; the result is copied to
    // `result`. bufs[0] holds the stream's frame 0 on entry.
    void temporal_stream(float* const bufs[3], float* result) {
        float* cur = bufs[0];
        float* next = bufs[1];
        float* other = bufs[2];
        for (int b = 0; b < config.num_res_blocks; b++) {
            const TemporalResBlockWeights& r = weights.time_res[b];
            batch_norm_swish(r.norm1, frame0(cur), frame0(next));
            causal_conv(r.conv1, next, frame0(other), taps_time);
            batch_norm_swish(r.norm2, frame0(other), frame0(next));
            causal_conv(r.conv2, next, frame0(other), taps_time, frame0(cur));
            std::swap(cur, other);
        }
        // Emu3VisionVQTemporalUpsample: frames repeated ×2 in time, a causal 3×3×3 convolution, swish.
        // Frame 0 of its output reads (zero, zero, frame 0).
        for (int i = 0; i < config.temporal_convs(); i++) {
            causal_conv(weights.time_conv[i], cur, frame0(next), taps_time);
            map_frame(frame0(next), frame0(next), [](int, float v) { return swish(v); });
            std::swap(cur, next);
        }
        std::memcpy(result, frame0(cur), sizeof(float) * frame_stride);
    }

    Status temporal_stack(const int32_t* codes) {
        // The frame buffers share bytes with the last decode's maps: clear them (their zero frames
        // and borders are read as the causal padding).
        for (int i = 0; i < 3; i++) {
            std::memset(z_frames[i], 0, sizeof(float) * 3 * frame_stride);
            std::memset(zq_frames[i], 0, sizeof(float) * 3 * frame_stride);
        }
        const int d = config.embed_dim;
        float* zq = frame0(zq_frames[0]);
        for (int y = 0; y < top.h; y++)
            for (int xx = 0; xx < top.w; xx++) {
                const float* e = weights.codebook + static_cast<size_t>(codes[y * top.w + xx]) * d;
                for (int ch = 0; ch < d; ch++) zq[ch * top.plane + top.at(y, xx)] = e[ch];
            }
        causal_conv(weights.post_quant_conv, zq_frames[0], frame0(z_frames[0]), taps_post_quant);
        temporal_stream(z_frames, z0);
        temporal_stream(zq_frames, zq0);
        return {};
    }

    Status run(const int32_t* codes) {
        const auto t0 = std::chrono::steady_clock::now();
        k = &kernels::active();
        SVLA_TRY(temporal_stack(codes));
        timing.temporal_ms = ms_since(t0);
        const auto t1 = std::chrono::steady_clock::now();
        spatial_stack();
        timing.spatial_ms = ms_since(t1);
        timing.total_ms = ms_since(t0);
        const size_t n = static_cast<size_t>(kOutChannels) * geo[0].h * geo[0].w;
        for (size_t i = 0; i < n; i++)
            if (!std::isfinite(output[i]))
                return Error::make(ErrorCode::kCorrupt, "VQ decoder: image value %zu is not finite (%g): the weights are broken",
                                   i, static_cast<double>(output[i]));
        return {};
    }
};

VqDecoder::VqDecoder(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
VqDecoder::VqDecoder(VqDecoder&&) noexcept = default;
VqDecoder& VqDecoder::operator=(VqDecoder&&) noexcept = default;
VqDecoder::~VqDecoder() = default;

Result<VqDecoder> VqDecoder::create(const VqConfig& config, const VqDecoderWeights& weights, const VqDecoderOptions& options) {
    SVLA_TRY(validate_for_decoder(config));
    if (!weights.conv_in.present() || !weights.codebook || !weights.post_quant_conv.present())
        return Error(ErrorCode::kInvalidArgument, "VQ decoder: weights are not bound (bind_vq_decoder_weights)");
    if (options.parallel.workers < 1)
        return Error::make(ErrorCode::kInvalidArgument, "VQ decoder: %d parallel workers", options.parallel.workers);
    auto impl = std::make_unique<Impl>();
    impl->config = config;
    impl->weights = weights;
    impl->options = options;
    SVLA_TRY(impl->plan());
    return VqDecoder(std::move(impl));
}

int VqDecoder::code_width() const { return impl_->top.w; }
int VqDecoder::code_height() const { return impl_->top.h; }
int VqDecoder::width() const { return impl_->geo[0].w; }
int VqDecoder::height() const { return impl_->geo[0].h; }
const float* VqDecoder::image() const { return impl_->output; }
const VqConfig& VqDecoder::config() const { return impl_->config; }
const VqDecodeTiming& VqDecoder::timing() const { return impl_->timing; }
size_t VqDecoder::arena_bytes() const { return impl_->arena.capacity(); }
const std::vector<PlannedBuffer>& VqDecoder::arena_plan() const { return impl_->plan_; }
double VqDecoder::flops_per_image() const { return impl_->flops; }

Status VqDecoder::decode(const int32_t* codes, size_t n_codes) {
    if (!codes || n_codes != code_count())
        return Error::make(ErrorCode::kInvalidArgument, "VQ decode: %zu codes given, a %dx%d grid is %zu", n_codes,
                           code_width(), code_height(), code_count());
    const int n = impl_->config.codebook_size;
    for (size_t i = 0; i < n_codes; i++)
        if (codes[i] < 0 || codes[i] >= n)
            return Error::make(ErrorCode::kInvalidArgument, "VQ decode: code %d at row %zu, column %zu is not in 0..%d",
                               codes[i], i / code_width(), i % code_width(), n - 1);
    return impl_->run(codes);
}

void emu3_postprocess_rgb8(const float* chw, int width, int height, uint8_t* rgb) {
    const size_t plane = static_cast<size_t>(width) * height;
    for (size_t i = 0; i < plane; i++)
        for (int c = 0; c < 3; c++) {
            // normalize(mean −1, std 2) in float32, rescale ×255 in float64 → float32, clip, astype(uint8).
            const float normalized = (chw[c * plane + i] - (-1.0f)) / 2.0f;
            float v = static_cast<float>(static_cast<double>(normalized) * 255.0);
            v = v < 0.0f ? 0.0f : v > 255.0f ? 255.0f : v;
            rgb[3 * i + c] = std::isnan(v) ? 0 : static_cast<uint8_t>(v);
        }
}

}  // namespace svla::runtime::vq
