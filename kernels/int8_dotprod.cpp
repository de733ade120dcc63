// int8 kernels for NEON with dotprod: sdot, 4 int8 products summed into each int32 lane, s8×s8.
// Tile: 4 rows × 1 panel (16 q-register accumulators).
#include "kernels/kernels.h"
#include "kernels/simd/int8_sdot.h"
#include "kernels/variants.h"

namespace svla::kernels {

void install_int8_dotprod(Table* t) { install_int8_loops<SdotInt8>(t, quantize_rows_neon); }

}  // namespace svla::kernels
