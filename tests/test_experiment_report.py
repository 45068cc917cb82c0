"""``core.experiments.report`` on hand-made run summaries: seed averaging, spread, side-by-side tables."""

from __future__ import annotations

import json

import numpy as np
import pytest

from core.errors import ResultsError
from core.experiments.look import largest_drop, runs_to_look_at
from core.experiments.report import find_runs, group_rows, write_report
from core.experiments.results import read_csv


def _write(
    root, name, obj, probe, strategy, seed, jaccard, weights="normalized", step=1.0, extra=None
):
    folder = root / name
    folder.mkdir(parents=True)
    cfg = {
        "command": "run",
        "object": obj,
        "probe": probe,
        "strategy": strategy,
        "weights": weights,
        "step_size": step,
        "seed": seed,
    }
    summary = {
        "config": cfg,
        "seed": seed,
        "jaccard": jaccard,
        "upper_bounds": {"best_single": 0.8, "oracle_weights": 0.9},
    }
    summary.update(extra or {})
    (folder / "summary.json").write_text(json.dumps(summary))


def _small_sweep(tmp_path, *objects):
    """A finished 3-touch sweep of ``objects`` (R = 16, N = 8, one seed) in tmp_path/sweep."""
    from core.cli import main

    sweep = tmp_path / "sweep"
    args = ["--objects", *objects, "--resolution", "16", "--n", "8", "--touches", "3",
            "--no-plots", "--no-bounds", "--no-progress"]  # fmt: skip
    assert main(["sweep", *args, "--out", str(sweep)]) == 0
    return sweep


def test_groups_average_seeds_first_then_objects(tmp_path):
    # object a: two seeds; object b: one seed -> per-object curves, then the mean over objects
    _write(tmp_path, "a0", "a", "ideal", "entropy", 0, [0.2, 0.4, 0.5])
    _write(tmp_path, "a1", "a", "ideal", "entropy", 1, [0.2, 0.2, 0.3])
    _write(tmp_path, "b0", "b", "ideal", "entropy", 0, [0.5, 0.6, 0.9])
    _write(tmp_path, "pa", "a", "physical", "entropy", 0, [0.2, 0.25, 0.3])
    _write(tmp_path, "pb", "b", "physical", "entropy", 0, [0.5, 0.5, 0.5])
    _write(tmp_path, "u", "a", "ideal", "variance", 0, [0.2, 0.1, 0.0], weights="unnormalized")
    # a compare summary at the top is not a single run: ignored
    (tmp_path / "summary.json").write_text(
        json.dumps({"config": {"command": "compare"}, "jaccard": {"ideal": [0.1]}})
    )
    rows = group_rows(find_runs(tmp_path))
    assert [(r.weights, r.strategy, r.probe) for r in rows] == [
        # summaries without a score are from before --score: the thesis's target rule
        ("normalized", "entropy [target]", "ideal"),
        ("normalized", "entropy [target]", "physical"),
        ("unnormalized", "variance [target]", "ideal"),
    ]
    ideal = rows[0]
    assert ideal.n_objects == 2 and ideal.n_runs == 3
    # object a averaged over seeds: [0.2, 0.3, 0.4]; b: [0.5, 0.6, 0.9]
    np.testing.assert_allclose(ideal.mean_jaccard, [0.35, 0.45, 0.65])
    # improvements 0.2 (a) and 0.4 (b): mean 0.3, sample std 0.1414
    assert ideal.improvement_mean == pytest.approx(0.3)
    assert ideal.improvement_std == pytest.approx(np.sqrt(0.02))
    phys = rows[1]
    np.testing.assert_allclose(phys.mean_jaccard, [0.35, 0.375, 0.4])
    assert phys.improvement_mean == pytest.approx(0.05)
    assert rows[2].improvement_std == 0.0  # one object


