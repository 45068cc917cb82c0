"""Results files of a run: ``summary.json``, ``touches.csv``, and the folder rules.

A run's folder holds (a stable contract; outside scripts read these):

``summary.json``
    ``config`` (every option, resolved), ``versions``, ``seed``, ``jaccard``
    (list, index 0 = before any touch), ``jaccard_hidden`` (the same on the
    voxels the view did not observe; NaN without view masks), ``chamfer_mm``
    and ``fscore`` (lists like ``jaccard``) with ``fscore_threshold_mm``, ``upper_bounds`` (``best_single``,
    ``oracle_weights``, ``oracle_annealed``, ``oracle_starts``), ``outcomes`` (counts per outcome), ``global_entropy``
    (list like ``jaccard``), ``repeats`` (per touch, 1 where it repeated an earlier one,
    index 0 = touch 1) and ``effective_hypotheses`` (list like ``jaccard``: ``1 / sum(w_hat^2)``),
    ``timings`` (seconds), ``grid``, ``object`` and,
    for the physical probe, ``decomposition``. Written last: a folder with a
    ``summary.json`` holds a finished run.
``touches.csv``
    One row per touch with the columns :data:`TOUCH_COLUMNS` in that order,
    then :data:`EXTRA_COLUMNS`. Vectors (voxel indices, directions, points)
    are space-separated numbers in one cell (``"12 3 40"``); an empty cell
    means "not applicable" (no contact voxel after a miss; physical readings
    of the ideal probe). For the physical probe ``ideal_outcome_same_line``,
    ``ideal_contact_voxel_same_line`` and ``contact_distance_voxels`` give the
    ideal probe's outcome and contact voxel on the same line and the Euclidean
    distance (voxels) between the two contact voxels. ``jaccard_hidden`` is the
    Jaccard after the touch on the voxels the view did not observe;
    ``chosen_by`` the strategy that chose the line (``random`` where the run's
    strategy had nothing left to learn and fell back); ``chamfer_mm`` and
    ``fscore`` the projected shape's symmetric Chamfer distance (mm) to the
    ground-truth mesh surface and its F-score (definitions in
    :mod:`core.surface_metrics`; threshold in the summary); ``attempts`` the
    probe calls the touch took (retries after unreachable targets + 1),
    ``failure_reason`` why the last call did not make contact (physical probe),
    ``retry_reasons`` why each call before it was unreachable (`` | ``-separated),
    ``contact_normal`` the outward unit surface normal at the contact (object
    frame, from MuJoCo's contact frame; physical probe) and ``max_force`` the
    largest fingertip-object normal force during the touch (N); ``false_alarm``
    ``true`` where the (imperfect, ``--sensing`` / ``--force-noise``) detector fired
    with no fingertip-object contact; ``patch_occupied`` / ``patch_free`` the voxels
    a contact patch added (``--observation patch``); ``reset`` why a free object was
    put back after the touch; ``weights_moved`` the touch's largest weight change
    ``max |w_new - w_old|``, ``update_status`` how its update ended (``unchanged``,
    ``explained``, ``relaxed``, ``kept``: :class:`core.optimise.WeightUpdate`), ``repeat``
    ``true`` where its contact voxel is within 2 voxels (Chebyshev) of an earlier touch's
    with approaches less than 25 degrees apart (:mod:`core.audit`), ``target_observed``
    ``true`` where the target voxel is in the partial truth after the touch,
    ``effective_hypotheses`` ``1 / sum(w_hat^2)`` after the update and ``criterion`` the
    strategy's score of the chosen line (variance, bits, ...; NaN for random),
    ``warped_hypotheses`` how many hypotheses the touch's warp shifted (``--warp``; empty
    where nothing was warped: no contact, nothing new observed, or ``--warp 0``; the
    touches with a value are the ones :func:`core.warp.replay_warps` replays; files written
    before the column, 2026-12-22, warped on every contact whose update ran, ``update_s > 0``,
    which :func:`core.experiments.replay.run_beliefs` uses for them). Floats are written with
    ``repr`` so they round-trip
    exactly. Read them back with :func:`read_touches_csv` / :func:`parse_vector`.
``weights.npz``
    ``weights``: (K + 1, N) float64, the hypotheses' weights after each touch
    (row 0 = initial weights).
``observations.npz``
    The evidence given to the belief, per touch ``i`` (K touches): ``path_voxels``
    (P, 3) int64, all touches' path voxels (observed empty) concatenated, touch
    ``i``'s being rows ``path_offsets[i]:path_offsets[i + 1]`` (``path_offsets``
    (K + 1,)); ``contact_voxel`` (K, 3) int64, -1 where there was none;
    ``outcome`` (K,) str; ``contact_point`` (K, 3) object frame, metres, and
    ``contact_normal`` (K, 3) unit, NaN where not measured (no contact; the
    ideal probe's are its line's hit on the ground-truth mesh and that face's
    normal). With ``--observation patch``: ``patch_voxels`` / ``patch_offsets``
    (observed occupied) and ``free_voxels`` / ``free_offsets`` (observed empty),
    concatenated per touch like the path (empty for point observations).
``jaccard.png``, ``shape_touch0.png``, ``shape_final.png``
    Jaccard vs touch; the ground truth, combined and projected shapes before
    the first and after the last touch (touched voxels red, path voxels cyan).
``shape_touches.png``
    The film strip: the projected shape before the first touch and after each
    one (up to 16 columns, evenly spread beyond), seen from -x, -y and above as
    error X-rays (grey right, red projected only, blue missed; a pixel mixes
    the voxels along its view), each touch's line drawn in its column to its
    contact (x) or to where its observed path ended (o), with its Jaccard and
    effective hypotheses.
``progress.json``
    Written atomically after every touch while a run is going (config and the
    Jaccard curve so far); it marks the folder as belonging to that config.

A folder that holds a ``summary.json`` or ``progress.json`` with a different
config is never overwritten (:class:`core.errors.ResultsError` names the
folder and the differing keys).
"""

