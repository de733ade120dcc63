#!/usr/bin/python3
"""svla's planner mode (runtime/planner.h, svla-plan) against a PyTorch reference that follows
wm-planner/structvla models/inference/inference_vision.py on the mini model (tools/train/mini-bridge:
the LM's shipped checkpoint in fp32, tools/train/emu3_lm.py's HfEmu3; the tokenizer with its decoder).

For every one of the 25 BridgeData episodes, the context is the first keystep target that has a
context frame (train_lm.py's planner candidates on `svla-keysteps extract --preset simpler`: context
k - 5, target k), else frames 0 -> 5. svla-plan --greedy foresees the frame(s); the reference builds
the INTERLEAVE prompt itself from svla's context codes (the encoder has its own peer):
  bos <instruction> boi "1*10*10" img <context codes> eof eoi boi "1*10*10" img
(T = t = 1, as the mini model's stage 1 was trained), then h*w greedy steps over the visual ids only
(VisionIDConstraintLogitsProcessor + argmax), add_prefix_template(1, 10, 10) between frames.
Criteria: the prompts are identical, and the greedy codes are identical on every episode (two frames on
the first two episodes). Reported: foresight vs the true next keystep (code agreement; PSNR of the
decoded frame against the true frame) against copying the current frame, and svla's time per frame.

  planner_torch_peer.py [--threads 2] [--episodes N] [--keep DIR]
The last line is "N passed, N failed".
"""
import argparse
import gzip
import json
import math
import os
import shutil
import sys
import tempfile
import time

import numpy as np
import torch
from PIL import Image
from torch.nn import functional as F

