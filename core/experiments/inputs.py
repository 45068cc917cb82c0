"""What a run starts from: the object, its ground truth and the hypotheses, resolved once.

:class:`Resolver` turns a :class:`~core.experiments.config.RunConfig` into the
resolved config written to ``summary.json`` (absolute paths, content hashes,
the actual N and R) and into :class:`Inputs` (the grid, ground truth and
hypotheses), shared by the two loops of ``compare``.
"""

from __future__ import annotations

import hashlib
import time
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from core.choices import PriorKind, TableKnowledge
from core.errors import ConfigError
from core.experiments.config import RunConfig
from core.grid import Grid
from core.hypotheses import HypothesisSet, load_hypotheses, prepare
from core.objects import ObjectMesh, resolve_object
from core.prior.learned import load_learned, shipped_model_sha256
from core.prior.split import split_category
from core.support import below_table
from core.view import DepthView
from core.voxelize import ground_truth_voxels, volume_outside

#: fraction of the ground truth's volume outside the grid above which a run warns
OUTSIDE_WARNING = 0.01


@dataclass
class Inputs:
    """What a run starts from, shared by the two loops of ``compare``.

    Attributes:
        obj: The ground-truth object (mesh in its own frame, metres).
        grid: The run's voxel grid.
        ground_truth: (R,R,R) bool.
        hypotheses: (N,R,R,R) float32 in [0, 1].
        view: The depth view the generated hypotheses saw (``None`` for a file).
        hidden: (R,R,R) bool, voxels the view did not observe (neither seen occupied
            nor seen free), or ``None`` when unknown (a file without view masks).
        info: JSON-ready description (object, hypotheses source, seconds).
    """

    obj: ObjectMesh
    grid: Grid
    ground_truth: NDArray[np.bool_]
    hypotheses: NDArray[np.float32]
    view: DepthView | None = None
    hidden: NDArray[np.bool_] | None = None
    info: dict[str, Any] = field(default_factory=dict)


#: a hypotheses file's grid must hold at least this share of the object's volume ...
MIN_COVERED = 0.1
#: ... and its voxels must not be this many times larger than the object
MAX_PITCH_RATIO = 1.0


def check_file_grid(
    path: str | None, name: str, grid: Grid, outside: float | None, extents: Any
) -> None:
    """Refuse a hypotheses file whose grid does not fit the object: less than
    :data:`MIN_COVERED` of its volume inside, or voxels larger than the object itself
    (a grid orders of magnitude off in size); one line naming the file."""
    largest = float(np.max(np.asarray(extents, dtype=float)))
    if grid.pitch > MAX_PITCH_RATIO * largest:
        raise ConfigError(
            f"--hypotheses {path}: its voxels are {grid.pitch:g} m, larger than {name} itself "
            f"({largest:g} m); expected a grid fitted to this object (another object, other units?)"
        )
    if outside is not None and 1.0 - outside < MIN_COVERED:
        raise ConfigError(
            f"--hypotheses {path}: its grid holds {1.0 - outside:.0%} of {name}'s volume, "
            f"expected at least {MIN_COVERED:.0%} (hypotheses of another object?)"
        )


#: a hypotheses file's view must have seen the object: at least this share of its
#: seen-occupied voxels occupied in the truth (its own object: 99.4% or more) ...
MIN_SEEN_IN_TRUTH = 0.9
#: ... and at most this share of its seen-free voxels (its own object: none)
MAX_FREE_IN_TRUTH = 0.02


def check_file_view(path: str | None, name: str, hs: HypothesisSet, truth: Any) -> None:
    """Refuse a hypotheses file whose view masks do not show this object where it stands:
    too few of the voxels its view saw occupied are in the truth, or too many it saw free
    are (hypotheses of another object, or of this one in another pose); one line giving both
    shares. Over the 92 bundled objects and scans, each object's own view has 99.4-100% and
    0%; 150 random pairs of one object's view on another all fail the rule."""
    if hs.view_occupied is None or hs.view_free is None:
        return
    g = np.asarray(truth, dtype=bool)
    occ, free = np.asarray(hs.view_occupied), np.asarray(hs.view_free)
    seen = float((occ & g).sum() / max(int(occ.sum()), 1))
    wrong = float((free & g).sum() / max(int(free.sum()), 1))
    if seen < MIN_SEEN_IN_TRUTH or wrong > MAX_FREE_IN_TRUTH:
        raise ConfigError(
            f"--hypotheses {path}: its view does not show {name} where it stands ({seen:.0%} "
            f"of the voxels it saw occupied are in {name}, expected at least "
            f"{MIN_SEEN_IN_TRUTH:.0%}; {wrong:.1%} of those it saw free, expected at most "
            f"{MAX_FREE_IN_TRUTH:.0%}): hypotheses of another object, or another pose?"
        )


