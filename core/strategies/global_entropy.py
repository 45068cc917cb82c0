"""The global-entropy strategies: the touch that would leave the least uncertainty.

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

The look-ahead update (``lookahead="batched"``, the default) is
:func:`core.lookahead.lookahead_weights`: the same annealed soft Jaccard as the
real update, optimised for all candidates at once by a batched projected
gradient method (glued to the belief by :func:`lookahead_global_entropy`).
``lookahead="loop"`` runs exactly those semantics one candidate at a time (the
brute-force reference of the tests); ``lookahead="slsqp"`` is the thesis's
loop (per candidate: cast, full :func:`core.optimise.update_weights` with
SLSQP, ``H_all``), very slow. With ``update="least-change"`` the look-ahead is
exact instead (:func:`least_change_global_entropy`).

With ``score="line"`` both strategies simulate the outcomes the weighted
hypotheses predict instead (:mod:`core.lines`: each hypothesis's first voxel
``>= 0.5`` on the line, or a miss, with observed voxels and their neighbours
overriding every hypothesis), weighted by the weight mass predicting each, on
the ``shortlist`` (default 24) lines of largest information gain, and take the
lowest expected ``H_all``: a line only a minority of hypotheses predicts
differently still moves the least-change weights in that outcome, so nothing
is left to learn only when no two hypotheses predict different outcomes on a
line.

Ties (the same predicted ``H_all``) break by the larger weighted variance, then
the larger binned entropy. When no candidate's predicted ``H_all`` is below
today's, nothing is left to learn by the criterion (``Selection.informative``
is False). With ``P`` standing in for the ground truth, ``global-entropy``
under the least-change update is always in that state: a touch simulated on
``P`` is already explained by the current weights, so nothing would move.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from core.belief import Belief, frequency_weights
from core.choices import UpdateMethod
from core.errors import ConfigError
from core.least_change import least_change_weights
from core.lines import NEAR_RADIUS, LineCache, candidate_lines, check_radius
from core.lookahead import LookaheadProblem, lookahead_weights
from core.optimise import DEFAULT_ANNEAL, Anneal, check_step_size, update_weights
from core.probe import IdealProbe
from core.strategies.base import (
    DEFAULT_SCORE,
    Selection,
    Strategy,
    best_candidate,
    candidate_targets,
    check_score,
    make_selection,
    register,
)
from core.strategies.line_lookahead import select_line
from core.strategies.scenarios import Scenarios
from core.truth import PartialTruth

#: gradient steps per annealing stage / in the first stage of the batched look-ahead: with
#: 8 / 100 its choice is among the exact loop's top 3 in 13 of 14 measured states (4 / 50:
#: 12 of 14) at about 1.3x the time (bench/bench_lookahead.py)
ITERS = 8
FIRST_ITERS = 100
#: with ``score="line"``: the lines of largest information gain whose outcomes are simulated
SHORTLIST = 24
#: candidates the batched thesis look-ahead ranks best that are rescored exactly (the choice
#: is then made among them by the exact score; bench/bench_lookahead.py measures it)
REFINE = 6


def _encode_rows(scenarios: Scenarios) -> NDArray[np.int64]:
    """Order-free row codes (C, L) of scenario voxel sets for deduplication."""
    code = np.where(
        scenarios.valid,
        scenarios.flats * 2 + (scenarios.vals > 0.5),
        np.iinfo(np.int64).max,
    )
    return np.sort(code, axis=1)


def lookahead_global_entropy(
    belief: Belief,
    truth: PartialTruth,
    scenarios: Scenarios,
    *,
    step_size: float = 1.0,
    anneal: Anneal = DEFAULT_ANNEAL,
    iters: int = 4,
    dedup: bool = True,
    chunk: int = 256,
    first_iters: int | None = 50,
    ftol: float = 1e-9,
) -> NDArray[np.float64]:
    """``H_all`` (C,) after the look-ahead update for C simulated observations.

    Each scenario observes its voxels on top of ``truth`` (its values override).
    Identical scenarios are computed once (``dedup``); rows are processed in
    chunks of ``chunk``.
    """
    scenarios = Scenarios.of(scenarios.flats, scenarios.vals, scenarios.valid)
    flats, vals, valid = scenarios.flats, scenarios.vals, scenarios.valid
    c = flats.shape[0]
    if c == 0:
        return np.zeros(0)
    if dedup:
        codes = _encode_rows(scenarios)
        _, first, inverse = np.unique(codes, axis=0, return_index=True, return_inverse=True)
        h_u = lookahead_global_entropy(
            belief,
            truth,
            scenarios.take(first),
            step_size=step_size,
            anneal=anneal,
            iters=iters,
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
        problem = LookaheadProblem(
            s_shared=s_shared,
            o_shared=o_shared,
            keep=keep,
            s_extra=s_extra,
            o_extra=vp,
            valid=mp,
            null0=null0,
            null1=null1,
        )
        w = lookahead_weights(
            belief.weights,
            problem,
            belief.mode,
            step_size,
            anneal=anneal,
            iters=iters,
            first_iters=first_iters,
            ftol=ftol,
        )
        out[sel] = tables.global_entropy(frequency_weights(w))
    return out


def least_change_global_entropy(
    belief: Belief,
    truth: PartialTruth,
    scenarios: Scenarios,
    *,
    step_size: float = 1.0,
) -> NDArray[np.float64]:
    """``H_all`` (C,) after the least-change update for C simulated observations.

    Exactly the update a run with ``--update least-change`` applies
    (:func:`core.least_change.least_change_weights`, blended by ``step_size``),
    with each scenario's voxels observed on top of ``truth`` (its values
    override). A scenario the current weights already explain (with the
    partial truth) leaves them unchanged, so its ``H_all`` is today's without
    solving anything; only the others solve a QP. Identical scenarios are
    solved once.
    """
    c = len(scenarios)
    h_now = belief.global_entropy()
    out = np.full(c, h_now)
    if c == 0:
        return out
    combined = belief.combined().reshape(-1)
    explained_now = bool(np.all((combined[truth.indices] >= 0.5) == (truth.values >= 0.5)))
    seen = np.where(
        scenarios.valid, (combined[scenarios.flats] >= 0.5) == (scenarios.vals >= 0.5), True
    )
    todo = np.flatnonzero(~(seen.all(axis=1) & explained_now))
    if todo.size == 0:
        return out
    codes = _encode_rows(scenarios.take(todo))
    _, first, inverse = np.unique(codes, axis=0, return_index=True, return_inverse=True)
    flat_h = belief.flat_hypotheses
    s_truth = flat_h[:, truth.indices].T.astype(np.float64)  # (M, N) observed rows
    o_truth = truth.values
    pos = np.full(belief.size, -1, dtype=np.int64)
    pos[truth.indices] = np.arange(truth.indices.size)
    weights = np.empty((first.size, belief.n))
    for u, row in enumerate(todo[first]):  # one QP per distinct scenario that teaches something
        ok = scenarios.valid[row]
        f, v = scenarios.flats[row][ok], scenarios.vals[row][ok]
        keep = np.ones(o_truth.size, dtype=bool)
        again = pos[f]
        keep[again[again >= 0]] = False  # the scenario's value overrides (latest wins)
        res = least_change_weights(
            np.vstack([s_truth[keep], flat_h[:, f].T]),
            np.concatenate([o_truth[keep], v]),
            belief.weights,
            mode=belief.mode,
        )
        weights[u] = np.clip(belief.weights + step_size * (res.weights - belief.weights), 0.0, 1.0)
    h_u = belief.entropy_tables().global_entropy(frequency_weights(weights))
    out[todo] = h_u[inverse.reshape(-1)]
    return out


@register
class GlobalEntropyStrategy(Strategy):
    """Lowest ``H_all`` after a simulated touch on ``P`` (see module docstring).

    Options: ``step_size`` (look-ahead blend, default 1.0), ``update`` (the
    update simulated: ``"thesis"``, by the batched look-ahead, or
    ``"least-change"``, exactly; a run passes its own), ``anneal`` (the
    steepness schedule, :class:`core.optimise.Anneal`), ``iters`` /
    ``first_iters`` (gradient steps per stage / in the first stage of the
    batched look-ahead), ``lookahead`` in ``("batched", "loop", "slsqp")``,
    ``refine`` (with the batched thesis look-ahead: the ``refine`` candidates it
    ranks best are scored again by the thesis's exact loop, cast + full SLSQP
    update, and the choice is made among them by that score; 0 = off).
    """

    name = "global-entropy"
    LOOKAHEADS: tuple[str, ...] = ("batched", "loop", "slsqp")
    run_options = frozenset({"step_size", "update", "score"})
    #: with ``score="line"``: merge predicted contacts within one voxel into one outcome
    MERGE_OUTCOMES = True

    def __init__(
        self,
        *,
        step_size: float = 1.0,
        update: UpdateMethod | str = UpdateMethod.THESIS,
        anneal: Anneal = DEFAULT_ANNEAL,
        iters: int = ITERS,
        first_iters: int = FIRST_ITERS,
        lookahead: str = "batched",
        refine: int = REFINE,
        score: str = DEFAULT_SCORE,
        shortlist: int = SHORTLIST,
        radius: float = NEAR_RADIUS,
    ) -> None:
        self.score = check_score(score)
        if int(shortlist) < 1:
            raise ConfigError(f"shortlist must be a positive integer, got {shortlist!r}")
        self.shortlist = int(shortlist)
        self.radius = check_radius(radius)
        self._lines = LineCache()
        if lookahead not in self.LOOKAHEADS:
            raise ConfigError(
                f"lookahead {lookahead!r} is unknown, expected one of {self.LOOKAHEADS}"
            )
        if int(iters) < 1:
            raise ConfigError(f"iters must be a positive integer, got {iters!r}")
        if int(refine) < 0:
            raise ConfigError(f"refine must be >= 0 candidates, got {refine!r}")
        self.refine = int(refine)
        self.step_size = check_step_size(step_size)
        self.update = UpdateMethod(update)
        self.anneal = anneal
        self.iters = int(iters)
        self.first_iters = int(first_iters)
        self.lookahead = lookahead

    def _global_entropy(
        self, belief: Belief, truth: PartialTruth, scenarios: Scenarios, *, dedup: bool = True
    ) -> NDArray[np.float64]:
        """``H_all`` after this strategy's update for each scenario: the least-change
        update exactly, or the thesis update by the batched look-ahead."""
        if self.update in (UpdateMethod.LEAST_CHANGE, UpdateMethod.TEMPERED):
            # the tempered update is simulated by the least change from the old weights
            return least_change_global_entropy(belief, truth, scenarios, step_size=self.step_size)
        return lookahead_global_entropy(
            belief,
            truth,
            scenarios,
            step_size=self.step_size,
            anneal=self.anneal,
            iters=self.iters,
            dedup=dedup,
            first_iters=self.first_iters,
        )

    def simulate(
        self, p: NDArray[np.bool_], cand: NDArray[np.int64]
    ) -> tuple[NDArray[np.int64], NDArray[np.float64], Scenarios]:
        """Simulated observations of candidates on ``p``: targets (C, 3), approaches
        (C, 3) and one scenario per candidate."""
        lines = candidate_lines(p, cand)
        occ = p.reshape(-1)[lines.flats] & lines.valid
        first = np.where(occ.any(axis=1), np.argmax(occ, axis=1), -1)  # first P voxel, or -1
        pos = np.arange(lines.width)[None, :]
        last = np.where(first >= 0, first, lines.counts - 1)
        valid = pos <= last[:, None]
        vals = (pos == first[:, None]).astype(float)
        flats = np.where(valid, lines.flats, 0)
        return lines.targets, lines.approaches, Scenarios(flats, vals, valid)

    def _lookahead_one(
        self, belief: Belief, truth: PartialTruth, scenarios: Scenarios, i: int
    ) -> float:
        """The batched look-ahead run on scenario ``i`` alone (the reference loops)."""
        one = scenarios.take(slice(i, i + 1))
        return float(self._global_entropy(belief, truth, one, dedup=False)[0])

    def scores(
        self, belief: Belief, truth: PartialTruth, p: NDArray[np.bool_], cand: NDArray[np.int64]
    ) -> NDArray[np.float64]:
        """Predicted ``H_all`` (C,) for candidates ``cand`` with this strategy's look-ahead."""
        targets, a, scenarios = self.simulate(p, cand)
        if self.lookahead == "batched":
            return self._global_entropy(belief, truth, scenarios)
        out = np.empty(cand.size)
        if self.lookahead == "loop":  # reference loop: one candidate at a time
            for i in range(cand.size):
                out[i] = self._lookahead_one(belief, truth, scenarios, i)
            return out
        return self.exact_scores(belief, truth, p, targets, a)

    def exact_scores(
        self,
        belief: Belief,
        truth: PartialTruth,
        p: NDArray[np.bool_],
        targets: NDArray[np.int64],
        approaches: NDArray[np.float64],
    ) -> NDArray[np.float64]:
        """The thesis's loop (C,): for each line, cast on ``p``, the full SLSQP update, ``H_all``."""
        probe = IdealProbe(p)
        out = np.empty(len(targets))
        for i in range(len(targets)):
            t2 = truth.copy()
            t2.add(probe.touch(targets[i], approaches[i]))
            out[i] = update_weights(
                belief, t2, self.step_size, method="thesis", anneal=self.anneal
            ).global_entropy()
        return out

    def refined_scores(
        self,
        belief: Belief,
        truth: PartialTruth,
        p: NDArray[np.bool_],
        cand: NDArray[np.int64],
        h: NDArray[np.float64],
    ) -> NDArray[np.float64]:
        """``h`` with the ``refine`` best-ranked candidates rescored by :meth:`exact_scores`
        and every other candidate set to +inf (so the choice is made among the rescored);
        ``h`` itself where refinement does not apply (off, least-change, other look-aheads)."""
        if (
            self.refine < 1
            or self.lookahead != "batched"
            or self.update != UpdateMethod.THESIS
            or cand.size <= 1
        ):
            return h
        top = np.argsort(h, kind="stable")[: self.refine]
        targets, a, _ = self.simulate(p, cand[top])
        out = np.full(h.shape, np.inf)
        out[top] = self.exact_scores(belief, truth, p, targets, a)
        return out

    def select(
        self,
        belief: Belief,
        truth: PartialTruth,
        rng: np.random.Generator,
        *,
        exclude: frozenset[int] = frozenset(),
        ground_truth: NDArray[np.bool_] | None = None,
    ) -> Selection:
        p, cand = candidate_targets(belief, exclude, truth)
        if self.score == "line":
            return select_line(self, belief, truth, p, cand)
        h = self.refined_scores(belief, truth, p, cand, self.scores(belief, truth, p, cand))
        variance = belief.variance().reshape(-1)[cand]
        i = best_candidate(-h, variance, belief.entropy().reshape(-1)[cand])
        h_now = belief.global_entropy()
        informative = bool(h[i] < h_now - 1e-9 * max(1.0, h_now))
        return make_selection(p, int(cand[i]), score=float(h[i]), informative=informative)
