"""The outputs of ``gyropto sweep``: the tidy table (Parquet), the xarray dataset (NetCDF), the MHKiT power
performance matrices and mean annual energy production, the heatmaps and the summary (docs/envelope.md).

Power for the matrices is each run's *net* power (``jobs/sweep_cell.py``) clipped at 0: a device that cannot
hold its lock in a sea delivers nothing there in steady state, and the clip keeps the spin-down's losses of
a short run out of the annual figure. Matrices are per strategy over the sweep's Hm0 × Te bins (model scale),
means over the seeds; the annual energy weights them with the scatter's occurrence, counting the part of the
year outside the swept bins as producing nothing.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

HOURS_PER_YEAR = 8766.0  # as MHKiT's mean_annual_energy_production_matrix

# column -> (units, description)
COLUMNS = {
    "hs": ("m", "significant wave height, model scale"),
    "tp": ("s", "peak period, model scale"),
    "tz": ("s", "zero-crossing period, model scale"),
    "te": ("s", "energy period, model scale"),
    "hs_full": ("m", "significant wave height, full scale (scatter bin centre)"),
    "tz_full": ("s", "zero-crossing period, full scale (scatter bin centre)"),
    "occurrence": ("1", "fraction of the year in this sea state (scatter)"),
    "steepness": ("1", "significant steepness 2 pi Hs / (g Tp^2)"),
    "seed": ("1", "JONSWAP random seed"),
    "strategy": ("1", "law | fixed <c_c> | hindsight"),
    "coupling_cc": ("N m s", "fixed c_c, the hindsight best constant, or the law's start value"),
    "plant": ("1", "plant variant (device parameter factors), '' = nominal"),
    "status": ("1", "ok | failed"),
    "error": ("1", "the failure, after retries"),
    "retention": ("1", "sync retention: fraction of t >= skip in sync"),
    "mean_power": ("W", "mean generator power, model scale"),
    "net_power": ("W", "mean generator power less the stored-energy drawdown, model scale"),
    "power_cov": ("1", "generator power std / mean"),
    "mean_cc": ("N m s", "mean applied c_c"),
    "valid": ("1", "inside the model's assumptions (model.validity)"),
    "problems": ("1", "why not"),
    "pitch_significant": ("rad", "float pitch, 2 sigma"),
    "pitch_peak": ("rad", "float pitch, largest |value|"),
    "yaw_significant": ("rad", "float yaw, 2 sigma"),
    "yaw_peak": ("rad", "float yaw, largest |value|"),
    "heave_significant": ("m", "float heave a phi1, 2 sigma"),
    "heave_peak": ("m", "float heave a phi1, largest |value|"),
    "draft_significant": ("m", "float heave against the surface a phi1 - eta, 2 sigma"),
    "draft_peak": ("m", "float heave against the surface, largest |value|"),
    "radius": ("m", "float radius"),
    "tried": ("1", "hindsight: c_c:net power of every run of its search"),
}
METRICS = ("retention", "mean_power", "net_power", "power_cov", "mean_cc", "valid", "pitch_significant",
           "pitch_peak", "yaw_significant", "yaw_peak", "heave_significant", "heave_peak", "draft_significant",
           "draft_peak", "coupling_cc")


def strategy_order(labels) -> list[str]:
    def key(s):
        return (0, 0.0) if s == "law" else (2, 0.0) if s == "hindsight" else (1, float(s.split()[-1]))
    return sorted(set(labels), key=key)


# ---- table and dataset ------------------------------------------------------------------------------------
def table(grid, cells, results, failures):
    """One row per cell (pandas DataFrame), the columns of ``COLUMNS``."""
    import pandas as pd

    hs_index = {round(float(h), 6): i for i, h in enumerate(grid.hs)}
    tp_index = {round(float(t), 6): j for j, t in enumerate(grid.tp)}
    frac = grid.scatter.fraction()
    rows = []
    for c in cells:
        i, j = hs_index[c.hs], tp_index[c.tp]
        row = {"hs": c.hs, "tp": c.tp, "tz": float(grid.tz[j]), "te": float(grid.te[j]),
               "hs_full": float(grid.scatter.hs[i]), "tz_full": float(grid.scatter.tz[j]),
               "occurrence": float(frac[i, j]), "steepness": 2 * math.pi * c.hs / (9.81 * c.tp ** 2),
               "seed": c.seed, "strategy": c.label, "coupling_cc": c.coupling_cc,
               "plant": ",".join(f"{k}={f:g}" for k, f in c.plant), "status": "ok", "error": ""}
        if c in results:
            row.update(results[c])
        else:
            row.update(status="failed", error=failures.get(c, "not run"))
        rows.append(row)
    df = pd.DataFrame(rows)
    for col in COLUMNS:
        if col not in df:
            df[col] = np.nan if col not in ("problems", "tried", "error") else ""
    df["valid"] = df["valid"].astype("boolean")
    for col in ("problems", "tried", "error"):
        df[col] = df[col].fillna("").astype(str)
    return df[list(COLUMNS)]


def write_parquet(df, path: Path, meta: dict) -> None:
    """The table with each column's units and description in its field metadata."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    t = pa.Table.from_pandas(df, preserve_index=False)
    fields = [f.with_metadata({"units": COLUMNS[f.name][0], "description": COLUMNS[f.name][1]}) for f in t.schema]
    schema = pa.schema(fields, metadata={**(t.schema.metadata or {}),
                                         b"gyropto_sweep": json.dumps(meta).encode()})
    pq.write_table(t.cast(schema), path)


