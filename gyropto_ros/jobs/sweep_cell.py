"""One cell of ``gyropto sweep``: a JONSWAP sea × seed × strategy (× plant variant) on the batch twin, its
cache key, and the hindsight best constant coupling of a sea. No Dask here: the job (``jobs/sweep.py``)
ships these functions to its workers.

``run_cell`` is the batch twin's case runner as ``gyropto evaluate`` has it: the 4-DOF model from the seed
start (ψ(0), ψ̇(0) = the device's calibration × ω0, ϑ̇(0) = N ψ̇(0)), driven by the sea's spectral excitation,
the control rate and the sensor model of ``config/sim.yaml`` (the simulator node's); the law is the pure
``control.Controller`` of ``config/controller.yaml`` fed the measured encoder angles, a fixed strategy
holds its c_c. Metrics over t ≥ ``skip``: sync retention,
mean generator power, *net* power (the mean generator power less the drawdown of the energy stored in the
device over the window: a run that loses the lock spins its flywheel down and that energy did not come
from the sea), power CoV, mean c_c, and the float's motion against the model's limits
(``model.validity``).
"""

from __future__ import annotations

import ast
import dataclasses
import hashlib
import json
import math
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np

from gyropto_ros.config import ConfigError, config_path, load_yaml, number

SWEEP_FILE = "sweep.yaml"
STRATEGIES = ("law", "fixed", "hindsight")
PLANT_KEYS = ("generator_cg", "inertia_flywheel_polar", "gear_ratio", "inertia_float_lever", "stiffness_yaw")


@dataclass(frozen=True)
class Cell:
    """The inputs of one run. ``coupling_cc`` [N m s]: the fixed value, the law's start value, or (hindsight)
    unused; ``search`` (hindsight only): the fixed set and the number of refinement runs. ``plant``: sorted
    (device parameter, factor) pairs applied to the simulated device only (the controller keeps its
    configuration: a plant mismatch)."""

    hs: float  # [m]
    tp: float  # [s]
    gamma: float
    seed: int
    strategy: str
    coupling_cc: float
    duration: float  # [s]
    skip: float = 10.0  # [s]
    ramp: float = 10.0  # [s]
    plant: tuple = ()
    search: tuple = ()

    @property
    def sea(self) -> tuple:
        return (self.hs, self.tp, self.gamma, self.seed, self.duration, self.skip, self.ramp, self.plant)

    @property
    def label(self) -> str:
        return {"law": "law", "hindsight": "hindsight"}.get(self.strategy, f"fixed {self.coupling_cc:g}")

    def fixed(self, coupling_cc: float) -> "Cell":
        return dataclasses.replace(self, strategy="fixed", coupling_cc=float(coupling_cc), search=())


# ---- configuration ----------------------------------------------------------------------------------------
@dataclass(frozen=True)
class SweepConfig:
    """``config/sweep.yaml``, validated."""

    scatter: str
    froude_scale: float
    gamma: float
    seawater_density: float
    fixed_cc: tuple
    hindsight_evaluations: int
    skip: float
    ramp: float
    presets: dict


def load_sweep_config(path: str = SWEEP_FILE) -> SweepConfig:
    p = config_path(path)
    data = load_yaml(p)
    src = str(p)
    fixed = data.get("fixed_cc")
    if not isinstance(fixed, list) or not fixed or any(not isinstance(v, (int, float)) or v <= 0 for v in fixed):
        raise ConfigError(f"fixed_cc = {fixed!r} in {src}: must be a list of couplings > 0 [N m s]")
    presets = data.get("presets")
    if not isinstance(presets, dict) or not presets:
        raise ConfigError(f"presets in {src}: must map names to grids")
    for name, pr in presets.items():
        for key in ("hs_range", "tz_range", "seeds"):
            if not isinstance(pr.get(key), list) or not pr[key]:
                raise ConfigError(f"presets.{name}.{key} in {src}: must be a list")
        number(pr, "merge", f"presets.{name} in {src}", ge=1, integer=True)
        number(pr, "duration", f"presets.{name} in {src}", gt=2 * float(data.get("skip", 10.0)))
    return SweepConfig(
        scatter=str(data.get("scatter", "scatter_north_atlantic.yaml")),
        froude_scale=number(data, "froude_scale", src, gt=0),
        gamma=number(data, "gamma", src, ge=1, le=7),
        seawater_density=number(data, "seawater_density", src, gt=0),
        fixed_cc=tuple(sorted(float(v) for v in fixed)),
        hindsight_evaluations=int(number(data, "hindsight_evaluations", src, ge=0, integer=True)),
        skip=number(data, "skip", src, ge=0),
        ramp=number(data, "ramp", src, ge=0),
        presets=presets,
    )


