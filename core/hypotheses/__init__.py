"""Shape hypotheses: the view-conditioned generator and hypothesis files.

* :mod:`core.hypotheses.generator`: :func:`generate_hypotheses` and its priors;
* :mod:`core.hypotheses.files`: :class:`HypothesisSet`, :func:`save_hypotheses`,
  :func:`load_hypotheses`.

The cached pipeline (:func:`prepare`, :class:`Prepared`) moved to
:mod:`core.pipeline`; importing it from ``core.hypotheses`` still works for one
release (deprecated: import it from :mod:`core.pipeline`). It is resolved on
first use, since :mod:`core.pipeline` itself imports the generator.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

from core.hypotheses.files import HypothesisSet, load_hypotheses, save_hypotheses
from core.hypotheses.generator import (
    FAMILIES,
    FAMILY_WEIGHTS,
    GENERATOR_VERSION,
    PARAMS,
    generate_hypotheses,
)

if TYPE_CHECKING:
    from core.pipeline import Prepared, prepare

#: Names that moved to another module; importable from here for one release.
_MOVED = {"Prepared": "core.pipeline", "prepare": "core.pipeline"}


def __getattr__(name: str) -> Any:
    """The deprecated re-exports of :data:`_MOVED`."""
    module = _MOVED.get(name)
    if module is None:
        raise AttributeError(f"module 'core.hypotheses' has no attribute {name!r}")
    return getattr(importlib.import_module(module), name)


__all__ = [
    "FAMILIES",
    "FAMILY_WEIGHTS",
    "GENERATOR_VERSION",
    "PARAMS",
    "HypothesisSet",
    "Prepared",
    "generate_hypotheses",
    "load_hypotheses",
    "prepare",
    "save_hypotheses",
]
