"""Hypotheses warped toward a contact (core.warp, explore(warp=...), --warp)."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from scipy.ndimage import map_coordinates

from core.belief import Belief
from core.errors import ConfigError
from core.experiments.config import DEFAULTS, RunConfig, options_note
from core.experiments.labels import (
    base_strategy,
    modifiers,
    strategy_label,
    warp_of,
    without_warp,
)
from core.explore import explore
from core.probe import IdealProbe
from core.strategies.base import make_strategy
from core.warp import (
    MAX_CAP_RATIO,
    REACH_SIGMAS,
    check_warp,
    replay_warps,
    shift_toward,
    surface_offsets,
    warp_to_contact,
    warps_touch_by_touch,
)
from core.warp import trilinear as shared_trilinear

R = 40
CENTRE = 20


def ball(radius: float) -> np.ndarray:
    x = np.indices((R, R, R)).astype(float)
    return (np.sqrt(((x - CENTRE) ** 2).sum(axis=0)) <= radius).astype(np.float32)


def test_surface_offsets_are_the_distances_to_each_hypothesis_surface_along_the_approach():
    # the contact is the voxel at x = 29 on the line y = z = 20, the probe moving in -x
    h = np.stack([ball(8.0), ball(7.0), ball(9.6), ball(11.0), np.zeros((R, R, R), np.float32)])
    p, a = np.array([29, 20, 20]), np.array([-1.0, 0.0, 0.0])
    # surfaces at x = 28, 27, 29, 31 and none: 1 and 2 voxels deeper, on it, 2 before it, none
    np.testing.assert_array_equal(surface_offsets(h, p, a, cap=3.0), [1.0, 2.0, 0.0, -2.0, 3.0])
    np.testing.assert_array_equal(surface_offsets(h, p, a, cap=1.0), [1.0, 1.0, 0.0, -1.0, 1.0])


def test_the_warp_moves_the_surface_to_the_contact_and_leaves_the_rest():
    h = np.stack([ball(7.0), ball(8.0), ball(10.0)])
    before = h.copy()
    p, a = np.array([29, 20, 20]), np.array([-1.0, 0.0, 0.0])
    out = warp_to_contact(h, p, a, sigma=2.0, cap=2.0)
    np.testing.assert_array_equal(h, before)  # the input is not changed
    # each surface now passes through the contact: the voxel is filled, the one in front empty
    # (the too-large ball's surface voxel x = 30 keeps 0.12 of its value: below 0.5)
    assert out[:, 29, 20, 20].tolist() == [1.0, 1.0, 1.0]
    assert (out[:, 30, 20, 20] < 0.5).all() and h[2, 30, 20, 20] == 1.0
    # beyond the patch's reach (3 sigma) nothing moved, exactly
    far = np.ones((R, R, R), bool)
    far[23:36, 14:27, 14:27] = False
    np.testing.assert_array_equal(out[:, far], h[:, far])
    # the far side of the ball is untouched
    np.testing.assert_array_equal(out[:, 12, 20, 20], h[:, 12, 20, 20])
    # a patch, not a voxel: the surface next to the contact moved out too (radius 7 -> 8 there)
    assert out[0, 28, 21, 20] >= 0.5 and h[0, 28, 21, 20] == 0.0


def trilinear(v: np.ndarray, q: np.ndarray) -> float:
    """A voxel array's value at a point (index coordinates), trilinear, edges clamped."""
    q = np.clip(q, 0, np.array(v.shape) - 1)
    i0 = np.minimum(np.floor(q).astype(int), np.array(v.shape) - 2)
    t = q - i0
    total = 0.0
    for corner in itertools.product((0, 1), repeat=3):
        c = np.array(corner)
        weight = np.prod(np.where(c == 1, t, 1 - t))
        total += weight * float(v[tuple(i0 + c)])
    return total


def test_the_warp_matches_a_voxel_by_voxel_reference():
    rng = np.random.default_rng(4)
    n, r = 4, 16
    h = rng.random((n, r, r, r)).astype(np.float32)
    h[:, 8:, :, :] = np.maximum(h[:, 8:, :, :], 0.6)  # something to meet on the line
    p = np.array([9, 7, 8])
    a = np.array([0.8, -0.36, 0.48])
    a = a / np.linalg.norm(a)
    sigma, cap = 1.5, 1.2
    keep = np.zeros((r, r, r), bool)
    keep[9, 7, 8] = keep[10, 6, 8] = True
    out = warp_to_contact(h, p, a, sigma, cap, keep=keep)
    delta = surface_offsets(h, p, a, cap)
    for i in range(n):
        for v in itertools.product(range(r), repeat=3):
            x = np.array(v, dtype=float)
            g = np.exp(-((x - p) ** 2).sum() / (2 * sigma * sigma))
            if keep[v] or np.abs(x - p).max() > np.ceil(3 * sigma):
                want = float(h[i][v])
            else:
                want = trilinear(h[i], x + delta[i] * g * a)
            assert out[i][v] == pytest.approx(want, abs=1e-5), (i, v)


