"""svla's RoPE scaling (rope_scaling linear / dynamic NTK, and the inference-time
max_position_embeddings override) against a PyTorch forward pass written from the reference's formulas.

The reference is Emu3's modeling code (wm-planner/structvla reference/Emu3/emu3/mllm/modeling_emu3.py):
  Emu3LinearScalingRotaryEmbedding       t = arange(seq_len) / factor; freqs = outer(t, inv_freq)
  Emu3DynamicNTKScalingRotaryEmbedding   the table is rebuilt when a forward's seq_len exceeds the longest
                                         table so far (max_seq_len_cached, first max_position_embeddings),
                                         and then, as seq_len > max_position_embeddings,
                                         base' = base · (factor · seq_len / mpe − (factor − 1)) ** (d / (d − 2))
  Emu3Attention.forward                  seq_len = the KV length after this pass; q and k rotated with the
                                         table, then the rotated keys go into the cache (they keep it).
The class below restates those rules (it is not the reference's code); the forward pass is the one of
hf_llama_torch.py with a rotation table per position: in a causal pass, position t's query and key
rotated with the table of the pass that computed them is what the cached decode computes.

Each case converts a small random checkpoint whose config.json sets rope_scaling with `svla-convert
--hf` (optionally with --max-position-embeddings), dumps svla-generate's logits in one of three modes
and compares:
  decode                 one pass per token: seq_len 1, 2, …, T
  prefill                one pass of T tokens (svla runs it in batches of 8: one table all the same)
  decode-after-prefill   a pass of T, then the tokens again one by one from an empty cache: the table
                         stays the longest one (T), as the reference's rotary module outlives a generate()
Lengths below and above max_position_embeddings. Each case also shows that the check has power: the
plain RoPE (or, for dynamic decode, re-rotating the cached keys with the newest base) differs from the
reference by far more than the tolerance. And svla-convert refuses the rope_scaling Emu3Config refuses.

Pass: for every position, max|svla − torch| / max|torch| ≤ 1e-4.
Usage: rope_scaling_torch.py BIN_DIR     (prints "N passed, N failed" last)
"""
import json
import os
import subprocess
import sys
import tempfile

import numpy as np
import torch

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from hf_llama_torch import make_checkpoint, rms_norm, rotate_half, write_safetensors  # noqa: E402
from peer_checks import report  # noqa: E402  (PASS/FAIL lines and the closing count)

TOLERANCE = 1e-4
POWER = 10 * TOLERANCE  # a wrong rule must miss by at least this much, or the case proves nothing


class ReferenceRope:
    """The rotation tables the reference's rotary module hands out, pass by pass."""

    def __init__(self, head_dim, theta, mpe, scaling):
        self.d, self.theta, self.mpe = head_dim, theta, mpe
        self.kind = scaling["type"] if scaling else None
        self.factor = scaling["factor"] if scaling else 1.0
        self.cached_len = mpe  # built at construction for max_position_embeddings, plain base
        self.base = theta

    def pass_base(self, seq_len):
        """The base of the table a forward with this seq_len (KV length after it) uses."""
        if seq_len > self.cached_len:
            self.cached_len = seq_len
            if self.kind == "dynamic" and seq_len > self.mpe:
                f = self.factor
                self.base = self.theta * ((f * seq_len / self.mpe) - (f - 1)) ** (self.d / (self.d - 2))
        return self.base

    def cos_sin(self, positions, base):
        inv_freq = 1.0 / (base ** (torch.arange(0, self.d, 2).float() / self.d))
        t = torch.tensor(positions, dtype=torch.float32)
        if self.kind == "linear":
            t = t / self.factor
        freqs = torch.outer(t, inv_freq)
        emb = torch.cat((freqs, freqs), dim=-1)
        return emb.cos(), emb.sin()


