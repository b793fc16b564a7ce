"""The model assembled from a device file: its parameters, hydrodynamics and ``GyroptoModel``, and the
calibrated start. The one place the simulator, the batch jobs and the tests build the model."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gyropto_ros.model.dynamics import GyroptoModel
from gyropto_ros.model.parameters import DeviceParameters, load_device


@dataclass(frozen=True)
class Plant:
    """A device, its hydrodynamics and its model (3- or 4-DOF)."""

    device: DeviceParameters
    hydro: object  # a Hydrodynamics, or a stand-in with its stiffness, added-mass and radiation fields
    model: GyroptoModel

    def seed_state(self, omega0: float, ring: float | None = None, speed_factor: float | None = None) -> np.ndarray:
        """The calibrated start: ψ(0) [rad] and ψ̇(0) = factor × ``omega0`` [rad/s] from the device's
        ``calibration`` (or the arguments), ϑ̇(0) = N ψ̇(0), the float at rest."""
        cal = self.device.calibration
        ring = cal.initial_ring if ring is None else ring
        factor = cal.initial_ring_speed if speed_factor is None else speed_factor
        return self.model.initial_state(ring=ring, ring_speed=factor * omega0)


def build_plant(device: str | DeviceParameters = "gyropto.yaml", dof: int = 4, hydro=None) -> Plant:
    """The plant of ``device`` (a file in config/ or a path, or loaded parameters); ``hydro``: its
    hydrodynamics (default ``load_hydrodynamics(device)``)."""
    if not isinstance(device, DeviceParameters):
        device = load_device(device)
    if hydro is None:
        from gyropto_ros.model.hydro import load_hydrodynamics

        hydro = load_hydrodynamics(device)
    return Plant(device, hydro, GyroptoModel(device, hydro, dof=dof))
