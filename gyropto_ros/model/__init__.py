"""Pure model of the GyroPTO device (no rclpy): parameters, dynamics, hydrodynamics, integrators.

Equations, conventions and the state vector: docs/model.md and ``gyropto_ros.model.dynamics``.
"""

from gyropto_ros.model.dynamics import GyroptoModel
from gyropto_ros.model.integrator import DEFAULT_STEP, Stepper
from gyropto_ros.model.parameters import DeviceParameters, SeedCalibration, load_device
from gyropto_ros.model.simulate import SimulationResult, simulate

# hydrodynamics and excitation (model/hydro.py, model/excitation.py), loaded on first use
_LAZY = {
    "load_hydrodynamics": "gyropto_ros.model.hydro",
    "Hydrodynamics": "gyropto_ros.model.hydro",
    "RadiationStateSpace": "gyropto_ros.model.hydro",
    "SpectralExcitation": "gyropto_ros.model.excitation",
    "TabulatedExcitation": "gyropto_ros.model.excitation",
    "ElevationExcitation": "gyropto_ros.model.excitation",
}


def __getattr__(name):
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


# the lazy names stay out of __all__ so that `import *` works before hydro.py/excitation.py exist
__all__ = ["DEFAULT_STEP", "DeviceParameters", "GyroptoModel", "SeedCalibration", "SimulationResult", "Stepper",
           "load_device", "simulate"]
