"""Paired comparisons of a report's groups: the gains of two groups on the same (object, seed).

Which pairs: each physical set-up against the ideal probe (same strategy,
weights, step size, update), each strategy against ``random`` (same probe and
setting), each update against ``thesis`` and ``tempered`` against ``least-change`` (same
probe, strategy, setting), line against
target scoring, and the learned prior against the generator (same everything else).
Every table's p-values are also given Holm-adjusted over that table's comparisons
(:func:`core.experiments.stats.holm`): a report makes many comparisons, and the
adjusted column is the one to read at a family-wise 5%.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Protocol

from core.experiments.labels import (
    base_strategy,
    modifiers,
    prior_of,
    without_prior,
    without_warp,
)
from core.experiments.stats import Interval, holm, paired, paired_by_cluster
from core.strategies import STRATEGIES


class Group(Protocol):
    """What a comparison needs of a report row (:class:`core.experiments.report.GroupRow`)."""

    probe: str
    weights: str
    step_size: float
    strategy: str
    update: str
    gains: dict[tuple[str, int], float]


@dataclass(frozen=True)
class Comparison:
    """One paired comparison of two groups' gains ``J_K - J_0``: ``a - b``.

    Attributes:
        comparison: What is compared (``"tempered - least-change"``).
        setting: What the two groups share (probe, strategy, weights, ...).
        difference: Over the (object, seed) units both have: mean and 95% t interval.
        p_value: Two-sided Wilcoxon signed-rank p over those units.
        by_object: The same with each object's mean over its seeds one value.
        p_by_object: Its Wilcoxon p.
        p_holm: ``p_value`` Holm-adjusted over the report's comparisons.
        p_by_object_holm: ``p_by_object`` Holm-adjusted over the report's comparisons.
    """

    comparison: str
    setting: str
    difference: Interval
    p_value: float
    by_object: Interval
    p_by_object: float
    p_holm: float
    p_by_object_holm: float


#: report_paired.csv's columns, in order
PAIRED_COLUMNS = (
    "comparison", "setting", "pairs", "difference", "ci_low", "ci_high", "p_value", "p_holm",
    "objects", "difference_by_object", "ci_low_by_object", "ci_high_by_object", "p_by_object",
    "p_by_object_holm",
)  # fmt: skip


def paired_comparisons(rows: Sequence[Group]) -> list[Comparison]:
    """Every paired comparison of the report's groups (module docstring), in table order."""
    found = []
    for label, a, b in _pairs(rows):
        res = paired(a.gains, b.gains)
        by_object = paired_by_cluster(a.gains, b.gains, lambda key: key[0])
        if res is not None and by_object is not None:
            comparison, _, setting = label.partition(" | ")
            found.append((comparison, setting, res, by_object))
    p_holm = holm([f[2].p_value for f in found])
    p_obj_holm = holm([f[3].p_value for f in found])
    return [
        Comparison(
            c, st, res.difference, res.p_value, obj.difference, obj.p_value, float(ph), float(po)
        )
        for (c, st, res, obj), ph, po in zip(found, p_holm, p_obj_holm, strict=True)
    ]


def paired_csv_rows(comparisons: Sequence[Comparison]) -> list[dict[str, Any]]:
    """The comparisons as rows of :data:`PAIRED_COLUMNS` (report_paired.csv)."""
    return [
        {
            "comparison": c.comparison,
            "setting": c.setting,
            "pairs": c.difference.n,
            "difference": c.difference.mean,
            "ci_low": c.difference.low,
            "ci_high": c.difference.high,
            "p_value": c.p_value,
            "p_holm": c.p_holm,
            "objects": c.by_object.n,
            "difference_by_object": c.by_object.mean,
            "ci_low_by_object": c.by_object.low,
            "ci_high_by_object": c.by_object.high,
            "p_by_object": c.p_by_object,
            "p_by_object_holm": c.p_by_object_holm,
        }
        for c in comparisons
    ]


