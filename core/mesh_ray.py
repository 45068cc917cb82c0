"""Where a touch line first meets the ground-truth mesh, and the mesh's normal there.

The ideal probe observes voxels; with a :class:`MeshRay` it also reports the
exact contact point and outward face normal on the mesh (object frame), as
the physical probe does from MuJoCo's contacts, so a contact patch
(:mod:`core.patch`) can be built the same way for both probes. It also gives
the nearest face normal at any point, the reference for checking the
physical probe's contact normals.
"""

from __future__ import annotations

import hashlib
from collections import OrderedDict
from dataclasses import dataclass

import numpy as np
import trimesh
from numpy.typing import ArrayLike, NDArray
from trimesh.ray.ray_triangle import RayMeshIntersector

from core.grid import Grid


@dataclass(frozen=True)
class MeshHit:
    """A line's first intersection with the mesh (object frame).

    Attributes:
        point: (3,) metres.
        normal: (3,) unit face normal, turned to face the incoming line (outward
            for a well-oriented mesh entered from outside).
        distance: Metres along the line from its origin.
        face: Index of the face hit.
    """

    point: NDArray[np.float64]
    normal: NDArray[np.float64]
    distance: float
    face: int


#: ray intersectors by mesh content, newest last: the runs of one object in a process build its
#: ray tree once (about 0.1 s for a 16k-face scan, then 0.6 ms a query); at most this many kept
_INTERSECTORS: OrderedDict[str, RayMeshIntersector] = OrderedDict()
INTERSECTORS_KEPT = 8


def intersector(mesh: trimesh.Trimesh) -> RayMeshIntersector:
    """A ray intersector of ``mesh`` as it is now (of a copy, shared by every mesh with the
    same vertices and faces in this process: a pure memo of the geometry, so the same
    answers; a mesh changed afterwards is a new geometry)."""
    v = np.ascontiguousarray(mesh.vertices, dtype=np.float64)
    f = np.ascontiguousarray(mesh.faces, dtype=np.int64)
    key = hashlib.sha1(v.tobytes() + f.tobytes() + bytes(str(v.shape + f.shape), "ascii"))
    k = key.hexdigest()
    found = _INTERSECTORS.get(k)
    if found is None:
        found = RayMeshIntersector(trimesh.Trimesh(v.copy(), f.copy(), process=False))
        _INTERSECTORS[k] = found
        while len(_INTERSECTORS) > INTERSECTORS_KEPT:
            _INTERSECTORS.popitem(last=False)
    else:
        _INTERSECTORS.move_to_end(k)
    return found


class MeshRay:
    """Exact ray casts against a triangle mesh (trimesh's pure-numpy intersector).

    Args:
        mesh: The ground-truth mesh, object frame, metres.
        grid: The run's grid, to take lines in continuous voxel coordinates.
    """

    def __init__(self, mesh: trimesh.Trimesh, grid: Grid) -> None:
        self.mesh = mesh
        self.grid = grid
        self._ray = intersector(mesh)

    def first_hit(self, origin: ArrayLike, direction: ArrayLike) -> MeshHit | None:
        """The first hit of the half-line ``origin + t * direction`` (t > 0, object frame, m)."""
        o = np.asarray(origin, dtype=float).reshape(1, 3)
        d = np.asarray(direction, dtype=float).reshape(1, 3)
        d = d / np.linalg.norm(d)
        locations, _, faces = self._ray.intersects_location(o, d, multiple_hits=True)
        if len(faces) == 0:
            return None
        t = (locations - o) @ d[0]
        ahead = np.flatnonzero(t > 1e-9)
        if ahead.size == 0:
            return None
        k = int(ahead[np.argmin(t[ahead])])
        normal = np.asarray(self.mesh.face_normals[faces[k]], dtype=float)
        if normal @ d[0] > 0:  # a face seen from behind: turn it to face the line
            normal = -normal
        return MeshHit(np.asarray(locations[k], dtype=float), normal, float(t[k]), int(faces[k]))

    def first_hit_voxel_line(self, entry: ArrayLike, direction: ArrayLike) -> MeshHit | None:
        """:meth:`first_hit` for a line in continuous voxel coordinates (entry point, direction)."""
        return self.first_hit(self.grid.from_voxel_coords(entry), direction)

    def face_normals_at(self, points: ArrayLike) -> NDArray[np.float64]:
        """(M, 3) unit normals of the faces nearest to ``points`` (M, 3), object frame, m."""
        p = np.asarray(points, dtype=float).reshape(-1, 3)
        if p.shape[0] == 0:
            return np.zeros((0, 3))
        _, _, faces = trimesh.proximity.closest_point(self.mesh, p)
        return np.asarray(self.mesh.face_normals[faces], dtype=float)
