"""Hydrodynamics of the float: the stored BEM table, the passive radiation fits, lever coordinates."""

import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from gyropto_ros.config import ConfigError, config_dir, load_yaml
from gyropto_ros.model.hydro import (
    BemData,
    RadiationStateSpace,
    is_passive,
    load_hydrodynamics,
    passivity_crossings,
)

ROOT = Path(__file__).resolve().parent.parent

# The reference table (a first placeholder capytaine run, half-submerged sphere R = 0.25 m, deep water):
# ω, A11, B11, A33, B33, |X1|, phase X1 [deg], |X3|, phase X3 [deg]
REFERENCE_TABLE = [
    (1.5, 17.3, 0.011, 29.2, 5.8, 109, -90.0, 1783, -0.3),
    (2.0, 17.7, 0.083, 28.7, 12.3, 191, -90.0, 1680, -0.8),
    (3.14, 19.3, 1.70, 25.1, 32.2, 446, -89.0, 1381, -4.3),
    (4.0, 21.0, 8.08, 21.4, 45.4, 678, -88.0, 1140, -9.4),
    (6.0, 20.4, 65.9, 14.8, 52.9, 1055, -82.0, 672, -31.0),
]
DENSE = np.geomspace(1e-3, 1e4, 20000)

DEVICE = {"lever_length": 1.0, "float_diameter": 0.5, "float_cylinder_height": 0.0, "water_density": 1000.0,
          "gravity": 9.81, "stiffness_yaw": 1926.0}


@pytest.fixture(scope="module")
def bem():
    return BemData.load(config_dir() / "hydro_bem.npz")


@pytest.fixture(scope="module")
def hydro():
    return load_hydrodynamics(DEVICE)


def _at(bem, omega):
    i = int(np.argmin(np.abs(bem.omega - omega)))
    assert abs(bem.omega[i] - omega) < 0.002, f"table frequency {omega} not on the BEM grid"
    return i


@pytest.mark.parametrize("row", REFERENCE_TABLE, ids=[f"omega={r[0]}" for r in REFERENCE_TABLE])
def test_stored_bem_table_agrees_with_the_reference_table(bem, row):
    w, a11, b11, a33, b33, x1, p1, x3, p3 = row
    i = _at(bem, w)
    assert bem.added_mass_surge[i] == pytest.approx(a11, rel=0.03)
    assert bem.added_mass_heave[i] == pytest.approx(a33, rel=0.03)
    assert bem.damping_heave[i] == pytest.approx(b33, rel=0.03)
    # B11 is tiny below 3 rad/s (0.01 N s/m against a peak of 100): relative 8 % or 0.5 % of the peak
    assert abs(bem.damping_surge[i] - b11) <= max(0.08 * b11, 0.005 * bem.damping_surge.max())
    assert abs(bem.excitation_surge[i]) == pytest.approx(x1, rel=0.03)
    assert abs(bem.excitation_heave[i]) == pytest.approx(x3, rel=0.03)
    assert math.degrees(np.angle(bem.excitation_surge[i])) == pytest.approx(p1, abs=1.5)
    assert math.degrees(np.angle(bem.excitation_heave[i])) == pytest.approx(p3, abs=1.5)


def test_stored_infinite_frequency_added_masses_agree_with_the_reference(bem):
    assert bem.added_mass_inf_heave == pytest.approx(16.5, rel=0.03)
    # surge: our mesh study gives 9.43, 9.31, 9.19, 9.12 kg at panels 0.04 … 0.015 m (→ ≈ 8.9 kg), so the
    # placeholder's 8.5 kg looks low; the stored (0.02 m) value is 8 % above it
    assert bem.added_mass_inf_surge == pytest.approx(8.5, rel=0.10)
    assert 8.8 < bem.added_mass_inf_surge < 9.5


