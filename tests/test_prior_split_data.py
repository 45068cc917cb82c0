"""The learned prior's split and training data (numpy only; pybullet where it is needed)."""

from __future__ import annotations

import json
from collections import Counter

import numpy as np
import pytest

from core.errors import ConfigError
from core.objects import load_object
from core.pipeline import prepare, run_camera, view_and_truth
from core.prior.data import (
    DataItem,
    DataSpec,
    dataset_items,
    load_dataset,
    make_dataset,
    posed_object,
)
from core.prior.split import (
    CATEGORIES,
    POSES,
    RUN_VIEW,
    YAWS,
    load_split,
    make_split,
    model_group,
    split_category,
    ycb_category,
)


def _shipped_names() -> list[str]:
    d = json.loads(json.dumps(load_split().to_dict()))
    return sorted(d["training_models"] + d["holdout_models"])


def test_the_shipped_split_is_the_rule_applied_to_the_78_scans():
    names = _shipped_names()
    assert len(names) == 78
    assert load_split().to_dict() == make_split(names, seed=0).to_dict()


def test_holdout_models_are_a_third_of_every_category_and_keep_variants_together():
    split = load_split()
    names = _shipped_names()
    held = set(split.holdout_models)
    per_cat = Counter(ycb_category(n) for n in names)
    held_cat = Counter(ycb_category(n) for n in held)
    for cat, count in per_cat.items():
        assert held_cat[cat] >= count / 3, cat
    assert len(held) >= 26
    for group in {model_group(n) for n in names}:  # a group is held out whole or not at all
        members = {n for n in names if model_group(n) == group}
        assert members <= held or not (members & held), group


def test_categories_of_views():
    split = load_split()
    assert split.category("ycb:025_mug") == "holdout-model"  # the README's scan
    assert split_category("mug") == "not-in-split"  # a bundled object
    name = split.training_models[0]
    held = split.holdout_views[name]
    trained = split.trained_views(name)
    assert len(trained) + len(held) == POSES * len(YAWS)
    assert all(split.category(name, v) == "holdout-view" for v in held)
    assert all(split.category(name, v) == "trained-view" for v in trained)
    run_view_held = sum(RUN_VIEW in split.holdout_views[n] for n in split.training_models)
    assert run_view_held == len(split.training_models) // 2
    got = Counter(split.category(n) for n in _shipped_names())
    assert set(got) <= set(CATEGORIES) and got["holdout-view"] > 20 and got["trained-view"] > 20


def test_a_bad_split_file_is_one_line(tmp_path):
    bad = tmp_path / "split.json"
    bad.write_text('{"version": 1}')
    with pytest.raises(ConfigError, match="split.json: not a prior split file"):
        load_split(bad)
    with pytest.raises(ConfigError, match="no prior split file"):
        load_split(tmp_path / "missing.json")


def test_a_pair_is_exactly_what_a_run_sees():
    """Pose 0, yaw 0 of an object through the data pipeline = the run's view and truth."""
    obj = load_object("mug")
    posed = posed_object(obj.mesh, 0, 0.0, "mesh:mug")
    prep = prepare(obj, use_cache=False)
    _, view, truth, _, _ = view_and_truth(posed, run_camera(posed), 40, 32)
    assert np.array_equal(view.view_occupied, prep.view.view_occupied)
    assert np.array_equal(view.view_free, prep.view.view_free)
    assert np.array_equal(truth, prep.ground_truth)


def test_a_yaw_turns_the_object_not_the_camera():
    obj = load_object("mug")
    a = posed_object(obj.mesh, 0, 0.0, "mesh:mug")
    b = posed_object(obj.mesh, 0, 90.0, "mesh:mug")
    c = np.asarray(a.mesh.vertices)
    d = np.asarray(b.mesh.vertices)
    assert np.allclose(d[:, 0], -c[:, 1], atol=1e-9) and np.allclose(d[:, 1], c[:, 0], atol=1e-9)
    assert b.mesh.bounds[0, 2] == pytest.approx(0.0, abs=1e-12)  # on the table


def test_dataset_items_are_fixed_and_hold_no_holdout_model():
    split = load_split()
    spec = DataSpec(urdf_count=20, urdf_views=3, urdf_val=5)
    items = dataset_items(spec, split)
    assert items == dataset_items(spec, split)
    assert sum(i.role == "val" for i in items) == 15
    ycb = {i.source[4:] for i in items if i.source.startswith("ycb:")}
    assert ycb == set(split.training_models)
    for it in items:
        if it.source.startswith("ycb:"):
            assert (it.pose, int(it.yaw)) not in split.holdout_views[it.source[4:]]


