"""The sweep configs docs/study.md cites are accepted as they are, and say how they were run.

Every `docs/study*.toml` is what a reader runs to reproduce a table; an option renamed, a
default changed or a typo in one would break that silently. Each must load through the sweep
command's own `--config` path and expand to a grid, and must pin the options whose defaults
have changed since the early studies (`update`, `warp`), so that a later default cannot
change what a documented study measures.
"""

from __future__ import annotations

import argparse
import tomllib
from pathlib import Path

import pytest

from core.commands.sweep import add_arguments, apply_config, sweep_spec
from core.experiments.sweep_spec import SweepSpec, parse_list
from core.objects import ycb_names

DOCS = Path(__file__).resolve().parent.parent / "docs"
STUDIES = sorted(DOCS.glob("study*.toml"))


def _spec(path: Path) -> SweepSpec:
    parser = argparse.ArgumentParser()
    add_arguments(parser)
    args = parser.parse_args(["--config", str(path)])
    apply_config(args)
    return sweep_spec(args)


def test_the_docs_have_sweep_configs() -> None:
    assert len(STUDIES) >= 20, STUDIES


@pytest.mark.parametrize("path", STUDIES, ids=lambda p: p.name)
def test_study_config_loads_and_pins_its_options(path: Path) -> None:
    table = tomllib.loads(path.read_text(encoding="utf-8"))
    for key in ("objects", "update", "warp", "touches", "seeds"):
        assert key in table, f"{path.name} does not pin {key!r}"
    if any(str(o).startswith("ycb:") for o in table["objects"]):
        try:
            have_ycb = bool(ycb_names())
        except Exception:  # the scans' folder or the ycb extra is absent
            have_ycb = False
        if not have_ycb:
            pytest.skip("the YCB scans are not on this machine")
    spec = _spec(path)
    configs = spec.configs()
    n_objects = len(spec.objects) + len(spec.meshes)
    assert len(configs) % n_objects == 0 and len(configs) >= n_objects
    assert {c.warp for c in configs} == {float(table["warp"])}
    assert {c.update for c in configs} == set(parse_list(table["update"]))
    assert {c.touches for c in configs} == {int(table["touches"])}
    assert sorted({c.seed for c in configs}) == sorted(int(s) for s in table["seeds"])
