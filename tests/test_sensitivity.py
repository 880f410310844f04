"""Exact sensitivities (railstoch.sensitivity): against finite differences through the public
covariance route, against complex step through a Lyapunov solve, and against physics."""

import dataclasses
import json
import math
import re

import numpy as np
import pytest

from railstoch import (
    Bogie,
    Drive,
    ParameterError,
    RationalSpectrum,
    StabilityError,
    Track,
    analyze,
    bogie_delays,
    bogie_system,
    covariance,
    default_scenario,
    track_vehicle_system,
)
import importlib
from railstoch.covariance import DEFAULT_RTOL
from railstoch.sensitivity import _factored, _system, sensitivity, sensitivity_parameters

EPS = np.finfo(float).eps


def hertz_scenario():
    sc = default_scenario()
    return sc.replace(track=dataclasses.replace(sc.track, contact_stiffness=1.4e9))


def tbt_scenario():
    from railstoch import tbt3352_spectrum

    return default_scenario().replace(irregularity=tbt3352_spectrum())


def custom_scenario():
    """Hertz contact under a custom spectrum with a zero: S = K (Ω² + z²)/((Ω² + p1²)(Ω² + p2²)(Ω² + p3²))."""
    sc = hertz_scenario()
    num = np.polynomial.polynomial.polyfromroots([-0.3**2]) * 2e-7
    den = np.polynomial.polynomial.polyfromroots([-0.02**2, -0.8**2, -3.0**2])
    return sc.replace(irregularity=RationalSpectrum(tuple(num), tuple(den), name="custom"))


# -- the independent route: a perturbed scenario through track_vehicle_system + covariance ------------


def _spectrum_with(spectrum, name, value):
    """The spectrum with one factored-form parameter changed, rebuilt as a RationalSpectrum."""
    spec = _factored(spectrum)
    gain = value if name == "irregularity.amplitude" else spec.gain

    def poly(groups, kind):
        out = np.array([1.0])
        for i, group in enumerate(groups, 1):
            c = value / abs(group[0]) if name == f"irregularity.{kind}_{i}" else 1.0
            for q in group:  # (x + (c q)²), x = Ω²; a conjugate pair multiplies out real
                out = np.polynomial.polynomial.polymul(out, [(c * q) ** 2, 1.0])
        return np.real(out)

    return RationalSpectrum(tuple(gain * poly(spec.zeros, "zero")), tuple(poly(spec.poles, "pole")))


def _perturbed(sc, name, value, bogie=None):
    section, _, key = name.partition(".")
    if section == "bogie":
        return sc, dataclasses.replace(bogie, **{key: value})
    if section == "irregularity":
        return sc.replace(irregularity=_spectrum_with(sc.irregularity, name, value)), bogie
    return sc.replace(**{section: dataclasses.replace(getattr(sc, section), **{key: value})}), bogie


def _sigma(sc, speed, output, bogie=None):
    """σ and its estimated relative error, by the public covariance engine (with the bogie's
    exact delays if there is one)."""
    if bogie is None:
        cov = covariance(track_vehicle_system(sc, speed), [output], rtol=1e-12)
    else:
        cov = covariance(bogie_system(sc, bogie, speed, outputs=[output]), delays=bogie_delays(bogie, speed),
                         rtol=1e-12)
    return cov.std(output), cov.relative_error(output) / 2 + 4 * EPS


def _central(sc, speed, output, name, value, h, bogie=None):
    def f(x):
        if name == "speed":
            return _sigma(sc, x, output, bogie)[0]
        return _sigma(*_perturbed(sc, name, x, bogie)[:1], speed, output, _perturbed(sc, name, x, bogie)[1])[0]
    return (f(value + h) - f(value - h)) / (2 * h)


def _step(sc, speed, output, name, value, sigma, eps_sigma, bogie=None):
    """The central-difference step of one parameter: the minimum over h of the error bound
    c₃h² + ε σ/h (truncation, c₃ = |σ‴|/6, against rounding), h = (ε σ/(2 c₃))^(1/3).

    c₃ comes from a pilot pair of differences at h₀ = 1e-3 |θ|, where truncation dominates:
    D(2h₀) - D(h₀) = 3 c₃ h₀². The step stays within 1e-7 … 1e-2 of |θ|.
    """
    h0 = 1e-3 * abs(value)
    c3 = abs(_central(sc, speed, output, name, value, 2 * h0, bogie)
             - _central(sc, speed, output, name, value, h0, bogie)) / (3 * h0**2)
    h = (eps_sigma * sigma / (2 * c3)) ** (1 / 3) if c3 > 0 else 1e-2 * abs(value)
    return min(max(h, 1e-7 * abs(value)), 1e-2 * abs(value))


