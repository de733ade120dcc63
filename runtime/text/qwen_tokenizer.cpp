#include "runtime/text/qwen_tokenizer.h"

#include <utf8proc.h>

#include <algorithm>
#include <cstdlib>
#include <memory>

#include "runtime/text/bpe_merge.h"
#include "runtime/text/utf8.h"

namespace svla::runtime::text {

namespace {

// Largest rank file accepted (the Qwen file is 2.7 MB); keeps every offset in 32 bits.
constexpr size_t kMaxRankFileBytes = size_t{1} << 30;

int base64_value(unsigned char c) {
    if (c >= 'A' && c <= 'Z') return c - 'A';
    if (c >= 'a' && c <= 'z') return c - 'a' + 26;
    if (c >= '0' && c <= '9') return c - '0' + 52;
    if (c == '+') return 62;
    if (c == '/') return 63;
    return -1;
}

// Strict RFC 4648 base64 (standard alphabet, '=' padding, length a multiple of 4).
bool decode_base64(std::string_view in, std::string* out) {
    if (in.empty() || in.size() % 4 != 0) return false;
    for (size_t i = 0; i < in.size(); i += 4) {
        bool last = i + 4 == in.size();
        int v[4];
        for (int k = 0; k < 4; k++) {
            unsigned char c = static_cast<unsigned char>(in[i + k]);
            v[k] = (c == '=' && last && k >= 2) ? -2 : base64_value(c);
            if (v[k] == -1) return false;
        }
        if (v[0] < 0 || v[1] < 0 || (v[2] == -2 && v[3] != -2)) return false;
        out->push_back(static_cast<char>((v[0] << 2) | (v[1] >> 4)));
        if (v[2] >= 0) out->push_back(static_cast<char>(((v[1] & 15) << 4) | (v[2] >> 2)));
        if (v[3] >= 0) out->push_back(static_cast<char>(((v[2] & 3) << 6) | v[3]));
    }
    return true;
}

bool parse_rank(std::string_view s, uint32_t* out) {
    if (s.empty() || s.size() > 9) return false;
    uint32_t v = 0;
    for (char c : s) {
        if (c < '0' || c > '9') return false;
        v = v * 10 + static_cast<uint32_t>(c - '0');
    }
    *out = v;
    return true;
}

struct RankLine {
    uint32_t rank;
    uint32_t offset;  // into the decoded-bytes scratch
    uint32_t length;
    uint32_t line;
};

Status check_special_form(const SpecialToken& s) {
    std::string_view t = s.text;
    bool ok = t.size() >= 4 && t.substr(0, 2) == "<|" && t.substr(t.size() - 2) == "|>" &&
              t.substr(2, t.size() - 4).find("|>") == std::string_view::npos;
    if (!ok) {
        return Error::make(ErrorCode::kUnsupported,
                           "special token '%s' (id %u): svla matches specials of the form <|...|> with no "
                           "'|>' inside",
                           s.text.c_str(), s.id);
    }
    return {};
}

}  // namespace

Result<QwenTokenizer> QwenTokenizer::load(std::string_view file, std::span<const SpecialToken> specials) {
    if (file.size() > kMaxRankFileBytes) {
        return Error::make(ErrorCode::kCorrupt, "rank file: %zu bytes is more than the %zu accepted", file.size(),
                           kMaxRankFileBytes);
    }
    // Pass 1: decode every line into a scratch arena, so ranks may come in any order.
    std::string scratch;
    scratch.reserve(file.size());
    std::vector<RankLine> lines;
    lines.reserve(file.size() / 12);
    uint32_t line_no = 0;
    for (size_t pos = 0; pos < file.size();) {
        size_t nl = file.find('\n', pos);
        if (nl == std::string_view::npos) nl = file.size();
        std::string_view line = file.substr(pos, nl - pos);
        pos = nl + 1;
        line_no++;
        if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
        if (line.empty()) continue;  // tiktoken skips empty lines too
        size_t sp = line.find(' ');
        uint32_t rank = 0;
        size_t before = scratch.size();
        if (sp == std::string_view::npos || !decode_base64(line.substr(0, sp), &scratch) ||
            !parse_rank(line.substr(sp + 1), &rank)) {
            return Error::make(ErrorCode::kCorrupt,
                               "rank file line %u: expected '<base64 token> <decimal rank>', got '%.40s'", line_no,
                               std::string(line).c_str());
        }
        lines.push_back({rank, static_cast<uint32_t>(before), static_cast<uint32_t>(scratch.size() - before), line_no});
    }
    if (lines.empty()) return Error(ErrorCode::kCorrupt, "rank file: no tokens");

    // Pass 2: ranks must be exactly 0..N-1; tokens must be distinct.
    uint32_t n = static_cast<uint32_t>(lines.size());
    std::vector<uint32_t> line_of_rank(n, 0);
    for (uint32_t i = 0; i < n; i++) {
        const RankLine& l = lines[i];
        if (l.rank >= n) {
            return Error::make(ErrorCode::kCorrupt, "rank file line %u: rank %u, but the file has %u tokens (ranks 0..%u)",
                               l.line, l.rank, n, n - 1);
        }
        if (line_of_rank[l.rank] != 0) {
            return Error::make(ErrorCode::kCorrupt, "rank file line %u: rank %u already given on line %u", l.line,
                               l.rank, lines[line_of_rank[l.rank] - 1].line);
        }
        line_of_rank[l.rank] = i + 1;
    }
    QwenTokenizer tok;
    tok.ranks_.reserve(n, scratch.size());
    for (uint32_t rank = 0; rank < n; rank++) {
        const RankLine& l = lines[line_of_rank[rank] - 1];
        std::string_view bytes(scratch.data() + l.offset, l.length);
        if (!tok.ranks_.add(bytes)) {
            return Error::make(ErrorCode::kCorrupt, "rank file line %u: token of rank %u repeats rank %u", l.line, rank,
                               tok.ranks_.find(bytes));
        }
    }
    for (int b = 0; b < 256; b++) {
        char c = static_cast<char>(b);
        uint32_t r = tok.ranks_.find(std::string_view(&c, 1));
        if (r == ByteStringIndex::kAbsent) {
            return Error::make(ErrorCode::kCorrupt, "rank file: byte 0x%02x has no rank (byte-level BPE needs all 256)", b);
        }
        tok.byte_rank_[b] = r;
    }

    tok.vocab_size_ = n;
    tok.special_ids_.reserve(specials.size());
    for (const SpecialToken& s : specials) {
        SVLA_TRY(check_special_form(s));
        if (s.id < n) {
            return Error::make(ErrorCode::kInvalidArgument, "special token '%s': id %u is a BPE rank (ranks end at %u)",
                               s.text.c_str(), s.id, n - 1);
        }
        if (!tok.special_texts_.add(s.text)) {
            return Error::make(ErrorCode::kInvalidArgument, "special token '%s' given twice", s.text.c_str());
        }
        tok.special_ids_.push_back(s.id);
        tok.vocab_size_ = std::max(tok.vocab_size_, s.id + 1);
    }
    tok.specials_by_id_.resize(specials.size());
    for (uint32_t i = 0; i < specials.size(); i++) tok.specials_by_id_[i] = i;
    std::sort(tok.specials_by_id_.begin(), tok.specials_by_id_.end(),
              [&](uint32_t a, uint32_t b) { return tok.special_ids_[a] < tok.special_ids_[b]; });
    for (size_t i = 1; i < tok.specials_by_id_.size(); i++) {
        if (tok.special_ids_[tok.specials_by_id_[i]] == tok.special_ids_[tok.specials_by_id_[i - 1]]) {
            return Error::make(ErrorCode::kInvalidArgument, "special id %u given twice",
                               tok.special_ids_[tok.specials_by_id_[i]]);
        }
    }
    SVLA_ASSIGN_OR_RETURN(tok.split_, SplitRegex::compile(kQwenSplitPattern));
    return tok;
}

Result<QwenTokenizer> QwenTokenizer::load_emu3(std::string_view tiktoken_file) {
    std::vector<SpecialToken> specials = emu3_special_tokens();
    SVLA_ASSIGN_OR_RETURN(QwenTokenizer tok, load(tiktoken_file, specials));
    if (tok.rank_count() != emu3::kQwenRankCount) {
        return Error::make(ErrorCode::kCorrupt, "rank file has %u ranks; Emu3's specials start at %u, so it needs %u",
                           tok.rank_count(), emu3::kQwenRankCount, emu3::kQwenRankCount);
    }
    return tok;
}

Result<uint32_t> QwenTokenizer::special_id(std::string_view text) const {
    uint32_t i = special_texts_.find(text);
    if (i == ByteStringIndex::kAbsent) {
        return Error::make(ErrorCode::kNotFound, "'%.*s' is not a special token", static_cast<int>(text.size()),
                           text.data());
    }
    return special_ids_[i];
}

void QwenTokenizer::encode_piece(std::string_view piece, std::vector<uint32_t>* ids) const {
    // tiktoken: a piece that is itself a token is taken whole, before any merging.
    uint32_t whole = ranks_.find(piece);
    if (whole != ByteStringIndex::kAbsent) {
        ids->push_back(whole);
        return;
    }
    std::vector<BpeSymbol> symbols(piece.size());
    for (uint32_t i = 0; i < piece.size(); i++) {
        symbols[i] = {byte_rank_[static_cast<unsigned char>(piece[i])], i, i + 1};
    }
    std::vector<BpeMerge> pending;
    // A pair's rank is the rank of its concatenated bytes, which is also the merged token's id.
    bpe_merge(symbols, pending, [&](const BpeSymbol& l, const BpeSymbol& r) {
        uint32_t rank = ranks_.find(piece.substr(l.begin, r.end - l.begin));
        return rank == ByteStringIndex::kAbsent ? BpeMerge{} : BpeMerge{rank, rank};
    });
    for (const BpeSymbol& s : symbols) ids->push_back(s.id);
}

Status QwenTokenizer::encode_ordinary(std::string_view segment, std::vector<uint32_t>* ids) const {
    // tiktoken encodes only what the pattern matches; Qwen's pattern matches every character.
    return split_.for_each_match(
        segment, [&](size_t begin, size_t end) { encode_piece(segment.substr(begin, end - begin), ids); });
}

Status QwenTokenizer::encode(std::string_view utf8, std::vector<uint32_t>* ids) const {
    Utf8Check check = check_utf8(utf8);
    if (!check.ok()) {
        return Error::make(ErrorCode::kInvalidArgument, "text is not valid UTF-8: %s at byte %zu",
                           utf8_fault_name(check.fault), check.offset);
    }
    if (utf8.empty()) return {};
    utf8proc_uint8_t* nfc_raw = nullptr;
    utf8proc_ssize_t nfc_len = utf8proc_map(reinterpret_cast<const utf8proc_uint8_t*>(utf8.data()),
                                            static_cast<utf8proc_ssize_t>(utf8.size()), &nfc_raw,
                                            static_cast<utf8proc_option_t>(UTF8PROC_STABLE | UTF8PROC_COMPOSE));
    std::unique_ptr<utf8proc_uint8_t, decltype(&std::free)> owner(nfc_raw, &std::free);
    if (nfc_len < 0) {
        return Error::make(ErrorCode::kInvalidArgument, "NFC normalisation failed: %s", utf8proc_errmsg(nfc_len));
    }
    std::string_view text(reinterpret_cast<const char*>(nfc_raw), static_cast<size_t>(nfc_len));

    // allowed_special="all": the leftmost "<|...|>" that names a special token splits the text.
    size_t segment_start = 0;
    size_t search = 0;
    while (true) {
        size_t open = text.find("<|", search);
        size_t close = open == std::string_view::npos ? open : text.find("|>", open + 2);
        if (close == std::string_view::npos) break;
        uint32_t index = special_texts_.find(text.substr(open, close + 2 - open));
        if (index == ByteStringIndex::kAbsent) {
            search = open + 1;
            continue;
        }
        SVLA_TRY(encode_ordinary(text.substr(segment_start, open - segment_start), ids));
        ids->push_back(special_ids_[index]);
        segment_start = search = close + 2;
    }
    return encode_ordinary(text.substr(segment_start), ids);
}

Result<std::vector<uint32_t>> QwenTokenizer::encode(std::string_view utf8) const {
    std::vector<uint32_t> ids;
    SVLA_TRY(encode(utf8, &ids));
    return ids;
}

Status QwenTokenizer::decode(std::span<const uint32_t> ids, std::string* bytes) const {
    for (size_t i = 0; i < ids.size(); i++) {
        uint32_t id = ids[i];
        if (id < rank_count()) {
            bytes->append(ranks_.at(id));
            continue;
        }
        auto it = std::lower_bound(specials_by_id_.begin(), specials_by_id_.end(), id,
                                   [&](uint32_t index, uint32_t v) { return special_ids_[index] < v; });
        if (it == specials_by_id_.end() || special_ids_[*it] != id) {
            return Error::make(ErrorCode::kInvalidArgument,
                               "token %zu: id %u is neither a BPE rank (0..%u) nor a special token", i, id,
                               rank_count() - 1);
        }
        bytes->append(special_texts_.at(*it));
    }
    return {};
}

}  // namespace svla::runtime::text
