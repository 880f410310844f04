"""Creep-force laws: the laws themselves, their optimum, operating point and linearisation, and
the drive model built from them (per speed, with creep relaxation, in the fast study engine)."""

import dataclasses
import math
import warnings

import numpy as np
import pytest
import scipy.optimize

import railstoch as rs
from railstoch import adhesion as laws
from railstoch.cli import main
from railstoch.report import bode_figure
from railstoch.scenario import DEFAULT_SCENARIO_TOML

SPEEDS = (10.0, 25.0, 40.0)

#: Kalker's f11 ≈ 18 MN per wheel (domain notes), k_x = 2 f11 for the wheelset [N].
KX = 3.6e7


def law(**changes):
    base = rs.default_scenario().adhesion
    return dataclasses.replace(base, **changes)


def laws_under_test():
    """One adhesion of each law, with a utilised adhesion below every optimum."""
    return {
        "constant": law(),
        "kalker": law(law="kalker", creep_stiffness=KX),
        "polach_dry": law(law="polach", preset="polach_dry", creep_stiffness=KX, adhesion_coefficient=0.3),
        "polach_wet": law(law="polach", preset="polach_wet", creep_stiffness=KX, adhesion_coefficient=0.12),
        # C = 3 G c11/(8a) (Kalker's linear limit of Polach's law, with the steel shear modulus
        # G = 8.4e10 Pa and c11 ≈ 4 for a/b ≈ 1.2) with one wheel's semi-axes a = 6, b = 5 mm.
        "polach_contact": law(law="polach", preset="polach_dry", contact_shear_stiffness=2.1e13,
                              contact_semi_axis_a=6e-3, contact_semi_axis_b=5e-3, adhesion_coefficient=0.25),
    }


def sigma_m(scenario, speed):
    return rs.covariance(rs.track_vehicle_system(scenario, speed, outputs=["M"])).std("M")


# -- the laws -------------------------------------------------------------------------------------


@pytest.mark.parametrize("name", list(laws_under_test()))
def test_slope_and_load_sensitivity_are_the_derivatives_of_the_law(name):
    # Central differences of the full law at the operating point, steps 1e-5 of w0 and T0:
    # truncation (h/x)² ≈ 1e-10 relative (the law varies on the scale of w0 or slower) and
    # rounding ε/(h/x) ≈ 2e-11, so the derivatives must agree to well within 1e-6.
    a = laws_under_test()[name]
    t0 = a.static_wheel_load
    for v in SPEEDS:
        w0 = float(laws.operating_point(a, v))
        slope, sens = (float(x) for x in laws.linearisation(a, v))
        hw, ht = 1e-5 * w0, 1e-5 * t0
        fd_slope = float(rs.creep_force(a, w0 + hw, t0, v) - rs.creep_force(a, w0 - hw, t0, v)) / (2 * hw)
        fd_sens = float(rs.creep_force(a, w0, t0 + ht, v) - rs.creep_force(a, w0, t0 - ht, v)) / (2 * ht)
        assert slope == pytest.approx(fd_slope, rel=1e-6)
        assert sens == pytest.approx(fd_sens, rel=1e-6)


@pytest.mark.parametrize("name", list(laws_under_test()))
def test_operating_point_carries_the_tractive_effort(name):
    # F(w0, T0, v) = μ0 T0: Newton's iteration ends with steps of a few ulp of w0, and the
    # law is Lipschitz there with w0 ∂F/∂w / F ≤ 1, so 1e-12 relative is generous.
    a = laws_under_test()[name]
    for v in SPEEDS:
        w0 = laws.operating_point(a, v)
        assert float(rs.creep_force(a, w0, a.static_wheel_load, v)) == pytest.approx(
            a.adhesion_coefficient * a.static_wheel_load, rel=1e-12)


def test_an_effort_not_reached_below_the_searched_slip_is_refused_not_returned_at_its_end():
    # Polach's law without falling friction (B = 0, A = 1) and k_S < k_A has no maximum: F rises
    # towards μ_s T. An effort within 1e-4 of that limit needs an ever larger slip (the approach
    # goes as 1/w): at 10 m/s it lies at w0 ≈ 224 m/s, a true root; at 100 m/s beyond the 1000 m/s
    # the search covers, where the operating point used to be returned as 1000 with F 1.2e-4 short.
    a = law(law="polach", static_friction=0.3, friction_ratio=1.0, friction_decay=0.0, adhesion_reduction=1.0,
            slip_reduction=0.4, creep_stiffness=KX, adhesion_coefficient=0.3 * 0.9999)
    w0 = float(laws.operating_point(a, 10.0))
    assert w0 < 1e3
    # A root: F(w0) = μ0 T0 to rounding (as the test above).
    assert float(rs.creep_force(a, w0, a.static_wheel_load, 10.0)) == pytest.approx(
        a.adhesion_coefficient * a.static_wheel_load, rel=1e-12)
    with pytest.raises(rs.ParameterError, match=r"`speed` 100 \[m/s\].*not reached below a slip velocity of 1000"):
        laws.operating_point(a, [10.0, 100.0])
    with pytest.raises(rs.ParameterError, match="not reached"):
        rs.sensitivity(rs.default_scenario().replace(adhesion=a), [100.0])


def test_constant_law_linearisation_is_the_papers_exactly():
    # Bit-identical: the drive model of the paper's law must not move any built-in figure.
    a = law()
    slope, sens = laws.linearisation(a, [10.0, 40.0])
    assert slope.tolist() == [a.static_wheel_load * a.creep_slope] * 2
    assert sens.tolist() == [a.adhesion_coefficient] * 2
    d, r = rs.default_scenario().drive, rs.default_scenario().vehicle.wheel_radius
    args = (d.motor_inertia, d.wheelset_inertia, d.shaft_stiffness, d.shaft_damping, d.motor_torque_slope,
            a.adhesion_coefficient, a.static_wheel_load, a.creep_slope, r)
    plain = rs.drive.drive_matrices(*args)
    explicit = rs.drive.drive_matrices(*args, slope=float(slope[0]), sensitivity=float(sens[0]))
    for key in ("mass", "damping", "stiffness", "input_matrix", "cq", "cv", "ca", "feedthrough"):
        assert np.array_equal(plain[key], explicit[key]), key


def test_no_force_without_contact_and_the_law_is_odd_in_the_slip():
    for a in laws_under_test().values():
        assert rs.creep_force(a, 0.05, [0.0, -1e4], 20.0).tolist() == [0.0, 0.0]  # no tension
        f = rs.creep_force(a, np.array([0.05, -0.05]), a.static_wheel_load, 20.0)
        assert f[0] > 0 and f[1] == -f[0]  # braking is traction mirrored


