// Binding the Emu3 VQ decoder's weights by name (see vq_decoder_weights.h).
#include "runtime/vq/vq_decoder_weights.h"

#include "runtime/vq/vq_weight_walker.h"

namespace svla::runtime::vq {

namespace {

constexpr int kOutChannels = 3;  // Emu3VisionVQConfig.out_channels: RGB

// The decoder's walk (the layers it shares with the encoder are WeightWalker's).
struct DecoderWalker : WeightWalker {
    VqDecoderWeights* w;

    DecoderWalker(const VqConfig& config, VqDecoderWeights* weights) : WeightWalker(config), w(weights) {}

    void spatial_norm(const std::string& name, SpatialNormWeights* n, int channels) {
        group_norm(name + ".norm_layer", &n->norm, channels);
        conv1x1(name + ".conv_y", &n->conv_y, channels, c.embed_dim);
        conv1x1(name + ".conv_b", &n->conv_b, channels, c.embed_dim);
    }
    void res_block(const std::string& name, DecoderResBlockWeights* b, int c_in, int c_out) {
        spatial_norm(name + ".norm1", &b->norm1, c_in);
        conv(name + ".conv1", &b->conv1, c_out, c_in, 1, 3, 3, false);
        spatial_norm(name + ".norm2", &b->norm2, c_out);
        conv(name + ".conv2", &b->conv2, c_out, c_out, 1, 3, 3, false);
        if (c_in != c_out) conv1x1(name + ".nin_shortcut", &b->nin_shortcut, c_out, c_in);
    }
    void attn_block(const std::string& name, DecoderAttnBlockWeights* a, int ch) {
        spatial_norm(name + ".norm", &a->norm, ch);
        attn_convs(name, a, ch);
    }

    // Emu3VisionVQModel.__init__ / Emu3VisionVQDecoder.__init__, in their order.
    void walk() {
        const int z = c.z_channels;
        conv("post_quant_conv.conv", &w->post_quant_conv, z, c.embed_dim, 3, 1, 1, true);
        for (int i = 0; i < c.num_res_blocks; i++)
            temporal_res_block("decoder.time_res_stack." + std::to_string(i), &w->time_res[i]);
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
    DecoderWalker walker(config, &scratch);
    walker.walk();
    return walker.needs;
}

Result<VqDecoderWeights> bind_vq_decoder_weights(const VqConfig& config, const TensorSource& source) {
    SVLA_TRY(validate_for_decoder(config));
    VqDecoderWeights w;
    DecoderWalker walker(config, &w);
    walker.walk();
    walker.need("quantize.embedding.weight", {config.codebook_size, config.embed_dim}, &w.codebook);
    SVLA_TRY(walker.bind(source));
    return w;
}

}  // namespace svla::runtime::vq
