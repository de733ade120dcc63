// svla-convert — builds a model image (.svm) from a llama2.c checkpoint, a GGUF file or a Hugging
// Face folder. See docs/cli.md.
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <optional>
#include <string>

#include "runtime/llama_config.h"
#include "runtime/model_image.h"
#include "quant/int8.h"
#include "kernels/base/args.h"
#include "tools/convert/convert.h"
#include "tools/int8/int8_convert.h"
#include "tools/convert/policy_convert.h"
#include "tools/synthetic/synthetic.h"
#include "tools/convert/vq_convert.h"
#include "tools/int8/smooth.h"
#include "tools/int8/accuracy.h"

namespace {
// SmoothQuant (tools/int8/smooth.h) calibrated on a prompt file, then int8.
svla::Status smooth_then_quantize(const svla::runtime::ModelImage& src, const std::string& prompts, float alpha, int group,
                                  int activation_block, const std::string& path) {
    SVLA_ASSIGN_OR_RETURN(auto calib, svla::tools::read_prompts(prompts, src));
    SVLA_ASSIGN_OR_RETURN(auto ranges, svla::tools::calibrate(src, calib, 64, {}));
    svla::runtime::ModelImageWriter smoothed;
    SVLA_TRY(svla::tools::smooth_image(src, ranges, alpha, &smoothed));
    SVLA_ASSIGN_OR_RETURN(std::vector<uint8_t> bytes, smoothed.write_to_memory());
    SVLA_ASSIGN_OR_RETURN(auto img, svla::runtime::ModelImage::from_memory(bytes.data(), bytes.size()));
    svla::runtime::ModelImageWriter out;
    SVLA_TRY(svla::tools::requantize_image(img, group, &out, activation_block));
    return out.write(path);  // while the smoothed bytes the writer reads from are alive
}

void usage() {
    std::fprintf(stderr,
                 "usage: svla-convert --llama2c FILE.bin --tokenizer TOK.bin -o OUT.svm\n"
                 "       svla-convert --gguf FILE.gguf -o OUT.svm\n"
                 "       svla-convert --hf DIR [--lora ADAPTER_DIR] [--max-position-embeddings N] -o OUT.svm\n"
                 "       svla-convert --hf DIR [--lora ADAPTER_DIR] --policy PROFILE --vq VQDIR --norm-stats FILE\n"
                 "                    [--tiktoken FILE] [--fast DIR] [--norm-stats-key KEY] [--view-size WxH]... [--vq-decoder]\n"
                 "                    [--max-position-embeddings N]  (the eval wrapper's config override: the RoPE's\n"
                 "                    max_position_embeddings; default the profile's, bridge 4400, else config.json's)\n"
                 "                    -o OUT.svm   (a StructVLA policy; profiles: %s;\n"
                 "                    tokenizers default to the bundled copies under --data; --vq-decoder: the VQ\n"
                 "                    decoder too, for planner mode (svla-plan))\n"
                 "       svla-convert --vq DIR -o OUT.svm     (Emu3-VisionTokenizer: VQ encoder, codebook and decoder)\n"
                 "       svla-convert --image IN.svm --quant SCHEME [--smooth PROMPTS [--alpha A]] -o OUT.svm\n"
                 "                   re-quantise an image; --smooth: SmoothQuant first, calibrated on PROMPTS\n"
                 "       svla-convert --synthetic PRESET [--seed N] [--data DIR] [--vq-decoder] -o OUT.svm   (random weights; presets: %s,\n"
                 "                   and policy presets %s with the real vocabulary, tokenizers from DIR (tests/data))\n"
                 "  options: --f32   widen every weight matrix to f32 (default: keep f32/f16/bf16/q8_0 as stored)\n"
                 "           --quant f32|int8|int8-g32|int8-g64|int8-g128, or any int8 one with -a32 (activations per 32 inputs)\n"
                 "                   int8: every matrix as int8 for the int8 kernels, one scale per output channel;\n"
                 "                   int8-gN: one scale per N inputs of a channel (a GGUF Q8_0 source with int8-g32\n"
                 "                   keeps its values and scales exactly); f32: as --f32. Synthetic default: int8\n",
                 svla::tools::policy_profile_names(), svla::tools::synthetic_preset_names(), svla::tools::policy_preset_names());
}
// The bundled tokenizers and norm stats: $SVLA_ROOT/tests/data when set, else ./tests/data.
std::string default_data_dir() {
    const char* root = std::getenv("SVLA_ROOT");
    return std::string(root && *root ? root : ".") + "/tests/data";
}
}  // namespace

