"""Tables and plots from results folders (``tactile-glances report DIR``).

Every finished run below ``DIR`` (any folder with a ``summary.json`` whose
config is a single run: sweep run folders, ``run`` outputs, the ``ideal/``
and ``physical/`` halves of ``compare``) is grouped by probe, weight mode,
step size and strategy, like the thesis's appendix tables. Physical runs
with a floating fingertip or a free object are labelled so
(``physical (floating, free)``) and kept apart from the default set-up, and so
is every run made with an option the reported runs do not all share, named at
its value (``ideal (observation=patch)``, ``physical (floating,
encoder_noise_deg=0.5)``); a physical set-up is paired with the ideal runs made
with the same options that apply to them.

Within a group, runs of the same object (several seeds) are averaged first;
then for each touch t the table gives the mean over objects of the Jaccard
after touch t (t = 0: before any touch), the improvement J_K - J_0 averaged
over objects, and its spread: the sample standard deviation (ddof = 1; 0 for
a single object) of the per-object improvements. Runs of different lengths
in one group are cut to the shortest.

Besides, per group: the mean gain over runs (object x seed) with its 95%
Student-t interval, the touches to close half the gap to the oracle bound and
the Chamfer distance before and after; and paired comparisons
(:mod:`core.experiments.stats`) on (object, seed): ideal vs physical, each
strategy vs random, least-change vs thesis update, with their p-values also
Holm-adjusted over the report's comparisons.

Writes ``DIR/report.md``, ``DIR/report.csv`` (:data:`REPORT_COLUMNS` then
``j_0 .. j_K``), ``DIR/report_paired.csv`` (one row per paired comparison,
:data:`core.experiments.comparisons.PAIRED_COLUMNS`; only the header when there
are none) and ``DIR/report_<weights>_d<step>.png`` plots (mean curves
with 95% interval bands over runs).
"""

from __future__ import annotations

import sys
from collections import Counter, defaultdict
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from core.experiments.comparisons import (
    PAIRED_COLUMNS,
    Comparison,
    paired_comparisons,
    paired_csv_rows,
    paired_markdown,
)
from core.experiments.config import options_note
from core.experiments.labels import base_strategy, evidence_step_of, prior_of, score_of, warp_of
from core.experiments.look import (
    Look,
    group_name,
    keyed_groups,
    named_runs,
    run_groups,
    runs_to_look_at,
)
from core.experiments.plots import jaccard_plot, runs_plot
from core.experiments.priors import priors_markdown
from core.experiments.provenance import commits_cell, provenance_markdown
from core.experiments.results import write_csv
from core.experiments.stats import Interval, t_interval
from core.experiments.summaries import RunSummary, find_runs
from core.io import atomic_write_text
from core.strategies import STRATEGIES

REPORT_COLUMNS: tuple[str, ...] = (
    "probe",
    "weights",
    "step_size",
    "strategy",
    "n_objects",
    "n_runs",
    "touches",
    "improvement_mean",
    "improvement_std",
    "best_single_mean",
    "oracle_weights_mean",
    "contact_fraction",
    "unreachable_fraction",
    "both_contact",
    "within_26_fraction",
    "mean_distance_voxels",
    "update",
    "improvement_ci_low",
    "improvement_ci_high",
    "half_gap_touches",
    "half_gap_reached",
    "chamfer_mm_0",
    "chamfer_mm_final",
    "repeat_fraction",
    "score",
    "prior",
    "evidence_step",
    "warp",
    "stalled_fraction",
    "median_rises",
    "source_commits",
)

#: groups per picture of every run's curve (report_runs.png, report_runs_2.png, ...)
RUNS_PLOT_PANELS = 12