def _check_against_central_differences(sc, speed, output, res, bogie=None, exact_rtol=0.0, only=None):
    """Every derivative of ``res`` (one speed) against central differences of the public route.

    ``exact_rtol`` is the relative error of the derivative under test itself (0 for the
    complex-step routes, the bogie's included).
    """
    sigma, eps_sigma = _sigma(sc, speed, output, bogie)
    accurate = 0
    checked = [j for j, name in enumerate(res.parameters) if only is None or name in only]
    for j in checked:
        name = res.parameters[j]
        value = float(res.values[0, j])
        h = _step(sc, speed, output, name, value, sigma, eps_sigma, bogie)
        d1 = _central(sc, speed, output, name, value, h, bogie)
        d2 = _central(sc, speed, output, name, value, 2 * h, bogie)
        # Error of d1: truncation ≈ |d2 - d1|/3 (d(h) = σ' + h²σ‴/6 + O(h⁴)), rounding of two
        # σ values each within eps_sigma relative, divided by 2h.
        fd_error = abs(d2 - d1) / 3 + eps_sigma * sigma / h
        exact = res.d_sigma[output][0, j]
        if fd_error <= 1e-7 * abs(exact):
            accurate += 1
            assert abs(d1 - exact) <= 1e-6 * abs(exact), name  # ≤ 1e-6 where the FD is 10× better
        else:  # where it is not, within 3× its error bound (plus the derivative's own)
            assert abs(d1 - exact) <= 3 * fd_error + exact_rtol * sigma / abs(value or 1.0), name
    # The FD is that accurate for every parameter that matters (|elasticity| >= 1e-2).
    assert accurate >= np.sum(np.abs(res.elasticity[output][0, checked]) >= 1e-2)
    return sigma


@pytest.mark.parametrize("make, speed, output", [(default_scenario, 30.0, "M"), (hertz_scenario, 12.0, "M"),
                                                 (custom_scenario, 45.0, "M"), (hertz_scenario, 30.0, "T")])
def test_every_derivative_matches_central_differences(make, speed, output):
    sc = make()
    res = sensitivity(sc, [speed], outputs=(output,))
    sigma = _check_against_central_differences(sc, speed, output, res)
    # The same σ as the refined public engine: the refined Schur solves agree to its error
    # estimate (~1e-13) plus rounding; 1e-11 with margin.
    assert abs(res.sigma[output][0] / sigma - 1) <= 1e-11


#: Parameters that move the delays or the spectrum, checked for a three-wheelset bogie (all of
#: them are checked for two wheelsets; all of them for three would take 17 s): the delays, a
#: corner and the contact.
DELAY_PARAMETERS = ("speed", "bogie.wheelset_spacing", "irregularity.pole_2", "track.contact_stiffness")


@pytest.mark.parametrize("n, contact, speed, output, only", [(2, None, 20.0, "M_2", None),
                                                             (3, 1.4e9, 35.0, "M_1", DELAY_PARAMETERS)])
def test_bogie_derivatives_with_delays_match_central_differences(n, contact, speed, output, only):
    sc = default_scenario()
    sc = sc.replace(track=dataclasses.replace(sc.track, contact_stiffness=contact))
    bo = Bogie(n, 2.6, 3000.0, 2500.0, 1.2e6, 3.0e4)
    res = sensitivity(sc, [speed], outputs=(output,), bogie=bo)
    assert "bogie.wheelset_spacing" in res.parameters
    # The matrices' derivatives are complex steps (exact to rounding): no error of their own.
    sigma = _check_against_central_differences(sc, speed, output, res, bo, only=only)
    assert abs(res.sigma[output][0] / sigma - 1) <= 1e-11  # two refined solvers, as above


# -- complex step through a Lyapunov solve -------------------------------------------------------------


def _sigma_complex(sc, speed, output, name, step):
    """σ with parameter ``name`` moved by i·step, through a Kronecker Lyapunov solve with
    transposes (not conjugates): analytic in the parameter, so Im σ / step is its derivative."""
    table = sensitivity_parameters(sc)
    values = {key: complex(v) for key, (v, _) in table.items()}
    values["speed"] = complex(speed)
    values[name] += 1j * step
    spec = _factored(sc.irregularity)
    track = {k: np.array([[v]]) for k, v in values.items() if k.startswith("irregularity.") or k == "speed"}
    blocks = {k: np.array([v]) for k, v in values.items() if k not in track}
    a, b, c, _ = (x[0, 0] for x in _system(spec, track, blocks, 1, sc.track.contact_stiffness is not None,
                                           (output,)))
    n = a.shape[0]
    kron = np.kron(np.eye(n), a) + np.kron(a, np.eye(n))
    p = np.linalg.solve(kron, -(b @ b.T).reshape(-1, order="F")).reshape(n, n, order="F")
    return np.sqrt(c[0] @ p @ c[0])


@pytest.mark.parametrize("make, speed", [(default_scenario, 20.0), (custom_scenario, 60.0)])
def test_every_derivative_matches_complex_step(make, speed):
    sc = make()
    res = sensitivity(sc, [speed])
    sigma = res.sigma["M"][0]
    for j, name in enumerate(res.parameters):
        value = float(res.values[0, j])
        step = 1e-20 * (abs(value) or 1.0)
        cs = _sigma_complex(sc, speed, "M", name, step).imag / step
        # In elasticity units (θ ∂σ/∂θ / σ): both routes round at ε times the condition of the
        # Lyapunov operator (~1e4 here) relative to σ itself; 1e-10 leaves a margin of 100.
        assert abs(value * (res.d_sigma["M"][0, j] - cs) / sigma) <= 1e-10, name


# -- physics ----------------------------------------------------------------------------------------------


@pytest.mark.parametrize("make", [default_scenario, custom_scenario])
def test_amplitude_elasticity_is_one_half(make):
    # σ² is linear in the spectrum's amplitude K (W = K W₁), so σ ∝ √K exactly.
    res = sensitivity(make(), [5.0, 30.0, 90.0])
    j = res.parameters.index("irregularity.amplitude")
    np.testing.assert_allclose(res.elasticity["M"][:, j], 0.5, rtol=0, atol=1e-12)  # rounding of ~n² terms


