// tiktoken (npm: the WASM build of OpenAI's Rust tiktoken) set up as Emu3Tokenizer is
// (Emu3: emu3/mllm/tokenization_emu3.py): Qwen's ranks and split pattern, Emu3's special tokens from
// 151643 (endoftext, im_start, im_end, extra_0..204, image token/start/end, 32 768 visual tokens).
// Shared by tiktoken_peer.mjs and the policy's prompt peers.
//
//   node emu3_tiktoken.mjs "put the bowl on the plate" ...   prints one JSON id list per argument
//   (NFC-normalised first, allowed_special = "all")
import { Tiktoken } from "tiktoken/lite";
import fs from "node:fs";
import path from "node:path";
import { fileURLToPath } from "node:url";

const here = path.dirname(fileURLToPath(import.meta.url));
export const defaultRanks = path.resolve(here, "../data/qwen_tiktoken/qwen.tiktoken");

const PAT_STR =
  "(?i:'s|'t|'re|'ve|'m|'ll|'d)|[^\\r\\n\\p{L}\\p{N}]?\\p{L}+|\\p{N}| ?[^\\s\\p{L}\\p{N}]+[\\r\\n]*|\\s*[\\r\\n]+|\\s+(?!\\S)|\\s+";

export function emu3Encoding(ranksPath = defaultRanks) {
  const specials = {};
  let next = 151643;
  for (const s of ["<|endoftext|>", "<|im_start|>", "<|im_end|>"]) specials[s] = next++;
  for (let k = 0; k < 205; k++) specials[`<|extra_${k}|>`] = next++;
  for (const s of ["<|image token|>", "<|image start|>", "<|image end|>"]) specials[s] = next++;
  for (let n = 0; n < 32768; n++) specials[`<|visual token ${String(n).padStart(6, "0")}|>`] = next++;
  // tiktoken's own loader reads "base64 rank" lines; our copy of the file has CRLF line ends.
  const ranks = fs.readFileSync(ranksPath, "latin1").replaceAll("\r\n", "\n");
  return new Tiktoken(ranks, specials, PAT_STR);
}

if (process.argv[1] && path.resolve(process.argv[1]) === fileURLToPath(import.meta.url)) {
  const enc = emu3Encoding();
  for (const text of process.argv.slice(2)) console.log(JSON.stringify(Array.from(enc.encode(text.normalize("NFC"), "all"))));
  enc.free();
}
