"""Weight update: maximise a soft Jaccard over the partial truth (thesis 3.4, 4.2-4.3).

Over the observed voxels ``v`` (values ``o(v)`` in {0, 1}) and the combined
shape ``c(v) = sum_i w_i S_i(v)``:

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

:func:`lookahead_weights` runs the same annealed objective for many simulated
partial truths at once (the global-entropy strategies' look-ahead) with a
batched projected-gradient method instead of SLSQP; see its docstring.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.optimize import minimize
from scipy.special import expit

from core.belief import Belief, _check_mode
from core.errors import ConfigError, WeightError
from core.truth import PartialTruth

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


def check_step_size(step_size: float) -> float:
    s = float(step_size)
    if not (0.0 < s <= 1.0):
        raise ConfigError(f"step size {step_size!r} is out of range, expected a value in (0, 1]")
    return s


# ---------------------------------------------------------------------- objective
_Z_MAX = 40.0  # sigmoid(-40) = 4e-18: clipping the argument avoids subnormal arithmetic


def _sigmoid(k: float, c: NDArray[np.float64]) -> NDArray[np.float64]:
    """``sigmoid(k (c - 0.5))`` with the argument clipped to +-40 (changes r by < 5e-18)."""
    return expit(np.clip(k * (c - 0.5), -_Z_MAX, _Z_MAX))


def _value_and_grad(
    w: NDArray[np.float64],
    s_obs: NDArray[np.float64],
    observed: NDArray[np.float64],
    k: float,
    empty_const: int = 0,
) -> tuple[float, NDArray[np.float64]]:
    """Soft Jaccard and its gradient; ``empty_const`` extra observed-empty voxels
    where every hypothesis is 0 (their ``r = sigmoid(-k/2)`` is a constant in B)."""
    c = w @ s_obs
    r = _sigmoid(k, c)
    a = float(r @ observed)
    n1 = float(observed.sum())
    b = n1 + float(r @ (1.0 - observed)) + empty_const * float(_sigmoid(k, np.zeros(1))[0])
    if b <= 0.0:
        return 0.0, np.zeros_like(w)
    g = k * r * (1.0 - r) * (observed * b - (1.0 - observed) * a) / (b * b)
    return a / b, s_obs @ g


def _prepare(weights: ArrayLike, s_obs: ArrayLike, observed: ArrayLike):
    w = np.asarray(weights, dtype=float)
    s = np.asarray(s_obs, dtype=float)
    o = np.asarray(observed, dtype=float)
    if s.ndim != 2 or w.shape != (s.shape[0],) or o.shape != (s.shape[1],):
        raise WeightError(
            f"soft Jaccard needs weights (N,), s_obs (N, M), observed (M,); got {w.shape}, {s.shape}, {o.shape}"
        )
    return w, s, o


def soft_jaccard(
    weights: ArrayLike, s_obs: ArrayLike, observed: ArrayLike, k: float, mode: str | None = None
) -> float:
    """Soft Jaccard of the combined shape against observed values.

    Args:
        weights: (N,) weights.
        s_obs: (N, M) hypothesis values at the M observed voxels.
        observed: (M,) observed values, 0 or 1.
        k: sigmoid steepness.
        mode: weight mode; both modes combine without division, so it does not
            change the value (the modes differ in the optimiser's constraints).
    """
    if mode is not None:
        _check_mode(mode)
    return _value_and_grad(*_prepare(weights, s_obs, observed), float(k))[0]


def soft_jaccard_grad(
    weights: ArrayLike, s_obs: ArrayLike, observed: ArrayLike, k: float, mode: str | None = None
) -> NDArray[np.float64]:
    """Analytic gradient (N,) of :func:`soft_jaccard` with respect to the weights."""
    if mode is not None:
        _check_mode(mode)
    return _value_and_grad(*_prepare(weights, s_obs, observed), float(k))[1]


# ---------------------------------------------------------------------- SLSQP
def _slsqp(fun, x0, n_free, mode, fixed_sum, maxiter):
    """One SLSQP solve over ``n_free`` variables in [0, 1] (normalized: sum = 1 - fixed_sum)."""
    cons = []
    if mode == "normalized":
        ones = np.ones(n_free)
        target = 1.0 - fixed_sum
        cons = [{"type": "eq", "fun": lambda x: x.sum() - target, "jac": lambda x: ones}]
    res = minimize(
        fun,
        x0,
        jac=True if fun.__name__ == "fun_grad" else None,
        method="SLSQP",
        # normalized: w >= 0 and sum w = 1 already imply w <= 1, and SLSQP is
        # cheaper per iteration without the redundant upper bound rows
        bounds=[(0.0, None if mode == "normalized" else 1.0)] * n_free,
        constraints=cons,
        options={"maxiter": maxiter, "ftol": 1e-9},
    )
    return np.clip(res.x, 0.0, 1.0)


def _kkt_violators(w, g, free, mode, tol):
    """Fixed variables whose gradient says they should move into the interior."""
    fixed = ~free
    if mode == "normalized":
        inner = free & (w > 1e-9)
        lam = float(np.median(g[inner])) if inner.any() else float(g[free].max(initial=-np.inf))
        return fixed & (w <= 0.0) & (g > lam + tol)
    return fixed & (((w <= 0.0) & (g > tol)) | ((w >= 1.0) & (g < -tol)))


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
    stages: int = STAGES,
    k_start: float = K_START,
    k_end: float = K_END,
    gradient: str = "analytic",
    empty_const: int = 0,
    maxiter: int = 100,
    working_set: bool = True,
) -> NDArray[np.float64]:
    """Annealed SLSQP maximisation of the soft Jaccard from ``w0``; returns ``w_p``.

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
    _check_mode(mode)
    if gradient not in ("analytic", "finite-difference"):
        raise ConfigError(
            f"gradient {gradient!r} is unknown, expected 'analytic' or 'finite-difference'"
        )
    w = np.clip(np.asarray(w0, dtype=float).copy(), 0.0, 1.0)
    if observed.sum() == 0:
        return w
    n = w.shape[0]
    for k in anneal_schedule(stages, k_start, k_end):
        if gradient == "finite-difference" or not working_set:
            if gradient == "analytic":

                def fun_grad(x, k=k):
                    v, g = _value_and_grad(x, s_obs, observed, k, empty_const)
                    return -v, -g

                w = _slsqp(fun_grad, w, n, mode, 0.0, maxiter)
            else:

                def fun(x, k=k):
                    return -_value_and_grad(x, s_obs, observed, k, empty_const)[0]

                w = _slsqp(fun, w, n, mode, 0.0, maxiter)
            continue
        v, g = _value_and_grad(w, s_obs, observed, k, empty_const)
        tol = 1e-6 * max(1.0, float(np.abs(g).max()))
        free = (w > 0.0) & (w < 1.0)
        free |= _kkt_violators(w, g, free, mode, tol)
        for _ in range(n + 1):
            idx = np.flatnonzero(free)
            if idx.size == 0:
                break
            base = w.copy()

            def fun_grad(x, k=k, idx=idx, base=base):
                full = base.copy()
                full[idx] = x
                v, g = _value_and_grad(full, s_obs, observed, k, empty_const)
                return -v, -g[idx]

            w = base.copy()
            w[idx] = _slsqp(fun_grad, base[idx], idx.size, mode, float(base[~free].sum()), maxiter)
            w = _snap(w, mode)
            v, g = _value_and_grad(w, s_obs, observed, k, empty_const)
            tol = 1e-6 * max(1.0, float(np.abs(g).max()))
            viol = _kkt_violators(w, g, free, mode, tol)
            if not viol.any():
                break
            free |= viol
    if mode == "normalized":
        s = w.sum()
        w = w / s if s > 0 else np.asarray(w0, dtype=float)
    return w


def update_weights(
    belief: Belief,
    truth: PartialTruth,
    step_size: float = 1.0,
    stages: int = STAGES,
    k_start: float = K_START,
    k_end: float = K_END,
) -> Belief:
    """New belief whose weights maximise the soft Jaccard on the partial truth.

    ``w_new = w_old + step_size (w_p - w_old)``, ``w_p`` from the annealed SLSQP
    (module docstring). An empty partial truth, or one without an occupied
    voxel, leaves the weights unchanged.
    """
    step = check_step_size(step_size)
    if tuple(truth.shape) != tuple(belief.shape):
        from core.errors import GridError

        raise GridError(
            f"partial truth has shape {truth.shape}, expected the belief's {belief.shape}"
        )
    if len(truth) == 0:
        return belief.with_weights(belief.weights)
    s_obs = belief.flat_hypotheses[:, truth.indices].astype(np.float64)
    observed = truth.values
    w_old = belief.weights
    w_p = optimise_weights(w_old, s_obs, observed, belief.mode, stages, k_start, k_end)
    w_new = np.clip(w_old + step * (w_p - w_old), 0.0, 1.0)
    if w_new.sum() <= 0:  # cannot happen with a contact observed; keep the belief valid
        w_new = w_old
    return belief.with_weights(w_new)


# ---------------------------------------------------------------------- batched look-ahead
def project_simplex(v: NDArray[np.float64]) -> NDArray[np.float64]:
    """Euclidean projection of each row of ``v`` (C, N) onto the probability simplex."""
    n = v.shape[1]
    u = np.sort(v, axis=1)[:, ::-1]
    css = np.cumsum(u, axis=1)
    css -= 1.0
    # u_j - css_j / j > 0 holds for a prefix j = 1 .. rho + 1 (the support size)
    rho = np.count_nonzero(u * np.arange(1, n + 1) > css, axis=1) - 1
    theta = css[np.arange(v.shape[0]), rho] / (rho + 1)
    return np.maximum(v - theta[:, None], 0.0)


class LookaheadProblem:
    """Many simulated partial truths sharing one real partial truth.

    Scenario ``c`` observes the shared voxels (``s_shared`` (N, M), values
    ``o_shared`` (M,)) except those it re-observes (``keep[c]`` False), plus its
    own voxels: ``s_extra[c]`` (L, N) hypothesis values, ``o_extra[c]`` (L,)
    values, ``valid[c]`` (L,) padding mask. ``null0[c]`` / ``null1[c]`` count
    further observed-empty / observed-occupied voxels at which every hypothesis
    is 0: there ``c = 0`` for any weights, so each adds the constant
    ``r0 = sigmoid(-k/2)`` to the sums (exactly as if they were columns).
    """

    def __init__(self, s_shared, o_shared, keep, s_extra, o_extra, valid, null0=None, null1=None):
        c = s_extra.shape[0]
        self.s_shared = s_shared  # (N, M)
        self.s_shared_t = np.ascontiguousarray(s_shared.T)  # (M, N)
        self.s_extra = s_extra  # (C, L, N)
        kf = keep.astype(float)
        vf = valid.astype(float)
        # observed-occupied / observed-empty indicators of the columns (C, M + L):
        # the shared columns first, then the scenario's own
        self.o1 = np.concatenate([kf * o_shared[None, :], vf * o_extra], axis=1)
        self.o0 = np.concatenate([kf * (1.0 - o_shared[None, :]), vf * (1.0 - o_extra)], axis=1)
        self.null0 = np.zeros(c) if null0 is None else np.asarray(null0, dtype=float)
        self.null1 = np.zeros(c) if null1 is None else np.asarray(null1, dtype=float)
        self.n1 = self.o1.sum(axis=1) + self.null1

    def subset(self, rows: NDArray[np.int64]) -> LookaheadProblem:
        """The scenarios ``rows`` only (shared arrays are shared, per-row ones copied)."""
        new = object.__new__(LookaheadProblem)
        new.s_shared, new.s_shared_t = self.s_shared, self.s_shared_t
        for name in ("s_extra", "o1", "o0", "null0", "null1", "n1"):
            setattr(new, name, getattr(self, name)[rows])
        return new

    def combined(self, w: NDArray[np.float64]) -> NDArray[np.float64]:
        """Combined shape ``c`` (C, M + L) at every column for weight rows ``w`` (C, N)."""
        m = self.s_shared.shape[1]
        out = np.empty((w.shape[0], m + self.s_extra.shape[1]))
        np.matmul(w, self.s_shared, out=out[:, :m])
        # einsum's per-row dot products: ~3x faster than a stacked matmul of (L, N) @ (N, 1)
        np.einsum("cln,cn->cl", self.s_extra, w, out=out[:, m:])
        return out

    def value_and_grad(self, w: NDArray[np.float64], k: float):
        """Soft Jaccard (C,) and gradient (C, N) for weight rows ``w`` (C, N).

        ``r = sigmoid(k (c - 1/2))`` is evaluated as ``(1 + tanh(k (c - 1/2) / 2)) / 2``
        (the same function; a few times cheaper than ``expit``, absolute error ~1e-16).
        """
        return self.evaluate(w, k)[:2]

    def evaluate(self, w: NDArray[np.float64], k: float, c: NDArray[np.float64] | None = None):
        """``(J (C,), gradient (C, N), c (C, M + L))``; ``c`` may be passed in when known
        (the combined shape depends on ``w`` only, not on ``k``)."""
        c = self.combined(w) if c is None else c
        half = 0.5 * k
        r0 = 0.5 + 0.5 * np.tanh(-0.5 * half)
        r = _sigmoid_tanh(half, c.copy())
        a = (r * self.o1).sum(axis=1) + r0 * self.null1
        b = self.n1 + (r * self.o0).sum(axis=1) + r0 * self.null0
        b = np.maximum(b, 1e-300)
        j = a / b
        coef = self.o1 * b[:, None]
        coef -= self.o0 * a[:, None]
        coef *= (k / (b * b))[:, None]
        coef *= r * (1.0 - r)
        m = self.s_shared.shape[1]
        g = coef[:, :m] @ self.s_shared_t
        g += np.matmul(coef[:, None, m:], self.s_extra)[:, 0, :]
        return j, g, c

    def stall_bound(self, w: NDArray[np.float64], k: float, c: NDArray[np.float64] | None = None):
        """Bound ``G`` (C,) on ``max |dJ/dw|`` at ``w``, and ``min k |c - 1/2|`` (C,) over
        the informative voxels.

        ``|dJ/dw_n| <= sum_v k r_v (1 - r_v) / B <= sum_v k r_v (1 - r_v) / n1`` (hypothesis
        values <= 1, ``A <= B``, ``B >= n1``). Each term ``k s'(k delta)`` falls with ``k``
        once ``k |delta| >= 1.5434`` (the root of ``x tanh(x / 2) = 1``), so when the
        minimum is above that, the bound holds for every larger ``k`` at the same ``w``.
        """
        z = np.abs((self.combined(w) if c is None else c) - 0.5) * k
        informative = (self.o1 + self.o0) > 0
        t = 0.5 + 0.5 * np.tanh(-0.5 * z)  # sigmoid(-z) = min(r, 1 - r)
        g = np.where(informative, k * t * (1.0 - t), 0.0).sum(axis=1) / np.maximum(self.n1, 1e-300)
        zmin = np.where(informative, z, np.inf).min(axis=1, initial=np.inf)
        return g, zmin


def _sigmoid_tanh(half_k: float, c: NDArray[np.float64]) -> NDArray[np.float64]:
    """``sigmoid(k (c - 0.5))`` via ``tanh`` with ``half_k = k / 2``, in place on ``c``."""
    c -= 0.5
    c *= half_k
    np.tanh(c, out=c)
    c *= 0.5
    c += 0.5
    return c


def _project_rows(v: NDArray[np.float64], norm: bool) -> NDArray[np.float64]:
    """Rows of ``v`` onto the simplex (``norm``; rows summing to 1 already) or the box [0, 1].

    In normalized mode a trial row sums to 1 already (the step has zero mean),
    so only rows with a negative entry need the sort-based projection.
    """
    if not norm:
        return np.clip(v, 0.0, 1.0, out=v)
    neg = np.flatnonzero((v < 0.0).any(axis=1))
    if neg.size:
        v[neg] = project_simplex(v[neg])
    return v


def lookahead_weights(
    w0: NDArray[np.float64],
    problem: LookaheadProblem,
    mode: str,
    step_size: float = 1.0,
    stages: int = STAGES,
    k_start: float = K_START,
    k_end: float = K_END,
    iters: int = 4,
    eta0: float = 0.05,
    first_iters: int | None = None,
    gtol: float = 1e-6,
    ftol: float = 1e-9,
) -> NDArray[np.float64]:
    """Look-ahead weight update for every scenario of ``problem`` at once, (C, N).

    The look-ahead update (precisely): rows start at ``w0``; for each steepness
    ``k`` of the same geometric schedule as :func:`update_weights`, up to
    ``iters`` (``first_iters`` in the first stage, if given) steps of projected
    gradient ascent on the soft Jaccard, per row: direction ``d = g / max|g|``
    (in normalized mode ``g`` minus its mean; in unnormalized mode without the
    components that push a weight at a bound out of [0, 1]), trial
    ``w' = proj(w + eta d)`` (box [0, 1], or the simplex in normalized mode),
    accepted if ``J(w') >= J(w) - 1e-12``; ``eta`` (start ``eta0``) grows x1.5
    on acceptance and halves on rejection (within [1e-6, 1]), carried across
    stages. A row stops for the rest of the stage when

    * ``max|d|`` is below ``gtol`` (a full step would change J by < ``gtol eta``),
    * an accepted step raised J by less than ``ftol``, or
    * a step was rejected with ``eta`` already at its floor (every further
      trial would be the same rejected one).

    Finally ``w_new = w0 + step_size (w - w0)``, as a real touch blends.

    Rows are independent, so running one row at a time gives the same answer
    (up to round-off); stopped rows are dropped from the arithmetic.
    """
    c = problem.s_extra.shape[0]
    w = np.repeat(np.asarray(w0, dtype=float)[None, :], c, axis=0)
    eta = np.full(c, float(eta0))
    norm = mode == "normalized"
    active = problem.n1 > 0  # without an occupied voxel J == 0: nothing to do
    if not active.any():
        return w
    eta_min = 1e-6

    def direction(g, w):
        if norm:
            d = g - g.mean(axis=1, keepdims=True)
        else:  # projected gradient: components pushing out of the box are dropped
            d = np.where(((w <= 0.0) & (g < 0.0)) | ((w >= 1.0) & (g > 0.0)), 0.0, g)
        scale = np.maximum(d.max(axis=1), -d.min(axis=1))
        return d / np.where(scale > 0, scale, 1.0)[:, None], scale

    schedule = anneal_schedule(stages, k_start, k_end)
    n_stages = schedule.size
    cw = problem.combined(w)  # combined shape of every row's current weights
    for stage, k in enumerate(schedule):
        rows = np.flatnonzero(active)
        if rows.size == 0:
            break
        start = problem if rows.size == c else problem.subset(rows)
        j_all, g_all, c_all = start.evaluate(w[rows], k, cw[rows])
        d_all, scale0 = direction(g_all, w[rows])
        on = scale0 >= gtol
        idle = np.flatnonzero(~on)
        if idle.size and stage < n_stages - 1:
            # rows that provably stay put for the rest of the schedule leave for good
            bound, zmin = start.subset(idle).stall_bound(w[rows[idle]], k, c_all[idle])
            gone = (bound * (2.0 if norm else 1.0) < 0.5 * gtol) & (zmin >= 1.55)
            active[rows[idle[gone]]] = False
        live = rows[on]
        if live.size == 0:
            continue
        sub = problem if live.size == c else problem.subset(live)
        ws, es, j, d, cs = w[live], eta[live], j_all[on], d_all[on], c_all[on]
        n_it = iters if (stage > 0 or first_iters is None) else int(first_iters)
        stopped = np.zeros(live.size, dtype=bool)
        for it in range(n_it):
            trial = _project_rows(ws + es[:, None] * d, norm)
            jt, gt, ct = sub.evaluate(trial, k)
            # accept ties within round-off, so one row alone and in a batch agree
            acc = (jt >= j - 1e-12 * np.maximum(1.0, np.abs(j))) & ~stopped
            stopped |= (acc & (jt - j < ftol)) | (~acc & (es <= eta_min))
            dt, st = direction(gt, trial)
            stopped |= acc & (st < gtol)
            ws[acc] = trial[acc]
            d[acc] = dt[acc]
            cs[acc] = ct[acc]
            j = np.where(acc, jt, j)
            es = np.where(acc, es * 1.5, np.where(stopped, es, es * 0.5))
            np.clip(es, eta_min, 1.0, out=es)
            n_stop = int(stopped.sum())
            if n_stop == stopped.size:
                break
            if it == n_it - 1 or n_stop < max(16, stopped.size // 4):
                continue
            # drop the stopped rows (they keep their state for the rest of the stage)
            w[live[stopped]] = ws[stopped]
            eta[live[stopped]] = es[stopped]
            cw[live[stopped]] = cs[stopped]
            keep = np.flatnonzero(~stopped)
            live = live[keep]
            sub = sub.subset(keep)
            ws, es, j, d, cs = ws[keep], es[keep], j[keep], d[keep], cs[keep]
            stopped = stopped[keep]
        w[live] = ws
        eta[live] = es
        cw[live] = cs
    w_new = np.clip(w0[None, :] + float(step_size) * (w - w0[None, :]), 0.0, 1.0)
    return w_new
