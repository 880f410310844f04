"""The error estimate of the fast study route and the fall-back to the exact route."""

import math

import numpy as np
import pytest

import railstoch as rs
from railstoch import _batched, _study_engine
from railstoch._study_fields import _as_cases

from test_study import ALL_OUTPUTS, mp_output_variances, random_case, with_hertz


def test_a_contact_far_stiffer_than_steel_falls_back_to_the_exact_route():
    # k_H = 1e16 N/m: the Cramer expansion of the vertical block sums terms ~k_H² that
    # cancel to ~k_H (s_v + s_p); the fast route once gave σ_M +11 % here, flagged ok.
    sc = with_hertz(rs.default_scenario())
    with pytest.warns(rs.PlausibilityWarning, match="contact_stiffness"):
        res = rs.evaluate(sc, {"speed": 20.0, "track.contact_stiffness": 1e16})
    assert res["route"][0] == "lyapunov" and res["status"][0] == "ok"
    assert math.isnan(res["error_estimate"][0])  # the exact route gives no estimate
    case = {"speed": 20.0, "track.contact_stiffness": 1e16}
    cov = rs.covariance(rs.track_vehicle_system(rs.case_scenario(sc, case), 20.0, outputs=["M"]))
    assert res["sigma_M"][0] == cov.std("M")  # literally the core solver's number
    # Physics: as k_H → ∞ the Hertz model tends to the rigid one; the contact deflection
    # under the rigid model's force is ~σ_T/k_H ≈ 1e-9 of the track deflection, so σ_M
    # must agree with the rigid-contact σ_M far better than 1e-4.
    rigid = rs.evaluate(rs.default_scenario(), {"speed": 20.0})["sigma_M"][0]
    assert res["sigma_M"][0] == pytest.approx(rigid, rel=1e-4)


def test_typical_cases_keep_the_fast_route_with_a_small_estimate():
    sc = with_hertz(rs.default_scenario())
    res = rs.evaluate(sc, {"speed": np.linspace(2.0, 80.0, 40)}, outputs=ALL_OUTPUTS)
    assert (res["route"] == "batched").all()
    # Below the measured worst of the benchmark's 1e5 typical Hertz cases (4e-11 for σ_M,
    # 3e-9 over all outputs) by nothing: the estimate must not push typical cases away.
    assert np.all(res["error_estimate"] <= _study_engine.FAST_RTOL)
    assert np.all(res["error_estimate"] > 0)  # an estimate, never a claim of exactness


def test_unstable_cases_carry_no_estimate():
    res = rs.evaluate(rs.default_scenario(), {"speed": 20.0, "drive.motor_torque_slope": [-2000.0, 5e4]})
    assert res["status"].tolist() == ["ok", "unstable"]
    assert res["error_estimate"][0] > 0 and math.isnan(res["error_estimate"][1])


@pytest.mark.filterwarnings("ignore::railstoch.RailstochWarning")  # the wide ranges are meant
@pytest.mark.parametrize("seed", [1, 2])
def test_fast_route_is_within_its_error_estimate_of_a_40_digit_solution(monkeypatch, seed):
    # Every case on the fast route (no fall-back), over ranges far wider than the domain
    # notes: speeds 0.1–100 m/s, contact stiffness 3e8–3e12 N/m. The estimate is a
    # first-order perturbation, not a bound: measured over 300 such cases the actual
    # error reached at most 0.37 of it, so requiring ≤ 1× leaves a margin of 2.7.
    tolerance = _study_engine.FAST_RTOL
    monkeypatch.setattr(_study_engine, "FAST_RTOL", math.inf)
    rng = np.random.default_rng(100 + seed)
    worst = 0.0
    for i in range(12):
        hertz = i % 4 != 0
        base = with_hertz(rs.default_scenario()) if hertz else rs.default_scenario()
        case = random_case(rng, hertz)
        case["speed"] = 10 ** rng.uniform(-1, 2)
        if hertz:
            case["track.contact_stiffness"] = 10 ** rng.uniform(8.5, 12.5)
        system = rs.track_vehicle_system(rs.case_scenario(base, case), case["speed"])
        labels = list(system.output_labels)
        res = rs.evaluate(base, {k: [v] for k, v in case.items()}, outputs=[y for y in ALL_OUTPUTS if y in labels])
        if res["status"][0] != "ok":
            continue
        reference = mp_output_variances(system)
        estimate = res["error_estimate"][0]
        for k, y in enumerate(labels):
            got = res[f"sigma_{y}"][0]
            if math.isinf(got):
                continue
            error = abs(got / math.sqrt(reference[k]) - 1)
            assert error <= estimate, (case, y, error, estimate)
            worst = max(worst, estimate)
    assert worst > tolerance  # the draw does reach cases the guard sends to the exact route


