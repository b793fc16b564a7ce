"""Excitation moments: spectral reference, tables, and the η-stream impulse response (≤ 2 % RMS)."""

import math
import time

import numpy as np
import pytest

from gyropto_ros import waves
from gyropto_ros.config import ConfigError
from gyropto_ros.model.excitation import (
    ElevationExcitation,
    SpectralExcitation,
    TabulatedExcitation,
    harmonic_sum,
)
from gyropto_ros.model.hydro import load_hydrodynamics

DEVICE = {"lever_length": 1.0, "float_diameter": 0.5, "float_cylinder_height": 0.0, "water_density": 1000.0,
          "gravity": 9.81, "stiffness_yaw": 1926.0}


@pytest.fixture(scope="module")
def hydro():
    return load_hydrodynamics(DEVICE)


@pytest.fixture(scope="module")
def lab_sea():
    """The lab JONSWAP of the accuracy requirement: Hs 0.1 m, Tp 2 s, γ 3.3, 256 components (0.5–5 f_p), no ramp."""
    return waves.jonswap(0.10, 2.0, 3.3, seed=1, n_components=256)


def _rms_error(a, b):
    return float(np.sqrt(np.mean((a - b) ** 2) / np.mean(b ** 2)))


def test_spectral_moments_of_a_regular_wave_are_the_closed_form(hydro):
    sea = waves.regular(period=2.0, amplitude=0.1, phase=0.4)
    ex = SpectralExcitation(hydro, sea)
    xp, xy = hydro.excitation_transfer(np.array([math.pi]))
    for t in (np.linspace(0.0, 30.0, 3001), np.array([0.0, 0.37, 11.1])):  # uniform fast path, direct sum
        m1, m3 = ex.moments(t)
        # Re[X a e^{−iφ} e^{−iωt}] = a |X| cos(ωt + φ − arg X)
        assert m1 == pytest.approx(0.1 * abs(xp[0]) * np.cos(math.pi * t + 0.4 - np.angle(xp[0])), abs=1e-9)
        assert m3 == pytest.approx(0.1 * abs(xy[0]) * np.cos(math.pi * t + 0.4 - np.angle(xy[0])), abs=1e-9)
    m1, m3 = ex.moments(1.25)
    assert isinstance(m1, float) and isinstance(m3, float)


def test_uniform_grid_fast_path_equals_the_direct_sum(hydro, lab_sea):
    ex = SpectralExcitation(hydro, lab_sea)
    t = 3.0 + 0.001 * np.arange(20000)
    fast = harmonic_sum(t, ex.omega, ex.coefficients)
    direct = np.hstack([harmonic_sum(t[i:i + 1000], ex.omega, ex.coefficients) for i in range(0, t.size, 1000)])
    assert np.max(np.abs(fast - direct)) <= 1e-12 * np.max(np.abs(direct))


def test_spectral_moments_carry_the_sea_ramp(hydro, lab_sea):
    ramped = waves.Sea(lab_sea.omega, lab_sea.amplitude, lab_sea.phase, ramp_duration=5.0)
    t = np.linspace(-1.0, 8.0, 901)
    a = SpectralExcitation(hydro, ramped).moments(t)
    b = SpectralExcitation(hydro, lab_sea).moments(t)
    r = ramped.ramp(t)
    assert np.allclose(a[0], r * b[0], rtol=0, atol=1e-9) and np.allclose(a[1], r * b[1], rtol=0, atol=1e-9)
    assert np.all(a[0][t <= 0] == 0)


def test_spectral_moments_are_fast_on_a_batch_time_grid(hydro, lab_sea):
    """600 s at 0.5 ms (1.2e6 stage times) × 256 components: measured 0.23 s on one core; bound 3 s."""
    ex = SpectralExcitation(hydro, lab_sea)
    t = np.arange(0.0, 600.0, 0.0005)
    start = time.perf_counter()
    m1, _ = ex.moments(t)
    assert time.perf_counter() - start < 3.0
    assert np.all(np.isfinite(m1))


