"""The learned prior at run time: the shipped MC-dropout network through onnxruntime.

:func:`load_learned` reads ``assets/prior/completion.onnx`` and its metadata
(``completion.json``); :meth:`LearnedPrior.sample` gives N hypotheses of one
depth view: the view is encoded once, N dropout-mask draws (from
``numpy.random.default_rng(seed)``, in the metadata's mask order, each
``(N, width)`` Bernoulli(1 - p) scaled by 1 / (1 - p)) are decoded in chunks,
the logits become probabilities, and the view is imposed as the generator does
(exactly 1 on ``view_occupied``, 0 on ``view_free``). The same seed gives the
same hypotheses; the chunk size never changes them.

Needs the ``learned`` extra (onnxruntime); torch is never imported.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass, field
from importlib.resources import files
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from core.errors import ConfigError, HypothesisError
from core.grid import Grid
from core.view import DepthView

LEARNED_EXTRA = "pip install 'tactile-glances[learned]'"
MODEL_NAME = "completion.onnx"
META_NAME = "completion.json"
META_VERSION = 1
CHUNK = 25


def default_model_path() -> Path:
    """The shipped model (``assets/prior/completion.onnx``)."""
    return Path(str(files("assets").joinpath("prior", MODEL_NAME)))


@dataclass
class LearnedPrior:
    """A loaded network: its onnxruntime session and metadata.

    Attributes:
        path: The ONNX file.
        meta: Its metadata (``completion.json``).
        sha256: The ONNX file's sha256 (part of every prepared-input cache key).
        resolution: R of the grids it completes.
    """

    path: Path
    meta: dict
    sha256: str
    resolution: int
    session: Any = field(repr=False)

    def masks(self, n: int, seed: int | np.random.Generator) -> list[NDArray[np.float32]]:
        """The N draws' dropout masks, in the metadata's order (scaled by 1 / keep)."""
        rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
        out = []
        for m in self.meta["masks"]:
            p = float(m["p"])
            keep = rng.random((n, int(m["width"]))) >= p
            out.append((keep / (1.0 - p)).astype(np.float32))
        return out

    def logits(self, view_input: NDArray[np.float32], masks: list[NDArray[np.float32]],
               chunk: int = CHUNK) -> NDArray[np.float32]:  # fmt: skip
        """Logits (N, R, R, R) of one view input (1, 2, R, R, R) under the given masks."""
        names = [m["name"] for m in self.meta["masks"]]
        n = masks[0].shape[0]
        out = np.empty((n, *view_input.shape[2:]), dtype=np.float32)
        for s in range(0, n, chunk):
            feed = {
                "view": view_input,
                **{k: v[s : s + chunk] for k, v in zip(names, masks, strict=True)},
            }
            out[s : s + chunk] = self.session.run(["logits"], feed)[0]
        return out

    def sample(
        self, view: DepthView, grid: Grid, n: int = 100, seed: int | np.random.Generator = 0
    ) -> NDArray[np.float32]:
        """N hypotheses (N, R, R, R) float32 in [0, 1] of one depth view.

        Raises:
            HypothesisError: ``n < 1``, the view saw nothing, or the grid's R is not the model's.
        """
        if int(n) < 1:
            raise HypothesisError(f"number of hypotheses must be at least 1, got {n}")
        grid.check_array(view.view_occupied, "view_occupied")
        grid.check_array(view.view_free, "view_free")
        if grid.shape != (self.resolution,) * 3:
            raise HypothesisError(
                f"{self.path}: the learned prior completes {self.resolution}^3 grids, "
                f"this run's grid is {grid.shape}; use --resolution {self.resolution} or --prior generator"
            )
        if not view.view_occupied.any():
            raise HypothesisError("the depth view saw nothing of the object inside the grid")
        x = np.stack([view.view_occupied, view.view_free])[None].astype(np.float32)
        z = self.logits(x, self.masks(int(n), seed))
        hyps = (0.5 * (1.0 + np.tanh(0.5 * z))).astype(np.float32)
        hyps[:, view.view_occupied] = 1.0
        hyps[:, view.view_free] = 0.0
        return hyps


def resample(hypotheses: NDArray[np.float32], source: Grid, target: Grid) -> NDArray[np.float32]:
    """Hypotheses (N, R_s, R_s, R_s) on grid ``source`` resampled onto grid ``target``
    (N, R_t, R_t, R_t) by trilinear interpolation at ``target``'s voxel centres (both grids
    in the same object frame; centres beyond ``source``'s outer centres take the nearest).

    Vectorised over hypotheses and voxels: eight gathers, one per cell corner.
    """
    h = np.asarray(hypotheses, dtype=np.float32)
    n = h.shape[0]
    flat = h.reshape(n, -1)
    centres = target.indices_to_points(np.indices(target.shape).reshape(3, -1).T)
    u = (centres - source.origin_array) / source.pitch  # continuous source indices (V, 3)
    hi = np.asarray(source.shape) - 1
    u = np.clip(u, 0.0, hi)
    lo = np.minimum(np.floor(u).astype(np.int64), np.maximum(hi - 1, 0))
    frac = (u - lo).astype(np.float32)
    out = np.zeros((n, u.shape[0]), dtype=np.float32)
    for corner in np.ndindex(2, 2, 2):
        c = np.asarray(corner)
        idx = np.minimum(lo + c, hi)
        w = np.prod(np.where(c == 1, frac, 1.0 - frac), axis=1)
        out += w[None, :] * flat[:, np.ravel_multi_index(tuple(idx.T), source.shape)]
    return np.clip(out, 0.0, 1.0).reshape(n, *target.shape)


def shipped_model_sha256() -> str | None:
    """The shipped model's sha256 as its metadata records it (``None`` when none is shipped
    or the metadata cannot be read): what tells results of two trained models apart."""
    try:
        meta = json.loads(default_model_path().with_name(META_NAME).read_text(encoding="utf-8"))
        return str(meta["sha256"])
    except (OSError, ValueError, KeyError, TypeError):
        return None


def load_learned(path: str | Path | None = None) -> LearnedPrior:
    """Load the network (default: the shipped one) with its metadata beside it.

    Raises:
        ConfigError: onnxruntime is missing (names the extra); the model or its
            metadata is missing, corrupt, or does not match (one line naming the file).
    """
    try:
        import onnxruntime as ort
    except ImportError:
        raise ConfigError(f"the learned prior needs onnxruntime: {LEARNED_EXTRA}") from None
    model = default_model_path() if path is None else Path(path)
    meta_path = model.with_name(META_NAME) if model.suffix == ".onnx" else model / META_NAME
    if model.is_dir():
        model = model / MODEL_NAME
    try:
        data = model.read_bytes()
    except FileNotFoundError:
        raise ConfigError(f"{model}: no learned prior model here (train and export one: "
                          "`tactile-glances prior train`, `prior export`)") from None  # fmt: skip
    except OSError as exc:
        raise ConfigError(f"{model}: unreadable learned prior model ({exc.strerror})") from None
    try:
        meta = json.loads(meta_path.read_text(encoding="utf-8"))
        resolution = int(meta["net"]["resolution"])
        masks = [(str(m["name"]), int(m["width"]), float(m["p"])) for m in meta["masks"]]
    except FileNotFoundError:
        raise ConfigError(f"{meta_path}: the learned prior's metadata is missing") from None
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise ConfigError(f"{meta_path}: not a learned prior's metadata ({exc})") from None
    if int(meta.get("meta_version", -1)) != META_VERSION:
        raise ConfigError(
            f"{meta_path}: metadata version {meta.get('meta_version')}, expected {META_VERSION}"
        )
    digest = hashlib.sha256(data).hexdigest()
    if meta.get("sha256") != digest:
        raise ConfigError(
            f"{model}: its sha256 does not match {meta_path.name} (a corrupt or replaced model)"
        )
    options = ort.SessionOptions()
    options.log_severity_level = 3
    try:
        session = ort.InferenceSession(data, options, providers=["CPUExecutionProvider"])
    except Exception as exc:  # noqa: BLE001 - onnxruntime raises its own untyped errors
        raise ConfigError(
            f"{model}: not a loadable ONNX model ({str(exc).splitlines()[0][:120]})"
        ) from None
    inputs = {i.name: i.shape for i in session.get_inputs()}
    want = {"view", *(n for n, _, _ in masks)}
    if set(inputs) != want:
        raise ConfigError(f"{model}: inputs {sorted(inputs)}, its metadata says {sorted(want)}")
    view_shape = inputs["view"]
    if list(view_shape[2:]) != [resolution] * 3:
        raise ConfigError(
            f"{model}: its view input is {view_shape}, its metadata says R = {resolution}"
        )
    return LearnedPrior(model, meta, digest, resolution, session)
