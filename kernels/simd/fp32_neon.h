// svla kernels — the fp32 vector traits of the Advanced SIMD files (4 lanes, tails through a buffer):
// the decoder's fp32 kernels (fp32_neon.cpp) and the vision kernels (kernels/vision/vision_neon.cpp). Internal
// linkage, like fp32_loops.h: each file compiles its own copy with its own flags.
#pragma once

#include <arm_neon.h>

#include <cstring>

namespace svla::kernels {
namespace {

struct V128 {
    using R = float32x4_t;
    static constexpr int kW = 4;
    static constexpr int kRegisters = 32;  // vector registers (sizes the attention microkernels)
    static R zero() { return vdupq_n_f32(0.0f); }
    static R set1(float v) { return vdupq_n_f32(v); }
    static R load(const float* p) { return vld1q_f32(p); }
    static R loadn(const float* p, int n) {
        if (n >= 4) return vld1q_f32(p);
        float tmp[4] = {};
        std::memcpy(tmp, p, sizeof(float) * (n > 0 ? n : 0));
        return vld1q_f32(tmp);
    }
    static void store(float* p, R v) { vst1q_f32(p, v); }
    static void storen(float* p, R v, int n) {
        if (n >= 4) return vst1q_f32(p, v);
        float tmp[4];
        vst1q_f32(tmp, v);
        std::memcpy(p, tmp, sizeof(float) * (n > 0 ? n : 0));
    }
    static R add(R a, R b) { return vaddq_f32(a, b); }
    static R sub(R a, R b) { return vsubq_f32(a, b); }
    static R mul(R a, R b) { return vmulq_f32(a, b); }
    static R div(R a, R b) { return vdivq_f32(a, b); }
    static R fmadd(R a, R b, R c) { return vfmaq_f32(c, a, b); }
    static R min(R a, R b) { return vminq_f32(a, b); }
    static R max(R a, R b) { return vmaxq_f32(a, b); }
    static R round(R a) { return vrndnq_f32(a); }
    static R ldexp(R p, R n) {
        const int32x4_t e = vshlq_n_s32(vaddq_s32(vcvtq_s32_f32(n), vdupq_n_s32(127)), 23);
        return vmulq_f32(p, vreinterpretq_f32_s32(e));
    }
    static float hsum(R a) { return vaddvq_f32(a); }
    static float hmax(R a) { return vmaxvq_f32(a); }
    static R load_dup2(const float* p) {
        const float32x2_t v = vld1_f32(p);
        return vcombine_f32(vdup_lane_f32(v, 0), vdup_lane_f32(v, 1));
    }
    static R swap_pairs(R a) { return vrev64q_f32(a); }
    static R alt_sign() {
        static const float kSigns[4] = {-1.0f, 1.0f, -1.0f, 1.0f};
        return vld1q_f32(kSigns);
    }
};

}  // namespace
}  // namespace svla::kernels