def test_spectral_tabulate_at_100_hz_interpolates_within_1e_5(hydro, lab_sea):
    ex = SpectralExcitation(hydro, lab_sea)
    tab = ex.tabulate(0.0, 60.0, 0.01)
    t = np.arange(0.0, 60.0, 0.0013)
    for a, b in zip(tab.moments(t), ex.moments(t), strict=True):
        assert _rms_error(a, b) <= 1e-5  # measured 7e-7 (pitch), 2e-6 (yaw)


@pytest.mark.parametrize("method, bound", [("cubic", 0.016), ("linear", 0.125)])
def test_tabulated_interpolation_error_on_a_sinusoid_is_as_documented(method, bound):
    """cubic: max error 0.016 (ωh)³, linear: (ωh)²/8, of the amplitude; here ωh = 0.2."""
    h, w = 0.02, 10.0
    t = np.arange(0.0, 20.0, h)
    tab = TabulatedExcitation(t, np.cos(w * t), np.sin(w * t), method=method)
    tt = np.linspace(1.0, 19.0, 50001)
    m1, m3 = tab.moments(tt)
    power = 3 if method == "cubic" else 2
    assert np.max(np.abs(m1 - np.cos(w * tt))) <= 1.05 * bound * (w * h) ** power
    assert np.max(np.abs(m3 - np.sin(w * tt))) <= 1.05 * bound * (w * h) ** power
    assert np.max(np.abs(m1 - np.cos(w * tt))) >= 0.9 * bound * (w * h) ** power  # the bound is tight


def test_tabulated_excitation_refuses_times_outside_the_table_and_bad_tables():
    tab = TabulatedExcitation([0.0, 1.0, 2.0], [0.0, 1.0, 0.0], [1.0, 1.0, 1.0])
    assert tab.moments(2.0)[1] == pytest.approx(1.0)
    with pytest.raises(ValueError, match="outside the table"):
        tab.moments(np.array([1.0, 2.5]))
    with pytest.raises(ValueError, match="strictly increasing"):
        TabulatedExcitation([0.0, 1.0, 1.0], [0, 0, 0], [0, 0, 0])
    with pytest.raises(ValueError, match="finite"):
        TabulatedExcitation([0.0, 1.0], [0.0, math.nan], [0, 0])


def test_elevation_excitation_matches_spectral_on_the_lab_jonswap_within_2_percent(hydro, lab_sea):
    """The accuracy requirement: η at 50 Hz, default windows (preview 2 s, history 2 s); measured 0.05 % (pitch), 0.37 %
    (yaw) at the samples and the same at 1 ms through the cubic table."""
    spectral = SpectralExcitation(hydro, lab_sea)
    elevation = ElevationExcitation(hydro, 0.02)
    assert (elevation.preview, elevation.history) == (pytest.approx(2.0), pytest.approx(2.0))
    stamps = 0.02 * np.arange(15001)  # 300 s
    table = elevation.table(stamps, lab_sea.elevation(stamps))
    assert table.t_start == pytest.approx(2.0) and table.t_end == pytest.approx(298.0)
    for a, b in zip(table.m, spectral.moments(table.t), strict=True):
        assert _rms_error(a, b) <= 0.02
        assert _rms_error(a, b) <= 0.006  # margin kept by the default windows
    t = np.arange(table.t_start, table.t_end, 0.001)
    for a, b in zip(table.moments(t), spectral.moments(t), strict=True):
        assert _rms_error(a, b) <= 0.02


def test_elevation_excitation_on_the_ramped_jonswap_preset_after_the_ramp(hydro):
    sea = waves.load_sea_state("jonswap_default")
    spectral = SpectralExcitation(hydro, sea)
    elevation = ElevationExcitation(hydro, 0.02)
    stamps = 0.02 * np.arange(10001)
    table = elevation.table(stamps, sea.elevation(stamps))
    after = table.t >= sea.ramp_duration + elevation.history
    for a, b in zip(table.m, spectral.moments(table.t), strict=True):
        assert _rms_error(a[after], b[after]) <= 0.02


