"""Exact sensitivities through the Kalker and Polach creep laws, creep relaxation and a user's
block: against central differences of σ through the public covariance route, against complex
step of σ through a Kronecker Lyapunov solve with an independently solved operating point, and
against physics."""

import dataclasses
import warnings

import control as ct
import numpy as np
import pytest

import railstoch as rs
from railstoch import adhesion as laws
from railstoch import _sensitivity_laws as sl
from railstoch.drive import drive_matrices
from railstoch.mechanics import state_matrices
from railstoch.sensitivity import _factored, _system, sensitivity, sensitivity_parameters
from railstoch.vertical import vertical_matrices
from conftest import with_hertz

EPS = np.finfo(float).eps


def with_adhesion(sc=None, **changes):
    sc = rs.default_scenario() if sc is None else sc
    return sc.replace(adhesion=dataclasses.replace(sc.adhesion, **changes))


def kalker():
    return with_adhesion(law="kalker", creep_stiffness=3.6e7)


def polach_dry():
    # μ0 = 0.3 below the dry optimum (0.41 at 20 m/s, docs/adhesion.md): on the rising branch.
    return with_adhesion(law="polach", preset="polach_dry", creep_stiffness=3.6e7, adhesion_coefficient=0.3)


def polach_contact_relaxed():
    # Polach with the contact from C, a, b (all three parameters), creep relaxation and Hertz contact.
    return with_adhesion(with_hertz(rs.default_scenario()), law="polach", preset="polach_wet",
                         contact_shear_stiffness=1.0e11, contact_semi_axis_a=6e-3, contact_semi_axis_b=5e-3,
                         adhesion_coefficient=0.1, relaxation_length=0.05)


def relaxed():
    return with_adhesion(relaxation_length=0.1)


# -- the independent route: a changed scenario (or block) through track_vehicle_system + covariance ---------


def _changed(sc, name, value, block=None):
    """(scenario, drive StateSpace or None) with one parameter of sensitivity() changed."""
    section, _, key = name.partition(".")
    values = {}
    if block is not None and name in block.fields("drive"):
        values[key] = value
    elif section == "irregularity":
        spec = _factored(sc.irregularity)
        gain = value if key == "amplitude" else spec.gain

        def poly(groups, kind):
            out = np.array([1.0])
            for i, group in enumerate(groups, 1):
                c = value / abs(group[0]) if key == f"{kind}_{i}" else 1.0
                for q in group:
                    out = np.polynomial.polynomial.polymul(out, [(c * q) ** 2, 1.0])
            return np.real(out)

        sc = sc.replace(irregularity=rs.RationalSpectrum(tuple(gain * poly(spec.zeros, "zero")),
                                                         tuple(poly(spec.poles, "pole"))))
    else:
        # dataclasses.replace keeps `preset`, which fills only the fields left unset: the value given wins.
        sc = sc.replace(**{section: dataclasses.replace(getattr(sc, section), **{key: value})})
    return sc, (None if block is None else block.statespace(sc, **values))


def _sigma(sc, speed, output="M", drive=None):
    cov = rs.covariance(rs.track_vehicle_system(sc, speed, drive=drive), [output], rtol=1e-12)
    return cov.std(output), cov.relative_error(output) / 2 + 4 * EPS


#: Parameters bounded above by 1 (Polach's reduction factors, A = μ∞/μs); at the bound (the dry
#: preset has k_A = 1) the difference is one-sided, backward.
AT_MOST_ONE = ("adhesion.adhesion_reduction", "adhesion.slip_reduction", "adhesion.friction_ratio")


def _central(sc, speed, name, value, h, block=None, output="M"):
    """The central difference of σ, or at an upper bound the backward one of the same order,
    (3σ(θ) − 4σ(θ − h) + σ(θ − 2h))/(2h) (truncation −h²σ‴/3)."""
    def f(x):
        if name == "speed":
            return _sigma(sc, x, output, None if block is None else block.statespace(sc))[0]
        return _sigma(*_changed(sc, name, x, block)[:1], speed, output, _changed(sc, name, x, block)[1])[0]
    if name in AT_MOST_ONE and value == 1.0:
        return (3 * f(value) - 4 * f(value - h) + f(value - 2 * h)) / (2 * h)
    return (f(value + h) - f(value - h)) / (2 * h)


def _step(sc, speed, name, value, sigma, eps_sigma, block=None, output="M"):
    """The step minimising the error bound c₃h² + εσ/h of a central difference (c₃ = |σ‴|/6 from a
    pilot pair at h₀ = 1e-3|θ|, where truncation dominates: D(2h₀) − D(h₀) = 3c₃h₀²), within
    1e-7 … 1e-2 of |θ|."""
    scale = abs(value) or 1.0
    h0 = 1e-3 * scale
    c3 = abs(_central(sc, speed, name, value, 2 * h0, block, output)
             - _central(sc, speed, name, value, h0, block, output)) / (3 * h0**2)
    h = (eps_sigma * sigma / (2 * c3)) ** (1 / 3) if c3 > 0 else 1e-2 * scale
    return min(max(h, 1e-7 * scale), 1e-2 * scale)