def test_a_case_neither_route_can_solve_accurately_is_flagged_not_fatal(monkeypatch):
    sc = rs.default_scenario()
    cases = {"speed": [10.0, 30.0]}
    fast = rs.evaluate(sc, cases)

    def refuse(*args, **kwargs):
        raise rs.AccuracyError("the variance of output 'M' is accurate to 1e-06 only", output="M", estimate=1e-6)

    monkeypatch.setattr(_study_engine, "FAST_RTOL", -1.0)  # every case goes to the exact route …
    monkeypatch.setattr(_study_engine, "_exact_case", refuse)  # … which cannot reach its accuracy
    res = rs.evaluate(sc, cases)
    assert res["status"].tolist() == ["inaccurate", "inaccurate"]
    assert res["route"].tolist() == ["batched", "batched"]
    np.testing.assert_array_equal(res["sigma_M"], fast["sigma_M"])  # the fast numbers, kept
    np.testing.assert_array_equal(res["error_estimate"], fast["error_estimate"])  # with their estimate
    with pytest.raises(rs.AccuracyError, match=r"at 10 \[m/s\] neither the batched engine"):
        rs.analyze(sc, [10.0, 30.0], method="batched")


# -- the first-pass bound ----------------------------------------------------------------------


def test_ratio_bound_is_above_the_sampled_supremum_and_close_to_it():
    rng = np.random.default_rng(5)
    omega = np.geomspace(1e-6, 1e8, 2_000_001)  # 140 000 points per decade
    for _ in range(8):
        zeta, w = 10 ** rng.uniform(-2, 0), 10 ** rng.uniform(0, 3)
        pair = w * (-zeta + 1j * math.sqrt(1 - zeta ** 2))
        roots = np.concatenate([-10 ** rng.uniform(-1, 3, 3), [pair, pair.conjugate()]])
        p = np.poly(roots).real[::-1]
        upper = np.abs(p) * (1 + rng.uniform(0, 10, p.size))
        bound = _batched.ratio_bound(upper[:, None], p[:, None])[0]
        sampled = np.max(np.polyval(upper[::-1], omega) / np.abs(np.polyval(p[::-1], 1j * omega)))
        # The sampled maximum is below the supremum; the enclosure must not be: an upper bound.
        assert bound >= sampled
        # Not uselessly loose for damping ratios of 1e-2 and more: measured at most 1.12 times the
        # sampled maximum (the grid's Taylor remainder, the 1/(1 − 1/16) of the tail bounds).
        assert bound <= 1.5 * sampled
    # No finite bound where there is none: U of higher degree than p, a zero of p on the axis.
    assert _batched.ratio_bound(np.array([[1.0], [0.0], [1.0]]), np.array([[1.0], [1.0]]))[0] == math.inf
    assert _batched.ratio_bound(np.array([[1.0], [1.0], [1.0]]), np.array([[1.0], [0.0], [1.0]]))[0] == math.inf


