"""svla-policy against a Python implementation of StructVLA's step functions (structvla_reference.py).

For each synthetic profile preset (libero-tiny, bridge-tiny, real-franka-tiny), one svla-policy process runs STEPS observations (real BridgeData
JPEGs through --history, so the window fills and slides) with --force-tokens: the test chooses every
step's generated ids — well-formed FAST sequences and, in at least a third of the steps, malformed
ones of every kind the reference meets (no eoa by max_new_tokens, eoa first, too few / too many
coefficients, invalid UTF-8, the mask's id V outside the tokenizer, text that clean_up_tokenization
rewrites, random ids) — and a few steps let the model generate. The Python wrapper, fed the same
visual codes (svla's dump; the VQ encoder has its own peer) and the same proposed ids, computes per
step the prompt, what generate() returns, the chunk and its fallback flags, and queues as the
reference does. Checked per step: identical prompt (so the next prompt too: the history the
fallback steps left behind), identical generated ids, identical flags, the same chunk (1e-9).
Usage: svla_policy_reference_peer.py BIN_DIR [STEPS]     (prints "N passed, N failed" last)
"""
import glob
import json
import os
import random
import subprocess
import sys
import tempfile

import numpy as np

here = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, here)
sys.path.insert(0, os.path.join(here, "..", "..", "tools", "train"))
from prompt_peer import EOA  # noqa: E402
from structvla_reference import LAST_TOKEN_ID, ReferenceProfile, ReferenceWrapper  # noqa: E402
from peer_checks import report  # noqa: E402  (PASS/FAIL lines and the closing count)

root = os.path.abspath(os.path.join(here, "..", ".."))
DATA = os.path.join(root, "tests", "data")
FT = os.path.join(DATA, "fast_tokenizers")
FRAMES = sorted(glob.glob(os.path.join(DATA, "bridge_v1_octo_debug", "frames", "*", "*.jpg")))

# preset, profile (the wrapper's settings, docs/policy.md), views, code grid per view
CASES = [
    ("libero-tiny", ReferenceProfile("libero", 4, True, 10, 80, os.path.join(FT, "fast"),
                                     os.path.join(FT, "norm_stats", "libero.json"), "libero", "sign"),
     2, [(25, 25), (25, 25)]),
    ("bridge-tiny", ReferenceProfile("bridge", 4, True, 5, 100, os.path.join(FT, "fast_bridge_t5_s50"),
                                     os.path.join(FT, "norm_stats", "bridge.json"), "bridge_robot", "bridge_late_close"),
     1, [(32, 32)]),
    ("real-franka-tiny", ReferenceProfile("real-franka", 2, True, 5, 100, os.path.join(FT, "fast"),
                                          os.path.join(FT, "norm_stats", "real_franka.json"), "real_franka",
                                          "open_above_half", stats_float32=True),
     2, [(18, 32), (17, 30)]),
]


def run(cmd):
    r = subprocess.run(cmd, capture_output=True, text=True)
    if r.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} failed ({r.returncode}):\n{r.stderr[-2000:]}")
    return r.stdout