def check_central_differences(sc, speed, res, block=None, output="M", only=None, exact_rtol=0.0):
    """Every derivative of ``res`` (one speed) against central differences of the public route.

    The FD error is estimated per parameter as |D(2h) − D(h)|/3 (truncation, D(h) = σ′ + h²σ‴/6 + …)
    plus εσ/h (rounding of two σ accurate to the engine's estimate ε); where it is ≤ 1e-7 of the
    derivative the exact one must agree to ≤ 1e-6 (a margin of 10 over the FD's own error), elsewhere
    within three times that bound plus the derivative's own error (``exact_rtol`` relative to σ/θ:
    0 for complex-step matrices). Returns σ and the number of parameters checked at 1e-6.
    """
    sigma, eps_sigma = _sigma(sc, speed, output, None if block is None else block.statespace(sc))
    accurate = 0
    checked = [j for j, name in enumerate(res.parameters) if only is None or name in only]
    for j in checked:
        name = res.parameters[j]
        value = float(res.values[0, j])
        h = _step(sc, speed, name, value, sigma, eps_sigma, block, output)
        d1 = _central(sc, speed, name, value, h, block, output)
        d2 = _central(sc, speed, name, value, 2 * h, block, output)
        # (the backward difference weighs the rounding of its three σ by 8/2 instead of 2/2)
        rounding = (4 if name in AT_MOST_ONE and value == 1.0 else 1) * eps_sigma * sigma / h
        fd_error = abs(d2 - d1) / 3 + rounding
        exact = res.d_sigma[output][0, j]
        if fd_error <= 1e-7 * abs(exact):
            accurate += 1
            assert abs(d1 - exact) <= 1e-6 * abs(exact), (name, d1, exact)
        else:
            assert abs(d1 - exact) <= 3 * fd_error + exact_rtol * sigma / (abs(value) or 1.0), (name, d1, exact)
    # The FD reaches 1e-7 for every parameter that matters (|elasticity| >= 1e-2).
    assert accurate >= np.sum(np.abs(res.elasticity[output][0, checked]) >= 1e-2)
    return sigma


# -- the law's slope, written out --------------------------------------------------------------------


@pytest.mark.parametrize("make", [kalker, polach_dry, polach_contact_relaxed])
def test_the_written_out_slope_is_the_laws_complex_step_slope(make):
    # creep_slope() is the analytic ∂F/∂w that the complex step of the sensitivities passes through;
    # the law's own slope (adhesion._slope) is the complex step of creep_force's arithmetic, exact to
    # rounding: both agree to a few ε of the slope (1e-13 leaves a margin for exp and arctan).
    a = make().adhesion
    w = np.logspace(-4, 0.5, 13)[:, None]
    v = np.array([2.0, 20.0, 80.0])[None, :]
    t = a.static_wheel_load
    np.testing.assert_allclose(np.broadcast_to(sl.creep_slope(a, w, t, v), (13, 3)), laws._slope(a, w, t, v),
                               rtol=1e-13, atol=0)


# -- every derivative against central differences ----------------------------------------------------------


@pytest.mark.parametrize("make, speed", [(kalker, 25.0), (polach_dry, 20.0), (relaxed, 30.0),
                                         (polach_contact_relaxed, 15.0)])
def test_every_derivative_matches_central_differences(make, speed):
    sc = make()
    res = sensitivity(sc, [speed])
    table = sensitivity_parameters(sc)
    for name, value in table.items():  # every law parameter that is set is a parameter
        assert name in res.parameters
    sigma = check_central_differences(sc, speed, res)
    # σ as the public engine (refined Schur solves both, ~1e-13): 1e-11 with margin.
    assert res.sigma["M"][0] == pytest.approx(sigma, rel=1e-11)


def test_preset_fields_are_parameters():
    # A preset fills the Polach fields left unset: those values are parameters like given ones.
    res = sensitivity(polach_dry(), [20.0])
    for key, value in laws.ADHESION_PRESETS["polach_dry"].items():
        j = res.parameters.index(f"adhesion.{key}")
        assert res.values[0, j] == value
    j = res.parameters.index("adhesion.static_friction")
    assert res.d_sigma["M"][0, j] != 0.0
    assert res.derivatives == {"track": "complex step", "vertical": "complex step", "drive": "complex step"}
    assert sensitivity(rs.default_scenario(), [20.0]).derivatives is None  # the paper's law: no report needed