int main(int argc, char** argv) {
    std::string llama2c, tokenizer, gguf, hf, vq, synthetic, image, out, quant, data_dir = default_data_dir();
    bool with_vq_decoder = false;  // --vq-decoder: the policy image carries the VQ decoder (planner mode)
    std::string policy, tiktoken, fast_dir, norm_stats;
    svla::tools::PolicyOverrides overrides;
    std::string smooth;
    float alpha = svla::tools::kDefaultSmoothAlpha;
    uint64_t seed = 1;
    svla::tools::ConvertOptions options;
    double alpha_arg = alpha;
    long long seed_arg = static_cast<long long>(seed);
    long long max_positions_arg = 0;
    std::string view_size;
    svla::Args a(argc, argv);
    while (a.more()) {
        const std::string word = a.peek();
        if (a.flag("help") || word == "-h") {
            usage();
            return 0;
        }
        else if (word == "-o") {
            a.next();
            if (!a.more()) {
                std::fprintf(stderr, "svla-convert: -o needs a value\n");
                return 2;
            }
            out = a.next();
        }
        else if (a.option("llama2c", &llama2c)) {}
        else if (a.option("tokenizer", &tokenizer)) {}
        else if (a.option("gguf", &gguf)) {}
        else if (a.option("hf", &hf)) {}
        else if (a.option("vq", &vq)) {}
        else if (a.flag("vq-decoder")) with_vq_decoder = true;
        else if (a.option("output", &out)) {}
        else if (a.flag("f32")) options.weights_to_f32 = true;
        else if (a.option("quant", &quant)) {}
        else if (a.option("synthetic", &synthetic)) {}
        else if (a.option("image", &image)) {}
        else if (a.option("smooth", &smooth)) {}
        else if (a.option("alpha", &alpha_arg)) {}
        else if (a.option("seed", &seed_arg)) {}
        else if (a.option("data", &data_dir)) {}
        else if (a.option("lora", &options.lora_dir)) {}
        else if (a.option("policy", &policy)) {}
        else if (a.option("tiktoken", &tiktoken)) {}
        else if (a.option("fast", &fast_dir)) {}
        else if (a.option("norm-stats", &norm_stats)) {}
        else if (a.option("norm-stats-key", &overrides.norm_stats_key)) {}
        else if (a.option("max-position-embeddings", &max_positions_arg)) {
            if (a.ok() && (max_positions_arg < 1 || max_positions_arg > svla::runtime::kMaxSeqLen)) {
                std::fprintf(stderr, "svla-convert: --max-position-embeddings %lld is not a position count (1..%d)\n",
                             max_positions_arg, svla::runtime::kMaxSeqLen);
                return 2;
            }
            overrides.max_position_embeddings = static_cast<int>(max_positions_arg);
        }
        else if (a.option("view-size", &view_size)) {
            int w = 0, h = 0;
            if (a.ok() && (std::sscanf(view_size.c_str(), "%dx%d", &w, &h) != 2 || w < 8 || h < 8)) {
                std::fprintf(stderr, "svla-convert: --view-size %s is not WxH\n", view_size.c_str());
                return 2;
            }
            overrides.view_sizes.push_back({w, h});
        }
        else (void)a.unexpected();  // recorded: a.ok() is false now
        if (!a.ok()) {
            std::fprintf(stderr, "svla-convert: %s\n", a.status().message());
            usage();
            return 2;
        }
    }
    alpha = static_cast<float>(alpha_arg);
    seed = static_cast<uint64_t>(seed_arg);
    // With --policy, --vq names the policy's VQ encoder, not an image of its own.
    const bool policy_image = !policy.empty();
    const int inputs =
        !llama2c.empty() + !gguf.empty() + !hf.empty() + (!vq.empty() && !policy_image) + !synthetic.empty() + !image.empty();
    if (inputs != 1 || out.empty() || (!llama2c.empty() && tokenizer.empty()) || (policy_image && hf.empty()) ||
        (!options.lora_dir.empty() && hf.empty()) || (!overrides.view_sizes.empty() && !policy_image && synthetic.empty())) {
        usage();
        return 2;
    }
    std::optional<svla::tools::HfCheckpoint> vq_checkpoint;  // read while the image is written
    svla::tools::PolicyAssets assets;
    svla::tools::PolicyProfile profile;
    if (policy_image) {
        auto p = svla::tools::policy_profile(policy);
        if (!p.ok() || vq.empty() || norm_stats.empty()) {
            std::fprintf(stderr, "svla-convert: %s\n", !p.ok() ? p.message() : "--policy needs --vq VQDIR and --norm-stats FILE "
                                                                 "(StructVLA's own norm_stats.json: its q01/q99 differ from UniVLA's)");
            return 2;
        }
        profile = *p;
        if (svla::Status s = svla::tools::apply_overrides(profile, overrides); !s.ok()) {
            std::fprintf(stderr, "svla-convert: %s\n", s.message());
            return 2;
        }
        assets = svla::tools::PolicyAssets::bundled(data_dir, profile);
        options.max_position_embeddings = profile.max_position_embeddings;
        if (!tiktoken.empty()) {
            assets.tiktoken = tiktoken;
        } else if (std::ifstream(hf + "/emu3.tiktoken").good()) {
            // The checkpoint's own ranks (Emu3Tokenizer's vocab_file) before the bundled Qwen copy.
            assets.tiktoken = hf + "/emu3.tiktoken";
            std::fprintf(stderr, "svla-convert: text ranks from the checkpoint's %s\n", assets.tiktoken.c_str());
        } else {
            std::fprintf(stderr, "svla-convert: %s has no emu3.tiktoken; using the bundled %s (the same count of ranks; "
                         "byte identity with emu3.tiktoken not shown, docs/tokenizers.md) — give --tiktoken to choose\n",
                         hf.c_str(), assets.tiktoken.c_str());
        }
        if (!fast_dir.empty()) assets.fast_dir = fast_dir;
        assets.norm_stats = norm_stats;
        auto ckpt = svla::tools::HfCheckpoint::open(vq);
        if (!ckpt.ok()) {
            std::fprintf(stderr, "svla-convert: %s\n", ckpt.message());
            return 1;
        }
        vq_checkpoint.emplace(std::move(*ckpt));
        options.extend = [&](svla::runtime::ModelImageWriter& w) -> svla::Status {
            SVLA_TRY(svla::tools::add_policy_parts(w, profile.config, assets));
            SVLA_ASSIGN_OR_RETURN(svla::runtime::vq::VqConfig vq_config, svla::tools::vq_config_from_json(vq_checkpoint->config()));
            SVLA_TRY(svla::tools::add_vq_encoder(*vq_checkpoint, vq_config, w));
            if (!with_vq_decoder) return {};
            return svla::tools::add_vq_decoder(*vq_checkpoint, vq_config, w);
        };
    }
    if (!policy_image && !hf.empty()) options.max_position_embeddings = overrides.max_position_embeddings;
    svla::quant::Scheme scheme = synthetic.empty() ? svla::quant::Scheme::kF32 : svla::quant::Scheme::kInt8;
    if (!quant.empty()) {
        auto parsed = svla::quant::parse_scheme(quant.c_str());
        if (!parsed.ok()) {
            std::fprintf(stderr, "svla-convert: %s\n", parsed.message());
            return 2;
        }
        scheme = *parsed;
        if (scheme == svla::quant::Scheme::kF32) options.weights_to_f32 = true;
        else {
            options.int8_group = svla::quant::scheme_group(scheme);
            options.int8_activation_block = svla::quant::scheme_activation_block(scheme);
        }
    }
    svla::Status s;
    if (!image.empty()) {
        if (options.int8_group < 0) {
            std::fprintf(stderr, "svla-convert: --image needs --quant int8|int8-g32|int8-g64|int8-g128 (optionally -a32)\n");
            return 2;
        }
        auto src = svla::runtime::ModelImage::open(image);
        if (!src.ok()) {
            std::fprintf(stderr, "svla-convert: %s\n", src.message());
            return 1;
        }
        if (smooth.empty()) {
            svla::runtime::ModelImageWriter w;
            s = svla::tools::requantize_image(*src, options.int8_group, &w, options.int8_activation_block);
            if (s.ok()) s = w.write(out);
        } else {
            s = smooth_then_quantize(*src, smooth, alpha, options.int8_group, options.int8_activation_block, out);
        }
    } else if (svla::tools::is_policy_preset(synthetic)) {
        overrides.with_vq_decoder = with_vq_decoder;
        s = svla::tools::write_policy_synthetic(synthetic, scheme, seed, data_dir, out, overrides);
    } else if (!synthetic.empty()) {
        auto config = svla::tools::synthetic_preset(synthetic);
        if (!config.ok()) {
            std::fprintf(stderr, "svla-convert: %s\n", config.message());
            return 2;
        }
        s = svla::tools::write_synthetic({synthetic, *config, scheme, seed, nullptr}, out);
    } else if (!llama2c.empty()) s = svla::tools::convert_llama2c(llama2c, tokenizer, out, options);
    else if (!gguf.empty()) s = svla::tools::convert_gguf(gguf, out, options);
    else if (!vq.empty() && !policy_image) s = svla::tools::convert_vq(vq, out);
    else s = svla::tools::convert_hf(hf, out, options);
    if (!s.ok()) {
        std::fprintf(stderr, "svla-convert: %s\n", s.message());
        return 1;
    }
    auto img = svla::runtime::ModelImage::open(out);  // read back: what was written must load
    if (!img.ok()) {
        std::fprintf(stderr, "svla-convert: the written image does not load: %s\n", img.message());
        return 1;
    }
    std::fprintf(stderr, "svla-convert: wrote %s (%zu tensors, %llu bytes)\n", out.c_str(), img->tensors().size(),
                 static_cast<unsigned long long>(img->file_size()));
    return 0;
}
