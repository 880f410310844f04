"""The bogie: N wheelsets a wheelset spacing apart on one track, coupled through the frame.

The exact-delay Lyapunov route is checked against a frequency-domain route written out in
this file from Newton's law for each body (not from railstoch's matrices), integrated by
Filon quadrature (the oscillating phase e^{-iωΔ} integrated exactly against a Legendre
interpolant of the smooth factor), and against physical limits.
"""

import dataclasses

import numpy as np
import pytest
import scipy.special

import railstoch as rs
from conftest import with_hertz
from railstoch.bogie import Bogie, bogie_delays, bogie_system

BO = dict(wheelset_spacing=2.6, frame_mass=3000.0, frame_pitch_inertia=2500.0, secondary_stiffness=1.2e6,
          secondary_damping=3.0e4)


def bogie(n, **changes):
    return Bogie(n, **{**BO, **changes})


# -- the independent frequency-domain route ------------------------------------------------------
def independent_responses(sc, bo, omega):
    """T̃_i/u_j and M̃_i/u_j at iω for every pair of wheelsets: shape (n_ω, N, N) each
    (the equations of :func:`newton_equations`, solved by :func:`relative_solution`)."""
    _, index, per_newton, solution = relative_solution(sc, bo, omega)
    force = solution[:, index["T"], :]  # (ω, wheelset i, excited j)
    return force, per_newton[:, None, None] * force


def relative_solution(sc, bo, omega):
    """``(ride, index, M̃/T̃, X̃)``: the unknowns of :func:`newton_equations` as X = X̃ + ride·U.

    ``ride`` (unknowns, N) is the quasi-static ride on the profile, written out here: each
    wheelset on its own profile, the frame and the body on the mean of the profiles, the pitch on
    their least-squares slope over the lever arms (Σ l_i = 0). Solving lhs X̃ = rhs − lhs·ride
    cancels the contact stiffness exactly (k_H·1 − k_H·1) instead of leaving the small wheel
    force to an LU solve among displacements 1e5 times larger (at 1 m/s, ~1e-9 of σ²).
    """
    lhs, rhs, index, per_newton = newton_equations(sc, bo, omega)
    n = bo.wheelsets
    arms = np.array(bo.lever_arms())
    ride = np.zeros((lhs.shape[1], n))
    ride[index["z_b"]] = ride[index["z_f"]] = 1.0 / n
    if n >= 2:
        ride[index["phi"]] = arms / (arms @ arms)
    for i in range(n):
        ride[index["z_k"][i], i] = 1.0  # (z_p, the track's deflection from its rest, rides on nothing)
    return ride, index, per_newton, np.linalg.solve(lhs, rhs - lhs @ ride)


