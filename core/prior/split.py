"""The learned prior's split of the YCB scans: trained views, holdout views, holdout models.

The thesis reports its results in three categories: views the network was
trained on, other views of the training models, and models it never saw. This
module defines them for the 78 YCB scans, from a stated seeded rule:

* **Model groups.** Variants of one object (``065-a_cups`` ... ``065-j_cups``) form
  one group (the number before the first ``-`` or ``_``), so a scaled copy of a
  held-out cup is never trained on.
* **Categories.** The YCB object set's own five: food (ids 1-18), kitchen (19-34),
  tool (35-52), shape (53-69) and task (70-77) items.
* **Holdout models.** Within each category, the groups are shuffled with
  ``numpy.random.default_rng(seed + category index)`` and taken in that order
  until at least ``holdout_fraction`` (one third) of the category's scans are held out.
* **Views.** A view is (rest pose index, yaw in degrees): the scan in its
  ``pose``-th most probable stable pose (0: the pose runs use), turned by ``yaw``
  about the vertical, seen by the fixed survey and aimed cameras
  (:func:`core.view.survey_camera`). Each model has ``POSES x YAWS`` views.
  **Holdout views** of the training models: the run view (0, 0) for a seeded half
  of them (``default_rng(seed + 100)``), and ``HOLDOUT_VIEWS_PER_MODEL`` other
  views per model drawn with ``default_rng(seed + 200 + model index)``.

:func:`category_of` names the category of a run's view: ``trained-view``,
``holdout-view``, ``holdout-model`` or ``not-in-split`` (bundled objects, mesh
files). The split is written to ``assets/prior_split.json`` by
``tactile-glances prior split`` and read back by :func:`load_split`.
"""

from __future__ import annotations

import json
import math
import re
from dataclasses import dataclass
from importlib.resources import files
from pathlib import Path

import numpy as np

from core.errors import ConfigError

SPLIT_VERSION = 1
#: The YCB object set's categories, by the first id of each range (inclusive).
YCB_CATEGORIES: tuple[tuple[str, int, int], ...] = (
    ("food", 1, 18),
    ("kitchen", 19, 34),
    ("tool", 35, 52),
    ("shape", 53, 69),
    ("task", 70, 77),
)
POSES = 3
YAWS: tuple[int, ...] = tuple(range(0, 360, 45))
HOLDOUT_VIEWS_PER_MODEL = 4
RUN_VIEW: tuple[int, int] = (0, 0)
CATEGORIES = ("trained-view", "holdout-view", "holdout-model", "not-in-split")
SPLIT_FILE = "prior_split.json"
#: The rule in one paragraph (written into the split file).
RULE = (
    "Variants of one YCB object (the number before the first - or _) form a group. "
    "Within each YCB category (food 1-18, kitchen 19-34, tool 35-52, shape 53-69, "
    "task 70-77) the groups are shuffled with numpy default_rng(seed + category index) "
    "and held out in that order until at least holdout_fraction of the category's "
    "scans are. Views are (stable pose index, yaw deg); of the training models, a "
    "default_rng(seed + 100) half has the run view (0, 0) held out, and each has 4 "
    "more views held out, drawn with default_rng(seed + 200 + model index)."
)
YCB_PREFIX = "ycb:"

View = tuple[int, int]


def model_group(name: str) -> str:
    """The group of a YCB scan name: its leading id (``"065-c_cups"`` -> ``"065"``)."""
    m = re.match(r"(\d+)", name)
    if m is None:
        raise ConfigError(f"{name!r} is not a YCB scan name (expected a leading id, e.g. 025_mug)")
    return m.group(1)


def ycb_category(name: str) -> str:
    """The YCB object-set category of a scan name (food, kitchen, tool, shape, task)."""
    number = int(model_group(name))
    for category, lo, hi in YCB_CATEGORIES:
        if lo <= number <= hi:
            return category
    raise ConfigError(f"{name!r}: id {number} is in no YCB category")


