// See tools/synthetic/synthetic.h.
#include "tools/synthetic/synthetic.h"

#include <cmath>
#include <vector>

#include "kernels/int8.h"
#include "tools/int8/int8_convert.h"

namespace svla::tools {

using namespace svla::runtime;

const char* synthetic_preset_names() { return "emu3-8b, tiny"; }

Result<LlamaConfig> synthetic_preset(std::string_view name) {
    LlamaConfig c;
    if (name == "emu3-8b") {
        // docs/model-formats.md §1.1 (Emu3Config defaults = Emu3-8B).
        c.dim = 4096;
        c.hidden_dim = 14336;
        c.n_layers = 32;
        c.n_heads = 32;
        c.n_kv_heads = 8;
        c.head_dim = 128;
        c.vocab_size = 184622;
        c.max_seq_len = 9216;
        c.norm_eps = 1e-5f;
        c.rope_theta = 1e6f;
        c.rope_layout = kernels::RopeLayout::kHalfSplit;
        c.tied_embeddings = false;
    } else if (name == "tiny") {
        c.dim = 64;
        c.hidden_dim = 172;
        c.n_layers = 2;
        c.n_heads = 8;
        c.n_kv_heads = 4;
        c.head_dim = 8;
        c.vocab_size = 300;
        c.max_seq_len = 256;
        c.norm_eps = 1e-5f;
        c.rope_theta = 10000.0f;
        c.rope_layout = kernels::RopeLayout::kHalfSplit;
        c.tied_embeddings = false;
    } else {
        return Error::make(ErrorCode::kNotFound, "no synthetic preset '%.*s' (%s)", static_cast<int>(name.size()), name.data(),
                           synthetic_preset_names());
    }
    SVLA_TRY(c.validate());
    return c;
}

namespace {

// splitmix64: a counter-based generator, so each panel's values depend only on (seed, tensor, panel).
uint64_t mix(uint64_t x) {
    x += 0x9E3779B97F4A7C15ull;
    x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ull;
    x = (x ^ (x >> 27)) * 0x94D049BB133111EBull;
    return x ^ (x >> 31);
}

constexpr float kWeightStd = 0.02f;
// Uniform integers in [-127, 127] have standard deviation sqrt((255² − 1) / 12) ≈ 73.6.
constexpr float kInt8Std = 73.6115f;

// One panel of random int8 weights: rows < n real channels, the rest padding (zero).
Status random_int8_panel(uint64_t key, const quant::Int8Shape& shape, int panel, int8_t* q, float* s) {
    const size_t qb = quant::panel_q_bytes(shape), sc = quant::panel_scale_count(shape);
    const int row0 = panel * kernels::kInt8PanelCols;
    const int rows = shape.n - row0 < kernels::kInt8PanelCols ? shape.n - row0 : kernels::kInt8PanelCols;
    uint64_t state = mix(key ^ mix(static_cast<uint64_t>(panel)));
    for (size_t i = 0; i < qb; i += 8) {
        uint64_t r = mix(state + i);
        for (int b = 0; b < 8; b++, r >>= 8) q[i + b] = static_cast<int8_t>(static_cast<int>((r & 0xFF) % 255) - 127);
    }
    // Zero what lies past the real matrix (k ≥ shape.k, channels ≥ rows): the packing's padding.
    for (int c = 0; c < kernels::kInt8PanelCols; c++)
        for (int k = 0; k < shape.k_pad; k++)
            if (c >= rows || k >= shape.k) q[static_cast<size_t>(k / 4) * 64 + c * 4 + k % 4] = 0;
    for (size_t i = 0; i < sc; i++) {
        const int c = static_cast<int>(i % kernels::kInt8PanelCols);
        s[i] = c < rows ? kWeightStd / kInt8Std : 0.0f;
    }
    return {};
}

Status add_matrix(ModelImageWriter& w, const SyntheticModel& m, const std::string& name, const TensorShape& shape, uint64_t index) {
    const uint64_t key = mix(m.seed) ^ mix(index * 0x100000001B3ull);
    const int64_t n = shape.dims[0], k = shape.dims[1];
    if (m.scheme == quant::Scheme::kF32) {
        TensorSpec spec;
        spec.shape = shape;
        return w.add_tensor(name, spec, [=](uint8_t* dst, uint64_t) -> Status {
            float* f = reinterpret_cast<float*>(dst);
            for (int64_t i = 0; i < n * k; i++) {
                // Irwin–Hall: a sum of 4 uniforms is close enough to normal for a random model.
                const uint64_t r = mix(key + static_cast<uint64_t>(i));
                float u = 0;
                for (int b = 0; b < 4; b++) u += static_cast<float>((r >> (16 * b)) & 0xFFFF) / 65535.0f;
                f[i] = (u - 2.0f) * (kWeightStd / 0.57735f);
            }
            return {};
        });
    }
    const int group = quant::scheme_group(m.scheme);
    SVLA_ASSIGN_OR_RETURN(const quant::Int8Shape s, quant::int8_shape(static_cast<int>(n), static_cast<int>(k), group));
    return add_int8_tensor_from(w, name, n, k, group,
                                [key, s](int panel, int8_t* q, float* sc) { return random_int8_panel(key, s, panel, q, sc); });
}

Status add_ones(ModelImageWriter& w, const std::string& name, int n) {
    std::vector<float> ones(static_cast<size_t>(n), 1.0f);
    return w.add_f32(name, {n}, ones.data());
}

}  // namespace

Status write_synthetic(const SyntheticModel& m, const std::string& path) {
    SVLA_TRY(m.config.validate());
    ModelImageWriter w;
    m.config.write_to(w);
    w.set_string(keys::kConverter, "svla-convert 1");
    w.set_string(keys::kName, "synthetic " + m.preset);
    w.set_string(keys::kSource, "svla-convert --synthetic " + m.preset + " --seed " + std::to_string(m.seed) + " (random weights)");
    set_quant_metadata(w, m.scheme);
    if (m.extend) SVLA_TRY(m.extend(w));
    const LlamaConfig& c = m.config;
    uint64_t index = 0;
    SVLA_TRY(add_matrix(w, m, llama_tensor_name(LlamaTensor::kEmbedding), c.shape_of(LlamaTensor::kEmbedding), index++));
    for (int l = 0; l < c.n_layers; l++) {
        SVLA_TRY(add_ones(w, llama_tensor_name(LlamaTensor::kAttnNorm, l), c.dim));
        for (LlamaTensor t : {LlamaTensor::kWq, LlamaTensor::kWk, LlamaTensor::kWv, LlamaTensor::kWo})
            SVLA_TRY(add_matrix(w, m, llama_tensor_name(t, l), c.shape_of(t), index++));
        SVLA_TRY(add_ones(w, llama_tensor_name(LlamaTensor::kFfnNorm, l), c.dim));
        for (LlamaTensor t : {LlamaTensor::kGate, LlamaTensor::kUp, LlamaTensor::kDown})
            SVLA_TRY(add_matrix(w, m, llama_tensor_name(t, l), c.shape_of(t), index++));
    }
    SVLA_TRY(add_ones(w, llama_tensor_name(LlamaTensor::kFinalNorm), c.dim));
    if (!c.tied_embeddings) SVLA_TRY(add_matrix(w, m, llama_tensor_name(LlamaTensor::kOutput), c.shape_of(LlamaTensor::kOutput), index++));
    return w.write(path);
}

}  // namespace svla::tools
