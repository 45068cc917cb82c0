"""Target strategies: where to touch next (thesis section 3.2).

Every strategy has a ``name`` and
``select(belief, truth, rng, exclude=frozenset(), ground_truth=None) -> Selection``.
Candidates are the surface voxels of the projected shape ``P`` (if ``P`` is
empty: the surface of ``c >= max(c) / 2``) not yet in the partial truth
(re-touching an observed voxel tells nothing new; if every surface voxel is
observed, all are candidates), minus ``exclude`` (flat indices of targets
already found unreachable this touch). Ties break by lowest flat index.

* ``variance`` / ``entropy``: argmax of the weighted variance / binned entropy.
* ``global-entropy``: for each candidate, simulate the touch with ``P`` as the
  ground truth (the touch line of :func:`core.geometry.approach_line`, cast on
  ``P``: path voxels 0 up to the first ``P`` voxel, which is 1), apply the
  look-ahead weight update to the partial truth plus that observation (latest
  value wins, as in :class:`core.truth.PartialTruth`), and take the candidate
  with the lowest ``H_all`` afterwards.
* ``expected-global-entropy``: along each candidate's touch line, voxel ``k`` is
  the first contact with probability ``pi_k = c_k prod_{j<k} (1 - c_j)``, the
  line misses with ``prod_j (1 - c_j)``; each outcome is simulated as above and
  the expected ``H_all`` is ``sum pi H / sum pi`` over the outcomes with
  ``pi >= min_probability`` (default 0.01; the rest are dropped and the kept
  probabilities renormalised).
* ``random``: a random border voxel and a random inward direction (seeded by
  ``rng``), redrawn until the ideal ray on the ground truth hits; the target is
  the voxel it hits first and the approach that direction (the touch line is
  then the parallel line through the target's centre, which still hits).

The look-ahead update (``lookahead="batched"``, the default) is
:func:`core.optimise.lookahead_weights`: the same annealed soft Jaccard as the
real update, optimised for all candidates at once by a batched projected
gradient method. ``lookahead="loop"`` runs exactly those semantics one
candidate at a time (the brute-force reference of the tests);
``lookahead="slsqp"`` is the thesis's loop (per candidate: cast, full
:func:`core.optimise.update_weights` with SLSQP, ``H_all``), very slow.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from core.belief import Belief, frequency_weights
from core.errors import ConfigError, NoCandidateError
from core.geometry import (
    approach_lines,
    approach_vectors,
    start_voxel,
    surface_voxels,
    traverse_many,
)
from core.optimise import (
    K_END,
    K_START,
    STAGES,
    LookaheadProblem,
    check_step_size,
    lookahead_weights,
    update_weights,
)
from core.probe import IdealProbe, first_hits, validate_ground_truth
from core.truth import PartialTruth

STRATEGIES = ("random", "variance", "entropy", "global-entropy", "expected-global-entropy")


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
    """

    target: NDArray[np.int64]
    approach: NDArray[np.float64]
    start: NDArray[np.int64]
    score: float


class Strategy(Protocol):
    name: str

    def select(
        self,
        belief: Belief,
        truth: PartialTruth,
        rng: np.random.Generator,
        exclude: frozenset[int] = frozenset(),
        ground_truth: NDArray[np.bool_] | None = None,
    ) -> Selection: ...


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


def _selection(
    shape: NDArray[np.bool_], p: NDArray[np.bool_], target_flat: int, score: float, approach=None
) -> Selection:
    target = np.asarray(np.unravel_index(int(target_flat), shape.shape), dtype=np.int64)
    a = (
        approach_vectors(p, target[None])[0]
        if approach is None
        else np.asarray(approach, dtype=float)
    )
    return Selection(target, a, start_voxel(shape.shape, target, a), float(score))


class _MetricStrategy:
    name = ""

    def _metric(self, belief: Belief) -> NDArray[np.float64]:
        raise NotImplementedError

    def select(self, belief, truth, rng, exclude=frozenset(), ground_truth=None) -> Selection:
        p, cand = candidate_targets(belief, exclude, truth)
        m = self._metric(belief).reshape(-1)[cand]
        i = int(np.argmax(m))  # first maximum = lowest flat index
        return _selection(p, p, cand[i], m[i])


