"""A PyTorch model of the Emu3 VQ encoder (Emu3VisionVQModel.encode), written for svla's peer test.

Same architecture and state_dict names as baaivision/Emu3 emu3/tokenizer/modeling_emu3visionvq.py
(docs/vision.md, docs/model-formats.md section 2), written here from that description so the
check does not depend on transformers. Only the encoding half: encoder, quant_conv, quantize.

Also: random weights with realistic statistics, and a hand-written safetensors writer (Debian has no
safetensors package).
"""
import json
import math
import struct

import torch
from torch import nn
from torch.nn import functional as F


def swish(x):
    return x * torch.sigmoid(x)


def group_norm(c):
    return nn.GroupNorm(num_groups=32, num_channels=c, eps=1e-6, affine=True)


class ResBlock(nn.Module):
    def __init__(self, c_in, c_out):
        super().__init__()
        self.norm1 = group_norm(c_in)
        self.conv1 = nn.Conv2d(c_in, c_out, 3, 1, 1)
        self.norm2 = group_norm(c_out)
        self.conv2 = nn.Conv2d(c_out, c_out, 3, 1, 1)
        self.changes = c_in != c_out
        if self.changes:
            self.nin_shortcut = nn.Conv2d(c_in, c_out, 1, 1, 0)

    def forward(self, x):
        h = self.conv1(swish(self.norm1(x)))
        h = self.conv2(swish(self.norm2(h)))
        return (self.nin_shortcut(x) if self.changes else x) + h


class AttnBlock(nn.Module):
    def __init__(self, c):
        super().__init__()
        self.norm = group_norm(c)
        self.q = nn.Conv2d(c, c, 1)
        self.k = nn.Conv2d(c, c, 1)
        self.v = nn.Conv2d(c, c, 1)
        self.proj_out = nn.Conv2d(c, c, 1)

    def forward(self, x):
        n = self.norm(x)
        q, k, v = self.q(n), self.k(n), self.v(n)
        b, c, h, w = q.shape
        q = q.reshape(b, c, h * w)
        k = k.reshape(b, c, h * w)
        score = torch.bmm(q.permute(0, 2, 1), k) / (c ** 0.5)
        score = F.softmax(score, dim=2)
        v = torch.bmm(v.reshape(b, c, h * w), score.permute(0, 2, 1)).reshape(b, c, h, w)
        return x + self.proj_out(v)


class Downsample(nn.Module):
    def __init__(self, c):
        super().__init__()
        self.conv = nn.Conv2d(c, c, 3, 2, 0)

    def forward(self, x):
        return self.conv(F.pad(x, (0, 1, 0, 1)))


