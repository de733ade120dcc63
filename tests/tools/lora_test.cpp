// svla-convert --lora: adapter_config.json parsing and refusals, and the int8 path of the merge
// (merged rows quantised panel by panel) against quantising the f32-merged image afterwards — the
// same bytes. The merge's numbers are checked against PyTorch in tests/peers/lora_torch.py.
#include <gtest/gtest.h>

#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <nlohmann/json.hpp>
#include <random>
#include <string>
#include <vector>

#include "runtime/model_image.h"
#include "tools/convert/convert.h"
#include "tools/int8/int8_convert.h"
#include "tests/support/test_paths.h"
#include "tools/convert/lora.h"

namespace svla::tools {
namespace {

using nlohmann::json;

json structvla_config() {
    // StructVLA's planner LoRA (train/train_moe_planner.py LoraArguments; docs/model-formats.md §3.5), as PEFT saves it.
    return {{"peft_type", "LORA"},         {"task_type", "CAUSAL_LM"}, {"r", 32},           {"lora_alpha", 32},
            {"lora_dropout", 0.05},        {"bias", "none"},           {"use_rslora", false}, {"use_dora", false},
            {"fan_in_fan_out", false},     {"modules_to_save", nullptr}, {"rank_pattern", json::object()},
            {"alpha_pattern", json::object()},
            {"target_modules", {"q_proj", "k_proj", "v_proj", "o_proj", "gate_proj", "up_proj", "down_proj"}}};
}

TEST(LoraConfig, StructVlaPlannerAdapterParses) {
    auto c = parse_lora_config(structvla_config());
    ASSERT_TRUE(c.ok()) << c.message();
    EXPECT_EQ(c->r, 32);
    EXPECT_DOUBLE_EQ(c->scale(), 1.0);
    EXPECT_EQ(c->target_modules.size(), 7u);
    json rs = structvla_config();
    rs["use_rslora"] = true;
    rs["r"] = 16;
    EXPECT_DOUBLE_EQ(parse_lora_config(rs)->scale(), 32.0 / 4.0);
}

TEST(LoraConfig, WhatCannotBeMergedIsRefusedByName) {
    struct Case {
        const char* key;
        json value;
    };
    const Case cases[] = {{"peft_type", "IA3"},      {"r", 0},           {"r", "32"},
                          {"lora_alpha", "x"},       {"use_dora", true}, {"fan_in_fan_out", true},
                          {"bias", "all"},           {"modules_to_save", {"lm_head"}},
                          {"rank_pattern", {{"q_proj", 8}}}, {"alpha_pattern", {{"q_proj", 8}}},
                          {"target_modules", "all-linear"},  {"target_modules", json::array()},
                          {"target_modules", {1, 2}},        {"use_rslora", "yes"}};
    for (const Case& c : cases) {
        json j = structvla_config();
        j[c.key] = c.value;
        auto r = parse_lora_config(j);
        ASSERT_FALSE(r.ok()) << c.key << " = " << c.value.dump();
        EXPECT_NE(std::string(r.message()).find(c.key == std::string("peft_type") ? "LORA" : c.key), std::string::npos) << r.message();
    }
    EXPECT_FALSE(parse_lora_config(json::array()).ok());
    json no_r = structvla_config();
    no_r.erase("r");
    EXPECT_FALSE(parse_lora_config(no_r).ok());
}

// --- a tiny Llama checkpoint and adapter on disk

void put_u64(std::vector<uint8_t>& o, uint64_t v) {
    for (int i = 0; i < 8; i++) o.push_back(static_cast<uint8_t>(v >> (8 * i)));
}

struct F32Tensor {
    std::string name;
    std::vector<int64_t> shape;
    std::vector<float> values;
};

void write_safetensors(const std::string& path, const std::vector<F32Tensor>& tensors) {
    json header = json::object();
    uint64_t at = 0;
    for (const F32Tensor& t : tensors) {
        header[t.name] = {{"dtype", "F32"}, {"shape", t.shape}, {"data_offsets", {at, at + t.values.size() * 4}}};
        at += t.values.size() * 4;
    }
    std::string text = header.dump();
    while (text.size() % 8) text += ' ';
    std::vector<uint8_t> o;
    put_u64(o, text.size());
    o.insert(o.end(), text.begin(), text.end());
    for (const F32Tensor& t : tensors)
        o.insert(o.end(), reinterpret_cast<const uint8_t*>(t.values.data()), reinterpret_cast<const uint8_t*>(t.values.data()) + t.values.size() * 4);
    std::ofstream(path, std::ios::binary).write(reinterpret_cast<const char*>(o.data()), static_cast<std::streamsize>(o.size()));
}

F32Tensor random_tensor(const std::string& name, std::vector<int64_t> shape, std::mt19937& rng, float scale, float offset = 0) {
    int64_t n = 1;
    for (int64_t d : shape) n *= d;
    std::normal_distribution<float> d(0.0f, scale);
    F32Tensor t{name, shape, std::vector<float>(static_cast<size_t>(n))};
    for (float& v : t.values) v = offset + d(rng);
    return t;
}

std::string make_folders(const std::string& root) {
    std::filesystem::remove_all(root);
    std::filesystem::create_directories(root + "/base");
    std::filesystem::create_directories(root + "/lora");
    const json cfg = {{"model_type", "llama"}, {"hidden_size", 32},   {"intermediate_size", 48}, {"num_hidden_layers", 2},
                      {"num_attention_heads", 4}, {"num_key_value_heads", 2}, {"vocab_size", 40}, {"max_position_embeddings", 32},
                      {"rms_norm_eps", 1e-5}, {"rope_theta", 10000.0}, {"tie_word_embeddings", false}, {"hidden_act", "silu"}};
    std::ofstream(root + "/base/config.json") << cfg.dump();
    std::mt19937 rng(3);
    std::vector<F32Tensor> base = {random_tensor("model.embed_tokens.weight", {40, 32}, rng, 1.0f),
                                   random_tensor("model.norm.weight", {32}, rng, 0.1f, 1.0f),
                                   random_tensor("lm_head.weight", {40, 32}, rng, 0.2f)};
    std::vector<F32Tensor> lora;
    const struct {
        const char* name;
        int64_t out, in;
    } mats[] = {{"self_attn.q_proj", 32, 32}, {"self_attn.k_proj", 16, 32}, {"self_attn.v_proj", 16, 32}, {"self_attn.o_proj", 32, 32},
                {"mlp.gate_proj", 48, 32},    {"mlp.up_proj", 48, 32},      {"mlp.down_proj", 32, 48}};
    for (int l = 0; l < 2; l++) {
        const std::string p = "model.layers." + std::to_string(l) + ".";
        base.push_back(random_tensor(p + "input_layernorm.weight", {32}, rng, 0.1f, 1.0f));
        base.push_back(random_tensor(p + "post_attention_layernorm.weight", {32}, rng, 0.1f, 1.0f));
        for (const auto& m : mats) {
            base.push_back(random_tensor(p + m.name + ".weight", {m.out, m.in}, rng, 0.2f));
            lora.push_back(random_tensor("base_model.model." + p + m.name + ".lora_A.weight", {8, m.in}, rng, 0.2f));
            lora.push_back(random_tensor("base_model.model." + p + m.name + ".lora_B.weight", {m.out, 8}, rng, 0.1f));
        }
    }
    write_safetensors(root + "/base/model.safetensors", base);
    write_safetensors(root + "/lora/adapter_model.safetensors", lora);
    json ac = structvla_config();
    ac["r"] = 8;
    ac["lora_alpha"] = 16;
    std::ofstream(root + "/lora/adapter_config.json") << ac.dump();
    return root;
}

// The seed of tests/fuzz/lora_adapter_fuzz.cpp: StructVLA's adapter_config.json, a NUL, and a
// safetensors file with one A/B pair. SVLA_WRITE_FUZZ_SEEDS=1 rewrites it.
TEST(LoraConfig, FuzzSeedIsAStructVlaAdapter) {
    json c = structvla_config();
    c["r"] = 2;
    std::string bytes = c.dump();
    bytes.push_back('\0');
    // Values that are exact in binary (not std::normal_distribution, whose libm calls differ in the
    // last bit between x86 and aarch64), so the seed is the same bytes on every target.
    auto exact_tensor = [](const std::string& name, std::vector<int64_t> shape, float first) {
        F32Tensor t{name, shape, std::vector<float>(static_cast<size_t>(shape[0] * shape[1]))};
        for (size_t i = 0; i < t.values.size(); i++) t.values[i] = first + static_cast<float>(i) / 64.0f;
        return t;
    };
    const std::string st = testing::TempDir() + "/seed.safetensors";
    write_safetensors(st, {exact_tensor("base_model.model.model.layers.0.self_attn.q_proj.lora_A.weight", {2, 4}, -0.0625f),
                           exact_tensor("base_model.model.model.layers.0.self_attn.q_proj.lora_B.weight", {4, 2}, 0.03125f)});
    std::ifstream in(st, std::ios::binary);
    bytes.append((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    const std::string path = test::repo_root() + "/tests/fuzz/corpus/lora_adapter/structvla_r2.bin";
    if (std::getenv("SVLA_WRITE_FUZZ_SEEDS")) std::ofstream(path, std::ios::binary) << bytes;
    std::ifstream committed(path, std::ios::binary);
    EXPECT_EQ(std::string((std::istreambuf_iterator<char>(committed)), std::istreambuf_iterator<char>()), bytes)
        << "rerun with SVLA_WRITE_FUZZ_SEEDS=1";
}

TEST(LoraMerge, Int8MergeIsTheF32MergeQuantised) {
    const std::string root = make_folders(testing::TempDir() + "/lora_int8");
    ConvertOptions f32;
    f32.lora_dir = root + "/lora";
    ASSERT_TRUE(convert_hf(root + "/base", root + "/merged_f32.svm", f32).ok());
    ConvertOptions int8 = f32;
    int8.int8_group = 0;
    Status s = convert_hf(root + "/base", root + "/merged_int8.svm", int8);
    ASSERT_TRUE(s.ok()) << s.message();
    auto merged = runtime::ModelImage::open(root + "/merged_f32.svm");
    ASSERT_TRUE(merged.ok());
    runtime::ModelImageWriter w;
    ASSERT_TRUE(requantize_image(*merged, 0, &w).ok());
    ASSERT_TRUE(w.write(root + "/requantized.svm").ok());
    auto a = runtime::ModelImage::open(root + "/merged_int8.svm");
    auto b = runtime::ModelImage::open(root + "/requantized.svm");
    ASSERT_TRUE(a.ok() && b.ok());
    int compared = 0;
    for (const runtime::TensorView& t : a->tensors()) {
        const runtime::TensorView* u = b->find_tensor(t.name);
        ASSERT_NE(u, nullptr) << t.name;
        ASSERT_EQ(t.size, u->size) << t.name;
        EXPECT_EQ(std::memcmp(t.data, u->data, t.size), 0) << t.name;
        ASSERT_EQ(t.aux_size, u->aux_size) << t.name;
        if (t.aux_size) {
            EXPECT_EQ(std::memcmp(t.aux, u->aux, t.aux_size), 0) << t.name;
        }
        compared++;
    }
    EXPECT_EQ(compared, static_cast<int>(b->tensors().size()));
    EXPECT_TRUE(a->has("general.lora"));
}

TEST(LoraMerge, AnAdapterForAnotherModelIsRefused) {
    const std::string root = make_folders(testing::TempDir() + "/lora_other");
    // An adapter whose B·A does not have the base's shape (a model of another width).
    std::mt19937 rng(1);
    write_safetensors(root + "/lora/adapter_model.safetensors",
                      {random_tensor("base_model.model.model.layers.0.self_attn.q_proj.lora_A.weight", {8, 64}, rng, 0.1f),
                       random_tensor("base_model.model.model.layers.0.self_attn.q_proj.lora_B.weight", {64, 8}, rng, 0.1f)});
    ConvertOptions o;
    o.lora_dir = root + "/lora";
    Status s = convert_hf(root + "/base", root + "/x.svm", o);
    ASSERT_FALSE(s.ok());
    EXPECT_NE(std::string(s.message()).find("q_proj"), std::string::npos) << s.message();
    // A module the base does not have (layer 5 of 2).
    write_safetensors(root + "/lora/adapter_model.safetensors",
                      {random_tensor("base_model.model.model.layers.5.self_attn.q_proj.lora_A.weight", {8, 32}, rng, 0.1f),
                       random_tensor("base_model.model.model.layers.5.self_attn.q_proj.lora_B.weight", {32, 8}, rng, 0.1f)});
    s = convert_hf(root + "/base", root + "/x.svm", o);
    ASSERT_FALSE(s.ok());
    EXPECT_NE(std::string(s.message()).find("layers.5"), std::string::npos) << s.message();
    // Keys that are not PEFT's.
    write_safetensors(root + "/lora/adapter_model.safetensors", {random_tensor("q_proj.lora_A.default.weight", {8, 32}, rng, 0.1f)});
    s = convert_hf(root + "/base", root + "/x.svm", o);
    ASSERT_FALSE(s.ok());
    EXPECT_NE(std::string(s.message()).find("PEFT"), std::string::npos) << s.message();
}

}  // namespace
}  // namespace svla::tools
