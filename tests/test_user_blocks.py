"""A user's block on the batched study engine: the same σ as covariance() case by case."""

import types

import control as ct
import warnings

import numpy as np
import pytest

import railstoch as rs
from railstoch import _study_engine
from railstoch.drive import drive_matrices
from railstoch.mechanics import matrices_statespace, stack_matrix, state_matrices, statespace_matrices
from railstoch.vertical import vertical_matrices
from conftest import with_hertz


def three_inertia_drive(th_m, th_g, thk, s1, k1, s2, k2, gamma, mu0, t0, beta, r):
    r"""A drive with a gear stage between motor and wheelset, all referred to the axle.

    Coordinates :math:`q = [\theta_1, \theta_2, \Phi_k]`: the twists motor–gear and
    gear–wheelset and the wheelset angle (cyclic), with :math:`\Phi_g = \theta_2 + \Phi_k`,
    :math:`\Phi_m = \theta_1 + \theta_2 + \Phi_k`. Newton for the three discs:
    :math:`\Theta_m\ddot\Phi_m + k_1\dot\theta_1 + s_1\theta_1 - \gamma\dot\Phi_m = 0`,
    :math:`\Theta_g\ddot\Phi_g - k_1\dot\theta_1 - s_1\theta_1 + k_2\dot\theta_2 + s_2\theta_2 = 0`,
    :math:`\Theta_k\ddot\Phi_k - k_2\dot\theta_2 - s_2\theta_2 + T_0\beta r^2\dot\Phi_k = -\mu_0 r\tilde T`.
    Five states: θ1, θ2, their rates, and the wheelset speed.
    """
    o = 0.0
    return dict(
        coordinates=("twist_1", "twist_2", "phi_k"), velocities=("dtwist_1", "dtwist_2", "omega_k"),
        inputs=("T",), outputs=("M", "M_motor"), units=("N m", "N m"),
        mass=stack_matrix([[th_m, th_m, th_m], [o, th_g, th_g], [o, o, thk]]),
        damping=stack_matrix([[k1 - gamma, -gamma, -gamma], [-k1, k2, o], [o, -k2, t0 * beta * r**2]]),
        stiffness=stack_matrix([[s1, o, o], [-s1, s2, o], [o, -s2, o]]),
        input_matrix=stack_matrix([[o], [o], [-mu0 * r]]),
        cq=stack_matrix([[o, s2, o], [s1, o, o]]),
        cv=stack_matrix([[o, o, o], [o, o, o]]),
        ca=stack_matrix([[o, o, o], [o, o, o]]),
        feedthrough=stack_matrix([[o], [o]]),
    )


DEFAULTS = {"th_m": 300.0, "th_g": 120.0, "thk": 250.0, "s1": 4e6, "k1": 400.0, "s2": 2e6, "k2": 300.0,
            "gamma": -2000.0, "mu0": "adhesion.adhesion_coefficient", "t0": "adhesion.static_wheel_load",
            "beta": "adhesion.creep_slope", "r": "vehicle.wheel_radius"}
UNITS = {"th_m": "kg m²", "th_g": "kg m²", "thk": "kg m²", "s1": "N m/rad", "k1": "N m s/rad", "s2": "N m/rad",
         "k2": "N m s/rad", "gamma": "N m s/rad"}
GEARED = rs.BlockModel(three_inertia_drive, DEFAULTS, units=UNITS, name="geared")


def random_cases(rng, n):
    return {
        "speed": rng.uniform(2.0, 90.0, n),
        "drive.th_m": rng.uniform(150.0, 600.0, n),
        "drive.s1": 10 ** rng.uniform(6.0, 7.0, n),
        "drive.s2": 10 ** rng.uniform(6.0, 6.8, n),
        "drive.gamma": rng.uniform(-8000.0, -500.0, n),
        "adhesion.creep_slope": rng.uniform(0.5, 5.0, n),
    }


def per_case_sigma(sc, block, case, outputs):
    """σ of ``outputs`` by the core solver on the case's own system (the exact route)."""
    fields = {k: v for k, v in case.items() if not k.startswith("drive.")}
    one = rs.case_scenario(sc, fields)
    values = {k.split(".", 1)[1]: v for k, v in case.items() if k.startswith("drive.")}
    drive = block.statespace(one, **values) if isinstance(block, rs.BlockModel) else block
    cov = rs.covariance(rs.track_vehicle_system(one, case["speed"], drive=drive, outputs=list(outputs)))
    return [cov.std(y) for y in outputs]


