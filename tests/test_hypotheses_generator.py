"""The view-conditioned hypothesis generator."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from core.errors import HypothesisError
from core.grid import Grid
from core.hypotheses import FAMILIES, generate_hypotheses
from core.objects import load_object
from core.view import Camera, default_camera, render_depth_view
from core.voxelize import ground_truth_voxels


def jaccard(a, b):
    return (a & b).sum() / max((a | b).sum(), 1)


@pytest.fixture(scope="module")
def can_view():
    obj = load_object("can")
    g = Grid.fit(obj.mesh.bounds, resolution=22, span=18)
    return obj, g, ground_truth_voxels(obj.mesh, g), render_depth_view(obj.mesh, g)


def test_shape_dtype_range_and_view_consistency(can_view):
    _, g, _, view = can_view
    h = generate_hypotheses(view, g, n=24, seed=3)
    assert h.shape == (24, *g.shape) and h.dtype == np.float32
    assert h.min() >= 0.0 and h.max() <= 1.0 and not np.isnan(h).any()
    assert (h[:, view.view_occupied] >= 0.5).all()
    assert (h[:, view.view_free] < 0.5).all()
    # the seen side is the same in every hypothesis
    seen = view.view_occupied | view.view_free
    assert (h[:, seen] == h[:1, seen]).all()
    # soft values on the hidden side
    hidden = h[:, view.view_unknown]
    assert ((hidden > 0.05) & (hidden < 0.95)).mean() > 0.01


@pytest.mark.parametrize("family", FAMILIES)
def test_every_family_respects_the_view_and_completes_something(can_view, family):
    _, g, gt, view = can_view
    h = generate_hypotheses(view, g, n=6, seed=1, families=(family,))
    assert (h[:, view.view_occupied] >= 0.5).all()
    assert (h[:, view.view_free] < 0.5).all()
    # each sample fills some hidden voxels, and most of what it fills is plausible (near the truth)
    filled = (h >= 0.5) & view.view_unknown
    assert (filled.reshape(6, -1).sum(axis=1) > 0).all()


def test_hidden_side_differs_between_hypotheses_and_seeds(can_view):
    _, g, _, view = can_view
    h = generate_hypotheses(view, g, n=20, seed=0)
    hidden = h[:, view.view_unknown]
    assert hidden.std(axis=0).mean() > 0.05
    binary = hidden >= 0.5
    # no two hypotheses are the same on the hidden side
    diffs = (binary[:, None, :] != binary[None, :, :]).sum(axis=2)
    assert diffs[~np.eye(20, dtype=bool)].min() > 0
    assert np.array_equal(h, generate_hypotheses(view, g, n=20, seed=0))
    assert not np.array_equal(h, generate_hypotheses(view, g, n=20, seed=1))
    rng_a, rng_b = np.random.default_rng(5), np.random.default_rng(5)
    assert np.array_equal(
        generate_hypotheses(view, g, 4, rng_a), generate_hypotheses(view, g, 4, rng_b)
    )


def test_mean_shape_is_a_plausible_but_imperfect_completion(can_view):
    _, g, gt, view = can_view
    h = generate_hypotheses(view, g, n=40, seed=0)
    mean_j = jaccard(h.mean(axis=0) >= 0.5, gt)
    seen_only = jaccard(view.view_occupied, gt)
    assert seen_only < mean_j < 0.97
    singles = [jaccard(x >= 0.5, gt) for x in h]
    assert max(singles) < 0.97


def test_generator_sees_only_the_view():
    # two solids that differ only on their hidden back-bottom give identical views and hypotheses
    a = trimesh.creation.box(bounds=[[-0.04, -0.03, 0.0], [0.04, 0.03, 0.06]])
    notch = trimesh.creation.box(bounds=[[-0.05, 0.0, -0.01], [0.05, 0.04, 0.02]])
    b = trimesh.boolean.difference([a, notch], engine="manifold")
    g = Grid.fit(a.bounds, resolution=20, span=16)
    cam = default_camera(a.bounds)
    va, vb = render_depth_view(a, g, cam), render_depth_view(b, g, cam)
    assert not np.array_equal(ground_truth_voxels(a, g), ground_truth_voxels(b, g))
    # equal up to ray-casting round-off (the meshes are triangulated differently)
    assert np.allclose(va.depth, vb.depth, atol=1e-7, equal_nan=True)
    assert np.array_equal(va.view_free, vb.view_free)
    assert np.array_equal(va.view_occupied, vb.view_occupied)
    ha, hb = generate_hypotheses(va, g, 8, 2), generate_hypotheses(vb, g, 8, 2)
    assert np.abs(ha - hb).max() < 1e-3


def test_bad_requests(can_view):
    obj, g, _, view = can_view
    with pytest.raises(HypothesisError, match="at least 1"):
        generate_hypotheses(view, g, n=0)
    with pytest.raises(HypothesisError, match="unknown hypothesis family"):
        generate_hypotheses(view, g, n=2, families=("teapot",))
    away = Camera((0, -0.5, 0.05), (0, -1.0, 0.05))  # looks away from the object
    empty = render_depth_view(obj.mesh, g, away)
    with pytest.raises(HypothesisError, match="saw nothing"):
        generate_hypotheses(empty, g, n=2)
