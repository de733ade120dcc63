// Reading, writing and checking the vocabulary layout keys (see vocab.h).
#include "runtime/vocab.h"

#include <string_view>

#include "runtime/llama_config.h"
#include "runtime/model_image.h"
#include "runtime/text/emu3_vocab.h"

namespace svla::runtime {

namespace {

struct SpecialField {
    const char* key;
    int32_t VocabLayout::*member;
};
// Every special id the layout holds, with its key (bos/eos/pad are the decoder's own keys).
constexpr SpecialField kSpecials[] = {
    {keys::kBosId, &VocabLayout::bos}, {keys::kEosId, &VocabLayout::eos}, {keys::kPadId, &VocabLayout::pad},
    {keys::kBoiId, &VocabLayout::boi}, {keys::kEoiId, &VocabLayout::eoi}, {keys::kImgId, &VocabLayout::img},
    {keys::kEofId, &VocabLayout::eof}, {keys::kEolId, &VocabLayout::eol}, {keys::kBoaId, &VocabLayout::boa},
    {keys::kEoaId, &VocabLayout::eoa},
};

bool overlaps(int64_t a0, int64_t a1, int64_t b0, int64_t b1) { return a0 <= b1 && b0 <= a1; }  // inclusive ranges

struct IdRange {
    int64_t first, last;  // inclusive; 64-bit, so a bad base cannot wrap
};
IdRange action_range(const VocabLayout& v) {
    const int64_t far = v.action_direction == fast::LmDirection::kDown ? int64_t{v.action_base} - (int64_t{v.action_count} - 1)
                                                                        : int64_t{v.action_base};
    return {far, far + int64_t{v.action_count} - 1};
}

}  // namespace

VocabLayout VocabLayout::emu3(uint32_t fast_vocab_size) {
    namespace e = text::emu3;
    VocabLayout v;
    v.vocab_size = static_cast<int32_t>(e::kVocabSize);
    v.text_rank_count = e::kQwenRankCount;
    v.bos = e::kBos;
    v.eos = e::kEos;
    v.pad = e::kEndOfText;
    v.boi = e::kBoi;
    v.eoi = e::kEoi;
    v.img = e::kImg;
    v.eof = e::kEof;
    v.eol = e::kEol;
    v.boa = e::kBoa;
    v.eoa = e::kEoa;
    v.visual_base = e::kFirstVisual;
    v.visual_count = e::kVisualCount;
    v.action_base = e::kFastLmBase;
    v.action_direction = fast::LmDirection::kDown;
    v.action_count = fast_vocab_size;
    return v;
}

int32_t VocabLayout::action_lm_first() const { return static_cast<int32_t>(action_range(*this).first); }
int32_t VocabLayout::action_lm_last() const { return static_cast<int32_t>(action_range(*this).last); }

Result<fast::LmIdMap> VocabLayout::action_map() const {
    return fast::LmIdMap::create(action_base, action_direction, action_count);
}

Status VocabLayout::validate() const {
    if (vocab_size < 1) return Error::make(ErrorCode::kCorrupt, "%s = %d", keys::kVocabSize, vocab_size);
    if (text_rank_count < 256 || text_rank_count > static_cast<uint32_t>(vocab_size))
        return Error::make(ErrorCode::kCorrupt, "%s = %u is outside 256..%s (%d)", keys::kTextRankCount, text_rank_count,
                           keys::kVocabSize, vocab_size);
    for (const SpecialField& f : kSpecials) {
        const int32_t id = this->*f.member;
        if (id < static_cast<int32_t>(text_rank_count) || id >= vocab_size)
            return Error::make(ErrorCode::kCorrupt, "%s = %d is not a special id (%u..%d)", f.key, id, text_rank_count,
                               vocab_size - 1);
    }
    for (size_t i = 0; i < std::size(kSpecials); i++)
        for (size_t j = i + 1; j < std::size(kSpecials); j++)
            if (this->*kSpecials[i].member == this->*kSpecials[j].member && kSpecials[i].member != &VocabLayout::pad &&
                kSpecials[j].member != &VocabLayout::pad)
                return Error::make(ErrorCode::kCorrupt, "%s and %s are both %d", kSpecials[i].key, kSpecials[j].key,
                                   this->*kSpecials[i].member);
    if (visual_count < 1 || visual_base < static_cast<int32_t>(text_rank_count) ||
        int64_t{visual_base} + visual_count > vocab_size)
        return Error::make(ErrorCode::kCorrupt, "visual ids %d + 0..%u do not lie between the text ranks and the vocabulary end (%d)",
                           visual_base, visual_count, vocab_size);
    const int64_t v0 = visual_base, v1 = int64_t{visual_base} + visual_count - 1;
    for (const SpecialField& f : kSpecials)
        if (overlaps(this->*f.member, this->*f.member, v0, v1))
            return Error::make(ErrorCode::kCorrupt, "%s = %d is a visual id (%lld..%lld)", f.key, this->*f.member,
                               static_cast<long long>(v0), static_cast<long long>(v1));
    if (action_count < 1) return Error::make(ErrorCode::kCorrupt, "%s = 0", keys::kFastVocabSize);
    const auto [a0, a1] = action_range(*this);
    if (a0 < 0 || a1 >= vocab_size)
        return Error::make(ErrorCode::kCorrupt, "action ids %lld..%lld (%s %u, %u ids) leave the vocabulary 0..%d",
                           static_cast<long long>(a0), static_cast<long long>(a1), keys::kFastLmBase, action_base,
                           action_count, vocab_size - 1);
    if (overlaps(a0, a1, v0, v1))
        return Error::make(ErrorCode::kCorrupt, "action ids %lld..%lld overlap the visual ids %lld..%lld",
                           static_cast<long long>(a0), static_cast<long long>(a1), static_cast<long long>(v0),
                           static_cast<long long>(v1));
    for (const SpecialField& f : kSpecials)
        if (overlaps(this->*f.member, this->*f.member, a0, a1))
            return Error::make(ErrorCode::kCorrupt, "%s = %d is also an action id (%lld..%lld)", f.key, this->*f.member,
                               static_cast<long long>(a0), static_cast<long long>(a1));
    return {};
}

namespace {
Status read_u32(const ModelImage& img, const char* key, uint32_t* out) {
    SVLA_ASSIGN_OR_RETURN(*out, img.get_u32(key));
    return {};
}
}  // namespace

Result<VocabLayout> VocabLayout::from_image(const ModelImage& img) {
    VocabLayout v;
    SVLA_ASSIGN_OR_RETURN(uint32_t vocab, img.get_u32(keys::kVocabSize));
    if (vocab > static_cast<uint32_t>(kMaxVocab)) return Error::make(ErrorCode::kCorrupt, "%s = %u is absurd", keys::kVocabSize, vocab);
    v.vocab_size = static_cast<int32_t>(vocab);
    SVLA_TRY(read_u32(img, keys::kTextRankCount, &v.text_rank_count));
    for (const SpecialField& f : kSpecials) {
        SVLA_ASSIGN_OR_RETURN(v.*f.member, img.get_i32(f.key));
    }
    SVLA_ASSIGN_OR_RETURN(v.visual_base, img.get_i32(keys::kVisualBase));
    SVLA_TRY(read_u32(img, keys::kVisualCount, &v.visual_count));
    SVLA_ASSIGN_OR_RETURN(int32_t base, img.get_i32(keys::kFastLmBase));
    if (base < 0) return Error::make(ErrorCode::kCorrupt, "%s = %d is negative", keys::kFastLmBase, base);
    v.action_base = static_cast<uint32_t>(base);
    SVLA_ASSIGN_OR_RETURN(std::string_view dir, img.get_string(keys::kFastLmDirection));
    if (dir == "down") v.action_direction = fast::LmDirection::kDown;
    else if (dir == "up") v.action_direction = fast::LmDirection::kUp;
    else
        return Error::make(ErrorCode::kCorrupt, "%s is '%.*s', not 'down' or 'up'", keys::kFastLmDirection,
                           static_cast<int>(dir.size()), dir.data());
    SVLA_TRY(read_u32(img, keys::kFastVocabSize, &v.action_count));
    SVLA_TRY(v.validate());
    return v;
}

void VocabLayout::write_to(ModelImageWriter& w) const {
    w.set_u32(keys::kTextRankCount, text_rank_count);
    for (const SpecialField& f : kSpecials) w.set_i32(f.key, this->*f.member);
    w.set_i32(keys::kVisualBase, visual_base);
    w.set_u32(keys::kVisualCount, visual_count);
    w.set_i32(keys::kFastLmBase, static_cast<int32_t>(action_base));
    w.set_string(keys::kFastLmDirection, action_direction == fast::LmDirection::kDown ? "down" : "up");
    w.set_u32(keys::kFastVocabSize, action_count);
}

}  // namespace svla::runtime
