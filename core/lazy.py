"""Module attributes resolved on first use (lazy exports and names that moved)."""

from __future__ import annotations

import importlib
from collections.abc import Callable, Mapping
from typing import Any


def lazy_getattr(
    module: str, sources: Mapping[str, str], namespace: dict[str, Any] | None = None
) -> Callable[[str], Any]:
    """A module-level ``__getattr__`` that imports ``sources[name]`` and returns its ``name``.

    Args:
        module: The module's name, for the ``AttributeError`` of unknown names.
        sources: Attribute name -> module that defines it.
        namespace: The module's ``globals()`` to cache each resolved value in
            (later lookups skip ``__getattr__``), or ``None`` not to cache.
    """

    def __getattr__(name: str) -> Any:
        source = sources.get(name)
        if source is None:
            raise AttributeError(f"module {module!r} has no attribute {name!r}")
        value = getattr(importlib.import_module(source), name)
        if namespace is not None:
            namespace[name] = value
        return value

    return __getattr__
