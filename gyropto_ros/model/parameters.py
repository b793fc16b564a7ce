"""Device parameters of the GyroPTO (``config/gyropto.yaml``) as a frozen, validated dataclass.

Names as in docs/model.md, the paper's symbols in brackets. SI units throughout.
Derived inertias (docs/model.md §3):

- ``inertia_float`` J1 = float + lever + gyro masses about the joint + ring and flywheel diametral inertias,
- ``inertia_gyro`` J3 = Jp − Jd,
- ``inertia_ring`` J2 = I_ring,polar + Jd + Jp N² (3-DOF, spin axis and flywheel rigid),
- ``inertia_ring_free`` J2r = I_ring,polar + Jd (4-DOF, the flywheel a DOF of its own).
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field

from gyropto_ros.config import ConfigError, choice, config_path, load_yaml, number, section

GENERATOR_LOCATIONS = ("flywheel", "spin_shaft")


@dataclass(frozen=True)
class SeedCalibration:
    """The seed reproduction (docs/model.md §9), from ``calibration:``: the harmonic and two-harmonic seas (preset
    names of ``config/sea_states.yaml``) and the initial state: ring angle ``initial_ring`` ψ(0) [rad] and
    ``initial_ring_speed`` ψ̇(0) in units of the sea's peak frequency ω0 (its sign = sense of rotation);
    the flywheel starts at N ψ̇(0), the float at rest.
    """

    harmonic_sea: str = "harmonic_seed"
    two_harmonic_sea: str = "two_harmonic"
    initial_ring: float = 3.5
    initial_ring_speed: float = -1.0


@dataclass(frozen=True)
class DeviceParameters:
    """GyroPTO device (config/gyropto.yaml). Every value validated on construction (ConfigError names key and range)."""

    float_diameter: float  # d [m]
    float_cylinder_height: float  # c [m]
    lever_length: float  # a [m]
    inertia_float_lever: float  # float + lever + gyro masses about the joint [kg m²]
    stiffness_yaw: float  # K3 [N m/rad]
    water_density: float  # ρ [kg/m³]
    gravity: float  # g [m/s²]
    inertia_flywheel_polar: float  # Jp [kg m²]
    inertia_flywheel_diametral: float  # Jd [kg m²]
    inertia_ring_polar: float  # [kg m²]
    inertia_ring_diametral: float  # [kg m²]
    gear_ratio: float  # N [-]
    coupling_cc: float  # c_c [N m s]
    generator_cg: float  # c_g [N m s]
    generator_location: str = "flywheel"
    calibration: SeedCalibration = field(default_factory=SeedCalibration)
    source: str | None = None

    def __post_init__(self):
        src = self.source
        positive = ("float_diameter", "lever_length", "inertia_float_lever", "water_density", "gravity",
                    "inertia_flywheel_polar", "inertia_flywheel_diametral", "inertia_ring_polar",
                    "gear_ratio")
        for key in positive:
            number({key: getattr(self, key)}, key, src, gt=0)
        for key in ("float_cylinder_height", "stiffness_yaw", "inertia_ring_diametral", "coupling_cc",
                    "generator_cg"):
            number({key: getattr(self, key)}, key, src, ge=0)
        if not self.inertia_flywheel_diametral < self.inertia_flywheel_polar:
            raise ConfigError(
                f"inertia_flywheel_diametral = {self.inertia_flywheel_diametral}{_where(src)}: must be < "
                f"inertia_flywheel_polar ({self.inertia_flywheel_polar}) (a disc-like flywheel, J3 = Jp − Jd > 0)")
        choice({"generator_location": self.generator_location}, "generator_location", GENERATOR_LOCATIONS, src)

    # derived quantities (docs/model.md §3, docs/model_hydro.md)
    @property
    def inertia_float(self) -> float:
        """J1 [kg m²]: float, lever and gyro masses about the joint plus ring and flywheel diametral inertias."""
        return self.inertia_float_lever + self.inertia_ring_diametral + self.inertia_flywheel_diametral

    @property
    def inertia_gyro(self) -> float:
        """J3 = Jp − Jd [kg m²]."""
        return self.inertia_flywheel_polar - self.inertia_flywheel_diametral

    @property
    def inertia_ring(self) -> float:
        """J2 = I_ring,polar + Jd + Jp N² [kg m²] (3-DOF)."""
        return self.inertia_ring_free + self.inertia_flywheel_polar * self.gear_ratio ** 2

    @property
    def inertia_ring_free(self) -> float:
        """J2r = I_ring,polar + Jd [kg m²] (4-DOF)."""
        return self.inertia_ring_polar + self.inertia_flywheel_diametral

    @property
    def waterplane_area(self) -> float:
        """A_wp [m²] of the half-submerged float: circle of diameter d plus the cylinder's d × c strip
        (cylinder axis horizontal)."""
        d = self.float_diameter
        return math.pi * d * d / 4.0 + d * self.float_cylinder_height

    @property
    def stiffness_pitch(self) -> float:
        """Hydrostatic K1 = ρ g A_wp a² [N m/rad]."""
        return self.water_density * self.gravity * self.waterplane_area * self.lever_length ** 2


def _where(source: str | None) -> str:
    return f" in {source}" if source else ""


def _calibration(data, source) -> SeedCalibration:
    if "calibration" not in data:
        return SeedCalibration()
    cal = section(data, "calibration", source)
    names = {}
    for key in ("harmonic_sea", "two_harmonic_sea"):
        value = cal.get(key, getattr(SeedCalibration, key))
        if not isinstance(value, str) or not value:
            raise ConfigError(f"{key} = {value!r}{_where(source)}: must be a preset name of sea_states.yaml")
        names[key] = value
    return SeedCalibration(
        **names,
        initial_ring=number(cal, "initial_ring", source),
        initial_ring_speed=number(cal, "initial_ring_speed", source, ge=-2, le=2),
    )


def load_device(path: str | os.PathLike = "gyropto.yaml") -> DeviceParameters:
    """Device parameters from ``path`` (a file, or a name in ``config/``); ConfigError on bad or missing keys."""
    p = config_path(path)
    data = load_yaml(p)
    src = str(p)
    flt = section(data, "float", src)
    water = section(data, "water", src)
    gyro = section(data, "gyro", src)
    pto = section(data, "pto", src)
    return DeviceParameters(
        float_diameter=number(flt, "diameter", src, gt=0),
        float_cylinder_height=number(flt, "cylinder_height", src, ge=0),
        lever_length=number(flt, "lever_length", src, gt=0),
        inertia_float_lever=number(flt, "inertia_float_lever", src, gt=0),
        stiffness_yaw=number(flt, "stiffness_yaw", src, ge=0),
        water_density=number(water, "density", src, gt=0),
        gravity=number(water, "gravity", src, gt=0),
        inertia_flywheel_polar=number(gyro, "inertia_flywheel_polar", src, gt=0),
        inertia_flywheel_diametral=number(gyro, "inertia_flywheel_diametral", src, gt=0),
        inertia_ring_polar=number(gyro, "inertia_ring_polar", src, gt=0),
        inertia_ring_diametral=number(gyro, "inertia_ring_diametral", src, ge=0),
        gear_ratio=number(gyro, "gear_ratio", src, gt=1),
        coupling_cc=number(pto, "coupling_cc", src, ge=0),
        generator_cg=number(pto, "generator_cg", src, ge=0),
        generator_location=choice(pto, "generator_location", GENERATOR_LOCATIONS, src, default="flywheel"),
        calibration=_calibration(data, src),
        source=src,
    )
