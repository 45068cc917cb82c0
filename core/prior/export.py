"""Export a training checkpoint to the shipped model: ONNX graph + metadata JSON (torch).

The graph takes the view (1, 2, R, R, R) and one float32 mask input per
dropout site (B, width), named as :func:`core.prior.settings.mask_shapes`, and
returns logits (B, R, R, R); B is dynamic. The metadata records the
architecture, the training commit, the split seed and its holdout models, the
data hash, steps, training minutes, the loss history and the ONNX file's sha256
(the learned prior's cache key).
"""

from __future__ import annotations

import hashlib
import tempfile
import warnings
from pathlib import Path

import torch

from core.errors import ConfigError
from core.io import atomic_write_bytes, atomic_write_json
from core.prior.network import CompletionNet, parameter_count
from core.prior.settings import NetConfig, SamplingConfig, mask_shapes
from core.prior.train import load_checkpoint

MODEL_NAME = "completion.onnx"
META_NAME = "completion.json"
META_VERSION = 1


def default_model_folder() -> Path:
    """``assets/prior`` of this checkout or installation."""
    return Path(__file__).resolve().parents[2] / "assets" / "prior"


def onnx_bytes(net: CompletionNet) -> bytes:
    """The network as an ONNX model (legacy TorchScript exporter, opset 17)."""
    cfg = net.cfg
    r = cfg.resolution
    names = [n for n, _ in mask_shapes(cfg)]
    view = torch.zeros(1, 2, r, r, r)
    masks = tuple(torch.ones(2, w) for _, w in mask_shapes(cfg))
    net.eval()
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / MODEL_NAME
        with warnings.catch_warnings():  # the legacy exporter's deprecation notices
            warnings.simplefilter("ignore", DeprecationWarning)
            torch.onnx.export(
                net,
                (view, *masks),
                str(path),
                dynamo=False,
                opset_version=17,
                input_names=["view", *names],
                output_names=["logits"],
                dynamic_axes={**{n: {0: "draws"} for n in names}, "logits": {0: "draws"}},
            )
        return path.read_bytes()


def export_checkpoint(
    folder: str | Path, to: str | Path, sampling: SamplingConfig | None = None
) -> Path:
    """Write ``to/completion.onnx`` and ``to/completion.json`` from ``folder``'s checkpoint;
    the masks' ``p`` are ``sampling``'s rates (default: the training rates, ``p_train``)."""
    sampling = sampling or SamplingConfig()
    ckpt = load_checkpoint(Path(folder))
    if ckpt is None:
        raise ConfigError(f"{folder}: no training checkpoint to export")
    cfg = NetConfig(**ckpt["net"])
    net = CompletionNet(cfg)
    net.load_state_dict(ckpt["model"])
    data = onnx_bytes(net)
    to = Path(to)
    atomic_write_bytes(to / MODEL_NAME, data)
    meta = dict(ckpt["meta"])
    history = meta.pop("history", [])
    atomic_write_json(
        to / META_NAME,
        {
            "meta_version": META_VERSION,
            "model": MODEL_NAME,
            "sha256": hashlib.sha256(data).hexdigest(),
            "net": cfg.to_dict(),
            "masks": [
                {
                    "name": n,
                    "width": w,
                    "p": sampling.drop_probability(n, cfg),
                    "p_train": cfg.drop_probability(n),
                }
                for n, w in mask_shapes(cfg)
            ],
            "parameters": parameter_count(net),
            "steps": int(ckpt["step"]),
            "training_minutes": round(float(ckpt["seconds"]) / 60, 1),
            "train": ckpt["train"],
            **meta,
            "losses": history,
        },
    )
    return to / MODEL_NAME
