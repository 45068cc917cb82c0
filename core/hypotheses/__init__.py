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

from typing import TYPE_CHECKING

from core.hypotheses.files import HypothesisSet, load_hypotheses, save_hypotheses
from core.hypotheses.generator import (
    FAMILIES,
    FAMILY_WEIGHTS,
    GENERATOR_VERSION,
    PARAMS,
    generate_hypotheses,
)
from core.lazy import lazy_getattr

if TYPE_CHECKING:
    from core.pipeline import Prepared, prepare

#: Names that moved to another module; importable from here for one release.
_MOVED = {"Prepared": "core.pipeline", "prepare": "core.pipeline"}


#: the deprecated re-exports of :data:`_MOVED` (resolved on first use: no import cycle)
__getattr__ = lazy_getattr(__name__, _MOVED)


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