def paired_markdown(
    rows: Sequence[Group], comparisons: Sequence[Comparison] | None = None
) -> list[str]:
    """Markdown tables of the paired comparisons of gains on (object, seed) units
    (``comparisons``: :func:`paired_comparisons` of ``rows`` when already made)."""
    found = paired_comparisons(rows) if comparisons is None else list(comparisons)
    if not found:
        return []
    lines = [
        "## Paired comparisons",
        "",
        "Gain J_K - J_0, paired on (object, seed): mean difference with its 95% t interval "
        "and the two-sided Wilcoxon signed-rank p-value; then the same over objects, each "
        "object's mean difference over its seeds one value (the seeds of one object are not "
        "independent draws). Holm: the p-value adjusted over the "
        f"{len(found)} comparisons of this table (Holm-Bonferroni), to read at a family-wise "
        "5%.",
        "",
        "| comparison | setting | pairs | difference [95% CI] | Wilcoxon p | Holm p | objects | "
        "by object [95% CI] | p by object | Holm p by object |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for c in found:
        d, o = c.difference, c.by_object
        lines.append(
            f"| {c.comparison} | {c.setting} | {d.n} | {d.text()} | {c.p_value:.2g} | "
            f"{c.p_holm:.2g} | {o.n} | {o.text()} | {c.p_by_object:.2g} | "
            f"{c.p_by_object_holm:.2g} |"
        )
    lines.append("")
    return lines


def _pairs(rows: Sequence[Group]) -> list[tuple[str, Group, Group]]:
    """``(label, a, b)`` of every comparison the groups allow (module docstring)."""
    by_key = {(r.probe, r.weights, r.step_size, r.strategy, r.update): r for r in rows}
    comparisons: list[tuple[str, Group, Group]] = []
    for (probe, weights, step, strategy, update), r in by_key.items():
        setting = f"{weights}, step {step:g}, {update}"
        # the ideal runs made the same way (GroupRow.ideal_probe; plain "ideal" without it)
        ideal = str(getattr(r, "ideal_probe", "ideal"))
        if not probe.startswith("ideal") and (ideal, weights, step, strategy, update) in by_key:
            other = by_key[(ideal, weights, step, strategy, update)]
            comparisons.append((f"{probe} - {ideal} | {strategy}, {setting}", r, other))
        # random lines run the same way (the same evidence step, warp and prior)
        random = STRATEGIES[0] + modifiers(strategy)
        base = by_key.get((probe, weights, step, random, update))
        if base_strategy(strategy) != STRATEGIES[0] and base is not None:
            comparisons.append((f"{strategy} - {random} | {probe}, {setting}", r, base))
        if without_warp(strategy) != strategy:
            key = (probe, weights, step, without_warp(strategy), update)
            if key in by_key:
                comparisons.append(
                    (f"warped - fixed hypotheses | {without_warp(strategy)}, {probe}, {setting}",
                     r, by_key[key])
                )  # fmt: skip
        if " [line]" in strategy:
            target = strategy.replace(" [line]", " [target]", 1)
            if (probe, weights, step, target, update) in by_key:
                other = by_key[(probe, weights, step, target, update)]
                comparisons.append((f"{strategy} - {target} | {probe}, {setting}", r, other))
        if without_prior(strategy) != strategy:
            key = (probe, weights, step, without_prior(strategy), update)
            if key in by_key:
                comparisons.append(
                    (f"{prior_of(strategy)} - generator prior | {without_prior(strategy)}, "
                     f"{probe}, {setting}", r, by_key[key])
                )  # fmt: skip
        if update == "tempered" and (probe, weights, step, strategy, "least-change") in by_key:
            other = by_key[(probe, weights, step, strategy, "least-change")]
            comparisons.append(
                (f"tempered - least-change | {probe}, {strategy}, {weights}, step {step:g}", r,
                 other)
            )  # fmt: skip
        if update != "thesis" and (probe, weights, step, strategy, "thesis") in by_key:
            other = by_key[(probe, weights, step, strategy, "thesis")]
            comparisons.append(
                (f"{update} - thesis | {probe}, {strategy}, {weights}, step {step:g}", r, other)
            )
    return comparisons
