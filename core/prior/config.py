"""``docs/prior.toml``: the learned prior's data, network and training settings."""

from __future__ import annotations

import os
import tomllib
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

from core.errors import ConfigError
from core.prior.data import DataSpec
from core.prior.settings import NetConfig, SamplingConfig, TrainConfig
from core.prior.split import PriorSplit
from core.versions import git_commit as source_commit


@dataclass(frozen=True)
class PriorConfig:
    out: str
    data: DataSpec
    net: NetConfig
    train: TrainConfig
    path: str
    sampling: SamplingConfig = SamplingConfig()


#: what a prior config holds at its top level
TOP_LEVEL_KEYS = ("out", "data", "net", "train", "sampling")


def _table(d: dict, key: str, cls: type, label: str) -> Any:
    table = d.get(key, {})
    if not isinstance(table, dict):
        raise ConfigError(f"{label}: [{key}] must be a table")
    known = {f.name for f in fields(cls)}
    bad = sorted(set(table) - known)
    if bad:
        raise ConfigError(
            f"{label}: unknown key {bad[0]!r} in [{key}]; expected some of {sorted(known)}"
        )
    try:
        return cls(**table)
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"{label}: [{key}]: {exc}") from None


def load_config(path: str | Path, default: bool = False) -> PriorConfig:
    """Read and check ``path``; a missing file or unknown key is a one-line ConfigError.

    ``default`` says ``path`` was not given but is the command's default, so a missing
    file's message says it was looked for in the current folder.
    """
    label = str(path)
    try:
        d = tomllib.loads(Path(path).read_text(encoding="utf-8"))
    except FileNotFoundError:
        if default:
            raise ConfigError(
                f"{label}: no such config file in the current folder {Path.cwd()} (the default); "
                "run from the repository root or pass --config TOML"
            ) from None
        raise ConfigError(f"{label}: no such config file") from None
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
        raise ConfigError(f"{label}: not a readable TOML file ({exc})") from None
    unknown = sorted(set(d) - set(TOP_LEVEL_KEYS))
    if unknown:  # a sweep's config, say: never trained on its defaults instead
        raise ConfigError(
            f"{label}: unknown key {unknown[0]!r}; a prior config has {', '.join(TOP_LEVEL_KEYS)}"
        )
    train = _table(d, "train", TrainConfig, label)
    net = _table(d, "net", NetConfig, label)
    data = _table(d, "data", DataSpec, label)
    if net.resolution != data.resolution:
        raise ConfigError(
            f"{label}: [net] resolution {net.resolution} != [data] resolution {data.resolution}"
        )
    sampling = _table(d, "sampling", SamplingConfig, label)
    out = os.path.expanduser(str(d.get("out", "results/prior")))  # no shell expands a TOML's ~
    return PriorConfig(out, data, net, train, label, sampling)


def git_commit() -> str:
    """This checkout's commit (``+dirty`` when tracked files differ), else ``"unknown"``
    (no git, or installed where git would name another repository's commit)."""
    return source_commit() or "unknown"


def provenance(cfg: PriorConfig, digest: str, split: PriorSplit) -> dict:
    """What a checkpoint records about how it was made."""
    return {
        "config": cfg.path,
        "data_hash": digest,
        "data": cfg.data.__dict__,
        "split_seed": split.seed,
        "holdout_models": list(split.holdout_models),
        "commit": git_commit(),
    }
