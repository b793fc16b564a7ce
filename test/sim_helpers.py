"""Stand-ins for the simulator tests: a converter with the ElevationExcitation interface whose answer is
known in closed form, a hydrodynamics without radiation, and a SimCore built from them."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gyropto_ros.sim import SimConfig, SimCore, build_core


class ShiftConverter:
    """``ElevationExcitation`` look-alike: M1(t) = g1 η(t + preview), M3(t) = g3 η(t − history) at the grid
    points (``moments_at``); ``table`` the same as a ``TabulatedExcitation`` (cubic, as the real one)."""

    def __init__(self, sample_period=0.02, preview=0.1, history=0.06, g1=1000.0, g3=-400.0):
        self.sample_period, self.g1, self.g3 = sample_period, g1, g3
        self.n_preview, self.n_history = round(preview / sample_period), round(history / sample_period)
        self.preview, self.history = self.n_preview * sample_period, self.n_history * sample_period
        self.calls = 0

    def moments_at(self, buffer, buffer_start, start, stop):
        self.calls += 1
        buf = np.asarray(buffer, float)
        k = np.arange(start, stop) - buffer_start
        assert k[0] - self.n_history >= 0 and k[-1] + self.n_preview < buf.size, "buffer too short"
        return self.g1 * buf[k + self.n_preview], self.g3 * buf[k - self.n_history]

    def table(self, stamps, eta, method="cubic"):
        from gyropto_ros.model import TabulatedExcitation

        stamps = np.asarray(stamps, float)
        first = round(stamps[0] / self.sample_period)
        n_out = stamps.size - self.n_history - self.n_preview
        m1, m3 = self.moments_at(eta, first, first + self.n_history, first + self.n_history + n_out)
        return TabulatedExcitation(stamps[self.n_history:self.n_history + n_out], m1, m3, method=method)


@dataclass(frozen=True)
class NoRadiationHydro:
    stiffness_pitch: float = 1926.2
    stiffness_yaw: float = 1926.2
    added_mass_pitch: float = 16.5
    added_mass_yaw: float = 8.5
    radiation_pitch: object = None
    radiation_yaw: object = None


def make_core(converter=None, **overrides) -> SimCore:
    """``build_core`` of ``SimConfig(**overrides)`` without radiation, with a ``ShiftConverter``."""
    config = SimConfig(**overrides)
    return build_core(config, NoRadiationHydro(), converter or ShiftConverter(config.wave_sample_period))


def feed(core, t_end, eta=lambda t: 0.1 * np.cos(np.pi * t), start=0.0):
    """Give ``core`` the samples of ``eta`` on its grid from ``start`` to ``t_end`` (inclusive)."""
    dt = core.waves.dt
    for k in range(round(start / dt), round(t_end / dt) + 1):
        core.on_wave_sample(k * dt, float(eta(k * dt)))
