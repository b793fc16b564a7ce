"""Encoder plausibility: is a new encoder sample physically possible after the last good ones?

Each sample's angle [rad] is compared with the motion of the last two good samples of the same encoder: the
acceleration it implies (second difference over its stamps, angle differences wrapped, so wrapped and
counting encoders are alike) must stay below ``max_acceleration`` [rad/s²], with a floor of
``outlier_counts`` encoder counts (times 1 + dt1/dt0: the last speed is extrapolated from two quantised
angles) for the quantisation at high sample rates and after closely spaced samples. A sample beyond it is an
*outlier*: not used by the estimator, and not kept as a good sample. A stuck encoder (the count stops while
the shaft turns), a jump (a glitch or a slipped disc) and a noisy encoder all produce outliers within a
sample or two; ``fault_outliers`` outliers within ``fault_window`` samples make a fault (``Controller``).

Why not the Kalman filter's innovations: in energetic seas the spin axis's acceleration changes abruptly
(the ring entering and leaving sync) and even an adaptively tuned filter sees 10–35σ innovations in genuine
data, where a stuck encoder gives a few tens of σ too (docs/control.md, "Faults").
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

_TWO_PI = 2.0 * math.pi


def wrap_angle(angle: float) -> float:
    """``angle`` [rad] wrapped to [−π, π)."""
    return (angle + math.pi) % _TWO_PI - math.pi


@dataclass
class EncoderCheck:
    """The plausibility check of one encoder (see the module docstring)."""

    max_acceleration: float  # [rad/s²]
    outlier_floor: float  # [rad] smallest second-difference error that may count as an outlier
    good: list = field(default_factory=list)  # the last two good (stamp [s], angle [rad])
    acceleration: float = float("nan")  # [rad/s²] implied by the last sample checked

    def reset(self) -> None:
        self.good.clear()
        self.acceleration = float("nan")

    def check(self, stamp: float, angle: float) -> bool:
        """True when the sample at ``stamp`` [s] with ``angle`` [rad] is plausible (and kept as good)."""
        if len(self.good) < 2:
            self.good.append((stamp, angle))
            self.acceleration = float("nan")
            return True
        (t0, a0), (t1, a1) = self.good
        dt0, dt1 = t1 - t0, stamp - t1
        span = dt1 * (dt0 + dt1)
        if dt0 <= 0.0 or dt1 <= 0.0 or not span > 0.0:  # (gaps of 1e-228 s underflow the span to 0)
            self.reset()
            self.good.append((stamp, angle))
            return True
        speed0 = wrap_angle(a1 - a0) / dt0
        error = wrap_angle(angle - a1) - speed0 * dt1  # [rad] departure from the last speed, over dt1
        self.acceleration = 2.0 * error / span
        # the last speed comes from two quantised angles dt0 apart: extrapolated over dt1 it errs by up to
        # (1 + dt1/dt0) times their error, which the floor bounds
        bound = max(self.max_acceleration * 0.5 * span, self.outlier_floor * (1.0 + dt1 / dt0))
        if abs(error) > bound:
            return False
        self.good[:] = [(t1, a1), (stamp, angle)]
        return True
