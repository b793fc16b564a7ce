"""The sensor model of the simulator's ``joint_states``: what the rig's encoders would report.

Pure numpy (no rclpy). For each joint, in contract order (``float_pitch`` φ1, ``float_yaw`` φ3, ``ring`` ψ,
``spin_axis`` θ, ``flywheel`` ϑ):

- position [rad]: the true angle plus Gaussian noise of standard deviation ``position_noise``, then
  quantised to the encoder's resolution ``2π / encoder_counts`` (rounded to the nearest count, so the
  quantisation error is unbiased and at most half a count). ``encoder_counts = 0`` means no quantisation.
- velocity [rad/s]: the true angular speed plus Gaussian noise of standard deviation ``velocity_noise``
  (a speed sensor or the rig's own filtered differentiation; not quantised).

The noise comes from one ``numpy.random.Generator`` seeded with ``seed`` and drawn in a fixed order
(positions then velocities, joint by joint), so the same seed gives the same measured stream. The values
(counts, noise levels) are placeholders in ``config/sim.yaml``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from gyropto_ros.config import ConfigError, number


@dataclass(frozen=True)
class SensorConfig:
    """Per-joint encoder counts per revolution [-] (0 = ideal), position noise σ [rad], velocity noise σ
    [rad/s], and the RNG seed. Each tuple has one entry per joint."""

    encoder_counts: tuple[int, ...]
    position_noise: tuple[float, ...]
    velocity_noise: tuple[float, ...]
    seed: int = 0
    source: str | None = None

    def __post_init__(self):
        n = len(self.encoder_counts)
        for key in ("position_noise", "velocity_noise"):
            if len(getattr(self, key)) != n:
                raise ConfigError(
                    f"{key} = {list(getattr(self, key))}{_where(self.source)}: must have {n} entries "
                    f"(one per joint, as encoder_counts)")
        counts = tuple(int(number({"encoder_counts": c}, "encoder_counts", self.source, ge=0, integer=True))
                       for c in self.encoder_counts)
        object.__setattr__(self, "encoder_counts", counts)
        for key in ("position_noise", "velocity_noise"):
            values = tuple(number({key: v}, key, self.source, ge=0) for v in getattr(self, key))
            object.__setattr__(self, key, values)
        seed = number({"sensor_seed": self.seed}, "sensor_seed", self.source, ge=0, integer=True)
        object.__setattr__(self, "seed", int(seed))

    @classmethod
    def ideal(cls, n_joints: int, seed: int = 0) -> "SensorConfig":
        """No quantisation and no noise: measured = true."""
        return cls((0,) * n_joints, (0.0,) * n_joints, (0.0,) * n_joints, seed)


def _where(source: str | None) -> str:
    return f" in {source}" if source else ""


def quantise(angle: np.ndarray, counts: Sequence[int]) -> np.ndarray:
    """``angle`` [rad] rounded to the nearest multiple of ``2π / counts`` per entry (``counts = 0``: as is)."""
    angle = np.asarray(angle, dtype=float)
    counts = np.asarray(counts, dtype=float)
    out = angle.copy()
    on = counts > 0
    if np.any(on):
        resolution = 2.0 * math.pi / counts[on]
        out[on] = np.round(angle[on] / resolution) * resolution
    return out


class SensorModel:
    """Turns true joint positions and velocities into measured ones (see the module docstring)."""

    def __init__(self, config: SensorConfig):
        self.config = config
        self._rng = np.random.default_rng(config.seed)
        self._position_noise = np.asarray(config.position_noise, dtype=float)
        self._velocity_noise = np.asarray(config.velocity_noise, dtype=float)
        self._noisy = bool(np.any(self._position_noise > 0) or np.any(self._velocity_noise > 0))

    @property
    def n_joints(self) -> int:
        return len(self.config.encoder_counts)

    def measure(self, positions, velocities) -> tuple[np.ndarray, np.ndarray]:
        """(measured positions [rad], measured velocities [rad/s]) of one sample."""
        positions = np.asarray(positions, dtype=float)
        velocities = np.asarray(velocities, dtype=float)
        if positions.shape != (self.n_joints,) or velocities.shape != (self.n_joints,):
            raise ValueError(f"SensorModel.measure: expected {self.n_joints} positions and velocities, "
                             f"got shapes {positions.shape} and {velocities.shape}")
        if self._noisy:
            # Always draw both blocks so the stream of one joint does not depend on another's σ being 0.
            noise = self._rng.standard_normal(2 * self.n_joints)
            positions = positions + self._position_noise * noise[:self.n_joints]
            velocities = velocities + self._velocity_noise * noise[self.n_joints:]
        return quantise(positions, self.config.encoder_counts), velocities.copy()
