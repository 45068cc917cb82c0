"""The exploration loop: select, touch, add to the partial truth, re-weight, evaluate."""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from core.audit import effective_hypotheses, repeat_flags
from core.belief import Belief
from core.choices import UpdateMethod
from core.errors import ConfigError, GridError, NoCandidateError
from core.metrics import jaccard
from core.observation import Observation, Outcome, Probe
from core.optimise import check_step_size, update_belief
from core.probe import validate_ground_truth
from core.strategies import (
    RandomStrategy,
    Selection,
    Strategy,
    infeasible_candidates,
    similar_lines,
)
from core.truth import PartialTruth
from core.warp import check_warp, shift_toward, surface_offsets


@dataclass
class TouchRecord:
    """One touch of an exploration (times in seconds, voxel indices of the run's grid)."""

    touch: int  # 1-based
    strategy: str
    probe: str
    outcome: str
    target: list[int]
    approach: list[float]
    start: list[int]
    contact_voxel: list[int] | None
    n_path_voxels: int
    jaccard: float  # after this touch's update
    global_entropy: float  # bits, after this touch's update
    select_s: float
    probe_s: float
    update_s: float
    retries: int  # re-selections after unreachable targets
    conflicts: int  # new conflicts this touch added to the partial truth
    score: float = float("nan")  # the strategy's criterion at the target
    jaccard_hidden: float = float("nan")  # Jaccard on the voxels the view did not observe
    chamfer_mm: float = float("nan")  # symmetric Chamfer to the mesh surface, mm
    fscore: float = float("nan")  # F-score at the scorer's threshold
    chosen_by: str = ""  # the strategy that chose the line (the fallback when nothing was left)
    weights_moved: float = 0.0  # max |w_new - w_old| of this touch's update
    update_status: str = "unchanged"  # unchanged, explained, relaxed or kept
    repeat: bool = False  # contact within 2 voxels of an earlier one, approach < 25 deg apart
    target_observed: bool = False  # the target voxel is in the partial truth after the touch
    effective_hypotheses: float = float("nan")  # 1 / sum(w_hat^2) after the update
    extras: dict[str, Any] = field(default_factory=dict)
    observation: Observation | None = field(default=None, repr=False, compare=False)

    def to_dict(self) -> dict[str, Any]:
        """JSON-serialisable fields (everything but the observation itself)."""
        d = {k: getattr(self, k) for k in self.__dataclass_fields__ if k != "observation"}
        d["extras"] = _jsonable(self.extras)
        return d


