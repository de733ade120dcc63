# Vision kernels (Emu3 VQ encoder). The codebook search promises PyTorch's exact arithmetic (fused
# multiply-adds only where it has them, written explicitly), and the reference keeps one rounding per
# operation on every architecture; explicit FMA intrinsics and std::fma are unaffected by this flag.
CXXFLAGS_kernels_vision_vision_ref := -ffp-contract=off
CXXFLAGS_kernels_vision_vision_avx2 := -ffp-contract=off
CXXFLAGS_kernels_vision_vision_avx512vnni := -ffp-contract=off
CXXFLAGS_kernels_vision_vision_neon := -ffp-contract=off