class VarianceStrategy(_MetricStrategy):
    """Argmax of the weighted variance over the candidates."""

    name = "variance"

    def _metric(self, belief: Belief) -> NDArray[np.float64]:
        return belief.variance()


class EntropyStrategy(_MetricStrategy):
    """Argmax of the binned entropy over the candidates."""

    name = "entropy"

    def _metric(self, belief: Belief) -> NDArray[np.float64]:
        return belief.entropy()


class RandomStrategy:
    """Random border start voxel + random inward direction, redrawn until it hits."""

    name = "random"

    def __init__(self, max_attempts: int = 10000, batch: int = 64) -> None:
        if int(max_attempts) < 1 or int(batch) < 1:
            raise ConfigError(
                f"random strategy needs positive max_attempts/batch, got {max_attempts!r}, {batch!r}"
            )
        self.max_attempts = int(max_attempts)
        self.batch = int(batch)

    def draw_lines(self, shape: tuple[int, int, int], rng: np.random.Generator, m: int):
        """``m`` random lines: entry points on the grid's border faces (centre of a
        border voxel's outer face) and unit directions into the grid."""
        s = np.asarray(shape)
        axis = rng.integers(0, 3, m)
        side = rng.integers(0, 2, m)
        u = rng.integers(0, s[None, :], (m, 3)) + 0.5
        rows = np.arange(m)
        u[rows, axis] = np.where(side == 0, 0.0, s[axis].astype(float))
        d = rng.normal(size=(m, 3))
        inward = np.where(side == 0, 1.0, -1.0)
        d[rows, axis] = np.abs(d[rows, axis]) * inward + 1e-12 * inward
        d /= np.linalg.norm(d, axis=1, keepdims=True)
        return u, d

    def select(self, belief, truth, rng, exclude=frozenset(), ground_truth=None) -> Selection:
        if ground_truth is None:
            raise ConfigError(
                "the random strategy needs ground_truth (for its contact guarantee), got None"
            )
        g = validate_ground_truth(ground_truth)
        shape = g.shape
        excl = np.fromiter(exclude, dtype=np.int64) if exclude else np.zeros(0, np.int64)
        drawn = 0
        while drawn < self.max_attempts:
            m = min(self.batch, self.max_attempts - drawn)
            u, d = self.draw_lines(shape, rng, m)
            drawn += m
            vox, counts = traverse_many(u, d, shape)
            first = first_hits(g, vox, counts)
            hit = np.flatnonzero(first >= 0)
            if hit.size == 0:
                continue
            tgt = vox[hit, first[hit]]
            ok = ~np.isin(np.ravel_multi_index(tuple(tgt.T), shape), excl)
            if ok.any():
                j = int(np.flatnonzero(ok)[0])
                target = tgt[j].astype(np.int64)
                a = d[hit[j]]
                return Selection(target, a, start_voxel(shape, target, a), float("nan"))
        raise ConfigError(
            f"random strategy: no line out of {self.max_attempts} random lines hit the ground truth"
        )


# ---------------------------------------------------------------------- global entropy
def candidate_lines(p: NDArray[np.bool_], cand: NDArray[np.int64]):
    """Approach vectors (C, 3) and traversed touch lines ((C, K, 3), counts) of candidates."""
    targets = np.stack(np.unravel_index(cand, p.shape), axis=-1).astype(np.int64)
    a = approach_vectors(p, targets)
    entry, d = approach_lines(p.shape, targets, a)
    vox, counts = traverse_many(entry, d, p.shape)
    return targets, a, vox, counts


def _encode_rows(
    flats: NDArray[np.int64], vals: NDArray[np.float64], valid: NDArray[np.bool_]
) -> NDArray[np.int64]:
    """Order-free row codes (C, L) of scenario voxel sets for deduplication."""
    code = np.where(valid, flats * 2 + (vals > 0.5), np.iinfo(np.int64).max)
    return np.sort(code, axis=1)


