"""``tactile-glances run`` on small grids: files, numbers recomputed, bad inputs."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest
import trimesh

from core.cli import main
from core.experiments.results import EXTRA_COLUMNS, TOUCH_COLUMNS, parse_vector, read_csv
from core.objects import load_object

SMALL = ["--resolution", "16", "--n", "12", "--touches", "3"]


def _run(args, capsys=None):
    code = main(["run", *args])
    if capsys is None:
        return code, "", ""
    cap = capsys.readouterr()
    return code, cap.out, cap.err


@pytest.fixture(scope="module")
def ideal_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("run") / "box"
    code = main(
        ["run", "--object", "box", *SMALL, "--strategy", "entropy", "--quiet", "--out", str(out)]
    )
    assert code == 0
    return out


def test_run_writes_the_results_contract(ideal_run):
    s = json.loads((ideal_run / "summary.json").read_text())
    for key in ("config", "versions", "seed", "jaccard", "upper_bounds", "outcomes"):
        assert key in s
    cfg = s["config"]
    assert cfg["object"] == "box" and cfg["probe"] == "ideal" and cfg["strategy"] == "entropy"
    assert cfg["touches"] == 3 and cfg["resolution"] == 16 and cfg["n"] == 12
    assert cfg["step_size"] == 1.0 and cfg["weights"] == "normalized" and cfg["seed"] == 0
    assert cfg["tip_radius"] == 0.005 and cfg["object_sha256"]
    assert s["versions"]["numpy"] == np.__version__ and s["versions"]["python"]
    assert len(s["jaccard"]) == 4 and len(s["global_entropy"]) == 4
    assert set(s["upper_bounds"]) >= {"best_single", "oracle_weights"}
    assert sum(s["outcomes"].values()) == 3
    rows = read_csv(ideal_run / "touches.csv")
    box_mesh = load_object("box").mesh
    header = (ideal_run / "touches.csv").read_text().splitlines()[0].split(",")
    assert tuple(header) == TOUCH_COLUMNS + EXTRA_COLUMNS
    assert [int(r["touch"]) for r in rows] == [1, 2, 3]
    assert [float(r["jaccard"]) for r in rows] == s["jaccard"][1:]
    for r in rows:
        assert r["probe"] == "ideal" and r["strategy"] == "entropy"
        assert r["force"] == r["object_displacement_mm"] == ""
        assert parse_vector(r["target"], int).shape == (3,)
        assert np.linalg.norm(parse_vector(r["approach"])) == pytest.approx(1.0)
        if r["outcome"] == "contact":  # the ideal line's hit on the box mesh, and its normal
            assert parse_vector(r["contact_voxel"], int).shape == (3,)
            point, normal = parse_vector(r["contact_point"]), parse_vector(r["contact_normal"])
            assert np.linalg.norm(normal) == pytest.approx(1.0)
            assert np.max(np.abs(np.abs(normal) - np.abs(normal).round())) < 1e-9  # a box face
            _, dist, _ = trimesh.proximity.closest_point(box_mesh, point[None])
            assert dist[0] < 1e-9
        else:
            assert r["contact_point"] == r["contact_normal"] == ""
    for png in ("jaccard.png", "shape_touch0.png", "shape_final.png", "shape_touches.png"):
        assert (ideal_run / png).read_bytes()[:4] == b"\x89PNG"
    assert not (ideal_run / "progress.json").exists()
    w = np.load(ideal_run / "weights.npz")["weights"]
    assert w.shape == (4, 12)
    np.testing.assert_allclose(w[0], 1.0 / 12)
    np.testing.assert_array_equal(w[-1], s["final_weights"])


def test_run_numbers_recomputed_from_the_inputs(ideal_run):
    """Touch 0 Jaccard and the ideal contacts follow from the hypotheses and ground truth."""
    from core.belief import Belief
    from core.hypotheses import prepare
    from core.metrics import jaccard
    from core.objects import load_object
    from core.probe import IdealProbe

    s = json.loads((ideal_run / "summary.json").read_text())
    prep = prepare(load_object("box"), resolution=16, n=12, seed=0)
    assert prep.grid.to_dict() == s["grid"]
    belief = Belief(prep.hypotheses)
    assert s["jaccard"][0] == pytest.approx(jaccard(belief.projected(), prep.ground_truth))
    probe = IdealProbe(prep.ground_truth)
    for r in read_csv(ideal_run / "touches.csv"):
        obs = probe.touch(
            parse_vector(r["target"], int),
            parse_vector(r["approach"]),
            parse_vector(r["start"], int),
        )
        assert str(obs.outcome) == r["outcome"]
        assert obs.n_path_voxels == int(r["n_path_voxels"])
        if obs.contact_voxel is not None:
            assert obs.contact_voxel.tolist() == parse_vector(r["contact_voxel"], int).tolist()
    # final weights, on the hypotheses the warps of its touches left (replayed), reproduce
    # the final Jaccard; the prior's hypotheses alone do not hold them any more
    from core.warp import replay_warps

    assert s["config"]["warp"] == 2.0
    rows = read_csv(ideal_run / "touches.csv")
    assert any(r["warped_hypotheses"] for r in rows)
    hyps = replay_warps(
        prep.hypotheses,
        [parse_vector(r["contact_voxel"], int) if r["contact_voxel"] else None for r in rows],
        [parse_vector(r["approach"]) for r in rows],
        [bool(r["warped_hypotheses"]) for r in rows],
        s["config"]["warp"],
        s["config"]["warp_cap"],
        keep=~prep.view.view_unknown,
    )
    w = np.asarray(s["final_weights"])
    final = Belief(hyps, weights=w)
    assert s["jaccard"][-1] == jaccard(final.projected(), prep.ground_truth)


def test_audit_columns_are_recomputed_from_the_files(ideal_run):
    """weights_moved, repeat, target_observed and effective_hypotheses follow from
    weights.npz and the touches themselves; the summary's lists agree."""
    from core.audit import effective_hypotheses, repeat_flags

    s = json.loads((ideal_run / "summary.json").read_text())
    assert s["config"]["score"] == "line"
    rows = read_csv(ideal_run / "touches.csv")
    w = np.load(ideal_run / "weights.npz")["weights"]
    contacts = [parse_vector(r["contact_voxel"], int) if r["contact_voxel"] else None for r in rows]
    approaches = np.array([parse_vector(r["approach"]) for r in rows])
    reps = repeat_flags(contacts, approaches)
    obs = np.load(ideal_run / "observations.npz")
    for t, r in enumerate(rows):
        moved = float(np.max(np.abs(w[t + 1] - w[t])))
        assert float(r["weights_moved"]) == pytest.approx(moved, abs=1e-15)
        assert r["update_status"] in ("unchanged", "explained", "relaxed", "kept")
        if r["update_status"] in ("unchanged", "kept"):
            assert moved == 0.0
        assert (r["repeat"] == "true") == bool(reps[t])
        assert float(r["effective_hypotheses"]) == pytest.approx(effective_hypotheses(w[t + 1]))
        seen = {tuple(v) for k in range(t + 1)
                for v in obs["path_voxels"][obs["path_offsets"][k]:obs["path_offsets"][k + 1]]}  # fmt: skip
        seen |= {tuple(c) for c in obs["contact_voxel"][: t + 1] if c[0] >= 0}
        assert (r["target_observed"] == "true") == (tuple(parse_vector(r["target"], int)) in seen)
    assert s["repeats"] == [int(x) for x in reps]
    np.testing.assert_allclose(s["effective_hypotheses"], [effective_hypotheses(x) for x in w])


