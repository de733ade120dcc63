// Binding the Emu3 VQ encoder's weights by name (see vq_weights.h).
#include "runtime/vq/vq_weights.h"

#include <cstdio>

#include "runtime/model_image.h"
#include "runtime/vq/vq_weight_walker.h"

namespace svla::runtime::vq {

Result<const float*> ModelImageTensors::f32(const std::string& name, std::initializer_list<int64_t> shape) const {
    const std::string full = prefix_ + name;
    SVLA_ASSIGN_OR_RETURN(const TensorView* t, image_.tensor(full));
    if (t->spec.dtype != DType::kF32)
        return Error::make(ErrorCode::kUnsupported, "model image: tensor '%s' is %s, the VQ encoder reads f32", full.c_str(),
                           dtype_name(t->spec.dtype));
    bool same = t->spec.shape.n_dims == static_cast<int>(shape.size());
    int i = 0;
    for (int64_t d : shape) same = same && t->spec.shape.dims[i++] == d;
    if (!same) {
        char want[96] = "", have[96] = "";
        int n = 0;
        for (int64_t d : shape) n += std::snprintf(want + n, sizeof want - n, n ? ",%lld" : "%lld", static_cast<long long>(d));
        n = 0;
        for (int k = 0; k < t->spec.shape.n_dims; k++)
            n += std::snprintf(have + n, sizeof have - n, k ? ",%lld" : "%lld", static_cast<long long>(t->spec.shape.dims[k]));
        return Error::make(ErrorCode::kInvalidArgument, "model image: tensor '%s' has shape [%s], the VQ config needs [%s]",
                           full.c_str(), have, want);
    }
    return t->f32();
}

namespace {

// The encoder's walk (the layers it shares with the decoder are WeightWalker's).
struct Walker : WeightWalker {
    VqEncoderWeights* w;

    Walker(const VqConfig& config, VqEncoderWeights* weights) : WeightWalker(config), w(weights) {}

    void res_block(const std::string& name, ResBlockWeights* b, int c_in, int c_out) {
        group_norm(name + ".norm1", &b->norm1, c_in);
        conv(name + ".conv1", &b->conv1, c_out, c_in, 1, 3, 3, false);
        group_norm(name + ".norm2", &b->norm2, c_out);
        conv(name + ".conv2", &b->conv2, c_out, c_out, 1, 3, 3, false);
        if (c_in != c_out) conv1x1(name + ".nin_shortcut", &b->nin_shortcut, c_out, c_in);
    }
    void attn_block(const std::string& name, AttnBlockWeights* a, int ch) {
        group_norm(name + ".norm", &a->norm, ch);
        attn_convs(name, a, ch);
    }

    void walk() {
        conv("encoder.conv_in", &w->conv_in, c.ch, c.in_channels, 1, 3, 3, false);
        for (int l = 0; l < c.n_levels; l++) {
            const std::string level = "encoder.down." + std::to_string(l);
            int block_in = c.level_in_channels(l);
            const int block_out = c.level_channels(l);
            for (int b = 0; b < c.num_res_blocks; b++) {
                res_block(level + ".block." + std::to_string(b), &w->level[l].block[b], block_in, block_out);
                block_in = block_out;
                if (c.has_attention(l)) attn_block(level + ".attn." + std::to_string(b), &w->level[l].attn[b], block_out);
            }
            if (l != c.n_levels - 1)
                conv(level + ".downsample.conv", &w->level[l].downsample, block_out, block_out, 1, 3, 3, false);
        }
        const int top = c.top_channels();
        res_block("encoder.mid.block_1", &w->mid_block_1, top, top);
        attn_block("encoder.mid.attn_1", &w->mid_attn_1, top);
        res_block("encoder.mid.block_2", &w->mid_block_2, top, top);
        group_norm("encoder.norm_out", &w->norm_out, top);
        conv("encoder.conv_out", &w->conv_out, c.z_channels, top, 1, 3, 3, false);
        for (int i = 0; i < c.temporal_convs(); i++)
            conv("encoder.time_conv." + std::to_string(i) + ".conv.conv", &w->time_conv[i], c.z_channels, c.z_channels, 4,
                 3, 3, true);
        for (int i = 0; i < c.num_res_blocks; i++)
            temporal_res_block("encoder.time_res_stack." + std::to_string(i), &w->time_res[i]);
        conv("quant_conv.conv", &w->quant_conv, c.embed_dim, c.z_channels, 3, 1, 1, true);
        need("quantize.embedding.weight", {c.codebook_size, c.embed_dim}, &w->codebook);
    }
};

}  // namespace

std::vector<VqTensorInfo> vq_encoder_tensors(const VqConfig& config) {
    VqEncoderWeights scratch;
    Walker walker(config, &scratch);
    walker.walk();
    return walker.needs;
}

Result<VqEncoderWeights> bind_vq_encoder_weights(const VqConfig& config, const TensorSource& source) {
    SVLA_TRY(config.validate());
    VqEncoderWeights w;
    Walker walker(config, &w);
    walker.walk();
    SVLA_TRY(walker.bind(source));
    return w;
}

}  // namespace svla::runtime::vq
