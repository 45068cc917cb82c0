"""Touch lines as candidates: what each line is expected to observe.

A touch observes a line, not a voxel (DESIGN, "Lines, not targets"): the probe
enters the grid at the start voxel, moves along the approach ``a`` through the
target, and observes every voxel it enters up to the first contact. So a
candidate is a line (target ``v_t``, approach ``a``, start ``v_s``), and what it is
worth is what it is expected to observe.

Each hypothesis ``S_i`` predicts the line's outcome: its first voxel with
``S_i >= 0.5`` on the line, or a miss. What earlier touches showed overrides
every hypothesis: an observed-occupied voxel ends the line, an observed-free
voxel is passed. Observations also speak for their immediate neighbourhood
(:func:`near_truth`): a voxel within ``radius`` voxel lengths of an observed
voxel takes the value of the nearest observed one when a line is *scored*
(never in the weight update, which sees only what was observed). That is what
makes a confirmed patch worth little: the line one voxel beside an earlier
contact is predicted by the evidence, not by the hypotheses, so no hypothesis
can disagree on it.

From the predicted outcomes (all arrays over C candidate lines, K positions
along a line, N hypotheses, ``p`` the normalised weights):

* ``reach[c, k] = sum_i p_i [first_i >= k]``: the probability that the touch
  observes position ``k`` (it reaches it, as a path voxel or as the contact);
* :func:`expected_observation`: ``sum_k reach_k u_k`` (or ``max_k``) of a
  per-voxel uncertainty ``u`` (weighted variance, binned entropy) that is zero
  on known voxels: the line scores of ``variance`` and ``entropy``;
* :func:`outcome_entropy`: the entropy (bits) of ``p`` over the distinct predicted
  outcomes, contacts within one voxel along the line counting as one: the
  information a touch gives about which hypotheses hold (``information-gain``).

Everything is vectorised over lines and hypotheses (an ``(C, K, N)`` gather in
chunks of lines); the only Python loop is over the K positions of a line.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy import ndimage

from core.belief import Belief
from core.errors import ConfigError
from core.geometry import approach_lines, approach_vectors, surface_voxels, traverse_many_flat
from core.truth import PartialTruth

#: radius (voxel lengths, Euclidean) within which an observation speaks for its neighbours
#: when lines are scored (bench/touches_teach.py, 10 bundled objects x 3 seeds, variance:
#: repeats per 10 touches 3.8 at radius 0, 0.7 at 2, 0.1 at 2.5, 0 at 3.5; gains alike)
NEAR_RADIUS = 2.5
#: lines gathered at once (bounds the (chunk, K, N) bool temporary to ~8 MB at K = 80, N = 100)
CHUNK = 1024
#: aggregations of :func:`expected_observation`
AGGREGATES = ("sum", "max")


@dataclass(frozen=True)
class Lines:
    """C candidate touch lines on a grid.

    Attributes:
        targets: (C, 3) int64 target voxels ``v_t``.
        approaches: (C, 3) unit approach vectors ``a`` (voxel coordinates).
        flats: (C, K) int64 flat indices of the voxels each line enters, in order
            from the start voxel (0 where ``valid`` is False).
        valid: (C, K) bool, ``k < counts[c]``.
        counts: (C,) number of voxels on each line.
    """

    targets: NDArray[np.int64]
    approaches: NDArray[np.float64]
    flats: NDArray[np.int64]
    valid: NDArray[np.bool_]
    counts: NDArray[np.int64]

    def __len__(self) -> int:
        return int(self.targets.shape[0])

    @property
    def width(self) -> int:
        """K, the longest line's number of voxels."""
        return int(self.flats.shape[1])

    def take(self, rows: NDArray[np.int64]) -> Lines:
        """The lines ``rows`` only (trimmed to their longest)."""
        counts = self.counts[rows]
        k = int(counts.max()) if counts.size else 0
        return Lines(
            self.targets[rows],
            self.approaches[rows],
            self.flats[rows, :k],
            self.valid[rows, :k],
            counts,
        )