@dataclass
class GroupRow:
    """One table row: a (probe, weights, step size, strategy, update) group."""

    probe: str
    weights: str
    step_size: float
    strategy: str
    n_objects: int
    n_runs: int
    mean_jaccard: list[float]  # index t = after touch t
    improvement_mean: float
    improvement_std: float
    best_single_mean: float
    oracle_weights_mean: float
    objects: list[str]
    update: str = "thesis"
    #: per (object, seed) unit: the gain J_K - J_0 (for paired comparisons)
    gains: dict[tuple[str, int], float] = field(default_factory=dict)
    #: mean gain over runs with its 95% t interval
    improvement_ci: Interval = field(default_factory=lambda: t_interval([]))
    #: per touch: half-width of the 95% t interval of the mean Jaccard over runs
    band: list[float] = field(default_factory=list)
    #: mean over runs of the first touch closing half the gap J_0 -> oracle (runs that did)
    half_gap_touches: float = float("nan")
    #: fraction of runs that closed half the gap
    half_gap_reached: float = float("nan")
    #: mean Chamfer (mm) before the first and after the last touch (NaN without it)
    chamfer_first: float = float("nan")
    chamfer_last: float = float("nan")
    outcomes: dict[str, int] = field(default_factory=dict)  # summed over runs
    #: share of touches that repeated an earlier one (runs with the audit; NaN without)
    repeat_fraction: float = float("nan")
    both_contact: int = 0  # touches where the probe and the ideal re-cast both made contact
    equal_voxel: int = 0
    within_26: int = 0
    distance_sum: float = 0.0
    #: the ideal group this one's runs pair with (:attr:`RunSummary.ideal_probe`)
    ideal_probe: str = "ideal"
    #: share of runs whose touches after the first raised nothing (J_K <= J_1)
    stalled_fraction: float = float("nan")
    #: median over runs of the number of touches that raised the Jaccard
    median_rises: float = float("nan")
    #: the group's runs by the source commit they recorded
    commits: dict[str, int] = field(default_factory=dict)

    @property
    def touches(self) -> int:
        return len(self.mean_jaccard) - 1


def group_rows(runs: list[RunSummary]) -> list[GroupRow]:
    """Aggregate runs into table rows (see the module docstring for the statistics)."""
    rows = []
    # runs with other touch counts are never pooled: their own group
    for (probe, weights, step, strategy, update), members in keyed_groups(runs).items():
        k = min(len(r.jaccard) for r in members)
        by_obj: dict[str, list[RunSummary]] = defaultdict(list)
        for r in members:
            by_obj[r.object].append(r)
        objs = sorted(by_obj)
        curves = np.array(
            [np.mean([r.jaccard[:k] for r in by_obj[o]], axis=0) for o in objs], dtype=float
        )
        improvement = curves[:, -1] - curves[:, 0]
        std = float(np.std(improvement, ddof=1)) if len(objs) > 1 else 0.0

        def _ub(key: str, by_obj=by_obj, objs=objs) -> float:
            vals = [
                np.mean([float(r.upper_bounds.get(key, np.nan)) for r in by_obj[o]]) for o in objs
            ]
            return float(np.mean(vals))

        runs_j = np.array([r.jaccard[:k] for r in members], dtype=float)
        half_width = [t_interval(runs_j[:, t]) for t in range(k)]
        half = [_half_gap_touch(r) for r in members]
        reached = [h for h in half if h is not None]
        chamfers = [r.chamfer for r in members if r.chamfer]
        outcomes: dict[str, int] = defaultdict(int)
        for r in members:
            for name, count in r.outcomes.items():
                outcomes[name] += count
        disc = [r.discrepancy for r in members if r.discrepancy.get("both_contact")]
        audited = [r for r in members if np.isfinite(r.repeats)]
        n_audited = sum(len(r.jaccard) - 1 for r in audited)
        rows.append(
            GroupRow(
                probe=probe,
                weights=weights,
                step_size=step,
                strategy=strategy,
                n_objects=len(objs),
                n_runs=len(members),
                mean_jaccard=curves.mean(axis=0).tolist(),
                improvement_mean=float(improvement.mean()),
                improvement_std=std,
                best_single_mean=_ub("best_single"),
                oracle_weights_mean=_ub("oracle_weights"),
                objects=objs,
                update=update,
                gains={r.unit: r.gain for r in members},
                improvement_ci=t_interval([r.gain for r in members]),
                band=[(iv.high - iv.mean) if np.isfinite(iv.high) else 0.0 for iv in half_width],
                half_gap_touches=float(np.mean(reached)) if reached else float("nan"),
                half_gap_reached=len(reached) / len(members),
                chamfer_first=float(np.nanmean([c[0] for c in chamfers])) if chamfers else np.nan,
                chamfer_last=float(np.nanmean([c[-1] for c in chamfers])) if chamfers else np.nan,
                outcomes=dict(outcomes),
                repeat_fraction=sum(r.repeats for r in audited) / n_audited
                if n_audited
                else float("nan"),
                both_contact=sum(int(d["both_contact"]) for d in disc),
                equal_voxel=sum(int(d.get("equal_voxel", 0)) for d in disc),
                within_26=sum(int(d.get("within_26_neighbourhood", 0)) for d in disc),
                distance_sum=sum(
                    float(d.get("mean_voxels", 0.0)) * int(d["both_contact"]) for d in disc
                ),
                ideal_probe=members[0].ideal_probe,
                stalled_fraction=float(np.mean(runs_j[:, -1] <= runs_j[:, 1] + 1e-12))
                if k > 1
                else float("nan"),
                median_rises=float(np.median((np.diff(runs_j, axis=1) > 1e-12).sum(axis=1))),
                commits=dict(Counter(r.commit for r in members)),
            )
        )
    order = _strategy_order()
    rows.sort(
        key=lambda g: (
            g.weights,
            g.update,
            -g.step_size,
            order.get(base_strategy(g.strategy), 99),
            g.strategy,
            0 if g.probe.startswith("ideal") else 1,
            g.probe,
        )
    )
    return rows