def test_shorter_windows_are_worse_so_the_window_matters(hydro, lab_sea):
    stamps = 0.02 * np.arange(6001)
    eta = lab_sea.elevation(stamps)
    spectral = SpectralExcitation(hydro, lab_sea)
    errors = []
    for window in (0.5, 2.0):
        table = ElevationExcitation(hydro, 0.02, preview=window, history=window).table(stamps, eta)
        errors.append(_rms_error(table.m[1], spectral.moments(table.t)[1]))
    assert errors[0] > 0.02 > errors[1]


def test_incremental_moments_are_bit_identical_to_the_whole_record(hydro, lab_sea):
    elevation = ElevationExcitation(hydro, 0.02)
    stamps = 0.02 * np.arange(100, 2100)  # a stream that starts at sample 100
    eta = lab_sea.elevation(stamps)
    whole = elevation.table(stamps, eta)
    rng = np.random.default_rng(3)
    first, last = 100 + elevation.n_history, 100 + eta.size - elevation.n_preview
    pieces, k = [], first
    while k < last:  # the node's use: a sliding buffer, moments for a few samples at a time
        stop = min(last, k + int(rng.integers(1, 40)))
        lo, hi = elevation.samples_needed(k, stop)
        buffer_start = lo - int(rng.integers(0, 5)) if lo - 100 >= 5 else lo
        buffer = eta[buffer_start - 100:hi - 100 + int(rng.integers(0, 3))]
        pieces.append(np.vstack(elevation.moments_at(buffer, buffer_start, k, stop)))
        k = stop
    incremental = np.hstack(pieces)
    assert incremental.shape == whole.m.shape
    assert np.array_equal(incremental, whole.m)


def test_moments_at_refuses_an_incomplete_window_and_non_finite_samples(hydro):
    elevation = ElevationExcitation(hydro, 0.02)
    eta = np.zeros(elevation.n_taps + 5)
    with pytest.raises(ValueError, match="need samples"):
        elevation.moments_at(eta, 0, 0, 3)  # no history before sample 0
    eta[elevation.n_taps] = np.nan
    with pytest.raises(ValueError, match="not finite"):
        elevation.moments_at(eta, 0, elevation.n_history, elevation.n_history + 5)


def test_windows_are_rounded_up_to_whole_samples(hydro):
    elevation = ElevationExcitation(hydro, 0.02, preview=0.03, history=0.0)
    assert (elevation.n_preview, elevation.n_history) == (2, 0)
    assert elevation.preview == pytest.approx(0.04) and elevation.history == 0.0
    assert elevation.n_taps == 3


def test_a_sample_period_whose_nyquist_is_inside_the_excitation_band_is_refused(hydro):
    with pytest.raises(ConfigError, match="Nyquist"):
        ElevationExcitation(hydro, 0.2)  # π/0.2 = 15.7 rad/s < the taper end, 20 rad/s


def test_table_refuses_stamps_that_are_not_consecutive_samples(hydro):
    elevation = ElevationExcitation(hydro, 0.02)
    stamps = 0.02 * np.arange(500)
    with pytest.raises(ValueError, match="consecutive multiples"):
        elevation.table(np.delete(stamps, 250), np.zeros(499))
    with pytest.raises(ValueError, match="consecutive multiples"):
        elevation.table(stamps + 0.005, np.zeros(500))


def test_effective_filter_transfer_matches_x_in_the_wave_band(hydro):
    """The truncated, sampled IRF realises X(ω) within 0.1 % (pitch) and 1 % (yaw) of max |X| on 0.5–16
    rad/s (measured 0.05 %, 0.68 %)."""
    elevation = ElevationExcitation(hydro, 0.02)
    w = np.linspace(0.5, 16.0, 400)
    pairs = zip(elevation.effective_transfer(w), hydro.excitation_transfer(w), (0.001, 0.01), strict=True)
    for x_eff, x, bound in pairs:
        assert np.max(np.abs(x_eff - x)) <= bound * np.max(np.abs(x))
