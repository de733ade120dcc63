// fp32 kernels with AVX-512 (16 lanes, masked tails); part of the AVX-512 VNNI table.
#include "kernels/kernels.h"
#include "kernels/simd/attention_loops.h"
#include "kernels/simd/fp32_loops.h"
#include "kernels/simd/fp32_zmm.h"
#include "kernels/variants.h"

namespace svla::kernels {

void install_fp32_avx512(Table* t) {
    install_fp32_v<V512>(t);
    install_attention_v<V512>(t);
}

}  // namespace svla::kernels