def _half_gap_touch(run: RunSummary) -> int | None:
    """The first touch at which the run closed half the gap from J_0 to the oracle bound."""
    oracle = run.upper_bounds.get("oracle_weights")
    if oracle is None or not oracle > run.jaccard[0]:
        return None
    goal = run.jaccard[0] + 0.5 * (float(oracle) - run.jaccard[0])
    hits = [t for t, j in enumerate(run.jaccard) if t > 0 and j >= goal]
    return hits[0] if hits else None


def _strategy_order() -> dict[str, int]:
    return {s: i for i, s in enumerate(STRATEGIES)}


# ---------------------------------------------------------------------- output
def _f(x: float) -> str:
    return "" if x is None or not np.isfinite(x) else f"{x:.3f}"


def markdown(
    rows: list[GroupRow],
    root: Path,
    runs: list[RunSummary] | None = None,
    comparisons: list[Comparison] | None = None,
    looks: list[Look] | None = None,
) -> str:
    """The report as Markdown: one section per (weights, step size); with ``runs``, a line
    naming the options that differ from the defaults (:func:`options_note`).
    ``comparisons``: :func:`core.experiments.comparisons.paired_comparisons` of ``rows``, and
    ``looks``: :func:`core.experiments.look.named_runs` of ``runs``, when already made."""
    lines = [
        f"# tactile-glances report: {root}",
        "",
        "Mean Jaccard index over objects after each touch (touch 0 = before any touch); "
        "runs of one object with several seeds are averaged first. "
        "Δ = J_K − J_0 averaged over objects, ± its sample standard deviation across objects; "
        "Δ runs [95% CI] is the mean gain over runs (object x seed) with its 95% Student-t "
        "interval (runs of one object share it, so this interval is somewhat narrow). "
        "Half gap: the mean first touch at which a run closed half the gap from J_0 to the "
        "oracle bound (runs that did; the share of runs in brackets). Chamfer in mm (mesh "
        "surface vs the projected shape's surface voxels), before and after. "
        "Upper bounds: best single hypothesis, and weights optimised on the full ground truth. "
        "Repeats: the share of touches whose contact voxel lay within 2 voxels of an earlier "
        "touch's with approaches less than 25 degrees apart. Strategies that score candidates "
        "name their rule: [line] (what the touch line is expected to observe) or [target] "
        "(the thesis's target voxel). Rises: the median number of touches that raised a "
        "run's Jaccard; stalled: the share of runs whose touches after the first raised "
        "nothing (J_K <= J_1).",
        "",
    ]
    note = options_note([r.config for r in runs]) if runs else ""
    if note:
        lines += [f"Options other than the defaults: {note}.", ""]
    sections: dict[tuple[str, float, str], list[GroupRow]] = defaultdict(list)
    for r in rows:
        sections[(r.weights, r.step_size, r.update)].append(r)
    for (weights, step, update), members in sections.items():
        lines += [f"## {weights} weights, step size {step:g}, {update} update", ""]
        # side by side: ideal vs physical per strategy
        probes = sorted({m.probe for m in members}, key=lambda p: (not p.startswith("ideal"), p))
        head = ["strategy", "objects"]
        for p in probes:
            head += [f"{p} J_0", f"{p} J_K", f"{p} Δ ± std", f"{p} Δ runs [95% CI]"]
            head += [f"{p} half gap", f"{p} Chamfer", f"{p} repeats"]
        lines += ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
        by_strategy: dict[str, dict[str, GroupRow]] = defaultdict(dict)
        for m in members:
            by_strategy[m.strategy][m.probe] = m
        for strategy, per in by_strategy.items():
            n = max(g.n_objects for g in per.values())
            cells = [strategy, str(n)]
            for p in probes:
                g = per.get(p)
                if g is None:
                    cells += [""] * 7
                else:
                    cells += [
                        _f(g.mean_jaccard[0]),
                        _f(g.mean_jaccard[-1]),
                        f"{g.improvement_mean:+.3f} ± {g.improvement_std:.3f}",
                        f"{g.improvement_ci.text()} (n = {g.improvement_ci.n})",
                        ""
                        if not np.isfinite(g.half_gap_touches)
                        else f"{g.half_gap_touches:.1f} ({g.half_gap_reached:.0%})",
                        ""
                        if not np.isfinite(g.chamfer_first)
                        else f"{g.chamfer_first:.1f} -> {g.chamfer_last:.1f}",
                        "" if not np.isfinite(g.repeat_fraction) else f"{g.repeat_fraction:.0%}",
                    ]
            lines.append("| " + " | ".join(cells) + " |")
        lines.append("")
        # full curves
        k = max(m.touches for m in members)
        head = ["strategy", "probe"] + [f"J_{t}" for t in range(k + 1)]
        head += ["Δ", "std", "best single", "oracle", "rises (median)", "stalled"]
        lines += ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
        for m in members:
            js = [_f(x) for x in m.mean_jaccard] + [""] * (k - m.touches)
            cells = [m.strategy, m.probe, *js]
            cells += [f"{m.improvement_mean:+.3f}", _f(m.improvement_std)]
            cells += [_f(m.best_single_mean), _f(m.oracle_weights_mean)]
            cells += [
                f"{m.median_rises:g}",
                "" if not np.isfinite(m.stalled_fraction) else f"{m.stalled_fraction:.0%}",
            ]
            lines.append("| " + " | ".join(cells) + " |")
        lines.append("")
        phys = [m for m in members if not m.probe.startswith("ideal")]
        if phys:
            head = ["strategy", "probe", "touches", "contact", "miss", "unreachable"]
            head += [
                "obstructed",
                "unstable",
                "same voxel as ideal",
                "within 26-nbhd",
                "mean dist (vox)",
            ]
            lines += [
                "Outcomes of the physical probe, and its contact voxels against the ideal probe "
                "cast on the same lines (touches where both made contact):",
                "",
                "| " + " | ".join(head) + " |",
                "|" + "---|" * len(head),
            ]
            for m in phys:
                total = sum(m.outcomes.values())
                pct = [
                    f"{100.0 * m.outcomes.get(k, 0) / total:.0f}%" if total else ""
                    for k in ("contact", "miss", "unreachable", "obstructed", "unstable")
                ]
                n = m.both_contact
                cells = [m.strategy, m.probe, str(total), *pct]
                cells += [
                    f"{m.equal_voxel}/{n}" if n else "",
                    f"{m.within_26}/{n} ({100.0 * m.within_26 / n:.0f}%)" if n else "",
                    f"{m.distance_sum / n:.2f}" if n else "",
                ]
                lines.append("| " + " | ".join(cells) + " |")
            lines.append("")
    lines += paired_markdown(rows, comparisons)
    lines += priors_markdown(runs or [])
    lines += runs_to_look_at(runs or [], looks=looks)
    named = {group_name((r.probe, r.weights, r.step_size, r.strategy, r.update)): r.commits
             for r in rows}  # fmt: skip
    lines += provenance_markdown(runs or [], named)
    objs = sorted({o for r in rows for o in r.objects})
    lines += [f"Objects ({len(objs)}): {', '.join(objs)}", ""]
    return "\n".join(lines)


