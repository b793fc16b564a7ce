"""Batch simulation: the model advanced one control period at a time (the batch twin of sim_node)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from gyropto_ros.model.dynamics import GyroptoModel
from gyropto_ros.model.integrator import DEFAULT_STEP, Stepper


def _trapezoid(t, y):
    return float(np.sum(0.5 * (y[1:] + y[:-1]) * np.diff(t))) if len(t) > 1 else 0.0


@dataclass(frozen=True)
class SimulationResult:
    """States at the control instants t_k = k·control_period.

    ``states[k]`` is the state at ``t[k]``; ``coupling_cc[k]`` [N m s] is the coupling applied over
    [t_k, t_k+1) (the last entry repeats); ``excitation_pitch``/``excitation_yaw`` the excitation moments
    at t_k [N m].
    """

    model: GyroptoModel
    t: np.ndarray
    states: np.ndarray
    coupling_cc: np.ndarray
    excitation_pitch: np.ndarray
    excitation_yaw: np.ndarray
    step: float

    @property
    def positions(self) -> np.ndarray:
        """(n, 5) joint positions [rad], contract order φ1, φ3, ψ, θ, ϑ."""
        return self.model.joint_positions(self.states)

    @property
    def velocities(self) -> np.ndarray:
        """(n, 5) joint velocities [rad/s], contract order."""
        return self.model.joint_velocities(self.states)

    @property
    def ring_speed(self) -> np.ndarray:
        """ψ̇ [rad/s]."""
        return self.velocities[:, 2]

    @property
    def flywheel_speed(self) -> np.ndarray:
        """ϑ̇ [rad/s] (3-DOF: θ̇ = Nψ̇)."""
        return self.velocities[:, 4]

    @property
    def generator_power(self) -> np.ndarray:
        """P = c_g ω_shaft² [W]."""
        return self.model.generator_power(self.states)

    @property
    def coupling_loss(self) -> np.ndarray:
        """c_c slip² [W]."""
        return self.model.coupling_loss(self.states, self.coupling_cc)

    @property
    def excitation_power(self) -> np.ndarray:
        """Power of the wave excitation moments on the float M1_exc φ̇1 + M3_exc φ̇3 [W]."""
        v = self.velocities
        return self.excitation_pitch * v[:, 0] + self.excitation_yaw * v[:, 1]

    @property
    def radiation_power(self) -> np.ndarray:
        """Power absorbed by the radiation moments (C·x + D·rate)·rate [W] (stored + radiated)."""
        v = self.velocities
        r1, r3 = self.model.radiation_moments(self.states)
        return r1 * v[:, 0] + r3 * v[:, 1]

    @property
    def energy(self) -> np.ndarray:
        """Stored mechanical energy [J] (GyroptoModel.energy)."""
        return self.model.energy(self.states)

    def energy_balance(self) -> dict:
        """Integrals over the run [J] (trapezoid on the control instants): wave work in, Δ stored energy,
        generator, coupling and radiation work, and the residual in − (Δ + out)."""
        t = self.t
        out = {
            "wave_work": _trapezoid(t, self.excitation_power),
            "stored_change": float(self.energy[-1] - self.energy[0]),
            "generator_work": _trapezoid(t, self.generator_power),
            "coupling_work": _trapezoid(t, self.coupling_loss),
            "radiation_work": _trapezoid(t, self.radiation_power),
        }
        out["residual"] = out["wave_work"] - (out["stored_change"] + out["generator_work"]
                                              + out["coupling_work"] + out["radiation_work"])
        return out


def simulate(model: GyroptoModel, excitation, duration: float, control_period: float = 0.005,
             coupling_cc: float | None = None, controller=None, x0=None, progress=None,
             step: float = DEFAULT_STEP, chunk: float = 10.0) -> SimulationResult:
    """Run ``model`` for ``duration`` [s] driven by ``excitation`` (``moments(t) -> (M1, M3)``, or None).

    ``coupling_cc`` [N m s]: the constant coupling (default: the device's), or the initial one when a
    ``controller(t, positions, velocities, cc_applied) -> cc`` is given; the controller is called at every
    control instant with the state there and its answer held over the next period. ``x0``: initial state
    (default ``model.initial_state()``). ``step`` [s]: the integrator step, shortened to divide the control
    period. ``progress(fraction)`` is called now and then. Without a controller the run goes in chunks
    of ``chunk`` seconds through the compiled kernel.
    """
    if not control_period > 0 or not duration > 0:
        raise ValueError(f"control_period = {control_period}, duration = {duration}: both must be > 0")
    n_periods = int(round(duration / control_period))
    if n_periods < 1:
        raise ValueError(f"duration = {duration} is shorter than one control period ({control_period})")
    n_sub = max(1, int(math.ceil(control_period / step - 1e-9)))
    stepper = Stepper(model, control_period / n_sub)
    cc = model.device.coupling_cc if coupling_cc is None else float(coupling_cc)
    x = model.initial_state() if x0 is None else np.array(x0, dtype=float)
    if x.shape != (model.n_states,):
        raise ValueError(f"x0 has shape {x.shape}: the model has {model.n_states} states ({model.dof}-DOF)")
    t = control_period * np.arange(n_periods + 1)
    states = np.empty((n_periods + 1, model.n_states))
    ccs = np.empty(n_periods + 1)
    states[0] = x
    if controller is None:
        ccs[:] = cc
        per_chunk = max(1, int(round(chunk / control_period)))
        k = 0
        while k < n_periods:
            m = min(per_chunk, n_periods - k)
            rec, x, _ = stepper.run(t[k], x, m * control_period, cc, excitation, record_every=n_sub)
            states[k + 1:k + 1 + m] = rec
            k += m
            if progress is not None:
                progress(k / n_periods)
    else:
        every = max(1, n_periods // 100)
        for k in range(n_periods):
            new = float(controller(t[k], model.joint_positions(x), model.joint_velocities(x), cc))
            if not math.isfinite(new) or new < 0:
                raise ValueError(f"controller returned coupling_cc = {new} at t = {t[k]}: must be finite and >= 0")
            cc = new
            ccs[k] = cc
            x = stepper.advance(t[k], x, control_period, cc, excitation)
            states[k + 1] = x
            if progress is not None and (k + 1) % every == 0:
                progress((k + 1) / n_periods)
        ccs[-1] = cc
    if excitation is None:
        m1 = m3 = np.zeros_like(t)
    else:
        m1, m3 = (np.broadcast_to(np.asarray(m, dtype=float), t.shape).copy() for m in excitation.moments(t))
    return SimulationResult(model, t, states, ccs, m1, m3, stepper.step)