def test_report_files_side_by_side(tmp_path):
    _write(tmp_path, "a0", "a", "ideal", "entropy", 0, [0.2, 0.4])
    d1 = {"both_contact": 3, "equal_voxel": 1, "within_26_neighbourhood": 2, "mean_voxels": 1.0}
    d2 = {"both_contact": 1, "equal_voxel": 1, "within_26_neighbourhood": 1, "mean_voxels": 0.0}
    extra1 = {"outcomes": {"contact": 3, "unreachable": 1}, "discrepancy": d1}
    extra2 = {"outcomes": {"contact": 1, "unreachable": 3}, "discrepancy": d2}
    _write(tmp_path, "pa", "a", "physical", "entropy", 0, [0.2, 0.3], extra=extra1)
    _write(tmp_path, "pa1", "a", "physical", "entropy", 1, [0.2, 0.3], extra=extra2)
    rows, files = write_report(tmp_path)
    md = (tmp_path / "report.md").read_text()
    assert (
        "| strategy | objects | ideal J_0 | ideal J_K | ideal Δ ± std | ideal Δ runs [95% CI] "
        "| ideal half gap | ideal Chamfer | ideal repeats | physical J_0 |"
    ) in md
    # ideal: one run, gain 0.2; half the gap 0.2 -> 0.9 is 0.55, never reached (J_1 = 0.4)
    assert (
        "| entropy [target] | 1 | 0.200 | 0.400 | +0.200 ± 0.000 | +0.200 (n = 1) |  |  |  | 0.200 |"
        in md
    )
    assert "| 0.300 | +0.100 ± 0.000 | +0.100 [+0.100, +0.100] (n = 2) |" in md
    csv = read_csv(tmp_path / "report.csv")
    assert [(r["probe"], float(r["j_1"])) for r in csv] == [("ideal", 0.4), ("physical", 0.3)]
    phys = csv[1]
    assert float(phys["contact_fraction"]) == 0.5 and float(phys["unreachable_fraction"]) == 0.5
    assert int(phys["both_contact"]) == 4 and float(phys["within_26_fraction"]) == 0.75
    assert float(phys["mean_distance_voxels"]) == pytest.approx(0.75)
    assert (
        "| entropy [target] | physical | 8 | 50% | 0% | 50% | 0% | 0% | 2/4 | 3/4 (75%) | 0.75 |"
        in md
    )
    assert csv[0]["both_contact"] == ""  # ideal rows have no discrepancy
    # paired on (object a, seed 0): physical 0.1 - ideal 0.2 = -0.1 (one pair: no interval)
    assert (
        "| physical - ideal | entropy [target], normalized, step 1, thesis | 1 | -0.100 | 1 |" in md
    )
    assert all(f.exists() for f in files)
    assert tmp_path / "report_runs.png" in files  # every run's curve, one panel per group


def test_every_runs_curve_is_drawn_in_pictures_of_at_most_so_many_groups(tmp_path, monkeypatch):
    import core.experiments.report as report

    monkeypatch.setattr(report, "RUNS_PLOT_PANELS", 1)
    _write(tmp_path, "a0", "a", "ideal", "entropy", 0, [0.2, 0.4])
    _write(tmp_path, "pa", "a", "physical", "entropy", 0, [0.2, 0.3])
    _, files = write_report(tmp_path)
    runs_pictures = sorted(f.name for f in files if f.name.startswith("report_runs"))
    assert runs_pictures == ["report_runs.png", "report_runs_2.png"]  # two groups, one each
    assert all((tmp_path / n).read_bytes()[:4] == b"\x89PNG" for n in runs_pictures)


def test_intervals_half_gap_and_paired_tests_by_hand(tmp_path):
    # three objects x one seed, two strategies; oracle 0.9
    for obj, jr, jv in (
        ("a", [0.3, 0.4, 0.5], [0.3, 0.7, 0.8]),
        ("b", [0.5, 0.5, 0.6], [0.5, 0.6, 0.8]),
        ("c", [0.1, 0.2, 0.3], [0.1, 0.5, 0.6]),
    ):
        _write(tmp_path, f"r{obj}", obj, "ideal", "random", 0, jr)
        _write(tmp_path, f"v{obj}", obj, "ideal", "variance", 0, jv)
    rows = {r.strategy: r for r in group_rows(find_runs(tmp_path))}
    v = rows["variance [target]"]
    # gains 0.5, 0.3, 0.5: mean 0.4333, sd 0.11547, t(0.975, 2) = 4.3027 -> half 0.28685
    assert v.improvement_ci.mean == pytest.approx(0.43333333)
    assert v.improvement_ci.high - v.improvement_ci.mean == pytest.approx(0.28685, rel=1e-4)
    # half the gap: a goal 0.6 first at touch 1 (0.7); b goal 0.7 at touch 2; c goal 0.5 at 1
    assert v.half_gap_touches == pytest.approx(4 / 3) and v.half_gap_reached == 1.0
    assert rows["random"].half_gap_reached == 0.0  # random never gets there
    md = (write_report(tmp_path, plots=False)[0], (tmp_path / "report.md").read_text())[1]
    # variance - random gains: 0.5-0.2, 0.3-0.1, 0.5-0.2 = 0.3, 0.2, 0.3 -> mean +0.267;
    # Wilcoxon exact two-sided p for three positive differences is 2/8 = 0.25
    assert "| variance [target] - random | ideal, normalized, step 1, thesis | 3 | +0.267 [" in md
    assert "| 0.25 |" in md
    # one comparison: Holm leaves its p as it is; by object: one seed each, the same values
    assert "| 0.25 | 0.25 | 3 | +0.267 [" in md
    paired_rows = read_csv(tmp_path / "report_paired.csv")
    assert len(paired_rows) == 1
    row = paired_rows[0]
    assert row["comparison"] == "variance [target] - random"
    assert row["setting"] == "ideal, normalized, step 1, thesis"
    assert (row["pairs"], row["objects"]) == ("3", "3")
    assert float(row["difference"]) == pytest.approx(0.26666667)
    assert float(row["p_value"]) == float(row["p_holm"]) == pytest.approx(0.25)


