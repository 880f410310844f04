"""Synthetic track profiles along distance: variance and Welch PSD against the spectrum.

Welch convention: ``scipy.signal.welch(u, fs=1/Δx)`` returns the one-sided PSD per
cycle/m, G(n) [m²/(cycle/m)] at n [cycle/m]; the one-sided PSD per rad/m is
S(Ω = 2πn) = G(n)/(2π). For K averaged Hann segments with 50 % overlap the relative
variance of a bin of a locally white Gaussian process is (1 + 2ρ₁²(K-1)/K)/K, with
ρ₁ = Σ w[j] w[j+L/2] / Σ w[j]² the overlap correlation of the window (Welch 1967).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.integrate
import scipy.signal

import railstoch as rs

#: Bonferroni-corrected normal quantile for the per-bin Welch checks over ~40 bins:
#: P(any |Z| > 4.8) ≈ 40 · 1.6e-6 = 6e-5 (seeds are fixed: pass or fail for good).
Z_BINS = 4.8
#: Normal quantile for single statistics: P(|Z| > 4.5) = 6.8e-6.
Z = 4.5

N = 2**20
DX = 0.25  # [m]: Nyquist 12.6 rad/m, shortest wavelength 0.5 m
NPERSEG = 4096  # 1024 m segments: the German Ω_r = 0.0206 rad/m (305 m) is resolved


def welch_per_rad(u, dx):
    n, g = scipy.signal.welch(u, fs=1 / dx, window="hann", nperseg=NPERSEG, noverlap=NPERSEG // 2,
                              detrend=False, scaling="density")
    return 2 * math.pi * n, g / (2 * math.pi)


def welch_relative_sd(n_samples):
    k = (n_samples - NPERSEG) // (NPERSEG // 2) + 1
    w = scipy.signal.get_window("hann", NPERSEG)
    rho = np.sum(w[: NPERSEG // 2] * w[NPERSEG // 2:]) / np.sum(w**2)
    return math.sqrt((1 + 2 * rho**2 * (k - 1) / k) / k)


def bins_to_check(omega, top):
    # from bin 16 (leakage bias of the Hann window on an Ω⁻⁴ slope ≈ 3/j² < 1.3 %) up to
    # `top`, 40 log-spaced bins
    j = np.unique(np.geomspace(16, np.searchsorted(omega, top) - 1, 40).astype(int))
    return j


@pytest.fixture(scope="module")
def german():
    return rs.get_spectrum("german-high")


def test_harmonic_profile_mean_square_is_the_harmonic_sum_and_the_band_integral(german):
    p = rs.harmonic_profile(german, N * DX, DX, rng=1)
    # exact: Σ a_k²/2 over one period (orthogonality of the harmonics), to rounding
    assert np.mean(p.height**2) == pytest.approx(p.target_variance, rel=1e-12)
    assert abs(np.mean(p.height)) < 1e-12 * p.height.std()
    # the harmonic sum is the midpoint rule of ∫_band S dΩ; with ΔΩ = 2.4e-5 rad/m ≪
    # Ω_r = 0.0206 rad/m its relative error is ~(ΔΩ/Ω_r)²/24 ≈ 6e-8: tolerance 1e-6
    lo, hi = p.band
    integral, _ = scipy.integrate.quad(german, lo, hi, points=[0.0206, 0.8246], limit=500, epsrel=1e-12)
    assert p.target_variance == pytest.approx(integral, rel=1e-6)
    # the band: wavelengths from just above 2Δx to the profile length (×2 for the half strip)
    shortest, longest = p.wavelength_band
    assert 2 * DX < shortest < 2 * DX * 1.001
    assert longest == pytest.approx(2 * N * DX, rel=1e-12)


def test_harmonic_profile_band_limits_are_honoured(german):
    p = rs.harmonic_profile(german, 20_000.0, 0.25, shortest_wavelength=2.0, longest_wavelength=100.0, rng=2)
    shortest, longest = p.wavelength_band
    # strip edges half a harmonic spacing (ΔΩ = 2π/20 km) outside the requested limits
    assert 1.99 < shortest <= 2.0 and 100.0 <= longest < 101.0
    spectrum = np.abs(np.fft.rfft(p.height)) ** 2
    omega = 2 * math.pi * np.fft.rfftfreq(p.height.size, 0.25)
    outside = (omega < 2 * math.pi / 100.0 * 0.999) | (omega > 2 * math.pi / 2.0 * 1.001)
    # no energy outside the band beyond rounding (1e-20 of the in-band energy)
    assert spectrum[outside].sum() < 1e-20 * spectrum.sum()


def test_harmonic_profile_welch_psd_matches_the_spectrum(german):
    p = rs.harmonic_profile(german, N * DX, DX, rng=3)
    omega, s_hat = welch_per_rad(p.height, DX)
    j = bins_to_check(omega, 0.9 * p.band[1])
    rel = s_hat[j] / german(omega[j]) - 1
    sd = welch_relative_sd(N)
    assert sd < 0.05  # the check is a real constraint (K ≈ 511 segments)
    assert np.max(np.abs(rel)) <= Z_BINS * sd, np.max(np.abs(rel)) / sd


def test_filtered_profile_sample_variance_matches_the_spectrum_variance(german):
    p = rs.filtered_profile(german, N * DX, DX, rng=4)
    # sd of the sample variance of the correlated record, from the filter's own
    # autocovariance γ(k) (exact discretisation at 1 m/s, step Δx):
    model = rs.discretize(german.shaping_filter(1.0), DX, outputs=["u"])
    sd = model.sample_variance_std("u", N)
    assert sd / p.target_variance < 0.03  # ~1.2 %: the check constrains
    assert abs(np.mean(p.height**2) - p.target_variance) <= Z * sd
    # the closed-form variance of the German spectrum, π A_v Ω_c / (2 Ω_r (Ω_r + Ω_c))
    a_v, wc, wr = 1.080e-6, 0.8246, 0.0206
    assert p.target_variance == pytest.approx(math.pi * a_v * wc / (2 * wr * (wr + wc)), rel=1e-9)


def test_filtered_profile_welch_psd_matches_the_aliased_spectrum(german):
    p = rs.filtered_profile(german, N * DX, DX, rng=5)
    omega, s_hat = welch_per_rad(p.height, DX)
    # point samples: the discrete spectrum is S folded at the Nyquist wavenumber
    # Ω_N = π/Δx, Σ_m S(|Ω + 2mΩ_N|); m up to ±2000 leaves < 1e-9 (tail ~ Σ m⁻⁴)
    w_n = math.pi / DX
    m = np.arange(-2000, 2001)
    expected = lambda w: german(np.abs(w[:, None] + 2 * m[None, :] * w_n)).sum(axis=1)  # noqa: E731
    j = bins_to_check(omega, 0.95 * w_n)
    rel = s_hat[j] / expected(omega[j]) - 1
    assert np.max(np.abs(rel)) <= Z_BINS * welch_relative_sd(N), np.max(np.abs(rel))
    # aliasing is real here: near Nyquist the folded part is > 15 % of S
    assert expected(np.array([0.9 * w_n]))[0] > 1.15 * german(0.9 * w_n)


def test_custom_spectrum_profile():
    # first-order (Ω⁻²) custom spectrum S = s0/(Ω² + a²): variance π s0/(2a)
    s0, a = 1e-7, 0.1
    spec = rs.RationalSpectrum([s0], [a * a, 1.0], name="custom")
    p = rs.filtered_profile(spec, 200_000.0, 0.5, rng=6)
    model = rs.discretize(spec.shaping_filter(1.0), 0.5, outputs=["u"])
    sd = model.sample_variance_std("u", p.height.size)
    assert abs(np.mean(p.height**2) - math.pi * s0 / (2 * a)) <= Z * sd


def test_profiles_are_reproducible_by_seed(german):
    for make in (rs.harmonic_profile, rs.filtered_profile):
        a = make(german, 1000.0, 0.5, rng=10)
        b = make(german, 1000.0, 0.5, rng=np.random.default_rng(10))
        c = make(german, 1000.0, 0.5, rng=11)
        assert np.array_equal(a.height, b.height)
        assert not np.allclose(a.height, c.height)
        assert np.array_equal(a.distance, np.arange(2000) * 0.5)


def test_bad_profile_arguments(german):
    with pytest.raises(rs.ParameterError, match=r"`spacing` must be > 0 \[m\]"):
        rs.harmonic_profile(german, 100.0, -1.0)
    with pytest.raises(rs.ParameterError, match="at least 4"):
        rs.filtered_profile(german, 1.0, 0.5)
    with pytest.raises(rs.ParameterError, match="no harmonic"):
        rs.harmonic_profile(german, 100.0, 0.5, shortest_wavelength=300.0)
    with pytest.raises(rs.SpectrumError, match="RationalSpectrum"):
        rs.harmonic_profile("german-high", 100.0, 0.5)
