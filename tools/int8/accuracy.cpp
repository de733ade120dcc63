// See tools/int8/accuracy.h.
#include "tools/int8/accuracy.h"

#include <algorithm>
#include <climits>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <memory>

#include "runtime/decoder.h"
#include "runtime/llama2c_tokenizer.h"
#include "runtime/llama_config.h"
#include "tools/int8/int8_convert.h"

namespace svla::tools {

using namespace svla::runtime;

namespace {

int longest_prompt(const std::vector<std::vector<int32_t>>& prompts) {
    size_t n = 0;
    for (const auto& p : prompts) n = std::max(n, p.size());
    return static_cast<int>(n);
}

Result<Decoder> make_decoder(const ModelImage& img, int context, const ParallelFor& parallel) {
    DecoderOptions o;
    o.max_context = context;
    o.max_batch = 64;
    o.parallel = parallel;
    return Decoder::create(img, o);
}

// Greedy continuation of a prompt; logits_out (if given) receives the logits of every step.
Status greedy(Decoder& d, const std::vector<int32_t>& prompt, int steps, std::vector<int32_t>* tokens, std::vector<float>* logits_out) {
    SVLA_TRY(d.rewind(0));
    const int vocab = d.vocab_size();
    SVLA_ASSIGN_OR_RETURN(float* logits, d.prefill(prompt.data(), static_cast<int>(prompt.size())));
    tokens->clear();
    for (int s = 0; s < steps; s++) {
        if (logits_out) logits_out->insert(logits_out->end(), logits, logits + vocab);
        const int32_t next = quant::argmax(logits, vocab);
        tokens->push_back(next);
        if (s + 1 < steps) {
            SVLA_ASSIGN_OR_RETURN(logits, d.decode(next));
        }
    }
    return {};
}

Result<std::vector<int32_t>> parse_ids(const std::string& s, const std::string& where) {
    std::vector<int32_t> ids;
    size_t at = 0;
    while (at <= s.size()) {
        const size_t comma = s.find(',', at);
        const std::string item = s.substr(at, comma == std::string::npos ? std::string::npos : comma - at);
        char* end = nullptr;
        const long v = std::strtol(item.c_str(), &end, 10);
        if (end == item.c_str() || v < 0 || v > INT32_MAX)
            return Error::make(ErrorCode::kInvalidArgument, "%s: '%s' is not a token id", where.c_str(), item.c_str());
        ids.push_back(static_cast<int32_t>(v));
        if (comma == std::string::npos) break;
        at = comma + 1;
    }
    return ids;
}

}  // namespace

Result<std::vector<std::vector<int32_t>>> read_prompts(const std::string& path, const ModelImage& image, std::vector<std::string>* lines) {
    std::ifstream in(path);
    if (!in) return Error::make(ErrorCode::kNotFound, "cannot read prompt file %s", path.c_str());
    std::unique_ptr<Llama2cTokenizer> tok;
    if (image.find_meta(keys::kTokenizerKind)) {
        auto t = Llama2cTokenizer::from_image(image);
        if (t.ok()) tok = std::make_unique<Llama2cTokenizer>(std::move(*t));
    }
    std::vector<std::vector<int32_t>> prompts;
    int number = 0;
    for (std::string line; std::getline(in, line);) {
        number++;
        if (!line.empty() && line[0] == '#') continue;
        const std::string where = path + ":" + std::to_string(number);
        std::vector<int32_t> ids;
        if (line.rfind("ids:", 0) == 0 || !tok) {
            SVLA_ASSIGN_OR_RETURN(ids, parse_ids(line.rfind("ids:", 0) == 0 ? line.substr(4) : line, where));
        } else {
            SVLA_TRY(tok->encode(line, true, false, &ids));
        }
        if (lines) lines->push_back(line);
        prompts.push_back(std::move(ids));
    }
    if (prompts.empty()) return Error::make(ErrorCode::kInvalidArgument, "prompt file %s has no prompts", path.c_str());
    return prompts;
}

Result<AccuracyReport> measure_accuracy(const ModelImage& reference, const std::vector<std::vector<int32_t>>& prompts,
                                        const AccuracyOptions& options) {
    if (prompts.empty()) return Error::make(ErrorCode::kInvalidArgument, "accuracy: no prompts");
    for (const auto& p : prompts)
        if (p.empty()) return Error::make(ErrorCode::kInvalidArgument, "accuracy: an empty prompt");
    const int context = longest_prompt(prompts) + options.steps;
    SVLA_ASSIGN_OR_RETURN(Decoder ref, make_decoder(reference, context, options.parallel));
    const int vocab = ref.vocab_size();
    AccuracyReport report;
    std::vector<std::vector<float>> ref_logits(prompts.size());
    report.reference.resize(prompts.size());
    for (size_t i = 0; i < prompts.size(); i++)
        SVLA_TRY(greedy(ref, prompts[i], options.steps, &report.reference[i], &ref_logits[i]));

    for (quant::Scheme scheme : options.schemes) {
        const int group = quant::scheme_group(scheme);
        if (group < 0) return Error::make(ErrorCode::kInvalidArgument, "accuracy: compare int8 schemes, not %s", quant::scheme_name(scheme));
        ModelImageWriter w;
        SVLA_TRY(requantize_image(options.quantize_from ? *options.quantize_from : reference, group, &w,
                                  quant::scheme_activation_block(scheme)));
        SVLA_ASSIGN_OR_RETURN(std::vector<uint8_t> bytes, w.write_to_memory());
        SVLA_ASSIGN_OR_RETURN(ModelImage img, ModelImage::from_memory(bytes.data(), bytes.size()));
        SVLA_ASSIGN_OR_RETURN(Decoder d, make_decoder(img, context, options.parallel));
        SchemeAccuracy acc;
        acc.scheme = scheme;
        acc.image_bytes = bytes.size();
        acc.shortest_common_prefix = options.steps;
        for (size_t i = 0; i < prompts.size(); i++) {
            const std::vector<int32_t>& seq = report.reference[i];
            // Teacher forcing along the reference's tokens.
            SVLA_TRY(d.rewind(0));
            SVLA_ASSIGN_OR_RETURN(float* logits, d.prefill(prompts[i].data(), static_cast<int>(prompts[i].size())));
            for (int s = 0; s < options.steps; s++) {
                acc.logits.add(ref_logits[i].data() + static_cast<size_t>(s) * vocab, logits, vocab);
                if (s + 1 < options.steps) {
                    SVLA_ASSIGN_OR_RETURN(logits, d.decode(seq[static_cast<size_t>(s)]));
                }
            }
            // Free-running greedy.
            std::vector<int32_t> own;
            SVLA_TRY(greedy(d, prompts[i], options.steps, &own, nullptr));
            int prefix = 0;
            while (prefix < options.steps && own[static_cast<size_t>(prefix)] == seq[static_cast<size_t>(prefix)]) prefix++;
            acc.shortest_common_prefix = std::min(acc.shortest_common_prefix, prefix);
            for (int s = 0; s < options.steps; s++) acc.free_identical += own[static_cast<size_t>(s)] == seq[static_cast<size_t>(s)];
            acc.free_tokens += options.steps;
            acc.generated.push_back(std::move(own));
        }
        report.schemes.push_back(std::move(acc));
    }
    return report;
}

}  // namespace svla::tools
