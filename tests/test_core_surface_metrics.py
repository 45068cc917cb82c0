"""Chamfer distance and F-score: a hand-checked case, an exact voxelisation, and a real run."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from core import Belief, IdealProbe, explore, make_strategy
from core.grid import Grid
from core.surface_metrics import SurfaceScorer, chamfer_and_fscore
from core.voxelize import ground_truth_voxels


def test_chamfer_and_fscore_by_hand():
    # A = {0}, B = {1 mm, 3 mm} on z: A->B mean 1, B->A mean (1 + 3) / 2 = 2, Chamfer 1.5;
    # at tau = 1.5: precision 1/1, recall 1/2, F = 2/3
    a = [[0.0, 0.0, 0.0]]
    b = [[0.0, 0.0, 1.0], [0.0, 0.0, 3.0]]
    chamfer, f = chamfer_and_fscore(a, b, 1.5)
    assert chamfer == pytest.approx(1.5)
    assert f == pytest.approx(2 / 3)
    assert chamfer_and_fscore(np.zeros((0, 3)), b, 1.0) == (float("inf"), 0.0)


def test_a_box_voxelised_exactly_is_within_half_a_voxel():
    grid = Grid.cube(20, (0.0025, 0.0025, 0.0025), 0.005)  # voxel faces at multiples of 5 mm
    box = trimesh.creation.box(bounds=[[0.02, 0.02, 0.02], [0.07, 0.06, 0.05]])
    gt = ground_truth_voxels(box, grid)
    chamfer, f = SurfaceScorer.of(box, grid)(gt)
    # surface voxel centres sit half a pitch (2.5 mm) inside the faces; samples on the faces
    # are at most ~2.5 mm (plus the corner diagonal) from a centre
    assert 1.0 < chamfer < 3.5
    assert f > 0.9
    assert SurfaceScorer.of(box, grid)(np.zeros_like(gt))[1] == 0.0
    # the scorer's k-d tree of the surface, built once, answers as a fresh one does
    scorer = SurfaceScorer.of(box, grid)
    for shape in (gt, np.roll(gt, 2, axis=0), np.roll(gt, 1, axis=2)):
        pts = grid.indices_to_points(np.argwhere(shape))
        want = chamfer_and_fscore(pts, scorer.surface, scorer.threshold_m)
        got = chamfer_and_fscore(pts, scorer.surface, scorer.threshold_m, scorer._tree)
        assert got == want


def test_the_scorer_keeps_each_voxels_distance_and_answers_as_a_fresh_computation():
    grid = Grid.cube(20, (0.0025, 0.0025, 0.0025), 0.005)
    box = trimesh.creation.box(bounds=[[0.02, 0.02, 0.02], [0.07, 0.06, 0.05]])
    gt = ground_truth_voxels(box, grid)
    scorer = SurfaceScorer.of(box, grid)
    from core.geometry import surface_voxels

    queried = []
    real = type(scorer._tree).query

    class Counting(type(scorer._tree)):  # the same tree, counting the points it is asked
        def query(self, x, *a, **k):
            queried.append(len(x))
            return real(self, x, *a, **k)

    object.__setattr__(scorer, "_tree", Counting(scorer.surface))
    shapes = (gt, gt, np.roll(gt, 1, axis=2), gt)
    for shape in shapes:
        pts = grid.indices_to_points(np.argwhere(surface_voxels(shape)))
        want = chamfer_and_fscore(pts, scorer.surface, scorer.threshold_m)
        chamfer, f = scorer(shape)
        assert (chamfer, f) == (want[0] * 1000.0, want[1])  # every bit
    n_surface = int(surface_voxels(gt).sum())
    # the first shape's voxels once; the same shape again: nothing; the rolled one: only the
    # voxels it has that the box had not; the box again: nothing
    assert queried[0] == n_surface and len(queried) == 2
    rolled = surface_voxels(np.roll(gt, 1, axis=2)) & ~surface_voxels(gt)
    assert queried[1] == int(rolled.sum())


def test_chamfer_falls_and_fscore_rises_with_the_jaccard(shared_objects):
    from core import load_mesh, prepare

    obj = load_mesh(shared_objects / "025_mug.obj")
    prep = prepare(obj, resolution=24, n=20, seed=0)
    gt = prep.ground_truth
    scorer = SurfaceScorer.of(obj.mesh, prep.grid)
    ex = explore(
        Belief(prep.hypotheses), gt, IdealProbe(gt), make_strategy("variance"), touches=8, seed=0,
        surface=scorer,
    )  # fmt: skip
    assert len(ex.chamfer_mm) == len(ex.jaccard) == 9
    assert all(np.isfinite(ex.chamfer_mm)) and all(0 <= f <= 1 for f in ex.fscore)
    assert ex.jaccard[-1] > ex.jaccard[0]  # a run where the Jaccard rises ...
    assert ex.chamfer_mm[-1] < ex.chamfer_mm[0]  # ... the Chamfer falls
    assert ex.fscore[-1] > ex.fscore[0]  # ... and the F-score rises