def newton_equations(sc, bo, omega):
    """The equations lhs X = rhs U of the bogie at iω, one column of rhs per excited wheelset j
    (U_j = 1), the indices of the unknowns ({"z_b", "z_f", "phi": int, "z_k", "z_p", "T": lists})
    and the drive's M̃/T̃ (n_ω,).

    Unknowns per frequency: Z_b, Z_f, Φ, and per wheelset Z_k, Z_p, T̃; one column per excited
    wheelset j (U_j = 1). Equations, Newton per body (displacements up, pitch nose-up):
      m s² Z_b = F_s,  m_f s² Z_f = −F_s + Σ F_i,  J_f s² Φ = Σ l_i F_i,
      m_k s² Z_k,i = −F_i + T̃_i,  m_p s² Z_p,i = −T̃_i − (s_p + k_p s) Z_p,i,
      rigid: Z_p,i = Z_k,i − U_i;  Hertz: T̃_i = k_H (Z_p,i + U_i − Z_k,i),
    with F_s = (s_s + k_s s)(Z_f − Z_b), F_i = (s_v + k_v s)(Z_k,i − Z_f − l_i Φ).
    The drive per wheelset, in absolute angles (Φ_m motor side, Φ_k wheelset):
      Θ s² Φ_m = γ s Φ_m − (s_c + k_c s)(Φ_m − Φ_k),
      Θ_k s² Φ_k = (s_c + k_c s)(Φ_m − Φ_k) − T0 β r² s Φ_k − μ0 r T̃,   M̃ = s_c (Φ_m − Φ_k).
    """
    v, t, d, a = sc.vehicle, sc.track, sc.drive, sc.adhesion
    n = bo.wheelsets
    arms = bo.lever_arms()
    pitch = n >= 2
    nz = 2 + pitch
    size = nz + 3 * n
    zb, zf, ph = 0, 1, 2
    zk = [nz + 3 * i for i in range(n)]
    zp = [nz + 3 * i + 1 for i in range(n)]
    tt = [nz + 3 * i + 2 for i in range(n)]
    s = 1j * np.asarray(omega, float)
    lhs = np.zeros((s.size, size, size), complex)
    rhs = np.zeros((s.size, size, n), complex)
    sec = bo.secondary_stiffness + bo.secondary_damping * s
    prim = v.suspension_stiffness + v.suspension_damping * s
    # body: m s² Z_b − F_s = 0
    lhs[:, zb, zb] = v.sprung_mass * s**2 + sec
    lhs[:, zb, zf] = -sec
    # frame bounce: m_f s² Z_f + F_s − Σ F_i = 0
    lhs[:, zf, zf] = bo.frame_mass * s**2 + sec
    lhs[:, zf, zb] = -sec
    for i in range(n):
        lhs[:, zf, zk[i]] += -prim
        lhs[:, zf, zf] += prim
        if pitch:
            lhs[:, zf, ph] += prim * arms[i]
    if pitch:  # J_f s² Φ − Σ l_i F_i = 0
        lhs[:, ph, ph] = bo.frame_pitch_inertia * s**2
        for i in range(n):
            lhs[:, ph, zk[i]] += -arms[i] * prim
            lhs[:, ph, zf] += arms[i] * prim
            lhs[:, ph, ph] += arms[i] ** 2 * prim
    for i in range(n):
        # wheelset: m_k s² Z_k + F_i − T̃ = 0
        lhs[:, zk[i], zk[i]] = v.wheelset_mass * s**2 + prim
        lhs[:, zk[i], zf] = -prim
        if pitch:
            lhs[:, zk[i], ph] = -prim * arms[i]
        lhs[:, zk[i], tt[i]] = -1
        # track mass: (m_p s² + s_p + k_p s) Z_p + T̃ = 0
        lhs[:, zp[i], zp[i]] = t.mass * s**2 + t.stiffness + t.damping * s
        lhs[:, zp[i], tt[i]] = 1
        # contact
        if t.contact_stiffness is None:
            lhs[:, tt[i], zk[i]], lhs[:, tt[i], zp[i]] = 1, -1        # Z_k − Z_p = U
            rhs[:, tt[i], i] = 1
        else:
            kh = t.contact_stiffness
            lhs[:, tt[i], tt[i]] = 1                                   # T̃ − k_H(Z_p − Z_k) = k_H U
            lhs[:, tt[i], zp[i]], lhs[:, tt[i], zk[i]] = -kh, kh
            rhs[:, tt[i], i] = kh
    shaft = d.shaft_stiffness + d.shaft_damping * s
    creep = a.static_wheel_load * a.creep_slope * v.wheel_radius**2
    drive = np.zeros((s.size, 2, 2), complex)
    drive[:, 0, 0] = d.motor_inertia * s**2 - d.motor_torque_slope * s + shaft
    drive[:, 0, 1] = -shaft
    drive[:, 1, 0] = -shaft
    drive[:, 1, 1] = d.wheelset_inertia * s**2 + creep * s + shaft
    unit = np.zeros((s.size, 2, 1), complex)
    unit[:, 1, 0] = -a.adhesion_coefficient * v.wheel_radius
    angles = np.linalg.solve(drive, unit)[:, :, 0]
    per_newton = d.shaft_stiffness * (angles[:, 0] - angles[:, 1])  # M̃/T̃
    return lhs, rhs, dict(z_b=zb, z_f=zf, phi=ph, z_k=zk, z_p=zp, T=tt), per_newton


def filon_panels(poles, top_factor=1e4, per_decade=12):
    """Panel edges [rad/s]: log-spaced over the spectrum, refined around each resonance."""
    mags = np.abs(poles[np.abs(poles) > 0])
    low, high = mags.min() * 1e-4, mags.max() * top_factor
    edges = [np.array([0.0]), np.geomspace(low, high, int(per_decade * np.log10(high / low)) + 1)]
    for p in poles:
        width = max(abs(p.real), 1e-9 * abs(p))
        # (a real pole repeated in the N filter copies may come out of eig split by ±1e-14j: real,
        # not a resonance at 1e-14 rad/s, whose panels would put nodes where the drive's free
        # rotation makes the response a 0/0)
        centre = abs(p.imag) if abs(p.imag) > 1e-9 * abs(p) else abs(p)
        edges.append(centre + width * np.linspace(-6, 6, 25))
    edges = np.unique(np.concatenate(edges))
    return edges[edges >= 0]


_X, _W = np.polynomial.legendre.leggauss(24)
_P = np.array([np.polynomial.legendre.Legendre.basis(k)(_X) for k in range(24)])  # (k, q)


def filon_grid(edges):
    """The Gauss–Legendre nodes of every panel: (ω nodes (panel, node), panel centres, half widths)."""
    a, b = edges[:-1], edges[1:]
    mid, half = (a + b) / 2, (b - a) / 2
    return mid[:, None] + half[:, None] * _X[None, :], mid, half


