#!/usr/bin/python3
"""How closely the demo's arm followed the demonstration it was shown: the actions svla-run executed
(the trace's `action` rows, in order) against the recorded actions of the replayed episode (the
episodes file's `action` rows of the episode whose frames the camera replayed, one per policy step).

  follow_check.py --trace TRACE.csv --episodes episodes.json --frames DIR [--max-ratio R]

Prints a table (step, executed vs recorded, six arm dimensions and gripper) and one line
  follow: N of M actions executed; arm |executed - recorded| mean E (R x the recorded motion's mean |a|); gripper G of N
With --max-ratio, exits 1 when fewer than M - 1 actions were executed or the ratio is above it, or a
gripper state differs (a check for tests; the demo prints only). Standard library only."""
import argparse
import csv
import json
import os
import re
import sys


def executed_actions(trace):
    out = []
    with open(trace) as f:
        rows = (l for l in f if not l.startswith("#"))
        for r in csv.DictReader(rows):
            if r["kind"] == "action":
                m = re.search(r"action \[([^\]]*)\]", r["text"])
                if m:
                    out.append([float(v) for v in m.group(1).split()])
    return out


def recorded_actions(episodes, frames):
    name = os.path.basename(os.path.normpath(frames))
    for ep in json.load(open(episodes))["episodes"]:
        if any(f"/{name}/" in p or p.startswith(f"{name}/") for p in ep["image_0_files"]):
            return ep["action"], ep["language_instruction"]
    raise SystemExit(f"follow_check.py: no episode of {episodes} has its frames in {name}")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--trace", required=True)
    ap.add_argument("--episodes", required=True)
    ap.add_argument("--frames", required=True)
    ap.add_argument("--max-ratio", type=float)
    a = ap.parse_args()
    done = executed_actions(a.trace)
    rec, instruction = recorded_actions(a.episodes, a.frames)
    n = min(len(done), len(rec))
    print(f"follow: episode {os.path.basename(os.path.normpath(a.frames))} ('{instruction}'), one recorded frame per policy step")
    print("step  executed (dx dy dz droll dpitch dyaw | gripper)            recorded")
    err = motion = 0.0
    grip = 0
    for t in range(n):
        e, r = done[t], rec[t]
        err += sum(abs(e[i] - r[i]) for i in range(6)) / 6
        motion += sum(abs(r[i]) for i in range(6)) / 6
        same = (e[6] > 0) == (r[6] > 0.5)  # executed: 1 open / -1 close; recorded: 1 open / 0 close
        grip += same
        print(f"{t:4d}  {' '.join(f'{v:+.4f}' for v in e[:6])} | {e[6]:+.0f}   {' '.join(f'{v:+.4f}' for v in r[:6])} | {r[6]:.0f}"
              + ("" if same else "   gripper differs"))
    mean_err = err / n if n else float("nan")
    ratio = err / motion if motion else float("nan")
    print(f"follow: {n} of {len(rec)} actions executed; arm |executed - recorded| mean {mean_err:.5f} "
          f"({ratio:.3f} x the recorded motion's mean |a|); gripper {grip} of {n}")
    if a.max_ratio is not None:
        ok = n >= len(rec) - 1 and ratio <= a.max_ratio and grip == n
        print(("PASS" if ok else "FAIL") + f"  the arm followed the demonstration (>= {len(rec) - 1} actions, ratio <= {a.max_ratio}, every gripper state)")
        return 0 if ok else 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
