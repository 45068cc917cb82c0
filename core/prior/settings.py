"""The completion network's settings: architecture, dropout-mask layout, training (torch-free).

Shared by training (:mod:`core.prior.network`, torch) and inference
(:mod:`core.prior.learned`, onnxruntime), which draws the masks itself.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass


@dataclass(frozen=True)
class NetConfig:
    """Architecture (the ``[net]`` table of ``docs/prior.toml``).

    Attributes:
        resolution: R, voxels per axis (divisible by 8).
        width: Channels of the first encoder layer (doubled at each of 3 levels).
        bottleneck_channels: Channels at R/8 before the dense bottleneck.
        latent: Width of the dense bottleneck.
        p_latent: Dropout probability on the bottleneck.
        p_channel: Channel-dropout probability on decoder maps and skips.
    """

    resolution: int = 40
    width: int = 12
    bottleneck_channels: int = 32
    latent: int = 160
    p_latent: float = 0.5
    p_channel: float = 0.2

    def __post_init__(self) -> None:
        if self.resolution % 8 or self.resolution < 8:
            raise ValueError(f"resolution must be a positive multiple of 8, got {self.resolution}")
        for name in ("p_latent", "p_channel"):
            p = getattr(self, name)
            if not 0.0 <= p < 1.0:
                raise ValueError(f"{name} must be in [0, 1), got {p}")

    def to_dict(self) -> dict:
        return asdict(self)

    def drop_probability(self, mask: str) -> float:
        """The dropout probability of the mask named ``mask`` (see :func:`mask_shapes`)."""
        return self.p_latent if mask == "latent" else self.p_channel


@dataclass(frozen=True)
class SamplingConfig:
    """Dropout probabilities of the shipped model's samples (the ``[sampling]`` table).

    MC-dropout samples drawn at the training rates agree on most hidden voxels;
    sampling at higher rates spreads them without moving their mean (measured in
    ``docs/prior.md``). The export writes these as the masks' ``p`` (the training
    rates as ``p_train``); ``None`` in a field keeps its training rate.

    Attributes:
        p_latent: Dropout probability on the bottleneck when sampling.
        p_channel: Channel-dropout probability on decoder maps and skips when sampling.
    """

    p_latent: float | None = None
    p_channel: float | None = None

    def __post_init__(self) -> None:
        for name in ("p_latent", "p_channel"):
            p = getattr(self, name)
            if p is not None and not 0.0 <= float(p) < 1.0:
                raise ValueError(f"{name} must be in [0, 1), got {p}")

    def drop_probability(self, mask: str, net: NetConfig) -> float:
        """The sampling probability of mask ``mask`` (its training rate where unset)."""
        p = self.p_latent if mask == "latent" else self.p_channel
        return net.drop_probability(mask) if p is None else float(p)


def mask_shapes(cfg: NetConfig) -> list[tuple[str, int]]:
    """The (name, width) of each dropout mask input, in forward's order."""
    w = cfg.width
    return [
        ("latent", cfg.latent),
        ("dec10", 2 * w),  # decoder map at R/4 ...
        ("skip10", 2 * w),  # ... and the encoder's skip joining it
        ("dec20", w),
        ("skip20", w),
        ("dec40", 8),
    ]


@dataclass(frozen=True)
class TrainConfig:
    """The ``[train]`` table of ``docs/prior.toml``.

    Attributes:
        seed: Seeds batches, flips, masks and the initial weights.
        steps: Optimiser steps in all (across invocations).
        batch: Examples per step.
        draws: Dropout-mask draws per example (K of the best-of-K loss).
        mix: Weight of the mean over draws (1 - mix on the best draw).
        lr: Peak learning rate (Adam), cosine-decayed to lr / 20 at ``steps``.
        warmup: Linear warm-up steps.
        weight_decay: AdamW weight decay.
        threads: torch intra-op threads.
        checkpoint_minutes: Wall minutes between checkpoints.
        max_minutes: Wall minutes per invocation (then checkpoint and stop).
        eval_every: Steps between validation losses.
        val_examples: Validation examples (fixed, the first of the val set).
    """

    seed: int = 0
    steps: int = 5000
    batch: int = 16
    draws: int = 4
    mix: float = 0.25
    lr: float = 2e-3
    warmup: int = 100
    weight_decay: float = 1e-4
    threads: int = 2
    checkpoint_minutes: float = 5.0
    max_minutes: float = 170.0
    eval_every: int = 100
    val_examples: int = 96