def lookahead_global_entropy(
    belief: Belief,
    truth: PartialTruth,
    flats: NDArray[np.int64],
    vals: NDArray[np.float64],
    valid: NDArray[np.bool_],
    step_size: float = 1.0,
    stages: int = STAGES,
    k_start: float = K_START,
    k_end: float = K_END,
    iters: int = 4,
    dedup: bool = True,
    chunk: int = 256,
    first_iters: int | None = 50,
    ftol: float = 1e-9,
) -> NDArray[np.float64]:
    """``H_all`` (C,) after the look-ahead update for C simulated observations.

    Scenario ``c`` observes ``flats[c, valid[c]]`` (flat voxel indices) with
    values ``vals[c, valid[c]]`` on top of ``truth`` (its values override).
    Identical scenarios are computed once (``dedup``); rows are processed in
    chunks of ``chunk``.
    """
    flats = np.asarray(flats, dtype=np.int64)
    vals = np.asarray(vals, dtype=float)
    valid = np.asarray(valid, dtype=bool)
    c = flats.shape[0]
    if c == 0:
        return np.zeros(0)
    if dedup:
        codes = _encode_rows(flats, vals, valid)
        _, first, inverse = np.unique(codes, axis=0, return_index=True, return_inverse=True)
        h_u = lookahead_global_entropy(
            belief,
            truth,
            flats[first],
            vals[first],
            valid[first],
            step_size,
            stages,
            k_start,
            k_end,
            iters,
            dedup=False,
            chunk=chunk,
            first_iters=first_iters,
            ftol=ftol,
        )
        return h_u[inverse.reshape(-1)]
    flat_h = belief.flat_hypotheses
    null = belief.null_voxels()  # every hypothesis 0: c = 0 for any weights
    state = truth.state
    t_all = truth.indices
    t_idx = t_all[~null[t_all]]  # informative shared columns
    t_null_vals = state[t_all[null[t_all]]]
    z0 = float(np.count_nonzero(t_null_vals == 0))
    z1 = float(np.count_nonzero(t_null_vals == 1))
    s_shared = flat_h[:, t_idx].astype(np.float64)
    o_shared = state[t_idx].astype(np.float64)
    pos = np.full(belief.size, -1, dtype=np.int64)
    pos[t_idx] = np.arange(t_idx.size)
    tables = belief.entropy_tables()
    out = np.empty(c)
    # rows in order of their number of informative voxels, so that each chunk
    # pads its own voxels only to its own longest row
    n_inf = (valid & ~null[np.where(valid, flats, 0)]).sum(axis=1)
    by_len = np.argsort(n_inf, kind="stable")
    for i in range(0, c, chunk):
        sel = by_len[i : i + chunk]
        ok = valid[sel]
        f = np.where(ok, flats[sel], 0)
        v = np.where(ok, vals[sel], 0.0)
        rows = f.shape[0]
        # shared columns this scenario re-observes are replaced by its own value
        keep = np.ones((rows, t_idx.size), dtype=bool)
        pp = np.where(ok, pos[f], -1)
        r, col = np.nonzero(pp >= 0)
        keep[r, pp[r, col]] = False
        # null voxels become constant counts: shared ones (minus those re-observed) + own
        isnull = null[f] & ok
        old = np.where(isnull, state[f], -1)
        null0 = z0 - (old == 0).sum(axis=1) + (isnull & (v < 0.5)).sum(axis=1)
        null1 = z1 - (old == 1).sum(axis=1) + (isnull & (v >= 0.5)).sum(axis=1)
        # pack the informative own voxels to the left
        m = ok & ~isnull
        width = max(int(m.sum(axis=1).max()), 1)
        order = np.argsort(~m, axis=1, kind="stable")[:, :width]
        fp = np.take_along_axis(f, order, axis=1)
        vp = np.take_along_axis(v, order, axis=1)
        mp = np.take_along_axis(m, order, axis=1)
        s_extra = np.ascontiguousarray(
            np.moveaxis(flat_h[:, fp], 0, -1), dtype=np.float64
        )  # (C, L, N)
        problem = LookaheadProblem(s_shared, o_shared, keep, s_extra, vp, mp, null0, null1)
        w = lookahead_weights(
            belief.weights,
            problem,
            belief.mode,
            step_size,
            stages,
            k_start,
            k_end,
            iters,
            first_iters=first_iters,
            ftol=ftol,
        )
        out[sel] = tables.global_entropy(frequency_weights(w))
    return out


