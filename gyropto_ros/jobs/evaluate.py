"""``gyropto evaluate``: the evaluation protocol of the semi-active c_c law (batch, no ROS; docs/control.md §5).

The law is judged on seas it was not tuned on, in plants it was not tuned for, against every fixed c_c and
against the best that hindsight allows:

- **Seas.** ``TUNING_SEAS`` (the only seas any gain was chosen on) and ``HELD_OUT_SEAS`` (a 5 × 5 grid,
  Hs 0.3–0.7 m × Tp 1.6–2.5 s, JONSWAP γ 3.3, one seed per sea from ``HELD_OUT_SEED0`` on) are disjoint: no
  (Hs, Tp) pair and no seed is shared (``check_disjoint``, tested). Each sea's steepness Hs/Lp (deep-water
  Lp = g Tp²/2π) is reported and flagged beyond ``STEEPNESS_LIMIT``, as is each run's float motion against
  the model's assumptions (``model.validity``).
- **Cases.** ``CASES``: the nominal plant and the mismatches — c_g and Jp ± 20 % in the simulated device,
  the float's inertia about the joint ± 20 % (an error of the predictive mode's own model of the device)
  (the controller keeps its configuration), the coupling driver's gain ± 20 % (applied = gain × command;
  the controller is told its own command), encoder noise × 3 (the angle-noise σ, quantisation included),
  and the measurement period's jitter (±20 % of the period) with 5 % of the samples dropped.
- **Policies.** The law (the pure ``control.Controller`` on the simulated encoder angles, as the node runs
  it); fixed c_c at each of ``FIXED_SWEEP``; the hindsight bounds, with the sea known: the best constant
  per sea (the fixed run of highest net power), and a piecewise-constant schedule over ``SEGMENT`` s
  segments found by a greedy search (``piecewise_bound``): by energy alone, and sync first (the most energy
  among the values that keep the ring in the band about as well as the best of them, ``SYNC_FIRST_SLACK``).
- **Metrics** over t ≥ ``SKIP`` (or ``--after``, to judge the device past its seeded start): sync retention
  (``gyropto_ros.metrics``: the 10 s mean of |ψ̇| within ±25 % of ω0); the lock view (``locked``: that mean at
  or above the band's lower edge, a lock above the band counting as success); **net power** [W]: the mean
  generator power plus the change of the kinetic energy stored in the spin of the ring and the flywheel over the
  window divided by its length (energy drawn from the flywheel's start speed is not credited as harvest, energy
  banked in it is); the power's coefficient of variation.
- **Targets** (``targets``) per case: the law is not dominated by any fixed c_c on the aggregate (mean
  retention, mean net power); its mean retention is ≥ the best fixed c_c's + 0.05 at no less mean power
  (best = highest mean retention); it is dominated (a fixed c_c at least as good on both) in at most 3 of
  the 25 held-out seas (scaled to the case's number of seas); its mean power is ≥ 90 % of the piecewise
  bound's at equal or better mean retention. Reported beside them, not a target: the law's power against
  the sync-first bound's.

Every number of the device, the sensors, the start and the control rate comes from the configuration
(``config/gyropto.yaml``, ``sim.yaml``, ``controller.yaml``).
Outputs in ``--out``: ``evaluation.json`` (every run), ``evaluation.md`` (the tables), ``pareto_<case>.png``.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import os
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np

SKIP = 10.0  # [s] metrics start after one sync window
SEGMENT = 20.0  # [s] segment of the piecewise-constant hindsight schedule
LOOKAHEAD = 20.0  # [s] the greedy search scores each segment's value over the segment and this long after
FIXED_SWEEP = (0.005, 0.006, 0.0075, 0.009, 0.01, 0.0125, 0.015, 0.02, 0.025, 0.03, 0.052, 0.1)  # [N m s]
PIECEWISE_VALUES = (0.005, 0.0075, 0.01, 0.015, 0.02, 0.03, 0.052, 0.1)  # [N m s] candidates per segment
WAVE_PREVIEW = 20.0  # [s] how far the wave stream's elevation leads the clock for the law's predictive mode
SYNC_FIRST_SLACK = 0.05  # the sync-first bound takes the most energy among the values whose in-band share of
#                          a segment and its lookahead is within this of the best value's
BOUNDS = {"schedule": "piecewise bound", "sync schedule": "sync-first bound"}  # policy → label
GAMMA = 3.3
RAMP = 10.0  # [s] cosine ramp of the seas
GRAVITY = 9.81  # [m/s²]
STEEPNESS_LIMIT = 1.0 / 15.0  # Hs/Lp beyond which a sea is steeper than the wind seas of nature (DNV-RP-C205)
# Held out: a 5 × 5 grid, one seed each (301 …); never used to choose a gain.
HELD_OUT_HS = (0.3, 0.4, 0.5, 0.6, 0.7)  # [m]
HELD_OUT_TP = (1.6, 1.825, 2.05, 2.275, 2.5)  # [s]
HELD_OUT_SEED0 = 301
# Tuning: the only seas the gains were chosen on (docs/control.md §2): off the held-out grid, seeds 1–4.
TUNING_HS = (0.35, 0.45, 0.55, 0.65)
TUNING_TP = (1.7, 1.95, 2.4)
TUNING_SEEDS = (1, 2)
# The seas of the law's first tuning (seeds 1–2), kept here so that disjointness covers them too.
EARLIER_TUNING = tuple((hs, tp, s) for hs, tp in ((0.4, 1.8), (0.5, 1.8), (0.6, 1.8), (0.5, 2.2)) for s in (1, 2))
# With --mismatch-seas subgrid the mismatch cases run on this 3 × 3 sub-grid of the held-out seas only: a quick
# check (a third of the runs) whose verdicts hang on one or two seas; the default runs every case on all 25.
MISMATCH_HS = (0.3, 0.5, 0.7)
MISMATCH_TP = (1.6, 2.05, 2.5)


@dataclass(frozen=True)
class Sea:
    hs: float  # [m]
    tp: float  # [s]
    seed: int
    gamma: float = GAMMA

    @property
    def label(self) -> str:
        return f"Hs {self.hs:g} Tp {self.tp:g} s{self.seed}"

    @property
    def steepness(self) -> float:
        """Hs / Lp with the deep-water peak wavelength Lp = g Tp² / 2π."""
        return self.hs / (GRAVITY * self.tp ** 2 / (2.0 * math.pi))


def held_out_seas() -> list[Sea]:
    return [Sea(hs, tp, HELD_OUT_SEED0 + i * len(HELD_OUT_TP) + j)
            for i, hs in enumerate(HELD_OUT_HS) for j, tp in enumerate(HELD_OUT_TP)]


def tuning_seas(seeds: tuple = TUNING_SEEDS) -> list[Sea]:
    """The tuning grid (``TUNING_HS`` × ``TUNING_TP``), one sea per seed of ``seeds`` at each point: the protocol's
    tuning seas with the default, a larger tuning set with more seeds (refused if a seed is held out:
    ``check_disjoint``)."""
    return [Sea(hs, tp, s) for hs in TUNING_HS for tp in TUNING_TP for s in seeds]


def mismatch_seas() -> list[Sea]:
    return [s for s in held_out_seas() if s.hs in MISMATCH_HS and s.tp in MISMATCH_TP]


def check_disjoint(tuning, held_out) -> list[str]:
    """Why ``tuning`` and ``held_out`` (Seas, or (hs, tp, seed) triples) are not disjoint: a shared seed or a
    shared (Hs, Tp) pair. Empty: disjoint."""
    def key(s):
        return (s.hs, s.tp, s.seed) if isinstance(s, Sea) else tuple(s)

    a, b = [key(s) for s in tuning], [key(s) for s in held_out]
    out = [f"seed {x} in both" for x in sorted({s[2] for s in a} & {s[2] for s in b})]
    out += [f"Hs {x[0]:g} Tp {x[1]:g} in both" for x in sorted({s[:2] for s in a} & {s[:2] for s in b})]
    return out


@dataclass(frozen=True)
class Mismatch:
    """A plant-mismatch case: factors on the simulated device, the coupling driver and the measurements."""

    name: str
    generator_cg: float = 1.0  # × the device's c_g
    inertia_flywheel_polar: float = 1.0  # × the device's Jp
    inertia_float_lever: float = 1.0  # × the float's own inertia about the joint (the predictive mode identifies it)
    driver_gain: float = 1.0  # applied c_c = gain × command
    noise: float = 1.0  # × the encoders' angle-noise σ (quantisation included)
    jitter: float = 0.0  # sample instants moved by ±jitter × period (uniform)
    drop: float = 0.0  # fraction of the samples lost (the held command stays)

    @property
    def plant(self) -> tuple:
        return tuple((k, f) for k, f in (("generator_cg", self.generator_cg),
                                         ("inertia_flywheel_polar", self.inertia_flywheel_polar),
                                         ("inertia_float_lever", self.inertia_float_lever)) if f != 1.0)


CASES = (Mismatch("nominal"),
         Mismatch("c_g +20 %", generator_cg=1.2), Mismatch("c_g -20 %", generator_cg=0.8),
         Mismatch("Jp +20 %", inertia_flywheel_polar=1.2), Mismatch("Jp -20 %", inertia_flywheel_polar=0.8),
         Mismatch("driver +20 %", driver_gain=1.2), Mismatch("driver -20 %", driver_gain=0.8),
         Mismatch("noise x3", noise=3.0), Mismatch("jitter + 5 % drops", jitter=0.2, drop=0.05),
         Mismatch("float inertia +20 %", inertia_float_lever=1.2),
         Mismatch("float inertia -20 %", inertia_float_lever=0.8))


@dataclass(frozen=True)
class Run:
    sea: Sea
    case: Mismatch
    policy: str  # "law" | "fixed" | "schedule" | "sync schedule" (the two bounds' schedules)
    coupling_cc: float = 0.0  # the fixed value
    schedule: tuple = ()  # the applied c_c per SEGMENT (the schedules)
    duration: float = 120.0
    overrides: tuple = ()  # (key, value) pairs on the controller configuration (tuning)
    plan_plant: tuple = ()  # factors on the predictive mode's model of the device (probes only; the protocol: none)
    after: float = SKIP  # [s] the metrics are taken over t ≥ this (``--after``: past the seeded start)

    @property
    def label(self) -> str:
        return {"law": "law", **BOUNDS}.get(self.policy, f"fixed {self.coupling_cc:g}")


# ---- model assembly ----------------------------------------------------------------------------------------
@lru_cache(maxsize=8)
def assemble(plant: tuple = ()):
    """(the Plant, the sim config) of the configured device with the ``plant`` factors ((key, factor) pairs on
    DeviceParameters) applied; cached per process."""
    from gyropto_ros.model import load_device
    from gyropto_ros.model.plant import build_plant
    from gyropto_ros.sim import load_sim_config

    sim = load_sim_config()
    device = load_device()
    if plant:
        device = dataclasses.replace(device, **{k: getattr(device, k) * f for k, f in plant})
    return build_plant(device, dof=sim.dof), sim


def _excitation(sea: Sea, hydro, duration: float):
    from gyropto_ros.model import SpectralExcitation
    from gyropto_ros.waves import jonswap

    spectrum = jonswap(sea.hs, sea.tp, sea.gamma, sea.seed, ramp_duration=RAMP)
    return spectrum, SpectralExcitation(hydro, spectrum).tabulate(0.0, duration + LOOKAHEAD + 1.0, 0.01)


def _law(run: Run, sim, period: float, spectrum=None):
    """The controller callback of ``simulate``: sensors → (jitter, drops) → Controller → driver gain. With the
    predictive mode on (``law_plan_every`` > 0) the Controller has the configured device's model and the sea's
    elevation on the wave stream's 50 Hz grid, ``WAVE_PREVIEW`` s ahead of each measurement, and (unless the
    configuration sets one) the sea's peak frequency as ``law_plan_peak_frequency``."""
    from gyropto_ros.control import Controller, load_controller_config
    from gyropto_ros.model.sensors import SensorConfig, SensorModel

    config = load_controller_config()
    if run.overrides:
        config = config.replace(**dict(run.overrides))
    predictive = config.law_plan_every > 0.0 and spectrum is not None
    if predictive and config.law_plan_peak_frequency == 0.0:  # the programmed sea's ω0, as a flume's operator knows it
        config = config.replace(law_plan_peak_frequency=float(spectrum.peak_frequency))
    core = Controller(config, plan_model=assemble(run.plan_plant)[0].model if predictive else None)
    wave_period = sim.wave_sample_period
    wave = {"next": 0}  # grid index of the next elevation sample to give
    if predictive:
        wave["eta"] = spectrum.elevation(wave_period * np.arange(int((run.duration + WAVE_PREVIEW) / wave_period) + 2))
    s, case = sim.sensor, run.case
    noise = s.position_noise
    if case.noise != 1.0:  # total σ × noise: quantisation q/√12 plus the position noise, the rest added here
        q2 = [(2 * math.pi / c) ** 2 / 12.0 if c else 0.0 for c in s.encoder_counts]
        noise = tuple(math.sqrt(max(case.noise ** 2 * (qq + n * n) - qq, 0.0)) for qq, n in zip(q2, noise, strict=True))
    sensors = SensorModel(SensorConfig(s.encoder_counts, noise, s.velocity_noise, run.sea.seed))
    rng = np.random.default_rng(10_000 + run.sea.seed)
    state = {"command": config.coupling_cc_safe}

    def controller(t, positions, velocities, cc_applied):
        if predictive:
            last = min(int((t + WAVE_PREVIEW) / wave_period + 1e-9), len(wave["eta"]) - 1)
            for i in range(wave["next"], last + 1):
                core.on_wave_sample(i * wave_period, wave["eta"][i])
            wave["next"] = max(wave["next"], last + 1)
        shift = case.jitter * period * rng.uniform(-1.0, 1.0) if case.jitter else 0.0
        dropped = case.drop and rng.uniform() < case.drop
        if not dropped:
            measured, _ = sensors.measure(positions + velocities * shift, velocities)
            state["command"] = core.on_measurement(t + shift, measured, state["command"]).coupling_cc
        return case.driver_gain * state["command"]

    return controller