class LineCache:
    """The touch lines of every surface voxel of the last shape seen, so that a touch that
    left ``P`` unchanged (a confirming one) does not traverse the same lines again;
    :meth:`predict` is what the line-scoring strategies start from."""

    def __init__(self) -> None:
        self._key: bytes | None = None
        self._lines: Lines | None = None
        self._index: NDArray[np.int64] | None = None

    def lines(
        self, p: NDArray[np.bool_], cand: NDArray[np.int64], stop: NDArray[np.bool_] | None = None
    ) -> Lines:
        """:func:`candidate_lines` of ``cand`` on ``p`` (each a surface voxel of ``p``),
        each ending at its first ``stop`` voxel."""
        key = np.packbits(p).tobytes() + bytes(str(p.shape), "ascii")
        if stop is not None:
            key += np.packbits(stop).tobytes()
        if key != self._key:
            surface = np.flatnonzero(surface_voxels(p))
            self._lines = candidate_lines(p, surface, stop=stop)
            self._index = np.full(p.size, -1, dtype=np.int64)
            self._index[surface] = np.arange(surface.size)
            self._key = key
        assert self._lines is not None and self._index is not None
        rows = self._index[np.asarray(cand, dtype=np.int64)]
        if np.any(rows < 0):  # not surface voxels of p: traverse them as asked
            return candidate_lines(p, cand, stop=stop)
        return self._lines.take(rows)

    def predict(
        self,
        belief: Belief,
        truth: PartialTruth,
        p: NDArray[np.bool_],
        cand: NDArray[np.int64],
        radius: float = NEAR_RADIUS,
    ) -> LinePrediction:
        """:func:`predict_lines` on the lines of ``cand`` (each ending where every
        hypothesis is in contact)."""
        return predict_lines(
            belief, truth, self.lines(p, cand, stop=packed_full(belief)), radius=radius
        )


def candidate_lines(
    p: NDArray[np.bool_],
    cand: NDArray[np.int64],
    approaches: NDArray[np.float64] | None = None,
    *,
    stop: NDArray[np.bool_] | None = None,
) -> Lines:
    """The touch lines of candidate targets ``cand`` (flat indices) on shape ``p``.

    The approach of each is :func:`core.geometry.approach_vectors` on ``p`` unless
    given; the line is :func:`core.geometry.approach_lines` traversed by
    :func:`core.geometry.traverse_many_flat` (exactly the voxels the ideal probe enters),
    ending at its first voxel of ``stop`` (flat or grid bool, e.g. the voxels every
    hypothesis fills, beyond which no hypothesis reaches) when given.
    """
    targets = np.stack(np.unravel_index(np.asarray(cand, dtype=np.int64), p.shape), axis=-1)
    targets = targets.astype(np.int64).reshape(-1, 3)
    a = approach_vectors(p, targets) if approaches is None else np.asarray(approaches, float)
    entry, d = approach_lines(p.shape, targets, a)
    grid_stop = None if stop is None else np.asarray(stop, dtype=bool).reshape(p.shape)
    flats, counts = traverse_many_flat(entry, d, p.shape, stop=grid_stop)
    valid = np.arange(flats.shape[1])[None, :] < counts[:, None]
    return Lines(targets, a, flats, valid, counts)


def check_radius(radius: float) -> float:
    """``radius`` as a float if it is finite and >= 0, else a :class:`ConfigError`."""
    r = float(radius)
    if not np.isfinite(r) or r < 0:
        raise ConfigError(f"near-evidence radius must be a finite number >= 0, got {radius!r}")
    return r


def near_truth(truth: PartialTruth, radius: float = NEAR_RADIUS) -> NDArray[np.int8]:
    """The partial truth spoken for its neighbourhood: flat (V,) int8, -1 unknown, 0 free,
    1 occupied.

    Observed voxels keep their value; an unobserved voxel within ``radius`` voxel
    lengths (Euclidean, centre to centre) of an observed one takes the nearest
    observed voxel's value (ties: the one :func:`scipy.ndimage.distance_transform_edt`
    returns). ``radius = 0`` gives the partial truth itself. Used only to score
    lines, never as evidence for the weights.
    """
    check_radius(radius)
    state = truth.state
    out = state.copy()
    if radius == 0 or len(truth) == 0:
        return out
    # only voxels within ``radius`` of an observed one change: the box around the observed
    # voxels, ``radius`` wider, holds them all and every observed voxel (the same transform)
    seen = np.argwhere((state >= 0).reshape(truth.shape))
    pad = int(np.ceil(radius)) + 1
    lo = np.maximum(seen.min(axis=0) - pad, 0)
    hi = np.minimum(seen.max(axis=0) + pad + 1, truth.shape)
    box = tuple(slice(int(a), int(b)) for a, b in zip(lo, hi, strict=True))
    unseen = (state < 0).reshape(truth.shape)[box]
    dist, idx = ndimage.distance_transform_edt(unseen, return_indices=True)
    near = unseen & (dist <= radius + 1e-9)
    where = tuple(i + lo[a] for a, i in enumerate(np.nonzero(near)))
    nearest = np.ravel_multi_index(tuple(i[near] + lo[a] for a, i in enumerate(idx)), truth.shape)
    out[np.ravel_multi_index(where, truth.shape)] = state[nearest]
    return out