def csv_rows(rows: list[GroupRow]) -> tuple[list[dict[str, Any]], list[str]]:
    k = max(r.touches for r in rows)
    cols = list(REPORT_COLUMNS) + [f"j_{t}" for t in range(k + 1)]
    out = []
    for r in rows:
        d: dict[str, Any] = {
            "probe": r.probe,
            "weights": r.weights,
            "step_size": r.step_size,
            "strategy": base_strategy(r.strategy),
            "score": score_of(r.strategy),
            "prior": prior_of(r.strategy),
            "evidence_step": evidence_step_of(r.strategy) if r.update == "tempered" else "",
            "warp": warp_of(r.strategy),
            "n_objects": r.n_objects,
            "n_runs": r.n_runs,
            "touches": r.touches,
            "improvement_mean": r.improvement_mean,
            "improvement_std": r.improvement_std,
            "improvement_ci_low": r.improvement_ci.low,
            "improvement_ci_high": r.improvement_ci.high,
            "half_gap_touches": r.half_gap_touches,
            "half_gap_reached": r.half_gap_reached,
            "chamfer_mm_0": r.chamfer_first,
            "chamfer_mm_final": r.chamfer_last,
            "repeat_fraction": r.repeat_fraction,
            "stalled_fraction": r.stalled_fraction,
            "median_rises": r.median_rises,
            "source_commits": commits_cell(r.commits),
            "best_single_mean": r.best_single_mean,
            "oracle_weights_mean": r.oracle_weights_mean,
        }
        total = sum(r.outcomes.values())
        if total:
            d["contact_fraction"] = r.outcomes.get("contact", 0) / total
            d["unreachable_fraction"] = r.outcomes.get("unreachable", 0) / total
        if r.both_contact:
            d["both_contact"] = r.both_contact
            d["within_26_fraction"] = r.within_26 / r.both_contact
            d["mean_distance_voxels"] = r.distance_sum / r.both_contact
        for t, j in enumerate(r.mean_jaccard):
            d[f"j_{t}"] = j
        out.append(d)
    return out, cols