def test_dynamic_factor_does_not_depend_on_mu0():
    # μ0 enters the drive only as the input gain μ0 r of T̃ (M has no direct term in it), so
    # σ_M ∝ μ0; M0 = r μ0 T0 ∝ μ0 too, hence d = 1 + kσ_M/M0 is independent of μ0.
    res = sensitivity(hertz_scenario(), [10.0, 40.0])
    j = res.parameters.index("adhesion.adhesion_coefficient")
    # σ_M ∝ μ0 exactly: 1 up to the rounding of the inner products (each a sum of ~n² terms of
    # the size of σ²; observed 5e-15), d - 1 not at all (observed 2e-16); 1e-12 leaves 200 times that.
    np.testing.assert_allclose(res.elasticity["M"][:, j], 1.0, rtol=0, atol=1e-12)
    np.testing.assert_allclose(res.elasticity_dynamic_factor[:, j], 0.0, rtol=0, atol=1e-12)


def test_creep_slope_and_wheel_load_enter_sigma_only_as_their_product():
    # The drive sees T0 and β only as the creep damping T0 β r²: equal elasticities of σ_M.
    res = sensitivity(default_scenario(), [15.0, 35.0])
    i, j = res.parameters.index("adhesion.static_wheel_load"), res.parameters.index("adhesion.creep_slope")
    # (the same product in the same matrix entries: equal to rounding, observed 2e-16; 1e-12 as above)
    np.testing.assert_allclose(res.elasticity["M"][:, i], res.elasticity["M"][:, j], rtol=0, atol=1e-12)


@pytest.mark.parametrize("make", [default_scenario, custom_scenario])
def test_speed_elasticity_is_the_corners_and_the_amplitude(make):
    # The filter depends on v only through v·q (every corner q) and K v^(2(n_p - n_z) - 1): scaling
    # v by c and every corner by 1/c and K by c^-(2(n_p - n_z) - 1) changes nothing (Euler's relation).
    sc = make()
    res = sensitivity(sc, [8.0, 50.0])
    spec = _factored(sc.irregularity)
    excess = 2 * (sum(map(len, spec.poles)) - sum(map(len, spec.zeros))) - 1
    e = res.elasticity["M"]
    corners = [j for j, name in enumerate(res.parameters) if ".pole_" in name or ".zero_" in name]
    expected = e[:, corners].sum(axis=1) + excess * e[:, res.parameters.index("irregularity.amplitude")]
    np.testing.assert_allclose(e[:, -1], expected, rtol=0, atol=1e-11)  # rounding of a sum of ~5 terms


def test_sigma_and_dynamic_factor_as_analyze():
    sc = default_scenario()
    res = sensitivity(sc)
    ref = analyze(sc)
    # Same model, two Lyapunov solvers: agreement to ~1e-13 (the engine's estimate), 1e-11 with margin.
    np.testing.assert_allclose(res.sigma["M"], [r.sigma_M for r in ref], rtol=1e-11)
    np.testing.assert_allclose(res.dynamic_factor, [r.dynamic_factor for r in ref], rtol=1e-11)


def test_dynamic_factor_derivative_is_the_chain_rule_through_m0():
    # d = 1 + kσ/M0: ∂d/∂θ = (k/M0)(∂σ/∂θ - σ ∂ln M0/∂θ), with ∂ln M0/∂r = 1/r.
    sc = default_scenario()
    res = sensitivity(sc, [25.0], k=2.5)
    j = res.parameters.index("vehicle.wheel_radius")
    r, m0, s = sc.vehicle.wheel_radius, sc.mean_shaft_torque, res.sigma["M"][0]
    expected = 2.5 / m0 * (res.d_sigma["M"][0, j] - s / r)
    assert res.d_dynamic_factor[0, j] == pytest.approx(expected, rel=1e-14)  # the same arithmetic
    # A parameter outside M0: only σ moves d.
    j = res.parameters.index("drive.shaft_stiffness")
    assert res.d_dynamic_factor[0, j] == pytest.approx(2.5 / m0 * res.d_sigma["M"][0, j], rel=1e-14)


def test_many_speeds_in_chunks_equal_one_by_one(monkeypatch):
    sc = hertz_scenario()
    speeds = np.linspace(2.0, 95.0, 7)
    one = [sensitivity(sc, [v], outputs=("M", "T")) for v in speeds]
    monkeypatch.setattr(importlib.import_module("railstoch.sensitivity"), "CHUNK", 3)  # chunks of 3, 3, 1
    many = sensitivity(sc, speeds, outputs=("M", "T"))
    for s, r in enumerate(one):
        for y in ("M", "T"):
            # Several speeds are solved by diagonalisation, one by its Schur form: both refined to
            # ~1e-14 of σ, so the elasticities agree to 1e-12 (the drive's parameters, which σ_T
            # does not depend on, come out as rounding noise of that size, not as exact zeros).
            np.testing.assert_allclose(many.elasticity[y][s], r.elasticity[y][0], rtol=0, atol=1e-12)
            np.testing.assert_allclose(many.sigma[y][s], r.sigma[y][0], rtol=1e-13)



@pytest.mark.parametrize("make, outputs", [(default_scenario, ("M", "z", "dz_k", "u")),
                                           (hertz_scenario, ("M", "T", "omega", "z_p", "du")),
                                           (custom_scenario, ("M", "F_k"))])
