"""The run's probe: the ideal ray cast, or the MuJoCo fingertip.

The one module of ``core`` that imports ``sim``; nothing else in ``core``
knows that a physical probe exists.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from core.choices import ProbeKind
from core.experiments.config import RunConfig
from core.experiments.inputs import Inputs
from core.experiments.same_line import LineCastingProbe
from core.observation import Probe
from core.probe import IdealProbe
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
    if config.probe == ProbeKind.IDEAL:
        return IdealProbe(inputs.ground_truth)
    kwargs = config.physical.probe_kwargs()
    if snapshot_dir is not None:
        kwargs["snapshot_dir"] = snapshot_dir
    if video_path is not None:
        kwargs["video_path"] = video_path
    return PhysicalProbe(inputs.obj, inputs.grid, **kwargs)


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
    inner = probe.probe if isinstance(probe, LineCastingProbe) else probe
    if not isinstance(inner, PhysicalProbe):
        return None
    record = inner.decomposition.summary()
    order = ("fallback", "reason", "seconds", "cache_hit", "params", "n_parts")
    return {k: record[k] for k in order if k in record}


def physical_info(probe: Probe) -> dict[str, Any] | None:
    """A physical probe's free-object record: settle time, whether it came to rest, and how
    often a toppled or fallen object was reset (``None`` for the ideal probe)."""
    inner = probe.probe if isinstance(probe, LineCastingProbe) else probe
    if not isinstance(inner, PhysicalProbe):
        return None
    return {"settle_s": inner.settle_s, "settled": inner.settled, "resets": inner.resets}