def test_polach_optimum_is_where_the_formula_puts_it():
    # With constant friction (B = 0) and k_S = 0 the law is (2Tμ/π) k_A ε/(1 + (k_A ε)²):
    # its maximum is at k_A ε = 1, F_max = μ_s T/π, and ε = (4π/3) K_c (w/v)/(T0 μ_s) gives
    # w_opt = 3 v T0 μ_s/(4π K_c k_A). Newton's iteration on the sign of the complex-step
    # derivative locates the zero to a few ulp (the derivative has no cancellation), so
    # 1e-10 relative leaves a wide margin.
    a = law(law="polach", creep_stiffness=KX, static_friction=0.4, friction_ratio=0.4, friction_decay=0.0,
            adhesion_reduction=0.7, slip_reduction=0.0, adhesion_coefficient=0.05)
    kc = 3 * KX / 16
    for v in SPEEDS:
        w_opt, f_max = laws.adhesion_optimum(a, a.static_wheel_load, v)
        expected = 3 * v * a.static_wheel_load * 0.4 / (4 * math.pi * kc * 0.7)
        assert float(w_opt) == pytest.approx(expected, rel=1e-10)
        assert float(f_max) == pytest.approx(0.4 * a.static_wheel_load / math.pi, rel=1e-12)


@pytest.mark.parametrize("name", ["polach_dry", "polach_wet", "polach_contact"])
def test_polach_optimum_with_falling_friction_is_the_maximum_of_the_curve(name):
    # Independent search: scipy's bounded Brent search for the maximum of F(w); it locates
    # an optimum to about √ε relative in w (the curve is flat there), so 1e-6 in w, and
    # F_max to 1e-12 (quadratic in the error of w).
    a = laws_under_test()[name]
    for v in SPEEDS:
        w_opt, f_max = (float(x) for x in laws.adhesion_optimum(a, a.static_wheel_load, v))
        res = scipy.optimize.minimize_scalar(lambda w: -float(rs.creep_force(a, w, a.static_wheel_load, v)),
                                             bounds=(0.2 * w_opt, 5 * w_opt), method="bounded",
                                             options={"xatol": 1e-12})
        assert w_opt == pytest.approx(res.x, rel=1e-6)
        assert f_max == pytest.approx(-res.fun, rel=1e-12)
        # and the optimum falls with speed for falling friction (more slip velocity per creepage)
    optima = laws.adhesion_optimum(a, a.static_wheel_load, np.array(SPEEDS))[1]
    assert np.all(np.diff(optima) < 0)


# -- the solver: Newton's iteration against the former bisection -------------------------------------

EPS = float(np.finfo(float).eps)

#: Rounding of one evaluation of Polach's law, relative to the magnitude of its terms [-]: about
#: 25 operations (exp, arctan, products, quotients), each rounded to ε/2, on terms of one sign
#: (no cancellation inside F), bound 12 ε; 3 ε is what the band of sign changes of F − μ0T0
#: around the operating point measures.
LAW_ROUNDING = 12 * EPS


def bisected_optimum(a, v):
    """The former solver (kept here as the reference): the first fall of the complex-step slope
    on the log grid, then 60 bisections of its sign in log w; inf where F does not fall."""
    t0 = np.full(v.shape, a.static_wheel_load)
    grid = np.log(np.logspace(np.log10(1e-12), np.log10(1e3), 91))
    falls = ~(laws._slope(a, np.exp(grid)[None, :], t0[:, None], v[:, None]) > 0)
    found = falls.any(axis=1)
    first = np.where(found, falls.argmax(axis=1), 1)
    lo, hi = grid[np.maximum(first - 1, 0)], grid[first]
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        up = laws._slope(a, np.exp(mid), t0, v) > 0
        lo, hi = np.where(up, mid, lo), np.where(up, hi, mid)
    return np.where(found, np.exp(0.5 * (lo + hi)), np.inf)


def bisected_operating_point(a, v):
    """The former operating point: 60 bisections of the sign of F − μ0T0 in log w on
    [1e-12 m/s, w_opt] (w_opt = 1000 m/s where F does not fall)."""
    t0 = np.full(v.shape, a.static_wheel_load)
    w_opt = bisected_optimum(a, v)
    lo, hi = np.full(v.shape, np.log(1e-12)), np.log(np.where(np.isfinite(w_opt), w_opt, 1e3))
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        below = laws._force(a, np.exp(mid), t0, v) < a.adhesion_coefficient * a.static_wheel_load
        lo, hi = np.where(below, mid, lo), np.where(below, hi, mid)
    return np.exp(0.5 * (lo + hi))


def near_the_optimum(a, share):
    """``a`` with the tractive effort at ``share`` of the least utilisable adhesion over 5–100 m/s."""
    _, f_max = laws.adhesion_optimum(a, a.static_wheel_load, np.geomspace(5.0, 100.0, 40))
    return dataclasses.replace(a, adhesion_coefficient=float(share * f_max.min() / a.static_wheel_load))


SOLVER_LAWS = {name: a for name, a in laws_under_test().items() if name.startswith("polach")}
SOLVER_LAWS |= {f"{name} at {share:g} of the optimum": near_the_optimum(a, share)
                for name, a in list(SOLVER_LAWS.items())[:2] for share in (0.99, 0.9999)}


def operating_point_band(a, v, w0, w_old):
    """How far apart two points of the band where the computed F − μ0T0 changes sign can be, in
    ln w. Near the root the difference is known only to δF = LAW_ROUNDING·μ0T0, so its sign can
    change anywhere within δF/(w ∂F/∂w) of the exact root in ln w; the bisection's result, a point
    of ln w, carries the spacing of ln w, and w itself (from exp) one rounding: 2 δF/(w ∂F/∂w) +
    2 spacing(ln w) + 2ε (ε/0.09 ≈ 11 ε in ln w where the slope has fallen to 9 % of F/w, 2–4 ε
    elsewhere)."""
    t0 = np.full(np.shape(v), a.static_wheel_load)
    elasticity = w0 * laws._slope(a, w0, t0, v) / (a.adhesion_coefficient * a.static_wheel_load)
    return 2 * LAW_ROUNDING / elasticity + 2 * np.spacing(np.abs(np.log(w_old))) + 2 * EPS


def optimum_band(a, v, w_opt, w_old):
    """As :func:`operating_point_band` for the zero of the slope F' = (2T/π)(μ'Σ + μΣ'ε'), whose
    terms cancel at the optimum: the computed slope is known to LAW_ROUNDING times the sum of the
    magnitudes of its terms (with the rounding of k_A(1 − q²) taken as k_A(1 + q²)), so its zero to
    that over w |F''| in ln w (F'' by a complex step of the written-out slope)."""
    t0 = np.full(np.shape(v), a.static_wheel_load)
    falling = (1 - a.friction_ratio) * np.exp(-a.friction_decay * w_opt)
    mu = a.static_friction * (falling + a.friction_ratio)
    dmu = a.static_friction * a.friction_decay * falling  # |μ'| [s/m]
    c = (4 * math.pi / 3) * laws.contact_factor(a) / a.static_wheel_load
    eps = c * w_opt / (v * mu)
    deps = c / (v * mu) * (1 + w_opt * dmu / mu)
    ka, ks = a.adhesion_reduction, a.slip_reduction
    q = ka * eps
    magnitude = (2 * t0 / math.pi) * (dmu * (q / (1 + q**2) + np.arctan(ks * eps))
                                      + mu * deps * (ka / (1 + q**2) + ks / (1 + (ks * eps) ** 2)))
    curvature = np.abs(laws._curvature(a, w_opt, t0, v))
    return 2 * LAW_ROUNDING * magnitude / (w_opt * curvature) + 2 * np.spacing(np.abs(np.log(w_old))) + 2 * EPS


