#include "runtime/fast/fast_tokenizer.h"

#include <cmath>

#include "runtime/fast/byte_level.h"
#include "runtime/fast/dct.h"
#include "runtime/fast/json_read.h"
#include "runtime/text/utf8.h"

namespace svla::runtime::fast {

using text::ByteStringIndex;

namespace {

constexpr const char* kTokenizerJson = "tokenizer.json";
constexpr const char* kProcessorJson = "processor_config.json";
// Bounds that no real FAST tokenizer comes near; they keep the arithmetic below in range.
constexpr double kMaxScale = 1e6;
constexpr int64_t kMaxAbsMinToken = int64_t{1} << 24;
constexpr uint32_t kMaxVocab = 1u << 20;
// |q| beyond this cannot be a code point offset; keeps q in int32.
constexpr double kMaxAbsCoefficient = 1 << 30;

uint64_t pair_key(uint32_t left, uint32_t right) { return (uint64_t{left} << 32) | right; }

std::string utf8_of(char32_t c) {
    std::string s;
    text::append_utf8(c, &s);
    return s;
}

}  // namespace

Status check_shape(ChunkShape shape) {
    if (shape.horizon == 0 || shape.dim == 0 || uint64_t{shape.horizon} * shape.dim > kMaxChunkValues) {
        return Error::make(ErrorCode::kInvalidArgument,
                           "chunk shape %u×%u: horizon and dim must be at least 1 and their product at most %u",
                           shape.horizon, shape.dim, kMaxChunkValues);
    }
    return {};
}

// Builds a FastTokenizer from the parsed files; a friend, so the header needs no JSON types.
struct FastTokenizerLoader {
    static Status check_pipeline(const json::Json& tj) {
        using json::member;
        SVLA_TRY(json::expect_null(tj, "normalizer", kTokenizerJson));
        const json::Json* added = member(tj, "added_tokens");
        if (added && !(added->is_array() && added->empty())) {
            return Error(ErrorCode::kUnsupported, "tokenizer.json: added_tokens must be empty for a FAST tokenizer");
        }
        const json::Json* pre = member(tj, "pre_tokenizer");
        if (!pre) return Error(ErrorCode::kUnsupported, "tokenizer.json: pre_tokenizer must be ByteLevel");
        SVLA_TRY(json::expect_setting(*pre, "type", std::string("ByteLevel"), "tokenizer.json pre_tokenizer"));
        if (!member(*pre, "type")) return Error(ErrorCode::kUnsupported, "tokenizer.json: pre_tokenizer has no type");
        SVLA_TRY(json::expect_setting(*pre, "add_prefix_space", false, "tokenizer.json pre_tokenizer"));
        SVLA_TRY(json::expect_setting(*pre, "use_regex", true, "tokenizer.json pre_tokenizer"));
        const json::Json* dec = member(tj, "decoder");
        if (!dec || !member(*dec, "type")) return Error(ErrorCode::kUnsupported, "tokenizer.json: decoder must be ByteLevel");
        SVLA_TRY(json::expect_setting(*dec, "type", std::string("ByteLevel"), "tokenizer.json decoder"));
        const json::Json* post = member(tj, "post_processor");
        if (post && !post->is_null()) {
            // ByteLevel's post-processor adds no tokens; anything else might.
            SVLA_TRY(json::expect_setting(*post, "type", std::string("ByteLevel"), "tokenizer.json post_processor"));
        }
        const json::Json* model = member(tj, "model");
        if (!model || !member(*model, "type")) return Error(ErrorCode::kCorrupt, "tokenizer.json: no model");
        const char* m = "tokenizer.json model";
        SVLA_TRY(json::expect_setting(*model, "type", std::string("BPE"), m));
        for (const char* key : {"dropout", "unk_token", "continuing_subword_prefix", "end_of_word_suffix"}) {
            SVLA_TRY(json::expect_null(*model, key, m));
        }
        for (const char* key : {"fuse_unk", "byte_fallback", "ignore_merges"}) {
            SVLA_TRY(json::expect_setting(*model, key, false, m));
        }
        return {};
    }

