#!/usr/bin/python3
"""The Bridge setting of StructVLA's eval wrapper, step for step, running the PyTorch model in fp32.

Written from wm-planner/structvla reference/RoboVLMs/eval/simpler/model_wrapper.py (EmuVLAInference,
policy_setup "widowx_bridge"):
  - queues: vision_queue of maxsize window_size = 4 holding each step's video_process(mode="VLA_Video") ids
    (the image block, then boa), action_queue of maxsize window_size − 1 holding each step's orig_outputs
    (the generated ids, eoa included); full queues drop their oldest entry (add_image / add_action);
  - preprocess: PIL Image.resize(image_size) (bicubic), the Emu3 image processor (smart_resize with
    min_pixels = 80·80, rescale 1/255, normalise mean = std = 0.5), image_tokenizer.encode;
  - prompt: [bos + instruction] then history[i] and, for i < len(action_history), action_history[i];
  - generation: greedy (do_sample False), eos = eoa (151845), max_new_tokens 100, logits outside
    range(last_token_id − V, last_token_id + 1) ∪ {eoa} set to −inf (last_token_id = pad − 1 = 151642,
    V = 1024: the wrapper's range, with its one extra id 150618);
  - post-processing: outputs[:, prompt_len:-1] (the last generated token dropped), fast ids = 151642 − ids,
    action_tokenizer.decode(time_horizon 5, action_dim 7), unormalize_action with the wrapper's hard-coded
    Bridge q01/q99 ("my" set = tools/train/norm_stats.json), then transform_action per row: gripper
    relative = 2·(open > 0.5) − 1, close_gripper_num counting, late_close_gripper = 1.
The queues, prompt and post-processing are structvla_reference.py's ReferenceWrapper (the
project's one Python reading of the wrappers, with UniversalActionProcessor.decode's pad/truncate and
zero fallback); this file adds the image pre-processing and runs the model.
Departure (named): image_size = (80, 80) instead of (256, 256): the miniature's view (docs/mini-model.md).

The LM runs with a KV cache (prefill, then one position per generated id); torch.argmax picks the lowest id
among equal logits, as HF's greedy search does.

Usage: reference_policy.py --lm DIR --vq DIR --instruction TEXT FRAME.jpg ...   (one JSON line per step)
"""
import argparse
import json
import math
import os
import sys

import numpy as np
import torch
from PIL import Image

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import common  # noqa: E402
import layout as L  # noqa: E402
from emu3_lm import rms_norm, rope  # noqa: E402
from train_lm import load_vq  # noqa: E402

from structvla_reference import ReferenceProfile, ReferenceWrapper  # noqa: E402


