// svla-convert's readers and converters: Q8_0 GGUF blocks are kept bit for bit; what cannot be
// represented is refused with a message naming it (GGUF, llama2.c, safetensors, Hugging Face).
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <functional>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "runtime/decoder.h"
#include "runtime/model_image.h"
#include "tests/support/test_paths.h"
#include "tools/convert/convert.h"
#include "tools/convert/gguf.h"
#include "tools/convert/safetensors.h"

namespace svla::tools {
namespace {

using namespace svla::runtime;
using nlohmann::json;

std::vector<uint8_t> read_bytes(const std::string& path) {
    std::ifstream in(path, std::ios::binary);
    return std::vector<uint8_t>((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
}
void write_bytes(const std::string& path, const std::vector<uint8_t>& b) {
    std::ofstream out(path, std::ios::binary);
    out.write(reinterpret_cast<const char*>(b.data()), static_cast<std::streamsize>(b.size()));
}
std::string tmp(const std::string& name) { return testing::TempDir() + "/" + name; }

// ---------------------------------------------------------------------------------------------------
// A GGUF writer for tests: the key/values of a parsed file (raw), and tensors as given.

struct OutTensor {
    std::string name;
    uint32_t type;
    std::vector<uint64_t> ne;
    std::vector<uint8_t> data;
};

template <class T>
void put(std::vector<uint8_t>& o, T v) {
    const size_t at = o.size();
    o.resize(at + sizeof v);
    std::memcpy(o.data() + at, &v, sizeof v);
}
void put_str(std::vector<uint8_t>& o, std::string_view s) {
    put<uint64_t>(o, s.size());
    o.insert(o.end(), s.begin(), s.end());
}

std::vector<uint8_t> write_gguf(const GgufFile& src, const std::vector<OutTensor>& tensors,
                                const std::string& replace_key = "", const std::string& replace_string = "") {
    std::vector<uint8_t> o = {'G', 'G', 'U', 'F'};
    put<uint32_t>(o, 3);
    put<uint64_t>(o, tensors.size());
    put<uint64_t>(o, src.kvs().size());
    for (const GgufKv& kv : src.kvs()) {
        put_str(o, kv.key);
        put<uint32_t>(o, uint32_t(kv.type));
        if (kv.key == replace_key) {
            put_str(o, replace_string);
            continue;
        }
        if (kv.type == GgufType::kArray) {
            put<uint32_t>(o, uint32_t(kv.element_type));
            put<uint64_t>(o, kv.count);
        }
        o.insert(o.end(), kv.value, kv.value + kv.value_size);
    }
    uint64_t offset = 0;
    for (const OutTensor& t : tensors) {
        put_str(o, t.name);
        put<uint32_t>(o, static_cast<uint32_t>(t.ne.size()));
        for (uint64_t n : t.ne) put<uint64_t>(o, n);
        put<uint32_t>(o, t.type);
        put<uint64_t>(o, offset);
        offset += (t.data.size() + 31) / 32 * 32;
    }
    o.resize((o.size() + 31) / 32 * 32, 0);
    for (const OutTensor& t : tensors) {
        o.insert(o.end(), t.data.begin(), t.data.end());
        o.resize((o.size() + 31) / 32 * 32, 0);
    }
    return o;
}

std::vector<OutTensor> tensors_of(const GgufFile& g) {
    std::vector<OutTensor> out;
    for (const GgufTensor& t : g.tensors())
        out.push_back({std::string(t.name), t.ggml_type, std::vector<uint64_t>(t.ne, t.ne + t.n_dims),
                       std::vector<uint8_t>(t.data, t.data + t.size)});
    return out;
}

// ggml's Q8_0 quantisation of one row of floats.
std::vector<uint8_t> quantize_q8_0(const float* x, size_t n) {
    std::vector<uint8_t> out;
    for (size_t b = 0; b < n / 32; b++) {
        float amax = 0;
        for (int i = 0; i < 32; i++) amax = std::max(amax, std::fabs(x[b * 32 + i]));
        const float d = amax / 127.0f, id = d ? 1.0f / d : 0.0f;
        BlockQ8_0 blk;
        blk.scale_f16 = f32_to_f16(d);
        for (int i = 0; i < 32; i++) blk.q[i] = int8_t(std::lround(x[b * 32 + i] * id));
        const uint8_t* p = reinterpret_cast<const uint8_t*>(&blk);
        out.insert(out.end(), p, p + sizeof blk);
    }
    return out;
}

TEST(ConvertGguf, KeepsQ8_0BlocksBitForBit) {
    auto g = GgufFile::open(test::data_path("stories260K/stories260K.gguf"));
    ASSERT_TRUE(g.ok()) << g.message();
    std::vector<OutTensor> tensors = tensors_of(*g);
    int quantised = 0;
    for (OutTensor& t : tensors) {
        if (t.ne.size() != 2 || t.ne[0] % 32 != 0) continue;
        t.data = quantize_q8_0(reinterpret_cast<const float*>(t.data.data()), t.data.size() / 4);
        t.type = 8;
        quantised++;
    }
    ASSERT_GT(quantised, 20);
    const std::string in = tmp("q8.gguf"), out = tmp("q8.svm");
    write_bytes(in, write_gguf(*g, tensors));
    ASSERT_TRUE(convert_gguf(in, out).ok());
    auto img = ModelImage::open(out);
    ASSERT_TRUE(img.ok()) << img.message();
    auto q = GgufFile::open(in);
    ASSERT_TRUE(q.ok());
    const TensorView* wq = img->find_tensor("model.layers.2.self_attn.q_proj.weight");
    const GgufTensor* src = q->find_tensor("blk.2.attn_q.weight");
    ASSERT_TRUE(wq && src);
    EXPECT_EQ(wq->spec.dtype, DType::kQ8_0);
    ASSERT_EQ(wq->size, src->size);
    EXPECT_EQ(0, std::memcmp(wq->data, src->data, src->size));
    EXPECT_EQ(img->find_tensor("model.embed_tokens.weight")->spec.dtype, DType::kQ8_0);
    // It runs, and the quantised model still starts the story the same way.
    auto dec = Decoder::create(*img);
    ASSERT_TRUE(dec.ok()) << dec.message();
    auto logits = dec->decode(1);
    ASSERT_TRUE(logits.ok());
    EXPECT_EQ(argmax(*logits, 512), 403);  // " Once"
}

TEST(ConvertGguf, RefusesWhatItCannotRepresent) {
    auto g = GgufFile::open(test::data_path("stories260K/stories260K.gguf"));
    ASSERT_TRUE(g.ok());
    auto refused = [&](const std::vector<uint8_t>& bytes, const char* expected) {
        const std::string in = tmp("bad.gguf");
        write_bytes(in, bytes);
        Status s = convert_gguf(in, tmp("bad.svm"));
        EXPECT_FALSE(s.ok()) << expected;
        EXPECT_NE(std::string(s.message()).find(expected), std::string::npos) << s.message();
    };
    std::vector<OutTensor> q4 = tensors_of(*g);
    for (OutTensor& t : q4)
        if (t.name == "blk.0.attn_q.weight") {
            t.type = 2;  // Q4_0: 18 bytes per 32 values
            t.data.resize(t.data.size() / 4 / 32 * 18);
        }
    refused(write_gguf(*g, q4), "is Q4_0; svla reads F32, F16, BF16 and Q8_0");
    refused(write_gguf(*g, tensors_of(*g), "general.architecture", "gemma"), "general.architecture is 'gemma'");
    refused(write_gguf(*g, tensors_of(*g), "tokenizer.ggml.model", "gpt2"), "tokenizer.ggml.model is 'gpt2'");
    std::vector<OutTensor> extra = tensors_of(*g);
    extra.push_back({"rope_freqs.weight", 0, {4}, std::vector<uint8_t>(16)});
    refused(write_gguf(*g, extra), "tensor 'rope_freqs.weight' is not part of a Llama decoder");
    std::vector<OutTensor> missing = tensors_of(*g);
    missing.erase(missing.begin() + 5);
    refused(write_gguf(*g, missing), "the checkpoint has no tensor for");
    std::vector<uint8_t> good = read_bytes(test::data_path("stories260K/stories260K.gguf"));
    refused(std::vector<uint8_t>(good.begin(), good.begin() + 100000), "runs past the end of the file");
    refused(std::vector<uint8_t>(good.begin(), good.begin() + 5000), "tokenizer.ggml.tokens': string");
    std::vector<uint8_t> v1 = good;
    v1[4] = 1;
    refused(v1, "GGUF version 1");
    std::vector<uint8_t> magic = good;
    magic[0] = 'X';
    refused(magic, "not a GGUF file");
}

// ---------------------------------------------------------------------------------------------------
// llama2.c checkpoints.

TEST(ConvertLlama2c, RefusesMismatchedFiles) {
    const std::vector<uint8_t> good = read_bytes(test::data_path("stories260K/stories260K.bin"));
    const std::string tok = test::data_path("stories260K/tok512.bin");
    auto refused = [&](const std::vector<uint8_t>& bytes, const std::string& tokenizer, const char* expected) {
        write_bytes(tmp("bad.bin"), bytes);
        Status s = convert_llama2c(tmp("bad.bin"), tokenizer, tmp("bad.svm"));
        EXPECT_FALSE(s.ok()) << expected;
        EXPECT_NE(std::string(s.message()).find(expected), std::string::npos) << s.message();
    };
    std::vector<uint8_t> unshared = good;
    const int32_t neg = -512;
    std::memcpy(unshared.data() + 20, &neg, 4);  // claims an unshared head the file does not hold
    refused(unshared, tok, "vocab 512 unshared");
    std::vector<uint8_t> v1 = good;
    std::memcpy(v1.data(), "24ka", 4);
    refused(v1, tok, "version 1 or 2");
    std::vector<uint8_t> heads = good;
    const int32_t seven = 7;
    std::memcpy(heads.data() + 16, &seven, 4);  // n_kv_heads 7 does not divide 8
    refused(heads, tok, "is not a multiple of arch.n_kv_heads");
    std::vector<uint8_t> tok_bytes = read_bytes(tok);
    tok_bytes.push_back(0);
    write_bytes(tmp("bad_tok.bin"), tok_bytes);
    refused(good, tmp("bad_tok.bin"), "1 bytes left after 512 tokens");
    refused(good, tmp("no_such_tokenizer.bin"), "cannot open");
}

// ---------------------------------------------------------------------------------------------------
// safetensors and Hugging Face folders.

struct StEntry {
    std::string name, dtype;
    std::vector<int64_t> shape;
    std::vector<uint8_t> data;
};

std::vector<uint8_t> safetensors_bytes(const std::vector<StEntry>& entries, json extra = json::object()) {
    json header = extra;
    uint64_t at = 0;
    for (const StEntry& e : entries) {
        header[e.name] = {{"dtype", e.dtype}, {"shape", e.shape}, {"data_offsets", {at, at + e.data.size()}}};
        at += e.data.size();
    }
    std::string text = header.dump();
    while (text.size() % 8) text += ' ';
    std::vector<uint8_t> o;
    put<uint64_t>(o, text.size());
    o.insert(o.end(), text.begin(), text.end());
    for (const StEntry& e : entries) o.insert(o.end(), e.data.begin(), e.data.end());
    return o;
}

StEntry f32_entry(const std::string& name, std::vector<int64_t> shape, float value = 0.01f) {
    int64_t n = 1;
    for (int64_t d : shape) n *= d;
    std::vector<float> v(static_cast<size_t>(n), value);
    StEntry e{name, "F32", shape, {}};
    e.data.assign(reinterpret_cast<uint8_t*>(v.data()), reinterpret_cast<uint8_t*>(v.data()) + v.size() * 4);
    return e;
}

TEST(Safetensors, ReadsTensorsAndRefusesDamage) {
    std::vector<StEntry> entries = {f32_entry("a", {2, 3}), {"b", "BF16", {4}, std::vector<uint8_t>(8, 1)}};
    const std::vector<uint8_t> good = safetensors_bytes(entries, {{"__metadata__", {{"format", "pt"}}}});
    auto f = SafetensorsFile::parse(good.data(), good.size());
    ASSERT_TRUE(f.ok()) << f.message();
    ASSERT_EQ(f->tensors().size(), 2u);
    EXPECT_EQ(f->find("a")->shape, (std::vector<int64_t>{2, 3}));
    EXPECT_EQ(f->find("b")->dtype, StDtype::kBF16);
    EXPECT_EQ(f->metadata().at("format"), "pt");
    auto spec = spec_of(*f->find("a"));
    ASSERT_TRUE(spec.ok());
    EXPECT_EQ(spec->shape.dims[1], 3);

    auto refused = [](const std::vector<uint8_t>& b, const char* expected) {
        auto r = SafetensorsFile::parse(b.data(), b.size());
        ASSERT_FALSE(r.ok()) << expected;
        EXPECT_NE(std::string(r.message()).find(expected), std::string::npos) << r.message();
    };
    refused(std::vector<uint8_t>(good.begin(), good.begin() + 4), "no header length");
    std::vector<uint8_t> huge = good;
    const uint64_t big = uint64_t(1) << 40;
    std::memcpy(huge.data(), &big, 8);
    refused(huge, "does not fit");
    std::vector<uint8_t> garbage = good;
    garbage[8] = '[';
    refused(garbage, "not a JSON object");
    refused(std::vector<uint8_t>(good.begin(), good.end() - 3), "is outside the");
    refused(safetensors_bytes({{"x", "F32", {3}, std::vector<uint8_t>(8)}}), "holds 8 bytes; 3 F32 elements take 12");
    refused(safetensors_bytes({{"x", "Q9", {1}, std::vector<uint8_t>(1)}}), "unknown dtype 'Q9'");
    refused(safetensors_bytes({{"x", "F32", {-1}, std::vector<uint8_t>(4)}}), "not an integer");
    json overlap = json::parse(R"({"p": {"dtype": "U8", "shape": [4], "data_offsets": [0, 4]},
                                   "q": {"dtype": "U8", "shape": [4], "data_offsets": [2, 6]}})");
    std::string text = overlap.dump();
    while (text.size() % 8) text += ' ';
    std::vector<uint8_t> ob;
    put<uint64_t>(ob, text.size());
    ob.insert(ob.end(), text.begin(), text.end());
    ob.resize(ob.size() + 6);
    refused(ob, "overlaps");
    const std::vector<uint8_t> fb = safetensors_bytes({f32_entry("c", {1, 1, 1, 1, 2})});
    auto f5 = SafetensorsFile::parse(fb.data(), fb.size());
    ASSERT_TRUE(f5.ok());  // the reader takes any rank; the model image takes 1..4
    EXPECT_FALSE(spec_of(f5->tensors()[0]).ok());
}

// A tiny Llama folder, changed by `edit`, converted: the converter's verdict.
Status convert_tiny_hf(const std::function<void(json&, std::vector<StEntry>&)>& edit, const ConvertOptions& options = {}) {
    json cfg = {{"model_type", "llama"}, {"hidden_size", 8}, {"intermediate_size", 16}, {"num_hidden_layers", 1},
                {"num_attention_heads", 2}, {"num_key_value_heads", 1}, {"vocab_size", 10}, {"max_position_embeddings", 16},
                {"rms_norm_eps", 1e-5}, {"rope_theta", 10000.0}, {"tie_word_embeddings", false}, {"hidden_act", "silu"}};
    std::vector<StEntry> t = {
        f32_entry("model.embed_tokens.weight", {10, 8}),
        f32_entry("model.layers.0.input_layernorm.weight", {8}, 1.0f),
        f32_entry("model.layers.0.self_attn.q_proj.weight", {8, 8}),
        f32_entry("model.layers.0.self_attn.k_proj.weight", {4, 8}),
        f32_entry("model.layers.0.self_attn.v_proj.weight", {4, 8}),
        f32_entry("model.layers.0.self_attn.o_proj.weight", {8, 8}),
        f32_entry("model.layers.0.post_attention_layernorm.weight", {8}, 1.0f),
        f32_entry("model.layers.0.mlp.gate_proj.weight", {16, 8}),
        f32_entry("model.layers.0.mlp.up_proj.weight", {16, 8}),
        f32_entry("model.layers.0.mlp.down_proj.weight", {8, 16}),
        f32_entry("model.norm.weight", {8}, 1.0f),
        f32_entry("lm_head.weight", {10, 8}),
        f32_entry("model.layers.0.self_attn.rotary_emb.inv_freq", {2}),
    };
    edit(cfg, t);
    const std::string dir = tmp("tiny_hf");
    std::filesystem::remove_all(dir);
    std::filesystem::create_directories(dir);
    std::ofstream(dir + "/config.json") << cfg.dump();
    write_bytes(dir + "/model.safetensors", safetensors_bytes(t));
    return convert_hf(dir, tmp("tiny_hf.svm"), options);
}

TEST(ConvertHf, WideningToF32KeepsTheNumbers) {
    // bf16 weights, converted as stored and widened with --f32: the same logits, bit for bit.
    auto to_bf16 = [](json&, std::vector<StEntry>& t) {
        for (StEntry& e : t) {
            if (e.dtype != "F32") continue;
            std::vector<uint8_t> h;
            for (size_t i = 0; i < e.data.size(); i += 4) {
                float f;
                std::memcpy(&f, e.data.data() + i, 4);
                f *= static_cast<float>(1 + (i / 4) % 7);  // not all equal
                const uint16_t b = f32_to_bf16(f);
                h.push_back(uint8_t(b));
                h.push_back(uint8_t(b >> 8));
            }
            e.dtype = "BF16";
            e.data = h;
        }
    };
    ASSERT_TRUE(convert_tiny_hf(to_bf16).ok());
    std::filesystem::copy_file(tmp("tiny_hf.svm"), tmp("tiny_bf16.svm"), std::filesystem::copy_options::overwrite_existing);
    ConvertOptions widen;
    widen.weights_to_f32 = true;
    ASSERT_TRUE(convert_tiny_hf(to_bf16, widen).ok());
    auto a = ModelImage::open(tmp("tiny_bf16.svm"));
    auto b = ModelImage::open(tmp("tiny_hf.svm"));
    ASSERT_TRUE(a.ok() && b.ok());
    EXPECT_EQ(a->find_tensor("model.layers.0.mlp.up_proj.weight")->spec.dtype, DType::kBF16);
    EXPECT_EQ(b->find_tensor("model.layers.0.mlp.up_proj.weight")->spec.dtype, DType::kF32);
    EXPECT_EQ(a->find_tensor("model.norm.weight")->spec.dtype, DType::kF32);
    auto da = Decoder::create(*a);
    auto db = Decoder::create(*b);
    ASSERT_TRUE(da.ok() && db.ok());
    for (int32_t tok : {1, 5, 9, 2}) {
        auto la = da->decode(tok);
        auto lb = db->decode(tok);
        ASSERT_TRUE(la.ok() && lb.ok());
        EXPECT_EQ(std::vector<float>(*la, *la + 10), std::vector<float>(*lb, *lb + 10));
    }
}

TEST(ConvertHf, ConvertsATinyLlamaAndRefusesWhatItCannotRun) {
    ASSERT_TRUE(convert_tiny_hf([](json&, std::vector<StEntry>&) {}).ok());
    auto img = ModelImage::open(tmp("tiny_hf.svm"));
    ASSERT_TRUE(img.ok());
    EXPECT_EQ(*img->get_string("rope.layout"), "half_split");
    EXPECT_EQ(img->find_tensor("model.layers.0.self_attn.rotary_emb.inv_freq"), nullptr);
    EXPECT_TRUE(Decoder::create(*img).ok());
    EXPECT_EQ(*img->get_string("rope.scaling"), "none");

    // rope_scaling as Emu3 applies it is kept (rope_scaling_torch_test checks the numbers).
    ASSERT_TRUE(convert_tiny_hf([](json& c, auto&) { c["rope_scaling"] = {{"type", "dynamic"}, {"factor", 2.0}}; }).ok());
    auto scaled = ModelImage::open(tmp("tiny_hf.svm"));
    ASSERT_TRUE(scaled.ok());
    EXPECT_EQ(*scaled->get_string("rope.scaling"), "dynamic");
    EXPECT_EQ(*scaled->get_f32("rope.scaling_factor"), 2.0f);
    auto scaled_config = LlamaConfig::from_image(*scaled);
    ASSERT_TRUE(scaled_config.ok()) << scaled_config.message();
    EXPECT_EQ(scaled_config->rope_scaling, RopeScaling::kDynamic);

    struct Case {
        const char* expected;
        std::function<void(json&, std::vector<StEntry>&)> edit;
    };
    const std::vector<Case> cases = {
        {"model_type is 'gpt2'", [](json& c, auto&) { c["model_type"] = "gpt2"; }},
        {"rope_scaling.type is \"yarn\"", [](json& c, auto&) { c["rope_scaling"] = {{"type", "yarn"}, {"factor", 2.0}}; }},
        {"rope_scaling.factor is 1.0", [](json& c, auto&) { c["rope_scaling"] = {{"type", "dynamic"}, {"factor", 1.0}}; }},
        {"attention_bias is true", [](json& c, auto&) { c["attention_bias"] = true; }},
        {"hidden_act is not silu", [](json& c, auto&) { c["hidden_act"] = "gelu"; }},
        {"config.json has no hidden_size", [](json& c, auto&) { c.erase("hidden_size"); }},
        {"is not a multiple of arch.n_kv_heads", [](json& c, auto&) { c["num_key_value_heads"] = 3; }},
        {"not part of a Llama decoder", [](json&, std::vector<StEntry>& t) { t.push_back(f32_entry("vision_tower.w", {2})); }},
        {"not part of a 1-layer Llama decoder", [](json&, std::vector<StEntry>& t) {
             t.push_back(f32_entry("model.layers.1.mlp.up_proj.weight", {16, 8}));
         }},
        {"the checkpoint has no tensor for lm_head.weight", [](json&, std::vector<StEntry>& t) { t.erase(t.begin() + 11); }},
        {"has shape [8, 9]; the configuration needs [8, 8]", [](json&, std::vector<StEntry>& t) {
             t[2] = f32_entry("model.layers.0.self_attn.q_proj.weight", {8, 9});
         }},
        {"is I64; svla takes", [](json&, std::vector<StEntry>& t) {
             t[2] = {"model.layers.0.self_attn.q_proj.weight", "I64", {8, 8}, std::vector<uint8_t>(512)};
         }},
    };
    for (const Case& c : cases) {
        Status s = convert_tiny_hf(c.edit);
        EXPECT_FALSE(s.ok()) << c.expected;
        EXPECT_NE(std::string(s.message()).find(c.expected), std::string::npos) << s.message();
    }
}

TEST(FuzzSeeds, AreValidInputsOfTheirParsers) {
    const std::vector<uint8_t> g = read_bytes(test::repo_root() + "/tests/fuzz/corpus/gguf/tiny.gguf");
    auto gguf = GgufFile::parse(g.data(), g.size());
    ASSERT_TRUE(gguf.ok()) << gguf.message();
    EXPECT_EQ(gguf->tensors().size(), 2u);
    EXPECT_EQ(gguf->tensors()[1].ggml_type, 8u);
    const std::vector<uint8_t> st = read_bytes(test::repo_root() + "/tests/fuzz/corpus/safetensors/tiny.safetensors");
    auto f = SafetensorsFile::parse(st.data(), st.size());
    ASSERT_TRUE(f.ok()) << f.message();
    EXPECT_EQ(f->tensors().size(), 2u);
}

}  // namespace
}  // namespace svla::tools
