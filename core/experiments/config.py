"""The options of one run: the one place their names, defaults, ranges and help live.

:class:`RunConfig` holds the run's own options and the nested section
:class:`PhysicalOptions` (the MuJoCo fingertip, with its :class:`CoacdOptions` and
:class:`SensingOptions`; all in :mod:`core.experiments.options`).
Each field carries its command-line flag and help in its metadata; the
``run``, ``compare`` and ``sweep`` parsers are built from them
(:func:`add_run_options`), so a default is written once. Lengths are metres,
angles radians, forces newtons, times seconds.

Results files and run keys use the *flat* view (:meth:`RunConfig.to_dict`): one key per
option, named as the results contract always has (``object_mode``, ``coacd_max_hulls``)."""

from __future__ import annotations

import argparse
import dataclasses
import numbers
import os
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from enum import StrEnum
from pathlib import Path
from typing import Any

from core.choices import (
    ObservationKind,
    PriorKind,
    ProbeKind,
    TableKnowledge,
    UpdateMethod,
    WeightMode,
    values,
)
from core.errors import ConfigError
from core.experiments.options import (
    Bounds,
    CoacdOptions,
    PhysicalOptions,
    SensingOptions,
    check_value,
    option,
)
from core.sensing_model import SensingModel
from core.strategies import DEFAULT_SCORE, DEFAULT_STRATEGY, SCORES, STRATEGIES, takes_option
from core.warp import check_warp

__all__ = [
    "DEFAULTS",
    "FLAT_KEYS",
    "CoacdOptions",
    "PhysicalOptions",
    "RunConfig",
    "SensingOptions",
    "add_run_options",
    "config_from_args",
    "options_note",
    "shared_options",
]


#: prefix of a section's fields in the flat view ("" = the run's own options)
_PREFIX = {"": "", "physical": "", "coacd": "coacd_", "sensing": ""}

#: order of the flat keys in results files (the order they have always had); keys
#: not listed follow in declaration order
_FILE_ORDER = (
    "object", "mesh", "hypotheses", "probe", "strategy", "score", "touches", "step_size", "weights",
    "object_mode", "fingertip", "tip_radius", "track_object", "n", "resolution", "seed",
    "hypotheses_seed", "max_retries", "force_threshold", "coacd_threshold", "coacd_max_hulls",
    "coacd_timeout", "base_distance", "base_yaw", "snapshots", "plots",
)  # fmt: skip


