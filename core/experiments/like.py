"""A run made like a finished one: ``tactile-glances run --like FOLDER``.

A sweep's runs usually skip their pictures (the study configs pin ``plots = false``), and a
report's averages can hide a run that went wrong. ``--like`` takes every option a finished run
recorded in its ``summary.json`` (``config``, with what a missing key meant for runs from
before an option existed: :func:`core.experiments.results.with_compatible_defaults`), lets the
command line change any of them, and draws the pictures unless told not to, so one run of a
study can be looked at as it ran: the same options and seed give the same touches.

The recorded run's inputs are checked against today's: where the run recorded the SHA-256 of
its mesh or hypotheses file and the file it names now differs, the run would not be the same
one, and :func:`check_same_inputs` says so instead of running it.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from core.errors import ConfigError
from core.experiments.config import DEFAULTS, RunConfig
from core.experiments.folders import SWEEP_JSON
from core.experiments.results import (
    PHYSICAL_ONLY_KEYS,
    PROGRESS,
    SUMMARY,
    read_summary,
    with_compatible_defaults,
)

#: what ``summary.json`` records about the run's input files, checked by :func:`check_same_inputs`
INPUT_DIGESTS = ("object_sha256", "hypotheses_sha256")
#: options that do not change a run's touches (its pictures, recordings and upper bounds)
SAME_TOUCHES = frozenset({"plots", "snapshots", "video", "bounds"})


def recorded_config(folder: str | Path) -> dict[str, Any]:
    """The flat ``config`` a finished run folder recorded, else a one-line :class:`ConfigError`
    naming the folder (none there, unreadable, or no config table)."""
    path = Path(folder) / SUMMARY
    if not path.is_file():
        if (Path(folder) / SWEEP_JSON).is_file():  # its runs are one level down
            raise ConfigError(f"--like {folder}: a sweep folder; give one of its runs, "
                              f"{Path(folder) / 'runs'}/NAME (runs.csv lists them)")  # fmt: skip
        if (Path(folder) / PROGRESS).is_file():
            raise ConfigError(f"--like {folder}: an unfinished run (progress.json, no "
                              "summary.json); finish it with the command that started it")  # fmt: skip
        raise ConfigError(f"--like {folder}: no finished run there (no summary.json)")
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ConfigError(f"--like {path}: not a readable summary ({exc})") from None
    config = data.get("config") if isinstance(data, dict) else None
    if not isinstance(config, dict):
        raise ConfigError(f"--like {path}: has no 'config' table (not a run's summary)")
    if config.get("command") == "compare":
        raise ConfigError(
            f"--like {folder}: a compare folder; its runs are {Path(folder) / 'ideal'} and "
            f"{Path(folder) / 'physical'}"
        )
    return config


def config_like(
    folder: str | Path,
    changes: Mapping[str, Any] | None = None,
    *,
    recorded: Mapping[str, Any] | None = None,
) -> RunConfig:
    """The :class:`RunConfig` of the finished run in ``folder`` with ``changes`` (flat keys,
    e.g. the options given on the command line) applied; pictures on unless ``changes`` says
    ``plots``. Unknown recorded keys (resolved extras such as ``command``) are left out.
    ``recorded``: the folder's :func:`recorded_config` when already read."""
    given = recorded_config(folder) if recorded is None else recorded
    recorded = with_compatible_defaults(given)
    if recorded.get("probe") != "physical":
        # an ideal run from before a physical-only option: what its absence meant (a legacy
        # value) did not touch this run, and would read as an option set that it ignores
        for key in PHYSICAL_ONLY_KEYS - set(given):
            recorded[key] = DEFAULTS[key]
    if recorded.get("mesh"):  # a mesh run records the mesh's name as its object too
        recorded["object"] = None
    merged = {"plots": True, **dict(changes or {})}
    try:
        return RunConfig.from_dict(recorded).replace(**merged)
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"--like {folder}: its config cannot be run again ({exc})") from None


def check_same_inputs(
    folder: str | Path, recorded: Mapping[str, Any], resolved: Mapping[str, Any]
) -> None:
    """Raise a one-line :class:`ConfigError` if an input file's SHA-256 that the run in
    ``folder`` recorded (``recorded``: its :func:`recorded_config`) differs from
    ``resolved``'s (today's: ``Resolver.resolved()``)."""
    for key in INPUT_DIGESTS:
        then, now = recorded.get(key), resolved.get(key)
        if then and now and then != now:
            what = "mesh" if key == "object_sha256" else "hypotheses file"
            name = resolved.get("mesh" if key == "object_sha256" else "hypotheses") or ""
            raise ConfigError(
                f"--like {folder}: the {what} {name} is not the one that run used "
                f"(sha256 {str(now)[:12]} now, {str(then)[:12]} then)"
            )


def curve_differs(folder: str | Path, again: Mapping[str, Any]) -> str | None:
    """``None`` when the summary ``again`` of a run made like the one in ``folder`` has that
    run's Jaccard curve exactly, else one line saying from which touch it differs and which
    source commits made the two (the code changed since: the same options and seed no longer
    give the same touches)."""
    then = read_summary(folder)
    a, b = list(then.get("jaccard", [])), list(again.get("jaccard", []))
    if a == b:
        return None
    first = next((t for t, (x, y) in enumerate(zip(a, b, strict=False)) if x != y), min(len(a),
                 len(b)))  # fmt: skip
    commits = [str((s.get("versions") or {}).get("git_commit", "?"))[:12] for s in (then, again)]
    return (
        f"{folder}: the run made like it differs from touch {first} on (J {b[first]:.3f} "
        f"against {a[first]:.3f}; source {commits[0]} then, {commits[1]} now)"
        if first < min(len(a), len(b))
        else f"{folder}: the run made like it has {len(b) - 1} touches, the recorded {len(a) - 1}"
    )


__all__ = [
    "INPUT_DIGESTS",
    "SAME_TOUCHES",
    "check_same_inputs",
    "config_like",
    "curve_differs",
    "recorded_config",
]
