"""Results in other projects' layouts (``tactile-glances report DIR --export actvh``).

``actvh``: per group (probe, strategy, weights, step size, update) and object,
``DIR/actvh/<group>/<object>.npz`` with ``jaccard`` and ``chamfer`` (mm), each
(repetitions x (touches + 1)) float64 with column 0 before any touch, one row
per seed (``seeds`` gives them, ascending), the per-object arrays of
repetitions x touches that Act-VH (Rustler et al.) saves its Jaccard and
Chamfer results in, so results can be set beside theirs. Runs of a group cut
to its shortest run; a missing Chamfer (older results) is NaN.
"""

from __future__ import annotations

from collections import defaultdict
from pathlib import Path

import numpy as np

from core.experiments.report import RunSummary, find_runs
from core.io import atomic_save_npz

EXPORTS = ("actvh",)


def group_name(run: RunSummary) -> str:
    """``<probe>_<strategy>_<weights>_d<step>_<update>`` (spaces and brackets dropped; a
    strategy's scoring rule follows it: ``variance-line``)."""
    probe = run.probe.replace(" (", "-").replace(", ", "-").replace(")", "")
    strategy = run.strategy.replace(" [", "-").replace("]", "")
    return f"{probe}_{strategy}_{run.weights}_d{run.step_size:g}_{run.update}"


def export_actvh(root: str | Path) -> list[Path]:
    """Write the ``actvh`` layout below ``root/actvh``; return the files written."""
    root = Path(root)
    groups: dict[tuple[str, str], list[RunSummary]] = defaultdict(list)
    for run in find_runs(root):
        groups[(group_name(run), run.object)].append(run)
    files = []
    for (group, obj), runs in sorted(groups.items()):
        runs.sort(key=lambda r: r.seed)
        k = min(len(r.jaccard) for r in runs)
        jaccard = np.array([r.jaccard[:k] for r in runs], dtype=np.float64)
        chamfer = np.array(
            [(r.chamfer + [np.nan] * k)[:k] if r.chamfer else [np.nan] * k for r in runs],
            dtype=np.float64,
        )
        path = root / "actvh" / group / f"{obj.replace(':', '_')}.npz"
        atomic_save_npz(
            path, jaccard=jaccard, chamfer=chamfer, seeds=np.array([r.seed for r in runs])
        )
        files.append(path)
    return files
