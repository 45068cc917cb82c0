"""Results in other projects' layouts (``tactile-glances report DIR --export actvh``).

``actvh`` writes, per group (probe, strategy, weights, step size, update; the prior
when not the generator):

* ``DIR/actvh/<group>.npz``: what Act-VH's own evaluation
  (ctu-vras/visuo-haptic-shape-completion, ``evaluation_utils.whole_exp_graph``)
  reads: ``np.savez`` of four pickled dicts ``jaccard_all``, ``chamfer_all``,
  ``jaccard_total``, ``chamfer_total``, each object name (as Act-VH names meshes:
  ``003_cracker_box`` for ``ycb:003_cracker_box``, a bundled object's own name)
  -> experiment key ``"reconstructions,touches per reconstruction,repetitions"``
  (``"5,1,3"``: a reconstruction after each of 5 touches, 3 seeds) -> for the
  ``_all`` dicts a list of one array per repetition (seed, ascending) of length
  touches + 1, for the ``_total`` dicts the ``nanmax`` (Jaccard) / ``nanmin``
  (Chamfer) over them. Jaccard in percent. Chamfer in Act-VH's definition and
  unit: ``mean_a min_b |a - b| + mean_b min_a |a - b|`` in mm, the sum of the two
  directions (twice this project's ``chamfer_mm``, which halves it). Missing
  values (runs cut to the group's shortest, older results without Chamfer) are NaN.
  Load with ``np.load(path, allow_pickle=True)["jaccard_all"][()][obj][key]``.
* ``DIR/actvh/<group>/<object>.npz``: the same numbers per object as plain arrays
  ``jaccard`` and ``chamfer`` (repetitions x (touches + 1), this project's units:
  Jaccard in [0, 1], ``chamfer_mm``) and ``seeds``, as earlier releases wrote them.

Still not comparable with Act-VH's own numbers: our Jaccard is on the run's grid
(fitted to what the camera saw, R = 40), theirs voxelises each reconstructed and
ground-truth mesh at 40^3 in its own bounding box; our Chamfer compares the
projected shape's surface voxel centres with points on the mesh surface, theirs
samples both meshes.
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from core.experiments.report import RunSummary, find_runs
from core.io import atomic_save_npz, atomic_write_bytes
from core.objects import YCB_PREFIX

EXPORTS = ("actvh",)
#: touches per reconstruction: this project reconstructs (re-weights) after every touch
TOUCHES_PER_RECONSTRUCTION = 1


def group_name(run: RunSummary) -> str:
    """``<probe>_<strategy>_<weights>_d<step>_<update>`` (spaces and brackets dropped; a
    strategy's scoring rule and prior follow it: ``variance-line``, ``variance-line-learned``)."""
    probe = run.probe.replace(" (", "-").replace(", ", "-").replace(")", "")
    strategy = run.strategy.replace(" [", "-").replace("]", "").replace(" · ", "-")
    strategy = strategy.replace(" (", "-").replace(")", "").replace(" ", "-")
    return f"{probe}_{strategy}_{run.weights}_d{run.step_size:g}_{run.update}"


def actvh_object_name(name: str) -> str:
    """The object's name as Act-VH names meshes (``ycb:003_cracker_box`` -> ``003_cracker_box``)."""
    return name[len(YCB_PREFIX) :] if name.startswith(YCB_PREFIX) else name.replace(":", "_")


def experiment_key(touches: int, repetitions: int) -> str:
    """Act-VH's experiment key: ``"reconstructions,touches per reconstruction,repetitions"``."""
    return f"{touches},{TOUCHES_PER_RECONSTRUCTION},{repetitions}"


def _arrays(runs: list[RunSummary]) -> tuple[np.ndarray, np.ndarray, int]:
    """(Jaccard, chamfer_mm) (repetitions x (touches + 1)), runs cut to the shortest; touches."""
    k = min(len(r.jaccard) for r in runs)
    jaccard = np.array([r.jaccard[:k] for r in runs], dtype=np.float64)
    chamfer = np.array(
        [(r.chamfer + [np.nan] * k)[:k] if r.chamfer else [np.nan] * k for r in runs],
        dtype=np.float64,
    )
    return jaccard, chamfer, k - 1


def _npz_bytes(**dicts: dict) -> bytes:
    """``np.savez`` of dicts, each as the 0-d object array numpy makes of a dict (pickled),
    exactly as Act-VH saves them."""
    import io

    arrays = {}
    for name, d in dicts.items():
        holder = np.empty((), dtype=object)
        holder[()] = d
        arrays[name] = holder
    buf = io.BytesIO()
    np.savez(buf, **arrays)  # type: ignore[arg-type]  # (numpy types **kwds as its flags)
    return buf.getvalue()


def export_actvh(root: str | Path) -> list[Path]:
    """Write the ``actvh`` layout below ``root/actvh``; return the files written."""
    root = Path(root)
    groups: dict[str, dict[str, list[RunSummary]]] = defaultdict(lambda: defaultdict(list))
    for run in find_runs(root):
        groups[group_name(run)][run.object].append(run)
    files = []
    for group, objects in sorted(groups.items()):
        tables: dict[str, dict] = {
            k: {} for k in ("jaccard_all", "chamfer_all", "jaccard_total", "chamfer_total")
        }
        for obj, runs in sorted(objects.items()):
            runs.sort(key=lambda r: r.seed)
            jaccard, chamfer, touches = _arrays(runs)
            path = root / "actvh" / group / f"{obj.replace(':', '_')}.npz"
            atomic_save_npz(
                path, jaccard=jaccard, chamfer=chamfer, seeds=np.array([r.seed for r in runs])
            )
            files.append(path)
            name = actvh_object_name(obj)
            key = experiment_key(touches, len(runs))
            jac_pct = [row * 100.0 for row in jaccard]
            cham_sum = [row * 2.0 for row in chamfer]  # Act-VH sums the two directions
            tables["jaccard_all"][name] = {key: jac_pct}
            tables["chamfer_all"][name] = {key: cham_sum}
            with np.errstate(all="ignore"):
                tables["jaccard_total"][name] = {key: _nan_reduce(np.nanmax, jac_pct)}
                tables["chamfer_total"][name] = {key: _nan_reduce(np.nanmin, cham_sum)}
        path = root / "actvh" / f"{group}.npz"
        atomic_write_bytes(path, _npz_bytes(**tables))
        files.append(path)
    return files


def _nan_reduce(fn: Callable[[np.ndarray], Any], rows: list[np.ndarray]) -> float:
    """``fn`` over all values, NaN when every value is NaN (no warning)."""
    values = np.concatenate([np.ravel(r) for r in rows]) if rows else np.array([np.nan])
    return float("nan") if np.all(np.isnan(values)) else float(fn(values))
