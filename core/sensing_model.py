"""The sensing options of the physical probe, as one validated value.

:class:`SensingModel` is plain data (no MuJoCo): the command line's checks
(:meth:`core.experiments.config.RunConfig.validate`) and the simulator
(:mod:`sim.sensing`, which applies it step by step and documents each
option) use the same one. The defaults are exact sensing.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from core.choices import ContactSensing, Detector, Fingertip
from core.errors import ConfigError


@dataclass(frozen=True)
class SensingModel:
    """The sensing options (module docstring); the defaults are exact sensing.

    Attributes:
        source: What contacts are detected from.
        force_noise: Gaussian noise standard deviation per force component, N.
        detector: Threshold or CUSUM.
        cusum_drift: CUSUM drift, N (None: half the force threshold).
        latency_steps: Physics steps between a reading and the detector seeing it.
        filter_steps: Moving-average window over the force readings, physics steps (1: none).
        fk_offset_mm: Fixed fingertip position error (calibration), mm.
        encoder_noise_deg: Joint-angle reading noise (arm), degrees standard deviation.
        path_filter_steps: Trailing moving-average window over the sampled fingertip
            positions before the path is voxelised, physics steps (1: none;
            :func:`sim.evidence.filtered_path`).
        seed: Seeds the offset direction and every touch's noise.
    """

    source: ContactSensing = ContactSensing.CONTACT
    force_noise: float = 0.0
    detector: Detector = Detector.THRESHOLD
    cusum_drift: float | None = None
    latency_steps: int = 0
    filter_steps: int = 1
    fk_offset_mm: float = 0.0
    encoder_noise_deg: float = 0.0
    path_filter_steps: int = 1
    seed: int = 0

    def __post_init__(self) -> None:
        try:
            object.__setattr__(self, "source", ContactSensing(self.source))
            object.__setattr__(self, "detector", Detector(self.detector))
        except ValueError as exc:
            raise ConfigError(f"sensing: {exc}") from None
        checks = (
            (self.force_noise >= 0, f"--force-noise must be >= 0 N, got {self.force_noise}"),
            (
                self.cusum_drift is None or self.cusum_drift >= 0,
                f"--cusum-drift must be >= 0 N, got {self.cusum_drift}",
            ),
            (
                int(self.latency_steps) >= 0,
                f"--latency-steps must be >= 0, got {self.latency_steps}",
            ),
            (
                int(self.filter_steps) >= 1,
                f"--filter-steps must be >= 1, got {self.filter_steps}",
            ),
            (self.fk_offset_mm >= 0, f"--fk-offset-mm must be >= 0, got {self.fk_offset_mm}"),
            (
                self.encoder_noise_deg >= 0,
                f"--encoder-noise-deg must be >= 0, got {self.encoder_noise_deg}",
            ),
            (
                int(self.path_filter_steps) >= 1,
                f"--path-filter-steps must be >= 1, got {self.path_filter_steps}",
            ),
        )
        for ok, message in checks:
            if not ok:
                raise ConfigError(message)

    @property
    def exact(self) -> bool:
        """Today's exact sensing (MuJoCo's contact, no noise, latency or FK error)? The path
        filter is how the readings are used, not an error of them, so it does not count."""
        return self == SensingModel(seed=self.seed, path_filter_steps=self.path_filter_steps)

    def check(self, fingertip: Fingertip | str) -> None:
        """Raise :class:`ConfigError` for options the fingertip has no sensor for."""
        if Fingertip(fingertip) != Fingertip.ARM:
            if self.source == ContactSensing.JOINT_TORQUE:
                raise ConfigError("--sensing joint-torque needs --fingertip arm (joints to read)")
            if self.encoder_noise_deg > 0:
                raise ConfigError("--encoder-noise-deg needs --fingertip arm (joints to read)")

    def offset(self) -> NDArray[np.float64]:
        """The fixed FK offset (world, m): ``fk_offset_mm`` along a direction drawn from the seed."""
        if self.fk_offset_mm == 0:
            return np.zeros(3)
        v = np.random.default_rng((int(self.seed), 0xF0)).normal(size=3)
        return 1e-3 * float(self.fk_offset_mm) * v / np.linalg.norm(v)

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["source"], d["detector"] = str(self.source), str(self.detector)
        return d
