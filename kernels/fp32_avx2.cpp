// fp32 kernels with AVX2 + FMA (8 lanes, masked tails); part of the AVX2 and AVX-VNNI tables.
#include "kernels/kernels.h"
#include "kernels/simd/attention_loops.h"
#include "kernels/simd/fp32_loops.h"
#include "kernels/simd/fp32_ymm.h"
#include "kernels/variants.h"

namespace svla::kernels {

void install_fp32_avx2(Table* t) {
    install_fp32_v<V256>(t);
    install_attention_v<V256>(t);
}

}  // namespace svla::kernels
