"""Online identification of the flywheel's inertia Jp and the generator's c_g from the encoders
(docs/control.md §2, "the plant identified").

The flywheel's equation of motion (docs/model.md; ϑ measured relative to the ring frame about the spin axis,
u = φ̇1 sinψ + φ̇3 cosψ the float's angular velocity along that axis, θ = N ψ the spin axis):

    Jp · d(ϑ̇ + u)/dt = −c_g ϑ̇ − c_c (ϑ̇ − θ̇)

integrated over a window [a, b]:

    Jp · Δ(ϑ̇ + u) + c_g · Δϑ = −∫ c_c d(ϑ − θ)

is linear in (Jp, c_g), with c_c the command in effect over each sample interval. Every angle is measured (float
pitch and yaw, ring, spin axis, flywheel); the rates at the window's ends are central differences over ``span``
samples each side (``law_identify_rate_span``, ``HALF_SPAN`` by default), so the identification runs ``span``
samples behind the stream. A rate's noise is the encoders' over the difference's length, and noise on a regressor
biases a least-squares coefficient toward 0: with noisy encoders a longer span trades it for the difference's own
error, a factor 1 − (span ω Δt)²/6 on a motion of ω rad/s sampled every Δt s. The ``quartic`` method
(``law_identify_rate_method``) takes instead the slope of a least-squares quartic through the 2 span + 1 samples at
their own stamps (``slope_weights``; a Savitzky–Golay differentiator where they are equally spaced), whose error is
of order (span ω Δt)⁴: a long span's noise reduction without its slow reading. Each window adds one row to
least-squares normal equations that forget with time constant ``memory``. The float's term u (the gyroscopic torque
on the flywheel) is what makes this work: a steady balance without it, c_c |slip| = c_g |ϑ̇|, gave c_g 40–150 %
high.

A miscalibrated coupling driver (applied c_c = g × command) scales both estimates by 1/g and leaves their ratio
Jp/c_g, the one the lock margin uses, unchanged.
"""

from __future__ import annotations

import math

import numpy as np

from gyropto_ros.control.health import wrap_angle

HALF_SPAN = 2  # samples each side of a central difference, unless a span is given
RATE_METHODS = ("central", "quartic")  # how a rate comes from the 2 span + 1 samples about it (``slope_weights``)
MAX_GAP = 0.05  # [s] a longer gap between samples restarts the stream (an angle could have wrapped unseen)
IDENTIFIED_RANGE = (0.5, 2.0)  # an identified value (Jp/c_g, J1) is used only within this factor of the configured
MIN_INDEPENDENCE = 1e-3  # 1 − ρ² of the two regressors below this: the rows do not separate Jp from c_g



def in_identified_range(ratio: float) -> bool:
    """An identified value over the configured one (or a gain) within ``IDENTIFIED_RANGE`` (NaN: not)."""
    return IDENTIFIED_RANGE[0] <= ratio <= IDENTIFIED_RANGE[1]


def check_rates(span: int, method: str) -> None:
    """Refuse a rate over ``span`` samples each side by ``method`` that ``slope_weights`` cannot take."""
    if int(span) < 1 or method not in RATE_METHODS:
        raise ValueError(f"a rate over {span} samples each side by {method!r}: the span must be >= 1 and the "
                         f"method one of {', '.join(RATE_METHODS)}")