class CausalConv3d(nn.Module):
    """Pads W and H by (k - s) split ceil/floor, time by 2 in front and 0 behind, then Conv3d."""

    def __init__(self, c_in, c_out, kernel=(3, 1, 1), stride=(1, 1, 1)):
        super().__init__()
        pad = []
        for k, s in reversed(list(zip(kernel[1:], stride[1:]))):
            p = k - s
            pad += [p // 2 + p % 2, p // 2]
        self.padding = tuple(pad) + (2, 0)
        self.conv = nn.Conv3d(c_in, c_out, kernel, stride=stride)

    def forward(self, x):
        return self.conv(F.pad(x, self.padding))


class TemporalDownsample(nn.Module):
    def __init__(self, c):
        super().__init__()
        self.conv = CausalConv3d(c, c, (4, 3, 3), (2, 1, 1))

    def forward(self, x):
        return self.conv(x)


class TemporalResBlock(nn.Module):
    def __init__(self, c):
        super().__init__()
        self.norm1 = nn.BatchNorm3d(c)
        self.conv1 = CausalConv3d(c, c, (3, 3, 3))
        self.norm2 = nn.BatchNorm3d(c)
        self.conv2 = CausalConv3d(c, c, (3, 3, 3))

    def forward(self, x):
        h = self.conv1(swish(self.norm1(x)))
        h = self.conv2(swish(self.norm2(h)))
        return x + h


class Encoder(nn.Module):
    def __init__(self, cfg):
        super().__init__()
        ch, mult = cfg["ch"], cfg["ch_mult"]
        self.levels = len(mult)
        self.blocks = cfg["num_res_blocks"]
        self.conv_in = nn.Conv2d(cfg["in_channels"], ch, 3, 1, 1)
        in_mult = (1,) + tuple(mult)
        self.down = nn.ModuleList()
        for l in range(self.levels):
            d = nn.Module()
            d.block, d.attn = nn.ModuleList(), nn.ModuleList()
            c_in, c_out = ch * in_mult[l], ch * mult[l]
            for _ in range(self.blocks):
                d.block.append(ResBlock(c_in, c_out))
                c_in = c_out
                if l in cfg["attn_resolutions"]:
                    d.attn.append(AttnBlock(c_out))
            if l != self.levels - 1:
                d.downsample = Downsample(c_out)
            self.down.append(d)
        top = ch * mult[-1]
        self.mid = nn.Module()
        self.mid.block_1 = ResBlock(top, top)
        self.mid.attn_1 = AttnBlock(top)
        self.mid.block_2 = ResBlock(top, top)
        self.norm_out = group_norm(top)
        z = cfg["z_channels"]
        self.conv_out = nn.Conv2d(top, z, 3, 1, 1)
        self.time_conv = nn.ModuleList(
            [TemporalDownsample(z) for _ in range(int(math.log2(cfg["temporal_downsample_factor"])))])
        self.time_res_stack = nn.Sequential(*[TemporalResBlock(z) for _ in range(self.blocks)])

    def spatial(self, x):  # [N, 3, H, W] -> [N, z, h, w]: every 2-D layer, frame by frame
        h = self.conv_in(x)
        for l in range(self.levels):
            for b in range(self.blocks):
                h = self.down[l].block[b](h)
                if len(self.down[l].attn) > 0:
                    h = self.down[l].attn[b](h)
            if l != self.levels - 1:
                h = self.down[l].downsample(h)
        h = self.mid.block_2(self.mid.attn_1(self.mid.block_1(h)))
        return self.conv_out(swish(self.norm_out(h)))

    def forward(self, x, frames_identical=False):  # [B, T, 3, H, W] -> [B, T', z, h, w]
        b, t = x.shape[:2]
        if frames_identical:  # the 2-D layers see each frame alone: run the first, repeat its output
            one = self.spatial(x[:, 0])
            h = one.unsqueeze(1).repeat(1, t, 1, 1, 1)
        else:
            h = self.spatial(x.reshape(-1, *x.shape[2:]))
            h = h.reshape(b, t, *h.shape[1:])
        h = h.permute(0, 2, 1, 3, 4)
        for conv in self.time_conv:
            h = swish(conv(h))
        h = self.time_res_stack(h)
        return h.permute(0, 2, 1, 3, 4)


class Quantizer(nn.Module):
    def __init__(self, cfg):
        super().__init__()
        self.embedding = nn.Embedding(cfg["codebook_size"], cfg["embed_dim"])

    def forward(self, x):  # [B, T, C, h, w] -> [B, T, h, w]
        b, t, c, h, w = x.shape
        flat = x.permute(0, 1, 3, 4, 2).reshape(-1, c)
        e = self.embedding.weight
        d = torch.sum(flat ** 2, dim=1, keepdim=True) + torch.sum(e ** 2, dim=1) - 2 * torch.einsum("bd,dn->bn", flat, e.t())
        return torch.argmin(d, dim=1).view(b, t, h, w)


class VqEncoderModel(nn.Module):
    """Emu3VisionVQModel's encode path."""

    def __init__(self, cfg):
        super().__init__()
        self.cfg = cfg
        self.encoder = Encoder(cfg)
        self.quant_conv = CausalConv3d(cfg["z_channels"], cfg["embed_dim"])
        self.quantize = Quantizer(cfg)

    def latent(self, x, frames_identical=False):
        """x: [B, 3, H, W] (an image, repeated to T frames as Emu3 does) or [B, T, 3, H, W].
        frames_identical: compute the 2-D layers once for the T copies of an image (same values)."""
        if x.ndim == 4:
            x = x.unsqueeze(1).repeat(1, self.cfg["temporal_downsample_factor"], 1, 1, 1)
        h = self.encoder(x, frames_identical).permute(0, 2, 1, 3, 4)
        return self.quant_conv(h).permute(0, 2, 1, 3, 4)  # [B, T', embed, h, w]

    def encode(self, x, frames_identical=False):
        lat = self.latent(x, frames_identical)
        return self.quantize(lat)[:, 0], lat[:, 0]


def randomize(model, seed):
    """Default conv init (kaiming-uniform); norms and batch-norm statistics drawn away from identity."""
    g = torch.Generator().manual_seed(seed)
    torch.manual_seed(seed)
    for m in model.modules():
        if isinstance(m, (nn.Conv2d, nn.Conv3d)):
            m.reset_parameters()
        if isinstance(m, (nn.GroupNorm, nn.BatchNorm3d)):
            with torch.no_grad():
                m.weight.copy_(0.75 + 0.5 * torch.rand(m.weight.shape, generator=g))
                m.bias.copy_(0.1 * torch.randn(m.bias.shape, generator=g))
        if isinstance(m, nn.BatchNorm3d):
            with torch.no_grad():
                m.running_mean.copy_(0.2 * torch.randn(m.running_mean.shape, generator=g))
                m.running_var.copy_(0.5 + torch.rand(m.running_var.shape, generator=g))
    model.eval()


def fit_codebook(model, latents, seed):
    """Make the random tokenizer look trained: latents standardised per channel (quant_conv rescaled)
    and a dense Gaussian codebook over them.

    A randomly initialised encoder's latents sit far from zero compared with their spread; squared
    distances |x|^2 + |e|^2 - 2 x.e in fp32 (PyTorch's quantizer) then lose most of their bits to
    cancellation, and ties between neighbouring codes become coin flips that no second implementation
    can follow. A trained tokenizer's codebook covers its latents, centred; this mimics that."""
    g = torch.Generator().manual_seed(seed + 1)
    c = latents.shape[-3]
    flat = latents.movedim(-3, -1).reshape(-1, c)
    mean, std = flat.mean(0), flat.std(0)
    with torch.no_grad():
        conv = model.quant_conv.conv
        conv.weight.div_(std.view(-1, 1, 1, 1, 1))
        conv.bias.sub_(mean).div_(std)
        model.quantize.embedding.weight.copy_(torch.randn(model.cfg["codebook_size"], c, generator=g))


SAFETENSORS_DTYPES = {torch.float32: "F32", torch.float16: "F16", torch.bfloat16: "BF16", torch.int64: "I64"}


def write_safetensors(path, tensors):
    """tensors: name -> torch tensor. The format: u64 header length, JSON header, data (little-endian)."""
    header, blobs, offset = {}, [], 0
    for name, t in tensors.items():
        t = t.detach().contiguous()
        b = (t.view(torch.int16) if t.dtype == torch.bfloat16 else t).numpy().tobytes()
        header[name] = {"dtype": SAFETENSORS_DTYPES[t.dtype], "shape": list(t.shape), "data_offsets": [offset, offset + len(b)]}
        blobs.append(b)
        offset += len(b)
    header["__metadata__"] = {"format": "pt"}
    h = json.dumps(header).encode()
    h += b" " * (-len(h) % 8)
    with open(path, "wb") as f:
        f.write(struct.pack("<Q", len(h)))
        f.write(h)
        for b in blobs:
            f.write(b)


def hf_config(cfg):
    """config.json as BAAI/Emu3-VisionTokenizer writes it."""
    out = dict(cfg)
    out.update({"model_type": "Emu3VisionVQ", "double_z": False, "dropout": 0.0, "out_channels": 3})
    return out
