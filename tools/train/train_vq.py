#!/usr/bin/python3
"""Trains the miniature Emu3 VisionTokenizer on the 250 Bridge frames (plus augmentations) and writes it
as an Emu3-VisionTokenizer directory: config.json + model.safetensors (Emu3VisionVQModel's names).

  train_vq.py --out DIR [--steps N] [--seed S]

Deterministic (fixed seeds, one thread, deterministic algorithms). The recipe, a plain VQ-VAE:
  1. autoencoder warm-up without quantisation (decoder on the continuous latent);
  2. codebook initialised by k-means over the frames' latents;
  3. VQ training: MSE reconstruction through the straight-through quantiser + codebook loss + 0.25 ×
     commitment, unused codes re-seeded from random latents every 100 steps.
Prints and writes DIR/train_log.json: losses, PSNR of the 250 frames through encode → codes → decode,
codebook use, time.
"""
import argparse
import json
import os
import sys
import time

import numpy as np
import torch
from torch.nn import functional as F

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import common  # noqa: E402
from emu3_vq import Emu3VisionVQ, hf_config  # noqa: E402

MINI_VQ = {
    "ch": 32, "ch_mult": [1, 1, 2, 2], "num_res_blocks": 1, "attn_resolutions": [3],
    "z_channels": 4, "embed_dim": 4, "codebook_size": 32768, "in_channels": 3, "out_channels": 3,
    "temporal_downsample_factor": 4,
}
# svla (and Emu3's vocabulary) has 32 768 visual ids, one per codebook entry, so the codebook keeps that
# size; the miniature trains its first ACTIVE_CODES entries and parks the rest far from every latent
# (FAR in each coordinate), where no latent is ever nearest to them.
ACTIVE_CODES = 512
FAR = 100.0


def all_frames():
    eps = common.episodes()
    return torch.stack([common.load_frame(f) for ep in eps for f in ep["frames"]])


def augment(x, g):
    """Random shifts (up to 4 px, edge-replicated), horizontal flips and brightness/contrast jitter."""
    b = x.shape[0]
    out = torch.empty_like(x)
    pad = F.pad(x, (4, 4, 4, 4), mode="replicate")
    s = x.shape[-1]
    for i in range(b):
        dx, dy = torch.randint(0, 9, (2,), generator=g).tolist()
        img = pad[i, :, dy:dy + s, dx:dx + s]
        if torch.rand(1, generator=g).item() < 0.5:
            img = img.flip(-1)
        gain = 1.0 + 0.2 * (torch.rand(1, generator=g).item() - 0.5)
        bias = 0.1 * (torch.rand(1, generator=g).item() - 0.5)
        out[i] = (img * gain + bias).clamp(-1, 1)
    return out


def kmeans(x, k, iters, g):
    c = x[torch.randperm(x.shape[0], generator=g)[:k]].clone()
    for _ in range(iters):
        a = torch.cdist(x, c).argmin(1)
        sums = torch.zeros_like(c).index_add_(0, a, x)
        counts = torch.bincount(a, minlength=k).float()
        empty = counts == 0
        c = torch.where(empty[:, None], x[torch.randint(0, x.shape[0], (k,), generator=g)], sums / counts.clamp_min(1)[:, None])
    return c


def flat_latents(model, x):
    lat = model.latent(x)  # [B, 1, C, h, w]
    return lat, lat[:, 0].permute(0, 2, 3, 1).reshape(-1, lat.shape[2])


