"""What every target strategy shares: the selection, the base class, the registry
and the candidate targets (see :mod:`core.strategies` for the strategies).

Candidates are the surface voxels of the projected shape ``P`` (if ``P`` is
empty: the surface of ``c >= max(c) / 2``) not yet in the partial truth
(re-touching an observed voxel tells nothing new; if every surface voxel is
observed, all are candidates), minus ``exclude`` (flat indices of targets
already found unreachable this touch). Ties break by a stated rule
(:func:`best_candidate`): the larger weighted variance, then the larger
binned entropy, and only then the lowest flat index.
"""

from __future__ import annotations

import abc
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, ClassVar, TypeVar

import numpy as np
from numpy.typing import ArrayLike, NDArray

from core.belief import Belief
from core.errors import ConfigError, NoCandidateError
from core.geometry import approach_vectors, start_voxel, surface_voxels
from core.truth import PartialTruth

#: A probe's cheap pre-check: ``feasible(targets (M, 3), approaches (M, 3)) -> (M,) bool``.
Feasible = Callable[[NDArray[np.int64], NDArray[np.float64]], ArrayLike]


@dataclass(frozen=True)
class Selection:
    """A chosen touch.

    Attributes:
        target: (3,) int64 target voxel v_t.
        approach: (3,) unit approach direction a (voxel coordinates); the probe
            moves along +a.
        start: (3,) int64 start voxel v_s (where ``v_t - t a`` leaves the grid).
        score: the strategy's criterion at the target: variance, entropy (bits),
            predicted / expected ``H_all`` (bits), NaN for random.
        informative: False when no candidate has anything to teach by the
            strategy's criterion (every variance or entropy is 0, or every
            predicted ``H_all`` is the same): the target is then only the
            tie-break's choice, and :func:`core.explore.explore` falls back or stops.
    """

    target: NDArray[np.int64]
    approach: NDArray[np.float64]
    start: NDArray[np.int64]
    score: float
    informative: bool = True


class Strategy(abc.ABC):
    """Where to touch next.

    Attributes:
        name: The strategy's registry name (spelled here, in its class, only).
        uses_candidates: Whether it chooses among the belief's surface
            candidates (:func:`candidate_targets`), so that a probe's pre-check
            can rule some out first; false for a strategy that draws its own lines.
        run_options: The run's options the strategy takes (``bins``,
            ``step_size``, ``update``), passed by :func:`make_run_strategy`.
    """

    name: ClassVar[str] = ""
    uses_candidates: ClassVar[bool] = True
    run_options: ClassVar[frozenset[str]] = frozenset()

    @abc.abstractmethod
    def select(
        self,
        belief: Belief,
        truth: PartialTruth,
        rng: np.random.Generator,
        *,
        exclude: frozenset[int] = frozenset(),
        ground_truth: NDArray[np.bool_] | None = None,
    ) -> Selection:
        """The next touch for ``belief`` given the partial truth; ``exclude``: flat
        indices not to choose; ``ground_truth``: only for strategies that need it."""


#: how a candidate is scored: the touch line's expected observation, or the thesis's target voxel
SCORES: tuple[str, ...] = ("line", "target")
#: the default scoring rule (README: measured on the YCB scans)
DEFAULT_SCORE = "line"


def check_score(score: str) -> str:
    """``score`` if it is one of :data:`SCORES`, else a :class:`ConfigError`."""
    if score not in SCORES:
        raise ConfigError(f"--score {score!r} is unknown, expected one of {', '.join(SCORES)}")
    return str(score)


# ---------------------------------------------------------------------- registry
_REGISTRY: dict[str, type[Strategy]] = {}

S = TypeVar("S", bound=type[Strategy])


def register(cls: S) -> S:
    """Class decorator: add a strategy class to the registry under its ``name``."""
    name = cls.name
    if not name:
        raise TypeError(f"strategy class {cls.__name__} has no name")
    if name in _REGISTRY and _REGISTRY[name] is not cls:
        raise TypeError(f"strategy name {name!r} is registered twice")
    _REGISTRY[name] = cls
    return cls


def registered_names() -> tuple[str, ...]:
    """Names of the registered strategies, in registration order."""
    return tuple(_REGISTRY)


def make_strategy(name: str, **opts: Any) -> Strategy:
    """Build a registered strategy by name with its options."""
    cls = _REGISTRY.get(name)
    if cls is None:
        raise ConfigError(
            f"strategy {name!r} is unknown, expected one of {', '.join(registered_names())}"
        )
    try:
        return cls(**opts)
    except TypeError as exc:
        raise ConfigError(
            f"strategy {name!r} does not take options {sorted(opts)}: {exc}"
        ) from None


def takes_option(name: str, option: str) -> bool:
    """Whether the registered strategy ``name`` takes the run option ``option`` (False for
    an unknown name)."""
    cls = _REGISTRY.get(name)
    return cls is not None and option in cls.run_options


def make_run_strategy(name: str, **run_options: Any) -> Strategy:
    """A strategy for a run: :func:`make_strategy` with the run options it takes."""
    cls = _REGISTRY.get(name)
    if cls is None:
        return make_strategy(name)  # the unknown-name error
    return make_strategy(name, **{k: v for k, v in run_options.items() if k in cls.run_options})