from __future__ import annotations

import csv
import io
import json
import math
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from core.errors import ResultsError
from core.experiments.config import DEFAULTS
from core.explore import TouchRecord
from core.io import atomic_save_npz, atomic_write_json, atomic_write_text, json_default
from core.versions import git_commit, versions  # noqa: F401  (where they were)

SUMMARY = "summary.json"
TOUCHES = "touches.csv"
PROGRESS = "progress.json"

#: The fixed leading columns of ``touches.csv`` (exact names and order).
TOUCH_COLUMNS: tuple[str, ...] = (
    "touch",
    "strategy",
    "probe",
    "outcome",
    "target",
    "approach",
    "contact_voxel",
    "n_path_voxels",
    "jaccard",
    "global_entropy",
    "select_s",
    "probe_s",
    "update_s",
    "contact_point",
    "force",
    "object_displacement_mm",
)
#: Columns appended after :data:`TOUCH_COLUMNS`.
EXTRA_COLUMNS: tuple[str, ...] = (
    "start",
    "retries",
    "conflicts",
    "object_rotation_deg",
    "sim_time_s",
    "wall_time_s",
    "retract_ok",
    "ideal_outcome_same_line",
    "ideal_contact_voxel_same_line",
    "contact_distance_voxels",
    "jaccard_hidden",
    "chosen_by",
    "chamfer_mm",
    "fscore",
    "attempts",
    "failure_reason",
    "contact_normal",
    "max_force",
    "false_alarm",
    "patch_occupied",
    "patch_free",
    "reset",
    "weights_moved",
    "update_status",
    "repeat",
    "target_observed",
    "effective_hypotheses",
    "criterion",
    "retry_reasons",
    "warped_hypotheses",
)
#: Columns that measure wall time and so differ between identical runs.
TIMING_COLUMNS: frozenset[str] = frozenset({"select_s", "probe_s", "update_s", "wall_time_s"})

