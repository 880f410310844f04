"""Track spectra: published values, closed-form variances, conventions and shaping filters."""

import math

import numpy as np
import pytest
import scipy.integrate

import railstoch as rs

# Constants of the German spectrum as published (DOMAIN notes), written out here on purpose.
A_HIGH, A_LOW, OMEGA_C, OMEGA_R = 1.080e-6, 4.032e-7, 0.8246, 0.0206


def german_closed_form_variance(a_v):
    # ∫0^∞ A Ωc² / ((Ω²+Ωr²)(Ω²+Ωc²)) dΩ = A Ωc² · π / (2 Ωr Ωc (Ωr+Ωc)), partial fractions.
    return math.pi * a_v * OMEGA_C / (2 * OMEGA_R * (OMEGA_R + OMEGA_C))


@pytest.mark.parametrize("level, a_v", [("low", A_LOW), ("high", A_HIGH)])
def test_german_variance_closed_form(level, a_v):
    # Lyapunov on the shaping filter against the closed form: both exact, so only
    # rounding remains (the filter poles differ by a factor 40): 1e-12.
    assert rs.get_spectrum(f"german-{level}").variance() == pytest.approx(german_closed_form_variance(a_v), rel=1e-12)


def test_german_high_matches_published_table():
    # ORE B176 "high level" vertical as tabulated per (1/m): 2π S(2π/λ). The table has 5
    # significant digits, hence 1e-4.
    s = rs.get_spectrum("german-high")
    for lam, published in [(314.16, 8.2268e-3), (50.0, 4.0897e-4), (10.0, 1.0863e-5), (5.0, 1.2931e-6)]:
        value = s.psd(1 / lam, domain="spatial", sides="one", per="cycle")
        assert value == pytest.approx(published, rel=1e-4)


@pytest.mark.parametrize("track_class", [1, 4, 6])
def test_fra_variance_with_cutoff_closed_form(track_class):
    a_v = {1: 1.2107, 4: 0.5376, 6: 0.0339}[track_class] * 1e-4
    lam0 = 300.0
    w0, wc = 2 * math.pi / lam0, 0.8245
    expected = math.pi * 0.25 * a_v * wc / (2 * w0 * (w0 + wc))  # same partial fractions as German
    s = rs.get_spectrum(f"fra-{track_class}", longest_wavelength=lam0)
    assert s.variance() == pytest.approx(expected, rel=1e-12)  # exact routes, rounding only


@pytest.mark.parametrize("domain, per, speed", [
    ("spatial", "rad", None), ("spatial", "cycle", None), ("temporal", "rad", 7.0), ("temporal", "cycle", 33.0),
])
@pytest.mark.parametrize("sides", ["one", "two"])
def test_every_convention_integrates_to_the_same_variance(domain, per, speed, sides):
    s = rs.get_spectrum("german-low")
    f = lambda x: float(s.psd(x, domain=domain, sides=sides, per=per, speed=speed))  # noqa: E731
    scale = (speed or 1.0) * (OMEGA_R if per == "rad" else OMEGA_R / (2 * math.pi))
    pieces = [0, scale, 100 * scale, np.inf]
    total = sum(scipy.integrate.quad(f, a, b, epsabs=0, epsrel=1e-12, limit=200)[0] for a, b in zip(pieces, pieces[1:]))
    if sides == "two":
        total *= 2  # the two-sided PSD is even: ∫_{-∞}^{∞} = 2 ∫_0^∞
    # quad at 1e-12 per piece; the closed form is exact: 1e-9 leaves room for three pieces.
    assert total == pytest.approx(german_closed_form_variance(A_LOW), rel=1e-9)


def test_temporal_mapping_divides_by_speed_once():
    s = rs.get_spectrum("german-high")
    v, omega = 25.0, 3.0
    assert s.psd(omega, domain="temporal", sides="one", per="rad", speed=v) == pytest.approx(s(omega / v) / v, rel=1e-15)


