// Reading and writing the Llama configuration keys.
#include "runtime/llama_config.h"

#include <cmath>
#include <cstdio>

namespace svla::runtime {

std::string llama_tensor_name(LlamaTensor t, int layer) {
    const std::string l = "model.layers." + std::to_string(layer) + ".";
    switch (t) {
        case LlamaTensor::kEmbedding: return "model.embed_tokens.weight";
        case LlamaTensor::kAttnNorm: return l + "input_layernorm.weight";
        case LlamaTensor::kWq: return l + "self_attn.q_proj.weight";
        case LlamaTensor::kWk: return l + "self_attn.k_proj.weight";
        case LlamaTensor::kWv: return l + "self_attn.v_proj.weight";
        case LlamaTensor::kWo: return l + "self_attn.o_proj.weight";
        case LlamaTensor::kFfnNorm: return l + "post_attention_layernorm.weight";
        case LlamaTensor::kGate: return l + "mlp.gate_proj.weight";
        case LlamaTensor::kUp: return l + "mlp.up_proj.weight";
        case LlamaTensor::kDown: return l + "mlp.down_proj.weight";
        case LlamaTensor::kFinalNorm: return "model.norm.weight";
        case LlamaTensor::kOutput: return "lm_head.weight";
    }
    return "?";
}

const char* rope_layout_name(kernels::RopeLayout layout) {
    return layout == kernels::RopeLayout::kHalfSplit ? kRopeHalfSplit : kRopeInterleaved;
}

const char* rope_scaling_name(RopeScaling s) {
    switch (s) {
        case RopeScaling::kLinear: return "linear";
        case RopeScaling::kDynamic: return "dynamic";
        case RopeScaling::kNone: break;
    }
    return "none";
}

Status LlamaConfig::validate() const {
    struct Field { const char* key; int value, max; };
    const Field fields[] = {{keys::kDim, dim, kMaxModelDim},           {keys::kHiddenDim, hidden_dim, 4 * kMaxModelDim},
                            {keys::kLayers, n_layers, kMaxLayers},     {keys::kHeads, n_heads, kMaxHeads},
                            {keys::kKvHeads, n_kv_heads, kMaxHeads},   {keys::kHeadDim, head_dim, kMaxModelDim},
                            {keys::kVocabSize, vocab_size, kMaxVocab}, {keys::kMaxSeqLen, max_seq_len, kMaxSeqLen}};
    for (const Field& f : fields)
        if (f.value < 1 || f.value > f.max)
            return Error::make(ErrorCode::kCorrupt, "%s = %d is outside 1..%d", f.key, f.value, f.max);
    if (head_dim % 2 != 0) return Error::make(ErrorCode::kCorrupt, "%s = %d is odd; RoPE rotates pairs", keys::kHeadDim, head_dim);
    if (n_heads % n_kv_heads != 0)
        return Error::make(ErrorCode::kCorrupt, "%s = %d is not a multiple of %s = %d", keys::kHeads, n_heads, keys::kKvHeads,
                           n_kv_heads);
    if (int64_t(n_heads) * head_dim > 4 * kMaxModelDim)
        return Error::make(ErrorCode::kCorrupt, "n_heads × head_dim = %lld is too large", static_cast<long long>(int64_t(n_heads) * head_dim));
    if (!(norm_eps > 0.0f && norm_eps < 1.0f))
        return Error::make(ErrorCode::kCorrupt, "%s = %g is not in (0, 1)", keys::kNormEps, static_cast<double>(norm_eps));
    if (!(rope_theta > 1.0f && std::isfinite(rope_theta)))
        return Error::make(ErrorCode::kCorrupt, "%s = %g is not a finite number above 1", keys::kRopeTheta,
                           static_cast<double>(rope_theta));
    if (rope_scaling != RopeScaling::kNone && !(rope_scaling_factor > 1.0f && std::isfinite(rope_scaling_factor)))
        return Error::make(ErrorCode::kCorrupt, "%s = %g with %s '%s'; the factor must be a finite number above 1 (as Emu3Config "
                           "validates rope_scaling)", keys::kRopeScalingFactor, static_cast<double>(rope_scaling_factor),
                           keys::kRopeScaling, rope_scaling_name(rope_scaling));
    if (rope_max_positions < 0 || rope_max_positions > kMaxSeqLen)
        return Error::make(ErrorCode::kCorrupt, "%s = %d is outside 1..%d", keys::kRopeMaxPositions, rope_max_positions, kMaxSeqLen);
    return {};
}

namespace {
Status read_int(const ModelImage& img, const char* key, int* out) {
    SVLA_ASSIGN_OR_RETURN(uint32_t v, img.get_u32(key));
    if (v > static_cast<uint32_t>(INT32_MAX)) return Error::make(ErrorCode::kCorrupt, "%s = %u is absurd", key, v);
    *out = static_cast<int>(v);
    return {};
}
}  // namespace

Result<LlamaConfig> LlamaConfig::from_image(const ModelImage& img) {
    SVLA_ASSIGN_OR_RETURN(std::string_view arch, img.get_string(keys::kArchitecture));
    if (arch != "llama")
        return Error::make(ErrorCode::kUnsupported, "%s is '%.*s'; the decoder runs 'llama'", keys::kArchitecture,
                           static_cast<int>(arch.size()), arch.data());
    LlamaConfig c;
    SVLA_TRY(read_int(img, keys::kDim, &c.dim));
    SVLA_TRY(read_int(img, keys::kHiddenDim, &c.hidden_dim));
    SVLA_TRY(read_int(img, keys::kLayers, &c.n_layers));
    SVLA_TRY(read_int(img, keys::kHeads, &c.n_heads));
    SVLA_TRY(read_int(img, keys::kKvHeads, &c.n_kv_heads));
    SVLA_TRY(read_int(img, keys::kHeadDim, &c.head_dim));
    SVLA_TRY(read_int(img, keys::kVocabSize, &c.vocab_size));
    SVLA_TRY(read_int(img, keys::kMaxSeqLen, &c.max_seq_len));
    SVLA_ASSIGN_OR_RETURN(c.norm_eps, img.get_f32(keys::kNormEps));
    SVLA_ASSIGN_OR_RETURN(c.rope_theta, img.get_f32(keys::kRopeTheta));
    SVLA_ASSIGN_OR_RETURN(c.tied_embeddings, img.get_bool(keys::kTiedEmbeddings));
    SVLA_ASSIGN_OR_RETURN(std::string_view layout, img.get_string(keys::kRopeLayout));
    if (layout == kRopeHalfSplit) c.rope_layout = kernels::RopeLayout::kHalfSplit;
    else if (layout == kRopeInterleaved) c.rope_layout = kernels::RopeLayout::kInterleaved;
    else
        return Error::make(ErrorCode::kCorrupt, "%s is '%.*s', expected '%s' or '%s'", keys::kRopeLayout,
                           static_cast<int>(layout.size()), layout.data(), kRopeHalfSplit, kRopeInterleaved);
    if (img.has(keys::kRopeScaling)) {
        SVLA_ASSIGN_OR_RETURN(std::string_view scaling, img.get_string(keys::kRopeScaling));
        if (scaling == "none") c.rope_scaling = RopeScaling::kNone;
        else if (scaling == "linear") c.rope_scaling = RopeScaling::kLinear;
        else if (scaling == "dynamic") c.rope_scaling = RopeScaling::kDynamic;
        else
            return Error::make(ErrorCode::kCorrupt, "%s is '%.*s', expected 'none', 'linear' or 'dynamic'", keys::kRopeScaling,
                               static_cast<int>(scaling.size()), scaling.data());
        SVLA_ASSIGN_OR_RETURN(c.rope_scaling_factor, img.get_f32(keys::kRopeScalingFactor));
    }
    if (img.has(keys::kRopeMaxPositions)) {
        SVLA_TRY(read_int(img, keys::kRopeMaxPositions, &c.rope_max_positions));
        if (c.rope_max_positions < 1)
            return Error::make(ErrorCode::kCorrupt, "%s = 0; it must be at least 1", keys::kRopeMaxPositions);
    }
    SVLA_TRY(c.validate());
    return c;
}

void LlamaConfig::write_to(ModelImageWriter& w) const {
    w.set_string(keys::kArchitecture, "llama");
    w.set_u32(keys::kDim, uint32_t(dim));
    w.set_u32(keys::kHiddenDim, uint32_t(hidden_dim));
    w.set_u32(keys::kLayers, uint32_t(n_layers));
    w.set_u32(keys::kHeads, uint32_t(n_heads));
    w.set_u32(keys::kKvHeads, uint32_t(n_kv_heads));
    w.set_u32(keys::kHeadDim, uint32_t(head_dim));
    w.set_u32(keys::kVocabSize, uint32_t(vocab_size));
    w.set_u32(keys::kMaxSeqLen, uint32_t(max_seq_len));
    w.set_bool(keys::kTiedEmbeddings, tied_embeddings);
    w.set_string(keys::kRopeLayout, rope_layout_name(rope_layout));
    w.set_f32(keys::kRopeTheta, rope_theta);
    w.set_string(keys::kRopeScaling, rope_scaling_name(rope_scaling));
    w.set_f32(keys::kRopeScalingFactor, rope_scaling_factor);
    w.set_u32(keys::kRopeMaxPositions, uint32_t(rope_max_position_embeddings()));
    w.set_f32(keys::kNormEps, norm_eps);
}

TensorShape LlamaConfig::shape_of(LlamaTensor t) const {
    TensorShape s;
    auto set = [&](int64_t a, int64_t b) {
        s.dims[0] = a;
        s.dims[1] = b;
        s.n_dims = b ? 2 : 1;
    };
    switch (t) {
        case LlamaTensor::kEmbedding: case LlamaTensor::kOutput: set(vocab_size, dim); break;
        case LlamaTensor::kAttnNorm: case LlamaTensor::kFfnNorm: case LlamaTensor::kFinalNorm: set(dim, 0); break;
        case LlamaTensor::kWq: set(q_dim(), dim); break;
        case LlamaTensor::kWk: case LlamaTensor::kWv: set(kv_dim(), dim); break;
        case LlamaTensor::kWo: set(dim, q_dim()); break;
        case LlamaTensor::kGate: case LlamaTensor::kUp: set(hidden_dim, dim); break;
        case LlamaTensor::kDown: set(dim, hidden_dim); break;
    }
    return s;
}

}  // namespace svla::runtime
