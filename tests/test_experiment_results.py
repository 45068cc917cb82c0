"""Results files, folder claims, the line-casting wrapper and the comparison rows."""

from __future__ import annotations

import json
import os
import time

import numpy as np
import pytest

from core import Grid, Observation, Outcome, ResultsError
from core.experiments.config import RunConfig
from core.experiments.folders import claim_folder
from core.experiments.results import (
    EXTRA_COLUMNS,
    TOUCH_COLUMNS,
    config_diff,
    format_cell,
    parse_vector,
    read_csv,
    write_csv,
)
from core.experiments.same_line import (
    COMPARISON_COLUMNS,
    LineCastingProbe,
    comparison_rows,
    discrepancy_stats,
)
from core.geometry import surface_voxels


def test_touch_columns_are_the_contract():
    assert TOUCH_COLUMNS == (
        "touch", "strategy", "probe", "outcome", "target", "approach", "contact_voxel",
        "n_path_voxels", "jaccard", "global_entropy", "select_s", "probe_s", "update_s",
        "contact_point", "force", "object_displacement_mm",
    )  # fmt: skip
    assert not set(TOUCH_COLUMNS) & set(EXTRA_COLUMNS)


def test_cells_round_trip_exactly(tmp_path):
    v = np.array([0.1, -1.0 / 3.0, 2.5e-9])
    assert format_cell(np.array([12, 3, 40])) == "12 3 40"
    assert format_cell(None) == ""
    assert format_cell(True) == "true"
    np.testing.assert_array_equal(parse_vector(format_cell(v)), v)  # repr round-trips exactly
    np.testing.assert_array_equal(parse_vector("12 3 40", int), [12, 3, 40])
    assert parse_vector("") is None
    write_csv(tmp_path / "x.csv", [{"a": v, "b": 1.0 / 7.0}, {"a": None}], ["a", "b"])
    rows = read_csv(tmp_path / "x.csv")
    np.testing.assert_array_equal(parse_vector(rows[0]["a"]), v)
    assert float(rows[0]["b"]) == 1.0 / 7.0
    assert rows[1] == {"a": "", "b": ""}


def test_config_diff_ignores_output_only_keys():
    a = RunConfig(object="mug").to_dict()
    b = dict(a, snapshots=True, plots=False)
    assert config_diff(a, b) == []
    c = dict(a, strategy="random", touches=3)
    assert config_diff(a, c) == ["strategy", "touches"]
    # tuples and lists compare equal (JSON round trip)
    assert config_diff({"x": (1, 2)}, {"x": [1, 2]}) == []


def test_claim_folder_rules(tmp_path):
    cfg = RunConfig(object="mug").to_dict()
    out = tmp_path / "run"
    assert claim_folder(out, cfg) is False  # nothing there: compute
    (out).mkdir()
    (out / "progress.json").write_text(json.dumps({"config": cfg}))
    assert claim_folder(out, cfg) is False  # unfinished, same config: recompute
    with pytest.raises(ResultsError, match=r"run holds a run with a different config.*touches"):
        claim_folder(out, dict(cfg, touches=3))
    (out / "progress.json").unlink()
    (out / "summary.json").write_text(json.dumps({"config": cfg, "jaccard": [0.1]}))
    assert claim_folder(out, cfg) is True  # finished: skip
    assert claim_folder(out, cfg, force=True) is False  # --force: recompute
    with pytest.raises(ResultsError, match="strategy: 'variance' -> 'random'"):
        claim_folder(out, dict(cfg, strategy="random"), force=True)  # never overwritten
    (out / "summary.json").write_text("{not json")
    with pytest.raises(ResultsError, match="unreadable"):
        claim_folder(out, cfg)


