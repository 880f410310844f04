"""A Hertz bogie down to walking pace: the displacements measured from the profiles they ride on.

Reference: the independent frequency-domain route of test_bogie.py (Newton's law for each body,
written out there, not railstoch's matrices; Filon quadrature of the PSD with the delays' phases
integrated exactly), solved for the displacements relative to the quasi-static ride on the
profile, Z̃ = Z − W U with W the ride written out there (test_bogie.relative_solution: each
wheelset on its own profile, the frame and the body on the mean of the profiles, the pitch on
their least-squares slope over the lever arms): lhs Z̃ = rhs − lhs W, whose right-hand side
cancels the contact stiffness exactly (k_H·1 − k_H·1), so that the wheel force, far below the
displacements it is a difference of at 0.1 m/s in absolute coordinates, is solved for directly.
"""

import dataclasses
import functools

import numpy as np
import pytest

import railstoch as rs
from railstoch.bogie import Bogie, bogie_delays, bogie_system, profile_weights
from test_bogie import filon_grid, filon_panels, filon_sum, independent_variances, relative_solution
from test_sensitivity import _central, _sigma, _step

BO = dict(wheelset_spacing=2.6, frame_mass=3000.0, frame_pitch_inertia=2500.0, secondary_stiffness=1.2e6,
          secondary_damping=3.0e4)
KH = 1.5e9  # [N/m], the contact of the limitation's figures


def hertz(sc, kh=KH):
    return sc.replace(track=dataclasses.replace(sc.track, contact_stiffness=kh))


def outputs_of(n):
    return [f"{s}_{i + 1}" for s in ("T", "M") for i in range(n)] + ["z_f", "phi"]


def relative_responses(sc, bo, omega):
    """{output: response to U_j at iω, (n_ω, N)} of T_i, M_i, z_f and phi (test_bogie's
    relative_solution: the displacements relative to the quasi-static ride on the profile)."""
    ride, index, per_newton, relative = relative_solution(sc, bo, omega)
    out = {}
    for i in range(bo.wheelsets):
        out[f"T_{i + 1}"] = relative[:, index["T"][i], :]
        out[f"M_{i + 1}"] = per_newton[:, None] * out[f"T_{i + 1}"]
    out["z_f"] = relative[:, index["z_f"], :] + ride[index["z_f"]]
    if bo.wheelsets >= 2:
        out["phi"] = relative[:, index["phi"], :] + ride[index["phi"]]
    return out


@functools.lru_cache(maxsize=None)
def case(n, speed):
    """The Hertz default scenario, the bogie of N wheelsets and the reference σ at ``speed``."""
    sc, bo = hertz(rs.default_scenario()), Bogie(n, **BO)
    return sc, bo, reference_std(sc, bo, speed, outputs_of(n))


def reference_std(sc, bo, speed, names, edges=None):
    """σ of ``names`` by Filon quadrature of Σ_jl H_j conj(H_l) S_u e^{-iω(τ_j − τ_l)}."""
    if edges is None:
        system = bogie_system(sc, bo, speed, outputs=["M_1"])
        edges = filon_panels(np.linalg.eigvals(np.asarray(system.A)))
    omega, mid, half = filon_grid(edges)
    resp = relative_responses(sc, bo, omega.ravel())
    h = np.stack([resp[name] for name in names], axis=1)  # (ω, R, N)
    s_u = sc.irregularity.psd(omega.ravel(), domain="temporal", sides="one", per="rad", speed=speed)
    tau = np.array(bo.positions()) / speed
    total = np.zeros(len(names))
    for j in range(bo.wheelsets):
        for l in range(bo.wheelsets):
            f = (h[:, :, j] * h[:, :, l].conj() * s_u[:, None]).reshape(*omega.shape, len(names))
            total += filon_sum(f, mid, half, tau[j] - tau[l])
    return dict(zip(names, np.sqrt(total)))



#: The speeds of the checks [m/s]: walking pace (0.1, below the plausible 0.5), 0.3, 1, and two
#: running speeds, where the routes were already exact.
SPEEDS = (0.1, 0.3, 1.0, 10.0, 40.0)
CASES = [(n, v) for n in (2, 3) for v in SPEEDS]
#: The reference's own accuracy on σ [-]: the Filon sums with every panel halved agree to 1.4e-13
#: at these cases (test_the_reference_is_converged); 5e-13 with margin.
REFERENCE_RTOL = 5e-13


