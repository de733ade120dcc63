"""StructVLA's policy step functions, re-implemented in Python from the reference files.

Written from wm-planner/structvla (read with the search tool, not copied):
  reference/RoboVLMs/eval/libero/model_wrapper_emu.py   EmuVLAModel.step / unormalize_action
  reference/RoboVLMs/eval/simpler/model_wrapper.py      EmuVLAInference.step / transform_action (widowx_bridge)
  tools/real_world/real_experiments_server.py           EmuVLAInferenceFranka.step / unnormalize_action
  reference/Emu3/emu3/mllm/processing_emu3.py           video_process(mode="VLA_Video"), format_video_prompt
  pretrain/fast*/processing_action_tokenizer.py         UniversalActionProcessor.decode (pad/truncate, except → zeros)
and the behaviour of the libraries those call:
  transformers GenerationConfig(do_sample=False, eos_token_id=eoa) + max_new_tokens: greedy, stops after
      eoa or after max_new_tokens ids, whichever comes first;
  tokenizers' Tokenizer.decode: ids without a token are skipped; ByteLevel decode_chain maps each token's
      characters back through bytes_char (a token with a character outside the table gives its own
      UTF-8) and decodes the concatenation with String::from_utf8_lossy (= Python's "replace");
  a negative id cannot be converted to the Rust u32: it raises, and decode's `except` gives zeros;
  transformers 4.44 PreTrainedTokenizerBase.clean_up_tokenization when clean_up_tokenization_spaces.

The generation itself is not run here: the caller gives the ids the model "generated" (the test forces
them into svla-policy with --force-tokens) and the visual codes of each view (from svla's dump; the VQ
encoder has its own peer). Everything after that — queues, prompt, the constrained-generation mask, the
stopping rule, decode with its fallbacks, un-normalising, the gripper — is computed here.
"""
import json
import os

import numpy as np
from scipy.fft import idct

from layout import BOA, BOS, EOA, image_block

LAST_TOKEN_ID = 151643 - 1  # tokenizer.pad_token_id - 1

FALLBACK_ORDER = ["no-eoa", "empty", "unknown-id", "invalid-utf8", "clean-up-spaces", "padded", "truncated",
                  "decode-raised"]



def byte_table():
    """GPT-2's bytes_char table (tokenizers' ByteLevel), inverted: character -> byte."""
    bs = list(range(33, 127)) + list(range(161, 173)) + list(range(174, 256))
    cs = bs[:]
    n = 0
    for b in range(256):
        if b not in bs:
            bs.append(b)
            cs.append(256 + n)
            n += 1
    return {chr(c): b for b, c in zip(bs, cs)}


CHAR_BYTE = byte_table()  # GPT-2 bytes_char, inverted: character -> byte


class FastProcessor:
    """UniversalActionProcessor.decode over the tokenizer files of one FAST folder."""

    def __init__(self, folder):
        tok = json.load(open(os.path.join(folder, "tokenizer.json")))
        proc = json.load(open(os.path.join(folder, "processor_config.json")))
        cfg_path = os.path.join(folder, "tokenizer_config.json")
        cfg = json.load(open(cfg_path)) if os.path.exists(cfg_path) else {}
        self.scale = float(proc["scale"])
        self.min_token = int(proc["min_token"])
        self.vocab_size = int(proc["vocab_size"])
        self.clean_up = bool(cfg.get("clean_up_tokenization_spaces", True))
        self.token_of = {i: t for t, i in tok["model"]["vocab"].items()}
        assert len(self.token_of) == self.vocab_size

    def token_bytes(self, token):
        try:
            return bytes(CHAR_BYTE[c] for c in token)
        except KeyError:
            return token.encode("utf-8")

    @staticmethod
    def clean_up_tokenization(s):
        return (s.replace(" .", ".").replace(" ?", "?").replace(" !", "!").replace(" ,", ",").replace(" ' ", "'")
                .replace(" n't", "n't").replace(" 'm", "'m").replace(" 's", "'s").replace(" 've", "'ve")
                .replace(" 're", "'re"))

    def bpe_decode(self, ids, flags):
        if any(i < 0 for i in ids):
            raise OverflowError("can't convert negative int to unsigned")
        raw = b""
        for i in ids:
            if i not in self.token_of:
                flags.add("unknown-id")
                continue
            raw += self.token_bytes(self.token_of[i])
        text = raw.decode("utf-8", "replace")  # String::from_utf8_lossy
        try:
            raw.decode("utf-8")
        except UnicodeDecodeError:
            flags.add("invalid-utf8")
        if self.clean_up:
            cleaned = self.clean_up_tokenization(text)
            if cleaned != text:
                flags.add("clean-up-spaces")
            text = cleaned
        return text

    def decode(self, ids, time_horizon, action_dim, flags):
        """The reference's decode of one sequence, with the flags of what it did."""
        try:
            decoded = self.bpe_decode(ids, flags)
            coeff = np.array(list(map(ord, decoded))) + self.min_token
            max_length = time_horizon * action_dim
            if len(coeff) > max_length:
                flags.add("truncated")
                coeff = coeff[:max_length]
            elif len(coeff) < max_length:
                flags.add("padded" if len(ids) else "empty")
                coeff = np.pad(coeff, (0, max_length - len(coeff)), mode="constant")
            coeff = coeff.reshape(-1, action_dim)
            assert coeff.shape == (time_horizon, action_dim)
        except Exception:  # the reference catches ValueError, KeyError and Exception alike: zeros
            flags.add("decode-raised")
            coeff = np.zeros((time_horizon, action_dim))
        return idct(coeff / self.scale, axis=0, norm="ortho")