def test_results_from_before_an_option_stay_valid_and_keep_their_key(tmp_path):
    from core.experiments.results import COMPATIBLE_DEFAULTS, LEGACY_VALUES
    from core.experiments.sweep import run_key

    # before --score every run used the thesis's target rule, and before --warp the prior's
    # hypotheses as they were: a config without the key means that
    old_run = RunConfig(object="mug", score="target", warp=0.0)
    cfg = old_run.to_dict()
    gone = COMPATIBLE_DEFAULTS | set(LEGACY_VALUES) | {"bounds"}
    old = {k: v for k, v in cfg.items() if k not in gone}  # as written before
    out = tmp_path / "run"
    out.mkdir()
    (out / "summary.json").write_text(json.dumps({"config": old, "jaccard": [0.1]}))
    assert claim_folder(out, cfg) is True  # the same run: the new options at their defaults
    with pytest.raises(ResultsError, match="observation"):
        claim_folder(out, dict(cfg, observation="patch"))
    # at their defaults the new options leave a run's key as it was; changed, they enter it
    with pytest.raises(ResultsError, match="score"):
        claim_folder(out, dict(cfg, score="line"))  # the new default is another run
    with pytest.raises(ResultsError, match="warp"):
        claim_folder(out, dict(cfg, warp=2.0))
    key = run_key(old_run)
    assert key == run_key(RunConfig(object="mug", seed=0, score="target", warp=0.0))
    assert run_key(old_run.replace(latency_steps=5)) != key
    assert run_key(RunConfig(object="mug", warp=0.0)) != key  # line scoring enters the key
    assert run_key(RunConfig(object="mug", score="target")) != key  # and so does the warp
    # ... namely the hash of the options without them (what the key was before they existed)
    from core.experiments.sweep import _key_dict
    from core.io import content_key

    before = {
        k: v
        for k, v in _key_dict(old_run).items()
        if k not in gone and k not in ("snapshots", "plots", "video")
    }
    assert content_key(before)[:12] == key


class _FakeProbe:
    """Reports contact one voxel further along x than the true surface (like a padded tip)."""

    name = "physical"

    def __init__(self, shift):
        self.shift = np.asarray(shift)
        self.calls = 0

    def touch(self, target, approach, start):
        self.calls += 1
        return Observation(
            np.zeros((0, 3)),
            np.asarray(target) + self.shift,
            Outcome.CONTACT,
            {"contact_point": [0.0, 0.0, 0.0]},
        )


class _FakeIdeal:
    name = "ideal"

    def __init__(self):
        self.lines = []

    def touch(self, target, approach, start):
        self.lines.append((tuple(target), tuple(approach), tuple(start)))
        if target[0] < 0:
            return Observation(np.zeros((0, 3)), None, Outcome.MISS)
        return Observation(np.zeros((0, 3)), np.asarray(target), Outcome.CONTACT)


class _Rec:
    def __init__(self, touch, jaccard):
        self.touch = touch
        self.jaccard = jaccard


def test_line_casting_probe_casts_the_same_line_and_rows_measure_distance():
    grid = Grid.cube(10, origin=(0.0, 0.0, 0.0), pitch=0.004)  # 4 mm voxels
    ideal = _FakeIdeal()
    wrapped = LineCastingProbe(_FakeProbe([2, 1, 0]), ideal)
    assert wrapped.name == "physical"
    lines = []
    for target in [(3, 3, 3), (5, 5, 5), (-1, 0, 0)]:
        obs = wrapped.touch(np.array(target), np.array([1.0, 0, 0]), np.array([0, 3, 3]))
        assert obs.contact_voxel.tolist() == (np.array(target) + [2, 1, 0]).tolist()
        lines.append(wrapped.calls[-1])
        assert ideal.lines[-1] == (target, (1.0, 0.0, 0.0), (0, 3, 3))
    rows = comparison_rows(
        [_Rec(1, 0.4), _Rec(2, 0.5), _Rec(3, 0.55)], lines, [0.3, 0.41, 0.52, 0.6], grid
    )
    assert set(rows[0]) == set(COMPARISON_COLUMNS)
    assert rows[0]["distance_voxels"] == pytest.approx(np.sqrt(5))
    assert rows[0]["distance_mm"] == pytest.approx(np.sqrt(5) * 4.0)
    assert rows[0]["neighbour"] is False  # Chebyshev distance 2
    assert rows[0]["jaccard_ideal"] == 0.41 and rows[0]["jaccard_physical"] == 0.4
    # the ideal probe missed on the third line: no distance
    assert rows[2]["outcome_ideal_same_line"] == "miss"
    assert rows[2]["distance_voxels"] is None
    # contact point (origin) vs ideal voxel (3,3,3) centre = 12 mm along each axis
    assert rows[0]["contact_point_to_ideal_voxel_mm"] == pytest.approx(np.sqrt(3) * 12.0)
    stats = discrepancy_stats(rows)
    assert stats["both_contact"] == 2 and stats["equal_voxel"] == 0
    assert stats["within_26_neighbourhood"] == 0
    assert stats["mean_voxels"] == pytest.approx(np.sqrt(5))
    assert stats["same_outcome"] == 2