def simulate_run(run: Run):
    """One simulation of ``run``: (its ``SimulationResult``, the sea's spectrum, the sea's peak frequency ω0)."""
    from gyropto_ros.model import simulate
    from gyropto_ros.model.simulate import SimulationResult

    plant, sim = assemble(run.case.plant)
    model, period = plant.model, sim.control_period
    spectrum, excitation = _excitation(run.sea, plant.hydro, run.duration)
    omega0 = float(spectrum.peak_frequency)
    x0 = plant.seed_state(omega0)
    if run.policy == "law":
        result = simulate(model, excitation, run.duration, period, coupling_cc=model.device.coupling_cc,
                          controller=_law(run, sim, period, spectrum), x0=x0, step=sim.physics_step)
    else:
        values = (run.schedule if run.policy in BOUNDS else (run.coupling_cc,))
        gain = run.case.driver_gain if run.policy == "fixed" else 1.0  # a schedule is of applied values
        t, states, ccs = _open_loop(model, excitation, x0, run.duration, [gain * v for v in values], period,
                                    sim.physics_step)
        m1, m3 = excitation.moments(t)
        result = SimulationResult(model, t, states, ccs, m1, m3, sim.physics_step)
    return result, spectrum, omega0


def override_value(text: str) -> float | str:
    """A controller parameter's value as ``--set KEY=VALUE`` gives it: a number, else a string parameter's
    choice (the configuration checks either)."""
    try:
        return float(text)
    except ValueError:
        return text.strip()


