"""Paired comparison of weight-update methods from a sweep: gains with 95% CIs, Wilcoxon p-values.

    python bench/paired_updates.py results/updates        # a sweep run with --update thesis least-change

Per (weights, strategy, update): the mean Jaccard gain J_K - J_0 over objects x seeds with
a 95% t-interval (Student t on the run gains; runs of one object are not independent, so the
interval is optimistic where objects repeat across seeds), then, paired on (object, seed),
least-change minus thesis with the Wilcoxon signed-rank p-value (scipy).
"""

from __future__ import annotations

import argparse
import csv
from collections import defaultdict
from pathlib import Path

import numpy as np
from scipy import stats


def interval(x: np.ndarray) -> tuple[float, float, float]:
    """Mean and 95% Student-t interval half-width of a sample."""
    m = float(np.mean(x))
    if x.size < 2:
        return m, float("nan"), float("nan")
    h = float(stats.t.ppf(0.975, x.size - 1) * np.std(x, ddof=1) / np.sqrt(x.size))
    return m, m - h, m + h


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("sweep", type=Path)
    args = ap.parse_args()
    rows = [
        r for r in csv.DictReader((args.sweep / "runs.csv").open()) if r["status"] == "finished"
    ]
    gain: dict[tuple[str, str, str], dict[tuple[str, str], float]] = defaultdict(dict)
    for r in rows:
        key = (r["weights"], r["strategy"], r.get("update") or "thesis")
        gain[key][(r["object"], r["seed"])] = float(r["improvement"])
    print("| weights | strategy | update | runs | mean gain | 95% CI | gain < 0 |")
    print("|---|---|---|---|---|---|---|")
    for key in sorted(gain):
        g = np.array(list(gain[key].values()))
        m, lo, hi = interval(g)
        print(f"| {key[0]} | {key[1]} | {key[2]} | {g.size} | {m:+.3f} | [{lo:+.3f}, {hi:+.3f}] "
              f"| {np.mean(g < -1e-9):.0%} |")  # fmt: skip
    print()
    print("| weights | strategy | pairs | least-change - thesis | 95% CI | Wilcoxon p |")
    print("|---|---|---|---|---|---|")
    for w, s, u in sorted(gain):
        if u != "least-change" or (w, s, "thesis") not in gain:
            continue
        a, b = gain[(w, s, "least-change")], gain[(w, s, "thesis")]
        common = sorted(set(a) & set(b))
        d = np.array([a[k] - b[k] for k in common])
        m, lo, hi = interval(d)
        p = stats.wilcoxon(d).pvalue if np.any(d != 0) else 1.0
        print(f"| {w} | {s} | {d.size} | {m:+.3f} | [{lo:+.3f}, {hi:+.3f}] | {p:.2g} |")


if __name__ == "__main__":
    main()