@pytest.mark.parametrize("hertz", [False, True])
def test_a_users_geared_drive_gives_the_per_case_covariance(hertz):
    sc = with_hertz(rs.default_scenario()) if hertz else rs.default_scenario()
    rng = np.random.default_rng(7 + hertz)
    cases = random_cases(rng, 12)
    res = rs.evaluate(sc, cases, outputs=("M", "M_motor", "T"), drive=GEARED)
    assert res["route"].tolist() == ["batched"] * 12 and res["status"].tolist() == ["ok"] * 12
    assert res.units["drive.s1"] == "N m/rad" and res.units["sigma_M_motor"] == "N m"
    for i in range(12):
        case = {k: float(v[i]) for k, v in cases.items()}
        want = per_case_sigma(sc, GEARED, case, ("M", "M_motor", "T"))
        # The promise of the fast route (docs/studies.md): 1e-9 against the core solver,
        # which is itself accurate to ~1e-12 rigid and ~2e-9 Hertz over wide ranges.
        np.testing.assert_allclose([res["sigma_M"][i], res["sigma_M_motor"][i], res["sigma_T"][i]], want,
                                   rtol=1e-9, atol=0)


def test_a_fixed_statespace_drive_gives_the_built_in_numbers():
    sc = rs.default_scenario()
    fixed = rs.drive_model(sc.drive, sc.adhesion, sc.vehicle.wheel_radius)
    speeds = np.array([1.0, 7.0, 30.0, 80.0])
    res = rs.evaluate(sc, {"speed": speeds}, outputs=("M", "F_k", "omega_k"), drive=fixed)
    built_in = rs.evaluate(sc, {"speed": speeds}, outputs=("M", "F_k", "omega_k"))
    for y in ("M", "F_k", "omega_k"):
        # Two realisations of one drive (the second-order matrices, and M = I, K = -A of its
        # StateSpace): different polynomial coefficients, rounded differently; 1e-9 as above.
        np.testing.assert_allclose(res[f"sigma_{y}"], built_in[f"sigma_{y}"], rtol=1e-9, atol=0)
    assert res.units["sigma_M"] == "N m"  # the signal contract's unit, a StateSpace has none
    assert res.units == built_in.units  # every signal of the contract by its registry unit (σ_F_k [N], …)
    # A fixed block has no parameters to vary: the scenario's drive fields are not study fields.
    with pytest.raises(rs.ParameterError, match=r"unknown study field 'drive.shaft_stiffness'"):
        rs.evaluate(sc, {"speed": speeds, "drive.shaft_stiffness": 2e6}, drive=fixed)


def test_a_users_vertical_block_written_with_the_built_in_equations_changes_nothing():
    sc = rs.default_scenario()
    keys = {"m": "vehicle.sprung_mass", "mk": "vehicle.wheelset_mass", "sv": "vehicle.suspension_stiffness",
            "kv": "vehicle.suspension_damping", "mp": "track.mass", "sp": "track.stiffness", "kp": "track.damping"}
    block = rs.BlockModel(vertical_matrices, keys, name="vertical")
    cases = {"speed": np.array([5.0, 20.0, 60.0]), "track.stiffness": np.array([6e7, 1e8, 1.8e8])}
    res = rs.evaluate(sc, cases, outputs=("M", "z"), vertical=block)
    built_in = rs.evaluate(sc, cases, outputs=("M", "z"))
    # The same model function on the same numbers: the same floating-point operations.
    np.testing.assert_array_equal(res["sigma_M"], built_in["sigma_M"])
    np.testing.assert_array_equal(res["sigma_z"], built_in["sigma_z"])


def test_a_block_parameter_varies_through_vary_in_a_sweep():
    sc = rs.default_scenario()
    res = rs.sweep(sc, [10.0, 40.0], {"drive.s2": [1.5e6, 3e6]}, drive=GEARED)
    assert res["drive.s2"].tolist() == [1.5e6, 1.5e6, 3e6, 3e6]
    assert res.header()[:3] == ["drive.s2 [N m/rad]", "speed [m/s]", "sigma_M [N m]"]
    for i in range(4):
        case = {"speed": float(res["speed"][i]), "drive.s2": float(res["drive.s2"][i])}
        [want] = per_case_sigma(sc, GEARED, case, ("M",))
        assert res["sigma_M"][i] == pytest.approx(want, rel=1e-9)  # the fast route's promise
    # the stability margin comes from the blocks' eigenvalues, one per distinct combination
    for i in range(4):
        one = rs.case_scenario(sc, {"speed": float(res["speed"][i])})
        system = rs.track_vehicle_system(one, float(res["speed"][i]),
                                         drive=GEARED.statespace(one, s2=float(res["drive.s2"][i])))
        eig = np.linalg.eigvals(np.asarray(system.A))
        # block eigenvalues against those of the interconnection: rounding relative to max |λ|
        assert res["max_real_eigenvalue"][i] == pytest.approx(eig.real.max(), abs=1e-9 * np.abs(eig).max())


