"""Who may write into a results folder: the checks before a run, compare or sweep starts
(:func:`claim_folder`) and the marker it holds while it works (:func:`holding`)."""

from __future__ import annotations

import contextlib
import json
import os
import platform
import time
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import Any

from core.errors import ResultsError
from core.experiments.results import PROGRESS, SUMMARY, compatible_value, config_diff

#: a sweep folder's grid and its index of runs
SWEEP_JSON = "sweep.json"
RUNS_CSV = "runs.csv"

#: the marker a run or sweep holds in its folder while it works (pid, host, start time)
CLAIM = ".claim"


@contextlib.contextmanager
def holding(folder: str | Path) -> Iterator[Path]:
    """Hold ``folder`` for one run or sweep: create it and its :data:`CLAIM` marker
    atomically (``O_EXCL``), so a second run started into it refuses while this one works;
    a marker left by a process that no longer runs (on this host) is taken over. The marker
    goes when the block ends, and so does the folder if the block made it and left it
    empty (a run that failed on its inputs leaves nothing behind).

    Raises:
        ResultsError: another live process holds it, or the folder cannot be written (a
            read-only place, a path under a file, a name too long), in one line.
    """
    folder = Path(folder)
    marker = folder / CLAIM
    me = {"pid": os.getpid(), "host": platform.node(), "started": time.time()}
    try:
        made = not folder.exists()  # a folder this run made and left empty is removed
        folder.mkdir(parents=True, exist_ok=True)
        for _ in range(2):
            try:
                fd = os.open(marker, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o666)
            except FileExistsError:
                other = _claim_holder(marker)
                if other is not None:
                    elsewhere = other["host"] not in ("?", platform.node())
                    raise ResultsError(
                        f"{folder} is in use by another run or sweep (pid {other['pid']} on "
                        f"{other['host']}); wait for it or choose another --out"
                        + (
                            f" (if it no longer runs on {other['host']}, remove {marker})"
                            if elsewhere
                            else ""
                        )  # fmt: skip
                    ) from None
                marker.unlink(missing_ok=True)  # stale: its process is gone
                continue
            with os.fdopen(fd, "w") as f:
                json.dump(me, f)
            break
    except OSError as exc:
        raise ResultsError(
            f"{folder}: cannot write results there ({exc.strerror or exc})"
        ) from None
    try:
        yield folder
    finally:
        try:
            if json.loads(marker.read_text()).get("pid") == me["pid"]:
                marker.unlink()
            if made and not any(folder.iterdir()):  # failed before writing anything
                folder.rmdir()
        except (OSError, ValueError, AttributeError):
            pass


def read_sweep_json(path: Path, root: Path) -> dict[str, Any]:
    """A sweep's ``sweep.json`` at ``path`` as a dict whose ``spec`` (and its ``base``) are
    tables, else a one-line :class:`ResultsError`: the folder ``root`` is never overwritten."""
    try:
        existing = json.loads(path.read_text())
    except (OSError, ValueError) as exc:
        why = str(exc)
    else:
        spec = existing.get("spec") if isinstance(existing, dict) else None
        if isinstance(spec, dict) and isinstance(spec.get("base", {}), dict):
            return existing
        why = "no 'spec' table"
    raise ResultsError(
        f"{path}: not a sweep's file ({why}); not overwriting {root} (move it away to sweep there)"
    )


def _was(existing: Mapping[str, Any], key: str) -> str:
    """``existing[key]`` for a message; an absent key as what its absence means."""
    if key in existing:
        return repr(existing[key])
    return f"{compatible_value(key)!r} (not recorded: a run from before the option)"


def _claim_holder(marker: Path) -> dict[str, Any] | None:
    """The live process holding ``marker`` (its contents), or None if it is stale."""
    try:
        other = json.loads(marker.read_text())
        pid, host = int(other["pid"]), str(other["host"])
    except (OSError, ValueError, KeyError, TypeError, AttributeError):
        # half-written by a process starting this instant, or damaged: treat a fresh one as live
        try:
            fresh = time.time() - marker.stat().st_mtime < 5.0
        except OSError:
            return None
        return {"pid": "?", "host": "?"} if fresh else None
    if host != platform.node():
        return other  # another machine's process: cannot tell, so it holds it
    if pid == os.getpid():
        return None
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return None
    except PermissionError:
        return other
    return other