class GlobalEntropyStrategy:
    """Lowest ``H_all`` after a simulated touch on ``P`` (see module docstring).

    Options: ``step_size`` (look-ahead blend, default 1.0), ``stages``,
    ``k_start``, ``k_end``, ``iters`` / ``first_iters`` (gradient steps per
    stage / in the first stage of the batched look-ahead), ``lookahead`` in
    ``("batched", "loop", "slsqp")``.
    """

    name = "global-entropy"
    LOOKAHEADS = ("batched", "loop", "slsqp")

    def __init__(
        self,
        step_size: float = 1.0,
        stages: int = STAGES,
        k_start: float = K_START,
        k_end: float = K_END,
        iters: int = 4,
        first_iters: int = 50,
        lookahead: str = "batched",
    ) -> None:
        if lookahead not in self.LOOKAHEADS:
            raise ConfigError(
                f"lookahead {lookahead!r} is unknown, expected one of {self.LOOKAHEADS}"
            )
        if int(iters) < 1:
            raise ConfigError(f"iters must be a positive integer, got {iters!r}")
        self.step_size = check_step_size(step_size)
        self.stages, self.k_start, self.k_end = int(stages), float(k_start), float(k_end)
        self.iters = int(iters)
        self.first_iters = int(first_iters)
        self.lookahead = lookahead

    def _opts(self) -> dict:
        return {
            "step_size": self.step_size,
            "stages": self.stages,
            "k_start": self.k_start,
            "k_end": self.k_end,
        }

    def _la(self) -> dict:
        return {"iters": self.iters, "first_iters": self.first_iters, **self._opts()}

    def simulate(self, p: NDArray[np.bool_], cand: NDArray[np.int64]):
        """Simulated observations of candidates on ``p``: targets, approaches, rows
        ``(flats, vals, valid)`` of shape (C, K)."""
        targets, a, vox, counts = candidate_lines(p, cand)
        first = first_hits(p, vox, counts)
        k = vox.shape[1]
        pos = np.arange(k)[None, :]
        last = np.where(first >= 0, first, counts - 1)
        valid = pos <= last[:, None]
        vals = (pos == first[:, None]).astype(float)
        flats = np.where(
            valid,
            np.ravel_multi_index(tuple(np.moveaxis(np.clip(vox, 0, None), -1, 0)), p.shape),
            0,
        )
        return targets, a, flats, vals, valid

    def _lookahead_one(self, belief, truth, flats, vals, valid, i: int) -> float:
        """The batched look-ahead run on scenario ``i`` alone (the reference loops)."""
        return float(
            lookahead_global_entropy(
                belief,
                truth,
                flats[i : i + 1],
                vals[i : i + 1],
                valid[i : i + 1],
                dedup=False,
                **self._la(),
            )[0]
        )

    def scores(
        self, belief: Belief, truth: PartialTruth, p: NDArray[np.bool_], cand: NDArray[np.int64]
    ) -> NDArray[np.float64]:
        """Predicted ``H_all`` (C,) for candidates ``cand`` with this strategy's look-ahead."""
        targets, a, flats, vals, valid = self.simulate(p, cand)
        if self.lookahead == "batched":
            return lookahead_global_entropy(belief, truth, flats, vals, valid, **self._la())
        out = np.empty(cand.size)
        probe = IdealProbe(p) if self.lookahead == "slsqp" else None
        for i in range(cand.size):  # reference loops: one candidate at a time
            if self.lookahead == "loop":
                out[i] = self._lookahead_one(belief, truth, flats, vals, valid, i)
            else:
                obs = probe.touch(targets[i], a[i])
                t2 = truth.copy()
                t2.add(obs)
                out[i] = update_weights(belief, t2, **self._opts()).global_entropy()
        return out

    def select(self, belief, truth, rng, exclude=frozenset(), ground_truth=None) -> Selection:
        p, cand = candidate_targets(belief, exclude, truth)
        h = self.scores(belief, truth, p, cand)
        i = int(np.argmin(h))  # first minimum = lowest flat index
        return _selection(p, p, cand[i], h[i])


