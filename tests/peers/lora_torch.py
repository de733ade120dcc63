"""svla-convert --hf DIR --lora ADAPTER against the same merge done in PyTorch.

Makes small random Llama/Emu3-architecture checkpoints and PEFT LoRA adapters (adapter_config.json
and adapter_model.safetensors with PEFT's key names base_model.model.<module>.lora_A/B.weight),
converts with `svla-convert --hf DIR --lora ADAPTER`, then checks
  1. every merged matrix in the model image (read here from the .svm bytes, docs/model-image.md)
     against W + s·(B @ A) in PyTorch fp32, s = lora_alpha / r (or lora_alpha / sqrt(r) with
     use_rslora), and every other tensor against the base unchanged;
  2. svla's logits (svla-generate --dump-logits) against the fp32 forward pass of
     tests/peers/hf_llama_torch.py on the merged weights;
  3. adapters svla must refuse (DoRA, fan_in_fan_out, trained biases, a regex target_modules, a
     lora_A without its lora_B, a tensor for a module outside target_modules, a rank that does not
     chain) make svla-convert fail with a message naming the field.

Pass: merged weights max|svla − torch| / max|torch| <= 1e-6; logits <= 1e-4.
Usage: lora_torch.py BIN_DIR     (prints "N passed, N failed" last)
"""
import json
import os
import struct
import subprocess
import sys
import tempfile

import numpy as np
import torch

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from hf_llama_torch import make_checkpoint, torch_forward, write_safetensors  # noqa: E402
from peer_checks import report  # noqa: E402  (PASS/FAIL lines and the closing count)

WEIGHT_TOLERANCE = 1e-6
LOGIT_TOLERANCE = 1e-4
MODULES = {"q_proj": "self_attn", "k_proj": "self_attn", "v_proj": "self_attn", "o_proj": "self_attn",
           "gate_proj": "mlp", "up_proj": "mlp", "down_proj": "mlp"}


