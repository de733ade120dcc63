// See tools/int8/smooth.h.
#include "tools/int8/smooth.h"

#include <algorithm>
#include <cmath>
#include <map>
#include <string>

#include "runtime/llama_config.h"
#include "tools/int8/int8_convert.h"

namespace svla::tools {

using namespace svla::runtime;

namespace {
constexpr int kInputs = static_cast<int>(ProductInput::kCount);

void observe(void* ctx, int layer, ProductInput which, const float* x, int m, int k) {
    static_cast<quant::ActivationRanges*>(ctx)->observe(layer, static_cast<int>(which), x, m, k);
}

// A matrix [rows][cols] in fp32.
struct Matrix {
    int rows = 0, cols = 0;
    std::vector<float> v;
    float& at(int i, int j) { return v[static_cast<size_t>(i) * cols + j]; }
};

// max_i |M[i][j]| over the given matrices, per column j.
std::vector<float> column_max(std::initializer_list<const Matrix*> ms, int cols) {
    std::vector<float> mx(static_cast<size_t>(cols), 0.0f);
    for (const Matrix* m : ms)
        for (int i = 0; i < m->rows; i++)
            for (int j = 0; j < cols; j++) mx[static_cast<size_t>(j)] = std::max(mx[static_cast<size_t>(j)], std::fabs(m->v[static_cast<size_t>(i) * cols + j]));
    return mx;
}

void scale_columns(Matrix* m, const std::vector<float>& s) {
    for (int i = 0; i < m->rows; i++)
        for (int j = 0; j < m->cols; j++) m->at(i, j) *= s[static_cast<size_t>(j)];
}
void divide_rows(Matrix* m, const std::vector<float>& s) {
    for (int i = 0; i < m->rows; i++)
        for (int j = 0; j < m->cols; j++) m->at(i, j) /= s[static_cast<size_t>(i)];
}
void divide(std::vector<float>* v, const std::vector<float>& s) {
    for (size_t j = 0; j < v->size(); j++) (*v)[j] /= s[j];
}

}  // namespace

Result<quant::ActivationRanges> calibrate(const ModelImage& image, const std::vector<std::vector<int32_t>>& prompts, int steps,
                                          const ParallelFor& parallel) {
    SVLA_ASSIGN_OR_RETURN(const LlamaConfig c, LlamaConfig::from_image(image));
    quant::ActivationRanges ranges(c.n_layers + 1, kInputs);
    size_t longest = 0;
    for (const auto& p : prompts) longest = std::max(longest, p.size());
    DecoderOptions o;
    o.max_context = static_cast<int>(longest) + steps;
    o.max_batch = 64;
    o.parallel = parallel;
    o.observer = {observe, &ranges};
    SVLA_ASSIGN_OR_RETURN(Decoder d, Decoder::create(image, o));
    for (const auto& p : prompts) {
        if (p.empty()) continue;
        SVLA_TRY(d.rewind(0));
        SVLA_ASSIGN_OR_RETURN(float* logits, d.prefill(p.data(), static_cast<int>(p.size())));
        for (int s = 0; s < steps; s++) {
            const int next = static_cast<int>(std::max_element(logits, logits + d.vocab_size()) - logits);
            SVLA_ASSIGN_OR_RETURN(logits, d.decode(next));
        }
    }
    return ranges;
}

Status smooth_image(const ModelImage& src, const quant::ActivationRanges& ranges, float alpha, ModelImageWriter* out) {
    SVLA_ASSIGN_OR_RETURN(const LlamaConfig c, LlamaConfig::from_image(src));
    // Every tensor in fp32.
    std::map<std::string, Matrix> t;
    for (const TensorView& v : src.tensors()) {
        if (!can_dequantize(v.spec)) return Error::make(ErrorCode::kUnsupported, "smooth: cannot read tensor '%.*s'", static_cast<int>(v.name.size()), v.name.data());
        Matrix m;
        m.rows = static_cast<int>(v.rows());
        m.cols = static_cast<int>(v.cols());
        m.v.resize(static_cast<size_t>(m.rows) * m.cols);
        dequantize_rows(v, 0, m.rows, m.v.data());
        t[std::string(v.name)] = std::move(m);
    }
    auto T = [&](LlamaTensor k, int layer) -> Matrix& { return t[llama_tensor_name(k, layer)]; };
    auto need = [&](int layer, ProductInput in) -> Result<const std::vector<float>*> {
        const std::vector<float>* r = ranges.get(layer, static_cast<int>(in));
        if (!r) return Error::make(ErrorCode::kInvalidArgument, "smooth: no calibration data for layer %d input %d", layer, static_cast<int>(in));
        return r;
    };
    const int hd = c.head_dim, group = c.n_heads / c.n_kv_heads;
    for (int l = 0; l < c.n_layers; l++) {
        Matrix &wq = T(LlamaTensor::kWq, l), &wk = T(LlamaTensor::kWk, l), &wv = T(LlamaTensor::kWv, l), &wo = T(LlamaTensor::kWo, l);
        Matrix &gate = T(LlamaTensor::kGate, l), &up = T(LlamaTensor::kUp, l), &down = T(LlamaTensor::kDown, l);
        std::vector<float>& attn_norm = T(LlamaTensor::kAttnNorm, l).v;
        std::vector<float>& ffn_norm = T(LlamaTensor::kFfnNorm, l).v;
        // All factors from the original weights first, then every change.
        SVLA_ASSIGN_OR_RETURN(const std::vector<float>* a_in, need(l, ProductInput::kAttnIn));
        SVLA_ASSIGN_OR_RETURN(const std::vector<float>* a_out, need(l, ProductInput::kAttnOut));
        SVLA_ASSIGN_OR_RETURN(const std::vector<float>* f_in, need(l, ProductInput::kFfnIn));
        SVLA_ASSIGN_OR_RETURN(const std::vector<float>* g_in, need(l, ProductInput::kGated));
        std::vector<float> s_attn(static_cast<size_t>(c.dim)), s_ffn(static_cast<size_t>(c.dim)), s_gated(static_cast<size_t>(c.hidden_dim));
        quant::smoothing_factors(a_in->data(), column_max({&wq, &wk, &wv}, c.dim).data(), c.dim, alpha, s_attn.data());
        quant::smoothing_factors(f_in->data(), column_max({&gate, &up}, c.dim).data(), c.dim, alpha, s_ffn.data());
        quant::smoothing_factors(g_in->data(), column_max({&down}, c.hidden_dim).data(), c.hidden_dim, alpha, s_gated.data());
        // attn_out: one factor per (KV head, d), shared by the query heads of the group.
        const std::vector<float> wo_max = column_max({&wo}, c.q_dim());
        std::vector<float> kv_act(static_cast<size_t>(c.kv_dim()), 0.0f), kv_w(static_cast<size_t>(c.kv_dim()), 0.0f), s_kv(static_cast<size_t>(c.kv_dim()));
        for (int h = 0; h < c.n_heads; h++)
            for (int d = 0; d < hd; d++) {
                const size_t kv = static_cast<size_t>(h / group) * hd + d, q = static_cast<size_t>(h) * hd + d;
                kv_act[kv] = std::max(kv_act[kv], (*a_out)[q]);
                kv_w[kv] = std::max(kv_w[kv], wo_max[q]);
            }
        quant::smoothing_factors(kv_act.data(), kv_w.data(), c.kv_dim(), alpha, s_kv.data());
        std::vector<float> s_out(static_cast<size_t>(c.q_dim()));
        for (int h = 0; h < c.n_heads; h++)
            for (int d = 0; d < hd; d++) s_out[static_cast<size_t>(h) * hd + d] = s_kv[static_cast<size_t>(h / group) * hd + d];

        divide(&attn_norm, s_attn);
        for (Matrix* m : {&wq, &wk, &wv}) scale_columns(m, s_attn);
        divide_rows(&wv, s_kv);
        scale_columns(&wo, s_out);
        divide(&ffn_norm, s_ffn);
        for (Matrix* m : {&gate, &up}) scale_columns(m, s_ffn);
        divide_rows(&up, s_gated);
        scale_columns(&down, s_gated);
    }
    if (!c.tied_embeddings) {
        SVLA_ASSIGN_OR_RETURN(const std::vector<float>* h_in, need(c.n_layers, ProductInput::kHeadIn));
        Matrix& head = T(LlamaTensor::kOutput, 0);
        std::vector<float> s(static_cast<size_t>(c.dim));
        quant::smoothing_factors(h_in->data(), column_max({&head}, c.dim).data(), c.dim, alpha, s.data());
        divide(&T(LlamaTensor::kFinalNorm, 0).v, s);
        scale_columns(&head, s);
    }
    SVLA_TRY(copy_metadata_and_blobs(src, out));
    out->set_f32("quant.smooth_alpha", alpha);
    out->set_u32("quant.smooth_calibration_rows", static_cast<uint32_t>(ranges.rows_seen()));
    for (const TensorView& v : src.tensors()) {
        const std::string name(v.name);
        TensorSpec spec;
        spec.shape = v.spec.shape;
        const Matrix& m = t[name];
        SVLA_TRY(out->add_tensor_copy(name, spec, m.v.data(), m.v.size() * sizeof(float)));
    }
    return {};
}

}  // namespace svla::tools