def test_polach_near_the_optimum_still_matches_central_differences():
    # μ0 at 99 % of the utilisable adhesion: the slope ∂F/∂w at w0 is small (a fraction of its
    # initial value), w0 moves fast with every parameter (dw0/dθ ∝ 1/slope), the elasticities are large.
    base = with_adhesion(law="polach", preset="polach_dry", creep_stiffness=3.6e7, adhesion_coefficient=0.3)
    speed = 20.0
    _, f_max = laws.adhesion_optimum(base.adhesion, base.adhesion.static_wheel_load, speed)
    sc = with_adhesion(base, adhesion_coefficient=0.99 * float(f_max) / base.adhesion.static_wheel_load)
    slope, _ = laws.linearisation(sc.adhesion, speed)
    initial = sl.creep_slope(sc.adhesion, 1e-9, sc.adhesion.static_wheel_load, speed)
    assert float(slope) < 0.1 * float(initial)  # near the optimum
    res = sensitivity(sc, [speed])
    j = res.parameters.index("adhesion.adhesion_coefficient")
    assert abs(res.elasticity["M"][0, j]) > 3  # σ_M now reacts strongly to μ0
    check_central_differences(sc, speed, res, only=[n for n in res.parameters if n.startswith(("adhesion.", "speed"))])


# -- complex step of σ, with the operating point solved by complex Newton iteration -----------------------------


def _newton_drive(adhesion, values, speed):
    """The drive block for complex parameter values (one case): w0 by Newton's iteration on the law's
    own F in complex arithmetic (independent of the implicit-function formula), then the slope and F/T0."""
    law = sl._law(adhesion, {k: np.asarray([v]) for k, v in values.items()})
    t0, mu0 = law.static_wheel_load, law.adhesion_coefficient
    w = laws.operating_point(adhesion, speed.real).astype(complex)
    for _ in range(30):
        w = w - (laws._force(law, w, t0, speed) - mu0 * t0) / sl.creep_slope(law, w, t0, speed)
    kwargs = {"slope": sl.creep_slope(law, w, t0, speed), "sensitivity": laws._force(law, w, t0, speed) / t0}
    if adhesion.relaxation_length is not None:
        kwargs["relaxation_time"] = law.relaxation_length / speed
    data = drive_matrices(*[np.asarray([values[k]]) for k in sl.DRIVE_KEYS], **kwargs)
    a, b, c, d, _ = state_matrices(data)
    return type("Signals", (), {"inputs": data["inputs"], "outputs": data["outputs"]}), (a, b, c, d)


def _sigma_complex(sc, speed, name, step, drive=None):
    """σ with parameter ``name`` moved by i·step (the drive by complex Newton, or a user's ``drive``
    block through its complex-analytic function)."""
    hertz = sc.track.contact_stiffness is not None
    table = sensitivity_parameters(sc)
    if drive is not None:
        table = sl.Parts(sc, hertz, drive=drive).table(table)
    values = {key: complex(v) for key, (v, _) in table.items()}
    values["speed"] = complex(speed)
    values[name] += 1j * step
    track = {k: np.array([[v]]) for k, v in values.items() if k.startswith("irregularity.") or k == "speed"}
    blocks = {k: np.array([v]) for k, v in values.items() if k not in track}

    def parts(blocks, speed_):
        vert, vmat = sl._builtin_vertical(blocks, 1, hertz)
        if drive is not None:
            columns = {key: values["speed"] if col == "speed" else values[col]
                       for key, col in sl.UserBlock("drive", drive).columns.items()}
            data = drive.matrices({key: np.array([v]) for key, v in columns.items()})
            a, b, c, d, _ = state_matrices(data)
            signals = type("Signals", (), {"inputs": data["inputs"], "outputs": data["outputs"]})
            return vert, signals, vmat, (a, b, c, d)
        drv, dmat = _newton_drive(sc.adhesion, {k: v for k, v in values.items() if k in sl.DRIVE_KEYS
                                                or k.startswith("adhesion.")}, speed_[0])
        return vert, drv, vmat, dmat

    a, b, c, _ = (x[0, 0] for x in _system(_factored(sc.irregularity), track, blocks, 1, hertz, ("M",),
                                           parts=parts))
    n = a.shape[0]
    kron = np.kron(np.eye(n), a) + np.kron(a, np.eye(n))
    p = np.linalg.solve(kron, -(b @ b.T).reshape(-1, order="F")).reshape(n, n, order="F")
    return np.sqrt(c[0] @ p @ c[0])


