"""The batched look-ahead: the weight update for many simulated partial truths at once.

The global-entropy strategies ask, for every candidate touch, what the weights
would be after it. :func:`lookahead_weights` answers for all candidates at
once: the same annealed soft Jaccard as :func:`core.optimise.update_weights`
(the same :class:`core.optimise.Anneal` schedule), maximised by a batched
projected-gradient method instead of SLSQP. A :class:`LookaheadProblem` holds
the simulated partial truths; :func:`project_simplex` is its projection.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from core.optimise import DEFAULT_ANNEAL, Anneal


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

    def __init__(
        self,
        *,
        s_shared: NDArray[np.float64],
        o_shared: NDArray[np.float64],
        keep: NDArray[np.bool_],
        s_extra: NDArray[np.float64],
        o_extra: NDArray[np.float64],
        valid: NDArray[np.bool_],
        null0: ArrayLike | None = None,
        null1: ArrayLike | None = None,
    ) -> None:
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

    def value_and_grad(
        self, w: NDArray[np.float64], k: float
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Soft Jaccard (C,) and gradient (C, N) for weight rows ``w`` (C, N).

        ``r = sigmoid(k (c - 1/2))`` is evaluated as ``(1 + tanh(k (c - 1/2) / 2)) / 2``
        (the same function; a few times cheaper than ``expit``, absolute error ~1e-16).
        """
        j, g, _ = self.evaluate(w, k)
        return j, g

    def evaluate(
        self, w: NDArray[np.float64], k: float, c: NDArray[np.float64] | None = None
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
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

    def stall_bound(
        self, w: NDArray[np.float64], k: float, c: NDArray[np.float64] | None = None
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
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
    *,
    anneal: Anneal = DEFAULT_ANNEAL,
    iters: int = 4,
    eta0: float = 0.05,
    first_iters: int | None = None,
    gtol: float = 1e-6,
    ftol: float = 1e-9,
) -> NDArray[np.float64]:
    """Look-ahead weight update for every scenario of ``problem`` at once, (C, N).

    The look-ahead update (precisely): rows start at ``w0``; for each steepness
    ``k`` of the schedule ``anneal`` (as :func:`core.optimise.update_weights`), up to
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

    def direction(
        g: NDArray[np.float64], w: NDArray[np.float64]
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        if norm:
            d = g - g.mean(axis=1, keepdims=True)
        else:  # projected gradient: components pushing out of the box are dropped
            d = np.where(((w <= 0.0) & (g < 0.0)) | ((w >= 1.0) & (g > 0.0)), 0.0, g)
        scale = np.maximum(d.max(axis=1), -d.min(axis=1))
        return d / np.where(scale > 0, scale, 1.0)[:, None], scale

    schedule = anneal.schedule()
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
