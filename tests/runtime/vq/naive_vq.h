// svla tests — a naive Emu3 VQ encoder, straight from the module definitions: unpadded [C][H][W]
// tensors, explicit zero padding, double accumulation, all T frames through every 2-D layer. Slow and
// obvious, so the planned, bordered, tap-based encoder can be checked against it without Python (the
// unit tests run under qemu for aarch64 too). Independent of runtime/vq except for the weight views.
#pragma once

#include <cmath>
#include <cstdint>
#include <vector>

#include "runtime/vq/vq_weights.h"

namespace svla::test::naive_vq {

using runtime::vq::AttnBlockWeights;
using runtime::vq::BatchNormWeights;
using runtime::vq::ConvWeights;
using runtime::vq::GroupNormWeights;
using runtime::vq::ResBlockWeights;
using runtime::vq::VqConfig;
using runtime::vq::VqEncoderWeights;

struct Map {  // [c][h][w]
    int c = 0, h = 0, w = 0;
    std::vector<double> v;
    Map() = default;
    Map(int c_, int h_, int w_) : c(c_), h(h_), w(w_), v(static_cast<size_t>(c_) * h_ * w_, 0.0) {}
    double& at(int ch, int y, int x) { return v[(static_cast<size_t>(ch) * h + y) * w + x]; }
    double at(int ch, int y, int x) const { return v[(static_cast<size_t>(ch) * h + y) * w + x]; }
};

// Conv2d with zero padding `pad` on every side (pad_right_bottom extra for the downsample's F.pad).
inline Map conv2d(const Map& x, const ConvWeights& cw, int stride, int pad, int extra_right_bottom = 0) {
    const int k = cw.kh;
    const int ho = (x.h + 2 * pad + extra_right_bottom - k) / stride + 1;
    const int wo = (x.w + 2 * pad + extra_right_bottom - k) / stride + 1;
    Map y(cw.c_out, ho, wo);
    for (int co = 0; co < cw.c_out; co++)
        for (int oy = 0; oy < ho; oy++)
            for (int ox = 0; ox < wo; ox++) {
                double s = cw.bias[co];
                for (int ci = 0; ci < cw.c_in; ci++)
                    for (int ky = 0; ky < k; ky++)
                        for (int kx = 0; kx < k; kx++) {
                            const int iy = oy * stride + ky - pad, ix = ox * stride + kx - pad;
                            if (iy < 0 || ix < 0 || iy >= x.h || ix >= x.w) continue;
                            s += cw.weight[((static_cast<size_t>(co) * cw.c_in + ci) * k + ky) * k + kx] * x.at(ci, iy, ix);
                        }
                y.at(co, oy, ox) = s;
            }
    return y;
}

inline double swish(double v) { return v / (1.0 + std::exp(-v)); }

inline Map group_norm(const Map& x, const GroupNormWeights& n, bool with_swish) {
    Map y = x;
    const int per = x.c / VqConfig::kGroups;
    for (int g = 0; g < VqConfig::kGroups; g++) {
        double s = 0, q = 0;
        const size_t count = static_cast<size_t>(per) * x.h * x.w;
        for (size_t i = g * count; i < (g + 1) * count; i++) s += x.v[i];
        const double mean = s / count;
        for (size_t i = g * count; i < (g + 1) * count; i++) q += (x.v[i] - mean) * (x.v[i] - mean);
        const double rstd = 1.0 / std::sqrt(q / count + VqConfig::kGroupNormEps);
        for (int ch = g * per; ch < (g + 1) * per; ch++)
            for (int i = 0; i < x.h * x.w; i++) {
                double& v = y.v[static_cast<size_t>(ch) * x.h * x.w + i];
                v = (v - mean) * rstd * n.gamma[ch] + n.beta[ch];
                if (with_swish) v = swish(v);
            }
    }
    return y;
}

inline Map add(Map a, const Map& b) {
    for (size_t i = 0; i < a.v.size(); i++) a.v[i] += b.v[i];
    return a;
}

inline Map res_block(const Map& x, const ResBlockWeights& b) {
    Map h = conv2d(group_norm(x, b.norm1, true), b.conv1, 1, 1);
    h = conv2d(group_norm(h, b.norm2, true), b.conv2, 1, 1);
    return add(h, b.nin_shortcut.present() ? conv2d(x, b.nin_shortcut, 1, 0) : x);
}

inline Map attn_block(const Map& x, const AttnBlockWeights& a) {
    const Map n = group_norm(x, a.norm, false);
    const Map q = conv2d(n, a.q, 1, 0), k = conv2d(n, a.k, 1, 0), v = conv2d(n, a.v, 1, 0);
    const int hw = x.h * x.w, c = x.c;
    Map o(c, x.h, x.w);
    std::vector<double> p(hw);
    for (int i = 0; i < hw; i++) {
        double mx = -1e300;
        for (int j = 0; j < hw; j++) {
            double s = 0;
            for (int ch = 0; ch < c; ch++) s += q.v[static_cast<size_t>(ch) * hw + i] * k.v[static_cast<size_t>(ch) * hw + j];
            p[j] = s / std::sqrt(static_cast<double>(c));
            mx = std::max(mx, p[j]);
        }
        double sum = 0;
        for (int j = 0; j < hw; j++) sum += (p[j] = std::exp(p[j] - mx));
        for (int ch = 0; ch < c; ch++) {
            double s = 0;
            for (int j = 0; j < hw; j++) s += v.v[static_cast<size_t>(ch) * hw + j] * p[j] / sum;
            o.v[static_cast<size_t>(ch) * hw + i] = s;
        }
    }
    return add(conv2d(o, a.proj_out, 1, 0), x);
}

// CausalConv3d over a sequence of frames: 2 zero frames in front, spatial padding (k−1)/2, then the
// temporal kernel kt with stride st.
inline std::vector<Map> causal_conv3d(const std::vector<Map>& frames, const ConvWeights& cw, int st) {
    const int n_in = static_cast<int>(frames.size()) + 2;
    const int n_out = (n_in - cw.kt) / st + 1;
    const int pad = (cw.kh - 1) / 2;
    const Map& f0 = frames[0];
    std::vector<Map> out;
    for (int t = 0; t < n_out; t++) {
        Map y(cw.c_out, f0.h, f0.w);
        for (int co = 0; co < cw.c_out; co++)
            for (int oy = 0; oy < f0.h; oy++)
                for (int ox = 0; ox < f0.w; ox++) {
                    double s = cw.bias[co];
                    for (int ci = 0; ci < cw.c_in; ci++)
                        for (int kt = 0; kt < cw.kt; kt++) {
                            const int src = t * st + kt - 2;  // index into frames; negative: a zero frame
                            if (src < 0) continue;
                            for (int ky = 0; ky < cw.kh; ky++)
                                for (int kx = 0; kx < cw.kw; kx++) {
                                    const int iy = oy + ky - pad, ix = ox + kx - pad;
                                    if (iy < 0 || ix < 0 || iy >= f0.h || ix >= f0.w) continue;
                                    const size_t wi = (((static_cast<size_t>(co) * cw.c_in + ci) * cw.kt + kt) * cw.kh + ky) * cw.kw + kx;
                                    s += cw.weight[wi] * frames[src].at(ci, iy, ix);
                                }
                        }
                    y.at(co, oy, ox) = s;
                }
        out.push_back(y);
    }
    return out;
}

inline Map batch_norm_swish(const Map& x, const BatchNormWeights& bn) {
    Map y = x;
    for (int ch = 0; ch < x.c; ch++)
        for (int i = 0; i < x.h * x.w; i++) {
            double& v = y.v[static_cast<size_t>(ch) * x.h * x.w + i];
            v = swish((v - bn.running_mean[ch]) / std::sqrt(bn.running_var[ch] + VqConfig::kBatchNormEps) * bn.gamma[ch] + bn.beta[ch]);
        }
    return y;
}

// The latent after quant_conv ([embed][h][w]) of T frames (each [3][H][W] floats).
inline Map encode_latent(const VqConfig& c, const VqEncoderWeights& w, const std::vector<const float*>& frames, int height,
                         int width) {
    std::vector<Map> z;
    for (const float* f : frames) {
        Map x(3, height, width);
        for (size_t i = 0; i < x.v.size(); i++) x.v[i] = f[i];
        Map h = conv2d(x, w.conv_in, 1, 1);
        for (int l = 0; l < c.n_levels; l++) {
            for (int b = 0; b < c.num_res_blocks; b++) {
                h = res_block(h, w.level[l].block[b]);
                if (c.has_attention(l)) h = attn_block(h, w.level[l].attn[b]);
            }
            if (l + 1 < c.n_levels) h = conv2d(h, w.level[l].downsample, 2, 0, 1);
        }
        h = res_block(attn_block(res_block(h, w.mid_block_1), w.mid_attn_1), w.mid_block_2);
        z.push_back(conv2d(group_norm(h, w.norm_out, true), w.conv_out, 1, 1));
    }
    for (int i = 0; i < c.temporal_convs(); i++) {
        z = causal_conv3d(z, w.time_conv[i], 2);
        for (Map& m : z)
            for (double& v : m.v) v = swish(v);
    }
    for (int b = 0; b < c.num_res_blocks; b++) {
        const auto& r = w.time_res[b];
        std::vector<Map> h = {batch_norm_swish(z[0], r.norm1)};
        h = causal_conv3d(h, r.conv1, 1);
        h = {batch_norm_swish(h[0], r.norm2)};
        h = causal_conv3d(h, r.conv2, 1);
        z = {add(h[0], z[0])};
    }
    return causal_conv3d(z, w.quant_conv, 1)[0];
}

// Nearest code by exact squared distance (double).
inline std::vector<int32_t> nearest_codes(const VqConfig& c, const VqEncoderWeights& w, const Map& latent) {
    std::vector<int32_t> codes;
    for (int y = 0; y < latent.h; y++)
        for (int x = 0; x < latent.w; x++) {
            double best = INFINITY;
            int32_t best_k = 0;
            for (int k = 0; k < c.codebook_size; k++) {
                double d = 0;
                for (int j = 0; j < c.embed_dim; j++) {
                    const double e = w.codebook[static_cast<size_t>(k) * c.embed_dim + j] - latent.at(j, y, x);
                    d += e * e;
                }
                if (d < best) {
                    best = d;
                    best_k = k;
                }
            }
            codes.push_back(best_k);
        }
    return codes;
}

}  // namespace svla::test::naive_vq
