"""A finished run's beliefs after every touch, rebuilt from its files without running it.

A run folder holds the weights after every touch (``weights.npz``) and, per touch, the
contact, approach and whether its ``--warp`` moved the hypotheses (``touches.csv``). With
the run's inputs (its object and hypotheses, resolved as it resolved them, their SHA-256
checked) that is enough to rebuild the belief it held after each touch, bit for bit: the
prior's hypotheses, warped touch by touch (:func:`core.warp.warps_touch_by_touch`, the calls the
run made, in its order), with that touch's weights. :func:`run_beliefs` yields them;
:func:`projected_shapes` gives their projected shapes (``c >= 0.5``), from which any
per-touch measure of one's own can be computed (the Jaccard of each is the run's curve,
exactly: tested).
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from core.belief import Belief
from core.errors import ResultsError
from core.experiments.inputs import Inputs, Resolver
from core.experiments.like import check_same_inputs, config_like, recorded_config
from core.experiments.plots import strip_note, strip_touches, touch_strip
from core.experiments.results import OBSERVATIONS, TOUCHES, parse_vector, read_csv, read_summary
from core.metrics import jaccard as jaccard_index
from core.warp import warps_touch_by_touch

#: the weights file of a run folder
WEIGHTS = "weights.npz"


def run_resolver(folder: str | Path, changes: Mapping[str, Any] | None = None) -> Resolver:
    """The :class:`Resolver` of a run made like the one in ``folder`` (its recorded config
    with ``changes``: :func:`core.experiments.like.config_like`), its input files checked
    against the ones the run recorded (a one-line error when its mesh or hypotheses file
    changed since); ``resolver.config`` is the run's config."""
    recorded = recorded_config(folder)
    resolver = Resolver(config_like(folder, changes, recorded=recorded))
    check_same_inputs(folder, recorded, resolver.resolved())
    return resolver


def run_inputs(folder: str | Path) -> Inputs:
    """The inputs the run in ``folder`` ran on (:func:`run_resolver`)."""
    return run_resolver(folder, {"plots": False}).inputs()


def _arrays(path: Path, keys: tuple[str, ...], what: str) -> dict[str, NDArray[Any]]:
    """The arrays ``keys`` of the ``.npz`` file ``path``, else a one-line ResultsError naming
    the file and what is wrong with it (missing, not an ``.npz``, a key absent)."""
    try:
        with np.load(path, allow_pickle=False) as data:
            missing = [k for k in keys if k not in data.files]
            if missing:
                raise ResultsError(f"{path}: unreadable {what} (no {', '.join(missing)} in it)")
            return {k: np.asarray(data[k]) for k in keys}
    except FileNotFoundError:
        raise ResultsError(f"{path}: no such file (the run's {what})") from None
    except (OSError, ValueError, EOFError) as exc:  # not a zip: numpy says "pickled data"
        why = "not an .npz file" if "pickled" in str(exc) else str(exc)
        raise ResultsError(f"{path}: unreadable {what} ({why})") from None
    except TypeError:  # a .npy array, not an .npz archive: no context manager
        raise ResultsError(f"{path}: unreadable {what} (an .npy array, not an .npz)") from None


def _need_columns(rows: list[dict[str, str]], path: Path, names: tuple[str, ...]) -> None:
    """A one-line ResultsError when ``rows`` (of ``path``) lack one of the columns ``names``."""
    missing = [n for n in names if rows and n not in rows[0]]
    if missing:
        raise ResultsError(f"{path}: no column {', '.join(missing)} (not a run's touches.csv?)")


