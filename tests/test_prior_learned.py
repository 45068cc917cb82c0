"""Training, export and inference of the learned prior (train and learned extras; skipped without)."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import numpy as np
import pytest

from core.errors import ConfigError, HypothesisError
from core.grid import Grid
from core.objects import load_object
from core.pipeline import prepare, run_camera, view_and_truth
from core.prior.data import PairSet, posed_object
from core.prior.settings import NetConfig, TrainConfig

R = 16
TINY = NetConfig(resolution=R, width=4, bottleneck_channels=8, latent=16)


@pytest.fixture(scope="module")
def tiny_pairs() -> PairSet:
    """Eight fixed pairs at R = 16 from bundled objects (two yaws each), as train and val."""
    rows: dict[str, list] = {"occupied": [], "free": [], "truth": []}
    labels = []
    for name in ("mug", "bottle", "box", "bowl"):
        for yaw in (0.0, 60.0):
            obj = posed_object(load_object(name).mesh, 0, yaw, f"mesh:{name}")
            _, view, truth, _, _ = view_and_truth(obj, run_camera(obj), R, 13)
            for k, a in (
                ("occupied", view.view_occupied),
                ("free", view.view_free),
                ("truth", truth),
            ):
                rows[k].append(np.packbits(a.reshape(-1)))
            labels.append(f"{name}@{yaw:g}")
    arrays = {k: np.stack(v) for k, v in rows.items()}
    twice = {k: np.concatenate([v, v]) for k, v in arrays.items()}
    roles = np.array(["train"] * 8 + ["val"] * 8)
    return PairSet(**twice, labels=np.array(labels * 2), roles=roles, resolution=R)


@pytest.fixture(scope="module")
def trained(tiny_pairs, tmp_path_factory):
    """A tiny network trained 40 steps, its loss before and after, and its export."""
    torch = pytest.importorskip("torch", reason="the train extra is not installed")
    pytest.importorskip("onnx", reason="the train extra is not installed")
    from core.prior.export import export_checkpoint
    from core.prior.network import CompletionNet
    from core.prior.train import train, validation_loss

    folder = tmp_path_factory.mktemp("train")
    cfg = TrainConfig(
        steps=40, batch=4, draws=2, eval_every=20, val_examples=8, threads=1, warmup=5, lr=3e-3
    )
    torch.manual_seed(cfg.seed)
    before = validation_loss(CompletionNet(TINY), tiny_pairs.select("val"), cfg)
    state = train(tiny_pairs, folder, TINY, cfg, meta={"data_hash": "tiny"})
    model = export_checkpoint(folder, folder / "model")
    return {"folder": folder, "cfg": cfg, "before": before, "state": state, "model": model}


def test_the_loss_falls_on_a_fixed_tiny_set(trained):
    state = trained["state"]
    assert state.finished and state.step == 40
    after = state.history[-1]["val_loss"]
    assert after < 0.8 * trained["before"], (trained["before"], after)


def test_training_resumes_to_the_same_weights(tiny_pairs, trained, tmp_path):
    """Stopped at step 20 and resumed = 40 steps in one go (batches and masks follow the step)."""
    import torch

    from core.prior.train import load_checkpoint, train

    cfg = trained["cfg"]
    train(tiny_pairs, tmp_path, TINY, cfg, meta={"data_hash": "tiny"}, stop_at=20)
    ckpt20 = load_checkpoint(tmp_path)
    assert ckpt20["step"] == 20
    state = train(tiny_pairs, tmp_path, TINY, cfg, meta={"data_hash": "tiny"})
    assert state.step == 40
    a = load_checkpoint(tmp_path)["model"]
    b = load_checkpoint(trained["folder"])["model"]
    for k in a:
        assert torch.equal(a[k], b[k]), k


def test_onnx_matches_torch_and_samples_are_reproducible(trained):
    pytest.importorskip("onnxruntime", reason="the learned extra is not installed")
    import torch

    from core.prior.learned import load_learned
    from core.prior.network import CompletionNet
    from core.prior.train import load_checkpoint

    model = load_learned(trained["model"])
    assert model.resolution == R
    net = CompletionNet(TINY)
    net.load_state_dict(load_checkpoint(trained["folder"])["model"])
    net.eval()
    prep = prepare(load_object("mug"), resolution=R, span=13, n=2, use_cache=False)
    x = np.stack([prep.view.view_occupied, prep.view.view_free])[None].astype(np.float32)
    masks = model.masks(7, seed=5)
    with torch.no_grad():
        want = net(torch.from_numpy(x), *(torch.from_numpy(m) for m in masks)).numpy()
    assert np.allclose(model.logits(x, masks), want, atol=1e-4)
    assert np.array_equal(model.logits(x, masks, chunk=3), model.logits(x, masks, chunk=7))
    h = model.sample(prep.view, prep.grid, n=12, seed=3)
    assert h.shape == (12, R, R, R) and h.dtype == np.float32
    assert np.array_equal(h, model.sample(prep.view, prep.grid, n=12, seed=3))
    assert not np.array_equal(h, model.sample(prep.view, prep.grid, n=12, seed=4))
    assert np.all(h[:, prep.view.view_occupied] == 1) and np.all(h[:, prep.view.view_free] == 0)
    assert 0.0 <= h.min() and h.max() <= 1.0


def test_prepare_with_the_learned_prior_has_its_own_cache_key(trained):
    pytest.importorskip("onnxruntime", reason="the learned extra is not installed")
    from core.prior.learned import load_learned

    model = load_learned(trained["model"])
    obj = load_object("mug")
    gen = prepare(obj, resolution=R, span=13, n=4, seed=1)
    learned = prepare(obj, resolution=R, span=13, n=4, seed=1, model=model)
    again = prepare(obj, resolution=R, span=13, n=4, seed=1, model=model)
    assert learned.key != gen.key and again.cache_hit and not learned.cache_hit
    assert np.array_equal(again.hypotheses, learned.hypotheses)
    assert np.array_equal(learned.ground_truth, gen.ground_truth)


def test_bad_model_files_are_one_line_errors(trained, tmp_path):
    pytest.importorskip("onnxruntime", reason="the learned extra is not installed")
    from core.prior.learned import load_learned

    src = Path(trained["model"])
    with pytest.raises(ConfigError, match="no learned prior model here"):
        load_learned(tmp_path / "completion.onnx")
    (tmp_path / "completion.onnx").write_bytes(src.read_bytes())
    with pytest.raises(ConfigError, match="metadata is missing"):
        load_learned(tmp_path / "completion.onnx")
    meta = json.loads(src.with_name("completion.json").read_text())
    (tmp_path / "completion.json").write_text(json.dumps(meta))
    data = bytearray(src.read_bytes())
    data[len(data) // 2] ^= 0xFF
    (tmp_path / "completion.onnx").write_bytes(bytes(data))
    with pytest.raises(ConfigError, match="sha256 does not match"):
        load_learned(tmp_path / "completion.onnx")
    junk = b"not an onnx model"
    (tmp_path / "completion.onnx").write_bytes(junk)
    (tmp_path / "completion.json").write_text(
        json.dumps({**meta, "sha256": hashlib.sha256(junk).hexdigest()})
    )
    with pytest.raises(ConfigError, match="not a loadable ONNX model"):
        load_learned(tmp_path / "completion.onnx")
    (tmp_path / "completion.json").write_text("{")
    with pytest.raises(ConfigError, match="not a learned prior's metadata"):
        load_learned(tmp_path / "completion.onnx")


def test_a_grid_of_another_size_is_one_line(trained):
    pytest.importorskip("onnxruntime", reason="the learned extra is not installed")
    from core.prior.learned import load_learned

    model = load_learned(trained["model"])
    prep = prepare(load_object("mug"), resolution=24, n=2, use_cache=False)
    with pytest.raises(
        HypothesisError, match=r"completes 16\^3 grids, this run's grid is \(24, 24, 24\)"
    ):
        model.sample(prep.view, prep.grid, n=2)
    assert isinstance(prep.grid, Grid)


def test_a_missing_extra_is_one_line(monkeypatch):
    import builtins

    from core.prior.learned import load_learned

    real = builtins.__import__

    def no_onnxruntime(name, *args, **kwargs):
        if name == "onnxruntime":
            raise ImportError(name)
        return real(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", no_onnxruntime)
    with pytest.raises(
        ConfigError, match=r"needs onnxruntime: pip install 'tactile-glances\[learned\]'"
    ):
        load_learned()


def test_resuming_on_other_data_or_settings_is_refused(tiny_pairs, trained):
    from dataclasses import replace

    from core.prior.train import train

    folder, cfg = trained["folder"], trained["cfg"]
    with pytest.raises(ConfigError, match="trained on data tiny, this data set is other"):
        train(tiny_pairs, folder, TINY, cfg, meta={"data_hash": "other"})
    with pytest.raises(ConfigError, match=r"another \[train\] lr"):
        train(tiny_pairs, folder, TINY, replace(cfg, lr=1e-4), meta={"data_hash": "tiny"})


def test_sampling_rates_are_exported_as_the_masks_rates(trained):
    from core.prior.export import export_checkpoint
    from core.prior.learned import load_learned
    from core.prior.settings import SamplingConfig

    meta = json.loads((trained["model"].with_name("completion.json")).read_text())
    assert all(m["p"] == m["p_train"] for m in meta["masks"])  # default: the training rates
    to = trained["folder"] / "sampled"
    export_checkpoint(trained["folder"], to, SamplingConfig(p_latent=0.7, p_channel=None))
    meta = json.loads((to / "completion.json").read_text())
    rates = {m["name"]: (m["p"], m["p_train"]) for m in meta["masks"]}
    assert rates["latent"] == (0.7, TINY.p_latent)
    assert rates["dec10"] == (TINY.p_channel, TINY.p_channel)
    # the drawn masks follow the exported rate: 70% of the latent units dropped, kept ones x 1/0.3
    latent = load_learned(to / "completion.onnx").masks(2000, 0)[0]
    assert abs(float((latent == 0).mean()) - 0.7) < 0.01
    np.testing.assert_allclose(latent[latent > 0], 1 / 0.3, rtol=1e-6)
    with pytest.raises(ValueError, match="p_latent must be in"):
        SamplingConfig(p_latent=1.0)


def test_resampling_reproduces_a_linear_field_and_copies_an_identical_grid():
    from core.prior.learned import resample

    source = Grid(shape=(10, 10, 10), origin=(0.0, 0.0, 0.0), pitch=0.01)
    centres = source.indices_to_points(np.indices(source.shape).reshape(3, -1).T)
    field = (0.1 + 2.0 * centres[:, 0] + 3.0 * centres[:, 1] + 1.5 * centres[:, 2]).reshape(
        1, 10, 10, 10
    )
    field = np.concatenate([field, 0.5 * field]).astype(np.float32)
    # a finer grid inside the source's outer centres: trilinear interpolation is exact on it
    target = Grid(shape=(7, 7, 7), origin=(0.013, 0.015, 0.007), pitch=0.0117)
    got = resample(field, source, target)
    t = target.indices_to_points(np.indices(target.shape).reshape(3, -1).T)
    want = 0.1 + 2.0 * t[:, 0] + 3.0 * t[:, 1] + 1.5 * t[:, 2]
    np.testing.assert_allclose(got[0].reshape(-1), want, atol=1e-5)
    np.testing.assert_allclose(got[1].reshape(-1), 0.5 * want, atol=1e-5)
    np.testing.assert_array_equal(resample(field, source, source), field)


def test_the_learned_prior_runs_at_another_resolution_through_its_own():
    pytest.importorskip("onnxruntime", reason="the learned extra is not installed")
    obj = load_object("mug")
    a = prepare(obj, resolution=24, n=6, seed=3, prior="learned", use_cache=False)
    b = prepare(obj, resolution=24, n=6, seed=3, prior="learned", use_cache=False)
    assert a.hypotheses.shape == (6, 24, 24, 24)
    np.testing.assert_array_equal(a.hypotheses, b.hypotheses)  # reproducible from the seed
    assert (a.hypotheses[:, a.view.view_occupied] == 1).all()
    assert (a.hypotheses[:, a.view.view_free] == 0).all()
    assert 0.0 <= a.hypotheses.min() and a.hypotheses.max() <= 1.0
    # a completion, not noise: its mean shape overlaps the mug far better than an empty guess
    mean = a.hypotheses.mean(axis=0) >= 0.5
    inter = (mean & a.ground_truth).sum()
    assert inter / (mean | a.ground_truth).sum() > 0.3


def test_training_never_writes_into_a_file_or_a_folder_of_other_things(tiny_pairs, tmp_path):
    pytest.importorskip("torch", reason="the train extra is not installed")
    from core.prior.train import train

    cfg = TrainConfig(steps=1, batch=2, draws=1, eval_every=1, val_examples=2, threads=1)
    a_file = tmp_path / "notes.txt"
    a_file.write_text("keep me")
    with pytest.raises(ConfigError, match="notes.txt: a file, expected a training folder"):
        train(tiny_pairs, a_file, TINY, cfg)
    run = tmp_path / "run"
    run.mkdir()
    (run / "summary.json").write_text("{}")
    with pytest.raises(ConfigError, match=r"holds files but no training \(checkpoint.pt\)"):
        train(tiny_pairs, run, TINY, cfg)
    assert a_file.read_text() == "keep me"
    assert [p.name for p in run.iterdir()] == ["summary.json"]


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["data", "--workers", "0"], "argument --workers: got 0, expected an integer >= 1"),
        (["data", "--limit", "0"], "argument --limit: got 0, expected an integer >= 1"),
        (["train", "--limit", "-2"], "argument --limit: got -2, expected an integer >= 1"),
        (["train", "--stop-at", "-1"], "argument --stop-at: got -1, expected an integer >= 0"),
        (["train", "--max-minutes", "nan"], "got nan, expected a finite number > 0"),
        (["train", "--max-minutes", "-3"], "got -3, expected a finite number > 0"),
        (["train", "--max-minutes", "soon"], "got 'soon', expected a number > 0"),
    ],
)
def test_prior_options_out_of_range_are_refused(argv, message, capsys):
    # `--limit 0` trained on every pair and `--max-minutes nan` never stopped
    from core.cli import main

    with pytest.raises(SystemExit) as exc:
        main(["prior", *argv])
    assert exc.value.code == 2
    assert message in capsys.readouterr().err


def test_export_to_a_file_is_refused(tmp_path, capsys):
    pytest.importorskip("torch", reason="the train extra is not installed")
    from core.cli import main

    a_file = tmp_path / "model"
    a_file.write_text("keep me")
    config = tmp_path / "prior.toml"
    config.write_text(f'out = "{tmp_path / "training"}"\n')
    assert main(["prior", "export", "--config", str(config), "--to", str(a_file)]) == 2
    assert "a file, expected a folder for completion.onnx" in capsys.readouterr().err
    assert a_file.read_text() == "keep me"


def test_a_finished_training_run_again_reads_no_pairs_and_writes_nothing(trained):
    # it rewrote checkpoint.pt and training.json, naming today's commit for old weights,
    # and on a new machine asked for the whole data set to be made first
    from core.prior.train import train

    folder, cfg = trained["folder"], trained["cfg"]
    before = {p.name: p.read_bytes() for p in folder.iterdir() if p.is_file()}

    def never() -> None:
        raise AssertionError("read the pairs")

    state = train(never, folder, TINY, cfg, meta={"data_hash": "tiny", "commit": "today"})
    assert state.finished and state.step == cfg.steps == 40
    state = train(never, folder, TINY, cfg, meta={"data_hash": "tiny"}, stop_at=10)
    assert state.step == 40 and state.finished
    assert {p.name: p.read_bytes() for p in folder.iterdir() if p.is_file()} == before


def test_exporting_a_training_not_finished_says_so(tiny_pairs, tmp_path, capsys):
    pytest.importorskip("torch", reason="the train extra is not installed")
    pytest.importorskip("onnx", reason="the train extra is not installed")
    from core.cli import main
    from core.prior.train import train

    cfg = TrainConfig(steps=10, batch=2, draws=1, eval_every=5, val_examples=2, threads=1)
    folder = tmp_path / "training"
    train(tiny_pairs, folder, TINY, cfg, stop_at=3)
    config = tmp_path / "prior.toml"
    config.write_text(f'out = "{folder}"\n')
    argv = ["prior", "export", "--config", str(config), "--to", str(tmp_path / "model")]
    assert main(argv) == 0
    out, err = capsys.readouterr()
    assert "completion.onnx: exported (step 3 of 10)" in out
    assert "training is not finished (step 3 of 10)" in err


def test_a_signal_mid_step_saves_that_step_and_resumes_to_the_same_weights(
    tiny_pairs, trained, tmp_path, monkeypatch
):
    """SIGTERM (or Ctrl-C) during step 13: the step ends, its checkpoint is saved, the
    signal is raised; resumed, the weights equal 40 steps in one go."""
    import signal

    import torch

    from core.errors import Terminated
    from core.prior import train as training

    cfg = trained["cfg"]
    real = training.best_of_k_loss
    calls = []

    def loss_with_a_signal(*args, **kwargs):
        calls.append(1)
        if len(calls) == 13:
            signal.raise_signal(signal.SIGTERM)  # arrives in the middle of the step
        return real(*args, **kwargs)

    monkeypatch.setattr(training, "best_of_k_loss", loss_with_a_signal)
    before = signal.getsignal(signal.SIGTERM)
    said: list[str] = []
    with pytest.raises(Terminated):
        training.train(tiny_pairs, tmp_path, TINY, cfg, meta={"data_hash": "tiny"},
                       progress=said.append)  # fmt: skip
    assert signal.getsignal(signal.SIGTERM) is before
    assert training.load_checkpoint(tmp_path)["step"] == 13
    assert said[-1] == "stopped at step 13: checkpoint saved; the same command resumes"
    monkeypatch.setattr(training, "best_of_k_loss", real)
    assert training.train(tiny_pairs, tmp_path, TINY, cfg, meta={"data_hash": "tiny"}).step == 40
    a = training.load_checkpoint(tmp_path)["model"]
    b = training.load_checkpoint(trained["folder"])["model"]
    for k in a:
        assert torch.equal(a[k], b[k]), k
