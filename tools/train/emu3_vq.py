"""A miniature Emu3 VisionTokenizer (Emu3VisionVQModel) in PyTorch: encoder, quant_conv, codebook,
post_quant_conv, decoder — the module structure and state_dict names of baaivision/Emu3
emu3/tokenizer/modeling_emu3visionvq.py, at reduced width and codebook size.

Written from the description of Emu3's encoder and decoder (docs/vision.md); svla's PyTorch peer
(tests/peers/vq_torch_model.py) uses these modules. The decoder follows Emu3's
(temporal res stack, temporal upsampling, SpatialNorm conditioned on the quantised latent, 2-D up path
with num_res_blocks + 1 blocks per level); the tokenizer is trained through it, and it measures the
reconstruction (PSNR).

The temporal BatchNorm3d layers are kept in eval mode (running mean 0, variance 1: a per-channel affine map)
during training too, so training and inference compute the same function and svla's encoder (which reads
the running statistics) sees exactly what was trained.
"""
import math

import torch
from torch import nn
from torch.nn import functional as F


def swish(x):
    return x * torch.sigmoid(x)


def group_norm(c):
    return nn.GroupNorm(num_groups=32, num_channels=c, eps=1e-6, affine=True)


class SpatialNorm(nn.Module):
    """Emu3VisionVQSpatialNorm: GroupNorm(x) · conv_y(zq↑) + conv_b(zq↑), zq nearest-resized to x."""

    def __init__(self, c, zq_ch):
        super().__init__()
        self.norm_layer = group_norm(c)
        self.conv_y = nn.Conv2d(zq_ch, c, 1, 1, 0)
        self.conv_b = nn.Conv2d(zq_ch, c, 1, 1, 0)

    def forward(self, x, zq):
        zq = F.interpolate(zq, size=x.shape[-2:], mode="nearest")
        return self.norm_layer(x) * self.conv_y(zq) + self.conv_b(zq)


class ResBlock(nn.Module):
    def __init__(self, c_in, c_out, zq_ch=None):
        super().__init__()
        self.norm1 = group_norm(c_in) if zq_ch is None else SpatialNorm(c_in, zq_ch)
        self.conv1 = nn.Conv2d(c_in, c_out, 3, 1, 1)
        self.norm2 = group_norm(c_out) if zq_ch is None else SpatialNorm(c_out, zq_ch)
        self.conv2 = nn.Conv2d(c_out, c_out, 3, 1, 1)
        self.changes = c_in != c_out
        self.spatial = zq_ch is not None
        if self.changes:
            self.nin_shortcut = nn.Conv2d(c_in, c_out, 1, 1, 0)

    def _norm(self, norm, x, zq):
        return norm(x, zq) if self.spatial else norm(x)

    def forward(self, x, zq=None):
        h = self.conv1(swish(self._norm(self.norm1, x, zq)))
        h = self.conv2(swish(self._norm(self.norm2, h, zq)))
        return (self.nin_shortcut(x) if self.changes else x) + h


class AttnBlock(nn.Module):
    def __init__(self, c, zq_ch=None):
        super().__init__()
        self.norm = group_norm(c) if zq_ch is None else SpatialNorm(c, zq_ch)
        self.spatial = zq_ch is not None
        self.q = nn.Conv2d(c, c, 1)
        self.k = nn.Conv2d(c, c, 1)
        self.v = nn.Conv2d(c, c, 1)
        self.proj_out = nn.Conv2d(c, c, 1)

    def forward(self, x, zq=None):
        n = self.norm(x, zq) if self.spatial else self.norm(x)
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


class Upsample(nn.Module):
    def __init__(self, c):
        super().__init__()
        self.conv = nn.Conv2d(c, c, 3, 1, 1)

    def forward(self, x):
        return self.conv(F.interpolate(x, scale_factor=2.0, mode="nearest"))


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


class TemporalUpsample(nn.Module):
    """Nearest ×2 in time, then a causal 3×3×3 convolution."""

    def __init__(self, c):
        super().__init__()
        self.conv = CausalConv3d(c, c, (3, 3, 3))

    def forward(self, x):
        b, c, t, h, w = x.shape
        x = x.permute(0, 1, 3, 4, 2).reshape(b, -1, t)
        x = F.interpolate(x, scale_factor=2)
        x = x.reshape(b, c, h, w, -1).permute(0, 1, 4, 2, 3).contiguous()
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

    def forward(self, x):  # [B, T, 3, H, W] of T identical frames -> [B, T', z, h, w]
        b, t = x.shape[:2]
        # The 2-D layers see each frame alone: for T copies of one image, run the first and repeat it.
        h = self.spatial(x[:, 0]).unsqueeze(1).repeat(1, t, 1, 1, 1)
        h = h.permute(0, 2, 1, 3, 4)
        for conv in self.time_conv:
            h = swish(conv(h))
        h = self.time_res_stack(h)
        return h.permute(0, 2, 1, 3, 4)