# ---------------------------------------------------------------------- ties
def tied(*criteria: NDArray[np.floating[Any]]) -> NDArray[np.int64]:
    """Indices (ascending) of the candidates still tied for best after ``criteria``: the
    largest first criterion, ties by the next ones, values within 1e-12 (relative) of the
    best counting as tied."""
    alive = np.ones(np.asarray(criteria[0]).shape[0], dtype=bool)
    for c in criteria:
        v = np.asarray(c, dtype=np.float64)
        best = float(v[alive].max())
        alive &= v >= best - 1e-12 * max(1.0, abs(best))
        if np.count_nonzero(alive) == 1:
            break
    return np.flatnonzero(alive)


def best_candidate(*criteria: NDArray[np.floating[Any]]) -> int:
    """Index of the best candidate: largest first criterion, ties by the next ones
    (:func:`tied`); after the last criterion the lowest index (lowest flat index) decides.
    """
    return int(tied(*criteria)[0])


# ---------------------------------------------------------------------- candidates
def candidate_targets(
    belief: Belief, exclude: frozenset[int] = frozenset(), truth: PartialTruth | None = None
) -> tuple[NDArray[np.bool_], NDArray[np.int64]]:
    """The shape used for targets (``P``, or the fallback) and candidate flat indices (ascending).

    Voxels already in ``truth`` are left out (touching them again tells nothing
    new), unless that would leave no candidate.
    """
    c = belief.combined()
    shape = c >= 0.5
    if not shape.any():
        shape = c >= 0.5 * float(c.max()) if c.max() > 0 else np.ones_like(shape)
    cand = np.flatnonzero(surface_voxels(shape))
    if truth is not None and len(truth):
        fresh = cand[truth.state[cand] < 0]
        if fresh.size:
            cand = fresh
    if exclude:
        cand = cand[~np.isin(cand, np.fromiter(exclude, dtype=np.int64))]
    if cand.size == 0:
        raise NoCandidateError(
            f"no candidate target left: all surface voxels excluded ({len(exclude)} excluded)"
        )
    return shape, cand.astype(np.int64)


def flat_to_voxels(shape: tuple[int, ...], flat: NDArray[np.int64]) -> NDArray[np.int64]:
    """Voxel indices (M, 3) int64 of flat indices (M,) on a grid of ``shape``."""
    return np.stack(np.unravel_index(flat, shape), axis=-1).astype(np.int64)


def make_selection(
    p: NDArray[np.bool_],
    target_flat: int,
    *,
    score: float,
    approach: ArrayLike | None = None,
    informative: bool = True,
) -> Selection:
    """The selection of target ``target_flat`` on shape ``p``: the approach vector of
    :func:`core.geometry.approach_vectors` on ``p`` unless given, and its start voxel."""
    target = np.asarray(np.unravel_index(int(target_flat), p.shape), dtype=np.int64)
    a = (
        approach_vectors(p, target[None])[0]
        if approach is None
        else np.asarray(approach, dtype=float)
    )
    return Selection(target, a, start_voxel(p.shape, target, a), float(score), informative)


def infeasible_candidates(
    belief: Belief,
    truth: PartialTruth,
    feasible: Feasible,
    exclude: frozenset[int] = frozenset(),
) -> frozenset[int]:
    """Flat indices of candidate targets that a probe's cheap pre-check rules out.

    ``feasible(targets (M, 3), approaches (M, 3)) -> (M,) bool`` is a probe's
    geometric pre-check (the physical probe's: the pre-approach point would be
    under the table). Returns the empty set when it would rule out every
    candidate, so a strategy always has something to choose.
    """
    try:
        p, cand = candidate_targets(belief, exclude, truth)
    except NoCandidateError:
        return frozenset()
    targets = flat_to_voxels(p.shape, cand)
    ok = np.asarray(feasible(targets, approach_vectors(p, targets)), dtype=bool).reshape(-1)
    if not ok.any():
        return frozenset()
    return frozenset(int(x) for x in cand[~ok])


def similar_lines(
    belief: Belief,
    target: ArrayLike,
    approach: ArrayLike,
    *,
    radius: int = 2,
    max_angle_deg: float = 25.0,
) -> frozenset[int]:
    """Flat indices of the surface voxels near ``target`` whose touch line is much like its.

    The candidates within Chebyshev distance ``radius`` of ``target`` whose
    approach vector (on the belief's target shape) is within ``max_angle_deg``
    of ``approach``: after an unreachable line, those would fail the same way,
    so :func:`core.explore.explore` excludes them with it.
    """
    c = belief.combined()
    shape = c >= 0.5
    if not shape.any():
        return frozenset()
    t = np.asarray(target, dtype=np.int64).reshape(3)
    lo = np.maximum(t - radius, 0)
    hi = np.minimum(t + radius + 1, np.asarray(shape.shape))
    box = np.zeros(shape.shape, dtype=bool)
    box[lo[0] : hi[0], lo[1] : hi[1], lo[2] : hi[2]] = True
    near = np.argwhere(surface_voxels(shape) & box)
    if near.shape[0] == 0:
        return frozenset()
    a = np.asarray(approach, dtype=float).reshape(3)
    cos = approach_vectors(shape, near) @ (a / np.linalg.norm(a))
    similar = near[cos >= np.cos(np.deg2rad(max_angle_deg))]
    return frozenset(int(x) for x in np.ravel_multi_index(tuple(similar.T), shape.shape))