def occupancy(belief: Belief) -> NDArray[np.bool_]:
    """(N, V) bool ``S_i(v) >= 0.5``, hypothesis-major (cached, shared): what the tables
    below are built from, each by reductions over hypotheses that run along whole rows."""
    occ: NDArray[np.bool_] = belief.cached("occupancy_nv", lambda b: b.flat_hypotheses >= 0.5)
    return occ


def occupancy_table(belief: Belief) -> NDArray[np.bool_]:
    """(V, N) bool ``S_i(v) >= 0.5`` (voxel-major for gathering along lines; cached, shared)."""
    table: NDArray[np.bool_] = belief.cached(
        "occupancy_vn", lambda b: np.ascontiguousarray(occupancy(b).T)
    )
    return table


def first_contacts(
    belief: Belief, lines: Lines, known: NDArray[np.int8] | None = None
) -> NDArray[np.int64]:
    """(C, N) int64: the position along each line of each hypothesis's first contact, K for
    a miss (K = ``lines.width``).

    Voxels with ``known >= 0`` (flat (V,), e.g. :func:`near_truth`) take that value for
    every hypothesis: 1 is a contact for all, 0 free for all.
    """
    occ_vn = occupancy_table(belief)
    c, k = lines.flats.shape
    n = belief.n
    out = np.full((c, n), k, dtype=np.int64)
    if k == 0 or c == 0:
        return out
    for lo in range(0, c, CHUNK):
        f = lines.flats[lo : lo + CHUNK]
        ok = lines.valid[lo : lo + CHUNK]
        occ = occ_vn[f]  # (c', K, N)
        if known is not None:
            kv = known[f]
            occ = np.where((kv >= 0)[..., None], (kv == 1)[..., None], occ)
        occ &= ok[..., None]
        hit = occ.any(axis=1)
        first = np.argmax(occ, axis=1)
        out[lo : lo + CHUNK] = np.where(hit, first, k)
    return out


def packed_occupancy(belief: Belief) -> NDArray[np.uint8]:
    """(V, B) uint8, ``B = ceil(N / 8)``: bit ``b`` of byte ``j`` is ``S_{8j+b}(v) >= 0.5``
    (cached, shared)."""
    table: NDArray[np.uint8] = belief.cached(
        "occupancy_packed", lambda b: _pack_hypotheses(occupancy(b))
    )
    return table