@dataclass(frozen=True)
class RunConfig:
    """Every option of one run.

    ``hypotheses_seed`` seeds the hypothesis generator (default: ``seed``);
    ``seed`` also seeds the exploration (``random`` strategy draws).
    ``snapshots`` and ``plots`` change which files are written, not numbers.
    Build from flat keys with :meth:`from_dict` / :meth:`replace`
    (``RunConfig.from_dict({"object": "mug", "fingertip": "floating"})``).
    """

    object: str | None = option(
        None,
        "a bundled object, or a YCB scan as ycb:NAME (see `tactile-glances objects "
        "[--dataset ycb]`)",
        metavar="NAME",
        cli=False,
    )
    mesh: str | None = option(
        None, "any mesh file (obj, stl, ply, glb, off), metres", metavar="PATH", cli=False
    )
    hypotheses: str | None = option(
        None,
        "hypotheses file (default: generate N hypotheses from a depth view, cached)",
        metavar="FILE.npz",
        sweepable=True,  # not a shared sweep option
    )
    prior: PriorKind = option(
        PriorKind.GENERATOR,
        "where generated hypotheses come from: the hand-made generator, or the learned "
        "MC-dropout network (learned extra; completes R = 40, resampled to other R)",
        choices=PriorKind,
        sweepable=True,
    )
    probe: ProbeKind = option(
        ProbeKind.IDEAL, "ideal voxel ray cast, or physical MuJoCo fingertip",
        choices=ProbeKind, sweepable=True,
    )  # fmt: skip
    strategy: str = option(
        DEFAULT_STRATEGY,
        "target strategy (variance: the strongest in our measurements; "
        "the thesis's example used entropy)",
        choices=STRATEGIES,
        sweepable=True,
    )
    score: str = option(
        DEFAULT_SCORE,
        "how variance / entropy / the look-ahead strategies score a candidate: by what its "
        "touch line is expected to observe (line), or the thesis's rule at the target voxel "
        "(target)",
        choices=SCORES,
        sweepable=True,
    )
    touches: int = option(10, "touches per run", metavar="K", bounds=Bounds(0, 1_000, "touches"))
    bins: int = option(
        3,
        "entropy strategy: number of equal bins (the thesis's 3)",
        metavar="B",
        bounds=Bounds(2, 16, "bins"),
    )
    exhausted: str = option(
        "fallback",
        "when no candidate has anything to teach by the strategy's criterion: fall back to "
        "random lines for that touch, or stop the run",
        choices=("fallback", "stop"),
    )
    step_size: float = option(
        1.0, "weight step size delta in (0, 1]", metavar="D", sweepable=True,
        bounds=Bounds(0.0, 1.0, lo_open=True),
    )  # fmt: skip
    weights: WeightMode = option(
        WeightMode.NORMALIZED, "weight mode", choices=WeightMode, sweepable=True
    )
    update: UpdateMethod = option(
        UpdateMethod.TEMPERED,
        "weight update: tempered (least-change from weights tempered by the touch's new "
        "evidence), least-change (move only as far as the evidence requires) or thesis "
        "(annealed soft-Jaccard SQP)", choices=UpdateMethod, sweepable=True,
    )  # fmt: skip
    evidence_step: float = option(
        1.0,
        "--update tempered: the least change is taken from w_i exp(-BETA x hypothesis i's "
        "error rate on the touch's newly observed voxels); 0 is --update least-change",
        metavar="BETA", bounds=Bounds(0.0, 50.0),
    )  # fmt: skip
    warp: float = option(
        2.0,
        "after each contact, move every hypothesis's surface near it toward the contact by a "
        "smooth local shift along the approach, sigma VOXELS wide (0: off, the thesis's fixed "
        "hypotheses)", metavar="VOXELS", bounds=Bounds(0.0, 20.0, "voxels"),
    )  # fmt: skip
    warp_cap: float = option(
        1.0, "--warp: the largest shift (voxels), below --warp x sqrt(e) (no fold)",
        metavar="VOXELS", bounds=Bounds(0.0, 50.0, "voxels", lo_open=True),
    )  # fmt: skip
    n: int = option(100, "number of generated hypotheses", bounds=Bounds(1, 10_000, "hypotheses"))
    resolution: int = option(
        40, "grid resolution R", metavar="R", bounds=Bounds(8, 160, "voxels per axis")
    )
    seed: int = option(
        0, "seed of hypotheses and exploration", sweepable=True, bounds=Bounds(0, 2**32 - 1)
    )
    hypotheses_seed: int | None = option(
        None, "seed of the hypothesis generator (default: --seed)", metavar="S",
        bounds=Bounds(0, 2**32 - 1),
    )  # fmt: skip
    max_retries: int = option(
        3, "next-best targets tried after an unreachable one", bounds=Bounds(0, 100, "retries")
    )
    table: TableKnowledge = option(
        TableKnowledge.UNKNOWN,
        "the table under the object: unknown (lines may come from under it, the thesis's grid) "
        "or known (no hypothesis fills the voxels under its top, no line comes up through it)",
        choices=TableKnowledge,
    )
    observation: ObservationKind = option(
        ObservationKind.POINT,
        "what a contact observes: the contact voxel (point), or also a disc of the tangent "
        "plane as occupied and a one-voxel slab in front of it as empty (patch)",
        choices=ObservationKind,
    )
    patch_radius: float | None = option(
        None,
        "--observation patch: disc radius in metres (default: the fingertip radius)",
        metavar="M",
        bounds=Bounds(0.0, 0.1, "m", lo_open=True, hi_open=True),
    )
    bounds: bool = option(
        True, "skip the upper bounds (best single hypothesis, oracle weights): the run's "
        "numbers are the same, summary.json's upper_bounds is empty", flag="--no-bounds",
    )  # fmt: skip
    snapshots: bool = option(
        False, "physical probe: save an offscreen picture at each contact", cli=False
    )
    plots: bool = option(True, "skip PNG plots and shape pictures", flag="--no-plots")
    video: bool = option(
        False, "physical probe: write touches.gif (one frame per touch attempt)", cli=False
    )
    physical: PhysicalOptions = field(default_factory=PhysicalOptions)

    # -------------------------------------------------------------- flat view
    def to_dict(self) -> dict[str, Any]:
        """The flat view (results files, run keys): one key per option, plain values."""
        flat = {
            key: value.value if isinstance(value, StrEnum) else value
            for _, value, key, _ in _walk(self)
        }
        rank = {k: i for i, k in enumerate(_FILE_ORDER)}
        return dict(sorted(flat.items(), key=lambda kv: rank.get(kv[0], len(rank))))

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> RunConfig:
        """A config from flat keys (unknown keys, e.g. resolved extras, are ignored)."""
        return cls().replace(**{k: v for k, v in d.items() if k in FLAT_KEYS})

    def replace(self, **changes: Any) -> RunConfig:
        """A copy with options changed, by flat key (``replace(fingertip="floating")``)."""
        unknown = sorted(set(changes) - set(FLAT_KEYS))
        if unknown:
            raise ConfigError(f"unknown run option(s) {', '.join(unknown)}")
        by_section: dict[str, dict[str, Any]] = {"": {}, "physical": {}, "coacd": {}, "sensing": {}}
        for key, value in changes.items():
            section, name = FLAT_KEYS[key]
            by_section[section][name] = value
        coacd = dataclasses.replace(self.physical.coacd, **by_section["coacd"])
        sensing = dataclasses.replace(self.physical.sensing, **by_section["sensing"])
        physical = dataclasses.replace(
            self.physical, **by_section["physical"], coacd=coacd, sensing=sensing
        )
        return dataclasses.replace(self, **by_section[""], physical=physical)

    # -------------------------------------------------------------- checks
    def validate(self) -> RunConfig:
        """Raise :class:`ConfigError` naming the first bad option; return self."""
        if (self.object is None) == (self.mesh is None):
            raise ConfigError("give exactly one of --object NAME or --mesh PATH")
        for f, value, key, _ in _walk(self):
            choices = f.metadata.get("choices")
            if choices is not None:
                allowed = choices if isinstance(choices, tuple) else values(choices)
                if value not in allowed:
                    raise ConfigError(
                        f"--{_flag(f, key)[2:]}: unknown value {value!r}; "
                        f"choose from {', '.join(allowed)}"
                    )
        for f, value, key, _ in _walk(self):
            check_value(f, value, _flag(f, key))
        per = self.bytes_per_hypothesis_voxel()
        need = int(self.n) * int(self.resolution) ** 3 * per
        if need > memory_bytes():
            fits = max(1, memory_bytes() // (int(self.resolution) ** 3 * per))
            raise ConfigError(
                f"--n {self.n} at --resolution {self.resolution}"
                f"{f' with --bins {self.bins}' if self.bins > 3 else ''}: the hypotheses and "
                f"their tables would need about {_gibibytes(need)}, this machine has "
                f"{_gibibytes(memory_bytes())}; at most --n {fits} fits"
            )
        check_warp(self.warp, self.warp_cap)
        if self.physical.coacd.max_hulls == 0:
            raise ConfigError("--coacd-max-hulls: got 0, expected -1 (no limit) or at least 1")
        if self.evidence_step != 1.0 and self.update != UpdateMethod.TEMPERED:
            raise ConfigError(f"--evidence-step {self.evidence_step:g} needs --update tempered")
        p = self.physical
        # the sensing options are checked where the simulator checks them: one set of rules
        SensingModel(**p.sensing.model_kwargs()).check(p.fingertip)
        return self

    def bytes_per_hypothesis_voxel(self) -> int:
        """Bytes a run holds per hypothesis and voxel at most: the hypotheses and their working
        copies (:data:`HYPOTHESIS_BYTES`) and the entropy tables, float32 per bin but one
        (the 3-bin ones every run keeps for the global entropy, ``--bins`` ones for entropy)."""
        bins = max(int(self.bins), 3) if takes_option(self.strategy, "bins") else 3
        return HYPOTHESIS_BYTES + 4 * (bins - 1) + (4 * 2 if bins != 3 else 0)

    @property
    def effective_patch_radius(self) -> float:
        """The patch disc radius in metres: ``patch_radius``, else the fingertip radius."""
        return float(self.physical.tip_radius if self.patch_radius is None else self.patch_radius)

    @property
    def effective_hypotheses_seed(self) -> int:
        """The hypothesis generator's seed: ``hypotheses_seed``, else ``seed``."""
        return int(self.seed if self.hypotheses_seed is None else self.hypotheses_seed)

    @property
    def object_name(self) -> str:
        """The bundled object's name, or the mesh file's stem."""
        return self.object or Path(str(self.mesh)).stem

    @property
    def label(self) -> str:
        """Short human-readable name of the run."""
        # the thesis's target rule was the only one before --score: its folders keep their names
        score = (
            f"_{self.score}"
            if self.score != "target" and takes_option(self.strategy, "score")
            else ""
        )
        prior = f"_{self.prior}" if self.prior != "generator" else ""  # generator runs keep theirs
        return (
            f"{self.object_name}{prior}_{self.strategy}{score}_d{self.step_size:g}_{self.weights}"
            f"_{self.update}_{self.probe}_s{self.seed}"
        )


#: bytes a run holds per hypothesis voxel besides its entropy tables (``validate``'s check)
HYPOTHESIS_BYTES = 22


def _gibibytes(n: int) -> str:
    return f"{n / (1 << 30):.3g} GiB"


def memory_bytes() -> int:
    """This machine's physical memory in bytes (16 GiB where it cannot be read)."""
    try:
        return int(os.sysconf("SC_PAGE_SIZE")) * int(os.sysconf("SC_PHYS_PAGES"))
    except (ValueError, OSError, AttributeError):
        return 16 << 30


def _walk(obj: Any, section: str = "") -> Iterator[tuple[dataclasses.Field[Any], Any, str, str]]:
    """(field, value, flat key, section) of every leaf option, in declaration order.

    ``section`` is ``""`` (the run's own options), ``"physical"``, ``"coacd"`` or ``"sensing"``.
    """
    for f in dataclasses.fields(obj):
        value = getattr(obj, f.name)
        if dataclasses.is_dataclass(value):
            yield from _walk(value, f.name)
        else:
            yield f, value, _PREFIX[section] + f.name, section


#: every flat option key of :class:`RunConfig` -> (section, field name)
FLAT_KEYS: dict[str, tuple[str, str]] = {
    key: (section, f.name) for f, _, key, section in _walk(RunConfig())
}

#: defaults by flat key
DEFAULTS: dict[str, Any] = RunConfig().to_dict()


#: flat keys a sweep varies or that name a run's inputs (left out of :func:`options_note`)
_AXES = frozenset({
    "object", "mesh", "hypotheses", "probe", "strategy", "score", "step_size", "weights",
    "update", "seed", "hypotheses_seed", "snapshots", "plots", "video", "bounds", "prior",
})  # fmt: skip


#: options of the physical probe only (not the fingertip radius: it sizes ideal patches too)
PHYSICAL_ONLY = frozenset(
    key for f, _, key, section in _walk(RunConfig()) if section in ("physical", "coacd", "sensing")
) - {"tip_radius"} | {"snapshots", "video"}


def not_applicable(config: Mapping[str, Any], *, probes: Sequence[str] | None = None) -> list[str]:
    """The options set away from their defaults that this run would ignore, as flags with
    the reason: physical options on the ideal probe, ``--track-object`` with a fixed object,
    ``--cusum-drift`` with the threshold detector, ``--patch-radius`` with point
    observations, ``--n`` / ``--resolution`` / ``--hypotheses-seed`` / ``--prior`` with a
    hypotheses file.
    ``probes`` are the probes the options serve (default: the config's own)."""
    c = dict(config)
    used = set(probes or [str(c.get("probe", DEFAULTS["probe"]))])
    out = []

    def changed(key: str) -> bool:
        return key in c and c[key] != DEFAULTS[key]

    def flag(key: str) -> str:
        return "--" + key.replace("_", "-")

    if "physical" not in used:
        out += [f"{flag(k)} (physical probe only)" for k in sorted(PHYSICAL_ONLY) if changed(k)]
    else:
        if (changed("arm") or changed("arm_mjcf")) and c.get("fingertip", "arm") == "floating":
            out += [f"{flag(k)} (needs --fingertip arm)" for k in ("arm", "arm_mjcf") if changed(k)]
        if changed("track_object") and c.get("object_mode", "fixed") == "fixed":
            out.append("--track-object (needs --object-mode free)")
        if changed("cusum_drift") and c.get("detector", "threshold") != "cusum":
            out.append("--cusum-drift (needs --detector cusum)")
    if changed("patch_radius") and c.get("observation", "point") != "patch":
        out.append("--patch-radius (needs --observation patch)")
    if c.get("hypotheses"):
        out += [
            f"{flag(k)} (taken from the hypotheses file)"
            for k in ("n", "resolution", "hypotheses_seed", "prior")
            if changed(k)
        ]
    return out


def not_applicable_keys(config: Mapping[str, Any]) -> set[str]:
    """The flat keys of :func:`not_applicable`'s flags: the options this run would ignore."""
    return {f.split()[0][2:].replace("-", "_") for f in not_applicable(config)}


def options_note(configs: Sequence[Mapping[str, Any]]) -> str:
    """One line naming the options (flat keys, not the sweep's axes) that differ from the
    defaults in these runs' configs: ``"observation=patch, fingertip=floating"``, with
    ``key=a|b`` where the runs disagree; ``""`` when every run used the defaults."""
    parts = []
    ignored = [not_applicable_keys(c) for c in configs]
    for key, default in DEFAULTS.items():
        if key in _AXES:
            continue
        seen = sorted({
            note_value(c.get(key, default)) for c, skip in zip(configs, ignored, strict=True)
            if key not in skip
        } or {note_value(default)})  # fmt: skip
        if seen != [note_value(default)]:
            parts.append(f"{key}={'|'.join(seen)}")
    return ", ".join(parts)


def note_value(value: Any) -> str:
    """``value`` as :func:`options_note` names it: a number by its value (a TOML ``2`` is the
    default ``2.0``), anything else by its text."""
    if isinstance(value, numbers.Real) and not isinstance(value, bool):
        return f"{float(value):g}"
    return str(value)


def _flag(f: dataclasses.Field[Any], key: str) -> str:
    return f.metadata.get("flag") or "--" + key.replace("_", "-")


def add_run_options(
    parser: argparse.ArgumentParser, *, lists: bool = False, exclude: tuple[str, ...] = ()
) -> None:
    """Add every command-line option of a run to ``parser`` (flags, defaults, help, choices).

    With ``lists`` (``sweep``), the sweepable options are left out: the sweep
    takes them as lists under plural names. ``exclude``: flat keys left out.
    """
    for f, _, key, _ in _walk(RunConfig()):
        meta = f.metadata
        if not meta.get("cli", True) or (lists and meta.get("sweepable")) or key in exclude:
            continue
        default = DEFAULTS[key]
        shown = "none" if default is None else default
        kwargs: dict[str, Any] = {"dest": key}
        if isinstance(default, bool):  # a switch: --flag sets True, --no-flag sets False
            kwargs.update(action="store_false" if default else "store_true", help=meta["help"])
        else:
            choices = meta.get("choices")
            if choices is not None:
                kwargs["choices"] = choices if isinstance(choices, tuple) else values(choices)
            kind = _kind(f)
            if kind is not None:
                kwargs["type"] = kind
            if meta.get("metavar"):
                kwargs["metavar"] = meta["metavar"]
            text = (
                meta["help"]
                if "(default:" in meta["help"]
                else f"{meta['help']} (default: {shown})"
            )
            kwargs.update(default=default, help=text)
        parser.add_argument(_flag(f, key), **kwargs)


def _kind(f: dataclasses.Field[Any]) -> type | None:
    text = str(f.type)
    if text.startswith("float"):
        return float
    if text.startswith("int"):
        return int
    return None


def shared_options(args: argparse.Namespace) -> dict[str, Any]:
    """The options a sweep's runs share (flat keys), from a ``sweep`` namespace."""
    return {
        key: getattr(args, key)
        for f, _, key, _ in _walk(RunConfig())
        if f.metadata.get("cli", True) and not f.metadata.get("sweepable") and hasattr(args, key)
    }


def config_from_args(args: argparse.Namespace) -> RunConfig:
    """A :class:`RunConfig` from an argparse namespace (options it lacks keep defaults)."""
    return RunConfig.from_dict({k: getattr(args, k) for k in FLAT_KEYS if hasattr(args, k)})