@pytest.mark.parametrize("name", list(SOLVER_LAWS))
def test_newtons_operating_point_is_the_bisections_root_to_rounding(name):
    # Both solvers end where the computed F(w) − μ0T0 changes sign: they agree to the band of
    # operating_point_band (measured: at most a fifth of it).
    a = SOLVER_LAWS[name]
    v = np.geomspace(5.0, 100.0, 40)
    new, old = laws.operating_point(a, v), bisected_operating_point(a, v)
    assert np.all(np.abs(np.log(new / old)) <= operating_point_band(a, v, new, old))


@pytest.mark.parametrize("name", list(SOLVER_LAWS)[:3])
def test_newtons_optimum_is_the_bisections_root_to_rounding(name):
    a = SOLVER_LAWS[name]
    v = np.geomspace(5.0, 100.0, 40)
    new, _ = laws.adhesion_optimum(a, a.static_wheel_load, v)
    old = bisected_optimum(a, v)
    assert np.all(np.abs(np.log(new / old)) <= optimum_band(a, v, new, old))


def test_newton_and_the_bisection_agree_over_random_polach_laws():
    # Seeded random laws (constant friction B = 0 and k_S = 0 among them, where the slope's zero is
    # that of k_A(1 − q²) alone), speeds 0.5–150 m/s, the effort at 5 %–99.9 % of the utilisable
    # adhesion: both roots within their bands (measured over 300 such laws: a fifth of either band).
    rng = np.random.default_rng(2005)
    base = rs.default_scenario().adhesion
    v = np.geomspace(0.5, 150.0, 15)
    for _ in range(40):
        a = dataclasses.replace(
            base, law="polach", creep_stiffness=float(10 ** rng.uniform(6.5, 8.0)),
            static_friction=float(rng.uniform(0.2, 0.6)), friction_ratio=float(rng.uniform(0.1, 1.0)),
            friction_decay=float(rng.choice([0.0, rng.uniform(0.0, 1.0)])),
            adhesion_reduction=(ka := float(rng.uniform(0.05, 1.0))),
            slip_reduction=float(rng.choice([0.0, rng.uniform(0.0, ka)])),  # Polach: 0 <= k_S <= k_A
            adhesion_coefficient=0.05)
        w_opt, f_max = laws.adhesion_optimum(a, a.static_wheel_load, v)
        found = np.isfinite(w_opt)  # (no optimum where the friction does not fall and k_S > 0)
        old = bisected_optimum(a, v)
        assert np.array_equal(np.isfinite(old), found)
        w_opt, old = w_opt[found], old[found]
        assert np.all(np.abs(np.log(w_opt / old)) <= optimum_band(a, v[found], w_opt, old))
        mu0 = min(rng.uniform(0.05, 0.999) * f_max.min() / a.static_wheel_load, 0.999 * a.static_friction)
        a = dataclasses.replace(a, adhesion_coefficient=float(mu0))
        new, old = laws.operating_point(a, v), bisected_operating_point(a, v)
        assert np.all(np.abs(np.log(new / old)) <= operating_point_band(a, v, new, old))


def test_the_effort_near_the_optimum_takes_the_optimum_as_the_brackets_end():
    # At 99.99 % of the utilisable adhesion the grid's points all lie below the effort or past the
    # optimum at some speeds: the bracket then ends at the optimum itself, and the operating point
    # still carries the effort (to the band of the test above: δF/μ0T0 = LAW_ROUNDING, times a
    # margin of 10 for the slope's collapse there).
    a = SOLVER_LAWS["polach_dry at 0.9999 of the optimum"]
    v = np.geomspace(5.0, 100.0, 40)
    grid, force, slope = laws._on_grid(a, v)
    effort = a.adhesion_coefficient * a.static_wheel_load
    on_rising_grid = ((force >= effort) & np.cumprod(slope > 0, axis=1, dtype=bool)).any(axis=1)
    assert not on_rising_grid.all()  # the case this test is about occurs
    w0 = laws.operating_point(a, v)
    w_opt, _ = laws.adhesion_optimum(a, a.static_wheel_load, v)
    assert np.all(w0 < w_opt)
    assert np.all(np.abs(rs.creep_force(a, w0, a.static_wheel_load, v) / effort - 1) <= 10 * LAW_ROUNDING)


def test_the_safeguard_keeps_newtons_iteration_in_its_bracket():
    # f(w) = arctan(ln w − 2), root e²: Newton's first step from w = 900 (ln w − 2 = 4.8,
    # f/f' = arctan(4.8)·w·(1 + 4.8²) = 3.0e4) lands at w < 0, outside the bracket (and outside
    # the domain of ln): only the bisection can continue. From w = 1e-3 plain steps converge. Both
    # must end at e² to the stopping test (4 ulp of w), with the rounding of ln and exp: 8 ε.
    f = lambda w: np.arctan(np.log(w) - 2.0)  # noqa: E731
    df = lambda w: 1.0 / (w * (1.0 + (np.log(w) - 2.0) ** 2))  # noqa: E731
    root = laws._newton(f, df, np.array([1e-12, 1e-12]), np.array([1e3, 1e3]), np.array([1e-3, 900.0]))
    assert np.all(np.abs(root / math.exp(2.0) - 1) <= 8 * EPS)


def test_laws_without_optimum():
    for a in (law(), law(law="kalker", creep_stiffness=KX)):
        assert [x.tolist() for x in laws.adhesion_optimum(a, 2e5, [10.0, 20.0])] == [[math.inf] * 2] * 2


def test_effort_beyond_the_optimum_names_the_speed_and_the_optimum():
    a = law(law="polach", preset="polach_wet", creep_stiffness=KX, adhesion_coefficient=0.25)
    with pytest.raises(rs.ParameterError, match=r"at `speed` 10 \[m/s\] the tractive effort .* beyond the "
                                                r"adhesion optimum F_max = .* \[N\]"):
        laws.operating_point(a, [10.0, 20.0])


def test_kalker_matches_the_constant_law_where_its_slope_is_t0_beta_and_falls_as_one_over_v():
    # k_x/v* = T0 β at v* = 20 m/s: the drive models are the same matrices up to the rounding
    # of k_x/v (one ulp), so σ_M agrees to 1e-12 there; at the other speeds the Kalker drive
    # is the constant-law drive with β = k_x/(v T0), the 1/v trend, to the same 1e-12.
    sc = rs.default_scenario()
    a = sc.adhesion
    kalker = sc.replace(adhesion=law(law="kalker", creep_stiffness=a.static_wheel_load * a.creep_slope * 20.0))
    assert sigma_m(kalker, 20.0) == pytest.approx(sigma_m(sc, 20.0), rel=1e-12)
    for v in (10.0, 30.0, 40.0):
        beta_v = kalker.adhesion.creep_stiffness / (v * a.static_wheel_load)
        same = sc.replace(adhesion=dataclasses.replace(a, creep_slope=beta_v))
        assert sigma_m(kalker, v) == pytest.approx(sigma_m(same, v), rel=1e-12)
    # σ_M rises where the slope falls: lower than the constant law below v*, higher above
    assert sigma_m(kalker, 10.0) < sigma_m(sc, 10.0) and sigma_m(kalker, 40.0) > sigma_m(sc, 40.0)