def test_holm_adjusts_a_family_by_hand_and_by_its_definition():
    from core.experiments.stats import holm

    # sorted 0.005, 0.01, 0.03, 0.04 -> x4, x3, x2, x1 = 0.02, 0.03, 0.06, 0.04 -> the running
    # maximum makes the last 0.06; back in the given order
    assert holm([0.01, 0.04, 0.03, 0.005]) == pytest.approx([0.03, 0.06, 0.06, 0.02])
    assert holm([0.6, 0.5]) == pytest.approx([1.0, 1.0])  # capped at 1
    out = holm([0.02, float("nan"), 0.01])  # NaN stays NaN and is not counted
    assert np.isnan(out[1]) and out[[0, 2]] == pytest.approx([0.02, 0.02])
    assert holm([]).shape == (0,)
    # the definition: reject H_(i) at alpha iff p_(j) <= alpha / (m - j + 1) for every j <= i
    rng = np.random.default_rng(3)
    for _ in range(200):
        p = rng.random(7) ** 3
        adjusted = holm(p)
        order = np.argsort(p)
        for alpha in (0.01, 0.05, 0.2):
            ok = np.cumprod([p[order[j]] <= alpha / (7 - j) for j in range(7)]).astype(bool)
            rejected = np.zeros(7, dtype=bool)
            rejected[order] = ok
            assert np.array_equal(adjusted <= alpha, rejected)


def test_the_paired_csv_holds_every_comparison_with_holm_over_them(tmp_path):
    # four objects x one seed; variance and entropy each against random: two comparisons
    curves = {
        "a": ([0.3, 0.4], [0.3, 0.7], [0.3, 0.5]),
        "b": ([0.5, 0.5], [0.5, 0.6], [0.5, 0.7]),
        "c": ([0.1, 0.2], [0.1, 0.5], [0.1, 0.4]),
        "d": ([0.2, 0.2], [0.2, 0.6], [0.2, 0.3]),
    }
    for obj, (jr, jv, je) in curves.items():
        _write(tmp_path, f"r{obj}", obj, "ideal", "random", 0, jr)
        _write(tmp_path, f"v{obj}", obj, "ideal", "variance", 0, jv)
        _write(tmp_path, f"e{obj}", obj, "ideal", "entropy", 0, je)
    write_report(tmp_path, plots=False)
    rows = {r["comparison"]: r for r in read_csv(tmp_path / "report_paired.csv")}
    assert set(rows) == {"variance [target] - random", "entropy [target] - random"}
    # four positive differences each: exact two-sided Wilcoxon p = 2 / 16 = 0.125; Holm over
    # the two: 0.125 x 2 = 0.25 for both (the running maximum)
    for r in rows.values():
        assert float(r["p_value"]) == pytest.approx(0.125)
        assert float(r["p_holm"]) == pytest.approx(0.25)
        assert float(r["p_by_object_holm"]) == pytest.approx(0.25)
    # variance gains 0.4, 0.1, 0.4, 0.4 against random's 0.1, 0, 0.1, 0: mean of 0.3, 0.1,
    # 0.3, 0.4
    assert float(rows["variance [target] - random"]["difference"]) == pytest.approx(0.275)
    md = (tmp_path / "report.md").read_text()
    assert "Holm: the p-value adjusted over the 2 comparisons" in md
    assert "| entropy [target] - random | ideal, normalized, step 1, thesis | 4 |" in md


def test_report_errors_name_the_folder(tmp_path):
    with pytest.raises(ResultsError, match="no finished runs"):
        find_runs(tmp_path)
    with pytest.raises(ResultsError, match="no such results folder"):
        find_runs(tmp_path / "missing")
    (tmp_path / "a_file.json").write_text("{}")
    with pytest.raises(ResultsError, match="a_file.json: is a file, expected a results folder"):
        find_runs(tmp_path / "a_file.json")
    (tmp_path / "a_file.json").unlink()
    (tmp_path / "x").mkdir()
    (tmp_path / "x" / "summary.json").write_text("{oops")
    with pytest.raises(ResultsError, match=r"no finished runs.*x/summary.json: not valid JSON"):
        find_runs(tmp_path)


def test_malformed_runs_are_skipped_with_a_reason_and_touch_counts_never_pooled(tmp_path, capsys):
    _write(tmp_path, "good", "a", "ideal", "random", 0, [0.2, 0.4, 0.5])
    _write(tmp_path, "short", "a", "ideal", "random", 1, [0.2, 0.3])  # 1 touch, not 2
    _write(tmp_path, "text", "a", "ideal", "random", 2, [0.2, "high", 0.5])
    _write(tmp_path, "listbounds", "a", "ideal", "random", 3, [0.2, 0.3, 0.4],
           extra={"upper_bounds": [0.8]})  # fmt: skip
    (tmp_path / "empty").mkdir()
    (tmp_path / "empty" / "summary.json").write_text("{}")
    skipped: list[str] = []
    runs = find_runs(tmp_path, skipped)
    assert sorted(r.folder.name for r in runs) == ["good", "short"]
    assert len(skipped) == 3
    assert any("text/summary.json" in x and "'jaccard'" in x for x in skipped)
    assert any("listbounds/summary.json" in x and "'upper_bounds'" in x for x in skipped)
    assert any("empty/summary.json" in x for x in skipped)
    rows = group_rows(runs)
    assert sorted((r.strategy, r.touches, r.n_runs) for r in rows) == [
        ("random", 2, 1),
        ("random (1 touches)", 1, 1),
    ]
    write_report(tmp_path, plots=False)
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 3 and all("skipped" in e for e in err)
    assert "Skipped 3 malformed run folder(s)" in (tmp_path / "report.md").read_text()