@pytest.mark.parametrize("make, speed", [(kalker, 30.0), (polach_contact_relaxed, 25.0)])
def test_every_derivative_matches_complex_step(make, speed):
    sc = make()
    res = sensitivity(sc, [speed])
    sigma = res.sigma["M"][0]
    for j, name in enumerate(res.parameters):
        value = float(res.values[0, j])
        step = 1e-20 * (abs(value) or 1.0)
        cs = _sigma_complex(sc, speed, name, step).imag / step
        # Elasticity units: both routes round at ε times the condition of the Lyapunov operator
        # (~1e4 here, more with the relaxation's fast pole) relative to σ; 1e-10 leaves a margin.
        assert abs(value * (res.d_sigma["M"][0, j] - cs) / sigma) <= 1e-10, name


def test_a_users_drive_matches_complex_step():
    # The geared drive's function is complex-analytic: σ(θ + ih) through it and a Kronecker solve.
    sc = rs.default_scenario()
    res = sensitivity(sc, [20.0], drive=GEARED)
    sigma = res.sigma["M"][0]
    for j, name in enumerate(res.parameters):
        value = float(res.values[0, j])
        step = 1e-20 * (abs(value) or 1.0)
        cs = _sigma_complex(sc, 20.0, name, step, drive=GEARED).imag / step
        assert abs(value * (res.d_sigma["M"][0, j] - cs) / sigma) <= 1e-10, name  # as above


# -- physics ------------------------------------------------------------------------------------------------


def test_kalker_elasticities_follow_from_its_slope_kx_over_v():
    # Kalker's drive has the slope k_x/v and the load sensitivity μ0 (F = k_x (w/v)(T/T0) at w0 =
    # μ0 T0 v/k_x: ∂F/∂T = μ0). μ0 then enters only as the input gain μ0 r, as in the paper's law:
    # σ_M ∝ μ0 (e = 1) and M0 ∝ μ0, so d has zero elasticity in μ0; the slope does not scale with μ0.
    # The constant law with β = k_x/(v T0) has the same drive at that speed, so σ equal, e(k_x) equal
    # to e(β) there, and, as k_x/v falls with v, e_v(Kalker) = e_v(constant) − e(k_x).
    sc = kalker()
    for v in (10.0, 45.0):
        res = sensitivity(sc, [v])
        twin = with_adhesion(law=None, creep_stiffness=None, creep_slope=3.6e7 / (v * sc.adhesion.static_wheel_load))
        ref = sensitivity(twin, [v])
        mu = res.parameters.index("adhesion.adhesion_coefficient")
        assert res.elasticity["M"][0, mu] == pytest.approx(1.0, abs=1e-12)  # rounding of the inner products
        assert res.elasticity_dynamic_factor[0, mu] == pytest.approx(0.0, abs=1e-12)
        assert res.sigma["M"][0] == pytest.approx(ref.sigma["M"][0], rel=1e-13)  # the same matrices, rounded apart
        e_kx = res.elasticity["M"][0, res.parameters.index("adhesion.creep_stiffness")]
        e_beta = ref.elasticity["M"][0, ref.parameters.index("adhesion.creep_slope")]
        assert e_kx == pytest.approx(e_beta, abs=1e-12)
        assert res.elasticity["M"][0, -1] == pytest.approx(ref.elasticity["M"][0, -1] - e_kx, abs=1e-12)
        # creep_slope is no parameter of Kalker's law: exactly no effect.
        assert res.d_sigma["M"][0, res.parameters.index("adhesion.creep_slope")] == 0.0


def test_polach_mu0_elasticity_is_one_plus_the_slopes_share():
    # Polach's slope depends on w0 and so on μ0: e(μ0) = 1 + e(σ_M; slope) · e(slope; μ0), with e(σ_M;
    # slope) that of β in the constant law of the same slope T0β (σ_M depends on the slope only through
    # the drive's creep damping) and e(slope; μ0) from the implicit function: dk/dμ0 = F_ww T0 / F_w.
    sc = polach_dry()
    v = 20.0
    a = sc.adhesion
    res = sensitivity(sc, [v])
    slope, _ = laws.linearisation(a, v)
    twin = with_adhesion(law=None, preset=None, creep_stiffness=None, static_friction=None, friction_ratio=None,
                         friction_decay=None, adhesion_reduction=None, slip_reduction=None,
                         adhesion_coefficient=a.adhesion_coefficient, creep_slope=float(slope) / a.static_wheel_load)
    ref = sensitivity(twin, [v])
    w0 = float(laws.operating_point(a, v))
    h = 1e-20 * w0
    f_ww = sl.creep_slope(a, w0 + 1j * h, a.static_wheel_load, v).imag / h  # complex step of the analytic slope
    e_slope_mu0 = f_ww * a.static_wheel_load / float(slope) * a.adhesion_coefficient / float(slope)
    e_beta = ref.elasticity["M"][0, ref.parameters.index("adhesion.creep_slope")]
    e_mu0 = res.elasticity["M"][0, res.parameters.index("adhesion.adhesion_coefficient")]
    assert e_mu0 == pytest.approx(1.0 + e_beta * e_slope_mu0, abs=1e-11)  # rounding of two sensitivities
    assert e_mu0 > 1.0  # the slope falls towards the optimum: σ_M grows faster than μ0


