// The vision kernels' entries in the dispatch tables (see vision_table.h).
#include "kernels/vision/vision_table.h"

#include "kernels/vision/vision_ref.h"

namespace svla::kernels {

#if defined(__x86_64__)
namespace avx2 {
void add_vision_kernels(Table* t);
}
namespace avx512 {
void add_vision_kernels(Table* t);
}
#elif defined(__aarch64__)
namespace neon {
void add_vision_kernels(Table* t);
}
#endif

void add_vision_ref(Table* t) {
    t->conv_taps_f32 = ref::conv_taps_f32;
    t->group_norm_f32 = ref::group_norm_f32;
    t->nearest_code_f32 = ref::nearest_code_f32;
    t->conv_taps_u8s8 = ref::conv_taps_u8s8;
    t->min_max_f32 = ref::min_max_f32;
    t->quantize_u8x4 = ref::quantize_u8x4;
}

bool add_vision_variants(Isa isa, Table* t) {
#if defined(__x86_64__)
    switch (isa) {
        case Isa::kAvx2:
        case Isa::kAvxVnni:
            avx2::add_vision_kernels(t);
            return true;
        case Isa::kAvx512Vnni:
            avx2::add_vision_kernels(t);
            avx512::add_vision_kernels(t);
            return true;
        default:
            return false;
    }
#elif defined(__aarch64__)
    switch (isa) {
        case Isa::kNeon:
        case Isa::kDotprod:
        case Isa::kI8mm:
            neon::add_vision_kernels(t);
            return true;
        default:
            return false;
    }
#else
    (void)isa;
    (void)t;
    return false;
#endif
}

}  // namespace svla::kernels
