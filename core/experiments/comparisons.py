"""Paired comparisons of a report's groups: the gains of two groups on the same (object, seed).

Which pairs: each physical set-up against the ideal probe (same strategy,
weights, step size, update), each strategy against ``random`` (same probe and
setting), each update against ``thesis`` and ``tempered`` against ``least-change`` (same
probe, strategy, setting), line against
target scoring, and the learned prior against the generator (same everything else).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Protocol

from core.experiments.labels import (
    base_strategy,
    modifiers,
    prior_of,
    without_prior,
    without_warp,
)
from core.experiments.stats import paired, paired_by_cluster
from core.strategies import STRATEGIES


class Group(Protocol):
    """What a comparison needs of a report row (:class:`core.experiments.report.GroupRow`)."""

    probe: str
    weights: str
    step_size: float
    strategy: str
    update: str
    gains: dict[tuple[str, int], float]


def paired_markdown(rows: Sequence[Group]) -> list[str]:
    """Markdown tables of the paired comparisons of gains on (object, seed) units."""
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
    if not comparisons:
        return []
    lines = [
        "## Paired comparisons",
        "",
        "Gain J_K - J_0, paired on (object, seed): mean difference with its 95% t interval "
        "and the two-sided Wilcoxon signed-rank p-value; then the same over objects, each "
        "object's mean difference over its seeds one value (the seeds of one object are not "
        "independent draws).",
        "",
        "| comparison | setting | pairs | difference [95% CI] | Wilcoxon p | objects | "
        "by object [95% CI] | p by object |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for label, a, b in comparisons:
        res = paired(a.gains, b.gains)
        by_object = paired_by_cluster(a.gains, b.gains, lambda key: key[0])
        if res is not None and by_object is not None:
            d, o = res.difference, by_object.difference
            lines.append(
                f"| {label} | {d.n} | {d.text()} | {res.p_value:.2g} | {o.n} | {o.text()} | "
                f"{by_object.p_value:.2g} |"
            )
    lines.append("")
    return lines
