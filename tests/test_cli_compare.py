"""``tactile-glances compare``: two independent loops, discrepancies on the same lines."""

from __future__ import annotations

import json

import numpy as np
import pytest

from core.cli import main
from core.experiments.results import parse_vector, read_csv
from core.experiments.same_line import COMPARISON_COLUMNS

SMALL = ["--resolution", "16", "--n", "10", "--touches", "3", "--fingertip", "floating"]


@pytest.fixture(scope="module")
def compared(tmp_path_factory):
    pytest.importorskip("sim.probe", reason="sim.probe (Engineer SIM) not available yet")
    out = tmp_path_factory.mktemp("compare") / "box"
    assert main(["compare", "--object", "box", *SMALL, "--quiet", "--out", str(out)]) == 0
    return out


def test_compare_writes_both_runs_and_the_comparison(compared):
    s = json.loads((compared / "summary.json").read_text())
    assert s["config"]["command"] == "compare"
    assert len(s["jaccard"]["ideal"]) == len(s["jaccard"]["physical"]) == 4
    assert s["jaccard"]["ideal"][0] == s["jaccard"]["physical"][0]  # same hypotheses
    assert set(s["upper_bounds"]) >= {"best_single", "oracle_weights"}
    assert "fallback" in s["decomposition"]
    for probe in ("ideal", "physical"):
        sub = json.loads((compared / probe / "summary.json").read_text())
        assert sub["config"]["probe"] == probe
        assert sub["jaccard"] == s["jaccard"][probe]
        assert (compared / probe / "touches.csv").is_file()
    for png in ("jaccard.png", "discrepancy.png"):
        assert (compared / png).read_bytes()[:4] == b"\x89PNG"
    header = (compared / "comparison.csv").read_text().splitlines()[0].split(",")
    assert tuple(header) == COMPARISON_COLUMNS


def test_discrepancies_are_measured_on_the_physical_line(compared):
    """The ideal probe re-cast on each physical line gives the recorded ideal contact voxel."""
    from core.hypotheses import prepare
    from core.objects import load_object
    from core.probe import IdealProbe

    prep = prepare(load_object("box"), resolution=16, n=10, seed=0)
    ideal = IdealProbe(prep.ground_truth)
    rows = read_csv(compared / "comparison.csv")
    phys = read_csv(compared / "physical" / "touches.csv")
    ideal_j = json.loads((compared / "ideal" / "summary.json").read_text())["jaccard"]
    assert len(rows) == len(phys) == 3
    pitch_mm = prep.grid.pitch * 1000.0
    for row, touch in zip(rows, phys, strict=True):
        # the line is the physical loop's line
        assert row["target"] == touch["target"] and row["start"] == touch["start"]
        assert row["outcome_physical"] == touch["outcome"]
        assert row["contact_voxel_physical"] == touch["contact_voxel"]
        assert float(row["jaccard_physical"]) == float(touch["jaccard"])
        assert row["contact_voxel_ideal_same_line"] == touch["ideal_contact_voxel_same_line"]
        assert row["distance_voxels"] == touch["contact_distance_voxels"]
        assert float(row["jaccard_ideal"]) == ideal_j[int(row["touch"])]
        obs = ideal.touch(
            parse_vector(row["target"], int),
            parse_vector(row["approach"]),
            parse_vector(row["start"], int),
        )
        assert str(obs.outcome) == row["outcome_ideal_same_line"]
        if obs.contact_voxel is not None:
            assert parse_vector(row["contact_voxel_ideal_same_line"], int).tolist() == (
                obs.contact_voxel.tolist()
            )
        if row["distance_voxels"]:
            a = parse_vector(row["contact_voxel_physical"])
            b = parse_vector(row["contact_voxel_ideal_same_line"])
            assert float(row["distance_voxels"]) == pytest.approx(np.linalg.norm(a - b))
            assert float(row["distance_mm"]) == pytest.approx(np.linalg.norm(a - b) * pitch_mm)


def test_ideal_loop_equals_a_plain_ideal_run(compared, tmp_path):
    """The two loops are independent: compare's ideal half is the `run --probe ideal` result."""
    out = tmp_path / "ideal"
    ideal = [a for a in SMALL if a not in ("--fingertip", "floating")]  # not an ideal option
    assert main(["run", "--object", "box", *ideal, "--quiet", "--no-plots", "--out", str(out)]) == 0
    a = json.loads((out / "summary.json").read_text())
    b = json.loads((compared / "ideal" / "summary.json").read_text())
    assert a["jaccard"] == b["jaccard"] and a["final_weights"] == b["final_weights"]


def test_compare_again_is_done_and_a_different_config_is_refused(compared, capsys):
    before = (compared / "summary.json").read_bytes()
    assert main(["compare", "--object", "box", *SMALL, "--quiet", "--out", str(compared)]) == 0
    assert "already done" in capsys.readouterr().out
    args = ["compare", "--object", "box", *SMALL, "--seed", "1", "--quiet", "--out", str(compared)]
    assert main(args) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "seed" in err[0]
    assert (compared / "summary.json").read_bytes() == before
