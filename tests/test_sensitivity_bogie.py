"""The bogie's sensitivities (railstoch.sensitivity with ``bogie=``): its builder taking complex
steps, every derivative against a complex step of σ itself with the exact delays, and the errors.
The central differences of σ through the public covariance route are in test_sensitivity.py."""

import dataclasses
import importlib

import numpy as np
import pytest
import scipy.linalg

import railstoch as rs

from railstoch import (Bogie, ParameterError, SignalError, bogie_delays, bogie_system, covariance, default_scenario,
                       drive_model, sensitivity)
from railstoch.bogie import bogie_model_matrices

S = importlib.import_module("railstoch.sensitivity")  # the module (the name `sensitivity` is the function)

MATRIX_KEYS = ("mass", "damping", "stiffness", "input_matrix", "cq", "cv", "ca", "feedthrough")
#: Arguments of bogie_model_matrices after the number of wheelsets, as in its docstring's example
#: (m, mk, sv, kv, mp, sp, kp, a, mf, jf, ss, ks), and a Hertz contact stiffness.
NOMINAL = (1.5e4, 2.5e3, 2e6, 4e4, 300.0, 1e8, 1e5, 2.6, 3000.0, 2500.0, 1.2e6, 3.0e4)
KH = 1.4e9
#: Steps of the reference's iterative refinement [-]: each contracts the error by κε ~1e-11.
REFINE = 3


def _random_sets(rng, count):
    """``count`` parameter sets within ×/÷ 2 of NOMINAL (log-uniform), and Hertz stiffnesses."""
    factors = np.exp(rng.uniform(-np.log(2), np.log(2), size=(len(NOMINAL) + 1, count)))
    return [x * f for x, f in zip((*NOMINAL, KH), factors)]


@pytest.mark.parametrize("n, hertz", [(1, False), (2, False), (3, True), (4, True)])
def test_bogie_builder_takes_complex_steps(n, hertz):
    rng = np.random.default_rng(15 + n)
    *params, kh = _random_sets(rng, 300)
    kh = kh if hertz else None
    real = bogie_model_matrices(n, *params, kh=kh)
    # Complex arrays with zero imaginary parts: the same numbers, bit for bit (the builder forms
    # the same products and sums; a product with a zero imaginary part adds exact zeros).
    lifted = bogie_model_matrices(n, *(x.astype(complex) for x in params),
                                  kh=None if kh is None else kh.astype(complex))
    for key in MATRIX_KEYS:
        assert real[key].dtype == float and lifted[key].dtype == complex
        assert np.array_equal(lifted[key].real, real[key]) and not np.any(lifted[key].imag), key
    # A complex step in each parameter keeps its imaginary part through the builder (no float()
    # or abs() cast drops it): Im M(θ + ih)/h against central differences of the real builder.
    # The matrices are polynomials of degree ≤ 2 in each parameter (a enters squared through the
    # lever arms), so the central difference has no truncation error, and its rounding is
    # ~ε|M|/h_fd = 2e-11 of each matrix's scale at h_fd = 1e-5|θ|: 1e-9 of the scale with margin.
    args = list(params) + ([kh] if hertz else [])
    for j, x in enumerate(args):
        h, h_fd = 1e-20 * x, 1e-5 * x
        def build(k, value):
            moved = [value if i == k else y for i, y in enumerate(args)]
            return bogie_model_matrices(n, *moved[:12], kh=moved[12] if hertz else None)
        stepped = build(j, x + 1j * h)
        up, down = build(j, x + h_fd), build(j, x - h_fd)
        for key in MATRIX_KEYS:
            cs = stepped[key].imag / h.reshape(-1, *(1,) * (real[key].ndim - 1))
            fd = (up[key] - down[key]) / (2 * h_fd).reshape(-1, *(1,) * (real[key].ndim - 1))
            scale = np.max(np.abs(real[key]), axis=tuple(range(1, real[key].ndim)), keepdims=True)
            assert np.all(np.abs(cs - fd) <= 1e-9 * scale), (j, key)


