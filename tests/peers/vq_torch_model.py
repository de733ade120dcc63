"""A PyTorch model of the Emu3 VQ tokenizer (Emu3VisionVQModel.encode and .decode), written for svla's
peer tests.

Same architecture and state_dict names as baaivision/Emu3 emu3/tokenizer/modeling_emu3visionvq.py
(docs/vision.md, docs/model-formats.md section 2), written from that description so the check does
not depend on transformers; the modules are tools/train/emu3_vq.py's. VqEncoderModel is the encoding half (encoder, quant_conv,
quantize); VqModel adds post_quant_conv and the decoder, whose decode() takes Emu3's literal path for
an image: the codes as one latent frame, the temporal stack up to 4 frames, every frame through the 2-D
decoder, frame 0 returned. emu3_postprocess is Emu3VisionVQImageProcessor.postprocess in numpy.

Also: random weights with realistic statistics, and a hand-written safetensors writer (Debian has no
safetensors package).
"""
import json
import os
import struct
import sys

import numpy as np
import torch
from torch import nn


# The modules are tools/train/emu3_vq.py's (the mini tokenizer is trained through them): one PyTorch
# model of the architecture. The peer adds what its checks need on top: distinct frames through the
# encoder, the decoder's [B*T, 3, H, W] output with every frame by default, the quantizer as a module.
sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "tools", "train"))
import emu3_vq  # noqa: E402
from emu3_vq import (AttnBlock, CausalConv3d, Downsample, ResBlock, SpatialNorm, TemporalDownsample,  # noqa: E402,F401
                     TemporalResBlock, TemporalUpsample, Upsample, group_norm, swish)


class Encoder(emu3_vq.Encoder):
    def forward(self, x, frames_identical=False):  # [B, T, 3, H, W] -> [B, T', z, h, w]
        if frames_identical:  # the 2-D layers see each frame alone: run the first, repeat its output
            return super().forward(x)
        b, t = x.shape[:2]
        h = self.spatial(x.reshape(-1, *x.shape[2:]))
        h = h.reshape(b, t, *h.shape[1:]).permute(0, 2, 1, 3, 4)
        for conv in self.time_conv:
            h = swish(conv(h))
        h = self.time_res_stack(h)
        return h.permute(0, 2, 1, 3, 4)


class Decoder(emu3_vq.Decoder):
    """Emu3's decoder: temporal stack on [z; zq], then the 2-D up path conditioned on zq."""

    def forward(self, z, zq, first_frame_only=False):  # [B, T', C, h, w] each -> [B*T, 3, H, W] (or [B, ...])
        video = super().forward(z, zq, first_frame_only)
        return video.reshape(-1, *video.shape[2:])


class Quantizer(emu3_vq.Quantizer):
    def forward(self, x):  # [B, T, C, h, w] -> [B, T, h, w]
        return self.codes(x)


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