    static Status load_vocab(const json::Json& vocab, FastTokenizer* tok) {
        if (!vocab.is_object() || vocab.empty()) {
            return Error(ErrorCode::kCorrupt, "tokenizer.json: model.vocab must be a non-empty object");
        }
        if (vocab.size() > kMaxVocab) {
            return Error::make(ErrorCode::kCorrupt, "tokenizer.json: %zu vocab entries, more than %u", vocab.size(), kMaxVocab);
        }
        uint32_t n = static_cast<uint32_t>(vocab.size());
        std::vector<const std::string*> by_id(n, nullptr);
        size_t bytes = 0;
        for (auto it = vocab.begin(); it != vocab.end(); ++it) {
            const json::Json& v = it.value();
            int64_t id = v.is_number_integer() ? v.get<int64_t>() : -1;
            if (id < 0 || id >= n) {
                return Error::make(ErrorCode::kCorrupt, "tokenizer.json: vocab id %s of token %s: ids must be 0..%u",
                                   v.dump().c_str(), json::Json(it.key()).dump().c_str(), n - 1);
            }
            if (by_id[id]) {
                return Error::make(ErrorCode::kCorrupt, "tokenizer.json: vocab id %lld given to two tokens",
                                   static_cast<long long>(id));
            }
            by_id[id] = &it.key();
            bytes += it.key().size();
        }
        tok->vocab_.reserve(n, bytes);
        tok->decoded_offsets_.assign(1, 0);
        for (uint32_t id = 0; id < n; id++) {
            const std::string& s = *by_id[id];
            if (s.empty()) return Error::make(ErrorCode::kCorrupt, "tokenizer.json: vocab id %u is the empty string", id);
            if (!tok->vocab_.add(s)) return Error::make(ErrorCode::kInternal, "tokenizer.json: vocab string repeats");
            append_decoded_bytes(s, &tok->decoded_);
            tok->decoded_offsets_.push_back(static_cast<uint32_t>(tok->decoded_.size()));
        }
        for (int b = 0; b < 256; b++) {
            tok->byte_symbol_[b] = tok->vocab_.find(utf8_of(byte_level_char(static_cast<uint8_t>(b))));
        }
        return {};
    }

    // HF ByteLevel decoder (byte_level.rs decode_chain): each character back to its byte; a token with
    // any character outside the table contributes its own UTF-8 instead.
    static void append_decoded_bytes(std::string_view token, std::string* out) {
        std::string bytes;
        text::Utf8Decoder dec;
        for (char c : token) {
            text::Utf8Decoder::Step s = dec.push(static_cast<uint8_t>(c));
            if (!s.complete) continue;  // JSON strings are valid UTF-8, so no fault here
            int b = byte_level_byte(s.code_point);
            if (b < 0) {
                out->append(token);
                return;
            }
            bytes.push_back(static_cast<char>(b));
        }
        out->append(bytes);
    }

    static Status load_merges(const json::Json& merges, FastTokenizer* tok) {
        if (!merges.is_array()) return Error(ErrorCode::kCorrupt, "tokenizer.json: model.merges must be a list");
        tok->merges_.reserve(merges.size());
        for (size_t rank = 0; rank < merges.size(); rank++) {
            const json::Json& m = merges[rank];
            std::string left, right;
            // Two forms: "a b" (tokenizers < 0.20) and ["a", "b"].
            if (m.is_string()) {
                const std::string& s = m.get_ref<const std::string&>();
                size_t sp = s.find(' ');
                if (sp == std::string::npos || s.find(' ', sp + 1) != std::string::npos) {
                    return Error::make(ErrorCode::kCorrupt, "tokenizer.json: merge %zu '%s' is not 'left right'", rank,
                                       s.c_str());
                }
                left = s.substr(0, sp);
                right = s.substr(sp + 1);
            } else if (m.is_array() && m.size() == 2 && m[0].is_string() && m[1].is_string()) {
                left = m[0].get<std::string>();
                right = m[1].get<std::string>();
            } else {
                return Error::make(ErrorCode::kCorrupt, "tokenizer.json: merge %zu is neither 'a b' nor [a, b]", rank);
            }
            uint32_t l = tok->vocab_.find(left), r = tok->vocab_.find(right), merged = tok->vocab_.find(left + right);
            if (l == ByteStringIndex::kAbsent || r == ByteStringIndex::kAbsent || merged == ByteStringIndex::kAbsent) {
                return Error::make(ErrorCode::kCorrupt, "tokenizer.json: merge %zu (%s) uses a token not in the vocab",
                                   rank, m.dump().c_str());
            }
            // A repeated pair keeps its last rank, as HF's HashMap collect (and tokenizers.js's Map) do.
            tok->merges_.insert_or_assign(pair_key(l, r), text::BpeMerge{static_cast<uint32_t>(rank), merged});
        }
        return {};
    }