#: Config keys that do not change a run's numbers (ignored when comparing configs).
NON_RESULT_KEYS: frozenset[str] = frozenset({"snapshots", "plots", "video", "bounds"})

#: Options added after results files existed whose defaults reproduce the runs made before
#: them: a config without one of them means it at its default (so older run folders and
#: sweeps stay valid and resumable), and at its default it does not enter a run's key.
COMPATIBLE_DEFAULTS: frozenset[str] = frozenset({
    "observation", "patch_radius", "sensing", "force_noise", "detector", "cusum_drift",
    "latency_steps", "filter_steps", "fk_offset_mm", "encoder_noise_deg", "prior", "arm",
    "arm_mjcf", "table", "evidence_step", "warp_cap", "path_filter_steps",
})  # fmt: skip


#: Options added after results files existed whose default is *not* what the runs before them
#: did: a config without the key means the value here (the runs before ``score`` existed all
#: used the thesis's target rule). At that value the option does not enter a run's key, so
#: sweeps from before it stay resumable.
LEGACY_VALUES: dict[str, Any] = {
    "score": "target",
    # the hypotheses stayed as the prior made them before --warp
    "warp": 0.0,
    # the physical fingertip's motion before it was an option: 40 mm/s, an IK waypoint a mm
    "approach_speed": 0.04,
    "waypoint_spacing": 0.001,
}

#: Options that change only the physical probe's runs: an ideal run's key and the comparison
#: of two configs of ideal runs leave them out (so ideal runs and ideal-only sweeps from before
#: they existed stay finished and resumable whatever they are set to).
PHYSICAL_ONLY_KEYS: frozenset[str] = frozenset({"approach_speed", "waypoint_spacing"})


def compatible_value(key: str) -> Any:
    """What a config lacking ``key`` meant: its legacy value, else its default."""
    return LEGACY_VALUES.get(key, DEFAULTS.get(key))


def with_compatible_defaults(config: Mapping[str, Any]) -> dict[str, Any]:
    """``config`` with every :data:`COMPATIBLE_DEFAULTS` / :data:`LEGACY_VALUES` key it
    lacks set to what its absence meant."""
    out = dict(config)
    for key in COMPATIBLE_DEFAULTS | set(LEGACY_VALUES):
        out.setdefault(key, compatible_value(key))
    return out


# ---------------------------------------------------------------------- cells
def format_cell(value: Any) -> str:
    """One CSV cell: vectors space-separated, floats via ``repr``, ``None`` empty."""
    if value is None:
        return ""
    if isinstance(value, str):
        return value
    if isinstance(value, bool | np.bool_):
        return "true" if value else "false"
    if isinstance(value, np.ndarray | list | tuple):
        return " ".join(format_cell(v) for v in np.asarray(value).reshape(-1).tolist())
    if isinstance(value, int | np.integer):
        return str(int(value))
    if isinstance(value, float | np.floating):
        f = float(value)
        return repr(f) if math.isfinite(f) else ("nan" if math.isnan(f) else repr(f))
    return str(value)


def parse_vector(cell: str, dtype: type = float) -> np.ndarray | None:
    """Inverse of :func:`format_cell` for vectors: ``"1 2 3"`` -> array; ``""`` -> None."""
    cell = cell.strip()
    if not cell:
        return None
    return np.array([dtype(float(x)) for x in cell.split()], dtype=dtype)


