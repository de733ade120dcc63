// svla tools — writing weight matrices as packed int8 (svla-convert --quant int8|int8-gN, and the
// synthetic models). Each fills the model image panel by panel (16 output channels at a time), so a
// converter never holds more than one panel of a matrix in fp32.
#pragma once

#include <cstdint>
#include <functional>
#include <string>

#include "quant/int8.h"
#include "runtime/model_image.h"

namespace svla::tools {

// The spec of a matrix [n][k] packed for the int8 kernels with this group (0: per channel).
runtime::TensorSpec int8_packed_spec(int64_t n, int64_t k, int group);

// Adds `name` to the writer as packed int8 quantised from `source` (any dtype dequantize_rows
// reads). A Q8_0 source with group 32 is re-packed value for value (no re-quantisation); any other
// source is dequantised to fp32 and quantised (quant::quantize_panel). The source bytes must stay
// valid until the image is written.
Status add_int8_tensor(runtime::ModelImageWriter& w, const std::string& name, const runtime::TensorView& source, int group);

// Adds `name` as packed int8 whose panels come from make_panel(panel index, q_panel, scale_panel),
// which writes quant::panel_q_bytes / panel_scale_count of the shape (synthetic models).
using PanelMaker = std::function<Status(int panel, int8_t* q_panel, float* scale_panel)>;
Status add_int8_tensor_from(runtime::ModelImageWriter& w, const std::string& name, int64_t n, int64_t k, int group,
                            PanelMaker make_panel);

// Every metadata entry and blob of src, into out.
Status copy_metadata_and_blobs(const runtime::ModelImage& src, runtime::ModelImageWriter* out);

// The image's quant.scheme and, for activations per block of 32 inputs, quant.activation_block (the
// decoder quantises its product inputs as that key says; absent: one scale per row).
void set_quant_metadata(runtime::ModelImageWriter& w, quant::Scheme scheme);

// An image's contents re-written into `out` with every 2-D tensor as packed int8 of this group (0: per
// channel) and everything else (metadata, blobs, norm weights, the VQ encoder's "vq.*" tensors) copied: svla-convert --image, and the
// accuracy report's int8 twins of an fp32 model. activation_block: 0 or 32 (quant.activation_block).
// `src` must outlive the write.
Status requantize_image(const runtime::ModelImage& src, int group, runtime::ModelImageWriter* out, int activation_block = 0);

}  // namespace svla::tools
