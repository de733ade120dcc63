"""svla's --hf converter and decoder against a plain PyTorch forward pass of a Llama decoder.

Makes small random Llama-architecture checkpoints (GQA, half-split RoPE, untied or tied head; f32,
bf16 and f16 weights; one file or two shards with an index), writes them as safetensors by hand
(Debian has no safetensors package), converts each with `svla-convert --hf`, dumps svla's logits with
`svla-generate --tokens ... --dump-logits`, and compares them with the forward pass below, written
from the Llama / Emu3 modeling code's definitions (RMSNorm in fp32, rotate_half RoPE, repeat_kv GQA,
causal softmax attention scaled by 1/sqrt(head_dim), SwiGLU MLP).

Pass: for every position, max|svla − torch| / max|torch| ≤ 1e-4.
Usage: hf_llama_torch.py BIN_DIR     (prints "N passed, N failed" last)
"""
import json
import os
import struct
import subprocess
import sys
import tempfile

import numpy as np
import torch
from peer_checks import report  # noqa: E402  (PASS/FAIL lines and the closing count)

TOLERANCE = 1e-4


def write_safetensors(path, tensors):
    """tensors: list of (name, torch tensor in its storage dtype)."""
    header, blobs, offset = {}, [], 0
    names = {torch.float32: "F32", torch.bfloat16: "BF16", torch.float16: "F16"}
    for name, t in tensors:
        t = t.contiguous()
        if t.dtype == torch.bfloat16:
            data = t.view(torch.int16).numpy().tobytes()
        else:
            data = t.numpy().tobytes()
        header[name] = {"dtype": names[t.dtype], "shape": list(t.shape), "data_offsets": [offset, offset + len(data)]}
        blobs.append(data)
        offset += len(data)
    header["__metadata__"] = {"format": "pt"}
    text = json.dumps(header, separators=(",", ":")).encode()
    text += b" " * ((8 - len(text) % 8) % 8)
    with open(path, "wb") as f:
        f.write(struct.pack("<Q", len(text)))
        f.write(text)
        for b in blobs:
            f.write(b)


def make_checkpoint(cfg, seed):
    g = torch.Generator().manual_seed(seed)
    d, h, hd = cfg["hidden_size"], cfg["intermediate_size"], cfg["head_dim"]
    nh, nkv, v = cfg["num_attention_heads"], cfg["num_key_value_heads"], cfg["vocab_size"]

    def mat(rows, cols):
        return torch.randn(rows, cols, generator=g) / cols ** 0.5

    def norm(n):
        return 1.0 + 0.2 * torch.randn(n, generator=g)

    w = {"model.embed_tokens.weight": torch.randn(v, d, generator=g)}
    for l in range(cfg["num_hidden_layers"]):
        p = f"model.layers.{l}."
        w[p + "input_layernorm.weight"] = norm(d)
        w[p + "self_attn.q_proj.weight"] = mat(nh * hd, d)
        w[p + "self_attn.k_proj.weight"] = mat(nkv * hd, d)
        w[p + "self_attn.v_proj.weight"] = mat(nkv * hd, d)
        w[p + "self_attn.o_proj.weight"] = mat(d, nh * hd)
        w[p + "post_attention_layernorm.weight"] = norm(d)
        w[p + "mlp.gate_proj.weight"] = mat(h, d)
        w[p + "mlp.up_proj.weight"] = mat(h, d)
        w[p + "mlp.down_proj.weight"] = mat(d, h)
    w["model.norm.weight"] = norm(d)
    if not cfg["tie_word_embeddings"]:
        w["lm_head.weight"] = mat(v, d)
    return w


def rms_norm(x, weight, eps):
    x32 = x.float()
    return x32 * torch.rsqrt(x32.pow(2).mean(-1, keepdim=True) + eps) * weight


def rotate_half(x):
    half = x.shape[-1] // 2
    return torch.cat((-x[..., half:], x[..., :half]), dim=-1)


