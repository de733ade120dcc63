#!/usr/bin/python3
"""svla-policy against the Python reference (reference_policy.py) on the 25 Bridge episodes, frames
replayed in order, one observation per step; and the policy's skill on the same steps.

  parity.py --bin build/bin --lm LMDIR --vq VQDIR --model M.svm [--model M2.svm ...] [--skill-model Q.svm ...]
            [--max-ratio R] [--episodes N] [--json OUT]

Per image: VQ codes identical (svla's --dump-tokens codes vs PyTorch's encode), prompts identical, generated
ids identical (token-identical steps), max |action| difference on token-identical steps; skill of svla's
and the reference's chunks: the first action vs the recorded action (mean absolute error over the six arm
dimensions) against the dataset-mean baseline, and gripper agreement (the gripper output > 0, i.e. open,
vs the recorded command > 0.5). Last line: "N passed, N failed" (a check per image: for a --model, codes
all identical, every completed step identical, ≥ --min-share token-identical steps, and with --max-ratio the
skill through svla; for a --skill-model — an int8 image, whose ids may differ from fp32's — codes all
identical and the skill through svla on every step, its token-identical share reported, not asserted).
"""
import argparse
import json
import os
import sys
import tempfile

import numpy as np
from PIL import Image

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import common  # noqa: E402
from episodes import svla_policy_episode  # noqa: E402
from reference_policy import BridgeReference  # noqa: E402


def skill(first_actions, eps):
    pred = np.array([a for a, _ in first_actions])
    rec = np.array([ep["action"][t] for ep in eps for t in range(len(ep["frames"]))])
    mean = rec[:, :6].mean(0)
    mae = np.abs(pred[:, :6] - rec[:, :6]).mean()
    base = np.abs(mean - rec[:, :6]).mean()
    grip = np.mean([(g > 0) == (r[6] > 0.5) for (_, g), r in zip(first_actions, rec)])
    return {"first_action_mae": round(float(mae), 6), "mean_baseline_mae": round(float(base), 6),
            "ratio": round(float(mae / base), 3), "gripper_agreement": round(float(grip), 4)}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--bin", required=True)
    ap.add_argument("--lm", required=True)
    ap.add_argument("--vq", required=True)
    ap.add_argument("--model", action="append", default=[], help="an image checked for parity (f32)")
    ap.add_argument("--skill-model", action="append", default=[],
                    help="an image checked for its skill only (--max-ratio, --min-gripper) and its VQ codes")
    ap.add_argument("--episodes", type=int, default=25)
    ap.add_argument("--json")
    ap.add_argument("--min-share", type=float, default=0.99,
                    help="token-identical share of all steps a PASS needs (the issue's 0.99)")
    ap.add_argument("--max-ratio", type=float,
                    help="also require svla's first-action arm error <= this share of the mean baseline's (the issue's 0.35) "
                         "and gripper agreement >= --min-gripper")
    ap.add_argument("--min-gripper", type=float, default=0.9)
    ap.add_argument("--relaxed", action="store_true",
                    help="svla-policy --relaxed: UniVLA's pad/truncate of wrong-length chunks and no clip, as the reference")
    args = ap.parse_args()
    if not args.model and not args.skill_model:
        ap.error("give at least one --model or --skill-model")
    if args.skill_model and args.max_ratio is None:
        ap.error("--skill-model needs --max-ratio")
    eps = common.episodes()[:args.episodes]
    ref = BridgeReference(args.lm, args.vq)
    ref_steps = []
    for ep in eps:
        ref.reset()
        ref_steps.append([ref.step(Image.open(f).convert("RGB"), ep["instruction"]) for f in ep["frames"]])
    ref_first = [(s["actions"][0], s["actions"][0][6]) for steps in ref_steps for s in steps]
    report = {"reference": skill(ref_first, eps), "images": {}}
    results = []
    with tempfile.TemporaryDirectory() as work:
        for model in args.model + args.skill_model:
            skill_only = model in args.skill_model
            codes_same = prompts_same = tokens_same = n = 0
            errors, max_diff, first, clipped, completed = [], 0.0, [], 0, 0
            for ep, rsteps in zip(eps, ref_steps):
                out = svla_policy_episode(args.bin, model, ep, work, ["--dump-tokens"] + (["--relaxed"] if args.relaxed else []))
                if "steps" not in out:
                    errors.append(f"{ep['name']}: {out.get('error', '')[:300]}")
                    continue
                for t, (s, r) in enumerate(zip(out["steps"], rsteps)):
                    n += 1
                    if "error" in s:  # svla refused the step (and stopped the episode)
                        errors.append(f"{ep['name']} step {t}: {s['error']} (reference generated {len(r['generated'])} ids, "
                                      f"eoa {'yes' if r['generated'][-1] == 151845 else 'no'})")
                        break
                    completed += 1
                    codes_same += s["codes"][0] == r["codes"]
                    prompts_same += s["prompt"] == r["prompt"]
                    same = s["generated"] == r["generated"]
                    tokens_same += same
                    clipped += s.get("clipped_values", 0)
                    if same:
                        max_diff = max(max_diff, float(np.abs(np.array(s["actions"]) - np.array(r["actions"])).max()))
                    first.append((s["actions"][0], s["actions"][0][6]))
            n = sum(len(ep["frames"]) for ep in eps)  # steps svla did not reach count as not identical
            entry = {"steps": n, "codes_identical": codes_same, "prompts_identical": prompts_same, "token_identical": tokens_same,
                     "token_identical_share": round(tokens_same / max(n, 1), 4), "max_action_diff_when_identical": max_diff, "clipped_values": clipped,
                     "errors": errors}
            if len(first) == sum(len(ep["frames"]) for ep in eps):
                entry["skill"] = skill(first, eps)
            report["images"][os.path.basename(model)] = entry
            # Every step svla completed must agree entirely; the share of all steps must reach --min-share.
            if skill_only:
                ok = codes_same == completed == n
            else:
                ok = codes_same == prompts_same == tokens_same == completed and tokens_same >= args.min_share * n
            if args.max_ratio is not None:  # the skill, through svla, on every step
                sk = entry.get("skill")
                ok = ok and sk is not None and sk["ratio"] <= args.max_ratio and sk["gripper_agreement"] >= args.min_gripper
            entry["completed_steps"] = completed
            results.append((os.path.basename(model), ok, json.dumps(entry)))
    print(json.dumps({"reference": report["reference"]}))
    for name, ok, detail in results:
        print(f"{'PASS' if ok else 'FAIL'}  {name}: {detail}")
    if args.json:
        json.dump(report, open(args.json, "w"), indent=1)
    passed = sum(ok for _, ok, _ in results)
    print(f"{passed} passed, {len(results) - passed} failed")
    return 0 if passed == len(results) else 1


if __name__ == "__main__":
    sys.exit(main())