class ExpectedGlobalEntropyStrategy(GlobalEntropyStrategy):
    """Lowest expected ``H_all`` over first-contact outcomes along each line."""

    name = "expected-global-entropy"
    LOOKAHEADS = ("batched", "loop")

    def __init__(self, min_probability: float = 1e-2, **opts) -> None:
        super().__init__(**opts)
        if not (0.0 <= float(min_probability) < 1.0):
            raise ConfigError(f"min_probability must be in [0, 1), got {min_probability!r}")
        self.min_probability = float(min_probability)

    def outcomes(self, belief: Belief, p: NDArray[np.bool_], cand: NDArray[np.int64]):
        """Outcome rows for every candidate: ``(owner (S,), prob (S,), flats, vals, valid)``."""
        _, _, vox, counts = candidate_lines(p, cand)
        c_flat = belief.combined().reshape(-1)
        k = vox.shape[1]
        pos = np.arange(k)[None, :]
        on = pos < counts[:, None]
        flats = np.where(
            on, np.ravel_multi_index(tuple(np.moveaxis(np.clip(vox, 0, None), -1, 0)), p.shape), 0
        )
        cl = np.where(on, np.clip(c_flat[flats], 0.0, 1.0), 0.0)
        surv = np.cumprod(1.0 - cl, axis=1)
        before = np.concatenate([np.ones((cand.size, 1)), surv[:, :-1]], axis=1)
        pi = np.where(on, cl * before, 0.0)  # (C, K) first contact at k
        miss = surv[:, -1] if k else np.ones(cand.size)
        keep = pi >= max(self.min_probability, 1e-300)
        owner, kk = np.nonzero(keep)
        prob = pi[owner, kk]
        rows_valid = pos <= kk[:, None]
        rows_vals = (pos == kk[:, None]).astype(float)
        mo = np.flatnonzero(miss >= max(self.min_probability, 1e-300))
        owner = np.concatenate([owner, mo])
        prob = np.concatenate([prob, miss[mo]])
        valid = np.concatenate([rows_valid, on[mo]], axis=0)
        vals = np.concatenate([rows_vals, np.zeros((mo.size, k))], axis=0)
        fl = np.concatenate([flats[owner[: owner.size - mo.size]], flats[mo]], axis=0)
        return owner, prob, fl, vals, valid & (np.arange(k)[None, :] < counts[owner][:, None])

    def scores(self, belief, truth, p, cand) -> NDArray[np.float64]:
        owner, prob, flats, vals, valid = self.outcomes(belief, p, cand)
        dedup = self.lookahead == "batched"
        if dedup:
            h = lookahead_global_entropy(belief, truth, flats, vals, valid, **self._la())
        else:
            h = np.array(
                [
                    self._lookahead_one(belief, truth, flats, vals, valid, i)
                    for i in range(owner.size)
                ]
            )
        num = np.bincount(owner, weights=prob * h, minlength=cand.size)
        den = np.bincount(owner, weights=prob, minlength=cand.size)
        return np.where(den > 0, num / np.where(den > 0, den, 1.0), np.inf)


_CLASSES = {
    "random": RandomStrategy,
    "variance": VarianceStrategy,
    "entropy": EntropyStrategy,
    "global-entropy": GlobalEntropyStrategy,
    "expected-global-entropy": ExpectedGlobalEntropyStrategy,
}


def make_strategy(name: str, **opts) -> Strategy:
    """Build a strategy by name (one of :data:`STRATEGIES`) with its options."""
    cls = _CLASSES.get(name)
    if cls is None:
        raise ConfigError(f"strategy {name!r} is unknown, expected one of {', '.join(STRATEGIES)}")
    try:
        return cls(**opts)
    except TypeError as exc:
        raise ConfigError(
            f"strategy {name!r} does not take options {sorted(opts)}: {exc}"
        ) from None


def infeasible_candidates(
    belief: Belief,
    truth: PartialTruth,
    feasible,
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
    targets = np.stack(np.unravel_index(cand, p.shape), axis=-1).astype(np.int64)
    ok = np.asarray(feasible(targets, approach_vectors(p, targets)), dtype=bool).reshape(-1)
    if not ok.any():
        return frozenset()
    return frozenset(int(x) for x in cand[~ok])


def strategy_targets(belief: Belief, exclude: ArrayLike = ()) -> NDArray[np.int64]:
    """Candidate target voxels (M, 3) for ``belief`` (for plots and tools)."""
    p, cand = candidate_targets(belief, frozenset(int(x) for x in np.asarray(exclude).reshape(-1)))
    return np.stack(np.unravel_index(cand, p.shape), axis=-1).astype(np.int64)