# ---- cache keys -------------------------------------------------------------------------------------------
_VERSIONED = ("gyropto_ros/model", "gyropto_ros/waves", "gyropto_ros/control", "gyropto_ros/sim",
              "gyropto_ros/metrics.py", "gyropto_ros/config.py", "gyropto_ros/parameters.py", "gyropto_ros/contract.py",
              "gyropto_ros/jobs/sweep_cell.py")
_CONFIG_FILES = ("gyropto.yaml", "hydro.yaml", "hydro_bem.npz", "controller.yaml", "sim.yaml")


def _code(source: bytes) -> bytes:
    """A Python source as its syntax tree without docstrings: comments, docstrings and layout do not change a
    cell's result, so editing them keeps a sweep's cache."""
    tree = ast.parse(source)
    for node in ast.walk(tree):
        body = getattr(node, "body", None)
        if (isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)) and body
                and isinstance(body[0], ast.Expr) and isinstance(body[0].value, ast.Constant)
                and isinstance(body[0].value.value, str)):
            node.body = body[1:] or [ast.Pass()]
    return ast.dump(tree).encode()


@lru_cache(maxsize=1)
def code_version() -> str:
    """A hash of what a cell's result depends on besides its inputs: the code of the model, waves, control,
    simulator, metrics and this runner (their syntax trees, so comments and docstrings do not count), the
    device, hydrodynamics, controller and simulator files, and the versions of numpy, scipy and numba."""
    import numba
    import scipy

    root = Path(__file__).resolve().parents[2]
    h = hashlib.sha256()
    files = []
    for part in _VERSIONED:
        p = root / part
        files += sorted(p.rglob("*.py")) if p.is_dir() else [p]
    files += [config_path(name) for name in _CONFIG_FILES]
    for f in files:
        h.update(f.name.encode())
        data = Path(f).read_bytes()
        h.update(_code(data) if f.suffix == ".py" else data)
    for mod in (np, scipy, numba):
        h.update(f"{mod.__name__}={mod.__version__}".encode())
    return h.hexdigest()[:16]


def cell_key(cell: Cell, version: str) -> str:
    """The cache key of a cell: its inputs and the code version."""
    blob = json.dumps({"cell": dataclasses.asdict(cell), "version": version}, sort_keys=True)
    return hashlib.sha256(blob.encode()).hexdigest()[:32]


# ---- the runner -------------------------------------------------------------------------------------------
@lru_cache(maxsize=8)
def _plant(plant: tuple):
    """The plant (``model.build_plant``) of the device with the ``plant`` factors applied (cached per process)."""
    from gyropto_ros.model import build_plant, load_device

    device = load_device()
    if plant:
        bad = [k for k, _ in plant if k not in PLANT_KEYS]
        if bad:
            raise ConfigError(f"plant variant {bad}: the factors apply to {', '.join(PLANT_KEYS)}")
        device = dataclasses.replace(device, **{k: getattr(device, k) * float(f) for k, f in plant})
    return build_plant(device, dof=4)


@lru_cache(maxsize=1)
def _sim_config():
    from gyropto_ros.sim.config import load_sim_config

    return load_sim_config()


