"""The report's runs to look at: where an average can hide a loop that went wrong.

A group's mean curve can rise while some of its runs end below where they started, or fall
by a tenth in one touch. For every group of the report (weights, step size, update,
strategy, probe) :func:`runs_to_look_at` names the runs with the lowest gain ``J_K - J_0``
and the run with the largest drop between two touches, with the command that runs each again
with its pictures (``tactile-glances run --like FOLDER``, :mod:`core.experiments.like`).
"""

from __future__ import annotations

from collections import Counter, defaultdict
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from core.experiments.summaries import RunSummary

#: runs of lowest gain named per group
LOWEST = 2
#: a drop between two touches is named when it exceeds this (Jaccard)
DROP = 0.05


def largest_drop(jaccard: Sequence[float]) -> tuple[float, int]:
    """``(J_{t-1} - J_t, t)`` of the largest fall between consecutive touches (``(0, 0)``
    when the curve never falls)."""
    j = np.asarray(jaccard, dtype=float)
    if j.size < 2:
        return 0.0, 0
    fall = j[:-1] - j[1:]
    t = int(np.argmax(fall))
    return (float(fall[t]), t + 1) if fall[t] > 0 else (0.0, 0)


@dataclass(frozen=True)
class Look:
    """One run the report names: its group, why, and its largest fall ``(drop, touch)``."""

    group: str
    run: RunSummary
    why: str
    drop: float
    touch: int


#: a group of runs: (probe, weights, step size, strategy label, update)
GroupKey = tuple[str, str, float, str, str]


def keyed_groups(runs: Sequence[RunSummary]) -> dict[GroupKey, list[RunSummary]]:
    """The runs by :data:`GroupKey`, in the order the groups first appear. Runs with another
    number of touches than most are their own group (strategy label ``"strategy (K
    touches)"``): a 10-touch run's gain is not compared with a 20-touch run's."""
    counts = Counter(len(r.jaccard) - 1 for r in runs)
    usual = counts.most_common(1)[0][0] if counts else 0
    groups: dict[GroupKey, list[RunSummary]] = defaultdict(list)
    for r in runs:
        t = len(r.jaccard) - 1
        strategy = r.strategy if t == usual else f"{r.strategy} ({t} touches)"
        groups[(r.probe, r.weights, r.step_size, strategy, r.update)].append(r)
    return dict(groups)


def group_name(key: GroupKey) -> str:
    """A group's name, ``"strategy, probe, weights, step S, update"``."""
    probe, weights, step, strategy, update = key
    return f"{strategy}, {probe}, {weights}, step {step:g}, {update}"


def run_groups(runs: Sequence[RunSummary]) -> dict[str, list[RunSummary]]:
    """:func:`keyed_groups` by :func:`group_name`, as the report's tables group them."""
    return {group_name(key): members for key, members in keyed_groups(runs).items()}


def named_runs(runs: Sequence[RunSummary], *, lowest: int = LOWEST) -> list[Look]:
    """Per group (:func:`run_groups`), the ``lowest`` runs of lowest gain, then the run with
    the largest drop between two touches (if above :data:`DROP` and not already named); ties
    broken by folder, so the same runs name the same looks."""
    looks: list[Look] = []
    for name, members in run_groups(runs).items():
        drops = [largest_drop(r.jaccard) for r in members]
        by_gain = sorted(
            range(len(members)), key=lambda i: (members[i].gain, str(members[i].folder))
        )
        named = [(i, "lowest gain") for i in by_gain[: max(int(lowest), 0)]]
        fallen = max(range(len(members)), key=lambda i: (drops[i][0], str(members[i].folder)))
        if drops[fallen][0] > DROP and all(fallen != i for i, _ in named):
            named.append((fallen, "largest fall"))
        looks += [Look(name, members[i], why, *drops[i]) for i, why in named]
    return looks


def runs_to_look_at(
    runs: Sequence[RunSummary], *, lowest: int = LOWEST, looks: Sequence[Look] | None = None
) -> list[str]:
    """Markdown lines: :func:`named_runs`, each with its curve's ends and the command that
    draws it; ``[]`` without runs. ``looks``: :func:`named_runs` of ``runs`` when already made."""
    looks = named_runs(runs, lowest=lowest) if looks is None else list(looks)
    if not looks:
        return []
    lines = [
        "## Runs to look at",
        "",
        "Per group, the runs of lowest gain J_K - J_0 and the one with the largest fall between "
        f"two touches (when above {DROP:g}): a mean that rises can hide them. "
        "`tactile-glances run --like FOLDER --out DIR` runs one again as it ran (the same "
        "options and seed, so the same touches) and draws its pictures; `tactile-glances "
        "report DIR --looks LOOKS` does that for every run named here.",
        "",
        "| group | run | object | seed | J_0 -> J_K | gain | largest fall (touch) | why |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for look in looks:
        r = look.run
        lines.append(
            f"| {look.group} | `{r.folder}` | {r.object} | {r.seed} | {r.jaccard[0]:.3f} -> "
            f"{r.jaccard[-1]:.3f} | {r.gain:+.3f} | "
            f"{f'{look.drop:.3f} ({look.touch})' if look.touch else '-'} | {look.why} |"
        )
    first = looks[0].run.folder
    lines += [
        "",
        f"For the first: `tactile-glances run --like {first} --out looks/{first.name}`, then "
        f"`looks/{first.name}/shape_touches.png` (the projected shape after every touch) "
        "and `shape_final.png`.",
        "",
    ]
    return lines


__all__ = [
    "DROP",
    "LOWEST",
    "GroupKey",
    "Look",
    "group_name",
    "keyed_groups",
    "largest_drop",
    "named_runs",
    "run_groups",
    "runs_to_look_at",
]