def _grid_bound(base, case, outputs, speeds):
    """σ of the first evaluation and its bound for a case over ``speeds`` (one combination)."""
    engine = _study_engine._Engine(base, tuple(dict.fromkeys(("M",) + tuple(outputs))), ())
    cases = {key: np.full(len(speeds), value) for key, value in case.items() if key != "speed"}
    cases["speed"] = np.asarray(speeds, float)
    arrays = _as_cases(base, cases)
    prepared = engine.prepare(arrays)
    assert "ratios" in prepared[0]  # one combination over many speeds: the bound is computed
    sigmas, stable, _, bound, _ = engine.run(arrays, prepared)
    return sigmas, stable, bound


@pytest.mark.filterwarnings("ignore::railstoch.RailstochWarning")  # the wide ranges are meant
def test_first_pass_bound_is_never_below_the_error_of_a_40_digit_solution(monkeypatch):
    # Wide random cases (speeds 0.1–100 m/s, contact stiffness 3e8–3e12 N/m, a fifth of them with a
    # destabilising motor slope, close to or beyond the stability boundary), σ_M alone and all
    # outputs. The bound is an upper bound: the actual error must never exceed it (measured over
    # 262 σ_M cases: at most 0.005 of it; 87 of them certified, with actual errors ≤ 4.5e-13).
    threshold = _study_engine.FAST_RTOL / _study_engine.CERTIFY_SAFETY  # where the bound certifies
    monkeypatch.setattr(_study_engine, "FAST_RTOL", math.inf)  # the raw bound of every case
    monkeypatch.setattr(_study_engine, "CERTIFY_HERTZ", True)  # the bound for the Hertz cases too
    rng = np.random.default_rng(21)
    speeds = np.geomspace(0.1, 100.0, _study_engine.CERTIFY_CASES)
    certified = checked = 0
    for i in range(10):
        hertz = i % 3 != 0
        base = with_hertz(rs.default_scenario()) if hertz else rs.default_scenario()
        case = random_case(rng, hertz)
        if hertz:
            case["track.contact_stiffness"] = 10 ** rng.uniform(8.5, 12.5)
        if i % 5 == 4:
            case["drive.motor_torque_slope"] = rng.uniform(0.0, 3e4)
        probe = rs.track_vehicle_system(rs.case_scenario(base, {**case, "speed": 10.0}), 10.0)
        outputs = ("M",) if i % 2 == 0 else tuple(y for y in ALL_OUTPUTS if y in probe.output_labels)
        sigmas, stable, bound = _grid_bound(base, case, outputs, speeds)
        k = int(rng.integers(len(speeds)))
        if not stable[k]:
            continue
        system = rs.track_vehicle_system(rs.case_scenario(base, {**case, "speed": speeds[k]}), speeds[k])
        reference = mp_output_variances(system)
        for j, y in enumerate(system.output_labels):
            got = sigmas[(y, False)][k] if (y, False) in sigmas else math.inf
            if y not in outputs or math.isinf(got):
                continue
            error = abs(got / math.sqrt(reference[j]) - 1)
            assert error <= bound[k], (case, speeds[k], y, error, bound[k])
            checked += 1
        certified += bool(bound[k] <= threshold)
    assert checked >= 10 and certified >= 2  # the draw reaches both certified and uncertified cases


def test_a_speed_sweep_is_certified_by_its_first_pass_with_the_same_sigma(monkeypatch):
    sc = rs.default_scenario()
    speeds, vary = np.linspace(2.0, 80.0, _study_engine.CERTIFY_CASES), {"track.stiffness": [6e7, 1.5e8]}
    calls = []
    evaluate = _study_engine._Engine._pass

    def counted(self, dens, *args, **kwargs):
        calls.append(dens["drive"].shape[1])
        return evaluate(self, dens, *args, **kwargs)

    monkeypatch.setattr(_study_engine._Engine, "_pass", counted)
    res = rs.sweep(sc, speeds, vary)
    assert calls == [len(res)]  # one evaluation of the cases, no second one
    # A bound, not a zero: rigid contact, σ_M at 2–80 m/s (measured 1e-12–3e-10).
    assert np.all((res["error_estimate"] > 0) & (res["error_estimate"] <= _study_engine.FAST_RTOL / 2))
    monkeypatch.setattr(_study_engine, "CERTIFY_CASES", 10**9)  # the same cases, both evaluations
    calls.clear()
    both = rs.sweep(sc, speeds, vary)
    assert calls == [2 * len(res)]
    np.testing.assert_array_equal(res["sigma_M"], both["sigma_M"])  # the first evaluation is the same
    assert (res["route"] == both["route"]).all()


