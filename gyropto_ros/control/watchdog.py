"""Watchdog and time-jump detection (pure; the node feeds it its own clock).

- *Stale*: no accepted measurement has *arrived* for longer than ``watchdog_timeout``
  (``now − last_arrival > timeout``, both on the caller's clock: the node uses its clock at reception, the
  batch twin the measurement stamps). The watchdog arms at the first accepted measurement; before that
  it reports ``waiting``.
- *Stamps* (``judge_stamp``): judged by their gaps and their agreement with arrival, never by their size.
"""

from __future__ import annotations

from dataclasses import dataclass

from gyropto_ros.control.config import ControllerConfig

WAITING, FED, STALE = "waiting", "ok", "stale"  # no measurement yet; measurements within the timeout; none


@dataclass
class Watchdog:
    config: ControllerConfig
    last: float | None = None
    state: str = WAITING
    stale_events: int = 0

    def feed(self, arrival: float) -> bool:
        """An accepted measurement arrived at ``arrival`` [s]; True when this ends a stale period."""
        resumed = self.state == STALE
        self.last = arrival
        self.state = FED
        return resumed

    def credit(self, seconds: float) -> None:
        """Count ``seconds`` [s] the caller itself was busy (the measurements queued meanwhile) as not silent."""
        if self.last is not None:
            self.last += seconds

    def check(self, now: float) -> bool:
        """True exactly once, when the measurements become stale at ``now`` [s]."""
        if self.state == FED and self.last is not None and now - self.last >= self.config.watchdog_timeout:
            self.state = STALE
            self.stale_events += 1
            return True
        return False

    def remaining(self, now: float) -> float | None:
        """Seconds from ``now`` until the measurements go stale, or None (waiting, or stale already)."""
        if self.state != FED or self.last is None:
            return None
        return self.last + self.config.watchdog_timeout - now

    def reset(self) -> None:
        self.last = None
        self.state = WAITING


REPEATED, ZERO, BACK, FORWARD, CLOCK_STEP = "repeated stamp", "zero stamps", "time jumped back", \
    "time jumped forward", "clock step"
DROPPED = (REPEATED, ZERO)  # the sample is not used
RESET = (BACK, FORWARD, CLOCK_STEP)  # the estimator re-initialises from the sample


def judge_stamp(last_stamp: float | None, last_arrival: float | None, stamp: float, arrival: float,
                config: ControllerConfig) -> tuple[str, str] | None:
    """(kind, why) when measurement ``stamp`` [s] breaks the time line of the last accepted one, else None.

    Stamps are judged by their gaps and by their agreement with the arrival times (any clock: ROS/system
    time, a steady clock, sim time; never by their size):

    - the same stamp again: REPEATED, or ZERO when it is 0 (a driver that does not set header.stamp);
    - earlier than the last: BACK (bag loop, sim reset);
    - later by more than ``time_jump_forward``: FORWARD (a long outage, a clock step);
    - later by more than the arrival gap plus ``clock_step_tolerance``: CLOCK_STEP (the stamps leapt while
      little time passed; a stall only delays arrivals, it never makes stamps lead them).
    """
    if last_stamp is None:
        return None
    gap = stamp - last_stamp
    if gap == 0.0:
        if stamp == 0.0:
            return ZERO, "zero stamps (the driver does not set header.stamp; or set stamp_source: arrival)"
        return REPEATED, f"repeated stamp {stamp:.9f} s"
    if gap < 0.0:
        return BACK, f"time jumped back by {-gap:.6g} s"
    if gap > config.time_jump_forward:
        return FORWARD, f"time jumped forward by {gap:.6g} s"
    if last_arrival is not None:
        arrived = arrival - last_arrival
        if gap - arrived > config.clock_step_tolerance:
            return CLOCK_STEP, (f"clock step: the stamps advanced {gap:.6g} s while {arrived:.6g} s passed "
                                "between arrivals")
    return None
