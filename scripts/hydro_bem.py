#!/usr/bin/env python3
"""BEM hydrodynamic coefficients of the GyroPTO float with capytaine (a development-time tool).

Writes ``config/hydro_bem.npz``: the half-submerged float (two hemispheres of diameter ``d``; the
cylinder part ``c`` must be 0 here) in deep water, surge (x, along the wave direction) and heave (z, up):

- ``omega`` [rad/s] (ascending), ``added_mass_surge`` A11, ``added_mass_heave`` A33 [kg],
  ``damping_surge`` B11, ``damping_heave`` B33 [N s/m], ``added_mass_inf_surge``, ``added_mass_inf_heave``
  A∞ [kg], ``excitation_surge`` X1, ``excitation_heave`` X3 [N per m of wave amplitude, complex] for a
  wave travelling along +x (heading 0), capytaine's e^{−iωt} convention: F(t) = Re[X η̂ e^{−iωt}] for
  η(t) = Re[η̂ e^{−iωt}] at the float's centre;
- the geometry and water it was made for (``diameter``, ``density``, ``gravity``), the mesh size, the
  capytaine version.

Usage (from the repository root; needs ``requirements-dev.txt``)::

    .venv/bin/python scripts/hydro_bem.py                # geometry from config/gyropto.yaml
    .venv/bin/python scripts/hydro_bem.py --panel 0.02 --omega-max 20 --n-omega 80

Then ``scripts/fit_radiation.py`` fits the radiation state spaces to this file (``config/hydro.yaml``).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))


def device_geometry():
    """(diameter, cylinder height, density, gravity) from config/gyropto.yaml, or the placeholder values."""
    try:
        from gyropto_ros.model.parameters import load_device

        dev = load_device(ROOT / "config" / "gyropto.yaml")
        return dev.float_diameter, dev.float_cylinder_height, dev.water_density, dev.gravity
    except Exception as exc:  # no device file yet: say so, use the documented placeholder
        print(f"note: device file not read ({exc}); using d = 0.5 m, c = 0, rho = 1000, g = 9.81", file=sys.stderr)
        return 0.5, 0.0, 1000.0, 9.81


def solve(diameter, density, gravity, omegas, panel):
    import capytaine as cpt

    radius = diameter / 2.0
    mesh = cpt.mesh_sphere(radius=radius, center=(0.0, 0.0, 0.0), faces_max_radius=panel)
    hull = mesh.immersed_part()
    # a lid on the waterplane removes the irregular frequencies (the first one is near 9 rad/s here)
    lid = hull.generate_lid(z=0.0, faces_max_radius=panel)
    body = cpt.FloatingBody(mesh=hull, lid_mesh=lid, name="float")
    body.add_translation_dof(direction=(1, 0, 0), name="Surge")
    body.add_translation_dof(direction=(0, 0, 1), name="Heave")
    solver = cpt.BEMSolver()
    common = dict(water_depth=np.inf, rho=density, g=gravity)
    rad = [cpt.RadiationProblem(body=body, radiating_dof=dof, omega=w, **common)
           for w in omegas for dof in ("Surge", "Heave")]
    dif = [cpt.DiffractionProblem(body=body, wave_direction=0.0, omega=w, **common) for w in omegas]
    inf = [cpt.RadiationProblem(body=body, radiating_dof=dof, omega=np.inf, **common) for dof in ("Surge", "Heave")]
    results = solver.solve_all(rad + dif + inf, keep_details=False)
    n = len(omegas)
    a = {dof: np.empty(n) for dof in ("Surge", "Heave")}
    b = {dof: np.empty(n) for dof in ("Surge", "Heave")}
    x = {dof: np.empty(n, dtype=complex) for dof in ("Surge", "Heave")}
    a_inf = {}
    index = {float(w): i for i, w in enumerate(omegas)}
    for res in results:
        if isinstance(res.problem, cpt.RadiationProblem):
            dof = res.radiating_dof
            if not isinstance(res.omega, (float, np.floating)):  # capytaine's symbolic ∞
                a_inf[dof] = float(res.added_mass[dof])
                continue
            i = index[float(res.omega)]
            a[dof][i] = res.added_mass[dof]
            b[dof][i] = res.radiation_damping[dof]
        else:
            i = index[float(res.omega)]
            for dof in ("Surge", "Heave"):
                x[dof][i] = res.forces[dof]
    # Froude-Krylov part: capytaine's diffraction result holds the diffraction force only
    fk = {dof: np.empty(n, dtype=complex) for dof in ("Surge", "Heave")}
    from capytaine.bem.airy_waves import froude_krylov_force

    for res in results:
        if isinstance(res.problem, cpt.DiffractionProblem):
            i = index[float(res.omega)]
            f = froude_krylov_force(res.problem)
            for dof in ("Surge", "Heave"):
                fk[dof][i] = f[dof]
    for dof in x:
        x[dof] = x[dof] + fk[dof]
    return hull.nb_faces, lid.nb_faces, a, b, x, a_inf


def main(argv=None):
    import capytaine as cpt

    d0, c0, rho0, g0 = device_geometry()
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--diameter", type=float, default=d0, help="float diameter d [m]")
    p.add_argument("--density", type=float, default=rho0, help="water density [kg/m^3]")
    p.add_argument("--gravity", type=float, default=g0, help="[m/s^2]")
    p.add_argument("--omega-min", type=float, default=0.1, help="[rad/s]")
    p.add_argument("--omega-max", type=float, default=20.0, help="[rad/s]")
    p.add_argument("--n-omega", type=int, default=100)
    p.add_argument("--extra", type=float, nargs="*", default=[1.5, 2.0, np.pi, 4.0, 6.0],
                   help="frequencies added to the grid [rad/s] (default: those of test/test_hydro.py's table)")
    p.add_argument("--panel", type=float, default=0.02, help="largest panel radius [m]")
    p.add_argument("--out", type=Path, default=ROOT / "config" / "hydro_bem.npz")
    args = p.parse_args(argv)
    if c0 != 0.0:
        p.error(f"float cylinder height c = {c0} m: this script meshes two hemispheres only (c = 0)")
    omegas = np.unique(np.concatenate([np.linspace(args.omega_min, args.omega_max, args.n_omega), args.extra]))
    t0 = time.perf_counter()
    n_hull, n_lid, a, b, x, a_inf = solve(args.diameter, args.density, args.gravity, omegas, args.panel)
    print(f"{n_hull} hull + {n_lid} lid panels, {len(omegas)} frequencies in {time.perf_counter() - t0:.1f} s")
    np.savez(
        args.out,
        omega=omegas,
        added_mass_surge=a["Surge"], added_mass_heave=a["Heave"],
        damping_surge=b["Surge"], damping_heave=b["Heave"],
        added_mass_inf_surge=a_inf["Surge"], added_mass_inf_heave=a_inf["Heave"],
        excitation_surge=x["Surge"], excitation_heave=x["Heave"],
        diameter=args.diameter, density=args.density, gravity=args.gravity,
        water_depth=np.inf, panel=args.panel, hull_panels=n_hull, lid_panels=n_lid,
        capytaine_version=cpt.__version__,
    )
    print(f"wrote {args.out}")
    for w in (1.5, 2.0, 3.14, 4.0, 6.0):
        i = int(np.argmin(abs(omegas - w)))
        print(f"omega {omegas[i]:6.3f}: A11 {a['Surge'][i]:6.2f} B11 {b['Surge'][i]:7.3f} A33 {a['Heave'][i]:6.2f} "
              f"B33 {b['Heave'][i]:6.2f} |X1| {abs(x['Surge'][i]):7.1f} {np.degrees(np.angle(x['Surge'][i])):6.1f} "
              f"|X3| {abs(x['Heave'][i]):7.1f} {np.degrees(np.angle(x['Heave'][i])):6.1f}")
    print(f"A11inf {a_inf['Surge']:.2f}  A33inf {a_inf['Heave']:.2f}")


if __name__ == "__main__":
    main()
