"""What a sweep runs: the grid of run configs, and the command line's lists of objects.

:class:`SweepSpec` is the grid (objects x priors x strategies x scores x step sizes x
weight modes x updates x probes x seeds) plus the options every run shares;
:func:`parse_list`, :func:`expand_objects` and :func:`expand_meshes` turn the
command line's lists into it; :func:`prebuild_keys` picks one config per
distinct set of inputs so a sweep builds each object's inputs once.
"""

from __future__ import annotations

import dataclasses
import itertools
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from core.errors import ConfigError
from core.experiments.config import DEFAULTS, RunConfig
from core.objects import MESH_SUFFIXES, YCB_PREFIX, list_objects, ycb_names
from core.strategies import DEFAULT_SCORE, DEFAULT_STRATEGY, takes_option


@dataclass
class SweepSpec:
    """The grid and the options every run shares (see :class:`core.experiment.RunConfig`)."""

    objects: list[str]
    strategies: list[str] = field(default_factory=lambda: [DEFAULT_STRATEGY])
    scores: list[str] = field(default_factory=lambda: [DEFAULT_SCORE])
    step_sizes: list[float] = field(default_factory=lambda: [1.0])
    weights: list[str] = field(default_factory=lambda: [DEFAULTS["weights"]])
    updates: list[str] = field(default_factory=lambda: [DEFAULTS["update"]])
    probes: list[str] = field(default_factory=lambda: ["ideal"])
    seeds: list[int] = field(default_factory=lambda: [0])
    meshes: list[str] = field(default_factory=list)
    priors: list[str] = field(default_factory=lambda: [DEFAULTS["prior"]])
    base: dict[str, Any] = field(default_factory=dict)

    def configs(self) -> list[RunConfig]:
        """Every grid point, in a fixed order (objects, then meshes, outermost)."""
        if not self.objects and not self.meshes:
            raise ConfigError("a sweep needs at least one --objects NAME or --meshes PATH")
        for flag, values in (
            ("--strategies", self.strategies),
            ("--scores", self.scores),
            ("--step-sizes", self.step_sizes),
            ("--weights", self.weights),
            ("--update", self.updates),
            ("--probes", self.probes),
            ("--seeds", self.seeds),
            ("--priors", self.priors),
        ):
            if not values:
                raise ConfigError(f"{flag}: an empty list, expected at least one value")
            if len(set(map(str, values))) != len(values):
                raise ConfigError(f"{flag}: {values} names a value twice, expected each once")
        for flag, values in (("--objects", self.objects), ("--meshes", self.meshes)):
            if len(set(values)) != len(values):
                twice = sorted({v for v in values if values.count(v) > 1})
                raise ConfigError(f"{flag}: {', '.join(twice)} given twice, expected each once")
        sources = [("object", o) for o in self.objects] + [("mesh", m) for m in self.meshes]
        out = []
        for (kind, src), prior, strat, score, step, wmode, update, probe, seed in itertools.product(
            sources,
            self.priors,
            self.strategies,
            self.scores,
            self.step_sizes,
            self.weights,
            self.updates,
            self.probes,
            self.seeds,
        ):
            if score != self.scores[0] and not takes_option(strat, "score"):
                continue  # a strategy without a scoring rule runs once, under the first
            c = RunConfig.from_dict(self.base).replace(
                prior=prior,
                strategy=strat,
                score=score,
                step_size=float(step),
                weights=wmode,
                update=update,
                probe=probe,
                seed=int(seed),
            )
            c = c.replace(object=src, mesh=None) if kind == "object" else c.replace(mesh=src)
            out.append(c.validate())
        return out

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> SweepSpec:
        return cls(**d)


def _inputs_key(c: RunConfig) -> tuple[Any, ...]:
    """What a run's inputs (object, prior, grid, N, hypothesis seed, file) depend on."""
    return (c.object, c.mesh, c.hypotheses, c.prior, c.resolution, c.n, c.effective_hypotheses_seed)


def prebuild_keys(configs: Sequence[RunConfig]) -> list[RunConfig]:
    """One config per distinct set of inputs (object, resolution, N, hypothesis seed, file)
    and probe set-up, so that no two workers build the same object's inputs at once."""
    seen: dict[tuple[Any, ...], RunConfig] = {}
    for c in configs:
        phys = c.physical.coacd if c.probe == "physical" else None
        seen.setdefault((*_inputs_key(c), phys), c)
    return list(seen.values())


def bound_modes(build: RunConfig, configs: Sequence[RunConfig]) -> tuple[str, ...]:
    """The weight modes whose upper bounds ``build``'s inputs need: those of the runs in
    ``configs`` on the same inputs with bounds on, each once, in first-seen order."""
    key = _inputs_key(build)
    modes: dict[str, None] = {}
    for c in configs:
        if c.bounds and _inputs_key(c) == key:
            modes.setdefault(str(c.weights), None)
    return tuple(modes)


def parse_list(values: Sequence[str] | None, kind: type = str) -> list[Any]:
    """Flatten ``--opt a b --opt c,d`` style lists into ``[a, b, c, d]`` of ``kind``."""
    out: list[Any] = []
    for v in values or []:
        for part in str(v).split(","):
            part = part.strip()
            if part:
                try:
                    out.append(kind(part))
                except ValueError as exc:
                    raise ConfigError(
                        f"{part!r} is not a valid {kind.__name__} in a sweep list"
                    ) from exc
    return out


def expand_objects(names: Sequence[str]) -> list[str]:
    """Object names; ``all`` stands for every bundled object, ``ycb:all`` for every YCB scan."""
    out: list[str] = []
    for name in names:
        if name == "all":
            out += list_objects()
        elif name == f"{YCB_PREFIX}all":
            out += [f"{YCB_PREFIX}{n}" for n in ycb_names()]
        else:
            out.append(name)
    return out


def expand_meshes(paths: Sequence[str]) -> list[str]:
    """Mesh files; a folder stands for every mesh file in it (sorted)."""
    meshes: list[str] = []
    for m in paths:
        path = Path(m)
        if path.is_dir():
            found = sorted(str(f) for f in path.iterdir() if f.suffix.lower() in MESH_SUFFIXES)
            if not found:
                raise ConfigError(f"--meshes {path}: folder holds no mesh files")
            meshes += found
        else:
            meshes.append(m)
    return meshes
