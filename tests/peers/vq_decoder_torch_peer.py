#!/usr/bin/python3
"""svla's Emu3 VQ decoder against a PyTorch model of the same architecture (tests/peers/vq_torch_model.py,
VqModel.decode: Emu3's literal path, all 4 frames through the 2-D decoder, frame 0 kept).

Two tokenizers, each written as an Emu3-VisionTokenizer folder and converted with `svla-convert --vq`:
  * random weights at reduced width (ch 32, Emu3's ch_mult [1, 2, 2, 4], 2 res blocks, attention at
    level 3, the full 32 768-entry codebook), random codes on an 8x8 and a 6x10 grid;
  * the mini model's trained tokenizer (tools/train/mini-bridge/vq, as shipped), on the codes its
    encoder gives real BridgeData frames at 80x80 (10x10 codes).
`svla-vision vq-decode` writes the image before postprocessing (float32), the postprocessed RGB8 and a
PNG. Criteria: image RMS difference <= 1e-4; RGB8 (Emu3VisionVQImageProcessor.postprocess, numpy)
identical on >= 99.9 % of values; the PNG reads back (Pillow) as the RGB8.

  vq_decoder_torch_peer.py [--threads 2] [--isa NAME] [--keep DIR] [--ch 32] [--grid 8x8] [--no-mini]

`make test` runs ch 32; the full width (Emu3's ch 256, 161 M decoder parameters) is
  vq_decoder_torch_peer.py --ch 256 --grid 4x4 --no-mini
The last line is "N passed, N failed".
"""
import argparse
import glob
import json
import os
import shutil
import sys
import tempfile
import time

import numpy as np
import torch
from PIL import Image

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import vq_torch_model as vqm  # noqa: E402
from peer_checks import Checks, emu3_pixels, run_tool  # noqa: E402

ROOT = os.environ.get("SVLA_ROOT", os.path.join(os.path.dirname(__file__), "..", ".."))
BUILD = os.environ.get("SVLA_BUILD", os.path.join(ROOT, "build"))
DATA = os.path.join(ROOT, "tests", "data")
MINI_VQ = os.path.join(ROOT, "tools", "train", "mini-bridge", "vq")
check = Checks()




def run(tool, args):
    return run_tool(BUILD, tool, args)


def read_safetensors(path):
    with open(path, "rb") as f:
        raw = f.read()
    n = int.from_bytes(raw[:8], "little")
    header = json.loads(raw[8:8 + n])
    dtypes = {"F32": torch.float32, "I64": torch.int64}
    out = {}
    for name, info in header.items():
        if name == "__metadata__":
            continue
        a, b = info["data_offsets"]
        t = torch.frombuffer(bytearray(raw[8 + n + a:8 + n + b]), dtype=dtypes[info["dtype"]])
        out[name] = t.reshape(info["shape"]).clone()
    return out




