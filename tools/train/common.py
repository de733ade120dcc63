"""Shared pieces of svla's miniature StructVLA training (tools/train): paths, the Bridge episodes, the
Emu3 image pre-processing, safetensors files, determinism."""
import json
import random
import struct

import numpy as np
import torch
from PIL import Image

import episodes as episodes_module  # noqa: E402
from paths import BRIDGE, DATA, FAST_DIR, FRAMES, HERE, PEERS, ROOT  # noqa: F401  (re-exported)

# The miniature's one camera view. The Bridge wrapper resizes to image_size = (256, 256) and then lets the
# Emu3 image processor (min_pixels = 80·80) smart-resize; the episodes' frames are 64×64, which that
# processor would bring up to 80×80 (smart_resize: sides rounded to 8, area raised to min_pixels). The
# miniature uses 80×80 directly (svla-convert --view-size 80x80): 10×10 codes per frame.
IMAGE_SIZE = 80


def seed_everything(seed):
    random.seed(seed)
    np.random.seed(seed)
    torch.manual_seed(seed)
    torch.set_num_threads(1)
    torch.use_deterministic_algorithms(True)


def episodes():
    """The 25 episodes, in record order (episodes.py), with each action as a [10, 7] float64 array."""
    return [dict(ep, action=np.array(ep["action"], dtype=np.float64)) for ep in episodes_module.episodes()]


def preprocess(img, size=IMAGE_SIZE):
    """PIL image -> [3, size, size] float32 in [-1, 1]: PIL bicubic resize (Image.resize's default for
    RGB), x/255, (x - 0.5)/0.5 (Emu3VisionVQImageProcessor)."""
    img = img.convert("RGB")
    if img.size != (size, size):
        img = img.resize((size, size), Image.BICUBIC)
    a = np.asarray(img, dtype=np.float32) / 255.0
    a = (a - 0.5) / 0.5
    return torch.from_numpy(a.transpose(2, 0, 1).copy())


def load_frame(path, size=IMAGE_SIZE):
    return preprocess(Image.open(path), size)


SAFETENSORS_DTYPES = {torch.float32: "F32", torch.float16: "F16", torch.bfloat16: "BF16", torch.int64: "I64"}
TORCH_DTYPES = {"F32": torch.float32, "F16": torch.float16, "I64": torch.int64}


def write_safetensors(path, tensors):
    """tensors: name -> torch tensor. The format: u64 header length, JSON header, data (little-endian).
    Names in sorted order (as the safetensors library writes them), so the bytes depend only on the values."""
    header, blobs, offset = {}, [], 0
    for name in sorted(tensors):
        t = tensors[name].detach().contiguous().cpu()
        b = t.numpy().tobytes()
        header[name] = {"dtype": SAFETENSORS_DTYPES[t.dtype], "shape": list(t.shape), "data_offsets": [offset, offset + len(b)]}
        blobs.append(b)
        offset += len(b)
    header["__metadata__"] = {"format": "pt"}
    h = json.dumps(header, separators=(",", ":")).encode()
    h += b" " * (-len(h) % 8)
    with open(path, "wb") as f:
        f.write(struct.pack("<Q", len(h)))
        f.write(h)
        for b in blobs:
            f.write(b)


def read_safetensors(path):
    with open(path, "rb") as f:
        raw = f.read()
    n = struct.unpack("<Q", raw[:8])[0]
    header = json.loads(raw[8:8 + n])
    out = {}
    for name, info in header.items():
        if name == "__metadata__":
            continue
        a, b = info["data_offsets"]
        t = torch.frombuffer(bytearray(raw[8 + n + a:8 + n + b]), dtype=TORCH_DTYPES[info["dtype"]])
        out[name] = t.reshape(info["shape"]).clone()
    return out
