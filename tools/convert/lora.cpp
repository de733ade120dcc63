// PEFT LoRA adapters merged at conversion (see lora.h).
#include "tools/convert/lora.h"

#include <cmath>
#include <memory>

#include "kernels/int8.h"
#include "quant/int8.h"
#include "tools/cli/files.h"
#include "tools/int8/int8_convert.h"

namespace svla::tools {

using namespace svla::runtime;
using nlohmann::json;

namespace {

constexpr char kPeftPrefix[] = "base_model.model.";
constexpr char kLoraA[] = ".lora_A.weight";
constexpr char kLoraB[] = ".lora_B.weight";

bool ends_with(const std::string& s, const std::string& suffix) {
    return s.size() >= suffix.size() && s.compare(s.size() - suffix.size(), suffix.size(), suffix) == 0;
}

// A flag that must be absent, null, false (or the given "off" value) for svla to merge.
Status refuse_if_set(const json& j, const char* key, const char* why) {
    const auto it = j.find(key);
    if (it == j.end() || it->is_null()) return {};
    const bool set = it->is_boolean() ? it->get<bool>()
                     : it->is_object() || it->is_array() ? !it->empty()
                     : true;
    if (set) return Error::make(ErrorCode::kUnsupported, "adapter_config.json: %s is set; %s", key, why);
    return {};
}

Result<TensorView> view_of(const SafeTensor& t) {
    SVLA_ASSIGN_OR_RETURN(TensorSpec spec, spec_of(t));
    if (spec.shape.n_dims != 2 || !can_dequantize(spec))
        return Error::make(ErrorCode::kUnsupported, "%s: a %zu-D %s tensor is not a matrix svla can read", t.name.c_str(), t.shape.size(),
                           st_dtype_name(t.dtype));
    TensorView v;
    v.spec = spec;
    v.data = t.data;
    v.size = t.size;
    return v;
}

}  // namespace

double LoraConfig::scale() const { return rslora ? alpha / std::sqrt(static_cast<double>(r)) : alpha / r; }

Result<LoraConfig> parse_lora_config(const json& j) {
    if (!j.is_object()) return Error(ErrorCode::kCorrupt, "adapter_config.json is not a JSON object");
    LoraConfig c;
    const auto type = j.find("peft_type");
    if (type != j.end() && !(type->is_string() && type->get<std::string>() == "LORA"))
        return Error(ErrorCode::kUnsupported, "adapter_config.json: peft_type is not LORA");
    const auto r = j.find("r");
    if (r == j.end() || !r->is_number_integer() || r->get<int64_t>() < 1 || r->get<int64_t>() > 65536)
        return Error(ErrorCode::kCorrupt, "adapter_config.json: r is not an integer in 1..65536");
    c.r = static_cast<int>(r->get<int64_t>());
    const auto alpha = j.find("lora_alpha");
    if (alpha == j.end() || !alpha->is_number() || !std::isfinite(alpha->get<double>()))
        return Error(ErrorCode::kCorrupt, "adapter_config.json: lora_alpha is not a number");
    c.alpha = alpha->get<double>();
    if (const auto rs = j.find("use_rslora"); rs != j.end() && !rs->is_null()) {
        if (!rs->is_boolean()) return Error(ErrorCode::kCorrupt, "adapter_config.json: use_rslora is not a boolean");
        c.rslora = rs->get<bool>();
    }
    SVLA_TRY(refuse_if_set(j, "use_dora", "DoRA's magnitude vector is not a plain W + s·B·A merge"));
    SVLA_TRY(refuse_if_set(j, "fan_in_fan_out", "that is GPT-2's Conv1D layout; Llama/Emu3 projections are nn.Linear"));
    SVLA_TRY(refuse_if_set(j, "modules_to_save", "whole modules saved beside the adapter are not merged by svla"));
    SVLA_TRY(refuse_if_set(j, "rank_pattern", "per-module ranks are not supported"));
    SVLA_TRY(refuse_if_set(j, "alpha_pattern", "per-module alphas are not supported"));
    if (const auto b = j.find("bias"); b != j.end() && !b->is_null() && !(b->is_string() && b->get<std::string>() == "none"))
        return Error(ErrorCode::kUnsupported, "adapter_config.json: bias is not \"none\"; Llama/Emu3 projections have no biases");
    const auto t = j.find("target_modules");
    if (t == j.end() || !t->is_array() || t->empty())
        return Error(ErrorCode::kUnsupported,
                     "adapter_config.json: target_modules must be a list of module names (a regex string or \"all-linear\" is "
                     "not supported)");
    for (const json& m : *t) {
        if (!m.is_string() || m.get<std::string>().empty())
            return Error(ErrorCode::kCorrupt, "adapter_config.json: target_modules holds something that is not a name");
        c.target_modules.push_back(m.get<std::string>());
    }
    return c;
}

Result<LoraAdapter> LoraAdapter::open(const std::string& dir) {
    SVLA_ASSIGN_OR_RETURN(std::string text, cli::read_file(dir + "/adapter_config.json"));
    json j = json::parse(text, nullptr, false);
    if (j.is_discarded()) return Error::make(ErrorCode::kCorrupt, "%s/adapter_config.json is not valid JSON", dir.c_str());
    auto config = parse_lora_config(j);
    if (!config.ok()) return config.error().with_context("%s", dir.c_str());
    auto file = SafetensorsFile::open(dir + "/adapter_model.safetensors");
    if (!file.ok()) return file.error().with_context("%s", dir.c_str());
    return from(*config, std::make_unique<SafetensorsFile>(std::move(*file)), dir);
}

Result<LoraAdapter> LoraAdapter::from(const LoraConfig& config, std::unique_ptr<SafetensorsFile> tensors, const std::string& where) {
    LoraAdapter a;
    a.config_ = config;
    a.dir_ = where;
    a.file_ = std::move(tensors);
    for (const SafeTensor& t : a.file_->tensors()) {
        const bool is_a = ends_with(t.name, kLoraA), is_b = ends_with(t.name, kLoraB);
        if (t.name.rfind(kPeftPrefix, 0) != 0 || (!is_a && !is_b))
            return Error::make(ErrorCode::kUnsupported, "%s: tensor '%s' is not a PEFT LoRA weight (base_model.model.….lora_A/B.weight)",
                               where.c_str(), t.name.c_str());
        const std::string module = t.name.substr(sizeof kPeftPrefix - 1, t.name.size() - (sizeof kPeftPrefix - 1) - (sizeof kLoraA - 1));
        const std::string leaf = module.substr(module.rfind('.') + 1);
        bool targeted = false;
        for (const std::string& m : config.target_modules) targeted = targeted || m == leaf;
        if (!targeted)
            return Error::make(ErrorCode::kCorrupt, "%s: '%s' is not one of the adapter's target_modules", where.c_str(), t.name.c_str());
        LoraPair& p = a.pairs_[module + ".weight"];
        (is_a ? p.a : p.b) = &t;
    }
    for (const auto& [name, p] : a.pairs_) {
        if (!p.a || !p.b)
            return Error::make(ErrorCode::kCorrupt, "%s: %s has lora_%s but not lora_%s", where.c_str(), name.c_str(), p.a ? "A" : "B",
                               p.a ? "B" : "A");
        if (p.a->shape.size() != 2 || p.b->shape.size() != 2 || p.a->shape[0] != config.r || p.b->shape[1] != config.r)
            return Error::make(ErrorCode::kCorrupt, "%s: %s: lora_A must be [r, in] and lora_B [out, r] with r = %d", where.c_str(),
                               name.c_str(), config.r);
    }
    if (a.pairs_.empty()) return Error::make(ErrorCode::kCorrupt, "%s: the adapter holds no LoRA weights", where.c_str());
    return a;
}

const LoraPair* LoraAdapter::find(const std::string& base_name) const {
    const auto it = pairs_.find(base_name);
    return it == pairs_.end() ? nullptr : &it->second;
}

Status LoraAdapter::check_against(const HfCheckpoint& ckpt) const {
    for (const auto& [name, p] : pairs_) {
        const SafeTensor* base = ckpt.find(name);
        if (!base) return Error::make(ErrorCode::kCorrupt, "%s: the adapter modifies %s, which %s does not have", dir_.c_str(), name.c_str(), ckpt.dir().c_str());
        if (base->shape.size() != 2 || base->shape[0] != p.b->shape[0] || base->shape[1] != p.a->shape[1])
            return Error::make(ErrorCode::kCorrupt, "%s: B·A of %s is [%lld, %lld]; the base weight is not", dir_.c_str(), name.c_str(),
                               static_cast<long long>(p.b->shape[0]), static_cast<long long>(p.a->shape[1]));
    }
    return {};
}

namespace {

// One matrix's merge, its A in fp32 once (it is read for every block of rows).
struct Merge {
    TensorView w, b;
    std::vector<float> a;  // [r][in]
    int64_t r = 0, in = 0;
    double scale = 0;

