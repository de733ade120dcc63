#!/usr/bin/python3
"""Exact speculative decoding (svla-policy --speculative history) on the mini model's 25 Bridge episodes,
replayed as parity.py replays them (svla-policy --history with frames 0-8, --front frame 9: ten steps, the
window sliding from step 4), against the same episodes with --speculative off.

  speculative_replay.py --bin build/bin --model M.svm [--model M2.svm ...] [--draft 8] [--min-ngram 2] [--aligned]
                        [--episodes N] [--json OUT]

Per image: steps whose generated ids equal greedy's (must be all), the draft ids verified and accepted
(acceptance rate), the generated ids per decoder forward pass (greedy: 1), the summed decode and step
times of both runs (each episode runs greedy, then speculative, back to back, so both see the same load),
and the decode phase's speed-up at full size estimated from the passes and a cost per verified row
(--row-cost, from svla-bench's layer_verify records).
Last line: "N passed, N failed" (a check per image: every step's ids identical).
Needs only the standard library (no torch).
"""
import argparse
import json
import os
import sys
import tempfile

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from episodes import episodes, svla_policy_episode  # noqa: E402


def run_episode(bin_dir, model, ep, work, speculative, draft, extra=()):
    return svla_policy_episode(bin_dir, model, ep, work, ["--speculative", speculative, "--draft", str(draft), *extra])


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--bin", required=True)
    ap.add_argument("--model", action="append", required=True)
    ap.add_argument("--draft", type=int, default=8)
    ap.add_argument("--episodes", type=int, default=25)
    ap.add_argument("--min-ngram", type=int, default=2)
    ap.add_argument("--aligned", action="store_true", help="svla-policy --aligned")
    ap.add_argument("--row-cost", type=float, default=0.25,
                    help="a verified row past the first, in decode steps, at full size (docs/kernels.md, layer_verify: "
                         "k = 2, 4, 8 cost 1.19, 1.69, 2.93 steps)")
    ap.add_argument("--json")
    args = ap.parse_args()
    eps = episodes()[:args.episodes]
    report, passed, failed = {}, 0, 0
    with tempfile.TemporaryDirectory() as work:
        for model in args.model:
            s = {"steps": 0, "identical": 0, "generated": 0, "greedy_forwards": 0, "forwards": 0, "drafted": 0, "accepted": 0,
                 "greedy_decode_ms": 0.0, "decode_ms": 0.0, "greedy_step_ms": 0.0, "step_ms": 0.0, "errors": []}
            for e, ep in enumerate(eps):
                g = run_episode(args.bin, model, ep, work, "off", args.draft)
                extra = ["--min-ngram", str(args.min_ngram)] + (["--aligned"] if args.aligned else [])
                h = run_episode(args.bin, model, ep, work, "history", args.draft, extra)
                if "error" in g or "error" in h:
                    s["errors"].append({"episode": e, "greedy": g.get("error"), "speculative": h.get("error")})
                    continue
                for a, b in zip(g["steps"], h["steps"]):
                    if "generated" not in a or "generated" not in b:
                        s["errors"].append({"episode": e, "step": a.get("step"), "greedy": a.get("message"), "speculative": b.get("message")})
                        continue
                    s["steps"] += 1
                    s["identical"] += a["generated"] == b["generated"] and a["actions"] == b["actions"]
                    s["generated"] += len(a["generated"])
                    s["greedy_forwards"] += a["decode_forwards"]
                    s["forwards"] += b["decode_forwards"]
                    s["drafted"] += b["drafted_tokens"]
                    s["accepted"] += b["accepted_tokens"]
                    s["greedy_decode_ms"] += a["timing_ms"]["decode_tokens"]
                    s["decode_ms"] += b["timing_ms"]["decode_tokens"]
                    s["greedy_step_ms"] += a["timing_ms"]["total"]
                    s["step_ms"] += b["timing_ms"]["total"]
            s["acceptance"] = round(s["accepted"] / s["drafted"], 4) if s["drafted"] else None
            s["ids_per_forward"] = round(s["greedy_forwards"] / s["forwards"], 3) if s["forwards"] else None
            s["decode_speedup"] = round(s["greedy_decode_ms"] / s["decode_ms"], 3) if s["decode_ms"] else None
            s["step_speedup"] = round(s["greedy_step_ms"] / s["step_ms"], 3) if s["step_ms"] else None
            # The decode phase at full size: a pass costs 1 + row_cost per draft id it verifies.
            cost = s["forwards"] + args.row_cost * s["drafted"]
            s["full_size_decode_speedup_estimate"] = round(s["greedy_forwards"] / cost, 4) if cost else None
            name = os.path.basename(model)
            report[name] = s
            ok = s["steps"] == len(eps) * 10 and s["identical"] == s["steps"] and not s["errors"]
            print(f"{'PASS' if ok else 'FAIL'}  {name}: {s['identical']} of {s['steps']} steps identical to greedy; "
                  f"draft {args.draft}: {s['accepted']} of {s['drafted']} draft ids accepted ({s['acceptance']}), "
                  f"{s['greedy_forwards']} -> {s['forwards']} forward passes ({s['ids_per_forward']} ids per pass); "
                  f"decode {s['greedy_decode_ms']:.0f} -> {s['decode_ms']:.0f} ms (x{s['decode_speedup']}), "
                  f"step {s['greedy_step_ms']:.0f} -> {s['step_ms']:.0f} ms (x{s['step_speedup']}); "
                  f"full-size decode estimate x{s['full_size_decode_speedup_estimate']} at {args.row_cost} steps per extra row")
            passed += ok
            failed += not ok
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"draft": args.draft, "min_ngram": args.min_ngram, "aligned": args.aligned, "episodes": len(eps), "load_average": os.getloadavg(), "images": report}, f, indent=1)
    print(f"{passed} passed, {failed} failed")
    return 0 if failed == 0 else 1


if __name__ == "__main__":
    sys.exit(main())
