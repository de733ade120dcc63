// The weight walk shared by the VQ encoder and decoder (vq_weights.cpp, vq_decoder_weights.cpp).
//
// One walk over an architecture serves both binding and listing: each tensor is announced with its
// name, shape and the slot its data goes to. This base holds the layers both halves of the model
// share; each walker adds its own blocks and its walk() in the reference's order.
#pragma once

#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include "kernels/base/status.h"
#include "runtime/vq/vq_config.h"
#include "runtime/vq/vq_weights.h"

namespace svla::runtime::vq {

struct WeightWalker {
    const VqConfig& c;
    std::vector<VqTensorInfo> needs;
    std::vector<const float**> slots;

    explicit WeightWalker(const VqConfig& config) : c(config) {}

    void need(const std::string& name, std::vector<int64_t> shape, const float** slot) {
        needs.push_back({name, std::move(shape)});
        slots.push_back(slot);
    }
    void conv(const std::string& name, ConvWeights* cw, int c_out, int c_in, int kt, int kh, int kw, bool is_3d) {
        *cw = {nullptr, nullptr, c_out, c_in, kt, kh, kw};
        // Conv3d weights [c_out][c_in][kt][kh][kw] are stored 4-D as [c_out][c_in][kt][kh·kw] (the
        // model image has at most 4 dimensions; the bytes are the same).
        if (is_3d) need(name + ".weight", {c_out, c_in, kt, kh * kw}, &cw->weight);
        else need(name + ".weight", {c_out, c_in, kh, kw}, &cw->weight);
        need(name + ".bias", {c_out}, &cw->bias);
    }
    void conv1x1(const std::string& name, ConvWeights* cw, int c_out, int c_in) {
        conv(name, cw, c_out, c_in, 1, 1, 1, false);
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
    // Emu3VisionVQResnetTemporalBlock: batch norms and (3,3,3) causal convs, z_channels wide.
    void temporal_res_block(const std::string& name, TemporalResBlockWeights* t) {
        const int z = c.z_channels;
        batch_norm(name + ".norm1", &t->norm1, z);
        conv(name + ".conv1.conv", &t->conv1, z, z, 3, 3, 3, true);
        batch_norm(name + ".norm2", &t->norm2, z);
        conv(name + ".conv2.conv", &t->conv2, z, z, 3, 3, 3, true);
    }
    // The attention block's q, k, v and proj_out 1x1 convs (its norm is the walker's own).
    template <typename Attn>
    void attn_convs(const std::string& name, Attn* a, int ch) {
        conv1x1(name + ".q", &a->q, ch, ch);
        conv1x1(name + ".k", &a->k, ch, ch);
        conv1x1(name + ".v", &a->v, ch, ch);
        conv1x1(name + ".proj_out", &a->proj_out, ch, ch);
    }

    // Fills every announced slot from the source, or returns the first tensor that is missing or
    // of the wrong dtype or shape.
    Status bind(const TensorSource& source) const {
        for (size_t i = 0; i < needs.size(); i++) {
            const std::vector<int64_t>& s = needs[i].shape;
            Result<const float*> data = s.size() == 1   ? source.f32(needs[i].name, {s[0]})
                                        : s.size() == 2 ? source.f32(needs[i].name, {s[0], s[1]})
                                                        : source.f32(needs[i].name, {s[0], s[1], s[2], s[3]});
            if (!data.ok()) return data.error();
            *slots[i] = *data;
        }
        return {};
    }
};

}  // namespace svla::runtime::vq