def compare(label, model, svm, codes, tmp, isa, threads, literal=False):
    """codes: int32 [n, h, w]. Decodes with svla and PyTorch (Emu3's literal 4-frame path when literal,
    else the 2-D decoder on frame 0 alone, checked equal to it once), checks the criteria."""
    n, gh, gw = codes.shape
    codes_path = os.path.join(tmp, "codes.i32")
    codes.astype(np.int32).tofile(codes_path)
    img_path, rgb_path, png_path = (os.path.join(tmp, f) for f in ("image.f32", "image.rgb", "image.png"))
    log = run("svla-vision", ["vq-decode", "--model", svm, "--grid", "%dx%d" % (gw, gh), "--threads", str(threads),
                              "--out-image", img_path, "--out-rgb", rgb_path, "--png", png_path, codes_path] + isa)
    ms = [float(l.split()[1]) for l in log.splitlines() if l.startswith("decode:")]
    t0 = time.time()
    with torch.no_grad():
        ref = model.decode(torch.from_numpy(codes.astype(np.int64)), first_frame_only=not literal).numpy()
    torch_ms = 1000 * (time.time() - t0) / n
    got = np.fromfile(img_path, np.float32).reshape(ref.shape)
    rms = float(np.sqrt(((got - ref) ** 2).mean()))
    check("%s: %d grid(s) of %dx%d codes -> %dx%d images within 1e-4 RMS of PyTorch" % (
        label, n, gw, gh, ref.shape[3], ref.shape[2]), rms <= 1e-4,
        "RMS %.3g, max |diff| %.3g (image RMS %.3g, max |x| %.3g); svla %.1f ms per image, PyTorch %.0f ms (%s)" % (
            rms, float(np.abs(got - ref).max()), float(np.sqrt((ref ** 2).mean())), float(np.abs(ref).max()),
            float(np.mean(ms)), torch_ms, "4 frames" if literal else "frame 0"))
    print("  " + log.splitlines()[0])
    ref8 = np.stack([vqm.emu3_postprocess(r) for r in ref])
    got8 = np.fromfile(rgb_path, np.uint8).reshape(ref8.shape)
    same = float((got8 == ref8).mean())
    check("%s: RGB8 (Emu3 postprocess) identical to PyTorch + numpy on >= 99.9 %% of values" % label, same >= 0.999,
          "%.4f %% of %d; max |diff| %d" % (100 * same, got8.size, int(np.abs(got8.astype(int) - ref8).max())))
    # The RGB8 of svla's own floats through the numpy postprocess: the arithmetic itself, bit for bit.
    own8 = np.stack([vqm.emu3_postprocess(g) for g in got])
    check("%s: svla's postprocess equals numpy's on svla's floats, every value" % label, bool((own8 == got8).all()))
    png = np.asarray(Image.open(png_path).convert("RGB"))
    check("%s: the PNG reads back (Pillow) as the RGB8 of the first grid" % label, bool((png == got8[0]).all()))
    return ref, got


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--isa", default="")
    ap.add_argument("--keep", default="")
    ap.add_argument("--ch", type=int, default=32)
    ap.add_argument("--grid", default="8x8")
    ap.add_argument("--no-mini", action="store_true")
    args = ap.parse_args()
    gw, gh = map(int, args.grid.split("x"))
    torch.set_num_threads(args.threads)
    tmp = args.keep or tempfile.mkdtemp(prefix="svla-vq-decoder-peer-")
    os.makedirs(tmp, exist_ok=True)
    isa = ["--isa", args.isa] if args.isa else []

    # 1. Random weights, a real-shaped Emu3-VisionTokenizer folder (encoder and decoder).
    cfg = {"ch": args.ch, "ch_mult": [1, 2, 2, 4], "num_res_blocks": 2, "attn_resolutions": [3], "z_channels": 4,
           "embed_dim": 4, "codebook_size": 32768, "in_channels": 3, "temporal_downsample_factor": 4}
    model = vqm.VqModel(cfg)
    vqm.randomize(model, seed=2025)
    with torch.no_grad():
        g = torch.Generator().manual_seed(7)
        model.quantize.embedding.weight.copy_(torch.randn(cfg["codebook_size"], cfg["embed_dim"], generator=g))
    folder = os.path.join(tmp, "Emu3-VisionTokenizer-random")
    os.makedirs(folder, exist_ok=True)
    with open(os.path.join(folder, "config.json"), "w") as f:
        json.dump(vqm.hf_config(cfg), f)
    vqm.write_safetensors(os.path.join(folder, "model.safetensors"), model.state_dict())
    svm = os.path.join(tmp, "random.svm")
    run("svla-convert", ["--vq", folder, "-o", svm])
    check("svla-convert --vq of a random Emu3-VisionTokenizer folder wrote encoder and decoder",
          os.path.getsize(svm) > 0, "%d bytes" % os.path.getsize(svm))
    rng = np.random.default_rng(11)
    label = "random ch %d" % args.ch
    if args.ch <= 64:  # Emu3's literal path costs 4 passes of the 2-D decoder: at the reduced width only
        compare(label + ", Emu3's 4-frame path", model, svm, rng.integers(0, cfg["codebook_size"], (1, 6, 10)), tmp,
                isa, args.threads, literal=True)
    grid = torch.from_numpy(rng.integers(0, cfg["codebook_size"], (1, 4, 4)))
    with torch.no_grad():
        d = float((model.decode(grid) - model.decode(grid, first_frame_only=True)).abs().max())
    check("PyTorch: frame 0 of Emu3's 4-frame decode equals the 2-D decoder on frame 0 alone", d <= 1e-6,
          "max |diff| %.3g" % d)
    compare(label, model, svm, rng.integers(0, cfg["codebook_size"], (2, gh, gw)), tmp, isa, args.threads)
    if not args.no_mini:
        mini_checks(tmp, isa, args.threads)
    if not args.keep:
        shutil.rmtree(tmp, ignore_errors=True)
    return check.summary()


def mini_checks(tmp, isa, threads):
    """2. The mini model's trained tokenizer, on the codes of real frames."""
    with open(os.path.join(MINI_VQ, "config.json")) as f:
        mini_cfg = json.load(f)
    mini = vqm.VqModel(mini_cfg)
    mini.load_state_dict(read_safetensors(os.path.join(MINI_VQ, "model.safetensors")), strict=True)
    mini.eval()
    mini_svm = os.path.join(tmp, "mini.svm")
    run("svla-convert", ["--vq", MINI_VQ, "-o", mini_svm])
    check("svla-convert --vq of tools/train/mini-bridge/vq wrote encoder and decoder", os.path.getsize(mini_svm) > 0,
          "%d bytes" % os.path.getsize(mini_svm))
    frames = sorted(glob.glob(os.path.join(DATA, "bridge_v1_octo_debug", "frames", "*", "image_0_t00.jpg")))[:2]
    rgb = [np.asarray(Image.open(p).convert("RGB").resize((80, 80), Image.BICUBIC)) for p in frames]
    x = torch.stack([emu3_pixels(a) for a in rgb])
    with torch.no_grad():
        codes, _ = mini.encode(x, frames_identical=True)
    ref, got = compare("mini (trained)", mini, mini_svm, codes.numpy(), tmp, isa, threads)
    # Reported, not a criterion: how well the tokenizer draws the frames back (PSNR of the RGB8).
    got8 = np.stack([vqm.emu3_postprocess(g) for g in got]).astype(np.float64)
    mse = ((got8 - np.stack(rgb).astype(np.float64)) ** 2).mean(axis=(1, 2, 3))
    print("INFO mini tokenizer: encode -> svla decode PSNR %s dB over %d BridgeData frames at 80x80" % (
        ", ".join("%.1f" % (10 * np.log10(255 ** 2 / m)) for m in mse), len(rgb)))


if __name__ == "__main__":
    sys.exit(main())