def _sigma_complex(sc, bo, speed, output, name, step):
    """σ with parameter ``name`` moved by i·step, exact delays: the bogie's matrices of that one
    case (:func:`railstoch.sensitivity._bogie_build`, complex), the delays x_i/v (complex in v),
    and σ² = Σ_i c X_ii cᵀ + 2 Σ_{i<j} c e^{Aδ_ij} X_ij cᵀ through Kronecker solves and a complex
    matrix exponential, with transposes (not conjugates): analytic in the parameter, so Im σ / step
    is its derivative, by a route that shares the matrices' builder only (not the adjoints). In
    balanced coordinates, as the route under test, each Kronecker solve refined with residuals in
    extended precision (:data:`REFINE` steps): without, its forward error (ε times the operator's
    condition, ~1e5 with a Hertz contact) reached 2e-10 of σ."""
    table = S._parameter_table(sc, S._factored(sc.irregularity))
    values = {key: complex(v) for key, (v, _) in table.items()}
    values.update({f"bogie.{key}": complex(getattr(bo, key)) for key in S.BOGIE_UNITS})
    values["speed"] = complex(speed)
    values[name] += 1j * step
    a, b, c, d = (x[0] for x in S._bogie_build(sc, bo, {k: np.array([v]) for k, v in values.items()}, 1,
                                                 (output,)))
    assert not np.any(d)
    bal = S._balance(a.real)  # a real diagonal similarity (σ is invariant): the solve's conditioning
    a, b, c = a * bal[None, :] / bal[:, None], b / bal[:, None], c * bal[None, :]
    taus = [i * values["bogie.wheelset_spacing"] / values["speed"] for i in range(bo.wheelsets)]
    n = a.shape[0]
    kron = np.kron(np.eye(n), a) + np.kron(a, np.eye(n))
    lu, a_long = scipy.linalg.lu_factor(kron), a.astype(np.clongdouble)
    b_long, c_long = b.astype(np.clongdouble), c[0].astype(np.clongdouble)
    var = 0.0
    for i in range(bo.wheelsets):
        for j in range(i, bo.wheelsets):
            # b_i b_jᵀ, the solution and the form c e X cᵀ in extended precision: the operator's
            # condition (~1e5 with a Hertz contact) would amplify the float64 rounding of b_i b_jᵀ,
            # and the wheel force's form is 1e4 times smaller than |c||X||c|ᵀ.
            f = np.outer(b_long[:, i], b_long[:, j])
            x = scipy.linalg.lu_solve(lu, -f.astype(complex).reshape(-1, order="F")).reshape(n, n, order="F")
            x = x.astype(np.clongdouble)
            for _ in range(REFINE):  # residuals A X + X Aᵀ + F in extended precision: the error to ~ε_long·cond
                r = a_long @ x + x @ a_long.T + f
                x += scipy.linalg.lu_solve(lu, -r.astype(complex).reshape(-1, order="F")).reshape(n, n, order="F")
            e = scipy.linalg.expm(a * (taus[j] - taus[i])) if j > i else np.eye(n)
            var = var + (1.0 if i == j else 2.0) * (c_long @ e.astype(np.clongdouble) @ x @ c_long)
    return np.sqrt(complex(var))


#: The parameters that move the delays, a corner and the contact: those checked for three
#: wheelsets (each of their σ takes Kronecker solves of order 32², about 0.1 s per parameter).
DELAY_PARAMETERS = ("speed", "bogie.wheelset_spacing", "irregularity.pole_2", "track.contact_stiffness")


@pytest.mark.parametrize("n, contact, speed, outputs, only", [(2, None, 20.0, ("M_2", "z_f"), None),
                                                               (2, 1.4e9, 60.0, ("M_1", "T_2"), None),
                                                               (3, 1.4e9, 35.0, ("M_1", "T_3"), DELAY_PARAMETERS)])
