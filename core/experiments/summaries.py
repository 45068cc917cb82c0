"""Reading run folders for reports: every finished run's ``summary.json``, defensively
(:func:`find_runs`: a malformed one is left out with a reason naming the file and field)."""

from __future__ import annotations

import json
from collections import defaultdict
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from core.errors import ResultsError
from core.experiments.config import DEFAULTS, PHYSICAL_ONLY, not_applicable_keys, note_value
from core.experiments.labels import _repeats, prior_of, strategy_label
from core.experiments.provenance import UNKNOWN
from core.experiments.results import NON_RESULT_KEYS, PROGRESS, compatible_value
from core.prior.split import split_category


@dataclass
class RunSummary:
    folder: Path
    object: str
    probe: str
    weights: str
    step_size: float
    strategy: str
    seed: int
    jaccard: list[float]
    upper_bounds: dict[str, float]
    outcomes: dict[str, int] = field(default_factory=dict)
    discrepancy: dict[str, Any] = field(default_factory=dict)
    update: str = "thesis"  # results from before the option existed used the thesis update
    chamfer: list[float] = field(default_factory=list)  # mm per touch (empty before it existed)
    config: dict[str, Any] = field(default_factory=dict)  # the run's flat config
    repeats: float = float("nan")  # touches that repeated an earlier one (NaN before the audit)
    prior: str = "generator"  # where the hypotheses came from (the generator before --prior)
    category: str = "not-in-split"  # the learned prior's split category of the run's view
    #: the probe label an ideal run made the same way would have (what a physical set-up's
    #: runs are paired with; ``ideal`` unless the report's runs differ in other options)
    ideal_probe: str = "ideal"
    #: the source commit the run recorded (``versions.git_commit``; ``unknown`` without it)
    commit: str = UNKNOWN
    #: the package versions it recorded (``versions`` without ``git_commit``)
    versions: dict[str, str] = field(default_factory=dict)

    @property
    def unit(self) -> tuple[str, int]:
        """The pairing unit: (object, seed)."""
        return (self.object, self.seed)

    @property
    def gain(self) -> float:
        """J_K - J_0."""
        return self.jaccard[-1] - self.jaccard[0]


def _unfinished(path: Path) -> str:
    """One unfinished run's ``progress.json`` in a few words: where it is and how far it got."""
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError):
        return f"{path.parent}"
    if not isinstance(data, dict):
        return f"{path.parent}"
    after, why = data.get("stopped_after_touch"), data.get("stopped_by")
    if isinstance(after, int) and why:
        return f"{path.parent} stopped after touch {after} ({why}; its touches.csv has them)"
    done = data.get("jaccard")
    n = len(done) if isinstance(done, list) else 0
    return f"{path.parent}, {n} touches so far"


def find_runs(root: str | Path, skipped: list[str] | None = None) -> list[RunSummary]:
    """Every finished single-probe run below ``root`` (sorted by folder).

    A malformed ``summary.json`` (not JSON, a field of the wrong type) is left out with a
    one-line reason naming the file and the field, appended to ``skipped`` when given.
    Runs of the same object name from different meshes are told apart by their content
    (``name@sha256[:8]``).
    """
    root = Path(root)
    if root.exists() and not root.is_dir():
        raise ResultsError(f"{root}: is a file, expected a results folder")
    if not root.is_dir():
        raise ResultsError(f"{root}: no such results folder")
    runs = []
    reasons: list[str] = []
    for path in sorted(root.rglob("summary.json")):
        try:
            data = json.loads(path.read_text())
        except (OSError, ValueError) as exc:
            reasons.append(f"{path}: not valid JSON ({exc})")
            continue
        if not isinstance(data, dict):
            reasons.append(f"{path}: expected a JSON object, got {type(data).__name__}")
            continue
        cfg = data.get("config")
        if cfg is None and not data:
            reasons.append(f"{path}: empty summary (no 'config', no 'jaccard')")
            continue
        if not isinstance(cfg, dict):
            reasons.append(f"{path}: 'config' must be a mapping")
            continue
        if cfg.get("command", "run") != "run":
            continue
        try:
            runs.append(_run_summary(path, data, cfg))
        except (TypeError, ValueError, AttributeError) as exc:
            reasons.append(f"{path}: {exc}")
    if skipped is not None:
        skipped.extend(reasons)
    if not runs:
        more = f" ({len(reasons)} malformed: {reasons[0]})" if reasons else ""
        unfinished = sorted(root.rglob(PROGRESS))
        if unfinished and not reasons:
            more = f" ({len(unfinished)} unfinished: {_unfinished(unfinished[0])})"
        raise ResultsError(f"{root}: no finished runs (summary.json) found below it{more}")
    _tell_objects_apart(runs)
    _tell_settings_apart(runs)
    return runs


#: flat config keys that never split a report's groups: what a run ran on (its object, seed,
#: inputs), what the group key or the labels already hold, and the command that made it
_NOT_SETTINGS = frozenset({
    "object", "mesh", "hypotheses", "object_sha256", "hypotheses_sha256", "seed",
    "hypotheses_seed", "command", "probe", "weights", "step_size", "update", "touches",
    "strategy", "score", "evidence_step", "warp", "warp_cap", "prior", "prior_model_sha256",
    "fingertip", "object_mode", "track_object",
})  # fmt: skip