def test_short_relaxation_recovers_the_derivatives_without_it():
    # The lag adds τ = L/v to the drive: the elasticities move by O(τ ω) (ω the drive's rates, ~1e3
    # 1/s), so their difference to the unlagged ones falls in proportion to L, and e(L) → 0.
    base = rs.default_scenario()
    v = 20.0
    ref = sensitivity(base, [v])
    diffs, e_length = [], []
    for length in (1e-3, 1e-4, 1e-5):
        res = sensitivity(with_adhesion(relaxation_length=length), [v])
        j = res.parameters.index("adhesion.relaxation_length")
        assert res.parameters[:j] + res.parameters[j + 1:] == ref.parameters  # the same parameters and L
        diffs.append(np.max(np.abs(np.delete(res.elasticity["M"][0], j) - ref.elasticity["M"][0])))
        e_length.append(abs(res.elasticity["M"][0, res.parameters.index("adhesion.relaxation_length")]))
    # Linear in L (below): 8.5e-4 at 1 mm, so 8.5e-6 at 10 μm (measured 8.497e-6); 1e-5 bounds it,
    # and the paper's model (L = 0) is its limit.
    assert diffs[-1] < 1e-5
    # Linear in L: a 10 times shorter L, 10 times closer. The next term, O((τω)²), changes the ratio by
    # ~τω ≈ 3 % at L = 1 mm (measured ratios 10.03 … 10.3); 5 % bounds it.
    for first, second in zip(diffs, diffs[1:]):
        assert second == pytest.approx(first / 10, rel=0.05)
    for first, second in zip(e_length, e_length[1:]):
        assert second == pytest.approx(first / 10, rel=0.05)


def test_many_speeds_batched_equal_one_by_one():
    sc = polach_contact_relaxed()
    speeds = np.array([10.0, 20.0, 60.0])  # (at 5 m/s μ0 = 0.1 is beyond this wet contact's optimum)
    many = sensitivity(sc, speeds)
    for s, v in enumerate(speeds):
        one = sensitivity(sc, [v])
        # A law's drive takes the several-speed route for one speed too (identical here, observed 0);
        # 1e-11, as the two routes are held to for the paper's law.
        np.testing.assert_allclose(many.elasticity["M"][s], one.elasticity["M"][0], rtol=0, atol=1e-11)
        assert many.sigma["M"][s] == pytest.approx(one.sigma["M"][0], rel=1e-12)
    # σ and d as analyze() on the per-speed linearisation (two solvers: 1e-11).
    ref = rs.analyze(sc, speeds)
    np.testing.assert_allclose(many.sigma["M"], [r.sigma_M for r in ref], rtol=1e-11)
    np.testing.assert_allclose(many.dynamic_factor, [r.dynamic_factor for r in ref], rtol=1e-11)


def test_operating_point_beyond_the_optimum_is_one_clear_error():
    sc = with_adhesion(law="polach", preset="polach_wet", creep_stiffness=3.6e7, adhesion_coefficient=0.25)
    with pytest.raises(rs.ParameterError, match="beyond the adhesion optimum") as info:
        sensitivity(sc, [20.0])
    assert "\n" not in str(info.value)


# -- a user's block ---------------------------------------------------------------------------------------


# The five-state geared drive of tests/test_user_blocks.py (motor, gear and wheelset discs).
from test_user_blocks import DEFAULTS, GEARED, UNITS, three_inertia_drive  # noqa: E402


def _real_only(th_m, th_g, thk, s1, k1, s2, k2, gamma, mu0, t0, beta, r):
    """The same drive written for real numbers only: the gear stiffness through np.abs (complex input
    passes, but the derivative of |s2| along i·h is lost), as a not complex-analytic function."""
    return three_inertia_drive(th_m, th_g, thk, s1, k1, np.abs(s2), k2, gamma, mu0, t0, beta, r)


@pytest.mark.parametrize("function, how", [(three_inertia_drive, "complex step"),
                                           (_real_only, "central differences")])