def test_every_bogie_derivative_matches_complex_step_of_sigma(n, contact, speed, outputs, only):
    sc = default_scenario()
    sc = sc.replace(track=dataclasses.replace(sc.track, contact_stiffness=contact))
    bo = Bogie(n, 2.6, 3000.0, 2500.0, 1.2e6, 3.0e4)
    res = sensitivity(sc, [speed], outputs=outputs, bogie=bo)
    checked = [j for j, name in enumerate(res.parameters) if only is None or name in only]
    assert len(checked) == (len(res.parameters) if only is None else len(only))
    for y in outputs:
        sigma = res.sigma[y][0]
        for j in checked:
            name, value = res.parameters[j], float(res.values[0, j])
            step = 1e-20 * (abs(value) or 1.0)
            cs = _sigma_complex(sc, bo, speed, y, name, step).imag / step
            # In elasticity units. Both routes form b_i b_jᵀ, the solutions and the forms in extended
            # precision (the Lyapunov operator's condition, ~1e5 with a Hertz contact, amplified the
            # float64 rounding of b_i b_jᵀ to 1.1e-10 in the speed elasticity of T_3 of three
            # wheelsets, against a 50-digit reference); what is left is the float64 matrix
            # exponential and its Fréchet derivative over ‖Aδ‖ up to 760 (~1e3 ε relative).
            # Measured ≤ 3e-14 for two wheelsets, ≤ 1.2e-11 for three (T_2, the speed); 1e-10
            # leaves a margin of 8 over the worst.
            assert abs(value * (res.d_sigma[y][0, j] - cs) / sigma) <= 1e-10, (y, name)
        # σ itself: the same sum by two solvers (refined Schur, Kronecker), extended-precision
        # forms: rounding only (measured ≤ 1e-13).
        assert abs(_sigma_complex(sc, bo, speed, y, "speed", 0.0).real / sigma - 1) <= 1e-12


def test_complex_step_and_former_central_differences_agree():
    # The former route (central differences of bogie_system's matrices, step 1e-5) is accurate to
    # ~1e-9 of each elasticity's scale (BOGIE_STEP's truncation and rounding); both give the same σ
    # (the same model, in another order of the states) to rounding.
    sc = default_scenario()
    bo = Bogie(2, 2.6, 3000.0, 2500.0, 1.2e6, 3.0e4)
    speeds = np.array([25.0])
    new = S._bogie_sensitivity(sc, bo, speeds, ("M_1",), 3.0)
    old = S._bogie_sensitivity(sc, bo, speeds, ("M_1",), 3.0, S._bogie_central_derivatives)
    assert new.sigma["M_1"][0] == pytest.approx(old.sigma["M_1"][0], rel=1e-13)  # two orders of states
    np.testing.assert_allclose(new.elasticity["M_1"], old.elasticity["M_1"], rtol=0, atol=1e-8)


def test_bogie_errors_are_one_line():
    sc = default_scenario()
    bo = Bogie(2, 2.6, 3000.0, 2500.0, 1.2e6, 3.0e4)
    with pytest.raises(SignalError, match="the bogie has no output 'X_1'") as err:
        sensitivity(sc, [20.0], outputs=("X_1",), bogie=bo)
    assert "\n" not in str(err.value)
    # With rigid contact the wheel force has the direct term m_k m_p/(m_k + m_p) ddu: infinite σ.
    with pytest.raises(ParameterError, match=r"σ of output 'T_1' is infinite at 20 \[m/s\]"):
        sensitivity(sc, [20.0], outputs=("T_1",), bogie=bo)


def _sigma_with_law(sc, bo, speed):
    """σ_M1 by the public route: the drive linearised at the speed (drive_model(speed=…)) for
    every wheelset of bogie_system, and covariance with the exact delays."""
    drive = drive_model(sc.drive, sc.adhesion, sc.vehicle.wheel_radius, speed=speed)
    system = bogie_system(sc, bo, speed, drive=drive, outputs=["M_1"])
    return covariance(system, delays=bogie_delays(bo, speed), rtol=1e-12).std("M_1")