class Proposals:
    """Generated-id sequences of chosen kinds, in LM ids."""

    def __init__(self, profile, rng):
        self.p, self.rng = profile, rng
        fast = profile.fast
        self.want = profile.horizon * 7
        self.complete = {}  # FAST id -> code points, for tokens whose bytes are whole characters, no space
        self.byte_token = {}
        for i, tok in fast.token_of.items():
            b = fast.token_bytes(tok)
            if len(b) == 1:
                self.byte_token[b[0]] = i
            try:
                text = b.decode("utf-8")
            except UnicodeDecodeError:
                continue
            if " " not in text:
                self.complete[i] = len(text)
        self.by_count = {}
        for i, n in self.complete.items():
            self.by_count.setdefault(n, []).append(i)

    def lm(self, fast_ids):
        return [LAST_TOKEN_ID - f for f in fast_ids]

    def spelling(self, n_points, max_ids):
        """FAST ids of whole-character tokens holding exactly n_points code points, at most max_ids ids."""
        for _ in range(200):
            ids, left = [], n_points
            while left > 0 and len(ids) < max_ids:
                # spread the code points over the ids still available
                target = max(1, -(-left // max(1, max_ids - len(ids))))
                sizes = [k for k in self.by_count if target <= k <= left] or [k for k in self.by_count if k <= left]
                k = self.rng.choice(sizes)
                ids.append(self.rng.choice(self.by_count[k]))
                left -= k
            if left == 0:
                return ids
        raise RuntimeError(f"cannot spell {n_points} code points in {max_ids} tokens")

    def make(self, kind):
        m, want, V = self.p.max_new_tokens, self.want, self.p.fast.vocab_size
        if kind == "well-formed":
            return self.lm(self.spelling(want, m - 1)) + [EOA]
        if kind == "no-eoa":
            return self.lm([self.rng.choice(list(self.complete)) for _ in range(m)])
        if kind == "eoa-first":
            return [EOA]
        if kind == "few":
            return self.lm(self.spelling(self.rng.randint(1, want - 1), m - 1)) + [EOA]
        if kind == "many":
            return self.lm(self.spelling(self.rng.randint(want + 1, want + 20), m - 1)) + [EOA]
        if kind == "utf8":
            ids = self.spelling(want, m - 2)
            bad = self.rng.choice([b for b in (0x80, 0x9F, 0xBF, 0xC5, 0xE2, 0xF0, 0xFF) if b in self.byte_token])
            ids.insert(self.rng.randrange(len(ids) + 1), self.byte_token[bad])
            return self.lm(ids) + [EOA]
        if kind == "unknown":
            ids = self.spelling(want, m - 2)
            ids.insert(self.rng.randrange(len(ids) + 1), V)  # the mask's extra id: FAST id V
            return self.lm(ids) + [EOA]
        if kind == "clean-up":
            ids = self.spelling(want - 2, m - 3)
            pos = self.rng.randrange(len(ids) + 1)
            ids[pos:pos] = [self.byte_token[0x20], self.byte_token[self.rng.choice([0x2E, 0x2C, 0x21, 0x3F])]]
            return self.lm(ids) + [EOA]
        if kind == "random":
            n = self.rng.randint(0, m)
            ids = self.lm([self.rng.randrange(V + 1) for _ in range(n)])
            return ids if n == m else ids + [EOA]
        raise ValueError(kind)


KINDS = ["well-formed"] * 10 + ["no-eoa", "eoa-first", "few", "many", "utf8", "unknown", "clean-up", "random"] * 1


def check_case(preset, profile, n_views, grids, steps, bin_dir, work, results):
    rng = random.Random(hash(preset) & 0xFFFF)
    image = os.path.join(work, preset + ".svm")
    run([os.path.join(bin_dir, "svla-convert"), "--synthetic", preset, "--data", DATA, "-o", image])
    # Observations: real frames, cycled; the last one is --front/--wrist.
    hist = os.path.join(work, preset + "_history")
    views = ["front", "wrist"][:n_views]
    for v in views:
        os.makedirs(os.path.join(hist, v))
    for i in range(steps - 1):
        for k, v in enumerate(views):
            os.symlink(FRAMES[(i * 7 + k * 3) % len(FRAMES)], os.path.join(hist, v, f"{i:04d}.jpg"))
    gen = Proposals(profile, rng)
    kinds, proposed, lines = [], [], []
    for i in range(steps):
        kind = "model" if i % 50 == 7 else rng.choice(KINDS)
        if kind in ("clean-up", "utf8") and not gen.byte_token:
            kind = "well-formed"
        kinds.append(kind)
        ids = None if kind == "model" else gen.make(kind)
        proposed.append(ids)
        lines.append("-" if ids is None else " ".join(map(str, ids)))
    force = os.path.join(work, preset + ".force")
    with open(force, "w") as f:
        f.write("\n".join(lines) + "\n")
    args = [os.path.join(bin_dir, "svla-policy"), "--model", image, "--instruction", "put the carrot on the plate",
            "--history", hist, "--front", FRAMES[-1], "--dump-tokens", "--force-tokens", force]
    if n_views == 2:
        args += ["--wrist", FRAMES[-2]]
    out = json.loads(run(args))
    svla_steps = out["steps"]
    results.append((f"{preset} steps", len(svla_steps) == steps and all("error" not in s for s in svla_steps),
                    f"{len(svla_steps)} of {steps} steps, none an error"))
    ref = ReferenceWrapper(profile, out["instruction_ids"])
    bad = {"prompt": [], "generated": [], "fallback": [], "actions": []}
    malformed = 0
    for i, s in enumerate(svla_steps):
        prompt = ref.prompt(s["codes"], grids)
        if prompt != s["prompt"]:
            bad["prompt"].append(i)
        g = ref.generate(proposed[i]) if proposed[i] is not None else s["generated"]
        if g != s["generated"]:
            bad["generated"].append(i)
        actions, flags = ref.step_after_generation(g)
        malformed += flags != ""
        if flags != s["fallback"]:
            bad["fallback"].append((i, kinds[i], flags, s["fallback"]))
        if not np.allclose(np.array(s["actions"]), actions, rtol=1e-9, atol=1e-9):
            bad["actions"].append((i, kinds[i]))
    n = len(svla_steps)
    for what, wrong in bad.items():
        results.append((f"{preset} {what}", not wrong, f"{n - len(wrong)} / {n} steps identical"
                        + (f"; first differences {wrong[:3]}" if wrong else "")))
    results.append((f"{preset} malformed share", malformed >= 0.1 * n,
                    f"{malformed} of {n} steps are fallbacks in the reference ({100 * malformed / max(n, 1):.0f} %); "
                    f"kinds {sorted(set(kinds))}"))


def main():
    bin_dir = sys.argv[1]
    steps = int(sys.argv[2]) if len(sys.argv) > 2 else 300
    results = []
    with tempfile.TemporaryDirectory() as work:
        for preset, profile, n_views, grids in CASES:
            try:
                check_case(preset, profile, n_views, grids, steps, bin_dir, work, results)
            except Exception as e:  # noqa: BLE001 — reported as a failure
                results.append((preset, False, str(e)[-1500:]))
    return report(results)


if __name__ == "__main__":
    sys.exit(main())