def test_stored_bem_table_covers_the_sea_bands_and_the_device(bem):
    assert bem.omega[0] <= 0.2 and bem.omega[-1] >= 12.0 and bem.omega.size >= 60
    assert (bem.diameter, bem.density, bem.gravity) == (0.5, 1000.0, 9.81)
    # low-frequency limits: heave excitation → ρ g A_wp, radiation damping → 0
    assert abs(bem.excitation_heave[0]) == pytest.approx(1000 * 9.81 * math.pi * 0.25 ** 2, rel=0.01)
    assert bem.damping_heave[0] < 1e-3 * bem.damping_heave.max()


@pytest.mark.parametrize("axis", ["pitch", "yaw"])
def test_radiation_fit_is_passive_on_a_dense_grid_and_exactly(hydro, axis):
    ss = getattr(hydro, f"radiation_{axis}")
    k = ss.transfer(DENSE)
    assert np.min(k.real) >= -1e-12 * np.max(np.abs(k))
    assert passivity_crossings(ss).size == 0
    assert is_passive(ss)


@pytest.mark.parametrize("axis, dof", [("pitch", "heave"), ("yaw", "surge")])
def test_radiation_fit_matches_stored_bem_kernel(hydro, bem, axis, dof):
    """Order-4 weighted fits, measured: max error 2.99 % (heave), 2.91 % (surge) of max |K|, RMS 1.65 %,
    1.61 %; damping B within 4.3 %, 3.7 % of the BEM's on 1–8 rad/s wherever B > 5 % of its peak."""
    ss = getattr(hydro, f"radiation_{axis}")
    k_fit = ss.transfer(bem.omega) / hydro.lever_length ** 2
    k_bem = bem.radiation_kernel(dof)
    err = np.abs(k_fit - k_bem) / np.max(np.abs(k_bem))
    assert np.max(err) <= 0.035
    assert np.sqrt(np.mean(err ** 2)) <= 0.02
    band = (bem.omega >= 1.0) & (bem.omega <= 8.0) & (k_bem.real > 0.05 * k_bem.real.max())
    assert np.max(np.abs(k_fit.real[band] - k_bem.real[band]) / k_bem.real[band]) <= 0.06


@pytest.mark.parametrize("axis", ["pitch", "yaw"])
def test_radiation_fit_is_stable_order_2_to_4_with_zero_at_dc(hydro, axis):
    ss = getattr(hydro, f"radiation_{axis}")
    assert 2 <= ss.n_states <= 4
    assert np.max(np.linalg.eigvals(ss.A).real) < -0.1
    assert abs(ss.transfer(np.array([1e-6]))[0]) < 1e-4 * np.max(np.abs(ss.transfer(DENSE)))
    # fast poles would constrain the RK4 step: keep them below 50 rad/s
    assert np.max(np.abs(np.linalg.eigvals(ss.A))) < 50.0


def test_passivity_check_finds_the_sign_change_of_a_non_passive_kernel():
    # K(s) = s(1 + s)/(s² + s + 4) = 1 − 4/(s² + s + 4): Re K(iω) ∝ ω²(ω² − 3), negative below √3 rad/s
    bad = RadiationStateSpace(A=[[0.0, 1.0], [-4.0, -1.0]], B=[0.0, 1.0], C=[-4.0, 0.0], D=1.0)
    assert passivity_crossings(bad) == pytest.approx([math.sqrt(3.0)], rel=1e-6)
    assert not is_passive(bad)
    # K(s) = s/(s² + s + 4): Re K ∝ ω² ≥ 0
    good = RadiationStateSpace(A=[[0.0, 1.0], [-4.0, -1.0]], B=[0.0, 1.0], C=[0.0, 1.0])
    assert passivity_crossings(good).size == 0
    assert is_passive(good)


def test_state_space_transfer_matches_direct_resolvent():
    ss = RadiationStateSpace(A=[[-1.0, 2.0], [-3.0, -4.0]], B=[1.0, 0.5], C=[0.3, -0.7], D=0.2)
    for w in (0.0, 0.7, 5.0):
        direct = ss.C @ np.linalg.solve(1j * w * np.eye(2) - ss.A, ss.B) + ss.D
        assert ss.transfer(np.array([w]))[0] == pytest.approx(direct, rel=1e-12)


