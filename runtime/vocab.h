// svla runtime — the layout of a vision-language-action vocabulary, as data in the model image.
//
// Emu3 (and so UniVLA and StructVLA) packs four kinds of token into one 184 622-id vocabulary
// (docs/model-formats.md §1.3, §3.1):
//   0 .. text_rank_count−1          Qwen BPE text ranks (151 643)
//   special ids                     bos 151849, boi 151852, img 151851, eof 151847, eoi 151853,
//                                   boa 151844, eoa 151845, pad 151643, eos 151850, eol 151846
//   visual_base + code              VQ code n (151854 + 0..32767)
//   action_base ∓ fast_id           FAST id i as 151642 − i, counting down from the top text rank,
//                                   over exactly the FAST vocabulary (1024 or 2048 ids)
// The converter writes these ids under the "vocab.*" and "fast.*" keys (docs/model-image.md); the
// runtime reads them back with from_image() and never hard-codes one. validate() checks that the
// pieces are inside the vocabulary and do not collide (an action id that is also a special or a
// visual id would make the logits mask and the prompt ambiguous).
#pragma once

#include <cstdint>

#include "kernels/base/status.h"
#include "runtime/fast/lm_ids.h"

namespace svla::runtime {

class ModelImage;
class ModelImageWriter;

namespace keys {
inline constexpr char kTextRankCount[] = "vocab.text_rank_count";  // [u32] ids 0..n−1 are BPE ranks
inline constexpr char kBoiId[] = "vocab.boi_id";        // [i32] image start  (<|image start|>)
inline constexpr char kEoiId[] = "vocab.eoi_id";        // [i32] image end    (<|image end|>)
inline constexpr char kImgId[] = "vocab.img_id";        // [i32] image token: the codes follow
inline constexpr char kEofId[] = "vocab.eof_id";        // [i32] end of frame
inline constexpr char kEolId[] = "vocab.eol_id";        // [i32] end of image row (Emu3 image format; unused by the policy)
inline constexpr char kBoaId[] = "vocab.boa_id";        // [i32] begin of action
inline constexpr char kEoaId[] = "vocab.eoa_id";        // [i32] end of action: generation stops here
inline constexpr char kVisualBase[] = "vocab.visual_base";    // [i32] LM id of VQ code 0
inline constexpr char kVisualCount[] = "vocab.visual_count";  // [u32] VQ codebook size
inline constexpr char kFastLmBase[] = "fast.lm_base";            // [i32] LM id of FAST id 0
inline constexpr char kFastLmDirection[] = "fast.lm_direction";  // [string] "down" (lm = base − id) | "up"
inline constexpr char kFastVocabSize[] = "fast.vocab_size";      // [u32] FAST ids, = the tokenizer's vocab
}  // namespace keys

struct VocabLayout {
    int32_t vocab_size = 0;        // arch.vocab_size
    uint32_t text_rank_count = 0;  // ids 0 .. text_rank_count − 1
    int32_t bos = -1, eos = -1, pad = -1;
    int32_t boi = -1, eoi = -1, img = -1, eof = -1, eol = -1;
    int32_t boa = -1, eoa = -1;
    int32_t visual_base = -1;
    uint32_t visual_count = 0;
    uint32_t action_base = 0;
    fast::LmDirection action_direction = fast::LmDirection::kDown;
    uint32_t action_count = 0;     // the FAST vocabulary size

    // The layout UniVLA and StructVLA use (Emu3's tokenizer, docs/model-formats.md §1.3 and §3.1) for a FAST
    // tokenizer of `fast_vocab_size` ids. For converters; the runtime reads from_image().
    static VocabLayout emu3(uint32_t fast_vocab_size);

    static Result<VocabLayout> from_image(const ModelImage& image);
    void write_to(ModelImageWriter& w) const;
    // Ranges inside the vocabulary, specials distinct, no overlap between the text, special, visual
    // and action ranges (actions are text ranks by design: UniVLA reuses rare Qwen tokens).
    Status validate() const;

    int32_t visual_id(int32_t code) const { return visual_base + code; }
    // The [first, last] LM ids of the action tokens.
    int32_t action_lm_first() const;
    int32_t action_lm_last() const;
    Result<fast::LmIdMap> action_map() const;
};

}  // namespace svla::runtime
