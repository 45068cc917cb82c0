"""The option sections of a run: how each field becomes a command-line flag, and the
physical probe's options (the fingertip, the coacd decomposition, how contacts are sensed).

:func:`option` makes a dataclass field that carries its flag, help and
choices; :class:`PhysicalOptions` (with :class:`CoacdOptions` and
:class:`SensingOptions`) is the ``physical`` section of
:class:`core.experiments.config.RunConfig`.
"""

from __future__ import annotations

import dataclasses
import math
import numbers
from dataclasses import dataclass, field
from enum import StrEnum
from typing import Any

from core.choices import ArmKind, ContactSensing, Detector, Fingertip, ObjectMode
from core.errors import ConfigError


@dataclass(frozen=True)
class Bounds:
    """The finite range of a numeric option, in its unit: ``[lo, hi]``, either end open."""

    lo: float
    hi: float
    unit: str = ""
    lo_open: bool = False
    hi_open: bool = False

    def contains(self, x: float) -> bool:
        """Whether ``x`` is finite and inside the range."""
        if not math.isfinite(x):
            return False
        above = x > self.lo if self.lo_open else x >= self.lo
        below = x < self.hi if self.hi_open else x <= self.hi
        return above and below

    def text(self) -> str:
        """``"in (0, 0.1) m"``."""
        lo, hi = "(" if self.lo_open else "[", ")" if self.hi_open else "]"
        unit = f" {self.unit}" if self.unit else ""
        return f"in {lo}{_number(self.lo)}, {_number(self.hi)}{hi}{unit}"


def _number(x: float) -> str:
    """``x`` as an integer where it is one, else in ``g`` format."""
    return str(int(x)) if float(x).is_integer() and abs(x) < 1e15 else f"{x:g}"


def option(
    default: Any,
    help: str,
    *,
    flag: str | None = None,
    metavar: str | None = None,
    choices: type[StrEnum] | tuple[str, ...] | None = None,
    sweepable: bool = False,
    cli: bool = True,
    bounds: Bounds | None = None,
) -> Any:
    """A dataclass field with its command-line flag, help, choices and (numeric options)
    finite range and unit in its metadata.

    ``sweepable`` options are not among ``sweep``'s shared options: it takes them
    as lists under plural names (``--strategies``, ...) or not at all;
    ``cli=False`` fields are set by the commands themselves, not by a flag.
    """
    return field(
        default=default,
        metadata={
            "help": help,
            "flag": flag,
            "metavar": metavar,
            "choices": choices,
            "sweepable": sweepable,
            "cli": cli,
            "bounds": bounds,
        },
    )


@dataclass(frozen=True)
class CoacdOptions:
    """coacd convex decomposition of the ground-truth mesh (physical probe)."""

    threshold: float = option(
        0.05,
        "physical probe: coacd concavity threshold",
        flag="--coacd-threshold",
        bounds=Bounds(0.0, 1.0, lo_open=True),
    )
    max_hulls: int = option(
        -1,
        "physical probe: coacd maximum number of convex parts (-1: no limit)",
        flag="--coacd-max-hulls",
        bounds=Bounds(-1, 10_000, "parts"),
    )
    timeout: float = option(
        120.0,
        "physical probe: seconds before coacd falls back to the convex hull",
        flag="--coacd-timeout",
        metavar="S",
        bounds=Bounds(0.0, 86_400.0, "s", lo_open=True),
    )


@dataclass(frozen=True)
class SensingOptions:
    """How the physical probe senses (``sim.sensing``); the defaults are exact sensing."""

    sensing: ContactSensing = option(
        ContactSensing.CONTACT,
        "physical probe: detect contacts from MuJoCo's contact force (exact), a wrist "
        "force/torque sensor (wrench) or the arm's joint torques",
        choices=ContactSensing,
    )
    force_noise: float = option(
        0.0,
        "physical probe: Gaussian noise on the force reading, N (std)",
        metavar="N",
        bounds=Bounds(0.0, 100.0, "N"),
    )
    detector: Detector = option(
        Detector.THRESHOLD,
        "physical probe: contact when the force reading, or its CUSUM, exceeds the threshold",
        choices=Detector,
    )
    cusum_drift: float | None = option(
        None,
        "physical probe: CUSUM drift, N (default: half the force threshold)",
        metavar="N",
        bounds=Bounds(0.0, 100.0, "N"),
    )
    latency_steps: int = option(
        0,
        "physical probe: physics steps before the detector sees a reading",
        metavar="K",
        bounds=Bounds(0, 5_000, "steps (2 ms each)"),
    )
    filter_steps: int = option(
        1,
        "physical probe: moving-average window over the force readings, physics steps (1: none)",
        metavar="K",
        bounds=Bounds(1, 5_000, "steps"),
    )
    fk_offset_mm: float = option(
        0.0,
        "physical probe: fixed fingertip position error (calibration), mm along a direction "
        "drawn from the seed",
        metavar="MM",
        bounds=Bounds(0.0, 50.0, "mm"),
    )
    encoder_noise_deg: float = option(
        0.0,
        "physical probe, arm: Gaussian joint-angle reading noise, degrees (std)",
        metavar="DEG",
        bounds=Bounds(0.0, 30.0, "deg"),
    )
    path_filter_steps: int = option(
        1,
        "physical probe: trailing moving average over the sampled fingertip positions before "
        "the path is voxelised, physics steps (1: none; for noisy joint readings)",
        metavar="K",
        bounds=Bounds(1, 5_000, "steps"),
    )

    def model_kwargs(self) -> dict[str, Any]:
        """Keyword arguments of ``sim.sensing.SensingModel`` (without its seed)."""
        return {
            "source": str(self.sensing),
            "force_noise": float(self.force_noise),
            "detector": str(self.detector),
            "cusum_drift": None if self.cusum_drift is None else float(self.cusum_drift),
            "latency_steps": int(self.latency_steps),
            "filter_steps": int(self.filter_steps),
            "fk_offset_mm": float(self.fk_offset_mm),
            "encoder_noise_deg": float(self.encoder_noise_deg),
            "path_filter_steps": int(self.path_filter_steps),
        }


