"""A miniature Emu3ForCausalLM (Llama architecture) in PyTorch, with the Hugging Face state_dict names
(model.embed_tokens, model.layers.N.{input_layernorm, self_attn.{q,k,v,o}_proj, post_attention_layernorm,
mlp.{gate,up,down}_proj}, model.norm, lm_head) and Emu3's full 184 622-id vocabulary.

Forward pass as Emu3/Llama define it: RMSNorm in fp32, rotate_half RoPE (θ from the config), repeat_kv GQA,
causal softmax attention scaled by 1/√head_dim, SwiGLU MLP, untied lm_head (Emu3: tie_word_embeddings false).

Sparse vocabulary rows. The miniature is trained on a few thousand of the 184 622 ids (the instructions'
text ids, the specials, the codebook's visual ids, the FAST ids). The embedding and head rows of every other
id are zero and stay zero (they are not parameters): such an id is never an input, and its logit is exactly 0.
`MiniEmu3(rows=...)` holds only the trained rows, and its loss is the full-vocabulary cross-entropy all the
same: the logsumexp adds the (vocab − rows) zero logits in closed form. `to_hf_state_dict()` scatters the
rows into the full [184 622, hidden] matrices of the checkpoint.
"""
import math

import torch
from torch import nn
from torch.nn import functional as F

VOCAB = 184622


def mini_config(hidden=64, layers=2, heads=2, kv_heads=1, intermediate=176, max_pos=2048):
    """config.json of the miniature: Emu3-8B's fields (BAAI/Emu3-Stage1 / StructVLA), smaller sizes."""
    return {
        "architectures": ["Emu3ForCausalLM"], "model_type": "Emu3",
        "hidden_size": hidden, "intermediate_size": intermediate, "num_hidden_layers": layers,
        "num_attention_heads": heads, "num_key_value_heads": kv_heads, "head_dim": hidden // heads,
        "vocab_size": VOCAB, "max_position_embeddings": max_pos, "rms_norm_eps": 1e-5, "rope_theta": 1000000.0,
        "rope_scaling": None, "hidden_act": "silu", "attention_bias": False, "attention_dropout": 0.0,
        "tie_word_embeddings": False, "bos_token_id": 151849, "eos_token_id": 151850, "pad_token_id": 151643,
        "initializer_range": 0.02, "use_cache": True, "torch_dtype": "float32",
    }


def rms_norm(x, weight, eps):
    xf = x.float()
    return weight * (xf * torch.rsqrt(xf.pow(2).mean(-1, keepdim=True) + eps))


def rotate_half(x):
    h = x.shape[-1] // 2
    return torch.cat((-x[..., h:], x[..., :h]), dim=-1)


def rope(head_dim, theta, n):
    inv = 1.0 / (theta ** (torch.arange(0, head_dim, 2, dtype=torch.float32) / head_dim))
    f = torch.outer(torch.arange(n, dtype=torch.float32), inv)
    emb = torch.cat((f, f), dim=-1)
    return emb.cos(), emb.sin()


class Layer(nn.Module):
    def __init__(self, c):
        super().__init__()
        d, hd = c["hidden_size"], c["head_dim"]
        self.nh, self.nkv, self.hd, self.eps = c["num_attention_heads"], c["num_key_value_heads"], hd, c["rms_norm_eps"]
        self.input_layernorm = nn.Parameter(torch.ones(d))
        self.post_attention_layernorm = nn.Parameter(torch.ones(d))
        self.q_proj = nn.Linear(d, self.nh * hd, bias=False)
        self.k_proj = nn.Linear(d, self.nkv * hd, bias=False)
        self.v_proj = nn.Linear(d, self.nkv * hd, bias=False)
        self.o_proj = nn.Linear(self.nh * hd, d, bias=False)
        self.gate_proj = nn.Linear(d, c["intermediate_size"], bias=False)
        self.up_proj = nn.Linear(d, c["intermediate_size"], bias=False)
        self.down_proj = nn.Linear(c["intermediate_size"], d, bias=False)

    def forward(self, x, cos, sin, mask):
        b, n, _ = x.shape
        h = rms_norm(x, self.input_layernorm, self.eps)
        q = self.q_proj(h).view(b, n, self.nh, self.hd).transpose(1, 2)
        k = self.k_proj(h).view(b, n, self.nkv, self.hd).transpose(1, 2)
        v = self.v_proj(h).view(b, n, self.nkv, self.hd).transpose(1, 2)
        q = q * cos + rotate_half(q) * sin
        k = k * cos + rotate_half(k) * sin
        rep = self.nh // self.nkv
        k = k.repeat_interleave(rep, dim=1)
        v = v.repeat_interleave(rep, dim=1)
        att = (q @ k.transpose(-1, -2)) / math.sqrt(self.hd) + mask
        att = F.softmax(att.float(), dim=-1)
        o = (att @ v).transpose(1, 2).reshape(b, n, self.nh * self.hd)
        x = x + self.o_proj(o)
        h = rms_norm(x, self.post_attention_layernorm, self.eps)
        return x + self.down_proj(F.silu(self.gate_proj(h)) * self.up_proj(h))


