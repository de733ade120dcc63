#!/usr/bin/python3
"""svla's VQ encoder on the trained miniature tokenizer against PyTorch, on the 250 Bridge frames.

Converts the Emu3-VisionTokenizer directory with `svla-convert --vq`, encodes every frame with
`svla-vision encode --size 80x80` (svla's own JPEG decode, Pillow-exact resize, normalisation) and compares
the codes with emu3_vq.Emu3VisionVQ.encode on PIL's resize of the same frames; reports the latent error.
  vq_parity.py --bin build/bin --vq DIR        (last line "N passed, N failed")
"""
import argparse
import os
import subprocess
import sys
import tempfile

import numpy as np
import torch

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import common  # noqa: E402
from train_lm import load_vq  # noqa: E402


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--bin", required=True)
    ap.add_argument("--vq", required=True)
    args = ap.parse_args()
    torch.set_num_threads(1)
    files = [f for ep in common.episodes() for f in ep["frames"]]
    vq = load_vq(args.vq)
    with torch.no_grad():
        x = torch.stack([common.load_frame(f) for f in files])
        lat = torch.cat([vq.latent(x[i:i + 25])[:, 0] for i in range(0, len(x), 25)])
        codes = torch.cat([vq.quantize.codes(lat[i:i + 25, None])[:, 0] for i in range(0, len(x), 25)]).reshape(len(files), -1).numpy()
    s = common.IMAGE_SIZE
    with tempfile.TemporaryDirectory() as d:
        img = os.path.join(d, "vq.svm")
        subprocess.run([os.path.join(args.bin, "svla-convert"), "--vq", args.vq, "-o", img], check=True, capture_output=True)
        out_c, out_l = os.path.join(d, "codes.i32"), os.path.join(d, "lat.f32")
        subprocess.run([os.path.join(args.bin, "svla-vision"), "encode", "--model", img, "--size", f"{s}x{s}", "--threads", "1",
                        "--out-codes", out_c, "--out-latent", out_l, *files], check=True, capture_output=True)
        sc = np.fromfile(out_c, dtype=np.int32).reshape(len(files), -1)
        sl = np.fromfile(out_l, dtype=np.float32).reshape(lat.shape)
    same = (sc == codes)
    err = np.abs(sl - lat.numpy()).max() / np.abs(lat.numpy()).max()
    ok = bool(same.all())
    print(f"{'PASS' if ok else 'FAIL'}  VQ codes of {len(files)} frames: {same.sum()}/{same.size} positions identical, "
          f"{same.all(1).sum()} frames entirely; latent max error {err:.2e} of its range; {len(np.unique(codes))} distinct codes")
    print(f"{int(ok)} passed, {int(not ok)} failed")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
