// Planner mode (see planner.h): the INTERLEAVE prompt, constrained generation of whole frames, the
// next frame's prefix.
#include "runtime/planner.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstring>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "runtime/decoder.h"
#include "runtime/llama_config.h"
#include "runtime/model_image.h"
#include "runtime/policy_config.h"
#include "runtime/sampler.h"
#include "runtime/text/qwen_tokenizer.h"
#include "runtime/vocab.h"

namespace svla::runtime {
namespace {

double ms_since(std::chrono::steady_clock::time_point t0) {
    return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}

std::string_view blob_text(const BlobView& b) { return {reinterpret_cast<const char*>(b.data), static_cast<size_t>(b.size)}; }

}  // namespace

struct Planner::Impl {
    PlannerOptions options;
    VocabLayout vocab;
    std::optional<text::QwenTokenizer> text;
    std::optional<Decoder> decoder;
    std::optional<TokenMask> visual;
    // "T*h*w" text ids for T = 1 .. max_header (index T).
    std::vector<std::vector<int32_t>> meta;
    int max_header = 0;
    std::vector<int32_t> instruction;  // bos + the instruction's ids, capacity reserved
    int instruction_len = 0;
    std::vector<int32_t> prompt;       // reserved for the longest prompt
    int prompt_len = 0;
    std::vector<int32_t> tail;         // the last generated id and the next frame's prefix
    std::vector<float> scratch;        // top-k: the scaled logits of the visual ids, and a copy
    std::vector<float> selected;
    PlannerTiming timing;

    int frame_codes() const { return options.code_width * options.code_height; }

    Status load_text(const ModelImage& image) {
        SVLA_ASSIGN_OR_RETURN(std::string_view kind, image.get_string(keys::kTokenizerKind));
        if (kind != kTokenizerEmu3Tiktoken)
            return Error::make(ErrorCode::kUnsupported, "%s is '%.*s'; the planner reads '%s'", keys::kTokenizerKind,
                               static_cast<int>(kind.size()), kind.data(), kTokenizerEmu3Tiktoken);
        SVLA_ASSIGN_OR_RETURN(BlobView ranks, image.blob(kTiktokenBlob));
        SVLA_ASSIGN_OR_RETURN(text::QwenTokenizer qwen, text::QwenTokenizer::load_emu3(blob_text(ranks)));
        text.emplace(std::move(qwen));
        return {};
    }

    Status tokenize_meta() {
        max_header = std::max({options.max_context_frames, options.max_frames, options.context_header_frames,
                               options.null_header_frames, 1});
        meta.resize(max_header + 1);
        for (int t = 1; t <= max_header; t++) {
            std::vector<uint32_t> ids;
            const std::string s = std::to_string(t) + "*" + std::to_string(options.code_height) + "*" +
                                  std::to_string(options.code_width);
            SVLA_TRY(text->encode(s, &ids));
            meta[t].assign(ids.begin(), ids.end());
        }
        return {};
    }

    int64_t longest_prompt() const {
        const int64_t m = static_cast<int64_t>(meta[max_header].size());
        const int64_t hw = frame_codes();
        return 1 + options.max_instruction_tokens + (3 + m + options.max_context_frames * (hw + 1)) + (2 + m);
    }

    Status plan_memory(const ModelImage& image) {
        const int64_t m = static_cast<int64_t>(meta[max_header].size());
        const int64_t per_frame = frame_codes() + 4 + m;  // the codes, eof eoi boi <meta> img
        const int64_t longest = longest_prompt() + options.max_frames * per_frame;
        if (longest > (1 << 20)) return Error::make(ErrorCode::kInvalidArgument, "a plan of %lld positions is too long", static_cast<long long>(longest));
        DecoderOptions d;
        d.max_context = static_cast<int>(longest);
        d.max_batch = options.prefill_batch;
        d.parallel = options.parallel;
        SVLA_ASSIGN_OR_RETURN(Decoder dec, Decoder::create(image, d));
        decoder.emplace(std::move(dec));
        visual.emplace(decoder->vocab_size());
        SVLA_TRY(visual->allow_range(vocab.visual_base, vocab.visual_base + static_cast<int>(vocab.visual_count)));
        SVLA_TRY(decoder->set_output_mask(&*visual));
        instruction.assign(1 + options.max_instruction_tokens, 0);
        prompt.assign(static_cast<size_t>(longest_prompt()), 0);
        tail.assign(static_cast<size_t>(5 + m), 0);
        scratch.assign(vocab.visual_count, 0.0f);
        selected.assign(vocab.visual_count, 0.0f);
        return {};
    }

