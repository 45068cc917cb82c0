"""The MC-dropout shape-completion network (torch; the ``train`` extra).

In the style of Lundell, Verdoja and Kyrki (2019), on the 40^3 voxel
architecture of Varley et al. (2017): a 3-D convolutional encoder of the view's
occupied and free voxels, a dense bottleneck with dropout, and a transposed-
convolution decoder with U-Net skips. Dropout is on **every** path from input to
output: element-wise on the bottleneck, channel-wise on every decoder feature
map and on every skip, so no route bypasses it and each mask draw is a
different completion (a hypothesis).

The masks are inputs of :meth:`CompletionNet.forward` (already scaled by
``1 / keep``), so inference outside torch (onnxruntime) draws them from the
run's seed and the hypotheses are reproducible. The encoder runs once per view;
the decoder runs once per mask draw (the view's features broadcast over the
masks' batch).

Shapes: input (1 or B, 2, R, R, R) float32 (channel 0 occupied, 1 free, view
frame = the run's grid); output logits (B, R, R, R). R must be divisible by 8.
"""

from __future__ import annotations

import torch
from torch import nn

from core.prior.settings import NetConfig, mask_shapes


class CompletionNet(nn.Module):
    """Encoder - dense bottleneck - decoder, dropout masks as inputs (see module doc)."""

    def __init__(self, cfg: NetConfig) -> None:
        super().__init__()
        if cfg.resolution % 8:
            raise ValueError(f"resolution must be divisible by 8, got {cfg.resolution}")
        self.cfg = cfg
        w, c = cfg.width, cfg.bottleneck_channels
        self.coarse = cfg.resolution // 8
        act = nn.LeakyReLU(0.1)
        self.enc1 = nn.Sequential(nn.Conv3d(2, w, 4, 2, 1), act)  # R/2
        self.enc2 = nn.Sequential(nn.Conv3d(w, 2 * w, 4, 2, 1), act)  # R/4
        self.enc3 = nn.Sequential(nn.Conv3d(2 * w, c, 4, 2, 1), act)  # R/8
        flat = c * self.coarse**3
        self.fc_in = nn.Sequential(nn.Linear(flat, cfg.latent), act)
        self.fc_out = nn.Sequential(nn.Linear(cfg.latent, flat), act)
        self.dec3 = nn.Sequential(nn.ConvTranspose3d(c, 2 * w, 4, 2, 1), act)  # R/4
        self.dec2 = nn.Sequential(nn.ConvTranspose3d(4 * w, w, 4, 2, 1), act)  # R/2
        self.dec1 = nn.Sequential(nn.ConvTranspose3d(2 * w, 8, 4, 2, 1), act)  # R
        self.head = nn.Conv3d(8, 1, 3, 1, 1)

    def encode(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """Bottleneck features (B, latent) and the two skips (B, 2w, R/4^3), (B, w, R/2^3)."""
        e1 = self.enc1(x)
        e2 = self.enc2(e1)
        e3 = self.enc3(e2)
        return self.fc_in(e3.flatten(1)), e2, e1

    def decode(
        self,
        z: torch.Tensor,
        e2: torch.Tensor,
        e1: torch.Tensor,
        masks: list[torch.Tensor],
    ) -> torch.Tensor:
        """Logits (B, R, R, R) for B mask draws; z, e2, e1 have batch 1 or B."""
        m_lat, m_d10, m_s10, m_d20, m_s20, m_d40 = masks
        b = m_lat.shape[0]
        h = self.fc_out(z * m_lat).view(b, -1, self.coarse, self.coarse, self.coarse)
        h = self.dec3(h) * m_d10[:, :, None, None, None]
        h = torch.cat([h, e2.expand(b, -1, -1, -1, -1) * m_s10[:, :, None, None, None]], 1)
        h = self.dec2(h) * m_d20[:, :, None, None, None]
        h = torch.cat([h, e1.expand(b, -1, -1, -1, -1) * m_s20[:, :, None, None, None]], 1)
        h = self.dec1(h) * m_d40[:, :, None, None, None]
        return self.head(h)[:, 0]

    def forward(self, x: torch.Tensor, *masks: torch.Tensor) -> torch.Tensor:
        z, e2, e1 = self.encode(x)
        return self.decode(z, e2, e1, list(masks))


def draw_masks(
    cfg: NetConfig, batch: int, generator: torch.Generator | None = None
) -> list[torch.Tensor]:
    """Dropout masks for ``batch`` draws, scaled by 1 / keep (torch; training)."""
    out = []
    for name, width in mask_shapes(cfg):
        p = cfg.drop_probability(name)
        keep = torch.rand(batch, width, generator=generator) >= p
        out.append(keep.float() / (1.0 - p))
    return out


def parameter_count(net: nn.Module) -> int:
    return sum(p.numel() for p in net.parameters())
