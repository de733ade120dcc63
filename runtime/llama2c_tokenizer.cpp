// The llama2.c tokenizer: parsing, encode, decode.
#include "runtime/llama2c_tokenizer.h"

#include <cstring>

#include "runtime/llama_config.h"

namespace svla::runtime {
namespace {

// The 256 one-byte pieces a "<0xHH>" token decodes to.
struct BytePieces {
    char bytes[256];
    BytePieces() {
        for (int i = 0; i < 256; i++) bytes[i] = static_cast<char>(i);
    }
};
const BytePieces kBytePieces;

int hex_value(char c) {
    if (c >= '0' && c <= '9') return c - '0';
    if (c >= 'a' && c <= 'f') return c - 'a' + 10;
    if (c >= 'A' && c <= 'F') return c - 'A' + 10;
    return -1;
}

}  // namespace

Result<Llama2cTokenizer> Llama2cTokenizer::parse(const uint8_t* data, size_t size, int vocab_size, int bos_id, int eos_id) {
    if (vocab_size < 1 || vocab_size > kMaxVocab)
        return Error::make(ErrorCode::kInvalidArgument, "llama2.c tokenizer: vocabulary size %d", vocab_size);
    if (bos_id < 0 || bos_id >= vocab_size || eos_id < 0 || eos_id >= vocab_size)
        return Error::make(ErrorCode::kCorrupt, "llama2.c tokenizer: BOS %d / EOS %d outside the vocabulary of %d", bos_id, eos_id,
                           vocab_size);
    Llama2cTokenizer t;
    t.bos_id_ = bos_id;
    t.eos_id_ = eos_id;
    size_t at = 0;
    auto read4 = [&](void* out) {
        if (size - at < 4) return false;
        std::memcpy(out, data + at, 4);
        at += 4;
        return true;
    };
    int32_t max_len;
    if (!read4(&max_len) || max_len < 0)
        return Error::make(ErrorCode::kCorrupt, "llama2.c tokenizer: no valid max_token_length header");
    t.max_token_length_ = static_cast<uint32_t>(max_len);
    t.offsets_.reserve(static_cast<size_t>(vocab_size) + 1);
    t.scores_.reserve(static_cast<size_t>(vocab_size));
    t.offsets_.push_back(0);
    for (int i = 0; i < vocab_size; i++) {
        float score;
        int32_t len;
        if (!read4(&score) || !read4(&len))
            return Error::make(ErrorCode::kCorrupt, "llama2.c tokenizer: ends at token %d of %d (%zu bytes)", i, vocab_size, size);
        if (len < 0 || static_cast<size_t>(len) > size - at)
            return Error::make(ErrorCode::kCorrupt, "llama2.c tokenizer: token %d claims %d bytes, %zu are left", i, len, size - at);
        t.text_.append(reinterpret_cast<const char*>(data + at), static_cast<size_t>(len));
        at += static_cast<size_t>(len);
        t.offsets_.push_back(static_cast<uint32_t>(t.text_.size()));
        t.scores_.push_back(score);
    }
    if (at != size)
        return Error::make(ErrorCode::kCorrupt,
                           "llama2.c tokenizer: %zu bytes left after %d tokens (is it the tokenizer of a larger vocabulary?)",
                           size - at, vocab_size);
    for (int i = 0; i < vocab_size; i++) t.ids_.emplace(t.piece(i), i);  // emplace keeps the lowest id
    return t;
}

Result<Llama2cTokenizer> Llama2cTokenizer::from_image(const ModelImage& img) {
    SVLA_ASSIGN_OR_RETURN(std::string_view kind, img.get_string(keys::kTokenizerKind));
    if (kind != "llama2c")
        return Error::make(ErrorCode::kUnsupported, "%s is '%.*s', not llama2c", keys::kTokenizerKind, static_cast<int>(kind.size()),
                           kind.data());
    SVLA_ASSIGN_OR_RETURN(BlobView blob, img.blob(keys::kLlama2cTokenizerBlob));
    SVLA_ASSIGN_OR_RETURN(uint32_t vocab, img.get_u32(keys::kVocabSize));
    SVLA_ASSIGN_OR_RETURN(int32_t bos, img.get_i32(keys::kBosId));
    SVLA_ASSIGN_OR_RETURN(int32_t eos, img.get_i32(keys::kEosId));
    if (vocab > static_cast<uint32_t>(kMaxVocab))
        return Error::make(ErrorCode::kCorrupt, "%s = %u is absurd", keys::kVocabSize, vocab);
    auto t = parse(blob.data, static_cast<size_t>(blob.size), static_cast<int>(vocab), bos, eos);
    if (!t.ok()) return t.error().with_context("blob %s", keys::kLlama2cTokenizerBlob);
    return t;
}

std::vector<uint8_t> Llama2cTokenizer::serialize(const std::vector<std::string>& pieces, const std::vector<float>& scores) {
    std::vector<uint8_t> out;
    auto put = [&](const void* p, size_t n) { out.insert(out.end(), static_cast<const uint8_t*>(p), static_cast<const uint8_t*>(p) + n); };
    int32_t max_len = 0;
    for (const std::string& p : pieces) max_len = std::max<int32_t>(max_len, static_cast<int32_t>(p.size()));
    put(&max_len, 4);
    for (size_t i = 0; i < pieces.size(); i++) {
        const float score = i < scores.size() ? scores[i] : 0.0f;
        const int32_t len = static_cast<int32_t>(pieces[i].size());
        put(&score, 4);
        put(&len, 4);
        put(pieces[i].data(), pieces[i].size());
    }
    return out;
}

int Llama2cTokenizer::lookup(std::string_view s) const {
    auto it = ids_.find(s);
    return it == ids_.end() ? -1 : it->second;
}

Status Llama2cTokenizer::encode(std::string_view text, bool bos, bool eos, std::vector<int32_t>* out) const {
    out->clear();
    if (bos) out->push_back(bos_id_);
    if (!text.empty()) {
        const int space = lookup(" ");
        if (space < 0) return Error::make(ErrorCode::kUnsupported, "llama2.c tokenizer has no \" \" piece for the dummy prefix");
        out->push_back(space);
    }
    // One token per code point: a lead byte and up to three continuation bytes (as run.c groups them,
    // without validating), or its bytes as byte-fallback tokens when the vocabulary lacks it.
    for (size_t i = 0; i < text.size();) {
        size_t n = 1;
        while (i + n < text.size() && (static_cast<unsigned char>(text[i + n]) & 0xC0) == 0x80 && n < 4) n++;
        const int id = lookup(text.substr(i, n));
        if (id >= 0) {
            out->push_back(id);
        } else {
            for (size_t b = 0; b < n; b++) {
                const int byte_id = static_cast<unsigned char>(text[i + b]) + 3;
                if (byte_id >= vocab_size())
                    return Error::make(ErrorCode::kUnsupported, "llama2.c tokenizer has no byte-fallback token for 0x%02x",
                                       static_cast<unsigned char>(text[i + b]));
                out->push_back(byte_id);
            }
        }
        i += n;
    }
    // Merge the best-scoring adjacent pair until none merges. As in run.c the pairs include BOS and the
    // dummy prefix (the prefix merges into the first word).
    std::string pair;
    for (;;) {
        float best_score = -1e10f;
        int best_id = -1;
        size_t best_at = 0;
        for (size_t i = 0; i + 1 < out->size(); i++) {
            pair.assign(piece((*out)[i]));
            pair.append(piece((*out)[i + 1]));
            const int id = lookup(pair);
            if (id >= 0 && scores_[static_cast<size_t>(id)] > best_score) {
                best_score = scores_[static_cast<size_t>(id)];
                best_id = id;
                best_at = i;
            }
        }
        if (best_id < 0) break;
        (*out)[best_at] = best_id;
        out->erase(out->begin() + static_cast<long>(best_at) + 1);
    }
    if (eos) out->push_back(eos_id_);
    return {};
}

std::string_view Llama2cTokenizer::decode(int prev_token, int token) const {
    std::string_view p = piece(token);
    if (prev_token == bos_id_ && !p.empty() && p[0] == ' ') p.remove_prefix(1);
    if (p.size() >= 4 && p.substr(0, 3) == "<0x") {
        const int hi = hex_value(p[3]);
        if (hi >= 0) {
            const int lo = p.size() >= 5 ? hex_value(p[4]) : -1;
            const int byte = lo >= 0 ? hi * 16 + lo : hi;
            return std::string_view(&kBytePieces.bytes[byte], 1);
        }
    }
    return p;
}

bool Llama2cTokenizer::is_safe_to_print(std::string_view piece) {
    if (piece.empty()) return false;
    if (piece.size() == 1) {
        const unsigned char c = static_cast<unsigned char>(piece[0]);
        const bool printable = c >= 0x20 && c <= 0x7e;
        const bool space = c == ' ' || (c >= 0x09 && c <= 0x0d);
        return printable || space;
    }
    return true;
}

}  // namespace svla::runtime
