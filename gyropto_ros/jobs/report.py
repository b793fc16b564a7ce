"""Summary and plots of one run, shared by ``gyropto demo`` and ``gyropto analyze``.

A run is a ``RunRecord``: signals on one time base ``t`` [s] (the joint_states stamps), speeds [rad/s],
power [W], coupling ``c_c`` [N m s]. ``summarize`` turns it into a dict of numbers (the definitions of
sync and CoV are ``gyropto_ros.metrics``'), ``format_summary`` prints it as a table, ``write_plots``
draws PNGs with matplotlib's Agg backend. This module needs neither ROS nor a display; a record from a
rosbag2 bag is ``gyropto_ros.jobs.analyze.record_from_bag``.
"""

from __future__ import annotations

import math
import unicodedata
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from gyropto_ros import metrics


@dataclass(frozen=True)
class RunRecord:
    """The arrays of one run, all sampled at ``t``; optional signals are None when the run lacks them.

    t [s]; ring_speed ψ̇, flywheel_speed ϑ̇, spin_axis_speed θ̇ [rad/s]; generator_power [W];
    cc_command, cc_applied [N m s]; slip_estimate, slip_true ϑ̇ − θ̇ [rad/s]; omega0 ω0 [rad/s], the
    wave (peak) frequency that sync is judged against; source says where the data came from.
    """

    t: np.ndarray
    ring_speed: np.ndarray
    flywheel_speed: np.ndarray
    generator_power: np.ndarray
    cc_command: np.ndarray
    cc_applied: np.ndarray
    omega0: float | None = None
    spin_axis_speed: np.ndarray | None = None
    slip_estimate: np.ndarray | None = None
    slip_true: np.ndarray | None = None
    source: str = ""

    def __post_init__(self):
        n = np.shape(self.t)
        for name in ("t", "ring_speed", "flywheel_speed", "generator_power", "cc_command", "cc_applied",
                     "spin_axis_speed", "slip_estimate", "slip_true"):
            value = getattr(self, name)
            if value is None:
                continue
            value = np.asarray(value, dtype=float)
            if value.ndim != 1 or value.shape != n:
                raise ValueError(f"RunRecord.{name}: shape {value.shape}, must be {n} like t")
            object.__setattr__(self, name, value)
        if self.t.size >= 2 and np.any(np.diff(self.t) <= 0):
            raise ValueError("RunRecord.t: must be strictly increasing")
        if self.omega0 is not None and not self.omega0 > 0:
            raise ValueError(f"RunRecord.omega0 = {self.omega0}: must be > 0 rad/s (or None)")

    @property
    def duration(self) -> float:
        return float(self.t[-1] - self.t[0]) if self.t.size >= 2 else 0.0


def _time_mean(t: np.ndarray, x: np.ndarray) -> float:
    """Time-weighted mean of the finite samples (trapezoid); the plain mean for one sample."""
    ok = np.isfinite(x)
    t, x = t[ok], x[ok]
    if x.size == 0:
        return float("nan")
    if x.size == 1 or t[-1] == t[0]:
        return float(np.mean(x))
    return float(np.trapezoid(x, t) / (t[-1] - t[0]))


def _stats(x: np.ndarray) -> dict[str, float]:
    x = x[np.isfinite(x)]
    if x.size == 0:
        return {"mean": float("nan"), "std": float("nan"), "min": float("nan"), "max": float("nan")}
    return {"mean": float(np.mean(x)), "std": float(np.std(x)), "min": float(np.min(x)), "max": float(np.max(x))}