def dataset(df, grid, meta: dict):
    """xarray Dataset with dims (strategy, hs, tp, seed) for the metrics, (hs, tp) for the sea's coordinates."""
    import xarray as xr

    ok = df[df.status == "ok"]
    strategies = strategy_order(df.strategy)
    coords = {"strategy": strategies, "hs": np.round(grid.hs, 6), "tp": np.round(grid.tp, 6),
              "seed": sorted(df.seed.unique())}
    ds = xr.Dataset(coords=coords)
    for name in METRICS:
        s = ok.set_index(["strategy", "hs", "tp", "seed"])[name].astype(float)
        ds[name] = s.to_xarray().reindex(coords)
    ds["failed"] = (df.assign(f=(df.status != "ok").astype(int)).set_index(["strategy", "hs", "tp", "seed"])["f"]
                    .to_xarray().reindex(coords, fill_value=0))
    ds = ds.assign_coords(
        tz=("tp", grid.tz), te=("tp", grid.te), hs_full=("hs", grid.scatter.hs), tz_full=("tp", grid.scatter.tz),
        occurrence=(("hs", "tp"), grid.scatter.fraction()),
        steepness=(("hs", "tp"), 2 * math.pi * grid.hs[:, None] / (9.81 * grid.tp[None, :] ** 2)))
    for name in list(ds.variables):
        if name in COLUMNS:
            ds[name].attrs.update(units=COLUMNS[name][0], long_name=COLUMNS[name][1])
    ds["failed"].attrs.update(units="1", long_name="1 if the cell failed after retries")
    ds.attrs.update({k: json.dumps(v) if isinstance(v, (dict, list)) else v for k, v in meta.items()})
    return ds


# ---- MHKiT matrices and annual energy ----------------------------------------------------------------------
def sea_statistics(hs: float, tp: float, gamma: float, density: float = 1000.0, gravity: float = 9.81) -> dict:
    """Hm0 [m], Te [s] and the deep-water energy flux J [W/m] of the JONSWAP target spectrum (MHKiT)."""
    from mhkit.wave import resource

    f = np.linspace(0.2 / tp, 12.0 / tp, 4000)
    s = resource.jonswap_spectrum(f, float(tp), float(hs), float(gamma))
    return {"hm0": float(np.asarray(resource.significant_wave_height(s)).ravel()[0]),
            "te": float(np.asarray(resource.energy_period(s)).ravel()[0]),
            "j": float(np.asarray(resource.energy_flux(s, h=1000.0, deep=True, rho=density, g=gravity)).ravel()[0])}