# ---------------------------------------------------------------------- touches.csv
def touch_row(record: TouchRecord) -> dict[str, str]:
    """The ``touches.csv`` row of one :class:`core.explore.TouchRecord`."""
    extras: Mapping[str, Any] = record.extras
    values: dict[str, Any] = {
        "touch": record.touch,
        "strategy": record.strategy,
        "probe": record.probe,
        "outcome": str(record.outcome),
        "target": record.target,
        "approach": record.approach,
        "contact_voxel": record.contact_voxel,
        "n_path_voxels": record.n_path_voxels,
        "jaccard": record.jaccard,
        "global_entropy": record.global_entropy,
        "select_s": record.select_s,
        "probe_s": record.probe_s,
        "update_s": record.update_s,
        "contact_point": extras.get("contact_point"),
        "force": extras.get("force"),
        "object_displacement_mm": extras.get("object_displacement_mm"),
        "start": record.start,
        "retries": record.retries,
        "conflicts": record.conflicts,
        "object_rotation_deg": extras.get("object_rotation_deg"),
        "sim_time_s": extras.get("sim_time_s"),
        "wall_time_s": extras.get("wall_time_s"),
        "retract_ok": extras.get("retract_ok"),
        "jaccard_hidden": record.jaccard_hidden,
        "chosen_by": record.chosen_by,
        "chamfer_mm": record.chamfer_mm,
        "fscore": record.fscore,
        "attempts": record.retries + 1,
        "failure_reason": extras.get("reason"),
        "contact_normal": extras.get("contact_normal"),
        "max_force": extras.get("max_tip_force_N"),
        "false_alarm": extras.get("false_alarm"),
        "patch_occupied": extras.get("patch_occupied"),
        "patch_free": extras.get("patch_free"),
        "reset": extras.get("reset"),
        "weights_moved": record.weights_moved,
        "update_status": record.update_status,
        "repeat": record.repeat,
        "target_observed": record.target_observed,
        "effective_hypotheses": record.effective_hypotheses,
        "criterion": record.score,
        "retry_reasons": " | ".join(extras.get("retry_reasons", [])) or None,
        "warped_hypotheses": extras.get("warped_hypotheses"),
    }
    return {k: format_cell(v) for k, v in values.items()}


