"""Draw the report's runs to look at: each named run again, as it ran, with its pictures.

``tactile-glances report DIR --looks LOOKS`` runs every run that the report's "Runs to look
at" names (:func:`core.experiments.look.named_runs`) again with its recorded options and
pictures on (:func:`core.experiments.like.config_like`), into ``LOOKS/<the run's folder below DIR>/``:
the same options and seed give the same touches, now with ``shape_touches.png`` and the other
pictures that a sweep's runs skip. A look already drawn is skipped (a finished run with the
same config), so drawing again costs nothing. A look whose Jaccard curve is not the named
run's (the code changed since that run) is drawn with a warning saying from which touch, and
beside it the named run's own film strip, from its files (``shape_touches_recorded.png``,
:func:`core.experiments.replay.strip_from_files`), where today's code rebuilds it.
"""

from __future__ import annotations

import sys
from pathlib import Path

from core.errors import ResultsError
from core.experiments.like import curve_differs
from core.experiments.look import named_runs
from core.experiments.replay import run_resolver, strip_from_files
from core.experiments.run import run_experiment
from core.experiments.summaries import find_runs

#: the film strip drawn from a named run's files when running it again gave another run
RECORDED_STRIP = "shape_touches_recorded.png"


def check_looks_folder(root: str | Path, looks: str | Path) -> Path:
    """``looks`` as a path, else a one-line :class:`ResultsError` when it lies inside the
    results folder ``root`` (its runs would be counted by the next report of ``root``) or
    is a file."""
    root_p, looks_p = Path(root).resolve(), Path(looks).resolve()
    if looks_p == root_p or root_p in looks_p.parents:
        raise ResultsError(
            f"--looks {looks}: inside {root}, whose next report would count its runs; "
            "choose a folder outside it"
        )
    if looks_p.exists() and not looks_p.is_dir():
        raise ResultsError(f"--looks {looks}: is a file, expected a folder")
    return Path(looks)


def _relative(folder: Path, root: str | Path) -> Path:
    """``folder`` below ``root`` (``runs/NAME`` of a sweep, ``mug/ideal`` of a compare
    folder): unique among the runs of one report, unlike the last part alone."""
    try:
        return folder.resolve().relative_to(Path(root).resolve())
    except ValueError:
        return Path(folder.name)


def draw_looks(root: str | Path, looks: str | Path, *, quiet: bool = True) -> list[Path]:
    """Run every run the report of ``root`` names again, with pictures, into
    ``looks/<its folder below root>``; returns the folders, in the report's order."""
    out = check_looks_folder(root, looks)
    folders: list[Path] = []
    for look in named_runs(find_runs(root)):
        folder = look.run.folder
        resolver = run_resolver(folder)
        target = out / _relative(folder, root)
        res = run_experiment(resolver.config, target, quiet=quiet, resolver=resolver)
        differs = curve_differs(folder, res.summary)
        if differs is not None:  # the code changed since the run: the look is another run
            print(f"tactile-glances report: warning: {differs}", file=sys.stderr)
            try:  # the recorded run's own strip, from its files, beside the new run's
                strip_from_files(folder, target / RECORDED_STRIP)
            except ResultsError as exc:
                print(f"tactile-glances report: warning: {exc}", file=sys.stderr)
        folders.append(target)
    return folders


def draw_looks_from_files(root: str | Path, looks: str | Path) -> list[Path]:
    """The film strip of every run the report of ``root`` names, drawn from its files alone
    (:func:`core.experiments.replay.strip_from_files`: no run made again, nothing simulated)
    into ``looks/<its folder below root>.png``; returns the pictures, in the report's order.
    A run that today's code no longer rebuilds from its files, or whose files are spoilt, is
    skipped with a one-line warning (its ResultsError) on stderr, and the others are drawn;
    when every named run is skipped, the first one's error is raised."""
    out = check_looks_folder(root, looks)
    pictures: list[Path] = []
    skipped: list[ResultsError] = []
    for look in named_runs(find_runs(root)):
        folder = look.run.folder
        target = out / f"{_relative(folder, root)}.png"  # the name may hold dots
        target.parent.mkdir(parents=True, exist_ok=True)
        try:
            pictures.append(strip_from_files(folder, target))
        except ResultsError as exc:
            skipped.append(exc)
    if skipped and not pictures:
        more = f" (and {len(skipped) - 1} more named runs not drawn)" if len(skipped) > 1 else ""
        raise ResultsError(f"{skipped[0]}{more}")
    for error in skipped:
        print(f"tactile-glances report: warning: not drawn: {error}", file=sys.stderr)
    return pictures


__all__ = ["RECORDED_STRIP", "check_looks_folder", "draw_looks", "draw_looks_from_files"]