def test_unstable_radiation_matrix_is_refused():
    with pytest.raises(ConfigError, match="not stable"):
        RadiationStateSpace(A=[[0.5]], B=[1.0], C=[1.0])


def test_lever_coordinates_scale_coefficients_by_a_squared_and_excitation_by_a(hydro, bem):
    long = load_hydrodynamics({**DEVICE, "lever_length": 2.0})
    assert long.added_mass_pitch == pytest.approx(4.0 * bem.added_mass_inf_heave, rel=1e-12)
    assert long.added_mass_yaw == pytest.approx(4.0 * bem.added_mass_inf_surge, rel=1e-12)
    w = np.array([1.0, 3.0, 7.0])
    assert long.radiation_kernel(w)[0] == pytest.approx(4.0 * hydro.radiation_kernel(w)[0], rel=1e-12)
    assert long.excitation_transfer(w)[1] == pytest.approx(2.0 * hydro.excitation_transfer(w)[1], rel=1e-12)
    # K1 = ρ g A_wp a², K3 from the device
    assert long.stiffness_pitch == pytest.approx(1000 * 9.81 * math.pi * 0.25 ** 2 * 4.0, rel=1e-12)
    assert long.stiffness_yaw == 1926.0


def test_excitation_transfer_is_a_x3_and_minus_a_x1_on_the_bem_grid(hydro, bem):
    keep = bem.omega < hydro.excitation_taper[0]
    xp, xy = hydro.excitation_transfer(bem.omega[keep])
    assert np.max(np.abs(xp - bem.excitation_heave[keep])) <= 1e-9 * np.max(np.abs(xp))
    assert np.max(np.abs(xy + bem.excitation_surge[keep])) <= 1e-9 * np.max(np.abs(xy))
    # yaw excitation leads pitch by about 90° in the wave band: the float orbits
    band = (bem.omega[keep] > 1.0) & (bem.omega[keep] < 4.0)
    lead = np.degrees(np.angle(xy[band] / xp[band]))
    assert np.all(np.abs(lead - 90.0) < 12.0)  # 90.1° at 1 rad/s … 100.5° at 3.9 rad/s


def test_excitation_transfer_tapers_to_zero_at_the_end_of_the_table(hydro):
    w0, w1 = hydro.excitation_taper
    xp, xy = hydro.excitation_transfer(np.array([w1, w1 + 1.0, 100.0, 0.0, -1.0]))
    assert np.all(xp == 0) and np.all(xy == 0)
    mid = 0.5 * (w0 + w1)
    assert hydro.excitation_window(np.array([mid]))[0] == pytest.approx(0.5, abs=1e-12)


def test_excitation_interpolation_between_bem_points_is_smooth(hydro, bem):
    """Leave-one-out: the spline through every other point predicts the others within 0.5 % of max |X|."""
    from scipy.interpolate import CubicSpline

    w = bem.omega[bem.omega < 12.0]
    for x in (bem.excitation_heave[: w.size], bem.excitation_surge[: w.size]):
        even = CubicSpline(w[::2], x[::2].real)(w[1::2]) + 1j * CubicSpline(w[::2], x[::2].imag)(w[1::2])
        assert np.max(np.abs(even - x[1::2])) <= 0.005 * np.max(np.abs(x))


def test_load_refuses_a_device_the_bem_table_was_not_made_for():
    with pytest.raises(ConfigError, match="float_diameter = 0.6.*hydro_bem.npz.*re-run scripts/hydro_bem.py"):
        load_hydrodynamics({**DEVICE, "float_diameter": 0.6})
    with pytest.raises(ConfigError, match="float_cylinder_height"):
        load_hydrodynamics({**DEVICE, "float_cylinder_height": 0.1})


