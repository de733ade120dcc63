// llama2.c checkpoints, "version 0" (run.c's read_checkpoint): a 7 × int32 header
//   dim, hidden_dim, n_layers, n_heads, n_kv_heads, vocab_size (negative: unshared head), seq_len
// then float32 arrays in this order: token embedding [vocab][dim], rms_att [L][dim], wq [L][dim][dim],
// wk [L][kv][dim], wv [L][kv][dim], wo [L][dim][dim], rms_ffn [L][dim], w1 [L][hidden][dim],
// w2 [L][dim][hidden], w3 [L][hidden][dim], rms_final [dim], freq_cis_real and _imag
// [seq_len][head_size/2] (unused), and wcls [vocab][dim] when unshared.
#include <cstring>

#include "runtime/llama2c_tokenizer.h"
#include "tools/convert/convert.h"
#include "tools/convert/mapped_file.h"

namespace svla::tools {

using namespace svla::runtime;

Status convert_llama2c(const std::string& checkpoint, const std::string& tokenizer, const std::string& out,
                       const ConvertOptions& options) {
    SVLA_ASSIGN_OR_RETURN(MappedFile file, MappedFile::open(checkpoint));
    if (file.size() >= 4 && std::memcmp(file.data(), "24ka", 4) == 0)
        return Error::make(ErrorCode::kUnsupported,
                           "%s is a llama2.c export of version 1 or 2 (\"ak42\" header); svla-convert reads version 0 "
                           "(export.py --version 0) or the GGUF / Hugging Face form of the model", checkpoint.c_str());
    if (file.size() < 28) return Error::make(ErrorCode::kCorrupt, "%s: %llu bytes, shorter than the 28-byte header", checkpoint.c_str(),
                                             static_cast<unsigned long long>(file.size()));
    int32_t h[7];
    std::memcpy(h, file.data(), sizeof h);
    const bool shared = h[5] > 0;
    LlamaConfig c;
    c.dim = h[0];
    c.hidden_dim = h[1];
    c.n_layers = h[2];
    c.n_heads = h[3];
    c.n_kv_heads = h[4];
    c.vocab_size = h[5] == INT32_MIN ? 0 : (h[5] < 0 ? -h[5] : h[5]);
    c.max_seq_len = h[6];
    c.head_dim = c.n_heads > 0 ? c.dim / c.n_heads : 0;
    c.norm_eps = 1e-5f;        // run.c's rmsnorm
    c.rope_theta = 10000.0f;   // run.c's RoPE
    c.rope_layout = kernels::RopeLayout::kInterleaved;
    c.tied_embeddings = shared;
    if (Status s = c.validate(); !s.ok()) return s.error().with_context("%s header", checkpoint.c_str());
    if (c.head_dim * c.n_heads != c.dim)
        return Error::make(ErrorCode::kCorrupt, "%s: dim %d is not a multiple of n_heads %d", checkpoint.c_str(), c.dim, c.n_heads);

    // The arrays, in file order, and where each lands.
    const uint64_t D = c.dim, H = c.hidden_dim, L = c.n_layers, V = c.vocab_size, KV = c.kv_dim();
    const uint64_t hs2 = static_cast<uint64_t>(c.head_dim) / 2;
    struct Array { LlamaTensor kind; uint64_t rows_per_layer, cols; bool per_layer; };
    std::vector<Array> arrays = {
        {LlamaTensor::kEmbedding, V, D, false}, {LlamaTensor::kAttnNorm, 1, D, true}, {LlamaTensor::kWq, D, D, true},
        {LlamaTensor::kWk, KV, D, true},        {LlamaTensor::kWv, KV, D, true},      {LlamaTensor::kWo, D, D, true},
        {LlamaTensor::kFfnNorm, 1, D, true},    {LlamaTensor::kGate, H, D, true},     {LlamaTensor::kDown, D, H, true},
        {LlamaTensor::kUp, H, D, true},         {LlamaTensor::kFinalNorm, 1, D, false},
    };
    uint64_t floats = 0;
    for (const Array& a : arrays) floats += a.rows_per_layer * a.cols * (a.per_layer ? L : 1);
    const uint64_t freq_floats = 2 * static_cast<uint64_t>(c.max_seq_len) * hs2;
    const uint64_t expected = 28 + 4 * (floats + freq_floats + (shared ? 0 : V * D));
    if (file.size() != expected)
        return Error::make(ErrorCode::kCorrupt,
                           "%s is %llu bytes; a version-0 checkpoint with this header (dim %d, hidden %d, %d layers, %d/%d heads, "
                           "vocab %d%s, seq_len %d) is %llu bytes",
                           checkpoint.c_str(), static_cast<unsigned long long>(file.size()), c.dim, c.hidden_dim, c.n_layers,
                           c.n_heads, c.n_kv_heads, c.vocab_size, shared ? "" : " unshared", c.max_seq_len,
                           static_cast<unsigned long long>(expected));

    LlamaImageBuilder b(c, options);
    ModelImageWriter& w = b.writer();
    w.set_string(keys::kSource, "llama2.c checkpoint " + checkpoint);
    const uint8_t* p = file.data() + 28;
    auto add = [&](LlamaTensor kind, int layer, uint64_t rows, uint64_t cols, const char* what) -> Status {
        SourceTensor s;
        s.source_name = std::string(what) + (layer >= 0 ? "[" + std::to_string(layer) + "]" : "");
        s.spec.dtype = DType::kF32;
        s.spec.shape.n_dims = rows == 1 ? 1 : 2;
        s.spec.shape.dims[0] = static_cast<int64_t>(rows == 1 ? cols : rows);
        if (rows != 1) s.spec.shape.dims[1] = static_cast<int64_t>(cols);
        s.data = p;
        s.size = rows * cols * 4;
        p += s.size;
        return b.add(kind, layer < 0 ? 0 : layer, s);
    };
    const char* names[] = {"token_embedding_table", "rms_att_weight", "wq", "wk", "wv", "wo",
                           "rms_ffn_weight", "w1", "w2", "w3", "rms_final_weight"};
    for (size_t i = 0; i < arrays.size(); i++) {
        const Array& a = arrays[i];
        if (!a.per_layer) {
            SVLA_TRY(add(a.kind, -1, a.rows_per_layer, a.cols, names[i]));
            continue;
        }
        for (int l = 0; l < c.n_layers; l++) SVLA_TRY(add(a.kind, l, a.rows_per_layer, a.cols, names[i]));
    }
    p += freq_floats * 4;  // freq_cis_real / freq_cis_imag: run.c computes RoPE itself
    if (!shared) SVLA_TRY(add(LlamaTensor::kOutput, -1, V, D, "wcls"));

    // The tokenizer, checked against the vocabulary, stored as it is.
    SVLA_ASSIGN_OR_RETURN(MappedFile tok, MappedFile::open(tokenizer));
    auto parsed = Llama2cTokenizer::parse(tok.data(), static_cast<size_t>(tok.size()), c.vocab_size);
    if (!parsed.ok()) return parsed.error().with_context("%s", tokenizer.c_str());
    SVLA_TRY(w.add_blob(keys::kLlama2cTokenizerBlob, tok.data(), tok.size()));
    w.set_string(keys::kTokenizerKind, "llama2c");
    w.set_i32(keys::kBosId, 1);  // run.c's fixed ids (SentencePiece's Llama convention)
    w.set_i32(keys::kEosId, 2);
    w.set_i32(keys::kUnkId, 0);
    return b.write(out);
}

}  // namespace svla::tools
