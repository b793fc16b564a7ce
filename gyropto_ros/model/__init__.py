"""Pure model of the GyroPTO device (no rclpy): parameters, dynamics, hydrodynamics, integrators.

Equations, conventions and the state vector: docs/model.md and ``gyropto_ros.model.dynamics``;
hydrodynamics and excitation: docs/model_hydro.md.
"""

from gyropto_ros.model.dynamics import GyroptoModel
from gyropto_ros.model.excitation import ElevationExcitation, SpectralExcitation, TabulatedExcitation
from gyropto_ros.model.hydro import Hydrodynamics, RadiationStateSpace, load_hydrodynamics
from gyropto_ros.model.integrator import DEFAULT_STEP, Stepper
from gyropto_ros.model.parameters import DeviceParameters, SeedCalibration, load_device
from gyropto_ros.model.plant import Plant, build_plant
from gyropto_ros.model.simulate import SimulationResult, simulate

__all__ = [
    "DEFAULT_STEP", "DeviceParameters", "ElevationExcitation", "GyroptoModel", "Hydrodynamics",
    "Plant", "RadiationStateSpace", "SeedCalibration", "SimulationResult", "SpectralExcitation", "Stepper",
    "TabulatedExcitation", "build_plant", "load_device", "load_hydrodynamics", "simulate",
]