def test_a_users_five_state_drive_matches_central_differences(function, how):
    block = rs.BlockModel(function, DEFAULTS, units=UNITS, name="geared")
    sc = rs.default_scenario()
    speed = 30.0
    res = sensitivity(sc, [speed], drive=block)
    assert res.derivatives["drive"].startswith(how)
    assert block.statespace(sc).nstates == 5
    own = [f"drive.{k}" for k, v in DEFAULTS.items() if not isinstance(v, str)]
    assert [n for n in res.parameters if n.startswith("drive.")] == own  # the block's, not the scenario's
    assert res.units[res.parameters.index("drive.s1")] == "N m/rad"
    assert list(sensitivity_parameters(sc, drive=block)) == list(res.parameters[:-1])  # the same table
    # Central differences of the block's matrices (step ε^(1/3)|θ|) are accurate to ~ε^(2/3) ≈ 4e-11 of
    # the matrices' scale: 1e-9 of σ/θ covers the derivative's own error through the cascade.
    check_central_differences(sc, speed, res, block=block, exact_rtol=0.0 if how == "complex step" else 1e-9)
    assert res.sigma["M"][0] == pytest.approx(_sigma(sc, speed, "M", block.statespace(sc))[0], rel=1e-11)


def test_a_users_block_with_a_law_through_its_links():
    # The block follows μ0, T0, β and r: their derivatives reach it through the links; the linked
    # fields are the scenario's (no drive.* field of the scenario is left: the block replaces the drive).
    res = sensitivity(rs.default_scenario(), [20.0], outputs=("M", "M_motor"), drive=GEARED)
    assert not any(n in res.parameters for n in ("drive.motor_inertia", "drive.shaft_stiffness"))
    mu = res.parameters.index("adhesion.adhesion_coefficient")
    for y in ("M", "M_motor"):
        assert res.elasticity[y][0, mu] == pytest.approx(1.0, abs=1e-12)  # μ0 only as the input gain μ0 r
    i, j = res.parameters.index("adhesion.static_wheel_load"), res.parameters.index("adhesion.creep_slope")
    assert res.elasticity["M"][0, i] == pytest.approx(res.elasticity["M"][0, j], abs=1e-12)  # only T0β


def test_a_fixed_statespace_drive_has_no_parameters_of_its_own():
    # The built-in drive as a fixed StateSpace: the same σ, and the same derivatives in every parameter
    # outside the drive (vertical, track, spectrum, speed); M0's parameters still move d.
    sc = rs.default_scenario()
    fixed = rs.drive_model(sc.drive, sc.adhesion, sc.vehicle.wheel_radius)
    res = sensitivity(sc, [25.0], drive=fixed)
    ref = sensitivity(sc, [25.0])
    assert res.derivatives["drive"].startswith("none")
    assert not any(n.startswith("drive.") for n in res.parameters)
    assert res.sigma["M"][0] == pytest.approx(ref.sigma["M"][0], rel=1e-12)  # two realisations, rounded apart
    for j, name in enumerate(res.parameters):
        if name.startswith(("vehicle.sprung", "vehicle.wheelset_mass", "vehicle.suspension", "track.",
                            "irregularity.")) or name == "speed":
            assert res.elasticity["M"][0, j] == pytest.approx(ref.elasticity["M"][0, ref.parameters.index(name)],
                                                              abs=1e-12), name
        elif name.startswith("adhesion."):  # the fixed drive does not follow them
            assert res.d_sigma["M"][0, j] == 0.0


def test_a_users_vertical_block_written_with_the_built_in_equations_changes_nothing():
    sc = with_hertz(rs.default_scenario())
    keys = {"m": "vehicle.sprung_mass", "mk": "vehicle.wheelset_mass", "sv": "vehicle.suspension_stiffness",
            "kv": "vehicle.suspension_damping", "mp": "track.mass", "sp": "track.stiffness", "kp": "track.damping",
            "kh": "track.contact_stiffness"}
    block = rs.BlockModel(vertical_matrices, keys, name="vertical")
    res = sensitivity(sc, [20.0, 50.0], outputs=("M", "T"), vertical=block)
    ref = sensitivity(sc, [20.0, 50.0], outputs=("M", "T"))
    assert res.parameters == ref.parameters and res.derivatives["vertical"] == "complex step"
    for y in ("M", "T"):
        # The same model function; only the similarity transform of the states differs (a state
        # basis changes no σ): rounding apart, 1e-12 in the elasticities.
        np.testing.assert_allclose(res.sigma[y], ref.sigma[y], rtol=1e-12)
        np.testing.assert_allclose(res.elasticity[y], ref.elasticity[y], rtol=0, atol=1e-12)


