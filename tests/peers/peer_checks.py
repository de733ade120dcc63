"""What the Python peers share: the PASS/FAIL lines and their closing count, running an svla tool, and the
Emu3 image processor's pixel normalisation (so each peer states only what it checks)."""
import os
import subprocess

import numpy as np


class Checks:
    """check(name, ok, detail) prints "PASS name: detail" or "FAIL …" and counts; summary() prints the last
    line "N passed, N failed" and returns the exit code."""

    def __init__(self):
        self.passed = self.failed = 0

    def __call__(self, name, ok, detail=""):
        print(("PASS " if ok else "FAIL ") + name + ((": " + detail) if detail else ""), flush=True)
        self.passed += bool(ok)
        self.failed += not ok

    def summary(self):
        print("%d passed, %d failed" % (self.passed, self.failed))
        return 0 if self.failed == 0 else 1


def run_tool(build, tool, args):
    """Runs build/bin/<tool> args; its stderr (the tools' reports), or RuntimeError with the command."""
    r = subprocess.run([os.path.join(build, "bin", tool)] + args, capture_output=True, text=True)
    if r.returncode != 0:
        raise RuntimeError("%s %s failed: %s" % (tool, " ".join(args), r.stderr.strip()))
    return r.stderr


def emu3_pixels(rgb):
    """PIL-resized uint8 HWC -> [3, H, W] float32 in [-1, 1], as Emu3VisionVQImageProcessor computes it."""
    import torch
    x = (rgb.astype(np.float64) * (1 / 255)).astype(np.float32)
    x = (x - np.array([0.5] * 3, np.float32)) / np.array([0.5] * 3, np.float32)
    return torch.from_numpy(x.transpose(2, 0, 1).copy())


def report(results):
    """results: (name, ok, detail) tuples, printed as PASS/FAIL lines, then "N passed, N failed"; the exit code."""
    for name, ok, detail in results:
        print(f"{'PASS' if ok else 'FAIL'}  {name}{': ' + detail if detail else ''}")
    passed = sum(bool(ok) for _, ok, _ in results)
    print(f"{passed} passed, {len(results) - passed} failed")
    return 0 if passed == len(results) else 1
