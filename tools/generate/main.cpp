// svla-generate — text from a model image, byte for byte what karpathy/llama2.c's `run` prints
// (stdout), with timing on stderr. Or, with --tokens, the logits of given token ids (for checks
// against other implementations). See docs/cli.md.
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <ctime>
#include <string>
#include <vector>

#include "kernels/kernels.h"
#include "runtime/decoder.h"
#include "runtime/llama2c_tokenizer.h"
#include "runtime/model_image.h"
#include "runtime/sampler.h"
#include "kernels/base/args.h"
#include "tools/generate/generate_text.h"

using namespace svla;
using namespace svla::runtime;

namespace {

void usage() {
    std::fprintf(stderr,
                 "usage: svla-generate --model FILE.svm [--prompt TEXT] [--steps N] [--temperature T] [--topp P] [--seed S]\n"
                 "                     [--context N] [--batch N] [--isa NAME] [--memory-report] [--prompt-token-by-token]\n"
                 "                     [--residency mapped|huge-pages]\n"
                 "       svla-generate --model FILE.svm --tokens ID,ID,... --dump-logits OUT.f32 [--mode decode|prefill|decode-after-prefill]\n"
                 "  defaults as llama2.c's run: --steps 256 (0 = context), --temperature 1.0, --topp 0.9, --seed time\n");
}

int fail(const char* what, const Error& e) {
    std::fprintf(stderr, "svla-generate: %s: %s\n", what, e.message());
    return 1;
}

bool parse_tokens(const char* s, std::vector<int32_t>* out) {
    while (*s) {
        char* end;
        const long v = std::strtol(s, &end, 10);
        if (end == s || v < INT32_MIN || v > INT32_MAX) return false;
        out->push_back(static_cast<int32_t>(v));
        s = end;
        if (*s == ',') s++;
        else if (*s) return false;
    }
    return !out->empty();
}

}  // namespace