def test_bad_blocks_are_one_clear_error():
    sc = rs.default_scenario()
    with pytest.raises(rs.SignalError, match="must take the input 'T'"):
        sensitivity(sc, [20.0], drive=ct.ss([[-1.0]], [[1.0]], [[1.0]], [[0.0]], inputs=["x"], outputs=["M"]))
    with pytest.raises(rs.SignalError, match="`drive` must be a railstoch.BlockModel"):
        sensitivity(sc, [20.0], drive="geared")
    with pytest.raises(rs.ParameterError, match="unknown output 'F_k'"):
        sensitivity(sc, [20.0], outputs=("F_k",), drive=GEARED)
    with pytest.raises(rs.ParameterError, match="a bogie's vertical model is its own"):
        sensitivity(sc, [20.0], vertical=GEARED, bogie=rs.Bogie(2, 2.6, 3000.0, 2500.0, 1.2e6, 3.0e4))


def test_a_users_block_of_extreme_magnitude_gives_the_cause_covariance_gives():
    # A stiffness of 1e200 [N m/rad] (a unit mistake): A holds ~1e198, beyond the ±1e150 within which
    # the solves' sums of squares stay finite. covariance() names that cause; so must sensitivity (one
    # speed, several speeds, a bogie), not an instability the overflowing solve would suggest.
    sc = rs.default_scenario()
    values = dict(DEFAULTS, s1=1e200)
    block = rs.BlockModel(three_inertia_drive, values, units=UNITS, name="geared")
    cause = r"must have entries within ±1e\+150 \(the error estimates of the covariance square them\), A holds"
    with pytest.raises(rs.SignalError, match=cause):
        rs.covariance(rs.track_vehicle_system(sc, 20.0, drive=block.statespace(sc)), ["M"])
    bogie = rs.Bogie(2, 2.6, 3000.0, 2500.0, 1.2e6, 3.0e4)
    for speeds, kwargs in (([20.0], {}), ([20.0, 30.0], {}), ([20.0], {"bogie": bogie})):
        with pytest.raises(rs.SignalError, match="the matrices of block 'geared' " + cause) as err:
            sensitivity(sc, speeds, drive=block, **kwargs)
        assert "\n" not in str(err.value)
    fixed = block.statespace(sc)
    with pytest.raises(rs.SignalError, match=cause):
        sensitivity(sc, [20.0], drive=fixed)


# -- the command line -----------------------------------------------------------------------------------


@pytest.mark.parametrize("law", ["kalker", "polach"])
def test_cli_sensitivity_of_a_scenario_file_with_a_creep_law(capsys, tmp_path, law):
    from railstoch.cli import main
    from railstoch.scenario import DEFAULT_SCENARIO_TOML

    extra = {"kalker": 'law = "kalker"\ncreep_stiffness = 3.6e7\n',
             "polach": 'law = "polach"\npreset = "polach_dry"\ncreep_stiffness = 3.6e7\nrelaxation_length = 0.05\n'}
    text = DEFAULT_SCENARIO_TOML.replace("[adhesion]\ncreep_slope = 2.0", "[adhesion]\n" + extra[law] + "# ")
    assert text != DEFAULT_SCENARIO_TOML
    path = tmp_path / f"{law}.toml"
    path.write_text(text, encoding="utf-8")
    status = main(["sensitivity", str(path), "--speeds", "20,40", "--json"])
    out, err = capsys.readouterr()
    assert status == 0, err
    import json

    data = json.loads(out)
    sc = rs.load_scenario(path)
    ref = sensitivity(sc, [20.0, 40.0])
    entry = data["results"][1]["sensitivity"]["adhesion.creep_stiffness"]
    j = ref.parameters.index("adhesion.creep_stiffness")
    assert entry["d_sigma_M"] == ref.d_sigma["M"][1, j] and entry["unit"] == "N"  # the same computation
    status = main(["sensitivity", str(path), "--speeds", "30", "--top", "4"])
    out, err = capsys.readouterr()
    assert status == 0 and "adhesion." in out
    assert f"creep law {law!r}" in out.splitlines()[0]  # the header names the law that was differentiated


BOGIE_SECTION = ("\n[bogie]\nwheelsets = 2\nwheelset_spacing = 2.6\nframe_mass = 3000.0\nframe_pitch_inertia = 2500.0\n"
                 "secondary_stiffness = 1.2e6\nsecondary_damping = 3.0e4\n")


