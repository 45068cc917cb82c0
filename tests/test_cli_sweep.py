"""``sweep`` and ``report``: kill-and-resume, Ray vs process pool, report numbers recomputed."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from core.cli import main
from core.experiments.results import TIMING_COLUMNS, read_csv

GRID = [
    "--objects", "box", "mug",
    "--strategies", "random", "entropy",
    "--weights", "normalized", "unnormalized",
    "--resolution", "16", "--n", "10", "--touches", "3",
    "--no-plots", "--no-progress",
]  # fmt: skip
N_RUNS = 8


def _strip(rows, drop=TIMING_COLUMNS | {"seconds"}):
    return [{k: v for k, v in r.items() if k not in drop} for r in rows]


def _differences(a, b, path=""):
    """Paths where two snapshots differ (for readable assertion messages)."""
    if isinstance(a, dict) and isinstance(b, dict):
        return [
            d
            for k in sorted(set(a) | set(b))
            for d in _differences(a.get(k), b.get(k), f"{path}/{k}")
        ]
    if isinstance(a, list) and isinstance(b, list) and len(a) == len(b):
        return [
            d
            for i, (x, y) in enumerate(zip(a, b, strict=True))
            for d in _differences(x, y, f"{path}[{i}]")
        ]
    return [] if a == b else [f"{path}: {a!r:.60} != {b!r:.60}"]


def _snapshot(root: Path) -> dict:
    """Everything a sweep wrote, minus wall-time measurements."""
    out = {"runs.csv": _strip(read_csv(root / "runs.csv"))}
    for folder in sorted((root / "runs").iterdir()):
        s = json.loads((folder / "summary.json").read_text())
        s.pop("timings")
        s["versions"].pop("git_commit", None)
        out[folder.name] = {"summary": s, "touches": _strip(read_csv(folder / "touches.csv"))}
    return out


@pytest.fixture(scope="module")
def uninterrupted(tmp_path_factory):
    root = tmp_path_factory.mktemp("sweep") / "a"
    assert main(["sweep", *GRID, "--workers", "1", "--out", str(root)]) == 0
    return root


def test_sweep_writes_index_and_runs(uninterrupted):
    rows = read_csv(uninterrupted / "runs.csv")
    assert len(rows) == N_RUNS and all(r["status"] == "finished" for r in rows)
    assert {r["object"] for r in rows} == {"box", "mug"}
    spec = json.loads((uninterrupted / "sweep.json").read_text())["spec"]
    assert spec["strategies"] == ["random", "entropy"] and spec["objects"] == ["box", "mug"]
    for r in rows:
        s = json.loads((uninterrupted / r["folder"] / "summary.json").read_text())
        assert s["config"]["strategy"] == r["strategy"] and s["config"]["weights"] == r["weights"]
        assert float(r["jaccard_final"]) == s["jaccard"][-1]


def test_kill_and_resume_equals_uninterrupted(uninterrupted, tmp_path):
    root = tmp_path / "b"
    cmd = [sys.executable, "-m", "core.cli", "sweep", *GRID, "--workers", "1", "--out", str(root)]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    finished: dict[Path, int] = {}
    try:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and proc.poll() is None:
            found = list(root.glob("runs/*/summary.json"))
            if found:
                break
            time.sleep(0.01)
        os.kill(proc.pid, signal.SIGKILL)  # at any moment: maybe mid-write of the next run
    finally:
        proc.wait(timeout=30)
    finished = {p: p.stat().st_mtime_ns for p in root.glob("runs/*/summary.json")}
    assert 1 <= len(finished) < N_RUNS, "the sweep should have been killed part way"
    # restart: finishes the rest, recomputes nothing that was finished
    assert main(["sweep", *GRID, "--workers", "1", "--out", str(root)]) == 0
    for p, mtime in finished.items():
        assert p.stat().st_mtime_ns == mtime
    assert not _differences(_snapshot(root), _snapshot(uninterrupted))
    assert not list(root.glob("runs/*/progress.json"))
    # a third start has nothing to do
    assert main(["sweep", *GRID, "--workers", "1", "--out", str(root)]) == 0
    for p, mtime in finished.items():
        assert p.stat().st_mtime_ns == mtime


def test_sweep_refuses_a_different_grid(uninterrupted, capsys):
    before = (uninterrupted / "sweep.json").read_bytes()
    grid = [a if a != "3" else "4" for a in GRID]  # --touches 4
    assert main(["sweep", *grid, "--out", str(uninterrupted)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "different grid" in err[0]
    assert (uninterrupted / "sweep.json").read_bytes() == before


def test_process_pool_and_ray_give_identical_results(uninterrupted, tmp_path):
    pytest.importorskip("ray", reason="ray not installed (pip install 'tactile-glances[ray]')")
    from core.experiments.sweep import SweepSpec, run_sweep

    base = {"resolution": 16, "n": 10, "touches": 3, "plots": False}
    spec = SweepSpec(
        objects=["box", "mug"],
        strategies=["random", "entropy"],
        weights=["normalized", "unnormalized"],
        base=base,
    )
    pool = run_sweep(spec, tmp_path / "pool", workers=2, progress=False)
    ray = run_sweep(spec, tmp_path / "ray", workers=2, ray="local", progress=False)
    assert pool.computed == ray.computed == N_RUNS
    assert not _differences(_snapshot(tmp_path / "pool"), _snapshot(tmp_path / "ray"))
    # and both equal the sequential sweep
    assert not _differences(_snapshot(tmp_path / "pool"), _snapshot(uninterrupted))


def test_report_matches_numbers_recomputed_from_run_files(uninterrupted):
    assert main(["report", str(uninterrupted)]) == 0
    report = read_csv(uninterrupted / "report.csv")
    assert len(report) == 4  # 2 strategies x 2 weight modes, ideal probe, one step size
    md = (uninterrupted / "report.md").read_text()
    assert "## normalized weights, step size 1" in md and "## unnormalized weights" in md
    assert list(uninterrupted.glob("report_*.png"))
    for row in report:
        curves = []
        for r in read_csv(uninterrupted / "runs.csv"):
            if (r["strategy"], r["score"], r["weights"], r["probe"]) != (
                row["strategy"],
                row["score"] or r["score"],  # strategies without a scoring rule: any
                row["weights"],
                row["probe"],
            ):
                continue
            folder = uninterrupted / r["folder"]
            j0 = json.loads((folder / "summary.json").read_text())["jaccard"][0]
            curves.append([j0] + [float(t["jaccard"]) for t in read_csv(folder / "touches.csv")])
        curves = np.array(curves)  # one run per object (one seed)
        assert int(row["n_objects"]) == 2 == curves.shape[0]
        mean = curves.mean(axis=0)
        for t in range(4):
            assert float(row[f"j_{t}"]) == pytest.approx(mean[t], abs=1e-12)
        imp = curves[:, -1] - curves[:, 0]
        assert float(row["improvement_mean"]) == pytest.approx(imp.mean(), abs=1e-12)
        assert float(row["improvement_std"]) == pytest.approx(np.std(imp, ddof=1), abs=1e-12)
        assert f"{mean[-1]:.3f}" in md


def test_a_failed_run_does_not_stop_the_sweep(tmp_path, capsys):
    from core.experiments.config import RunConfig
    from core.experiments.sweep import run_folder

    root = tmp_path / "s"
    grid = ["--objects", "box", "--strategies", "random", "entropy", "--resolution", "16",
            "--n", "10", "--touches", "1", "--no-plots", "--no-progress", "--workers", "1"]  # fmt: skip
    # someone else's results sit where the entropy run would go: never overwritten
    cfg = RunConfig(object="box", strategy="entropy", resolution=16, n=10, touches=1, plots=False)
    foreign = run_folder(root, cfg)
    foreign.mkdir(parents=True)
    text = json.dumps({"config": {**cfg.to_dict(), "touches": 99}, "jaccard": [0.5]})
    (foreign / "summary.json").write_text(text)
    assert main(["sweep", *grid, "--out", str(root)]) == 1
    err = capsys.readouterr().err
    assert "1 run(s) failed" in err
    rows = {r["strategy"]: r for r in read_csv(root / "runs.csv")}
    assert rows["random"]["status"] == "finished"
    assert rows["entropy"]["status"] == "failed"
    assert "ResultsError" in rows["entropy"]["error"] and "touches" in rows["entropy"]["error"]
    assert (foreign / "summary.json").read_text() == text


@pytest.mark.parametrize("text", ['{"config": 3}', "[1, 2]", "null", '{"jaccard'])
def test_a_summary_that_is_not_a_runs_fails_its_run_only_and_is_kept(text, tmp_path, capsys):
    from core.experiments.config import RunConfig
    from core.experiments.sweep import run_folder

    root = tmp_path / "s"
    grid = ["--objects", "box", "--strategies", "entropy", "--resolution", "16", "--n", "10",
            "--touches", "1", "--no-plots", "--no-bounds", "--no-progress", "--workers", "1"]  # fmt: skip
    cfg = RunConfig(object="box", strategy="entropy", resolution=16, n=10, touches=1,
                    plots=False, bounds=False)  # fmt: skip
    folder = run_folder(root, cfg)
    folder.mkdir(parents=True)
    (folder / "summary.json").write_text(text)  # '{"config": 3}' was a TypeError traceback
    assert main(["sweep", *grid, "--out", str(root)]) == 1
    assert "move it away to run it again" in read_csv(root / "runs.csv")[0]["error"]
    assert "moved away first" in capsys.readouterr().err
    assert (folder / "summary.json").read_text() == text


def test_sweep_config_file_fills_options_the_command_line_does_not_give(tmp_path, capsys):
    cfg = tmp_path / "study.toml"
    cfg.write_text(
        'objects = ["box"]\nstrategies = ["random", "variance"]\nseeds = [0, 1]\n'
        "resolution = 16\nn = 8\ntouches = 1\nplots = false\nprogress = false\nworkers = 1\n"
    )
    out = tmp_path / "s"
    # --touches on the command line wins over the file's
    assert main(["sweep", "--config", str(cfg), "--touches", "2", "--out", str(out)]) == 0
    rows = read_csv(out / "runs.csv")
    assert len(rows) == 4 and {r["strategy"] for r in rows} == {"random", "variance"}
    assert {r["touches"] for r in rows} == {"2"} and {r["seed"] for r in rows} == {"0", "1"}
    assert (out / "study.toml").read_text() == cfg.read_text()  # copied into the sweep folder
    bad = tmp_path / "bad.toml"
    bad.write_text("strateggies = ['random']\n")
    assert main(["sweep", "--config", str(bad), "--out", str(tmp_path / "b")]) == 2
    assert "unknown option 'strateggies'" in capsys.readouterr().err
    assert main(["sweep", "--objects", "box"]) == 2  # no --out anywhere
    assert "--out DIR" in capsys.readouterr().err


def test_sweep_command_line_wins_even_at_the_default_value(tmp_path):
    # the file sets warp and touches away from their defaults; the command line sets them back
    # to the defaults (--warp 2, --touches 10 would be skipped by a "differs from the default"
    # test, and the file's values would silently win)
    from core.commands.sweep import given_options
    from core.experiments.config import DEFAULTS

    assert DEFAULTS["warp"] == 2.0
    cfg = tmp_path / "study.toml"
    cfg.write_text(
        'objects = ["box"]\nstrategies = ["random"]\nresolution = 16\nn = 8\ntouches = 3\n'
        "warp = 0\nplots = false\nbounds = false\nprogress = false\nworkers = 1\n"
    )
    out = tmp_path / "s"
    argv = ["sweep", "--config", str(cfg), "--warp", "2", "--touches", "1", "--out", str(out)]
    assert given_options(argv) == {"config", "warp", "touches", "out"}
    assert main(argv) == 0
    (row,) = read_csv(out / "runs.csv")
    summary = json.loads((out / row["folder"] / "summary.json").read_text())
    assert summary["config"]["warp"] == 2.0 and summary["config"]["touches"] == 1
    assert summary["config"]["resolution"] == 16  # what the command line left alone: the file's


def test_prebuild_builds_each_distinct_input_once():
    from core.experiments.config import RunConfig
    from core.experiments.sweep_spec import SweepSpec, prebuild_keys

    spec = SweepSpec(
        objects=["box", "can"], strategies=["random", "variance"], probes=["ideal", "physical"],
        seeds=[0, 1], base={"resolution": 16, "n": 8},
    )  # fmt: skip
    keys = prebuild_keys(spec.configs())
    # per object and seed: one ideal build (inputs) and one physical (inputs + decomposition)
    assert len(spec.configs()) == 16 and len(keys) == 8
    assert {(k.object, k.seed, k.probe) for k in keys} == {
        (o, s, p) for o in ("box", "can") for s in (0, 1) for p in ("ideal", "physical")
    }
    assert all(isinstance(k, RunConfig) for k in keys)


def test_the_bounds_of_each_input_and_weight_mode_are_computed_once_before_the_runs():
    from core.experiments.sweep_spec import SweepSpec, bound_modes, prebuild_keys

    spec = SweepSpec(
        objects=["box"], strategies=["random", "variance"], weights=["normalized", "unnormalized"],
        seeds=[0, 1], base={"resolution": 16, "n": 8},
    )  # fmt: skip
    configs = spec.configs()
    keys = prebuild_keys(configs)
    assert len(keys) == 2  # one per seed
    assert [bound_modes(k, configs) for k in keys] == [("normalized", "unnormalized")] * 2
    from dataclasses import replace

    off = [replace(c, bounds=False) for c in configs]
    assert bound_modes(keys[0], off) == ()


def test_a_sweep_computes_its_bounds_once_and_every_run_reads_them(tmp_path, monkeypatch):
    monkeypatch.setenv("TACTILE_GLANCES_CACHE", str(tmp_path / "cache"))
    import core.experiments.run as run_mod

    out = tmp_path / "s"
    args = ["sweep", "--objects", "box", "--strategies", "random", "variance",
            "--resolution", "16", "--n", "8", "--touches", "2", "--no-plots", "--no-progress",
            "--workers", "1", "--out", str(out)]  # fmt: skip
    computed = []
    real = run_mod.upper_bounds_and_weights

    def counting(*a, **k):
        computed.append(1)
        return real(*a, **k)

    monkeypatch.setattr(run_mod, "upper_bounds_and_weights", counting)
    assert main(args) == 0
    assert len(computed) == 1  # two runs, one (inputs, mode): one computation
    for summary in out.rglob("summary.json"):
        t = json.loads(summary.read_text())["timings"]
        assert t["upper_bounds_compute_s"] > 0 and t["upper_bounds_s"] < t["upper_bounds_compute_s"]


def test_random_lines_are_common_to_both_probes_and_the_report_has_intervals(tmp_path):
    # two objects x seeds 0 1 2 x random/variance x ideal/physical (floating fingertip)
    out = tmp_path / "crn"
    args = [
        "sweep", "--objects", "box", "can", "--strategies", "random", "variance",
        "--probes", "ideal", "physical", "--fingertip", "floating", "--seeds", "0", "1", "2",
        "--resolution", "16", "--n", "8", "--touches", "3", "--no-plots", "--no-progress",
        "--out", str(out),
    ]  # fmt: skip
    assert main(args) == 0
    rows = read_csv(out / "runs.csv")
    lines: dict[tuple, list] = {}
    for r in rows:
        if r["strategy"] == "random":
            touches = read_csv(out / r["folder"] / "touches.csv")
            lines[(r["object"], r["seed"], r["probe"])] = [
                (t["target"], t["approach"]) for t in touches
            ]
    same = total = 0
    for (obj, seed, probe), ls in lines.items():
        if probe == "physical":
            ideal = lines[(obj, seed, "ideal")]
            same += sum(a == b for a, b in zip(ls, ideal, strict=True))
            total += len(ls)
    assert total == 18 and same / total >= 0.9
    assert main(["report", str(out), "--no-plots"]) == 0
    md = (out / "report.md").read_text()
    assert "Δ runs [95% CI]" in md and "(n = 6)" in md
    # the default warps the hypotheses (--warp 2): the labels say so
    assert (
        "| physical (floating) - ideal | random {warp 2}, normalized, step 1, tempered | 6 |" in md
    )
    assert (
        "| variance [line] {warp 2} - random {warp 2} | ideal, normalized, step 1, tempered | 6 |"
        in md
    )


def test_the_fingertip_motion_options_change_only_physical_runs_and_old_runs_mean_their_legacy_values():
    from dataclasses import replace

    from core.experiments.config import RunConfig
    from core.experiments.results import compatible_value, config_diff
    from core.experiments.sweep import run_key

    ideal = RunConfig(object="box", resolution=16, n=8)
    assert ideal.physical.approach_speed == 0.08 and ideal.physical.waypoint_spacing == 0.003
    slow = replace(ideal, physical=replace(ideal.physical, approach_speed=0.04))
    # an ideal run's key and folder do not depend on how the fingertip would move
    assert run_key(ideal) == run_key(slow)
    phys = replace(ideal, probe="physical")
    phys_slow = replace(slow, probe="physical")
    assert run_key(phys) != run_key(phys_slow)
    # a physical run from before the options moved at 40 mm/s with a waypoint a millimetre:
    # at those values its key is what it always was
    assert compatible_value("approach_speed") == 0.04
    assert compatible_value("waypoint_spacing") == 0.001
    legacy = replace(phys_slow, physical=replace(phys_slow.physical, waypoint_spacing=0.001))
    old = {
        k: v for k, v in legacy.to_dict().items() if k not in ("approach_speed", "waypoint_spacing")
    }
    assert config_diff(old, legacy.to_dict()) == []
    assert config_diff(old, phys.to_dict()) == ["approach_speed", "waypoint_spacing"]
    # two ideal configs that differ only there are the same run
    assert config_diff(ideal.to_dict(), slow.to_dict()) == []


def test_a_folder_of_a_run_from_before_an_option_says_what_the_absent_key_meant(tmp_path):
    from core.errors import ResultsError
    from core.experiments.folders import claim_folder

    folder = tmp_path / "old"
    folder.mkdir()
    old = {"object": "box", "probe": "physical", "strategy": "random", "seed": 0}
    (folder / "summary.json").write_text(json.dumps({"config": old}))
    new = {**old, "approach_speed": 0.08}
    with pytest.raises(
        ResultsError, match=r"approach_speed: 0\.04 \(not recorded: a run from before"
    ):
        claim_folder(folder, new)


@pytest.mark.parametrize("text", ["[1]", '{"spec": 3}', '{"spec": {"base": 5}}', "not json"])
def test_a_sweep_json_that_is_not_a_sweeps_is_one_line_and_kept(text, tmp_path, capsys):
    root = tmp_path / "s"
    root.mkdir()
    (root / "sweep.json").write_text(text)  # the first three were AttributeError tracebacks
    grid = ["--objects", "box", "--resolution", "16", "--n", "10", "--touches", "1",
            "--no-plots", "--no-bounds", "--no-progress", "--workers", "1"]  # fmt: skip
    assert main(["sweep", *grid, "--out", str(root)]) == 2
    (err,) = capsys.readouterr().err.strip().splitlines()
    assert err.startswith(
        f"tactile-glances sweep: error: {root / 'sweep.json'}: not a sweep's file"
    )
    assert err.endswith(f"not overwriting {root} (move it away to sweep there)")
    assert (root / "sweep.json").read_text() == text and sorted(os.listdir(root)) == ["sweep.json"]