@dataclass(frozen=True)
class PriorSplit:
    """Which scans and views the learned prior was trained on.

    Attributes:
        seed: The rule's seed.
        holdout_fraction: Least fraction of each category's scans held out.
        training_models: Scan names (no ``ycb:`` prefix) whose trained views are in the data.
        holdout_models: Scan names never in the data.
        holdout_views: Per training model, the views kept out of the data.
    """

    seed: int
    holdout_fraction: float
    training_models: tuple[str, ...]
    holdout_models: tuple[str, ...]
    holdout_views: dict[str, tuple[View, ...]]

    def trained_views(self, name: str) -> list[View]:
        """The views of training model ``name`` that are in the data."""
        held = set(self.holdout_views.get(name, ()))
        return [(p, y) for p in range(POSES) for y in YAWS if (p, y) not in held]

    def category(self, name: str, view: View = RUN_VIEW) -> str:
        """The category of ``view`` of the object ``name`` (``ycb:`` prefix optional)."""
        bare = name[len(YCB_PREFIX) :] if name.startswith(YCB_PREFIX) else name
        if bare in self.holdout_models:
            return "holdout-model"
        if bare in self.training_models:
            held = tuple(view) in set(self.holdout_views.get(bare, ()))
            return "holdout-view" if held else "trained-view"
        return "not-in-split"

    def to_dict(self) -> dict:
        return {
            "version": SPLIT_VERSION,
            "rule": RULE,
            "seed": self.seed,
            "holdout_fraction": self.holdout_fraction,
            "poses": POSES,
            "yaws": list(YAWS),
            "training_models": list(self.training_models),
            "holdout_models": list(self.holdout_models),
            "holdout_views": {k: [list(v) for v in vs] for k, vs in self.holdout_views.items()},
        }

    @classmethod
    def from_dict(cls, d: dict, label: str = SPLIT_FILE) -> PriorSplit:
        try:
            if int(d["version"]) != SPLIT_VERSION:
                raise ConfigError(
                    f"{label}: split version {d['version']}, expected {SPLIT_VERSION}"
                )
            return cls(
                int(d["seed"]),
                float(d["holdout_fraction"]),
                tuple(str(n) for n in d["training_models"]),
                tuple(str(n) for n in d["holdout_models"]),
                {
                    str(k): tuple((int(p), int(y)) for p, y in vs)
                    for k, vs in d["holdout_views"].items()
                },
            )
        except (KeyError, TypeError, ValueError) as exc:
            if isinstance(exc, ConfigError):
                raise
            raise ConfigError(f"{label}: not a prior split file ({exc})") from None


def make_split(names: list[str], seed: int = 0, holdout_fraction: float = 1 / 3) -> PriorSplit:
    """The split of the scans ``names`` by the module's rule (deterministic in ``seed``)."""
    if not 0.0 < holdout_fraction < 1.0:
        raise ConfigError(f"holdout fraction must be in (0, 1), got {holdout_fraction}")
    names = sorted(set(names))
    holdout: list[str] = []
    for index, (category, _, _) in enumerate(YCB_CATEGORIES):
        members = [n for n in names if ycb_category(n) == category]
        groups = sorted({model_group(n) for n in members})
        order = np.random.default_rng(seed + index).permutation(len(groups))
        need = math.ceil(holdout_fraction * len(members))
        taken: list[str] = []
        for g in order:
            if len(taken) >= need:
                break
            taken += [n for n in members if model_group(n) == groups[int(g)]]
        holdout += taken
    training = [n for n in names if n not in set(holdout)]
    half = np.random.default_rng(seed + 100).permutation(len(training))[: len(training) // 2]
    run_view_held = {training[int(i)] for i in half}
    others = [(p, y) for p in range(POSES) for y in YAWS if (p, y) != RUN_VIEW]
    views: dict[str, tuple[View, ...]] = {}
    for i, name in enumerate(training):
        pick = np.random.default_rng(seed + 200 + i).choice(
            len(others), size=HOLDOUT_VIEWS_PER_MODEL, replace=False
        )
        held = [others[int(k)] for k in sorted(pick)]
        views[name] = tuple(([RUN_VIEW] if name in run_view_held else []) + held)
    return PriorSplit(seed, holdout_fraction, tuple(training), tuple(sorted(holdout)), views)


def split_path() -> Path:
    """Where the shipped split lives (``assets/prior_split.json``)."""
    return Path(str(files("assets").joinpath(SPLIT_FILE)))


def check_split_target(path: Path, split: PriorSplit) -> None:
    """A one-line :class:`ConfigError` unless ``path`` is free, or already holds ``split``
    itself (writing it again changes nothing): a file of another kind, or another split,
    which the learned prior's provenance may name, is never overwritten."""
    if path.is_dir():
        raise ConfigError(f"--out {path}: is a folder, expected a split file (.json)")
    if not path.exists():
        return
    try:
        held = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, ValueError):
        held = None
    if held == json.loads(json.dumps(split.to_dict())):
        return
    what = (
        f"another split (seed {held.get('seed')!r})"
        if isinstance(held, dict) and "training_models" in held
        else "a file that is not a split"
    )
    raise ConfigError(
        f"--out {path}: holds {what}; not overwriting it: remove it or choose another"
    )


def load_split(path: str | Path | None = None) -> PriorSplit:
    """The split file (default: the shipped one).

    Raises:
        ConfigError: the file is missing or is not a split file (the message names it).
    """
    p = split_path() if path is None else Path(path)
    try:
        d = json.loads(p.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise ConfigError(
            f"{p}: no prior split file (make one with `tactile-glances prior split`)"
        ) from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ConfigError(f"{p}: unreadable prior split file ({exc})") from None
    return PriorSplit.from_dict(d, str(p))


def category_of(name: str, view: View = RUN_VIEW, split: PriorSplit | None = None) -> str:
    """``trained-view``, ``holdout-view``, ``holdout-model`` or ``not-in-split`` for a run's object."""
    return (split or load_split()).category(name, view)


def split_category(name: str) -> str:
    """:func:`category_of` the run view of ``name``; ``not-in-split`` when no split file is
    shipped or it cannot be read (a run never fails for want of it)."""
    try:
        return category_of(name)
    except ConfigError:
        return "not-in-split"