def test_the_view_voxels_stay_and_a_zero_sigma_is_no_warp():
    h = np.stack([ball(7.0), ball(8.0)])
    p, a = np.array([29, 20, 20]), np.array([-1.0, 0.0, 0.0])
    keep = np.zeros((R, R, R), bool)
    keep[28:31, 20, 20] = True
    out = warp_to_contact(h, p, a, sigma=2.0, cap=2.0, keep=keep)
    np.testing.assert_array_equal(out[:, keep], h[:, keep])
    assert (out != h).any()
    np.testing.assert_array_equal(warp_to_contact(h, p, a, sigma=0.0, cap=1.0), h)


def test_the_cap_cannot_fold_the_surface():
    sigma = 2.0
    assert check_warp(sigma, 3.0) == (2.0, 3.0)
    for bad in (0.0, MAX_CAP_RATIO * sigma, 5.0, float("nan")):
        with pytest.raises(ConfigError, match="warp-cap"):
            check_warp(sigma, bad)
    with pytest.raises(ConfigError, match="--warp"):
        check_warp(-1.0, 1.0)
    # just below the limit the map x -> x + cap g(x) is still increasing along the approach
    cap = 0.999 * MAX_CAP_RATIO * sigma
    s = np.linspace(-10, 10, 20001)
    moved = s + cap * np.exp(-(s**2) / (2 * sigma * sigma))
    assert np.all(np.diff(moved) > 0)


def test_a_contact_no_hypothesis_has_is_learned_when_the_hypotheses_follow_it():
    # every hypothesis is one voxel too small all round: no weighting can reach the surface
    gt = ball(8.0) >= 0.5
    h = np.stack([ball(7.0), ball(7.0), ball(6.5)])
    b = Belief(h)
    probe = IdealProbe(gt)
    fixed = explore(b, gt, probe, make_strategy("variance"), touches=6, seed=1, update="tempered")
    warped = explore(
        b, gt, probe, make_strategy("variance"), touches=6, seed=1, update="tempered", warp=2.0
    )
    assert fixed.jaccard[-1] == pytest.approx(fixed.jaccard[0])  # the weights cannot help
    assert warped.jaccard[-1] > fixed.jaccard[-1] + 0.01
    for rec in warped.records:  # every contact voxel is now in the projected shape
        if rec.contact_voxel is not None:
            assert warped.belief.projected()[tuple(rec.contact_voxel)]
    # the run's first line is the same: the warp acts after a touch
    assert warped.records[0].target == fixed.records[0].target
    # the run's last hypotheses follow from the prior's and its touches, bit for bit
    recs = warped.records
    again = replay_warps(
        h, [r.contact_voxel for r in recs], [r.approach for r in recs],
        ["warped_hypotheses" in r.extras for r in recs], 2.0, 1.0,
    )  # fmt: skip
    np.testing.assert_array_equal(again, warped.belief.hypotheses)
    assert all(r.extras["warped_hypotheses"] >= 1 for r in recs if "warped_hypotheses" in r.extras)
    with pytest.raises(ConfigError, match="one of each per touch"):
        replay_warps(h, [None], [], [], 2.0, 1.0)
    # touch by touch: one step per touch, the last the run's end, and a touch that did not
    # warp leaves the array it was given
    flags = ["warped_hypotheses" in r.extras for r in recs]
    touches = [(r.contact_voxel, r.approach, f) for r, f in zip(recs, flags, strict=True)]
    steps = list(warps_touch_by_touch(h, touches, 2.0, 1.0))
    assert len(steps) == len(recs) and [m for _, m in steps] == flags
    np.testing.assert_array_equal(steps[-1][0], warped.belief.hypotheses)
    for (before, _), (after, moved) in zip(steps[:-1], steps[1:], strict=True):
        assert (after is before) == (not moved)


def test_the_option_is_checked_recorded_and_labelled():
    assert RunConfig().warp == 2.0 and RunConfig().warp_cap == 1.0
    with pytest.raises(ConfigError, match="warp-cap"):
        RunConfig(object="cup", warp=1.0, warp_cap=2.0).validate()
    RunConfig(object="cup", warp=0.0, warp_cap=2.0).validate()  # no warp: the cap is not used
    cfg = {"strategy": "variance", "score": "line", "update": "tempered"}
    assert strategy_label({**cfg, "warp": 2.0, "warp_cap": 1.0}) == "variance [line] {warp 2}"
    assert strategy_label({**cfg, "warp": 3.0, "warp_cap": 0.5}) == (
        "variance [line] {warp 3 cap 0.5}"
    )
    # a run folder from before --warp did not warp: no mark
    old = strategy_label(cfg)
    assert old == "variance [line]" and warp_of(old) == "0"
    # a TOML's integer 2 is the default 2.0: the report does not call it another option
    assert options_note([{**DEFAULTS, "warp": 2}]) == ""
    assert options_note([{**DEFAULTS, "warp": 0}]) == "warp=0"
    label = strategy_label({**cfg, "warp": 2.0, "evidence_step": 2.0})
    assert warp_of(label) == "2" and base_strategy(label) == "variance"
    # the report pairs a warped group with random lines run the same way, and with itself
    # unwarped
    assert modifiers("variance [line] {warp 2}") == " {warp 2}"
    assert without_warp("variance [line] {evidence-step 2} {warp 2} · learned") == (
        "variance [line] {evidence-step 2} · learned"
    )


