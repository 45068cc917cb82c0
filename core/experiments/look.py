"""The report's runs to look at: where an average can hide a loop that went wrong.

A group's mean curve can rise while some of its runs end below where they started, or fall
by a tenth in one touch. For every group of the report (weights, step size, update,
strategy, probe) :func:`runs_to_look_at` names the runs with the lowest gain ``J_K - J_0``
and the run with the largest drop between two touches, with the command that runs each again
with its pictures (``tactile-glances run --like FOLDER``, :mod:`core.experiments.like`).
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Sequence
from pathlib import Path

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


def runs_to_look_at(runs: Sequence[RunSummary], *, lowest: int = LOWEST) -> list[str]:
    """Markdown lines: per group, the ``lowest`` runs of lowest gain and the run with the
    largest drop between two touches (if above :data:`DROP` and not already named), each with
    its curve's ends and the command that draws it; ``[]`` without runs."""
    groups: dict[tuple[str, float, str, str, str], list[RunSummary]] = defaultdict(list)
    for r in runs:
        groups[(r.weights, r.step_size, r.update, r.strategy, r.probe)].append(r)
    if not groups:
        return []
    lines = [
        "## Runs to look at",
        "",
        "Per group, the runs of lowest gain J_K - J_0 and the one with the largest fall between "
        f"two touches (when above {DROP:g}): a mean that rises can hide them. "
        "`tactile-glances run --like FOLDER --out DIR` runs one again as it ran (the same "
        "options and seed, so the same touches) and draws its pictures.",
        "",
        "| group | run | object | seed | J_0 -> J_K | gain | largest fall (touch) | why |",
        "|---|---|---|---|---|---|---|---|",
    ]
    first: Path | None = None
    for (weights, step, update, strategy, probe), members in groups.items():
        name = f"{strategy}, {probe}, {weights}, step {step:g}, {update}"
        drops = [largest_drop(r.jaccard) for r in members]
        by_gain = sorted(
            range(len(members)), key=lambda i: (members[i].gain, str(members[i].folder))
        )
        named = [(i, "lowest gain") for i in by_gain[: max(int(lowest), 0)]]
        fallen = max(range(len(members)), key=lambda i: (drops[i][0], str(members[i].folder)))
        if drops[fallen][0] > DROP and all(fallen != i for i, _ in named):
            named.append((fallen, "largest fall"))
        for i, why in named:
            r, (drop, t) = members[i], drops[i]
            first = first or r.folder
            lines.append(
                f"| {name} | `{r.folder}` | {r.object} | {r.seed} | {r.jaccard[0]:.3f} -> "
                f"{r.jaccard[-1]:.3f} | {r.gain:+.3f} | "
                f"{f'{drop:.3f} ({t})' if t else '-'} | {why} |"
            )
    lines.append("")
    if first is not None:
        lines += [
            f"For the first: `tactile-glances run --like {first} --out looks/{first.name}`, then "
            f"`looks/{first.name}/shape_touches.png` (the projected shape after every touch) "
            "and `shape_final.png`.",
            "",
        ]
    return lines


__all__ = ["DROP", "LOWEST", "largest_drop", "runs_to_look_at"]