class ReferenceProfile:
    """The settings one wrapper hard-codes (see docs/policy.md, "Profiles")."""

    def __init__(self, name, window, action_history, horizon, max_new_tokens, fast_dir, stats_file, stats_key,
                 gripper, stats_float32=False, late_close=1):
        self.name = name
        self.window = window
        self.action_history = action_history and window > 1
        self.horizon = horizon
        self.max_new_tokens = max_new_tokens
        self.fast = FastProcessor(fast_dir)
        stats = json.load(open(stats_file))["norm_stats"][stats_key]
        dtype = np.float32 if stats_float32 else np.float64
        self.low = np.array(stats["q01"], dtype=dtype)
        self.high = np.array(stats["q99"], dtype=dtype)
        self.gripper = gripper
        self.late_close = late_close


class ReferenceWrapper:
    """One wrapper instance: its queues and its step()."""

    def __init__(self, profile, instruction_ids):
        self.p = profile
        self.text_ids = list(instruction_ids)  # tokenizer(bos_token + instruction)
        assert self.text_ids[0] == BOS
        self.vision_queue = []   # Queue(maxsize=window_size)
        self.action_queue = []   # Queue(maxsize=window_size - 1)
        self.close_gripper_num = 0
        vocab = self.p.fast.vocab_size
        self.allowed = set(range(LAST_TOKEN_ID - vocab, LAST_TOKEN_ID + 1)) | {EOA}

    def _put(self, queue, item, maxsize):
        if len(queue) >= maxsize:
            queue.pop(0)
        queue.append(item)

    def prompt(self, codes, grids):
        """Queues the new observation (video_process, VLA_Video) and returns the prompt ids."""
        obs = []
        for c, (h, w) in zip(codes, grids):
            obs += image_block(c, h, w)
        obs.append(BOA)
        self._put(self.vision_queue, obs, self.p.window)
        history = self.vision_queue
        actions = self.action_queue if self.p.action_history else []
        ids = list(self.text_ids)
        for i, img in enumerate(history):
            ids += img
            if i < len(actions):
                ids += actions[i]
        return ids

    def generate(self, proposed):
        """What model.generate returns after the prompt when the model's choices are `proposed`."""
        out = []
        for t in proposed[:self.p.max_new_tokens]:
            if t not in self.allowed:
                raise ValueError(f"id {t} is outside the ActionIDConstraintLogitsProcessor mask")
            out.append(t)
            if t == EOA:
                break
        if len(out) < self.p.max_new_tokens and (not out or out[-1] != EOA):
            raise ValueError("the proposed ids stop before eoa and before max_new_tokens")
        return out

    def step_after_generation(self, generated):
        """Decode, queue the generated ids, un-normalise, gripper. Returns (actions K×7, flags)."""
        flags = set()
        if not generated or generated[-1] != EOA:
            flags.add("no-eoa")
        tokens = generated[:-1]  # outputs[:, prompt_len:-1]
        processed = [LAST_TOKEN_ID - t for t in tokens]
        action = self.p.fast.decode(processed, self.p.horizon, 7, flags)
        if self.p.action_history:
            self._put(self.action_queue, list(generated), self.p.window - 1)  # orig_outputs, eoa included
        action = 0.5 * (action + 1) * (self.p.high - self.p.low) + self.p.low
        action = np.array(action, dtype=np.float64)
        if self.p.gripper == "sign":
            action[..., -1] = np.where(action[..., -1] > 0, 1, -1)
        elif self.p.gripper == "bridge_late_close":
            for row in action:
                rel = 2.0 * (row[6] > 0.5) - 1.0
                self.close_gripper_num = self.close_gripper_num + 1 if rel > 0 else 0
                row[6] = 1 if self.close_gripper_num >= self.p.late_close else -1
        elif self.p.gripper == "open_above_half":
            action[..., 6] = (action[..., 6] > 0.5).astype(np.float32)
        return action, ",".join(f for f in FALLBACK_ORDER if f in flags)
