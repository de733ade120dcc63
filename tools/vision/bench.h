// svla-vision bench — the vision kernels at the Emu3 VQ encoder's real shapes, against this machine's
// fp32 peak measured in the same run (tools/measure/limits.h), beside oneDNN's fp32 convolution and
// OpenBLAS' sgemm of the same product; then (with --model) the whole encoder per image and the camera
// path (JPEG decode + Pillow resize + normalisation).
//
//   svla-vision bench [--threads N] [--size S] [--quick] [--model M.svm] [--jpeg FILE] [--json FILE]
#pragma once

namespace svla::tools::vision {

int run_bench(int argc, char** argv, int first_arg);

}  // namespace svla::tools::vision
