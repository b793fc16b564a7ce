"""Which elevation samples to publish when the clock reads ``now``: the wave node's logic without ROS.

Times are integer nanoseconds (ROS stamps), so the stream is deterministic. Sample k is stamped
``stamp_k = origin + floor(k · 10⁹ / sample_rate)`` ns (exactly k / sample_rate when the rate divides
10⁹ ns, as 50 Hz does) and carries η at sea time ``(stamp_k − origin) · 10⁻⁹`` s. Under ``use_sim_time``
the origin is 0, so sea time is ROS time; in wall-clock mode the node picks the origin (docs/waves.md).

Rules of ``update(now)``:

- publish every sample with stamp ≤ now + preview_horizon not yet published, in stamp order;
- the stream starts at ``start_time − history`` (never before stamp 0 or a record's start), or at
  ``now − history`` if the first update comes more than ``max(1 s, preview_horizon)`` after start_time;
- time going back (sim reset, bag loop) restarts the stream at ``now − history``, reported as an event;
- time leaping forward by more than ``max(1 s, preview_horizon)`` in one update does not back-fill the
  past: the stream resumes at ``now − history``, reported as an event;
- a finite source (measured record) ends at its last time; that is reported once.

``window(now)`` gives the samples already published from ``now − history`` on, again: the node re-sends
them when the same /clock arrives twice (the simulator does that only while waiting for its first sample,
i.e. when it missed the stream's start).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from fractions import Fraction

import numpy as np

from gyropto_ros.config import ConfigError

NS = 1_000_000_000
JUMP_FORWARD_MIN = 1.0  # s: a forward step longer than this (and than the horizon) is a jump


@dataclass(frozen=True)
class Batch:
    """Samples to publish now: ``stamps`` [ns, int64], ``elevation`` η [m], and an ``event`` text (a
    restart, a jump, the end of a record) or None."""

    stamps: np.ndarray
    elevation: np.ndarray
    event: str | None = None


class SampleStream:
    """The stream of η samples of one source (``Sea`` or ``MeasuredRecord``: anything with
    ``elevation(t)``; ``end`` [s] if finite, ``start`` [s] if it has one).

    sample_rate [Hz] > 0, preview_horizon [s] ≥ 0 (how far samples lead the clock), history [s] ≥ 0
    (how much past is sent at a (re)start), start_time [s] (sea time of the first update),
    origin_ns: ROS time [ns] of sea time 0.
    """

    def __init__(self, source, sample_rate: float, preview_horizon: float, history: float = 0.0,
                 start_time: float = 0.0, origin_ns: int = 0):
        for key, value, ok in (("sample_rate", sample_rate, lambda v: v > 0.0),
                               ("preview_horizon", preview_horizon, lambda v: v >= 0.0),
                               ("history", history, lambda v: v >= 0.0)):
            if not (isinstance(value, (int, float)) and math.isfinite(value) and ok(value)):
                raise ConfigError(f"{key} = {value!r}: must be {'> 0' if key == 'sample_rate' else '>= 0'}")
        self.source = source
        self.sample_rate = float(sample_rate)
        self._rate = Fraction(self.sample_rate).limit_denominator(1_000_000)
        self.preview_ns = int(round(preview_horizon * NS))
        self.history_ns = int(round(history * NS))
        self.origin_ns = int(origin_ns)
        self.start_ns = self.origin_ns + int(round(start_time * NS))
        self.jump_ns = int(round(max(JUMP_FORWARD_MIN, preview_horizon) * NS))
        end = getattr(source, "end", None)
        begin = getattr(source, "start", None)
        self._end_ns = None if end is None else self.origin_ns + math.floor(end * NS)
        self._begin_ns = max(0, self.origin_ns + (0 if begin is None else math.ceil(begin * NS)))
        self.next_index: int | None = None
        self.last_now_ns: int | None = None
        self.published = 0
        self.restarts = 0
        self.ended = False

    # ---- the grid ----
    def stamp(self, k):
        """Stamp [ns] of sample index k (int or int array)."""
        num, den = self._rate.numerator, self._rate.denominator
        if isinstance(k, np.ndarray):
            return np.array([self.origin_ns + (int(i) * NS * den) // num for i in k], dtype=np.int64)
        return self.origin_ns + (int(k) * NS * den) // num

    def first_index_at_or_after(self, t_ns: int) -> int:
        """Smallest k with stamp(k) ≥ t_ns."""
        num, den = self._rate.numerator, self._rate.denominator
        k = -((-(t_ns - self.origin_ns) * num) // (NS * den))  # ceil
        while self.stamp(k - 1) >= t_ns:
            k -= 1
        while self.stamp(k) < t_ns:
            k += 1
        return k

    def last_index_at_or_before(self, t_ns: int) -> int:
        """Largest k with stamp(k) ≤ t_ns."""
        return self.first_index_at_or_after(t_ns + 1) - 1

    def sea_time(self, stamps_ns) -> np.ndarray:
        """Sea time [s] of stamps [ns]."""
        return (np.asarray(stamps_ns, dtype=np.int64) - self.origin_ns) * 1e-9

    def _restart_at(self, t_ns: int) -> None:
        self.next_index = self.first_index_at_or_after(max(t_ns, self._begin_ns))

    # ---- the rule ----
    def update(self, now_ns: int) -> Batch:
        """The samples to publish when the clock reads ``now_ns`` [ns] (see the module rules)."""
        now_ns = int(now_ns)
        event = None
        if self.next_index is None:  # the first update: from the start, unless that is long past
            late = now_ns - self.start_ns > self.jump_ns
            self._restart_at((now_ns if late else self.start_ns) - self.history_ns)
        if self.last_now_ns is None:
            pass
        elif now_ns < self.last_now_ns:
            self.restarts += 1
            self._restart_at(now_ns - self.history_ns)
            self.ended = False
            event = (f"time jumped back from {self.last_now_ns * 1e-9:.9g} s to {now_ns * 1e-9:.9g} s: "
                     f"stream restarted at {self.stamp(self.next_index) * 1e-9:.9g} s")
        elif now_ns - self.last_now_ns > self.jump_ns and self.stamp(self.next_index) < now_ns - self.history_ns:
            self.restarts += 1
            self._restart_at(now_ns - self.history_ns)
            event = (f"time jumped forward from {self.last_now_ns * 1e-9:.9g} s to {now_ns * 1e-9:.9g} s: "
                     f"stream resumed at {self.stamp(self.next_index) * 1e-9:.9g} s")
        self.last_now_ns = now_ns
        horizon_ns = now_ns + self.preview_ns
        if self._end_ns is not None:
            horizon_ns = min(horizon_ns, self._end_ns)
        last = self.last_index_at_or_before(horizon_ns)
        if last < self.next_index:
            stamps = np.zeros(0, dtype=np.int64)
        else:
            stamps = self.stamp(np.arange(self.next_index, last + 1))
            self.next_index = last + 1
        if self._end_ns is not None and not self.ended and self.stamp(self.next_index) > self._end_ns:
            self.ended = True
            end_event = f"record ended at {(self._end_ns - self.origin_ns) * 1e-9:.9g} s: no more samples"
            event = end_event if event is None else f"{event}; {end_event}"
        eta = np.asarray(self.source.elevation(self.sea_time(stamps)), dtype=float).reshape(-1) \
            if stamps.size else np.zeros(0)
        self.published += int(stamps.size)
        return Batch(stamps, eta, event)

    def window(self, now_ns: int) -> Batch:
        """The samples already published from ``now − history`` on, again (for a consumer that missed them:
        the simulator re-sends the same /clock while it waits for its first sample)."""
        if self.next_index is None or self.published == 0:
            return Batch(np.zeros(0, dtype=np.int64), np.zeros(0))
        first = self.first_index_at_or_after(max(int(now_ns) - self.history_ns, self._begin_ns))
        if first >= self.next_index:
            return Batch(np.zeros(0, dtype=np.int64), np.zeros(0))
        stamps = self.stamp(np.arange(first, self.next_index))
        eta = np.asarray(self.source.elevation(self.sea_time(stamps)), dtype=float).reshape(-1)
        return Batch(stamps, eta, f"window [{stamps[0] * 1e-9:.9g}, {stamps[-1] * 1e-9:.9g}] s re-sent")

    @property
    def last_stamp_ns(self) -> int | None:
        """Stamp [ns] of the last sample published, or None."""
        return None if self.next_index is None or self.published == 0 else self.stamp(self.next_index - 1)