def _jsonable(x: Any) -> Any:
    if isinstance(x, dict):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [_jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return x.tolist()
    if isinstance(x, np.generic):
        return x.item()
    return x


@dataclass
class Exploration:
    """The result of :func:`explore`.

    ``jaccard``, ``jaccard_hidden`` and ``global_entropy`` have ``touches + 1``
    entries, index 0 before any touch (``jaccard_hidden`` is NaN without a
    hidden mask). ``weights_history`` holds the weights after each touch
    (index 0 = initial).
    """

    records: list[TouchRecord]
    jaccard: list[float]
    global_entropy: list[float]
    belief: Belief
    truth: PartialTruth
    outcomes: dict[str, int]
    weights_history: list[NDArray[np.float64]] = field(default_factory=list)
    jaccard_hidden: list[float] = field(default_factory=list)
    #: per touch (index 0 = before any): Chamfer (mm) and F-score, NaN without a surface scorer
    chamfer_mm: list[float] = field(default_factory=list)
    fscore: list[float] = field(default_factory=list)
    #: seconds spent on the per-touch metrics (Jaccard, hidden Jaccard, Chamfer, F-score,
    #: global entropy) after the touches, all touches together
    metrics_s: float = 0.0
    #: touches whose strategy had nothing left to learn (fell back, or stopped the run)
    nothing_to_learn: int = 0
    #: the touch before which the run stopped (``exhausted="stop"``), or None
    stopped_before: int | None = None


def _choose(
    by: Strategy,
    belief: Belief,
    truth: PartialTruth,
    rng: np.random.Generator,
    exclude: set[int],
    tried: set[int],
    ground_truth: NDArray[np.bool_],
) -> Selection:
    """``by``'s choice with ``exclude`` and the candidates ``tried`` on earlier touches left
    out; when that leaves none, ``tried`` is emptied (in place) and the earlier touches'
    targets may be chosen again (a small object, a long run), so the run goes on."""
    try:
        return by.select(
            belief, truth, rng, exclude=frozenset(exclude | tried), ground_truth=ground_truth
        )
    except NoCandidateError:
        if not tried:
            raise
        tried.clear()
        return by.select(belief, truth, rng, exclude=frozenset(exclude), ground_truth=ground_truth)


def explore(
    belief: Belief,
    ground_truth: ArrayLike,
    probe: Probe,
    strategy: Strategy,
    *,
    touches: int = 10,
    seed: int = 0,
    step_size: float = 1.0,
    max_retries: int = 3,
    update: UpdateMethod | str = UpdateMethod.LEAST_CHANGE,
    evidence_step: float = 1.0,
    warp: float = 0.0,
    warp_cap: float = 1.0,
    hidden: ArrayLike | None = None,
    exhausted: str = "fallback",
    surface: Callable[[NDArray[np.bool_]], tuple[float, float]] | None = None,
    fallback: Strategy | None = None,
    on_touch: Callable[[TouchRecord, Exploration], None] | None = None,
) -> Exploration:
    """Run ``touches`` touches and record each one.

    Per touch: ``strategy.select``, ``probe.touch``; an ``unreachable`` outcome
    excludes that target, and the nearby candidates whose line is much like it
    (:func:`core.strategies.similar_lines`), and re-selects, up to
    ``max_retries`` times. Every target already
    tried in an earlier touch (whatever its outcome) stays excluded for later
    touches: touching the same line again tells nothing new, and a physical
    probe whose contact landed in a neighbour of the target, or which could not
    reach it, would otherwise be sent back to the same place every touch. When
    that leaves no candidate, the carried-over exclusions are dropped. The
    probe's cheap geometric pre-check ``probe.feasible(targets, approaches)``
    (the physical probe: no approach from under the table; by default nothing is
    ruled out) has the candidates it rules out excluded before a strategy that
    chooses among the surface candidates (``strategy.uses_candidates``) chooses
    (not for ``random``, whose lines are its own); the count is recorded in the
    record's extras as ``infeasible_candidates``. The observation is
    added to the partial truth; the weights are updated (skipped when the
    observation adds nothing); the projected shape is scored against the ground
    truth (and, with a ``hidden`` mask, the voxels the view did not observe,
    as ``jaccard_hidden``: what the touches taught beyond the view). The
    weights are re-fitted by ``update`` (:func:`core.optimise.update_belief`; ``tempered``:
    the least change from weights tempered by each hypothesis's errors on the touch's newly
    observed voxels, ``w_i exp(-evidence_step e_i)``). With ``warp`` (sigma, voxels; 0: off),
    every contact then moves each hypothesis's surface near it toward the contact, by at most
    ``warp_cap`` voxels along the approach (:func:`core.warp.warp_to_contact`), leaving the
    voxels the view observed (outside ``hidden``, when given) as they are.
    ``surface(projected) -> (chamfer_mm, fscore)`` (e.g.
    :class:`core.surface_metrics.SurfaceScorer`) scores every projected shape
    against the mesh surface too.
    When the strategy finds nothing left to learn (``Selection.informative`` is
    False), ``exhausted="fallback"`` takes that touch's line from ``fallback``
    (default: the ``random`` strategy) (recorded in ``chosen_by``) and ``"stop"`` ends
    the run before it. Random draws come from one stream per touch
    (``default_rng((seed, touch))``), so the retries of one touch do not shift
    the lines of the next: two probes on the same seed get the same first line
    every touch.
    ``on_touch(record, exploration_so_far)`` is called after each touch.
    The same seed gives the same records (timings aside).
    """
    g = validate_ground_truth(ground_truth)
    if g.shape != belief.shape:
        raise GridError(
            f"ground truth has shape {g.shape}, expected the belief's grid {belief.shape}"
        )
    if int(touches) < 0:
        raise ConfigError(f"touches must be a non-negative integer, got {touches!r}")
    if int(max_retries) < 0:
        raise ConfigError(f"max_retries must be a non-negative integer, got {max_retries!r}")
    step = check_step_size(step_size)
    method = UpdateMethod(update)
    hidden_mask = None if hidden is None else np.asarray(hidden, dtype=bool)
    if hidden_mask is not None and hidden_mask.shape != g.shape:
        raise GridError(f"hidden mask has shape {hidden_mask.shape}, expected {g.shape}")
    warp, warp_cap = check_warp(warp, warp_cap)
    keep = None if hidden_mask is None else ~hidden_mask  # the view's voxels stay

    def hidden_jaccard(projected: NDArray[np.bool_]) -> float:
        if hidden_mask is None:
            return float("nan")
        return jaccard(projected[hidden_mask], g[hidden_mask])

    if exhausted not in ("fallback", "stop"):
        raise ConfigError(f"exhausted must be 'fallback' or 'stop', got {exhausted!r}")
    fallback = RandomStrategy() if fallback is None else fallback
    truth = PartialTruth(belief.shape)
    ex = Exploration(
        records=[],
        jaccard=[jaccard(belief.projected(), g)],
        global_entropy=[belief.global_entropy()],
        belief=belief,
        truth=truth,
        outcomes={},
        weights_history=[belief.weights.copy()],
        jaccard_hidden=[hidden_jaccard(belief.projected())],
    )
    nan2 = (float("nan"), float("nan"))
    c0, f0 = surface(belief.projected()) if surface is not None else nan2
    ex.chamfer_mm.append(c0)
    ex.fscore.append(f0)
    tried: set[int] = set()  # targets of earlier touches, excluded from later ones
    contacts: list[NDArray[np.int64] | None] = []  # every touch's contact voxel, for repeats
    approaches: list[NDArray[np.float64]] = []
    pre_check = strategy.uses_candidates  # the probe's pre-check applies to candidates
    for n in range(1, int(touches) + 1):
        rng = np.random.default_rng((int(seed), n))  # one stream per touch
        chooser: Strategy = strategy
        exclude: set[int] = set()
        retries = 0
        retry_reasons: list[str] = []  # why each attempt before the last was unreachable
        select_s = probe_s = 0.0
        t0 = time.perf_counter()
        infeasible: frozenset[int] = frozenset()
        if pre_check and probe.rules_out_lines:  # else nothing is ruled out: skip the normals
            infeasible = infeasible_candidates(ex.belief, truth, probe.feasible, frozenset(tried))
            exclude |= infeasible
        select_s += time.perf_counter() - t0

        while True:
            t0 = time.perf_counter()
            sel = _choose(chooser, ex.belief, truth, rng, exclude, tried, g)
            if not sel.informative and chooser is strategy:
                ex.nothing_to_learn += 1
                if exhausted == "stop":
                    ex.stopped_before = n
                    break
                chooser = fallback
                sel = _choose(chooser, ex.belief, truth, rng, exclude, tried, g)
            t1 = time.perf_counter()
            probe.begin_touch(n, retries + 1)
            obs = probe.touch(sel.target, sel.approach, sel.start)
            t2 = time.perf_counter()
            select_s += t1 - t0
            probe_s += t2 - t1
            if obs.outcome != Outcome.UNREACHABLE or retries >= int(max_retries):
                break
            retry_reasons.append(str(obs.extras.get("reason", "unreachable")))
            exclude.add(int(np.ravel_multi_index(tuple(sel.target), belief.shape)))
            if chooser.uses_candidates:  # neighbours with a similar line would fail the same way
                exclude |= similar_lines(ex.belief, sel.target, sel.approach)
            retries += 1
        if ex.stopped_before is not None:
            break
        tried.update(exclude - infeasible)
        tried.add(int(np.ravel_multi_index(tuple(sel.target), belief.shape)))
        before = len(truth)
        seen_before = truth.state >= 0
        conflicts = truth.add(obs)
        changed = len(truth) != before or conflicts > 0  # new voxels or flipped values
        update_s = 0.0
        status = "unchanged"
        warped_hypotheses: int | None = None  # how many the warp shifted (None: no warp)
        w_before = ex.belief.weights
        if changed:
            t3 = time.perf_counter()
            upd = update_belief(
                ex.belief, truth, step_size=step, method=method, evidence_step=evidence_step,
                new_voxels=np.flatnonzero((truth.state >= 0) & ~seen_before),
            )  # fmt: skip
            ex.belief, status = upd.belief, upd.status
            if warp > 0.0 and obs.contact_voxel is not None:
                # warp_to_contact's two steps, so the record can say how many moved
                builders = ex.belief.table_builders()
                delta = surface_offsets(
                    ex.belief.hypotheses, obs.contact_voxel, sel.approach, warp_cap
                )  # fmt: skip
                shifted = shift_toward(
                    ex.belief.hypotheses, obs.contact_voxel, sel.approach, delta, warp, keep=keep
                )  # fmt: skip
                ex.belief = ex.belief.with_hypotheses(shifted)
                del upd, shifted  # the old belief's tables are freed before the new ones exist
                ex.belief.build_tables(builders)  # the tables the loop uses: the warp's cost
                warped_hypotheses = int(np.count_nonzero(delta))
            update_s = time.perf_counter() - t3
        target_flat = int(np.ravel_multi_index(tuple(sel.target), belief.shape))
        contacts.append(obs.contact_voxel)
        approaches.append(np.asarray(sel.approach, dtype=float))
        repeat = bool(repeat_flags(contacts, np.asarray(approaches))[-1])
        t4 = time.perf_counter()
        projected = ex.belief.projected()
        j = jaccard(projected, g)
        chamfer, fscore = surface(projected) if surface is not None else nan2
        h = ex.belief.global_entropy()
        j_hidden = hidden_jaccard(projected)
        ex.metrics_s += time.perf_counter() - t4
        rec = TouchRecord(
            touch=n,
            strategy=strategy.name,
            probe=probe.name,
            outcome=str(obs.outcome),
            target=[int(x) for x in sel.target],
            approach=[float(x) for x in sel.approach],
            start=[int(x) for x in sel.start],
            contact_voxel=None
            if obs.contact_voxel is None
            else [int(x) for x in obs.contact_voxel],
            n_path_voxels=obs.n_path_voxels,
            jaccard=j,
            global_entropy=h,
            select_s=select_s,
            probe_s=probe_s,
            update_s=update_s,
            retries=retries,
            conflicts=conflicts,
            score=float(sel.score),
            jaccard_hidden=j_hidden,
            chosen_by=chooser.name,
            chamfer_mm=chamfer,
            fscore=fscore,
            weights_moved=float(np.max(np.abs(ex.belief.weights - w_before))),
            update_status=status,
            repeat=repeat,
            target_observed=bool(truth.state[target_flat] >= 0),
            effective_hypotheses=effective_hypotheses(ex.belief.weights),
            extras=dict(obs.extras),
            observation=obs,
        )
        if pre_check:
            rec.extras["infeasible_candidates"] = len(infeasible)
        if warped_hypotheses is not None:
            rec.extras["warped_hypotheses"] = warped_hypotheses
        if retry_reasons:
            rec.extras["retry_reasons"] = retry_reasons
        ex.records.append(rec)
        ex.jaccard.append(j)
        ex.jaccard_hidden.append(rec.jaccard_hidden)
        ex.chamfer_mm.append(chamfer)
        ex.fscore.append(fscore)
        ex.global_entropy.append(h)
        ex.outcomes[rec.outcome] = ex.outcomes.get(rec.outcome, 0) + 1
        ex.weights_history.append(ex.belief.weights.copy())
        if on_touch is not None:
            on_touch(rec, ex)
    return ex
