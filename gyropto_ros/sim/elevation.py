"""The η stream of the simulator: elevation samples on the grid ``k · dt`` (``dt = 1 / wave_sample_rate``)
are checked, buffered and turned into the excitation moments of each control period.

The excitation at a grid point needs η over ``[t − history, t + preview]`` (``ElevationExcitation``); grid
points before the first sample read η = 0 (still water), gaps inside the stream and time beyond the last
sample read the last good η ("held", flagged). Between grid points the moments are a cubic
``TabulatedExcitation``, as a batch table is. Bad samples are counted, never silent (docs/simulator.md).
"""

from __future__ import annotations

import math

import numpy as np

from gyropto_ros.model.excitation import TabulatedExcitation

GRID_TOLERANCE = 1e-6  # s: how far a stamp may sit from the sample grid
AHEAD_CHUNK = 64  # grid points of excitation computed ahead per convolution call (when the samples are there)


class WaveStream:
    """η samples on the grid ``k · dt`` → excitation moments at the grid points.

    ``converter`` is an ``ElevationExcitation`` (``n_preview``, ``n_history`` samples and
    ``moments_at(buffer, buffer_start, start, stop)``: moments at grid indices start … stop − 1).
    Grid moments computed from real samples only are cached; those that needed held η are recomputed
    when the samples arrive.
    """

    def __init__(self, converter, sample_period: float, max_abs_elevation: float, max_lead: float = math.inf):
        self.converter = converter
        self.dt = float(sample_period)
        self.max_abs_elevation = float(max_abs_elevation)
        self.max_lead = float(max_lead)
        self.n_history = int(converter.n_history)
        self.n_preview = int(converter.n_preview)
        self._eta: list[float] = []  # η at indices _offset, _offset + 1, ... (gaps filled by holds)
        self._offset: int | None = None  # grid index of _eta[0]
        self.first_index: int | None = None  # the first real sample's index
        self._cache_start = 0  # grid index of _m1[0]
        self._m1: list[float] = []
        self._m3: list[float] = []
        self.received = 0
        self.accepted = 0
        self.rejected_non_finite = 0
        self.rejected_absurd = 0
        self.rejected_off_grid = 0
        self.rejected_late = 0
        self.rejected_ahead = 0
        self.duplicates = 0  # samples received again with the same value (not rejections)
        self.gap_samples = 0  # grid points missing inside the stream, filled with the previous η

    # -- input -----------------------------------------------------------------------------------------
    @property
    def rejected(self) -> int:
        return (self.rejected_non_finite + self.rejected_absurd + self.rejected_off_grid + self.rejected_late
                + self.rejected_ahead)

    @property
    def last_index(self) -> int | None:
        return None if self._offset is None else self._offset + len(self._eta) - 1

    @property
    def last_stamp(self) -> float | None:
        i = self.last_index
        return None if i is None else i * self.dt

    def add(self, stamp: float, eta: float, now: float = 0.0) -> str | None:
        """Take one sample at sim time ``now`` [s]; returns why it was rejected (and counts it), or None.
        A stamp more than ``max_lead`` ahead of ``now`` is rejected as "ahead" (e.g. wall-clock stamps)."""
        self.received += 1
        if not (math.isfinite(stamp) and math.isfinite(eta)):
            self.rejected_non_finite += 1
            return "non-finite"
        if abs(eta) > self.max_abs_elevation:
            self.rejected_absurd += 1
            return "absurd"
        if stamp - now > self.max_lead:
            self.rejected_ahead += 1
            return "ahead"
        k = round(stamp / self.dt)
        if abs(stamp - k * self.dt) > GRID_TOLERANCE:
            self.rejected_off_grid += 1
            return "off-grid"
        last = self.last_index
        if last is not None and k <= last:
            if k >= self._offset and self._eta[k - self._offset] == eta:
                self.duplicates += 1  # a re-sent sample (wave_node's missed-start resend): harmless
                return "duplicate"
            self.rejected_late += 1
            return "late"
        if last is None:
            self._offset = k
            self.first_index = k
        else:
            gap = k - last - 1
            if gap:
                self.gap_samples += gap
                self._eta.extend([self._eta[-1]] * gap)
        self._eta.append(float(eta))
        self.accepted += 1
        return None

    def elevation(self, t: float) -> float:
        """η [m] at the grid point nearest ``t`` (0 before the first sample, the last one after it)."""
        k = int(round(t / self.dt))
        return float(self._eta_window(k, k)[0][0])

    # -- coverage --------------------------------------------------------------------------------------
    def needed_index(self, t_end: float) -> int:
        """The last grid index whose η the excitation over ``[.., t_end]`` needs (one grid point beyond the
        interval for the interpolation's slope, then the preview)."""
        return int(math.ceil(t_end / self.dt - 1e-9)) + 1 + self.n_preview

    def covers(self, t_end: float) -> bool:
        last = self.last_index
        return last is not None and last >= self.needed_index(t_end)

    # -- excitation ------------------------------------------------------------------------------------
    def _eta_window(self, i0: int, i1: int) -> tuple[np.ndarray, bool]:
        """η at grid indices i0..i1 (zeros before the first sample, holds after the last); held?"""
        n = i1 - i0 + 1
        out = np.zeros(n)
        if self._offset is None:
            return out, i1 >= 0
        a = max(i0, self._offset)
        b = min(i1, self.last_index)
        if b >= a:
            out[a - i0:b - i0 + 1] = self._eta[a - self._offset:b - self._offset + 1]
        held = i1 > self.last_index
        if held:
            out[max(0, self.last_index + 1 - i0):] = self._eta[-1]
        return out, held

    def _grid_moments(self, j0: int, j1: int) -> tuple[np.ndarray, np.ndarray, bool]:
        """Moments at grid indices j0..j1 from η over [j0 − n_history, j1 + n_preview]."""
        i0, i1 = j0 - self.n_history, j1 + self.n_preview
        eta, held = self._eta_window(i0, i1)
        m1, m3 = self.converter.moments_at(eta, i0, j0, j1 + 1)
        return np.asarray(m1, dtype=float), np.asarray(m3, dtype=float), held

    def excitation(self, t0: float, t1: float) -> tuple[TabulatedExcitation, bool]:
        """Moments over ``[t0, t1]`` for the Stepper; True if held η (beyond the last sample) was used."""
        j0 = int(math.floor(t0 / self.dt + 1e-9))
        j1 = max(j0 + 1, int(math.ceil(t1 / self.dt - 1e-9)))
        lo, hi = j0 - 1, j1 + 1  # grid points the interpolation reads
        cache_end = self._cache_start + len(self._m1) - 1
        if lo < self._cache_start or lo > cache_end + 1:  # first use, or a jump: restart the cache
            self._cache_start, self._m1, self._m3 = lo, [], []
            cache_end = lo - 1
        a = lo - self._cache_start
        if hi > cache_end:
            # ahead in chunks (one convolution call per chunk, not per grid point) as far as real samples go
            ahead = min(hi + AHEAD_CHUNK, self.last_index - self.n_preview) if self._offset is not None else hi
            m1, m3, held = self._grid_moments(cache_end + 1, max(hi, ahead))
            if held:  # not cached: recomputed once the samples arrive
                out = self._table(lo, np.concatenate((self._m1[a:], m1)), np.concatenate((self._m3[a:], m3)))
                self._trim(lo)
                return out, True
            self._m1.extend(m1.tolist())
            self._m3.extend(m3.tolist())
        b = hi - self._cache_start + 1
        out = self._table(lo, self._m1[a:b], self._m3[a:b])
        self._trim(lo)
        return out, False

    def _table(self, j0: int, m1, m3) -> TabulatedExcitation:
        """The cubic table of the moments at grid indices j0, j0 + 1, … (its ends only give slopes)."""
        return TabulatedExcitation.on_grid(j0 * self.dt, self.dt, m1, m3)

    def _trim(self, j0: int) -> None:
        """Drop cached moments before grid index j0 and η no longer needed by any window."""
        drop = j0 - self._cache_start
        if drop > 256:
            del self._m1[:drop], self._m3[:drop]
            self._cache_start = j0
        if self._offset is not None:
            keep_from = j0 - self.n_history - 1
            drop = min(keep_from - self._offset, len(self._eta) - 1)
            if drop > 1024:
                del self._eta[:drop]
                self._offset += drop
