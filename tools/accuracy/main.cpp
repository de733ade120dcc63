// svla-accuracy — each int8 scheme of a model against the model itself (fp32), on a prompt set.
//
//   svla-accuracy --model FP32.svm --prompts FILE [--steps N] [--schemes int8,int8-g32,...]
//                 [--threads N] [--isa NAME] [--json OUT] [--show-text]
//
// Prompt file: one prompt per line; with a llama2.c tokenizer in the image a line is text (encoded
// with BOS, as run.c does; an empty line is BOS alone), otherwise — or when it starts with "ids:" —
// comma-separated token ids. Lines starting with '#' are comments. See tools/int8/accuracy.h for
// what is measured.
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <memory>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <vector>

#include "kernels/kernels.h"
#include "runtime/llama2c_tokenizer.h"
#include "runtime/llama_config.h"
#include "runtime/thread_pool.h"
#include "kernels/base/args.h"
#include "tools/int8/accuracy.h"
#include "tools/int8/smooth.h"

namespace {

int usage() {
    std::fprintf(stderr,
                 "usage: svla-accuracy --model FILE.svm --prompts FILE [--steps N] [--schemes int8,int8-g32,…,int8-g32-a32,…]\n"
                 "                     [--threads N] [--isa NAME] [--json OUT] [--show-text] [--smooth CALIBRATION_PROMPTS [--alpha A]]\n");
    return 2;
}

}  // namespace