def _pack_hypotheses(occ: NDArray[np.bool_]) -> NDArray[np.uint8]:
    """``np.packbits(occ.T, axis=1, bitorder="little")`` of (N, V) bool ``occ``, built by
    shifting whole rows of 8 hypotheses into bytes (packbits across the short axis of the
    voxel-major table, or along the long one, is several times slower)."""
    n, v = occ.shape
    nbytes = -(-n // 8)
    bits = np.zeros((nbytes * 8, v), dtype=np.uint8)
    bits[:n] = occ
    bits = bits.reshape(nbytes, 8, v)
    packed = bits[:, 0].copy()
    for b in range(1, 8):
        packed |= bits[:, b] << np.uint8(b)
    return np.ascontiguousarray(packed.T)


_BITS = ((np.arange(256)[:, None] >> np.arange(8)[None, :]) & 1).astype(np.float64)  # (256, 8)


def line_masses(
    belief: Belief, lines: Lines, known: NDArray[np.int8] | None = None
) -> NDArray[np.float64]:
    """(C, K + 1) outcome masses of :func:`outcome_masses` (with the belief's normalised
    weights), computed on packed bits: per line, the running OR of the hypotheses' occupied
    bits along it marks which hypotheses make their first contact at each position, and
    byte lookup tables of the weights turn those bits into masses. Equal to
    ``outcome_masses(first_contacts(...), belief.p, K)`` up to float summation order."""
    packed = packed_occupancy(belief)
    nbytes = packed.shape[1]
    p = np.zeros(nbytes * 8)
    p[: belief.n] = belief.p
    table = p.reshape(nbytes, 8) @ _BITS.T  # (B, 256): weight mass of each byte value
    c, k = lines.flats.shape
    out = np.zeros((c, k + 1))
    if c == 0:
        return out
    if k == 0:
        out[:, 0] = 1.0
        return out
    # every hypothesis is in contact from the first voxel all of them fill (or known
    # occupied): nothing is left to gather beyond it
    full = packed_full(belief)
    if known is not None:
        full = np.where(known >= 0, known == 1, full)
    stop = np.where(lines.valid, full[lines.flats], False)
    last = np.where(stop.any(axis=1), np.argmax(stop, axis=1), k - 1)
    for lo in range(0, c, CHUNK):
        width = int(last[lo : lo + CHUNK].max()) + 1
        f = lines.flats[lo : lo + CHUNK, :width]
        ok = lines.valid[lo : lo + CHUNK, :width]
        g = packed[f]  # (c', K', B)
        g[~ok] = 0
        if known is not None:
            kv = known[f]
            fixed = (kv >= 0) & ok
            g[fixed] = np.where(kv[fixed] == 1, np.uint8(255), np.uint8(0))[:, None]
        seen = np.bitwise_or.accumulate(g, axis=1)
        new = seen.copy()
        new[:, 1:] &= ~seen[:, :-1]
        rest = ~seen[:, -1]  # never in contact: the miss
        block = out[lo : lo + CHUNK]
        for j in range(nbytes):
            block[:, :width] += table[j][new[..., j]]
            block[:, k] += table[j][rest[:, j]]
    return out


def packed_full(belief: Belief) -> NDArray[np.bool_]:
    """Flat (V,) bool: every hypothesis has ``S_i(v) >= 0.5`` (cached, shared)."""
    full: NDArray[np.bool_] = belief.cached(
        "occupancy_full", lambda b: np.asarray(occupancy(b).all(axis=0), dtype=bool)
    )
    return full


def outcome_masses(
    first: NDArray[np.int64], p: NDArray[np.float64], width: int
) -> NDArray[np.float64]:
    """(C, K + 1): the weight mass ``sum_i p_i [first_i = k]`` of each outcome (column K: miss)."""
    c, n = first.shape
    rows = np.repeat(np.arange(c, dtype=np.int64), n)
    flat = rows * (width + 1) + first.reshape(-1)
    mass = np.bincount(flat, weights=np.tile(p, c), minlength=c * (width + 1))
    return np.asarray(mass, dtype=np.float64).reshape(c, width + 1)


def reach_probability(mass: NDArray[np.float64]) -> NDArray[np.float64]:
    """(C, K): ``reach[c, k] = sum_{j >= k} mass[c, j]``, the probability of observing
    position ``k`` (the touch's contact is at ``k`` or later, or it misses)."""
    tail = np.cumsum(mass[:, ::-1], axis=1)[:, ::-1]
    return tail[:, :-1]


def expected_observation(
    reach: NDArray[np.float64],
    lines: Lines,
    uncertainty: NDArray[np.float64],
    known: NDArray[np.int8] | None = None,
    aggregate: str = "sum",
) -> NDArray[np.float64]:
    """(C,) a line's expected observed uncertainty: ``sum_k reach_k u_k`` (``"sum"``) or
    ``max_k reach_k u_k`` (``"max"``), with ``u`` (flat (V,)) zero on known voxels."""
    if aggregate not in AGGREGATES:
        raise ConfigError(f"aggregate {aggregate!r} is unknown, expected one of {AGGREGATES}")
    u = np.asarray(uncertainty, dtype=np.float64).reshape(-1)
    if known is not None:
        u = np.where(known >= 0, 0.0, u)
    terms = np.where(lines.valid, reach * u[lines.flats], 0.0)
    if terms.shape[1] == 0:
        return np.zeros(terms.shape[0])
    return terms.sum(axis=1) if aggregate == "sum" else terms.max(axis=1)


def _group_ids(mass: NDArray[np.float64], merge: bool = True) -> NDArray[np.int64]:
    """(C, K + 1) each outcome's group within its line, -1 where it has no mass.

    Walking each line from its start, a contact position ``k`` joins the current group if
    the group began at ``k - 1`` (``merge``: a group spans at most two adjacent voxels) and
    starts a new group otherwise; the miss (last column) is its own group. One pass over
    the K positions, vectorised over lines."""
    c, k1 = mass.shape
    ids = np.full((c, k1), -1, dtype=np.int64)
    gi = np.full(c, -1, dtype=np.int64)  # index of the current group
    start = np.full(c, -10, dtype=np.int64)  # position where the current group began
    for j in range(k1):
        has = mass[:, j] > 0
        new = has & ((j > start + 1) | (not merge) | (j == k1 - 1))
        gi = np.where(new, gi + 1, gi)
        start = np.where(new, j, start)
        ids[has, j] = gi[has]
    return ids


def grouped_masses(mass: NDArray[np.float64]) -> NDArray[np.float64]:
    """(C, K + 1) the outcome masses with contacts within one voxel along the line merged
    (:func:`_group_ids`), each line's groups left-aligned in order, zero-padded."""
    c, k1 = mass.shape
    ids = _group_ids(mass)
    r, j = np.nonzero(ids >= 0)  # positions ascending in each row: the old summation order
    out = np.bincount(r * k1 + ids[r, j], weights=mass[r, j], minlength=c * k1)
    return np.asarray(out, dtype=np.float64).reshape(c, k1)


def outcome_groups(
    mass: NDArray[np.float64], *, merge: bool = True
) -> tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.float64]]:
    """The distinct predicted outcomes of each line: ``(row (G,), start (G,), mass (G,))``.

    ``start`` is the outcome's contact position along the line (the group's first
    position, contacts within one voxel grouped with ``merge`` as :func:`grouped_masses`
    does) or K for the miss; outcomes of zero mass are left out. Rows in order, and
    within a row by position.
    """
    ids = _group_ids(mass, merge)
    r, j = np.nonzero(ids >= 0)  # row-major: rows in order, positions ascending
    g = ids[r, j]
    first = np.ones(r.size, dtype=bool)
    first[1:] = (r[1:] != r[:-1]) | (g[1:] != g[:-1])
    starts = np.flatnonzero(first)
    return (
        r[starts].astype(np.int64),
        j[starts].astype(np.int64),
        np.add.reduceat(mass[r, j], starts) if starts.size else np.zeros(0),
    )


