"""Convex decomposition of a ground-truth mesh with coacd, isolated and cached.

MuJoCo collides a mesh geom as its convex hull, so a concave object must be
split into convex parts before it goes into the scene. coacd (Wei et al.,
SIGGRAPH 2022) does that; it takes seconds on a small mesh and 3-33 s on an
8k-face scan here (the 12 YCB scans, 2 busy cores), can crash (it is C++ behind ctypes) and occasionally runs very
long. So:

* it runs in a **child process** (``python -m sim._coacd_worker``) with a time
  limit; a crash, a hang past ``timeout_s`` or an empty result falls back to
  the mesh's **convex hull**, with ``fallback=True`` and a ``reason`` that the
  results record (never silent);
* successful decompositions are **cached on disk** under
  ``core.io.cache_dir()/coacd/`` keyed by the mesh content, the coacd
  parameters and the coacd version, so the second run of an object takes no
  decomposition time (``cache_hit=True``). Fallbacks are not cached: the next
  run tries again (perhaps with a longer time limit).

Parts are in the mesh's own frame (metres). Degenerate parts (fewer than four
vertices, flat, or with a negligible volume) are dropped.

Defaults (``bench/bench_sim.py --decomposition-table``): coacd's own threshold
0.05 with ``mcts_iterations=100`` and ``resolution=1000`` (coacd: 150, 2000)
took 220 s in all for the 12 YCB scans against 338 s for coacd's defaults,
worst 33 s against 54 s, with the same number of parts and the same fidelity
(outer-surface-to-mesh 95th percentile within 0.2 mm). A threshold of 0.065 or
0.08 is no faster on the slowest scans and up to doubles that distance (to
4-5 mm on the scissors, clamp, bowl, banana); ``max_convex_hull=32`` is slower
(coacd's merge pass) and bridges concavities.
"""

from __future__ import annotations

import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from importlib import metadata
from pathlib import Path
from typing import Any

import numpy as np
import trimesh
from numpy.typing import NDArray
from scipy.spatial import cKDTree

from core.errors import ConfigError, MeshError
from core.io import DiskCache, content_key

#: Parts whose volume is below this fraction of the whole mesh's volume are dropped.
MIN_PART_VOLUME_FRACTION = 1e-5

#: Successful decompositions: ``cache_dir()/coacd/<sha256 key>.npz``.
CACHE = DiskCache("coacd", ".npz")

_RawPart = tuple[NDArray[np.float64], NDArray[np.int64]]


@dataclass
class Decomposition:
    """The convex parts of a mesh, and how they were obtained.

    Attributes:
        parts: Convex ``trimesh.Trimesh`` parts in the mesh's frame, metres.
        fallback: True when coacd failed and ``parts`` is the convex hull.
        reason: Why the fallback was taken ("" when coacd succeeded), or
            notes such as dropped degenerate parts.
        seconds: Wall seconds spent obtaining the parts in this call (a cache
            hit takes only the time to read the file).
        cache_hit: True when the parts were read from the on-disk cache.
        params: The coacd parameters used (JSON-serialisable).
    """

    parts: list[trimesh.Trimesh]
    fallback: bool
    reason: str
    seconds: float
    cache_hit: bool
    params: dict[str, Any] = field(default_factory=dict)

    @property
    def n_parts(self) -> int:
        return len(self.parts)

    def summary(self) -> dict[str, Any]:
        """JSON-serialisable record for results files."""
        return {
            "n_parts": self.n_parts,
            "fallback": self.fallback,
            "reason": self.reason,
            "seconds": self.seconds,
            "cache_hit": self.cache_hit,
            "params": dict(self.params),
        }


def coacd_version() -> str:
    try:
        return metadata.version("coacd")
    except metadata.PackageNotFoundError:  # pragma: no cover - coacd is a dependency
        return "unknown"


