"""Hypothesis files: :class:`HypothesisSet`, :func:`save_hypotheses`, :func:`load_hypotheses`.

An ``.npz`` file carries the hypotheses with their grid (and optionally the
depth view they were conditioned on); an ``.npy`` file holds only the array.
Every problem with a file is a one-line :class:`core.errors.HypothesisError`
(or :class:`core.errors.GridError`) naming the file.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from core.errors import GridError, HypothesisError
from core.grid import Grid
from core.io import atomic_save_npz
from core.view import DepthView

_PICKLED = "Object arrays cannot be loaded"  # numpy: an object array, allow_pickle=False
_NUMERIC = "a numeric (not object) array"
_ZIP_MAGIC = b"PK"  # .npz: a zip archive (local file header or an empty archive)
_NPY_MAGIC = b"\x93NUMPY"


@dataclass
class HypothesisSet:
    """Hypotheses loaded from a file, with the grid they live on.

    Attributes:
        hypotheses: (N, R, R, R) float32 in [0, 1].
        grid: Their grid (object frame of the mesh file).
        view_occupied, view_free: (R, R, R) bool masks if the file has them, else None.
        path: The file they came from.
    """

    hypotheses: NDArray[np.float32]
    grid: Grid
    view_occupied: NDArray[np.bool_] | None = None
    view_free: NDArray[np.bool_] | None = None
    path: Path | None = None

    @property
    def n(self) -> int:
        return int(self.hypotheses.shape[0])

    @property
    def view_unknown(self) -> NDArray[np.bool_] | None:
        """Voxels the file's view says nothing about, or ``None`` without view masks."""
        if self.view_occupied is None or self.view_free is None:
            return None
        return ~(self.view_occupied | self.view_free)


def save_hypotheses(
    path: str | os.PathLike[str],
    hypotheses: NDArray[Any],
    grid: Grid,
    view: DepthView | None = None,
) -> Path:
    """Write hypotheses (N, R, R, R) in [0, 1] to an ``.npz`` atomically; returns the path.

    Keys: ``hypotheses`` (float32), ``origin`` (3,: centre of voxel (0,0,0), metres),
    ``pitch`` (metres), and with a view also ``view_occupied`` / ``view_free`` (bool)
    and ``camera`` (JSON text).
    """
    h = _validate(np.asarray(hypotheses), "hypotheses", grid)
    arrays: dict[str, Any] = {
        "hypotheses": h.astype(np.float32),
        "origin": np.asarray(grid.origin, dtype=np.float64),
        "pitch": np.float64(grid.pitch),
    }
    if view is not None:
        grid.check_array(view.view_occupied, "view_occupied")
        arrays["view_occupied"] = np.asarray(view.view_occupied, dtype=bool)
        arrays["view_free"] = np.asarray(view.view_free, dtype=bool)
        arrays["camera"] = np.array(json.dumps(view.camera.to_dict()))
    p = writable_hypothesis_file(path)
    atomic_save_npz(p, **arrays)
    return p


def writable_hypothesis_file(path: str | os.PathLike[str]) -> Path:
    """The file :func:`save_hypotheses` writes for ``path`` (``.npz`` appended when it has
    another suffix), with its folder made; else a one-line :class:`HypothesisError` (a
    folder of that name, or a file where a folder should be), before anything is computed."""
    text = os.fspath(path)
    if not str(text).strip():
        raise HypothesisError("an empty path: expected a hypothesis file (.npz) to write")
    p = Path(path)
    # ".", "/", "..", "name/", a folder: no file name to write
    if not p.name or p.name == ".." or str(text).endswith(("/", os.sep)) or p.is_dir():
        raise HypothesisError(f"{text}: is a folder, expected a hypothesis file (.npz) to write")
    if p.suffix != ".npz":
        p = p.with_name(p.name + ".npz")
    if p.is_dir():
        raise HypothesisError(f"{p}: is a folder, expected a hypothesis file (.npz) to write")
    above = next((a for a in p.parents if a.exists()), None)
    if above is not None and not above.is_dir():
        raise HypothesisError(f"{p}: cannot be written, {above} is a file, not a folder")
    if p.is_file() and not _is_hypothesis_file(p):  # a hypothesis file is replaced, else kept
        raise HypothesisError(
            f"{p}: holds a file that is not a hypothesis file; not overwriting it: "
            "remove it or choose another --out"
        )
    try:
        p.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise HypothesisError(
            f"{p}: cannot write a hypothesis file there ({exc.strerror or exc})"
        ) from None
    return p


def _is_hypothesis_file(path: Path) -> bool:
    """Whether ``path`` is an ``.npz`` with the members :func:`save_hypotheses` writes
    (hypotheses, origin, pitch); its values are not checked."""
    try:
        with np.load(path, allow_pickle=False) as data:
            return {"hypotheses", "origin", "pitch"} <= set(data.files)
    except (OSError, ValueError, TypeError, EOFError):  # not an archive, an .npy
        return False