def outcome_entropy(mass: NDArray[np.float64]) -> NDArray[np.float64]:
    """(C,) entropy in bits of each line's grouped outcome masses (:func:`grouped_masses`),
    masses normalised per line; 0 when every hypothesis predicts the same outcome."""
    g = grouped_masses(mass)
    total = g.sum(axis=1, keepdims=True)
    q = g / np.where(total > 0, total, 1.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        terms = np.where(q > 0, q * np.log2(np.where(q > 0, q, 1.0)), 0.0)
    return np.maximum(-terms.sum(axis=1), 0.0)


@dataclass(frozen=True)
class LinePrediction:
    """What the hypotheses predict for C lines (see the module docstring).

    Attributes:
        lines: The lines.
        known: flat (V,) int8 evidence used (-1 unknown, 0 free, 1 occupied).
        mass: (C, K + 1) weight mass of each outcome (normalised weights; column K: miss).
        reach: (C, K) probability of observing each position.
    """

    lines: Lines
    known: NDArray[np.int8]
    mass: NDArray[np.float64]
    reach: NDArray[np.float64]


def predict_lines(
    belief: Belief, truth: PartialTruth, lines: Lines, *, radius: float = NEAR_RADIUS
) -> LinePrediction:
    """The outcome masses of each line given the evidence near earlier touches
    (:func:`line_masses`; :func:`first_contacts` gives each hypothesis's own outcome)."""
    known = near_truth(truth, radius)
    mass = line_masses(belief, lines, known)
    return LinePrediction(lines, known, mass, reach_probability(mass))