def test_two_meshes_of_one_name_are_two_objects(tmp_path):
    _write(tmp_path, "a", "mug", "ideal", "random", 0, [0.2, 0.4])
    _write(tmp_path, "b", "mug", "ideal", "random", 1, [0.2, 0.4])
    for name, sha in (("a", "aaaa1111ffff"), ("b", "bbbb2222ffff")):
        path = tmp_path / name / "summary.json"
        data = json.loads(path.read_text())
        data["config"]["object_sha256"] = sha
        path.write_text(json.dumps(data))
    assert sorted(r.object for r in find_runs(tmp_path)) == ["mug@aaaa1111", "mug@bbbb2222"]


def test_export_actvh_writes_repetitions_by_touches_per_object(tmp_path):
    from core.cli import main

    for seed, (j, c) in enumerate(
        (([0.2, 0.3, 0.5], [9.0, 7.0, 5.0]), ([0.1, 0.4, 0.4], [8, 6, 6]))
    ):
        _write(tmp_path, f"r{seed}", "ycb:025_mug", "ideal", "variance", seed, j,
               extra={"chamfer_mm": c})  # fmt: skip
    assert main(["report", str(tmp_path), "--no-plots", "--export", "actvh"]) == 0
    path = tmp_path / "actvh" / "ideal_variance-target_normalized_d1_thesis" / "ycb_025_mug.npz"
    data = np.load(path)
    np.testing.assert_array_equal(data["jaccard"], [[0.2, 0.3, 0.5], [0.1, 0.4, 0.4]])
    np.testing.assert_array_equal(data["chamfer"], [[9, 7, 5], [8, 6, 6]])
    np.testing.assert_array_equal(data["seeds"], [0, 1])


def test_options_note_names_what_differs_from_the_defaults():
    from core.experiments.config import DEFAULTS, options_note

    base = dict(DEFAULTS, object="mug")
    assert options_note([base, dict(base, seed=3, strategy="random")]) == ""  # axes are not named
    phys = dict(base, probe="physical")
    note = options_note([dict(phys, observation="patch", fingertip="floating"),
                         dict(phys, observation="patch", fingertip="arm")])  # fmt: skip
    assert note == "fingertip=arm|floating, observation=patch"
    assert options_note([{"object": "mug", "probe": "physical", "latency_steps": 20}]) == (
        "latency_steps=20"
    )


def test_export_actvh_is_what_actvh_reads(tmp_path):
    """Read the group file as Act-VH's ``whole_exp_graph`` does: ``np.load(allow_pickle=True)``,
    ``data["jaccard_all"][()][obj][key]`` as an array (repetitions x (touches + 1)), percent;
    Chamfer the sum of the two directions (2 x chamfer_mm); totals nanmax / nanmin; a run
    cut short padded with NaN."""
    from core.cli import main

    runs = (
        ("ycb:025_mug", 0, [0.2, 0.3, 0.5], [9.0, 7.0, 5.0]),
        ("ycb:025_mug", 1, [0.1, 0.4, 0.4], [8.0, 6.0, 6.0]),
        ("mug", 0, [0.5, 0.6, 0.7], None),
        ("mug", 1, [0.5, 0.7, 0.8], None),
    )
    for i, (obj, seed, j, c) in enumerate(runs):
        extra = {"chamfer_mm": c} if c else None
        _write(tmp_path, f"r{i}", obj, "ideal", "variance", seed, j, extra=extra)
    assert main(["report", str(tmp_path), "--no-plots", "--export", "actvh"]) == 0
    path = tmp_path / "actvh" / "ideal_variance-target_normalized_d1_thesis.npz"
    data = np.load(path, allow_pickle=True)
    assert sorted(data.files) == ["chamfer_all", "chamfer_total", "jaccard_all", "jaccard_total"]
    assert sorted(data["jaccard_all"][()].keys()) == ["025_mug", "mug"]
    jac = np.array(data["jaccard_all"][()]["025_mug"]["2,1,2"])
    cham = np.array(data["chamfer_all"][()]["025_mug"]["2,1,2"])
    np.testing.assert_allclose(jac, [[20, 30, 50], [10, 40, 40]])
    np.testing.assert_allclose(cham, [[18, 14, 10], [16, 12, 12]])
    assert data["jaccard_total"][()]["025_mug"]["2,1,2"] == 50.0
    assert data["chamfer_total"][()]["025_mug"]["2,1,2"] == 10.0
    assert np.isnan(np.array(data["chamfer_all"][()]["mug"]["2,1,2"])).all()
    assert np.isnan(data["chamfer_total"][()]["mug"]["2,1,2"])


def test_runs_of_another_learned_model_are_another_group():
    from core.experiments.labels import prior_of, strategy_label
    from core.prior.learned import shipped_model_sha256

    base = {"strategy": "variance", "score": "line", "prior": "learned"}
    shipped = shipped_model_sha256()
    assert shipped is not None
    assert strategy_label({**base, "prior_model_sha256": shipped}) == "variance [line] · learned"
    other = strategy_label({**base, "prior_model_sha256": "0123456789abcdef" * 4})
    assert other == "variance [line] · learned@01234567"
    assert prior_of(other) == "learned@01234567"
    assert strategy_label({**base, "prior": "generator"}) == "variance [line]"


