#!/usr/bin/python3
"""Simulated int8 schemes on the miniature StructVLA: the reference inference (reference_policy.py) with
every product input and weight of svla's int8 path rounded as a scheme rounds it (fake quantisation, in
fp32), replayed over the 25 Bridge episodes as parity.py replays them; per scheme the share of steps whose
generated ids equal the fp32 reference's (the same episode-level measure as parity.py's token-identical
share: a changed id changes the later prompts of its episode through the action history).

A screening tool, not the acceptance: the products are summed in fp32 rather than in int32 then scaled,
so a near-tie may fall the other way than in svla; parity.py on the converted image is the measurement.

  quant_sim.py --lm DIR --vq DIR --scheme W:A[:head][:embed] [--scheme ...] [--episodes N] [--json OUT]

  W      weights: c (per output channel), g32 / g64 / g128 (per group of inputs), f (fp32)
  A      activations: t (one scale per token row), b32 / b64 (one scale per block of inputs), f (fp32)
  head   the output head's weights and input: as W:A (default: the same as the body)
  embed  the embedding rows: c / g32 / f (default: W)
Rounding everywhere: scale = amax / 127, q = round-half-even(x / scale) in [-127, 127], as svla's kernels.
"""
import argparse
import json
import os
import sys

import torch
from PIL import Image

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import common  # noqa: E402
from reference_policy import BridgeReference, CachedLM  # noqa: E402


def fake_quant(x, mode):
    """x [..., k] rounded as mode rounds it along its last dimension: 't'/'c' one scale per row, 'bN'/'gN' one
    scale per N consecutive values (k padded with zeros to a multiple of N), 'f' unchanged."""
    if mode == "f":
        return x
    if mode == "bf":  # bfloat16, as a GPU reference in bf16 rounds (nearest even)
        return x.to(torch.bfloat16).to(torch.float32)
    k = x.shape[-1]
    block = k if mode in ("t", "c") else int(mode[1:])
    kp = (k + block - 1) // block * block
    xp = torch.nn.functional.pad(x, (0, kp - k)).reshape(*x.shape[:-1], kp // block, block)
    amax = xp.abs().amax(dim=-1, keepdim=True)
    scale = amax / 127.0
    inv = torch.where(amax > 0, 127.0 / amax, torch.zeros_like(amax))
    q = torch.round(torch.clamp(xp * inv, -127.0, 127.0))
    return (q * scale).reshape(*x.shape[:-1], kp)[..., :k]


class QuantLM(CachedLM):
    """CachedLM with svla's int8 product inputs: q/k/v share the normalised residual, gate/up the other,
    o and down their own inputs, the head its normalised input; weights rounded once at load."""

    def __init__(self, lm_dir, scheme):
        super().__init__(lm_dir)
        parts = scheme.split(":")
        self.wq, self.aq = parts[0], parts[1]
        self.hw, self.ha = (parts[2].split("/") if len(parts) > 2 and parts[2] else (self.wq, self.aq))
        self.eq = parts[3] if len(parts) > 3 else self.wq
        for name in list(self.w):
            if name.endswith("proj.weight"):
                self.w[name] = fake_quant(self.w[name], self.wq)
        self.w["lm_head.weight"] = fake_quant(self.w["lm_head.weight"], self.hw)
        self.w["model.embed_tokens.weight"] = fake_quant(self.w["model.embed_tokens.weight"], self.eq)

    def product_input(self, h):
        return fake_quant(h, self.aq)

    def head_input(self, h):
        return fake_quant(h, self.ha)


class FastReference(BridgeReference):
    """BridgeReference with each frame's codes computed once, and the head evaluated on the allowed rows
    only (the argmax runs over them alone, so the generated ids are the same)."""

    def __init__(self, lm_dir, vq_dir):
        super().__init__(lm_dir, vq_dir)
        self._codes = {}

    def preprocess(self, image):
        key = image.tobytes()
        if key not in self._codes:
            self._codes[key] = super().preprocess(image)
        return self._codes[key]

    def generate(self, prompt):
        rows = torch.tensor(sorted(self.wrapper.allowed))
        m = self.model
        head = m.w["lm_head.weight"][rows]
        full_head = m.w["lm_head.weight"]
        m.w["lm_head.weight"] = head
        try:
            m.reset()
            logits = m.feed(prompt)
            out = []
            for _ in range(self.profile.max_new_tokens):
                nxt = int(rows[int(torch.argmax(logits))])
                out.append(nxt)
                if nxt == self.eoa_token_id:
                    break
                logits = m.feed([nxt])
        finally:
            m.w["lm_head.weight"] = full_head
        return out


def run(ref, eps):
    """Per episode, per step: (prompt, generated ids)."""
    out = []
    for ep in eps:
        ref.reset()
        steps = []
        for f in ep["frames"]:
            s = ref.step(Image.open(f).convert("RGB"), ep["instruction"])
            steps.append((s["prompt"], s["generated"]))
        out.append(steps)
    return out


def same_prompt_share(ref, base):
    """Steps whose ids equal the fp32 reference's when given the fp32 reference's own prompt (no cascade
    through the action history): how often the scheme flips a chunk by itself."""
    same = n = 0
    for steps in base:
        for prompt, generated in steps:
            same += ref.generate(prompt) == generated
            n += 1
    return same / n


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--lm", required=True)
    ap.add_argument("--vq", required=True)
    ap.add_argument("--scheme", action="append", required=True)
    ap.add_argument("--episodes", type=int, default=25)
    ap.add_argument("--json")
    args = ap.parse_args()
    torch.set_num_threads(1)
    eps = common.episodes()[:args.episodes]
    ref = FastReference(args.lm, args.vq)
    base = run(ref, eps)
    n = sum(len(s) for s in base)
    report = {}
    for scheme in args.scheme:
        ref.model = QuantLM(args.lm, scheme)
        got = run(ref, eps)
        same = sum(a[1] == b[1] for ea, eb in zip(base, got) for a, b in zip(ea, eb))
        report[scheme] = {"token_identical": same, "steps": n, "share": round(same / n, 4),
                          "same_prompt_share": round(same_prompt_share(ref, base), 4)}
        print(json.dumps({scheme: report[scheme]}), flush=True)
    if args.json:
        json.dump(report, open(args.json, "w"), indent=1)


if __name__ == "__main__":
    main()
