"""Atomic file writes, JSON encoding of numpy values, and the on-disk cache."""

from __future__ import annotations

import hashlib
import io
import json
import os
import tempfile
import warnings
import zipfile
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TypeVar

import numpy as np

from core.errors import ConfigError, WriteError

T = TypeVar("T")

#: What reading a damaged or stale cache entry can raise; such an entry is recomputed.
CACHE_READ_ERRORS: tuple[type[BaseException], ...] = (
    OSError,
    ValueError,
    KeyError,
    TypeError,
    EOFError,
    zipfile.BadZipFile,
)


def cache_dir() -> Path:
    """Folder for cached ground truths, views, hypotheses and decompositions.

    ``$TACTILE_GLANCES_CACHE`` if set, else ``$XDG_CACHE_HOME/tactile-glances``
    (``~/.cache/tactile-glances``). Created on first use. A leading ``~`` is the home folder
    (a quoted ``"~/cache"`` made a folder named ``~``), and a relative path is made absolute
    against the current folder, so worker processes started elsewhere share it.
    """
    env = os.environ.get("TACTILE_GLANCES_CACHE")
    if env:
        path, named = Path(env).expanduser().absolute(), f"TACTILE_GLANCES_CACHE={env}"
    else:
        base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
        path = Path(base) / "tactile-glances"
        named = f"the cache folder {path}"
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:  # a file there, no permission, a read-only disk
        why = "is a file" if path.is_file() else (exc.strerror or str(exc)).lower()
        raise ConfigError(
            f"{named}: {why}, expected a folder it can write (set TACTILE_GLANCES_CACHE to one)"
        ) from None
    return path


@dataclass(frozen=True)
class DiskCache:
    """One kind of cache entry under :func:`cache_dir`: ``cache_dir()/kind/<key><suffix>``.

    Entries are written atomically and read back through a caller's reader;
    an entry that cannot be read (truncated, from an older format) counts as a
    miss, so a corrupt cache is recomputed, never fatal.

    Attributes:
        kind: Sub-folder name (``"prepared"``, ``"coacd"``, ``"upper_bounds"``).
        suffix: File suffix including the dot (``".npz"``, ``".json"``).
        key_length: Characters of the key used in the file name (0: all).
    """

    kind: str
    suffix: str = ".npz"
    key_length: int = 0

    def path(self, key: str) -> Path:
        """The entry's file for ``key`` (it may not exist)."""
        name = key[: self.key_length] if self.key_length else key
        return cache_dir() / self.kind / f"{name}{self.suffix}"

    def load(self, key: str, read: Callable[[Path], T]) -> T | None:
        """``read(path)`` of the entry, or ``None`` if it is missing or unreadable."""
        path = self.path(key)
        if not path.is_file():
            return None
        try:
            return read(path)
        except CACHE_READ_ERRORS:
            return None

    def save_npz(self, key: str, **arrays: Any) -> Path:
        """Store arrays as the entry for ``key`` (atomic); return its path. An entry that
        cannot be written (a full disk) is a warning, not an error: it is computed again."""
        path = self.path(key)
        try:
            atomic_save_npz(path, **arrays)
        except WriteError as exc:
            _not_cached(exc)
        return path

    def save_json(self, key: str, obj: Any) -> Path:
        """Store a JSON value as the entry for ``key`` (atomic); return its path; as
        :meth:`save_npz` when it cannot be written."""
        path = self.path(key)
        try:
            atomic_write_json(path, obj)
        except WriteError as exc:
            _not_cached(exc)
        return path


def _not_cached(exc: WriteError) -> None:
    warnings.warn(f"not cached: {exc}; it will be computed again next time", stacklevel=3)


def content_key(*parts: Any) -> str:
    """A stable sha256 hex key over bytes, arrays and JSON-serialisable values."""
    h = hashlib.sha256()
    for part in parts:
        if isinstance(part, bytes | bytearray | memoryview):
            h.update(bytes(part))
        elif isinstance(part, np.ndarray):
            h.update(str(part.dtype).encode())
            h.update(str(part.shape).encode())
            h.update(np.ascontiguousarray(part).tobytes())
        else:
            h.update(json.dumps(part, sort_keys=True, default=str).encode())
        h.update(b"\x00")
    return h.hexdigest()


def _umask() -> int:
    """The process's umask (read by setting and restoring it)."""
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def atomic_write_bytes(path: str | os.PathLike, data: bytes) -> None:
    """Write ``data`` to ``path`` via a temporary file and rename: never half-written.

    Raises:
        WriteError: the disk is full, the place read-only or not permitted (one line naming
            ``path``; the file there before, if any, is left as it was).
    """
    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    except OSError as exc:
        raise WriteError(f"{path}: cannot write it ({exc.strerror or exc})") from exc
    try:
        os.fchmod(fd, 0o666 & ~_umask())  # mkstemp's 0600 -> what open() would have made
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException as exc:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        if isinstance(exc, OSError):  # ENOSPC, EROFS, EACCES ...: one line, not a traceback
            raise WriteError(f"{path}: cannot write it ({exc.strerror or exc})") from exc
        raise


def atomic_write_text(path: str | os.PathLike, text: str) -> None:
    atomic_write_bytes(path, text.encode("utf-8"))


def atomic_write_json(path: str | os.PathLike, obj: Any) -> None:
    atomic_write_text(path, json.dumps(obj, indent=2, sort_keys=False, default=json_default) + "\n")


def atomic_save_npz(path: str | os.PathLike, **arrays: Any) -> None:
    """``np.savez_compressed`` to ``path`` atomically."""
    buf = io.BytesIO()
    np.savez_compressed(buf, **arrays)
    atomic_write_bytes(path, buf.getvalue())


def json_default(o: Any) -> Any:
    """``json.dumps`` fallback for numpy scalars/arrays and paths."""
    if isinstance(o, np.integer):
        return int(o)
    if isinstance(o, np.floating):
        return float(o)
    if isinstance(o, np.bool_):
        return bool(o)
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, Path):
        return str(o)
    raise TypeError(f"not JSON serialisable: {type(o).__name__}")