ROOT = os.environ.get("SVLA_ROOT", os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", ".."))
BUILD = os.environ.get("SVLA_BUILD", os.path.join(ROOT, "build"))
sys.path.insert(0, os.path.join(ROOT, "tools", "train"))
import common  # noqa: E402
import layout as L  # noqa: E402
from emu3_lm import HfEmu3, rms_norm, rotate_half  # noqa: E402
from train_lm import keysteps, planner_candidates  # noqa: E402
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from peer_checks import Checks, run_tool  # noqa: E402

SHIP = os.path.join(ROOT, "tools", "train", "mini-bridge")
FRAMES = os.path.join(ROOT, "tests", "data", "bridge_v1_octo_debug", "frames")
SIDE = 10
check = Checks()




def run(tool, args):
    return run_tool(BUILD, tool, args)


class CachedLM:
    """HfEmu3's forward (tools/train/emu3_lm.py: Layer.forward's arithmetic, step by step) with a key/value
    cache, as model.generate runs it (use_cache): the new positions attend to the cached ones and themselves.
    The head is restricted to the visual rows (every other id is -inf under the constraint)."""

    def __init__(self, lm):
        self.lm = lm
        self.head = lm.head[L.VISUAL_BASE:L.VISUAL_BASE + 32768].contiguous()
        self.cache = [None] * len(lm.layers)
        self.n = 0

    @torch.no_grad()
    def visual_logits(self, new_ids):
        lm, n, p0 = self.lm, len(new_ids), self.n
        x = lm.embed[torch.tensor(new_ids)][None]
        cos, sin = lm._rope[0][p0:p0 + n], lm._rope[1][p0:p0 + n]
        mask = torch.full((n, p0 + n), float("-inf")).triu(p0 + 1)
        for i, l in enumerate(lm.layers):
            h = rms_norm(x, l.input_layernorm, l.eps)
            q = l.q_proj(h).view(1, n, l.nh, l.hd).transpose(1, 2)
            k = l.k_proj(h).view(1, n, l.nkv, l.hd).transpose(1, 2)
            v = l.v_proj(h).view(1, n, l.nkv, l.hd).transpose(1, 2)
            q = q * cos + rotate_half(q) * sin
            k = k * cos + rotate_half(k) * sin
            if self.cache[i] is not None:
                k = torch.cat((self.cache[i][0], k), dim=2)
                v = torch.cat((self.cache[i][1], v), dim=2)
            self.cache[i] = (k, v)
            rep = l.nh // l.nkv
            kk, vv = k.repeat_interleave(rep, dim=1), v.repeat_interleave(rep, dim=1)
            att = F.softmax(((q @ kk.transpose(-1, -2)) / math.sqrt(l.hd) + mask).float(), dim=-1)
            o = (att @ vv).transpose(1, 2).reshape(1, n, l.nh * l.hd)
            x = x + l.o_proj(o)
            h = rms_norm(x, l.post_attention_layernorm, l.eps)
            x = x + l.down_proj(F.silu(l.gate_proj(h)) * l.up_proj(h))
        self.n += n
        return self.head @ rms_norm(x[0, -1], lm.norm, lm.config["rms_norm_eps"])


def reference_plan(lm, instruction_ids, context_codes, frames):
    """inference_vision.py, greedy: the INTERLEAVE prompt, h*w constrained steps per frame, the prefix."""
    meta = L.meta_ids(SIDE, SIDE)  # "1*10*10"
    prompt = [L.BOS] + list(instruction_ids) + [L.BOI] + meta + [L.IMG] + [L.VISUAL_BASE + int(c) for c in context_codes]
    prompt += [L.EOF, L.EOI] + [L.BOI] + meta + [L.IMG]
    model = CachedLM(lm)
    logits = model.visual_logits(prompt)
    out = []
    for f in range(frames):
        for i in range(SIDE * SIDE):
            code = int(torch.argmax(logits))  # VisionIDConstraintLogitsProcessor, then greedy
            out.append(code)
            feed = [L.VISUAL_BASE + code]
            if i == SIDE * SIDE - 1:
                if f == frames - 1:
                    break
                feed += [L.EOF, L.EOI, L.BOI] + meta + [L.IMG]  # add_prefix_template(1, h, w)
            logits = model.visual_logits(feed)
    return prompt, np.array(out, np.int32).reshape(frames, SIDE * SIDE)


def psnr(a, b):
    mse = float(((a.astype(np.float64) - b.astype(np.float64)) ** 2).mean())
    return 10 * np.log10(255.0 ** 2 / max(mse, 1e-12))


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--episodes", type=int, default=25)
    ap.add_argument("--keep", default="")
    args = ap.parse_args()
    torch.set_num_threads(1)
    tmp = args.keep or tempfile.mkdtemp(prefix="svla-planner-peer-")
    os.makedirs(tmp, exist_ok=True)

    # The mini model: HF folder (the checkpoint unpacked), converted with its VQ decoder, fp32.
    hf = os.path.join(tmp, "mini-hf")
    os.makedirs(hf, exist_ok=True)
    for f in ("config.json", "generation_config.json"):
        shutil.copy(os.path.join(SHIP, "planner-lm", f), hf)
    with gzip.open(os.path.join(SHIP, "planner-lm", "model.safetensors.gz")) as src, open(os.path.join(hf, "model.safetensors"), "wb") as dst:
        shutil.copyfileobj(src, dst)
    svm = os.path.join(tmp, "mini-plan.svm")
    run("svla-convert", ["--hf", hf, "--policy", "bridge", "--vq", os.path.join(SHIP, "vq"), "--norm-stats",
                         os.path.join(SHIP, "norm_stats.json"), "--view-size", "80x80", "--quant", "f32", "--vq-decoder",
                         "-o", svm])
    config = json.load(open(os.path.join(hf, "config.json")))
    lm = HfEmu3(config, common.read_safetensors(os.path.join(hf, "model.safetensors")))

    eps = common.episodes()[: args.episodes]
    ks = keysteps(os.path.join(BUILD, "bin", "svla-keysteps"), os.path.join(common.BRIDGE, "episodes.json"),
                  os.path.join(common.HERE, "norm_stats.json"))
    texts = sorted({ep["instruction"] for ep in eps})
    text_ids = dict(zip(texts, L.instruction_ids(texts)))

    same_prompts = same_codes = total_codes = 0
    agree, copy, p_fore, p_copy, ms_frame, ms_token = [], [], [], [], [], []
    torch_s = 0.0
    truths, firsts, contexts = [], [], []
    for e, ep in enumerate(eps):
        pairs = [(c, k) for c, k in planner_candidates(ks.get(e, []), len(ep["frames"])) if c is not None]
        ctx, k = pairs[0] if pairs else (0, min(5, len(ep["frames"]) - 1))
        frames = 2 if e < 2 else 1
        out = os.path.join(tmp, "ep%02d" % e)
        prompt_path = os.path.join(tmp, "prompt.i32")
        run("svla-plan", ["--model", svm, "--instruction", ep["instruction"], "--front", ep["frames"][ctx], "--truth",
                          ep["frames"][k], "--frames", str(frames), "--greedy", "--null-header-frames", "1", "--threads",
                          str(args.threads), "--out-prompt", prompt_path, "-o", out])
        ctx_codes = np.fromfile(os.path.join(out, "context_codes.i32"), np.int32)
        got = np.fromfile(os.path.join(out, "codes.i32"), np.int32).reshape(frames, -1)
        t0 = time.time()
        prompt, want = reference_plan(lm, text_ids[ep["instruction"]], ctx_codes, frames)
        torch_s += time.time() - t0
        same_prompts += list(np.fromfile(prompt_path, np.int32)) == prompt
        same_codes += int((got == want).sum())
        total_codes += got.size
        # Against the true next keystep: its codes (svla's encoder, below) and its resized frame.
        truths.append(ep["frames"][k])
        firsts.append(got[0])
        contexts.append(ctx_codes)
        truth_rgb = np.asarray(Image.open(ep["frames"][k]).convert("RGB").resize((80, 80), Image.BICUBIC))
        p_fore.append(psnr(np.asarray(Image.open(os.path.join(out, "frame_1.png")).convert("RGB")), truth_rgb))
        p_copy.append(psnr(np.asarray(Image.open(os.path.join(out, "context.png")).convert("RGB")), truth_rgb))
        plan = json.load(open(os.path.join(out, "plan.json")))
        ms_frame.append(plan["ms_per_foreseen_frame"])
        ms_token.append(plan["generate_ms"] / plan["generated_tokens"])
    n = len(eps)
    truth_codes = os.path.join(tmp, "truth.i32")
    run("svla-vision", ["encode", "--model", svm, "--size", "80x80", "--out-codes", truth_codes] + truths)
    for tc, got0, ctx_codes in zip(np.fromfile(truth_codes, np.int32).reshape(n, -1), firsts, contexts):
        agree.append(float((got0 == tc).mean()))
        copy.append(float((ctx_codes == tc).mean()))
    check("svla's INTERLEAVE prompt equals the reference's on every episode", same_prompts == n, "%d / %d" % (same_prompts, n))
    check("greedy foreseen codes identical to the PyTorch reference (inference_vision.py) on every episode",
          same_codes == total_codes, "%d / %d codes over %d episodes (2 frames on the first 2)" % (same_codes, total_codes, n))
    print("INFO foresight vs the true next keystep over %d episodes: code agreement %.3f (copy-the-current-frame %.3f); "
          "PSNR %.2f dB (copy %.2f dB)" % (n, np.mean(agree), np.mean(copy), np.mean(p_fore), np.mean(p_copy)))
    print("INFO svla-plan on this host: %.1f ms per foreseen frame (median; generation %.2f ms/token, VQ decode included); "
          "PyTorch reference %.0f ms per frame" % (
              float(np.median(ms_frame)), float(np.median(ms_token)), 1000 * torch_s / (n + 2)))
    if not args.keep:
        shutil.rmtree(tmp, ignore_errors=True)
    return check.summary()


if __name__ == "__main__":
    sys.exit(main())