def test_bogie_with_a_speed_dependent_creep_law_matches_central_differences():
    # Polach's law (dry preset) with creep relaxation: the drive of every wheelset linearised at
    # the operating point of the speed. Each derivative against central differences of the public
    # route at h = 1e-5|θ| (one-sided, second order, at a bound): truncation h²|σ‴|/6 and rounding
    # ε_σ σ/h, each ~1e-10 of σ/θ (measured: ≤ 1e-10 in elasticity units for every parameter,
    # ≤ 5e-9 relative where |e| ≥ 1e-2); 1e-8 of σ/θ and 1e-7 relative leave a margin of 20–100.
    sc = default_scenario()
    sc = sc.replace(adhesion=dataclasses.replace(sc.adhesion, law="polach", preset="polach_dry",
                                                 creep_stiffness=3.6e7, relaxation_length=0.05))
    bo = Bogie(2, 2.6, 3000.0, 2500.0, 1.2e6, 3.0e4)
    speed = 30.0
    res = sensitivity(sc, [speed], bogie=bo)
    sigma = _sigma_with_law(sc, bo, speed)
    assert res.sigma["M_1"][0] == pytest.approx(sigma, rel=1e-11)  # two refined solvers
    assert "adhesion.creep_stiffness" in res.parameters and "adhesion.relaxation_length" in res.parameters
    for j, name in enumerate(res.parameters):
        value = float(res.values[0, j])
        h = 1e-5 * (abs(value) or 1.0)

        def f(x):
            if name == "speed":
                return _sigma_with_law(sc, bo, x)
            return _sigma_with_law(*S._with_parameter(sc, bo, name, x), speed)

        if name == "adhesion.adhesion_reduction":  # at its bound 1: a one-sided second-order difference
            fd = (3 * f(value) - 4 * f(value - h) + f(value - 2 * h)) / (2 * h)
        else:
            fd = (f(value + h) - f(value - h)) / (2 * h)
        exact = res.d_sigma["M_1"][0, j]
        assert abs(fd - exact) <= 1e-8 * sigma / (abs(value) or 1.0), name
        if abs(res.elasticity["M_1"][0, j]) >= 1e-2:
            assert abs(fd - exact) <= 1e-7 * abs(exact), name


# -- a user's drive on every wheelset ------------------------------------------------------------------

# The five-state geared drive of tests/test_user_blocks.py (motor, gear and wheelset discs).
from test_user_blocks import DEFAULTS, UNITS, three_inertia_drive  # noqa: E402

import control as ct  # noqa: E402

from railstoch import BlockModel, RailstochWarning  # noqa: E402


def _not_analytic(th_m, th_g, thk, s1, k1, s2, k2, gamma, mu0, t0, beta, r):
    """The geared drive written for real numbers only: the gear stiffness through np.abs (a complex
    input passes, but the derivative of |s2| along i·h is lost): not complex-analytic."""
    return three_inertia_drive(th_m, th_g, thk, s1, k1, np.abs(s2), k2, gamma, mu0, t0, beta, r)


def _sigma_with_block(sc, bo, speed, block, values):
    """σ_M1 by the public route: the block's StateSpace of one case (``values`` its own parameters)
    for every wheelset of bogie_system, covariance with the exact delays."""
    system = bogie_system(sc, bo, speed, drive=block.statespace(sc, **values), outputs=["M_1"])
    return covariance(system, delays=bogie_delays(bo, speed), rtol=1e-12).std("M_1")


@pytest.mark.parametrize("function, how", [(three_inertia_drive, "complex step"),
                                           (_not_analytic, "central differences")])
