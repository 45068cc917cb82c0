"""The report's priors section: runs by the learned prior's split category, paired with the generator.

With any run on the learned prior, :func:`priors_markdown` adds one table per
(strategy, probe, weight mode, step size, update): per split category
(``trained-view``, ``holdout-view``, ``holdout-model``, ``not-in-split``) and
prior, the runs, mean J_0 and J_K and the mean gain with its 95% t interval
over runs, then learned minus generator paired on (object, seed) within the
category: J_0, J_K and gain differences with their intervals and Wilcoxon p.
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Sequence

import numpy as np

from core.experiments.labels import without_prior
from core.experiments.stats import paired, t_interval
from core.experiments.summaries import RunSummary
from core.prior.split import CATEGORIES


def _d(x: float) -> str:
    return "-" if not np.isfinite(x) else f"{x:+.3f}"


def priors_markdown(runs: Sequence[RunSummary]) -> list[str]:
    """Markdown lines of the section ([] when no run used a prior other than the generator)."""
    if all(r.prior == "generator" for r in runs):
        return []
    sections: dict[tuple, list[RunSummary]] = defaultdict(list)
    for r in runs:
        k = len(r.jaccard) - 1
        sections[(without_prior(r.strategy), r.probe, r.weights, r.step_size, r.update, k)].append(
            r
        )
    lines = [
        "## Priors by split category",
        "",
        "Runs by the learned prior's split category of the object's view (trained-view, "
        "holdout-view: another view of a training model was trained on, holdout-model: the "
        "model never was, not-in-split: no YCB scan) and by prior. Learned - generator is "
        "paired on (object, seed) within the category: mean difference [95% t interval], "
        "Wilcoxon p.",
        "",
    ]
    for (strategy, probe, weights, step, update, k), members in sections.items():
        if all(m.prior == "generator" for m in members):
            continue
        lines += [
            f"### {strategy}, {probe}, {weights} weights, step {step:g}, {update} update, {k} touches",
            "",
            "| category | prior | runs | J_0 | J_K | gain [95% CI] | repeats |",
            "|---|---|---|---|---|---|---|",
        ]
        by: dict[tuple[str, str], list[RunSummary]] = defaultdict(list)
        for m in members:
            by[(m.category, m.prior)].append(m)
        cats = [c for c in CATEGORIES if any(key[0] == c for key in by)]
        for cat in cats:
            for prior in sorted(
                {p for c, p in by if c == cat}, key=lambda p: (p != "generator", p)
            ):
                rs = by[(cat, prior)]
                gains = t_interval([r.gain for r in rs])
                reps = [
                    r.repeats / max(len(r.jaccard) - 1, 1) for r in rs if np.isfinite(r.repeats)
                ]
                lines.append(
                    f"| {cat} | {prior} | {len(rs)} | {np.mean([r.jaccard[0] for r in rs]):.3f} "
                    f"| {np.mean([r.jaccard[-1] for r in rs]):.3f} | {gains.text()} "
                    f"| {f'{np.mean(reps):.0%}' if reps else '-'} |"
                )
        lines += ["", "| category | learned - generator | pairs | J_0 | J_K | gain |",
                  "|---|---|---|---|---|---|"]  # fmt: skip
        for cat in cats:
            gen = {r.unit: r for r in by.get((cat, "generator"), [])}
            for prior in sorted({p for c, p in by if c == cat and p != "generator"}):
                mine = {r.unit: r for r in by[(cat, prior)]}
                cells = []
                for f in (lambda r: r.jaccard[0], lambda r: r.jaccard[-1], lambda r: r.gain):
                    pr = paired(
                        {u: f(r) for u, r in mine.items()}, {u: f(r) for u, r in gen.items()}
                    )
                    cells.append(
                        "-" if pr is None else f"{pr.difference.text()} (p = {pr.p_value:.2g})"
                    )
                n = len(set(mine) & set(gen))
                if n:
                    lines.append(
                        f"| {cat} | {prior} - generator | {n} | " + " | ".join(cells) + " |"
                    )
        lines.append("")
    return lines