def test_one_speed_route_equals_the_batched_cascade(make, outputs):
    # One speed goes through the nominal connection and its adjoint (_one_speed), several through
    # the complex-step cases of every parameter in the cascade (_chunk): two routes to the same
    # derivatives. The matrices agree to rounding (the products of the connection are associated
    # differently), the solves are the same: σ to 1e-13 (ε amplified by the Lyapunov operator's
    # condition; the creep force F_k, a small difference of large correlated terms, is itself only
    # accurate to ~1e-13 on either route: 8e-14 from covariance() at 4 m/s; M agrees to 1e-15),
    # the elasticities to 1e-11 (each summed over ~n² terms in another order, ε·cond ~1e-12
    # relative to σ; observed ≤ 1e-12).
    module = importlib.import_module("railstoch.sensitivity")
    sc = make()
    for speed in (4.0, 55.0):
        res = sensitivity(sc, [speed], outputs=outputs)
        spec = _factored(sc.irregularity)
        names, base = res.parameters, res.values[0, :-1]
        sigma = {y: np.zeros(1) for y in outputs}
        d_sigma = {y: np.zeros((1, len(names))) for y in outputs}
        module._chunk(sc, spec, names, base, np.array([speed]), sc.track.contact_stiffness is not None, outputs,
                      sigma, d_sigma, 0)
        for y in outputs:
            np.testing.assert_allclose(res.sigma[y], sigma[y], rtol=1e-13)
            np.testing.assert_allclose(res.elasticity[y][0], res.values[0] * d_sigma[y][0] / sigma[y][0],
                                       rtol=0, atol=1e-11)

def triple_corner_scenario():
    """Hertz contact (5e9 N/m) under S = K/(Ω² + 0.05²)³: three equal corners, whose filter's
    eigenvectors are nearly defective (condition 1e9 and more)."""
    poly = np.polynomial.polynomial
    den = poly.polymul(poly.polymul([0.05**2, 1.0], [0.05**2, 1.0]), [0.05**2, 1.0])
    sc = hertz_scenario()
    return sc.replace(track=dataclasses.replace(sc.track, contact_stiffness=5e9),
                      irregularity=RationalSpectrum((1e-7 * 0.05**4,), tuple(den), name="triple"))


@pytest.mark.parametrize("make, speeds, atol", [
    # Three equal corners: a triple root moves by ε^(1/3) of itself under a rounding of its
    # coefficients, so the two routes, whose matrices differ by rounding, agree only to what that
    # conditioning allows: 9.3e-10 observed at 30 m/s, 2.1e-10 at 120 (1e-8: ten times the worst;
    # at 5 m/s 7e-9, at 0.3 m/s 8e-6, where the slow poles are nearer still). The diagonalisation
    # the several-speed route used to keep for them was 4.3e-6 off in the elasticities and 5.4e-7
    # in σ_F_k at 30 m/s, and 32 off in e(F_k; speed) at 0.32 m/s (34.5 for 2.1).
    (triple_corner_scenario, (30.0, 120.0), 1e-8),
    # The TB/T 3352 fit (eigenvector condition 1.6e9–1e15): as the test above, 1e-11 (observed
    # 1.2e-12; 7.7e-11 by the diagonalisation).
    (lambda: tbt_scenario().replace(track=hertz_scenario().track), tuple(np.linspace(1.0, 60.0, 12)), 1e-11),
])
def test_several_speeds_nearly_defective_filter_as_one_speed_at_a_time(make, speeds, atol):
    # The several-speed route solves by diagonalisation only where the eigenvectors are well
    # conditioned and the variance from P and from L agree (BATCH_EIGENVECTOR_CONDITION,
    # BATCH_CONSISTENCY); elsewhere through the Schur form, as one speed is solved.
    sc = make()
    many = sensitivity(sc, list(speeds), outputs=("M", "F_k"))
    for s, v in enumerate(speeds):
        one = sensitivity(sc, [v], outputs=("M", "F_k"))
        for y in ("M", "F_k"):
            np.testing.assert_allclose(many.elasticity[y][s], one.elasticity[y][0], rtol=0, atol=atol)
            # σ itself: each route's variance refined to DEFAULT_RTOL; observed ≤ 2e-10 (F_k, the
            # triple corners), 1e-8 the bound.
            np.testing.assert_allclose(many.sigma[y][s], one.sigma[y][0], rtol=DEFAULT_RTOL)


@pytest.mark.parametrize("make", [default_scenario, tbt_scenario, custom_scenario])
def test_track_filter_at_a_new_speed_is_the_unit_speed_filter_scaled(make):
    # The one-speed route forms the filter at a new speed from the one at unit speed, every entry
    # times its power of v (the corners scale with v, so each entry is homogeneous in it), and the
    # speed's derivative as M(v)·E/v; the reference is the complex step through the polynomials at
    # that speed. Each entry of either is a product or a sum of up to n + 1 = 5 products of a few
    # roundings each (the powers of v by pow, ≤ 1 ulp): they agree to 16 ε of each entry (observed
    # ≤ 3 ε), at the slowest and fastest speeds too, where the powers of v span 10¹⁰.
    module = importlib.import_module("railstoch.sensitivity")
    sc = make()
    spec = _factored(sc.irregularity)
    table = sensitivity_parameters(sc)
    names = tuple(name for name in table if name.startswith("irregularity."))
    values = np.array([table[name][0] for name in names])
    for v in (0.1, 1.0, 30.0, 300.0):
        outputs, matrices, derivatives = module._track_part(spec, names, values, v)
        ref_outputs, ref_matrices, ref_derivatives = module._track_cases(spec, names, values, v)
        assert outputs == ref_outputs
        for x, y in zip([*matrices, derivatives], [*ref_matrices, ref_derivatives]):
            assert x.shape == y.shape
            np.testing.assert_array_less(np.abs(x - y), 16 * EPS * np.abs(y) + 1e-300)