def test_cases_the_fast_route_does_not_trust_go_to_the_exact_route_with_their_block(monkeypatch):
    monkeypatch.setattr(_study_engine, "FAST_RTOL", -1.0)  # no error estimate passes
    sc = rs.default_scenario()
    cases = {"speed": [12.0, 50.0], "drive.th_g": [80.0, 200.0]}
    res = rs.evaluate(sc, cases, drive=GEARED)
    assert res["route"].tolist() == ["lyapunov", "lyapunov"]
    for i in range(2):
        [want] = per_case_sigma(sc, GEARED, {k: v[i] for k, v in cases.items()}, ("M",))
        assert res["sigma_M"][i] == want  # literally the core solver's number


def test_an_unstable_users_drive_is_reported_per_case():
    sc = rs.default_scenario()
    res = rs.evaluate(sc, {"speed": 20.0, "drive.gamma": [-2000.0, 5e4]}, drive=GEARED)
    assert res["status"].tolist() == ["ok", "unstable"]
    assert np.isnan(res["sigma_M"][1]) and res["max_real_eigenvalue"][1] > 0


def test_a_block_that_breaks_the_signal_contract_is_refused():
    sc = rs.default_scenario()
    lag = ct.ss([[-5.0]], [[5.0]], [[1.0]], [[0.0]], inputs=["F"], outputs=["M"], states=["x"], name="lag")
    with pytest.raises(rs.SignalError, match=r"input 'F' of the drive block is not an output of the vertical"):
        rs.evaluate(sc, {"speed": 10.0}, drive=lag)
    silent = ct.ss([[-5.0]], [[5.0]], [[1.0]], [[0.0]], inputs=["T"], outputs=["Q"], states=["x"], name="silent")
    with pytest.raises(rs.SignalError, match=r"no output 'M'"):
        rs.evaluate(sc, {"speed": 10.0}, drive=silent)
    with pytest.raises(rs.SignalError, match=r"must be a railstoch.BlockModel or a control.StateSpace"):
        rs.evaluate(sc, {"speed": 10.0}, drive="geared")
    with pytest.raises(rs.SignalError, match=r"the default of `s1` must be a number or a study field name"):
        rs.BlockModel(three_inertia_drive, {**DEFAULTS, "s1": [1.0]})
    with pytest.raises(rs.ParameterError, match=r"`drive.s1` must be finite \[N m/rad\], got nan"):
        rs.evaluate(sc, {"speed": 10.0, "drive.s1": np.nan}, drive=GEARED)
    with pytest.raises(rs.ParameterError, match=r"unknown study field 'drive.s3'.*drive\.s1 \[N m/rad\]"):
        rs.sweep(sc, [10.0], {"drive.s3": [1.0]}, drive=GEARED)


def test_one_builder_gives_a_fixed_statespace_back_from_its_first_order_form():
    sys = rs.drive_model(rs.default_scenario().drive, rs.default_scenario().adhesion, 0.625)
    back = matrices_statespace(statespace_matrices(sys), name="back")
    # M = I is inverted exactly and -(I (-A)) = A: the same matrices, bit for bit.
    for got, want in ((back.A, sys.A), (back.B, sys.B), (back.C, sys.C), (back.D, sys.D)):
        np.testing.assert_array_equal(got, want)
    assert back.state_labels == sys.state_labels


def test_the_one_builder_gives_the_same_matrices_for_a_batch_and_for_each_case():
    t0 = np.array([1.5e5, 2e5, 2.5e5])
    A, B, C, D, states = state_matrices(drive_matrices(450.0, 250.0, 3e6, 500.0, -2000.0, 0.15, t0, 2.0, 0.625))
    for i, t in enumerate(t0):
        a, b, c, d, _ = state_matrices(drive_matrices(450.0, 250.0, 3e6, 500.0, -2000.0, 0.15, t, 2.0, 0.625))
        # batched and single inverse of the same 2×2 mass matrix: LAPACK on the same numbers
        np.testing.assert_allclose(A[i], a, rtol=1e-15, atol=0)
        np.testing.assert_allclose(C[i], c, rtol=1e-15, atol=0)
    assert states == ["twist", "dtwist", "omega_k"]


