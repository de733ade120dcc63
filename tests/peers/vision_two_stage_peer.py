#!/usr/bin/python3
"""The real-franka camera path against Pillow: crop, the server's resize, Emu3's smart_resize resize.

StructVLA's real-robot server (tools/real_world/real_experiments_server.py) crops each view (optional box,
clamped to the frame, ignored when empty), resizes with PIL bicubic to 256x144 (front) / 240x135 (wrist),
and the Emu3 image processor then resizes again to smart_resize's factor-8 grid (min_pixels 80*80, the
processor's max_pixels 1024*1024; Python round): 240x135 -> 240x136. Here: real camera frames
(tests/data/robot_camera_images, 640x480 and 320x256, and crops of them to 640x360, 480x270 and
1280x720-upscaled) through `svla-vision frames --pre-size --size [--crop]`, against that chain in
Pillow. Criterion: identical pixels (every value). Last line "N passed, N failed".
"""
import glob
import os
import subprocess
import sys
import tempfile

import numpy as np
from PIL import Image

ROOT = os.environ.get("SVLA_ROOT", os.path.join(os.path.dirname(__file__), "..", ".."))
BUILD = os.environ.get("SVLA_BUILD", os.path.join(ROOT, "build"))
SVLA = os.path.join(BUILD, "bin", "svla-vision")
DATA = os.path.join(ROOT, "tests", "data")


def smart_resize(height, width, factor=8, min_pixels=80 * 80, max_pixels=1024 * 1024):
    """Emu3VisionVQImageProcessor's smart_resize (Qwen2-VL's), Python round."""
    import math
    h_bar = round(height / factor) * factor
    w_bar = round(width / factor) * factor
    if h_bar * w_bar > max_pixels:
        beta = math.sqrt((height * width) / max_pixels)
        h_bar = math.floor(height / beta / factor) * factor
        w_bar = math.floor(width / beta / factor) * factor
    elif h_bar * w_bar < min_pixels:
        beta = math.sqrt(min_pixels / (height * width))
        h_bar = math.ceil(height * beta / factor) * factor
        w_bar = math.ceil(width * beta / factor) * factor
    return h_bar, w_bar


def reference(im, crop, size):
    """crop_then_resize, then the processor's resize."""
    if crop is not None:
        w0, h0 = im.size
        l, t, r, b = crop
        l, r = max(0, min(l, w0)), max(0, min(r, w0))
        t, b = max(0, min(t, h0)), max(0, min(b, h0))
        if r > l and b > t:
            im = im.crop((l, t, r, b))
    im = im.resize(size, resample=Image.BICUBIC)
    h, w = smart_resize(im.size[1], im.size[0])
    if (w, h) != im.size:
        im = im.resize((w, h), resample=Image.BICUBIC)
    return np.asarray(im), (w, h)


def main():
    frames = []
    for p in sorted(glob.glob(os.path.join(DATA, "robot_camera_images", "*.png"))):
        im = Image.open(p).convert("RGB")
        frames.append((os.path.basename(p), im))
        w, h = im.size
        if w == 640:
            frames.append((os.path.basename(p) + "[640x360]", im.crop((0, 60, 640, 420))))
            frames.append((os.path.basename(p) + "[480x270]", im.crop((80, 100, 560, 370))))
            frames.append((os.path.basename(p) + "[1280x720]", im.crop((0, 60, 640, 420)).resize((1280, 720), Image.BICUBIC)))
    passed = failed = 0
    with tempfile.TemporaryDirectory() as tmp:
        for view, size in (("front", (256, 144)), ("wrist", (240, 135))):
            for crop in (None, (50, 20, 590, 430), (-10, 0, 5000, 300)):
                same = total = 0
                worst = ""
                for name, im in frames:
                    ref, out_size = reference(im, crop, size)
                    raw = os.path.join(tmp, "in.rgb")
                    np.asarray(im).tofile(raw)
                    out = os.path.join(tmp, "out.rgb")
                    args = [SVLA, "frames", "--size", "%dx%d" % out_size, "--pre-size", "%dx%d" % size, "--out-rgb", out]
                    if crop is not None:
                        args += ["--crop", ",".join(map(str, crop))]
                    r = subprocess.run(args + ["%s:%dx%d" % (raw, im.size[0], im.size[1])], capture_output=True, text=True)
                    if r.returncode != 0:
                        worst = r.stderr.strip()
                        total += ref.size
                        continue
                    ours = np.fromfile(out, dtype=np.uint8)
                    total += ref.size
                    if ours.size == ref.size:
                        eq = int((ours == ref.reshape(-1)).sum())
                        same += eq
                        if eq != ref.size and not worst:
                            worst = "%s: %d values differ" % (name, ref.size - eq)
                    elif not worst:
                        worst = "%s: %d bytes, Pillow %d" % (name, ours.size, ref.size)
                ok = same == total and total > 0
                passed += ok
                failed += not ok
                print("%s  %s %dx%d -> %dx%d, crop %s, %d frames (%s): %d / %d values identical to Pillow%s" % (
                    "PASS" if ok else "FAIL", view, size[0], size[1], out_size[0], out_size[1], crop, len(frames),
                    ", ".join(sorted({"%dx%d" % f.size for _, f in frames})), same, total, "; " + worst if worst else ""))
    print("%d passed, %d failed" % (passed, failed))
    return 0 if failed == 0 else 1


if __name__ == "__main__":
    sys.exit(main())