def test_the_reference_is_converged():
    # Every panel halved: the Filon sums of the slowest, longest-delayed case agree far below the
    # tolerances used here.
    sc, bo, ref = case(3, 0.1)
    names = outputs_of(3)
    edges = filon_panels(np.linalg.eigvals(np.asarray(bogie_system(sc, bo, 0.1, outputs=["M_1"]).A)))
    finer = reference_std(sc, bo, 0.1, names, np.unique(np.concatenate([edges, (edges[:-1] + edges[1:]) / 2])))
    for name in names:
        assert abs(finer[name] / ref[name] - 1) <= REFERENCE_RTOL / 2, name


def test_the_relative_reference_is_the_absolute_one_at_speed(default):
    # At 10 m/s the absolute frequency-domain route of test_bogie.py has no cancellation to lose:
    # both references, solved in different unknowns, give the same σ² of T_i and M_i to 1e-12
    # (each Filon sum resolved to ~1e-13, the absolute solve's loss ~ε k_H/(m ω²) small there).
    sc, bo = hertz(default), Bogie(2, **BO)
    system = bogie_system(sc, bo, 10.0, outputs=["M_1"])
    var_t, var_m = independent_variances(sc, bo, 10.0, system)
    ref = reference_std(sc, bo, 10.0, outputs_of(2))
    for i in range(2):
        assert ref[f"T_{i + 1}"] ** 2 == pytest.approx(var_t[i], rel=1e-12)
        assert ref[f"M_{i + 1}"] ** 2 == pytest.approx(var_m[i], rel=1e-12)


@pytest.mark.parametrize("n, speed", CASES)
def test_the_exact_route_is_exact_down_to_walking_pace(n, speed):
    # covariance() of bogie_system with the delays, at its default accuracy (rtol 1e-8, raising
    # AccuracyError beyond): every σ within the error it reports itself (relative_error, on σ²:
    # half of it on σ) plus the reference's accuracy. In absolute displacements this raised an
    # AccuracyError for σ_T at 0.1 and 0.3 m/s (two wheelsets).
    sc, bo, ref = case(n, speed)
    names = outputs_of(n)
    cov = rs.covariance(bogie_system(sc, bo, speed, outputs=names), delays=bogie_delays(bo, speed))
    assert not cov.negligible
    for name in names:
        error = abs(cov.std(name) / ref[name] - 1)
        assert error <= cov.relative_error(name) / 2 + REFERENCE_RTOL, name
        assert error <= 1e-8, name  # the accuracy asked


@pytest.mark.parametrize("n, speed", CASES)
def test_the_batched_route_is_within_its_own_guard(n, speed):
    # bogie_covariances (analyze_bogie's and the studies' eigenbasis route): every σ within its
    # own error estimate (on σ², half of it on σ) plus the reference's, and the estimate within
    # GUARD_RTOL so that the speed is not sent to the exact route. In absolute displacements its
    # σ_T at 0.1 m/s was 1e-11 off with an estimate of 2e-12: its guard did not cover the loss.
    sc, bo, ref = case(n, speed)
    names = outputs_of(n)
    res = rs.bogie_covariances(sc, [speed], bo, outputs=names)
    assert not res.exact[0]
    for r, name in enumerate(names):
        estimate = res.error_estimate[0, r]
        assert estimate <= rs._batched_bogie.GUARD_RTOL, name
        assert abs(res.std(name)[0] / ref[name] - 1) <= estimate / 2 + REFERENCE_RTOL, name


#: Accuracy of the sensitivities' σ [-]. Their Lyapunov solves are refined in extended precision,
#: but the delayed pairs' e^{Aδ} is a float64 scaling and squaring over δ = a/v (26 s at 0.1 m/s,
#: thousands of the stiff modes' time constants): measured 6e-11 at worst over these cases (three
#: wheelsets at 0.1 m/s), 1e-9 with margin, a thousandth of the 1.1e-6 of σ_T in absolute
#: displacements at 0.1 m/s.
SENSITIVITY_RTOL = 1e-9


@pytest.mark.parametrize("n, speed", CASES)
def test_the_sensitivities_sigma_is_exact_down_to_walking_pace(n, speed):
    sc, bo, ref = case(n, speed)
    names = outputs_of(n)
    res = rs.sensitivity(sc, [speed], outputs=names, bogie=bo)
    for name in names:
        assert abs(res.sigma[name][0] / ref[name] - 1) <= SENSITIVITY_RTOL, name