def test_making_data_resumes_and_loads(tmp_path, monkeypatch):
    pytest.importorskip("pybullet_data", reason="the train extra (pybullet) is not installed")
    monkeypatch.setenv("TACTILE_GLANCES_CACHE", str(tmp_path))
    spec = DataSpec(resolution=16, urdf_count=3, urdf_views=1, urdf_val=1, ycb=False)
    folder = make_dataset(spec, load_split(), workers=1)
    shard = next(folder.glob("shard_*.npz"))
    first = shard.read_bytes()
    said: list[str] = []
    assert make_dataset(spec, load_split(), workers=1, progress=said.append) == folder
    assert said[0].startswith("1 of 1 shards already made") and shard.read_bytes() == first
    pairs = load_dataset(folder)
    assert len(pairs) == 3 and list(pairs.roles) == ["train", "train", "val"]
    x, t = pairs.unpack(np.arange(3))
    assert x.shape == (3, 2, 16, 16, 16) and t.shape == (3, 16, 16, 16)
    assert not np.any(x[:, 0] * x[:, 1])  # seen occupied and seen free never overlap
    assert np.all(t[x[:, 0] > 0] == 1)  # what the view saw occupied is in the truth
    # a data set stopped half made (or with a spoilt shard) is never trained on as if whole
    shard.unlink()
    with pytest.raises(ConfigError, match=r"not all made: 0 of 1 shards readable \(shard_00000"):
        load_dataset(folder)
    shard.write_bytes(b"PK\x03\x04 cut short")
    with pytest.raises(ConfigError, match="finish it with `tactile-glances prior data`"):
        load_dataset(folder)
    make_dataset(spec, load_split(), workers=1)  # remakes the spoilt shard
    assert shard.read_bytes() == first and len(load_dataset(folder)) == 3


def test_an_unknown_source_is_one_line():
    from core.prior.data import make_pair

    with pytest.raises(ConfigError, match="unknown data source 'foo:1'"):
        make_pair(DataItem("foo:1", 0, 0.0))


def test_prior_split_never_overwrites_what_is_not_this_split(tmp_path, capsys):
    from core.cli import main

    mine = tmp_path / "notes.txt"
    mine.write_text("keep me")
    assert main(["prior", "split", "--out", str(mine)]) == 2
    assert "holds a file that is not a split; not overwriting it" in capsys.readouterr().err
    assert mine.read_text() == "keep me"
    path = tmp_path / "split.json"
    assert main(["prior", "split", "--out", str(path)]) == 0
    first = path.read_bytes()
    assert main(["prior", "split", "--out", str(path)]) == 0  # the same split again: fine
    assert path.read_bytes() == first
    assert main(["prior", "split", "--seed", "4", "--out", str(path)]) == 2
    assert "holds another split (seed 0)" in capsys.readouterr().err
    assert path.read_bytes() == first
    assert main(["prior", "split", "--seed", "-3", "--out", str(tmp_path / "x.json")]) == 2
    assert "--seed: got -3, expected an integer >= 0" in capsys.readouterr().err


def test_a_prior_config_with_keys_it_does_not_know_is_refused(tmp_path, capsys):
    # a sweep's config passed to `prior data` made training data on the default settings
    from core.cli import main

    sweep = tmp_path / "sweep.toml"
    sweep.write_text('objects = ["mug"]\nseeds = [0]\n')
    assert main(["prior", "data", "--config", str(sweep), "--limit", "1"]) == 2
    err = capsys.readouterr().err
    assert "unknown key 'objects'; a prior config has out, data, net, train, sampling" in err
    bad = tmp_path / "bad.toml"
    bad.write_text("[train]\nsteps = 1\nfoo = 2\n")
    assert main(["prior", "train", "--config", str(bad)]) == 2
    assert "unknown key 'foo' in [train]" in capsys.readouterr().err


def test_the_default_prior_config_outside_the_repository_says_where_it_looked(
    tmp_path, monkeypatch, capsys
):
    # `prior train` run from another folder said only "docs/prior.toml: no such config file"
    from core.cli import main

    monkeypatch.chdir(tmp_path)
    for action in ("data", "train", "export"):
        assert main(["prior", action]) == 2
        err = capsys.readouterr().err
        assert f"no such config file in the current folder {tmp_path}" in err
        assert "pass --config TOML" in err
    assert main(["prior", "train", "--config", "elsewhere.toml"]) == 2
    assert "elsewhere.toml: no such config file\n" in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []  # nothing written on the way


def test_a_prior_config_out_may_start_with_a_tilde(tmp_path, monkeypatch):
    from core.prior.config import load_config

    monkeypatch.setenv("HOME", str(tmp_path))
    config = tmp_path / "prior.toml"
    config.write_text('out = "~/training"\n')
    assert load_config(config).out == str(tmp_path / "training")
