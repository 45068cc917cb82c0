"""core.slsqp: scipy's SLSQP driven directly gives minimize's answer bit for bit."""

from __future__ import annotations

import numpy as np
import pytest
import scipy

from core import slsqp
from core.objective import SoftJaccard


def _problem(seed: int) -> tuple[slsqp.FunGrad, int]:
    rng = np.random.default_rng(seed)
    n, m = int(rng.integers(2, 50)), int(rng.integers(5, 300))
    s = (rng.random((n, m)) < rng.random()).astype(float)
    o = (rng.random(m) < 0.5).astype(float)
    soft = SoftJaccard(s, o, 0)
    k = float(rng.choice([10.0, 100.0, 1000.0, 7500.0]))

    def fun_grad(x: np.ndarray) -> tuple[float, np.ndarray]:
        v, g = soft(x, k)
        return -v, -g

    return fun_grad, n


@pytest.mark.parametrize("seed", range(40))
@pytest.mark.parametrize("kind", ["box", "sum"])
def test_direct_slsqp_is_minimize_bit_for_bit(seed: int, kind: str) -> None:
    fun_grad, n = _problem(seed)
    rng = np.random.default_rng(1000 + seed)
    x0 = rng.random(n)
    if kind == "sum":  # the normalized update: w >= 0, sum w = total (a working set's share)
        total = float(rng.choice([1.0, 0.6]))
        x0 *= total / x0.sum()
        kw: dict = {"upper": None, "total": total}
    else:  # the unnormalized update: 0 <= w <= 1
        x0[0] = 1.3  # outside the box: both clip the start the same way
        kw = {"upper": 1.0, "total": None}
    a = slsqp.solve(fun_grad, x0, maxiter=100, ftol=1e-9, **kw)
    b = slsqp.solve(fun_grad, x0, maxiter=100, ftol=1e-9, direct=False, **kw)
    assert np.array_equal(a, b)
    assert np.all(a >= -1e-12)
    if kind == "sum":
        assert a.sum() == pytest.approx(kw["total"], abs=1e-5)  # SLSQP's own tolerance
    else:
        assert np.all(a <= 1.0 + 1e-12)


def test_direct_slsqp_finds_a_known_optimum() -> None:
    """min (x0 - 2)^2 + (x1 - 0.3)^2 + (x2 + 1)^2 on [0, 1]^3: x = (1, 0.3, 0), exactly
    where the box binds; for c = (0.8, 0.5, -1) with sum x = 1 (x >= 0): the projection onto
    the simplex, (0.65, 0.35, 0)."""
    c = np.array([2.0, 0.3, -1.0])

    def fun_grad(x: np.ndarray) -> tuple[float, np.ndarray]:
        return float(((x - c) ** 2).sum()), 2 * (x - c)

    x = slsqp.solve(fun_grad, np.full(3, 0.5), upper=1.0, total=None, maxiter=100, ftol=1e-12)
    np.testing.assert_allclose(x, [1.0, 0.3, 0.0], atol=1e-8)
    c[:] = [0.8, 0.5, -1.0]
    x = slsqp.solve(fun_grad, np.full(3, 1 / 3), upper=None, total=1.0, maxiter=100, ftol=1e-12)
    np.testing.assert_allclose(x, [0.65, 0.35, 0.0], atol=1e-8)


def test_the_direct_path_does_not_call_minimize(monkeypatch) -> None:
    """Where the driver applies (this scipy is one it was read from), ``minimize`` is never
    called, so the bit-for-bit test above compares two different code paths."""
    if not slsqp.DIRECT:
        pytest.skip(f"scipy {scipy.__version__} is not in core.slsqp.TESTED_SCIPY")

    def refuse(*args, **kwargs):
        raise AssertionError("minimize was called")

    monkeypatch.setattr(slsqp, "minimize", refuse)
    fun_grad, n = _problem(3)
    x = slsqp.solve(fun_grad, np.full(n, 1.0 / n), upper=None, total=1.0, maxiter=50, ftol=1e-9)
    assert x.shape == (n,)
    with pytest.raises(AssertionError, match="minimize was called"):
        slsqp.solve(fun_grad, np.full(n, 0.5), upper=1.0, total=None, maxiter=50, ftol=1e-9,
                    direct=False)  # fmt: skip
