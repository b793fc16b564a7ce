"""``gyropto reproduce --out DIR``: the seed paper's four figures (batch model, no ROS) and a summary table.

Runs, with the device of ``config/gyropto.yaml`` and its ``calibration:`` section (docs/model.md §9):

- Fig. 4: 3-DOF, harmonic sea (T = 2 s, η0 = 0.1 m), 200 s;
- Fig. 5: 3-DOF, the two-harmonic sea, 300 s;
- Fig. 7: 4-DOF (c_c of the device, seed 0.052 N m s), harmonic sea, 200 s;
- Fig. 8: 4-DOF, the two-harmonic sea, 300 s.

Each figure shows ring speed ψ̇, flywheel speed ϑ̇ (3-DOF: Nψ̇) and generator power against time; the
summary (``summary.md``, also ``summary.json``) gives the numbers the seed targets are judged on:
means over the last 60 s, power ripple (std/mean), the loss-of-sync time of ``gyropto_ros.metrics``.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from gyropto_ros import metrics

LAST = 60.0  # s: averaging window at the end of each run


@dataclass(frozen=True)
class SeedCase:
    name: str
    figure: str
    dof: int
    sea: str  # "harmonic" | "two_harmonic"
    duration: float  # s


CASES = (
    SeedCase("3dof_harmonic", "Fig. 4", 3, "harmonic", 200.0),
    SeedCase("3dof_two_harmonic", "Fig. 5", 3, "two_harmonic", 300.0),
    SeedCase("4dof_harmonic", "Fig. 7", 4, "harmonic", 200.0),
    SeedCase("4dof_two_harmonic", "Fig. 8", 4, "two_harmonic", 300.0),
)


def seed_sea(kind: str, device):
    """The calibration's harmonic or two-harmonic sea (a preset of config/sea_states.yaml)."""
    from gyropto_ros.waves import load_sea_state

    cal = device.calibration
    return load_sea_state(cal.harmonic_sea if kind == "harmonic" else cal.two_harmonic_sea)


def seed_run(dof: int, sea, duration: float, device=None, hydro=None, excitation=None,
             initial_ring: float | None = None, initial_ring_speed: float | None = None, coupling_cc=None):
    """One seed run: ``simulate`` of the ``dof`` plant (``model.build_plant``; ``device`` default
    config/gyropto.yaml) in ``sea`` from the calibrated start (``Plant.seed_state``; ``initial_ring_speed``
    is a factor of ω0). ``excitation``: an excitation object (default ``SpectralExcitation(hydro, sea)``)."""
    from gyropto_ros.model import SpectralExcitation, build_plant, simulate

    plant = build_plant("gyropto.yaml" if device is None else device, dof, hydro)
    if excitation is None:
        excitation = SpectralExcitation(plant.hydro, sea)
    x0 = plant.seed_state(sea.peak_frequency, initial_ring, initial_ring_speed)
    return simulate(plant.model, excitation, duration, coupling_cc=coupling_cc, x0=x0)


def summarize(result, omega0: float, last: float = LAST) -> dict:
    """Numbers of one run: means over the last ``last`` s (ring speed |ψ̇|, flywheel |ϑ̇|, power),
    power ripple std/mean there, loss-of-sync time [s] (None: kept) and the fraction of time in sync."""
    t = result.t
    k = t >= t[-1] - last
    ring = result.ring_speed
    power = result.generator_power
    lost = metrics.loss_of_sync_time(t, ring, omega0)
    return {
        "duration": float(t[-1]),
        "ring_speed_mean": float(abs(np.mean(ring[k]))),
        "flywheel_speed_mean": float(abs(np.mean(result.flywheel_speed[k]))),
        "power_mean": float(np.mean(power[k])),
        "power_ripple": float(metrics.coefficient_of_variation(power[k])),
        "power_mean_run": float(np.mean(power)),
        "sync_lost_at": lost,
        "sync_retention": float(metrics.sync_retention(t, ring, omega0)),
    }


# the seed targets (docs/model.md §9): case -> list of (description, check(summary) -> bool)
TARGETS = {
    "3dof_harmonic": [
        ("ring mean 3.14 ± 0.02 rad/s (last 60 s)", lambda s: abs(s["ring_speed_mean"] - 3.14) <= 0.02),
        ("flywheel mean 70.82 ± 0.5 rad/s (last 60 s)", lambda s: abs(s["flywheel_speed_mean"] - 70.82) <= 0.5),
        ("power ripple std/mean < 5 %", lambda s: s["power_ripple"] < 0.05),
    ],
    "3dof_two_harmonic": [
        ("sync lost at 50 ± 15 s", lambda s: s["sync_lost_at"] is not None and abs(s["sync_lost_at"] - 50) <= 15),
        ("flywheel running down (last-60 s mean < 25 % of 70.82 rad/s)",
         lambda s: s["flywheel_speed_mean"] < 0.25 * 70.82),
    ],
    "4dof_harmonic": [
        ("sync kept", lambda s: s["sync_lost_at"] is None and s["sync_retention"] > 0.99),
    ],
    "4dof_two_harmonic": [
        ("sync kept for 300 s", lambda s: s["sync_lost_at"] is None and s["sync_retention"] > 0.99),
        ("positive mean power", lambda s: s["power_mean_run"] > 0 and s["power_mean"] > 0),
    ],
}