def decompose(
    mesh: trimesh.Trimesh,
    *,
    threshold: float = 0.05,
    max_convex_hull: int = -1,
    seed: int = 0,
    timeout_s: float = 120.0,
    preprocess_resolution: int = 50,
    resolution: int = 1000,
    mcts_iterations: int = 100,
    cache: bool = True,
) -> Decomposition:
    """Split ``mesh`` into convex parts with coacd (child process, time limit, cache).

    Args:
        mesh: Watertight triangle mesh, metres, in its own frame.
        threshold: coacd concavity threshold (0.01-1; lower = more, finer parts).
        max_convex_hull: Maximum number of parts (-1 = no limit).
        seed: coacd's random seed (runs are reproducible from it).
        timeout_s: Wall seconds the child process may take before it is killed
            and the convex hull is used instead.
        preprocess_resolution: coacd's manifold preprocessing resolution (only
            used when the mesh is not manifold; coacd skips it otherwise).
        resolution: coacd's sampling resolution for the concavity metric
            (coacd's own default is 2000).
        mcts_iterations: coacd's Monte-Carlo tree search iterations (coacd's
            own default is 150).
        cache: Read and write the on-disk cache.

    Returns:
        A :class:`Decomposition`; never raises for a coacd failure.

    Raises:
        MeshError: ``mesh`` has no faces or non-finite vertices.
        ConfigError: A parameter is out of range.
    """
    vertices = np.asarray(mesh.vertices, dtype=np.float64)
    faces = np.asarray(mesh.faces, dtype=np.int64)
    if faces.ndim != 2 or faces.shape[0] == 0 or faces.shape[1] != 3:
        raise MeshError(f"mesh to decompose has no triangles (faces shape {faces.shape})")
    if not np.all(np.isfinite(vertices)):
        raise MeshError("mesh to decompose has non-finite vertices")
    if not 0.0 < float(threshold) <= 1.0:
        raise ConfigError(f"coacd threshold must be in (0, 1], got {threshold!r}")
    if not float(timeout_s) > 0:
        raise ConfigError(
            f"coacd timeout_s must be a positive number of seconds, got {timeout_s!r}"
        )
    max_convex_hull = int(max_convex_hull)
    if max_convex_hull == 0 or max_convex_hull < -1:
        raise ConfigError(f"max_convex_hull must be -1 (no limit) or >= 1, got {max_convex_hull}")

    params: dict[str, Any] = {
        "threshold": float(threshold),
        "max_convex_hull": max_convex_hull,
        "seed": int(seed),
        "preprocess_resolution": int(preprocess_resolution),
        "resolution": int(resolution),
        "mcts_iterations": int(mcts_iterations),
    }
    t0 = time.perf_counter()
    key = content_key(vertices, faces, params, coacd_version())
    if cache:
        hit = CACHE.load(key, _load_parts)  # None if missing or unreadable: recompute and overwrite
        if hit is not None and hit[0]:
            return Decomposition(
                parts=hit[0],
                fallback=False,
                reason=hit[1],
                seconds=time.perf_counter() - t0,
                cache_hit=True,
                params=params,
            )

    raw, failure = _run_child(vertices, faces, params, float(timeout_s))
    volume = float(abs(mesh.volume)) if mesh.is_volume else float(mesh.convex_hull.volume)
    notes: list[str] = []
    parts: list[trimesh.Trimesh] = []
    if failure is None:
        parts, dropped = _clean_parts(raw, volume)
        if dropped:
            notes.append(f"dropped {dropped} degenerate part(s)")
        if not parts:
            failure = "coacd returned no usable convex part"
    if failure is not None:
        hull = mesh.convex_hull
        return Decomposition(
            parts=[hull],
            fallback=True,
            reason=f"convex-hull fallback: {failure}",
            seconds=time.perf_counter() - t0,
            cache_hit=False,
            params=params,
        )
    reason = "; ".join(notes)
    if cache:
        _save_parts(key, parts, reason)
    return Decomposition(
        parts=parts,
        fallback=False,
        reason=reason,
        seconds=time.perf_counter() - t0,
        cache_hit=False,
        params=params,
    )


# ---------------------------------------------------------------------- fidelity
@dataclass(frozen=True)
class Fidelity:
    """How well convex parts reproduce a mesh (what the fingertip collides with).

    Attributes:
        iou: Volume intersection-over-union of the parts' union and the mesh's
            interior (Monte-Carlo estimate, 0-1).
        volume_ratio: Volume of the parts' union over the mesh volume
            (> 1 where hulls bridge concavities, < 1 where thin features are lost).
        outer_to_mesh_mean_mm: Mean distance (mm, exact) from points sampled on
            the **outer** surface of the parts' union to the mesh surface.
        outer_to_mesh_p95_mm: Its 95th percentile (mm): how far a fingertip
            can stop from the true surface, bridged concavities included.
        mesh_to_outer_p95_mm: 95th percentile (mm) of the distance from mesh
            surface samples to the union's outer surface (to the nearest of the
            triangles of the 8 nearest dense outer-surface samples: an upper
            bound, tight except where a hull face is partly inside another).
    """

    iou: float
    volume_ratio: float
    outer_to_mesh_mean_mm: float
    outer_to_mesh_p95_mm: float
    mesh_to_outer_p95_mm: float


