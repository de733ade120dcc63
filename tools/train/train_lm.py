#!/usr/bin/python3
"""Trains the miniature Emu3ForCausalLM in StructVLA's two stages on the 25 Bridge episodes and writes an
HF checkpoint directory (config.json + model.safetensors, Emu3's tensor names and full vocabulary).

  train_lm.py --vq VQDIR --keysteps-bin build/bin/svla-keysteps --out DIR [--stage1-steps N] [--stage2-steps N] [--batch B] [--lr LR]

Stage 1 (planner; KEYSTEPS §9, Emu3PlannerDataset): the next structured frame. Keysteps from `svla-keysteps
extract --preset simpler` on these episodes (normalised with the policy's q01/q99); per sample one episode,
one candidate target k = k_j + g (g = 0..4 while before the next keystep: planner_expand_by_offset, the
sliding-window augmentation), the context frame k − 5 (stride = action_frames; at most frames − 1 = 1 context
frame, none at or before the previous keystep). Sequence [bos + text][context block][target block]; loss on
visual tokens only: the target's weighted 3, the context's 1 (supervise_context, Simpler).

Stage 2 (policy; UniVLA/StructVLA SFT, the Bridge wrapper's layout): for every step t of every episode the
window of the last min(t + 1, 4) observations, each `boi "1*10*10" img <codes> eof eoi` `boa`, followed by
its action chunk (the K = 5 actions from that step, normalised, FAST-encoded with fast_bridge_t5_s50,
LM ids 151642 − fast_id) and `eoa`: exactly the prompt svla-policy builds when the episode's frames are
replayed one per step, with the true chunks in place of the generated ones. Loss on the action tokens and
eoa only. Chunks that run past the episode's 10 steps repeat its last action.

Deterministic: fixed seeds, one thread, deterministic algorithms, data order from a seeded generator.
"""
import argparse
import csv
import json
import os
import subprocess
import sys
import tempfile
import time

import numpy as np
import torch

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import common  # noqa: E402
import layout as L  # noqa: E402
from emu3_lm import MiniEmu3, mini_config  # noqa: E402
from emu3_vq import Emu3VisionVQ  # noqa: E402

WINDOW = 4
PLANNER_STRIDE = 5  # action_frames (no dataset_fps key in these frames' paths)
PLANNER_GROUPS = 5  # max_groups_per_keystep
TARGET_WEIGHT, CONTEXT_WEIGHT = 3.0, 1.0


def load_vq(d):
    cfg = json.load(open(os.path.join(d, "config.json")))
    m = Emu3VisionVQ(cfg)
    state = common.read_safetensors(os.path.join(d, "model.safetensors"))
    m.load_state_dict(state, strict=False)
    m.eval()
    return m


def frame_codes(vq, eps):
    with torch.no_grad():
        out = []
        for ep in eps:
            x = torch.stack([common.load_frame(f) for f in ep["frames"]])
            out.append(vq.encode(x).reshape(len(ep["frames"]), -1).tolist())
    return out


def keysteps(bin_path, eps_json, norm_stats):
    with tempfile.TemporaryDirectory() as d:
        subprocess.run([bin_path, "extract", "--preset", "simpler", "--in", eps_json, "--norm-stats", norm_stats, "--out", d],
                       check=True, capture_output=True)
        ks = {}
        with open(os.path.join(d, "triplets_manifest.csv")) as f:
            for row in csv.DictReader(f):
                ks.setdefault(int(row["episode_id"]), set()).add(int(row["step_keystep"]))
    return {e: sorted(s) for e, s in ks.items()}