def test_runs_made_with_other_options_are_never_averaged_together(tmp_path):
    # two objects x one seed: the ideal probe with point and patch observations, the physical
    # fingertip with exact readings and with encoder noise (which the ideal runs ignore)
    cases = {
        ("ideal", None): ([0.2, 0.4], [0.5, 0.6]),
        ("ideal", "patch"): ([0.2, 0.5], [0.5, 0.8]),
        ("physical", None): ([0.2, 0.3], [0.5, 0.5]),
        ("physical", "noise"): ([0.2, 0.2], [0.5, 0.4]),
        ("physical", "patch"): ([0.2, 0.6], [0.5, 0.7]),
    }
    for (probe, how), curves in cases.items():
        for obj, jac in zip("ab", curves, strict=True):
            name = f"{probe}_{how}_{obj}"
            _write(tmp_path, name, obj, probe, "random", 0, jac)
            path = tmp_path / name / "summary.json"
            data = json.loads(path.read_text())
            data["config"]["update"] = "least-change"
            if how == "patch":
                data["config"]["observation"] = "patch"
            if how == "noise":
                data["config"]["encoder_noise_deg"] = 0.5
            if probe == "ideal":  # an ideal run records the physical options at their defaults
                data["config"]["encoder_noise_deg"] = 0.0
            path.write_text(json.dumps(data))
    rows = {r.probe: r for r in group_rows(find_runs(tmp_path))}
    assert sorted(rows) == [
        "ideal",
        "ideal (observation=patch)",
        "physical",
        "physical (encoder_noise_deg=0.5)",
        "physical (observation=patch)",
    ]
    assert all(r.n_runs == 2 for r in rows.values())
    np.testing.assert_allclose(rows["physical (encoder_noise_deg=0.5)"].mean_jaccard, [0.35, 0.3])
    assert rows["physical (encoder_noise_deg=0.5)"].ideal_probe == "ideal"
    assert rows["physical (observation=patch)"].ideal_probe == "ideal (observation=patch)"
    md = (write_report(tmp_path, plots=False), (tmp_path / "report.md").read_text())[1]
    # each physical set-up is paired with the ideal runs made the same way: patch with patch
    # (gains 0.4, 0.2 against 0.3, 0.3: -0.0), noise with point (0, -0.1 against 0.2, 0.1)
    assert "| physical (observation=patch) - ideal (observation=patch) | random, " in md
    assert "| physical (encoder_noise_deg=0.5) - ideal | random, normalized, step 1, " in md
    assert "| 2 | -0.200 [" in md
    # a report of runs that share every option keeps the plain labels
    one = tmp_path / "one"
    _write(one, "x", "a", "physical", "random", 0, [0.2, 0.3])
    assert [r.probe for r in group_rows(find_runs(one))] == ["physical"]


def test_runs_that_ignore_an_option_do_not_split_or_name_it(tmp_path):
    # every physical run at 0.5 deg of encoder noise, one ideal run that recorded 0.5 and one
    # that recorded 0 (the ideal probe ignores it): the physical runs share it, so their label
    # is the plain one, whichever ideal runs the report also holds
    _write(tmp_path, "p0", "a", "physical", "random", 0, [0.2, 0.3])
    _write(tmp_path, "p1", "a", "physical", "random", 1, [0.2, 0.4])
    _write(tmp_path, "i0", "a", "ideal", "random", 0, [0.2, 0.5])
    _write(tmp_path, "i1", "a", "ideal", "random", 1, [0.2, 0.6])
    for name, noise in (("p0", 0.5), ("p1", 0.5), ("i0", 0.5), ("i1", 0.0)):
        path = tmp_path / name / "summary.json"
        data = json.loads(path.read_text())
        data["config"]["encoder_noise_deg"] = noise
        path.write_text(json.dumps(data))
    rows = {r.probe: r.n_runs for r in group_rows(find_runs(tmp_path))}
    assert rows == {"ideal": 2, "physical": 2}
    # a physical run at another value splits them again, each named by its own
    path = tmp_path / "p1" / "summary.json"
    data = json.loads(path.read_text())
    data["config"]["encoder_noise_deg"] = 0.0
    path.write_text(json.dumps(data))
    rows = {r.probe: r.n_runs for r in group_rows(find_runs(tmp_path))}
    assert rows == {"ideal": 2, "physical": 1, "physical (encoder_noise_deg=0.5)": 1}