def test_load_refuses_negative_damping_naming_file_and_key(tmp_path):
    data = load_yaml(config_dir() / "hydro.yaml")
    data["damping"]["surge"] = -1.0
    data["bem_file"] = str(config_dir() / "hydro_bem.npz")
    import yaml

    bad = tmp_path / "hydro.yaml"
    bad.write_text(yaml.safe_dump(data), encoding="utf-8")
    with pytest.raises(ConfigError, match=r"surge = -1.0 in .*hydro.yaml: must be >= 0"):
        load_hydrodynamics(DEVICE, bad)


def test_load_with_the_device_file_reads_k1_and_k3_from_it():
    from gyropto_ros.model.parameters import load_device

    device = load_device()
    hydro = load_hydrodynamics(device)
    assert hydro.stiffness_pitch == pytest.approx(device.stiffness_pitch, rel=1e-12)
    assert hydro.stiffness_yaw == device.stiffness_yaw
    assert hydro.lever_length == device.lever_length


def test_hydrodynamics_and_excitation_run_without_capytaine():
    code = ("import sys; sys.modules['capytaine'] = None\n"
            "from gyropto_ros.model import hydro, excitation\n"
            "h = hydro.load_hydrodynamics()\n"
            "excitation.ElevationExcitation(h, 0.02)\n"
            "print('ok')\n")
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=60,
                         env={"PYTHONPATH": str(ROOT), "PATH": "/usr/bin:/bin"})
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "ok"


def test_fit_script_reproduces_the_stored_fits(bem):
    """scripts/fit_radiation.py, rerun on the stored BEM table, gives the stored kernels (same function to
    1e-6 of max |K|): the yaml and the script that made it agree."""
    import importlib.util

    spec = importlib.util.spec_from_file_location("fit_radiation", ROOT / "scripts" / "fit_radiation.py")
    fit_radiation = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(fit_radiation)
    stored = load_yaml(config_dir() / "hydro.yaml")["radiation"]
    for dof in ("heave", "surge"):
        k = bem.radiation_kernel(dof)
        q, p = fit_radiation.fit(bem.omega, k, stored[dof]["order"], stored[dof]["weight_floor"])
        new = fit_radiation.realise(q, p)
        old = RadiationStateSpace.from_mapping(stored, dof)
        w = np.geomspace(0.05, 100.0, 500)
        assert np.max(np.abs(new.transfer(w) - old.transfer(w))) <= 1e-6 * np.max(np.abs(k))


@pytest.mark.slow
def test_bem_script_on_a_coarse_mesh_agrees_with_the_stored_table(bem):
    """Runs scripts/hydro_bem.py's solver (capytaine, a dev-only tool: skipped without it) on a coarse
    mesh at three frequencies; the stored 0.02 m table agrees within the coarse mesh's discretisation
    error (measured: ≤ 1.8 % of each column's peak; A∞ 2.7 % surge, 0.8 % heave)."""
    pytest.importorskip("capytaine")
    import importlib.util

    spec = importlib.util.spec_from_file_location("hydro_bem", ROOT / "scripts" / "hydro_bem.py")
    hydro_bem = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(hydro_bem)
    omegas = np.array([1.5, math.pi, 6.0])
    _, _, a, b, x, a_inf = hydro_bem.solve(0.5, 1000.0, 9.81, omegas, 0.04)
    idx = [_at(bem, w) for w in omegas]
    for dof, name in (("Surge", "surge"), ("Heave", "heave")):
        for new, stored in ((a[dof], getattr(bem, f"added_mass_{name}")),
                            (b[dof], getattr(bem, f"damping_{name}")),
                            (x[dof], getattr(bem, f"excitation_{name}"))):
            assert np.max(np.abs(new - stored[idx])) <= 0.04 * np.max(np.abs(stored))
        assert a_inf[dof] == pytest.approx(getattr(bem, f"added_mass_inf_{name}"), rel=0.04)
