// Machine-limit loop with NEON dotprod: sdot, 16 independent accumulators.
#include "tools/measure/limits.h"

namespace svla::tools::measure {

void int8_loop_dotprod(int64_t iters) {
    __asm__ volatile(
        "movi v30.16b, #1\n\t"
        "movi v31.16b, #2\n\t"
        "1:\n\t"
        ".irp r,0,1,2,3,4,5,6,7,8,9,10,11,12,13,14,15\n\t"
        "sdot v\\r\\().4s, v30.16b, v31.16b\n\t"
        ".endr\n\t"
        "subs %0, %0, #1\n\t"
        "b.ne 1b\n\t"
        : "+r"(iters)
        :
        : "cc", "v0", "v1", "v2", "v3", "v4", "v5", "v6", "v7", "v8", "v9", "v10", "v11", "v12", "v13", "v14", "v15",
          "v30", "v31");
}

}  // namespace svla::tools::measure