def test_score_target_is_recorded_and_names_the_folder(tmp_path):
    from core.experiments.config import RunConfig

    out = tmp_path / "t"
    assert main(["run", "--object", "box", *SMALL, "--score", "target", "--no-bounds",
                 "--no-plots", "--quiet", "--out", str(out)]) == 0  # fmt: skip
    s = json.loads((out / "summary.json").read_text())
    assert s["config"]["score"] == "target" and s["upper_bounds"] == {}
    assert "variance_line" in RunConfig(object="box").label
    assert "_target" not in RunConfig(object="box", score="target").label


def test_same_config_is_already_done_and_different_config_is_refused(ideal_run, capsys):
    before = {p.name: p.read_bytes() for p in ideal_run.iterdir() if p.is_file()}
    code, out, _ = _run(
        ["--object", "box", *SMALL, "--strategy", "entropy", "--quiet", "--out", str(ideal_run)],
        capsys,
    )
    assert code == 0 and "already done" in out
    code, _, err = _run(
        ["--object", "box", *SMALL, "--strategy", "variance", "--quiet", "--out", str(ideal_run)],
        capsys,
    )
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and str(ideal_run) in lines[0] and "strategy" in lines[0]
    after = {p.name: p.read_bytes() for p in ideal_run.iterdir() if p.is_file()}
    assert after == before