def test_widest_eigenvalue_spread_one_speed_route_as_the_batched_cascade():
    # Hertz contact at 1e13 N/m and 0.1 m/s: the contact mode (|λ| ≈ 2e5 rad/s) and the track's slow
    # pole (Re λ = -2e-3 rad/s) are 1e8 apart, the Lyapunov operator's condition κ = max|λ|/min|Re λ|.
    # The float64 rounding of the matrices, formed in another order by each route (the unit-speed
    # filter scaled, the connection's adjoint; the complex step through the whole cascade), moves
    # each route's P and L by κ ε relative: the elasticities agree to 10 κ ε (the two routes' errors
    # and the sums over the n² terms of the inner products, with margin; observed 3.0 κ ε, 3.6 κ ε before the
    # unit-speed filter), σ to
    # DEFAULT_RTOL (each route's variance is refined to it; observed 1e-13).
    module = importlib.import_module("railstoch.sensitivity")
    sc = default_scenario().replace(track=dataclasses.replace(default_scenario().track, contact_stiffness=1e13))
    speed = 0.1
    eig = np.linalg.eigvals(np.asarray(track_vehicle_system(sc, speed).A))
    kappa = np.abs(eig).max() / np.abs(eig.real).min()
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # (the contact stiffness is outside the plausible range)
        res = sensitivity(sc, [speed])
        names, base = res.parameters, res.values[0, :-1]
        sigma, d_sigma = {"M": np.zeros(1)}, {"M": np.zeros((1, len(names)))}
        module._chunk(sc, _factored(sc.irregularity), names, base, np.array([speed]), True, ("M",), sigma, d_sigma,
                      0)
    assert res.sigma["M"][0] == pytest.approx(sigma["M"][0], rel=1e-8)  # covariance.DEFAULT_RTOL
    np.testing.assert_allclose(res.elasticity["M"][0], res.values[0] * d_sigma["M"][0] / sigma["M"][0], rtol=0,
                               atol=10 * kappa * EPS)


@pytest.mark.parametrize("speeds, store, bound", [([25.0], "_part_cache", "PART_CACHE"),
                                                  ([25.0, 40.0], "_block_cache", "BLOCK_CACHE")])
def test_kept_blocks_give_the_numbers_of_a_fresh_build(speeds, store, bound):
    # The vertical and drive blocks of a vehicle are kept between calls (they depend on no speed;
    # one speed and several take different routes, each with its own store): a call that finds
    # them must give exactly the numbers of one that builds them, a changed parameter must not
    # find another vehicle's blocks, and the kept arrays cannot be altered.
    module = importlib.import_module("railstoch.sensitivity")
    sc = default_scenario()
    module._forget_blocks()
    first = sensitivity(sc, speeds)
    again = sensitivity(sc, speeds)
    module._forget_blocks()
    fresh = sensitivity(sc, speeds)
    for res in (first, again):
        np.testing.assert_array_equal(res.d_sigma["M"], fresh.d_sigma["M"])  # the same arithmetic
        np.testing.assert_array_equal(res.sigma["M"], fresh.sigma["M"])
    stiffer = sc.replace(drive=dataclasses.replace(sc.drive, shaft_stiffness=3.3e6))
    changed = sensitivity(stiffer, speeds)
    module._forget_blocks()
    np.testing.assert_array_equal(changed.d_sigma["M"], sensitivity(stiffer, speeds).d_sigma["M"])
    assert changed.sigma["M"][0] != fresh.sigma["M"][0]
    kept = getattr(module, store)
    arrays = [x for entry in kept.values() for x in entry if isinstance(x, np.ndarray)]
    arrays += [y for entry in kept.values() for x in entry if isinstance(x, (list, tuple)) for y in x
               if isinstance(y, np.ndarray)]
    assert arrays
    for matrix in arrays:
        with pytest.raises(ValueError, match="read-only"):
            matrix[...] = 0.0
    for i in range(getattr(module, bound) + 3):  # the store stays bounded
        sensitivity(sc.replace(drive=dataclasses.replace(sc.drive, shaft_damping=400.0 + i)), speeds)
    assert len(kept) == getattr(module, bound)


def test_ranked_and_json_rows():
    res = sensitivity(default_scenario(), [30.0])
    ranked = res.ranked(0)
    magnitudes = [abs(e) for _, e in ranked]
    assert magnitudes == sorted(magnitudes, reverse=True)
    assert {name for name, _ in ranked} == set(res.parameters)
    [row] = res.as_dicts()
    entry = row["sensitivity"]["drive.shaft_stiffness"]
    j = res.parameters.index("drive.shaft_stiffness")
    assert entry["d_sigma_M"] == res.d_sigma["M"][0, j]
    assert entry["unit"] == "N m/rad" and entry["value"] == 3e6
    assert row["sigma_M"] == res.sigma["M"][0]
    assert res.ranked(0, of="dynamic_factor")[0][0] != "adhesion.adhesion_coefficient"


