"""JONSWAP / Pierson–Moskowitz seas: the IEC TS 62600-2 spectrum, its synthesis from a seed, and the
statistics of a synthesised record."""

import math

import numpy as np
import pytest

from gyropto_ros.config import ConfigError
from gyropto_ros.waves import jonswap, jonswap_spectrum, pierson_moskowitz, pierson_moskowitz_spectrum
from gyropto_ros.waves.spectra import spectral_moment

LAB_SEAS = [(0.05, 1.6, 3.3), (0.10, 2.0, 3.3), (0.15, 2.2, 2.0), (0.20, 2.5, 3.3), (0.10, 2.0, 1.0)]


def reference_jonswap_omega(omega, hs, tp, gamma):
    """Independent reference, written from DNV-RP-C205 (2019) §3.5.5 in angular frequency:
    S(ω) = A_γ (5/16) Hs² ωp⁴ ω⁻⁵ exp(−5/4 (ω/ωp)⁻⁴) γ^exp(−½((ω − ωp)/(σ ωp))²), A_γ = 1 − 0.287 ln γ,
    σ = 0.07 (ω ≤ ωp), 0.09 (ω > ωp) [m² s/rad]. The same form as IEC TS 62600-2 Annex C.2 (in Hz)."""
    wp = 2 * math.pi / tp
    sigma = np.where(omega <= wp, 0.07, 0.09)
    pm = 5.0 / 16.0 * hs ** 2 * wp ** 4 * omega ** -5 * np.exp(-1.25 * (omega / wp) ** -4)
    return (1 - 0.287 * math.log(gamma)) * pm * gamma ** np.exp(-0.5 * ((omega - wp) / (sigma * wp)) ** 2)


@pytest.mark.parametrize("hs, tp, gamma", LAB_SEAS)
def test_spectrum_agrees_with_an_independent_omega_domain_implementation(hs, tp, gamma):
    f = np.linspace(0.05, 5.0, 4000)
    ours = jonswap_spectrum(f, hs, tp, gamma)
    reference = 2 * math.pi * reference_jonswap_omega(2 * math.pi * f, hs, tp, gamma)  # S_f = 2π S_ω
    significant = reference > 1e-12 * reference.max()
    np.testing.assert_allclose(ours[significant], reference[significant], rtol=1e-12)


@pytest.mark.parametrize("hs, tp, gamma", LAB_SEAS + [(0.1, 2.0, 5.0)])
def test_spectrum_hm0_is_within_1_percent_of_hs(hs, tp, gamma):
    f = np.linspace(1e-3, 60.0, 600_001)
    hm0 = 4 * math.sqrt(spectral_moment(f, jonswap_spectrum(f, hs, tp, gamma), 0))
    assert hm0 == pytest.approx(hs, rel=0.01)


@pytest.mark.parametrize("hs, tp, gamma", LAB_SEAS)
def test_synthesised_components_carry_hm0_within_1_percent_of_hs(hs, tp, gamma):
    sea = jonswap(hs, tp, gamma, seed=7)
    assert sea.n_components >= 200
    assert sea.significant_height() == pytest.approx(hs, rel=0.01)


@pytest.mark.parametrize("hs, tp, gamma", LAB_SEAS)
def test_peak_period_is_exact_and_the_spectrum_peaks_at_tp_to_the_grid(hs, tp, gamma):
    sea = jonswap(hs, tp, gamma, seed=3)
    assert sea.peak_frequency == 2 * math.pi / tp
    df = 1e-4
    f = np.arange(0.1, 3.0, df)
    f_peak = f[np.argmax(jonswap_spectrum(f, hs, tp, gamma))]
    assert abs(f_peak - 1 / tp) <= df
    # the strongest component lies in the bin of the peak or its neighbour
    bin_width = sea.info["bin_width_hz"]
    f_strongest = sea.omega[np.argmax(sea.amplitude)] / (2 * math.pi)
    assert abs(f_strongest - 1 / tp) <= 1.5 * bin_width


def _one_sided_periodogram(eta, dt):
    n = eta.size
    x = np.fft.rfft(eta - eta.mean())
    power = np.abs(x) ** 2 / n ** 2
    power[1:] *= 2.0
    if n % 2 == 0:
        power[-1] /= 2.0
    return np.fft.rfftfreq(n, dt), power  # power [m²] per frequency line


def _record_moments(sea, duration=600.0, dt=0.05):
    """m0 [m²], m1 [m² Hz] of a synthesised record of ``duration`` from its one-sided periodogram."""
    t = np.arange(0.0, duration, dt)
    f, power = _one_sided_periodogram(sea.elevation(t), dt)
    return power.sum(), (f * power).sum()


