"""Weight update: maximise a soft Jaccard over the partial truth (thesis 3.4, 4.2-4.3).

Over the observed voxels ``v`` (values ``o(v)`` in {0, 1}) and the combined
shape ``c(v) = sum_i w_i S_i(v)`` (the objective and its gradient are
:mod:`core.objective`'s):

    r(v) = sigmoid(k (c(v) - 0.5))
    J_soft = sum r o / sum (r + o - r o) = A / B,   A = sum_{o=1} r,  B = n_1 + sum_{o=0} r

with gradient ``dJ/dw_i = sum_v S_i(v) k r (1 - r) (o B - (1 - o) A) / B^2``.
The steepness ``k`` is annealed geometrically over ``stages`` (default 40) from
``k_start = 10`` to ``k_end = 7500``, each stage warm-started from the last
(the first from the current weights), with scipy's SLSQP, bounds [0, 1] and, in
normalized mode, the equality ``sum w = 1``. The result ``w_p`` is blended with
the old weights: ``w_new = w_old + step_size (w_p - w_old)``.

Without an occupied observed voxel ``A = 0`` identically, so the soft Jaccard
carries no information and the weights stay as they are.

The annealing is one :class:`Anneal` value (stages, ``k_start``, ``k_end``),
shared by the real update, the look-ahead and the strategies.

The batched look-ahead (:class:`LookaheadProblem`, :func:`lookahead_weights`,
:func:`project_simplex`) lives in :mod:`core.lookahead`. Importing those names
from ``core.optimise`` still works for one release (deprecated: import them
from :mod:`core.lookahead`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from core import slsqp
from core.belief import Belief, check_mode
from core.choices import UpdateMethod
from core.errors import ConfigError, GridError
from core.lazy import lazy_getattr
from core.least_change import (
    LeastChangeStatus,
    explained,
    least_change_weights,
    tempered_weights,
)
from core.objective import (
    SoftJaccard,
    soft_jaccard,
    soft_jaccard_grad,
    value_and_grad,
)
from core.truth import PartialTruth

if TYPE_CHECKING:  # the deprecated re-exports, resolved lazily by __getattr__ below
    from core.lookahead import LookaheadProblem, lookahead_weights, project_simplex

STAGES = 40
K_START = 10.0
K_END = 7500.0
STEP_SIZES = (1.0, 0.9, 0.8, 0.6, 0.4)  # the thesis's step sizes (others in (0, 1] work too)


def anneal_schedule(
    stages: int = STAGES, k_start: float = K_START, k_end: float = K_END
) -> NDArray[np.float64]:
    """Geometric steepness schedule ``k_1 = k_start ... k_stages = k_end``."""
    if int(stages) < 1:
        raise ConfigError(f"stages must be a positive integer, got {stages!r}")
    if not (k_start > 0 and k_end > 0):
        raise ConfigError(f"steepness must be positive, got k_start={k_start!r}, k_end={k_end!r}")
    return np.geomspace(float(k_start), float(k_end), int(stages))


@dataclass(frozen=True)
class Anneal:
    """The steepness annealing: ``stages`` values of ``k``, geometric from ``k_start`` to ``k_end``.

    The values are checked when the schedule is made (:meth:`schedule`).
    """

    stages: int = STAGES
    k_start: float = K_START
    k_end: float = K_END

    def schedule(self) -> NDArray[np.float64]:
        """The steepness of every stage, (stages,) (:func:`anneal_schedule`)."""
        return anneal_schedule(self.stages, self.k_start, self.k_end)


#: The thesis's annealing: 40 stages, k from 10 to 7500.
DEFAULT_ANNEAL = Anneal()


def check_step_size(step_size: float) -> float:
    """``step_size`` as a float in (0, 1], else a :class:`ConfigError`."""
    s = float(step_size)
    if not (0.0 < s <= 1.0):
        raise ConfigError(f"step size {step_size!r} is out of range, expected a value in (0, 1]")
    return s


# ---------------------------------------------------------------------- SLSQP
Objective = Callable[[NDArray[np.float64]], Any]


def _slsqp(
    fun: Objective,
    x0: NDArray[np.float64],
    *,
    jac: bool,
    n_free: int,
    mode: str,
    fixed_sum: float,
    maxiter: int,
) -> NDArray[np.float64]:
    """One SLSQP solve over ``n_free`` variables in [0, 1] (normalized: sum = 1 - fixed_sum);
    ``jac``: ``fun`` returns the value and its gradient, else the value only."""
    # scipy's SLSQP driven directly where the gradient is given (core.slsqp: minimize's
    # answer, bit for bit). normalized: w >= 0 and sum w = 1 already imply w <= 1, and SLSQP
    # is cheaper per iteration without the redundant upper bound rows
    x = slsqp.solve(
        fun,
        x0,
        upper=None if mode == "normalized" else 1.0,
        total=1.0 - fixed_sum if mode == "normalized" else None,
        maxiter=maxiter,
        ftol=1e-9,
        gradient=jac,
    )
    return np.clip(x, 0.0, 1.0)


def _kkt_violators(
    w: NDArray[np.float64],
    g: NDArray[np.float64],
    free: NDArray[np.bool_],
    mode: str,
    *,
    tol: float,
) -> NDArray[np.bool_]:
    """Fixed variables whose gradient says they should move into the interior."""
    fixed = ~free
    if mode == "normalized":
        inner = free & (w > 1e-9)
        lam = float(np.median(g[inner])) if inner.any() else float(g[free].max(initial=-np.inf))
        return fixed & (w <= 0.0) & (g > lam + tol)
    return fixed & (((w <= 0.0) & (g > tol)) | ((w >= 1.0) & (g < -tol)))


def kkt_release(
    w: NDArray[np.float64], g: NDArray[np.float64], free: NDArray[np.bool_], mode: str
) -> NDArray[np.bool_]:
    """:func:`_kkt_violators` at the tolerance every stage uses (1e-6 of the largest
    gradient component, at least 1e-6)."""
    return _kkt_violators(w, g, free, mode, tol=1e-6 * max(1.0, float(np.abs(g).max())))


def initial_free(w: NDArray[np.float64], g: NDArray[np.float64], mode: str) -> NDArray[np.bool_]:
    """A stage's first free weights: those off their bounds, and the fixed ones whose
    gradient ``g`` says they should move into the interior (:func:`kkt_release`)."""
    free = (w > 0.0) & (w < 1.0)
    return free | kkt_release(w, g, free, mode)


_SNAP_W = 1e-7  # SLSQP leaves weights a hair off their bounds; put them on it


def _snap(w: NDArray[np.float64], mode: str) -> NDArray[np.float64]:
    """Weights within 1e-7 of a bound onto the bound (normalized: rescaled to sum 1)."""
    w = np.where(w < _SNAP_W, 0.0, np.where(w > 1.0 - _SNAP_W, 1.0, w))
    if mode == "normalized" and w.sum() > 0:
        w = w / w.sum()
    return w


def optimise_weights(
    w0: ArrayLike,
    s_obs: NDArray[np.float64],
    observed: NDArray[np.float64],
    mode: str,
    *,
    anneal: Anneal = DEFAULT_ANNEAL,
    gradient: str = "analytic",
    empty_const: int = 0,
    maxiter: int = 100,
    working_set: bool = True,
) -> NDArray[np.float64]:
    """Annealed SLSQP maximisation of the soft Jaccard from ``w0``; returns ``w_p``.

    ``anneal`` gives the steepness schedule (default: :data:`DEFAULT_ANNEAL`).

    ``gradient="analytic"`` (default) gives SLSQP the analytic gradient; with
    ``working_set`` (default) each stage's SLSQP runs only over the weights
    that are not at a bound, or that the gradient's KKT test says should leave
    it (weights at 0 whose gradient exceeds the equality multiplier, normalized;
    at 0 with positive / at 1 with negative gradient, unnormalized). After the
    solve the KKT test is repeated on the fixed weights and violators are
    released until none is left, so every stage still ends at a KKT point of
    the full problem; SLSQP's cost per iteration grows steeply with the number
    of variables (its bound rows), so this is where the speed comes from.

    ``gradient="finite-difference"`` is the straightforward port of the
    thesis's fmincon call: SLSQP over all weights estimating the gradient by
    finite differences (the benchmark's reference).
    """
    check_mode(mode)
    if gradient not in ("analytic", "finite-difference"):
        raise ConfigError(
            f"gradient {gradient!r} is unknown, expected 'analytic' or 'finite-difference'"
        )
    w = np.clip(np.asarray(w0, dtype=float).copy(), 0.0, 1.0)
    if observed.sum() == 0:
        return w
    n = w.shape[0]
    soft = SoftJaccard(s_obs, observed, empty_const)  # value_and_grad, constants once
    for k in anneal.schedule():
        if gradient == "finite-difference" or not working_set:
            if gradient == "analytic":

                def fun_grad(
                    x: NDArray[np.float64], k: float = k
                ) -> tuple[float, NDArray[np.float64]]:
                    v, g = soft(x, k)
                    return -v, -g

                w = _slsqp(
                    fun_grad, w, jac=True, n_free=n, mode=mode, fixed_sum=0.0, maxiter=maxiter
                )
            else:

                def fun(x: NDArray[np.float64], k: float = k) -> float:
                    return -soft(x, k)[0]

                w = _slsqp(fun, w, jac=False, n_free=n, mode=mode, fixed_sum=0.0, maxiter=maxiter)
            continue
        v, g = soft(w, k)
        free = initial_free(w, g, mode)
        for _ in range(n + 1):
            idx = np.flatnonzero(free)
            if idx.size == 0:
                break
            base = w.copy()

            def fun_grad_free(
                x: NDArray[np.float64],
                k: float = k,
                idx: NDArray[np.int64] = idx,
                base: NDArray[np.float64] = base,
            ) -> tuple[float, NDArray[np.float64]]:
                full = base.copy()
                full[idx] = x
                v, g = soft(full, k)
                return -v, -g[idx]

            w = base.copy()
            w[idx] = _slsqp(
                fun_grad_free,
                base[idx],
                jac=True,
                n_free=idx.size,
                mode=mode,
                fixed_sum=float(base[~free].sum()),
                maxiter=maxiter,
            )
            w = _snap(w, mode)
            v, g = soft(w, k)
            viol = kkt_release(w, g, free, mode)
            if not viol.any():
                break
            free |= viol
    if mode == "normalized":
        s = w.sum()
        w = w / s if s > 0 else np.asarray(w0, dtype=float)
    return w


@dataclass(frozen=True)
class WeightUpdate:
    """A belief after an update and how the update ended.

    Attributes:
        belief: The new belief (the very same object when nothing moved).
        status: ``unchanged`` (the old weights already explained every observed
            voxel), ``explained`` (the new ones do), ``relaxed`` (no weights explain
            all; the rows that hold together are), ``kept`` (nothing found that
            explains more: the old weights stay). The thesis update has no guard:
            it is ``unchanged`` only when its weights did not move, else
            ``explained`` or ``relaxed`` by what its result explains.
    """

    belief: Belief
    status: str


def update_belief(
    belief: Belief,
    truth: PartialTruth,
    step_size: float = 1.0,
    *,
    method: UpdateMethod | str = UpdateMethod.LEAST_CHANGE,
    anneal: Anneal = DEFAULT_ANNEAL,
    evidence_step: float = 1.0,
    new_voxels: ArrayLike | None = None,
) -> WeightUpdate:
    """:func:`update_weights` with the update's status (:class:`WeightUpdate`).

    ``method="tempered"`` (with ``evidence_step`` > 0 and new voxels; else it is
    ``least-change``): the least change is taken from
    :func:`core.least_change.tempered_weights` of the touch's ``new_voxels`` (flat indices)
    instead of from the old weights, and kept only if it explains at least as many observed
    voxels as the old weights (else they stay, ``kept``). Its status is measured from the old
    weights: ``kept`` only when they stay; ``relaxed`` also when the tempered start is taken as
    it is because no weights explain more of the observations."""
    method = UpdateMethod(method)
    step = check_step_size(step_size)
    if tuple(truth.shape) != tuple(belief.shape):
        raise GridError(
            f"partial truth has shape {truth.shape}, expected the belief's {belief.shape}"
        )
    if len(truth) == 0:
        return WeightUpdate(belief.with_weights(belief.weights), LeastChangeStatus.UNCHANGED.value)
    s_obs = belief.flat_hypotheses[:, truth.indices].astype(np.float64)
    observed = truth.values
    w_old = belief.weights
    fresh = np.zeros(0, np.int64) if new_voxels is None else np.asarray(new_voxels, np.int64)
    start = w_old
    if method == UpdateMethod.TEMPERED and evidence_step > 0 and fresh.size:
        s_new = belief.flat_hypotheses[:, fresh]
        start = tempered_weights(w_old, s_new, truth.state[fresh] == 1, evidence_step, belief.mode)
    if start is not w_old:
        res = least_change_weights(s_obs.T, observed, start, mode=belief.mode)
        before = int(np.count_nonzero(explained(s_obs.T @ w_old, observed)))
        if res.explained_after < before or np.array_equal(res.weights, w_old):
            return WeightUpdate(belief, LeastChangeStatus.KEPT.value)
        w_p = res.weights
        # measured from the old weights: the tempered start explaining everything is an
        # ``explained`` update, and one kept as it is because no weights explain more of the
        # observations (it explains at least as many as the old weights) a ``relaxed`` one
        status = {
            LeastChangeStatus.UNCHANGED: LeastChangeStatus.EXPLAINED,
            LeastChangeStatus.KEPT: LeastChangeStatus.RELAXED,
        }.get(res.status, res.status).value
    elif method in (UpdateMethod.LEAST_CHANGE, UpdateMethod.TEMPERED):
        res = least_change_weights(s_obs.T, observed, w_old, mode=belief.mode)
        if res.status in (LeastChangeStatus.UNCHANGED, LeastChangeStatus.KEPT):
            return WeightUpdate(belief, res.status.value)  # no evidence, no change
        w_p = res.weights
        status = res.status.value
    else:
        w_p = optimise_weights(w_old, s_obs, observed, belief.mode, anneal=anneal)
        status = ""
    w_new = np.clip(w_old + step * (w_p - w_old), 0.0, 1.0)
    if w_new.sum() <= 0:  # cannot happen with a contact observed; keep the belief valid
        w_new = w_old
    new = belief.with_weights(w_new)
    if not status:
        if np.array_equal(new.weights, w_old):
            status = LeastChangeStatus.UNCHANGED.value
        else:
            ok = ((new.weights @ s_obs) >= 0.5) == (observed >= 0.5)
            status = (LeastChangeStatus.EXPLAINED if ok.all() else LeastChangeStatus.RELAXED).value
    return WeightUpdate(new, status)


def update_weights(
    belief: Belief,
    truth: PartialTruth,
    step_size: float = 1.0,
    *,
    method: UpdateMethod | str = UpdateMethod.LEAST_CHANGE,
    anneal: Anneal = DEFAULT_ANNEAL,
) -> Belief:
    """New belief whose weights fit the partial truth, by ``method``.

    ``w_new = w_old + step_size (w_p - w_old)``, with ``w_p`` from

    * ``"thesis"``: the annealed SLSQP on the soft Jaccard (module docstring)
      with the schedule ``anneal``; a partial truth without an occupied voxel
      leaves the weights unchanged;
    * ``"least-change"``: :func:`core.least_change.least_change_weights`, the
      weights closest to the old ones that explain the observations (unchanged
      when the old ones already do; never fewer observed voxels explained);
    * ``"tempered"``: the same here (no new voxels are given); :func:`update_belief`
      with ``new_voxels`` starts the least change from the tempered weights.

    An empty partial truth leaves the weights unchanged. :func:`update_belief`
    also says how the update ended.
    """
    return update_belief(belief, truth, step_size, method=method, anneal=anneal).belief


# ---------------------------------------------------------------------- moved names
#: Names that moved to :mod:`core.lookahead`; importable from here for one release.
_MOVED = {
    "LookaheadProblem": "core.lookahead",
    "lookahead_weights": "core.lookahead",
    "project_simplex": "core.lookahead",
}


#: the deprecated re-exports of :data:`_MOVED` (resolved on first use: no import cycle)
__getattr__ = lazy_getattr(__name__, _MOVED)


__all__ = [
    "DEFAULT_ANNEAL",
    "K_END",
    "K_START",
    "STAGES",
    "STEP_SIZES",
    "Anneal",
    "WeightUpdate",
    "LookaheadProblem",
    "anneal_schedule",
    "check_step_size",
    "lookahead_weights",
    "optimise_weights",
    "project_simplex",
    "soft_jaccard",
    "soft_jaccard_grad",
    "update_belief",
    "update_weights",
    "value_and_grad",
]