int main(int argc, char** argv) {
    std::string model, prompt, tokens_arg, dump_path, mode = "decode", isa, residency_name;
    float temperature = 1.0f, topp = 0.9f;
    long long seed = 0;
    int steps = 256, context = 0, batch = 32;
    bool memory_report = false, token_by_token = false;
    double temperature_arg = temperature, topp_arg = topp;
    svla::Args a(argc, argv);
    while (a.more()) {
        if (a.flag("help") || std::strcmp(a.peek(), "-h") == 0) {
            usage();
            return 0;
        }
        else if (a.option("model", &model)) {}
        else if (a.option("prompt", &prompt)) {}
        else if (a.option("steps", &steps)) {}
        else if (a.option("temperature", &temperature_arg)) {}
        else if (a.option("topp", &topp_arg)) {}
        else if (a.option("seed", &seed)) {}
        else if (a.option("context", &context)) {}
        else if (a.option("batch", &batch)) {}
        else if (a.option("isa", &isa)) {}
        else if (a.option("residency", &residency_name)) {}
        else if (a.option("tokens", &tokens_arg)) {}
        else if (a.option("dump-logits", &dump_path)) {}
        else if (a.option("mode", &mode)) {}
        else if (a.flag("memory-report")) memory_report = true;
        else if (a.flag("prompt-token-by-token")) token_by_token = true;
        else (void)a.unexpected();  // recorded: a.ok() is false now
        if (!a.ok()) {
            std::fprintf(stderr, "svla-generate: %s\n", a.status().message());
            usage();
            return 2;
        }
    }
    temperature = static_cast<float>(temperature_arg);
    topp = static_cast<float>(topp_arg);
    if (model.empty()) {
        usage();
        return 2;
    }
    // run.c's clamps.
    if (seed <= 0) seed = static_cast<long long>(static_cast<unsigned int>(std::time(nullptr)));
    if (temperature < 0.0f) temperature = 0.0f;
    if (topp < 0.0f || topp > 1.0f) topp = 0.9f;
    if (steps < 0) steps = 0;

    if (!isa.empty())
        if (Status s = kernels::select_isa(isa.c_str()); !s.ok()) return fail("--isa", s.error());
    OpenOptions open_options;
    if (!residency_name.empty()) {
        auto r = parse_residency(residency_name);
        if (!r.ok()) return fail("--residency", r.error());
        open_options.residency = *r;
    }
    auto image = ModelImage::open(model, open_options);
    if (!image.ok()) return fail("loading the model", image.error());
    DecoderOptions opts;
    opts.max_context = context;
    opts.max_batch = batch;
    auto decoder = Decoder::create(*image, opts);
    if (!decoder.ok()) return fail("building the decoder", decoder.error());

    if (!tokens_arg.empty()) {
        // Logits mode: one row of vocab_size floats per token (decode) or for the last (prefill).
        std::vector<int32_t> ids;
        if (!parse_tokens(tokens_arg.c_str(), &ids)) {
            std::fprintf(stderr, "svla-generate: --tokens wants comma-separated integers\n");
            return 2;
        }
        if (dump_path.empty()) {
            std::fprintf(stderr, "svla-generate: --tokens needs --dump-logits OUT\n");
            return 2;
        }
        FILE* f = std::fopen(dump_path.c_str(), "wb");
        if (!f) {
            std::fprintf(stderr, "svla-generate: cannot create %s\n", dump_path.c_str());
            return 1;
        }
        const size_t vocab = static_cast<size_t>(decoder->vocab_size());
        int rc = 0;
        if (mode == "prefill") {
            auto logits = decoder->prefill(ids.data(), static_cast<int>(ids.size()));
            if (!logits.ok()) rc = fail("prefill", logits.error());
            else std::fwrite(*logits, sizeof(float), vocab, f);
        } else if (mode == "decode" || mode == "decode-after-prefill") {
            // decode-after-prefill: a whole-sequence pass first, then the cache forgotten and the tokens
            // decoded one by one — the reference's second generate() on a model whose RoPE table grew
            // in the first (dynamic NTK keeps the longest table's base).
            if (mode != "decode") {
                auto first = decoder->prefill(ids.data(), static_cast<int>(ids.size()));
                if (!first.ok()) rc = fail("prefill", first.error());
                else if (Status s = decoder->rewind(0); !s.ok()) rc = fail("rewind", s.error());
            }
            for (int32_t id : ids) {
                if (rc != 0) break;
                auto logits = decoder->decode(id);
                if (!logits.ok()) {
                    rc = fail("decode", logits.error());
                    break;
                }
                std::fwrite(*logits, sizeof(float), vocab, f);
            }
        } else {
            std::fprintf(stderr, "svla-generate: --mode is decode, prefill or decode-after-prefill\n");
            rc = 2;
        }
        if (std::fclose(f) != 0 && rc == 0) rc = 1;
        if (memory_report) std::fputs(decoder->memory_report().c_str(), stderr);
        return rc;
    }

    auto tokenizer = Llama2cTokenizer::from_image(*image);
    if (!tokenizer.ok()) return fail("reading the tokenizer", tokenizer.error());
    SamplerConfig sc;
    sc.temperature = temperature;
    sc.topp = topp;
    sc.seed = static_cast<uint64_t>(seed);
    auto sampler = Sampler::create(decoder->vocab_size(), sc);
    if (!sampler.ok()) return fail("sampler", sampler.error());
    svla::tools::GenerateOptions go;
    go.steps = steps;
    go.token_by_token_prompt = token_by_token;
    auto stats = svla::tools::generate_text(*decoder, *sampler, *tokenizer, prompt, go, svla::tools::stdout_sink());
    if (!stats.ok()) return fail("generating", stats.error());
    std::fprintf(stderr, "achieved tok/s: %f\n", stats->run_c_tok_per_s);
    if (stats->generated > 0 && stats->decode_seconds > 0)
        std::fprintf(stderr, "prompt %d tokens in %.3f ms, %d generated at %.1f tok/s (kernels: %s)\n", stats->prompt_tokens,
                     stats->prefill_seconds * 1e3, stats->generated, stats->generated / stats->decode_seconds,
                     kernels::isa_name(kernels::active().isa));
    if (memory_report) std::fputs(decoder->memory_report().c_str(), stderr);
    return 0;
}