def torch_forward(cfg, w, tokens):
    """Logits [T, vocab] of a Llama decoder in fp32."""
    d, hd = cfg["hidden_size"], cfg["head_dim"]
    nh, nkv = cfg["num_attention_heads"], cfg["num_key_value_heads"]
    eps, theta = cfg["rms_norm_eps"], cfg["rope_theta"]
    T = len(tokens)
    pos = torch.arange(T)
    inv_freq = 1.0 / (theta ** (torch.arange(0, hd, 2, dtype=torch.int64).float() / hd))
    freqs = torch.outer(pos.float(), inv_freq)
    emb = torch.cat((freqs, freqs), dim=-1)
    cos, sin = emb.cos()[:, None, :], emb.sin()[:, None, :]
    mask = torch.full((T, T), float("-inf")).triu(1)

    x = w["model.embed_tokens.weight"][torch.tensor(tokens)]
    for l in range(cfg["num_hidden_layers"]):
        p = f"model.layers.{l}."
        a = rms_norm(x, w[p + "input_layernorm.weight"], eps)
        q = (a @ w[p + "self_attn.q_proj.weight"].T).view(T, nh, hd)
        k = (a @ w[p + "self_attn.k_proj.weight"].T).view(T, nkv, hd)
        v = (a @ w[p + "self_attn.v_proj.weight"].T).view(T, nkv, hd)
        q = q * cos + rotate_half(q) * sin
        k = k * cos + rotate_half(k) * sin
        k = k.repeat_interleave(nh // nkv, dim=1)  # repeat_kv: KV head j serves query heads j·g .. j·g+g−1
        v = v.repeat_interleave(nh // nkv, dim=1)
        scores = torch.einsum("thd,shd->hts", q, k) / hd ** 0.5 + mask
        att = torch.softmax(scores.float(), dim=-1)
        o = torch.einsum("hts,shd->thd", att, v).reshape(T, nh * hd)
        x = x + o @ w[p + "self_attn.o_proj.weight"].T
        m = rms_norm(x, w[p + "post_attention_layernorm.weight"], eps)
        gate = m @ w[p + "mlp.gate_proj.weight"].T
        up = m @ w[p + "mlp.up_proj.weight"].T
        x = x + (torch.nn.functional.silu(gate) * up) @ w[p + "mlp.down_proj.weight"].T
    x = rms_norm(x, w["model.norm.weight"], eps)
    head = w["model.embed_tokens.weight"] if cfg["tie_word_embeddings"] else w["lm_head.weight"]
    return x @ head.T


def run(cmd):
    r = subprocess.run(cmd, capture_output=True, text=True)
    if r.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} failed:\n{r.stderr}")
    return r


def check_case(bin_dir, work, name, cfg, dtype, shards, results):
    folder = os.path.join(work, name)
    os.makedirs(folder)
    weights = make_checkpoint(cfg, seed=len(name))
    stored = [(n, t.to(dtype)) for n, t in weights.items()]
    if shards == 1:
        write_safetensors(os.path.join(folder, "model.safetensors"), stored)
    else:
        half = len(stored) // 2
        parts = [stored[:half], stored[half:]]
        weight_map = {}
        for i, part in enumerate(parts):
            fname = f"model-{i + 1:05d}-of-{len(parts):05d}.safetensors"
            write_safetensors(os.path.join(folder, fname), part)
            weight_map.update({n: fname for n, _ in part})
        with open(os.path.join(folder, "model.safetensors.index.json"), "w") as f:
            json.dump({"metadata": {}, "weight_map": weight_map}, f)
    with open(os.path.join(folder, "config.json"), "w") as f:
        json.dump(cfg, f)
    image = os.path.join(work, name + ".svm")
    run([os.path.join(bin_dir, "svla-convert"), "--hf", folder, "-o", image])

    # The reference sees exactly the values svla holds: the stored (rounded) weights in fp32.
    ref_weights = {n: t.float() for n, t in stored}
    tokens = [int(t) for t in torch.randint(0, cfg["vocab_size"], (23,), generator=torch.Generator().manual_seed(7))]
    tokens[5] = tokens[2]  # a repeated token
    want = torch_forward(cfg, ref_weights, tokens).numpy()
    vocab = cfg["vocab_size"]
    for mode in ("decode", "prefill"):
        out = os.path.join(work, f"{name}.{mode}.f32")
        run([os.path.join(bin_dir, "svla-generate"), "--model", image, "--tokens", ",".join(map(str, tokens)),
             "--dump-logits", out, "--mode", mode, "--batch", "8"])
        got = np.fromfile(out, dtype=np.float32)
        ref = want if mode == "decode" else want[-1:]
        if got.size != ref.size:
            results.append((f"{name} {mode}", False, f"{got.size} logits, expected {ref.size}"))
            continue
        got = got.reshape(ref.shape)
        worst = max(float(np.abs(got[t] - ref[t]).max() / np.abs(ref[t]).max()) for t in range(ref.shape[0]))
        results.append((f"{name} {mode}", worst <= TOLERANCE, f"max relative error {worst:.2e}"))


def main():
    bin_dir = sys.argv[1]
    base = {
        "architectures": ["LlamaForCausalLM"], "model_type": "llama", "hidden_act": "silu",
        "hidden_size": 96, "intermediate_size": 160, "num_hidden_layers": 3, "num_attention_heads": 6,
        "num_key_value_heads": 2, "head_dim": 16, "vocab_size": 301, "max_position_embeddings": 64,
        "rms_norm_eps": 1e-5, "rope_theta": 500000.0, "tie_word_embeddings": False, "rope_scaling": None,
        "attention_bias": False, "bos_token_id": 1, "eos_token_id": 2, "torch_dtype": "float32",
    }
    cases = [
        ("llama_f32_gqa_untied", dict(base), torch.float32, 1),
        ("llama_bf16_gqa_untied_sharded", dict(base, torch_dtype="bfloat16"), torch.bfloat16, 2),
        ("emu3_f16_mha_tied", dict(base, model_type="Emu3", architectures=["Emu3ForCausalLM"], num_key_value_heads=6,
                                   tie_word_embeddings=True, rope_theta=10000.0, rms_norm_eps=1e-6), torch.float16, 1),
    ]
    results = []
    with tempfile.TemporaryDirectory() as work:
        for name, cfg, dtype, shards in cases:
            try:
                check_case(bin_dir, work, name, cfg, dtype, shards, results)
            except Exception as e:  # a failed conversion is a failed check, with its message
                results.append((name, False, str(e)))
    return report(results)


if __name__ == "__main__":
    sys.exit(main())