def slope_weights(offsets, method: str) -> np.ndarray:
    """The weights w (…, n) of a rate [1/s] at the middle of n = 2 span + 1 samples x_k at ``offsets`` (…, n)
    [s] from it (the middle's 0): rate = Σ w_k x_k. ``central``: the central difference, ∓1 / (t_last − t_first)
    at the ends. ``quartic``: the slope at 0 of the least-squares polynomial of degree min(4, 2 span) through the
    samples at their own stamps (a Savitzky–Golay differentiator where they are equally spaced; at span 1 the
    central difference), exact on quartics, so that a dropped or late sample does not bend it. On a motion of
    ω rad/s sampled every Δt s its error is of order (span ω Δt)⁴, where the central difference's is
    (span ω Δt)²/6."""
    offsets = np.asarray(offsets, dtype=float)
    n = offsets.shape[-1]
    check_rates((n - 1) // 2, method)
    if method == "central":
        w = np.zeros_like(offsets)
        length = offsets[..., -1] - offsets[..., 0]
        w[..., 0], w[..., -1] = -1.0 / length, 1.0 / length
        return w
    scale = np.max(np.abs(offsets), axis=-1, keepdims=True)  # the fit in offsets / scale, well conditioned
    vandermonde = (offsets / scale)[..., None] ** np.arange(min(4, n - 1) + 1)
    return np.linalg.pinv(vandermonde)[..., 1, :] / scale  # d/dt of the fit at 0


class PlantIdentifier:
    """Least-squares (Jp, c_g) from windows of ``window`` s, forgetting with time constant ``memory`` s."""

    def __init__(self, window: float, memory: float, span: int = HALF_SPAN, method: str = "central"):
        self.window, self.memory = float(window), float(memory)
        self.a00 = self.a01 = self.a11 = self.b0 = self.b1 = 0.0  # normal equations
        self.weight = 0.0  # [s] of windows behind them (forgotten alike)
        self.set_rates(span, method)

    def set_rates(self, span: int, method: str = "central") -> None:
        """The rates over ``span`` samples each side by ``method`` (``slope_weights``); the samples in flight are
        forgotten, the normal equations kept."""
        check_rates(span, method)
        self.span, self.method = int(span), method
        self.break_stream()

    def break_stream(self) -> None:
        """Forget the samples in flight (a time jump, a fault, a reset); the normal equations are kept."""
        self.samples = []  # (stamp, pitch, yaw, ring, spin axis unwrapped, flywheel unwrapped, c_c) of the last few
        self.last_raw = None  # (spin axis, flywheel) as reported, for unwrapping
        self.unwrapped = (0.0, 0.0)
        self.slip_work = 0.0  # Σ c_c Δ(ϑ − θ) along the stream at its middle sample [N m s · rad]
        self.start = None  # (stamp, ϑ̇ + u, ϑ, slip_work) at the open window's start

    def observe(self, stamp: float, positions, applied: float) -> None:
        """One accepted sample: ``positions`` in contract order (φ1, φ3, ψ, θ, ϑ) [rad] at ``stamp`` [s] and the
        c_c [N m s] in effect over the interval that ends at it."""
        spin, fly = float(positions[3]), float(positions[4])
        samples = self.samples
        if samples and not 0.0 < stamp - samples[-1][0] <= MAX_GAP:
            self.break_stream()
            samples = self.samples
        if self.last_raw is None:
            self.unwrapped = (spin, fly)
        else:
            self.unwrapped = (self.unwrapped[0] + wrap_angle(spin - self.last_raw[0]),
                              self.unwrapped[1] + wrap_angle(fly - self.last_raw[1]))
        self.last_raw = (spin, fly)
        samples.append((stamp, float(positions[0]), float(positions[1]), float(positions[2]), self.unwrapped[0],
                        self.unwrapped[1], float(applied)))
        n = 2 * self.span + 1
        if len(samples) < n:
            return
        while len(samples) > n:
            del samples[0]
        first, mid, last, before = samples[0], samples[self.span], samples[-1], samples[self.span - 1]
        self.slip_work += mid[6] * ((mid[5] - mid[4]) - (before[5] - before[4]))
        if self.start is not None and mid[0] - self.start[0] < self.window:
            return  # the rates are needed only at the windows' ends
        dt = last[0] - first[0]
        if self.method == "central":
            rate_pitch, rate_yaw = (last[1] - first[1]) / dt, (last[2] - first[2]) / dt
            flywheel_rate = (last[5] - first[5]) / dt
        else:  # (once per window: numpy's overhead does not matter)
            w = slope_weights([s[0] - mid[0] for s in samples], "quartic")
            around = np.array([(s[1] - mid[1], s[2] - mid[2], s[5] - mid[5]) for s in samples])
            rate_pitch, rate_yaw, flywheel_rate = (w @ around).tolist()
        absolute = flywheel_rate + rate_pitch * math.sin(mid[3]) + rate_yaw * math.cos(mid[3])  # ϑ̇ + u
        here = (mid[0], absolute, mid[5], self.slip_work)
        if self.start is None:
            self.start = here
            return
        length = here[0] - self.start[0]
        x0, x1, y = here[1] - self.start[1], here[2] - self.start[2], -(here[3] - self.start[3])
        forget = math.exp(-length / self.memory)
        self.a00 = forget * self.a00 + x0 * x0
        self.a01 = forget * self.a01 + x0 * x1
        self.a11 = forget * self.a11 + x1 * x1
        self.b0 = forget * self.b0 + x0 * y
        self.b1 = forget * self.b1 + x1 * y
        self.weight = forget * self.weight + length
        self.start = here

    def estimate(self) -> tuple[float, float] | None:
        """(Jp [kg m²], c_g [N m s]) of the data so far, or None while the rows cannot separate them."""
        det = self.a00 * self.a11 - self.a01 * self.a01
        if not (self.a00 > 0.0 and self.a11 > 0.0 and det > MIN_INDEPENDENCE * self.a00 * self.a11):
            return None
        return ((self.a11 * self.b0 - self.a01 * self.b1) / det, (self.a00 * self.b1 - self.a01 * self.b0) / det)
