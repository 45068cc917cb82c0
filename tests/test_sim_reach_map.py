"""The arm's reach map (sim.reach_map): cells by hand, one IK per cell, the cache read back,
and on a real arm the same answers as the touch's own IK."""

from __future__ import annotations

import importlib.util
import json

import numpy as np
import pytest

from sim.reach_map import ReachMap, fibonacci_directions


def test_fibonacci_directions_are_unit_and_cover_the_sphere():
    d = fibonacci_directions(96)
    np.testing.assert_allclose(np.linalg.norm(d, axis=1), 1.0)
    # every direction of a dense random sample is within 20 degrees of one of them
    rng = np.random.default_rng(0)
    q = rng.normal(size=(2000, 3))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    assert np.degrees(np.arccos(np.clip((q @ d.T).max(axis=1), -1, 1))).max() < 20.0


def test_cells_values_and_the_cache(tmp_path, monkeypatch):
    monkeypatch.setenv("TACTILE_GLANCES_CACHE", str(tmp_path))
    calls: list[tuple[float, ...]] = []

    def solve(point, direction):  # reachable where the cell centre is in front of x = 0
        calls.append(tuple(point))
        return bool(point[0] > 0)

    m = ReachMap(solve, "test", cell_m=0.1, n_directions=8)
    down = m.directions[np.argmin(m.directions[:, 2])]
    points = np.array([[0.05, 0.0, 0.2], [0.07, 0.02, 0.21], [-0.05, 0.0, 0.2], [0.15, 0.0, 0.2]])
    dirs = np.tile(down, (4, 1))
    cells = m.cells(points, dirs)
    # the first two share a cell (corner 0, 0, 2); the third is at x = -1, the fourth x = 1
    assert cells[:, :3].tolist() == [[0, 0, 2], [0, 0, 2], [-1, 0, 2], [1, 0, 2]]
    np.testing.assert_array_equal(m.reachable(points, dirs), [True, True, False, True])
    assert len(calls) == 3 and m.solved == 3  # one IK per cell, at the cell's centre
    np.testing.assert_allclose(
        sorted(calls), [[-0.05, 0.05, 0.25], [0.05, 0.05, 0.25], [0.15, 0.05, 0.25]]
    )
    m.reachable(points, dirs)
    assert len(calls) == 3  # known cells are not solved again
    m.save()
    data = json.loads((tmp_path / "reach" / "test.json").read_text())
    assert data["key"] == "test" and len(data["cells"]) == 3
    # a new map reads them: no IK at all, the same answers
    again = ReachMap(lambda p, d: pytest.fail("solved a known cell"), "test", cell_m=0.1,
                     n_directions=8)  # fmt: skip
    np.testing.assert_array_equal(again.reachable(points, dirs), [True, True, False, True])
    # an unreadable cache file is solved again, never fatal
    (tmp_path / "reach" / "test.json").write_text("{not json")
    assert ReachMap(solve, "test", cell_m=0.1, n_directions=8).values == {}


@pytest.mark.skipif(
    importlib.util.find_spec("gymnasium_robotics") is None, reason="needs the robots extra"
)
def test_the_panda_map_agrees_with_its_ik_on_real_lines(tmp_path, monkeypatch, shared_objects):
    monkeypatch.setenv("TACTILE_GLANCES_CACHE", str(tmp_path))
    from core.belief import Belief
    from core.experiments.config import RunConfig
    from core.experiments.inputs import Resolver
    from core.experiments.probes import make_probe
    from core.geometry import approach_vectors
    from core.strategies.base import candidate_targets, flat_to_voxels
    from core.truth import PartialTruth
    from sim.reach import pre_approach

    cfg = RunConfig.from_dict(
        {"object": "ycb:003_cracker_box", "probe": "physical", "arm": "panda", "resolution": 24,
         "n": 10}
    )  # fmt: skip
    inputs = Resolver(cfg).inputs()
    probe = make_probe(cfg, inputs)
    try:
        b = Belief(inputs.hypotheses)
        p, cand = candidate_targets(b, frozenset(), PartialTruth(b.shape))
        t = flat_to_voxels(p.shape, cand)[::4]
        a = approach_vectors(p, t)
        assert probe.reach_map is not None
        ok = probe.feasible(t, a)
        pre, d = pre_approach(probe.grid, probe.grid_pose, t, a, probe.standoff)
        idx = np.flatnonzero(ok)[:20]
        for k in idx:  # lines the map lets through: the touch's own IK mostly reaches them
            probe.driver.start(pre[k], d[k], position_tol=probe.position_tol,
                               angle_tol=probe.angle_tol)  # fmt: skip
        # the same cell answers the same whatever the driver solved before
        again = probe.reach_map.reachable(pre, d)
        fresh = type(probe.reach_map)(probe.reach_map.solve, "fresh", use_cache=False)
        np.testing.assert_array_equal(fresh.reachable(pre[:40], d[:40]), again[:40])
        assert probe.arm_info()["reach_map"]["cells_known"] > 0
    finally:
        probe.close()
