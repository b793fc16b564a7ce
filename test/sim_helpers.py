"""Stand-ins for the simulator tests: a converter with the ElevationExcitation interface whose answer is
known in closed form, a hydrodynamics without radiation, and a SimCore built from them."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gyropto_ros.model.sim_core import SimConfig, SimCore


class ShiftConverter:
    """``ElevationExcitation`` look-alike: M1(t) = g1 η(t + preview), M3(t) = g3 η(t − history), tabulated at
    the stamps whose window ``[t − history, t + preview]`` is inside the samples, linear in between."""

    def __init__(self, sample_period=0.02, preview=0.1, history=0.06, g1=1000.0, g3=-400.0):
        self.dt, self.preview, self.history, self.g1, self.g3 = sample_period, preview, history, g1, g3
        self.calls = 0

    def table(self, stamps, eta):
        self.calls += 1
        stamps, eta = np.asarray(stamps, float), np.asarray(eta, float)
        nh, npv = round(self.history / self.dt), round(self.preview / self.dt)
        sel = np.arange(nh, stamps.size - npv)
        return _Table(stamps[sel], self.g1 * eta[sel + npv], self.g3 * eta[sel - nh])


@dataclass
class _Table:
    t: np.ndarray
    m1: np.ndarray
    m3: np.ndarray

    def moments(self, t):
        return np.interp(t, self.t, self.m1), np.interp(t, self.t, self.m3)


@dataclass(frozen=True)
class NoRadiationHydro:
    stiffness_pitch: float = 1926.2
    stiffness_yaw: float = 1926.2
    added_mass_pitch: float = 16.5
    added_mass_yaw: float = 8.5
    radiation_pitch: object = None
    radiation_yaw: object = None


def make_core(converter=None, **overrides) -> SimCore:
    from gyropto_ros.model import GyroptoModel, Stepper, load_device

    config = SimConfig(**overrides)
    device = load_device(config.device_file)
    model = GyroptoModel(device, NoRadiationHydro(), dof=config.dof)
    stepper = Stepper(model, config.control_period / config.substeps)
    x0 = model.initial_state(ring=config.initial_ring, ring_speed=config.initial_ring_speed)
    return SimCore(config, model, stepper, converter or ShiftConverter(config.wave_sample_period), x0)


def feed(core, t_end, eta=lambda t: 0.1 * np.cos(np.pi * t), start=0.0):
    """Give ``core`` the samples of ``eta`` on its grid from ``start`` to ``t_end`` (inclusive)."""
    dt = core.waves.dt
    for k in range(round(start / dt), round(t_end / dt) + 1):
        core.on_wave_sample(k * dt, float(eta(k * dt)))
