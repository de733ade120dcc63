#!/usr/bin/python3
"""GGUF Q8_0 files for the llama.cpp side-by-side bench (tools/bench/llamacpp_bench.h).

  gguf_q8.py --from stories260K.gguf -o stories260K-q8_0.gguf
      every matrix whose rows are a multiple of 32 becomes Q8_0 (ggml's block_q8_0: an fp16 scale
      d = max|x| / 127 and 32 int8 values round(x / d), as ggml's quantize_row_q8_0_ref); the rest
      (stories260K's ffn_down, rows of 172, and the norms) stays F32, as llama-quantize leaves them.
  gguf_q8.py --emu3-8b-layers N -o emu3-8b-lN.gguf [--seed S]
      an Emu3-8B-shaped Llama (hidden 4096, 32 heads, 8 KV heads, SwiGLU 14336, vocab 184622, untied
      head) with N decoder layers of random Q8_0 weights (values uniform in [-127, 127], scale for a
      weight standard deviation of 0.02), norms 1. `svla-convert --gguf F --quant int8-g32` keeps
      these blocks bit for bit, so svla and llama.cpp then run the same weights.

The format is GGUF v3 (ggml-org/ggml docs/gguf.md): header, key/values, tensor infos (ne0 first),
data aligned to general.alignment (32).
"""
import argparse
import os
import struct
import sys

import numpy as np

GGUF_MAGIC = b"GGUF"
ALIGN = 32
T_U8, T_I8, T_U16, T_I16, T_U32, T_I32, T_F32, T_BOOL, T_STR, T_ARR, T_U64, T_I64, T_F64 = range(13)
SCALAR = {T_U8: "<B", T_I8: "<b", T_U16: "<H", T_I16: "<h", T_U32: "<I", T_I32: "<i", T_F32: "<f",
          T_BOOL: "<?", T_U64: "<Q", T_I64: "<q", T_F64: "<d"}
GGML_F32, GGML_Q8_0 = 0, 8
QK8_0 = 32


# ---- reading (only what ggml-org's stories260K.gguf holds: F32 tensors) ----
class Reader:
    def __init__(self, data):
        self.b, self.o = data, 0

    def take(self, fmt):
        v = struct.unpack_from(fmt, self.b, self.o)[0]
        self.o += struct.calcsize(fmt)
        return v

    def string(self):
        n = self.take("<Q")
        s = self.b[self.o:self.o + n]
        self.o += n
        return s.decode("utf-8")

    def value(self, t):
        if t == T_STR:
            return self.string()
        if t == T_ARR:
            et, n = self.take("<I"), self.take("<Q")
            return (et, [self.value(et) for _ in range(n)])
        return self.take(SCALAR[t])


def read_gguf(path):
    with open(path, "rb") as f:
        data = f.read()
    r = Reader(data)
    if data[:4] != GGUF_MAGIC:
        sys.exit(f"gguf_q8.py: {path} is not a GGUF file")
    r.o = 4
    version, n_tensors, n_kv = r.take("<I"), r.take("<Q"), r.take("<Q")
    if version != 3:
        sys.exit(f"gguf_q8.py: {path} is GGUF v{version}; this reads v3")
    kv = []
    for _ in range(n_kv):
        k = r.string()
        t = r.take("<I")
        kv.append((k, t, r.value(t)))
    infos = []
    for _ in range(n_tensors):
        name = r.string()
        dims = [r.take("<Q") for _ in range(r.take("<I"))]
        infos.append((name, dims, r.take("<I"), r.take("<Q")))
    align = dict((k, v) for k, _, v in kv).get("general.alignment", ALIGN)
    base = (r.o + align - 1) // align * align
    tensors = []
    for name, dims, ty, off in infos:
        if ty != GGML_F32:
            sys.exit(f"gguf_q8.py: tensor {name} is ggml type {ty}; --from reads F32 files")
        n = int(np.prod(dims))
        tensors.append((name, dims, np.frombuffer(data, np.float32, n, base + off)))
    return kv, tensors


