"""tactile-glances core: the active shape-completion algorithm (numpy/scipy/trimesh only).

Nothing in this package imports mujoco or mink; the physical probe lives in ``sim``.
"""

from __future__ import annotations

__version__ = "0.1.0"

from core.errors import (  # noqa: E402
    ConfigError,
    GridError,
    GroundTruthError,
    HypothesisError,
    MeshError,
    ProbeError,
    ResultsError,
    TactileGlancesError,
    WeightError,
)
from core.grid import Grid  # noqa: E402
from core.observation import Observation, Outcome, Probe  # noqa: E402

__all__ = [
    "__version__",
    "ConfigError",
    "Grid",
    "GridError",
    "GroundTruthError",
    "HypothesisError",
    "MeshError",
    "Observation",
    "Outcome",
    "Probe",
    "ProbeError",
    "ResultsError",
    "TactileGlancesError",
    "WeightError",
]