def check_targets(name: str, summary: dict) -> list[tuple[str, bool]]:
    return [(text, bool(check(summary))) for text, check in TARGETS.get(name, [])]


def _plot(path: Path, case: SeedCase, result, device, sea):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(3, 1, figsize=(8, 7), sharex=True)
    t = result.t
    ax[0].plot(t, result.ring_speed, lw=0.6)
    for sign in (-1, 1):  # ±ω0: the ring locks to the wave frequency in the sense of the float's orbit
        ax[0].axhline(sign * sea.peak_frequency, color="k", ls=":", lw=0.8)
    ax[0].set_ylabel("ring speed ψ̇ [rad/s]")
    ax[1].plot(t, result.flywheel_speed, lw=0.6, color="C1")
    ax[1].set_ylabel("flywheel ϑ̇ [rad/s]" if case.dof == 4 else "flywheel θ̇ = Nψ̇ [rad/s]")
    ax[2].plot(t, result.generator_power, lw=0.6, color="C2")
    ax[2].set_ylabel("generator power [W]")
    ax[2].set_xlabel("time [s]")
    extra = f", c_c = {result.coupling_cc[0]:g} N m s" if case.dof == 4 else ""
    fig.suptitle(f"{case.figure}: {case.dof}-DOF, {sea.name}{extra}, c_g = {device.generator_cg:g} N m s")
    for a in ax:
        a.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _markdown(rows, device) -> str:
    cal = device.calibration
    lines = [
        "# Seed reproduction (gyropto reproduce)",
        "",
        f"Device: `{device.source}`; c_g = {device.generator_cg:g} N m s, c_c = {device.coupling_cc:g} N m s, "
        f"N = {device.gear_ratio:g}; start ψ(0) = {cal.initial_ring:g} rad, ψ̇(0) = {cal.initial_ring_speed:g}·ω0, "
        f"ϑ̇(0) = Nψ̇(0); seas `{cal.harmonic_sea}`, `{cal.two_harmonic_sea}` (config/sea_states.yaml). "
        "Means over the last 60 s; sync: 10 s trailing mean of ψ̇ within ±25 % of ω0 (gyropto_ros.metrics).",
        "",
        "| case | figure | ring mean [rad/s] | flywheel mean [rad/s] | power mean [W] | ripple | sync lost at [s] |"
        " targets |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for case, s, checks in rows:
        lost = "kept" if s["sync_lost_at"] is None else f"{s['sync_lost_at']:.1f}"
        verdict = "; ".join(f"{'PASS' if ok else 'FAIL'} {text}" for text, ok in checks)
        lines.append(f"| {case.name} | {case.figure} | {s['ring_speed_mean']:.3f} | {s['flywheel_speed_mean']:.2f} | "
                     f"{s['power_mean']:.3f} | {100 * s['power_ripple']:.1f} % | {lost} | {verdict} |")
    return "\n".join(lines) + "\n"


def add_arguments(parser):
    parser.add_argument("--out", default="reproduce_out", help="output folder for the PNGs and summary.md")
    parser.add_argument("--device", default="gyropto.yaml", help="device file (default config/gyropto.yaml)")


def run(args) -> int:
    from gyropto_ros.model import build_plant

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    plant = build_plant(args.device)
    device = plant.device
    rows = []
    for case in CASES:
        sea = seed_sea(case.sea, device)
        result = seed_run(case.dof, sea, case.duration, device, plant.hydro)
        s = summarize(result, sea.peak_frequency)
        checks = check_targets(case.name, s)
        rows.append((case, s, checks))
        _plot(out / f"{case.name}.png", case, result, device, sea)
        print(f"{case.figure} {case.name}: " + ", ".join(f"{'PASS' if ok else 'FAIL'} {t}" for t, ok in checks),
              flush=True)
    (out / "summary.md").write_text(_markdown(rows, device), encoding="utf-8")
    (out / "summary.json").write_text(json.dumps(
        {case.name: {**s, "targets": dict(checks)} for case, s, checks in rows}, indent=2), encoding="utf-8")
    print(f"wrote {out}/summary.md and {len(rows)} figures")
    return 0 if all(ok for _, _, checks in rows for _, ok in checks) else 1
