// fp32 kernels with Advanced SIMD (4 lanes); part of every aarch64 table.
#include "kernels/kernels.h"
#include "kernels/simd/attention_loops.h"
#include "kernels/simd/fp32_loops.h"
#include "kernels/simd/fp32_neon.h"
#include "kernels/variants.h"

namespace svla::kernels {

void install_fp32_neon(Table* t) {
    install_fp32_v<V128>(t);
    install_attention_v<V128>(t);
}

}  // namespace svla::kernels