def test_a_speed_dependent_adhesion_makes_the_drive_polynomials_per_case():
    # The adhesion law or creep relaxation makes the built-in drive a function of the speed:
    # its block polynomials must then be formed per case, not once per parameter combination.
    constant = types.SimpleNamespace(adhesion=types.SimpleNamespace())
    assert not _study_engine.drive_depends_on_speed(constant)
    assert _study_engine.drive_depends_on_speed(types.SimpleNamespace(adhesion=types.SimpleNamespace(law="polach")))
    relaxed = types.SimpleNamespace(adhesion=types.SimpleNamespace(law="constant", relaxation_length=0.3))
    assert _study_engine.drive_depends_on_speed(relaxed)


def test_a_larger_block_gets_a_larger_rounding_bound_in_its_error_estimate():
    # A fixed 5-state StateSpace is a block of five coordinates (M = I, K = -A): its cofactor
    # expansion has 5! terms instead of 3!, and the perturbation of its polynomials grows with
    # them (_batched.formation_ops), so its estimate is at least that of the 3-coordinate form.
    sc = rs.default_scenario()
    fixed = GEARED.statespace(sc)
    cases = {"speed": np.array([5.0, 20.0, 60.0])}
    as_statespace = rs.evaluate(sc, cases, drive=fixed)
    as_block = rs.evaluate(sc, cases, drive=GEARED)
    # two realisations of one drive, each within the fast route's promise of 1e-9
    np.testing.assert_allclose(as_statespace["sigma_M"], as_block["sigma_M"], rtol=1e-9, atol=0)
    assert (as_statespace["error_estimate"] > as_block["error_estimate"]).all()
    assert (as_statespace["route"] == "batched").all()


def speed_dependent_drive(th, thk, s_c, kc, gamma, mu0, t0, k_creep, v, r):
    """The built-in drive with the creep slope of a linear (Kalker-like) creep law: the
    force per creepage is fixed, so the slope per slip velocity, β = k_creep/v [s/m], falls
    with the speed."""
    return drive_matrices(th, thk, s_c, kc, gamma, mu0, t0, k_creep / v, r)


def test_a_block_that_follows_the_speed_has_its_polynomials_per_case():
    sc = rs.default_scenario()
    block = rs.BlockModel(speed_dependent_drive, {
        "th": 450.0, "thk": 250.0, "s_c": 3e6, "kc": 500.0, "gamma": -2000.0,
        "mu0": "adhesion.adhesion_coefficient", "t0": "adhesion.static_wheel_load", "k_creep": 40.0,
        "v": "speed", "r": "vehicle.wheel_radius"}, units={"k_creep": "m/s · s/m"}, name="drive")
    speeds = np.array([5.0, 20.0, 80.0])
    res = rs.sweep(sc, speeds, {"drive.k_creep": [20.0, 40.0]}, drive=block)
    for i in range(6):
        v, k = float(res["speed"][i]), float(res["drive.k_creep"][i])
        system = rs.track_vehicle_system(sc, v, drive=block.statespace(sc, v=v, k_creep=k), outputs=["M"])
        # the fast route's promise against the core solver, as above
        assert res["sigma_M"][i] == pytest.approx(rs.covariance(system).std("M"), rel=1e-9)
    assert len(set(res["sigma_M"][:3])) == 3  # the drive changes with the speed
    with pytest.raises(rs.SignalError, match=r"`v` follows the speed: give v= \[m/s\]"):
        block.statespace(sc)
    typo = rs.BlockModel(speed_dependent_drive, {**block.parameters, "t0": "adhesion.static_wheel_lod"})
    with pytest.raises(rs.ParameterError, match=r"`t0` of block 'block' follows 'adhesion.static_wheel_lod'"):
        rs.evaluate(sc, {"speed": 10.0}, drive=typo)


def test_a_block_with_inconsistent_matrices_is_refused_naming_the_matrix():
    def short_damping(**p):
        data = three_inertia_drive(**p)
        data["damping"] = data["damping"][:2]
        return data

    with pytest.raises(rs.SignalError, match=r"`damping` must have shape \(3, 3\) \(coordinates 3, inputs 1, "
                                             r"outputs 2\), got \(2, 3\)"):
        rs.BlockModel(short_damping, DEFAULTS)


