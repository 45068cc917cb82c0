"""What a touch observes, and the interface every probe implements.

A probe is the only thing that differs between the ideal and the physical
mode: nothing downstream of :class:`Observation` may know which probe made it.
"""

from __future__ import annotations

import abc
from dataclasses import dataclass, field
from enum import StrEnum
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray


class Outcome(StrEnum):
    """How a touch ended."""

    CONTACT = "contact"
    MISS = "miss"
    UNREACHABLE = "unreachable"  # physical: IK cannot put the fingertip on the line
    OBSTRUCTED = "obstructed"  # physical: another link or the table touched first
    UNSTABLE = "unstable"  # physical: the simulation diverged
    MOVED = "moved"  # physical: a free object moved during the touch (evidence cut at the motion)


@dataclass
class Observation:
    """The result of one touch, in voxel indices of the run's grid.

    Attributes:
        path_voxels: (M, 3) int64 voxel indices observed empty (value 0), in the
            order the probe passed them.
        contact_voxel: (3,) int64 voxel index observed occupied (value 1), or
            ``None`` when there was no contact.
        outcome: How the touch ended.
        extras: Probe-specific readings, JSON-serialisable: e.g. ``contact_point``
            and ``contact_normal`` (object frame, metres / unit outward), ``force``
            (N), ``object_displacement_mm``, ``object_rotation_deg``, timings in seconds.
        patch_voxels: (K, 3) int64 voxels a contact patch adds as occupied (``--observation
            patch``; empty for a point observation).
        free_voxels: (L, 3) int64 voxels a contact patch adds as empty (the slab in front
            of the tangent plane; empty for a point observation).
    """

    path_voxels: NDArray[np.int64]
    contact_voxel: NDArray[np.int64] | None
    outcome: Outcome
    extras: dict[str, Any] = field(default_factory=dict)
    patch_voxels: NDArray[np.int64] = field(default_factory=lambda: np.zeros((0, 3), np.int64))
    free_voxels: NDArray[np.int64] = field(default_factory=lambda: np.zeros((0, 3), np.int64))

    def __post_init__(self) -> None:
        self.path_voxels = np.asarray(self.path_voxels, dtype=np.int64).reshape(-1, 3)
        self.patch_voxels = np.asarray(self.patch_voxels, dtype=np.int64).reshape(-1, 3)
        self.free_voxels = np.asarray(self.free_voxels, dtype=np.int64).reshape(-1, 3)
        if self.contact_voxel is not None:
            self.contact_voxel = np.asarray(self.contact_voxel, dtype=np.int64).reshape(3)
        self.outcome = Outcome(self.outcome)

    @property
    def n_path_voxels(self) -> int:
        return int(self.path_voxels.shape[0])


class Probe(abc.ABC):
    """Anything that can touch along a line through the grid (base class of both probes).

    ``touch`` must never raise for a touch that merely failed: failures are
    outcomes (``unreachable``, ``obstructed``, ``unstable``). ``feasible`` is a
    cheap pre-check a strategy's candidates go through before one is chosen
    (default: every line is feasible); ``close`` releases what the probe holds
    (default: nothing). A probe is also a context manager that closes itself.
    """

    name: str = "probe"

    @abc.abstractmethod
    def touch(
        self,
        target: NDArray[np.int64],
        approach: NDArray[np.float64],
        start: NDArray[np.int64],
    ) -> Observation:
        """Touch along the line from ``start`` in direction ``approach``.

        Args:
            target: (3,) target voxel index v_t.
            approach: (3,) unit approach direction a in voxel coordinates (= the
                object frame's axes); the probe moves along +a.
            start: (3,) start voxel index v_s, where the half-line v_t - t a
                leaves the grid.
        """

    def feasible(self, targets: ArrayLike, approaches: ArrayLike) -> NDArray[np.bool_]:
        """(M,) bool: which candidate lines (targets (M, 3), approaches (M, 3)) can be tried."""
        return np.ones(np.asarray(targets).reshape(-1, 3).shape[0], dtype=bool)

    @property
    def rules_out_lines(self) -> bool:
        """Whether :meth:`feasible` can rule out a line (False: it accepts every line, and
        the loop skips asking it). By default: whether a subclass overrides it."""
        return type(self).feasible is not Probe.feasible

    def begin_touch(self, touch: int, attempt: int) -> None:  # noqa: B027 - default: nothing
        """Told before each call of :meth:`touch`: the touch number (1-based) and the
        attempt within it (1 = first try); probes that name pictures by touch use it."""

    def close(self) -> None:  # noqa: B027 - a default that does nothing is the point
        """Release held resources (renderers, simulations); the default holds none."""

    def __enter__(self) -> Probe:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class ProbeWrapper(Probe):
    """A probe around another (:attr:`probe`) that changes what ``touch`` returns or records:
    its name, pre-check, touch labels and ``close`` are the wrapped probe's."""

    def __init__(self, probe: Probe) -> None:
        self.probe = probe
        self.name = probe.name

    def feasible(self, targets: ArrayLike, approaches: ArrayLike) -> NDArray[np.bool_]:
        return self.probe.feasible(targets, approaches)

    @property
    def rules_out_lines(self) -> bool:
        return self.probe.rules_out_lines

    def begin_touch(self, touch: int, attempt: int) -> None:
        self.probe.begin_touch(touch, attempt)

    def close(self) -> None:
        self.probe.close()
