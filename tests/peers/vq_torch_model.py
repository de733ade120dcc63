"""A PyTorch model of the Emu3 VQ tokenizer (Emu3VisionVQModel.encode and .decode), written for svla's
peer tests.

Same architecture and state_dict names as baaivision/Emu3 emu3/tokenizer/modeling_emu3visionvq.py
(docs/vision.md, docs/model-formats.md section 2), written here from that description so the
check does not depend on transformers. VqEncoderModel is the encoding half (encoder, quant_conv,
quantize); VqModel adds post_quant_conv and the decoder, whose decode() takes Emu3's literal path for
an image: the codes as one latent frame, the temporal stack up to 4 frames, every frame through the 2-D
decoder, frame 0 returned. emu3_postprocess is Emu3VisionVQImageProcessor.postprocess in numpy.

Also: random weights with realistic statistics, and a hand-written safetensors writer (Debian has no
safetensors package).
"""
import json
import math
import struct

import numpy as np
import torch
from torch import nn
from torch.nn import functional as F


def swish(x):
    return x * torch.sigmoid(x)


def group_norm(c):
    return nn.GroupNorm(num_groups=32, num_channels=c, eps=1e-6, affine=True)


class SpatialNorm(nn.Module):
    """The decoder's norm: GroupNorm(x) * conv_y(zq) + conv_b(zq), zq resized (nearest) to x's size."""

    def __init__(self, c, zq_ch):
        super().__init__()
        self.norm_layer = group_norm(c)
        self.conv_y = nn.Conv2d(zq_ch, c, 1, 1, 0)
        self.conv_b = nn.Conv2d(zq_ch, c, 1, 1, 0)

    def forward(self, x, zq):
        zq = F.interpolate(zq, size=x.shape[-2:], mode="nearest")
        return self.norm_layer(x) * self.conv_y(zq) + self.conv_b(zq)


def make_norm(c, zq_ch):
    return group_norm(c) if zq_ch is None else SpatialNorm(c, zq_ch)


def apply_norm(norm, x, zq):
    return norm(x) if zq is None else norm(x, zq)


class ResBlock(nn.Module):
    """The encoder's block (zq_ch None: GroupNorm) or the decoder's (SpatialNorm on zq)."""

    def __init__(self, c_in, c_out, zq_ch=None):
        super().__init__()
        self.norm1 = make_norm(c_in, zq_ch)
        self.conv1 = nn.Conv2d(c_in, c_out, 3, 1, 1)
        self.norm2 = make_norm(c_out, zq_ch)
        self.conv2 = nn.Conv2d(c_out, c_out, 3, 1, 1)
        self.changes = c_in != c_out
        if self.changes:
            self.nin_shortcut = nn.Conv2d(c_in, c_out, 1, 1, 0)

    def forward(self, x, zq=None):
        h = self.conv1(swish(apply_norm(self.norm1, x, zq)))
        h = self.conv2(swish(apply_norm(self.norm2, h, zq)))
        return (self.nin_shortcut(x) if self.changes else x) + h


class AttnBlock(nn.Module):
    def __init__(self, c, zq_ch=None):
        super().__init__()
        self.norm = make_norm(c, zq_ch)
        self.q = nn.Conv2d(c, c, 1)
        self.k = nn.Conv2d(c, c, 1)
        self.v = nn.Conv2d(c, c, 1)
        self.proj_out = nn.Conv2d(c, c, 1)

    def forward(self, x, zq=None):
        n = apply_norm(self.norm, x, zq)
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


class Upsample(nn.Module):
    def __init__(self, c):
        super().__init__()
        self.conv = nn.Conv2d(c, c, 3, 1, 1)

    def forward(self, x):
        return self.conv(F.interpolate(x, scale_factor=2.0, mode="nearest"))


class TemporalUpsample(nn.Module):
    """Every frame twice (nearest in time), then a causal 3x3x3 convolution."""

    def __init__(self, c):
        super().__init__()
        self.conv = CausalConv3d(c, c, (3, 3, 3))

    def forward(self, x):
        b, c, t, h, w = x.shape
        x = x.permute(0, 1, 3, 4, 2).contiguous().view(b, -1, t)
        x = F.interpolate(x, scale_factor=2.0, mode="nearest")
        x = x.view(b, c, h, w, -1).permute(0, 1, 4, 2, 3).contiguous()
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