@pytest.mark.parametrize("speed", [1.0, 10.0, 55.0])
@pytest.mark.parametrize("name", ["german-high", "fra-2"])
def test_shaping_filter_reproduces_the_temporal_spectrum(name, speed):
    s = rs.get_spectrum(name, longest_wavelength=200.0 if name.startswith("fra") else None)
    filt = s.shaping_filter(speed)
    omega = np.logspace(-3, 3, 61) * speed
    h = filt(1j * omega)[0, 0]  # output u
    # |H|² = π S_ω for unit-intensity noise; rational arithmetic only: 1e-10.
    np.testing.assert_allclose(np.abs(h) ** 2, math.pi * s.psd(omega, domain="temporal", sides="one", per="rad", speed=speed), rtol=1e-10)
    assert np.all(filt.poles().real < 0)
    assert filt.D[filt.output_labels.index("ddu"), 0] != 0  # Ω⁻⁴: the rail acceleration has white noise
    assert filt.D[filt.output_labels.index("du"), 0] == 0


def test_rail_velocity_variance_closed_form():
    # σ_du² = ∫ ω² S_ω dω = A Ωc² v³ π / (2 v (vΩr + vΩc)) = π A Ωc² v² / (2 (Ωr + Ωc)).
    v = 30.0
    filt = rs.get_spectrum("german-high").shaping_filter(v)
    expected = math.pi * A_HIGH * OMEGA_C**2 * v**2 / (2 * (OMEGA_R + OMEGA_C))
    cov = rs.covariance(filt)
    assert cov.variance("du") == pytest.approx(expected, rel=1e-12)  # exact routes
    assert cov.variance("ddu") == math.inf


def test_custom_spectrum_with_minus_two_decay_has_no_rail_acceleration():
    s = rs.RationalSpectrum(numerator=[1e-6], denominator=[1e-2, 1.0])
    filt = s.shaping_filter(10.0)
    assert filt.output_labels == ["u", "du"]
    assert rs.covariance(filt).variance("du") == math.inf
    # ∫ A/(Ω²+a²) dΩ = π A / (2a)
    assert s.variance() == pytest.approx(math.pi * 1e-6 / (2 * 0.1), rel=1e-12)


def test_custom_spectrum_with_a_zero_at_the_origin():
    # S = A Ω² / (Ω²+a²)³ (falls as Ω⁻⁴, vanishes at 0): ∫ = A π / (16 a³).
    a, amp = 0.5, 1e-6
    s = rs.RationalSpectrum(numerator=[0.0, amp], denominator=[a**6, 3 * a**4, 3 * a**2, 1.0])
    assert s.variance() == pytest.approx(amp * math.pi / (16 * a**3), rel=1e-10)


@pytest.mark.parametrize("kwargs, match", [
    (dict(name="german"), "valid names: german-low, german-high, fra-1"),
    (dict(name="fra-3"), "longest_wavelength"),
    (dict(name="german-low", longest_wavelength=100.0), "takes no `longest_wavelength`"),
    (dict(name="fra-3", longest_wavelength=-5.0), r"longest_wavelength.*> 0 \[m\]"),
])
def test_registry_errors_name_the_problem(kwargs, match):
    name = kwargs.pop("name")
    with pytest.raises(rs.RailstochError, match=match):
        rs.get_spectrum(name, **kwargs)


@pytest.mark.parametrize("num, den, match", [
    ([1.0], [0.0, 1.0], "pole on the real axis"),          # A/Ω²: non-stationary
    ([1.0, 1.0], [1.0, 1.0], "degree"),                      # does not decay
    ([-1.0], [1.0, 1.0], "positive"),
    ([1.0], [-1.0, 1.0], "pole on the real axis"),           # pole at Ω = 1
    ([], [1.0, 1.0], "non-empty"),
])
def test_bad_custom_spectra_are_refused(num, den, match):
    with pytest.raises(rs.SpectrumError, match=match):
        rs.RationalSpectrum(numerator=num, denominator=den)


def test_psd_needs_an_explicit_convention():
    s = rs.get_spectrum("german-high")
    with pytest.raises(TypeError):
        s.psd(1.0)  # no default convention to forget
    with pytest.raises(rs.SpectrumError, match=r"speed"):
        s.psd(1.0, domain="temporal", sides="one", per="rad")
    with pytest.raises(rs.SpectrumError, match="sides"):
        s.psd(1.0, domain="spatial", sides="both", per="rad")
