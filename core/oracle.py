"""The oracle-weights bound's solver: the annealed soft-Jaccard SLSQP, evaluated cheaply.

:func:`core.optimise.optimise_weights` maximises the soft Jaccard (thesis 4.2)
by annealed SLSQP over a working set of free weights. Against the full ground
truth (every voxel observed, tens of thousands of columns) each evaluation of
``c = w S`` and ``S g`` costs ``2 N M`` multiply-adds, and the bound ran
thousands of them. This module runs the same stages, the same working-set and
KKT rules and the same SLSQP calls, with three exact economies:

1. **Only the free weights vary** inside one SLSQP call, so the combined shape
   is ``c = c_fixed + x S_free`` and the gradient needs only ``S_free g``: the
   cost per evaluation is ``2 |free| M``.
2. **Saturated columns are constants.** The sigmoid's argument is clipped at
   +-40 (:func:`core.optimise._sigmoid`); a column whose combined value cannot
   leave the clipped region for any feasible ``x`` (its range over the free
   weights' feasible set lies beyond ``0.5 +- 40 / k``) has ``r`` fixed to the
   last bit, so it enters ``A`` and ``B`` as a constant and its gradient (a
   factor ``r (1 - r) < 5e-18``) is dropped. At high steepness most columns are.
3. **Starts that meet share their path.** All starts run stage by stage in
   lockstep; when two reach the same weights after a stage, they would follow
   the same path, so one is dropped (``merge_tol``, default exact equality).

The values differ from :func:`core.optimise.optimise_weights` only by the
order of floating-point sums (and by ``merge_tol``); the benchmark
``bench/bench_study.py`` checks the bound against the straightforward solver.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from core.belief import check_mode
from core.optimise import (
    _Z_MAX,
    DEFAULT_ANNEAL,
    Anneal,
    _sigmoid,
    _slsqp,
    _snap,
    initial_free,
    kkt_release,
)

#: two starts whose weights differ by at most this much (max abs) after a stage merge. Only
#: identical weights (0): the annealed path is chaotic on some problems (on the bundled cup,
#: unnormalised, two starts 1e-12 apart after a stage end 0.012 apart in Jaccard), so a merge
#: of merely close starts would drop an independent chance at a better end point.
MERGE_TOL = 0.0


@dataclass
class _Columns:
    """The hypotheses at the non-trivial columns and the truth there."""

    s: NDArray[np.float64]  # (N, M)
    o: NDArray[np.float64]  # (M,) 0 / 1
    empty_const: int  # observed-empty columns where every hypothesis is 0

    @property
    def n1(self) -> float:
        return float(self.o.sum())


def _gradient(
    c: NDArray[np.float64], cols: _Columns, k: float, r_empty: float
) -> NDArray[np.float64]:
    """Gradient (N,) of the soft Jaccard at combined shape ``c`` (M,), over the
    unsaturated columns only (a saturated column's factor ``r (1 - r)`` is < 5e-18)."""
    z = k * (c - 0.5)
    r = _sigmoid(k, c)
    a = float(r @ cols.o)
    b = cols.n1 + float(r.sum() - a) + cols.empty_const * r_empty
    if b <= 0.0:
        return np.zeros(cols.s.shape[0])
    unsat = np.abs(z) < _Z_MAX
    # most columns unsaturated: all of them (a view, no copy) beats a gather
    act = slice(None) if 2 * int(unsat.sum()) > unsat.size else np.flatnonzero(unsat)
    ra = r[act]
    oa = cols.o[act]
    gv = k * ra * (1.0 - ra) * (oa * b - (1.0 - oa) * a) / (b * b)
    return cols.s[:, act] @ gv


def _stage(
    w: NDArray[np.float64], cols: _Columns, k: float, mode: str, maxiter: int
) -> NDArray[np.float64]:
    """One annealing stage at steepness ``k`` from ``w`` (the rules of
    :func:`core.optimise.optimise_weights` with its working set)."""
    s, o = cols.s, cols.o
    n = w.shape[0]
    r_empty = float(_sigmoid(k, np.zeros(1))[0])
    band = _Z_MAX / k  # |c - 0.5| beyond this: r is clipped, a constant
    c_full = w @ s
    g = _gradient(c_full, cols, k, r_empty)
    free = initial_free(w, g, mode)
    for _ in range(n + 1):
        idx = np.flatnonzero(free)
        if idx.size == 0:
            break
        base = w.copy()
        fixed_sum = float(base[~free].sum())
        if mode == "normalized" and fixed_sum >= 1.0:
            # the fixed weights hold all the mass: the free ones can only be 0
            # (SLSQP returns exactly that); nothing can move
            w = base.copy()
            w[idx] = 0.0
            break
        s_free = s[idx]
        c_fixed = c_full - base[idx] @ s_free
        # the range of c over the free weights' feasible set
        if mode == "normalized":
            scale = 1.0 - fixed_sum
            lo = c_fixed + scale * s_free.min(axis=0)
            hi = c_fixed + scale * s_free.max(axis=0)
        else:
            lo = c_fixed
            hi = c_fixed + s_free.sum(axis=0)
        edge = band * (1.0 + 1e-9) + 1e-12  # a hair inside: rounding cannot unclip a column
        low = hi <= 0.5 - edge
        high = lo >= 0.5 + edge
        act = np.flatnonzero(~(low | high))
        r_low = float(_sigmoid(k, np.full(1, 0.5 - 2 * band))[0])
        r_high = float(_sigmoid(k, np.full(1, 0.5 + 2 * band))[0])
        # constants of A = sum_{o=1} r and of B = n1 + sum_{o=0} r from the saturated columns
        a_const = r_low * float(o[low].sum()) + r_high * float(o[high].sum())
        b_const = (
            cols.n1
            + r_low * float((1.0 - o[low]).sum())
            + r_high * float((1.0 - o[high]).sum())
            + cols.empty_const * r_empty
        )
        s_act = np.ascontiguousarray(s_free[:, act])
        c_act0 = c_fixed[act]
        o_act = o[act]
        not_o = 1.0 - o_act

        def fun_grad(
            x: NDArray[np.float64],
            k: float = k,
            s_act: NDArray[np.float64] = s_act,
            c_act0: NDArray[np.float64] = c_act0,
            o_act: NDArray[np.float64] = o_act,
            not_o: NDArray[np.float64] = not_o,
            a_const: float = a_const,
            b_const: float = b_const,
        ) -> tuple[float, NDArray[np.float64]]:
            r = _sigmoid(k, c_act0 + x @ s_act)
            a = a_const + float(r @ o_act)
            b = b_const + float(r @ not_o)
            if b <= 0.0:
                return 0.0, np.zeros_like(x)
            gv = k * r * (1.0 - r) * (o_act * b - not_o * a) / (b * b)
            return -a / b, -(s_act @ gv)

        w = base.copy()
        w[idx] = _slsqp(
            fun_grad,
            base[idx],
            jac=True,
            n_free=idx.size,
            mode=mode,
            fixed_sum=fixed_sum,
            maxiter=maxiter,
        )
        w = _snap(w, mode)
        c_full = c_fixed + w[idx] @ s_free
        g = _gradient(c_full, cols, k, r_empty)
        viol = kkt_release(w, g, free, mode)
        if not viol.any():
            break
        free |= viol
    return w


def anneal_starts(
    starts: list[NDArray[np.float64]],
    s: NDArray[np.float64],
    observed: NDArray[np.float64],
    mode: str,
    *,
    anneal: Anneal = DEFAULT_ANNEAL,
    empty_const: int = 0,
    maxiter: int = 100,
    merge_tol: float = MERGE_TOL,
) -> list[NDArray[np.float64]]:
    """Annealed soft-Jaccard maximisation from every start (weights (N,) each).

    Args:
        starts: Starting weights, each (N,) in the mode's feasible set.
        s: (N, M) hypothesis values at the M columns (voxels).
        observed: (M,) the truth there, 0 or 1.
        mode: ``normalized`` or ``unnormalized``.
        anneal: The steepness schedule.
        empty_const: Extra truth-empty columns where every hypothesis is 0.
        maxiter: SLSQP iterations per call.
        merge_tol: Starts closer than this (max abs) after a stage merge.

    Returns:
        The final weights of every start, in order (merged starts share theirs).
    """
    mode = check_mode(mode)
    cols = _Columns(np.asarray(s, dtype=np.float64), np.asarray(observed, dtype=np.float64),
                    int(empty_const))  # fmt: skip
    ws = [np.clip(np.asarray(w0, dtype=float).copy(), 0.0, 1.0) for w0 in starts]
    if cols.n1 == 0:
        return ws
    owner = list(range(len(ws)))  # start i follows the path of start owner[i]
    alive = sorted(set(owner))
    for k in anneal.schedule():
        for i in alive:
            ws[i] = _stage(ws[i], cols, float(k), mode, maxiter)
        kept: list[int] = []
        for i in alive:
            twin = next((j for j in kept if np.max(np.abs(ws[i] - ws[j])) <= merge_tol), None)
            if twin is None:
                kept.append(i)
            else:
                owner = [twin if o == i else o for o in owner]
        alive = kept
    out = []
    for i in range(len(ws)):
        w = ws[owner[i]]
        if mode == "normalized":
            total = w.sum()
            w = w / total if total > 0 else np.clip(np.asarray(starts[i], dtype=float), 0, 1)
        out.append(w)
    return out