class CachedLM:
    """Emu3ForCausalLM's forward pass (fp32) over the checkpoint's full matrices, with a KV cache."""

    def __init__(self, lm_dir):
        self.c = json.load(open(os.path.join(lm_dir, "config.json")))
        self.w = common.read_safetensors(os.path.join(lm_dir, "model.safetensors"))
        self.cos, self.sin = rope(self.c["head_dim"], self.c["rope_theta"], self.c["max_position_embeddings"])
        self.reset()

    def reset(self):
        self.cache = [[None, None] for _ in range(self.c["num_hidden_layers"])]
        self.n = 0

    # The inputs of the matrix products, as they are: a simulation of another arithmetic (quant_sim.py)
    # rounds them here, and nowhere else.
    def product_input(self, h):
        return h

    def head_input(self, h):
        return h

    def _layer(self, i, x, pos):
        c, w, p = self.c, self.w, f"model.layers.{i}."
        nh, nkv, hd = c["num_attention_heads"], c["num_key_value_heads"], c["head_dim"]
        n = x.shape[0]
        h = self.product_input(rms_norm(x, w[p + "input_layernorm.weight"], c["rms_norm_eps"]))
        q = (h @ w[p + "self_attn.q_proj.weight"].t()).view(n, nh, hd).transpose(0, 1)
        k = (h @ w[p + "self_attn.k_proj.weight"].t()).view(n, nkv, hd).transpose(0, 1)
        v = (h @ w[p + "self_attn.v_proj.weight"].t()).view(n, nkv, hd).transpose(0, 1)
        cos, sin = self.cos[pos], self.sin[pos]
        rot = lambda t: torch.cat((-t[..., hd // 2:], t[..., :hd // 2]), dim=-1)  # noqa: E731
        q, k = q * cos + rot(q) * sin, k * cos + rot(k) * sin
        ck, cv = self.cache[i]
        k = k if ck is None else torch.cat([ck, k], dim=1)
        v = v if cv is None else torch.cat([cv, v], dim=1)
        self.cache[i] = [k, v]
        rep = nh // nkv
        kk, vv = k.repeat_interleave(rep, dim=0), v.repeat_interleave(rep, dim=0)
        att = (q @ kk.transpose(-1, -2)) / math.sqrt(hd)
        total = kk.shape[1]
        mask = torch.full((n, total), float("-inf")).triu(total - n + 1)
        att = torch.softmax(att + mask, dim=-1)
        o = self.product_input((att @ vv).transpose(0, 1).reshape(n, nh * hd))
        x = x + o @ w[p + "self_attn.o_proj.weight"].t()
        h = self.product_input(rms_norm(x, w[p + "post_attention_layernorm.weight"], c["rms_norm_eps"]))
        g = h @ w[p + "mlp.gate_proj.weight"].t()
        u = h @ w[p + "mlp.up_proj.weight"].t()
        return x + self.product_input(torch.nn.functional.silu(g) * u) @ w[p + "mlp.down_proj.weight"].t()

    @torch.no_grad()
    def feed(self, ids):
        """Appends ids to the cache; returns the full-vocabulary logits at the last position."""
        x = self.w["model.embed_tokens.weight"][torch.tensor(ids)]
        pos = torch.arange(self.n, self.n + len(ids))
        for i in range(self.c["num_hidden_layers"]):
            x = self._layer(i, x, pos)
        self.n += len(ids)
        h = self.head_input(rms_norm(x[-1], self.w["model.norm.weight"], self.c["rms_norm_eps"]))
        return self.w["lm_head.weight"] @ h


def bridge_profile():
    """The Bridge wrapper's settings (widowx_bridge) in structvla_reference's terms: window 4 with action
    history, K 5, max_new_tokens 100, fast_bridge_t5_s50, the hard-coded q01/q99 ("my" set), late close 1."""
    return ReferenceProfile("bridge", 4, True, L.K, 100, common.FAST_DIR, os.path.join(common.HERE, "norm_stats.json"),
                            "bridge_robot", "bridge_late_close", late_close=1)


class BridgeReference:
    """The Bridge wrapper's step(): the image pre-processing and the model's constrained greedy generation
    here; the queues, prompt, decode (UniversalActionProcessor.decode: pad/truncate, zeros when it raises),
    un-normalising and gripper are structvla_reference.ReferenceWrapper's (tests/peers), the one Python
    reading of the wrapper that svla-policy is also checked against."""

    def __init__(self, lm_dir, vq_dir, image_size=(common.IMAGE_SIZE, common.IMAGE_SIZE)):
        self.model = CachedLM(lm_dir)
        self.image_tokenizer = load_vq(vq_dir)
        self.image_size = image_size
        self.profile = bridge_profile()
        self.eoa_token_id = L.EOA
        self._text = {}
        self.reset()

    def reset(self):
        self.wrapper = None
        self.goal = None

    def preprocess(self, image):
        agent_view = image.resize(self.image_size)  # PIL's default for RGB: bicubic
        # Emu3VisionVQImageProcessor: smart_resize keeps a side-8-multiple image of ≥ min_pixels as it is
        w, h = agent_view.size
        assert w % 8 == 0 and h % 8 == 0 and w * h >= 80 * 80, "the image processor would resize this frame"
        x = common.preprocess(agent_view, w)[None]
        with torch.no_grad():
            return self.image_tokenizer.encode(x)[0]  # [h/8, w/8]

    def text_ids(self, goal):
        if goal not in self._text:
            self._text[goal] = [L.BOS] + L.instruction_ids([goal])[0]
        return self._text[goal]

    def generate(self, prompt):
        """Greedy over the allowed ids (ActionIDConstraintLogitsProcessor), to eoa or max_new_tokens."""
        disallowed = torch.ones(self.model.c["vocab_size"], dtype=torch.bool)
        disallowed[sorted(self.wrapper.allowed)] = False
        self.model.reset()
        logits = self.model.feed(prompt)
        out = []
        for _ in range(self.profile.max_new_tokens):
            nxt = int(torch.argmax(logits.masked_fill(disallowed, float("-inf"))))
            out.append(nxt)
            if nxt == self.eoa_token_id:
                break
            logits = self.model.feed([nxt])
        return out

    def step(self, image, goal):
        if self.wrapper is None or goal != self.goal:
            self.wrapper, self.goal = ReferenceWrapper(self.profile, self.text_ids(goal)), goal
        codes = self.preprocess(image)
        hh, ww = codes.shape
        prompt = self.wrapper.prompt([codes.flatten().tolist()], [(hh, ww)])
        generated = self.generate(prompt)
        actions, flags = self.wrapper.step_after_generation(generated)
        return {"codes": codes.flatten().tolist(), "prompt": prompt, "generated": generated, "decode_flags": flags,
                "actions": np.asarray(actions).tolist()}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--lm", required=True)
    ap.add_argument("--vq", required=True)
    ap.add_argument("--instruction", required=True)
    ap.add_argument("frames", nargs="+")
    args = ap.parse_args()
    torch.set_num_threads(1)
    ref = BridgeReference(args.lm, args.vq)
    for f in args.frames:
        s = ref.step(Image.open(f).convert("RGB"), args.instruction)
        print(json.dumps({k: s[k] for k in ("generated", "actions", "decode_flags")}), flush=True)


if __name__ == "__main__":
    main()