def run_beliefs(
    folder: str | Path,
    inputs: Inputs | None = None,
    rows: list[dict[str, str]] | None = None,
) -> Iterator[Belief]:
    """The belief of the run in ``folder`` before its first touch, then after each touch
    (``K + 1`` of them). ``inputs``: :func:`run_inputs` of the folder, and ``rows``: its
    ``touches.csv`` (:func:`core.experiments.results.read_csv`), when already read.

    Each belief is checked before it is given: its projected shape's Jaccard must be the one
    the run recorded after that touch (``summary.json``'s ``jaccard``), exactly, else a
    one-line :class:`ResultsError` (a run today's code does not rebuild from its files is
    never passed off as that run)."""
    path = Path(folder)
    recorded = recorded_config(path)
    curve = [float(j) for j in read_summary(path).get("jaccard", [])]
    inputs = run_inputs(path) if inputs is None else inputs
    weights = _arrays(path / WEIGHTS, ("weights",), "weights")["weights"]
    if rows is None:
        rows = read_csv(path / TOUCHES) if weights.shape[0] > 1 else []
    _need_columns(rows, path / TOUCHES, ("touch", "contact_voxel", "approach"))
    if weights.ndim != 2 or weights.shape[0] != len(rows) + 1:
        raise ResultsError(
            f"{path}: {weights.shape[0]} rows of weights ({WEIGHTS}) for {len(rows)} touches "
            f"({TOUCHES}), expected one more (the weights before the first touch)"
        )
    sigma, cap = float(recorded.get("warp", 0.0)), float(recorded.get("warp_cap", 1.0))
    keep = None if inputs.hidden is None else ~np.asarray(inputs.hidden, dtype=bool)
    mode = str(recorded.get("weights", "normalized"))
    contacts = [parse_vector(row["contact_voxel"], int) for row in rows]
    if not rows or "warped_hypotheses" in rows[0]:
        warped = [sigma > 0.0 and bool(row.get("warped_hypotheses", "")) for row in rows]
    else:  # written before the column: a touch warped when its update ran on a contact
        warped = [
            sigma > 0.0 and contact is not None and float(row.get("update_s") or 0.0) > 0.0
            for row, contact in zip(rows, contacts, strict=True)
        ]
    approaches = []
    for row, contact, did in zip(rows, contacts, warped, strict=True):
        approach = parse_vector(row["approach"])
        if approach is None and did and contact is not None:
            raise ResultsError(f"{path / TOUCHES}: touch {row['touch']} has no approach")
        approaches.append(np.zeros(3) if approach is None else approach)
    g = np.asarray(inputs.ground_truth, dtype=bool)

    def checked(belief: Belief, t: int) -> Belief:
        j = jaccard_index(belief.projected(), g)
        if t < len(curve) and j != curve[t]:
            raise ResultsError(
                f"{path}: today's code does not rebuild this run from its files (the replayed "
                f"Jaccard after touch {t} is {j:.6f}, the run recorded {curve[t]:.6f})"
            )
        return belief

    hypotheses = np.asarray(inputs.hypotheses, dtype=np.float32)
    belief = Belief(hypotheses, weights=weights[0], mode=mode)
    yield checked(belief, 0)
    touches = zip(contacts, approaches, warped, strict=True)
    replayed = warps_touch_by_touch(hypotheses, touches, sigma, cap, keep)
    for t, ((hypotheses, moved), w) in enumerate(zip(replayed, weights[1:], strict=True), 1):
        belief = Belief(hypotheses, weights=w, mode=mode) if moved else belief.with_weights(w)
        yield checked(belief, t)


def projected_shapes(folder: str | Path) -> list[NDArray[np.bool_]]:
    """The projected shape (R, R, R) bool of the run in ``folder`` before its first touch
    (index 0) and after each touch (index t)."""
    return [b.projected() for b in run_beliefs(folder)]


def strip_from_files(folder: str | Path, path: str | Path) -> Path:
    """Draw the film strip of the run in ``folder`` (:func:`core.experiments.plots.touch_strip`)
    from its files alone, into ``path``: the recorded run as it was, whatever today's code
    would do with the same options. Returns ``path``."""
    folder = Path(folder)
    inputs = run_inputs(folder)
    read = read_csv(folder / TOUCHES) if (folder / TOUCHES).is_file() else None
    beliefs = list(run_beliefs(folder, inputs, read))  # without the file: its own error
    rows = read or []
    shown = strip_touches(len(rows))
    shapes = {t: beliefs[t].projected() for t in shown}  # run_beliefs checked each one
    summary = read_summary(folder)
    recorded_curve = [float(j) for j in summary["jaccard"]]
    g = np.asarray(inputs.ground_truth, dtype=bool)
    obs = _arrays(folder / OBSERVATIONS, ("path_offsets", "path_voxels"), "observations")
    _need_columns(rows, folder / TOUCHES, ("start",))
    lines: dict[int, tuple[list[int], list[int] | None, bool]] = {}
    notes: dict[int, str] = {}
    for t, row in enumerate(rows, start=1):
        start = parse_vector(row["start"], int)
        contact = parse_vector(row["contact_voxel"], int)
        lo, hi = int(obs["path_offsets"][t - 1]), int(obs["path_offsets"][t])
        path_end = obs["path_voxels"][hi - 1].tolist() if hi > lo else None
        end = contact.tolist() if contact is not None else path_end
        if start is not None:
            lines[t] = (start.tolist(), end, contact is not None)
        effective = float(row.get("effective_hypotheses") or "nan")
        notes[t] = strip_note(row["outcome"], effective, row.get("repeat") == "True")
    recorded = summary["config"]
    touch_strip(
        path,
        g,
        shapes,
        recorded_curve,
        lines=lines,
        notes=notes,
        title=f"{inputs.obj.name}: the projected shape after each touch ({recorded.get('probe')} "
        f"{recorded.get('strategy')}, seed {recorded.get('seed')}; drawn from the run's files)",
    )
    return Path(path)


__all__ = [
    "WEIGHTS",
    "projected_shapes",
    "run_beliefs",
    "run_inputs",
    "run_resolver",
    "strip_from_files",
]