    void put(int* n, int32_t id) { prompt[(*n)++] = id; }
    void put_all(int* n, const std::vector<int32_t>& ids) {
        for (int32_t id : ids) put(n, id);
    }

    // bos <instruction> boi "T*h*w" img <frames, each followed by eof> eoi boi "t*h*w" img.
    void build_prompt(const int32_t* const* context, int n_context, int frames) {
        int n = 0;
        for (int i = 0; i < instruction_len; i++) put(&n, instruction[i]);
        put(&n, vocab.boi);
        put_all(&n, meta[options.context_header_frames > 0 ? options.context_header_frames : n_context]);
        put(&n, vocab.img);
        for (int f = 0; f < n_context; f++) {
            for (int i = 0; i < frame_codes(); i++) put(&n, vocab.visual_id(context[f][i]));
            put(&n, vocab.eof);
        }
        put(&n, vocab.eoi);
        put(&n, vocab.boi);
        put_all(&n, meta[options.null_header_frames > 0 ? options.null_header_frames : frames]);
        put(&n, vocab.img);
        prompt_len = n;
    }

    // The next visual code from the logits of the visual ids.
    int32_t choose(const float* logits, XorShiftRng& rng) {
        const float* l = logits + vocab.visual_base;
        const int n = static_cast<int>(vocab.visual_count);
        if (options.sampling.greedy) {
            int best = 0;  // torch.argmax: the first of equal maxima
            for (int i = 1; i < n; i++)
                if (l[i] > l[best]) best = i;
            return best;
        }
        // Hugging Face: TemperatureLogitsWarper (scores / temperature), TopKLogitsWarper (scores below the
        // k-th largest become -inf; ties with it stay), softmax, one draw.
        for (int i = 0; i < n; i++) scratch[i] = l[i] / options.sampling.temperature;
        const int k = std::min(options.sampling.top_k, n);
        std::copy(scratch.begin(), scratch.begin() + n, selected.begin());
        std::nth_element(selected.begin(), selected.begin() + (k - 1), selected.begin() + n, std::greater<float>());
        const float kth = selected[k - 1];
        float top = -INFINITY;
        for (int i = 0; i < n; i++) top = std::max(top, scratch[i]);
        double sum = 0;
        for (int i = 0; i < n; i++) {
            const float p = scratch[i] >= kth ? std::exp(scratch[i] - top) : 0.0f;
            scratch[i] = p;
            sum += p;
        }
        const double coin = static_cast<double>(rng.next_f32()) * sum;
        double cdf = 0;
        int last = 0;
        for (int i = 0; i < n; i++) {
            if (scratch[i] <= 0.0f) continue;
            last = i;
            cdf += scratch[i];
            if (coin < cdf) return i;
        }
        return last;  // rounding: the coin at the very end
    }