def load_hypotheses(path: str | os.PathLike[str], grid: Grid | None = None) -> HypothesisSet:
    """Read and validate a hypothesis file.

    ``.npz`` files carry their grid (``origin``, ``pitch``); if ``grid`` is given it
    must match (within 1e-6 of the pitch). ``.npy`` files hold only the array
    (N, R, R, R), so ``grid`` is required for them.

    Raises:
        HypothesisError: missing/unreadable file, missing keys, an array stored as
            pickled Python objects, wrong shape or dtype, values outside [0, 1]
            or NaN (the message names the file).
        GridError: the file's grid differs from ``grid``, or ``.npy`` without a grid.
    """
    p = Path(path)
    if not p.is_file():
        raise HypothesisError(f"{p}: no such hypothesis file")
    with p.open("rb") as fh:
        magic = fh.read(6)
    if not (magic.startswith(_ZIP_MAGIC) or magic.startswith(_NPY_MAGIC)):
        # numpy would call any other file "pickled (object) data"
        raise HypothesisError(
            f"{p}: not an .npz or .npy file (no zip or NPY header), expected {_NUMERIC}"
            " of hypotheses (N, R, R, R)"
        )
    try:
        data = np.load(p, allow_pickle=False)
    except Exception as exc:
        if _PICKLED in str(exc):
            raise HypothesisError(
                f"{p}: holds pickled Python objects, expected {_NUMERIC} of hypotheses (N, R, R, R)"
            ) from None
        raise HypothesisError(
            f"{p}: unreadable as .npz/.npy ({type(exc).__name__}: {exc})"
        ) from exc
    occ = free = None
    if isinstance(data, np.ndarray):
        if grid is None:
            raise GridError(
                f"{p}: a .npy file holds no grid; save the hypotheses as an .npz with their "
                "grid (hypotheses, origin, pitch: core.hypotheses.save_hypotheses), or pass "
                "grid= when loading it from Python"
            )
        h = data
        file_grid = grid
    else:
        with data:
            missing = [k for k in ("hypotheses", "origin", "pitch") if k not in data.files]
            if missing:
                raise HypothesisError(
                    f"{p}: missing key(s) {', '.join(missing)} (has {', '.join(data.files)})"
                )
            h = _member(data, "hypotheses", p, "(N, R, R, R) in [0, 1]")
            origin = _numbers(data, "origin", p, "(3,) metres").reshape(-1)
            pitch = _numbers(data, "pitch", p, "() metres").reshape(-1)
            if origin.shape != (3,) or pitch.shape != (1,):
                raise HypothesisError(
                    f"{p}: origin must have 3 values and pitch 1, got {origin.shape}, {pitch.shape}"
                )
            if h.ndim != 4:
                raise HypothesisError(f"{p}: hypotheses must be (N, R, R, R), got shape {h.shape}")
            try:
                file_grid = Grid(
                    tuple(h.shape[1:]),
                    (float(origin[0]), float(origin[1]), float(origin[2])),
                    float(pitch[0]),
                )
            except GridError as exc:
                raise GridError(f"{p}: {exc}") from exc
            if "view_occupied" in data.files:
                occ = _numbers(data, "view_occupied", p, "(R, R, R) bool").astype(bool)
            if "view_free" in data.files:
                free = _numbers(data, "view_free", p, "(R, R, R) bool").astype(bool)
        if grid is not None and not file_grid.is_close(grid):
            raise GridError(
                f"{p}: hypotheses live on grid shape {file_grid.shape} origin "
                f"{np.round(file_grid.origin, 6).tolist()} pitch {file_grid.pitch:.6g}, expected shape "
                f"{grid.shape} origin {np.round(grid.origin, 6).tolist()} pitch {grid.pitch:.6g}"
            )
    h = _validate(h, str(p), file_grid)
    for name, mask in (("view_occupied", occ), ("view_free", free)):
        if mask is not None and mask.shape != file_grid.shape:
            raise HypothesisError(f"{p}: {name} has shape {mask.shape}, expected {file_grid.shape}")
    return HypothesisSet(h.astype(np.float32, copy=False), file_grid, occ, free, p)


def _numbers(data: Any, key: str, path: Path, shape: str) -> NDArray[np.float64]:
    """Member ``key`` of an open ``.npz`` as float64, else a one-line HypothesisError naming
    the file, the key and what it holds (text, say, where numbers were expected)."""
    a = _member(data, key, path, shape)
    if a.dtype.kind not in "biuf":  # bool, integers, floats: not text, complex or dates
        raise HypothesisError(f"{path}: {key} holds {a.dtype} values, expected numbers {shape}")
    return a.astype(np.float64)


def _member(data: Any, key: str, path: Path, shape: str) -> NDArray[Any]:
    """Array ``key`` of an open ``.npz``; an object (pickled) array is a HypothesisError."""
    try:
        return np.asarray(data[key])
    except ValueError as exc:
        if _PICKLED not in str(exc):
            raise
        raise HypothesisError(
            f"{path}: {key!r} holds pickled Python objects, expected {_NUMERIC} {shape}"
        ) from None


def _validate(h: NDArray[Any], label: str, grid: Grid) -> NDArray[np.float32]:
    if h.ndim != 4 or h.shape[0] < 1:
        raise HypothesisError(
            f"{label}: hypotheses must be (N, R, R, R) with N >= 1, got shape {h.shape}"
        )
    if tuple(h.shape[1:]) != grid.shape:
        raise GridError(
            f"{label}: hypotheses have voxel shape {tuple(h.shape[1:])}, expected the grid's {grid.shape}"
        )
    if not (
        np.issubdtype(h.dtype, np.floating) or h.dtype == bool or np.issubdtype(h.dtype, np.integer)
    ):
        raise HypothesisError(f"{label}: hypotheses must be floats in [0, 1], got dtype {h.dtype}")
    h = h.astype(np.float32, copy=False)
    if np.isnan(h).any():
        raise HypothesisError(f"{label}: hypotheses contain NaN")
    lo, hi = float(h.min()), float(h.max())
    if lo < 0.0 or hi > 1.0:
        raise HypothesisError(
            f"{label}: hypothesis values must lie in [0, 1], got range [{lo:.3g}, {hi:.3g}]"
        )
    return h
