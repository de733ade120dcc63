// The FAST BPE stage by an independent implementation: @huggingface/tokenizers (tokenizers.js, npm),
// loaded from the same tokenizer.json. Driven by fast_peer.py.
//
//   node fast_tokenizers_js.mjs TOKENIZER_DIR < requests.jsonl > responses.jsonl
//
// Each request line is {"encode": [code points]} -> {"ids": [...], "stock_ids": [...]}
//                   or {"decode": [ids]}         -> {"text": [code points], "stock": [code points], "valid_utf8": bool}
//
// Two documented deviations of tokenizers.js from the Rust library are corrected here, each in one place:
//  1. Its ByteLevel split regex is a JS regex, whose \s lacks U+0085 (NEL); Oniguruma's Unicode \s has it
//     (docs/model-formats.md §4.4 Gotcha 1, §4.8). We swap \s/\S for \p{White_Space}/\P{White_Space}.
//  2. Its ByteLevel decoder maps a character outside GPT-2's byte table to byte 0 (undefined in a
//     Uint8Array), where the Rust decoder (byte_level.rs decode_chain) emits the token's own UTF-8. That
//     matters for the 68 "raw-alphabet" tokens of the Bridge and CALVIN vocabularies. "text" uses the Rust
//     rule; "stock" is tokenizers.js unchanged, so the harness can count where the two differ.
import { Tokenizer } from "@huggingface/tokenizers";
import fs from "node:fs";
import readline from "node:readline";

const dir = process.argv[2];
const tokenizerJson = JSON.parse(fs.readFileSync(`${dir}/tokenizer.json`, "utf8"));
const tokenizerConfig = JSON.parse(fs.readFileSync(`${dir}/tokenizer_config.json`, "utf8"));
const tok = new Tokenizer(tokenizerJson, tokenizerConfig);
const stockTok = new Tokenizer(tokenizerJson, tokenizerConfig); // unpatched, to show what the patch changes

const pre = tok.pre_tokenizer;
if (pre.constructor.name !== "ByteLevel") throw new Error(`unexpected pre-tokenizer ${pre.constructor.name}`);
pre.pattern = new RegExp(
  pre.pattern.source.replaceAll("\\s", "\\p{White_Space}").replaceAll("\\S", "\\P{White_Space}"),
  "gu",
);

const decoder = tok.decoder;
const byteOf = decoder.byte_decoder; // character -> byte, GPT-2 table
const utf8 = new TextEncoder();
const lossy = new TextDecoder("utf-8", { fatal: false, ignoreBOM: true });
const strict = new TextDecoder("utf-8", { fatal: true, ignoreBOM: true });
const vocab = tok.model.vocab; // id -> token string

function rustBytes(ids) {
  const out = [];
  for (const id of ids) {
    const token = vocab[id];
    if (token === undefined) continue; // Rust's id_to_token gives None: the id is skipped
    const chars = [...token];
    if (chars.every((c) => byteOf[c] !== undefined)) for (const c of chars) out.push(byteOf[c]);
    else out.push(...utf8.encode(token));
  }
  return new Uint8Array(out);
}

const codePoints = (s) => [...s].map((c) => c.codePointAt(0));

const rl = readline.createInterface({ input: process.stdin, crlfDelay: Infinity });
const lines = [];
for await (const line of rl) {
  if (!line.trim()) continue;
  const req = JSON.parse(line);
  if (req.encode) {
    const text = String.fromCodePoint(...req.encode);
    lines.push(JSON.stringify({
      ids: tok.encode(text, { add_special_tokens: false }).ids,
      stock_ids: stockTok.encode(text, { add_special_tokens: false }).ids,
    }));
  } else {
    const bytes = rustBytes(req.decode);
    let valid = true;
    try { strict.decode(bytes); } catch { valid = false; }
    const known = req.decode.filter((id) => vocab[id] !== undefined);
    const stock = known.length ? tok.decode(known, { clean_up_tokenization_spaces: false }) : "";
    lines.push(JSON.stringify({ text: codePoints(lossy.decode(bytes)), stock: codePoints(stock), valid_utf8: valid }));
  }
}
process.stdout.write(lines.join("\n") + "\n");