def test_runs_from_before_an_option_are_named_by_what_they_ran_with(tmp_path):
    # the fingertip's speed became an option at 0.08 m/s; runs from before it moved at 0.04
    _write(tmp_path, "old", "a", "physical", "random", 0, [0.2, 0.3])
    _write(tmp_path, "new", "a", "physical", "random", 1, [0.2, 0.4], extra={})
    path = tmp_path / "new" / "summary.json"
    data = json.loads(path.read_text())
    data["config"].update(approach_speed=0.08, waypoint_spacing=0.003)
    path.write_text(json.dumps(data))
    probes = sorted(r.probe for r in group_rows(find_runs(tmp_path)))
    assert probes == ["physical", "physical (approach_speed=0.04, waypoint_spacing=0.001)"]
    # the ideal probe has no fingertip motion: old and new ideal runs stay one group
    for name, seed in (("iold", 0), ("inew", 1)):
        _write(tmp_path, name, "a", "ideal", "random", seed, [0.2, 0.3])
    path = tmp_path / "inew" / "summary.json"
    data = json.loads(path.read_text())
    data["config"].update(approach_speed=0.08, waypoint_spacing=0.003)
    path.write_text(json.dumps(data))
    ideal = [r for r in group_rows(find_runs(tmp_path)) if r.probe.startswith("ideal")]
    assert [(r.probe, r.n_runs) for r in ideal] == [("ideal", 2)]


def test_the_report_names_the_runs_to_look_at(tmp_path):
    # one group of four runs: gains +0.3, -0.1, +0.0 and +0.2 with a fall of 0.4 at touch 2
    _write(tmp_path, "up", "a", "ideal", "random", 0, [0.2, 0.4, 0.5])
    _write(tmp_path, "down", "b", "ideal", "random", 0, [0.5, 0.45, 0.4])
    _write(tmp_path, "flat", "c", "ideal", "random", 0, [0.5, 0.5, 0.5])
    _write(tmp_path, "fall", "d", "ideal", "random", 0, [0.2, 0.8, 0.4])
    assert largest_drop([0.2, 0.8, 0.4]) == (pytest.approx(0.4), 2)
    assert largest_drop([0.2, 0.4, 0.5]) == (0.0, 0)
    lines = runs_to_look_at(find_runs(tmp_path))
    rows = [line for line in lines if line.startswith("| random")]
    named = [(row.split(" | ")[2], row.rstrip(" |").split(" | ")[-1]) for row in rows]
    assert named == [("b", "lowest gain"), ("c", "lowest gain"), ("d", "largest fall")]
    assert "| -0.100 | 0.050 (1) |" in rows[0] and "| 0.400 (2) |" in rows[2]
    md = (write_report(tmp_path, plots=False), (tmp_path / "report.md").read_text())[1]
    assert "## Runs to look at" in md and f"run --like {tmp_path / 'down'}" in md


def test_paired_by_object_averages_each_objects_seeds_first():
    from core.experiments.stats import paired, paired_by_cluster

    # object a: seeds 0, 1 differ by +0.4 and +0.2 (mean +0.3); b: +0.1 (one seed); c: -0.1
    # and +0.3 (mean +0.1). Seed 2 of a is in one set only: not a pair.
    a = {("a", 0): 0.9, ("a", 1): 0.7, ("a", 2): 0.5, ("b", 0): 0.6, ("c", 0): 0.4, ("c", 1): 0.8}
    b = {("a", 0): 0.5, ("a", 1): 0.5, ("b", 0): 0.5, ("c", 0): 0.5, ("c", 1): 0.5}
    runs = paired(a, b)
    objects = paired_by_cluster(a, b, lambda key: key[0])
    assert runs.difference.n == 5 and objects.difference.n == 3
    assert runs.difference.mean == pytest.approx((0.4 + 0.2 + 0.1 - 0.1 + 0.3) / 5)
    # over objects: +0.3, +0.1, +0.1 -> mean 0.16667, sd 0.11547, t(0.975, 2) 4.3027
    assert objects.difference.mean == pytest.approx(0.5 / 3)
    assert objects.difference.high - objects.difference.mean == pytest.approx(0.28685, rel=1e-4)
    assert objects.p_value == pytest.approx(0.25)  # three positive values: exact 2 / 8
    assert paired_by_cluster(a, {("z", 0): 0.1}, lambda key: key[0]) is None


def test_report_looks_draws_the_named_runs_again_with_the_same_touches(tmp_path, capsys):
    from core.cli import main

    sweep = _small_sweep(tmp_path, "box", "can")
    inside = main(["report", str(sweep), "--no-plots", "--looks", str(sweep / "looks")])
    err = capsys.readouterr().err.strip().splitlines()
    assert inside == 2 and len(err) == 1 and "inside" in err[0]
    assert not (sweep / "report.md").exists()  # refused before anything was written
    looks = tmp_path / "looks"
    assert main(["report", str(sweep), "--no-plots", "--looks", str(looks)]) == 0
    drawn = sorted(p for p in (looks / "runs").iterdir())  # as the runs lie below the sweep
    assert len(drawn) == 2  # one group, its two runs of lowest gain
    for folder in drawn:
        again = json.loads((folder / "summary.json").read_text())
        first = json.loads((sweep / "runs" / folder.name / "summary.json").read_text())
        assert again["jaccard"] == first["jaccard"]  # the same touches
        assert (folder / "shape_touches.png").read_bytes()[:4] == b"\x89PNG"
    assert main(["report", str(sweep), "--no-plots", "--looks", str(looks)]) == 0  # skipped


