"""Which code made a result: the installed versions of the numerical and simulator stack,
and the git commit of these sources (``versions()`` goes into every ``summary.json``)."""

from __future__ import annotations

import functools
import platform
import subprocess
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path

from core import __version__


@functools.cache
def _version(module: str) -> str | None:
    """The installed version of ``module``'s distribution, read once per process (parsing the
    metadata costs ~3 ms a package; a worker reports the packages it started with)."""
    try:
        try:
            return version(module)
        except PackageNotFoundError:
            mod = __import__(module)
            return str(getattr(mod, "__version__", None))
    except Exception:  # noqa: BLE001 - version probing must never fail a run
        return None


@functools.cache
def git_commit(path: str | Path | None = None) -> str | None:
    """The git commit of the source tree (``+dirty`` if tracked files differ from it), or None
    (no git, or these sources are not in the repository git finds there).

    Read once per process (cached): a long-lived worker reports the sources it
    started with, not a commit made while it ran.
    """
    here = Path(path) if path else Path(__file__).resolve().parent
    try:
        if path is None and not _tracked(here, Path(__file__).name):
            return None
        out = subprocess.run(
            ["git", "-C", str(here), "rev-parse", "HEAD"],
            capture_output=True,
            text=True,
            timeout=5,
            check=True,
        ).stdout.strip()
        dirty = subprocess.run(
            ["git", "-C", str(here), "diff", "--quiet", "HEAD", "--"],
            capture_output=True,
            timeout=5,
        ).returncode
    except (OSError, subprocess.SubprocessError):
        return None
    return (out + ("+dirty" if dirty == 1 else "")) or None


def _tracked(folder: Path, name: str) -> bool:
    """Whether the repository git finds at ``folder`` tracks its file ``name``: installed
    into a virtual environment inside another repository, these sources are not in it, and
    git would name that repository's commit as ours."""
    listed = subprocess.run(["git", "-C", str(folder), "ls-files", "--error-unmatch", "--", name],
                            capture_output=True, timeout=5)  # fmt: skip
    return listed.returncode == 0


def versions() -> dict[str, str | None]:
    """Versions of Python, the numerical stack, the simulator stack and this package."""
    out: dict[str, str | None] = {"python": platform.python_version()}
    for name in ("numpy", "scipy", "trimesh", "mujoco", "mink", "coacd"):
        out[name] = _version(name)
    # the optional extras' (None where not installed): learned prior, robot arms
    for name in ("onnxruntime", "dm-control", "gymnasium-robotics"):
        out[name] = _version(name)
    out["tactile-glances"] = __version__
    out["git_commit"] = git_commit()
    return out