def run_cell(cell: Cell) -> dict:
    """One simulation of a law or fixed cell; returns its metrics (JSON-serialisable scalars)."""
    from gyropto_ros.control import Controller, load_controller_config
    from gyropto_ros.metrics import coefficient_of_variation, sync_retention
    from gyropto_ros.model import SpectralExcitation, simulate
    from gyropto_ros.model.sensors import SensorModel
    from gyropto_ros.model.validity import float_motion
    from gyropto_ros.waves import jonswap

    plant = _plant(cell.plant)
    model, device = plant.model, plant.device
    sim = _sim_config()
    sea = jonswap(cell.hs, cell.tp, cell.gamma, cell.seed, ramp_duration=cell.ramp)
    omega0 = float(sea.peak_frequency)
    excitation = SpectralExcitation(plant.hydro, sea).tabulate(0.0, cell.duration + 1.0, 0.01)
    x0 = plant.seed_state(omega0)
    controller = None
    if cell.strategy == "law":
        core = Controller(load_controller_config())
        sensors = SensorModel(dataclasses.replace(sim.sensor, seed=cell.seed))

        def controller(t, positions, velocities, cc_applied):
            measured, _ = sensors.measure(positions, velocities)
            return core.on_measurement(t, measured, cc_applied).coupling_cc
    elif cell.strategy != "fixed":
        raise ValueError(f"run_cell runs law and fixed cells, not {cell.strategy!r}")

    result = simulate(model, excitation, cell.duration, sim.control_period, coupling_cc=cell.coupling_cc,
                      controller=controller, x0=x0)
    t, power = result.t, result.generator_power
    keep = t >= cell.skip
    i0 = int(np.argmax(keep))
    stored = result.energy
    drawdown = float(stored[i0] - stored[-1]) / float(t[-1] - t[i0])
    motion = float_motion(result.positions[keep, 0], result.positions[keep, 1], sea.elevation(t[keep]),
                          device.lever_length, 0.5 * device.float_diameter)
    out = {
        "retention": sync_retention(t, result.ring_speed, omega0, after=cell.skip),
        "mean_power": float(np.mean(power[keep])),
        "net_power": float(np.mean(power[keep])) - drawdown,
        "power_cov": coefficient_of_variation(power[keep]),
        "mean_cc": float(np.mean(result.coupling_cc[keep])),
        "valid": motion.valid,
        "problems": "; ".join(motion.problems()),
    }
    out.update(motion.as_dict())
    return out


def hindsight_best_constant(cell: Cell, fixed: dict, run=run_cell) -> dict:
    """The best constant c_c for this sea with the sea known: the fixed-set run of highest net power
    (``fixed``: {c_c: result}), refined by a golden-section search on log c_c between its neighbours in the set
    with ``cell.search[1]`` more runs (``run(cell.fixed(cc))``); no refinement when no fixed c_c makes net
    power (nothing to refine). Returns the best run's result with its ``coupling_cc`` and the c_c tried
    (``tried``: "c_c:net power" pairs)."""
    ccs = sorted(fixed)
    tried = {cc: fixed[cc] for cc in ccs}
    best = max(ccs, key=lambda cc: fixed[cc]["net_power"])
    evaluations = int(cell.search[1]) if len(cell.search) > 1 else 0
    k = ccs.index(best)
    lo, hi = math.log(ccs[max(k - 1, 0)]), math.log(ccs[min(k + 1, len(ccs) - 1)])
    if evaluations and hi > lo and fixed[best]["net_power"] > 0:
        g = (math.sqrt(5.0) - 1.0) / 2.0

        def power(x):
            cc = float(f"{math.exp(x):.4g}")
            if cc not in tried:
                tried[cc] = run(cell.fixed(cc))
            return tried[cc]["net_power"]

        a, b = lo, hi
        c, d = b - g * (b - a), a + g * (b - a)
        fc = power(c)
        fd = power(d) if evaluations > 1 else -math.inf
        for _ in range(evaluations - 2):
            if fc >= fd:
                b, d, fd = d, c, fc
                c = b - g * (b - a)
                fc = power(c)
            else:
                a, c, fc = c, d, fd
                d = a + g * (b - a)
                fd = power(d)
        best = max(tried, key=lambda cc: tried[cc]["net_power"])
    out = dict(tried[best])
    out["coupling_cc"] = best
    out["tried"] = ", ".join(f"{cc:.4g}:{tried[cc]['net_power']:.3f}" for cc in sorted(tried))
    return out
