"""SLSQP over weights in a box, with an optional sum constraint, called without ``minimize``.

The weight updates and the oracle bound solve thousands of small SLSQP problems (a
quick study's thesis update: about 200 per run, ~100 variables each, a few iterations
each). ``scipy.optimize.minimize`` spends about three times the solver's own work on
each call (validating bounds and constraints, building a ``ScalarFunction`` with its
memoising wrappers, copying ``x`` on every evaluation). :func:`solve` drives the very
same solver, scipy's C port of Kraft's SLSQP (``scipy.optimize._slsqplib.slsqp``,
scipy 1.17), with the same state, workspace, start (``x0`` clipped to the box), the
same evaluations at the same points in the same order and the same stopping rule, so it
returns the same weights bit for bit (tested against ``minimize`` on random problems of
both kinds). On a scipy release it was not read from (:data:`TESTED_SCIPY`), where that
private entry point may be missing or take another form, :func:`solve` calls ``minimize``
itself: the same answer, only slower.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
import scipy
from numpy.typing import NDArray
from scipy.optimize import minimize

try:  # scipy >= 1.16: the C port, called with a state dict
    from scipy.optimize._slsqplib import slsqp as _c_slsqp
except ImportError:  # pragma: no cover - older scipy: its Fortran routine has another form
    _c_slsqp = None

#: scipy releases whose ``minimize`` this driver reproduces (its state dict, workspace and
#: evaluation rules read from 1.17.1); any other release takes the ``minimize`` path
TESTED_SCIPY = ((1, 17),)
DIRECT = _c_slsqp is not None and tuple(int(x) for x in scipy.__version__.split(".")[:2]) in (
    TESTED_SCIPY
)

#: ``fun_grad(x) -> (value, gradient)``: the objective to minimise and its gradient (n,)
#: (the value alone with ``gradient=False``)
FunGrad = Callable[[NDArray[np.float64]], Any]


def solve(
    fun_grad: FunGrad,
    x0: NDArray[np.float64],
    *,
    upper: float | None,
    total: float | None,
    maxiter: int,
    ftol: float,
    direct: bool = True,
    gradient: bool = True,
) -> NDArray[np.float64]:
    """Minimise ``fun_grad`` over ``0 <= x <= upper`` (``None``: no upper bound) and, with
    ``total``, ``sum x = total``; returns SLSQP's last iterate (not clipped).

    ``direct=False`` (or a scipy release outside :data:`TESTED_SCIPY`) calls
    ``scipy.optimize.minimize(method="SLSQP")`` with the same problem: the reference.
    ``gradient=False``: ``fun_grad`` returns the value only and ``minimize`` estimates the
    gradient by finite differences (always through ``minimize``: the thesis's fmincon port).
    """
    n = int(x0.size)
    if not direct or not DIRECT or not gradient:
        cons: list[dict[str, Any]] = []
        if total is not None:
            ones = np.ones(n)
            cons = [{"type": "eq", "fun": lambda x: x.sum() - total, "jac": lambda x: ones}]
        res = minimize(
            fun_grad,
            x0,
            jac=True if gradient else None,
            method="SLSQP",
            bounds=[(0.0, upper)] * n,
            constraints=cons,
            options={"maxiter": maxiter, "ftol": ftol},
        )
        return np.asarray(res.x, dtype=np.float64)
    x = np.clip(
        np.asarray(x0, dtype=np.float64).reshape(-1), 0.0, np.inf if upper is None else upper
    )
    xl = np.zeros(n)
    xu = np.full(n, np.nan if upper is None else float(upper))  # nan: no bound (the C code's rule)
    meq = m = 0 if total is None else 1
    buffer_size = n * (n + 1) // 2 + 3 * m * n - (m + 5 * n + 7) * meq + 9 * m + 8 * n * n
    buffer_size += 35 * n + meq * meq + 28 + 2 * n * (n + 1)  # no inequality rows: the top-up
    buffer = np.zeros(max(buffer_size, 1))
    indices = np.zeros(max(m + 2 * n + 2, 1), dtype=np.int32)
    mult = np.zeros(max(1, m + 2 * n + 2))
    c = np.zeros((max(1, m), n), order="F")
    d = np.zeros(max(1, m))
    if total is not None:
        c[0, :] = 1.0
        d[0] = x.sum() - total
    state: dict[str, Any] = {
        "acc": ftol, "alpha": 0.0, "f0": 0.0, "gs": 0.0, "h1": 0.0, "h2": 0.0, "h3": 0.0,
        "h4": 0.0, "t": 0.0, "t0": 0.0, "tol": 10.0 * ftol, "exact": 0, "inconsistent": 0,
        "reset": 0, "iter": 0, "itermax": int(maxiter), "line": 0, "m": m, "meq": meq,
        "mode": 0, "n": n,
    }  # fmt: skip
    # minimize evaluates once per distinct point (its ScalarFunction and MemoizeJac keep the
    # last point's value and gradient), takes the value when the solver asks for it (mode 1)
    # and the gradient when it asks for that (mode -1); so does this
    last = x.copy()
    f_last, g_last = fun_grad(last.copy())
    fx, g = f_last, np.atleast_1d(g_last)
    while True:
        _c_slsqp(state, fx, g, c, d, x, mult, xl, xu, buffer, indices)
        mode = state["mode"]
        if abs(mode) != 1:
            break
        if not np.array_equal(x, last):
            last = x.copy()
            f_last, g_last = fun_grad(last.copy())
        if mode == 1:
            fx = f_last
            if total is not None:
                d[0] = x.sum() - total
        else:
            g = np.atleast_1d(g_last)
    return x
