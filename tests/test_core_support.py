"""The table under the object (core.support): voxels under it, lines through it, runs with it."""

from __future__ import annotations

import numpy as np
import pytest

from core.grid import Grid
from core.probe import IdealProbe
from core.support import TableSupport, below_table


def grid_with_table_at(k: float, r: int = 10, pitch: float = 0.01) -> Grid:
    """A grid whose table-frame plane z = 0 lies ``k`` voxels above voxel layer 0's bottom face."""
    origin = (0.0, 0.0, -k * pitch + pitch / 2)  # centre of voxel (0, 0, 0)
    return Grid(shape=(r, r, r), origin=origin, pitch=pitch)


def test_voxels_wholly_under_the_table_top_are_below_it():
    # the plane 3 voxels above the grid's bottom: layers 0, 1, 2 are under it, layer 3 is not
    g = grid_with_table_at(3.0)
    below = below_table(g, np.eye(4))
    assert below[:, :, :3].all() and not below[:, :, 3:].any()
    # a plane inside layer 3 (3.4 voxels up): layer 3 is partly above, so not below
    below = below_table(grid_with_table_at(3.4), np.eye(4))
    assert below[:, :, :3].all() and not below[:, :, 3:].any()
    # the rest pose moves the object frame: raised 2 cm (2 voxels) in the table frame, the
    # plane is 2 voxels lower in the grid
    lift = np.eye(4)
    lift[2, 3] = 0.02
    assert below_table(g, lift)[:, :, 0].all() and not below_table(g, lift)[:, :, 1:].any()


def test_lines_that_come_up_through_the_table_are_ruled_out():
    g = grid_with_table_at(3.0)
    support = TableSupport(g, np.eye(4))
    targets = np.array([[5, 5, 6], [5, 5, 6], [5, 5, 6], [5, 5, 4]])
    approaches = np.array([
        [0.0, 0.0, 1.0],  # straight up: enters at the grid's bottom, under the table
        [0.0, 0.0, -1.0],  # down from above
        [1.0, 0.0, 0.0],  # sideways at the target's height (above the table)
        [0.6, 0.0, 0.8],  # up and sideways: enters the side face at z 4.5 - 0.75 * 5.5 < 3
    ])  # fmt: skip
    np.testing.assert_array_equal(support.feasible(targets, approaches), [False, True, True, False])
    gt = np.zeros(g.shape, bool)
    gt[4:7, 4:7, 3:7] = True
    probe = IdealProbe(gt, support=support)
    np.testing.assert_array_equal(probe.feasible(targets, approaches), [False, True, True, False])
    assert IdealProbe(gt).feasible(targets, approaches).all()


def test_a_run_with_the_table_known_leaves_nothing_under_it(tmp_path):
    from core.experiments.config import RunConfig
    from core.experiments.inputs import Resolver
    from core.experiments.results import compatible_value

    known = Resolver(RunConfig(object="mug", resolution=16, n=8, table="known")).inputs()
    unknown = Resolver(RunConfig(object="mug", resolution=16, n=8)).inputs()
    below = below_table(known.grid, known.obj.rest_pose)
    assert below.any() and not known.ground_truth[below].any()  # nothing of the mug there
    assert unknown.hypotheses[:, below].max() > 0  # the generator alone fills some of it
    assert known.hypotheses[:, below].max() == 0.0
    np.testing.assert_array_equal(known.hypotheses[:, ~below], unknown.hypotheses[:, ~below])
    assert not known.hidden[below].any()
    np.testing.assert_array_equal(known.hidden[~below], unknown.hidden[~below])
    assert known.info["table"] == {"known": True, "voxels_below": int(below.sum())}
    assert unknown.info["table"] == {"known": False, "voxels_below": None}
    # the default, and what a run from before the option did: the table unused
    assert compatible_value("table") == "unknown"


@pytest.mark.parametrize("strategy", ["variance", "information-gain"])
def test_with_the_table_known_no_touch_comes_up_through_it(strategy, tmp_path):
    from core.experiments.config import RunConfig
    from core.experiments.run import run_experiment

    cfg = RunConfig(object="mug", resolution=16, n=8, touches=6, strategy=strategy,
                    table="known", bounds=False, plots=False)  # fmt: skip
    res = run_experiment(cfg, tmp_path / strategy, quiet=True)
    assert res.loop is not None
    from core.experiments.inputs import Resolver

    inp = Resolver(cfg).inputs()
    support = TableSupport(inp.grid, np.asarray(inp.obj.rest_pose, dtype=float))
    recs = res.loop.exploration.records
    targets = np.array([r.target for r in recs])
    approaches = np.array([r.approach for r in recs])
    assert support.feasible(targets, approaches).all()
