#include "tools/generate/generate_text.h"

#include <chrono>
#include <cstdio>
#include <vector>

namespace svla::tools {

using namespace svla::runtime;

namespace {
void write_stdout(void*, const char* p, size_t n) {
    std::fwrite(p, 1, n, stdout);
    std::fflush(stdout);  // as run.c: each piece appears when it is made
}
void write_string(void* ctx, const char* p, size_t n) { static_cast<std::string*>(ctx)->append(p, n); }
double seconds_since(std::chrono::steady_clock::time_point t) {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - t).count();
}
}  // namespace

TextSink stdout_sink() { return {nullptr, write_stdout}; }
TextSink string_sink(std::string* s) { return {s, write_string}; }

Result<GenerateStats> generate_text(Decoder& decoder, Sampler& sampler, const Llama2cTokenizer& tokenizer,
                                    const std::string& prompt, const GenerateOptions& options, TextSink out) {
    GenerateStats stats;
    int steps = options.steps;
    if (steps <= 0 || steps > decoder.max_context()) steps = decoder.max_context();
    std::vector<int32_t> tokens;
    SVLA_TRY(tokenizer.encode(prompt, /*bos=*/true, /*eos=*/false, &tokens));
    const int n_prompt = static_cast<int>(tokens.size());
    stats.prompt_tokens = n_prompt;
    SVLA_TRY(decoder.rewind(0));

    const int bos = tokenizer.bos_id();
    auto emit = [&](int prev, int next) {
        const std::string_view piece = tokenizer.decode(prev, next);
        if (Llama2cTokenizer::is_safe_to_print(piece)) out.write(out.ctx, piece.data(), piece.size());
    };

    // The prompt: forward its first min(n_prompt, steps) tokens; every forward of a prompt token but
    // the last forces (and prints) the next prompt token, as run.c's loop does.
    const auto t0 = std::chrono::steady_clock::now();
    const int n_forward = n_prompt < steps ? n_prompt : steps;
    float* logits = nullptr;
    if (options.token_by_token_prompt) {
        for (int i = 0; i < n_forward; i++) {
            SVLA_ASSIGN_OR_RETURN(logits, decoder.decode(tokens[static_cast<size_t>(i)]));
        }
    } else {
        SVLA_ASSIGN_OR_RETURN(logits, decoder.prefill(tokens.data(), n_forward));
    }
    stats.prefill_seconds = seconds_since(t0);
    int pos = n_forward;
    int token = tokens[static_cast<size_t>(n_forward - 1)];
    bool stopped = false;
    for (int i = 1; i <= n_forward && i < n_prompt; i++) {
        const int next = tokens[static_cast<size_t>(i)];
        if (next == bos) {
            stopped = true;
            pos = i;
            break;
        }
        emit(tokens[static_cast<size_t>(i - 1)], next);
        token = next;
    }
    // run.c starts its clock after the first forward pass; here the first pass after the prompt.
    const auto t1 = std::chrono::steady_clock::now();
    if (!stopped && n_forward == n_prompt) {
        for (;;) {
            SVLA_ASSIGN_OR_RETURN(int next, sampler.sample(logits));
            stats.generated++;
            if (next == bos) break;
            emit(token, next);
            token = next;
            if (pos >= steps) break;
            SVLA_ASSIGN_OR_RETURN(logits, decoder.decode(token));
            pos++;
        }
    }
    out.write(out.ctx, "\n", 1);
    stats.decode_seconds = seconds_since(t1);
    stats.steps_run = pos;
    const double total = stats.prefill_seconds + stats.decode_seconds;
    if (pos > 1 && total > 0) stats.run_c_tok_per_s = (pos - 1) / total;
    return stats;
}

}  // namespace svla::tools