def planner_candidates(ks, n):
    """(context or None, target) pairs of one episode (KEYSTEPS §9.2, §9.3)."""
    ks = [k for k in ks if 0 <= k < n] or [n // 2, n - 1]
    out = []
    for j, kj in enumerate(ks):
        nxt = ks[j + 1] if j + 1 < len(ks) else n
        prev = ks[j - 1] if j > 0 else -1
        for g in range(PLANNER_GROUPS):
            k = kj + g
            if k >= nxt:
                break
            c = k - PLANNER_STRIDE
            out.append((c if c > prev and c >= 0 else None, k))
    return out


def build_data(args):
    eps = common.episodes()
    vq = load_vq(args.vq)
    side = common.IMAGE_SIZE // 8
    codes = frame_codes(vq, eps)
    texts = sorted({ep["instruction"] for ep in eps})
    text_ids = dict(zip(texts, L.instruction_ids(texts)))
    q01, q99 = L.norm_bounds()
    chunks, where = [], []
    for e, ep in enumerate(eps):
        a = L.normalise(ep["action"], q01, q99)
        for t in range(len(a)):
            idx = [min(t + i, len(a) - 1) for i in range(L.K)]
            chunks.append(a[idx])
            where.append((e, t))
    fast = L.fast_encode(chunks)
    chunk_ids = {}
    for (e, t), f in zip(where, fast):
        chunk_ids[(e, t)] = [L.LAST_TEXT_ID - i for i in f] + [L.EOA]
    ks = keysteps(args.keysteps_bin, os.path.join(common.BRIDGE, "episodes.json"), os.path.join(common.HERE, "norm_stats.json"))
    return {"eps": eps, "codes": codes, "side": side, "text_ids": text_ids, "chunk_ids": chunk_ids, "keysteps": ks,
            "chunks": {w: c for w, c in zip(where, chunks)}, "codebook": vq.cfg["codebook_size"]}


def planner_sample(data, e, ctx, k):
    ep, side = data["eps"][e], data["side"]
    ids = [L.BOS] + data["text_ids"][ep["instruction"]]
    w = [0.0] * len(ids)
    for frame, weight in ((ctx, CONTEXT_WEIGHT), (k, TARGET_WEIGHT)):
        if frame is None:
            continue
        block = L.image_block(data["codes"][e][frame], side, side)
        ids += block
        w += [weight if t >= L.VISUAL_BASE else 0.0 for t in block]
    return ids, w


def policy_sample(data, e, t):
    ep, side = data["eps"][e], data["side"]
    ids = [L.BOS] + data["text_ids"][ep["instruction"]]
    w = [0.0] * len(ids)
    for i in range(max(0, t - WINDOW + 1), t + 1):
        obs = L.image_block(data["codes"][e][i], side, side) + [L.BOA]
        act = data["chunk_ids"][(e, i)]
        ids += obs + act
        w += [0.0] * len(obs) + [1.0] * len(act)
    return ids, w


def as_training(ids, w):
    """Next-token form: inputs ids[:-1], targets ids[1:], the weight of the target token."""
    return torch.tensor([ids[:-1]]), torch.tensor([ids[1:]]), torch.tensor([w[1:]])


def padded_batch(samples):
    """Samples of different lengths as one [B, N] batch: each padded at its end (eoa as input and target,
    weight 0). Under the causal mask a padding position comes after every real one and so changes nothing
    the real positions see; with weight 0 it adds nothing to the loss."""
    n = max(s[0].shape[1] for s in samples)
    ids = torch.full((len(samples), n), L.EOA, dtype=torch.long)
    tgt = torch.full((len(samples), n), L.EOA, dtype=torch.long)
    w = torch.zeros(len(samples), n)
    for b, (i, t, ww) in enumerate(samples):
        m = i.shape[1]
        ids[b, :m], tgt[b, :m], w[b, :m] = i[0], t[0], ww[0]
    return ids, tgt, w


def run_stage(model, samples, steps, lr, batch, g, log, name, t0):
    """AdamW, 20 warm-up steps, cosine to 0.1·lr; each step one padded batch of `batch` samples drawn with
    replacement from the seeded generator."""
    opt = torch.optim.AdamW(model.parameters(), lr=lr, betas=(0.9, 0.95), weight_decay=0.0)
    sched = torch.optim.lr_scheduler.LambdaLR(opt, lambda s: min(1.0, (s + 1) / 20) * (0.1 + 0.9 * 0.5 * (1 + np.cos(np.pi * s / steps))))
    model.train()
    for step in range(steps):
        opt.zero_grad()
        pick = torch.randint(0, len(samples), (batch,), generator=g).tolist()
        loss, _, _ = model.loss(*padded_batch([samples[i] for i in pick]))
        loss.backward()
        torch.nn.utils.clip_grad_norm_(model.parameters(), 1.0)
        opt.step()
        sched.step()
        if step % 25 == 0 or step == steps - 1:
            entry = {"stage": name, "step": step, "loss": round(loss.item(), 4), "s": round(time.time() - t0, 1)}
            log.append(entry)
            print(json.dumps(entry), flush=True)


def evaluate(model, samples):
    model.eval()
    with torch.no_grad():
        nll, acc, n, whole = 0.0, 0, 0, 0
        for ids, tgt, w in samples:
            _, l, right = model.loss(ids, tgt, w)
            nll += l.sum().item()
            acc += right.sum().item()
            n += l.numel()
            whole += bool(right.all())
    return nll / n, acc / n, whole / len(samples)


def planner_skill(model, data):
    """Teacher-forced argmax of the target frame's codes vs the true codes, and the copy-the-context-frame
    baseline, over every candidate that has a context frame."""
    model.eval()
    right = copy = n = 0
    with torch.no_grad():
        for e in range(len(data["eps"])):
            for ctx, k in planner_candidates(data["keysteps"].get(e, []), len(data["codes"][e])):
                if ctx is None:
                    continue
                ids, w = planner_sample(data, e, ctx, k)
                inp, tgt, wt = as_training(ids, w)
                h = model.hidden(inp)[0]
                sel = (wt[0] == TARGET_WEIGHT).nonzero().flatten()
                pred = model.rows[(h[sel] @ model.head.t()).argmax(1)] - L.VISUAL_BASE
                true = torch.tensor(data["codes"][e][k])
                right += (pred == true).sum().item()
                copy += (torch.tensor(data["codes"][e][ctx]) == true).sum().item()
                n += true.numel()
    return {"target_code_accuracy": round(right / max(n, 1), 4), "copy_context_baseline": round(copy / max(n, 1), 4), "codes": n}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--vq", required=True)
    ap.add_argument("--keysteps-bin", required=True)
    ap.add_argument("--out", required=True)
    ap.add_argument("--stage1-steps", type=int, default=600)
    ap.add_argument("--stage2-steps", type=int, default=3000)
    ap.add_argument("--batch", type=int, default=8)
    ap.add_argument("--lr", type=float, default=1e-2)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--hidden", type=int, default=64, help="hidden size (2 query heads on 1 KV head)")
    ap.add_argument("--layers", type=int, default=2)
    ap.add_argument("--intermediate", type=int, default=176, help="SwiGLU width")
    ap.add_argument("--stage1-out", help="also write the stage-1 (planner) checkpoint here, before stage 2 overwrites it")
    args = ap.parse_args()
    common.seed_everything(args.seed)
    g = torch.Generator().manual_seed(args.seed)
    t0 = time.time()
    data = build_data(args)
    print(json.dumps({"keysteps": {str(k): v for k, v in data["keysteps"].items()}, "prep_s": round(time.time() - t0, 1)}), flush=True)

    rows = set()
    planner, policy, policy_train = [], [], []
    for e, ep in enumerate(data["eps"]):
        for ctx, k in planner_candidates(data["keysteps"].get(e, []), len(ep["frames"])):
            planner.append(as_training(*planner_sample(data, e, ctx, k)))
        for t in range(len(ep["frames"])):
            ids, w = policy_sample(data, e, t)
            rows.update(ids)
            policy.append(as_training(ids, w))
            # Sample t is a prefix of sample t + 1 while the window still starts at frame 0 (t + 1 < 4):
            # under the causal mask its loss terms are the first terms of t + 1's, so only the longer is trained.
            if t + 1 >= WINDOW or t + 1 == len(ep["frames"]):
                policy_train.append(policy[-1])
    rows.update(L.LAST_TEXT_ID - f for f in range(L.FAST_VOCAB))
    rows.update([L.BOS, L.BOI, L.IMG, L.EOF, L.EOI, L.BOA, L.EOA])
    config = mini_config(hidden=args.hidden, layers=args.layers, intermediate=args.intermediate)
    model = MiniEmu3(config, rows)
    log = {"config": config, "trained_rows": len(model.rows), "planner_samples": len(planner), "policy_samples": len(policy), "policy_samples_trained": len(policy_train),
           "stage1_steps": args.stage1_steps, "stage2_steps": args.stage2_steps, "batch": args.batch, "lr": args.lr,
           "seed": args.seed, "loss": []}
    run_stage(model, planner, args.stage1_steps, args.lr, args.batch, g, log["loss"], "planner", t0)
    log["stage1"] = planner_skill(model, data)
    log["stage1"]["nll"], log["stage1"]["token_accuracy"], _ = evaluate(model, planner)
    print(json.dumps({"stage1": log["stage1"]}), flush=True)
    if args.stage1_out:
        save_checkpoint(args.stage1_out, config, model, {k: log[k] for k in log if k != "loss"} | {"loss": list(log["loss"])})
    run_stage(model, policy_train, args.stage2_steps, args.lr, args.batch, g, log["loss"], "policy", t0)
    nll, acc, whole = evaluate(model, policy)
    log["stage2"] = {"nll": round(nll, 4), "action_token_accuracy": round(acc, 4), "samples_all_tokens_right": round(whole, 4)}
    log["stage1_after_stage2"] = planner_skill(model, data)
    log["seconds"] = round(time.time() - t0, 1)
    print(json.dumps({k: log[k] for k in ("stage2", "stage1_after_stage2", "seconds")}), flush=True)
    save_checkpoint(args.out, config, model, log)


def save_checkpoint(out, config, model, log):
    """An HF checkpoint directory: config.json, generation_config.json, model.safetensors, train_log.json."""
    os.makedirs(out, exist_ok=True)
    json.dump(config, open(os.path.join(out, "config.json"), "w"), indent=2)
    json.dump({"bos_token_id": L.BOS, "eos_token_id": L.EOA, "pad_token_id": L.PAD, "do_sample": False, "max_new_tokens": 100},
              open(os.path.join(out, "generation_config.json"), "w"), indent=2)
    common.write_safetensors(os.path.join(out, "model.safetensors"), model.to_hf_state_dict())
    json.dump(log, open(os.path.join(out, "train_log.json"), "w"), indent=1)


if __name__ == "__main__":
    main()
