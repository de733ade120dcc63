// The StructVLA video prompt (see prompt.h).
#include "runtime/prompt.h"

#include <cstring>

namespace svla::runtime {

Result<PromptBuilder> PromptBuilder::create(const VocabLayout& vocab, std::span<const ImageBlockSpec> views) {
    SVLA_TRY(vocab.validate());
    if (views.empty() || views.size() > kPromptMaxViews)
        return Error::make(ErrorCode::kInvalidArgument, "a prompt has 1..%d views, not %zu", kPromptMaxViews, views.size());
    PromptBuilder b;
    b.vocab_ = vocab;
    b.n_views_ = static_cast<int>(views.size());
    for (size_t v = 0; v < views.size(); v++) {
        const ImageBlockSpec& s = views[v];
        if (s.code_height < 1 || s.code_width < 1 || s.code_height > 4096 || s.code_width > 4096)
            return Error::make(ErrorCode::kInvalidArgument, "view %zu: a %d×%d code grid", v, s.code_height, s.code_width);
        if (s.meta_ids.empty()) return Error::make(ErrorCode::kInvalidArgument, "view %zu: no ids for its \"1*H*W\" text", v);
        for (int32_t id : s.meta_ids)
            if (id < 0 || id >= static_cast<int32_t>(vocab.text_rank_count))
                return Error::make(ErrorCode::kInvalidArgument, "view %zu: meta text id %d is not a text rank", v, id);
        b.views_[v] = s;
    }
    return b;
}

int PromptBuilder::image_block_length(int view) const {
    const ImageBlockSpec& s = views_[view];
    return 1 + static_cast<int>(s.meta_ids.size()) + 1 + s.codes() + 2;  // boi meta img codes eof eoi
}

int PromptBuilder::observation_length() const {
    int n = 1;  // boa
    for (int v = 0; v < n_views_; v++) n += image_block_length(v);
    return n;
}

int64_t PromptBuilder::prompt_length(std::span<const int32_t> instruction, std::span<const PromptObservation> window) const {
    int64_t n = static_cast<int64_t>(instruction.size()) + static_cast<int64_t>(window.size()) * observation_length();
    for (size_t i = 0; i + 1 < window.size(); i++) n += static_cast<int64_t>(window[i].generated.size());
    return n;
}

Status PromptBuilder::write_observation(const PromptObservation& obs, std::span<int32_t> out) const {
    if (out.size() < static_cast<size_t>(observation_length()))
        return Error::make(ErrorCode::kOutOfMemory, "an observation needs %d ids, %zu left", observation_length(), out.size());
    int32_t* p = out.data();
    for (int v = 0; v < n_views_; v++) {
        const ImageBlockSpec& s = views_[v];
        const int32_t* codes = obs.codes[v];
        if (!codes) return Error::make(ErrorCode::kInvalidArgument, "view %d has no codes", v);
        *p++ = vocab_.boi;
        for (int32_t id : s.meta_ids) *p++ = id;
        *p++ = vocab_.img;
        for (int i = 0; i < s.codes(); i++) {
            if (codes[i] < 0 || static_cast<uint32_t>(codes[i]) >= vocab_.visual_count)
                return Error::make(ErrorCode::kCorrupt, "view %d code %d is %d, outside the codebook 0..%u", v, i, codes[i],
                                   vocab_.visual_count - 1);
            *p++ = vocab_.visual_id(codes[i]);
        }
        *p++ = vocab_.eof;
        *p++ = vocab_.eoi;
    }
    *p++ = vocab_.boa;
    return {};
}

Result<int> PromptBuilder::build(std::span<const int32_t> instruction, std::span<const PromptObservation> window,
                                 std::span<int32_t> out) const {
    const int64_t need = prompt_length(instruction, window);
    if (need > static_cast<int64_t>(out.size()))
        return Error::make(ErrorCode::kOutOfMemory, "the prompt has %lld ids; the buffer holds %zu", static_cast<long long>(need),
                           out.size());
    if (window.empty()) return Error(ErrorCode::kInvalidArgument, "a prompt needs at least one observation");
    size_t at = instruction.size();
    std::memcpy(out.data(), instruction.data(), instruction.size() * sizeof(int32_t));
    for (size_t i = 0; i < window.size(); i++) {
        SVLA_TRY(write_observation(window[i], out.subspan(at)));
        at += static_cast<size_t>(observation_length());
        if (i + 1 == window.size()) break;
        const std::span<const int32_t> g = window[i].generated;
        if (g.empty()) return Error::make(ErrorCode::kInvalidArgument, "observation %zu of the window has no generated ids", i);
        std::memcpy(out.data() + at, g.data(), g.size() * sizeof(int32_t));
        at += g.size();
    }
    return static_cast<int>(at);
}

}  // namespace svla::runtime