def summarize(record: RunRecord, wall_time: float | None = None, after: float = 0.0) -> dict:
    """The numbers of a run, judged from ``after`` s past its start (to leave out a spin-up):

    duration [s], samples, mean_power [W] (time-weighted), power_cov (std/|mean|), sync_retention
    (fraction of time in sync, ``metrics.sync_retention``; None without ω0), loss_of_sync_time [s from
    the start] (None if never lost), cc_command_* and cc_applied_* mean/std/min/max [N m s],
    cc_clamped_fraction (samples where the applied c_c differs, by more than 1e-9 relative, from both
    that sample's command and the previous one: the applied value may lag by a period), slip_rmse
    [rad/s] of the estimate against the truth (None without both), wall_time [s] and
    real_time_factor (run duration / wall time) when ``wall_time`` is given.
    """
    t = record.t
    if t.size < 2:
        raise ValueError(f"run {record.source or ''}: {t.size} samples; a summary needs at least 2".strip())
    keep = t >= t[0] + after
    tk = t[keep]
    power = record.generator_power[keep]
    out: dict = {
        "source": record.source,
        "duration": record.duration,
        "samples": int(t.size),
        "judged_from": float(t[0] + after),
        "omega0": record.omega0,
        "mean_power": _time_mean(tk, power),
        "power_cov": metrics.coefficient_of_variation(power[np.isfinite(power)]) if np.isfinite(power).any()
        else float("nan"),
        "mean_ring_speed": _time_mean(tk, record.ring_speed[keep]),
        "mean_flywheel_speed": _time_mean(tk, record.flywheel_speed[keep]),
    }
    if record.omega0 is not None:
        ring = np.nan_to_num(record.ring_speed)
        out["sync_retention"] = metrics.sync_retention(t, ring, record.omega0, after=t[0] + after)
        lost = metrics.loss_of_sync_time(t, ring, record.omega0)
        out["loss_of_sync_time"] = None if lost is None else float(lost - t[0])
    else:
        out["sync_retention"] = None
        out["loss_of_sync_time"] = None
    for name in ("cc_command", "cc_applied"):
        for key, value in _stats(getattr(record, name)[keep]).items():
            out[f"{name}_{key}"] = value
    cmd, app = record.cc_command[keep], record.cc_applied[keep]
    both = np.isfinite(cmd) & np.isfinite(app)
    # the applied value lags the command by up to one period (lockstep: the reply to period k is applied
    # in period k + 1): clamped = differs from both the same sample's command and the previous one
    prev = np.concatenate(([np.nan], cmd[:-1]))
    tol = 1e-9 * np.maximum(1.0, np.abs(cmd))
    clamped = (np.abs(app - cmd) > tol) & ~(np.abs(app - prev) <= tol)
    out["cc_clamped_fraction"] = float(np.mean(clamped[both])) if both.any() else float("nan")
    if record.slip_estimate is not None and record.slip_true is not None:
        err = (record.slip_estimate - record.slip_true)[keep]
        err = err[np.isfinite(err)]
        out["slip_rmse"] = float(np.sqrt(np.mean(err**2))) if err.size else float("nan")
    else:
        out["slip_rmse"] = None
    out["wall_time"] = wall_time
    out["real_time_factor"] = (record.duration / wall_time) if wall_time and wall_time > 0 else None
    return out


# rows of the printed table: key, label, unit, format
_ROWS = (
    ("duration", "run duration", "s", "{:.2f}"),
    ("samples", "samples", "", "{:d}"),
    ("omega0", "wave (peak) frequency ω0", "rad/s", "{:.4f}"),
    ("mean_power", "mean generator power", "W", "{:.4g}"),
    ("power_cov", "power CoV (std/|mean|)", "", "{:.3f}"),
    ("mean_ring_speed", "mean ring speed ψ̇", "rad/s", "{:.4f}"),
    ("mean_flywheel_speed", "mean flywheel speed ϑ̇", "rad/s", "{:.4f}"),
    ("sync_retention", "sync retention", "", "{:.1%}"),
    ("loss_of_sync_time", "loss of sync at", "s", "{:.2f}"),
    ("cc_command_mean", "c_c command mean", "N m s", "{:.4g}"),
    ("cc_command_std", "c_c command std", "N m s", "{:.4g}"),
    ("cc_command_min", "c_c command min", "N m s", "{:.4g}"),
    ("cc_command_max", "c_c command max", "N m s", "{:.4g}"),
    ("cc_applied_mean", "c_c applied mean", "N m s", "{:.4g}"),
    ("cc_clamped_fraction", "c_c clamped (applied ≠ command)", "", "{:.1%}"),
    ("slip_rmse", "slip estimate RMSE", "rad/s", "{:.4g}"),
    ("wall_time", "wall time", "s", "{:.2f}"),
    ("real_time_factor", "real-time factor", "×", "{:.2f}"),
)