def read_svm_f32(path):
    """The f32, f16 and bf16 tensors of a model image as fp32, parsed from the bytes as
    docs/model-image.md lays them out (dtype codes 0 f32, 1 f16, 2 bf16; scheme and packing 0)."""
    data = open(path, "rb").read()
    assert data[:8] == b"SVLAIMG\0", "not a model image"
    tensor_count, = struct.unpack_from("<I", data, 64)
    tensor_table, = struct.unpack_from("<Q", data, 72)
    data_offset, = struct.unpack_from("<Q", data, 88)
    out, at = {}, tensor_table
    for _ in range(tensor_count):
        n, = struct.unpack_from("<H", data, at)
        name = data[at + 2:at + 2 + n].decode()
        at += 2 + n
        dtype, scheme, packing, n_dims, group = struct.unpack_from("<BBBBI", data, at)
        at += 8
        dims = struct.unpack_from("<4Q", data, at)[:n_dims]
        at += 32
        off, size, aux_off, aux_size = struct.unpack_from("<4Q", data, at)
        at += 32
        if scheme != 0 or packing != 0:
            continue
        if dtype == 0:
            a = np.frombuffer(data, dtype="<f4", count=size // 4, offset=data_offset + off).copy()
        elif dtype == 1:
            a = np.frombuffer(data, dtype="<f2", count=size // 2, offset=data_offset + off).astype(np.float32)
        elif dtype == 2:  # the top half of an f32
            a = (np.frombuffer(data, dtype="<u2", count=size // 2, offset=data_offset + off).astype(np.uint32) << 16).view(np.float32)
        else:
            continue
        out[name] = torch.from_numpy(a).reshape(dims)
    return out


def make_adapter(cfg, base, r, alpha, targets, seed, rslora=False, dtype=torch.float32, extra_config=None):
    """PEFT-style adapter tensors (both halves random, as after training) and its config."""
    g = torch.Generator().manual_seed(seed)
    tensors = []
    for l in range(cfg["num_hidden_layers"]):
        for m in targets:
            w = base[f"model.layers.{l}.{MODULES[m]}.{m}.weight"]
            out_f, in_f = w.shape
            key = f"base_model.model.model.layers.{l}.{MODULES[m]}.{m}"
            tensors.append((key + ".lora_A.weight", (torch.randn(r, in_f, generator=g) / in_f ** 0.5).to(dtype)))
            tensors.append((key + ".lora_B.weight", (torch.randn(out_f, r, generator=g) * 0.1).to(dtype)))
    config = {"peft_type": "LORA", "task_type": "CAUSAL_LM", "r": r, "lora_alpha": alpha, "lora_dropout": 0.05,
              "target_modules": targets, "use_rslora": rslora, "fan_in_fan_out": False, "bias": "none",
              "use_dora": False, "modules_to_save": None, "rank_pattern": {}, "alpha_pattern": {},
              "init_lora_weights": True, "base_model_name_or_path": "synthetic"}
    config.update(extra_config or {})
    return tensors, config


def write_case(work, name, cfg, base_stored, adapter_tensors, adapter_config):
    model_dir, adapter_dir = os.path.join(work, name + "_base"), os.path.join(work, name + "_lora")
    os.makedirs(model_dir)
    os.makedirs(adapter_dir)
    write_safetensors(os.path.join(model_dir, "model.safetensors"), base_stored)
    with open(os.path.join(model_dir, "config.json"), "w") as f:
        json.dump(cfg, f)
    write_safetensors(os.path.join(adapter_dir, "adapter_model.safetensors"), adapter_tensors)
    with open(os.path.join(adapter_dir, "adapter_config.json"), "w") as f:
        json.dump(adapter_config, f)
    return model_dir, adapter_dir


def convert(bin_dir, model_dir, adapter_dir, image):
    return subprocess.run([os.path.join(bin_dir, "svla-convert"), "--hf", model_dir, "--lora", adapter_dir, "-o", image],
                          capture_output=True, text=True)


def check_merge(bin_dir, work, name, cfg, base_dtype, r, alpha, targets, rslora, adapter_dtype, results):
    base = make_checkpoint(cfg, seed=len(name) + 3)
    stored = [(n, t.to(base_dtype)) for n, t in base.items()]
    tensors, config = make_adapter(cfg, base, r, alpha, targets, seed=len(name), rslora=rslora, dtype=adapter_dtype)
    model_dir, adapter_dir = write_case(work, name, cfg, stored, tensors, config)
    image = os.path.join(work, name + ".svm")
    res = convert(bin_dir, model_dir, adapter_dir, image)
    if res.returncode != 0:
        results.append((name, False, "svla-convert failed: " + res.stderr.strip()))
        return
    # The merge in PyTorch: the stored (rounded) weights and adapter in fp32, PEFT's delta (B @ A) * scaling.
    scaling = alpha / (r ** 0.5 if rslora else r)
    ref = {n: t.float() for n, t in stored}
    lora = dict(tensors)
    for l in range(cfg["num_hidden_layers"]):
        for m in targets:
            key = f"model.layers.{l}.{MODULES[m]}.{m}"
            a, b = lora[f"base_model.model.{key}.lora_A.weight"].float(), lora[f"base_model.model.{key}.lora_B.weight"].float()
            ref[key + ".weight"] = ref[key + ".weight"] + (b @ a) * scaling
    got = read_svm_f32(image)
    worst, merged = 0.0, 0
    for n, want in ref.items():
        if n not in got:
            results.append((f"{name} {n}", False, "missing from the model image (or not f32/f16/bf16)"))
            return
        err = float((got[n] - want).abs().max() / want.abs().max())
        worst = max(worst, err)
        merged += any(n.endswith(f"{m}.weight") for m in targets)
    results.append((f"{name} weights", worst <= WEIGHT_TOLERANCE,
                    f"{merged} merged matrices, max relative error {worst:.2e} (scaling {scaling:g})"))
    # Logits of the merged model.
    tokens = [int(t) for t in torch.randint(0, cfg["vocab_size"], (17,), generator=torch.Generator().manual_seed(3))]
    want = torch_forward(cfg, ref, tokens).numpy()
    out = os.path.join(work, name + ".f32")
    subprocess.run([os.path.join(bin_dir, "svla-generate"), "--model", image, "--tokens", ",".join(map(str, tokens)),
                    "--dump-logits", out, "--mode", "decode"], check=True, capture_output=True)
    logits = np.fromfile(out, dtype=np.float32).reshape(want.shape)
    err = max(float(np.abs(logits[t] - want[t]).max() / np.abs(want[t]).max()) for t in range(want.shape[0]))
    results.append((f"{name} logits", err <= LOGIT_TOLERANCE, f"max relative error {err:.2e}"))


def check_refusal(bin_dir, work, name, cfg, damage, expect, results):
    base = make_checkpoint(cfg, seed=11)
    stored = [(n, t.float()) for n, t in base.items()]
    tensors, config = make_adapter(cfg, base, 4, 8, ["q_proj", "v_proj"], seed=5)
    tensors, config = damage(tensors, config)
    model_dir, adapter_dir = write_case(work, name, cfg, stored, tensors, config)
    res = convert(bin_dir, model_dir, adapter_dir, os.path.join(work, name + ".svm"))
    ok = res.returncode != 0 and expect in res.stderr
    results.append((f"refuse {name}", ok, res.stderr.strip().splitlines()[-1] if res.stderr.strip() else "converted"))


def main():
    bin_dir = sys.argv[1]
    cfg = {"architectures": ["Emu3ForCausalLM"], "model_type": "Emu3", "hidden_act": "silu", "hidden_size": 64,
           "intermediate_size": 112, "num_hidden_layers": 2, "num_attention_heads": 4, "num_key_value_heads": 2,
           "head_dim": 16, "vocab_size": 211, "max_position_embeddings": 64, "rms_norm_eps": 1e-5,
           "rope_theta": 1000000.0, "tie_word_embeddings": False, "rope_scaling": None}
    everything = list(MODULES)
    results = []
    with tempfile.TemporaryDirectory() as work:
        # StructVLA's planner LoRA: r 32, alpha 32, all seven projections.
        check_merge(bin_dir, work, "structvla_r32_f32", cfg, torch.float32, 32, 32, everything, False, torch.float32, results)
        check_merge(bin_dir, work, "bf16_base_rslora_qv", cfg, torch.bfloat16, 8, 16, ["q_proj", "v_proj"], True, torch.float32, results)
        check_merge(bin_dir, work, "bf16_adapter_mlp", cfg, torch.float32, 4, 12, ["gate_proj", "up_proj", "down_proj"], False,
                    torch.bfloat16, results)

        def drop_b(t, c):
            return [x for x in t if not x[0].endswith("layers.1.self_attn.v_proj.lora_B.weight")], c

        def untargeted(t, c):
            return t, dict(c, target_modules=["q_proj"])

        def bad_rank(t, c):
            return t, dict(c, r=3)

        refusals = [
            ("dora", lambda t, c: (t, dict(c, use_dora=True)), "use_dora"),
            ("fan_in_fan_out", lambda t, c: (t, dict(c, fan_in_fan_out=True)), "fan_in_fan_out"),
            ("bias", lambda t, c: (t, dict(c, bias="lora_only")), "bias"),
            ("regex_targets", lambda t, c: (t, dict(c, target_modules=".*proj")), "target_modules"),
            ("modules_to_save", lambda t, c: (t, dict(c, modules_to_save=["lm_head"])), "modules_to_save"),
            ("missing_lora_B", drop_b, "lora_B"),
            ("untargeted_module", untargeted, "target_modules"),
            ("rank_mismatch", bad_rank, "r = 3"),
        ]
        for name, damage, expect in refusals:
            try:
                check_refusal(bin_dir, work, name, cfg, damage, expect, results)
            except Exception as e:
                results.append((f"refuse {name}", False, str(e)))
    return report(results)


if __name__ == "__main__":
    sys.exit(main())
