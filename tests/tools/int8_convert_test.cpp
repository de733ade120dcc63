// svla-convert's int8 side: Q8_0 kept value for value, panel-by-panel quantisation equal to the
// whole-matrix quantiser, re-quantising an image = converting directly, the synthetic models, and
// SmoothQuant leaving the fp32 function unchanged.
#include <gtest/gtest.h>

#include <unistd.h>

#include <cmath>
#include <cstring>
#include <fstream>
#include <iterator>
#include <random>
#include <vector>

#include "kernels/ref/int8_ref.h"
#include "quant/int8.h"
#include "runtime/decoder.h"
#include "runtime/model_image.h"
#include "tests/support/test_paths.h"
#include "tools/int8/accuracy.h"
#include "tools/convert/convert.h"
#include "tools/int8/int8_convert.h"
#include "tools/int8/smooth.h"
#include "tools/synthetic/synthetic.h"

namespace svla::tools {
namespace {

using namespace svla::runtime;

// Per process: tests/run.sh runs the aarch64 binaries under two CPU models at once.
std::string tmp(const std::string& name) { return testing::TempDir() + "/" + std::to_string(getpid()) + "_" + name; }

std::vector<uint8_t> read_bytes(const std::string& path) {
    std::ifstream in(path, std::ios::binary);
    return std::vector<uint8_t>((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
}

// One matrix in an image of its own, read back.
struct OneTensor {
    std::vector<uint8_t> bytes;
    Result<ModelImage> image = Error(ErrorCode::kInternal, "unset");
};
OneTensor write_one(const std::function<Status(ModelImageWriter&)>& add) {
    ModelImageWriter w;
    OneTensor o;
    Status s = add(w);
    EXPECT_TRUE(s.ok()) << s.message();
    auto b = w.write_to_memory();
    EXPECT_TRUE(b.ok()) << b.message();
    o.bytes = std::move(*b);
    o.image = ModelImage::from_memory(o.bytes.data(), o.bytes.size());
    EXPECT_TRUE(o.image.ok()) << o.image.message();
    return o;
}

TEST(Int8Convert, Q8_0SourceWithGroup32KeepsEveryValueAndScale) {
    const int n = 37, k = 96;
    std::mt19937 rng(1);
    std::vector<BlockQ8_0> blocks(static_cast<size_t>(n) * (k / 32));
    for (BlockQ8_0& b : blocks) {
        b.scale_f16 = f32_to_f16(0.001f + 0.0001f * static_cast<float>(rng() % 100));
        for (int8_t& q : b.q) q = static_cast<int8_t>(static_cast<int>(rng() % 255) - 127);
    }
    TensorView src;
    src.spec.dtype = DType::kQ8_0;
    src.spec.shape.n_dims = 2;
    src.spec.shape.dims[0] = n;
    src.spec.shape.dims[1] = k;
    src.data = reinterpret_cast<const uint8_t*>(blocks.data());
    src.size = blocks.size() * sizeof(BlockQ8_0);
    OneTensor o = write_one([&](ModelImageWriter& w) { return add_int8_tensor(w, "w", src, 32); });
    const TensorView* t = o.image->find_tensor("w");
    ASSERT_NE(t, nullptr);
    EXPECT_EQ(t->spec.packing, Packing::kInt8Panel16x4);
    const kernels::Int8Weights w = int8_weights(*t);
    for (int j = 0; j < n; j++)
        for (int b = 0; b < k / 32; b++) {
            const BlockQ8_0& blk = blocks[static_cast<size_t>(j) * (k / 32) + b];
            ASSERT_EQ(kernels::ref::int8_scale_at(w, j, b), f16_to_f32(blk.scale_f16));
            for (int i = 0; i < 32; i++) ASSERT_EQ(kernels::ref::int8_weight_at(w, j, b * 32 + i), blk.q[i]);
        }
    // And dequantize_rows of the packed tensor gives ggml's values d · q.
    std::vector<float> row(k), want(k);
    dequantize_rows(*t, 5, 1, row.data());
    dequantize_rows(src, 5, 1, want.data());
    EXPECT_EQ(row, want);
}

TEST(Int8Convert, PanelByPanelEqualsTheWholeMatrixQuantiser) {
    for (int group : {0, 32, 128}) {
        const int n = 45, k = 200;
        std::mt19937 rng(2);
        std::normal_distribution<float> nd;
        std::vector<float> f(static_cast<size_t>(n) * k);
        for (float& v : f) v = nd(rng);
        TensorView src;
        src.spec.shape.n_dims = 2;
        src.spec.shape.dims[0] = n;
        src.spec.shape.dims[1] = k;
        src.data = reinterpret_cast<const uint8_t*>(f.data());
        src.size = f.size() * 4;
        OneTensor o = write_one([&](ModelImageWriter& w) { return add_int8_tensor(w, "w", src, group); });
        const TensorView* t = o.image->find_tensor("w");
        ASSERT_NE(t, nullptr);
        const quant::Int8Shape shape = *quant::int8_shape(n, k, group);
        std::vector<int8_t> q(shape.q_bytes);
        std::vector<float> s(shape.scale_count);
        kernels::Int8Weights w;
        ASSERT_TRUE(quant::quantize_weights(f.data(), shape, q.data(), s.data(), &w).ok());
        ASSERT_EQ(t->size, shape.q_bytes);
        ASSERT_EQ(t->aux_size, shape.scale_count * 4);
        EXPECT_EQ(0, std::memcmp(t->data, q.data(), q.size())) << "group " << group;
        EXPECT_EQ(0, std::memcmp(t->aux, s.data(), s.size() * 4)) << "group " << group;
    }
}

TEST(Int8Convert, RequantisingAnImageEqualsConvertingDirectly) {
    const std::string f32 = tmp("s_f32.svm"), direct = tmp("s_int8.svm"), again = tmp("s_re.svm");
    ConvertOptions o;
    o.weights_to_f32 = true;
    ASSERT_TRUE(convert_llama2c(test::data_path("stories260K/stories260K.bin"), test::data_path("stories260K/tok512.bin"), f32, o).ok());
    ConvertOptions q;
    q.int8_group = 64;
    ASSERT_TRUE(convert_llama2c(test::data_path("stories260K/stories260K.bin"), test::data_path("stories260K/tok512.bin"), direct, q).ok());
    auto img = ModelImage::open(f32);
    ASSERT_TRUE(img.ok());
    ModelImageWriter w;
    ASSERT_TRUE(requantize_image(*img, 64, &w).ok());
    ASSERT_TRUE(w.write(again).ok());
    EXPECT_EQ(read_bytes(direct), read_bytes(again));
    auto int8 = ModelImage::open(direct);
    ASSERT_TRUE(int8.ok());
    EXPECT_EQ(*int8->get_string("quant.scheme"), "int8-g64");
    for (const TensorView& t : int8->tensors())
        EXPECT_EQ(t.spec.packing == Packing::kInt8Panel16x4, t.spec.shape.n_dims == 2) << t.name;
}

// --quant int8-g32-a32: the same weights as int8-g32, the image says quant.activation_block = 32, and
// the decoder quantises its product inputs per block (its logits differ from the per-row image's and
// equal the scalar reference's path); re-quantising it per row clears the key.
TEST(Int8Convert, BlockActivationSchemeIsRecordedAndDecoded) {
    const std::string f32 = tmp("b_f32.svm"), direct = tmp("b_a32.svm"), again = tmp("b_re.svm");
    ConvertOptions o;
    o.weights_to_f32 = true;
    ASSERT_TRUE(convert_llama2c(test::data_path("stories260K/stories260K.bin"), test::data_path("stories260K/tok512.bin"), f32, o).ok());
    ConvertOptions q;
    q.int8_group = 32;
    q.int8_activation_block = 32;
    ASSERT_TRUE(convert_llama2c(test::data_path("stories260K/stories260K.bin"), test::data_path("stories260K/tok512.bin"), direct, q).ok());
    auto src = ModelImage::open(f32);
    ASSERT_TRUE(src.ok());
    ModelImageWriter w;
    ASSERT_TRUE(requantize_image(*src, 32, &w, 32).ok());
    ASSERT_TRUE(w.write(again).ok());
    EXPECT_EQ(read_bytes(direct), read_bytes(again));
    auto a32 = ModelImage::open(direct);
    ASSERT_TRUE(a32.ok());
    EXPECT_EQ(*a32->get_string("quant.scheme"), "int8-g32-a32");
    EXPECT_EQ(*a32->get_i32("quant.activation_block"), 32);
    ModelImageWriter per_row;
    ASSERT_TRUE(requantize_image(*a32, 32, &per_row).ok());
    auto bytes = per_row.write_to_memory();
    ASSERT_TRUE(bytes.ok());
    auto g32 = ModelImage::from_memory(bytes->data(), bytes->size());
    ASSERT_TRUE(g32.ok());
    EXPECT_EQ(*g32->get_string("quant.scheme"), "int8-g32");
    EXPECT_EQ(*g32->get_i32("quant.activation_block"), 0);
    const int32_t prompt[] = {1, 403, 407, 261, 378};
    auto logits_of = [&](const ModelImage& img) {
        auto d = Decoder::create(img);
        EXPECT_TRUE(d.ok()) << d.message();
        auto l = d->prefill(prompt, 5);
        EXPECT_TRUE(l.ok()) << l.message();
        return std::vector<float>(*l, *l + d->vocab_size());
    };
    const std::vector<float> la = logits_of(*a32), lr = logits_of(*g32);
    ASSERT_EQ(la.size(), lr.size());
    double diff = 0;
    for (size_t i = 0; i < la.size(); i++) {
        ASSERT_TRUE(std::isfinite(la[i]));
        diff = std::max(diff, static_cast<double>(std::fabs(la[i] - lr[i])));
    }
    EXPECT_GT(diff, 0.0) << "the decoder ignored quant.activation_block";
    EXPECT_LT(diff, 2.0);
    // A malformed key is refused with a message, not run.
    ModelImageWriter bad;
    ASSERT_TRUE(requantize_image(*src, 0, &bad).ok());
    bad.set_i32("quant.activation_block", 16);
    auto bad_bytes = bad.write_to_memory();
    ASSERT_TRUE(bad_bytes.ok());
    auto bad_img = ModelImage::from_memory(bad_bytes->data(), bad_bytes->size());
    ASSERT_TRUE(bad_img.ok());
    auto d = Decoder::create(*bad_img);
    ASSERT_FALSE(d.ok());
    EXPECT_NE(std::string(d.message()).find("quant.activation_block"), std::string::npos) << d.message();
}

TEST(Synthetic, TinyPresetIsReproducibleLoadsAndRuns) {
    auto config = synthetic_preset("tiny");
    ASSERT_TRUE(config.ok());
    EXPECT_FALSE(synthetic_preset("emu3-70b").ok());
    auto emu3 = synthetic_preset("emu3-8b");
    ASSERT_TRUE(emu3.ok());
    EXPECT_EQ(emu3->vocab_size, 184622);
    EXPECT_EQ(emu3->hidden_dim, 14336);
    const std::string a = tmp("syn_a.svm"), b = tmp("syn_b.svm"), c = tmp("syn_c.svm");
    bool extended = false;
    SyntheticModel m{"tiny", *config, quant::Scheme::kInt8G32, 7, [&](ModelImageWriter& w) {
                         extended = true;
                         w.set_string("policy.test", "yes");
                         return Status();
                     }};
    ASSERT_TRUE(write_synthetic(m, a).ok());
    EXPECT_TRUE(extended);
    ASSERT_TRUE(write_synthetic(m, b).ok());
    m.seed = 8;
    ASSERT_TRUE(write_synthetic(m, c).ok());
    EXPECT_EQ(read_bytes(a), read_bytes(b));
    EXPECT_NE(read_bytes(a), read_bytes(c));
    auto img = ModelImage::open(a);
    ASSERT_TRUE(img.ok()) << img.message();
    EXPECT_EQ(*img->get_string("policy.test"), "yes");
    // Values in [-127, 127], zero padding, about the intended spread.
    const TensorView* down = img->find_tensor("model.layers.1.mlp.down_proj.weight");
    ASSERT_NE(down, nullptr);
    const kernels::Int8Weights w = int8_weights(*down);
    double sum2 = 0;
    for (int j = 0; j < kernels::int8_n_pad(w.n); j++)
        for (int k = 0; k < w.k_pad; k++) {
            const int v = kernels::ref::int8_weight_at(w, j, k);
            ASSERT_GE(v, -127);
            if (j >= w.n || k >= w.k) {
                ASSERT_EQ(v, 0) << "padding";
            } else {
                sum2 += static_cast<double>(v) * v;
            }
        }
    const double sd = std::sqrt(sum2 / (static_cast<double>(w.n) * w.k)) * kernels::ref::int8_scale_at(w, 0, 0);
    EXPECT_NEAR(sd, 0.02, 0.002);
    auto d = Decoder::create(*img);
    ASSERT_TRUE(d.ok()) << d.message();
    auto logits = d->decode(5);
    ASSERT_TRUE(logits.ok());
    for (int i = 0; i < config->vocab_size; i++) ASSERT_TRUE(std::isfinite((*logits)[i]));
}

TEST(Smooth, LeavesTheFp32FunctionUnchanged) {
    const std::string f32 = tmp("s_f32_smooth.svm");
    ConvertOptions o;
    o.weights_to_f32 = true;
    ASSERT_TRUE(convert_llama2c(test::data_path("stories260K/stories260K.bin"), test::data_path("stories260K/tok512.bin"), f32, o).ok());
    auto img = ModelImage::open(f32);
    ASSERT_TRUE(img.ok());
    auto calib = read_prompts(test::repo_root() + "/tests/quant/stories_calibration.txt", *img);
    ASSERT_TRUE(calib.ok()) << calib.message();
    auto ranges = calibrate(*img, *calib, 16, {});
    ASSERT_TRUE(ranges.ok()) << ranges.message();
    EXPECT_GT(ranges->rows_seen(), 50);
    ModelImageWriter w;
    ASSERT_TRUE(smooth_image(*img, *ranges, 0.5f, &w).ok());
    auto bytes = w.write_to_memory();
    ASSERT_TRUE(bytes.ok());
    auto smoothed = ModelImage::from_memory(bytes->data(), bytes->size());
    ASSERT_TRUE(smoothed.ok()) << smoothed.message();
    // The weights did change…
    const TensorView* a = img->find_tensor("model.layers.0.self_attn.q_proj.weight");
    const TensorView* b = smoothed->find_tensor("model.layers.0.self_attn.q_proj.weight");
    EXPECT_NE(0, std::memcmp(a->data, b->data, a->size));
    // …but not the function: the same logits up to fp32 rounding, along a greedy run.
    auto d0 = Decoder::create(*img), d1 = Decoder::create(*smoothed);
    ASSERT_TRUE(d0.ok() && d1.ok());
    int token = 1;
    for (int step = 0; step < 40; step++) {
        auto l0 = d0->decode(token);
        auto l1 = d1->decode(token);
        ASSERT_TRUE(l0.ok() && l1.ok());
        for (int i = 0; i < 512; i++) ASSERT_NEAR((*l0)[i], (*l1)[i], 2e-3f * (1.0f + std::fabs((*l0)[i]))) << step << " " << i;
        token = static_cast<int>(std::max_element(*l0, *l0 + 512) - *l0);
    }
}

}  // namespace
}  // namespace svla::tools