class Decoder(nn.Module):
    """Emu3's decoder: temporal stack on [z; zq], then the 2-D up path conditioned on zq."""

    def __init__(self, cfg):
        super().__init__()
        ch, mult = cfg["ch"], cfg["ch_mult"]
        self.levels = len(mult)
        self.blocks = cfg["num_res_blocks"]
        z, zq_ch = cfg["z_channels"], cfg["embed_dim"]
        block_in = ch * mult[-1]
        self.time_res_stack = nn.Sequential(*[TemporalResBlock(z) for _ in range(self.blocks)])
        self.time_conv = nn.ModuleList(
            [TemporalUpsample(z) for _ in range(int(math.log2(cfg["temporal_downsample_factor"])))])
        self.conv_in = nn.Conv2d(z, block_in, 3, 1, 1)
        self.mid = nn.Module()
        self.mid.block_1 = ResBlock(block_in, block_in, zq_ch)
        self.mid.attn_1 = AttnBlock(block_in, zq_ch)
        self.mid.block_2 = ResBlock(block_in, block_in, zq_ch)
        up = []
        for l in reversed(range(self.levels)):
            u = nn.Module()
            u.block, u.attn = nn.ModuleList(), nn.ModuleList()
            for _ in range(self.blocks + 1):
                u.block.append(ResBlock(block_in, ch * mult[l], zq_ch))
                block_in = ch * mult[l]
                if l in cfg["attn_resolutions"]:
                    u.attn.append(AttnBlock(block_in, zq_ch))
            if l != 0:
                u.upsample = Upsample(block_in)
            up.insert(0, u)
        self.up = nn.ModuleList(up)
        self.norm_out = SpatialNorm(block_in, zq_ch)
        self.conv_out = nn.Conv2d(block_in, cfg.get("out_channels", 3), 3, 1, 1)

    def forward(self, z, zq, first_frame_only=False):  # [B, T', C, h, w] each -> [B*T, 3, H, W] (or [B, ...])
        z_zq = torch.cat((z, zq), dim=0).permute(0, 2, 1, 3, 4)
        z_zq = self.time_res_stack(z_zq)
        for conv in self.time_conv:
            z_zq = swish(conv(z_zq))
        h, zq = torch.chunk(z_zq.permute(0, 2, 1, 3, 4), 2, dim=0)
        if first_frame_only:
            h, zq = h[:, :1], zq[:, :1]
        h, zq = h.reshape(-1, *h.shape[2:]), zq.reshape(-1, *zq.shape[2:])
        h = self.mid.block_2(self.mid.attn_1(self.mid.block_1(self.conv_in(h), zq), zq), zq)
        for l in reversed(range(self.levels)):
            for i in range(self.blocks + 1):
                h = self.up[l].block[i](h, zq)
                if len(self.up[l].attn) > 0:
                    h = self.up[l].attn[i](h, zq)
            if l != 0:
                h = self.up[l].upsample(h)
        return self.conv_out(swish(self.norm_out(h, zq)))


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


class VqModel(VqEncoderModel):
    """Emu3VisionVQModel: the encoder's half plus post_quant_conv and the decoder."""

    def __init__(self, cfg):
        super().__init__(cfg)
        self.decoder = Decoder(cfg)
        self.post_quant_conv = CausalConv3d(cfg["embed_dim"], cfg["z_channels"])

    def decode(self, codes, first_frame_only=False):
        """Emu3VisionVQModel.decode of image codes [B, h, w] -> [B, 3, 8h, 8w] (frame 0 of the 4).
        first_frame_only: the 2-D decoder on frame 0 alone (the temporal stack is causal, so frame 0 is
        the same; the literal path computes all 4 frames and drops 3)."""
        x = codes.unsqueeze(1)
        b, t, h, w = x.shape
        quant = self.quantize.embedding(x.flatten())
        quant = quant.view(b, t, h, w, quant.shape[-1]).permute(0, 4, 1, 2, 3).contiguous()
        quant2 = self.post_quant_conv(quant)
        video = self.decoder(quant2.permute(0, 2, 1, 3, 4), quant.permute(0, 2, 1, 3, 4), first_frame_only)
        if first_frame_only:
            return video
        f = 2 ** (len(self.cfg["ch_mult"]) - 1)
        video = video.reshape(b, t * self.cfg["temporal_downsample_factor"], -1, h * f, w * f)
        return video[:, 0]


def emu3_postprocess(chw):
    """Emu3VisionVQImageProcessor.postprocess of one float32 [3, H, W] image -> uint8 [H, W, 3], in the
    arithmetic of transformers' normalize (float32, (x - mean) / std with mean -m/s = -1, std 1/s = 2)
    and rescale (float64 multiply by 1 / (1/255), cast to float32), then clip and astype(uint8)."""
    image = chw.astype(np.float32)
    mean = np.array([-0.5 / 0.5] * 3, dtype=image.dtype)
    std = np.array([1 / 0.5] * 3, dtype=image.dtype)
    image = ((image.T - mean) / std).T
    image = (image.astype(np.float64) * (1 / (1 / 255))).astype(np.float32)
    image = image.clip(0, 255).astype(np.uint8)
    return image.transpose(1, 2, 0)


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