def test_trilinear_is_ndimage_order_one_bit_for_bit():
    """Each volume sampled at shared points equals ``map_coordinates(order=1, mode="nearest")``
    exactly, inside, on integer points and beyond every edge."""
    rng = np.random.default_rng(11)
    for trial in range(12):
        k = int(rng.integers(1, 7))
        dims = rng.integers(3, 11, size=3)
        src = rng.random((k, *dims)).astype(np.float32)
        if trial % 3 == 0:
            src = (src > 0.5).astype(np.float32)  # binary volumes: flat regions and steps
        pos = np.stack([rng.uniform(-2.0, n + 1.0, size=(5, 4, 3)) for n in dims])
        pos[:, 0] = np.round(pos[:, 0])  # integer points too
        got = shared_trilinear(src, pos)
        for i in range(k):
            want = map_coordinates(src[i], pos, order=1, mode="nearest", output=np.float32)
            assert got[i].tobytes() == want.tobytes(), (trial, i)


def _shift_with_ndimage(h, p, a, delta, sigma, keep=None):
    """The warp as one 4-D ndimage call over (hypothesis, x, y, z), as core.warp did it."""
    out = h.copy()
    moved = np.flatnonzero(np.abs(delta) > 0.0)
    shape = np.asarray(h.shape[1:])
    a = a / np.linalg.norm(a)
    reach = int(np.ceil(REACH_SIGMAS * sigma))
    lo, hi = np.maximum(p - reach, 0), np.minimum(p + reach + 1, shape)
    grow = int(np.ceil(float(np.abs(delta).max()))) + 1
    src_lo, src_hi = np.maximum(lo - grow, 0), np.minimum(hi + grow, shape)
    src = h[:, src_lo[0] : src_hi[0], src_lo[1] : src_hi[1], src_lo[2] : src_hi[2]][moved]
    axes = [np.arange(lo[d], hi[d], dtype=np.float64) for d in range(3)]
    x = np.stack(np.meshgrid(*axes, indexing="ij"), axis=0)
    g = np.exp(-((x - p.reshape(3, 1, 1, 1)) ** 2).sum(axis=0) / (2.0 * sigma**2))
    shift = delta[moved].reshape(1, -1, 1, 1, 1) * (a.reshape(3, 1, 1, 1, 1) * g[None, None])
    pos = (x - src_lo.reshape(3, 1, 1, 1))[:, None] + shift
    kax = np.broadcast_to(np.arange(moved.size, dtype=float).reshape(-1, 1, 1, 1), pos.shape[1:])
    warped = map_coordinates(
        src, np.concatenate([kax[None], pos]), order=1, mode="nearest", output=np.float32
    )
    block = out[:, lo[0] : hi[0], lo[1] : hi[1], lo[2] : hi[2]]
    if keep is not None:
        kb = keep[lo[0] : hi[0], lo[1] : hi[1], lo[2] : hi[2]]
        warped = np.where(kb[None], block[moved], warped)
    block[moved] = np.clip(warped, 0.0, 1.0)
    return out


def test_the_grouped_warp_is_the_four_dimensional_one_bit_for_bit():
    """One trilinear pass per distinct offset gives the bytes the single (hypothesis, x, y, z)
    ndimage call gave, near the grid's edges too, with and without kept voxels."""
    rng = np.random.default_rng(5)
    r = 18
    for trial in range(6):
        n = 9
        h = rng.random((n, r, r, r)).astype(np.float32)
        delta = rng.choice([-1.0, -0.6, 0.0, 0.6, 1.0], size=n)
        delta[0] = 1.0  # something moves
        p = rng.integers(0, r, size=3) if trial % 2 else np.array([1, r - 2, 9])
        a = rng.normal(size=3)
        keep = rng.random((r, r, r)) < 0.1 if trial % 3 == 0 else None
        got = shift_toward(h, p, a, delta, 2.0, keep=keep)
        want = _shift_with_ndimage(h, p, a.astype(float), delta, 2.0, keep=keep)
        assert got.tobytes() == want.tobytes(), trial
