"""The soft Jaccard of a weighted combination against observed voxels, and its gradient.

Over the observed voxels ``v`` (values ``o(v)`` in {0, 1}) and the combined shape
``c(v) = sum_i w_i S_i(v)`` (thesis 4.2):

    r(v) = sigmoid(k (c(v) - 0.5))
    J_soft = sum r o / sum (r + o - r o) = A / B,   A = sum_{o=1} r,  B = n_1 + sum_{o=0} r

with gradient ``dJ/dw_i = sum_v S_i(v) k r (1 - r) (o B - (1 - o) A) / B^2``.
:mod:`core.optimise` maximises it; :class:`SoftJaccard` is the objective of one update,
its constants computed once.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.special import expit

from core.belief import check_mode
from core.errors import WeightError

_Z_MAX = 40.0  # sigmoid(-40) = 4e-18: clipping the argument avoids subnormal arithmetic


def _sigmoid(k: float, c: NDArray[np.float64]) -> NDArray[np.float64]:
    """``sigmoid(k (c - 0.5))`` with the argument clipped to +-40 (changes r by < 5e-18)."""
    return expit(np.clip(k * (c - 0.5), -_Z_MAX, _Z_MAX))


def value_and_grad(
    w: NDArray[np.float64],
    s_obs: NDArray[np.float64],
    observed: NDArray[np.float64],
    k: float,
    *,
    empty_const: int = 0,
) -> tuple[float, NDArray[np.float64]]:
    """Soft Jaccard and its gradient; ``empty_const`` extra observed-empty voxels
    where every hypothesis is 0 (their ``r = sigmoid(-k/2)`` is a constant in B)."""
    return SoftJaccard(s_obs, observed, empty_const)(w, k)


class SoftJaccard:
    """:func:`value_and_grad` of one problem with what does not change between evaluations
    computed once (``1 - o``, ``n_1``, the constant voxels' ``r`` per steepness): the same
    arithmetic, so the same bits, for the thousands of evaluations of one annealed update.

    Args:
        s_obs: (N, M) hypothesis values at the M observed voxels.
        observed: (M,) observed values, 0 or 1.
        empty_const: Extra observed-empty voxels where every hypothesis is 0.
    """

    def __init__(
        self, s_obs: NDArray[np.float64], observed: NDArray[np.float64], empty_const: int = 0
    ) -> None:
        self.s_obs = s_obs
        self.observed = observed
        self.not_observed = 1.0 - observed
        self.n1 = float(observed.sum())
        self.empty_const = empty_const
        self._r_empty: dict[float, float] = {}

    def __call__(self, w: NDArray[np.float64], k: float) -> tuple[float, NDArray[np.float64]]:
        """``(J_soft, dJ_soft / dw)`` at weights ``w`` (N,) and steepness ``k``."""
        r_empty = self._r_empty.get(k)
        if r_empty is None:
            r_empty = self._r_empty[k] = float(_sigmoid(k, np.zeros(1))[0])
        r = _sigmoid(k, w @ self.s_obs)
        a = float(r @ self.observed)
        b = self.n1 + float(r @ self.not_observed) + self.empty_const * r_empty
        if b <= 0.0:
            return 0.0, np.zeros_like(w)
        g = k * r * (1.0 - r) * (self.observed * b - self.not_observed * a) / (b * b)
        return a / b, self.s_obs @ g


def _prepare(
    weights: ArrayLike, s_obs: ArrayLike, observed: ArrayLike
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    w = np.asarray(weights, dtype=float)
    s = np.asarray(s_obs, dtype=float)
    o = np.asarray(observed, dtype=float)
    if s.ndim != 2 or w.shape != (s.shape[0],) or o.shape != (s.shape[1],):
        raise WeightError(
            f"soft Jaccard needs weights (N,), s_obs (N, M), observed (M,); got {w.shape}, {s.shape}, {o.shape}"
        )
    return w, s, o


def soft_jaccard(
    weights: ArrayLike,
    s_obs: ArrayLike,
    observed: ArrayLike,
    k: float,
    *,
    mode: str | None = None,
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
        check_mode(mode)
    return value_and_grad(*_prepare(weights, s_obs, observed), float(k))[0]


def soft_jaccard_grad(
    weights: ArrayLike,
    s_obs: ArrayLike,
    observed: ArrayLike,
    k: float,
    *,
    mode: str | None = None,
) -> NDArray[np.float64]:
    """Analytic gradient (N,) of :func:`soft_jaccard` with respect to the weights."""
    if mode is not None:
        check_mode(mode)
    return value_and_grad(*_prepare(weights, s_obs, observed), float(k))[1]
