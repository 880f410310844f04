"""Lyapunov against quadrature of the PSD (the paper's route), and against an independent
frequency-domain formulation of Newton's equations written out in this file."""

import numpy as np
import pytest

import railstoch as rs
from conftest import parameter_sets, with_hertz

SPEEDS = [5.0, 15.0, 30.0, 60.0]
#: The issue's tolerance. Both routes are exact up to rounding and the adaptive quadrature
#: (asked for 1e-10); measured agreement is ~1e-10, so 1e-6 is a loose, honest bound.
RTOL = 1e-6


def independent_shaft_torque_response(sc, omega):
    """M̃/u at i·ω from the equations of motion of each body, solved as a complex linear
    system per frequency, in the paper's coordinates (z, z_k, z_p, T̃ and Φ, Φ_k)."""
    v, t, d, a = sc.vehicle, sc.track, sc.drive, sc.adhesion
    r = v.wheel_radius
    out = []
    for w in omega:
        s = 1j * w
        susp = s * v.suspension_damping + v.suspension_stiffness
        support = s * t.damping + t.stiffness
        # unknowns Z, Zk, Zp, T for U = 1
        rows = [
            [s**2 * v.sprung_mass + susp, -susp, 0, 0],            # m z̈ = s_v(z_k−z) + k_v(ż_k−ż)
            [-susp, s**2 * v.wheelset_mass + susp, 0, -1],          # m_k z̈_k = −s_v(z_k−z) − … + T̃
            [0, 0, s**2 * t.mass + support, 1],                     # m_p z̈_p = −T̃ − s_p z_p − k_p ż_p
        ]
        rhs = [0, 0, 0]
        if t.contact_stiffness is None:
            rows.append([0, 1, -1, 0])                              # z_p = z_k − u
            rhs.append(1)
        else:
            kh = t.contact_stiffness
            rows.append([0, kh, -kh, 1])                            # T̃ = k_H (z_p + u − z_k)
            rhs.append(kh)
        tt = np.linalg.solve(np.array(rows, complex), np.array(rhs, complex))[3]
        shaft = s * d.shaft_damping + d.shaft_stiffness
        creep = a.static_wheel_load * a.creep_slope * r**2
        # Θ Φ̈ = γ Φ̇ + s_c(Φ_k − Φ) + k_c(Φ̇_k − Φ̇);  Θ_k Φ̈_k = −s_c(Φ_k − Φ) − … − T0 β r² Φ̇_k − μ0 r T̃
        drive = np.array([[s**2 * d.motor_inertia - s * d.motor_torque_slope + shaft, -shaft],
                          [-shaft, s**2 * d.wheelset_inertia + s * creep + shaft]], complex)
        phi, phik = np.linalg.solve(drive, np.array([0, -a.adhesion_coefficient * r * tt]))
        out.append(d.shaft_stiffness * (phi - phik))                 # M̃ = s_c(Φ − Φ_k)
    return np.array(out)


CASES = [(name, contact) for name in parameter_sets() for contact in (None, 1.4e9)]


@pytest.mark.parametrize("name, contact", CASES)
def test_lyapunov_equals_quadrature_of_the_shaft_torque_psd(name, contact):
    sc = parameter_sets()[name]
    sc = sc if contact is None else with_hertz(sc, contact)
    for v in SPEEDS:
        sys = rs.track_vehicle_system(sc, v)
        lyap = rs.covariance(sys, ["M"]).variance("M")
        breaks = rs.quadrature_breakpoints(sys.poles())
        # (a) PSD from the frequency response of the interconnected state-space system
        state_space = rs.output_variance_by_quadrature(sys, "M")
        # (b) the paper's route: track formula × second-order frequency functions, no state space
        paper = rs.variance_by_quadrature(
            lambda w: rs.paper_psd(sc, v, "M", w, sides="one", per="rad"), breaks)
        # (c) Newton's equations solved per frequency in this file, track formula from the spectrum
        independent = rs.variance_by_quadrature(
            lambda w: np.abs(independent_shaft_torque_response(sc, w)) ** 2
            * sc.irregularity.psd(w, domain="temporal", sides="one", per="rad", speed=v), breaks)
        for other in (state_space, paper, independent):
            assert np.sqrt(other) == pytest.approx(np.sqrt(lyap), rel=RTOL), (name, contact, v)


@pytest.mark.parametrize("output", ["T", "F_k", "omega_k", "z_p"])
def test_lyapunov_equals_quadrature_for_other_outputs_with_hertz_contact(default, output):
    sc = with_hertz(default)
    for v in (1.0, 20.0):  # 1 m/s: the hardest conditioning (track pole at 0.02 rad/s)
        sys = rs.track_vehicle_system(sc, v)
        assert rs.covariance(sys).variance(output) == pytest.approx(
            rs.output_variance_by_quadrature(sys, output), rel=RTOL)


def test_two_sided_psd_integrates_with_the_papers_factor_two(default):
    # eq. 29: σ² = 2 ∫0^∞ g dω holds for the two-sided g.
    sys = rs.track_vehicle_system(default, 20.0)
    breaks = rs.quadrature_breakpoints(sys.poles())
    two_sided = rs.variance_by_quadrature(lambda w: rs.output_psd(sys, "M", w, sides="two", per="rad"), breaks)
    assert 2 * two_sided == pytest.approx(rs.covariance(sys).variance("M"), rel=RTOL)


def test_psd_per_hz_is_two_pi_times_per_rad(default):
    sys = rs.track_vehicle_system(default, 20.0)
    f = np.array([0.5, 5.0, 50.0])
    per_hz = rs.output_psd(sys, "M", f, sides="one", per="cycle")
    per_rad = rs.output_psd(sys, "M", 2 * np.pi * f, sides="one", per="rad")
    np.testing.assert_allclose(per_hz, 2 * np.pi * per_rad, rtol=1e-14)
