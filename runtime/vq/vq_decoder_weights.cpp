// Binding the Emu3 VQ decoder's weights by name (see vq_decoder_weights.h).
#include "runtime/vq/vq_decoder_weights.h"

namespace svla::runtime::vq {

namespace {

constexpr int kOutChannels = 3;  // Emu3VisionVQConfig.out_channels: RGB

// One walk over the decoder serves binding and listing, as vq_weights.cpp's walk does the encoder's.
struct DecoderWalker {
    const VqConfig& c;
    VqDecoderWeights* w;
    std::vector<VqTensorInfo> needs;
    std::vector<const float**> slots;

    void need(const std::string& name, std::vector<int64_t> shape, const float** slot) {
        needs.push_back({name, std::move(shape)});
        slots.push_back(slot);
    }
    void conv(const std::string& name, ConvWeights* cw, int c_out, int c_in, int kt, int kh, int kw, bool is_3d) {
        *cw = {nullptr, nullptr, c_out, c_in, kt, kh, kw};
        if (is_3d) need(name + ".weight", {c_out, c_in, kt, kh * kw}, &cw->weight);
        else need(name + ".weight", {c_out, c_in, kh, kw}, &cw->weight);
        need(name + ".bias", {c_out}, &cw->bias);
    }
    void group_norm(const std::string& name, GroupNormWeights* n, int channels) {
        n->channels = channels;
        need(name + ".weight", {channels}, &n->gamma);
        need(name + ".bias", {channels}, &n->beta);
    }
    void batch_norm(const std::string& name, BatchNormWeights* n, int channels) {
        n->channels = channels;
        need(name + ".weight", {channels}, &n->gamma);
        need(name + ".bias", {channels}, &n->beta);
        need(name + ".running_mean", {channels}, &n->running_mean);
        need(name + ".running_var", {channels}, &n->running_var);
    }
    void spatial_norm(const std::string& name, SpatialNormWeights* n, int channels) {
        group_norm(name + ".norm_layer", &n->norm, channels);
        conv(name + ".conv_y", &n->conv_y, channels, c.embed_dim, 1, 1, 1, false);
        conv(name + ".conv_b", &n->conv_b, channels, c.embed_dim, 1, 1, 1, false);
    }
    void res_block(const std::string& name, DecoderResBlockWeights* b, int c_in, int c_out) {
        spatial_norm(name + ".norm1", &b->norm1, c_in);
        conv(name + ".conv1", &b->conv1, c_out, c_in, 1, 3, 3, false);
        spatial_norm(name + ".norm2", &b->norm2, c_out);
        conv(name + ".conv2", &b->conv2, c_out, c_out, 1, 3, 3, false);
        if (c_in != c_out) conv(name + ".nin_shortcut", &b->nin_shortcut, c_out, c_in, 1, 1, 1, false);
    }
    void attn_block(const std::string& name, DecoderAttnBlockWeights* a, int ch) {
        spatial_norm(name + ".norm", &a->norm, ch);
        conv(name + ".q", &a->q, ch, ch, 1, 1, 1, false);
        conv(name + ".k", &a->k, ch, ch, 1, 1, 1, false);
        conv(name + ".v", &a->v, ch, ch, 1, 1, 1, false);
        conv(name + ".proj_out", &a->proj_out, ch, ch, 1, 1, 1, false);
    }

    // Emu3VisionVQModel.__init__ / Emu3VisionVQDecoder.__init__, in their order.
    void walk() {
        const int z = c.z_channels;
        conv("post_quant_conv.conv", &w->post_quant_conv, z, c.embed_dim, 3, 1, 1, true);
        for (int i = 0; i < c.num_res_blocks; i++) {
            const std::string name = "decoder.time_res_stack." + std::to_string(i);
            TemporalResBlockWeights* t = &w->time_res[i];
            batch_norm(name + ".norm1", &t->norm1, z);
            conv(name + ".conv1.conv", &t->conv1, z, z, 3, 3, 3, true);
            batch_norm(name + ".norm2", &t->norm2, z);
            conv(name + ".conv2.conv", &t->conv2, z, z, 3, 3, 3, true);
        }
        for (int i = 0; i < c.temporal_convs(); i++)
            conv("decoder.time_conv." + std::to_string(i) + ".conv.conv", &w->time_conv[i], z, z, 3, 3, 3, true);
        int block_in = c.top_channels();
        conv("decoder.conv_in", &w->conv_in, block_in, z, 1, 3, 3, false);
        res_block("decoder.mid.block_1", &w->mid_block_1, block_in, block_in);
        attn_block("decoder.mid.attn_1", &w->mid_attn_1, block_in);
        res_block("decoder.mid.block_2", &w->mid_block_2, block_in, block_in);
        for (int l = c.n_levels - 1; l >= 0; l--) {
            const std::string level = "decoder.up." + std::to_string(l);
            const int block_out = c.level_channels(l);
            for (int b = 0; b <= c.num_res_blocks; b++) {
                res_block(level + ".block." + std::to_string(b), &w->level[l].block[b], block_in, block_out);
                block_in = block_out;
                if (c.has_attention(l)) attn_block(level + ".attn." + std::to_string(b), &w->level[l].attn[b], block_in);
            }
            if (l != 0) conv(level + ".upsample.conv", &w->level[l].upsample, block_in, block_in, 1, 3, 3, false);
        }
        spatial_norm("decoder.norm_out", &w->norm_out, block_in);
        conv("decoder.conv_out", &w->conv_out, kOutChannels, block_in, 1, 3, 3, false);
    }
};

}  // namespace

Status validate_for_decoder(const VqConfig& config) {
    SVLA_TRY(config.validate());
    if (config.z_channels != config.embed_dim)
        return Error::make(ErrorCode::kUnsupported,
                           "VQ config: the decoder needs z_channels (%d) = embed_dim (%d): Emu3 runs both through one "
                           "temporal stack",
                           config.z_channels, config.embed_dim);
    return {};
}

std::vector<VqTensorInfo> vq_decoder_tensors(const VqConfig& config) {
    VqDecoderWeights scratch;
    DecoderWalker walker{config, &scratch, {}, {}};
    walker.walk();
    return walker.needs;
}

Result<VqDecoderWeights> bind_vq_decoder_weights(const VqConfig& config, const TensorSource& source) {
    SVLA_TRY(validate_for_decoder(config));
    VqDecoderWeights w;
    DecoderWalker walker{config, &w, {}, {}};
    walker.walk();
    walker.need("quantize.embedding.weight", {config.codebook_size, config.embed_dim}, &w.codebook);
    for (size_t i = 0; i < walker.needs.size(); i++) {
        const std::vector<int64_t>& s = walker.needs[i].shape;
        Result<const float*> data = s.size() == 1   ? source.f32(walker.needs[i].name, {s[0]})
                                    : s.size() == 2 ? source.f32(walker.needs[i].name, {s[0], s[1]})
                                                    : source.f32(walker.needs[i].name, {s[0], s[1], s[2], s[3]});
        if (!data.ok()) return data.error();
        *walker.slots[i] = *data;
    }
    return w;
}

}  // namespace svla::runtime::vq