def test_kalker_law_reproduces_the_figures_quoted_in_the_limitations():
    # docs/limitations.md: with f11 ≈ 18 MN per wheel σ_M = 7.0, 34.9, 86.7, 162.2 N m at
    # 10…40 m/s (printed to 0.1 N m: agreement to half a unit of the last printed digit).
    sc = rs.default_scenario().replace(adhesion=law(law="kalker", creep_stiffness=KX))
    for v, quoted in zip((10.0, 20.0, 30.0, 40.0), (7.0, 34.9, 86.7, 162.2)):
        assert abs(sigma_m(sc, v) - quoted) <= 0.05


# -- creep relaxation ----------------------------------------------------------------------------


def test_relaxation_length_to_zero_recovers_the_law_without_relaxation():
    # The lag changes σ_M by c·τ + O(τ²) (τ = L/v). Richardson: 2σ(L) − σ(2L) removes the
    # linear term; at L = 1e-5 m the O(τ²) rest is ~(5e-7)² relative, far below 1e-9. And the
    # drive built directly with τ = 5e-10 s (L = 1e-8 m at 20 m/s, below the admissible
    # 1 μm) is within c·τ ≈ 5e-10 of it: to 1e-9.
    sc = rs.default_scenario()
    base = sigma_m(sc, 20.0)
    lagged = [sigma_m(sc.replace(adhesion=law(relaxation_length=L)), 20.0) for L in (1e-5, 2e-5)]
    assert 2 * lagged[0] - lagged[1] == pytest.approx(base, rel=1e-9)
    assert lagged[0] != base  # the lag is in the model
    d, a, r = sc.drive, sc.adhesion, sc.vehicle.wheel_radius
    data = rs.drive.drive_matrices(d.motor_inertia, d.wheelset_inertia, d.shaft_stiffness, d.shaft_damping,
                                   d.motor_torque_slope, a.adhesion_coefficient, a.static_wheel_load,
                                   a.creep_slope, r, relaxation_time=5e-10)
    drive = rs.to_statespace(rs.MechanicalModel.from_matrices("drive", data))
    short = rs.covariance(rs.track_vehicle_system(sc, 20.0, drive=drive, outputs=["M"])).std("M")
    assert short == pytest.approx(base, rel=1e-9)


def test_relaxation_lyapunov_against_quadrature():
    # The same variance by quadrature of the PSD (scipy quad at rtol 1e-10 between the
    # pole breakpoints): agreement to 1e-8, with the lag of the order of the torsional mode.
    sc = rs.default_scenario().replace(
        adhesion=law(law="polach", preset="polach_dry", creep_stiffness=KX, adhesion_coefficient=0.3,
                     relaxation_length=0.05))
    for v in (10.0, 30.0):
        system = rs.track_vehicle_system(sc, v, outputs=["M", "F_k"])
        cov = rs.covariance(system)
        for y in ("M", "F_k"):
            assert cov.variance(y) == pytest.approx(rs.output_variance_by_quadrature(system, y), rel=1e-8)


def test_relaxation_is_one_more_state_and_lags_the_creep_force():
    sc = rs.default_scenario().replace(adhesion=law(relaxation_length=0.02))
    drive = rs.drive_model(sc.drive, sc.adhesion, sc.vehicle.wheel_radius, speed=20.0)
    assert drive.state_labels == ["twist", "dtwist", "omega_k", "creep_force"]
    assert np.all(drive.poles().real < 0)
    # F_k has no direct path from T any more (the contact force cannot jump): D = 0
    assert drive.D[drive.output_labels.index("F_k"), 0] == 0.0
    with pytest.raises(rs.ParameterError, match=r"depends on the running speed: give `speed` \[m/s\]"):
        rs.drive_model(sc.drive, sc.adhesion, sc.vehicle.wheel_radius)


# -- the fast study engine ---------------------------------------------------------------------


@pytest.mark.parametrize("name", ["kalker", "polach_dry"])
@pytest.mark.parametrize("length", [None, 0.02])
def test_study_engine_follows_the_speed_dependent_drive(name, length):
    # The fast route against the exact per-case route: the engine solves a case again
    # exactly where its error estimate exceeds 1e-8 (study.FAST_RTOL), and the exact route is
    # good to ~2e-9, so both agree to 1e-8 whichever answered.
    sc = rs.default_scenario().replace(adhesion=dataclasses.replace(laws_under_test()[name],
                                                                    relaxation_length=length))
    speeds = np.array([5.0, 12.0, 20.0, 33.0, 40.0])
    res = rs.evaluate(sc, {"speed": speeds}, outputs=["M", "F_k"])
    for i, v in enumerate(speeds):
        cov = rs.covariance(rs.track_vehicle_system(sc, v, outputs=["M", "F_k"]))
        assert res["sigma_M"][i] == pytest.approx(cov.std("M"), rel=1e-8)
        if length is not None:  # without the lag F_k has a white-noise part (rigid contact)
            assert res["sigma_F_k"][i] == pytest.approx(cov.std("F_k"), rel=1e-8)


def test_study_engine_varies_a_law_parameter():
    sc = rs.default_scenario().replace(adhesion=laws_under_test()["polach_dry"])
    values = [2e7, 3.6e7, 5e7]
    res = rs.evaluate(sc, {"speed": 20.0, "adhesion.creep_stiffness": values})
    for value, sigma in zip(values, res["sigma_M"]):
        case = sc.replace(adhesion=dataclasses.replace(sc.adhesion, creep_stiffness=value))
        assert sigma == pytest.approx(sigma_m(case, 20.0), rel=1e-8)  # as above
    assert "adhesion.law" not in rs.study_fields()  # a name is not a number to vary


def test_study_engine_refuses_the_papers_creep_slope_under_another_law():
    # β has no part in the Kalker or Polach drive: varying it would give a flat, wrong curve
    for name in ("kalker", "polach_dry"):
        sc = rs.default_scenario().replace(adhesion=laws_under_test()[name])
        assert sc.adhesion.creep_slope == 2.0  # the default's β is still on the object, unused
        assert "adhesion.creep_slope" not in rs.study_fields(sc)
        with pytest.raises(rs.ParameterError, match=r"`adhesion.creep_slope` \[s/m\] is a parameter of law "
                                                     r"'constant' only, got law '(kalker|polach)'"):
            rs.evaluate(sc, {"speed": [20.0], "adhesion.creep_slope": [1.0, 3.0]})
        with pytest.raises(rs.ParameterError, match=r"`adhesion.creep_slope` \[s/m\] is a parameter of law"):
            rs.sweep(sc, [20.0], {"adhesion.creep_slope": [1.0, 3.0]})
    assert "adhesion.creep_slope" in rs.study_fields(rs.default_scenario())  # the paper's law varies it


