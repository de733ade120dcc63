"""StructVLA's token layout (docs/model-formats.md §1.3, §1.4(b), §3.1): Qwen text ids, Emu3's specials, visual ids
151854 + code, FAST ids 151642 − fast_id; the image block; the FAST codec of the Bridge tokenizer
(fast_bridge_t5_s50: scale 50, min_token −112, 1 024 BPE ids) encode; action normalisation. The decode is
structvla_reference.py's (the reference wrapper's UniversalActionProcessor.decode), used by
reference_policy.py."""
import json
import os
import subprocess

import numpy as np
from scipy.fft import dct

import paths

BOS, PAD, BOI, IMG, EOF, EOI, BOA, EOA = 151849, 151643, 151852, 151851, 151847, 151853, 151844, 151845
VISUAL_BASE = 151854
LAST_TEXT_ID = PAD - 1  # 151642: FAST id f is the LM id 151642 − f
QWEN_DIGIT_0, QWEN_STAR = 15, 9
FAST_SCALE, FAST_MIN_TOKEN, FAST_VOCAB = 50, -112, 1024
K, D = 5, 7  # the Bridge wrapper: predict_action_frames 5, action_dim 7


def meta_ids(h, w):
    return [QWEN_STAR if ch == "*" else QWEN_DIGIT_0 + int(ch) for ch in f"1*{h}*{w}"]


def image_block(codes, h, w):
    """boi "1*H*W" img <H·W visual ids, row-major> eof eoi."""
    assert len(codes) == h * w
    return [BOI] + meta_ids(h, w) + [IMG] + [VISUAL_BASE + int(c) for c in codes] + [EOF, EOI]


def norm_bounds(path=os.path.join(paths.HERE, "norm_stats.json"), key="bridge_robot"):
    s = json.load(open(path))["norm_stats"][key]
    return np.array(s["q01"], dtype=np.float64), np.array(s["q99"], dtype=np.float64)


def normalise(a, q01, q99):
    """UniVLA / StructVLA: clip(2 (a − q01) / (q99 − q01 + 1e-8) − 1, −1, 1)."""
    return np.clip(2 * (a - q01) / (q99 - q01 + 1e-8) - 1, -1, 1)


def unnormalise(a, q01, q99):
    """The Bridge wrapper's unormalize_action: 0.5 (a + 1)(high − low) + low."""
    return 0.5 * (a + 1) * (q99 - q01) + q01


def fast_codepoints(chunk):
    """[K, D] in [-1, 1] -> FAST code points: DCT-II (orthonormal) along time, × scale, rounded, − min_token."""
    q = np.around(dct(chunk, axis=0, norm="ortho") * FAST_SCALE)
    return np.maximum(q.flatten() - FAST_MIN_TOKEN, 0).astype(int).tolist()


def fast_encode(chunks):
    """The BPE stage by @huggingface/tokenizers (npm, tests/peers/fast_tokenizers_js.mjs) -> FAST ids."""
    lines = [json.dumps({"encode": fast_codepoints(c)}) for c in chunks]
    p = subprocess.run(["node", os.path.join(paths.PEERS, "fast_tokenizers_js.mjs"), paths.FAST_DIR],
                       input="\n".join(lines) + "\n", capture_output=True, text=True, check=True)
    out = [json.loads(l)["ids"] for l in p.stdout.splitlines() if l.strip()]
    assert len(out) == len(chunks), p.stderr
    return out


def instruction_ids(texts):
    """Qwen/Emu3 text ids (tiktoken, npm: tests/peers/emu3_tiktoken.mjs), without bos."""
    p = subprocess.run(["node", os.path.join(paths.PEERS, "emu3_tiktoken.mjs"), *texts], capture_output=True, text=True, check=True)
    return [json.loads(l) for l in p.stdout.splitlines()[:len(texts)]]