def run_policy(run: Run) -> dict:
    """One simulation; the run's metrics (and a thinned trace for the plots)."""
    t0 = time.perf_counter()
    result, spectrum, omega0 = simulate_run(run)
    period = assemble(run.case.plant)[1].control_period
    out = metrics(result, spectrum, omega0, run.after)
    out.update(sea=run.sea.label, hs=run.sea.hs, tp=run.sea.tp, seed=run.sea.seed, steepness=run.sea.steepness,
               case=run.case.name, policy=run.label, seconds=time.perf_counter() - t0)
    if run.policy in BOUNDS:
        out["schedule"] = list(run.schedule)
    every = max(1, int(round(0.5 / period)))
    out["trace_t"] = result.t[::every].tolist()
    out["trace_ring"] = result.ring_speed[::every].tolist()
    out["trace_cc"] = result.coupling_cc[::every].tolist()
    return out


def _open_loop(model, excitation, x0, duration: float, values, period: float, step: float):
    """States at the control instants under c_c ``values[k]`` over [k·SEGMENT, (k+1)·SEGMENT) (the last value
    holds to the end), through the compiled kernel."""
    from gyropto_ros.model.integrator import Stepper

    n_sub = max(1, int(math.ceil(period / step - 1e-9)))
    stepper = Stepper(model, period / n_sub)
    n = int(round(duration / period))
    per_segment = int(round(SEGMENT / period))
    t = period * np.arange(n + 1)
    states = np.empty((n + 1, model.n_states))
    ccs = np.empty(n + 1)
    states[0] = x = np.asarray(x0, dtype=float)
    k = 0
    while k < n:
        m = min(per_segment - k % per_segment, n - k)
        cc = float(values[min(k // per_segment, len(values) - 1)])
        rec, x, _ = stepper.run(t[k], x, m * period, cc, excitation, record_every=n_sub)
        states[k + 1:k + 1 + m] = rec
        ccs[k:k + m] = cc
        k += m
    ccs[-1] = ccs[-2] if n else ccs[0]
    return t, states, ccs


def spin_metrics(t, ring_speed, power, stored, coupling_cc, omega0: float, after: float = SKIP) -> dict:
    """The protocol's synchronisation and power metrics over t ≥ ``after`` from the arrays of one run: times [s],
    the ring's speed ψ̇ [rad/s], the generator power [W], the stored spin energy [J] and the applied c_c
    [N m s] at those times (a ROS run's bag gives the same arrays)."""
    from gyropto_ros.metrics import SYNC_TOLERANCE, SYNC_WINDOW, coefficient_of_variation, sync_retention, trailing_mean

    t, power, stored, coupling_cc = (np.asarray(a, dtype=float) for a in (t, power, stored, coupling_cc))
    keep = t >= after
    i0 = int(np.argmax(keep))
    span = float(t[-1] - t[i0])
    mean_power = float(np.mean(power[keep]))
    mean = np.abs(trailing_mean(t, ring_speed, SYNC_WINDOW))[keep]
    return {"omega0": omega0,
            "retention": sync_retention(t, ring_speed, omega0, after=after),
            "locked": float(np.mean(mean >= (1 - SYNC_TOLERANCE) * omega0)),
            "above_band": float(np.mean(mean > (1 + SYNC_TOLERANCE) * omega0)),
            "net_power": mean_power + float(stored[-1] - stored[i0]) / span, "mean_power": mean_power,
            "power_cov": coefficient_of_variation(power[keep]),
            "mean_cc": float(np.mean(coupling_cc[keep]))}


def metrics(result, spectrum, omega0: float, after: float = SKIP) -> dict:
    """The protocol's metrics of one run over t ≥ ``after`` (module docstring)."""
    from gyropto_ros.model.validity import float_motion

    t = result.t
    keep = t >= after
    out = spin_metrics(t, result.ring_speed, result.generator_power, result.model.spin_energy(result.states),
                       result.coupling_cc, omega0, after)
    device = result.model.device
    motion = float_motion(result.positions[keep, 0], result.positions[keep, 1], spectrum.elevation(t[keep]),
                          device.lever_length, 0.5 * device.float_diameter)
    out.update(tilt_rms=float(np.sqrt(np.var(result.positions[keep, 0]) + np.var(result.positions[keep, 1]))),
               valid=motion.valid, problems="; ".join(motion.problems()))
    return out


# ---- hindsight -------------------------------------------------------------------------------------------
def piecewise_bound(sea: Sea, case: Mismatch, duration: float, sync_first: bool = False,
                    values=PIECEWISE_VALUES, predict_plant: tuple | None = None, after: float = SKIP) -> dict:
    """The hindsight piecewise-constant schedule: greedily, segment by segment (``SEGMENT`` s), an applied c_c
    of ``values`` chosen from the runs of each over the segment and the ``LOOKAHEAD`` s after it (holding the
    same value), from the state the schedule so far reached, with the sea known: the one of most net energy,
    or with ``sync_first`` the one of most net energy among those whose share of that time in the band
    (``metrics.sync_mask`` on the schedule's ring speed so far and the candidate's) is within
    ``SYNC_FIRST_SLACK`` of the best candidate's (``pick``). The candidates are run on the case's own plant
    (hindsight), or on ``predict_plant`` ((key, factor) pairs as ``Mismatch.plant``: a search that predicts with
    a wrong model, from the true state) while the schedule advances on the case's. Returns the schedule's run
    (``run_policy`` of policy "schedule" or "sync schedule", its metrics over t ≥ ``after``) and the search's
    cost."""
    from gyropto_ros.control.predict import band_share, net_energy
    from gyropto_ros.metrics import SYNC_WINDOW
    from gyropto_ros.model.integrator import Stepper

    t0 = time.perf_counter()
    plant, sim = assemble(case.plant)
    model, period = plant.model, sim.control_period
    spectrum, excitation = _excitation(sea, plant.hydro, duration)
    omega0 = float(spectrum.peak_frequency)
    x = plant.seed_state(omega0)
    n_sub = max(1, int(math.ceil(period / sim.physics_step - 1e-9)))
    stepper = Stepper(model, period / n_sub)
    if predict_plant is None or tuple(predict_plant) == tuple(case.plant):
        predictor, guess = stepper, model
    else:
        guess = assemble(tuple(predict_plant))[0].model
        predictor = Stepper(guess, period / n_sub)
    keep = int(math.ceil(SYNC_WINDOW / period)) + 1  # the ring-speed history the band test needs
    history = model.joint_velocities(x[None, :])[:, 2]  # ψ̇ at the control instants so far, up to now (≤ keep)
    schedule = []
    n_segments = int(math.ceil(duration / SEGMENT - 1e-9))
    for k in range(n_segments):
        start = k * SEGMENT
        length = min(SEGMENT, duration - start)
        horizon = length + min(LOOKAHEAD, duration - start - length) if k < n_segments - 1 else length
        candidates = []
        for cc in values:
            rec, _, _ = predictor.run(start, x, horizon, cc, excitation, record_every=n_sub)
            energy = net_energy(guess, np.vstack([x[None, :], rec]), period)
            share = 1.0
            if sync_first:  # the band test on the trailing mean of ψ̇, the schedule's history before the candidate's
                ring = np.concatenate([history, guess.joint_velocities(rec)[:, 2]])
                share = band_share(period * np.arange(len(ring)), ring, omega0, len(history))
            candidates.append((share, energy, cc))
        best = pick(candidates, sync_first)
        schedule.append(best)
        rec, x, _ = stepper.run(start, x, length, best, excitation, record_every=n_sub if sync_first else 0)
        if sync_first:
            history = np.concatenate([history, model.joint_velocities(rec)[:, 2]])[-keep:]
    policy = "sync schedule" if sync_first else "schedule"
    out = run_policy(Run(sea, case, policy, schedule=tuple(schedule), duration=duration, after=after))
    out["seconds"] = time.perf_counter() - t0
    return out


def pick(candidates: list[tuple[float, float, float]], sync_first: bool) -> float:
    """The c_c of ``candidates`` ((in-band share, net energy, c_c) each): the most energy, or with
    ``sync_first`` the most energy among those whose share is within ``SYNC_FIRST_SLACK`` of the best share."""
    from gyropto_ros.control.predict import pick as pick_within

    return pick_within(candidates, SYNC_FIRST_SLACK if sync_first else math.inf)


# ---- the protocol ------------------------------------------------------------------------------------------
def _job(item):
    kind, arg = item
    if kind == "bound":  # arg: (sea, case, duration, sync_first, after)
        sea, case, duration, sync_first, after = arg
        return piecewise_bound(sea, case, duration, sync_first, after=after)
    return run_policy(arg)


def jobs(seas, case: Mismatch, duration: float, bounds: bool, overrides=(), fixed=FIXED_SWEEP,
         after: float = SKIP) -> list:
    out = []
    for sea in seas:
        out.append(("run", Run(sea, case, "law", duration=duration, overrides=tuple(overrides), after=after)))
        if case.noise == 1.0 and case.jitter == 0.0 and case.drop == 0.0 or case.name == "nominal":
            out += [("run", Run(sea, case, "fixed", cc, duration=duration, after=after)) for cc in fixed]
            if bounds and case.driver_gain == 1.0:
                out += [("bound", (sea, case, duration, sync_first, after)) for sync_first in (False, True)]
    return out


def fill_shared(results: list[dict], cases) -> list[dict]:
    """Copy the nominal fixed runs and bound into the measurement-mismatch cases, the plant's bound into the
    driver cases (same applied c_c, same plant)."""
    out = list(results)
    for case in cases:
        src = "nominal" if (case.noise != 1.0 or case.jitter or case.drop or case.driver_gain != 1.0) else None
        if src is None or case.name == "nominal":
            continue
        seas = {r["sea"] for r in results if r["case"] == case.name}
        have = {r["policy"] for r in results if r["case"] == case.name}
        for r in results:
            if r["case"] == src and r["sea"] in seas and r["policy"] != "law" and r["policy"] not in have:
                out.append({**r, "case": case.name, "shared_from": src})
    return out


def dominates(a: dict, b: dict) -> bool:
    """``a`` at least as good as ``b`` on both retention and net power."""
    return a["retention"] >= b["retention"] and a["net_power"] >= b["net_power"]


def summarize(results: list[dict], n_reference_seas: int = 25) -> dict:
    """Per case: the aggregate table, the per-sea dominance count, the bounds and the targets."""
    out = {}
    for case in dict.fromkeys(r["case"] for r in results):
        rs = [r for r in results if r["case"] == case]
        seas = list(dict.fromkeys(r["sea"] for r in rs))
        by_sea = {s: {r["policy"]: r for r in rs if r["sea"] == s} for s in seas}
        fixed = sorted({r["policy"] for r in rs if r["policy"].startswith("fixed")}, key=lambda p: float(p.split()[1]))
        table = {}
        for p in ["law"] + fixed + list(BOUNDS.values()):
            prs = [by_sea[s][p] for s in seas if p in by_sea[s]]
            if len(prs) == len(seas):
                table[p] = _aggregate(prs)
        best_const = []
        for s in seas:
            fx = [by_sea[s][p] for p in fixed]
            if fx:
                best_const.append(max(fx, key=lambda r: r["net_power"]))
        if len(best_const) == len(seas):
            table["best constant"] = _aggregate(best_const)
        law = table.get("law")
        dominated = [s for s in seas if any(dominates(by_sea[s][p], by_sea[s]["law"]) for p in fixed)]
        valid = [s for s in seas if by_sea[s]["law"]["valid"] and by_sea[s]["law"]["steepness"] <= STEEPNESS_LIMIT]
        t = targets(table, fixed, len(dominated), len(seas), n_reference_seas) if law else {}
        if law and valid and len(valid) < len(seas):  # the same on the seas inside the model's assumptions
            sub = {p: _aggregate([by_sea[s][p] for s in valid]) for p in table
                   if p not in ("best constant",) and all(p in by_sea[s] for s in valid)}
            t_valid = targets(sub, fixed, sum(s in dominated for s in valid), len(valid), n_reference_seas)
        else:
            sub, t_valid = {}, {}
        # the lock view: a lock above the band counts as success (retention replaced by ``locked``)
        lock_table = {p: {**v, "retention": v["locked"]} for p, v in table.items()}
        lock_dominated = sum(any(by_sea[s][p]["locked"] >= by_sea[s]["law"]["locked"]
                                 and by_sea[s][p]["net_power"] >= by_sea[s]["law"]["net_power"] for p in fixed)
                             for s in seas)
        t_lock = targets(lock_table, fixed, lock_dominated, len(seas), n_reference_seas) if law else {}
        out[case] = {"table": table, "seas": seas, "dominated_in": dominated, "targets": t, "lock_targets": t_lock,
                     "valid_seas": valid, "valid_table": sub, "valid_targets": t_valid}
    return out


def _aggregate(rs: list[dict]) -> dict:
    return {"retention": float(np.mean([r["retention"] for r in rs])),
            "locked": float(np.mean([r["locked"] for r in rs])),
            "net_power": float(np.mean([r["net_power"] for r in rs])),
            "mean_power": float(np.mean([r["mean_power"] for r in rs])),
            "power_cov": float(np.nanmean([r["power_cov"] for r in rs])),
            "mean_cc": float(np.mean([r["mean_cc"] for r in rs])), "runs": len(rs)}


def targets(table: dict, fixed: list[str], n_dominated: int, n_seas: int, n_reference: int = 25) -> dict:
    """The four targets (module docstring) on an aggregate ``table``."""
    law = table["law"]
    fx = {p: table[p] for p in fixed if p in table}
    dominated_by = [p for p, v in fx.items() if dominates(v, law)]
    best = max(fx, key=lambda p: (fx[p]["retention"], fx[p]["net_power"])) if fx else None
    allowed = math.floor(3 * n_seas / n_reference + 1e-9)
    out = {"not_dominated_on_aggregate": not dominated_by, "dominated_by": dominated_by,
           "best_fixed": best,
           "retention_margin": law["retention"] - fx[best]["retention"] if best else float("nan"),
           "power_margin": law["net_power"] - fx[best]["net_power"] if best else float("nan"),
           "dominated_seas": n_dominated, "dominated_allowed": allowed,
           "beats_best_fixed_by_0.05": bool(best) and law["retention"] >= fx[best]["retention"] + 0.05
           and law["net_power"] >= fx[best]["net_power"],
           "dominated_in_few_seas": n_dominated <= allowed}
    bound = table.get("piecewise bound")
    if bound:
        out["power_fraction_of_bound"] = law["net_power"] / bound["net_power"] if bound["net_power"] > 0 else math.inf
        out["retention_vs_bound"] = law["retention"] - bound["retention"]
        out["within_90_percent_of_bound"] = (out["power_fraction_of_bound"] >= 0.9
                                             and law["retention"] >= bound["retention"])
    sync_bound = table.get("sync-first bound")
    if sync_bound:  # reported, not a target
        out["power_fraction_of_sync_bound"] = (law["net_power"] / sync_bound["net_power"]
                                               if sync_bound["net_power"] > 0 else math.inf)
        out["retention_vs_sync_bound"] = law["retention"] - sync_bound["retention"]
    keys = ["not_dominated_on_aggregate", "beats_best_fixed_by_0.05", "dominated_in_few_seas"]
    keys += ["within_90_percent_of_bound"] if bound else []
    out["met"] = all(out[k] for k in keys)
    return out


def markdown(summary: dict, meta: dict) -> str:
    lines = [f"Command: `{meta['command']}`; {meta['duration']:g} s per run, metrics over t ≥ "
             f"{meta.get('after', SKIP):g} s; wall time {meta['seconds']:.0f} s.", ""]
    for case, s in summary.items():
        lines += [f"### {case} ({len(s['seas'])} seas)", "",
                  "| policy | retention | locked (in or above band) | net power [W] | mean power [W] | power CoV "
                  "| mean c_c |", "|---|---|---|---|---|---|---|"]
        for p, v in s["table"].items():
            lines.append(f"| {p} | {v['retention']:.3f} | {v['locked']:.3f} | {v['net_power']:.3f} | "
                         f"{v['mean_power']:.3f} | {v['power_cov']:.3f} | {v['mean_cc']:.4f} |")
        lines += [""] + _target_lines(s["targets"], len(s["seas"]))
        if s.get("lock_targets"):
            lines.append(f"Lock view (a lock above the band counts as success): targets "
                         f"{'MET' if s['lock_targets']['met'] else 'MISSED'} ({_short(s['lock_targets'])}).")
        if s["valid_targets"]:
            t = s["valid_targets"]
            lines += [f"On the {len(s['valid_seas'])} seas inside the model's assumptions and not steeper than "
                      f"Hs/Lp = 1/15: law {s['valid_table']['law']['retention']:.3f} / "
                      f"{s['valid_table']['law']['net_power']:.3f} W; targets "
                      f"{'MET' if t['met'] else 'MISSED'} ({_short(t)})."]
        if s["dominated_in"]:
            lines.append(f"Dominated in: {', '.join(s['dominated_in'])}.")
        lines.append("")
    return "\n".join(lines) + "\n"


def _short(t: dict) -> str:
    parts = [f"best fixed {t['best_fixed']}: Δretention {t['retention_margin']:+.3f}, "
             f"Δpower {t['power_margin']:+.3f} W",
             f"dominated in {t['dominated_seas']} (≤ {t['dominated_allowed']})"]
    if "power_fraction_of_bound" in t:
        parts.append(f"{100 * t['power_fraction_of_bound']:.0f} % of the bound's power, Δretention "
                     f"{t['retention_vs_bound']:+.3f}")
    return "; ".join(parts)


def _target_lines(t: dict, n: int) -> list[str]:
    yes = {True: "met", False: "MISSED"}
    out = [f"- not dominated on the aggregate: {yes[t['not_dominated_on_aggregate']]}"
           + (f" (dominated by {', '.join(t['dominated_by'])})" if t["dominated_by"] else ""),
           f"- retention ≥ best fixed ({t['best_fixed']}) + 0.05 at no less power: "
           f"{yes[t['beats_best_fixed_by_0.05']]} (Δretention {t['retention_margin']:+.3f}, "
           f"Δnet power {t['power_margin']:+.3f} W)",
           f"- dominated in ≤ {t['dominated_allowed']} of {n} seas: {yes[t['dominated_in_few_seas']]} "
           f"({t['dominated_seas']})"]
    if "power_fraction_of_bound" in t:
        out.append(f"- net power ≥ 90 % of the piecewise bound's at equal or better retention: "
                   f"{yes[t['within_90_percent_of_bound']]} ({100 * t['power_fraction_of_bound']:.1f} %, "
                   f"Δretention {t['retention_vs_bound']:+.3f})")
    out.append(f"- **targets {'MET' if t['met'] else 'MISSED'}**")
    if "power_fraction_of_sync_bound" in t:
        out.append(f"- beside them: net power {100 * t['power_fraction_of_sync_bound']:.1f} % of the sync-first "
                   f"bound's (Δretention {t['retention_vs_sync_bound']:+.3f})")
    return out


def plot(summary: dict, out: Path) -> list[Path]:
    """One retention–power Pareto plot per case: the law, every fixed c_c, the bounds."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    paths = []
    for case, s in summary.items():
        fig, ax = plt.subplots(figsize=(6.2, 4.4))
        fx = [(p, v) for p, v in s["table"].items() if p.startswith("fixed")]
        ax.plot([v["retention"] for _, v in fx], [v["net_power"] for _, v in fx], "o-", color="C0", ms=5,
                lw=0.8, label="fixed c_c")
        for p, v in fx:
            ax.annotate(p.split()[1], (v["retention"], v["net_power"]), textcoords="offset points",
                        xytext=(4, 3), fontsize=7)
        for p, m, c in (("best constant", "s", "C1"), ("piecewise bound", "D", "C2"), ("sync-first bound", "P", "C4"),
                        ("law", "*", "C3")):
            if p in s["table"]:
                v = s["table"][p]
                ax.plot(v["retention"], v["net_power"], m, color=c, ms=14 if p == "law" else 8, label=p)
        ax.set_xlabel("sync retention (mean over seas)")
        ax.set_ylabel("net power [W] (mean over seas)")
        ax.set_title(f"{case}: {len(s['seas'])} seas", fontsize=10)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8, loc="lower left")
        fig.tight_layout()
        path = out / f"pareto_{_slug(case)}.png"
        fig.savefig(path, dpi=100)
        plt.close(fig)
        paths.append(path)
    return paths


def _slug(name: str) -> str:
    """A file-name part for a case name ("c_g +20 %" → "c_g_plus20")."""
    name = name.replace("+", " plus").replace("-", " minus").replace("%", "")
    return "_".join("".join(ch if ch.isalnum() or ch == "_" else " " for ch in name).split())


def plan(duration: float, seas: str = "held-out", cases=CASES, mismatch_all: bool = True, bounds: str = "plants",
         overrides=(), after: float = SKIP) -> list:
    """The protocol's jobs, bounds first, then the law's runs, then the fixed runs (the longest first)."""
    main = held_out_seas() if seas == "held-out" else tuning_seas()
    todo = []
    for case in cases:
        case_seas = main if case.name == "nominal" or mismatch_all or seas != "held-out" else mismatch_seas()
        want_bound = (bounds == "all" or (bounds == "plants" and (case.name == "nominal" or bool(case.plant)))
                      or (bounds == "nominal" and case.name == "nominal"))
        todo += jobs(case_seas, case, duration, want_bound, overrides, after=after)
    todo.sort(key=lambda j: {"bound": 0, "run": 1}[j[0]] + (0 if j[0] == "run" and j[1].policy == "law" else 0.5))
    return todo


def evaluate(duration: float, workers: int, out: Path, seas: str = "held-out", cases=CASES,
             mismatch_all: bool = True, bounds: str = "plants", overrides=(), command: str = "",
             progress=print, after: float = SKIP) -> dict:
    problems = check_disjoint(tuning_seas() + [Sea(*s) for s in EARLIER_TUNING], held_out_seas())
    if problems:
        raise RuntimeError(f"tuning and held-out seas overlap: {'; '.join(problems)}")
    t0 = time.perf_counter()
    todo = plan(duration, seas, cases, mismatch_all, bounds, overrides, after)
    results = []
    with ProcessPoolExecutor(max_workers=workers) as pool:
        for i, r in enumerate(pool.map(_job, todo, chunksize=1)):
            results.append(r)
            if progress and (i + 1) % 25 == 0:
                progress(f"[evaluate] {i + 1}/{len(todo)} runs, {time.perf_counter() - t0:.0f} s")
    results = fill_shared(results, cases)
    summary = summarize(results)
    meta = {"command": command or "gyropto evaluate", "duration": duration, "after": after,
            "seconds": time.perf_counter() - t0,
            "seas": seas, "overrides": list(overrides)}
    out.mkdir(parents=True, exist_ok=True)
    (out / "evaluation.json").write_text(json.dumps(
        {"meta": meta, "summary": summary,
         "runs": [{k: v for k, v in r.items() if not k.startswith("trace")} for r in results]}, indent=1))
    (out / "evaluation.md").write_text(markdown(summary, meta))
    (out / "evaluation_traces.json").write_text(json.dumps(results))
    plot(summary, out)
    return {"summary": summary, "results": results, "meta": meta}


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--out", type=Path, default=Path("log/evaluate"), help="output folder (default log/evaluate)")
    p.add_argument("--duration", type=float, default=120.0, help="seconds per run (default 120)")
    p.add_argument("--after", type=float, default=SKIP,
                   help=f"[s] metrics over t >= this (default {SKIP:g}: one sync window; later: past the seeded "
                        "start, e.g. --duration 600 --after 300)")
    p.add_argument("--seas", choices=("held-out", "tuning"), default="held-out",
                   help="the held-out grid (default) or the tuning seas")
    p.add_argument("--cases", default="all", help="comma-separated case names, 'all' (default) or 'nominal'")
    p.add_argument("--mismatch-seas", choices=("subgrid", "all"), default="all",
                   help="mismatch cases on all 25 held-out seas (default) or the 3 × 3 sub-grid (a quick check)")
    p.add_argument("--bounds", choices=("plants", "nominal", "all", "none"), default="plants",
                   help="piecewise bound for the nominal and the c_g/Jp plants (default), nominal only, all, none")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override a controller gain (tuning runs only: --seas tuning)")
    p.add_argument("--workers", type=int, default=min(2, os.cpu_count() or 1), help="processes (default 2)")


def run(args) -> int:
    if not (args.duration > 2 * SEGMENT and args.workers >= 1):
        print(f"gyropto evaluate: --duration must be > {2 * SEGMENT:g} s and --workers >= 1")
        return 2
    if not SKIP <= args.after <= args.duration - 2 * SEGMENT:
        print(f"gyropto evaluate: --after must be in [{SKIP:g}, --duration - {2 * SEGMENT:g}] s: the metrics need "
              f"{2 * SEGMENT:g} s or more")
        return 2
    names = {c.name: c for c in CASES}
    if args.cases == "all":
        cases = CASES
    else:
        wanted = [n.strip() for n in args.cases.split(",")]
        bad = [n for n in wanted if n not in names]
        if bad:
            print(f"gyropto evaluate: unknown case(s) {bad}; known: {', '.join(names)}")
            return 2
        cases = tuple(names[n] for n in wanted)
    overrides = []
    for item in args.set:
        key, _, value = item.partition("=")
        overrides.append((key.strip(), override_value(value)))
    if overrides and args.seas != "tuning":
        print("gyropto evaluate: --set (gain overrides) only on the tuning seas: never tune on held-out seas")
        return 2
    if overrides:
        from gyropto_ros.config import ConfigError
        from gyropto_ros.control import load_controller_config

        try:  # refused here, before any run, rather than in every worker
            load_controller_config().replace("--set", **dict(overrides))
        except ConfigError as exc:
            print(f"gyropto evaluate: --set: {exc}")
            return 2
    command = "gyropto evaluate " + " ".join(
        [f"--duration {args.duration:g}", f"--after {args.after:g}", f"--seas {args.seas}", f"--cases '{args.cases}'",
         f"--mismatch-seas {args.mismatch_seas}", f"--bounds {args.bounds}"] + [f"--set {s}" for s in args.set])
    res = evaluate(args.duration, args.workers, args.out, seas=args.seas, cases=cases,
                   mismatch_all=args.mismatch_seas == "all", bounds=args.bounds, overrides=overrides,
                   command=command, after=args.after)
    print((args.out / "evaluation.md").read_text())
    met = all(s["targets"].get("met") for s in res["summary"].values())
    print(f"[evaluate] targets {'MET' if met else 'MISSED'}: all four held in "
          f"{sum(bool(s['targets'].get('met')) for s in res['summary'].values())} of {len(res['summary'])} "
          f"cases; outputs in {args.out}")
    return 0 if met else 1