def test_a_users_drive_on_a_bogie_matches_central_differences(function, how):
    # Every derivative (the block's own parameters, the fields it follows, the bogie's, the
    # spectrum's and the speed) against central differences of σ through bogie_system with the
    # block's StateSpace and covariance with the delays, h = 1e-5|θ|: truncation h²|σ‴|/6 and
    # rounding ε_σσ/h (ε_σ ~1e-15, the refined solver's), each ~1e-10 of σ/θ (measured 2.2e-10 in
    # elasticity units and 6e-9 relative where |e| ≥ 1e-2, on both routes, as for the built-in
    # drive above). The block's central-difference route adds its matrices' own error,
    # ~ε^(2/3) = 4e-11 of their scale (BLOCK_STEP). 1e-8 of σ/θ and 1e-7 relative leave margins
    # of 45 and 17.
    block = BlockModel(function, DEFAULTS, units=UNITS, name="geared")
    sc = default_scenario()
    bo = Bogie(2, 2.6, 3000.0, 2500.0, 1.2e6, 3.0e4)
    speed = 30.0
    res = sensitivity(sc, [speed], bogie=bo, drive=block)
    assert res.derivatives["drive"].startswith(how)
    own = [f"drive.{k}" for k, v in DEFAULTS.items() if not isinstance(v, str)]
    assert [n for n in res.parameters if n.startswith("drive.")] == own  # the block's, not the scenario's
    assert res.units[res.parameters.index("drive.s1")] == "N m/rad"
    sigma = _sigma_with_block(sc, bo, speed, block, {})
    assert res.sigma["M_1"][0] == pytest.approx(sigma, rel=1e-11)  # two refined solvers
    for j, name in enumerate(res.parameters):
        value = float(res.values[0, j])
        h = 1e-5 * (abs(value) or 1.0)

        def f(x):
            if name == "speed":
                return _sigma_with_block(sc, bo, x, block, {})
            if name in own:
                return _sigma_with_block(sc, bo, speed, block, {name.partition(".")[2]: x})
            return _sigma_with_block(*S._with_parameter(sc, bo, name, x), speed, block, {})

        fd = (f(value + h) - f(value - h)) / (2 * h)
        exact = res.d_sigma["M_1"][0, j]
        assert abs(fd - exact) <= 1e-8 * sigma / (abs(value) or 1.0), name
        if abs(res.elasticity["M_1"][0, j]) >= 1e-2:
            assert abs(fd - exact) <= 1e-7 * abs(exact), name


def test_a_users_drive_on_a_bogie_two_routes_agree():
    # The same drive by complex step and by central differences of its matrices: those differences
    # are accurate to ~ε^(2/3) = 4e-11 of the matrices' scale, carried through the bogie exactly;
    # 1e-9 in elasticity units is that error amplified 25 times (measured: 4e-12).
    sc = default_scenario()
    bo = Bogie(3, 2.6, 3000.0, 2500.0, 1.2e6, 3.0e4)
    a = sensitivity(sc, [40.0], outputs=("M_1", "M_3"), bogie=bo,
                    drive=BlockModel(three_inertia_drive, DEFAULTS, units=UNITS, name="geared"))
    b = sensitivity(sc, [40.0], outputs=("M_1", "M_3"), bogie=bo,
                    drive=BlockModel(_not_analytic, DEFAULTS, units=UNITS, name="geared"))
    assert a.parameters == b.parameters
    for y in ("M_1", "M_3"):
        assert a.sigma[y][0] == b.sigma[y][0]  # the nominal matrices are the same numbers
        np.testing.assert_allclose(a.elasticity[y], b.elasticity[y], rtol=0, atol=1e-9)


def test_a_fixed_statespace_drive_on_a_bogie_has_no_parameters_of_its_own():
    # The built-in drive as a fixed StateSpace: the same σ and the same derivatives in every
    # parameter outside the drive (the same model; rounding apart, 1e-11 in elasticity units, the
    # accuracy of the delayed gradient's solves); the scenario's drive fields are gone.
    sc = default_scenario()
    bo = Bogie(2, 2.6, 3000.0, 2500.0, 1.2e6, 3.0e4)
    fixed = drive_model(sc.drive, sc.adhesion, sc.vehicle.wheel_radius)
    res = sensitivity(sc, [25.0], bogie=bo, drive=fixed)
    ref = sensitivity(sc, [25.0], bogie=bo)
    assert res.derivatives["drive"].startswith("none")
    assert not any(n.startswith("drive.") for n in res.parameters)
    assert res.sigma["M_1"][0] == pytest.approx(ref.sigma["M_1"][0], rel=1e-12)
    for j, name in enumerate(res.parameters):
        if name.startswith("adhesion."):  # the fixed drive does not follow them
            assert res.d_sigma["M_1"][0, j] == 0.0
        elif name != "vehicle.wheel_radius":
            assert res.elasticity["M_1"][0, j] == pytest.approx(
                ref.elasticity["M_1"][0, ref.parameters.index(name)], abs=1e-11), name


