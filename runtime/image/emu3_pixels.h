// svla runtime — the Emu3 VQ image processor's pixel arithmetic (Emu3VisionVQImageProcessor).
//
// After the resize, the processor rescales by 1/255 (numpy: uint8 → float64 times 1/255, then cast
// to float32) and normalises with mean = std = 0.5 in float32, giving pixels in [−1, 1], laid out CHW.
// With 256 possible inputs this is a table, bit-identical to the Python processor.
#pragma once

#include <cstdint>

#include "kernels/base/status.h"
#include "runtime/image/rgb_image.h"

namespace svla::runtime::image {

// float32((float32(v · (1/255)) − 0.5) / 0.5)
float emu3_pixel_value(uint8_t v);

// Writes three planes of height·width floats (R, G, B; plane c at out + c·height·width).
void emu3_normalize_chw(RgbView rgb, float* out);

struct ImageSize {
    int width = 0;
    int height = 0;
};

// The processor's smart_resize: each side rounded to a multiple of `factor` (Python round: half to
// even), then scaled to keep min_pixels ≤ h·w ≤ max_pixels at the same aspect ratio. Errors where the
// processor raises (a side below `factor`, aspect ratio above 5). UniVLA sets min_pixels = 80·80, so
// 200×200, 256×256 and 80×80 frames keep their size.
Result<ImageSize> emu3_smart_resize(int width, int height, int factor = 8, int min_pixels = 80 * 80,
                                    int max_pixels = 1024 * 1024);

}  // namespace svla::runtime::image