def test_study_engine_varies_the_relaxation_length():
    sc = rs.default_scenario()
    lagged = sc.replace(adhesion=dataclasses.replace(sc.adhesion, relaxation_length=0.01))
    lengths = [0.005, 0.02, 0.05]
    res = rs.evaluate(lagged, {"speed": [10.0, 20.0, 40.0], "adhesion.relaxation_length": lengths})
    for (v, length), sigma in zip(zip([10.0, 20.0, 40.0], lengths), res["sigma_M"]):
        case = sc.replace(adhesion=dataclasses.replace(sc.adhesion, relaxation_length=length))
        assert sigma == pytest.approx(sigma_m(case, v), rel=1e-8)  # as above
        assert sigma != pytest.approx(sigma_m(sc, v), rel=1e-6)  # the lag acted
    # a grid: one parameter set over several speeds, the drive per speed all the same
    grid = rs.sweep(lagged, [10.0, 20.0, 40.0], {"adhesion.relaxation_length": [0.005, 0.02]})
    for v, length, sigma in zip(grid["speed"], grid["adhesion.relaxation_length"], grid["sigma_M"]):
        case = sc.replace(adhesion=dataclasses.replace(sc.adhesion, relaxation_length=float(length)))
        assert sigma == pytest.approx(sigma_m(case, float(v)), rel=1e-8)  # as above
    # a field the scenario leaves unset belongs to another model structure: not a study field
    with pytest.raises(rs.ParameterError, match=r"`adhesion.relaxation_length` \[m\] can only be varied for a "
                                                 r"scenario that sets it \(set \[adhesion\] relaxation_length\)"):
        rs.evaluate(sc, {"speed": [10.0], "adhesion.relaxation_length": [0.01]})


@pytest.mark.parametrize("value, message", [
    ("x", r"`normal_load` must be numbers \[N\], got 'x'"),
    (True, r"`normal_load` must be numbers \[N\], got True"),  # a bool is no load
    ({}, r"`normal_load` must be numbers \[N\], got \{\}"),
    ([1e5, math.nan], r"`normal_load` must be finite \[N\], got nan"),
    (10**400, r"`normal_load` must be finite \[N\]|`normal_load` must be numbers \[N\]"),
])
def test_the_laws_take_their_arrays_through_the_one_shared_check(value, message):
    # The laws' arguments are checked by the shared real_array, keeping their shape (broadcasting).
    with pytest.raises(rs.ParameterError, match=message):
        laws.creep_force(law(), 0.075, value, 20.0)
    from railstoch._validate import real_array

    with pytest.raises(rs.ParameterError, match=message):
        real_array("normal_load", value, "N", keep_shape=True)
    assert laws.creep_force(law(), [[0.075], [0.15]], [1e5, 2e5], 20.0).shape == (2, 2)


# -- scenario files and the command line ---------------------------------------------------------


POLACH_TOML = DEFAULT_SCENARIO_TOML.replace(
    'creep_slope = 2.0                  # β = dμ/d(slip velocity) [s/m]\n'
    'adhesion_coefficient = 0.15',
    'law = "polach"\npreset = "polach_dry"\ncreep_stiffness = 3.6e7\nrelaxation_length = 0.01\n'
    'adhesion_coefficient = 0.3')


def test_scenario_file_chooses_the_law_and_its_preset(tmp_path):
    assert "polach" in POLACH_TOML  # the replacement above took place
    path = tmp_path / "polach.toml"
    path.write_text(POLACH_TOML, encoding="utf-8")
    a = rs.load_scenario(path).adhesion
    assert (a.law, a.static_friction, a.friction_decay, a.slip_reduction) == ("polach", 0.55, 0.6, 0.4)
    assert a.relaxation_length == 0.01
    assert rs.default_scenario().adhesion.law is None  # today's scenarios: the paper's law


# -- a preset changed in a copy: its values follow, the values given stay ---------------------


def polach(preset, **changes):
    """A Polach law of the given preset, μ0 below both optima (wet: 0.229 at 20 m/s)."""
    return law(law="polach", preset=preset, creep_stiffness=KX, adhesion_coefficient=0.12, **changes)


def test_a_copy_with_another_preset_takes_that_presets_values():
    wet = dataclasses.replace(polach("polach_dry"), preset="polach_wet")
    for key, value in laws.ADHESION_PRESETS["polach_wet"].items():
        assert getattr(wet, key) == value, key
    assert wet == polach("polach_wet")  # the very Adhesion built with that preset
    assert sigma_m(rs.default_scenario().replace(adhesion=wet), 20.0) == \
        sigma_m(rs.default_scenario().replace(adhesion=polach("polach_wet")), 20.0)  # same numbers: same σ


def test_values_given_explicitly_win_over_the_preset_in_a_copy():
    given = polach("polach_dry", friction_decay=0.5)
    wet = dataclasses.replace(given, preset="polach_wet")
    assert wet.friction_decay == 0.5  # given: kept
    assert (wet.static_friction, wet.adhesion_reduction) == (0.30, 0.30)  # filled: the wet preset's
    # A value replaced in a copy is given too, and stays through a later change of preset.
    mu_s = dataclasses.replace(polach("polach_dry"), static_friction=0.5)
    assert dataclasses.replace(mu_s, preset="polach_wet").static_friction == 0.5


def test_a_copy_with_another_law_drops_the_presets_values():
    kalker = dataclasses.replace(polach("polach_dry"), law="kalker", preset=None)
    assert kalker == law(law="kalker", creep_stiffness=KX, adhesion_coefficient=0.12)
    with pytest.raises(rs.ParameterError, match=r"law 'polach' needs `static_friction` \[-\] \(or a `preset`"):
        dataclasses.replace(polach("polach_dry"), preset=None)  # the values were the preset's: gone with it
    with pytest.raises(rs.ParameterError, match=r"`preset` 'polach_dry' is a parameter set of law 'polach'"):
        dataclasses.replace(polach("polach_dry"), law="kalker")  # the preset itself was given: it stays


def test_scenario_replace_with_another_preset_matches_the_file_with_it(tmp_path):
    import pickle
    import tomllib

    dry = rs.parse_scenario(tomllib.loads(POLACH_TOML))
    wet_file = rs.parse_scenario(tomllib.loads(POLACH_TOML.replace("polach_dry", "polach_wet")
                                               .replace("adhesion_coefficient = 0.3", "adhesion_coefficient = 0.2")))
    wet = dry.replace(adhesion=dataclasses.replace(dry.adhesion, preset="polach_wet", adhesion_coefficient=0.2))
    assert wet.adhesion == wet_file.adhesion
    assert sigma_m(wet, 20.0) == sigma_m(wet_file, 20.0)  # same law, same numbers: the same σ
    # The mark survives pickling (the study engine's worker processes), so a copy made there follows too.
    copied = pickle.loads(pickle.dumps(dry.adhesion))
    assert dataclasses.replace(copied, preset="polach_wet", adhesion_coefficient=0.2).static_friction == 0.30