    Status run(const int32_t* const* context, int n_context, int frames, int32_t* out) {
        const auto t0 = std::chrono::steady_clock::now();
        build_prompt(context, n_context, frames);
        SVLA_TRY(decoder->rewind(instruction_len));
        SVLA_ASSIGN_OR_RETURN(float* logits, decoder->prefill(prompt.data() + instruction_len, prompt_len - instruction_len));
        timing.prefill_ms = ms_since(t0);
        timing.prompt_tokens = prompt_len;
        const auto t1 = std::chrono::steady_clock::now();
        XorShiftRng rng(options.sampling.seed);
        const int hw = frame_codes();
        const std::vector<int32_t>& prefix_meta = meta[1];
        for (int f = 0; f < frames; f++) {
            for (int i = 0; i < hw; i++) {
                const int32_t code = choose(logits, rng);
                out[static_cast<size_t>(f) * hw + i] = code;
                const int32_t id = vocab.visual_id(code);
                if (i + 1 < hw) {
                    SVLA_ASSIGN_OR_RETURN(logits, decoder->decode(id));
                } else if (f + 1 < frames) {
                    // add_prefix_template(1, h, w): eof eoi boi "1*h*w" img, after the frame's last id.
                    int n = 0;
                    tail[n++] = id;
                    tail[n++] = vocab.eof;
                    tail[n++] = vocab.eoi;
                    tail[n++] = vocab.boi;
                    for (int32_t m : prefix_meta) tail[n++] = m;
                    tail[n++] = vocab.img;
                    SVLA_ASSIGN_OR_RETURN(logits, decoder->prefill(tail.data(), n));
                }
            }
        }
        timing.generate_ms = ms_since(t1);
        timing.tokens = frames * hw;
        return {};
    }
};

Planner::Planner(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
Planner::Planner(Planner&&) noexcept = default;
Planner& Planner::operator=(Planner&&) noexcept = default;
Planner::~Planner() = default;

Result<Planner> Planner::create(const ModelImage& image, const PlannerOptions& options) {
    if (options.code_width <= 0 || options.code_height <= 0 || options.code_width > 512 || options.code_height > 512)
        return Error::make(ErrorCode::kInvalidArgument, "planner: code grid %dx%d", options.code_width, options.code_height);
    if (options.max_context_frames < 1 || options.max_frames < 1 || options.max_instruction_tokens < 1)
        return Error(ErrorCode::kInvalidArgument, "planner: max_context_frames, max_frames and max_instruction_tokens must be >= 1");
    const PlannerSampling& s = options.sampling;
    if (!s.greedy && (s.top_k < 1 || !(s.temperature > 0.0f) || !std::isfinite(s.temperature)))
        return Error::make(ErrorCode::kInvalidArgument, "planner: top_k %d / temperature %g", s.top_k, static_cast<double>(s.temperature));
    auto impl = std::make_unique<Impl>();
    impl->options = options;
    SVLA_ASSIGN_OR_RETURN(impl->vocab, VocabLayout::from_image(image));
    SVLA_TRY(impl->load_text(image));
    SVLA_TRY(impl->tokenize_meta());
    SVLA_TRY(impl->plan_memory(image));
    return Planner(std::move(impl));
}

Status Planner::set_instruction(std::string_view instruction) {
    Impl& m = *impl_;
    std::vector<uint32_t> ids;
    SVLA_TRY(m.text->encode(instruction, &ids));
    if (ids.size() > static_cast<size_t>(m.options.max_instruction_tokens))
        return Error::make(ErrorCode::kInvalidArgument, "the instruction is %zu tokens; the planner was planned for %d",
                           ids.size(), m.options.max_instruction_tokens);
    // The reference tokenizes bos_token + text as one string: bos, then the text's own ids.
    m.instruction[0] = m.vocab.bos;
    for (size_t i = 0; i < ids.size(); i++) m.instruction[i + 1] = static_cast<int32_t>(ids[i]);
    m.instruction_len = static_cast<int>(ids.size()) + 1;
    SVLA_TRY(m.decoder->rewind(0));
    return m.decoder->append(m.instruction.data(), m.instruction_len);
}

Status Planner::plan(const int32_t* const* context, int n_context, int frames, int32_t* out, size_t out_codes) {
    Impl& m = *impl_;
    if (m.instruction_len == 0) return Error(ErrorCode::kState, "planner: no instruction (set_instruction)");
    if (n_context < 1 || n_context > m.options.max_context_frames)
        return Error::make(ErrorCode::kInvalidArgument, "planner: %d context frames, planned for 1..%d", n_context,
                           m.options.max_context_frames);
    if (frames < 1 || frames > m.options.max_frames)
        return Error::make(ErrorCode::kInvalidArgument, "planner: %d frames asked, planned for 1..%d", frames, m.options.max_frames);
    if (!out || out_codes < static_cast<size_t>(frames) * m.frame_codes())
        return Error::make(ErrorCode::kInvalidArgument, "planner: room for %zu codes, %d frames need %d", out_codes, frames,
                           frames * m.frame_codes());
    for (int f = 0; f < n_context; f++) {
        if (!context || !context[f]) return Error::make(ErrorCode::kInvalidArgument, "planner: context frame %d is null", f);
        for (int i = 0; i < m.frame_codes(); i++)
            if (context[f][i] < 0 || context[f][i] >= static_cast<int32_t>(m.vocab.visual_count))
                return Error::make(ErrorCode::kInvalidArgument, "planner: context frame %d code %d is %d, outside the codebook", f,
                                   i, context[f][i]);
    }
    return m.run(context, n_context, frames, out);
}

const int32_t* Planner::prompt_ids() const { return impl_->prompt.data(); }
int Planner::prompt_length() const { return impl_->prompt_len; }
const PlannerTiming& Planner::timing() const { return impl_->timing; }
const PlannerOptions& Planner::options() const { return impl_->options; }

}  // namespace svla::runtime
