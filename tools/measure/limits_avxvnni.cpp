// Machine-limit loop with AVX-VNNI: the VEX-encoded 256-bit vpdpbusd.
#include "tools/measure/limits.h"

namespace svla::tools::measure {

void int8_loop_avxvnni(int64_t iters) {
    __asm__ volatile(
        "vpcmpeqd %%ymm14, %%ymm14, %%ymm14\n\t"
        "vpcmpeqd %%ymm15, %%ymm15, %%ymm15\n\t"
        "1:\n\t"
        ".irp r,0,1,2,3,4,5,6,7,8,9,10,11,12,13\n\t"
        "%{vex%} vpdpbusd %%ymm14, %%ymm15, %%ymm\\r\n\t"
        ".endr\n\t"
        "dec %0\n\t"
        "jnz 1b\n\t"
        : "+r"(iters)
        :
        : "cc", "xmm0", "xmm1", "xmm2", "xmm3", "xmm4", "xmm5", "xmm6", "xmm7", "xmm8", "xmm9", "xmm10", "xmm11", "xmm12",
          "xmm13", "xmm14", "xmm15");
}

}  // namespace svla::tools::measure
