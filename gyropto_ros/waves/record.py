"""A measured free-surface record (t, η) from a CSV file, resampled to a uniform rate (pure, no rclpy).

CSV: two columns, time t [s] and elevation η [m] (positive up, at the float reference point), comma
separated; blank lines and lines starting with ``#`` are skipped, and a first line that is not numeric
is a header. Refused, with the line number: a wrong number of columns, a value that is not a number,
NaN/Inf, time not strictly increasing, and a gap longer than ``max_gap_factor`` × the median step.

Interpolation between the raw samples (``elevation(t)``, and ``samples`` on the uniform grid
t_j = j / sample_rate inside the record), with h the largest raw step:

- ``"cubic"`` (default): scipy's not-a-knot ``CubicSpline``; error ≲ (5/384) h⁴ max|η⁗| on a
  near-uniform mesh. For a sea with components (a_k, ω_k): max|η⁗| ≤ Σ a_k ω_k⁴.
- ``"linear"``: error ≤ h²/8 max|η''| ≤ h²/8 Σ a_k ω_k² (rigorous on any mesh).

Sample noise passes through either method unchanged in size (linear never amplifies it; the spline
by at most a factor ≈ 1.5). ``elevation`` outside [start, end] is an error, never an extrapolation.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from gyropto_ros.config import ConfigError

METHODS = ("cubic", "linear")


def _where(lines, i, source):
    return f"{source}, line {int(lines[i])}" if source else f"sample {int(lines[i])}"


def validate_record(time: np.ndarray, eta: np.ndarray, lines: np.ndarray, source: str = "",
                    max_gap_factor: float = 3.0) -> None:
    """Raise ConfigError naming the first offending line: NaN/Inf, time not increasing, gaps."""
    if time.size < 4:
        raise ConfigError(f"{source or 'record'}: needs at least 4 samples, has {time.size}")
    for name, column in (("t", time), ("eta", eta)):
        bad = np.flatnonzero(~np.isfinite(column))
        if bad.size:
            i = bad[0]
            raise ConfigError(f"{_where(lines, i, source)}: {name} = {float(column[i])} is not a finite number")
    step = np.diff(time)
    back = np.flatnonzero(step <= 0.0)
    if back.size:
        i = back[0] + 1
        raise ConfigError(
            f"{_where(lines, i, source)}: time {float(time[i])!r} s is not after {float(time[i - 1])!r} s "
            f"({_where(lines, i - 1, source)}): time must increase strictly")
    median = float(np.median(step))
    gaps = np.flatnonzero(step > max_gap_factor * median)
    if gaps.size:
        i = gaps[0] + 1
        raise ConfigError(
            f"{_where(lines, i, source)}: gap of {step[i - 1]:.6g} s after t = {float(time[i - 1])!r} s exceeds "
            f"{max_gap_factor:g} × the median step ({median:.6g} s)")


def read_csv(path: str | os.PathLike) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(t, η, line numbers) of a two-column CSV; malformed lines raise ConfigError naming the line."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except OSError as exc:
        raise ConfigError(f"cannot read the wave record {p}: {exc.strerror or exc}") from exc
    times, etas, lines = [], [], []
    for number, raw in enumerate(text.splitlines(), start=1):
        line = raw.strip()
        if not line or line.startswith("#"):
            continue
        cells = [c.strip() for c in line.split(",")]
        try:
            values = [float(c) for c in cells]
        except ValueError:
            if not times and not lines:  # the header
                lines.append(None)
                continue
            raise ConfigError(f"{p}, line {number}: {raw!r} is not two numbers (t [s], eta [m])") from None
        if len(values) != 2:
            raise ConfigError(f"{p}, line {number}: {len(values)} columns, expected 2 (t [s], eta [m])")
        times.append(values[0])
        etas.append(values[1])
        lines.append(number)
    lines = [n for n in lines if n is not None]
    return np.array(times, dtype=float), np.array(etas, dtype=float), np.array(lines, dtype=int)


@dataclass(frozen=True, eq=False)
class MeasuredRecord:
    """A measured elevation record: raw samples ``raw_time`` [s], ``raw_elevation`` [m], their
    interpolant (``method``) and the uniform resampling ``time``/``samples`` at ``sample_rate`` [Hz]."""

    raw_time: np.ndarray
    raw_elevation: np.ndarray
    sample_rate: float = 50.0
    method: str = "cubic"
    name: str = "record"
    source: str = ""
    max_gap_factor: float = 3.0
    lines: np.ndarray | None = field(default=None, repr=False)

    def __post_init__(self):
        t = np.array(self.raw_time, dtype=float).reshape(-1)
        eta = np.array(self.raw_elevation, dtype=float).reshape(-1)
        if t.size != eta.size:
            raise ConfigError(f"{self.source or 'record'}: {t.size} times but {eta.size} elevations")
        lines = np.arange(t.size) if self.lines is None else np.asarray(self.lines)
        if self.method not in METHODS:
            raise ConfigError(f"method = {self.method!r}: must be one of {', '.join(METHODS)}")
        rate = float(self.sample_rate)
        if not (math.isfinite(rate) and rate > 0.0):
            raise ConfigError(f"sample_rate = {self.sample_rate}: must be > 0 Hz")
        validate_record(t, eta, lines, self.source, self.max_gap_factor)
        for a in (t, eta):
            a.setflags(write=False)
        object.__setattr__(self, "raw_time", t)
        object.__setattr__(self, "raw_elevation", eta)
        object.__setattr__(self, "sample_rate", rate)
        object.__setattr__(self, "lines", lines)
        spline = None
        if self.method == "cubic":
            from scipy.interpolate import CubicSpline  # here: importing scipy.interpolate costs wave_node 0.6 s

            spline = CubicSpline(t, eta, bc_type="not-a-knot")
        object.__setattr__(self, "_spline", spline)
        first, last = math.ceil(t[0] * rate - 1e-9), math.floor(t[-1] * rate + 1e-9)
        grid = np.arange(first, last + 1) / rate
        grid = grid[(grid >= t[0]) & (grid <= t[-1])]
        samples = self.elevation(grid)
        for a in (grid, samples):
            a.setflags(write=False)
        object.__setattr__(self, "time", grid)
        object.__setattr__(self, "samples", samples)

    @classmethod
    def from_csv(cls, path: str | os.PathLike, sample_rate: float = 50.0, method: str = "cubic",
                 max_gap_factor: float = 3.0, name: str | None = None) -> "MeasuredRecord":
        """Read a (t [s], η [m]) CSV; errors name the file and line."""
        t, eta, lines = read_csv(path)
        return cls(t, eta, sample_rate=sample_rate, method=method, name=name or Path(path).stem,
                   source=str(path), max_gap_factor=max_gap_factor, lines=lines)

    @property
    def start(self) -> float:
        """First raw time [s]."""
        return float(self.raw_time[0])

    @property
    def end(self) -> float:
        """Last raw time [s]."""
        return float(self.raw_time[-1])

    @property
    def max_step(self) -> float:
        """Largest raw step h [s] (enters the interpolation error bound)."""
        return float(np.max(np.diff(self.raw_time)))

    def elevation(self, t):
        """η(t) [m] from the interpolant at times t [s] within [start, end] (scalar or array)."""
        t_arr = np.asarray(t, dtype=float)
        if t_arr.size and (np.min(t_arr) < self.raw_time[0] or np.max(t_arr) > self.raw_time[-1]):
            raise ValueError(f"t outside the record {self.name!r}: [{self.start}, {self.end}] s, "
                             f"asked for [{np.min(t_arr)}, {np.max(t_arr)}] s")
        if self._spline is not None:
            out = self._spline(t_arr)
        else:
            out = np.interp(t_arr, self.raw_time, self.raw_elevation)
        out = np.asarray(out, dtype=float)
        return float(out) if out.ndim == 0 else out

    def describe(self) -> dict:
        """A JSON-able description (no samples)."""
        return {
            "name": self.name, "kind": "measured_record", "source": self.source, "method": self.method,
            "n_raw_samples": int(self.raw_time.size), "start": self.start, "end": self.end,
            "max_raw_step": self.max_step, "sample_rate": self.sample_rate,
            "n_samples": int(self.time.size),
            "units": {"time": "s", "elevation": "m"},
        }