def filon_sum(f, mid, half, delta):
    """∫ Re(f(ω) e^{-iωΔ}) dω from f at the panel nodes, shape (panel, node, R) → (R,).

    On each panel f is replaced by its degree-23 Legendre interpolant and integrated against
    the phase exactly: ∫ P_k(x) e^{-i hΔ x} dx = 2 (−i)^k j_k(hΔ) (spherical Bessel j_k).
    """
    k = np.arange(24)
    coef = np.einsum("kq,q,pqr->pkr", _P, _W, f) * ((2 * k + 1) / 2)[None, :, None]
    moment = 2 * (-1j) ** k[None, :] * scipy.special.spherical_jn(k[None, :], half[:, None] * abs(delta))
    if delta < 0:
        moment = moment.conj()
    return np.sum((half[:, None] * np.exp(-1j * mid * delta)[:, None]
                   * np.einsum("pkr,pk->pr", coef, moment)).real, axis=0)


def filon(func, edges, delta):
    """∫ Re(f(ω) e^{-iωΔ}) dω over the panels, f(ω) given at arrays of ω (shape (ω, R))."""
    omega, mid, half = filon_grid(edges)
    f = func(omega.ravel()).reshape(*omega.shape, -1)
    return float(filon_sum(f, mid, half, delta)[0])


def independent_variances(sc, bo, speed, system):
    """σ² of T̃_i and M̃_i by the independent route: Σ_jl ∫ Re(H_j conj(H_l) S_u e^{-iω(τ_j − τ_l)}) dω."""
    n = bo.wheelsets
    tau = np.array(bo.positions()) / speed
    omega, mid, half = filon_grid(filon_panels(np.linalg.eigvals(np.asarray(system.A))))
    force, torque = independent_responses(sc, bo, omega.ravel())
    s_u = sc.irregularity.psd(omega.ravel(), domain="temporal", sides="one", per="rad", speed=speed)
    both = np.concatenate([force, torque], axis=1)  # (ω, 2N outputs, N excited wheelsets)
    total = np.zeros(2 * n)
    for j in range(n):
        for l in range(n):
            f = (both[:, :, j] * both[:, :, l].conj() * s_u[:, None]).reshape(*omega.shape, 2 * n)
            total += filon_sum(f, mid, half, tau[j] - tau[l])
    return total[:n], total[n:]


CASES = [(n, contact, v) for n in (1, 2, 3, 4) for contact in (None, 1.4e9) for v in (1.0, 20.0, 100.0)]


@pytest.mark.parametrize("n, contact, speed", CASES)
def test_exact_delays_against_independent_newton_quadrature(default, n, contact, speed):
    sc = default if contact is None else with_hertz(default, contact)
    bo = bogie(n)
    outputs = [f"M_{i + 1}" for i in range(n)] + ([f"T_{i + 1}" for i in range(n)] if contact else [])
    system = bogie_system(sc, bo, speed, outputs=outputs)
    cov = rs.covariance(system, delays=bogie_delays(bo, speed))
    var_t, var_m = independent_variances(sc, bo, speed, system)
    for i in range(n):
        # Filon with 24-point panels resolves the integrand to ~1e-12 (checked below by halving
        # the panels); the bound is 1e-8 on σ, i.e. 2e-8 on σ².
        assert cov.variance(f"M_{i + 1}") == pytest.approx(var_m[i], rel=2e-8)
        if contact:
            assert cov.variance(f"T_{i + 1}") == pytest.approx(var_t[i], rel=2e-8)


def test_the_independent_quadrature_is_converged(default):
    # The panels halved: the Filon sums agree far below the tolerance used above.
    sc, bo, speed = with_hertz(default), bogie(3), 1.0
    system = bogie_system(sc, bo, speed, outputs=["M_1"])
    edges = filon_panels(np.linalg.eigvals(np.asarray(system.A)))
    finer = np.unique(np.concatenate([edges, (edges[:-1] + edges[1:]) / 2]))
    tau = 2 * bo.wheelset_spacing / speed

    def f(omega):
        force, torque = independent_responses(sc, bo, omega)
        s_u = sc.irregularity.psd(omega, domain="temporal", sides="one", per="rad", speed=speed)
        return (torque[:, 0, 0] * torque[:, 0, 2].conj() * s_u)[:, None]

    coarse, fine = filon(f, edges, -tau), filon(f, finer, -tau)
    scale = filon(lambda w: np.abs(f(w)), edges, 0.0)
    assert abs(coarse - fine) <= 1e-11 * scale