def _inside_any(points: NDArray[np.float64], parts: list[trimesh.Trimesh]) -> NDArray[np.bool_]:
    """True for points inside (or on) at least one convex part (half-space test)."""
    inside = np.zeros(len(points), dtype=bool)
    for part in parts:  # a loop over parts (tens), vectorised over points
        lo, hi = part.bounds
        idx = np.flatnonzero(np.all((points >= lo) & (points <= hi), axis=1) & ~inside)
        if idx.size == 0:
            continue
        normals = part.face_normals
        offsets = np.einsum("ij,ij->i", normals, part.triangles[:, 0])
        ok = np.all(points[idx] @ normals.T - offsets <= 0.0, axis=1)
        inside[idx[ok]] = True
    return inside


def _outer_surface_samples(
    parts: list[trimesh.Trimesh], n: int, rng: np.random.Generator
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Points on the outer surface of the parts' union and their triangles, (k, 3), (k, 3, 3).

    Points on cut faces shared by two parts (inside the union) are dropped.
    """
    areas = np.array([p.area for p in parts])
    counts = rng.multinomial(n, areas / areas.sum())
    pts, normals, tris = [], [], []
    for part, c in zip(parts, counts, strict=True):
        if c:
            q, fi = trimesh.sample.sample_surface(part, int(c), seed=int(rng.integers(2**31)))
            pts.append(q)
            normals.append(part.face_normals[fi])
            tris.append(part.triangles[fi])
    points, nrm, tri = np.concatenate(pts), np.concatenate(normals), np.concatenate(tris)
    # a point is on the outer surface if a 0.2 mm step outwards leaves every part
    keep = ~_inside_any(points + 2e-4 * nrm, parts)
    return points[keep], tri[keep]


def decomposition_fidelity(
    mesh: trimesh.Trimesh,
    parts: list[trimesh.Trimesh],
    rng: np.random.Generator,
    *,
    n_volume: int = 100_000,
    n_surface: int = 20_000,
    n_dense: int = 300_000,
) -> Fidelity:
    """Compare convex ``parts`` with the watertight ``mesh`` they stand for.

    Args:
        mesh: Watertight mesh, metres.
        parts: Convex parts in the same frame (e.g. ``decompose(mesh).parts``).
        rng: Random generator for the samples.
        n_volume: Points sampled in the common bounding box for the volume figures.
        n_surface: Points (each surface) for the distance figures.
        n_dense: Outer-surface samples the mesh-to-parts distance is taken against.

    Returns:
        A :class:`Fidelity`.

    Raises:
        MeshError: ``parts`` is empty or ``mesh`` is not a volume.
    """
    if not parts:
        raise MeshError("decomposition_fidelity needs at least one convex part, got none")
    if not mesh.is_volume:
        raise MeshError("decomposition_fidelity needs a watertight mesh (mesh.is_volume is False)")
    lo = np.minimum(mesh.bounds[0], np.min([p.bounds[0] for p in parts], axis=0))
    hi = np.maximum(mesh.bounds[1], np.max([p.bounds[1] for p in parts], axis=0))
    pts = rng.uniform(lo, hi, (n_volume, 3))
    in_mesh = mesh.contains(pts)
    in_parts = _inside_any(pts, parts)
    iou = float((in_mesh & in_parts).sum() / max((in_mesh | in_parts).sum(), 1))
    volume_ratio = float(in_parts.sum() / max(in_mesh.sum(), 1))
    outer, outer_tris = _outer_surface_samples(parts, n_dense, rng)
    sub = outer[rng.choice(len(outer), min(n_surface, len(outer)), replace=False)]
    d_out = trimesh.proximity.closest_point(mesh, sub)[1] * 1e3
    mesh_pts = trimesh.sample.sample_surface(mesh, n_surface, seed=int(rng.integers(2**31)))[0]
    k = min(8, len(outer))
    _, near = cKDTree(outer).query(mesh_pts, k=k)
    near = np.asarray(near).reshape(len(mesh_pts), k)
    foot = trimesh.triangles.closest_point(outer_tris[near.ravel()], np.repeat(mesh_pts, k, axis=0))
    gap = np.linalg.norm(foot - np.repeat(mesh_pts, k, axis=0), axis=1).reshape(-1, k)
    d_in = gap.min(axis=1) * 1e3
    return Fidelity(
        iou=iou,
        volume_ratio=volume_ratio,
        outer_to_mesh_mean_mm=float(d_out.mean()),
        outer_to_mesh_p95_mm=float(np.percentile(d_out, 95)),
        mesh_to_outer_p95_mm=float(np.percentile(d_in, 95)),
    )


# ---------------------------------------------------------------------- child process
def _run_child(
    vertices: NDArray[np.float64],
    faces: NDArray[np.int64],
    params: dict[str, Any],
    timeout_s: float,
) -> tuple[list[_RawPart], str | None]:
    """Run coacd in ``python -m sim._coacd_worker``; return (parts, failure reason or None).

    A subprocess (not multiprocessing) so it also works from daemonic pool workers.
    """
    with tempfile.TemporaryDirectory(prefix="tg-coacd-") as tmp:
        src = Path(tmp) / "in.npz"
        dst = Path(tmp) / "out.npz"
        np.savez(src, vertices=vertices, faces=faces, params=np.array(repr(params)))
        cmd = [sys.executable, "-m", "sim._coacd_worker", str(src), str(dst)]
        try:
            proc = subprocess.run(
                cmd, capture_output=True, timeout=timeout_s, check=False, cwd=str(Path.cwd())
            )
        except subprocess.TimeoutExpired:
            return [], f"coacd timed out after {timeout_s:g} s"
        except OSError as exc:  # pragma: no cover - cannot start python at all
            return [], f"coacd child process could not start: {exc}"
        if proc.returncode != 0 or not dst.is_file():
            tail = proc.stderr.decode(errors="replace").strip().splitlines()[-1:] or [""]
            return [], f"coacd child exited with code {proc.returncode} ({tail[0][:200]})"
        try:
            with np.load(dst) as z:
                v, f, nv, nf = z["vertices"], z["faces"], z["nv"], z["nf"]
        except (OSError, KeyError, ValueError) as exc:
            return [], f"coacd output unreadable: {exc}"
    out: list[_RawPart] = []
    vo = np.concatenate([[0], np.cumsum(nv)])
    fo = np.concatenate([[0], np.cumsum(nf)])
    for i in range(len(nv)):
        out.append((v[vo[i] : vo[i + 1]], f[fo[i] : fo[i + 1]]))
    return out, None


def _clean_parts(raw: list[_RawPart], total_volume: float) -> tuple[list[trimesh.Trimesh], int]:
    """Convex-hull each raw part and drop degenerate ones; return (parts, n_dropped)."""
    parts: list[trimesh.Trimesh] = []
    dropped = 0
    min_volume = MIN_PART_VOLUME_FRACTION * max(total_volume, 1e-12)
    for v, _f in raw:
        v = np.asarray(v, dtype=np.float64)
        if v.shape[0] < 4 or not np.all(np.isfinite(v)):
            dropped += 1
            continue
        centred = v - v.mean(axis=0)
        sv = np.linalg.svd(centred, compute_uv=False)
        if sv[-1] <= 1e-9 * max(sv[0], 1e-12):
            dropped += 1
            continue
        try:
            hull = trimesh.Trimesh(v, process=False).convex_hull
        except Exception:  # qhull errors on near-flat input
            dropped += 1
            continue
        if hull.volume < min_volume:
            dropped += 1
            continue
        parts.append(hull)
    return parts, dropped


# ---------------------------------------------------------------------- cache files
def _save_parts(key: str, parts: list[trimesh.Trimesh], reason: str) -> None:
    CACHE.save_npz(
        key,
        vertices=np.concatenate([p.vertices for p in parts]).astype(np.float64),
        faces=np.concatenate([p.faces for p in parts]).astype(np.int64),
        nv=np.array([len(p.vertices) for p in parts], dtype=np.int64),
        nf=np.array([len(p.faces) for p in parts], dtype=np.int64),
        reason=np.array(reason),
    )


def _load_parts(path: Path) -> tuple[list[trimesh.Trimesh], str]:
    """The parts and the ``reason`` note stored in a cache entry."""
    with np.load(path) as z:
        v, f, nv, nf = z["vertices"], z["faces"], z["nv"], z["nf"]
        reason = str(z["reason"])
    vo = np.concatenate([[0], np.cumsum(nv)])
    fo = np.concatenate([[0], np.cumsum(nf)])
    parts = [
        trimesh.Trimesh(v[vo[i] : vo[i + 1]], f[fo[i] : fo[i + 1]], process=False)
        for i in range(len(nv))
    ]
    return parts, reason