def test_rises_and_stalled_runs_by_hand(tmp_path):
    # three runs of one group: rises on touches 1 and 3 (J_3 > J_1: not stalled); on touch 1
    # only (J_3 = J_1: stalled); on touch 1, then falls below J_1 (stalled)
    _write(tmp_path, "a", "a", "ideal", "variance", 0, [0.3, 0.4, 0.4, 0.5])
    _write(tmp_path, "b", "b", "ideal", "variance", 0, [0.3, 0.5, 0.5, 0.5])
    _write(tmp_path, "c", "c", "ideal", "variance", 0, [0.3, 0.6, 0.55, 0.5])
    (row,) = group_rows(find_runs(tmp_path))
    assert row.median_rises == 1.0  # rises 2, 1, 1
    assert row.stalled_fraction == pytest.approx(2 / 3)
    write_report(tmp_path, plots=False)
    csv = read_csv(tmp_path / "report.csv")
    assert float(csv[0]["stalled_fraction"]) == pytest.approx(2 / 3)
    assert float(csv[0]["median_rises"]) == 1.0
    assert "| 1 | 67% |" in (tmp_path / "report.md").read_text()


def test_a_look_that_is_another_run_gets_the_recorded_runs_strip_beside_it(
    tmp_path, capsys, monkeypatch
):
    from types import SimpleNamespace

    from core.cli import main
    from core.experiments import redraw

    sweep = _small_sweep(tmp_path, "box")

    def another_run(config, target, **kwargs):  # as if the loop had changed since the sweep
        target.mkdir(parents=True)
        return SimpleNamespace(summary={"jaccard": [0.1, 0.2, 0.3, 0.4], "versions": {}})

    monkeypatch.setattr(redraw, "run_experiment", another_run)
    capsys.readouterr()
    assert main(["report", str(sweep), "--no-plots", "--looks", str(tmp_path / "looks")]) == 0
    err = capsys.readouterr().err
    assert "differs from touch 0 on" in err
    (look,) = list((tmp_path / "looks" / "runs").iterdir())
    assert (look / redraw.RECORDED_STRIP).read_bytes()[:4] == b"\x89PNG"


def test_report_looks_from_files_draws_the_recorded_strips_without_running(
    tmp_path, capsys, monkeypatch
):
    from core.cli import main
    from core.experiments import redraw

    sweep = _small_sweep(tmp_path, "box", "can")

    def never(*a, **k):
        raise AssertionError("ran a run again")

    monkeypatch.setattr(redraw, "run_experiment", never)
    capsys.readouterr()
    assert main(["report", str(sweep), "--no-plots", "--from-files"]) == 2  # needs --looks
    assert "give --looks" in capsys.readouterr().err
    looks = tmp_path / "looks"
    assert main(["report", str(sweep), "--no-plots", "--looks", str(looks), "--from-files"]) == 0
    pictures = sorted((looks / "runs").iterdir())
    assert len(pictures) == 2 and all(p.suffix == ".png" for p in pictures)
    names = {p.name[: -len(".png")] for p in pictures}
    assert names <= {f.name for f in (sweep / "runs").iterdir()}
    # a spoilt run is not drawn, with a warning, and the other still is; all spoilt is an error
    first, second = (sweep / "runs" / n for n in sorted(names))
    (first / "touches.csv").write_text("not, a run's\n")
    again = tmp_path / "again"
    assert main(["report", str(sweep), "--no-plots", "--looks", str(again), "--from-files"]) == 0
    err = capsys.readouterr().err
    assert err.count("warning: not drawn:") == 1 and "touches.csv" in err
    assert [p.name for p in (again / "runs").iterdir()] == [f"{second.name}.png"]
    (second / "touches.csv").write_text("not, a run's\n")
    assert main(["report", str(sweep), "--no-plots", "--looks", str(again), "--from-files"]) == 2
    err = capsys.readouterr().err
    assert "touches.csv" in err and "(and 1 more named runs not drawn)" in err
    assert "warning: not drawn" not in err


def test_runs_of_another_touch_count_are_looked_at_in_their_own_group(tmp_path):
    from core.experiments.look import named_runs, run_groups

    # three 3-touch runs and one 1-touch run whose small gain is not the 3-touch runs' lowest
    for obj, j in (("a", [0.3, 0.4, 0.5, 0.6]), ("b", [0.3, 0.5, 0.6, 0.7]),
                   ("c", [0.3, 0.35, 0.4, 0.45])):  # fmt: skip
        _write(tmp_path, obj, obj, "ideal", "variance", 0, j)
    _write(tmp_path, "d", "d", "ideal", "variance", 0, [0.3, 0.31])
    groups = run_groups(find_runs(tmp_path))
    assert sorted(len(m) for m in groups.values()) == [1, 3]
    assert any("(1 touches)" in name for name in groups)
    lowest = {look.group: look.run.object for look in named_runs(find_runs(tmp_path), lowest=1)}
    assert sorted(lowest.values()) == ["c", "d"]  # c is the 3-touch runs' lowest, not d