def forward(cfg, w, tokens, bases, rope):
    """Logits [T, vocab]; position t's query and key rotated with the table of base bases[t]."""
    hd, nh, nkv, eps = cfg["head_dim"], cfg["num_attention_heads"], cfg["num_key_value_heads"], cfg["rms_norm_eps"]
    T = len(tokens)
    cos = torch.empty(T, hd)
    sin = torch.empty(T, hd)
    for t in range(T):
        c, s = rope.cos_sin([t], bases[t])
        cos[t], sin[t] = c[0], s[0]
    cos, sin = cos[:, None, :], sin[:, None, :]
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
        k = k.repeat_interleave(nh // nkv, dim=1)
        v = v.repeat_interleave(nh // nkv, dim=1)
        scores = torch.einsum("thd,shd->hts", q, k) / hd ** 0.5 + mask
        att = torch.softmax(scores.float(), dim=-1)
        o = torch.einsum("hts,shd->thd", att, v).reshape(T, nh * hd)
        x = x + o @ w[p + "self_attn.o_proj.weight"].T
        m = rms_norm(x, w[p + "post_attention_layernorm.weight"], eps)
        x = x + (torch.nn.functional.silu(m @ w[p + "mlp.gate_proj.weight"].T) * (m @ w[p + "mlp.up_proj.weight"].T)) \
            @ w[p + "mlp.down_proj.weight"].T
    x = rms_norm(x, w["model.norm.weight"], eps)
    return x @ w["lm_head.weight"].T


def reference_bases(rope, mode, T):
    if mode == "decode":
        return [rope.pass_base(t + 1) for t in range(T)]
    if mode == "prefill":
        return [rope.pass_base(T)] * T
    rope.pass_base(T)  # decode-after-prefill
    return [rope.pass_base(t + 1) for t in range(T)]


def logits_for(cfg, w, tokens, mode, mpe, scaling):
    rope = ReferenceRope(cfg["head_dim"], cfg["rope_theta"], mpe, scaling)
    return forward(cfg, w, tokens, reference_bases(rope, mode, len(tokens)), rope)


def run(cmd, check=True):
    r = subprocess.run(cmd, capture_output=True, text=True)
    if check and r.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} failed:\n{r.stderr}")
    return r


def relative_error(got, ref):
    return max(float(np.abs(got[t] - ref[t]).max() / np.abs(ref[t]).max()) for t in range(ref.shape[0]))


BASE = {
    "architectures": ["Emu3ForCausalLM"], "model_type": "Emu3", "hidden_act": "silu",
    "hidden_size": 64, "intermediate_size": 96, "num_hidden_layers": 2, "num_attention_heads": 4,
    "num_key_value_heads": 2, "head_dim": 16, "vocab_size": 211, "max_position_embeddings": 16,
    "rms_norm_eps": 1e-5, "rope_theta": 10000.0, "tie_word_embeddings": False,
    "attention_bias": False, "bos_token_id": 1, "eos_token_id": 2, "torch_dtype": "float32",
}


def check_case(bin_dir, work, name, scaling, config_mpe, override, T, modes, results):
    cfg = dict(BASE, rope_scaling=scaling, max_position_embeddings=config_mpe)
    mpe = override or config_mpe
    folder = os.path.join(work, name)
    os.makedirs(folder)
    w = make_checkpoint(cfg, seed=len(name) + 3)
    write_safetensors(os.path.join(folder, "model.safetensors"), list(w.items()))
    with open(os.path.join(folder, "config.json"), "w") as f:
        json.dump(cfg, f)
    image = os.path.join(work, name + ".svm")
    cmd = [os.path.join(bin_dir, "svla-convert"), "--hf", folder, "-o", image]
    if override:
        cmd += ["--max-position-embeddings", str(override)]
    run(cmd)
    shown = run([os.path.join(bin_dir, "svla-inspect"), image]).stdout
    want_kind = scaling["type"] if scaling else "none"
    keys_ok = all(s in shown for s in ("rope.scaling", want_kind, "rope.max_position_embeddings", str(mpe)))
    results.append((f"{name} svla-inspect shows rope.scaling {want_kind}, rope.max_position_embeddings {mpe}", keys_ok, ""))

    tokens = [int(t) for t in torch.randint(3, cfg["vocab_size"], (T,), generator=torch.Generator().manual_seed(11))]
    for mode in modes:
        out = os.path.join(work, f"{name}.{mode}.f32")
        run([os.path.join(bin_dir, "svla-generate"), "--model", image, "--tokens", ",".join(map(str, tokens)),
             "--dump-logits", out, "--mode", mode, "--batch", "8", "--context", "64"])
        want = logits_for(cfg, w, tokens, mode, mpe, scaling).numpy()
        if mode == "prefill":
            want = want[-1:]
        got = np.fromfile(out, dtype=np.float32)
        if got.size != want.size:
            results.append((f"{name} {mode}", False, f"{got.size} logits, expected {want.size}"))
            continue
        got = got.reshape(want.shape)
        err = relative_error(got, want)
        detail = f"T {T}, mpe {mpe}: max relative error {err:.2e}"
        ok = err <= TOLERANCE
        # Power: the plain RoPE, and for dynamic decode also the cache re-rotated with the last base.
        wrong = {"plain RoPE": logits_for(cfg, w, tokens, mode, mpe, None).numpy()}
        if scaling and scaling["type"] == "dynamic" and mode == "decode" and T > mpe:
            rope = ReferenceRope(cfg["head_dim"], cfg["rope_theta"], mpe, scaling)
            wrong["keys re-rotated"] = forward(cfg, w, tokens, [rope.pass_base(T)] * T, rope).numpy()
        for label, alt in wrong.items():
            alt = alt[-1:] if mode == "prefill" else alt
            miss = relative_error(alt, want)
            expect_same = scaling is None or (scaling["type"] == "dynamic" and T <= mpe)
            if label == "plain RoPE" and expect_same:
                detail += f"; = plain RoPE ({miss:.1e}, as below the threshold)"
                ok = ok and miss <= TOLERANCE
            else:
                detail += f"; {label} misses by {miss:.1e}"
                ok = ok and miss >= POWER
        results.append((f"{name} {mode}", ok, detail))


def check_refusals(bin_dir, work, results):
    for label, scaling in [("yarn", {"type": "yarn", "factor": 2.0}), ("factor 1.0", {"type": "linear", "factor": 1.0}),
                           ("integer factor", {"type": "dynamic", "factor": 2}),
                           ("three fields", {"type": "linear", "factor": 2.0, "original_max_position_embeddings": 8})]:
        folder = os.path.join(work, "refuse_" + label.replace(" ", "_"))
        os.makedirs(folder)
        cfg = dict(BASE, rope_scaling=scaling)
        write_safetensors(os.path.join(folder, "model.safetensors"), list(make_checkpoint(cfg, 1).items()))
        with open(os.path.join(folder, "config.json"), "w") as f:
            json.dump(cfg, f)
        r = run([os.path.join(bin_dir, "svla-convert"), "--hf", folder, "-o", folder + ".svm"], check=False)
        ok = r.returncode != 0 and "rope_scaling" in r.stderr and not os.path.exists(folder + ".svm")
        results.append((f"rope_scaling {label} refused", ok, r.stderr.strip().splitlines()[-1] if r.stderr.strip() else ""))


def main():
    bin_dir = sys.argv[1]
    results = []
    all_modes = ("decode", "prefill", "decode-after-prefill")
    cases = [
        # name, rope_scaling, config mpe, --max-position-embeddings, T, modes
        ("linear_x2_above", {"type": "linear", "factor": 2.0}, 16, 0, 23, all_modes),
        ("linear_x4_below", {"type": "linear", "factor": 4.0}, 64, 0, 23, ("decode", "prefill")),
        ("dynamic_x2_above", {"type": "dynamic", "factor": 2.0}, 16, 0, 23, all_modes),
        ("dynamic_x3_below", {"type": "dynamic", "factor": 3.0}, 16, 0, 12, ("decode", "prefill")),
        ("dynamic_x2_override_lowered", {"type": "dynamic", "factor": 2.0}, 64, 16, 23, ("decode", "prefill")),
        ("dynamic_x2_override_raised", {"type": "dynamic", "factor": 2.0}, 16, 64, 23, ("decode", "prefill")),
        ("none_override", None, 16, 44, 23, ("decode",)),
    ]
    with tempfile.TemporaryDirectory() as work:
        for name, scaling, config_mpe, override, T, modes in cases:
            try:
                check_case(bin_dir, work, name, scaling, config_mpe, override, T, modes, results)
            except Exception as e:  # a failed conversion or run is a failed check, with its message
                results.append((name, False, str(e)))
        check_refusals(bin_dir, work, results)
    return report(results)


if __name__ == "__main__":
    sys.exit(main())