def matrices(df, grid, config):
    """Per strategy: MHKiT's capture-width (= capture-length), energy-flux and power matrices (mean over seeds)
    on the Hm0 × Te bins, and the mean annual energy production. Returns (xarray Dataset, {strategy: row})."""
    import warnings

    import xarray as xr
    from mhkit.wave import performance

    stats = {}
    for (hs, tp) in {(r.hs, r.tp) for r in df.itertuples()}:
        stats[(hs, tp)] = sea_statistics(hs, tp, config.gamma)
    ok = df[df.status == "ok"].copy()
    ok["hm0"] = [stats[(h, t)]["hm0"] for h, t in zip(ok.hs, ok.tp, strict=True)]
    ok["te_spec"] = [stats[(h, t)]["te"] for h, t in zip(ok.hs, ok.tp, strict=True)]
    ok["j"] = [stats[(h, t)]["j"] for h, t in zip(ok.hs, ok.tp, strict=True)]
    ok["power"] = ok.net_power.clip(lower=0.0)
    hm0_bins, te_bins = np.asarray(grid.hs, dtype=float), np.asarray(grid.te, dtype=float)
    frequency = grid.scatter.fraction()
    coverage = float(frequency.sum())
    out, rows = {}, {}
    for strategy in strategy_order(ok.strategy):
        d = ok[ok.strategy == strategy]
        cw = performance.capture_width(d.power.to_numpy(), d.j.to_numpy(), to_pandas=False)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)  # an empty bin's mean is NaN (reported as such)
            # MHKiT's first bin starts at 0, wider than the IEC limit it checks; ours are the scatter's bins
            warnings.filterwarnings("ignore", "Energy period bins are greater")
            warnings.filterwarnings("ignore", "Significant wave height bins are greater")
            cwm = performance.capture_width_matrix(d.hm0.to_numpy(), d.te_spec.to_numpy(), cw.values, "mean",
                                                   hm0_bins, te_bins, to_pandas=False)
            jm = performance.wave_energy_flux_matrix(d.hm0.to_numpy(), d.te_spec.to_numpy(), d.j.to_numpy(),
                                                     "mean", hm0_bins, te_bins, to_pandas=False)
        pm = performance.power_matrix(cwm, jm)
        freq = xr.DataArray(frequency / coverage, dims=cwm.dims, coords=cwm.coords)
        maep = performance.mean_annual_energy_production_matrix(cwm.fillna(0.0), jm.fillna(0.0), freq) * coverage
        out[strategy] = xr.Dataset({"capture_width": cwm, "energy_flux": jm, "power": pm})
        rows[strategy] = {"aep_model_wh": float(maep),
                          "aep_full_mwh": float(maep) * grid.scale.power_to_full / 1e6,
                          "mean_power_model_w": float(maep) / HOURS_PER_YEAR,
                          "runs": int(len(d))}
    ds = xr.concat([out[s] for s in out], dim="strategy").assign_coords(strategy=list(out))
    ds = ds.rename({"x_centers": "hm0", "y_centers": "te"})
    ds = ds.assign_coords(frequency=(("hm0", "te"), frequency))
    for name, units, text in (("capture_width", "m", "capture width (capture length) P/J, mean over seeds"),
                              ("energy_flux", "W/m", "omnidirectional wave energy flux, deep water"),
                              ("power", "W", "power matrix CW x J (net power clipped at 0), model scale"),
                              ("hm0", "m", "Hm0 bin centre, model scale"), ("te", "s", "Te bin centre, model scale"),
                              ("frequency", "1", "fraction of the year (scatter)")):
        ds[name].attrs.update(units=units, long_name=text)
    ds.attrs.update(froude_scale=grid.scale.scale, power_to_full_scale=grid.scale.power_to_full,
                    coverage=coverage, hours_per_year=HOURS_PER_YEAR)
    return ds, rows


# ---- plots ------------------------------------------------------------------------------------------------
def _edges(centres: np.ndarray, width: float) -> np.ndarray:
    return np.concatenate((centres - width / 2, [centres[-1] + width / 2]))


