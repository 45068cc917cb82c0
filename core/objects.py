"""Objects: bundled meshes, any mesh file, and their metadata.

An :class:`ObjectMesh` is a watertight triangle mesh in its own coordinate
frame (metres) plus what the simulator needs to put it on a table.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

if TYPE_CHECKING:
    import trimesh


@dataclass
class ObjectMesh:
    """A ground-truth object.

    Attributes:
        name: Short name (bundled object name, or the mesh file's stem).
        mesh: Watertight ``trimesh.Trimesh`` in the object's own frame, metres.
        category: Free-text category ("mug", "bottle", "scan", ...).
        rest_pose: 4x4 transform from the object frame to the table frame (z up,
            table top at z = 0, object centred over x = y = 0) in which the object
            rests stably on the table.
        density: kg/m^3, used for a ``free`` object's mass.
        friction: Sliding friction coefficient against the table/fingertip.
        source: Where the mesh came from (file path, or "bundled:<name>").
        sha256: Hash of the mesh content (vertices + faces), for cache keys.
    """

    name: str
    mesh: trimesh.Trimesh
    category: str = "mesh"
    rest_pose: NDArray[np.float64] = field(default_factory=lambda: np.eye(4))
    density: float = 500.0
    friction: float = 0.8
    source: str = ""
    sha256: str = ""

    def __post_init__(self) -> None:
        self.rest_pose = np.asarray(self.rest_pose, dtype=float).reshape(4, 4)
        if not self.sha256:
            from core.io import content_key

            self.sha256 = content_key(
                np.asarray(self.mesh.vertices, dtype=np.float64),
                np.asarray(self.mesh.faces, dtype=np.int64),
            )

    @classmethod
    def from_trimesh(cls, mesh: trimesh.Trimesh, name: str = "mesh", **kwargs) -> ObjectMesh:
        """Wrap a mesh; the default rest pose keeps its orientation and puts its
        lowest point on the table (z = 0), centred over the origin in x, y."""
        if "rest_pose" not in kwargs:
            b = np.asarray(mesh.bounds, dtype=float)
            pose = np.eye(4)
            pose[:3, 3] = [-(b[0, 0] + b[1, 0]) / 2, -(b[0, 1] + b[1, 1]) / 2, -b[0, 2]]
            kwargs["rest_pose"] = pose
        return cls(name=name, mesh=mesh, **kwargs)
