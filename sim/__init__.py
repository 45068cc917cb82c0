"""tactile-glances sim: the MuJoCo side (coacd decomposition, scene, arm + mink IK, physical probe).

The only package that imports mujoco or mink. The public names are loaded
lazily (``sim.PhysicalProbe``, ``sim.decompose``, ``sim.build_scene``, ...), so
``import sim`` alone stays cheap (the coacd child process imports this package).
"""

from __future__ import annotations

from importlib import import_module
from typing import Any

from sim.gl_setting import check_mujoco_gl

# before any module of this package imports MuJoCo, which refuses a bad MUJOCO_GL with a bare
# RuntimeError on import: the same rule, as a one-line ProbeError (sim.gl_setting)
check_mujoco_gl()

_EXPORTS = {
    "Decomposition": "sim.decompose",
    "decompose": "sim.decompose",
    "Scene": "sim.scene",
    "build_scene": "sim.scene",
    "ArmIK": "sim.arm",
    "PhysicalProbe": "sim.probe",
    "path_voxels": "sim.evidence",
    "Driver": "sim.drivers",
    "make_driver": "sim.drivers",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str) -> Any:
    if name in _EXPORTS:
        return getattr(import_module(_EXPORTS[name]), name)
    raise AttributeError(f"module 'sim' has no attribute {name!r}")