class Decoder(nn.Module):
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
        self.up = nn.ModuleList()
        for l in reversed(range(self.levels)):
            u = nn.Module()
            u.block, u.attn = nn.ModuleList(), nn.ModuleList()
            block_out = ch * mult[l]
            for _ in range(self.blocks + 1):
                u.block.append(ResBlock(block_in, block_out, zq_ch))
                block_in = block_out
                if l in cfg["attn_resolutions"]:
                    u.attn.append(AttnBlock(block_in, zq_ch))
            if l != 0:
                u.upsample = Upsample(block_in)
            self.up.insert(0, u)
        self.norm_out = SpatialNorm(block_in, zq_ch)
        self.conv_out = nn.Conv2d(block_in, cfg.get("out_channels", 3), 3, 1, 1)

    def forward(self, z, zq, first_frame_only=True):
        """z, zq: [B, T', C, h, w] -> [B, T, 3, H, W] (or frame 0 only: [B, 1, 3, H, W])."""
        z_zq = torch.cat((z, zq), dim=0).permute(0, 2, 1, 3, 4)
        z_zq = self.time_res_stack(z_zq)
        for conv in self.time_conv:
            z_zq = swish(conv(z_zq))
        z_zq = z_zq.permute(0, 2, 1, 3, 4)
        h, zq = torch.chunk(z_zq, 2, dim=0)
        if first_frame_only:  # a single image's decode returns frame 0; the 2-D layers are per frame
            h, zq = h[:, :1], zq[:, :1]
        b, t = h.shape[:2]
        h, zq = h.reshape(-1, *h.shape[2:]), zq.reshape(-1, *zq.shape[2:])
        h = self.conv_in(h)
        h = self.mid.block_2(self.mid.attn_1(self.mid.block_1(h, zq), zq), zq)
        for l in reversed(range(self.levels)):
            for i in range(self.blocks + 1):
                h = self.up[l].block[i](h, zq)
                if len(self.up[l].attn) > 0:
                    h = self.up[l].attn[i](h, zq)
            if l != 0:
                h = self.up[l].upsample(h)
        h = self.conv_out(swish(self.norm_out(h, zq)))
        return h.reshape(b, t, *h.shape[1:])


class Quantizer(nn.Module):
    def __init__(self, cfg):
        super().__init__()
        self.embedding = nn.Embedding(cfg["codebook_size"], cfg["embed_dim"])

    def codes(self, x):  # [B, T, C, h, w] -> [B, T, h, w]: nearest code in squared L2, as Emu3
        b, t, c, h, w = x.shape
        flat = x.permute(0, 1, 3, 4, 2).reshape(-1, c)
        e = self.embedding.weight
        d = torch.sum(flat ** 2, dim=1, keepdim=True) + torch.sum(e ** 2, dim=1) - 2 * torch.einsum("bd,dn->bn", flat, e.t())
        return torch.argmin(d, dim=1).view(b, t, h, w)

    def lookup(self, codes):  # [B, T, h, w] -> [B, T, C, h, w]
        return self.embedding(codes).permute(0, 1, 4, 2, 3)


class Emu3VisionVQ(nn.Module):
    def __init__(self, cfg):
        super().__init__()
        self.cfg = cfg
        self.encoder = Encoder(cfg)
        self.decoder = Decoder(cfg)
        self.quant_conv = CausalConv3d(cfg["z_channels"], cfg["embed_dim"])
        self.post_quant_conv = CausalConv3d(cfg["embed_dim"], cfg["z_channels"])
        self.quantize = Quantizer(cfg)

    def train(self, mode=True):
        super().train(mode)
        for m in self.modules():  # see the module docstring: BatchNorm3d stays an affine map
            if isinstance(m, nn.BatchNorm3d):
                m.eval()
        return self

    def latent(self, x):
        """x: [B, 3, H, W] in [-1, 1] (repeated to T frames as Emu3 does) -> [B, T', embed, h, w]."""
        x = x.unsqueeze(1).repeat(1, self.cfg["temporal_downsample_factor"], 1, 1, 1)
        h = self.encoder(x).permute(0, 2, 1, 3, 4)
        return self.quant_conv(h).permute(0, 2, 1, 3, 4)

    def encode(self, x):
        """Emu3VisionVQModel.encode of images: [B, 3, H, W] -> codes [B, h, w]."""
        return self.quantize.codes(self.latent(x))[:, 0]

    def decode_latent(self, quant):
        """quant: [B, T', embed, h, w] (codebook vectors) -> frame 0 [B, 3, H, W]."""
        z = self.post_quant_conv(quant.permute(0, 2, 1, 3, 4)).permute(0, 2, 1, 3, 4)
        return self.decoder(z, quant)[:, 0]

    def decode(self, codes):
        """Emu3VisionVQModel.decode of image codes [B, h, w] -> [B, 3, H, W] in about [-1, 1]."""
        return self.decode_latent(self.quantize.lookup(codes.unsqueeze(1)))


def hf_config(cfg):
    """config.json as BAAI/Emu3-VisionTokenizer writes it (its fields; the values of the miniature)."""
    out = {"architectures": ["Emu3VisionVQModel"], "model_type": "Emu3VisionVQ"}
    out.update(cfg)
    out.update({"double_z": False, "dropout": 0.0})
    return out
