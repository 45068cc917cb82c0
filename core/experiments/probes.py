"""The run's probe: the ideal ray cast, or the MuJoCo fingertip.

The one module of ``core`` that imports ``sim``; nothing else in ``core``
knows that a physical probe exists.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from core.choices import ObservationKind, ProbeKind, TableKnowledge
from core.experiments.config import RunConfig
from core.experiments.inputs import Inputs
from core.mesh_ray import MeshRay
from core.observation import Probe, ProbeWrapper
from core.patch import PatchingProbe
from core.probe import IdealProbe
from core.sensing_model import SensingModel
from core.support import TableSupport
from sim.decompose import decompose
from sim.probe import PhysicalProbe


def make_probe(
    config: RunConfig,
    inputs: Inputs,
    *,
    snapshot_dir: Path | None = None,
    video_path: Path | None = None,
) -> Probe:
    """``IdealProbe`` on the ground truth, or ``sim``'s ``PhysicalProbe`` for ``config``."""
    probe: Probe
    if config.probe == ProbeKind.IDEAL:
        probe = IdealProbe(
            inputs.ground_truth,
            MeshRay(inputs.obj.mesh, inputs.grid),
            support=table_support(config, inputs),
        )
    else:
        kwargs = config.physical.probe_kwargs()
        if snapshot_dir is not None:
            kwargs["snapshot_dir"] = snapshot_dir
        if video_path is not None:
            kwargs["video_path"] = video_path
        sensing = SensingModel(**config.physical.sensing.model_kwargs(), seed=int(config.seed))
        probe = PhysicalProbe(inputs.obj, inputs.grid, sensing=sensing, **kwargs)
    if config.observation == ObservationKind.PATCH:
        probe = PatchingProbe(probe, inputs.grid, config.effective_patch_radius)
    return probe


def table_support(config: RunConfig, inputs: Inputs) -> TableSupport | None:
    """The table under the run's grid when ``config.table`` is known (the ideal probe's
    pre-check), else ``None``."""
    if config.table != TableKnowledge.KNOWN:
        return None
    return TableSupport(inputs.grid, np.asarray(inputs.obj.rest_pose, dtype=float))


def inner_probe(probe: Probe) -> Probe:
    """The probe inside any wrappers (same-line casting, patches)."""
    while isinstance(probe, ProbeWrapper):
        probe = probe.probe
    return probe


def prebuild(config: RunConfig, inputs: Inputs) -> None:
    """Compute (and cache) what ``config``'s probe needs before its first touch.

    The physical probe's coacd decomposition, with exactly the parameters the
    probe passes (so the probe's own call is a cache hit); nothing for the
    ideal probe. A sweep calls this once per object before its runs.
    """
    if config.probe == ProbeKind.PHYSICAL:
        decompose(inputs.obj.mesh, **config.physical.probe_kwargs()["coacd"])


def decomposition_info(probe: Probe) -> dict[str, Any] | None:
    """The physical probe's coacd decomposition record (``None`` for the ideal probe)."""
    inner = inner_probe(probe)
    if not isinstance(inner, PhysicalProbe):
        return None
    record = inner.decomposition.summary()
    order = ("fallback", "reason", "seconds", "cache_hit", "params", "n_parts")
    return {k: record[k] for k in order if k in record}


def physical_info(probe: Probe) -> dict[str, Any] | None:
    """A physical probe's free-object record: settle time, whether it came to rest, and how
    often a toppled or fallen object was reset (``None`` for the ideal probe)."""
    inner = inner_probe(probe)
    if not isinstance(inner, PhysicalProbe):
        return None
    return {
        "settle_s": inner.settle_s,
        "settled": inner.settled,
        "resets": inner.resets,
        "sensing": inner.sensing.to_dict(),
        "arm": inner.arm_info(),
    }
