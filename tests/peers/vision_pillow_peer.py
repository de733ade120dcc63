#!/usr/bin/python3
"""svla's camera-frame path against Pillow and the Emu3 image processor's arithmetic.

Run by tests/peers/vision_pillow_test.sh with Debian's python3-pil / numpy (/usr/bin/python3).
Checks, on the real images of tests/data (robot camera PNGs, BridgeData JPEG frames):
  1. JPEG decode: svla (both backends) vs PIL Image.open(...).convert("RGB")
  2. resize: svla vs PIL Image.resize((W, H), Image.BICUBIC), RGBA sources through convert("RGB"),
     at 200x200, 256x256, 80x80, odd sizes, and enlargements 64 -> 200 / 256
  3. the whole JPEG path: decode + resize, and the LIBERO 180-degree flip
  4. normalisation: bit-identical to Emu3VisionVQImageProcessor's rescale (float64) + normalise (float32)
  5. DCT-domain pre-scaling: deviation from the exact path, reported
Criterion (the brief): every value within +-1 of Pillow; the share of identical values is printed.
The last line is "N passed, N failed".
"""
import glob
import io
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

passed = failed = 0


def check(name, ok, detail=""):
    global passed, failed
    print(("PASS " if ok else "FAIL ") + name + ((": " + detail) if detail else ""))
    if ok:
        passed += 1
    else:
        failed += 1


def run(args):
    r = subprocess.run([SVLA] + args, capture_output=True, text=True)
    if r.returncode != 0:
        raise RuntimeError("svla-vision %s failed: %s" % (args[0], r.stderr.strip()))
    return r.stdout


def compare(name, ours, theirs):
    """Values within +-1; reports the identical share."""
    ours = ours.astype(np.int16).reshape(-1)
    theirs = theirs.astype(np.int16).reshape(-1)
    if ours.size != theirs.size:
        check(name, False, "sizes differ: %d vs %d" % (ours.size, theirs.size))
        return
    d = np.abs(ours - theirs)
    same = int((d == 0).sum())
    check(name, int(d.max()) <= 1,
          "%d values, %d identical (%.4f %%), max |diff| %d" % (d.size, same, 100.0 * same / d.size, int(d.max())))


