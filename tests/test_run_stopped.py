"""A run stopped by an error or Ctrl-C keeps the touches it made, and says so."""

from __future__ import annotations

import json

import numpy as np
import pytest

from core.cli import main
from core.errors import ProbeError, ResultsError
from core.experiments.config import RunConfig
from core.experiments.inputs import Resolver
from core.experiments.results import read_csv
from core.experiments.run import run_loop
from core.experiments.summaries import find_runs
from core.probe import IdealProbe

CONFIG = RunConfig(object="box", resolution=16, n=12, touches=6, plots=False)


class _FailingProbe(IdealProbe):
    """The ideal probe, but its touch number ``fail_at`` raises ``ProbeError``."""

    def __init__(self, ground_truth, fail_at: int):
        super().__init__(ground_truth)
        self.calls, self.fail_at = 0, fail_at

    def touch(self, *args, **kwargs):
        self.calls += 1
        if self.calls == self.fail_at:
            raise ProbeError("the arm lost its grip (simulated)")
        return super().touch(*args, **kwargs)


def _loop(out, probe=None, on_touch=None):
    resolver = Resolver(CONFIG)
    inputs = resolver.inputs()
    resolved = dict(resolver.resolved(), command="run")
    probe = probe or IdealProbe(inputs.ground_truth)
    return run_loop(CONFIG, resolved, inputs, out, probe, on_touch=on_touch)


def test_an_error_mid_run_keeps_the_touches_before_it(tmp_path):
    full = _loop(tmp_path / "full")  # the same run, not stopped: its first touches
    inputs = Resolver(CONFIG).inputs()
    out = tmp_path / "stopped"
    with pytest.raises(ProbeError, match="lost its grip"):
        _loop(out, probe=_FailingProbe(inputs.ground_truth, fail_at=4))
    assert not (out / "summary.json").exists()  # not a finished run
    rows = read_csv(out / "touches.csv")
    assert [int(r["touch"]) for r in rows] == [1, 2, 3]
    full_rows = read_csv(tmp_path / "full" / "touches.csv")
    for key in ("target", "approach", "contact_voxel", "jaccard", "outcome"):
        assert [r[key] for r in rows] == [r[key] for r in full_rows[:3]]
    w = np.load(out / "weights.npz")["weights"]
    np.testing.assert_array_equal(w, np.asarray(full.exploration.weights_history[:4]))
    progress = json.loads((out / "progress.json").read_text())
    assert progress["stopped_after_touch"] == 3
    assert progress["stopped_by"] == "ProbeError: the arm lost its grip (simulated)"
    assert progress["jaccard"] == [float(r["jaccard"]) for r in rows]
    with np.load(out / "observations.npz") as obs:
        assert obs["outcome"].shape[0] == 3
    # the report names the unfinished run; a run with the same config computes it again
    with pytest.raises(ResultsError, match=r"1 unfinished: .*stopped after touch 3 \(ProbeError"):
        find_runs(out)
    _loop(out)
    assert (out / "summary.json").is_file() and not (out / "progress.json").exists()
    assert len(read_csv(out / "touches.csv")) == 6


def test_ctrl_c_keeps_the_touches_and_the_cli_says_where(tmp_path, capsys, monkeypatch):
    out = tmp_path / "run"

    def interrupt(record):
        if record.touch == 2:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        _loop(out, on_touch=interrupt)
    progress = json.loads((out / "progress.json").read_text())
    assert (progress["stopped_after_touch"], progress["stopped_by"]) == (2, "interrupted")
    assert len(read_csv(out / "touches.csv")) == 2

    # the command line: exit code 130 and one line (a Ctrl-C inside a run, here at touch 1)
    import core.experiments.run as run_module

    real = run_module.explore

    def explore_then_interrupt(*args, on_touch=None, **kwargs):
        def stop(record, ex):
            on_touch(record, ex)
            raise KeyboardInterrupt

        return real(*args, on_touch=stop, **kwargs)

    monkeypatch.setattr(run_module, "explore", explore_then_interrupt)
    cli_out = tmp_path / "cli"
    code = main(["run", "--object", "box", "--resolution", "16", "--n", "12", "--touches", "4",
                 "--no-plots", "--quiet", "--out", str(cli_out)])  # fmt: skip
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 130 and len(err) == 1 and "touches so far (touches.csv" in err[0]
    assert json.loads((cli_out / "progress.json").read_text())["stopped_after_touch"] == 1


def test_a_run_stopped_before_its_first_touch_writes_no_touches(tmp_path):
    inputs = Resolver(CONFIG).inputs()
    out = tmp_path / "run"
    with pytest.raises(ProbeError):
        _loop(out, probe=_FailingProbe(inputs.ground_truth, fail_at=1))
    assert not (out / "touches.csv").exists() and not (out / "summary.json").exists()


def test_sigterm_keeps_the_touches_like_ctrl_c(tmp_path):
    # a cluster's scheduler ends a job with SIGTERM: it killed the run and lost every touch
    import signal
    import subprocess
    import sys

    out = tmp_path / "run"
    cmd = [sys.executable, "-m", "core.cli", "run", "--object", "box", "--resolution", "16",
           "--n", "12", "--touches", "400", "--no-plots", "--no-bounds", "--out", str(out)]  # fmt: skip
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    assert proc.stderr is not None
    for line in proc.stderr:  # the run says each touch on stderr
        if "touch 3:" in line:
            proc.send_signal(signal.SIGTERM)
            break
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 143, err
    assert err.strip().splitlines()[-1].startswith("tactile-glances run: terminated (SIGTERM);")
    progress = json.loads((out / "progress.json").read_text())
    assert progress["stopped_by"] == "terminated (SIGTERM)"
    assert 3 <= progress["stopped_after_touch"] < 400
    assert len(read_csv(out / "touches.csv")) == progress["stopped_after_touch"]
    assert not (out / "summary.json").exists() and not (out / ".claim").exists()


def test_the_sigterm_handler_is_the_one_before_after_a_command():
    import signal

    before = signal.getsignal(signal.SIGTERM)
    assert main(["objects"]) == 0
    assert signal.getsignal(signal.SIGTERM) is before
