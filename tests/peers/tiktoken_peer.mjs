// svla's Emu3/Qwen text tokenizer (svla-text) against tiktoken (npm: the WASM build of OpenAI's Rust
// tiktoken), configured like Emu3Tokenizer: the same 151 643 ranks, Qwen's split pattern, Emu3's special
// tokens, NFC first (String.prototype.normalize), encode(text, allowed_special="all").
//
//   node tiktoken_peer.mjs SVLA_TEXT_BINARY
//
// Corpus: the BridgeData instructions of tests/data/bridge_v1_octo_debug/episodes.json, the LIBERO- and
// CALVIN-style instructions and adversarial strings of instructions.json, and seeded random strings
// drawn from hand-picked pools (scripts, combining marks, emoji, digits, whitespace incl. U+0085,
// CR/LF runs, contractions, special-token fragments). Checks encode ids and that svla decodes its ids
// back to the NFC text. Last line: "N passed, N failed".
import { emu3Encoding } from "./emu3_tiktoken.mjs";
import { spawnSync } from "node:child_process";
import fs from "node:fs";
import path from "node:path";
import { fileURLToPath } from "node:url";

const here = path.dirname(fileURLToPath(import.meta.url));
const root = path.resolve(here, "../..");
const svlaText = process.argv[2];
const ranksPath = path.join(root, "tests/data/qwen_tiktoken/qwen.tiktoken");
const RANDOM_STRINGS = Number(process.env.SVLA_TIKTOKEN_PEER_RANDOM ?? 3000);

// --- the reference, set up like Emu3 (emu3_tiktoken.mjs)
const enc = emu3Encoding(ranksPath);

// --- the corpus
const episodes = JSON.parse(fs.readFileSync(path.join(root, "tests/data/bridge_v1_octo_debug/episodes.json"), "utf8"));
const bridge = episodes.episodes.map((e) => e.language_instruction);
const written = JSON.parse(fs.readFileSync(path.join(here, "instructions.json"), "utf8"));

function mulberry32(seed) {
  return () => {
    seed = (seed + 0x6d2b79f5) | 0;
    let t = Math.imul(seed ^ (seed >>> 15), 1 | seed);
    t = (t + Math.imul(t ^ (t >>> 7), 61 | t)) ^ t;
    return ((t ^ (t >>> 14)) >>> 0) / 4294967296;
  };
}
const rand = mulberry32(20250613);
const pick = (a) => a[Math.floor(rand() * a.length)];
const POOLS = [
  [..."abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ"],
  [..."0123456789"],
  [..." ", " ", " ", "  ", "    "],
  ["\t", "\n", "\r", "\r\n", "\n\n", "\u000b", "\u000c", "\u0085", "\u00a0", "\u1680", "\u2003", "\u2028", "\u2029", "\u202f", "\u3000", "\ufeff", "\u200b"],
  [..."!\"#$%&()*+,-./:;<=>?@[\\]^_`{|}~", "'"],
  ["'s", "'S", "'t", "'re", "'RE", "'ve", "'m", "'ll", "'LL", "'d", "'D", "\u2019s", "'\u017f", "'x"],
  [..."éèêëàâäôöûüçñßøåæœÉÀÇÑ", "\u00b5", "\u00aa", "\u00ba"],
  [..."αβγδεζηθλμπσωΑΒΓΔΩ", ..."абвгдежзийклмнопрстАБВГД"],
  [..."中文机器人抓取杯子放进抽屉", ..."ひらがなカタカナ", ..."한국어로봇"],
  [..."עברית", ..."العربية", ..."हिन्दी", ..."ไทย"],
  ["\u0301", "\u0308", "\u0327", "\u030a", "\u0323", "\u20dd", "\u093f", "\u0e31", "\u1161", "\u11a8"],
  ["\u1100", "\u1112", "e", "a", "A", "o", "n", "c", "\u212b", "\u2126", "\u212a", "\uf900", "\ufb01"],
  ["٣", "３", "²", "½", "Ⅻ", "०", "𝟙", "\u2460"],
  ["🤖", "🍎", "👍🏽", "👨‍👩‍👧", "🇩🇪", "1️⃣", "❤️", "𝔘", "𐍈", "\u{1f600}"],
  ["<|extra_198|>", "<|extra_199|>", "<|endoftext|>", "<|extra_203|>", "<|visual token 000123|>", "<|image start|>",
   "<|extra_205|>", "<|", "|>", "<|extra_1", "<|visual token 1|>", "<<|extra_0|>>"],
  ["\u0000", "\u0001", "\u007f", "\u0080", "\u009f", "\u00ad"],
];
function randomString() {
  const n = 1 + Math.floor(rand() * 24);
  let s = "";
  for (let i = 0; i < n; i++) {
    const pool = pick(POOLS);
    const k = 1 + Math.floor(rand() * 3);
    for (let j = 0; j < k; j++) s += pick(pool);
  }
  return s;
}

const sets = [
  ["bridge", bridge],
  ["libero-style", written.libero_style],
  ["calvin-style", written.calvin_style],
  ["adversarial", written.adversarial],
  ["random", Array.from({ length: RANDOM_STRINGS }, randomString)],
];

// --- run both
const all = sets.flatMap(([, strings]) => strings);
const svla = spawnSync(svlaText, ["encode", "--ranks", ranksPath], {
  input: all.map((s) => JSON.stringify(s)).join("\n") + "\n",
  maxBuffer: 1 << 28,
  encoding: "utf8",
});
const svlaIds = svla.stdout.split("\n").filter((l) => l.trim()).map((l) => JSON.parse(l));
if (svla.status !== 0 || svlaIds.length !== all.length) {
  console.error(svla.stderr);
  console.log(`FAIL svla-text encode exited ${svla.status} with ${svlaIds.length} answers to ${all.length}`);
  console.log("0 passed, 1 failed");
  process.exit(1);
}
const back = spawnSync(svlaText, ["decode", "--ranks", ranksPath], {
  input: svlaIds.map((ids) => JSON.stringify(ids)).join("\n") + "\n",
  maxBuffer: 1 << 28,
  encoding: "utf8",
});
const svlaText_ = back.stdout.split("\n").filter((l) => l.trim()).map((l) => JSON.parse(l));

let passed = 0, failed = 0, offset = 0;
const same = (a, b) => a.length === b.length && a.every((x, i) => x === b[i]);
for (const [name, strings] of sets) {
  let agree = 0, roundtrip = 0, tokens = 0;
  const shown = [];
  strings.forEach((s, i) => {
    const nfc = s.normalize("NFC");
    const ref = Array.from(enc.encode(nfc, "all"));
    const got = svlaIds[offset + i];
    tokens += ref.length;
    if (same(ref, got)) agree++;
    else if (shown.length < 3) shown.push(`${JSON.stringify(s)}: tiktoken ${JSON.stringify(ref)} svla ${JSON.stringify(got)}`);
    if (svlaText_[offset + i] === nfc) roundtrip++;
  });
  offset += strings.length;
  const ok = agree === strings.length && roundtrip === strings.length;
  ok ? passed++ : failed++;
  console.log(`${ok ? "PASS" : "FAIL"} ${name}: ${agree}/${strings.length} strings encode alike (${tokens} tokens), ` +
              `${roundtrip}/${strings.length} decode back to their NFC text`);
  for (const line of shown) console.log(`  ${line}`);
}
enc.free();
console.log(`${passed} passed, ${failed} failed`);
process.exit(failed ? 1 : 0);
