// Hugging Face Llama / Emu3 folder → model image. config.json gives the hyper-parameters; tensors
// keep their names (they are the decoder's names) and their bytes; norms are widened to f32.
// RoPE layout: half_split (transformers' rotate_half), weights unpermuted.
#include <map>
#include <optional>

#include "tools/convert/convert.h"
#include "tools/convert/lora.h"
#include "tools/convert/safetensors.h"

namespace svla::tools {

using namespace svla::runtime;
using nlohmann::json;

namespace {

Result<int> config_int(const json& c, const char* key, int64_t max, const int* fallback = nullptr) {
    const auto it = c.find(key);
    if (it == c.end() || it->is_null()) {
        if (fallback) return *fallback;
        return Error::make(ErrorCode::kCorrupt, "config.json has no %s", key);
    }
    if (!it->is_number_integer() || it->get<int64_t>() < 1 || it->get<int64_t>() > max)
        return Error::make(ErrorCode::kCorrupt, "config.json %s is not an integer in 1..%lld", key, static_cast<long long>(max));
    return static_cast<int>(it->get<int64_t>());
}

Result<double> config_number(const json& c, const char* key, double fallback) {
    const auto it = c.find(key);
    if (it == c.end() || it->is_null()) return fallback;
    if (!it->is_number()) return Error::make(ErrorCode::kCorrupt, "config.json %s is not a number", key);
    return it->get<double>();
}

bool config_flag(const json& c, const char* key) {
    const auto it = c.find(key);
    return it != c.end() && it->is_boolean() && it->get<bool>();
}

const std::map<std::string, LlamaTensor>& layer_names() {
    static const std::map<std::string, LlamaTensor> m = {
        {"input_layernorm.weight", LlamaTensor::kAttnNorm},        {"self_attn.q_proj.weight", LlamaTensor::kWq},
        {"self_attn.k_proj.weight", LlamaTensor::kWk},             {"self_attn.v_proj.weight", LlamaTensor::kWv},
        {"self_attn.o_proj.weight", LlamaTensor::kWo},             {"post_attention_layernorm.weight", LlamaTensor::kFfnNorm},
        {"mlp.gate_proj.weight", LlamaTensor::kGate},              {"mlp.up_proj.weight", LlamaTensor::kUp},
        {"mlp.down_proj.weight", LlamaTensor::kDown},
    };
    return m;
}

// rope_scaling as Emu3Config._rope_scaling_validation accepts it — null, or exactly {"type": "linear" |
// "dynamic", "factor": a float above 1} — and Emu3Attention._init_rope applies it.
Status read_rope_scaling(const json& j, LlamaConfig* c) {
    const auto rs = j.find("rope_scaling");
    if (rs == j.end() || rs->is_null()) return {};
    if (!rs->is_object() || rs->size() != 2 || !rs->contains("type") || !rs->contains("factor"))
        return Error::make(ErrorCode::kUnsupported, "rope_scaling is %s; Emu3 takes exactly {\"type\": \"linear\"|\"dynamic\", "
                           "\"factor\": F}", rs->dump().c_str());
    const json& type = (*rs)["type"];
    const json& factor = (*rs)["factor"];
    if (type == "linear") c->rope_scaling = RopeScaling::kLinear;
    else if (type == "dynamic") c->rope_scaling = RopeScaling::kDynamic;
    else return Error::make(ErrorCode::kUnsupported, "rope_scaling.type is %s; Emu3 knows linear and dynamic", type.dump().c_str());
    if (!factor.is_number_float() || !(factor.get<double>() > 1.0))
        return Error::make(ErrorCode::kUnsupported, "rope_scaling.factor is %s; it must be a float above 1", factor.dump().c_str());
    c->rope_scaling_factor = static_cast<float>(factor.get<double>());
    return {};
}

}  // namespace

Status convert_hf(const std::string& dir, const std::string& out, const ConvertOptions& options) {
    SVLA_ASSIGN_OR_RETURN(HfCheckpoint ckpt, HfCheckpoint::open(dir));
    const json& j = ckpt.config();
    const auto mt = j.find("model_type");
    const std::string model_type = mt != j.end() && mt->is_string() ? mt->get<std::string>() : "";
    if (model_type != "llama" && model_type != "Emu3" && model_type != "emu3" && model_type != "Emu3MoE")
        return Error::make(ErrorCode::kUnsupported, "%s/config.json model_type is '%s'; svla-convert --hf reads llama and Emu3",
                           dir.c_str(), model_type.c_str());
    // What the decoder does not do is refused, not ignored.
    for (const char* flag : {"attention_bias", "mlp_bias", "action_experts"})
        if (config_flag(j, flag)) return Error::make(ErrorCode::kUnsupported, "%s: %s is true; svla's decoder has no such part", dir.c_str(), flag);
    if (const auto act = j.find("hidden_act"); act != j.end() && !(act->is_string() && act->get<std::string>() == "silu"))
        return Error::make(ErrorCode::kUnsupported, "%s: hidden_act is not silu", dir.c_str());

    LlamaConfig c;
    SVLA_ASSIGN_OR_RETURN(c.dim, config_int(j, "hidden_size", kMaxModelDim));
    SVLA_ASSIGN_OR_RETURN(c.hidden_dim, config_int(j, "intermediate_size", 4 * kMaxModelDim));
    SVLA_ASSIGN_OR_RETURN(c.n_layers, config_int(j, "num_hidden_layers", kMaxLayers));
    SVLA_ASSIGN_OR_RETURN(c.n_heads, config_int(j, "num_attention_heads", kMaxHeads));
    SVLA_ASSIGN_OR_RETURN(c.n_kv_heads, config_int(j, "num_key_value_heads", kMaxHeads, &c.n_heads));
    const int head_dim = c.dim / c.n_heads;
    SVLA_ASSIGN_OR_RETURN(c.head_dim, config_int(j, "head_dim", kMaxModelDim, &head_dim));
    SVLA_ASSIGN_OR_RETURN(c.vocab_size, config_int(j, "vocab_size", kMaxVocab));
    SVLA_ASSIGN_OR_RETURN(c.max_seq_len, config_int(j, "max_position_embeddings", kMaxSeqLen));
    SVLA_ASSIGN_OR_RETURN(double eps, config_number(j, "rms_norm_eps", 1e-6));
    SVLA_ASSIGN_OR_RETURN(double theta, config_number(j, "rope_theta", 10000.0));
    c.norm_eps = static_cast<float>(eps);
    c.rope_theta = static_cast<float>(theta);
    c.rope_layout = kernels::RopeLayout::kHalfSplit;
    if (Status s = read_rope_scaling(j, &c); !s.ok()) return s.error().with_context("%s/config.json", dir.c_str());
    if (options.max_position_embeddings > 0) {
        if (options.max_position_embeddings > kMaxSeqLen)
            return Error::make(ErrorCode::kInvalidArgument, "--max-position-embeddings %d is above %d", options.max_position_embeddings,
                               kMaxSeqLen);
        c.rope_max_positions = options.max_position_embeddings;
    }
    c.tied_embeddings = config_flag(j, "tie_word_embeddings");
    if (Status s = c.validate(); !s.ok()) return s.error().with_context("%s/config.json", dir.c_str());

    std::optional<LoraAdapter> lora;
    if (!options.lora_dir.empty()) {
        SVLA_ASSIGN_OR_RETURN(LoraAdapter a, LoraAdapter::open(options.lora_dir));
        SVLA_TRY(a.check_against(ckpt));
        lora.emplace(std::move(a));
    }
    LlamaImageBuilder b(c, options);
    ModelImageWriter& w = b.writer();
    if (lora)
        w.set_string("general.lora", options.lora_dir + " (r " + std::to_string(lora->config().r) + ", scale " +
                                         std::to_string(lora->config().scale()) + ", merged)");
    w.set_string(keys::kSource, "Hugging Face " + model_type + " " + dir);
    for (const char* id : {"bos_token_id", "eos_token_id", "pad_token_id"}) {
        const auto it = j.find(id);
        if (it == j.end() || !it->is_number_integer() || it->get<int64_t>() < 0 || it->get<int64_t>() >= c.vocab_size) continue;
        const char* key = id[0] == 'b' ? keys::kBosId : id[0] == 'e' ? keys::kEosId : keys::kPadId;
        w.set_i32(key, static_cast<int32_t>(it->get<int64_t>()));
    }
    for (const SafeTensor* t : ckpt.tensors()) {
        const std::string& name = t->name;
        LlamaTensor kind;
        int layer = 0;
        if (name == "model.embed_tokens.weight") kind = LlamaTensor::kEmbedding;
        else if (name == "model.norm.weight") kind = LlamaTensor::kFinalNorm;
        else if (name == "lm_head.weight") {
            if (c.tied_embeddings) continue;  // the tied head is the embedding; a saved copy is redundant
            kind = LlamaTensor::kOutput;
        } else if (name.rfind("model.layers.", 0) == 0) {
            char* end = nullptr;
            const long l = std::strtol(name.c_str() + 13, &end, 10);
            const std::string rest = *end == '.' ? std::string(end + 1) : "";
            if (rest == "self_attn.rotary_emb.inv_freq") continue;  // a cached buffer, recomputed by the decoder
            const auto it = layer_names().find(rest);
            if (it == layer_names().end() || l < 0 || l >= c.n_layers || end == name.c_str() + 13)
                return Error::make(ErrorCode::kUnsupported, "%s: tensor '%s' is not part of a %d-layer Llama decoder", dir.c_str(),
                                   name.c_str(), c.n_layers);
            kind = it->second;
            layer = static_cast<int>(l);
        } else {
            return Error::make(ErrorCode::kUnsupported, "%s: tensor '%s' is not part of a Llama decoder svla runs", dir.c_str(),
                               name.c_str());
        }
        SVLA_ASSIGN_OR_RETURN(TensorSpec spec, spec_of(*t));
        if (const LoraPair* pair = lora ? lora->find(name) : nullptr) {
            const TensorShape want = c.shape_of(kind);
            if (spec.shape.n_dims != 2 || spec.shape.dims[0] != want.dims[0] || spec.shape.dims[1] != want.dims[1])
                return Error::make(ErrorCode::kCorrupt, "%s has shape %s; the configuration needs %s", name.c_str(),
                                   shape_string(spec.shape).c_str(), shape_string(want).c_str());
            SVLA_TRY(add_merged_tensor(w, llama_tensor_name(kind, layer), *t, *pair, lora->config().scale(), options.int8_group));
            continue;
        }
        SourceTensor s{name, spec, t->data, t->size};
        SVLA_TRY(b.add(kind, layer, s));
    }
    if (options.extend) SVLA_TRY(options.extend(w));
    return b.write(out);
}

}  // namespace svla::tools