    static Result<std::shared_ptr<const Merge>> make(const SafeTensor& base, const LoraPair& pair, double scale) {
        auto m = std::make_shared<Merge>();
        SVLA_ASSIGN_OR_RETURN(m->w, view_of(base));
        SVLA_ASSIGN_OR_RETURN(TensorView a, view_of(*pair.a));
        SVLA_ASSIGN_OR_RETURN(m->b, view_of(*pair.b));
        m->r = a.rows();
        m->in = m->w.cols();
        if (a.cols() != m->in || m->b.rows() != m->w.rows() || m->b.cols() != m->r)
            return Error::make(ErrorCode::kCorrupt, "%s: B·A does not have the base weight's shape", base.name.c_str());
        m->a.resize(static_cast<size_t>(m->r * m->in));
        dequantize_rows(a, 0, m->r, m->a.data());
        m->scale = scale;
        return std::shared_ptr<const Merge>(std::move(m));
    }

    // Rows [row0, row0 + rows) of W + s·B·A; the products summed in double, rounded once.
    void rows(int64_t row0, int64_t rows, float* out) const {
        std::vector<float> bf(static_cast<size_t>(rows * r));
        dequantize_rows(b, row0, rows, bf.data());
        dequantize_rows(w, row0, rows, out);
        std::vector<double> delta(static_cast<size_t>(in));
        for (int64_t o = 0; o < rows; o++) {
            std::fill(delta.begin(), delta.end(), 0.0);
            for (int64_t k = 0; k < r; k++) {
                const double bk = bf[static_cast<size_t>(o * r + k)];
                const float* ak = a.data() + k * in;
                for (int64_t i = 0; i < in; i++) delta[i] += bk * ak[i];
            }
            float* row = out + o * in;
            for (int64_t i = 0; i < in; i++) row[i] = static_cast<float>(row[i] + scale * delta[i]);
        }
    }
};

}  // namespace

Status add_merged_tensor(ModelImageWriter& w, const std::string& name, const SafeTensor& base, const LoraPair& pair, double scale,
                         int int8_group) {
    SVLA_ASSIGN_OR_RETURN(std::shared_ptr<const Merge> merge, Merge::make(base, pair, scale));
    const int64_t n = merge->w.rows(), k = merge->in;
    if (int8_group >= 0) {
        SVLA_ASSIGN_OR_RETURN(const quant::Int8Shape shape, quant::int8_shape(static_cast<int>(n), static_cast<int>(k), int8_group));
        return add_int8_tensor_from(w, name, n, k, int8_group, [merge, shape](int panel, int8_t* q, float* s) -> Status {
            const int row0 = panel * kernels::kInt8PanelCols;
            const int rows = shape.n - row0 < kernels::kInt8PanelCols ? shape.n - row0 : kernels::kInt8PanelCols;
            std::vector<float> f(static_cast<size_t>(rows) * shape.k);
            merge->rows(row0, rows, f.data());
            return quant::quantize_panel(f.data(), rows, shape, row0, q, s);
        });
    }
    TensorSpec spec;
    spec.dtype = DType::kF32;
    spec.shape.n_dims = 2;
    spec.shape.dims[0] = n;
    spec.shape.dims[1] = k;
    return w.add_tensor(name, spec, [merge, n, k](uint8_t* dst, uint64_t) -> Status {
        constexpr int64_t kBlock = 64;  // rows per block: the double accumulators stay one row long
        float* out = reinterpret_cast<float*>(dst);
        for (int64_t r0 = 0; r0 < n; r0 += kBlock) merge->rows(r0, std::min(kBlock, n - r0), out + r0 * k);
        return {};
    });
}

}  // namespace svla::tools
