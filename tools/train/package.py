#!/usr/bin/python3
"""Packages a trained miniature (train_vq.py + train_lm.py outputs) as tools/train/mini-bridge/ is shipped:

  OUT/vq/  config.json, preprocessor_config.json, model.safetensors, train_log.json, README.md
  OUT/lm/  config.json, generation_config.json, model.safetensors.gz, train_log.json, README.md
  OUT/planner-lm/  the same, of the stage-1 (planner) checkpoint (train_lm.py --stage1-out), when given
  OUT/norm_stats.json, OUT/README.md

The LM's model.safetensors is 95 MB, almost all of it the zero rows of the 184 622-id embedding and head
(emu3_lm.py): gzip (deterministic: no name, mtime 0) brings it to about 1 MB; `make mini-model` unpacks it.
Usage: package.py --vq DIR --lm DIR [--planner-lm DIR] --out DIR
"""
import argparse
import gzip
import hashlib
import json
import os
import shutil
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import common  # noqa: E402


def sha256(path):
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for b in iter(lambda: f.read(1 << 20), b""):
            h.update(b)
    return h.hexdigest()


def table(folder, names):
    rows = ["| file | bytes | sha256 |", "|---|---:|---|"]
    for n in names:
        p = os.path.join(folder, n)
        rows.append(f"| `{n}` | {os.path.getsize(p):,} | `{sha256(p)}` |")
    return "\n".join(rows)


LICENCE = """## Licence
Weights trained by svla's own scripts (tools/train/, svla's licence) from scratch, with no pretrained
weights. Training data: the 25 BridgeData V1 episodes of tests/data/bridge_v1_octo_debug/ (the octo test
fixture, MIT; BridgeData by UC Berkeley RAIL, described by its authors as CC BY 4.0 — see that folder's
README), and the FAST tokenizer of tests/data/fast_tokenizers/ (Apache-2.0). Use with attribution to
BridgeData."""


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--vq", required=True)
    ap.add_argument("--lm", required=True)
    ap.add_argument("--planner-lm", help="the stage-1 checkpoint (train_lm.py --stage1-out)")
    ap.add_argument("--out", required=True)
    args = ap.parse_args()
    vq_out = os.path.join(args.out, "vq")
    os.makedirs(vq_out, exist_ok=True)
    vq_files = ["config.json", "preprocessor_config.json", "model.safetensors", "train_log.json"]
    for n in vq_files:
        shutil.copy(os.path.join(args.vq, n), vq_out)
    shutil.copy(os.path.join(common.HERE, "norm_stats.json"), args.out)
    vlog = json.load(open(os.path.join(args.vq, "train_log.json")))

    open(os.path.join(vq_out, "README.md"), "w").write(f"""# Miniature Emu3 VisionTokenizer (svla's mini StructVLA)

## What
An Emu3-VisionTokenizer directory (Emu3VisionVQModel: encoder, quant_conv, codebook, post_quant_conv,
decoder; Emu3's config fields and state_dict names) at reduced width: ch {vlog['config']['ch']}, ch_mult
{vlog['config']['ch_mult']}, {vlog['config']['num_res_blocks']} res block per level, z/embed 4, temporal factor 4. The codebook has
Emu3's 32 768 entries (svla's vocabulary has one visual id per entry); training uses the first 512, the
others sit far from every latent. `svla-convert --vq` / `--policy … --vq` reads it like the real one.

## How made
`tools/train/train_vq.py` (see its docstring), seed {vlog['seed']}, {vlog['steps']} steps of batch {vlog['batch']}
({vlog['warmup']} autoencoder warm-up steps, then k-means codebook, VQ training), one thread, on 80×80 frames
(PIL bicubic from the 64×64 originals) with shifts, flips and brightness jitter. {vlog['seconds']} s on the
machine it ran on. Reconstruction of the 250 frames through encode → codes → decode: PSNR
{vlog['psnr_mean_db']} dB (mean over frames), {vlog['codes_used']} distinct codes.

## Data
The 250 `image_0` frames of tests/data/bridge_v1_octo_debug/.

{LICENCE}

## Files
{table(vq_out, vq_files)}
""")
    package_lm(args.lm, os.path.join(args.out, "lm"), "policy")
    if args.planner_lm:
        package_lm(args.planner_lm, os.path.join(args.out, "planner-lm"), "planner")
    open(os.path.join(args.out, "README.md"), "w").write(f"""# tools/train/mini-bridge — svla's trained miniature StructVLA (Bridge)

A small StructVLA of the real architecture and token layout, trained from scratch by `make train-mini`
(tools/train/) on the 25 BridgeData episodes of tests/data/bridge_v1_octo_debug/. `make mini-model` converts
it into build/models/mini-bridge.svm (int8), mini-bridge-f32.svm and the planner's mini-bridge-planner.svm. What it can do and what was measured:
docs/mini-model.md.

- `vq/`: the Emu3-VisionTokenizer directory (its README);
- `lm/`: the Emu3ForCausalLM checkpoint after both stages: the policy (its README);
- `planner-lm/`: the same model after stage 1 only: the planner of structured frames (its README), which
  stage 2 overwrites (svla-plan and svla-run's planner worker run it: docs/planner.md);
- `norm_stats.json`: the action q01/q99 of StructVLA's Bridge wrapper (reference/RoboVLMs/eval/simpler/
  model_wrapper.py, its hard-coded Bridge set), key `bridge_robot`; used for training and by svla-convert.

{LICENCE}

## Files
{table(args.out, ["norm_stats.json"])}
""")
    print(f"packaged into {args.out}")


