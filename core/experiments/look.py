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


def run_groups(runs: Sequence[RunSummary]) -> dict[str, list[RunSummary]]:
    """The runs by group (weights, step size, update, strategy, probe), named
    ``"strategy, probe, weights, step S, update"``, in the order they first appear. Runs with
    another number of touches than most are their own group (``"strategy (K touches)"``), as
    in the report's tables: a 10-touch run's gain is not compared with a 20-touch run's."""
    counts = Counter(len(r.jaccard) - 1 for r in runs)
    usual = counts.most_common(1)[0][0] if counts else 0
    groups: dict[tuple[str, float, str, str, str], list[RunSummary]] = defaultdict(list)
    for r in runs:
        t = len(r.jaccard) - 1
        strategy = r.strategy if t == usual else f"{r.strategy} ({t} touches)"
        groups[(r.weights, r.step_size, r.update, strategy, r.probe)].append(r)
    return {
        f"{strategy}, {probe}, {weights}, step {step:g}, {update}": members
        for (weights, step, update, strategy, probe), members in groups.items()
    }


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


__all__ = ["DROP", "LOWEST", "Look", "largest_drop", "named_runs", "run_groups", "runs_to_look_at"]
