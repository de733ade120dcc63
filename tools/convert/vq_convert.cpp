// svla-convert --vq: Emu3-VisionTokenizer safetensors → model image (see vq_convert.h).
#include "tools/convert/vq_convert.h"

#include <cstring>

#include "runtime/llama_config.h"
#include "runtime/vq/vq_decoder_weights.h"
#include "runtime/vq/vq_weights.h"
#include "tools/convert/llama_image.h"

namespace svla::tools {

using namespace svla::runtime;
using nlohmann::json;
using vq::VqConfig;

namespace {

Status read_int(const json& j, const char* key, int lo, int hi, int* out) {
    const auto it = j.find(key);
    if (it == j.end() || it->is_null()) return {};  // the code default stays
    if (!it->is_number_integer() || it->get<int64_t>() < lo || it->get<int64_t>() > hi)
        return Error::make(ErrorCode::kCorrupt, "config.json %s is not an integer in %d..%d", key, lo, hi);
    *out = static_cast<int>(it->get<int64_t>());
    return {};
}

Status read_int_list(const json& j, const char* key, int max_len, int* values, int* n) {
    const auto it = j.find(key);
    if (it == j.end() || it->is_null()) return {};
    if (!it->is_array() || static_cast<int>(it->size()) > max_len)
        return Error::make(ErrorCode::kCorrupt, "config.json %s is not a list of at most %d integers", key, max_len);
    *n = 0;
    for (const json& v : *it) {
        if (!v.is_number_integer() || v.get<int64_t>() < 0 || v.get<int64_t>() > 1024)
            return Error::make(ErrorCode::kCorrupt, "config.json %s holds a value that is not an integer in 0..1024", key);
        values[(*n)++] = static_cast<int>(v.get<int64_t>());
    }
    return {};
}

// The checkpoint's tensor with a shape that must equal `want` (Conv3d weights: 5-D in the file, the
// model image keeps [c_out][c_in][kt][kh·kw]).
Result<SourceTensor> source_tensor(const HfCheckpoint& ckpt, const vq::VqTensorInfo& info) {
    const SafeTensor* t = ckpt.find(info.name);
    if (!t) return Error::make(ErrorCode::kNotFound, "%s: no tensor %s", ckpt.dir().c_str(), info.name.c_str());
    SafeTensor reshaped = *t;
    if (t->shape.size() == 5 && info.shape.size() == 4)
        reshaped.shape = {t->shape[0], t->shape[1], t->shape[2], t->shape[3] * t->shape[4]};
    if (reshaped.shape != info.shape) {
        std::string have, want;
        for (int64_t d : t->shape) have += (have.empty() ? "" : ", ") + std::to_string(d);
        for (int64_t d : info.shape) want += (want.empty() ? "" : ", ") + std::to_string(d);
        return Error::make(ErrorCode::kCorrupt, "%s has shape [%s]; the configuration needs [%s]", info.name.c_str(),
                           have.c_str(), want.c_str());
    }
    SVLA_ASSIGN_OR_RETURN(TensorSpec spec, spec_of(reshaped));
    if (spec.dtype != DType::kF32 && spec.dtype != DType::kF16 && spec.dtype != DType::kBF16)
        return Error::make(ErrorCode::kUnsupported, "%s is %s; the VQ encoder takes f32, f16 or bf16 weights",
                           info.name.c_str(), st_dtype_name(t->dtype));
    return SourceTensor{info.name, spec, t->data, t->size};
}

}  // namespace

Result<VqConfig> vq_config_from_json(const json& j) {
    if (!j.is_object()) return Error(ErrorCode::kCorrupt, "config.json is not a JSON object");
    VqConfig c;
    SVLA_TRY(read_int(j, "ch", 1, 4096, &c.ch));
    SVLA_TRY(read_int_list(j, "ch_mult", VqConfig::kMaxLevels, c.ch_mult, &c.n_levels));
    SVLA_TRY(read_int(j, "num_res_blocks", 1, VqConfig::kMaxResBlocks, &c.num_res_blocks));
    int attn[VqConfig::kMaxLevels] = {3}, n_attn = 1;
    SVLA_TRY(read_int_list(j, "attn_resolutions", VqConfig::kMaxLevels, attn, &n_attn));
    c.attn_levels = 0;
    for (int i = 0; i < n_attn; i++) c.attn_levels |= 1u << attn[i];
    SVLA_TRY(read_int(j, "z_channels", 1, 64, &c.z_channels));
    SVLA_TRY(read_int(j, "embed_dim", 1, 64, &c.embed_dim));
    SVLA_TRY(read_int(j, "codebook_size", 1, 1 << 24, &c.codebook_size));
    SVLA_TRY(read_int(j, "in_channels", 1, 16, &c.in_channels));
    SVLA_TRY(read_int(j, "temporal_downsample_factor", 1, 64, &c.temporal_downsample_factor));
    if (const auto dz = j.find("double_z"); dz != j.end() && dz->is_boolean()) c.double_z = dz->get<bool>();
    if (const auto d = j.find("dropout"); d != j.end() && d->is_number() && d->get<double>() != 0.0) {
        // Dropout is off in eval mode, whatever its rate: nothing to refuse.
    }
    SVLA_TRY(c.validate());
    return c;
}

namespace {

// The tensors of `list` from the checkpoint, as f32 under "vq." + their names.
Status add_vq_tensors(const HfCheckpoint& ckpt, const std::vector<vq::VqTensorInfo>& list, ModelImageWriter& writer) {
    for (const vq::VqTensorInfo& info : list) {
        SVLA_ASSIGN_OR_RETURN(SourceTensor src, source_tensor(ckpt, info));
        TensorSpec out = src.spec;
        out.dtype = DType::kF32;
        TensorView view;
        view.spec = src.spec;
        view.data = src.data;
        view.size = src.size;
        SVLA_TRY(writer.add_tensor("vq." + info.name, out, [view](uint8_t* dst, uint64_t n) -> Status {
            if (view.spec.dtype == DType::kF32) std::memcpy(dst, view.data, n);
            else dequantize_rows(view, 0, view.rows(), reinterpret_cast<float*>(dst));
            return {};
        }));
    }
    return {};
}

}  // namespace

Status add_vq_encoder(const HfCheckpoint& ckpt, const VqConfig& config, ModelImageWriter& writer) {
    config.write_metadata(writer);
    return add_vq_tensors(ckpt, vq::vq_encoder_tensors(config), writer);
}

bool has_vq_decoder(const HfCheckpoint& ckpt) { return ckpt.find("decoder.conv_in.weight") != nullptr; }

Status add_vq_decoder(const HfCheckpoint& ckpt, const VqConfig& config, ModelImageWriter& writer) {
    SVLA_TRY(vq::validate_for_decoder(config));
    if (const auto oc = ckpt.config().find("out_channels"); oc != ckpt.config().end() && !oc->is_null() &&
                                                             (!oc->is_number_integer() || oc->get<int64_t>() != 3))
        return Error(ErrorCode::kUnsupported, "config.json out_channels is not 3: the VQ decoder writes RGB");
    writer.set_bool("vq.has_decoder", true);
    return add_vq_tensors(ckpt, vq::vq_decoder_tensors(config), writer);
}

Status convert_vq(const std::string& dir, const std::string& out) {
    SVLA_ASSIGN_OR_RETURN(HfCheckpoint ckpt, HfCheckpoint::open(dir));
    SVLA_ASSIGN_OR_RETURN(VqConfig config, vq_config_from_json(ckpt.config()));
    ModelImageWriter writer;
    writer.set_string(keys::kArchitecture, "emu3_vq");
    writer.set_string(keys::kSource, dir);
    writer.set_string(keys::kConverter, "svla-convert 1");
    SVLA_TRY(add_vq_encoder(ckpt, config, writer));
    // The decoder beside the encoder when the tokenizer has it (BAAI/Emu3-VisionTokenizer does).
    if (has_vq_decoder(ckpt)) SVLA_TRY(add_vq_decoder(ckpt, config, writer));
    return writer.write(out);
}

}  // namespace svla::tools
