# runtime/image and runtime/vq additions (vision).
# Pillow-exact resize: no fused multiply-add, so the double-precision weights round as Pillow's do.
CXXFLAGS_runtime_image_resize := -ffp-contract=off
# libjpeg-turbo's libjpeg API (the fixed-arena JPEG backend); TurboJPEG is already in EXT_LIBS.
EXT_LIBS += -ljpeg
# The VQ encoder's codebook norms |e|² are PyTorch's multiply-then-add sums: no contraction.
CXXFLAGS_runtime_vq_vq_encoder := -ffp-contract=off
# The VQ decoder: SpatialNorm's x·y + b and the postprocess in PyTorch's and numpy's separate roundings.
CXXFLAGS_runtime_vq_vq_decoder := -ffp-contract=off
# SHA-256 of the model image: OpenSSL's libcrypto (SHA-NI / Armv8 crypto extensions at run time).
EXT_LIBS += -lcrypto
