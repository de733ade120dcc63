// What the VQ encoder and decoder tests share (vq_encoder_test.cpp, vq_decoder_test.cpp): random
// weights with a PyTorch-initialised model's statistics, the small real-architecture config, and a
// ParallelFor that splits unevenly.
#pragma once

#include <algorithm>
#include <cmath>
#include <map>
#include <random>
#include <string>
#include <utility>
#include <vector>

#include "runtime/parallel.h"
#include "runtime/vq/vq_config.h"
#include "runtime/vq/vq_weights.h"

namespace svla::test::vq {

using runtime::ParallelFor;
using runtime::vq::TensorSource;
using runtime::vq::VqConfig;
using runtime::vq::VqTensorInfo;

// Random values for the tensors of `list`, in its order: kaiming-uniform convolutions, norms away
// from identity (a spatial norm's conv_y / conv_b are convolutions), a standard normal codebook.
class RandomVqWeights : public TensorSource {
public:
    RandomVqWeights(const std::vector<VqTensorInfo>& list, uint32_t seed) {
        std::mt19937 rng(seed);
        for (const VqTensorInfo& t : list) {
            int64_t n = 1;
            for (int64_t d : t.shape) n *= d;
            std::vector<float> v(static_cast<size_t>(n));
            const bool norm = t.name.find("norm") != std::string::npos && t.name.find("conv_") == std::string::npos;
            if (t.name == "quantize.embedding.weight") {
                std::normal_distribution<float> d(0.0f, 1.0f);
                for (float& x : v) x = d(rng);
            } else if (norm) {
                const bool var = t.name.find("running_var") != std::string::npos;
                const bool gamma = t.name.size() > 7 && t.name.compare(t.name.size() - 7, 7, ".weight") == 0;
                std::uniform_real_distribution<float> d(var ? 0.5f : gamma ? 0.75f : -0.1f, var ? 1.5f : gamma ? 1.25f : 0.1f);
                for (float& x : v) x = d(rng);
            } else {
                const float bound = 1.0f / std::sqrt(static_cast<float>(fan_in_of(t)));
                std::uniform_real_distribution<float> d(-bound, bound);
                for (float& x : v) x = d(rng);
            }
            tensors_[t.name] = {t.shape, std::move(v)};
        }
    }

    Result<const float*> f32(const std::string& name, std::initializer_list<int64_t> shape) const override {
        const auto it = tensors_.find(name);
        if (it == tensors_.end()) return Error::make(ErrorCode::kNotFound, "no tensor %s", name.c_str());
        if (std::vector<int64_t>(shape) != it->second.shape)
            return Error::make(ErrorCode::kInvalidArgument, "tensor %s has another shape", name.c_str());
        return it->second.values.data();
    }

    std::vector<float>& values(const std::string& name) { return tensors_.at(name).values; }
    void erase(const std::string& name) { tensors_.erase(name); }
    void reshape(const std::string& name, std::vector<int64_t> shape) { tensors_.at(name).shape = std::move(shape); }

private:
    static int64_t fan_in_of(const VqTensorInfo& t) {
        if (t.shape.size() == 1) return 64;  // a bias: the scale of its layer does not matter here
        int64_t f = 1;
        for (size_t i = 1; i < t.shape.size(); i++) f *= t.shape[i];
        return f;
    }
    struct Tensor {
        std::vector<int64_t> shape;
        std::vector<float> values;
    };
    std::map<std::string, Tensor> tensors_;
};

// The real architecture at a small width: three levels, attention on the last, the temporal stack.
inline VqConfig small_config() {
    VqConfig c;
    c.ch = 32;
    c.n_levels = 3;
    c.ch_mult[0] = 1;
    c.ch_mult[1] = 2;
    c.ch_mult[2] = 2;
    c.num_res_blocks = 1;
    c.attn_levels = 1u << 2;
    c.codebook_size = 700;
    return c;
}

// A ParallelFor that cuts the range into uneven pieces and runs them one after the other, with
// worker indices as a pool would give them.
inline void uneven_run(void*, int n, int grain, ParallelFor::Task task, void* arg) {
    int begin = 0, worker = 0;
    while (begin < n) {
        const int end = std::min(n, begin + grain * (1 + (worker * 7) % 5));
        task(arg, begin, end, worker % 3);
        begin = end;
        worker++;
    }
}

}  // namespace svla::test::vq
