// Machine-limit loops with AVX2: the maddubs + madd + add sequence svla's AVX2 int8 kernel uses
// (32 MACs per three instructions), FMA ymm peak, 256-bit read stream.
#include "kernels/simd/x86_intrinsics.h"

#include "tools/measure/limits.h"

namespace svla::tools::measure {

// 4 independent chains of vpmaddubsw → vpmaddwd → vpaddd.
void int8_loop_avx2(int64_t iters) {
    __asm__ volatile(
        "vpcmpeqd %%ymm12, %%ymm12, %%ymm12\n\t"
        "vpabsb %%ymm12, %%ymm13\n\t"
        "vpabsw %%ymm12, %%ymm14\n\t"
        "1:\n\t"
        ".irp r,0,1,2,3\n\t"
        "vpmaddubsw %%ymm12, %%ymm13, %%ymm\\r\n\t"
        ".endr\n\t"
        ".irp r,0,1,2,3\n\t"
        "vpmaddwd %%ymm14, %%ymm\\r, %%ymm\\r\n\t"
        ".endr\n\t"
        "vpaddd %%ymm0, %%ymm4, %%ymm4\n\t"
        "vpaddd %%ymm1, %%ymm5, %%ymm5\n\t"
        "vpaddd %%ymm2, %%ymm6, %%ymm6\n\t"
        "vpaddd %%ymm3, %%ymm7, %%ymm7\n\t"
        ".irp r,8,9,10,11\n\t"
        "vpmaddubsw %%ymm12, %%ymm13, %%ymm\\r\n\t"
        ".endr\n\t"
        ".irp r,8,9,10,11\n\t"
        "vpmaddwd %%ymm14, %%ymm\\r, %%ymm\\r\n\t"
        ".endr\n\t"
        "vpaddd %%ymm8, %%ymm4, %%ymm4\n\t"
        "vpaddd %%ymm9, %%ymm5, %%ymm5\n\t"
        "vpaddd %%ymm10, %%ymm6, %%ymm6\n\t"
        "vpaddd %%ymm11, %%ymm7, %%ymm7\n\t"
        "dec %0\n\t"
        "jnz 1b\n\t"
        : "+r"(iters)
        :
        : "cc", "xmm0", "xmm1", "xmm2", "xmm3", "xmm4", "xmm5", "xmm6", "xmm7", "xmm8", "xmm9", "xmm10", "xmm11", "xmm12",
          "xmm13", "xmm14");
}

void fp32_loop_avx2(int64_t iters) {
    __asm__ volatile(
        "vpcmpeqd %%ymm14, %%ymm14, %%ymm14\n\t"
        "vpcmpeqd %%ymm15, %%ymm15, %%ymm15\n\t"
        "1:\n\t"
        ".irp r,0,1,2,3,4,5,6,7,8,9,10,11,12,13\n\t"
        "vfmadd231ps %%ymm14, %%ymm15, %%ymm\\r\n\t"
        ".endr\n\t"
        "dec %0\n\t"
        "jnz 1b\n\t"
        : "+r"(iters)
        :
        : "cc", "xmm0", "xmm1", "xmm2", "xmm3", "xmm4", "xmm5", "xmm6", "xmm7", "xmm8", "xmm9", "xmm10", "xmm11", "xmm12",
          "xmm13", "xmm14", "xmm15");
}

uint64_t read_sum_avx2(const uint8_t* p, size_t bytes) {
    __m256i a0 = _mm256_setzero_si256(), a1 = a0, a2 = a0, a3 = a0;
    for (size_t i = 0; i + 128 <= bytes; i += 128) {
        a0 = _mm256_add_epi64(a0, _mm256_load_si256(reinterpret_cast<const __m256i*>(p + i)));
        a1 = _mm256_add_epi64(a1, _mm256_load_si256(reinterpret_cast<const __m256i*>(p + i + 32)));
        a2 = _mm256_add_epi64(a2, _mm256_load_si256(reinterpret_cast<const __m256i*>(p + i + 64)));
        a3 = _mm256_add_epi64(a3, _mm256_load_si256(reinterpret_cast<const __m256i*>(p + i + 96)));
    }
    const __m256i s = _mm256_add_epi64(_mm256_add_epi64(a0, a1), _mm256_add_epi64(a2, a3));
    alignas(32) uint64_t t[4];
    _mm256_store_si256(reinterpret_cast<__m256i*>(t), s);
    return t[0] + t[1] + t[2] + t[3];
}

}  // namespace svla::tools::measure