def test_a_study_cannot_vary_the_preset_but_its_values():
    sc = rs.default_scenario().replace(adhesion=polach("polach_dry"))
    with pytest.raises(rs.ParameterError, match=r"unknown study field 'adhesion.preset'"):
        rs.sweep(sc, [20.0], vary={"adhesion.preset": ["polach_dry", "polach_wet"]})
    res = rs.sweep(sc, [20.0], vary={"adhesion.static_friction": [0.30, 0.55]})
    assert len(res) == 2


@pytest.mark.parametrize("edit, message", [
    (("preset = \"polach_dry\"", "preset = \"icy\""), r"`preset` must be one of 'polach_dry', 'polach_wet'"),
    (("law = \"polach\"", "law = \"pacejka\""), r"`law` must be one of 'constant', 'kalker', 'polach'"),
    (("creep_stiffness = 3.6e7\n", ""), r"law 'polach' needs its contact: `creep_stiffness` \[N\]"),
    (("adhesion_coefficient = 0.3", "adhesion_coefficient = 0.42"),
     r"at `speed` 20 \[m/s\] the tractive effort .* beyond the adhesion optimum"),
    (("relaxation_length = 0.01", "relaxation_length = -0.01"), r"`relaxation_length` must be > 0 \[m\]"),
    # both contacts given: creep_stiffness would be silently ignored
    (("creep_stiffness = 3.6e7\n", "creep_stiffness = 3.6e7\ncontact_shear_stiffness = 2.1e13\n"
      "contact_semi_axis_a = 6e-3\ncontact_semi_axis_b = 5e-3\n"),
     r"law 'polach' takes its contact from `creep_stiffness` \[N\] or from `contact_shear_stiffness`.* not both"),
    (("law = \"polach\"\npreset = \"polach_dry\"", "law = \"kalker\"\npreset = \"polach_dry\""),
     r"`preset` 'polach_dry' is a parameter set of law 'polach'"),
    # β of the paper's law left in a file of another law would be silently ignored
    (("law = \"polach\"", "creep_slope = 2.0\nlaw = \"polach\""),
     r"`creep_slope` \[s/m\] is a parameter of law 'constant', got law 'polach'"),
    (("law = \"polach\"\npreset = \"polach_dry\"", "creep_slope = 2.0\nlaw = \"kalker\""),
     r"`creep_slope` \[s/m\] is a parameter of law 'constant', got law 'kalker'"),
])
def test_scenario_errors_name_the_key_and_unit(edit, message):
    import tomllib

    text = POLACH_TOML.replace(*edit)
    assert text != POLACH_TOML
    with pytest.raises(rs.ScenarioError, match=r"\[adhesion\] " + message):
        rs.parse_scenario(tomllib.loads(text))


def test_paper_law_still_needs_its_creep_slope():
    import tomllib

    data = tomllib.loads(DEFAULT_SCENARIO_TOML)
    del data["adhesion"]["creep_slope"]
    with pytest.raises(rs.ScenarioError, match=r"missing key \[adhesion\] creep_slope \[s/m\]"):
        rs.parse_scenario(data)


def test_analyze_prints_the_linearisation_per_speed(tmp_path, capsys):
    path = tmp_path / "polach.toml"
    path.write_text(POLACH_TOML, encoding="utf-8")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        assert main(["analyze", str(path)]) == 0
    out = capsys.readouterr().out
    assert "adhesion law 'polach' (preset 'polach_dry')" in out
    assert out.count("∂F/∂w") == 4 and "∂F/∂T = 0.3 [-]" in out  # Hertz scaling: F ∝ T, ∂F/∂T = μ0
    main(["analyze"])
    assert "adhesion law" not in capsys.readouterr().out  # the default report is unchanged


def test_analyze_refuses_an_effort_beyond_the_optimum(tmp_path, capsys):
    path = tmp_path / "polach.toml"
    path.write_text(POLACH_TOML.replace("adhesion_coefficient = 0.3", "adhesion_coefficient = 0.5"),
                    encoding="utf-8")
    assert main(["analyze", str(path)]) == 2
    out, err = capsys.readouterr()
    assert out == "" and len(err.strip().splitlines()) == 1 and "adhesion optimum" in err


#: μ0 between the utilisable adhesion of the dry preset at 30 m/s (0.380) and at 20 m/s (0.404):
#: from adhesion_optimum(POLACH_TOML's law, T0, v), which falls with the speed.
BEYOND_AT_30 = POLACH_TOML.replace("adhesion_coefficient = 0.3", "adhesion_coefficient = 0.39")


def test_the_optimum_is_checked_at_the_speeds_analysed(tmp_path, capsys):
    path = tmp_path / "polach.toml"
    path.write_text(BEYOND_AT_30, encoding="utf-8")
    assert "0.39" in BEYOND_AT_30 and "speeds = [10.0, 20.0, 30.0, 40.0]" in BEYOND_AT_30
    with pytest.raises(rs.ScenarioError, match=r"\[adhesion\] at `speed` 30 \[m/s\] .* beyond the adhesion optimum"):
        rs.load_scenario(path)  # the file's own speeds
    # checked at the speeds analysed; the scenario keeps the file's list (the report records both)
    assert rs.load_scenario(path, speeds=(10.0, 20.0)).speeds == (10.0, 20.0, 30.0, 40.0)
    with pytest.raises(rs.ScenarioError, match=r"\[adhesion\] at `speed` 40 \[m/s\] .* beyond the adhesion optimum"):
        rs.load_scenario(path, speeds=(10.0, 40.0))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        assert main(["analyze", str(path), "--speeds", "10,20"]) == 0
        assert capsys.readouterr().out.count("∂F/∂w") == 2
        assert main(["analyze", str(path), str(path), "--speeds", "10,20"]) == 0  # a comparison of files too
        capsys.readouterr()
    for extra in ([], ["--speeds", "10,40"]):
        assert main(["analyze", str(path), *extra]) == 2
        out, err = capsys.readouterr()
        assert out == "" and len(err.strip().splitlines()) == 1 and "adhesion optimum" in err
    # the other commands that take --speeds: sensitivity (and fatigue has no [shaft] here: its own error)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        assert main(["sensitivity", str(path), "--speeds", "10,20"]) == 0
        capsys.readouterr()
        assert main(["sensitivity", str(path), "--speeds", "10,40"]) == 2
        out, err = capsys.readouterr()
        assert out == "" and len(err.strip().splitlines()) == 1 and "adhesion optimum" in err
        # sweep and simulate likewise: the speeds they run at, not the file's list
        assert main(["sweep", str(path), "--speeds", "10,20", "--vary", "drive.shaft_stiffness=2e6,3e6",
                     "--out", str(tmp_path / "sweep")]) == 0
        assert main(["simulate", str(path), "--speed", "20", "--duration", "0.5", "--out", str(tmp_path / "sim")]) == 0
        capsys.readouterr()
        assert main(["simulate", str(path), "--speed", "40", "--duration", "0.5", "--out", str(tmp_path / "s40")]) == 2
        out, err = capsys.readouterr()
        assert out == "" and len(err.strip().splitlines()) == 1 and "adhesion optimum" in err