class MiniEmu3(nn.Module):
    def __init__(self, config, rows):
        """rows: the sorted list of vocabulary ids with trained embedding and head rows."""
        super().__init__()
        self.config = config
        self.rows = torch.tensor(sorted(rows), dtype=torch.long)
        self.row_of = torch.full((config["vocab_size"],), -1, dtype=torch.long)
        self.row_of[self.rows] = torch.arange(len(self.rows))
        d = config["hidden_size"]
        self.embed = nn.Parameter(torch.randn(len(self.rows), d) * config["initializer_range"])
        self.head = nn.Parameter(torch.randn(len(self.rows), d) * config["initializer_range"])
        self.layers = nn.ModuleList([Layer(config) for _ in range(config["num_hidden_layers"])])
        for l in self.layers:
            for m in (l.q_proj, l.k_proj, l.v_proj, l.o_proj, l.gate_proj, l.up_proj, l.down_proj):
                nn.init.normal_(m.weight, std=config["initializer_range"])
        self.norm = nn.Parameter(torch.ones(d))
        self._rope = rope(config["head_dim"], config["rope_theta"], config["max_position_embeddings"])

    def hidden(self, ids):
        """ids [B, N] (every id a trained row) -> final-norm hidden states [B, N, d]."""
        r = self.row_of[ids]
        assert (r >= 0).all(), "an input id without a trained embedding row"
        x = self.embed[r]
        n = ids.shape[1]
        cos, sin = self._rope[0][:n], self._rope[1][:n]
        mask = torch.full((n, n), float("-inf")).triu(1)
        for l in self.layers:
            x = l(x, cos, sin, mask)
        return rms_norm(x, self.norm, self.config["rms_norm_eps"])

    def loss(self, ids, targets, weights):
        """Weighted full-vocabulary cross-entropy at the positions with weight > 0 (targets = next ids)."""
        h = self.hidden(ids)
        sel = weights > 0
        hs = h[sel]
        logits = hs @ self.head.t()  # the trained rows; every other id's logit is exactly 0
        zeros = self.config["vocab_size"] - len(self.rows)
        lse = torch.logsumexp(torch.cat([logits, torch.full((logits.shape[0], 1), math.log(zeros))], dim=1), dim=1)
        tgt = self.row_of[targets[sel]]
        nll = lse - logits.gather(1, tgt[:, None]).squeeze(1)
        w = weights[sel]
        return (nll * w).sum() / w.sum(), nll.detach(), logits.detach().argmax(1) == tgt

    def to_hf_state_dict(self):
        v, d = self.config["vocab_size"], self.config["hidden_size"]
        emb = torch.zeros(v, d)
        head = torch.zeros(v, d)
        emb[self.rows] = self.embed.detach()
        head[self.rows] = self.head.detach()
        out = {"model.embed_tokens.weight": emb, "lm_head.weight": head, "model.norm.weight": self.norm.detach().clone()}
        for i, l in enumerate(self.layers):
            p = f"model.layers.{i}."
            out[p + "input_layernorm.weight"] = l.input_layernorm.detach().clone()
            out[p + "post_attention_layernorm.weight"] = l.post_attention_layernorm.detach().clone()
            for name in ("q_proj", "k_proj", "v_proj", "o_proj"):
                out[p + "self_attn." + name + ".weight"] = getattr(l, name).weight.detach().clone()
            for name in ("gate_proj", "up_proj", "down_proj"):
                out[p + "mlp." + name + ".weight"] = getattr(l, name).weight.detach().clone()
        return out


class HfEmu3(nn.Module):
    """The checkpoint as Hugging Face loads it: full embedding and head matrices, fp32. For the reference
    inference; `logits(ids, allowed)` computes the head rows of `allowed` only (the constrained decode
    masks every other id to −inf, so its argmax is the same)."""

    def __init__(self, config, state):
        super().__init__()
        self.config = config
        self.embed = state["model.embed_tokens.weight"].float()
        self.head = state["lm_head.weight"].float()
        self.norm = state["model.norm.weight"].float()
        self.layers = []
        for i in range(config["num_hidden_layers"]):
            p = f"model.layers.{i}."
            l = Layer(config)
            l.input_layernorm.data = state[p + "input_layernorm.weight"].float()
            l.post_attention_layernorm.data = state[p + "post_attention_layernorm.weight"].float()
            for name in ("q_proj", "k_proj", "v_proj", "o_proj"):
                getattr(l, name).weight.data = state[p + "self_attn." + name + ".weight"].float()
            for name in ("gate_proj", "up_proj", "down_proj"):
                getattr(l, name).weight.data = state[p + "mlp." + name + ".weight"].float()
            self.layers.append(l)
        self._rope = rope(config["head_dim"], config["rope_theta"], config["max_position_embeddings"])

    @torch.no_grad()
    def last_logits(self, ids, allowed):
        """ids: list of ints -> logits of the `allowed` ids at the last position (a full forward pass)."""
        x = self.embed[torch.tensor(ids)][None]
        n = len(ids)
        cos, sin = self._rope[0][:n], self._rope[1][:n]
        mask = torch.full((n, n), float("-inf")).triu(1)
        for l in self.layers:
            x = l(x, cos, sin, mask)
        h = rms_norm(x[0, -1], self.norm, self.config["rms_norm_eps"])
        return self.head[allowed] @ h