def test_a_users_drive_that_follows_the_creep_slope_varies_it_under_any_scenario_law():
    # the scenario's Kalker law does not enter a user's drive; its β parameter follows the field
    sc = rs.default_scenario()
    kalker = sc.replace(adhesion=sc.adhesion.__class__(**{**vars(sc.adhesion), "law": "kalker",
                                                          "creep_stiffness": 3.6e7}))
    assert "adhesion.creep_slope" not in rs.study_fields(kalker)  # the built-in drive ignores β there
    assert "adhesion.creep_slope" in rs.study_fields(kalker, drive=GEARED)
    # ... and says so: the law's linearisation does not reach the block
    with pytest.warns(rs.RailstochWarning, match=r"creep law 'kalker' does not enter a user's drive block"):
        res = rs.evaluate(kalker, {"speed": [20.0, 20.0], "adhesion.creep_slope": [1.0, 3.0]}, drive=GEARED)
    with pytest.warns(rs.RailstochWarning, match=r"creep law 'kalker' does not enter"):
        rs.sensitivity(kalker, [20.0], drive=GEARED)
    with warnings.catch_warnings():
        warnings.simplefilter("error", rs.RailstochWarning)
        rs.evaluate(sc, {"speed": [20.0]}, drive=GEARED)  # under the paper's law: nothing to say
    for beta, sigma in zip([1.0, 3.0], res["sigma_M"]):
        ref = rs.evaluate(sc, {"speed": [20.0], "adhesion.creep_slope": [beta]}, drive=GEARED)["sigma_M"][0]
        assert sigma == pytest.approx(ref, rel=1e-9)  # the same block and β: the fast route's accuracy


def test_a_block_whose_parameters_do_not_fit_its_function_or_the_scenario_is_refused():
    # before: a bare TypeError / AttributeError from deep inside, not railstoch's error classes
    with pytest.raises(rs.SignalError, match=r"block 'g': its parameters must be the arguments of its matrices "
                                             r"function \(.*'zz'"):
        rs.BlockModel(three_inertia_drive, {**DEFAULTS, "zz": 1.0}, name="g")
    with pytest.raises(rs.SignalError, match=r"its parameters must be the arguments .*'s1'"):
        rs.BlockModel(three_inertia_drive, {k: v for k, v in DEFAULTS.items() if k != "s1"}, name="g")
    for field in ("adhesion.creep_slop", "adhesion", "adhesion.law"):
        block = rs.BlockModel(three_inertia_drive, {**DEFAULTS, "beta": field}, name="g")
        with pytest.raises(rs.SignalError, match=rf"block 'g': `beta` follows '{field}', which is no numeric field"):
            block.statespace(rs.default_scenario())


def test_a_block_with_a_singular_mass_or_a_nan_entry_is_refused_naming_the_case():
    # a wheelset without inertia: the exact route cannot invert the mass matrix, so the fast
    # route must not return a number for it either
    sc = rs.default_scenario()
    with pytest.raises(rs.ParameterError, match=r"block 'geared' has a singular mass matrix .* drive\.thk = 0,"):
        rs.evaluate(sc, {"speed": [20.0, 20.0], "drive.thk": [250.0, 0.0]}, drive=GEARED)
    with pytest.raises(rs.ParameterError, match=r"block 'geared' has a singular mass matrix"):
        rs.evaluate(sc, {"speed": [20.0]}, drive=rs.BlockModel(three_inertia_drive, {**DEFAULTS, "thk": 0.0},
                                                               name="geared"))

    def nan_feedthrough(**p):
        data = three_inertia_drive(**p)
        data["feedthrough"] = data["feedthrough"] * np.nan
        return data

    with pytest.raises(rs.ParameterError, match=r"block 'nan' has a non-finite matrix entry at drive\.th_m = 300"):
        rs.evaluate(sc, {"speed": [20.0]}, drive=rs.BlockModel(nan_feedthrough, DEFAULTS, name="nan"))


def test_scenarios_of_one_structure_share_an_engine_but_keep_their_own_values():
    # The engine is cached by structure (spectrum, optional fields, outputs, blocks): a second
    # scenario object reuses it, with its own parameter values, and gives its own numbers.
    sc = rs.default_scenario()
    stiffer = sc.replace(track=rs.Track(sc.track.mass, 1.6e8, sc.track.damping))
    speeds = {"speed": np.array([10.0, 30.0])}
    first = rs.evaluate(sc, speeds)["sigma_M"]
    second = rs.evaluate(stiffer, speeds)["sigma_M"]
    again = rs.evaluate(sc.replace(speeds=(5.0,)), speeds)["sigma_M"]
    np.testing.assert_array_equal(again, first)  # same values, same operations
    for i, v in enumerate(speeds["speed"]):
        want = rs.covariance(rs.track_vehicle_system(stiffer, v, outputs=["M"])).std("M")
        assert second[i] == pytest.approx(want, rel=1e-9)  # the fast route's promise
    assert not np.allclose(second, first, rtol=1e-3)
