#include "tools/convert/llama_image.h"

#include "tools/int8/int8_convert.h"

#include <cstring>
#include <memory>

namespace svla::tools {

using namespace svla::runtime;

std::string shape_string(const TensorShape& s) {
    std::string out = "[";
    for (int i = 0; i < s.n_dims; i++) out += (i ? ", " : "") + std::to_string(s.dims[i]);
    return out + "]";
}

LlamaImageBuilder::LlamaImageBuilder(const LlamaConfig& config, const ConvertOptions& options)
    : config_(config), options_(options) {
    config_.write_to(writer_);
    writer_.set_string(keys::kConverter, "svla-convert 1");
    if (options_.int8_group >= 0)
        set_quant_metadata(writer_, *quant::scheme_for_group(options_.int8_group, options_.int8_activation_block));
}

namespace {
bool is_norm(LlamaTensor k) {
    return k == LlamaTensor::kAttnNorm || k == LlamaTensor::kFfnNorm || k == LlamaTensor::kFinalNorm;
}

// Widens any dequantisable source to f32 while the image is written.
ModelImageWriter::Fill widen(const SourceTensor& src) {
    TensorView view;
    view.spec = src.spec;
    view.data = src.data;
    view.size = src.size;
    return [view](uint8_t* dst, uint64_t) -> Status {
        dequantize_rows(view, 0, view.rows(), reinterpret_cast<float*>(dst));
        return {};
    };
}
}  // namespace

Status LlamaImageBuilder::add(LlamaTensor kind, int layer, const SourceTensor& src) {
    const std::string name = llama_tensor_name(kind, layer);
    const TensorShape want = config_.shape_of(kind);
    bool same = src.spec.shape.n_dims == want.n_dims;
    for (int d = 0; same && d < want.n_dims; d++) same = src.spec.shape.dims[d] == want.dims[d];
    if (!same)
        return Error::make(ErrorCode::kCorrupt, "%s has shape %s; the configuration needs %s for %s", src.source_name.c_str(),
                           shape_string(src.spec.shape).c_str(), shape_string(want).c_str(), name.c_str());
    if (src.size != tensor_data_size(src.spec))
        return Error::make(ErrorCode::kCorrupt, "%s: %llu bytes for %s %s", src.source_name.c_str(),
                           static_cast<unsigned long long>(src.size), dtype_name(src.spec.dtype), shape_string(src.spec.shape).c_str());
    const DType t = src.spec.dtype;
    const bool keepable = t == DType::kF32 || t == DType::kF16 || t == DType::kBF16 || t == DType::kQ8_0;
    if (!keepable || src.spec.scheme != QuantScheme::kNone)
        return Error::make(ErrorCode::kUnsupported, "%s is %s; svla-convert keeps f32, f16, bf16 and q8_0 weights",
                           src.source_name.c_str(), dtype_name(t));
    if (is_norm(kind) && t == DType::kQ8_0)
        return Error::make(ErrorCode::kUnsupported, "%s: a q8_0 norm weight cannot be represented", src.source_name.c_str());
    if (options_.int8_group >= 0 && !is_norm(kind)) {  // --quant int8…
        TensorView view;
        view.spec = src.spec;
        view.data = src.data;
        view.size = src.size;
        return add_int8_tensor(writer_, name, view, options_.int8_group);
    }
    TensorSpec out = src.spec;
    if (is_norm(kind) || options_.weights_to_f32) out.dtype = DType::kF32;
    if (out.dtype == t) {
        const uint8_t* p = src.data;
        return writer_.add_tensor(name, out, [p](uint8_t* dst, uint64_t n) -> Status {
            std::memcpy(dst, p, n);
            return {};
        });
    }
    return writer_.add_tensor(name, out, widen(src));
}

Status LlamaImageBuilder::write(const std::string& path) {
    std::vector<std::pair<LlamaTensor, int>> needed = {{LlamaTensor::kEmbedding, 0}, {LlamaTensor::kFinalNorm, 0}};
    if (!config_.tied_embeddings) needed.push_back({LlamaTensor::kOutput, 0});
    for (int l = 0; l < config_.n_layers; l++)
        for (LlamaTensor k : {LlamaTensor::kAttnNorm, LlamaTensor::kWq, LlamaTensor::kWk, LlamaTensor::kWv, LlamaTensor::kWo,
                              LlamaTensor::kFfnNorm, LlamaTensor::kGate, LlamaTensor::kUp, LlamaTensor::kDown})
            needed.push_back({k, l});
    for (const auto& [kind, layer] : needed)
        if (!writer_.has_tensor(llama_tensor_name(kind, layer)))
            return Error::make(ErrorCode::kCorrupt, "the checkpoint has no tensor for %s", llama_tensor_name(kind, layer).c_str());
    return writer_.write(path);
}

}  // namespace svla::tools
