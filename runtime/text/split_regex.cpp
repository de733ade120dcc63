#include "runtime/text/split_regex.h"

#include <oniguruma.h>

#include <mutex>

namespace svla::runtime::text {

struct SplitRegex::Impl {
    OnigRegex regex = nullptr;
};

void SplitRegex::ImplDeleter::operator()(Impl* impl) const {
    if (impl->regex) onig_free(impl->regex);
    delete impl;
}

namespace {

void initialise_oniguruma_once() {
    static std::once_flag once;
    std::call_once(once, [] {
        OnigEncoding encodings[1] = {ONIG_ENCODING_UTF8};
        onig_initialize(encodings, 1);
    });
}

Error onig_error(int code, OnigErrorInfo* info, const char* what) {
    OnigUChar text[ONIG_MAX_ERROR_MESSAGE_LEN];
    if (info) {
        onig_error_code_to_str(text, code, info);
    } else {
        onig_error_code_to_str(text, code);
    }
    return Error::make(ErrorCode::kInternal, "%s: oniguruma error %d: %s", what, code,
                       reinterpret_cast<const char*>(text));
}

}  // namespace

Result<SplitRegex> SplitRegex::compile(std::string_view pattern) {
    initialise_oniguruma_once();
    SplitRegex re;
    re.impl_.reset(new Impl);
    OnigErrorInfo info;
    const auto* p = reinterpret_cast<const OnigUChar*>(pattern.data());
    // ONIG_SYNTAX_ONIGURUMA is what the onig crate (HF tokenizers) uses by default; in UTF-8 mode
    // \s, \p{L} and \p{N} are Unicode classes.
    int rc = onig_new(&re.impl_->regex, p, p + pattern.size(), ONIG_OPTION_NONE, ONIG_ENCODING_UTF8,
                      ONIG_SYNTAX_ONIGURUMA, &info);
    if (rc != ONIG_NORMAL) return onig_error(rc, &info, "compiling the split pattern");
    return re;
}

Status SplitRegex::scan(std::string_view text, MatchFn fn, void* ctx) const {
    const auto* str = reinterpret_cast<const OnigUChar*>(text.data());
    const OnigUChar* end = str + text.size();
    OnigRegion region;
    onig_region_init(&region);
    Status status;
    size_t pos = 0;
    while (pos < text.size()) {
        int at = onig_search(impl_->regex, str, end, str + pos, end, &region, ONIG_OPTION_NONE);
        if (at == ONIG_MISMATCH) break;
        if (at < 0) {
            status = onig_error(at, nullptr, "splitting text");
            break;
        }
        size_t begin = static_cast<size_t>(region.beg[0]);
        size_t stop = static_cast<size_t>(region.end[0]);
        fn(ctx, begin, stop);
        // None of svla's patterns matches the empty string; step past one if a pattern ever does.
        pos = stop > begin ? stop : stop + 1;
    }
    onig_region_free(&region, 0);
    return status;
}

}  // namespace svla::runtime::text