# ---- writing ----
def put_string(out, s):
    b = s.encode("utf-8")
    out += struct.pack("<Q", len(b)) + b


def put_value(out, t, v):
    if t == T_STR:
        put_string(out, v)
    elif t == T_ARR:
        et, items = v
        out += struct.pack("<IQ", et, len(items))
        if et in SCALAR:
            out += np.asarray(items, dtype=np.dtype(SCALAR[et])).tobytes()
        else:
            for x in items:
                put_value(out, et, x)
    else:
        out += struct.pack(SCALAR[t], v)


def quantize_q8_0(x):
    """ggml's quantize_row_q8_0_ref over rows of a multiple of 32 values: bytes of block_q8_0."""
    blocks = x.astype(np.float32).reshape(-1, QK8_0)
    amax = np.abs(blocks).max(axis=1)
    d = amax / 127.0
    inv = np.divide(1.0, d, out=np.zeros_like(d), where=d != 0)
    q = np.round(blocks * inv[:, None]).astype(np.int8)  # |x·id| ≤ 127: never -128
    return q8_blocks(d.astype(np.float16), q)


def q8_blocks(d16, q):
    out = np.empty((q.shape[0], 2 + QK8_0), np.uint8)
    out[:, :2] = d16.reshape(-1, 1).view(np.uint8)
    out[:, 2:] = q.view(np.uint8)
    return out


def write_gguf(path, kv, tensors):
    """tensors: (name, dims ne0-first, ggml type, nbytes, producer() -> iterable of byte chunks)."""
    head = bytearray(GGUF_MAGIC + struct.pack("<IQQ", 3, len(tensors), len(kv)))
    for k, t, v in kv:
        put_string(head, k)
        head += struct.pack("<I", t)
        put_value(head, t, v)
    off = 0
    for name, dims, ty, nbytes, _ in tensors:
        put_string(head, name)
        head += struct.pack("<I", len(dims)) + b"".join(struct.pack("<Q", d) for d in dims)
        head += struct.pack("<IQ", ty, off)
        off += (nbytes + ALIGN - 1) // ALIGN * ALIGN
    head += b"\0" * (-len(head) % ALIGN)
    with open(path + ".part", "wb") as f:
        f.write(head)
        for _, _, _, nbytes, produce in tensors:
            written = 0
            for chunk in produce():
                f.write(chunk)
                written += len(chunk)
            assert written == nbytes, (written, nbytes)
            f.write(b"\0" * (-nbytes % ALIGN))
    os.replace(path + ".part", path)


def from_f32(src, dst):
    kv, tensors = read_gguf(src)
    kv = [(k, t, (T_U32, 7) if k == "general.file_type" else v) for k, t, v in kv]  # 7 = MOSTLY_Q8_0
    if not any(k == "general.file_type" for k, _, _ in kv):
        kv.append(("general.file_type", T_U32, 7))
    out = []
    for name, dims, x in tensors:
        if len(dims) == 2 and dims[0] % QK8_0 == 0:
            b = quantize_q8_0(x).tobytes()
            out.append((name, dims, GGML_Q8_0, len(b), lambda b=b: [b]))
        else:
            b = x.tobytes()
            out.append((name, dims, GGML_F32, len(b), lambda b=b: [b]))
    write_gguf(dst, kv, out)


# As svla-convert --synthetic emu3-8b (tools/synthetic/synthetic.cpp): Emu3-8B's config.
EMU3_8B = dict(dim=4096, heads=32, kv_heads=8, hidden=14336, vocab=184622, context=9216, theta=1e6, eps=1e-5)