def usable_folder(folder: Path) -> bool:
    """Whether ``folder`` exists (as a folder); a :class:`ResultsError` in one line when it
    cannot be one (a file, a name too long, a path through a file)."""
    try:
        exists, is_dir = folder.exists(), folder.is_dir()
    except OSError as exc:  # a name too long, a path through a file ...
        raise ResultsError(
            f"{folder}: cannot write results there ({exc.strerror or exc})"
        ) from None
    if exists and not is_dir:
        raise ResultsError(f"{folder}: exists and is not a folder")
    return is_dir


def check_sweep_root(root: Path) -> None:
    """A one-line :class:`ResultsError` when ``root`` cannot hold a sweep: a file, a run's
    folder, or (with no :data:`SWEEP_JSON` in it yet) a :data:`RUNS_CSV` that the sweep's
    index would replace (a user's own, say)."""
    usable_folder(root)
    for name in (SUMMARY, PROGRESS):
        if (root / name).is_file():
            raise ResultsError(
                f"{root} is a run folder ({name}); a sweep needs a folder of its own"
            )
    if (root / RUNS_CSV).exists() and not (root / SWEEP_JSON).is_file():
        raise ResultsError(
            f"{root / RUNS_CSV}: not a sweep's index (no {SWEEP_JSON} beside it); not "
            "overwriting it: choose another --out or move it away"
        )


def claim_folder(folder: str | Path, config: Mapping[str, Any], force: bool = False) -> bool:
    """Check that ``folder`` may receive the run ``config``.

    Returns True when the folder already holds this run finished (nothing to
    do, unless ``force``), False when the run should be (re)computed there.

    Raises:
        ResultsError: the folder holds a run (finished or in progress) with a
            different config; the message names the folder and the keys.
    """
    folder = Path(folder)
    if usable_folder(folder):
        if (folder / "sweep.json").exists():
            raise ResultsError(
                f"{folder} is a sweep folder; a run or compare needs a folder of its own"
            )
        # a folder with anything in it is a run's only if a run left its marks there
        ours = any((folder / n).is_file() for n in (SUMMARY, PROGRESS, CLAIM))
        entries = sorted(p.name for p in folder.iterdir())
        if entries and not ours:
            raise ResultsError(
                f"{folder} holds files that are not a run's ({', '.join(entries[:4])}"
                f"{', ...' if len(entries) > 4 else ''}); not touching them: choose another --out"
            )
    for name in (SUMMARY, PROGRESS):
        path = folder / name
        if not path.is_file():
            continue
        try:
            existing = json.loads(path.read_text()).get("config")
        except (OSError, ValueError, AttributeError) as exc:
            raise ResultsError(
                f"{path}: unreadable results file ({exc}); not overwriting {folder} "
                "(move it away to run it again)"
            ) from exc
        if not isinstance(existing, dict):
            raise ResultsError(
                f"{path}: has no 'config'; not overwriting {folder} (move it away to run it again)"
            )
        diff = config_diff(existing, config)
        if diff:
            shown = ", ".join(
                f"{k}: {_was(existing, k)} -> {dict(config).get(k)!r}" for k in diff[:4]
            )
            more = f" (+{len(diff) - 4} more)" if len(diff) > 4 else ""
            raise ResultsError(
                f"{folder} holds a run with a different config ({shown}{more}); "
                "choose another --out or remove it"
            )
        if name == SUMMARY and not force:
            return True
    return False


#: what the report files ``report`` writes begin with (a file there that does not is a user's)
REPORT_STARTS = {
    "report.md": "# tactile-glances report",
    "report.csv": "probe,weights,",
    "report_paired.csv": "comparison,",
}


def check_report_files(folder: str | Path) -> None:
    """A one-line :class:`ResultsError` when ``folder`` holds a ``report.md``,
    ``report.csv`` or ``report_paired.csv`` that a report did not write (a user's notes,
    say), which writing the report would replace."""
    for name, start in REPORT_STARTS.items():
        path = Path(folder) / name
        if not path.is_file():
            continue
        try:
            with path.open("rb") as f:
                head = f.read(len(start)).decode("utf-8", errors="replace")
        except OSError as exc:
            raise ResultsError(f"{path}: unreadable ({exc.strerror or exc})") from None
        if head != start:
            raise ResultsError(
                f"{path}: not a report this command wrote; not overwriting it (move it away)"
            )