def test_parameters_are_the_registry_and_the_spectrum():
    sc = hertz_scenario()
    names = list(sensitivity_parameters(sc))
    assert "track.contact_stiffness" in names
    assert "track.contact_stiffness" not in sensitivity_parameters(default_scenario())
    assert [n for n in names if n.startswith("irregularity.")] == [
        "irregularity.amplitude", "irregularity.pole_1", "irregularity.pole_2"]
    # The factored form rebuilds the spectrum it came from (to the rounding of its roots).
    rebuilt = _spectrum_with(sc.irregularity, "irregularity.amplitude", _factored(sc.irregularity).gain)
    w = np.logspace(-3, 1, 9)
    np.testing.assert_allclose(rebuilt(w), sc.irregularity(w), rtol=1e-12)


@pytest.mark.parametrize("kwargs, message", [
    (dict(speeds=[-3.0]), r"`speeds` must be > 0 \[m/s\]"),
    (dict(speeds=[]), r"`speeds` must hold at least one speed \[m/s\]"),
    (dict(outputs=("X",)), r"unknown output 'X'"),
    (dict(outputs=("T",)), r"σ of output 'T' is infinite"),
    (dict(k=-1.0), r"`k` must be >= 0 \[-\]"),
    (dict(k=math.nan), r"`k` must be finite"),
    (dict(speeds=["fast"]), r"`speeds` must be"),
])
def test_bad_input_is_one_clear_error(kwargs, message):
    with pytest.raises(ParameterError, match=message):
        sensitivity(default_scenario(), **kwargs)


def test_implausible_input_warns_as_analyze_does():
    from railstoch import PlausibilityWarning

    with pytest.warns(PlausibilityWarning, match="`speeds` = 160 \\[m/s\\] is outside the plausible range"):
        sensitivity(default_scenario(), [160.0])


def test_kept_checks_still_warn_and_refuse_on_every_call():
    # What depends on the scenario alone is kept per Scenario object (its plausibility messages,
    # the checked speeds): the warning is emitted again on each call, a bad speed refused again,
    # a speed given as True (== 1.0, the same hash) not taken for 1.0.
    import warnings

    from railstoch import PlausibilityWarning

    sc = default_scenario()
    for _ in range(3):
        with warnings.catch_warnings(record=True) as seen:
            warnings.simplefilter("always")
            res = sensitivity(sc, [160.0])
        assert [w.category for w in seen] == [PlausibilityWarning]
        res.speeds[0] = 0.0  # the result's own array: the kept speeds stay as they were
        with pytest.raises(ParameterError, match="`speeds` must be <= 200"):
            sensitivity(sc, [500.0])
    sensitivity(sc, [1.0])
    with pytest.raises(ParameterError, match="`speeds`"):
        sensitivity(sc, (True,))
    with pytest.warns(PlausibilityWarning):
        assert sensitivity(sc, [160.0]).speeds.tolist() == [160.0]
    # The kept messages of the sections and that of the speeds' range formed anew: those of
    # scenario_plausibility, for plausible and implausible sections and speeds.
    from railstoch.parameters import scenario_plausibility

    module = importlib.import_module("railstoch.sensitivity")
    odd = sc.replace(vehicle=dataclasses.replace(sc.vehicle, sprung_mass=4e5))
    for scenario in (sc, odd):
        for speeds in ([30.0], [0.6, 160.0], [120.0, 20.0]):
            speeds = np.array(speeds)
            assert list(module._prepare(scenario).messages(speeds)) == scenario_plausibility(scenario, speeds)


def test_zero_valued_parameter_has_a_derivative_and_zero_elasticity():
    # Under ideal torque control γ = 0: e = 0 by definition, ∂σ/∂γ is what to read.
    sc = default_scenario()
    sc = sc.replace(drive=dataclasses.replace(sc.drive, motor_torque_slope=0.0))
    res = sensitivity(sc, [30.0])
    j = res.parameters.index("drive.motor_torque_slope")
    assert res.elasticity["M"][0, j] == 0.0
    h = 1.0  # [N m s/rad]: γ enters the matrices linearly, σ is smooth on this scale (|γ| ~ 1e3 typical)
    fd = _central(sc, 30.0, "M", "drive.motor_torque_slope", 0.0, h)
    fd2 = _central(sc, 30.0, "M", "drive.motor_torque_slope", 0.0, 2 * h)
    # Agreement to the FD's own truncation estimate |D(2h) - D(h)|/3, with a factor 3 margin and the
    # rounding 1e-13 σ / h of two covariance solves.
    bound = 3 * (abs(fd2 - fd) / 3 + 1e-13 * res.sigma["M"][0] / h)
    assert abs(res.d_sigma["M"][0, j] - fd) <= bound
    assert res.d_sigma["M"][0, j] != 0.0


@pytest.mark.parametrize("make, speed", [(hertz_scenario, 0.5), (hertz_scenario, 150.0), (tbt_scenario, 0.1)])
def test_extreme_speeds_agree_with_the_public_route(make, speed):
    # At 0.1 m/s the TB/T 3352 fit's slowest pole (a triple one, 0.003 rad/s) lies 10⁶ below the
    # vertical modes: the Schur solve alone is then wrong in the first digit, the refinement
    # iterates until its correction stops mattering.
    sc = make()
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        res = sensitivity(sc, [speed])
    sigma, _ = _sigma(sc, speed, "M")
    assert res.sigma["M"][0] == pytest.approx(sigma, rel=1e-11)  # two refined solvers, as above
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        both = sensitivity(sc, [speed, 30.0])  # the batched route
    assert both.sigma["M"][0] == pytest.approx(sigma, rel=1e-11)
    # The elasticities of both routes: the TB/T fit's eigenvectors (condition 1.6e9 and more) send
    # its speeds to the Schur route too, the Hertz cases are diagonalised; 1e-11, as the routes are
    # held to above (observed 2.0e-12 at 0.5 m/s, 2e-13 for TB/T at 0.1 m/s, where its
    # diagonalisation, kept before the eigenvector condition was checked, was 3.0e-10 off).
    np.testing.assert_allclose(both.elasticity["M"][0], res.elasticity["M"][0], rtol=0, atol=1e-11)


