// GGUF → model image, for general.architecture = "llama".
//
// Hyper-parameters come from llama.* keys; tensors are renamed from ggml's names (token_embd,
// blk.N.attn_q, …) to the Hugging Face names the decoder binds, their bytes kept as they are (Q8_0
// blocks included). The SentencePiece vocabulary in tokenizer.ggml.* is written as a llama2.c
// tokenizer the way llama2.c's tokenizer.py exports one: "▁" becomes " ", BOS is "\n<s>\n", EOS
// "\n</s>\n", scores unchanged.
#include <cmath>
#include <map>

#include "runtime/llama2c_tokenizer.h"
#include "tools/convert/convert.h"
#include "tools/convert/gguf.h"

namespace svla::tools {

using namespace svla::runtime;

namespace {

Result<int> read_dim(const GgufFile& g, const std::string& key, int64_t max) {
    SVLA_ASSIGN_OR_RETURN(uint64_t v, g.get_uint(key));
    if (v < 1 || v > static_cast<uint64_t>(max))
        return Error::make(ErrorCode::kCorrupt, "GGUF %s = %llu is outside 1..%lld", key.c_str(), static_cast<unsigned long long>(v),
                           static_cast<long long>(max));
    return static_cast<int>(v);
}

// ggml's names within a block, and what they are.
const std::map<std::string, LlamaTensor>& block_names() {
    static const std::map<std::string, LlamaTensor> m = {
        {"attn_norm.weight", LlamaTensor::kAttnNorm}, {"attn_q.weight", LlamaTensor::kWq},
        {"attn_k.weight", LlamaTensor::kWk},          {"attn_v.weight", LlamaTensor::kWv},
        {"attn_output.weight", LlamaTensor::kWo},     {"ffn_norm.weight", LlamaTensor::kFfnNorm},
        {"ffn_gate.weight", LlamaTensor::kGate},      {"ffn_up.weight", LlamaTensor::kUp},
        {"ffn_down.weight", LlamaTensor::kDown},
    };
    return m;
}

Status add_tokenizer(const GgufFile& g, const LlamaConfig& c, ModelImageWriter& w) {
    SVLA_ASSIGN_OR_RETURN(std::string_view model, g.get_string("tokenizer.ggml.model"));
    if (model != "llama")
        return Error::make(ErrorCode::kUnsupported,
                           "GGUF tokenizer.ggml.model is '%.*s'; svla-convert --gguf reads SentencePiece ('llama') vocabularies",
                           static_cast<int>(model.size()), model.data());
    SVLA_ASSIGN_OR_RETURN(std::vector<std::string_view> tokens, g.get_string_array("tokenizer.ggml.tokens"));
    SVLA_ASSIGN_OR_RETURN(std::vector<float> scores, g.get_f32_array("tokenizer.ggml.scores"));
    if (tokens.size() != static_cast<size_t>(c.vocab_size) || scores.size() != tokens.size())
        return Error::make(ErrorCode::kCorrupt, "GGUF vocabulary has %zu tokens and %zu scores; the model's vocabulary is %d",
                           tokens.size(), scores.size(), c.vocab_size);
    SVLA_ASSIGN_OR_RETURN(uint64_t bos, g.get_uint("tokenizer.ggml.bos_token_id"));
    SVLA_ASSIGN_OR_RETURN(uint64_t eos, g.get_uint("tokenizer.ggml.eos_token_id"));
    if (bos >= tokens.size() || eos >= tokens.size())
        return Error::make(ErrorCode::kCorrupt, "GGUF BOS %llu / EOS %llu are outside the vocabulary",
                           static_cast<unsigned long long>(bos), static_cast<unsigned long long>(eos));
    std::vector<std::string> pieces;
    pieces.reserve(tokens.size());
    const std::string_view kSpaceMark = "\xe2\x96\x81";  // U+2581 ▁
    for (size_t i = 0; i < tokens.size(); i++) {
        if (i == bos) { pieces.emplace_back("\n<s>\n"); continue; }
        if (i == eos) { pieces.emplace_back("\n</s>\n"); continue; }
        std::string p;
        std::string_view t = tokens[i];
        for (size_t k = 0; k < t.size();) {
            if (t.substr(k, 3) == kSpaceMark) {
                p += ' ';
                k += 3;
            } else {
                p += t[k++];
            }
        }
        pieces.push_back(std::move(p));
    }
    const std::vector<uint8_t> file = Llama2cTokenizer::serialize(pieces, scores);
    SVLA_TRY(w.add_blob(keys::kLlama2cTokenizerBlob, file.data(), file.size()));
    w.set_string(keys::kTokenizerKind, "llama2c");
    w.set_i32(keys::kBosId, static_cast<int32_t>(bos));
    w.set_i32(keys::kEosId, static_cast<int32_t>(eos));
    if (auto unk = g.get_uint("tokenizer.ggml.unknown_token_id"); unk.ok() && *unk < tokens.size())
        w.set_i32(keys::kUnkId, static_cast<int32_t>(*unk));
    return {};
}

}  // namespace

Status convert_gguf(const std::string& path, const std::string& out, const ConvertOptions& options) {
    SVLA_ASSIGN_OR_RETURN(GgufFile g, GgufFile::open(path));
    SVLA_ASSIGN_OR_RETURN(std::string_view arch, g.get_string("general.architecture"));
    if (arch != "llama")
        return Error::make(ErrorCode::kUnsupported, "%s: general.architecture is '%.*s'; svla-convert --gguf reads 'llama'",
                           path.c_str(), static_cast<int>(arch.size()), arch.data());
    for (const char* k : {"llama.rope.scaling.type", "llama.expert_count"})
        if (const GgufKv* kv = g.find(k)) {
            auto s = g.get_string(k);
            auto n = g.get_uint(k);
            if ((s.ok() && *s != "none") || (n.ok() && *n != 0))
                return Error::make(ErrorCode::kUnsupported, "%s: %s is set; svla's decoder has no RoPE scaling or experts", path.c_str(), k);
            (void)kv;
        }
    LlamaConfig c;
    SVLA_ASSIGN_OR_RETURN(c.dim, read_dim(g, "llama.embedding_length", kMaxModelDim));
    SVLA_ASSIGN_OR_RETURN(c.hidden_dim, read_dim(g, "llama.feed_forward_length", 4 * kMaxModelDim));
    SVLA_ASSIGN_OR_RETURN(c.n_layers, read_dim(g, "llama.block_count", kMaxLayers));
    SVLA_ASSIGN_OR_RETURN(c.n_heads, read_dim(g, "llama.attention.head_count", kMaxHeads));
    c.n_kv_heads = c.n_heads;
    if (g.find("llama.attention.head_count_kv")) {
        SVLA_ASSIGN_OR_RETURN(c.n_kv_heads, read_dim(g, "llama.attention.head_count_kv", kMaxHeads));
    }
    SVLA_ASSIGN_OR_RETURN(c.max_seq_len, read_dim(g, "llama.context_length", kMaxSeqLen));
    c.head_dim = c.dim / c.n_heads;
    if (g.find("llama.attention.key_length")) {
        SVLA_ASSIGN_OR_RETURN(c.head_dim, read_dim(g, "llama.attention.key_length", kMaxModelDim));
    }
    if (g.find("llama.rope.dimension_count")) {
        SVLA_ASSIGN_OR_RETURN(int rot, read_dim(g, "llama.rope.dimension_count", kMaxModelDim));
        if (rot != c.head_dim)
            return Error::make(ErrorCode::kUnsupported, "%s: RoPE rotates %d of %d head dimensions; svla rotates all", path.c_str(), rot,
                               c.head_dim);
    }
    SVLA_ASSIGN_OR_RETURN(double eps, g.get_float("llama.attention.layer_norm_rms_epsilon"));
    c.norm_eps = static_cast<float>(eps);
    c.rope_theta = 10000.0f;
    if (g.find("llama.rope.freq_base")) {
        SVLA_ASSIGN_OR_RETURN(double theta, g.get_float("llama.rope.freq_base"));
        c.rope_theta = static_cast<float>(theta);
    }
    c.rope_layout = kernels::RopeLayout::kInterleaved;
    const GgufTensor* embd = g.find_tensor("token_embd.weight");
    if (!embd) return Error::make(ErrorCode::kCorrupt, "%s has no token_embd.weight", path.c_str());
    c.vocab_size = static_cast<int>(embd->ne[1]);
    c.tied_embeddings = g.find_tensor("output.weight") == nullptr;
    if (Status s = c.validate(); !s.ok()) return s.error().with_context("%s", path.c_str());

    LlamaImageBuilder b(c, options);
    ModelImageWriter& w = b.writer();
    w.set_string(keys::kSource, "GGUF " + path);
    if (auto name = g.get_string("general.name"); name.ok()) w.set_string(keys::kName, *name);
    for (const GgufTensor& t : g.tensors()) {
        const std::string name(t.name);
        LlamaTensor kind;
        int layer = 0;
        if (name == "token_embd.weight") kind = LlamaTensor::kEmbedding;
        else if (name == "output_norm.weight") kind = LlamaTensor::kFinalNorm;
        else if (name == "output.weight") kind = LlamaTensor::kOutput;
        else if (name.rfind("blk.", 0) == 0) {
            const size_t dot = name.find('.', 4);
            const auto it = dot == std::string::npos ? block_names().end() : block_names().find(name.substr(dot + 1));
            char* end = nullptr;
            const long l = std::strtol(name.c_str() + 4, &end, 10);
            if (it == block_names().end() || end != name.c_str() + dot || l < 0 || l >= c.n_layers)
                return Error::make(ErrorCode::kUnsupported, "%s: tensor '%s' is not part of a %d-layer Llama decoder", path.c_str(),
                                   name.c_str(), c.n_layers);
            kind = it->second;
            layer = static_cast<int>(l);
        } else {
            return Error::make(ErrorCode::kUnsupported, "%s: tensor '%s' is not part of a Llama decoder svla runs", path.c_str(),
                               name.c_str());
        }
        SVLA_ASSIGN_OR_RETURN(TensorSpec spec, g.spec_of(t));
        SourceTensor s{name, spec, t.data, t.size};
        SVLA_TRY(b.add(kind, layer, s));
    }
    SVLA_TRY(add_tokenizer(g, c, w));
    return b.write(out);
}

}  // namespace svla::tools