    static Status load_config(const json::Json& pj, FastTokenizer* tok) {
        SVLA_ASSIGN_OR_RETURN(double scale, json::number(pj, "scale", kProcessorJson));
        SVLA_ASSIGN_OR_RETURN(int64_t min_token, json::integer(pj, "min_token", kProcessorJson));
        SVLA_ASSIGN_OR_RETURN(int64_t vocab_size, json::integer(pj, "vocab_size", kProcessorJson));
        if (!(scale > 0 && scale <= kMaxScale)) {
            return Error::make(ErrorCode::kCorrupt, "processor_config.json: scale %g must be in (0, %g]", scale, kMaxScale);
        }
        if (min_token < -kMaxAbsMinToken || min_token > kMaxAbsMinToken) {
            return Error::make(ErrorCode::kCorrupt, "processor_config.json: min_token %lld is out of range",
                               static_cast<long long>(min_token));
        }
        if (vocab_size != tok->vocab_size()) {
            return Error::make(ErrorCode::kCorrupt, "processor_config.json: vocab_size %lld but tokenizer.json has %u tokens",
                               static_cast<long long>(vocab_size), tok->vocab_size());
        }
        tok->config_ = {scale, static_cast<int32_t>(min_token), static_cast<uint32_t>(vocab_size)};
        return {};
    }
};

Result<FastTokenizer> FastTokenizer::load(std::string_view tokenizer_json, std::string_view processor_config_json) {
    SVLA_ASSIGN_OR_RETURN(json::Json tj, json::parse(tokenizer_json, kTokenizerJson));
    SVLA_ASSIGN_OR_RETURN(json::Json pj, json::parse(processor_config_json, kProcessorJson));
    SVLA_TRY(FastTokenizerLoader::check_pipeline(tj));
    FastTokenizer tok;
    const json::Json& model = *json::member(tj, "model");
    const json::Json* vocab = json::member(model, "vocab");
    const json::Json* merges = json::member(model, "merges");
    if (!vocab || !merges) return Error(ErrorCode::kCorrupt, "tokenizer.json: model needs vocab and merges");
    SVLA_TRY(FastTokenizerLoader::load_vocab(*vocab, &tok));
    SVLA_TRY(FastTokenizerLoader::load_merges(*merges, &tok));
    SVLA_TRY(FastTokenizerLoader::load_config(pj, &tok));
    SVLA_ASSIGN_OR_RETURN(tok.split_, text::SplitRegex::compile(text::kByteLevelSplitPattern));
    return tok;
}

Status FastTokenizer::quantise(std::span<const double> chunk, ChunkShape shape, std::span<int32_t> coefficients) const {
    SVLA_TRY(check_shape(shape));
    if (chunk.size() != shape.values() || coefficients.size() != shape.values()) {
        return Error::make(ErrorCode::kInvalidArgument, "quantise: chunk has %zu values and output %zu, shape %u×%u needs %u",
                           chunk.size(), coefficients.size(), shape.horizon, shape.dim, shape.values());
    }
    for (size_t i = 0; i < chunk.size(); i++) {
        if (!std::isfinite(chunk[i])) {
            return Error::make(ErrorCode::kInvalidArgument, "chunk value [%zu][%zu] is not finite", i / shape.dim, i % shape.dim);
        }
    }
    DctBasis basis(shape.horizon);
    std::vector<double> dct(shape.values());
    basis.forward(chunk.data(), shape.dim, dct.data());
    for (size_t i = 0; i < dct.size(); i++) {
        // np.around rounds half to even; nearbyint does in the default rounding mode.
        double q = std::nearbyint(dct[i] * config_.scale);
        if (!(std::fabs(q) < kMaxAbsCoefficient)) {
            return Error::make(ErrorCode::kInvalidArgument, "DCT coefficient [k=%zu][d=%zu] is too large to encode",
                               i / shape.dim, i % shape.dim);
        }
        coefficients[i] = static_cast<int32_t>(q);
    }
    return {};
}

Status FastTokenizer::code_points(std::span<const int32_t> coefficients, std::vector<char32_t>* out) const {
    for (size_t i = 0; i < coefficients.size(); i++) {
        int64_t v = int64_t{coefficients[i]} - config_.min_token;
        if (v < 0) v = 0;  // np.maximum(q - min_token, 0); no upper clamp
        // Python's chr() rejects values above U+10FFFF and the tokenizer rejects lone surrogates.
        if (v > 0x10FFFF || (v >= 0xD800 && v <= 0xDFFF)) {
            return Error::make(ErrorCode::kInvalidArgument,
                               "coefficient %zu = %d gives code point %lld, which is not a Unicode scalar value", i,
                               coefficients[i], static_cast<long long>(v));
        }
        out->push_back(static_cast<char32_t>(v));
    }
    return {};
}

void FastTokenizer::encode_word(std::string_view word, std::vector<text::BpeSymbol>* symbols,
                                std::vector<text::BpeMerge>* pending, std::vector<uint32_t>* ids) const {
    symbols->clear();
    for (uint32_t i = 0; i < word.size(); i++) {
        uint32_t id = byte_symbol_[static_cast<unsigned char>(word[i])];
        if (id == ByteStringIndex::kAbsent) continue;  // no unk, no byte fallback: dropped (Gotcha 2)
        symbols->push_back({id, i, i + 1});
    }
    text::bpe_merge(*symbols, *pending, [&](const text::BpeSymbol& l, const text::BpeSymbol& r) {
        auto it = merges_.find(pair_key(l.id, r.id));
        return it == merges_.end() ? text::BpeMerge{} : it->second;
    });
    for (const text::BpeSymbol& s : *symbols) ids->push_back(s.id);
}

Status FastTokenizer::encode_code_points(std::span<const char32_t> code_points, std::vector<uint32_t>* ids) const {
    std::string text;
    text.reserve(code_points.size() * 2);
    for (size_t i = 0; i < code_points.size(); i++) {
        if (!text::append_utf8(code_points[i], &text)) {
            return Error::make(ErrorCode::kInvalidArgument, "code point %zu (%u) is not a Unicode scalar value", i,
                               static_cast<unsigned>(code_points[i]));
        }
    }
    std::vector<text::BpeSymbol> symbols;
    std::vector<text::BpeMerge> pending;
    // HF splits with SplitDelimiterBehavior::Isolated: matches and the text between them are words.
    // (The ByteLevel pattern matches every character, so there is never text between.)
    size_t last = 0;
    SVLA_TRY(split_.for_each_match(text, [&](size_t begin, size_t end) {
        if (begin > last) encode_word(std::string_view(text).substr(last, begin - last), &symbols, &pending, ids);
        encode_word(std::string_view(text).substr(begin, end - begin), &symbols, &pending, ids);
        last = end;
    }));
    if (last < text.size()) encode_word(std::string_view(text).substr(last), &symbols, &pending, ids);
    return {};
}

Result<std::vector<uint32_t>> FastTokenizer::encode(std::span<const double> chunk, ChunkShape shape) const {
    SVLA_TRY(check_shape(shape));
    std::vector<int32_t> q(shape.values());
    SVLA_TRY(quantise(chunk, shape, q));
    std::vector<char32_t> cps;
    SVLA_TRY(code_points(q, &cps));
    std::vector<uint32_t> ids;
    SVLA_TRY(encode_code_points(cps, &ids));
    return ids;
}

}  // namespace svla::runtime::fast