def write_report(root: str | Path, plots: bool = True) -> tuple[list[GroupRow], list[Path]]:
    """Write ``report.md``, ``report.csv`` and plots into ``root``; return rows and files."""
    root = Path(root)
    skipped: list[str] = []
    runs = find_runs(root, skipped)
    for reason in skipped:
        print(f"tactile-glances report: warning: skipped {reason}", file=sys.stderr)
    rows = group_rows(runs)
    files = [root / "report.md", root / "report.csv", root / "report_paired.csv"]
    comparisons = paired_comparisons(rows)
    looks = named_runs(runs)  # ranked once: the Markdown's table and report_runs.png
    text = markdown(rows, root, runs, comparisons, looks)
    if skipped:
        text += f"\nSkipped {len(skipped)} malformed run folder(s): " + "; ".join(skipped) + "\n"
    atomic_write_text(files[0], text)
    data, cols = csv_rows(rows)
    write_csv(files[1], data, cols)
    write_csv(files[2], paired_csv_rows(comparisons), list(PAIRED_COLUMNS))
    if plots:
        plot_sections: dict[tuple[str, float, str], list[GroupRow]] = defaultdict(list)
        for r in rows:
            plot_sections[(r.weights, r.step_size, r.update)].append(r)
        for (weights, step, update), members in plot_sections.items():
            stem = f"report_{weights}_d{step:g}" + ("" if update == "thesis" else f"_{update}")
            name = stem.replace(".", "p") + ".png"
            path = root / name
            jaccard_plot(
                path,
                {f"{m.strategy} ({m.probe})": m.mean_jaccard for m in members},
                spreads={f"{m.strategy} ({m.probe})": m.band for m in members},
                upper_bounds={
                    "best_single": float(np.mean([m.best_single_mean for m in members])),
                    "oracle_weights": float(np.mean([m.oracle_weights_mean for m in members])),
                },
                title=f"mean Jaccard over objects: {weights} weights, step size {step:g}, "
                f"{update} update",
            )
            files.append(path)
        groups = run_groups(runs)
        picked: dict[str, list[tuple[str, list[float]]]] = defaultdict(list)
        for look in looks:
            run = look.run
            picked[look.group].append((f"{run.object} s{run.seed} ({look.why})", list(run.jaccard)))
        names = list(groups)
        for part, start in enumerate(range(0, len(names), RUNS_PLOT_PANELS)):
            chunk = names[start : start + RUNS_PLOT_PANELS]
            path = root / ("report_runs.png" if part == 0 else f"report_runs_{part + 1}.png")
            runs_plot(
                path,
                {n: [list(r.jaccard) for r in groups[n]] for n in chunk},
                named={n: picked[n] for n in chunk},
                title="every run's gain per touch (grey), their mean (black), the runs to look at (colour)",
            )
            files.append(path)
    return rows, files