def test_hypotheses_file_gives_the_same_run(ideal_run, tmp_path):
    from core.hypotheses import prepare, save_hypotheses
    from core.objects import load_object

    prep = prepare(load_object("box"), resolution=16, n=12, seed=0)
    path = tmp_path / "h.npz"
    save_hypotheses(path, prep.hypotheses, prep.grid, view=prep.view)
    out = tmp_path / "from_file"
    code = main(
        ["run", "--object", "box", "--hypotheses", str(path), "--touches", "3", "--strategy", "entropy", "--quiet",
         "--no-plots", "--out", str(out)]
    )  # fmt: skip
    assert code == 0
    a = json.loads((ideal_run / "summary.json").read_text())
    b = json.loads((out / "summary.json").read_text())
    assert b["config"]["hypotheses_sha256"] and b["config"]["n"] == 12
    assert b["jaccard"] == a["jaccard"]
    assert not (out / "shape_final.png").exists()


def test_bad_inputs_are_one_line_errors_with_exit_code_2(tmp_path, capsys):
    out = tmp_path / "never"
    code, _, err = _run(["--object", "no-such-thing", "--out", str(out)], capsys)
    assert code == 2 and len(err.strip().splitlines()) == 1
    assert "no-such-thing" in err and "mug" in err  # lists the valid names
    with pytest.raises(SystemExit) as exc:
        main(["run", "--object", "box", "--strategy", "bogus", "--out", str(out)])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert "bogus" in err and "expected-global-entropy" in err
    code, _, err = _run(["--object", "box", "--hypotheses", str(tmp_path / "missing.npz"),
                         "--out", str(out)], capsys)  # fmt: skip
    assert code == 2 and "missing.npz" in err and len(err.strip().splitlines()) == 1
    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"this is not a zip file")
    code, _, err = _run(["--object", "box", "--hypotheses", str(bad), "--out", str(out)], capsys)
    assert code == 2 and "bad.npz" in err and len(err.strip().splitlines()) == 1
    wrong = tmp_path / "wrong.npz"
    np.savez(wrong, hypotheses=np.full((3, 8, 8), 0.5, np.float32), origin=np.zeros(3), pitch=0.01)
    code, _, err = _run(["--object", "box", "--hypotheses", str(wrong), "--out", str(out)], capsys)
    assert code == 2 and "wrong.npz" in err
    code, _, err = _run(["--object", "box", "--step-size", "1.5", "--out", str(out)], capsys)
    assert code == 2 and "--step-size" in err
    for bad_option, named in (
        (["--probe", "physical", "--fingertip", "floating", "--sensing", "joint-torque"], "arm"),
        (["--probe", "physical", "--force-noise", "-1"], "--force-noise"),
        (["--observation", "patch", "--patch-radius", "0"], "--patch-radius"),
    ):
        code, _, err = _run(["--object", "box", *bad_option, "--out", str(out)], capsys)
        assert code == 2 and named in err and len(err.strip().splitlines()) == 1
    assert not out.exists()


def test_patch_observation_reaches_the_belief_and_the_files(tmp_path):
    out = tmp_path / "patch"
    assert _run(["--object", "box", *SMALL, "--observation", "patch", "--patch-radius", "0.04",
                 "--quiet", "--no-plots", "--out", str(out)])[0] == 0  # fmt: skip
    s = json.loads((out / "summary.json").read_text())
    assert s["config"]["observation"] == "patch" and s["config"]["patch_radius"] == 0.04
    obs = np.load(out / "observations.npz")
    rows = read_csv(out / "touches.csv")
    contacts = [i for i, r in enumerate(rows) if r["outcome"] == "contact"]
    assert contacts
    for i in contacts:  # every contact added its disc and slab, and the counts say so
        n_occ = obs["patch_offsets"][i + 1] - obs["patch_offsets"][i]
        n_free = obs["free_offsets"][i + 1] - obs["free_offsets"][i]
        assert n_occ == int(rows[i]["patch_occupied"]) > 1
        assert n_free == int(rows[i]["patch_free"]) > 0
    # the box's patches are true evidence: slab outside, disc on the box's surface voxels
    from core.pipeline import prepare

    gt = prepare(load_object("box"), resolution=16, n=12, seed=0).ground_truth
    assert not gt[tuple(obs["free_voxels"].T)].any()
    assert gt[tuple(obs["patch_voxels"].T)].mean() > 0.8