# -- physics --------------------------------------------------------------------------------------
def test_stiff_secondary_gives_the_single_wheelset_carrying_the_frame(default):
    # N = 1, s_s → ∞: the frame rides with the body, the model is the paper's with the frame's
    # mass added to the sprung mass (a frame is at least 200 kg, so it is not left out: without it
    # the figure at 10 m/s departs by 3e-3). The departure is of the order s_v/s_s = 2e-5.
    bo = Bogie(1, 2.6, 3000.0, 2500.0, 1e11, 0.0)
    carrying = default.replace(vehicle=dataclasses.replace(default.vehicle,
                                                           sprung_mass=default.vehicle.sprung_mass + bo.frame_mass))
    for speed in (10.0, 30.0):
        single = rs.covariance(rs.track_vehicle_system(carrying, speed, outputs=["M"])).std("M")
        one = rs.covariance(bogie_system(default, bo, speed, outputs=["M_1"])).std("M_1")
        assert one == pytest.approx(single, rel=1e-4)  # 5 × s_v/s_s
        assert abs(one / single - 1) > 0  # a different model, not the same code path


def test_wheelsets_correlate_fully_as_the_spacing_vanishes(default):
    # As a → 0 both wheelsets see the same profile at the same instant; what separates them is the
    # frame pitch, whose moment arms l_i ∝ a enter both the excitation and the response of the
    # pitch, so 1 − ρ(M_1, M_2) falls as a². Wheelsets that close need wheels smaller than their
    # spacing (a > 2r): r = 0.4 mm, 2r below the closest spacing, 1 mm (the limit a → 0 brings r → 0
    # with it; at r = 0.2 mm the Lyapunov solve of M misses its 1e-8 accuracy).
    small = default.replace(vehicle=dataclasses.replace(default.vehicle, wheel_radius=4e-4))
    gaps = []
    for spacing in (0.1, 0.01, 0.001):
        bo = bogie(2, wheelset_spacing=spacing)
        cov = rs.covariance(bogie_system(small, bo, 20.0, outputs=["M_1", "M_2"]), delays=bogie_delays(bo, 20.0))
        gaps.append(1 - cov.correlation("M_1", "M_2"))
    assert gaps[-1] < 1e-4
    for coarse, fine in zip(gaps, gaps[1:]):
        assert coarse / fine == pytest.approx(100.0, rel=0.05)  # a² at 5 %: higher orders in a at a ≤ 0.1 m


def test_far_apart_in_time_the_wheelsets_keep_only_the_frame_coupling(default):
    # With the geometry fixed and the delay made long against every decay time (the slowest,
    # v Ω_r ≈ 0.4 [1/s], gives e^{-80} at 200 s), the profile seen by the two wheelsets is
    # uncorrelated: the covariance is that of two independent sources.
    bo = bogie(2)
    system = bogie_system(default, bo, 20.0, outputs=["M_1", "M_2"])
    far = rs.covariance(system, delays={"w_1": 0.0, "w_2": 200.0})
    independent = rs.covariance(system, noise_intensity={"w_1": 1.0, "w_2": 1.0})
    np.testing.assert_allclose(far.matrix, independent.matrix, rtol=1e-10, atol=1e-12 * far.variance("M_1"))
    assert abs(independent.correlation("M_1", "M_2")) > 1e-4  # the frame does couple them


@pytest.mark.parametrize("speed", [10.0, 30.0])
def test_wheelbase_notches_sit_where_the_formula_says(default, speed):
    # Bo bogie: the frame bounce sees u(t) + u(t − τ), zero at f = (2k+1) v/(2a); the pitch
    # sees u(t) − u(t − τ), zero at f = k v/a [Hz].
    bo = bogie(2)
    system = bogie_system(default, bo, speed, outputs=["z_f", "phi"])
    delays = bogie_delays(bo, speed)
    a = bo.wheelset_spacing
    for name, notches in (("z_f", [(2 * k + 1) * speed / (2 * a) for k in range(3)]),
                          ("phi", [k * speed / a for k in range(1, 4)])):
        at = rs.output_psd(system, name, notches, sides="one", per="cycle", delays=delays)
        beside = rs.output_psd(system, name, np.array(notches) * 1.05, sides="one", per="cycle", delays=delays)
        # Exact zeros of |1 ± e^{-iωτ}|²: the delayed copies cancel to rounding (1e-16 of the
        # amplitude), so the PSD drops to ~1e-32 of its level; 1e-20 leaves room for the
        # rounding of the frequency f itself and of τ.
        assert np.all(at <= 1e-20 * beside)


def test_bogie_parameters_are_checked():
    with pytest.raises(rs.ParameterError, match=r"`wheelset_spacing` must be > 0 \[m\], got -2.6"):
        bogie(2, wheelset_spacing=-2.6)
    with pytest.raises(rs.ParameterError, match=r"`wheelsets` must be an integer from 1 to 4 \[-\], got 2.0"):
        Bogie(2.0, **BO)
