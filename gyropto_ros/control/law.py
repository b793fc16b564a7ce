"""The semi-active c_c law (idea, gains and how they were obtained: docs/control.md §2; the c_c window of the
4-DOF model: docs/model.md §5).

Inputs: the estimate (spin-axis speed θ̇, flywheel speed ϑ̇, slip ϑ̇ − θ̇, slip variance), the float's
measured pitch and yaw, and the time. Two filtered signals of the spin-axis speed magnitude |θ̇|:

- ``fast`` (time constant ``law_fast_time``): removes the 2ω ripple of the ring,
- ``reference`` (``law_slow_time``): the synchronous speed the device has been holding,

give the relative *speed deficit* ``e = (reference − fast) / reference`` (> 0: the ring is falling behind
its synchronous speed, the first sign of losing sync). The *slip excess* ``r = |slip|/|ϑ̇| − c_g/(c_c+c_g)``
is the slip ratio beyond the steady-state one. The raw target is

    target = coupling_cc_nominal · min((reference/law_reference_speed)^law_speed_exponent, law_speed_scale_max)
                                 · (margin/law_margin_reference)^law_margin_exponent · g
                                 · (1 + law_deficit_gain · e + law_deviation_gain · |e| + law_slip_gain · r)

with the lock margin ``margin = Jp · RMS float tilt / c_g`` (the controller's own Jp and c_g, or with
``law_identify_window`` > 0 their ratio identified online from the encoders, ``identify.py``; the factor is
1 while ``law_margin_exponent`` is 0, before one ``law_tilt_time`` of float data, or without float angles),
and the lock-utilisation factor ``g``: the float's motion demodulated by the ring angle gives the share ``U``
of the ring's drive capacity in use (the lock breaks at 1); ``g`` integrates ``law_utilisation_gain ·
(law_utilisation_reference − peak of U)`` in its logarithm and is multiplied by ``exp(law_utilisation_proportional
· (law_utilisation_reference − U))``, so it stiffens the coupling while the lock has margin and softens it when
U nears 1, whatever the plant's Jp and c_g (1 while both are 0, as configured).
A play (backlash) operator of half-width ``law_deadband`` holds the target against small wiggles (no
chattering), the held value is clamped to [coupling_cc_min, coupling_cc_max], and the command follows it at
most ``coupling_cc_rate_max`` per second. When the estimate is not trusted (slip std above
``law_slip_std_max``) or the flywheel is slower than ``law_min_speed`` (not synchronised, spinning up),
the target is the safe ``coupling_cc_safe``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from gyropto_ros.control.config import ControllerConfig
from gyropto_ros.control.estimator import Estimate
from gyropto_ros.control.identify import PlantIdentifier, in_identified_range


@dataclass
class LawState:
    fast: float = float("nan")
    reference: float = float("nan")
    held: float = float("nan")
    stamp: float | None = None
    tilt_stamp: float | None = None
    tilt_mean: tuple = (0.0, 0.0)  # [rad] slow means of float pitch and yaw
    tilt_square: float = float("nan")  # [rad²] slow mean of the squared deviations (pitch + yaw)
    tilt_weight: float = 0.0  # [s] of float data behind tilt_square
    lock_phasor: tuple = (0.0, 0.0)  # slow mean of (φ1' + i φ3') e^{iψ} (real, imaginary) [rad]
    utilisation_peak: float = float("nan")  # peak tracker of the lock utilisation
    utilisation_factor: float = 1.0  # the factor on the target
    utilisation_stamp: float | None = None
    terms: dict = field(default_factory=dict)


def _observe(ident: PlantIdentifier, c: ControllerConfig, span, method: str, stamp: float, positions, applied: float,
             finite: bool) -> None:
    """One sample to ``ident``, its window, memory and rates first brought to the configuration's (set at run
    time: new rates start a new stream); a sample with an angle not ``finite`` breaks the stream."""
    if (ident.window, ident.memory) != (c.law_identify_window, c.law_identify_memory):
        ident.window, ident.memory = c.law_identify_window, c.law_identify_memory
    if (ident.span, ident.method) != (span, method):
        ident.set_rates(int(span), method)
    if not finite:
        ident.break_stream()
        return
    ident.observe(stamp, positions, applied)


class CouplingLaw:
    """Maps estimates to a c_c target; the rate limit lives in ``limit`` so every command path uses it."""

    def __init__(self, config: ControllerConfig):
        self.config = config
        self.state = LawState()
        self.identifier = PlantIdentifier(config.law_identify_window or 1.0, config.law_identify_memory,
                                          config.law_identify_rate_span, config.law_identify_rate_method)
        self.gain_identifier: PlantIdentifier | None = None  # the driver-gain reader's (``law_driver_gain_span``)

    def reset(self) -> None:
        """Forget the speed filters (after an estimator re-initialisation); the held target and the float's
        motion statistics are kept."""
        s = self.state
        self.break_plant_streams()
        self.state = LawState(held=s.held, tilt_stamp=s.tilt_stamp, tilt_mean=s.tilt_mean, tilt_square=s.tilt_square,
                              tilt_weight=s.tilt_weight, lock_phasor=s.lock_phasor,
                              utilisation_peak=s.utilisation_peak, utilisation_factor=s.utilisation_factor)

    def observe_float(self, stamp: float, pitch: float, yaw: float, ring: float = float("nan")) -> None:
        """Feed the float's measured pitch and yaw angles [rad] and the ring angle ψ [rad] (joint_states):
        the mean square of pitch and yaw about their slow means (time constant ``law_tilt_time``) is the
        sea-strength signal; their deviations demodulated by the ring, ``(φ1' + i φ3') e^{iψ}``, averaged over
        ``law_utilisation_time``, are the lock's phasor (``utilisation``). Non-finite angles are ignored, as
        are float angles beyond ±π (a rig without float encoders: the factors stay 1). With both factors off
        (``law_margin_exponent``, ``law_utilisation_gain`` and ``law_utilisation_proportional`` 0) nothing is
        kept: it costs the measurement path nothing."""
        c, s = self.config, self.state
        if c.law_margin_exponent == 0.0 and not self._tracks_lock():
            return
        try:
            pitch, yaw = float(pitch), float(yaw)
        except (TypeError, ValueError):
            return
        if not (abs(pitch) <= math.pi and abs(yaw) <= math.pi):  # NaN, Inf or no float's tilt
            return
        if s.tilt_stamp is None or not math.isfinite(s.tilt_square):
            s.tilt_mean, s.tilt_square, s.tilt_stamp, s.tilt_weight = (pitch, yaw), 0.0, stamp, 0.0
            s.lock_phasor = (0.0, 0.0)
            return
        dt = stamp - s.tilt_stamp
        if not dt > 0:
            return
        a = min(dt / c.law_tilt_time, 1.0)
        m1, m3 = s.tilt_mean
        m1 += a * (pitch - m1)
        m3 += a * (yaw - m3)
        s.tilt_mean = (m1, m3)
        d1, d3 = pitch - m1, yaw - m3
        s.tilt_square += a * (d1 ** 2 + d3 ** 2 - s.tilt_square)
        s.tilt_weight = min(s.tilt_weight + dt, c.law_tilt_time)
        s.tilt_stamp = stamp
        try:
            ring = float(ring)
        except (TypeError, ValueError):
            return
        if self._tracks_lock() and math.isfinite(ring):
            b = min(dt / c.law_utilisation_time, 1.0)
            cos, sin = math.cos(ring), math.sin(ring)
            zr, zi = s.lock_phasor
            s.lock_phasor = (zr + b * (d1 * cos - d3 * sin - zr), zi + b * (d1 * sin + d3 * cos - zi))

    def _tracks_lock(self) -> bool:
        return self.config.law_utilisation_gain > 0.0 or self.config.law_utilisation_proportional > 0.0

    def utilisation(self, sense: float) -> float:
        """The share of the ring's gyroscopic drive capacity in use (``metrics.lock_utilisation``, online):
        ``sign(ψ̇) · Im z̄ / |z̄|`` of the lock's phasor, the sine of the lock's phase; the lock breaks near 1.
        NaN before one ``law_tilt_time`` of float data, or without the ring's angle."""
        s = self.state
        zr, zi = s.lock_phasor
        size = math.hypot(zr, zi)
        if s.tilt_weight < self.config.law_tilt_time or not size > 0 or sense == 0:
            return float("nan")
        return math.copysign(1.0, sense) * zi / size

    def _utilisation_factor(self, stamp: float, sense: float) -> float:
        """The factor on the target that steers the utilisation ``U`` toward ``law_utilisation_reference``: an
        integral part, ``d ln(g)/dt = law_utilisation_gain · (reference − peak)`` with the peak tracking U with
        an instant attack and a ``law_utilisation_release`` release (held while U is unknown), times a
        proportional part ``exp(law_utilisation_proportional · (reference − U))`` (1 while U is unknown); the
        product within ``[law_utilisation_factor_min, law_utilisation_factor_max]``. 1 while both are off."""
        c, s = self.config, self.state
        if not self._tracks_lock():
            return 1.0
        u = self.utilisation(sense)
        known = math.isfinite(u)
        last, s.utilisation_stamp = s.utilisation_stamp, stamp
        if c.law_utilisation_gain > 0.0 and known and last is not None and stamp > last:
            dt = stamp - last
            peak = s.utilisation_peak
            if not math.isfinite(peak) or u > peak:
                peak = u  # instant attack
            else:
                peak += min(dt / c.law_utilisation_release, 1.0) * (u - peak)
            s.utilisation_peak = peak
            factor = s.utilisation_factor * math.exp(c.law_utilisation_gain * dt * (c.law_utilisation_reference - peak))
            s.utilisation_factor = min(max(factor, c.law_utilisation_factor_min), c.law_utilisation_factor_max)
        if c.law_utilisation_proportional == 0.0 or not known:
            return s.utilisation_factor
        now = math.exp(c.law_utilisation_proportional * (c.law_utilisation_reference - u))
        return min(max(s.utilisation_factor * now, c.law_utilisation_factor_min), c.law_utilisation_factor_max)

    def observe_plant(self, stamp: float, positions, applied: float) -> None:
        """Feed an accepted sample (all five angles, contract order, and the c_c in effect up to it) to the
        plant identification, and to the driver-gain reader's with ``law_driver_gain_span`` > 0 (quartic slopes
        over that span); nothing is kept while ``law_identify_window`` is 0."""
        c = self.config
        if c.law_identify_window == 0.0:
            return
        finite = all(abs(float(a)) <= 1.0e9 for a in positions[:5])  # NaN or no float encoders: no row
        _observe(self.identifier, c, c.law_identify_rate_span, c.law_identify_rate_method, stamp, positions,
                 applied, finite)
        if c.law_driver_gain_span == 0:
            self.gain_identifier = None  # off: its rows go; on again, it starts afresh
            return
        if self.gain_identifier is None:
            self.gain_identifier = PlantIdentifier(c.law_identify_window, c.law_identify_memory,
                                                   int(c.law_driver_gain_span), "quartic")
        _observe(self.gain_identifier, c, c.law_driver_gain_span, "quartic", stamp, positions, applied, finite)

    def break_plant_streams(self) -> None:
        """Forget the samples in flight of the plant identifications (the rows are kept)."""
        self.identifier.break_stream()
        if self.gain_identifier is not None:
            self.gain_identifier.break_stream()

    def reader_flywheel(self) -> float | None:
        """The driver-gain reader's flywheel Jp [kg m²] (the coupling driver's g scales it by 1/g) once
        ``law_identify_min_time`` of windows is behind it; None before, or with the reader off."""
        reader = self.gain_identifier
        if reader is None or reader.weight < self.config.law_identify_min_time:
            return None
        found = reader.estimate()
        return found[0] if found is not None and found[0] > 0.0 else None

    def plant(self) -> tuple[float, float]:
        """(Jp [kg m²], c_g [N m s]) the law uses: identified (``observe_plant``) once ``law_identify_min_time`` of
        windows is behind it and their ratio is within ``IDENTIFIED_RANGE`` of the configured one, else the
        configured."""
        c = self.config
        configured = (c.inertia_flywheel_polar, c.generator_cg)
        if c.law_identify_window == 0.0 or self.identifier.weight < c.law_identify_min_time:
            return configured
        found = self.identifier.estimate()
        if found is None or not (found[0] > 0.0 and found[1] > 0.0):
            return configured
        ratio = (found[0] / found[1]) / (configured[0] / configured[1])
        return found if in_identified_range(ratio) else configured

    def lever(self) -> float:
        """Jp / c_g [s] of the lock margin, from ``plant``."""
        jp, cg = self.plant()
        return jp / cg

    def margin(self, lever: float | None = None) -> float:
        """The lock margin ``Jp · Φ / c_g`` [s]: Φ the RMS float tilt [rad] measured in joint_states, Jp / c_g
        the controller's own rig numbers or their identified ratio (``lever``). The ring locks while
        ``N c_g ≤ Jp ω0 Φc`` (the averaged ring equation): the margin grows with the sea's drive and the
        flywheel and shrinks with the load. NaN before one ``law_tilt_time`` of float data. ``lever``: Jp / c_g
        if the caller has it already (else ``lever()``)."""
        c, s = self.config, self.state
        if not math.isfinite(s.tilt_square) or s.tilt_weight < c.law_tilt_time:
            return float("nan")
        return (self.lever() if lever is None else lever) * math.sqrt(max(s.tilt_square, 0.0))

    def margin_factor(self, lever: float | None = None) -> float:
        """(margin / ``law_margin_reference``) ** ``law_margin_exponent`` (the target's clamp to the coupling's
        range bounds it); 1 while the margin is unknown."""
        c = self.config
        m = self.margin(lever)
        if c.law_margin_exponent == 0.0 or not math.isfinite(m):
            return 1.0
        return (m / c.law_margin_reference) ** c.law_margin_exponent if m > 0 else 0.0

    def target(self, stamp: float, estimate: Estimate) -> float:
        """The held c_c target [N m s] for this estimate at ``stamp`` [s]."""
        c, s = self.config, self.state
        if math.isnan(s.held):
            s.held = c.coupling_cc_safe
        trusted = (math.isfinite(estimate.slip_variance) and estimate.slip_std <= c.law_slip_std_max
                   and abs(estimate.flywheel_speed) >= c.law_min_speed)
        if not trusted:
            s.fast = s.reference = float("nan")
            s.stamp = stamp
            s.terms = {"trusted": False}
            return self._play(c.coupling_cc_safe)
        speed = abs(estimate.spin_axis_speed)
        if math.isnan(s.fast) or s.stamp is None:
            s.fast = s.reference = speed
        else:
            dt = max(stamp - s.stamp, 0.0)
            s.fast += min(dt / c.law_fast_time, 1.0) * (speed - s.fast)
            s.reference += min(dt / c.law_slow_time, 1.0) * (s.fast - s.reference)
        s.stamp = stamp
        deficit = (s.reference - s.fast) / s.reference if s.reference > 0 else 0.0
        cc_now = s.held
        steady = c.generator_cg / (cc_now + c.generator_cg) if cc_now + c.generator_cg > 0 else 0.0
        excess = abs(estimate.slip) / abs(estimate.flywheel_speed) - steady
        scale = min((s.reference / c.law_reference_speed) ** c.law_speed_exponent, c.law_speed_scale_max)
        lever = self.lever()
        margin = self.margin_factor(lever)
        lock = self._utilisation_factor(stamp, estimate.spin_axis_speed)
        scale *= margin * lock
        raw = c.coupling_cc_nominal * scale * (1.0 + c.law_deficit_gain * deficit + c.law_deviation_gain * abs(deficit)
                                       + c.law_slip_gain * excess)
        s.terms = {"trusted": True, "deficit": deficit, "slip_excess": excess, "speed_scale": scale,
                   "margin_factor": margin, "margin_lever": lever, "utilisation_factor": lock,
                   "raw_target": raw}
        return self._play(raw)

    def _play(self, raw: float) -> float:
        """The play on the unclamped target, then the range: a target below the range holds the command at
        its floor (a play on the clamped value would hold it a deadband above)."""
        c, s = self.config, self.state
        s.held = min(max(s.held, raw - c.law_deadband), raw + c.law_deadband)
        s.held = min(max(s.held, c.coupling_cc_min), c.coupling_cc_max)
        return s.held

    def limit(self, previous: float, target: float, dt: float) -> float:
        """``previous`` moved toward ``target`` by at most ``coupling_cc_rate_max · dt`` and clamped [N m s]."""
        c = self.config
        step = c.coupling_cc_rate_max * max(dt, 0.0)
        out = previous + min(max(target - previous, -step), step)
        return min(max(out, c.coupling_cc_min), c.coupling_cc_max)
