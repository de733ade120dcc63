// svla runtime — the Llama-architecture decoder as a model image describes it: the metadata keys,
// the tensor names, and the configuration read back from them.
//
// Every converter (llama2.c, GGUF, Hugging Face) writes the same keys and the same tensor names, so
// the decoder has one way to find its weights. Tensor names are Hugging Face's Llama names (Emu3
// uses them too); shapes are [out][in]. docs/model-image.md lists the keys with their types.
#pragma once

#include <cstdint>
#include <string>

#include "kernels/kernels.h"
#include "runtime/model_image.h"

namespace svla::runtime {

// Metadata keys (type in brackets).
namespace keys {
inline constexpr char kArchitecture[] = "general.architecture";  // [string] "llama"
inline constexpr char kName[] = "general.name";                  // [string] a human name, optional
inline constexpr char kSource[] = "general.source";              // [string] what the image was made from
inline constexpr char kConverter[] = "general.converter";        // [string] tool and version that wrote it

inline constexpr char kDim[] = "arch.dim";                          // [u32] residual stream width
inline constexpr char kHiddenDim[] = "arch.hidden_dim";             // [u32] SwiGLU inner width
inline constexpr char kLayers[] = "arch.n_layers";                  // [u32]
inline constexpr char kHeads[] = "arch.n_heads";                    // [u32] query heads
inline constexpr char kKvHeads[] = "arch.n_kv_heads";               // [u32] key/value heads (GQA)
inline constexpr char kHeadDim[] = "arch.head_dim";                 // [u32]
inline constexpr char kVocabSize[] = "arch.vocab_size";             // [u32] rows of the embedding and the head
inline constexpr char kMaxSeqLen[] = "arch.max_seq_len";            // [u32] positions the model was trained for
inline constexpr char kTiedEmbeddings[] = "arch.tied_embeddings";   // [bool] head = embedding table

inline constexpr char kRopeLayout[] = "rope.layout";  // [string] "half_split" | "interleaved"
inline constexpr char kRopeTheta[] = "rope.theta";    // [f32] base of the rotary frequencies
// Optional (absent: no scaling, and the RoPE's max_position_embeddings is arch.max_seq_len):
inline constexpr char kRopeScaling[] = "rope.scaling";                 // [string] "none" | "linear" | "dynamic"
inline constexpr char kRopeScalingFactor[] = "rope.scaling_factor";    // [f32] rope_scaling.factor (> 1 when scaled)
inline constexpr char kRopeMaxPositions[] = "rope.max_position_embeddings";  // [u32] what the RoPE sees as
                                                                       // config.max_position_embeddings at inference
inline constexpr char kNormEps[] = "norm.eps";        // [f32] RMSNorm epsilon

inline constexpr char kBosId[] = "vocab.bos_id";  // [i32] beginning of sequence
inline constexpr char kEosId[] = "vocab.eos_id";  // [i32] end of sequence
inline constexpr char kUnkId[] = "vocab.unk_id";  // [i32] optional
inline constexpr char kPadId[] = "vocab.pad_id";  // [i32] optional

inline constexpr char kQuantScheme[] = "quant.scheme";  // [string] svla-convert --quant's name (informative)
// [i32] int8 activations: 0 (or absent) one scale per row, 32 one per block of 32 inputs (--quant …-a32)
inline constexpr char kActivationBlock[] = "quant.activation_block";

inline constexpr char kTokenizerKind[] = "tokenizer.kind";  // [string] "llama2c" (blob tokenizer.llama2c)
inline constexpr char kLlama2cTokenizerBlob[] = "tokenizer.llama2c";  // blob name: a llama2.c tokenizer.bin
}  // namespace keys

inline constexpr char kRopeHalfSplit[] = "half_split";
inline constexpr char kRopeInterleaved[] = "interleaved";

// config.json's rope_scaling, as Emu3's modeling code (modeling_emu3.py) applies it:
//   kLinear   Emu3LinearScalingRotaryEmbedding: positions divided by the factor, t / factor.
//   kDynamic  Emu3DynamicNTKScalingRotaryEmbedding: once the sequence length S seen by the module
//             exceeds max_position_embeddings (mpe), the base becomes
//             θ · (factor · S / mpe − (factor − 1))^(d / (d − 2)) for the whole table. The table is
//             rebuilt only when S grows past the longest length seen so far, so a later, shorter
//             sequence keeps the last base; keys already in the KV cache keep their rotation.
enum class RopeScaling : uint8_t { kNone = 0, kLinear = 1, kDynamic = 2 };
const char* rope_scaling_name(RopeScaling s);

// Tensor names.
enum class LlamaTensor {
    kEmbedding,      // model.embed_tokens.weight          [vocab][dim]
    kAttnNorm,       // model.layers.N.input_layernorm.weight          [dim]
    kWq,             // model.layers.N.self_attn.q_proj.weight         [n_heads·head_dim][dim]
    kWk,             // model.layers.N.self_attn.k_proj.weight         [n_kv_heads·head_dim][dim]
    kWv,             // model.layers.N.self_attn.v_proj.weight         [n_kv_heads·head_dim][dim]
    kWo,             // model.layers.N.self_attn.o_proj.weight         [dim][n_heads·head_dim]
    kFfnNorm,        // model.layers.N.post_attention_layernorm.weight [dim]
    kGate,           // model.layers.N.mlp.gate_proj.weight            [hidden][dim]   (llama2.c w1)
    kUp,             // model.layers.N.mlp.up_proj.weight              [hidden][dim]   (llama2.c w3)
    kDown,           // model.layers.N.mlp.down_proj.weight            [dim][hidden]   (llama2.c w2)
    kFinalNorm,      // model.norm.weight                  [dim]
    kOutput,         // lm_head.weight                     [vocab][dim]; absent when tied
};
std::string llama_tensor_name(LlamaTensor t, int layer = 0);

// Sanity limits on configurations (what a model image may claim before the decoder sizes memory from it).
inline constexpr int kMaxModelDim = 1 << 16;
inline constexpr int kMaxLayers = 1024;
inline constexpr int kMaxHeads = 1024;
inline constexpr int kMaxVocab = 1 << 24;
inline constexpr int kMaxSeqLen = 1 << 22;

struct LlamaConfig {
    int dim = 0, hidden_dim = 0, n_layers = 0, n_heads = 0, n_kv_heads = 0, head_dim = 0, vocab_size = 0, max_seq_len = 0;
    float norm_eps = 1e-5f;
    float rope_theta = 10000.0f;
    kernels::RopeLayout rope_layout = kernels::RopeLayout::kHalfSplit;
    RopeScaling rope_scaling = RopeScaling::kNone;
    float rope_scaling_factor = 1.0f;
    int rope_max_positions = 0;  // the RoPE's max_position_embeddings; 0: max_seq_len
    bool tied_embeddings = false;

    int rope_max_position_embeddings() const { return rope_max_positions > 0 ? rope_max_positions : max_seq_len; }

    int q_dim() const { return n_heads * head_dim; }
    int kv_dim() const { return n_kv_heads * head_dim; }

    // Every field within limits and consistent (head_dim even, n_heads a multiple of n_kv_heads, …).
    Status validate() const;
    static Result<LlamaConfig> from_image(const ModelImage& image);
    // The arch.*, rope.* and norm.* keys (and general.architecture).
    void write_to(ModelImageWriter& w) const;
    // The shape a tensor must have.
    TensorShape shape_of(LlamaTensor t) const;
};

const char* rope_layout_name(kernels::RopeLayout layout);

}  // namespace svla::runtime
