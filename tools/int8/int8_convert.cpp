// See tools/int8/int8_convert.h.
#include "tools/int8/int8_convert.h"

#include <cstring>
#include <memory>
#include <vector>

#include "kernels/int8.h"
#include "runtime/llama_config.h"

namespace svla::tools {

using namespace svla::runtime;

TensorSpec int8_packed_spec(int64_t n, int64_t k, int group) {
    TensorSpec s;
    s.dtype = DType::kI8;
    s.scheme = group == 0 ? QuantScheme::kPerRowSymmetric : QuantScheme::kGroupSymmetric;
    s.packing = Packing::kInt8Panel16x4;
    s.group_size = static_cast<uint32_t>(group);
    s.shape.n_dims = 2;
    s.shape.dims[0] = n;
    s.shape.dims[1] = k;
    return s;
}

Status add_int8_tensor_from(ModelImageWriter& w, const std::string& name, int64_t n, int64_t k, int group, PanelMaker make_panel) {
    SVLA_ASSIGN_OR_RETURN(const quant::Int8Shape shape, quant::int8_shape(static_cast<int>(n), static_cast<int>(k), group));
    const size_t qb = quant::panel_q_bytes(shape), sc = quant::panel_scale_count(shape);
    const int panels = kernels::int8_n_pad(shape.n) / kernels::kInt8PanelCols;
    // The data and the scales are written one after the other; each fill makes every panel again
    // and keeps its half (the panels are cheap next to the disk).
    auto data = [=](uint8_t* dst, uint64_t) -> Status {
        std::vector<float> scales(sc);
        for (int p = 0; p < panels; p++) SVLA_TRY(make_panel(p, reinterpret_cast<int8_t*>(dst) + p * qb, scales.data()));
        return {};
    };
    auto aux = [=](uint8_t* dst, uint64_t) -> Status {
        std::vector<int8_t> q(qb);
        for (int p = 0; p < panels; p++) SVLA_TRY(make_panel(p, q.data(), reinterpret_cast<float*>(dst) + p * sc));
        return {};
    };
    return w.add_tensor(name, int8_packed_spec(n, k, group), data, aux);
}

Status add_int8_tensor(ModelImageWriter& w, const std::string& name, const TensorView& source, int group) {
    const int64_t n = source.rows(), k = source.cols();
    SVLA_ASSIGN_OR_RETURN(const quant::Int8Shape shape, quant::int8_shape(static_cast<int>(n), static_cast<int>(k), group));
    const TensorView src = source;
    const bool exact_q8_0 = src.spec.dtype == DType::kQ8_0 && group == 32;
    auto make = [src, shape, exact_q8_0](int p, int8_t* q, float* s) -> Status {
        const int row0 = p * kernels::kInt8PanelCols;
        const int rows = shape.n - row0 < kernels::kInt8PanelCols ? shape.n - row0 : kernels::kInt8PanelCols;
        if (exact_q8_0) {
            const auto* blocks = reinterpret_cast<const quant::BlockQ8_0*>(src.data) + static_cast<size_t>(row0) * (shape.k / 32);
            return quant::pack_q8_0_panel(blocks, rows, shape, row0, q, s);
        }
        std::vector<float> f(static_cast<size_t>(rows) * shape.k);
        dequantize_rows(src, row0, rows, f.data());
        return quant::quantize_panel(f.data(), rows, shape, row0, q, s);
    };
    return add_int8_tensor_from(w, name, n, k, group, make);
}

namespace {

// Copies one metadata entry through the writer's typed setters.
Status copy_meta(const MetaEntry& e, ModelImageWriter* w) {
    std::string key(e.key);
    auto scalar = [&](auto v) {
        std::memcpy(&v, e.payload, sizeof v);
        return v;
    };
    switch (e.type) {
        case MetaType::kI32: w->set_i32(key, scalar(int32_t{})); return {};
        case MetaType::kI64: w->set_i64(key, scalar(int64_t{})); return {};
        case MetaType::kU32: w->set_u32(key, scalar(uint32_t{})); return {};
        case MetaType::kU64: w->set_u64(key, scalar(uint64_t{})); return {};
        case MetaType::kF32: w->set_f32(key, scalar(float{})); return {};
        case MetaType::kF64: w->set_f64(key, scalar(double{})); return {};
        case MetaType::kBool: w->set_bool(key, e.payload[0] != 0); return {};
        case MetaType::kString:
            w->set_string(key, std::string_view(reinterpret_cast<const char*>(e.payload), e.payload_size));
            return {};
        case MetaType::kArray:
            if (e.element_type == MetaType::kI32) {
                std::vector<int32_t> v(e.count);
                for (uint64_t i = 0; i < e.count; i++) v[i] = e.i32_at(i);
                w->set_i32_array(key, v);
                return {};
            }
            if (e.element_type == MetaType::kF32) {
                std::vector<float> v(e.count);
                for (uint64_t i = 0; i < e.count; i++) v[i] = e.f32_at(i);
                w->set_f32_array(key, v);
                return {};
            }
            if (e.element_type == MetaType::kString) {
                std::vector<std::string> v;
                for (std::string_view sv : e.strings()) v.emplace_back(sv);
                w->set_string_array(key, v);
                return {};
            }
            break;
        default: break;
    }
    return Error::make(ErrorCode::kUnsupported, "metadata '%s': cannot copy a %s%s", key.c_str(), meta_type_name(e.type),
                       e.type == MetaType::kArray ? " of that element type" : "");
}

}  // namespace

Status copy_metadata_and_blobs(const ModelImage& src, ModelImageWriter* out) {
    for (const MetaEntry& e : src.metadata()) SVLA_TRY(copy_meta(e, out));
    for (const BlobView& b : src.blobs()) SVLA_TRY(out->add_blob(std::string(b.name), b.data, b.size));
    return {};
}

void set_quant_metadata(ModelImageWriter& w, quant::Scheme scheme) {
    w.set_string(runtime::keys::kQuantScheme, quant::scheme_name(scheme));
    if (const int block = quant::scheme_activation_block(scheme); block != 0) w.set_i32(runtime::keys::kActivationBlock, block);
}

Status requantize_image(const ModelImage& src, int group, ModelImageWriter* out, int activation_block) {
    SVLA_TRY(copy_metadata_and_blobs(src, out));
    SVLA_ASSIGN_OR_RETURN(const quant::Scheme scheme, quant::scheme_for_group(group, activation_block));
    set_quant_metadata(*out, scheme);
    // A source quantised per block, re-quantised per row: its key must not survive the copy.
    if (activation_block == 0 && src.has(runtime::keys::kActivationBlock)) out->set_i32(runtime::keys::kActivationBlock, 0);
    for (const TensorView& t : src.tensors()) {
        const std::string name(t.name);
        // The VQ encoder's tensors ("vq.*", f32 by design: runtime/vq) are copied, not quantised.
        const bool vq_tensor = name.rfind("vq.", 0) == 0;
        if (t.spec.shape.n_dims == 2 && !vq_tensor) {
            if (!can_dequantize(t.spec))
                return Error::make(ErrorCode::kUnsupported, "tensor '%s' (%s) cannot be read to quantise it", name.c_str(), dtype_name(t.spec.dtype));
            SVLA_TRY(add_int8_tensor(*out, name, t, group));
            continue;
        }
        const TensorView v = t;
        auto data = [v](uint8_t* dst, uint64_t n) -> Status {
            std::memcpy(dst, v.data, n);
            return {};
        };
        ModelImageWriter::Fill aux;
        if (v.aux_size)
            aux = [v](uint8_t* dst, uint64_t n) -> Status {
                std::memcpy(dst, v.aux, n);
                return {};
            };
        SVLA_TRY(out->add_tensor(name, t.spec, data, aux));
    }
    return {};
}

}  // namespace svla::tools
