"""core.hard_jaccard: the exact line search against a brute-force sweep, hand-computed
optima, and coordinate ascent that never lowers the index and ends coordinate-optimal."""

from __future__ import annotations

import numpy as np
import pytest

from core.belief import Belief
from core.hard_jaccard import coordinate_ascent, hard_jaccard, line_search
from core.metrics import jaccard, oracle_weights


def _brute_line(c, d, o, lo, hi):
    """Every interval between crossings (of positive width), evaluated directly at its
    midpoint."""
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (0.5 - c) / d
    t = np.unique(t[(d != 0) & (t > lo) & (t < hi)])
    edges = np.concatenate(([lo], t, [hi]))
    mids = 0.5 * (edges[:-1] + edges[1:])
    return max(hard_jaccard(c + m * d, o) for m in mids)


def test_hard_jaccard_hand_computed():
    c = np.array([0.7, 0.5, 0.2, 0.9, 0.0])
    o = np.array([True, False, True, False, False])
    # on: 0, 1, 3; inter {0} = 1; union {0, 1, 2, 3} = 4
    assert hard_jaccard(c, o) == pytest.approx(0.25)
    assert hard_jaccard(np.zeros(3), np.zeros(3, bool)) == 1.0


def test_line_search_hand_computed():
    # three columns; truth on the first two. c + t d: column 0 turns on at t = 0.2,
    # column 1 at t = 0.4, column 2 (truth empty) at t = 0.6
    c = np.array([0.3, 0.1, 0.2])
    d = np.array([1.0, 1.0, 0.5])
    o = np.array([True, True, False])
    j, t = line_search(c, d, o, 0.0, 1.0)
    assert j == pytest.approx(1.0)  # both true columns on, the false one still off
    assert t == pytest.approx(0.5)  # the midpoint of (0.4, 0.6)
    assert hard_jaccard(c + t * d, o) == pytest.approx(1.0)


@pytest.mark.parametrize("seed", range(20))
def test_line_search_matches_brute_force(seed):
    rng = np.random.default_rng(seed)
    m = int(rng.integers(1, 60))
    c = rng.random(m)
    d = rng.normal(size=m) * (rng.random(m) < 0.8)  # some columns do not move
    o = rng.random(m) < 0.4
    lo, hi = -float(rng.random()), float(rng.random())
    j, t = line_search(c, d, o, lo, hi)
    assert lo <= t <= hi
    assert j == pytest.approx(_brute_line(c, d, o, lo, hi), abs=1e-15)
    assert hard_jaccard(c + t * d, o) == pytest.approx(j, abs=1e-15)
    # no step on a fine grid does better
    grid = np.linspace(lo, hi, 2001)
    assert max(hard_jaccard(c + g * d, o) for g in grid) <= j + 1e-15


def test_coordinate_ascent_known_optima():
    # hypotheses A, B (disjoint halves of the truth) and C (elsewhere)
    a = np.array([1, 1, 0, 0, 0, 0], float)
    b = np.array([0, 0, 1, 1, 0, 0], float)
    cc = np.array([0, 0, 0, 0, 1, 1], float)
    s = np.stack([a, b, cc])
    truth = np.array([1, 1, 1, 1, 0, 0], bool)
    w, j = coordinate_ascent(np.zeros(3), s, truth, "unnormalized")
    assert j == 1.0 and w[0] >= 0.5 and w[1] >= 0.5 and w[2] < 0.5
    # normalized: from uniform (every column at 1/3, nothing on) toward A alone
    w, j = coordinate_ascent(np.full(3, 1 / 3), s, a.astype(bool), "normalized")
    assert j == 1.0 and w.sum() == pytest.approx(1.0) and w[0] > 0.25
    assert hard_jaccard(w @ s, a.astype(bool)) == 1.0


@pytest.mark.parametrize("mode", ["normalized", "unnormalized"])
@pytest.mark.parametrize("seed", range(6))
def test_coordinate_ascent_never_lowers_and_ends_coordinate_optimal(mode, seed):
    rng = np.random.default_rng(seed)
    n, m = 8, 120
    truth = rng.random(m) < 0.4
    # noisy copies of the truth, soft values
    s = np.clip(truth[None, :] * 0.8 + rng.normal(0, 0.35, (n, m)), 0, 1)
    w0 = rng.dirichlet(np.ones(n)) if mode == "normalized" else rng.random(n)
    j0 = hard_jaccard(w0 @ s, truth)
    w, j = coordinate_ascent(w0, s, truth, mode)
    assert j >= j0
    assert j == hard_jaccard(w @ s, truth)
    assert np.all(w >= 0) and np.all(w <= 1)
    if mode == "normalized":
        assert w.sum() == pytest.approx(1.0)
    # no single-coordinate step raises it (brute force along each hypothesis's direction)
    c = w @ s
    for i in range(n):
        if mode == "unnormalized":
            d, lo, hi = s[i], -w[i], 1 - w[i]
        else:
            if w[i] >= 1:
                continue
            d, lo, hi = s[i] - c, -w[i] / (1 - w[i]), 1.0
        assert _brute_line(c, d, truth, lo, hi) <= j + 1e-12


