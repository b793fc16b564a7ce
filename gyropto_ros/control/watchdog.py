"""Watchdog and time-jump detection (pure; the node feeds it its own clock).

- *Stale*: no accepted measurement has *arrived* for longer than ``watchdog_timeout``
  (``now − last_arrival > timeout``, both on the caller's clock: the node uses its clock at reception, the
  batch twin the measurement stamps). The watchdog arms at the first accepted measurement; before that
  it reports ``waiting``.
- *Time jump*: a stamp earlier than the last one (bag loop, sim reset), or later by more than
  ``time_jump_forward`` (a long outage, a clock step): the estimator must be re-initialised.
"""

from __future__ import annotations

from dataclasses import dataclass

from gyropto_ros.control.config import ControllerConfig

WAITING, OK, STALE = "waiting", "ok", "stale"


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
        self.state = OK
        return resumed

    def check(self, now: float) -> bool:
        """True exactly once, when the measurements become stale at ``now`` [s]."""
        if self.state == OK and self.last is not None and now - self.last > self.config.watchdog_timeout:
            self.state = STALE
            self.stale_events += 1
            return True
        return False

    def reset(self) -> None:
        self.last = None
        self.state = WAITING


def time_jump(last_stamp: float | None, stamp: float, config: ControllerConfig) -> str | None:
    """Why measurement ``stamp`` [s] breaks the time line after ``last_stamp``, or None."""
    if last_stamp is None:
        return None
    if stamp < last_stamp:
        return f"time jumped back by {last_stamp - stamp:.6g} s"
    if stamp - last_stamp > config.time_jump_forward:
        return f"time jumped forward by {stamp - last_stamp:.6g} s"
    return None