def test_help_builds_without_heavy_imports():
    """Building the parser (``--help``) never imports the simulator or plotting."""
    code = (
        "import sys; from core.cli import build_parser; build_parser();"
        "print(*(m in sys.modules for m in ('mujoco', 'mink', 'matplotlib', 'sim')))"
    )
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert res.stdout.split() == ["False"] * 4


def test_run_physical_floating_fingertip(tmp_path):
    pytest.importorskip("sim.probe", reason="sim.probe (Engineer SIM) not available yet")
    out = tmp_path / "phys"
    code = main(
        ["run", "--object", "box", "--probe", "physical", "--fingertip", "floating",
         "--resolution", "16", "--n", "10", "--touches", "2", "--snapshots", "--quiet",
         "--out", str(out)]
    )  # fmt: skip
    assert code == 0
    s = json.loads((out / "summary.json").read_text())
    assert s["config"]["probe"] == "physical" and s["config"]["fingertip"] == "floating"
    assert "decomposition" in s and "fallback" in s["decomposition"]
    rows = read_csv(out / "touches.csv")
    assert len(rows) == 2
    for r in rows:
        assert r["probe"] == "physical"
        if r["outcome"] == "contact":
            assert parse_vector(r["contact_point"]).shape == (3,)
            assert float(r["force"]) > 0
        # every physical line is also cast by the ideal probe
        assert r["ideal_outcome_same_line"] in {"contact", "miss"}
        if r["contact_distance_voxels"]:
            a = parse_vector(r["contact_voxel"])
            b = parse_vector(r["ideal_contact_voxel_same_line"])
            assert float(r["contact_distance_voxels"]) == pytest.approx(np.linalg.norm(a - b))
    assert s["discrepancy"]["touches"] == 2
    contacts = sum(r["outcome"] == "contact" for r in rows)
    assert len(list((out / "snapshots").glob("*.png"))) == contacts


def test_run_on_a_mesh_file(shared_objects, tmp_path):
    mesh = shared_objects / "025_mug.obj"
    out = tmp_path / "ycb"
    code = main(["run", "--mesh", str(mesh), "--resolution", "16", "--n", "10", "--touches", "2",
                 "--quiet", "--no-plots", "--out", str(out)])  # fmt: skip
    assert code == 0
    cfg = json.loads((out / "summary.json").read_text())["config"]
    assert cfg["object"] == "025_mug" and cfg["mesh"] == str(mesh.resolve())
    # the same run again is found done (the mesh's path and content identify it)
    assert main(["run", "--mesh", str(mesh), "--resolution", "16", "--n", "10", "--touches", "2",
                 "--quiet", "--no-plots", "--out", str(out)]) == 0  # fmt: skip


def test_observations_npz_is_the_evidence_and_it_is_true(ideal_run):
    from core.objects import load_object
    from core.pipeline import prepare

    obs = np.load(ideal_run / "observations.npz")
    rows = read_csv(ideal_run / "touches.csv")
    offsets = obs["path_offsets"]
    assert offsets[0] == 0 and len(offsets) == len(rows) + 1
    assert [int(r["n_path_voxels"]) for r in rows] == np.diff(offsets).tolist()
    assert obs["outcome"].tolist() == [r["outcome"] for r in rows]
    assert [int(r["attempts"]) for r in rows] == [int(r["retries"]) + 1 for r in rows]
    # the ideal probe's evidence agrees with the ground truth: path empty, contacts occupied
    prep = prepare(load_object("box"), resolution=16, n=12, seed=0)
    gt = prep.ground_truth
    path = obs["path_voxels"]
    assert not gt[tuple(path.T)].any()
    cv = obs["contact_voxel"][obs["contact_voxel"][:, 0] >= 0]
    assert gt[tuple(cv.T)].all()
    # the ideal probe's normal is the mesh's at the line's hit: unit where it touched, else NaN
    touched = obs["contact_voxel"][:, 0] >= 0
    np.testing.assert_allclose(np.linalg.norm(obs["contact_normal"][touched], axis=1), 1.0)
    assert np.isnan(obs["contact_normal"][~touched]).all()
    # a point observation adds no patch
    assert obs["patch_voxels"].shape == (0, 3) and obs["free_voxels"].shape == (0, 3)
    assert obs["patch_offsets"].tolist() == [0] * (len(rows) + 1)