def _scaled_lagged_drive(c):
    """The geared drive with a motor-torque lag of the BlockModel docstring, every equation of
    motion multiplied by ``c``: the same physics, the same σ for every c."""
    from railstoch.mechanics import stack_matrix

    def lagged_drive(th, thk, s_c, kc, gamma, tau, mu0, t0, beta, r):
        o = 0.0 * th
        return dict(coordinates=("twist", "phi_k", "q_m"), velocities=("dtwist", "omega_k", "m_motor"),
                    inputs=("T",), outputs=("M",), units=("N m",),
                    mass=c * stack_matrix([[th, th, o], [o, thk, o], [o, o, tau]]),
                    damping=c * stack_matrix([[kc, o, o - 1], [-kc, t0 * beta * r**2, o], [-gamma, -gamma, o + 1]]),
                    stiffness=c * stack_matrix([[s_c, o, o], [-s_c, o, o], [o, o, o]]),
                    input_matrix=c * stack_matrix([[o], [-mu0 * r], [o]]),
                    cq=stack_matrix([[s_c, o, o]]), cv=stack_matrix([[o, o, o]]), ca=stack_matrix([[o, o, o]]),
                    feedthrough=stack_matrix([[o]]))

    return rs.BlockModel(lagged_drive, {"th": 450.0, "thk": 250.0, "s_c": 3e6, "kc": 500.0, "gamma": -2000.0,
                                        "tau": 0.01, "mu0": "adhesion.adhesion_coefficient",
                                        "t0": "adhesion.static_wheel_load", "beta": "adhesion.creep_slope",
                                        "r": "vehicle.wheel_radius"}, name="drive")


def test_a_block_whose_polynomials_would_underflow_goes_to_the_exact_route():
    # With every entry ~1e-107 the cofactor products (~c³) are subnormal: the polynomials lose
    # their relative precision, and neither the first-pass bound nor the perturbed evaluation
    # (both built on relative roundings) sees it: σ_M came out 0.2 % to 23 % off, certified.
    # 256 speeds of one combination: the first-pass bound is in use (CERTIFY_CASES).
    sc = rs.default_scenario()
    speeds = np.geomspace(0.5, 100.0, _study_engine.CERTIFY_CASES)
    plain = rs.evaluate(sc, {"speed": speeds}, drive=_scaled_lagged_drive(1.0))
    assert set(plain["route"]) == {"batched"}  # the guard does not touch an ordinary block
    mild = rs.evaluate(sc, {"speed": speeds}, drive=_scaled_lagged_drive(1e-10))
    assert set(mild["route"]) == {"batched"}  # nor one in unusual but harmless units
    tiny = rs.evaluate(sc, {"speed": speeds}, drive=_scaled_lagged_drive(1e-107))
    assert set(tiny["route"]) == {"lyapunov"}
    # Both routes agree to the fast route's own FAST_RTOL (1e-8): the same physics.
    np.testing.assert_allclose(tiny["sigma_M"], plain["sigma_M"], rtol=_study_engine.FAST_RTOL)
    assert not _batched.in_float_range(_batched.BlockArrays(
        **{key: np.full((1, 2, 2), 1e-120) for key in ("mass", "damping", "stiffness")},
        input_matrix=np.ones((1, 2, 1)), cq=np.ones((1, 1, 2)), cv=np.ones((1, 1, 2)), ca=np.ones((1, 1, 2)),
        feedthrough=np.zeros((1, 1, 1)), outputs=("y",), inputs=("x",), cyclic=()))[0]