def _tell_settings_apart(runs: list[RunSummary]) -> None:
    """Name in the probe label every option the runs do not all share, at the values other
    than today's default (``physical (floating, encoder_noise_deg=0.5)``, ``ideal
    (observation=patch)``), so runs made differently are never averaged together; runs at
    the defaults keep their label (a run from before an option existed has the value it
    ran with: ``physical (approach_speed=0.04, ...)``). Options a run's probe ignores are
    not named on it, and do not count toward whether the runs share it (an ideal run that
    recorded another fingertip speed changes no physical run's label)."""
    keys = set().union(*(r.config for r in runs)) - _NOT_SETTINGS - NON_RESULT_KEYS

    def value(r: RunSummary, key: str) -> str:
        return note_value(r.config.get(key, compatible_value(key)))

    def ignored_by(r: RunSummary) -> set[str]:
        ignored = not_applicable_keys(r.config)
        if r.config.get("probe") != "physical":  # at any value, recorded or not
            ignored |= PHYSICAL_ONLY
        return ignored

    ignored = [ignored_by(r) for r in runs]
    varying = sorted(
        k
        for k in keys
        if len({value(r, k) for r, skip in zip(runs, ignored, strict=True) if k not in skip}) > 1
    )
    if not varying:
        return
    for r, skip in zip(runs, ignored, strict=True):
        named = [
            (k, value(r, k))
            for k in varying
            if k not in skip and value(r, k) != note_value(DEFAULTS.get(k))
        ]
        if not named:
            continue
        text = ", ".join(f"{k}={v}" for k, v in named)
        r.probe = f"{r.probe[:-1]}, {text})" if r.probe.endswith(")") else f"{r.probe} ({text})"
        ideal = ", ".join(f"{k}={v}" for k, v in named if k not in PHYSICAL_ONLY)
        r.ideal_probe = f"ideal ({ideal})" if ideal else "ideal"


def _field(data: dict[str, Any], key: str, kind: type, default: Any = None) -> Any:
    """``data[key]`` checked to be ``kind`` (a ValueError naming the field otherwise)."""
    value = data.get(key, default)
    if value is None and default is None:
        return None
    if not isinstance(value, kind) or isinstance(value, bool) and kind is not bool:
        raise ValueError(f"'{key}' must be a {kind.__name__}, got {value!r}"[:160])
    return value


def _run_summary(path: Path, data: dict[str, Any], cfg: dict[str, Any]) -> RunSummary:
    """One run's :class:`RunSummary` (ValueError / TypeError naming a malformed field)."""
    jac = _field(data, "jaccard", list)
    if not jac:
        raise ValueError("'jaccard' must be a non-empty list of numbers")
    try:
        jaccard = [float(j) for j in jac]
    except (TypeError, ValueError):
        raise ValueError(f"'jaccard' must be a list of numbers, got {jac!r}"[:160]) from None
    chamfer = _field(data, "chamfer_mm", list, []) or []
    outcomes = _field(data, "outcomes", dict, {}) or {}
    versions = {str(k): str(v) for k, v in (_field(data, "versions", dict, {}) or {}).items()}
    commit = versions.pop("git_commit", UNKNOWN) or UNKNOWN
    return RunSummary(
        folder=path.parent,
        object=str(cfg.get("object")),
        probe=probe_label(cfg),
        weights=str(cfg.get("weights")),
        step_size=float(cfg.get("step_size", 1.0)),
        strategy=strategy_label(cfg),
        seed=int(data.get("seed", cfg.get("seed", 0))),
        repeats=_repeats(data),
        jaccard=jaccard,
        update=str(cfg.get("update", "thesis")),
        chamfer=[float("nan") if c is None else float(c) for c in chamfer],
        upper_bounds=dict(_field(data, "upper_bounds", dict, {}) or {}),
        outcomes={str(k): int(v) for k, v in outcomes.items()},
        discrepancy=dict(_field(data, "discrepancy", dict, {}) or {}),
        config=dict(cfg),
        prior=prior_of(strategy_label(cfg)),
        category=_category(data, str(cfg.get("object"))),
        commit=commit,
        versions=versions,
    )


def _category(data: dict[str, Any], name: str) -> str:
    """The run's split category: as written, else (runs from before it) from the split."""
    obj = data.get("object")
    if isinstance(obj, dict) and isinstance(obj.get("split_category"), str):
        return str(obj["split_category"])
    return split_category(name)


def _tell_objects_apart(runs: list[RunSummary]) -> None:
    """Name runs ``name@sha256[:8]`` where one object name stands for several meshes."""
    shas: dict[str, set[str]] = defaultdict(set)
    for r in runs:
        shas[r.object].add(str(r.config.get("object_sha256") or ""))
    for r in runs:
        if len(shas[r.object]) > 1:
            r.object = f"{r.object}@{str(r.config.get('object_sha256') or '?')[:8]}"


def probe_label(cfg: dict[str, Any]) -> str:
    """``ideal``, ``physical``, or ``physical (floating, free)`` for non-default set-ups,
    so physical runs with different fingertips or object modes are not averaged together."""
    probe = str(cfg.get("probe"))
    if probe != "physical":
        return probe
    extra = []
    if cfg.get("fingertip", "arm") != "arm":
        extra.append(str(cfg.get("fingertip")))
    if cfg.get("object_mode", "fixed") != "fixed":
        extra.append(str(cfg.get("object_mode")))
        if cfg.get("track_object"):
            extra.append("tracked")
    return f"{probe} ({', '.join(extra)})" if extra else probe