def plot(ds, grid, best_fixed: str, path: Path) -> list[Path]:
    """Heatmaps over the sea states (the law's retention, net power and CoV; its gain over ``best_fixed``;
    the validity; the hindsight best c_c), the scatter's occurrence as circles; one PNG each and all six."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Rectangle

    sc = grid.scatter
    x_edges = _edges(sc.tz, sc.tz_width) * grid.scale.time * grid.tp_over_tz
    y_edges = _edges(sc.hs, sc.hs_width) * grid.scale.length
    mean = ds.mean("seed")
    law = mean.sel(strategy="law")
    motion_worst = np.maximum(ds.pitch_significant, ds.yaw_significant).max(("strategy", "seed"))
    invalid = (ds.valid.fillna(1).min(("strategy", "seed")) < 0.5)
    panels = [
        ("retention", "law: sync retention", law.retention, "viridis", (0, 1)),
        ("net_power", "law: mean net power [W]", law.net_power, "magma", (0, None)),
        ("power_cov", "law: power CoV", law.power_cov.where(law.net_power > 0.05), "cividis", (0, 2)),
        ("gain", f"law − {best_fixed} (site's best fixed): net power [W]",
         law.net_power - mean.net_power.sel(strategy=best_fixed), "RdBu", "sym"),
        ("validity", "significant pitch or yaw, worst strategy [°]; hatched: outside the model",
         np.degrees(motion_worst), "plasma", (0, 30)),
        ("hindsight_cc", "hindsight best constant c_c [N m s]", mean.coupling_cc.sel(strategy="hindsight"),
         "viridis", (0, None)),
    ]
    occ = sc.fraction()
    xc, yc = np.meshgrid(grid.tp, grid.hs)
    files = []

    def draw(ax, title, data, cmap, lim):
        values = np.asarray(data.transpose("hs", "tp").values, dtype=float)
        if lim == "sym":
            m = np.nanmax(np.abs(values)) if np.isfinite(values).any() else 1.0
            vmin, vmax = -m, m
        else:
            vmin, vmax = lim
        mesh = ax.pcolormesh(x_edges, y_edges, values, cmap=cmap, vmin=vmin, vmax=vmax, shading="flat")
        plt.colorbar(mesh, ax=ax, shrink=0.9, pad=0.13)
        bad = np.asarray(invalid.transpose("hs", "tp").values, dtype=bool)
        for i, j in zip(*np.nonzero(bad), strict=True):
            ax.add_patch(Rectangle((x_edges[j], y_edges[i]), x_edges[j + 1] - x_edges[j], y_edges[i + 1] - y_edges[i],
                                   fill=False, hatch="///", edgecolor="0.6", linewidth=0.0))
        nz = occ > 0
        size = 900.0 * occ[nz] / occ.max()
        ax.scatter(xc[nz], yc[nz], s=size, facecolors="none", edgecolors="white", linewidths=1.2)
        ax.scatter(xc[nz], yc[nz], s=size, facecolors="none", edgecolors="black", linewidths=0.5)
        tp_line = np.linspace(x_edges[0], x_edges[-1], 100)
        ax.plot(tp_line, 9.81 * tp_line ** 2 / (2 * math.pi) / 15.0, "w--", lw=1.0)
        ax.set_ylim(y_edges[0], y_edges[-1])
        ax.set_xlim(x_edges[0], x_edges[-1])
        ax.set_xlabel("Tp [s] (model scale)")
        ax.set_ylabel("Hs [m] (model scale)")
        ax.set_title(title, fontsize=9)
        top = ax.secondary_xaxis("top", functions=(lambda t: t / grid.scale.time / grid.tp_over_tz,
                                                   lambda z: z * grid.scale.time * grid.tp_over_tz))
        top.set_xlabel(f"Tz full scale [s] (λ = {grid.scale.scale:g})", fontsize=8)
        right = ax.secondary_yaxis("right", functions=(lambda h: h / grid.scale.length,
                                                       lambda h: h * grid.scale.length))
        right.set_ylabel("Hs full scale [m]", fontsize=8)

    fig_all, axes = plt.subplots(2, 3, figsize=(17, 10))
    for ax, (name, title, data, cmap, lim) in zip(axes.ravel(), panels, strict=True):
        draw(ax, title, data, cmap, lim)
        fig, one = plt.subplots(figsize=(6.4, 5.0))
        draw(one, title, data, cmap, lim)
        fig.text(0.01, 0.01, f"circles: occurrence, area ∝ fraction of the year (largest {100 * occ.max():.1f} %); "
                 "hatched: outside the model; dashed: steepness 1/15", fontsize=7)
        fig.tight_layout()
        p = path.with_name(f"{path.stem}_{name}.png")
        fig.savefig(p, dpi=110)
        plt.close(fig)
        files.append(p)
    fig_all.suptitle(f"{sc.name}, Froude scale 1:{grid.scale.scale:g}; circles: occurrence (largest "
                     f"{100 * occ.max():.1f} % of the year); hatched: outside the model's assumptions; dashed: "
                     "significant steepness 1/15", fontsize=10)
    fig_all.tight_layout()
    fig_all.savefig(path, dpi=100)
    plt.close(fig_all)
    return [path] + files


# ---- summary ----------------------------------------------------------------------------------------------
def summarize(df, ds, aep: dict, grid, config, meta: dict) -> dict:
    fixed = [s for s in aep if s.startswith("fixed")]
    best_fixed = max(fixed, key=lambda s: aep[s]["aep_model_wh"])
    from gyropto_ros.model import load_device

    seed_label = f"fixed {load_device().coupling_cc:g}"
    if seed_label not in aep:
        raise ValueError(f"the fixed set of config/sweep.yaml lacks the seed's c_c ({seed_label})")
    ok = df[df.status == "ok"]
    per_sea = ok.groupby(["hs", "tp"])
    invalid = per_sea.valid.apply(lambda v: not bool(v.all()))
    occurrence = per_sea.occurrence.first()
    law = aep["law"]["aep_model_wh"]
    return {
        **meta,
        "scatter": grid.scatter.name, "scatter_source": grid.scatter.source, "froude_scale": grid.scale.scale,
        "coverage": grid.scatter.coverage, "gamma": config.gamma,
        "tp_over_tz": grid.tp_over_tz, "te_over_tz": grid.te_over_tz,
        "aep": aep, "best_fixed": best_fixed, "seed_fixed": seed_label,
        "law_over_best_fixed": law / aep[best_fixed]["aep_model_wh"] if aep[best_fixed]["aep_model_wh"] else None,
        "law_over_seed": law / aep[seed_label]["aep_model_wh"] if aep[seed_label]["aep_model_wh"] else None,
        "law_over_hindsight": law / aep["hindsight"]["aep_model_wh"] if aep["hindsight"]["aep_model_wh"] else None,
        "seas": int(len(occurrence)), "seas_outside_model": int(invalid.sum()),
        "occurrence_outside_model": float(occurrence[invalid].sum()),
        "law_retention_occurrence_weighted": float(
            (ds.retention.sel(strategy="law").mean("seed") * ds.occurrence).sum() / ds.occurrence.sum()),
        "cells": int(len(df)), "failed": int((df.status != "ok").sum()),
    }


def markdown(summary: dict, df) -> str:
    aep = summary["aep"]
    lines = [f"Sweep `{summary['preset']}`: {summary['seas']} seas × {len(summary['seeds'])} seeds, "
             f"{summary['duration']:g} s runs; {summary['cells'] - summary['failed']}/{summary['cells']} cells ok; "
             f"{summary['seconds']:.0f} s; code {summary['code_version']}.",
             f"Scatter: {summary['scatter']} (PLACEHOLDER for the site), Froude scale 1:{summary['froude_scale']:g}, "
             f"swept bins hold {100 * summary['coverage']:.1f} % of the year; JONSWAP γ {summary['gamma']:g}, "
             f"Tp = {summary['tp_over_tz']:.3f} Tz, Te = {summary['te_over_tz']:.3f} Tz.", "",
             "| strategy | annual energy, model [Wh] | full scale [MWh] | mean power, model [W] | law ÷ this |",
             "|---|---|---|---|---|"]
    law = aep["law"]["aep_model_wh"]
    for s, v in aep.items():
        ratio = f"{law / v['aep_model_wh']:.2f}" if v["aep_model_wh"] > 0 else "—"
        mark = " (best fixed)" if s == summary["best_fixed"] else ""
        lines.append(f"| {s}{mark} | {v['aep_model_wh']:.1f} | {v['aep_full_mwh']:.0f} | "
                     f"{v['mean_power_model_w']:.3f} | {ratio} |")
    lines += ["", f"Seas outside the model's assumptions (any strategy, any seed): {summary['seas_outside_model']} "
              f"of {summary['seas']}, {100 * summary['occurrence_outside_model']:.2f} % of the year. Law's sync "
              f"retention weighted by occurrence: {summary['law_retention_occurrence_weighted']:.3f}."]
    failed = df[df.status != "ok"]
    if len(failed):
        lines += ["", f"Failed cells ({len(failed)}):", ""]
        lines += [f"- {r.strategy}, Hs {r.hs:g} m, Tp {r.tp:g} s, seed {r.seed}: {r.error.splitlines()[0]}"
                  for r in failed.itertuples()]
    return "\n".join(lines) + "\n"


def write_outputs(out: Path, grid, config, cells, results, failures, meta: dict) -> dict:
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    df = table(grid, cells, results, failures)
    write_parquet(df, out / "cells.parquet", meta)
    ds = dataset(df, grid, {**meta, "scatter": grid.scatter.name, "scatter_source": grid.scatter.source,
                            "froude_scale": grid.scale.scale, "gamma": config.gamma})
    ds.to_netcdf(out / "envelope.nc")
    mats, aep = matrices(df, grid, config)
    mats.to_netcdf(out / "matrices.nc")
    summary = summarize(df, ds, aep, grid, config, meta)
    plot(ds, grid, summary["best_fixed"], out / "envelope.png")
    (out / "summary.json").write_text(json.dumps(summary, indent=1))
    (out / "summary.md").write_text(markdown(summary, df))
    (out / "failures.json").write_text(json.dumps(
        [{"cell": {k: getattr(c, k) for k in ("hs", "tp", "seed", "strategy", "coupling_cc")}, "error": e}
         for c, e in failures.items()], indent=1))
    return summary
