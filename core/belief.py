"""The belief: N voxel hypotheses and their weights (thesis section 3.1).

Combined shape ``c(v) = sum_i w_i S_i(v)`` in both weight modes (DESIGN: eq. 7
as printed divides by ``sum w``, which would make the modes identical; the
thesis's own union example only holds without the division):

* ``"normalized"``: ``w_i`` in [0, 1] and ``sum w = 1`` (weights passed in are
  rescaled to sum 1);
* ``"unnormalized"``: each ``w_i`` in [0, 1], no constraint on the sum.

The per-voxel metrics treat the weights as frequency weights,
``p_i = w_i / sum w``: weighted mean and variance (eq. 9) and the binned entropy
(eqs. 11-12) with three bins ``[0, 1/3)``, ``[1/3, 2/3)``, ``[2/3, 1]`` in bits
(``bins`` equal bins on request).

How to read unnormalised weights (DESIGN): ``w_i`` is how much hypothesis ``i``
contributes to the object, each on its own scale, so the projected shape
``c >= 0.5`` of three hypotheses at weight 1 is their union; the metrics ask a
different question, how much the weighted hypotheses *disagree* at a voxel,
which does not depend on the weights' common scale (``p``), so both read the
same weights. What made unnormalised mode misleading was the thesis update
inflating every weight without evidence (after 10 touches on the 14 bundled
objects x 3 seeds: median ``sum w`` 5.1, up to 40); the least-change update
moves the weights only as far as the evidence requires (median 1.10, at most
4.9), so ``c`` stays a blend of the hypotheses the touches support.

Everything is vectorised over a ``(N, V)`` view of the hypotheses (``V`` voxels):
a metric is a couple of matrix-vector products, never a loop over voxels.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from core.choices import WeightMode, values
from core.errors import ConfigError, HypothesisError, WeightError

#: The weight modes' names, in :class:`core.choices.WeightMode` order.
MODES: tuple[str, ...] = values(WeightMode)

_ACCEPTED_DTYPES = (np.float16, np.float32, np.float64, np.bool_)

#: bins of the binned entropy (thesis: "empty", "uncertain", "full")
BINS = 3
#: bin edges of the thesis's 3-bin entropy
BIN_EDGES = (1.0 / 3.0, 2.0 / 3.0)


def bin_edges(bins: int) -> tuple[float, ...]:
    """Inner edges ``k / bins`` (k = 1 .. bins-1) of ``bins`` equal bins on [0, 1]."""
    return BIN_EDGES if int(bins) == 3 else tuple(k / int(bins) for k in range(1, int(bins)))


def check_mode(mode: str) -> str:
    """``mode`` if it is a :class:`core.choices.WeightMode` value, else a :class:`ConfigError`."""
    if mode not in MODES:
        raise ConfigError(f"weight mode {mode!r} is unknown, expected one of {MODES}")
    return mode


def validate_hypotheses(hypotheses: ArrayLike) -> NDArray[np.float32]:
    """Check an ``(N, R, R, R)`` hypothesis array and return it as float32.

    Raises:
        HypothesisError: wrong number of dimensions, an empty axis, a dtype other
            than float16/32/64 or bool, NaN/inf, or values outside [0, 1].
    """
    h = np.asarray(hypotheses)
    if h.ndim != 4:
        raise HypothesisError(f"hypotheses must be a 4-d array (N, R, R, R), got shape {h.shape}")
    if min(h.shape) < 1:
        raise HypothesisError(f"hypotheses must have no empty axis, got shape {h.shape}")
    if h.dtype.type not in _ACCEPTED_DTYPES:
        raise HypothesisError(
            f"hypotheses have dtype {h.dtype}, expected float16, float32, float64 or bool"
        )
    h = h.astype(np.float32, copy=False)
    if not np.all(np.isfinite(h)):
        bad = int(np.count_nonzero(~np.isfinite(h)))
        raise HypothesisError(f"hypotheses contain {bad} NaN/inf values, expected values in [0, 1]")
    lo, hi = float(h.min()), float(h.max())
    if lo < 0.0 or hi > 1.0:
        raise HypothesisError(f"hypotheses range over [{lo:g}, {hi:g}], expected values in [0, 1]")
    return h


def validate_weights(weights: ArrayLike, n: int, mode: str) -> NDArray[np.float64]:
    """Check an ``(N,)`` weight vector; in normalized mode rescale it to sum 1.

    Raises:
        WeightError: wrong shape, NaN/inf, values outside [0, 1], or all zero.
    """
    w = np.asarray(weights, dtype=float)
    if w.shape != (n,):
        raise WeightError(f"weights have shape {w.shape}, expected ({n},) for {n} hypotheses")
    if not np.all(np.isfinite(w)):
        raise WeightError(
            f"weights contain NaN/inf ({w[~np.isfinite(w)][:3].tolist()}...), expected values in [0, 1]"
        )
    lo, hi = float(w.min()), float(w.max())
    if lo < 0.0 or hi > 1.0:
        raise WeightError(f"weights range over [{lo:g}, {hi:g}], expected values in [0, 1]")
    total = float(w.sum())
    if total <= 0.0:
        raise WeightError("weights are all zero, expected at least one positive weight")
    if mode == "normalized":
        w = w / total
    return w


#: the products' column count is padded to a multiple of this (zero columns), so that
#: the matrix-vector products run the BLAS kernel's full-width path on every column, the
#: same arithmetic per column as on the whole grid (whose size, e.g. 40^3, is such a multiple)
_COLUMN_BLOCK = 64


@dataclass(frozen=True)
class _Columns:
    """The hypotheses' columns that the weighted products need (the combined shape, the
    variance): those where they differ (``varying``), then one where every hypothesis is
    exactly 1 (its value is every such voxel's, ``ones``), then zero columns to a multiple
    of :data:`_COLUMN_BLOCK`. Where every hypothesis is exactly 0 a product is 0."""

    varying: NDArray[np.int64]  # (V1,) flat voxels
    ones: NDArray[np.int64]  # (V2,) flat voxels where every S_i = 1
    values: NDArray[np.float64]  # (N, W) S at the columns
    squares: NDArray[np.float64]  # (N, W) S^2 there

    @classmethod
    def build(cls, s: NDArray[np.floating[Any]]) -> _Columns:
        """From the (N, V) hypotheses (float32 or float64; the columns kept as float64)."""
        lo, hi = s.min(axis=0), s.max(axis=0)
        ones = np.flatnonzero(lo == 1.0)
        varying = np.flatnonzero(~((lo == 1.0) | (hi == 0.0)))
        cols = np.concatenate([varying, ones[:1]])
        width = -(-max(cols.size, 1) // _COLUMN_BLOCK) * _COLUMN_BLOCK
        zeros = np.flatnonzero(hi == 0.0)
        if zeros.size:  # pad with an all-zero voxel's column: one gather, no second copy
            pad = np.full(width - cols.size, zeros[0], dtype=np.int64)
            values = np.take(s, np.concatenate([cols, pad]), axis=1).astype(np.float64)
        else:
            values = np.zeros((s.shape[0], width))
            values[:, : cols.size] = np.take(s, cols, axis=1)
        return cls(varying, ones, values, np.square(values))


class Belief:
    """Hypotheses ``(N, R, R, R)`` float32 in [0, 1] plus weights ``(N,)``.

    A belief is immutable in use: :meth:`with_weights` returns a new belief that
    shares the hypothesis array (and the cached entropy tables) with this one.

    Args:
        hypotheses: ``(N, R, R, R)`` float16/32/64 or bool in [0, 1].
        weights: ``(N,)`` in [0, 1]; default ``1/N`` each.
        mode: ``"normalized"`` or ``"unnormalized"`` (see module docstring).
    """

    def __init__(
        self,
        hypotheses: ArrayLike,
        weights: ArrayLike | None = None,
        mode: str = "normalized",
    ) -> None:
        self.mode = check_mode(mode)
        self.hypotheses = validate_hypotheses(hypotheses)
        n = self.hypotheses.shape[0]
        self.weights = validate_weights(
            np.full(n, 1.0 / n) if weights is None else weights, n, mode
        )
        # key -> (table, the function of the belief that built it)
        self._cache: dict[str, tuple[Any, Callable[[Belief], Any]]] = {}
        self._combined: tuple[bytes, NDArray[np.float64]] | None = None

    # ------------------------------------------------------------------ construction
    def with_weights(self, weights: ArrayLike) -> Belief:
        """A new belief with the same hypotheses (shared, not copied) and new weights."""
        new = object.__new__(Belief)
        new.mode = self.mode
        new.hypotheses = self.hypotheses
        new.weights = validate_weights(weights, self.n, self.mode)
        new._cache = self._cache  # weight-independent tables only
        new._combined = None
        return new

    def with_hypotheses(self, hypotheses: NDArray[np.float32]) -> Belief:
        """A new belief with the same weights and mode and other hypotheses of the same shape,
        float32 and already in [0, 1] (:func:`core.warp.shift_toward`'s output: it clips);
        their weight-independent tables are built afresh when asked for, or at once with
        :meth:`build_tables`. Skips :func:`validate_hypotheses`' scan of every value (about
        8 ms at N = 100, R = 40)."""
        h = np.asarray(hypotheses)
        if h.shape != self.hypotheses.shape or h.dtype != np.float32:
            raise HypothesisError(
                f"hypotheses of shape {h.shape} and dtype {h.dtype}, expected "
                f"{self.hypotheses.shape} float32 like the belief's"
            )
        new = object.__new__(Belief)
        new.mode = self.mode
        new.hypotheses = h
        # as the constructor takes them (normalised again: the same bits as Belief(h, w, mode))
        new.weights = validate_weights(self.weights, self.n, self.mode)
        new._cache = {}
        new._combined = None
        return new

    def table_builders(self) -> list[tuple[str, Callable[[Belief], Any]]]:
        """The weight-independent tables this belief has built, in the order it built them,
        each with the function that built it (:meth:`cached`)."""
        return [(key, compute) for key, (_, compute) in self._cache.items()]

    def build_tables(self, builders: list[tuple[str, Callable[[Belief], Any]]]) -> None:
        """Build these tables now (another belief's :meth:`table_builders`; ones already
        built are kept): the same computations, so the same bits, as when asked for later.
        The exploration loop builds after a warp the tables the belief before it had used,
        so changing the hypotheses costs the update (``update_s``), not the next choice
        (``select_s``) or the metrics (``metrics_s``)."""
        for key, compute in builders:
            self.cached(key, compute)

    # ------------------------------------------------------------------ shape
    @property
    def n(self) -> int:
        """Number of hypotheses."""
        return int(self.hypotheses.shape[0])

    @property
    def shape(self) -> tuple[int, int, int]:
        """Voxel shape of the grid."""
        return tuple(int(s) for s in self.hypotheses.shape[1:])  # type: ignore[return-value]

    @property
    def size(self) -> int:
        """Number of voxels V."""
        return int(np.prod(self.shape))

    @property
    def flat_hypotheses(self) -> NDArray[np.float32]:
        """A ``(N, V)`` view of the hypotheses (C-order flat voxel index)."""
        return self.hypotheses.reshape(self.n, -1)

    @property
    def p(self) -> NDArray[np.float64]:
        """Frequency weights ``p = w / sum w`` (N,)."""
        return self.weights / self.weights.sum()

    # ------------------------------------------------------------------ shapes
    def cached(self, key: str, compute: Callable[[Belief], Any]) -> Any:
        """``compute(self)`` once per hypothesis array: a weight-independent table, kept in
        the cache that every belief of these hypotheses shares (:meth:`with_weights`), with
        the function that built it (:meth:`table_builders`: another belief can build it
        again for its own hypotheses). ``compute`` must depend on the belief only through its hypotheses."""
        entry = self._cache.get(key)
        if entry is None:
            entry = (compute(self), compute)
            self._cache[key] = entry
        return entry[0]

    def _columns(self) -> _Columns:
        """The columns the weighted products are computed on (cached, shared)."""
        return self.cached("product_columns", lambda b: _Columns.build(b.flat_hypotheses))

    def combined(self) -> NDArray[np.float64]:
        """Combined shape ``c = sum_i w_i S_i`` (R, R, R), float64, read-only.

        Computed on the voxels where the hypotheses differ (:class:`_Columns`: the same
        numbers as over the whole grid), once per belief and weights (a choice, the metrics
        and the next choice ask for it several times a touch); kept with the bytes of the
        weights it was computed from, so weights changed in place are never served stale.
        """
        key = self.weights.tobytes()
        if self._combined is None or self._combined[0] != key:
            c = self._on_grid(self.weights @ self._columns().values).reshape(self.shape)
            c.flags.writeable = False
            self._combined = (key, c)
        return self._combined[1]

    def projected(self) -> NDArray[np.bool_]:
        """Projected shape ``P = c >= 0.5`` (R, R, R), bool."""
        return self.combined() >= 0.5

    # ------------------------------------------------------------------ metrics
    def mean(self) -> NDArray[np.float64]:
        """Weighted mean ``m = sum_i p_i S_i`` (R, R, R)."""
        return (self.p @ self.flat_hypotheses).reshape(self.shape)

    def variance(self) -> NDArray[np.float64]:
        """Weighted variance ``sum_i p_i (S_i - m)^2`` (eq. 9), (R, R, R), computed as
        ``p S^2 - (p S)^2`` on :class:`_Columns` (0 where every hypothesis is 0)."""
        cols = self._columns()
        p = self.p
        m = p @ cols.values
        return np.maximum(self._on_grid(p @ cols.squares - m * m), 0.0).reshape(self.shape)

    def _on_grid(self, at_columns: NDArray[np.float64]) -> NDArray[np.float64]:
        """Flat (V,) values from their values at :class:`_Columns`' columns: each
        all-ones voxel takes the all-ones column's, each all-zero voxel 0."""
        cols = self._columns()
        out = np.zeros(self.size)
        out[cols.varying] = at_columns[: cols.varying.size]
        if cols.ones.size:
            out[cols.ones] = at_columns[cols.varying.size]
        return out

    def entropy_tables(self, bins: int = BINS) -> EntropyTables:
        """Weight-independent bin tables for the ``bins``-bin entropy (computed once, shared)."""
        return self.cached(
            f"entropy_tables_{int(bins)}",
            lambda b: EntropyTables.build(b.flat_hypotheses, bins=bins),
        )

    def null_voxels(self) -> NDArray[np.bool_]:
        """Flat bool (V,): voxels where every hypothesis is exactly 0 (cached, shared)."""
        return self.cached("null", lambda b: b.flat_hypotheses.max(axis=0) == 0.0)

    def entropy(self, bins: int = BINS) -> NDArray[np.float64]:
        """Binned entropy H(v) in bits (eqs. 11-12) with ``bins`` equal bins, (R, R, R)."""
        t = self.entropy_tables(bins)
        h = np.zeros(self.size)
        h[t.voxels] = t.entropy(self.p[None, :])[0]
        return h.reshape(self.shape)

    def global_entropy(self, bins: int = BINS) -> float:
        """Global entropy ``H_all = sum_v H(v)`` in bits (eq. 13)."""
        return float(self.entropy_tables(bins).global_entropy(self.p[None, :])[0])

    def __repr__(self) -> str:
        return f"Belief(n={self.n}, shape={self.shape}, mode={self.mode!r})"


class EntropyTables:
    """Bin-membership tables restricted to the voxels where hypotheses disagree.

    ``B`` equal bins ``[k/B, (k+1)/B)`` (the last one closed). A voxel whose
    hypotheses all fall in one bin has ``H = 0`` for every weight vector, so
    only the ``V'`` "disagreement" voxels are kept (usually a small part of the
    grid). Voxels with the same bin of every hypothesis have the same entropy
    for every weight vector, so each distinct bin pattern (column) is kept once
    with its multiplicity: ``members[k - 1]`` is the ``(N, U)`` float32
    indicator of bin ``k`` (k = 1 .. B-1) for the ``U`` distinct patterns (bin
    0's mass is one minus the others), ``counts`` (U,) how many voxels have each
    pattern, ``pattern`` (V',) which pattern each voxel has.
    """

    def __init__(
        self,
        voxels: NDArray[np.int64],
        members: list[NDArray[np.float32]],
        counts: NDArray[np.float64],
        pattern: NDArray[np.int64],
    ):
        self.voxels = voxels
        self.members = members
        self.counts = counts
        self.pattern = pattern

    @classmethod
    def build(cls, flat: NDArray[np.float32], bins: int = BINS) -> EntropyTables:
        """Tables of ``bins`` equal bins for hypotheses ``flat`` (N, V)."""
        if int(bins) < 2:
            raise ConfigError(f"entropy bins must be an integer >= 2, got {bins!r}")
        # the bin number: how many edges a value reaches (bools viewed as 0 / 1 bytes, summed;
        # a third of the time of casting each comparison)
        edges = bin_edges(int(bins))
        b = (flat >= edges[0]).view(np.int8)
        for edge in edges[1:]:
            b = b + (flat >= edge).view(np.int8)
        voxels = np.flatnonzero(b.min(axis=0) != b.max(axis=0)).astype(np.int64)
        sub = b[:, voxels]
        if voxels.size:
            # distinct columns: one row of N bytes per voxel viewed as one opaque value
            # (np.unique over axis 1 sorts structured rows field by field, ~10x slower; for
            # bin numbers 0..bins-1 the byte order is the same lexicographic order)
            rows = np.ascontiguousarray(sub.T)
            keys = rows.view(np.dtype((np.void, rows.shape[1]))).reshape(-1)
            _, first, pattern, counts = np.unique(
                keys, return_index=True, return_inverse=True, return_counts=True
            )
            uniq = rows[first].T
        else:
            uniq, pattern, counts = sub, np.zeros(0, np.int64), np.zeros(0, np.int64)
        return cls(
            voxels,
            [(uniq == k).astype(np.float32) for k in range(1, int(bins))],
            counts.astype(np.float64),
            np.asarray(pattern, dtype=np.int64).reshape(-1),
        )

    def pattern_entropy(self, p: NDArray[np.float64]) -> NDArray[np.float32]:
        """Entropy in bits (C, U) of each distinct bin pattern for frequency weights
        ``p`` (C, N), rows summing to 1.

        Computed in float32 (bin masses to ~1e-7), in place: two matrix products
        and three log2 passes over (C, U).
        """
        p32 = np.asarray(p, dtype=np.float32)
        masses = [p32 @ m for m in self.members]
        b0 = 1.0 - masses[0]
        for m in masses[1:]:
            b0 -= m
        np.maximum(b0, 0.0, out=b0)  # round-off
        h = _b_log2_b(b0)
        for m in masses:
            h += _b_log2_b(m)
        np.negative(h, out=h)
        return h

    def entropy(self, p: NDArray[np.float64]) -> NDArray[np.float32]:
        """Per-voxel entropy in bits (C, V') of the disagreement voxels."""
        return self.pattern_entropy(p)[:, self.pattern]

    def global_entropy(self, p: NDArray[np.float64], chunk: int = 256) -> NDArray[np.float64]:
        """``H_all`` (C,) for frequency weights ``p`` (C, N), in chunks of rows."""
        p = np.atleast_2d(p)
        out = np.empty(p.shape[0])
        for i in range(0, p.shape[0], chunk):
            out[i : i + chunk] = (
                self.pattern_entropy(p[i : i + chunk]).astype(np.float64) @ self.counts
            )
        return out


_TINY32 = np.float32(1e-30)


def _b_log2_b(b: NDArray[np.float32]) -> NDArray[np.float32]:
    """``b log2 b`` with ``0 log 0 = 0`` (b >= 0), reusing ``b``'s memory."""
    t = np.maximum(b, _TINY32)
    np.log2(t, out=t)
    t *= b
    return t


def frequency_weights(weights: NDArray[np.float64]) -> NDArray[np.float64]:
    """Rows of ``weights`` (C, N) divided by their sums (rows summing to 0 give uniform)."""
    w = np.atleast_2d(np.asarray(weights, dtype=float))
    s = w.sum(axis=1, keepdims=True)
    n = w.shape[1]
    return np.where(s > 0, w / np.where(s > 0, s, 1.0), 1.0 / n)