@pytest.mark.parametrize("speeds", [[20.0], [10.0, 20.0]])  # the Schur route and the batched one
def test_unstable_drive_is_named(speeds):
    sc = default_scenario().replace(drive=Drive(450.0, 250.0, 3e6, 500.0, 9000.0))
    with pytest.raises(StabilityError, match="the drive model is unstable"):
        sensitivity(sc, speeds)


def test_not_a_scenario():
    with pytest.raises(ParameterError, match="`scenario` must be a Scenario"):
        sensitivity(Track(300.0, 1e8, 1e5))
    assert math.isfinite(sensitivity(default_scenario(), 20.0).sigma["M"][0])  # a scalar speed is one speed


# -- the command line -----------------------------------------------------------------------------------


def _cli(capsys, *argv):
    from railstoch.cli import main

    status = main(list(argv))
    out, err = capsys.readouterr()
    return status, out, err


def test_cli_table_is_ranked_by_magnitude(capsys):
    status, out, err = _cli(capsys, "sensitivity", "--speeds", "30", "--top", "5")
    assert status == 0 and err == ""
    rows = [line.split() for line in out.splitlines() if line.startswith(("vehicle.", "track.", "drive.", "adhesion.",
                                                                           "irregularity.", "speed "))]
    assert len(rows) == 5
    elasticities = [abs(float(r[-2])) for r in rows]
    assert elasticities == sorted(elasticities, reverse=True)
    assert "[N m/rad]" in out and "σ_M = 184.171" in out


def test_cli_json_matches_the_library(capsys):
    status, out, _ = _cli(capsys, "sensitivity", "--json", "--speeds", "20,40")
    assert status == 0
    data = json.loads(out)  # one JSON document
    ref = sensitivity(default_scenario(), [20.0, 40.0])
    assert [r["speed"] for r in data["results"]] == [20.0, 40.0]
    entry = data["results"][1]["sensitivity"]["track.stiffness"]
    j = ref.parameters.index("track.stiffness")
    assert entry["d_sigma_M"] == ref.d_sigma["M"][1, j]  # the same computation, SI units
    assert entry["elasticity"] == ref.elasticity["M"][1, j]
    assert entry["unit"] == "N/m"
    assert data["warnings"] == []


def test_cli_out_writes_the_figures_all_or_nothing(capsys, tmp_path):
    target = tmp_path / "sens"
    status, out, _ = _cli(capsys, "sensitivity", "--speeds", "10:40:10", "--out", str(target))
    assert status == 0 and out
    assert sorted(p.name for p in target.iterdir()) == ["elasticity_speed.png", "tornado.png"]
    # An unstable drive: exit 2, one line, nothing written, nothing on stdout.
    path = tmp_path / "rising.toml"
    from railstoch.scenario import DEFAULT_SCENARIO_TOML

    path.write_text(DEFAULT_SCENARIO_TOML.replace("motor_torque_slope = -2000.0", "motor_torque_slope = 9000.0"),
                    encoding="utf-8")
    status, out, err = _cli(capsys, "sensitivity", str(path), "--out", str(tmp_path / "bad"))
    assert status == 2 and out == "" and len(err.strip().splitlines()) == 1 and "unstable" in err
    assert not (tmp_path / "bad").exists()


@pytest.mark.parametrize("argv, match", [
    (["--speeds", "0,10"], r"`speeds` must be > 0 \[m/s\]"),
    (["--top", "0"], r"`top` must be an integer >= 1 \[parameters\], got 0"),
    (["--k", "-1"], r"`k` must be > 0"),
])
def test_cli_user_errors_exit_2(capsys, argv, match):
    status, out, err = _cli(capsys, "sensitivity", *argv)
    assert status == 2 and out == ""
    assert re.search(match, err) and len(err.strip().splitlines()) == 1


def test_bogie_physics_and_errors():
    sc = default_scenario()
    bo = Bogie(2, 2.6, 3000.0, 2500.0, 1.2e6, 3.0e4)
    res = sensitivity(sc, [25.0], outputs=("M_1", "M_2"), bogie=bo)
    a, mu = res.parameters.index("irregularity.amplitude"), res.parameters.index("adhesion.adhesion_coefficient")
    for y in ("M_1", "M_2"):
        # σ ∝ √K and σ_M ∝ μ0 hold for the bogie too; the matrices' complex steps are exact, the
        # rounding of the delayed sums (four forms, each a refined solve, ~2e-12 seen) remains:
        # 1e-11 with margin.
        assert res.elasticity[y][0, a] == pytest.approx(0.5, abs=1e-11)
        assert res.elasticity[y][0, mu] == pytest.approx(1.0, abs=1e-11)
    assert res.elasticity_dynamic_factor[0, mu] == pytest.approx(0.0, abs=1e-11)  # d from M_1
    with pytest.raises(ParameterError, match="`bogie` must be a railstoch Bogie"):
        sensitivity(sc, [25.0], bogie="two")