def _fmt(value, fmt: str) -> str:
    if value is None:
        return "—"
    if isinstance(value, float) and not math.isfinite(value):
        return "nan"
    try:
        return fmt.format(value)
    except (ValueError, TypeError):
        return str(value)


def format_summary(summary: dict) -> str:
    """A two-column text table of ``summarize``'s numbers (— where a quantity is not available)."""
    rows = [(label + (f" [{unit}]" if unit else ""), _fmt(summary.get(key), fmt))
            for key, label, unit, fmt in _ROWS if key in summary]
    width = max(_width(r[0]) for r in rows)
    title = f"run summary{': ' + summary['source'] if summary.get('source') else ''}"
    lines = [title, "-" * max(len(title), width + 14)]
    lines += [f"{label}{' ' * (width - _width(label))}  {value:>12}" for label, value in rows]
    return "\n".join(lines)


def _width(text: str) -> int:
    """Columns on a terminal: combining marks (the dot of ψ̇) take none."""
    return sum(not unicodedata.combining(c) for c in text)


def write_plots(record: RunRecord, out_dir: str | Path) -> list[Path]:
    """PNG plots into ``out_dir``: speeds.png (ring and flywheel speed, the ω0 sync band), power.png,
    coupling_cc.png (command and applied) and, when the run has them, slip.png (estimate vs truth)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    t = record.t
    paths = []

    def save(fig, name):
        path = out_dir / name
        fig.tight_layout()
        fig.savefig(path, dpi=110)
        plt.close(fig)
        paths.append(path)

    fig, (ax1, ax2) = plt.subplots(2, 1, sharex=True, figsize=(9, 6))
    ax1.plot(t, record.ring_speed, lw=0.8, label="ring ψ̇")
    if record.omega0 is not None:
        w0, tol = record.omega0, metrics.SYNC_TOLERANCE
        ax1.plot(t, metrics.trailing_mean(t, np.nan_to_num(record.ring_speed), metrics.SYNC_WINDOW), lw=1.2,
                 label=f"{metrics.SYNC_WINDOW:g} s mean")
        for sign in (1, -1):
            ax1.axhspan(sign * w0 * (1 - tol), sign * w0 * (1 + tol), color="g", alpha=0.12)
        ax1.axhline(w0, color="g", lw=0.8, ls="--", label="±ω0 (sync band)")
        ax1.axhline(-w0, color="g", lw=0.8, ls="--")
    ax1.set_ylabel("ring speed [rad/s]")
    ax1.legend(loc="upper right", fontsize=8)
    ax2.plot(t, record.flywheel_speed, lw=0.8, label="flywheel ϑ̇")
    if record.spin_axis_speed is not None:
        ax2.plot(t, record.spin_axis_speed, lw=0.8, label="spin axis θ̇")
    ax2.set_ylabel("speed [rad/s]")
    ax2.set_xlabel("time [s]")
    ax2.legend(loc="upper right", fontsize=8)
    save(fig, "speeds.png")

    fig, ax = plt.subplots(figsize=(9, 3.5))
    ax.plot(t, record.generator_power, lw=0.8)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("generator power [W]")
    save(fig, "power.png")

    fig, ax = plt.subplots(figsize=(9, 3.5))
    ax.plot(t, record.cc_command, lw=0.8, label="command")
    ax.plot(t, record.cc_applied, lw=0.8, ls="--", label="applied")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("c_c [N m s]")
    ax.legend(loc="upper right", fontsize=8)
    save(fig, "coupling_cc.png")

    if record.slip_estimate is not None or record.slip_true is not None:
        fig, ax = plt.subplots(figsize=(9, 3.5))
        if record.slip_true is not None:
            ax.plot(t, record.slip_true, lw=0.8, label="true")
        if record.slip_estimate is not None:
            ax.plot(t, record.slip_estimate, lw=0.8, ls="--", label="estimate")
        ax.set_xlabel("time [s]")
        ax.set_ylabel("slip ϑ̇ − θ̇ [rad/s]")
        ax.legend(loc="upper right", fontsize=8)
        save(fig, "slip.png")
    return paths