def test_a_users_drive_replaces_a_bogies_creep_law_with_a_warning():
    sc = default_scenario()
    sc = sc.replace(adhesion=dataclasses.replace(sc.adhesion, law="kalker", creep_stiffness=3.6e7))
    bo = Bogie(2, 2.6, 3000.0, 2500.0, 1.2e6, 3.0e4)
    block = BlockModel(three_inertia_drive, DEFAULTS, units=UNITS, name="geared")
    with pytest.warns(RailstochWarning, match="does not enter a user's drive block"):
        res = sensitivity(sc, [25.0], bogie=bo, drive=block)
    assert res.d_sigma["M_1"][0, res.parameters.index("adhesion.creep_stiffness")] == 0.0


def test_bad_blocks_on_a_bogie_are_one_line():
    sc = default_scenario()
    bo = Bogie(2, 2.6, 3000.0, 2500.0, 1.2e6, 3.0e4)
    two_inputs = ct.ss([[-1.0]], [[1.0, 1.0]], [[1.0]], [[0.0, 0.0]], inputs=["T", "M_m"], outputs=["M"])
    with pytest.raises(SignalError, match="must have the single input 'T' \\[N\\] and the output 'M'") as err:
        sensitivity(sc, [20.0], bogie=bo, drive=two_inputs)
    assert "\n" not in str(err.value)
    vertical = BlockModel(three_inertia_drive, DEFAULTS, units=UNITS, name="geared")  # (refused before any use)
    with pytest.raises(ParameterError, match="a bogie's vertical model is its own") as err:
        sensitivity(sc, [20.0], bogie=bo, vertical=vertical)
    assert "\n" not in str(err.value)


def test_a_users_drive_that_follows_the_speed_on_a_bogie_gives_the_built_in_kalker_numbers():
    # Kalker's drive written as a user's block that follows the speed (tests/test_sensitivity_laws.py),
    # on every wheelset of a bogie under the paper's scenario, against the bogie under the built-in
    # Kalker law: the same model function on the same numbers per speed (the block by complex step,
    # per speed), apart from the order of a few operations: σ to 1e-12, elasticities to 1e-11
    # (measured: σ equal, elasticities 1e-14).
    from test_sensitivity_laws import kalker_drive

    sc = default_scenario()
    d = sc.drive
    block = BlockModel(kalker_drive, {
        "th": d.motor_inertia, "thk": d.wheelset_inertia, "s_c": d.shaft_stiffness, "kc": d.shaft_damping,
        "gamma": d.motor_torque_slope, "mu0": "adhesion.adhesion_coefficient", "t0": "adhesion.static_wheel_load",
        "kx": 3.6e7, "r": "vehicle.wheel_radius", "v": "speed"}, units={"kx": "N"}, name="kalker")
    kalker = sc.replace(adhesion=dataclasses.replace(sc.adhesion, law="kalker", creep_stiffness=3.6e7))
    bo = Bogie(2, 2.6, 3000.0, 2500.0, 1.2e6, 3.0e4)
    res = sensitivity(sc, [10.0, 40.0], outputs=("M_1", "M_2"), bogie=bo, drive=block)
    ref = sensitivity(kalker, [10.0, 40.0], outputs=("M_1", "M_2"), bogie=bo)
    assert res.derivatives["drive"] == "complex step"
    pairs = {"drive.th": "drive.motor_inertia", "drive.s_c": "drive.shaft_stiffness", "drive.kx":
             "adhesion.creep_stiffness", "adhesion.adhesion_coefficient": "adhesion.adhesion_coefficient",
             "speed": "speed", "bogie.wheelset_spacing": "bogie.wheelset_spacing", "track.stiffness": "track.stiffness"}
    for y in ("M_1", "M_2"):
        np.testing.assert_allclose(res.sigma[y], ref.sigma[y], rtol=1e-12)
        for mine, theirs in pairs.items():
            np.testing.assert_allclose(res.elasticity[y][:, res.parameters.index(mine)],
                                       ref.elasticity[y][:, ref.parameters.index(theirs)], rtol=0, atol=1e-11,
                                       err_msg=f"{y} {mine}")