@pytest.mark.parametrize("mode", ["normalized", "unnormalized"])
def test_oracle_polish_never_lowers_the_bound(mode):
    rng = np.random.default_rng(3)
    truth = np.zeros((8, 8, 8), bool)
    truth[2:6, 2:6, 1:7] = True
    h = np.clip(truth[None] * 0.7 + rng.normal(0, 0.3, (12, 8, 8, 8)), 0, 1).astype(np.float32)
    b = Belief(h, mode=mode)
    w_a, j_a = oracle_weights(b, truth, polish=False)
    w_p, j_p = oracle_weights(b, truth)
    assert j_p >= j_a
    assert j_p == pytest.approx(jaccard((w_p @ b.flat_hypotheses) >= 0.5, truth.reshape(-1)))


def test_line_search_tied_crossings():
    # a true and a false column cross 0.5 at the same step t = 0.3, in opposite directions;
    # no step turns the true one on without the false one off first: the best is past both
    c = np.array([0.2, 0.8, 0.1])
    d = np.array([1.0, -1.0, 1.0])
    o = np.array([True, False, True])
    for perm in ([0, 1, 2], [1, 0, 2]):
        j, t = line_search(c[perm], d[perm], o[perm], 0.0, 1.0)
        assert j == pytest.approx(_brute_line(c, d, o, 0.0, 1.0))
        assert hard_jaccard(c[perm] + t * d[perm], o[perm]) == pytest.approx(j)
    # integer-valued crossings that tie exactly, many of them
    rng = np.random.default_rng(0)
    c = rng.integers(0, 4, 200) / 4.0
    d = rng.choice([-1.0, -0.5, 0.5, 1.0], 200)
    o = rng.random(200) < 0.5
    j, t = line_search(c, d, o, -1.0, 1.0)
    assert j == pytest.approx(_brute_line(c, d, o, -1.0, 1.0))
    assert hard_jaccard(c + t * d, o) == pytest.approx(j)


def test_on_a_bundled_object_the_steps_raise_the_bound_to_a_coordinate_optimum():
    # the bundled cup at R = 20, N = 20, unnormalised: the annealed path ends 0.549, and
    # exact coordinate steps on the hard index find 0.577 (measured when written); both
    # are checked here only as "the steps add more than 0.01" and "no single step is left"
    from core.experiments.config import RunConfig
    from core.experiments.inputs import Resolver
    from core.metrics import _oracle

    inp = Resolver(RunConfig(object="cup", resolution=20, n=20)).inputs()
    b = Belief(inp.hypotheses, mode="unnormalized")
    w, j, j_annealed = _oracle(b, inp.ground_truth)
    assert j > j_annealed + 0.01
    truth = np.asarray(inp.ground_truth, bool).reshape(-1)
    s = b.flat_hypotheses.astype(np.float64)
    c = w @ s
    assert hard_jaccard(c, truth) == pytest.approx(j)
    for i in range(b.n):
        assert _brute_line(c, s[i], truth, -w[i], 1 - w[i]) <= j + 1e-12


@pytest.mark.parametrize("mode", ["normalized", "unnormalized"])
def test_coordinate_ascent_edge_cases(mode):
    # an empty truth: the best is nothing on (J = 1 once no column is on)
    s = np.array([[0.9, 0.8, 0.1], [0.2, 0.7, 0.6]])
    empty = np.zeros(3, bool)
    w0 = np.array([0.5, 0.5])
    w, j = coordinate_ascent(w0, s, empty, mode)
    assert j == hard_jaccard(w @ s, empty)
    assert j >= hard_jaccard(w0 @ s, empty)
    if mode == "unnormalized":
        assert j == 1.0  # every weight can go to 0
    # one hypothesis; all-zero hypotheses (no direction moves any column)
    truth = np.array([True, False, True])
    w, j = coordinate_ascent(np.ones(1), s[:1], truth, mode)
    # w = 1: columns 0 and 1 on, J = 1/3; the box lets w fall into [0.5 / 0.9, 0.5 / 0.8),
    # where only column 0 is on: J = 1/2; the simplex holds w at 1
    assert w.shape == (1,)
    if mode == "unnormalized":
        assert j == pytest.approx(0.5) and 0.5 / 0.9 <= w[0] < 0.5 / 0.8
    else:
        assert j == pytest.approx(1 / 3) and w[0] == 1.0
    w, j = coordinate_ascent(np.full(2, 0.5), np.zeros((2, 3)), truth, mode)
    assert j == 0.0 and np.array_equal(w, np.full(2, 0.5))