def file_sha256(path: Path) -> str:
    """sha256 hex digest of a file's bytes."""
    h = hashlib.sha256()
    with path.open("rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


class Resolver:
    """Resolves a config's object and hypotheses file (kept for the run itself)."""

    def __init__(self, config: RunConfig) -> None:
        self.config = config.validate()
        self.obj = resolve_object(object=config.object, mesh=config.mesh)
        self.hypothesis_set: HypothesisSet | None = None
        self.hypotheses_sha256: str | None = None
        if config.hypotheses is not None:
            path = Path(config.hypotheses)
            if not path.is_file():
                # `hypotheses --out NAME` writes NAME.npz when NAME has another suffix
                written = path.with_name(path.name + ".npz")
                hint = f"; did you mean {written}?" if written.is_file() else ""
                raise ConfigError(f"--hypotheses {path}: no such file (expected an .npz){hint}")
            self.hypothesis_set = load_hypotheses(path)
            self.hypotheses_sha256 = file_sha256(path)

    def resolved(self) -> dict[str, Any]:
        """Every option, resolved: absolute paths, content hashes, the actual N and R."""
        c = self.config
        d = c.to_dict()
        d["object"] = self.obj.name
        if c.mesh is not None:
            d["mesh"] = str(Path(c.mesh).resolve())
        d["object_sha256"] = self.obj.sha256
        d["hypotheses_seed"] = c.effective_hypotheses_seed
        d["step_size"] = float(c.step_size)
        d["tip_radius"] = float(c.physical.tip_radius)
        if self.hypothesis_set is not None:
            h = np.asarray(self.hypothesis_set.hypotheses)
            d["hypotheses"] = str(Path(str(c.hypotheses)).resolve())
            d["hypotheses_sha256"] = self.hypotheses_sha256
            d["n"] = int(h.shape[0])
            d["resolution"] = int(h.shape[1])
            d["hypotheses_seed"] = None
        else:
            d["hypotheses_sha256"] = None
        if c.prior == PriorKind.LEARNED and self.hypothesis_set is None:
            d["prior_model_sha256"] = shipped_model_sha256()
        return d

    def inputs(self) -> Inputs:
        """Ground truth and hypotheses on the run's grid (generator results are cached)."""
        c = self.config
        t0 = time.perf_counter()
        extra: dict[str, Any] = {}
        prepare_info: dict[str, Any] = {}
        view: DepthView | None = None
        hidden: NDArray[np.bool_] | None = None
        if self.hypothesis_set is None:
            model = load_learned() if c.prior == PriorKind.LEARNED else None
            prep = prepare(
                self.obj,
                resolution=int(c.resolution),
                n=int(c.n),
                seed=c.effective_hypotheses_seed,
                model=model,
            )
            grid, gt, hyps, view = prep.grid, prep.ground_truth, prep.hypotheses, prep.view
            hidden = view.view_unknown
            outside = prep.volume_outside
            source = "generated"
            extra = {
                "cache_key": prep.key,
                "prior": str(c.prior),
                "model_sha256": None if model is None else model.sha256,
            }
            prepare_info = {
                "prepare_cache_hit": bool(prep.cache_hit),
                "prepare_stages_s": dict(prep.timings),
            }
        else:
            hs = self.hypothesis_set
            grid = hs.grid
            hyps = np.asarray(hs.hypotheses, dtype=np.float32)
            outside = volume_outside(self.obj.mesh, grid)
            check_file_grid(c.hypotheses, self.obj.name, grid, outside, self.obj.mesh.extents)
            gt = ground_truth_voxels(self.obj.mesh, grid)
            check_file_view(c.hypotheses, self.obj.name, hs, gt)
            hidden = hs.view_unknown
            source = "file"
        below = None
        if c.table == TableKnowledge.KNOWN:
            # nothing of the object lies under the table top: no hypothesis fills it, and it
            # is not hidden (core.support)
            below = below_table(grid, self.obj.rest_pose)
            if below.any():
                hyps = hyps.copy()
                hyps[:, below] = 0.0
                if hidden is not None:
                    hidden = hidden & ~below
        seconds = time.perf_counter() - t0
        if outside is not None and outside > OUTSIDE_WARNING:
            warnings.warn(
                f"{self.obj.name}: {outside:.1%} of the object's volume lies outside the grid "
                "(the grid is fitted to what the camera saw)",
                stacklevel=2,
            )
        info = {
            "object": {
                "name": self.obj.name,
                "category": self.obj.category,
                "source": self.obj.source,
                "sha256": self.obj.sha256,
                "extents_m": np.asarray(self.obj.mesh.extents, dtype=float).tolist(),
                "ground_truth_voxels": int(np.count_nonzero(gt)),
                "volume_outside_grid": outside,
                "split_category": split_category(self.obj.name),
            },
            "hypotheses": {
                "source": source,
                "path": c.hypotheses,
                "n": int(hyps.shape[0]),
                "seed": None if source == "file" else c.effective_hypotheses_seed,
                **extra,
            },
            "prepare_s": seconds,
            "prepare_info": prepare_info,
            "table": {
                "known": below is not None,
                "voxels_below": None if below is None else int(np.count_nonzero(below)),
            },
        }
        return Inputs(self.obj, grid, np.asarray(gt, dtype=bool), hyps, view, hidden, info)