def test_bogie_warns_of_wheel_unloading_with_the_worst_wheel_force(tmp_path):
    # The wheel forces' variances come from the first output's delayed solves (the same X_ij and
    # e^{Aδ}); the ratio is that of the most loaded wheelset, as analyze_bogie computes it per
    # wheelset (its batched route, refined to ~1e-12; 1e-10 covers both routes' rounding).
    sc = rs.default_scenario()
    sc = sc.replace(track=dataclasses.replace(sc.track, contact_stiffness=2.8e9))
    bo = rs.Bogie(2, 2.6, 3000.0, 2500.0, 1.2e6, 3.0e4)
    speeds = [30.0, 100.0]
    ref = [max(w.unloading_ratio for w in r.wheelsets) for r in rs.analyze_bogie(sc.replace(bogie=bo), speeds)]
    assert ref[0] < 1 < ref[1]  # (the case: unloading at 100 m/s only)
    for outputs in (("M_1",), ("M_1", "T_2"), ("T_1", "T_2")):  # (the last: every wheel force an output)
        with pytest.warns(rs.UnloadingWarning, match=r"at 100 \[m/s\]"):
            res = rs.sensitivity(sc, speeds, outputs, bogie=bo)
        np.testing.assert_allclose(res.unloading_ratio, ref, rtol=1e-10)
    rigid = rs.sensitivity(rs.default_scenario(), [30.0], bogie=bo)
    assert rigid.unloading_ratio is None


@pytest.mark.parametrize("outputs, match", [(5, "must be a sequence of signal names"),
                                            ([], "must name at least one signal"),
                                            ([3], "must be signal names"),
                                            (["M_1", "M_1"], "must be distinct")])
def test_bogie_outputs_are_checked_in_one_line(outputs, match):
    bo = rs.Bogie(2, 2.6, 3000.0, 2500.0, 1.2e6, 3.0e4)
    with pytest.raises(rs.ParameterError, match=match):
        rs.sensitivity(rs.default_scenario(), [30.0], outputs, bogie=bo)


def test_a_bogie_variance_that_is_not_positive_is_an_accuracy_error(monkeypatch):
    # The delayed sum of large correlated terms can come out negative where it lies below their
    # rounding: one line naming the output, not a math domain error from its square root.
    module = importlib.import_module("railstoch.sensitivity")
    real = module._delayed_gradient

    def negative(*args, **kwargs):
        got = real(*args, **kwargs)
        return (-abs(got[0]), *got[1:])

    monkeypatch.setattr(module, "_delayed_gradient", negative)
    bo = rs.Bogie(2, 2.6, 3000.0, 2500.0, 1.2e6, 3.0e4)
    with pytest.raises(rs.AccuracyError, match=r"output 'M_1' of the bogie at 30 \[m/s\] comes out -"):
        rs.sensitivity(rs.default_scenario(), [30.0], bogie=bo)


def test_analyze_bogie_warns_of_unloading_as_analyze_does():
    # The API as the command line: the wheelset nearest to unloading at each speed speaks for it.
    sc = rs.default_scenario()
    sc = sc.replace(track=dataclasses.replace(sc.track, contact_stiffness=2.8e9),
                    bogie=rs.Bogie(2, 2.6, 3000.0, 2500.0, 1.2e6, 3.0e4))
    with pytest.warns(rs.UnloadingWarning, match=r"at 100 \[m/s\]: the wheel unloads"):
        rows = rs.analyze_bogie(sc, [30.0, 100.0])
    assert max(w.unloading_ratio for w in rows[1].wheelsets) > 1 > max(w.unloading_ratio for w in rows[0].wheelsets)