# -- a traction controller closed around the drive ------------------------------------------------


def _static_gain(gain, measured):
    """The controller M_motor = gain · (measured output), no states."""
    import control as ct

    return ct.ss(np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0)), [[gain]], inputs=[measured],
                 outputs=["M_motor"], name="controller")


def _closed(plant, controller):
    import control as ct

    return ct.interconnect([plant, controller], inputs=["w"], outputs=["M"], name="closed")


def test_traction_plant_has_the_motor_torque_input_and_covariance_refuses_it_open():
    plant = rs.traction_plant(rs.default_scenario(), 20.0)
    assert plant.input_labels == ["w", "M_motor"]
    assert {"M", "omega", "omega_k", "slip_velocity"} <= set(plant.output_labels)
    with pytest.raises(rs.SignalError, match="'M_motor' .* is not declared a noise source"):
        rs.covariance(plant)
    # the default drive keeps its one input: nothing changes for today's models
    sc = rs.default_scenario()
    assert rs.drive_model(sc.drive, sc.adhesion, sc.vehicle.wheel_radius).input_labels == ["T"]


@pytest.mark.parametrize("scenario", ["default", "polach"])
def test_loop_gain_to_zero_recovers_the_open_loop(scenario):
    # σ_M(K) = σ_M(0) + c K + O(K²), c ≈ 3.5e-6 relative per N m s/m (measured at K = 1e-3:
    # 3.5e-9), so at K = 1e-5 N m s/m the change is ~4e-11: within 1e-9 (the Lyapunov
    # solutions themselves agree to ~1e-12).
    sc = rs.default_scenario()
    if scenario == "polach":
        sc = sc.replace(adhesion=dataclasses.replace(laws_under_test()["polach_dry"], relaxation_length=0.01))
    plant = rs.traction_plant(sc, 20.0, outputs=["M", "slip_velocity"])
    open_loop = sigma_m(sc, 20.0)
    closed = rs.covariance(_closed(plant, _static_gain(-1e-5, "slip_velocity"))).std("M")
    assert closed == pytest.approx(open_loop, rel=1e-9)
    assert rs.covariance(_closed(plant, _static_gain(-1e3, "slip_velocity"))).std("M") != pytest.approx(
        open_loop, rel=1e-6)  # and a finite gain does act on the loop


def test_closed_loop_pi_controller_lyapunov_against_quadrature():
    # A PI slip-velocity controller (one integrator state) closed around the plant; the
    # closed loop's σ_M by quadrature of its transfer function (rtol 1e-10) and by Lyapunov
    # agree to 1e-8.
    import control as ct

    sc = rs.default_scenario()
    plant = rs.traction_plant(sc, 20.0, outputs=["M", "slip_velocity"])
    kp, ki = 1e4, 1e5  # [N m s/m], [N m/m]
    pi = ct.ss([[0.0]], [[1.0]], [[-ki]], [[-kp]], inputs=["slip_velocity"], outputs=["M_motor"],
               states=["slip_integral"], name="pi")
    closed = _closed(plant, pi)
    assert np.all(closed.poles().real < 0)
    variance = rs.covariance(closed).variance("M")
    assert variance == pytest.approx(rs.output_variance_by_quadrature(closed, "M"), rel=1e-8)
    assert math.sqrt(variance) != pytest.approx(sigma_m(sc, 20.0), rel=1e-3)  # the controller matters


def test_motor_speed_feedback_is_a_steeper_motor_characteristic():
    # M_motor = −K Φ̇ enters the motor disc as the torque slope γ does (eq. 4): the closed loop
    # is the open loop with γ − K, the same matrices up to rounding: σ_M to 1e-9.
    sc = rs.default_scenario()
    plant = rs.traction_plant(sc, 20.0, outputs=["M", "omega"])
    for k in (3e3, 1e4):
        closed = rs.covariance(_closed(plant, _static_gain(-k, "omega"))).std("M")
        steeper = sc.replace(drive=dataclasses.replace(sc.drive, motor_torque_slope=sc.drive.motor_torque_slope - k))
        assert closed == pytest.approx(sigma_m(steeper, 20.0), rel=1e-9)


def test_a_bogie_scenario_keeps_its_law_and_bogie_system_takes_it_at_the_speed():
    # A [bogie] section with a speed-dependent law parses (its sensitivities take the law); the
    # bogie_system's default drive is the law linearised at the speed, for every wheelset: the very
    # drive_model(…, speed=v) (the same numbers), and the batched bogie engine refuses it in one line.
    import tomllib

    data = tomllib.loads(POLACH_TOML)
    data["bogie"] = {"wheelsets": 2, "wheelset_spacing": 2.6, "frame_mass": 3000.0, "frame_pitch_inertia": 2500.0,
                     "secondary_stiffness": 1.2e6, "secondary_damping": 3.0e4}
    sc = rs.parse_scenario(data)
    assert sc.adhesion.law == "polach" and sc.bogie.wheelsets == 2
    own = rs.bogie_system(sc, sc.bogie, 20.0, outputs=["M_1", "M_2"])
    given = rs.bogie_system(sc, sc.bogie, 20.0, outputs=["M_1", "M_2"],
                            drive=rs.drive_model(sc.drive, sc.adhesion, sc.vehicle.wheel_radius, speed=20.0))
    for x, y in ((own.A, given.A), (own.B, given.B), (own.C, given.C)):
        assert np.array_equal(np.asarray(x), np.asarray(y))
    with pytest.raises(rs.ParameterError, match=r"`relaxation_length` \[m\] are for one wheelset: the bogie model "
                                                r"has the paper's constant creep slope") as err:
        rs.bogie_covariances(sc, [20.0], sc.bogie, outputs=["M_1"])
    assert "\n" not in str(err.value)


@pytest.mark.parametrize("changes", [dict(law="kalker", creep_stiffness=KX), dict(relaxation_length=0.2)])
def test_paper_route_and_figures_take_the_law_at_the_speed(changes, tmp_path):
    # The paper's frequency-domain route (mechanical_response of the matrices, eqs. 13 and 24) and
    # the state-space route build the drive at the same speed: they agree to rounding (1e-10 on a
    # PSD that spans 12 decades, as for the constant law in frequency.paper_psd's doctest).
    sc = rs.default_scenario()
    sc = sc.replace(adhesion=dataclasses.replace(sc.adhesion, **changes))
    w = np.array([5.0, 50.0, 500.0])
    a = rs.paper_psd(sc, 20.0, "M", w, sides="one", per="rad")
    b = rs.output_psd(rs.track_vehicle_system(sc, 20.0), "M", w, sides="one", per="rad")
    np.testing.assert_allclose(a, b, rtol=1e-10)
    fig = bode_figure(sc)  # the drive linearised at the scenario's first speed, and said so
    assert "linearised at" in fig.axes[0].get_title()