def test_the_report_says_which_commits_and_versions_made_its_runs(tmp_path):
    # one group of three runs: two from commit a, one from b (dirty); another group from a
    versions_a = {"git_commit": "a" * 40, "numpy": "2.4.6", "scipy": "1.17.1"}
    versions_b = {"git_commit": "b" * 40 + "+dirty", "numpy": "2.4.5", "scipy": "1.17.1"}
    for obj, seed, versions in (("x", 0, versions_a), ("y", 0, versions_a), ("z", 0, versions_b)):
        _write(tmp_path, f"v{obj}", obj, "ideal", "variance", seed, [0.3, 0.5],
               extra={"versions": versions})  # fmt: skip
        _write(tmp_path, f"r{obj}", obj, "ideal", "random", seed, [0.3, 0.4],
               extra={"versions": versions_a})  # fmt: skip
    write_report(tmp_path, plots=False)
    md = (tmp_path / "report.md").read_text()
    assert f"Source commits (runs): {'a' * 10}:5 {'b' * 10}+dirty:1." in md
    assert "numpy 2.4.5 (1 run) / 2.4.6 (5 runs), scipy 1.17.1." in md
    assert "**1 group(s) pool runs of more than one source commit**" in md
    assert f"variance [target], ideal, normalized, step 1, thesis ({'a' * 10}:2 " in md
    rows = {r["strategy"]: r for r in read_csv(tmp_path / "report.csv")}
    assert rows["variance"]["source_commits"] == f"{'a' * 10}:2 {'b' * 10}+dirty:1"
    assert rows["random"]["source_commits"] == f"{'a' * 10}:3"


def test_the_report_command_warns_of_a_group_of_two_commits(tmp_path, capsys):
    from core.cli import main

    versions = [{"git_commit": "a" * 40}, {"git_commit": "b" * 40}]
    for k, obj in enumerate(("x", "y")):
        _write(tmp_path / "one", f"v{obj}", obj, "ideal", "variance", 0, [0.3, 0.5],
               extra={"versions": versions[0]})  # fmt: skip
        _write(tmp_path / "two", f"v{obj}", obj, "ideal", "variance", 0, [0.3, 0.5],
               extra={"versions": versions[k]})  # fmt: skip
    assert main(["report", str(tmp_path / "one"), "--no-plots"]) == 0
    assert "warning" not in capsys.readouterr().err
    assert main(["report", str(tmp_path / "two"), "--no-plots"]) == 0
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "1 group(s) pool runs of more than one source commit" in err[0]


def test_runs_that_recorded_no_versions_are_unknown_not_dropped(tmp_path):
    _write(tmp_path, "old", "x", "ideal", "variance", 0, [0.3, 0.5])  # no "versions"
    write_report(tmp_path, plots=False)
    md = (tmp_path / "report.md").read_text()
    assert "Source commits (runs): unknown:1." in md and "Packages:" not in md
    assert read_csv(tmp_path / "report.csv")[0]["source_commits"] == "unknown:1"
    _write(tmp_path, "new", "y", "ideal", "variance", 0, [0.3, 0.5],
           extra={"versions": {"git_commit": "c" * 40, "numpy": "2.4.6"}})  # fmt: skip
    write_report(tmp_path, plots=False)
    md = (tmp_path / "report.md").read_text()
    assert "Packages: numpy 2.4.6 (1 run) / not recorded (1 run)." in md
    assert "pool runs of more than one source commit" in md  # unknown and c: two


def test_report_never_replaces_a_report_md_or_csv_it_did_not_write(tmp_path, capsys):
    # a user's notes in DIR/report.md were replaced by the report without a word
    from core.cli import main

    _write(tmp_path, "a", "a", "ideal", "variance", 0, [0.3, 0.4])
    assert main(["report", str(tmp_path), "--no-plots"]) == 0
    ours = {n: (tmp_path / n).read_text() for n in ("report.md", "report.csv")}
    assert main(["report", str(tmp_path), "--no-plots"]) == 0  # its own report: replaced
    for name in ("report.md", "report.csv", "report_paired.csv"):
        kept = (tmp_path / name).read_bytes()
        (tmp_path / name).write_text("my notes\n")
        capsys.readouterr()
        assert main(["report", str(tmp_path), "--no-plots"]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert err == [f"tactile-glances report: error: {tmp_path / name}: not a report this "
                       "command wrote; not overwriting it (move it away)"]  # fmt: skip
        assert (tmp_path / name).read_text() == "my notes\n"
        (tmp_path / name).write_bytes(kept)
    assert {n: (tmp_path / n).read_text() for n in ours} == ours


def test_a_report_the_disk_refuses_is_one_line_naming_the_file(tmp_path, capsys, monkeypatch):
    import errno
    import os

    from core.cli import main

    _write(tmp_path, "a", "a", "ideal", "variance", 0, [0.3, 0.4])

    def read_only(fd: int) -> None:
        raise OSError(errno.EROFS, "Read-only file system")

    monkeypatch.setattr(os, "fsync", read_only)
    assert main(["report", str(tmp_path), "--no-plots"]) == 2
    assert capsys.readouterr().err.strip().splitlines() == [
        f"tactile-glances report: error: {tmp_path / 'report.md'}: cannot write it "
        "(Read-only file system)"
    ]
    assert not (tmp_path / "report.md").exists()
