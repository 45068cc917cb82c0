"""The oracle-weights bound's solver: the annealed soft-Jaccard path, evaluated cheaply.

:func:`core.optimise.optimise_weights` maximises the soft Jaccard (thesis 4.2)
by annealed SLSQP over a working set of free weights. Against the full ground
truth (every voxel observed, tens of thousands of columns) each evaluation of
``c = w S`` and ``S g`` costs ``2 N M`` multiply-adds, and the bound ran
thousands of them. :func:`anneal_starts` runs the same stages with the same
working-set and KKT rules. Its *exact* economies (:data:`EXACT`) change
nothing but the order of floating-point sums:

1. **Only the free weights vary** inside one solve, so the combined shape
   is ``c = c_fixed + x S_free`` and the gradient needs only ``S_free g``: the
   cost per evaluation is ``2 |free| M``.
2. **Saturated columns are constants.** The sigmoid's argument is clipped at
   +-40 (:func:`core.objective._sigmoid`); a column whose combined value cannot
   leave the clipped region for any feasible ``x`` (its range over the free
   weights' feasible set lies beyond ``0.5 +- 40 / k``) has ``r`` fixed to the
   last bit, so it enters ``A`` and ``B`` as a constant and its gradient (a
   factor ``r (1 - r) < 5e-18``) is dropped.
3. **Starts that meet share their path** (``merge_tol`` 0: identical weights).

The default economies (:data:`FAST`, what the bound uses) go further, and so
follow a slightly different path (the bound's value against the straightforward
solver on bundled objects and YCB scans in both weight modes: ``bench/bench_study.py``):

4. **Columns near the boundary.** A solve evaluates only the columns whose
   combined value lies within ``40 / k + near_margin`` of 0.5 at the solve's
   start; the others are clipped constants there. After the solve every other
   column is checked at the new weights: if one entered the unclipped band the
   solve is repeated from there with those columns added (the last attempt
   with every column the range test keeps), so no solve ends on an objective
   that ignores an unclipped column.
5. **Starts that come close share their path** (``merge_tol`` 1e-4): the
   belief's uniform weights and a random start reach the same weights to 1e-6
   after the first, smooth stage on most objects, and then follow one path.

Tried and not kept (same benchmark): single-precision products and L-BFGS-B for
the unnormalised box each saved 10-25% and moved the bound by up to 7e-3.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from core.belief import check_mode
from core.objective import _Z_MAX, _sigmoid
from core.optimise import (
    DEFAULT_ANNEAL,
    Anneal,
    _slsqp,
    _snap,
    initial_free,
    kkt_release,
)


@dataclass(frozen=True)
class Economies:
    """How :func:`anneal_starts` evaluates the annealed path (module docstring, items 3-5).

    Attributes:
        merge_tol: Two starts whose weights differ by at most this (max abs) after a
            stage follow one path from there.
        near_margin: Evaluate only the columns within ``40 / k + near_margin`` of 0.5
            (re-checked after every solve); ``None``: every column the range test keeps.
    """

    merge_tol: float = 1e-4
    near_margin: float | None = 0.05


#: the bound's solver (items 1-5). The annealed path is chaotic on some problems (on the
#: bundled cup, unnormalised, two starts 1e-12 apart after a stage end 0.012 apart in
#: Jaccard), so these economies can move the value there either way; measured on 24 bounds
#: (12 objects x 2 modes), all within 8e-4 of the straightforward solver's (bench/bench_study.py)
FAST = Economies()
#: the exact economies only (items 1-3): the straightforward solver's values to rounding
EXACT = Economies(merge_tol=0.0, near_margin=None)
#: attempts at a solve whose held columns entered the band; the last one takes every column
_NEAR_ATTEMPTS = 4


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


def _objective(
    k: float,
    s_act: NDArray[np.float64],
    c_act0: NDArray[np.float64],
    o_act: NDArray[np.float64],
    a_const: float,
    b_const: float,
) -> Callable[[NDArray[np.float64]], tuple[float, NDArray[np.float64]]]:
    """``-soft Jaccard`` and its gradient over the free weights ``x``, evaluated at the
    columns ``s_act`` (|free|, m) only; the other columns' ``r`` are in the constants."""
    not_o = 1.0 - o_act

    def fun_grad(x: NDArray[np.float64]) -> tuple[float, NDArray[np.float64]]:
        r = _sigmoid(k, c_act0 + x @ s_act)
        a = a_const + float(r @ o_act)
        b = b_const + float(r @ not_o)
        if b <= 0.0:
            return 0.0, np.zeros_like(x)
        gv = k * r * (1.0 - r) * (o_act * b - not_o * a) / (b * b)
        return -a / b, -(s_act @ gv)

    return fun_grad


def _stage(
    w: NDArray[np.float64],
    cols: _Columns,
    k: float,
    mode: str,
    maxiter: int,
    economies: Economies = EXACT,
) -> NDArray[np.float64]:
    """One annealing stage at steepness ``k`` from ``w`` (the rules of
    :func:`core.optimise.optimise_weights` with its working set)."""
    s, o = cols.s, cols.o
    n = w.shape[0]
    r_empty = float(_sigmoid(k, np.zeros(1))[0])
    band = _Z_MAX / k  # |c - 0.5| beyond this: r is clipped, a constant
    r_low = float(_sigmoid(k, np.full(1, 0.5 - 2 * band))[0])
    r_high = float(_sigmoid(k, np.full(1, 0.5 + 2 * band))[0])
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
        movable = ~((hi <= 0.5 - edge) | (lo >= 0.5 + edge))
        margin = economies.near_margin
        attempts = 1 if margin is None else _NEAR_ATTEMPTS
        near = movable if margin is None else movable & (np.abs(c_full - 0.5) < band + margin)
        x = base[idx]
        for attempt in range(attempts):
            if attempt == attempts - 1:
                near = movable
            # the held columns' r, at the solve's start (clipped: r_low or r_high exactly)
            held_low = ~near & (c_full < 0.5)
            held_high = ~near & (c_full >= 0.5)
            a_const = r_low * float(o[held_low].sum()) + r_high * float(o[held_high].sum())
            b_const = (
                cols.n1
                + r_low * float((1.0 - o[held_low]).sum())
                + r_high * float((1.0 - o[held_high]).sum())
                + cols.empty_const * r_empty
            )
            act = np.flatnonzero(near)
            fun_grad = _objective(
                k, np.ascontiguousarray(s_free[:, act]), c_fixed[act], o[act], a_const, b_const
            )
            x = _slsqp(fun_grad, x, jac=True, n_free=idx.size, mode=mode, fixed_sum=fixed_sum,
                       maxiter=maxiter)  # fmt: skip
            if attempt == attempts - 1:
                break
            c_new = c_fixed + x @ s_free
            entered = movable & ~near & (np.abs(c_new - 0.5) < band)
            if not entered.any():
                break
            # solve again from here with every column near the boundary at either point
            near = near | (movable & (np.abs(c_new - 0.5) < band + float(margin or 0.0)))
            c_full = c_new
        w = base.copy()
        w[idx] = x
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
    economies: Economies = FAST,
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
        economies: How the path is evaluated: :data:`FAST` (default) or :data:`EXACT`.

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
            ws[i] = _stage(ws[i], cols, float(k), mode, maxiter, economies)
        kept: list[int] = []
        for i in alive:
            twin = next(
                (j for j in kept if np.max(np.abs(ws[i] - ws[j])) <= economies.merge_tol), None
            )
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