def test_shape_pictures_are_fast_pngs(tmp_path):
    from core.experiments import plots

    r = 40
    x, y, z = np.meshgrid(*[np.arange(r)] * 3, indexing="ij")
    gt = (x - 20) ** 2 + (y - 20) ** 2 + 2 * (z - 15) ** 2 < 150
    comb = np.clip(1 - np.sqrt((x - 20) ** 2 + (y - 18) ** 2 + (z - 15) ** 2) / 15, 0, 1)
    plots.jaccard_plot(tmp_path / "warm.png", {"a": [0.1, 0.2]})  # import matplotlib once
    t0 = time.perf_counter()
    plots.shape_pictures(
        tmp_path / "s.png",
        gt,
        comb,
        comb >= 0.5,
        contact_voxels=np.array([[20, 8, 15]]),
        path_voxels=np.array([[20, i, 15] for i in range(8)]),
    )
    seconds = time.perf_counter() - t0
    assert (tmp_path / "s.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert seconds < 10.0  # generous: the target (< 2 s) is printed by bench_sweep
    # depth map: the sphere's nearest point seen from above is at the top (shade 1 - 0.75*t)
    top = plots.depth_map(gt, axis=2, reverse=True)
    assert np.isnan(top[0, 0]) and np.nanmax(top) <= 1.0
    surf = surface_voxels(gt)
    assert surf.sum() < gt.sum() and not surf[20, 20, 15]


def test_surface_voxels_against_brute_force():
    rng = np.random.default_rng(3)
    occ = rng.random((6, 7, 5)) < 0.6
    ref = np.zeros_like(occ)
    for i, j, k in np.argwhere(occ):
        for d in [(1, 0, 0), (-1, 0, 0), (0, 1, 0), (0, -1, 0), (0, 0, 1), (0, 0, -1)]:
            n = (i + d[0], j + d[1], k + d[2])
            inside = all(0 <= n[a] < occ.shape[a] for a in range(3))
            if not inside or not occ[n]:
                ref[i, j, k] = True
    np.testing.assert_array_equal(surface_voxels(occ), ref)


def test_sources_installed_inside_another_repository_name_no_commit(tmp_path):
    # pip install . into a virtual environment inside a user's own repository: git found
    # that repository, and every summary named its commit as the harness's sources
    import shutil
    import subprocess
    import sys
    from pathlib import Path

    import core

    if shutil.which("git") is None:
        pytest.skip("git is not installed")
    repo = tmp_path / "their_project"
    site = repo / ".venv" / "site-packages"
    site.mkdir(parents=True)
    run = {"cwd": repo, "check": True, "capture_output": True}
    subprocess.run(["git", "init", "-q"], **run)
    (repo / ".gitignore").write_text(".venv/\n")
    subprocess.run(["git", "add", ".gitignore"], **run)
    subprocess.run(
        ["git", "-c", "user.name=a", "-c", "user.email=a@b", "commit", "-qm", "x"], **run
    )
    shutil.copytree(Path(core.__file__).parent, site / "core",
                    ignore=shutil.ignore_patterns("__pycache__"))  # fmt: skip
    probe = ("from core.experiments.results import git_commit; "
             "from core.prior.config import git_commit as g; print(git_commit(), g())")  # fmt: skip
    out = subprocess.run([sys.executable, "-c", probe], cwd=tmp_path, capture_output=True,
                         text=True, env={"PYTHONPATH": str(site), "PATH": os.environ["PATH"]})  # fmt: skip
    assert out.stdout.split() == ["None", "unknown"], out.stderr


def test_a_claim_from_another_machine_says_how_to_release_it(tmp_path):
    # a job killed on a cluster node (SIGKILL) leaves its marker; from another node it was
    # refused forever with no word of what to do
    from core.experiments.folders import CLAIM, holding

    folder = tmp_path / "run"
    folder.mkdir()
    (folder / CLAIM).write_text(json.dumps({"pid": 1234, "host": "node-a", "started": 0}))
    with pytest.raises(ResultsError) as e, holding(folder):
        pass
    assert str(e.value).endswith(
        f"(pid 1234 on node-a); wait for it or choose another --out (if it no longer runs on "
        f"node-a, remove {folder / CLAIM})"
    )
    (folder / CLAIM).unlink()
    with holding(folder):  # released: taken
        assert (folder / CLAIM).is_file()