def test_polach_s_slip_reduction_above_the_adhesion_reduction_is_refused():
    # F/(μT) = (2/π)[x/(1 + x²) + arctan(r x)], x = k_A ε, r = k_S/k_A; for large x it is
    # 1 + (2/π)(1 - 1/r)/x + O(x⁻³): above the friction limit μ T for every r > 1 (and F below
    # it for r <= 1). Checked on the law itself: k_A = 0.1, k_S = 0.9 at a large creep.
    ka, ks = 0.1, 0.9
    x = 50.0
    assert (2 / math.pi) * (x / (1 + x * x) + math.atan(ks / ka * x)) > 1
    with pytest.raises(rs.ParameterError, match=r"^`slip_reduction` k_S = 0.9 \[-\] must be <= `adhesion_reduction` "
                                                r"k_A = 0.1 \[-\] \(Polach's law") as info:
        dataclasses.replace(polach("polach_dry"), adhesion_reduction=ka, slip_reduction=ks)
    assert "\n" not in str(info.value)
    # k_S = k_A is admitted (the law rises monotonically to μ T: its slope is ∝ 2/(1 + x²)² > 0).
    same = dataclasses.replace(polach("polach_dry"), adhesion_reduction=0.4, slip_reduction=0.4)
    assert same.slip_reduction == same.adhesion_reduction


def _mp_first_maximum(a, v, digits=40, n=1500):
    """The first maximum of Polach's F(w) at T0 by mpmath: the first sign change of ∂F/∂w on a
    log grid 25 times finer than railstoch's, refined by findroot, to ``digits`` digits."""
    import mpmath as mp

    mp.mp.dps = digits
    t0, mus = mp.mpf(a.static_wheel_load), mp.mpf(a.static_friction)
    big_a, big_b = mp.mpf(a.friction_ratio), mp.mpf(a.friction_decay)
    ka, ks, kc = mp.mpf(a.adhesion_reduction), mp.mpf(a.slip_reduction), 3 * mp.mpf(a.creep_stiffness) / 16

    def force(w):
        mu = mus * ((1 - big_a) * mp.exp(-big_b * w) + big_a)
        eps = (4 * mp.pi / 3) * kc * w / (mp.mpf(v) * t0 * mu)
        return 2 * t0 * mu / mp.pi * (ka * eps / (1 + (ka * eps) ** 2) + mp.atan(ks * eps))

    slope = lambda w: mp.diff(force, w)
    xs = [mp.mpf(10) ** (-12 + 15 * mp.mpf(i) / n) for i in range(n + 1)]
    for lo, hi in zip(xs, xs[1:]):
        if slope(hi) <= 0:
            w = mp.findroot(slope, (lo, hi), solver="anderson")
            return float(w), float(force(w))
    return math.inf, math.nan


@pytest.mark.parametrize("friction_ratio, friction_decay, slip_share", [
    (1.0, 0.0, 0.99), (1.0, 0.0, 0.999),  # no falling friction, k_S just below the tangency r* k_A
    (0.7, 0.3, None),                      # falling friction, k_S = 0.1303 k_A: the dip after the hump
])
def test_a_first_maximum_narrower_than_the_grid_is_found(friction_ratio, friction_decay, slip_share):
    # r* = 0.1316525 is the least k_S/k_A for which F rises without a maximum (docs/adhesion.md);
    # just below it the dip after the first maximum is narrower than the 6-per-decade grid, which
    # every grid point then sees rising (the grid alone gave the second maximum or none: F_max
    # 2.4x too high). 1e-13 in w: the root to rounding of the law (its band is a few ε on these
    # slopes, below 1e-14 relative at the optimum by the curvature; 1e-13 leaves a margin).
    ks = 0.1316525 * slip_share if slip_share else 0.1303
    a = law(law="polach", creep_stiffness=KX, static_friction=0.5, friction_ratio=friction_ratio,
            friction_decay=friction_decay, adhesion_reduction=1.0, slip_reduction=ks, adhesion_coefficient=0.05)
    speeds = np.array([0.3, 5.0, 20.0, 60.0, 70.17, 100.0])  # (70 and 100 m/s: a stop at mid-bracket lost 2e-13)
    w_opt, f_max = laws.adhesion_optimum(a, a.static_wheel_load, speeds)
    for v, w, f in zip(speeds, w_opt, f_max):
        w_ref, f_ref = _mp_first_maximum(a, v)
        assert w == pytest.approx(w_ref, rel=1e-13) and f == pytest.approx(f_ref, rel=1e-13), v
    # The operating point agrees: an effort above the first maximum is refused at every speed.
    above = dataclasses.replace(a, adhesion_coefficient=float(1.05 * f_max.max() / a.static_wheel_load))
    for v in speeds:
        with pytest.raises(rs.ParameterError, match=r"beyond the adhesion optimum"):
            laws.operating_point(above, v)


def test_newton_stops_inside_the_rounding_band_near_the_optimum():
    # At 99.999 % of F_max the computed F - μ0 T0 is rounding noise over ~1e-13 of w: the iteration
    # stops there by the stalled-bracket test instead of running to its cap of 60 iterations, and
    # the root lies within that band of the mpmath root of F = μ0 T0 (1e-11: the stall width).
    a = polach("polach_dry")
    for v in (80.0, 150.0):
        w_opt, f_max = laws.adhesion_optimum(a, a.static_wheel_load, v)
        b = dataclasses.replace(a, adhesion_coefficient=float(0.99999 * f_max / a.static_wheel_load))
        w0 = float(laws.operating_point(b, v))
        assert laws._last_iterations < 30  # 12-18 measured at 1-150 m/s (a dozen halvings after the stall); the cap (60) was reached before
        assert w0 < float(w_opt)
        f0 = float(laws.creep_force(b, w0, b.static_wheel_load, v))
        # F(w0) = μ0 T0 to the band: δF/F = (w F'/F)(δw/w) with w F'/F < 1 on the rising branch and
        # δw/w below the stall width 1e-11.
        assert f0 == pytest.approx(b.adhesion_coefficient * b.static_wheel_load, rel=1e-11)


def test_an_unstable_drive_under_a_law_names_the_laws_slope_not_beta():
    # Under Kalker's or Polach's law the creep damping is (∂F/∂w) r² at the operating point; the
    # paper's β enters nothing, so the hint names the law's slope (k_x/v = 1.8e6 N s/m at 20 m/s).
    sc = rs.default_scenario().replace(drive=rs.Drive(450.0, 250.0, 3e6, 500.0, 9000.0),
                                       adhesion=law(law="kalker", creep_stiffness=KX))
    message = rs.explain_instability(sc, 20.0)
    assert "the kalker law's slope ∂F/∂w = 1.8e+06 [N s/m]" in message and "creep_slope" not in message
    assert "`creep_slope` β = 2 [s/m]" in rs.explain_instability(sc.replace(adhesion=law()), 20.0)