@pytest.mark.parametrize("hs, tp, gamma", [(0.10, 2.0, 3.3), (0.20, 2.5, 1.0)])
def test_600_s_records_have_spectral_moments_m0_m1_within_2_percent(hs, tp, gamma):
    """A 600 s record's m0 is itself random: with γ = 3.3 its spread over seeds is 1.2 % (std, measured
    over 20 seeds), 1.6 % for γ = 1. So each record is held to 4 % (≈ 3σ) and the mean of ten seeds to
    2 % of the spectrum's moments over the synthesis band (measured: within 0.4 %); a wrong amplitude
    scaling, bin width or frequency placement fails both."""
    seas = [jonswap(hs, tp, gamma, seed=seed) for seed in range(100, 110)]
    lo, hi = seas[0].info["band_hz"]
    fb = np.linspace(lo, hi, 200_001)
    s = jonswap_spectrum(fb, hs, tp, gamma)
    m0_spectrum, m1_spectrum = spectral_moment(fb, s, 0), spectral_moment(fb, s, 1)
    moments = np.array([_record_moments(sea) for sea in seas])
    np.testing.assert_allclose(moments[:, 0], m0_spectrum, rtol=0.04)
    np.testing.assert_allclose(moments[:, 1], m1_spectrum, rtol=0.04)
    assert moments[:, 0].mean() == pytest.approx(m0_spectrum, rel=0.02)
    assert moments[:, 1].mean() == pytest.approx(m1_spectrum, rel=0.02)
    # the untruncated spectrum: the band leaves out 0.2 % of m0 and 1.1 % of m1
    ff = np.linspace(1e-3, 60.0, 600_001)
    sf = jonswap_spectrum(ff, hs, tp, gamma)
    assert moments[:, 0].mean() == pytest.approx(spectral_moment(ff, sf, 0), rel=0.02)
    assert moments[:, 1].mean() == pytest.approx(spectral_moment(ff, sf, 1), rel=0.02)


def test_same_seed_gives_the_same_record_bit_for_bit_and_different_seeds_differ():
    t = np.arange(0.0, 120.0, 0.02)
    a = jonswap(0.1, 2.0, 3.3, seed=42).elevation(t)
    b = jonswap(0.1, 2.0, 3.3, seed=42).elevation(t)
    c = jonswap(0.1, 2.0, 3.3, seed=43).elevation(t)
    assert np.array_equal(a, b)
    assert np.max(np.abs(a - c)) > 0.05  # Hs = 0.1 m: records of different seeds are unrelated
    assert abs(np.corrcoef(a, c)[0, 1]) < 0.2


def test_seed_none_draws_a_seed_and_records_it_so_the_sea_can_be_rebuilt():
    sea = jonswap(0.1, 2.0, 3.3, seed=None)
    again = jonswap(0.1, 2.0, 3.3, seed=sea.describe()["seed"])
    assert np.array_equal(sea.phase, again.phase) and np.array_equal(sea.omega, again.omega)


def test_jittered_grid_does_not_repeat_after_one_over_the_bin_width():
    t = np.arange(0.0, 200.0, 0.02)
    for jitter, expect_repeat in ((0.0, True), (0.9, False)):
        sea = jonswap(0.1, 2.0, 3.3, seed=5, jitter=jitter, band=(0.5, 4.5))
        # bin centres f_lo + (k + ½) Δf, f_lo/Δf whole: without jitter the record repeats after 2/Δf
        repeat = 2.0 / sea.info["bin_width_hz"]
        r = np.corrcoef(sea.elevation(t), sea.elevation(t + repeat))[0, 1]
        if expect_repeat:
            assert r > 0.999
        else:
            assert abs(r) < 0.3


def test_pierson_moskowitz_is_jonswap_with_gamma_one():
    f = np.linspace(0.1, 3.0, 500)
    np.testing.assert_array_equal(pierson_moskowitz_spectrum(f, 0.1, 2.0), jonswap_spectrum(f, 0.1, 2.0, 1.0))
    pm = pierson_moskowitz(0.1, 2.0, seed=9)
    js = jonswap(0.1, 2.0, 1.0, seed=9)
    assert np.array_equal(pm.amplitude, js.amplitude) and np.array_equal(pm.phase, js.phase)
    assert pm.describe()["kind"] == "pierson_moskowitz"


def test_spectrum_is_zero_at_and_below_zero_frequency():
    assert np.all(jonswap_spectrum(np.array([-1.0, 0.0]), 0.1, 2.0, 3.3) == 0.0)


@pytest.mark.parametrize("kwargs, key", [
    (dict(hs=-0.1, tp=2.0, gamma=3.3), "hs"),
    (dict(hs=0.1, tp=0.0, gamma=3.3), "tp"),
    (dict(hs=0.1, tp=2.0, gamma=0.5), "gamma"),
    (dict(hs=0.1, tp=2.0, gamma=3.3, band=(1.2, 4.0)), "band"),
    (dict(hs=0.1, tp=2.0, gamma=3.3, n_components=0), "n_components"),
    (dict(hs=0.1, tp=2.0, gamma=3.3, seed=-1), "seed"),
    (dict(hs=0.1, tp=2.0, gamma=3.3, jitter=1.5), "jitter"),
])
def test_invalid_spectral_parameters_are_refused_naming_the_parameter(kwargs, key):
    with pytest.raises(ConfigError, match=key):
        jonswap(**kwargs)


def test_against_wavespectra_shape_when_installed():
    """Optional cross-check with wavespectra (not a requirement: it pulls xarray, pandas and dask)."""
    construct = pytest.importorskip("wavespectra.construct.frequency")
    f = np.linspace(0.1, 3.0, 2000)
    theirs = np.asarray(construct.jonswap(f, fp=0.5, gamma=3.3, hs=0.1).values)
    ours = jonswap_spectrum(f, 0.1, 2.0, 3.3)
    keep = theirs > 1e-12 * theirs.max()
    ratio = ours[keep] / theirs[keep]  # theirs is rescaled to 4√m0 = hs on its grid: same shape, scale within 1 %
    np.testing.assert_allclose(ratio, ratio[0], rtol=1e-9)
    assert ratio[0] == pytest.approx(1.0, rel=0.01)