def main():
    tmp = tempfile.mkdtemp(prefix="svla-vision-peer-")
    pngs = sorted(glob.glob(os.path.join(DATA, "robot_camera_images", "*.png")))
    frames = sorted(glob.glob(os.path.join(DATA, "bridge_v1_octo_debug", "frames", "*", "*.jpg")))
    check("test data present", len(pngs) == 6 and len(frames) == 250, "%d PNGs, %d JPEG frames" % (len(pngs), len(frames)))

    # Robot images as PIL's convert("RGB") gives them, and as raw inputs for svla.
    robot = []
    for p in pngs:
        im = Image.open(p).convert("RGB")
        raw = os.path.join(tmp, os.path.basename(p) + ".rgb")
        with open(raw, "wb") as f:
            f.write(im.tobytes())
        robot.append((im, "%s:%dx%d" % (raw, im.size[0], im.size[1])))

    # Camera-style JPEGs of the robot images, written by PIL (libjpeg-turbo): 4:2:0 q90, 4:4:4 q95, progressive.
    jpegs = []
    for i, (im, _) in enumerate(robot):
        for tag, kw in (("420", dict(quality=90)), ("444", dict(quality=95, subsampling=0)),
                        ("prog", dict(quality=85, progressive=True))):
            path = os.path.join(tmp, "robot%d_%s.jpg" % (i, tag))
            im.save(path, "JPEG", **kw)
            jpegs.append(path)
    all_jpegs = frames + jpegs

    # 1. decode
    ref = np.concatenate([np.asarray(Image.open(p).convert("RGB")).reshape(-1) for p in all_jpegs])
    for backend in ("arena", "turbojpeg"):
        out = os.path.join(tmp, "decoded.rgb")
        run(["decode", "--backend", backend, out] + all_jpegs)
        compare("decode (%s backend) vs PIL, %d JPEGs" % (backend, len(all_jpegs)), np.fromfile(out, np.uint8), ref)

    # 2. resize of raw RGB
    def svla_frames(size, inputs, extra=()):
        out = os.path.join(tmp, "frames.rgb")
        chw = os.path.join(tmp, "frames.f32")
        run(["frames", "--size", "%dx%d" % size, "--out-rgb", out, "--out-chw", chw] + list(extra) + inputs)
        return np.fromfile(out, np.uint8), np.fromfile(chw, np.float32)

    sizes = [(200, 200), (256, 256), (80, 80), (224, 160), (336, 72)]
    for size in sizes:
        ours, _ = svla_frames(size, [r for _, r in robot])
        theirs = np.concatenate([np.asarray(im.resize(size, Image.BICUBIC)).reshape(-1) for im, _ in robot])
        compare("resize robot images (640x480, 320x256) -> %dx%d" % size, ours, theirs)

    bridge = [np.asarray(Image.open(p).convert("RGB")) for p in frames]
    raw_bridge = []
    for i, a in enumerate(bridge):
        path = os.path.join(tmp, "bridge%03d.rgb" % i)
        a.tofile(path)
        raw_bridge.append(path + ":64x64")
    for size in [(200, 200), (256, 256), (80, 80), (32, 32)]:
        ours, _ = svla_frames(size, raw_bridge)
        theirs = np.concatenate([np.asarray(Image.fromarray(a).resize(size, Image.BICUBIC)).reshape(-1) for a in bridge])
        compare("resize 250 Bridge frames 64x64 -> %dx%d" % size, ours, theirs)

    # 3. JPEG end to end (decode + resize), and UniVLA's LIBERO flip img[::-1, ::-1] before the resize
    for size in [(200, 200), (256, 256)]:
        ours, chw = svla_frames(size, all_jpegs)
        theirs = np.concatenate([np.asarray(Image.open(p).convert("RGB").resize(size, Image.BICUBIC)).reshape(-1)
                                 for p in all_jpegs])
        compare("JPEG -> decode -> resize %dx%d, %d JPEGs" % (size + (len(all_jpegs),)), ours, theirs)
        # 4. normalisation, bit for bit
        x = theirs.reshape(len(all_jpegs), size[1], size[0], 3)
        x = (x.astype(np.float64) * (1 / 255)).astype(np.float32)
        x = (x - np.array([0.5] * 3, np.float32)) / np.array([0.5] * 3, np.float32)
        x = x.transpose(0, 3, 1, 2).reshape(-1)
        bits_same = chw.size == x.size and bool(np.all(chw.view(np.uint32) == x.view(np.uint32)))
        check("normalise %dx%d to [-1,1] CHW: bit-identical to the Emu3 processor" % size, bits_same,
              "%d floats" % x.size)
    ours, _ = svla_frames((200, 200), jpegs, ["--rotate-180"])
    theirs = np.concatenate([np.asarray(Image.fromarray(np.asarray(Image.open(p).convert("RGB"))[::-1, ::-1])
                                        .resize((200, 200), Image.BICUBIC)).reshape(-1) for p in jpegs])
    compare("LIBERO flip img[::-1, ::-1] then resize 200x200", ours, theirs)

    # 5. DCT-domain pre-scaling (an option): deviation from Pillow's full-size path, reported
    for size in [(200, 200), (256, 256), (80, 80)]:
        ours, _ = svla_frames(size, jpegs, ["--dct-prescale"])
        theirs = np.concatenate([np.asarray(Image.open(p).convert("RGB").resize(size, Image.BICUBIC)).reshape(-1)
                                 for p in jpegs])
        d = np.abs(ours.astype(np.int16) - theirs.astype(np.int16))
        detail = "mean |diff| %.3f levels, max %d, identical %.2f %%, within +-1 %.2f %%" % (
            d.mean(), d.max(), 100.0 * (d == 0).mean(), 100.0 * (d <= 1).mean())
        check("DCT pre-scale deviation, 18 camera JPEGs 640x480/320x256 -> %dx%d (report; mean < 2 levels)" % size,
              d.mean() < 2.0, detail)

    print("%d passed, %d failed" % (passed, failed))
    return 0 if failed == 0 else 1


if __name__ == "__main__":
    sys.exit(main())