@dataclass(frozen=True)
class PhysicalOptions:
    """The MuJoCo fingertip: how it is carried, the object, contact sensing, the arm's base."""

    object_mode: ObjectMode = option(
        ObjectMode.FIXED,
        "physical probe: object fixed, or free on the table",
        choices=ObjectMode,
    )
    fingertip: Fingertip = option(
        Fingertip.ARM,
        "physical probe: fingertip on the arm, or floating",
        choices=Fingertip,
    )
    tip_radius: float = option(
        0.005,
        "physical probe: fingertip sphere radius in metres",
        metavar="M",
        bounds=Bounds(0.001, 0.02, "m"),  # what the scene builds (sim.scene)
    )
    track_object: bool = option(
        False, "physical probe: re-attach the grid to the object's pose before each touch"
    )
    force_threshold: float = option(
        0.5,
        "physical probe: contact force that stops the fingertip, newtons",
        metavar="N",
        bounds=Bounds(0.0, 1_000.0, "N", lo_open=True),
    )
    base_distance: float = option(
        0.5,
        "physical probe, arm: distance of the arm's base from the object, metres",
        metavar="M",
        bounds=Bounds(0.1, 2.0, "m"),
    )
    base_yaw: float = option(
        0.0,
        "physical probe, arm: where the base stands around the object, radians (0 = -x side)",
        metavar="RAD",
        bounds=Bounds(-2 * math.pi, 2 * math.pi, "rad"),
    )
    approach_speed: float = option(
        0.08,
        "physical probe: fingertip speed inside the grid box, m/s (before this option: 0.04)",
        metavar="M/S",
        bounds=Bounds(0.001, 0.5, "m/s"),  # slower: a touch takes minutes of simulation
    )
    waypoint_spacing: float = option(
        0.003,
        "physical probe: IK waypoint spacing along the line inside the grid box, metres "
        "(before this option: 0.001)",
        metavar="M",
        bounds=Bounds(0.0001, 0.02, "m"),  # finer: thousands of IK solves a touch
    )
    arm: ArmKind = option(
        ArmKind.BUILTIN,
        "physical probe, arm: the project's 6-DoF arm, a Franka Panda (gymnasium-robotics) or a "
        "Kinova Jaco (dm_control); the robots extra",
        choices=ArmKind,
    )
    arm_mjcf: str | None = option(
        None,
        "physical probe, arm: an arm MJCF of your own instead (a Menagerie arm, say: its hinge "
        "joints are the arm, the fingertip goes at its attachment_site or last link)",
        metavar="PATH",
    )
    coacd: CoacdOptions = field(default_factory=CoacdOptions)
    sensing: SensingOptions = field(default_factory=SensingOptions)

    def probe_kwargs(self) -> dict[str, Any]:
        """Keyword arguments of ``sim.probe.PhysicalProbe`` for these options."""
        return {
            "fingertip": self.fingertip,
            "object_mode": self.object_mode,
            "tip_radius": float(self.tip_radius),
            "track_object": bool(self.track_object),
            "force_threshold": float(self.force_threshold),
            "base_distance": float(self.base_distance),
            "base_yaw": float(self.base_yaw),
            "arm": str(self.arm),
            "arm_mjcf": self.arm_mjcf,
            "speed_m_s": float(self.approach_speed),
            "step_m": float(self.waypoint_spacing),
            "coacd": {
                "threshold": float(self.coacd.threshold),
                "max_convex_hull": int(self.coacd.max_hulls),
                "timeout_s": float(self.coacd.timeout),
            },
        }


def check_value(f: dataclasses.Field[Any], value: Any, flag: str) -> None:
    """Raise a one-line :class:`ConfigError` naming ``flag`` when ``value`` is not of the
    option's type (an integer option given 2.7, true or a table; a switch given a number)
    or outside its finite range (NaN and inf never are inside)."""
    kind = str(f.type)
    if value is None and "None" in kind:
        return
    bounds: Bounds | None = f.metadata.get("bounds")
    if kind.startswith("bool"):
        if not isinstance(value, bool):
            raise ConfigError(f"{flag}: got {value!r}, expected true or false")
        return
    if kind.startswith("int") or kind.startswith("float"):
        integer = kind.startswith("int")
        ok = isinstance(value, numbers.Integral if integer else numbers.Real) and not isinstance(
            value, bool
        )
        what = "an integer" if integer else "a number"
        rng = f" {bounds.text()}" if bounds is not None else ""
        if not ok:
            raise ConfigError(f"{flag}: got {value!r}, expected {what}{rng}")
        if bounds is not None and not bounds.contains(float(value)):
            raise ConfigError(f"{flag}: got {value!r}, expected {what}{rng}")
        return
    if kind.startswith("str") and not isinstance(value, str):
        raise ConfigError(f"{flag}: got {value!r}, expected a string")