int main(int argc, char** argv) {
    using namespace svla;
    std::string model, prompts_path, json_path, schemes = "int8,int8-g32,int8-g64,int8-g128", isa, smooth_path;
    float alpha = tools::kDefaultSmoothAlpha;
    int threads = 1;
    bool show_text = false;
    tools::AccuracyOptions options;
    double alpha_arg = alpha;
    svla::Args a(argc, argv);
    while (a.more()) {
        if (a.option("model", &model)) {}
        else if (a.option("prompts", &prompts_path)) {}
        else if (a.option("steps", &options.steps)) {}
        else if (a.option("schemes", &schemes)) {}
        else if (a.option("threads", &threads)) {}
        else if (a.option("isa", &isa)) {}
        else if (a.option("json", &json_path)) {}
        else if (a.flag("show-text")) show_text = true;
        else if (a.option("smooth", &smooth_path)) {}
        else if (a.option("alpha", &alpha_arg)) {}
        else (void)a.unexpected();  // recorded: a.ok() is false now
        if (!a.ok()) {
            std::fprintf(stderr, "svla-accuracy: %s\n", a.status().message());
            return usage();
        }
    }
    alpha = static_cast<float>(alpha_arg);
    if (model.empty() || prompts_path.empty() || options.steps < 1) return usage();
    if (!isa.empty()) {
        if (Status s = kernels::select_isa(isa.c_str()); !s.ok()) {
            std::fprintf(stderr, "svla-accuracy: %s\n", s.message());
            return 2;
        }
    }
    options.schemes.clear();
    {
        std::stringstream in(schemes);
        std::string name;
        while (std::getline(in, name, ',')) {
            auto s = quant::parse_scheme(name.c_str());
            if (!s.ok()) {
                std::fprintf(stderr, "svla-accuracy: %s\n", s.message());
                return 2;
            }
            options.schemes.push_back(*s);
        }
    }
    auto image = runtime::ModelImage::open(model);
    if (!image.ok()) {
        std::fprintf(stderr, "svla-accuracy: %s\n", image.message());
        return 1;
    }
    std::vector<std::string> texts;
    auto prompts = tools::read_prompts(prompts_path, *image, &texts);
    if (!prompts.ok()) {
        std::fprintf(stderr, "svla-accuracy: %s\n", prompts.message());
        return 1;
    }
    std::unique_ptr<runtime::Llama2cTokenizer> tok;
    if (image->find_meta(runtime::keys::kTokenizerKind)) {
        auto t = runtime::Llama2cTokenizer::from_image(*image);
        if (t.ok()) tok = std::make_unique<runtime::Llama2cTokenizer>(std::move(*t));
    }
    auto pool = runtime::ThreadPool::create(threads);
    if (!pool.ok()) {
        std::fprintf(stderr, "svla-accuracy: %s\n", pool.message());
        return 2;
    }
    options.parallel = (*pool)->as_parallel_for();
    // --smooth: the int8 twins are quantised from a SmoothQuant-ed copy calibrated on other prompts.
    std::vector<uint8_t> smoothed_bytes;
    std::unique_ptr<runtime::ModelImage> smoothed;
    if (!smooth_path.empty()) {
        auto calib = tools::read_prompts(smooth_path, *image);
        if (!calib.ok()) {
            std::fprintf(stderr, "svla-accuracy: %s\n", calib.message());
            return 1;
        }
        auto ranges = tools::calibrate(*image, *calib, options.steps, options.parallel);
        runtime::ModelImageWriter w;
        svla::Status s = ranges.ok() ? tools::smooth_image(*image, *ranges, alpha, &w) : ranges.status();
        if (s.ok()) {
            auto bytes = w.write_to_memory();
            if (bytes.ok()) smoothed_bytes = std::move(*bytes);
            else s = bytes.status();
        }
        if (s.ok()) {
            auto img = runtime::ModelImage::from_memory(smoothed_bytes.data(), smoothed_bytes.size());
            if (img.ok()) smoothed = std::make_unique<runtime::ModelImage>(std::move(*img));
            else s = img.status();
        }
        if (!s.ok()) {
            std::fprintf(stderr, "svla-accuracy: smoothing: %s\n", s.message());
            return 1;
        }
        options.quantize_from = smoothed.get();
        std::printf("SmoothQuant: alpha %.2f, calibrated on %d rows of %s\n", static_cast<double>(alpha), ranges->rows_seen(), smooth_path.c_str());
    }
    auto report = tools::measure_accuracy(*image, *prompts, options);
    if (!report.ok()) {
        std::fprintf(stderr, "svla-accuracy: %s\n", report.message());
        return 1;
    }
    auto detok = [&](const std::vector<int32_t>& ids, int prev) {
        std::string s;
        if (!tok) return s;
        for (int32_t id : ids) {
            s += std::string(tok->decode(prev, id));
            prev = id;
        }
        return s;
    };
    std::printf("%s: %zu prompts × %d greedy steps, kernels %s\n", model.c_str(), prompts->size(), options.steps,
                kernels::isa_name(kernels::active().isa));
    std::printf("%-14s %10s %8s %12s %12s %12s %12s %14s %10s\n", "scheme", "bytes", "top-1", "max|dlogit|", "mean|dlogit|",
                "mean KL", "max KL", "free-run same", "min prefix");
    nlohmann::json out = {{"model", model}, {"prompts", prompts->size()}, {"steps", options.steps}, {"smooth", smooth_path},
                          {"smooth_alpha", smooth_path.empty() ? 0.0 : static_cast<double>(alpha)},
                          {"isa", kernels::isa_name(kernels::active().isa)}, {"schemes", nlohmann::json::array()}};
    for (const tools::SchemeAccuracy& s : report->schemes) {
        const double same = static_cast<double>(s.free_identical) / static_cast<double>(s.free_tokens);
        std::printf("%-14s %10llu %7.2f%% %12.4f %12.5f %12.3e %12.3e %13.1f%% %10d\n", quant::scheme_name(s.scheme),
                    static_cast<unsigned long long>(s.image_bytes), 100 * s.logits.top1_agreement(), s.logits.max_abs_error,
                    s.logits.mean_abs_error(), s.logits.mean_kl(), s.logits.max_kl, 100 * same, s.shortest_common_prefix);
        nlohmann::json j = {{"scheme", quant::scheme_name(s.scheme)}, {"image_bytes", s.image_bytes},
                            {"positions", s.logits.positions}, {"top1_agreement", s.logits.top1_agreement()},
                            {"max_abs_logit_error", s.logits.max_abs_error}, {"mean_abs_logit_error", s.logits.mean_abs_error()},
                            {"mean_kl", s.logits.mean_kl()}, {"max_kl", s.logits.max_kl},
                            {"free_run_identical_share", same}, {"shortest_common_prefix", s.shortest_common_prefix}};
        out["schemes"].push_back(j);
    }
    if (show_text)
        for (size_t i = 0; i < prompts->size(); i++) {
            const int last = (*prompts)[i].back();
            std::printf("\n[%zu] %s\n  f32      : %s\n", i, texts[i].c_str(), detok(report->reference[i], last).c_str());
            for (const tools::SchemeAccuracy& s : report->schemes)
                std::printf("  %-9s: %s\n", quant::scheme_name(s.scheme), detok(s.generated[i], last).c_str());
        }
    if (!json_path.empty()) {
        std::ofstream f(json_path);
        f << out.dump(2) << "\n";
        if (!f) {
            std::fprintf(stderr, "svla-accuracy: cannot write %s\n", json_path.c_str());
            return 1;
        }
    }
    return 0;
}