def random_q8(rng, rows, cols, std=0.02):
    """Rows of random Q8_0 blocks, produced a few rows at a time (the embedding is 0.8 GB)."""
    d16 = np.float16(std / np.sqrt((127 * 128) / 3.0))  # uniform ints in [-127, 127] have σ ≈ 73.6
    per = max(1, (64 << 20) // (cols + cols // QK8_0 * 2))

    def produce():
        for r0 in range(0, rows, per):
            n = min(per, rows - r0)
            q = rng.integers(-127, 128, size=(n * cols // QK8_0, QK8_0), dtype=np.int8)
            yield q8_blocks(np.full(q.shape[0], d16, np.float16), q).tobytes()
    return produce


def emu3_like(layers, dst, seed):
    m = EMU3_8B
    rng = np.random.default_rng(seed)
    vocab = ["<unk>", "<s>", "</s>"] + [f"<0x{b:02X}>" for b in range(256)]
    vocab += [f"\u2581t{i}" for i in range(len(vocab), m["vocab"])]
    types = [2, 3, 3] + [6] * 256 + [1] * (m["vocab"] - 259)
    kv = [("general.architecture", T_STR, "llama"), ("general.name", T_STR, f"emu3-8b-shaped synthetic, {layers} layers"),
          ("general.alignment", T_U32, ALIGN), ("general.file_type", T_U32, 7),
          ("llama.context_length", T_U32, m["context"]), ("llama.embedding_length", T_U32, m["dim"]),
          ("llama.block_count", T_U32, layers), ("llama.feed_forward_length", T_U32, m["hidden"]),
          ("llama.attention.head_count", T_U32, m["heads"]), ("llama.attention.head_count_kv", T_U32, m["kv_heads"]),
          ("llama.rope.dimension_count", T_U32, m["dim"] // m["heads"]), ("llama.rope.freq_base", T_F32, m["theta"]),
          ("llama.attention.layer_norm_rms_epsilon", T_F32, m["eps"]), ("llama.vocab_size", T_U32, m["vocab"]),
          ("tokenizer.ggml.model", T_STR, "llama"), ("tokenizer.ggml.tokens", T_ARR, (T_STR, vocab)),
          ("tokenizer.ggml.scores", T_ARR, (T_F32, [0.0] * m["vocab"])),
          ("tokenizer.ggml.token_type", T_ARR, (T_I32, types)),
          ("tokenizer.ggml.bos_token_id", T_U32, 1), ("tokenizer.ggml.eos_token_id", T_U32, 2),
          ("tokenizer.ggml.unknown_token_id", T_U32, 0)]
    d, hd = m["dim"], m["dim"] // m["heads"]
    ts = []

    def q8(name, rows, cols):
        ts.append((name, [cols, rows], GGML_Q8_0, rows * cols // QK8_0 * 34, random_q8(rng, rows, cols)))

    def ones(name, n):
        b = np.ones(n, np.float32).tobytes()
        ts.append((name, [n], GGML_F32, len(b), lambda: [b]))
    q8("token_embd.weight", m["vocab"], d)
    for i in range(layers):
        p = f"blk.{i}."
        ones(p + "attn_norm.weight", d)
        q8(p + "attn_q.weight", d, d)
        q8(p + "attn_k.weight", m["kv_heads"] * hd, d)
        q8(p + "attn_v.weight", m["kv_heads"] * hd, d)
        q8(p + "attn_output.weight", d, d)
        ones(p + "ffn_norm.weight", d)
        q8(p + "ffn_gate.weight", m["hidden"], d)
        q8(p + "ffn_up.weight", m["hidden"], d)
        q8(p + "ffn_down.weight", d, m["hidden"])
    ones("output_norm.weight", d)
    q8("output.weight", m["vocab"], d)
    write_gguf(dst, kv, ts)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--from", dest="src", help="an F32 GGUF to quantise to Q8_0")
    ap.add_argument("--emu3-8b-layers", type=int, help="write an Emu3-8B-shaped random Q8_0 model of N layers")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("-o", required=True)
    a = ap.parse_args()
    if (a.src is None) == (a.emu3_8b_layers is None):
        ap.error("give exactly one of --from and --emu3-8b-layers")
    if a.src:
        from_f32(a.src, a.o)
    else:
        if a.emu3_8b_layers < 1:
            ap.error("--emu3-8b-layers must be ≥ 1")
        emu3_like(a.emu3_8b_layers, a.o, a.seed)


if __name__ == "__main__":
    main()