def psnr(model, frames):
    with torch.no_grad():
        codes = torch.cat([model.encode(frames[i:i + 25]) for i in range(0, len(frames), 25)])
        rec = torch.cat([model.decode(codes[i:i + 25]) for i in range(0, len(frames), 25)])
        a = ((frames.clamp(-1, 1) + 1) * 127.5).round()
        b = ((rec.clamp(-1, 1) + 1) * 127.5).round()
        mse = ((a - b) ** 2).mean(dim=(1, 2, 3))
        per = 10 * torch.log10(255.0 ** 2 / mse.clamp_min(1e-10))
    return per.mean().item(), (10 * torch.log10(255.0 ** 2 / mse.mean())).item(), codes


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", required=True)
    ap.add_argument("--steps", type=int, default=120)
    ap.add_argument("--warmup", type=int, default=50)
    ap.add_argument("--batch", type=int, default=4)
    ap.add_argument("--lr", type=float, default=2e-3)
    ap.add_argument("--seed", type=int, default=1)
    args = ap.parse_args()
    common.seed_everything(args.seed)
    g = torch.Generator().manual_seed(args.seed)
    t0 = time.time()
    frames = all_frames()
    model = Emu3VisionVQ(MINI_VQ)
    model.train()
    opt = torch.optim.Adam(model.parameters(), lr=args.lr, betas=(0.9, 0.99))
    sched = torch.optim.lr_scheduler.LambdaLR(
        opt, lambda s: min(1.0, (s + 1) / 100) * (0.1 + 0.9 * 0.5 * (1 + np.cos(np.pi * min(s, args.steps) / args.steps))))
    log = {"config": MINI_VQ, "steps": args.steps, "warmup": args.warmup, "batch": args.batch, "seed": args.seed, "loss": []}
    usage = torch.zeros(MINI_VQ["codebook_size"])
    with torch.no_grad():
        model.quantize.embedding.weight.fill_(FAR)
    for step in range(args.steps):
        idx = torch.randint(0, len(frames), (args.batch,), generator=g)
        x = augment(frames[idx], g)
        if step == args.warmup:  # k-means codebook over the clean frames' latents
            with torch.no_grad():
                lat = torch.cat([flat_latents(model, frames[i:i + 50])[1] for i in range(0, len(frames), 50)])
                model.quantize.embedding.weight.fill_(FAR)
                model.quantize.embedding.weight[:ACTIVE_CODES] = kmeans(lat, ACTIVE_CODES, 10, g)
        lat, flat = flat_latents(model, x)
        if step < args.warmup:
            rec = model.decode_latent(lat)
            loss = rec_loss = F.mse_loss(rec, x)
            vq_loss = torch.zeros(())
        else:
            codes = model.quantize.codes(lat)
            q = model.quantize.lookup(codes)
            vq_loss = F.mse_loss(q, lat.detach()) + 0.25 * F.mse_loss(lat, q.detach())
            q_st = lat + (q - lat).detach()
            rec = model.decode_latent(q_st)
            rec_loss = F.mse_loss(rec, x)
            loss = rec_loss + vq_loss
            usage += torch.bincount(codes.flatten(), minlength=usage.numel()).float()
            if (step - args.warmup) % 100 == 99:  # re-seed codes nobody used in the last 100 steps
                dead = (usage[:ACTIVE_CODES] == 0).nonzero().flatten()
                if len(dead):
                    with torch.no_grad():
                        pick = torch.randint(0, flat.shape[0], (len(dead),), generator=g)
                        model.quantize.embedding.weight[dead] = flat[pick].detach() + 0.01 * torch.randn(len(dead), flat.shape[1], generator=g)
                usage.zero_()
        opt.zero_grad()
        loss.backward()
        opt.step()
        sched.step()
        if step % 50 == 0 or step == args.steps - 1:
            entry = {"step": step, "rec": round(rec_loss.item(), 5), "vq": round(vq_loss.item(), 5), "s": round(time.time() - t0, 1)}
            log["loss"].append(entry)
            print(json.dumps(entry), flush=True)
    model.eval()
    mean_psnr, pooled_psnr, codes = psnr(model, frames)
    log.update({"psnr_mean_db": round(mean_psnr, 2), "psnr_pooled_db": round(pooled_psnr, 2),
                "codes_used": int(codes.unique().numel()), "seconds": round(time.time() - t0, 1)})
    print(json.dumps({k: v for k, v in log.items() if k != "loss"}), flush=True)
    os.makedirs(args.out, exist_ok=True)
    json.dump(hf_config(MINI_VQ), open(os.path.join(args.out, "config.json"), "w"), indent=2)
    json.dump({"do_convert_rgb": True, "do_normalize": True, "do_rescale": True, "do_resize": True,
               "image_mean": [0.5, 0.5, 0.5], "image_std": [0.5, 0.5, 0.5], "min_pixels": 6400, "max_pixels": 1048576,
               "spatial_factor": 8, "resample": 3, "rescale_factor": 1 / 255, "image_processor_type": "Emu3VisionVQImageProcessor"},
              open(os.path.join(args.out, "preprocessor_config.json"), "w"), indent=2)
    state = {k: v for k, v in model.state_dict().items() if not k.endswith("num_batches_tracked")}
    common.write_safetensors(os.path.join(args.out, "model.safetensors"), state)
    json.dump(log, open(os.path.join(args.out, "train_log.json"), "w"), indent=1)


if __name__ == "__main__":
    main()