def package_lm(src, out, role):
    """One LM checkpoint as shipped: config, generation config, gzip'd safetensors, train log, README.
    role "policy" is the checkpoint after both stages, "planner" the one after stage 1."""
    os.makedirs(out, exist_ok=True)
    for n in ["config.json", "generation_config.json", "train_log.json"]:
        shutil.copy(os.path.join(src, n), out)
    with open(os.path.join(src, "model.safetensors"), "rb") as f, open(os.path.join(out, "model.safetensors.gz"), "wb") as raw:
        with gzip.GzipFile(filename="", mode="wb", fileobj=raw, mtime=0, compresslevel=9) as z:
            shutil.copyfileobj(f, z)
    llog = json.load(open(os.path.join(src, "train_log.json")))
    lm_sha = sha256(os.path.join(src, "model.safetensors"))
    if role == "planner":
        title, stages = "the planner: stage 1 only", f"""stage 1 only (structured frames, {llog['stage1_steps']}
steps × batch {llog['batch']}, lr {llog['lr']}), on the codes of ../vq; written before stage 2 starts
(`train_lm.py --stage1-out`), so it is the same run as ../lm up to that point. Teacher-forced target-code accuracy
{llog['stage1']['target_code_accuracy']} vs the copy-the-context-frame baseline {llog['stage1']['copy_context_baseline']}
(over {llog['stage1']['codes']} codes). The goal is memorising the next structured frame of each training episode."""
    else:
        title, stages = "the policy: stages 1 and 2", f"""stage 1 (structured frames, {llog['stage1_steps']}
steps × batch {llog['batch']}, lr {llog['lr']}) then stage 2 (FAST action chunks, {llog['stage2_steps']} steps × batch {llog['batch']}),
on the codes of ../vq. Stage 1: teacher-forced target-code accuracy {llog['stage1']['target_code_accuracy']} vs the
copy-the-context-frame baseline {llog['stage1']['copy_context_baseline']}. Stage 2: action-token accuracy (teacher forced)
{llog['stage2']['action_token_accuracy']}, NLL {llog['stage2']['nll']}, samples with every action token right
{llog['stage2'].get('samples_all_tokens_right')}; stage 1's accuracy after stage 2 {llog['stage1_after_stage2']['target_code_accuracy']}
(stage 2 overwrites the planner; ../planner-lm keeps it). {llog['seconds']} s on the machine it ran on. The goal is memorising
the 250 stage-2 samples (the skill is measured on the training episodes' own frames, docs/mini-model.md)."""
    lm_files = ["config.json", "generation_config.json", "model.safetensors.gz", "train_log.json"]
    c = llog["config"]
    open(os.path.join(out, "README.md"), "w").write(f"""# Miniature Emu3ForCausalLM (svla's mini StructVLA, Bridge): {title}

## What
A Hugging Face checkpoint (config.json + model.safetensors, gzip-compressed) of Emu3's Llama architecture
and full vocabulary ({c['vocab_size']} ids: Qwen text, specials, 151854 + code, FAST ids 151642 − fast_id),
hidden {c['hidden_size']}, {c['num_hidden_layers']} layers, {c['num_attention_heads']} query heads of {c['head_dim']} on
{c['num_key_value_heads']} KV head(s), SwiGLU {c['intermediate_size']}, untied head (as Emu3). Only the {llog['trained_rows']}
ids the training sequences use have non-zero embedding and head rows; all others are exactly zero, which
is why the file compresses from 95 MB to about 1 MB. `model.safetensors` (unpacked) sha256: `{lm_sha}`.

## How made
`tools/train/train_lm.py` (see its docstring), seed {llog['seed']}: {stages}

## Data
The 25 episodes of tests/data/bridge_v1_octo_debug/ (frames, actions, instructions); keysteps by
`svla-keysteps extract --preset simpler`; actions normalised with ../norm_stats.json (the Bridge wrapper's
q01/q99) and tokenized with tests/data/fast_tokenizers/fast_bridge_t5_s50.

{LICENCE}

## Files
{table(out, lm_files)}
""")


if __name__ == "__main__":
    main()