def csv_text(rows: Iterable[Mapping[str, Any]], columns: Sequence[str]) -> str:
    """Rows as CSV text with a header, in ``columns`` order (missing cells empty)."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(columns)
    for row in rows:
        w.writerow([format_cell(row.get(c)) for c in columns])
    return buf.getvalue()


def write_csv(path: str | Path, rows: Iterable[Mapping[str, Any]], columns: Sequence[str]) -> None:
    """Write rows atomically as CSV."""
    atomic_write_text(path, csv_text(rows, columns))


def write_touches_csv(
    path: str | Path,
    records: Iterable[TouchRecord],
    same_line: Sequence[Mapping[str, Any]] | None = None,
) -> None:
    """Write ``touches.csv`` for a list of touch records.

    ``same_line[i]`` (physical probe) adds the ideal probe's outcome and contact
    voxel on touch ``i``'s line and the contact-voxel distance (voxels).
    """
    rows = [touch_row(r) for r in records]
    if same_line is not None:
        for row, extra in zip(rows, same_line, strict=True):
            row.update({k: format_cell(v) for k, v in extra.items()})
    write_csv(path, rows, TOUCH_COLUMNS + EXTRA_COLUMNS)


def read_csv(path: str | Path) -> list[dict[str, str]]:
    """Read a CSV file written here into a list of ``{column: cell}``."""
    path = Path(path)
    if not path.is_file():
        raise ResultsError(f"{path}: no such results file")
    try:
        with path.open(newline="") as f:
            reader = csv.DictReader(f)
            rows = list(reader)
            width = len(reader.fieldnames or [])
    except (OSError, UnicodeDecodeError, csv.Error) as exc:
        raise ResultsError(f"{path}: unreadable results file ({exc})") from None
    for line, row in enumerate(rows, start=2):
        extra = row.pop(None, None)
        cells = sum(v is not None for v in row.values()) + len(extra or [])
        if cells != width:  # a cut or edited file: never read as empty cells
            raise ResultsError(f"{path}: row {line} has {cells} cells, expected {width}")
    return rows


read_touches_csv = read_csv


# ---------------------------------------------------------------------- observations.npz
OBSERVATIONS = "observations.npz"


def write_observations(path: str | Path, records: Sequence[TouchRecord]) -> None:
    """``observations.npz``: the evidence each touch gave the belief (format in the module doc)."""
    paths, patches, frees, contact, outcome = [], [], [], [], []
    none = np.zeros((0, 3), np.int64)
    points = np.full((len(records), 3), np.nan)
    normals = np.full((len(records), 3), np.nan)
    for i, r in enumerate(records):
        obs = r.observation
        paths.append(none if obs is None else obs.path_voxels)
        patches.append(none if obs is None else obs.patch_voxels)
        frees.append(none if obs is None else obs.free_voxels)
        cv = None if obs is None else obs.contact_voxel
        contact.append(np.full(3, -1, np.int64) if cv is None else np.asarray(cv, np.int64))
        outcome.append(str(r.outcome))
        for key, out in (("contact_point", points), ("contact_normal", normals)):
            if r.extras.get(key) is not None:
                out[i] = np.asarray(r.extras[key], dtype=float)

    def joined(parts: list[NDArray[np.int64]]) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
        offsets = np.concatenate([[0], np.cumsum([len(p) for p in parts])]).astype(np.int64)
        return (np.concatenate(parts).astype(np.int64) if parts else none), offsets

    path_voxels, path_offsets = joined(paths)
    patch_voxels, patch_offsets = joined(patches)
    free_voxels, free_offsets = joined(frees)
    atomic_save_npz(
        path,
        path_voxels=path_voxels,
        path_offsets=path_offsets,
        patch_voxels=patch_voxels,
        patch_offsets=patch_offsets,
        free_voxels=free_voxels,
        free_offsets=free_offsets,
        contact_voxel=np.array(contact, dtype=np.int64).reshape(-1, 3),
        outcome=np.array(outcome, dtype=str),
        contact_point=points,
        contact_normal=normals,
    )


# ---------------------------------------------------------------------- summary.json
def read_summary(folder: str | Path) -> dict[str, Any]:
    """``folder/summary.json`` as a dict; ResultsError if absent or malformed."""
    path = Path(folder) / SUMMARY
    if not path.is_file():
        raise ResultsError(f"{path}: no such results file (is {folder} a finished run?)")
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError) as exc:
        raise ResultsError(f"{path}: not valid JSON ({exc})") from exc
    if not isinstance(data, dict) or "config" not in data or "jaccard" not in data:
        raise ResultsError(f"{path}: expected a run summary with 'config' and 'jaccard'")
    return data


def write_summary(folder: str | Path, summary: Mapping[str, Any]) -> None:
    atomic_write_json(Path(folder) / SUMMARY, dict(summary))


def write_progress(folder: str | Path, config: Mapping[str, Any], **state: Any) -> None:
    atomic_write_json(Path(folder) / PROGRESS, {"config": dict(config), **state})


def clear_progress(folder: str | Path) -> None:
    try:
        (Path(folder) / PROGRESS).unlink()
    except FileNotFoundError:
        pass


def _normalise(value: Any) -> Any:
    """JSON round-trip so tuples/lists and numpy scalars compare equal."""
    return json.loads(json.dumps(value, default=json_default))


def config_diff(
    a: Mapping[str, Any], b: Mapping[str, Any], *, physical: bool | None = None
) -> list[str]:
    """Keys whose values differ between two configs (ignoring :data:`NON_RESULT_KEYS`, and
    :data:`PHYSICAL_ONLY_KEYS` unless ``physical``; by default, unless either config's
    probe is the physical one)."""
    if physical is None:
        physical = "physical" in (str(a.get("probe")), str(b.get("probe")))
    a, b = _normalise(with_compatible_defaults(a)), _normalise(with_compatible_defaults(b))
    ignored = NON_RESULT_KEYS | (frozenset() if physical else PHYSICAL_ONLY_KEYS)
    keys = sorted((set(a) | set(b)) - ignored)
    return [k for k in keys if a.get(k) != b.get(k)]