@pytest.mark.parametrize("speed", (0.1, 30.0))
def test_the_sensitivities_derivatives_match_central_differences(speed):
    # Every derivative of σ_T_1 of two wheelsets against central differences of the exact route
    # at rtol 1e-12 (test_sensitivity's steps: the step balancing truncation against the σ's own
    # error). The derivatives are complex steps (exact to rounding): each within 3× the
    # difference's error bound (truncation |d(2h) − d(h)|/3 plus the σ's error over h), and that
    # bound is below 1e-5 of every derivative that matters (|elasticity| ≥ 1e-2), so that the
    # check has teeth. At 0.1 m/s in absolute displacements the exact
    # route could not give σ_T to that accuracy (AccuracyError) and the sensitivities' σ_T was
    # 1.1e-6 off.
    sc, bo = hertz(rs.default_scenario()), Bogie(2, **BO)
    res = rs.sensitivity(sc, [speed], outputs=("T_1",), bogie=bo)
    sigma, eps_sigma = _sigma(sc, speed, "T_1", bo)
    # The σ's error, at least 1e-11: at 0.1 m/s the exact route's σ_T moved by ~2e-12 under a
    # 1e-4 relative change of k_H beyond what the change does (its estimate, 1.2e-13, covers the
    # value, not this rounding from one parameter set to the next).
    eps_sigma = max(eps_sigma, 1e-11)
    assert abs(res.sigma["T_1"][0] / sigma - 1) <= SENSITIVITY_RTOL
    for j, name in enumerate(res.parameters):
        value, exact = float(res.values[0, j]), res.d_sigma["T_1"][0, j]
        h = _step(sc, speed, "T_1", name, value, sigma, eps_sigma, bo)
        d1, d2 = (_central(sc, speed, "T_1", name, value, k * h, bo) for k in (1, 2))
        fd_error = abs(d2 - d1) / 3 + eps_sigma * sigma / h
        assert abs(d1 - exact) <= 3 * fd_error, name
        if abs(res.elasticity["T_1"][0, j]) >= 1e-2:
            assert fd_error <= 1e-5 * abs(exact), name


@pytest.mark.parametrize("n", (2, 3))
def test_rigid_contact_is_unchanged(default, n):
    # Rigid contact: the same transform (the wheelsets on their profiles, the frame on their
    # mean and slope), σ_M against the absolute independent route of test_bogie.py, which has no
    # contact spring to cancel (rigid: z_p = z_k − u is a coordinate of its own): to 1e-12 on σ²
    # (the Filon sums ~1e-13, the exact route's own estimate ≤ 1e-13 here), from walking pace up.
    bo = Bogie(n, **BO)
    for speed in (0.1, 1.0, 10.0, 40.0):
        names = [f"M_{i + 1}" for i in range(n)]
        system = bogie_system(default, bo, speed, outputs=names)
        cov = rs.covariance(system, delays=bogie_delays(bo, speed))
        _, var_m = independent_variances(default, bo, speed, system)
        for i, name in enumerate(names):
            assert cov.variance(name) == pytest.approx(var_m[i], rel=1e-12), (speed, name)


def test_the_states_are_named_relative_to_their_profiles(default):
    system = bogie_system(hertz(default), Bogie(3, **BO), 10.0)
    assert system.state_labels[:8] == ["bogie_z_b-u_mean", "bogie_z_f-u_mean", "bogie_phi-u_pitch",
                                       "bogie_z_k_1-u_1", "bogie_z_k_2-u_2", "bogie_z_k_3-u_3", "bogie_z_p_1",
                                       "bogie_z_p_2"]
    assert "bogie_dz_k_1" in system.state_labels  # the velocities stay absolute
    one = bogie_system(default, Bogie(1, **BO), 10.0)
    assert one.state_labels[:3] == ["bogie_z_b-u_mean", "bogie_z_f-u_mean", "bogie_z_k_1-u_1"]


def test_the_weights_are_the_least_squares_ride():
    # z_f + l_i φ fitted to u_i over the lever arms (equal primary springs): the normal equations
    # Σ (u_i − z_f − l_i φ) = 0 and Σ l_i (u_i − z_f − l_i φ) = 0 hold for the weights' z_f and φ
    # for every profile u (here the unit vectors), for N = 2 … 4 and two spacings at once.
    for n in (2, 3, 4):
        spacing = np.array([1.9, 2.6])
        w = profile_weights(["z_f", "phi"], n, spacing)  # (2, 2, N)
        arms = np.array([Bogie(n, **{**BO, "wheelset_spacing": a}).lever_arms() for a in spacing])
        for u in np.eye(n):
            residual = u[None, :] - (w[:, 0] @ u)[:, None] - arms * (w[:, 1] @ u)[:, None]
            assert np.allclose(residual.sum(axis=1), 0, atol=1e-15)  # rounding of 1/N, 1/Σl²
            assert np.allclose((arms * residual).sum(axis=1), 0, atol=1e-14)