@pytest.mark.parametrize("law", ["kalker", "polach"])
def test_cli_sensitivity_of_a_bogie_file_with_a_creep_law(capsys, tmp_path, law):
    # A scenario file with a [bogie] section and a speed-dependent law: the file route gives what
    # sensitivity(…, bogie=…) gives for the same scenario and bogie (the same computation: equal
    # numbers), and the commands whose bogie model has the paper's constant creep slope refuse it
    # in one line with status 2.
    from railstoch.cli import main
    from railstoch.scenario import DEFAULT_SCENARIO_TOML

    extra = {"kalker": 'law = "kalker"\ncreep_stiffness = 3.6e7\n',
             "polach": 'law = "polach"\npreset = "polach_dry"\ncreep_stiffness = 3.6e7\nrelaxation_length = 0.05\n'}
    text = DEFAULT_SCENARIO_TOML.replace("[adhesion]\ncreep_slope = 2.0", "[adhesion]\n" + extra[law] + "# ")
    path = tmp_path / f"bogie_{law}.toml"
    path.write_text(text + BOGIE_SECTION, encoding="utf-8")
    sc = rs.load_scenario(path)
    assert sc.bogie is not None and sc.adhesion.law == law
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", rs.PlausibilityWarning)
        ref = sensitivity(sc.replace(bogie=None), [20.0, 40.0], bogie=sc.bogie)
        status = main(["sensitivity", str(path), "--speeds", "20,40", "--json"])
    out, err = capsys.readouterr()
    assert status == 0, err
    import json

    data = json.loads(out)
    j = ref.parameters.index("adhesion.creep_stiffness")
    entry = data["results"][1]["sensitivity"]["adhesion.creep_stiffness"]
    assert entry["d_sigma_M_1"] == ref.d_sigma["M_1"][1, j] and entry["unit"] == "N"
    assert "bogie.wheelset_spacing" in data["results"][0]["sensitivity"]
    assert data["results"][0]["sigma_M_1"] == ref.sigma["M_1"][0]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", rs.PlausibilityWarning)
        status = main(["sensitivity", str(path), "--speeds", "30", "--top", "4"])
    out, err = capsys.readouterr()
    assert status == 0 and f"creep law {law!r}" in out.splitlines()[0] and "σ_M_1" in out
    status = main(["analyze", str(path), "--speeds", "20"])
    out, err = capsys.readouterr()
    assert status == 2 and "the bogie model has the paper's constant creep slope" in err
    assert len(err.strip().splitlines()) == 1


def kalker_drive(th, thk, s_c, kc, gamma, mu0, t0, kx, r, v):
    """The built-in drive under Kalker's law written as a user's block that follows the speed:
    slope k_x/v, load sensitivity μ0 (railstoch.adhesion.linearisation)."""
    return drive_matrices(th, thk, s_c, kc, gamma, mu0, t0, 0.0, r, slope=kx / v, sensitivity=mu0)


def _kalker_drive_real(th, thk, s_c, kc, gamma, mu0, t0, kx, r, v):
    """The same, not complex-analytic (|v|): central differences, per speed."""
    return kalker_drive(th, thk, s_c, kc, gamma, mu0, t0, kx, r, np.abs(v))


@pytest.mark.parametrize("function, how, atol", [
    # The same arithmetic but for the order of a few operations: rounding, 1e-11.
    (kalker_drive, "complex step", 1e-11),
    # Central differences of the matrices, ~ε^(2/3) ≈ 4e-11 of their scale (measured 3e-11 in the
    # elasticities): 1e-9.
    (_kalker_drive_real, "central differences", 1e-9)])
def test_a_users_block_that_follows_the_speed_gives_the_built_in_kalker_numbers(function, how, atol):
    # The same equations as the built-in Kalker drive, formed per speed from the block's "speed"
    # parameter: σ, and the elasticity of each parameter in its own name, as the built-in law's.
    sc = kalker()
    d = sc.drive
    block = rs.BlockModel(function, {
        "th": d.motor_inertia, "thk": d.wheelset_inertia, "s_c": d.shaft_stiffness, "kc": d.shaft_damping,
        "gamma": d.motor_torque_slope, "mu0": "adhesion.adhesion_coefficient", "t0": "adhesion.static_wheel_load",
        "kx": 3.6e7, "r": "vehicle.wheel_radius", "v": "speed"}, units={"kx": "N"}, name="kalker")
    speeds = [10.0, 40.0]
    res = sensitivity(rs.default_scenario(), speeds, drive=block)
    ref = sensitivity(sc, speeds)
    assert res.derivatives["drive"].startswith(how)
    # The same model function on the same numbers, apart from the order of a few operations: 1e-12.
    np.testing.assert_allclose(res.sigma["M"], ref.sigma["M"], rtol=1e-12)
    pairs = {"drive.th": "drive.motor_inertia", "drive.s_c": "drive.shaft_stiffness", "drive.kx":
             "adhesion.creep_stiffness", "adhesion.adhesion_coefficient": "adhesion.adhesion_coefficient",
             "vehicle.wheel_radius": "vehicle.wheel_radius", "speed": "speed", "track.stiffness": "track.stiffness"}
    for mine, theirs in pairs.items():
        np.testing.assert_allclose(res.elasticity["M"][:, res.parameters.index(mine)],
                                   ref.elasticity["M"][:, ref.parameters.index(theirs)], rtol=0, atol=atol,
                                   err_msg=mine)