def test_complex_pair_of_corners_is_one_parameter():
    # The TB/T 3352 fit has a triple pole at the 200 m band edge; the roots of its expanded
    # polynomial split it (here into a real corner and a conjugate pair, whose modulus scales
    # both of its corners).
    import math as _math

    from railstoch import tbt3352_spectrum

    sc = default_scenario().replace(irregularity=tbt3352_spectrum())
    spec = _factored(sc.irregularity)
    assert sum(map(len, spec.poles)) == 5
    res = sensitivity(sc, [60.0])
    names = [n for n in res.parameters if n.startswith("irregularity.") or n == "speed"]
    _check_against_central_differences(sc, 60.0, "M", res, only=names)
    e = res.elasticity["M"][0]
    # The three nearly equal corners weigh the same each (to the split of the roots, ~1e-5).
    edge = [(e[res.parameters.index(f"irregularity.pole_{i}")] / len(g))
            for i, g in enumerate(spec.poles, 1) if abs(abs(g[0]) - 2 * _math.pi / 200) < 1e-4]
    assert len(edge) >= 2
    np.testing.assert_allclose(edge, edge[0], rtol=1e-4)


def test_bogie_json_names_and_ranking():
    res = sensitivity(hertz_scenario(), [25.0], outputs=("M_2", "T_1"), bogie=Bogie(2, 2.6, 3000.0, 2500.0,
                                                                                     1.2e6, 3.0e4))
    row = res.as_dicts()[0]
    assert "M_2" not in row  # the σ keys are sigma_<signal>, as in every output
    assert "sigma_M_2" in row and "sigma_T_1" in row
    entry = row["sensitivity"]["bogie.frame_mass"]
    assert {"d_sigma_M_2", "d_sigma_T_1", "elasticity_T_1"} <= set(entry)
    assert res.ranked(0)[0] == res.ranked(0, "M_2")[0]


# -- wheel unloading, as analyze() warns of it ----------------------------------------------------------


def test_wheel_unloading_is_warned_of_as_analyze_does(capsys, tmp_path):
    # Hertz contact (2.8e9 N/m), German high spectrum: 3σ_T/T0 = 1.81 at 150 m/s, 0.22 at 30 m/s.
    # σ_T comes from the same state covariance as the outputs' σ, the one-speed and the several-speed
    # route alike: the ratio is analyze()'s to the rounding of two refined variances (1e-12).
    import warnings

    from railstoch import UnloadingWarning

    sc = hertz_scenario().replace(track=dataclasses.replace(hertz_scenario().track, contact_stiffness=2.8e9))
    with pytest.warns(UnloadingWarning):
        ref = [r.unloading_ratio for r in analyze(sc, [30.0, 150.0])]
    for speeds, outputs in (([150.0], ("M",)), ([30.0, 150.0], ("M",)), ([30.0, 150.0], ("M", "T"))):
        with pytest.warns(UnloadingWarning, match=r"3σ_T reaches the static wheelset load .* at 150 \[m/s\]"):
            res = sensitivity(sc, speeds, outputs=outputs)
        np.testing.assert_allclose(res.unloading_ratio, ref[-len(speeds):], rtol=1e-12)
        assert res.outputs == outputs  # (σ_T is not made an output)
    with warnings.catch_warnings():
        warnings.simplefilter("error", UnloadingWarning)
        assert sensitivity(sc, [30.0]).unloading_ratio[0] < 1  # no warning below the load
    assert sensitivity(default_scenario(), [30.0]).unloading_ratio is None  # rigid contact: σ_T infinite
    path = tmp_path / "hertz.toml"
    from railstoch.scenario import DEFAULT_SCENARIO_TOML

    path.write_text(DEFAULT_SCENARIO_TOML.replace("# contact_stiffness = 1.4e9 ", "contact_stiffness = 2.8e9 "),
                    encoding="utf-8")
    status, out, err = _cli(capsys, "sensitivity", str(path), "--speeds", "30,150", "--json")
    assert status == 0
    assert [m for m in json.loads(out)["warnings"] if "the wheel unloads" in m]
    assert "warning: 3σ_T reaches" in err


def test_elasticity_figure_draws_the_speeds_in_ascending_order():
    from railstoch.cli.sensitivity import speed_figure

    fig = speed_figure(sensitivity(default_scenario(), [40.0, 5.0, 20.0, 10.0]))
    for ax in fig.axes:
        for line in ax.lines:
            x = np.asarray(line.get_xdata(), dtype=float)
            if x.size > 2:  # (not the zero line)
                assert (np.diff(x) > 0).all()
    import matplotlib.pyplot as plt

    plt.close(fig)


def test_white_noise_refusal_names_its_cause():
    # Rigid contact: the wheel force's feedthrough; with Hertz contact, under a spectrum falling as
    # Ω⁻² only (no corner pair above it), du has one too, which is not the contact's doing.
    with pytest.raises(ParameterError, match="with rigid contact the wheel force does"):
        sensitivity(default_scenario(), [30.0], outputs=("T",))
    sc = hertz_scenario().replace(irregularity=RationalSpectrum((1e-7,), (0.01, 1.0), name="omega2"))
    with pytest.raises(ParameterError, match=r"'du' is infinite .*spectrum falls too slowly") as info:
        sensitivity(sc, [30.0], outputs=("M", "du"))
    assert "rigid contact" not in str(info.value)
