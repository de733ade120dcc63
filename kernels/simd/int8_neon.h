// svla kernels — the NEON half of the int8 traits, shared by the neon, dotprod and i8mm files. One
// packed panel of 16 channels is four q-registers of 4 int32 lanes (channels 0–3, 4–7, 8–11,
// 12–15); a packed step is four q-registers of 16 bytes (4 channels × 4 k each), which is exactly
// the operand layout of sdot's by-element form. All NEON products are s8×s8: no offset term.
// Internal linkage, like int8_loops.h.
#pragma once

#include <arm_neon.h>

#include <cstring>

#include "kernels/simd/int8_loops.h"

namespace svla::kernels {
namespace {

struct NeonAcc {
    int32x4_t v[4];
};
struct NeonF {
    float32x4_t v[4];
};
struct NeonStep {
    int8x16_t v[4];
};

struct NeonInt8Base {
    static constexpr bool kBiased = false;
    static constexpr int kPrefetchBytes = 1024;
    using Acc = NeonAcc;
    using F = NeonF;
    using Step = NeonStep;
    using A4 = int8x16_t;  // the 4 activation bytes, repeated in every 32-bit lane

    static Acc zero() { return {{vdupq_n_s32(0), vdupq_n_s32(0), vdupq_n_s32(0), vdupq_n_s32(0)}}; }
    static Acc add(const Acc& x, const Acc& y) {
        return {{vaddq_s32(x.v[0], y.v[0]), vaddq_s32(x.v[1], y.v[1]), vaddq_s32(x.v[2], y.v[2]), vaddq_s32(x.v[3], y.v[3])}};
    }
    static Acc sub(const Acc& x, int32_t s) {
        const int32x4_t b = vdupq_n_s32(s);
        return {{vsubq_s32(x.v[0], b), vsubq_s32(x.v[1], b), vsubq_s32(x.v[2], b), vsubq_s32(x.v[3], b)}};
    }
    static void prefetch(const void* p) { __builtin_prefetch(p, 0, 3); }
    static Step load_step(const int8_t* p) { return {{vld1q_s8(p), vld1q_s8(p + 16), vld1q_s8(p + 32), vld1q_s8(p + 48)}}; }
    static A4 load_a4(const int8_t* p) {
        int32_t v;
        std::memcpy(&v, p, 4);
        return vreinterpretq_s8_s32(vdupq_n_s32(v));
    }
    static Acc load_s32(const int32_t* p, int count) {
        int32_t tmp[16] = {};
        if (count < 16) {
            std::memcpy(tmp, p, sizeof(int32_t) * (count > 0 ? count : 0));
            p = tmp;
        }
        return {{vld1q_s32(p), vld1q_s32(p + 4), vld1q_s32(p + 8), vld1q_s32(p + 12)}};
    }
    static void store_s32(int32_t* p, const Acc& v, int count) {
        if (count >= 16) {
            for (int i = 0; i < 4; i++) vst1q_s32(p + 4 * i, v.v[i]);
            return;
        }
        int32_t tmp[16];
        for (int i = 0; i < 4; i++) vst1q_s32(tmp + 4 * i, v.v[i]);
        std::memcpy(p, tmp, sizeof(int32_t) * (count > 0 ? count : 0));
    }
    static F zero_f() { return {{vdupq_n_f32(0), vdupq_n_f32(0), vdupq_n_f32(0), vdupq_n_f32(0)}}; }
    static F load_f(const float* p, int count) {
        float tmp[16] = {};
        if (count < 16) {
            std::memcpy(tmp, p, sizeof(float) * (count > 0 ? count : 0));
            p = tmp;
        }
        return {{vld1q_f32(p), vld1q_f32(p + 4), vld1q_f32(p + 8), vld1q_f32(p + 12)}};
    }
    static void store_f(float* p, const F& v, int count) {
        if (count >= 16) {
            for (int i = 0; i < 4; i++) vst1q_f32(p + 4 * i, v.v[i]);
            return;
        }
        float tmp[16];
        for (int i = 0; i < 4; i++) vst1q_f32(tmp + 4 * i, v.v[i]);
        std::memcpy(p, tmp, sizeof(float) * (count > 0 ? count : 0));
    }
    static void finish_channel(float* y, const Acc& acc, const float* ws, float as, int count) {
        F f;
        for (int i = 0; i < 4; i++) f.v[i] = vmulq_n_f32(vmulq_f32(vcvtq_f32_s32(acc.v[i]), vld1q_f32(ws + 4 * i)), as);
        store_f(y, f, count);
    }
    static F fma_group(const Acc& acc, const float* ws, const F& prev) {
        F f;
        for (int i = 0; i < 4; i++) f.v[i] = vfmaq_f32(prev.v[i], vcvtq_f32_s32(acc.v[i]), vld1q_f32(ws + 4 * i));
        return f;
    }
    static F fma_group_scaled(const Acc& acc, const float* ws, float as, const F& prev) {
        F f;
        for (int i = 0; i < 4; i++) f.v[i] = vfmaq_f32(prev.v[i], vcvtq_f32_s32(acc.v[i]), vmulq_n_f32(vld1q_f32(ws + 4 * i), as));
        return f;
    }
    static F scale_f(const F& v, float s) {
        F f;
        for (int i = 0; i < 4; i++) f.v[i] = vmulq_n_f32(v.v[i], s);
        return f;
    }
};

// Activation quantisation with NEON (same arithmetic as kernels/ref: see int8_ref.cpp).
inline void quantize_rows_neon(Int8Rows* out, const float* x, int ldx, int m, int k) {
    const int k_pad = int8_rows_k_pad(k);
    out->m = m;
    out->k = k;
    out->k_pad = k_pad;
    auto load4 = [](const float* p, int count) {
        if (count >= 4) return vld1q_f32(p);
        float tmp[4] = {};
        std::memcpy(tmp, p, sizeof(float) * (count > 0 ? count : 0));
        return vld1q_f32(tmp);
    };
    const bool blocks = out->block != 0;
    for (int i = 0; i < m; i++) {
        const float* row = x + static_cast<size_t>(i) * ldx;
        float32x4_t inv = vdupq_n_f32(0.0f);
        if (!blocks) {
            float32x4_t vmax = vdupq_n_f32(0.0f);
            // vmaxnmq: a NaN lane loses to the number, as in the reference.
            for (int kk = 0; kk < k; kk += 4) vmax = vmaxnmq_f32(vabsq_f32(load4(row + kk, k - kk)), vmax);
            const float amax = vmaxnmvq_f32(vmax);
            out->scale[i] = amax / 127.0f;
            inv = vdupq_n_f32(amax > 0.0f ? 127.0f / amax : 0.0f);
        }
        const float32x4_t lo = vdupq_n_f32(-127.0f), hi = vdupq_n_f32(127.0f);
        int8_t* q = out->q + static_cast<size_t>(i) * k_pad;
        int32_t* sum = out->sum + static_cast<size_t>(i) * (k_pad / kInt8SumBlock);
        for (int kk = 0; kk < k_pad; kk += kInt8SumBlock) {
            if (blocks) {  // this block's own scale (kInt8ActBlock = kInt8SumBlock)
                float32x4_t vmax = vdupq_n_f32(0.0f);
                for (int at = kk; at < kk + kInt8SumBlock && at < k; at += 4) vmax = vmaxnmq_f32(vabsq_f32(load4(row + at, k - at)), vmax);
                const float amax = vmaxnmvq_f32(vmax);
                out->scale[static_cast<size_t>(i) * (k_pad / kInt8ActBlock) + kk / kInt8ActBlock] = amax / 127.0f;
                inv = vdupq_n_f32(amax > 0.0f ? 127.0f / amax : 0.0f);
            }
            int32x4_t s = vdupq_n_s32(0);
            for (int h = 0; h < kInt8SumBlock; h += 8) {
                int32x4_t qi[2];
                for (int j = 0; j < 2; j++) {
                    const int at = kk + h + 4 * j;
                    const float32x4_t v = k - at > 0 ? load4(row + at, k - at) : vdupq_n_f32(0.0f);
                    // fmax/fmin with NaN → the number (-127), then round to nearest even.
                    const float32x4_t c = vminnmq_f32(vmaxnmq_f32(vmulq_f32(v, inv), lo), hi);
                    qi[j] = vcvtnq_s32_f32(c);
                    s = vaddq_s32(s, qi[j]);
                }
                const int16x8_t w16 = vcombine_s16(vmovn_s32(qi[0]), vmovn_s32(qi[1]));
                vst1_s8(q + kk + h, vmovn_s16(w16));
            }
            sum[kk / kInt8SumBlock] = vaddvq_s32(s);
        }
    }
}

}  // namespace
}  // namespace svla::kernels
