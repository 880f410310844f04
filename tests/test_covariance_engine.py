"""The covariance engine on any linear model: random systems, delays, adversarial cases.

Every number is checked against a route that shares no code with the engine: the
Kronecker form solved by mpmath at 40 digits (n ≤ 12), or by a float64 LU refined in
extended precision (n up to 30), or quadrature of the spectrum with exact e^{-iωτ}, or a
shift register that realises a discrete delay exactly. Beyond agreement, the engine's own
error estimate must bound the true error in every case.
"""

import dataclasses
import math

import control as ct
import mpmath
import numpy as np
import pytest
import scipy.linalg

import railstoch as rs
from references import kronecker_lyapunov, mp_forms, mp_lyapunov

#: The accuracy every finite variance and covariance must reach, relative to σ_a σ_b.
RTOL = 1e-9


def random_system(rng, n, m, p, *, discrete):
    """A stable random system: decay rates spread over three decades, a non-normal A.

    A = V J V⁻¹ with J block diagonal: 1×1 blocks and 2×2 rotation blocks
    r [[cos θ, sin θ], [−sin θ, cos θ]] (discrete, 0.05 ≤ r ≤ 0.95) or
    [[−σ, ω], [−ω, −σ]] (continuous, 0.1 ≤ σ ≤ 100 [1/s]); V random with cond ~10.
    """
    blocks, k = [], 0
    while k < n:
        pair = k + 1 < n and rng.random() < 0.5
        if discrete:
            r, theta = rng.uniform(0.05, 0.95), rng.uniform(0.1, 3.0)
            blocks.append(r * np.array([[np.cos(theta), np.sin(theta)], [-np.sin(theta), np.cos(theta)]])
                          if pair else np.array([[rng.uniform(-0.95, 0.95)]]))
        else:
            sigma, omega = 10 ** rng.uniform(-1, 2), rng.uniform(0.5, 20.0)
            blocks.append(np.array([[-sigma, omega], [-omega, -sigma]]) if pair else np.array([[-sigma]]))
        k += 2 if pair else 1
    v = rng.standard_normal((n, n)) + 3 * np.eye(n)
    a = v @ scipy.linalg.block_diag(*blocks) @ np.linalg.inv(v)
    b = rng.standard_normal((n, m))
    c = rng.standard_normal((p, n))
    d = np.zeros((p, m))
    return a, b, c, d, [f"w{i}" for i in range(m)], [f"y{i}" for i in range(p)]


def random_intensity(rng, m):
    """A symmetric positive semi-definite W with the last input of zero intensity (m ≥ 2)."""
    g = rng.standard_normal((m, m))
    w = g @ g.T
    if m >= 2:
        w[-1, :] = w[:, -1] = 0.0
    return w


CASES = [(n, m, discrete, seed) for seed, (n, m) in enumerate([(2, 1), (3, 2), (5, 3), (8, 2), (12, 3)])
         for discrete in (False, True)]


@pytest.mark.parametrize("n, m, discrete, seed", CASES)
def test_random_systems_against_40_digit_kronecker(n, m, discrete, seed):
    rng = np.random.default_rng(100 + seed)
    a, b, c, d, inputs, outputs = random_system(rng, n, m, 3, discrete=discrete)
    w = random_intensity(rng, m)
    if m >= 2:
        # D ≠ 0: on the zero-intensity input for y0 (finite in continuous time, MATLAB covar's
        # answer is inf there), on a live input for y1 in discrete time (adds D W Dᵀ).
        d[0, -1] = 2.5
        if discrete:
            d[1, 0] = -1.5
    sys = ct.ss(a, b, c, d, inputs=inputs, outputs=outputs, dt=1.0 if discrete else 0)
    cov = rs.covariance(sys, noise_intensity=w)

    p = mp_lyapunov(a, mpmath.matrix(b.tolist()) * mpmath.matrix(w.tolist()) * mpmath.matrix(b.tolist()).T,
                    discrete=discrete)
    ref = mp_forms(p, c, c)
    if discrete:
        dm, wm = mpmath.matrix(d.tolist()), mpmath.matrix(w.tolist())
        ref = ref + np.array((dm * wm * dm.T).tolist(), dtype=float)
    scale = np.sqrt(np.outer(np.diag(ref), np.diag(ref)))
    true_error = np.abs(cov.matrix - ref)
    assert np.all(true_error <= RTOL * scale)
    # The estimate bounds the true error; the reference is itself rounded to float64 once.
    assert np.all(true_error <= cov.error + np.finfo(float).eps * np.abs(ref))
    assert np.all(np.diag(cov.matrix) >= 0)


@pytest.mark.parametrize("n, discrete", [(16, False), (22, True), (30, False), (30, True)])
def test_large_random_systems_against_refined_kronecker(n, discrete):
    rng = np.random.default_rng(n + 7 * discrete)
    a, b, c, d, inputs, outputs = random_system(rng, n, 3, 4, discrete=discrete)
    w = random_intensity(rng, 3)
    d[2, -1] = 1.0  # a direct path on the zero-intensity input: finite
    sys = ct.ss(a, b, c, d, inputs=inputs, outputs=outputs, dt=1.0 if discrete else 0)
    cov = rs.covariance(sys, noise_intensity=w)
    b_long, w_long = b.astype(np.longdouble), w.astype(np.longdouble)
    p, accuracy = kronecker_lyapunov(a, (b_long @ w_long @ b_long.T).astype(float), discrete=discrete)
    c_long = c.astype(np.longdouble)
    ref = (c_long @ p @ c_long.T).astype(float)
    # The reference's own error: its last correction, carried through |C| |·| |C|ᵀ.
    ref_error = accuracy * (np.abs(c) @ np.ones((n, n)) @ np.abs(c).T)
    scale = np.sqrt(np.outer(np.diag(ref), np.diag(ref)))
    true_error = np.abs(cov.matrix - ref)
    assert np.all(true_error <= RTOL * scale)
    assert np.all(true_error <= cov.error + ref_error + np.finfo(float).eps * np.abs(ref))


def test_direct_path_on_a_live_input_is_infinite_and_on_a_silent_one_finite():
    # MATLAB covar semantics, per output: infinite exactly where (D W Dᵀ)_ii > 0.
    sys = ct.ss([[-1.0]], [[1.0, 0.0]], [[1.0], [1.0]], [[0.0, 1.0], [1.0, 0.0]],
                inputs=["w", "n"], outputs=["quiet", "white"])
    cov = rs.covariance(sys, noise_intensity={"w": 2.0, "n": 0.0})
    assert cov.variance("quiet") == pytest.approx(1.0, rel=1e-15)  # W/(2a) = 2/2, rounding only
    assert cov.variance("white") == math.inf
    assert math.isnan(cov.covariance("quiet", "white"))


# -- exact delays ------------------------------------------------------------------------------
def delayed_pair(seed=4, n=6):
    rng = np.random.default_rng(seed)
    a, b, c, d, _, _ = random_system(rng, n, 2, 2, discrete=False)
    return ct.ss(a, b, c, d, inputs=["w1", "w2"], outputs=["y1", "y2"])


@pytest.mark.parametrize("tau", [0.01, 0.1, 0.35, 1.0, 3.0])
def test_delayed_inputs_against_quadrature_with_exact_phase(tau):
    sys = delayed_pair()
    delays = {"w1": 0.0, "w2": tau}
    cov = rs.covariance(sys, delays=delays, noise_intensity=0.7)
    for a, b in (("y1", "y1"), ("y2", "y2"), ("y1", "y2")):
        quad = rs.output_covariance_by_quadrature(sys, a, b, delays=delays, noise_intensity=0.7, rtol=1e-12)
        scale = math.sqrt(cov.variance(a) * cov.variance(b))
        # Quadrature asked for 1e-12 of σ_a σ_b; 1e-9 is the engine's promise.
        assert abs(cov.covariance(a, b) - quad) <= RTOL * scale


def test_delay_order_matters_and_zero_delay_is_one_source():
    # The leading input's solution is propagated: swapping the delays changes the covariance,
    # and two inputs with equal delays are one source (W·11ᵀ), not two independent ones.
    sys = delayed_pair()
    ahead = rs.covariance(sys, delays={"w1": 0.0, "w2": 0.4})
    behind = rs.covariance(sys, delays={"w1": 0.4, "w2": 0.0})
    assert abs(ahead.covariance("y1", "y2") - behind.covariance("y1", "y2")) > 1e-3 * ahead.std("y1") * ahead.std("y2")
    same = rs.covariance(sys, delays={"w1": 0.0, "w2": 0.0})
    merged = ct.ss(sys.A, sys.B @ np.ones((2, 1)), sys.C, np.zeros((2, 1)), inputs=["w"], outputs=["y1", "y2"])
    np.testing.assert_allclose(same.matrix, rs.covariance(merged).matrix, rtol=1e-12)  # same equation


def test_discrete_delay_equals_a_shift_register():
    # In discrete time a delay of k samples is exact as k states of a shift register; the
    # engine's A^k X cross term must equal the Lyapunov solution of the augmented system.
    rng = np.random.default_rng(11)
    a, b, c, d, _, _ = random_system(rng, 5, 2, 2, discrete=True)
    d[:, 1] = [0.5, -1.0]  # the delayed input also reaches the outputs directly
    k = 3
    sys = ct.ss(a, b, c, d, inputs=["w1", "w2"], outputs=["y1", "y2"], dt=0.1)
    cov = rs.covariance(sys, delays={"w1": 0.0, "w2": k * 0.1})
    # Augmented: register r_{t+1} = [w_t, r_1, …, r_{k-1}], input 2 sees r_k = w_{t-k}.
    n = 5
    big = np.zeros((n + k, n + k))
    big[:n, :n] = a
    big[:n, n + k - 1] = b[:, 1]
    big[n + 1:, n:n + k - 1] = np.eye(k - 1)
    bb = np.zeros((n + k, 1))
    bb[:n, 0] = b[:, 0]
    bb[n, 0] = 1.0
    cc = np.hstack([c, np.zeros((2, k))])
    cc[:, n + k - 1] = d[:, 1]
    dd = d[:, :1]
    aug = ct.ss(big, bb, cc, dd, inputs=["w"], outputs=["y1", "y2"], dt=0.1)
    p = mp_lyapunov(big, mpmath.matrix(bb.tolist()) * mpmath.matrix(bb.tolist()).T, discrete=True)
    ref = mp_forms(p, cc, cc) + dd @ dd.T
    np.testing.assert_allclose(cov.matrix, ref, rtol=RTOL)
    np.testing.assert_allclose(rs.covariance(aug).matrix, ref, rtol=RTOL)


def test_delays_must_be_whole_samples_in_discrete_time():
    sys = ct.ss(0.5 * np.eye(2), np.eye(2), np.eye(2), np.zeros((2, 2)), inputs=["w1", "w2"], dt=0.1)
    with pytest.raises(rs.SignalError, match=r"whole number of sampling periods dt = 0.1 \[s\]"):
        rs.covariance(sys, delays={"w1": 0.0, "w2": 0.25})


def test_pade_of_the_wheelbase_delay_converges_to_the_exact_delay_then_breaks_down(default):
    # Two wheelsets on one track, the second a wheelbase a = 2.6 m later at 20 m/s (τ = 0.13 s):
    # the exact engine against Padé realisations of e^{-sτ} of growing order.
    speed, tau = 20.0, 2.6 / 20.0
    track = default.irregularity.shaping_filter(speed, name="track")
    exact = rs.covariance(track, "u", delays=None).variance("u")
    two = ct.ss(track.A, track.B, track.C[[0]], track.D[[0]], inputs=["w"], outputs=["u"])
    pair = ct.append(two, two)
    pair = ct.ss(pair.A, pair.B, pair.C, pair.D, inputs=["w1", "w2"], outputs=["u1", "u2"])
    cov = rs.covariance(pair, delays={"w1": 0.0, "w2": tau})
    assert cov.variance("u2") == pytest.approx(exact, rel=1e-12)  # a delay leaves the variance alone
    quad = rs.output_covariance_by_quadrature(pair, "u1", "u2", delays={"w1": 0.0, "w2": tau}, rtol=1e-12)
    assert cov.covariance("u1", "u2") == pytest.approx(quad, rel=RTOL)
    errors = {}
    for order in (1, 2, 4, 6):
        num, den = ct.pade(tau, order)
        pade = ct.ss(ct.tf(num, den), inputs=["w"], outputs=["w2"])
        chain = ct.interconnect([pade, ct.ss(two, inputs=["w2"], outputs=["u2"], name="second"),
                                 ct.ss(two, inputs=["w"], outputs=["u1"], name="first")],
                                inplist=["w"], outlist=["u1", "u2"], inputs=["w"], outputs=["u1", "u2"])
        try:
            approx = rs.covariance(chain).correlation("u1", "u2")
        except rs.AccuracyError:
            approx = math.nan
        errors[order] = abs(approx - cov.correlation("u1", "u2"))
    assert errors[4] < errors[1]  # the Padé route converges with order at first


# -- the cases users met -------------------------------------------------------------------------
def test_second_wheelset_behind_a_high_order_pade_gives_its_own_variance_or_an_error(default):
    # A 12th-order Padé approximant is all-pass, so the trailing wheelset's σ_M equals the
    # leading one's exactly; the plain Lyapunov solve gave a negative variance here.
    speed, tau = 20.0, 2.6 / 20.0
    first = rs.track_vehicle_system(default, speed, outputs=["M"])
    num, den = ct.pade(tau, 12)
    pade = ct.ss(ct.tf(num, den), inputs=["w"], outputs=["w_late"], name="pade")
    second = ct.ss(first.A, first.B, first.C, first.D, inputs=["w_late"], outputs=["M2"], name="second")
    lead = ct.ss(first.A, first.B, first.C, first.D, inputs=["w"], outputs=["M1"], name="first")
    chain = ct.interconnect([pade, second, lead], inplist=["w"], outlist=["M1", "M2"], inputs=["w"],
                            outputs=["M1", "M2"])
    try:
        cov = rs.covariance(chain)
    except rs.AccuracyError as exc:
        assert exc.output in ("M1", "M2") and exc.estimate > 1e-8
        return
    assert cov.variance("M2") > 0
    assert abs(cov.variance("M2") - cov.variance("M1")) <= cov.error[1, 1] + cov.error[0, 0]


def test_custom_vertical_model_at_walking_speed_is_accurate_without_the_profile_basis(default):
    # The built-in vertical model passed as a plain StateSpace gets no profile-relative basis:
    # Hertz contact at 1 m/s makes T̃ a small difference of nearly equal large states.
    from conftest import with_hertz

    sc = with_hertz(default)
    vertical = rs.vertical_model(sc.vehicle, sc.track)
    custom = ct.ss(vertical.A, vertical.B, vertical.C, vertical.D, inputs=vertical.input_labels,
                   outputs=vertical.output_labels, states=vertical.state_labels, name="my_vertical")
    sys = rs.track_vehicle_system(sc, 1.0, vertical=custom, outputs=["T", "M"])
    assert not any(label.endswith("-u") for label in sys.state_labels)
    cov = rs.covariance(sys)
    b = mpmath.matrix(np.asarray(sys.B).tolist())
    p = mp_lyapunov(np.asarray(sys.A), b * b.T)
    ref = mp_forms(p, sys.C, sys.C)
    for i, name in enumerate(sys.output_labels):
        true_error = abs(cov.variance(name) - ref[i, i])
        assert true_error <= RTOL * ref[i, i]
        assert true_error <= cov.error[i, i] + np.finfo(float).eps * ref[i, i]


def test_neutral_rotation_angle_outside_the_outputs_is_removed_not_refused(default):
    # The drive written with the wheelset's rotation angle φ_k kept as a state, as a user's
    # model would be: x = [θ, φ_k, θ̇, φ̇_k], A = [[0, I], [−M⁻¹S, −M⁻¹K]]. φ_k enters no force
    # and no output, and has an eigenvalue at 0; the built-in model, which drops it, is the reference.
    mech = rs.drive_mechanics(default.drive, default.adhesion, default.vehicle.wheel_radius)
    minv = np.linalg.inv(mech.mass)
    n = len(mech.coordinates)
    a = np.block([[np.zeros((n, n)), np.eye(n)], [-minv @ mech.stiffness, -minv @ mech.damping]])
    b = np.vstack([np.zeros((n, 1)), minv @ mech.input_matrix])
    cq, cv, _, d = mech.output_matrices()
    m = [o.name for o in mech.outputs].index("M")
    angles = ct.ss(a, b, np.hstack([cq, cv])[[m]], d[[m]], inputs=["T"], outputs=["M"], name="angle_drive")
    assert np.min(np.abs(np.linalg.eigvals(a))) < 1e-12
    cov = rs.covariance(rs.track_vehicle_system(default, 20.0, drive=angles, outputs=["M"]))
    assert cov.removed_modes.size == 1 and abs(cov.removed_modes[0]) < 1e-8
    reference = rs.covariance(rs.track_vehicle_system(default, 20.0, outputs=["M"]))
    assert cov.std("M") == pytest.approx(reference.std("M"), rel=1e-10)  # same equations, one state more
    # A time record cannot start from a stationary state of the angle: refused, with the reason.
    with pytest.raises(rs.StabilityError, match="marginal modes .* a time record needs an asymptotically stable"):
        rs.discretize(rs.track_vehicle_system(default, 20.0, drive=angles, outputs=["M"]), 1e-3)


def test_inputs_must_be_declared_noise_sources():
    sys = ct.ss([[-1.0]], [[1.0, 1.0]], [[1.0]], [[0.0, 0.0]], inputs=["w", "F_ext"], outputs=["y"], name="m")
    with pytest.raises(rs.SignalError, match="input 'F_ext' of m is not declared a noise source"):
        rs.covariance(sys)
    assert rs.covariance(sys, noise_intensity={"w": 1.0, "F_ext": 3.0}).variance("y") == pytest.approx(2.0)


def test_a_second_block_named_w_is_not_merged_with_the_track_noise(default):
    # A user's drive with its own white-noise input, careless enough to call it w.
    drive = rs.drive_model(default.drive, default.adhesion, default.vehicle.wheel_radius)
    noisy = ct.ss(drive.A, np.hstack([drive.B, drive.B]), drive.C, np.hstack([drive.D, 0 * drive.D]),
                  inputs=["T", "w"], outputs=drive.output_labels, name="noisy_drive")
    with pytest.raises(rs.SignalError, match="noise input 'w' is consumed by both 'track' and 'noisy_drive'"):
        rs.track_vehicle_system(default, 20.0, drive=noisy)
    # Named apart and declared, it is a second, independent source.
    renamed = ct.ss(noisy.A, noisy.B, noisy.C, noisy.D, inputs=["T", "w_motor"], outputs=noisy.output_labels,
                    name="noisy_drive")
    with pytest.raises(rs.SignalError, match="input 'w_motor' of block 'noisy_drive' is produced by no block"):
        rs.track_vehicle_system(default, 20.0, drive=renamed)
    sys = rs.track_vehicle_system(default, 20.0, drive=renamed, noise_inputs=["w_motor"], outputs=["M"])
    assert sys.input_labels == ["w", "w_motor"]
    with pytest.raises(rs.SignalError, match="input 'w_motor' .* is not declared a noise source"):
        rs.covariance(sys)
    track_only = rs.covariance(rs.track_vehicle_system(default, 20.0, outputs=["M"])).variance("M")
    both = rs.covariance(sys, noise_intensity={"w": 1.0, "w_motor": 4.0}).variance("M")
    # Independent sources add their variances; the ripple alone through the drive's T input path:
    ripple = rs.covariance(ct.ss(drive.A, drive.B, drive.C, drive.D, inputs=["n"], outputs=drive.output_labels),
                           "M", noise_intensity=4.0).variance("M")
    assert both == pytest.approx(track_only + ripple, rel=1e-12)  # two Lyapunov terms, rounding only


@pytest.mark.parametrize("bad, message", [
    (-1.0, r"`noise_intensity` must be >= 0 \[input unit² s\], got -1"),
    (math.nan, "`noise_intensity` must be finite"),
    ([[1.0, 2.0], [0.0, 1.0]], "must be symmetric"),
    ([[1.0, 2.0], [2.0, 1.0]], "positive semi-definite, its least eigenvalue is -1"),
    ([[1.0, 0.0, 0.0]], r"a 2×2 matrix, got shape \(1, 3\)"),
    ({"w9": 1.0}, "names input 'w9'"),
])
def test_invalid_intensity_is_a_one_line_error(bad, message):
    sys = ct.ss(-np.eye(2), np.eye(2), np.eye(2), np.zeros((2, 2)), inputs=["w1", "w2"])
    with pytest.raises(rs.SignalError, match=message):
        rs.covariance(sys, noise_intensity=bad)


def test_matrix_intensity_reaches_the_frequency_route():
    sys = ct.ss(-np.diag([1.0, 3.0]), np.eye(2), [[1.0, 1.0]], [[0.0, 0.0]], inputs=["w1", "w2"],
                outputs=["y"])
    w = np.array([[2.0, 0.5], [0.5, 1.0]])
    lyap = rs.covariance(sys, noise_intensity=w).variance("y")
    quad = rs.output_variance_by_quadrature(sys, "y", noise_intensity=w, rtol=1e-12)
    assert lyap == pytest.approx(quad, rel=RTOL)
    # Closed form: 2/2 + 1/6 + 2·0.5/(1+3) = 1.41666…
    assert lyap == pytest.approx(1.0 + 1.0 / 6 + 0.25, rel=1e-14)


def test_one_name_is_one_output_and_transfer_functions_are_accepted():
    g = ct.tf([1.0], [1.0, 3.0], inputs="w", outputs="M_total")
    cov = rs.covariance(g, "M_total")
    assert cov.outputs == ("M_total",) and cov.variance("M_total") == pytest.approx(1 / 6, rel=1e-14)
    with pytest.raises(rs.SignalError, match="must be a control.StateSpace or control.TransferFunction, got ndarray"):
        rs.covariance(np.ones(3))


def test_derivative_variance_of_any_finite_output():
    # ẏ of a second-order system: σ_ẏ² = C A P Aᵀ Cᵀ against ∫ ω² S_y dω.
    sys = ct.ss([[0.0, 1.0], [-4.0, -0.4]], [[0.0], [1.0]], [[1.0, 0.0], [0.0, 1.0]], [[0.0], [0.0]],
                inputs=["w"], outputs=["x", "v"])
    cov = rs.covariance(sys)
    assert cov.derivative_std("x") == pytest.approx(cov.std("v"), rel=1e-13)  # d/dt x = v, exactly
    assert cov.derivative_std("v") == math.inf  # v̇ contains w
    assert cov.covariance("x", "v") == pytest.approx(0.0, abs=1e-15)  # E[x ẋ] = 0 when stationary


# -- adversarial models: accurate to their estimate, or an AccuracyError -----------------------
def adversarial_systems():
    rng = np.random.default_rng(5)
    v = rng.standard_normal((6, 6)) + 2 * np.eye(6)
    spread = v @ np.diag(-np.logspace(-5, 5, 6)) @ np.linalg.inv(v)  # eigenvalue spread 1e10
    near = v @ np.diag([-1e-7, -1.0, -3.0, -10.0, -30.0, -100.0]) @ np.linalg.inv(v)  # near-marginal
    b = rng.standard_normal((6, 1))
    c = rng.standard_normal((2, 6))
    return {"spread": (spread, b, c), "near_marginal": (near, b, c)}


@pytest.mark.parametrize("name", ["spread", "near_marginal"])
def test_adversarial_models_are_accurate_to_their_estimate_or_refused(name):
    a, b, c = adversarial_systems()[name]
    sys = ct.ss(a, b, c, np.zeros((2, 1)), inputs=["w"], outputs=["y1", "y2"])
    bm = mpmath.matrix(b.tolist())
    ref = mp_forms(mp_lyapunov(a, bm * bm.T), c, c)
    try:
        cov = rs.covariance(sys)
    except rs.AccuracyError as exc:
        assert exc.estimate > 1e-8
        return
    true_error = np.abs(np.diag(cov.matrix) - np.diag(ref))
    assert np.all(true_error <= np.diag(cov.error) + np.finfo(float).eps * np.abs(np.diag(ref)))
    assert np.all(true_error <= 1e-8 * np.abs(np.diag(ref)))


@pytest.mark.parametrize("speed", [0.1, 1.0])
def test_stiff_contact_at_walking_speed_is_accurate_to_its_estimate_or_refused(default, speed):
    from conftest import with_hertz

    sc = with_hertz(default, 1e11)
    vertical = rs.vertical_model(sc.vehicle, sc.track)
    plain = ct.ss(vertical.A, vertical.B, vertical.C, vertical.D, inputs=vertical.input_labels,
                  outputs=vertical.output_labels, name="plain")
    sys = rs.track_vehicle_system(sc, speed, vertical=plain, outputs=["T", "M"])
    b = mpmath.matrix(np.asarray(sys.B).tolist())
    ref = np.diag(mp_forms(mp_lyapunov(np.asarray(sys.A), b * b.T), sys.C, sys.C))
    try:
        cov = rs.covariance(sys)
    except rs.AccuracyError as exc:
        assert exc.output in ("T", "M")
        return
    true_error = np.abs(np.diag(cov.matrix) - ref)
    assert np.all(true_error <= np.diag(cov.error) + np.finfo(float).eps * ref)


# -- outputs the noise does not reach, and pieces of no weight ---------------------------------
def test_an_output_the_noise_does_not_reach_is_zero_to_working_precision():
    # Two decoupled second-order blocks mixed by a random rotation Q: the noise drives the first,
    # y0 sees only the second. With Q in float64 the decoupling holds only to rounding, so the
    # variance of the rounded system is ~1e-18 of the terms it is formed from (40-digit reference
    # with B Bᵀ formed exactly: 5e-33) and no relative accuracy can be asked of it; it used to be
    # an AccuracyError, "accurate to inf".
    rng = np.random.default_rng(1)
    blocks = np.array([[-1.0, 0.3, 0, 0], [-2.0, -0.5, 0, 0], [0, 0, -3.0, 1.0], [0, 0, -1.0, -2.0]])
    q, _ = np.linalg.qr(rng.standard_normal((4, 4)))
    a, b = q @ blocks @ q.T, q @ np.array([[1.0], [0.0], [0.0], [0.0]])
    c = np.array([[0.0, 0.0, 1.0, 0.0], [1.0, 0.0, 0.0, 0.0]]) @ q.T
    sys = ct.ss(a, b, c, np.zeros((2, 1)), inputs=["w"], outputs=["y0", "y1"])
    cov = rs.covariance(sys)
    assert cov.negligible == ("y0",)
    bm = mpmath.matrix(b.tolist())
    exact = np.diag(mp_forms(mp_lyapunov(a, bm * bm.T), c, c))
    magnitude = float((np.abs(c) @ np.abs(cov.state_covariance) @ np.abs(c).T)[0, 0])
    # The reported absolute error covers the true one and is the documented zero level n ε |C||P||C|ᵀ.
    assert cov.variance("y0") >= 0.0
    assert abs(cov.variance("y0") - exact[0]) <= cov.error[0, 0]
    assert cov.error[0, 0] == pytest.approx(4 * np.finfo(float).eps * magnitude, rel=1e-6)  # |P| rounding
    assert cov.relative_error("y0") >= 1.0
    # The reached output keeps its full relative accuracy.
    assert "y1" not in cov.negligible
    assert abs(cov.variance("y1") - exact[1]) <= RTOL * exact[1]


def test_frame_pitch_of_a_co_bogie_over_the_middle_wheelset_that_hardly_reaches_it(default):
    # The middle wheelset of a Co bogie has no lever arm: its primary suspension force reaches the
    # frame pitch φ only through rounding, so its own piece of Var φ is rounding noise that cannot
    # be refined against its own (tiny) scale; it is judged against the scale of the sum instead.
    # Before, Var φ was an AccuracyError ("accurate to inf") at any rtol.
    sc = default.replace(track=dataclasses.replace(default.track, contact_stiffness=1.4e9))
    bogie = rs.Bogie(wheelsets=3, wheelset_spacing=2.0, frame_mass=3000.0, frame_pitch_inertia=2000.0,
                     secondary_stiffness=1.2e6, secondary_damping=3e4)
    sys = rs.bogie_system(sc, bogie, 10.0, outputs=["phi", "M_2"])
    delays = rs.bogie_delays(bogie, 10.0)
    cov = rs.covariance(sys, delays=delays)
    assert cov.relative_error("phi") <= 1e-8
    quad = rs.output_variance_by_quadrature(sys, "phi", delays=delays, rtol=1e-11)
    # Both routes to 1e-8 (the engine's guarantee; the quadrature asked for 1e-11).
    assert cov.variance("phi") == pytest.approx(quad, rel=1e-8)


def test_a_derivative_variance_that_misses_its_accuracy_is_nan_and_raises_when_asked():
    # The derivative variances are checked like the outputs; one that misses rtol is NaN in the
    # array and `derivative_std` names it instead of returning a number of unknown accuracy.
    res = rs.CovarianceResult(("M",), np.array([[4.0]]), np.eye(1), np.array([np.nan]), 0.0,
                              np.array([[0.0]]), derivative_relative_error=np.array([3e-6]))
    assert res.std("M") == 2.0
    with pytest.raises(rs.AccuracyError, match=r"time derivative of output 'M' is accurate to 3\.0e-06") as info:
        res.derivative_std("M")
    assert info.value.output == "M" and info.value.estimate == 3e-6


def test_the_one_input_refinement_is_the_general_one_bit_for_bit():
    # LyapunovSolver.refine_noise takes fewer array steps for F = W b bᵀ; it must give exactly the
    # numbers of refine(W b bᵀ, G, G, symmetric=True), also where one correction does not suffice
    # (eigenvalue spreads up to 1e10 need a second one) and for forms that are small differences
    # of nearly equal rows. Exact equality: the same operations in the same order, nothing to tolerate.
    from railstoch._lyapunov import LyapunovSolver

    rng = np.random.default_rng(8)
    second_steps = 0
    for k in range(120):
        n = int(rng.integers(2, 12))
        q, _ = np.linalg.qr(rng.standard_normal((n, n)))
        a = (q * -np.logspace(0, rng.uniform(0, 10), n)) @ q.T + rng.standard_normal((n, n)) * 10 ** rng.uniform(-3, 1)
        if np.linalg.eigvals(a).real.max() >= 0:
            continue
        b, g = rng.standard_normal(n), rng.standard_normal((2, n))
        if k % 3 == 0:
            g[1] = g[0] * (1 + 1e-9)
        rows, weight = g.astype(np.longdouble), float(rng.uniform(0.5, 2.0))
        solver = LyapunovSolver(a)
        column = b.astype(np.longdouble)
        general = solver.refine(np.multiply.outer(column * weight, column), rows, rows, rtol=1e-8, symmetric=True)
        lean = solver.refine_noise(b, weight, rows, 1e-8)
        for field in ("solution", "forms", "errors", "converged", "magnitudes"):
            assert np.array_equal(getattr(lean, field), getattr(general, field), equal_nan=True), (k, field)
        assert (lean.residual, lean.steps) == (general.residual, general.steps)
        second_steps += general.steps > 1
    assert second_steps >= 3  # the route through refine itself is exercised too


def test_matrices_with_a_nan_or_an_infinity_are_a_one_line_error():
    ok = ([[-1.0, 0.0], [1.0, -2.0]], [[1.0], [0.0]], [[0.0, 1.0]], [[0.0]])
    for which, label in enumerate("ABC"):
        for bad in (math.nan, math.inf):
            m = [np.array(x, dtype=float) for x in ok]
            m[which][-1, -1] = bad
            with pytest.raises(rs.SignalError, match=rf"^the matrices of bad must be finite, {label} holds"):
                rs.covariance(ct.ss(*m, name="bad"))


@pytest.mark.parametrize("scale", [1.0, 1e6])
def test_a_stiff_model_keeps_its_slow_modes(scale):
    # A slow mode (-1 1/s) behind a fast lag (τ = 5e-11 s) lies inside the relative margin of
    # marginal stability (1/(2e10) < STABILITY_RTOL) but decays far faster than its rounding error
    # on the balanced matrix: it is stable, and it carries all the variance. Exact:
    # H = 1/((s + 1)(τ s + 1)), σ² = 1/(2(1 + τ)). Scaling the lag's state by 1e6 (an unbalanced
    # model, ‖A‖_F ≈ 2e16) once made the mode "marginal" and removed it: σ² = 2.5e-11.
    tau = 5e-11
    sys = ct.ss([[-1.0, 0.0], [scale / tau, -1.0 / tau]], [[1.0], [0.0]], [[0.0, 1.0 / scale]], 0.0,
                inputs=["w"], outputs=["y"])
    cov = rs.covariance(sys, ["y"])
    assert cov.removed_modes.size == 0
    # 1e-8: the engine's own accuracy target (DEFAULT_RTOL), which it certifies here
    assert cov.std("y") ** 2 == pytest.approx(1.0 / (2.0 * (1.0 + tau)), rel=1e-8)


def graded_lag(stiffness):
    """ẋ₁ = −x₁ + w, ẋ₂ = x₁ − s x₂, y = s x₂: a slow mode behind a lag of rate s [1/s]."""
    s = stiffness
    return ct.ss([[-1.0, 0.0], [1.0, -s]], [[1.0], [0.0]], [[0.0, s]], 0.0, inputs=["w"], outputs=["y"])


@pytest.mark.parametrize("stiffness", [1e6, 1e9, 1e12, 3e13, 1e14, 1e15, 1e16])
def test_a_slow_mode_behind_a_stiffness_ten_trillion_times_larger_keeps_its_variance(stiffness):
    # Y/W = s/((p + 1)(p + s)). Under unit white noise (two-sided PSD 1/(2π)) H = 1/((p + a)(p + b))
    # has σ² = 1/(2ab(a + b)) (sum of the residues of H(p)H(−p)), so σ_y² = s²/(2s(1 + s)) = s/(2(1 + s)).
    # From s ≈ 1e13 the slow eigenvalue −1 lies inside the normwise rounding bound n ε ‖A‖ κ of the
    # balanced matrix (‖A‖ = s): taken for marginal, it was removed and σ_y² came out as 1/(2s).
    # Its own residual in extended precision certifies it stable.
    cov = rs.covariance(graded_lag(stiffness))
    assert cov.removed_modes.size == 0
    rs.check_stability(graded_lag(stiffness))  # stable, not marginal
    exact = mpmath.mpf(stiffness) / (2 * (1 + mpmath.mpf(stiffness)))  # 40 digits: no rounding of its own
    error = abs(mpmath.mpf(cov.variance("y")) - exact)
    assert error <= cov.error[0, 0]  # the engine's estimate bounds its true error
    # DEFAULT_RTOL: the accuracy asked and certified; up to 1e15 the result is exact to rounding
    assert float(error / exact) <= (4 * np.finfo(float).eps if stiffness <= 1e15 else 1e-8)


@pytest.mark.parametrize("stiffness", [1e18, 1e30, 1e75])
def test_a_slow_mode_behind_a_lag_beyond_float64_is_refused_not_removed(stiffness):
    # At s ≥ 1e18 the refinement cannot bring σ_y² to 1e-8 (C A holds s², the forms lose every digit):
    # one AccuracyError naming the output, never a variance of the fast mode alone.
    with pytest.raises(rs.AccuracyError, match=r"^the variance of output 'y' is accurate to .* only") as info:
        rs.covariance(graded_lag(stiffness))
    assert info.value.output == "y"


@pytest.mark.parametrize("seed", range(6))
def test_a_rounded_zero_eigenvalue_stays_marginal_and_is_removed(seed):
    # An integrator x₂ of the lag x₁ that no output sees, in coordinates rotated by a random orthogonal
    # Q: its eigenvalue 0 is computed as ±1e-16 (negative for some seeds), at the rounding of ‖A‖;
    # its residual is as large, so it is not certified stable, and it is removed. Exact: σ₁² = 1/2,
    # and x₃ with ẋ₃ = x₁/2 − 3x₃ has σ₃² = (1/4)/(2·1·3·(1 + 3)) = 1/96.
    a = np.array([[-1.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.5, 0.0, -3.0]])
    q, _ = np.linalg.qr(np.random.default_rng(seed).standard_normal((3, 3)))
    sys = ct.ss(q @ a @ q.T, q @ [[1.0], [0.0], [0.0]], np.array([[1.0, 0, 0], [0, 0, 1.0]]) @ q.T, 0.0,
                inputs=["w"], outputs=["x1", "x3"])
    cov = rs.covariance(sys)
    assert cov.removed_modes.size == 1 and abs(cov.removed_modes[0]) < 1e-14  # rounding of ‖A‖ ≈ 3
    # 1e-12: the rotation rounds A, B, C to ε each; the split's Sylvester solve loses a few digits more
    assert cov.variance("x1") == pytest.approx(0.5, rel=1e-12)
    assert cov.variance("x3") == pytest.approx(1 / 96, rel=1e-12)


def _marginal_behind_a_stiff_lag(kind, s, seen):
    """A marginal mode behind a stiff part of rate s [1/s], the output seeing it or (its twin) not.

    ``integrator``: ẋ₁ = w, ẋ₂ = x₁ − s x₂, y = s x₂ (y ≈ x₁ below s); the twin's lag is driven by w
    instead of x₁. ``oscillator``: ẍ₁ = −x₁ + w (x₂ = ẋ₁) drives the lag ẋ₃ = x₂ − s x₃, y = s x₃; the
    twin's lag is driven by w. ``free-free``: ẋ₁ = −x₁ + x₂ + w, ẋ₂ = s(x₁ − x₂), whose rigid-body mode
    (eigenvalue 0, eigenvector (1, 1)) y = x₂ sees and the twin's relative coordinate y = x₁ − x₂ does not.
    Returns (A, B, C, the twin's exact σ_y², the marginal eigenvalue(s) as the refusal shows them).
    Twins, under unit white noise: a lag ẋ = −s x + w seen as y = s x has σ² = s²/(2s) = s/2;
    (x₁ − x₂)' = −(1 + s)(x₁ − x₂) + w has σ² = 1/(2(1 + s)).
    """
    k = 1.0 if seen else 0.0
    if kind == "integrator":
        a, b, c, exact, shown = [[0, 0], [k, -s]], [[1], [1 - k]], [[0, s]], s / 2, "0"
    elif kind == "oscillator":
        a, b, c, exact, shown = [[0, 1, 0], [-1, 0, 0], [0, k, -s]], [[0], [1], [1 - k]], [[0, 0, s]], s / 2, "0 ± 1j"
    else:
        a, b, c, exact, shown = [[-1, 1], [s, -s]], [[1], [0]], [[0, 1]] if seen else [[1, -1]], 1 / (2 * (1 + s)), "0"
    return (*(np.array(m, dtype=float) for m in (a, b, c)), exact, shown)


@pytest.mark.parametrize("kind", ["integrator", "oscillator", "free-free"])
def test_a_marginal_mode_the_output_sees_is_refused_however_stiff_the_rest(kind):
    # The variance of y is infinite (the transfer function has a pole on the imaginary axis), whatever
    # s. The reach of the marginal mode was once judged against ‖C A‖ ~ s², so from s ≈ 1e5 it looked
    # decoupled and was removed: σ² = 1/(2s), the stiff mode alone. Its reach is of order 1 against a
    # rounding bound of a few ε (ε s in random orthogonal coordinates, whose rounding of A is normwise).
    import re

    for exponent in range(3, 15):
        s = 10.0**exponent
        a, b, c, exact, shown = _marginal_behind_a_stiff_lag(kind, s, seen=True)
        n = a.shape[0]
        rotations = [np.eye(n)] + [np.linalg.qr(np.random.default_rng(seed).standard_normal((n, n)))[0]
                                   for seed in range(3)]
        for i, q in enumerate(rotations):
            system = ct.ss(q @ a @ q.T, q @ b, c @ q.T, 0.0, inputs=["w"], outputs=["y"], name=kind)
            with pytest.raises((rs.StabilityError, rs.SignalError)) as info:
                rs.covariance(system)
            text = str(info.value)
            if isinstance(info.value, rs.SignalError):
                # Rotated, the rigid-body eigenvalue is rounded to ε ‖A‖ ~ 1e-4 [1/s] from s = 1e12, and the
                # Schur reordering may not reproduce it: refused as not resolved to working precision
                # (docs/limitations.md) before any reach is judged; a refusal all the same.
                assert kind == "free-free" and i > 0 and s >= 1e12
                assert "its marginal modes cannot be split off to working precision" in text
                continue
            assert re.match(rf"^{kind} is marginally stable, .* eigenvalue\(s\) .* \[1/s\] have Re λ >= 0 to within their rounding error, "
                            r"excited by the noise and seen at the requested outputs$", text), text
            named = re.search(r"eigenvalue\(s\) (.*) \[1/s\]", text).group(1)
            if i == 0:
                assert named == shown  # triangular or integer A: the eigenvalue is computed exactly
            else:
                # rotated: its real part is rounded by about n ε ‖A‖ (‖A‖ ≈ s); 100 n ε s bounds that
                assert abs(float(named.split(" ± ")[0])) <= 100 * n * np.finfo(float).eps * s
        # The decoupled twin: the marginal mode is split off, the rest keeps its closed-form variance.
        a, b, c, exact, _ = _marginal_behind_a_stiff_lag(kind, s, seen=False)
        for q in rotations if kind != "free-free" or s < 1e12 else rotations[:1]:  # (the rounding above)
            cov = rs.covariance(ct.ss(q @ a @ q.T, q @ b, c @ q.T, 0.0, inputs=["w"], outputs=["y"], name=kind))
            assert cov.removed_modes.size == (2 if kind == "oscillator" else 1)
            # 1e-12: A, B, C rounded by ε each (by the rotation), the split's Sylvester solve loses a few
            # digits more, as for the rotated integrator above; unrotated, the solve is exact to rounding
            assert cov.variance("y") == pytest.approx(exact, rel=1e-12)


@pytest.mark.parametrize("rate", [1e-17, 3e-17, 1e-20, 1e-150, 1e-300])
def test_a_slow_mode_beyond_the_float64_solve_is_refused_with_the_error_of_that_solve(rate):
    # ẋ₁ = −a x₁ + w, ẋ₂ = x₁ − x₂, y = x₂: stable, triangular, its eigenvalues −a and −1 exact. H = 1/((p + a)(p + 1))
    # under unit white noise: σ² = 1/(2ab(a + b)) with b = 1 (the residues of H(p)H(−p)), σ_y² = 1/(2a(1 + a)).
    # LAPACK's trsyl replaces the diagonal sum 2a of the Schur form by its smallest divisor 2⁻⁵² max|T| = 2⁻⁵²,
    # so below a ≈ 2⁻⁵⁴ each float64 solve is off by η = 1 − 2a·2⁵² and the refinement stalls: refused, with
    # η as the figure (it was "accurate to inf" or "nan"), the mode's rate named.
    from railstoch._lyapunov import LyapunovSolver

    a_matrix, b = np.array([[-rate, 0.0], [1.0, -1.0]]), np.array([[1.0], [0.0]])
    system = ct.ss(a_matrix, b, [[0.0, 1.0]], 0.0, inputs=["w"], outputs=["y"], name="slow")
    with pytest.raises(rs.AccuracyError, match=rf"^the variance of output 'y' is accurate to \S+ \(relative\) only, "
                                               rf"1e-08 asked: its slowest mode decays at {rate:.3g} \[1/s\], below "
                                               r"the 1.11e-16 \[1/s\] to which a Lyapunov solve") as info:
        rs.covariance(system)
    assert info.value.output == "y"
    exact = 1.0 / (2.0 * rate * (1.0 + rate))
    one_solve = float(LyapunovSolver(a_matrix, scale=np.ones(2)).solve(b @ b.T)[1, 1])  # (unbalanced: no overflow)
    # The figure is the relative error of one float64 solve of this very variance: equal to rounding
    # (P₂₂ = P₁₁/(1 + a) in both, a few ε apart)
    assert info.value.estimate == pytest.approx(abs(one_solve - exact) / exact, rel=1e-12)
    assert info.value.estimate == pytest.approx(1.0 - 2.0 * rate * 2.0**52, rel=1e-12)  # η, from trsyl's divisor


def test_a_slow_mode_just_within_the_float64_solve_keeps_its_variance():
    # a = 1e-16 > 2⁻⁵⁴: one solve is off by 1 − 2a·2⁵² ≈ 0.1 and the refinement contracts by that factor.
    rate = 1e-16
    cov = rs.covariance(ct.ss([[-rate, 0.0], [1.0, -1.0]], [[1.0], [0.0]], [[0.0, 1.0]], 0.0, inputs=["w"],
                              outputs=["y"]))
    exact = 1.0 / (2.0 * mpmath.mpf(rate) * (1 + mpmath.mpf(rate)))  # the closed form above, at 15+ digits
    error = abs(mpmath.mpf(cov.variance("y")) - exact)
    assert error <= cov.error[0, 0]  # the engine's estimate bounds its true error
    assert float(error / exact) <= 1e-8  # DEFAULT_RTOL: the accuracy asked and certified


# -- the frequency-domain route: an accuracy guard on (iωI − A)⁻¹B ------------------------------


def _stiff_secondary_bogie(secondary_stiffness):
    bogie = rs.Bogie(2, 2.6, 3000.0, 2500.0, 1.2e6, 3.0e4)
    # Bogie refuses a stiffness beyond its hard bound, 1e15 [N/m]; the frequency route must still
    # guard the matrices of any model built with such values (a user's block), so the bound is passed by.
    object.__setattr__(bogie, "secondary_stiffness", float(secondary_stiffness))
    return rs.bogie_system(rs.default_scenario(), bogie, 20.0), rs.bogie_delays(bogie, 20.0)


def _psd_by_mpmath(system, output, omega, delays, digits):
    """One-sided PSD |Σ_k G_k e^{-iωτ_k}|²/π of one source at every input, G solved at ``digits`` digits."""
    with mpmath.workdps(digits):
        a = mpmath.matrix(np.asarray(system.A).tolist())
        lhs = mpmath.mpc(0, omega) * mpmath.eye(a.rows) - a
        row = system.output_labels.index(output)
        total = mpmath.mpc(0)
        for k, name in enumerate(system.input_labels):
            x = mpmath.lu_solve(lhs, mpmath.matrix(np.asarray(system.B)[:, k].tolist()))
            g = mpmath.fsum(mpmath.mpf(float(system.C[row, j])) * x[j] for j in range(a.rows)) + float(system.D[row, k])
            total += g * mpmath.exp(mpmath.mpc(0, -omega * delays[name]))
        return float(abs(total) ** 2 / mpmath.pi)


@pytest.mark.parametrize("secondary_stiffness", [1e6, 1e14])
def test_output_psd_of_a_stiff_secondary_stage_against_60_digits(secondary_stiffness):
    system, delays = _stiff_secondary_bogie(secondary_stiffness)
    for omega in (1.0, 80.0):
        psd = float(rs.output_psd(system, "M_1", omega, sides="one", per="rad", delays=delays)[()])
        exact = _psd_by_mpmath(system, "M_1", omega, delays, 60)  # 60 digits: cond(iωI − A) ≤ 1e20 here
        # 2e-8: the guard holds every G entry to 1e-8 of its row, and the PSD is its square
        assert psd == pytest.approx(exact, rel=2e-8)


def test_output_psd_that_float64_cannot_resolve_is_refused_not_returned():
    # A secondary stiffness of 1e100 [N/m]: the plain LU solve gives 80.4 at 1 rad/s where the exact
    # response of these very matrices gives 6.95e159 (with the displacements measured from the
    # profiles, the float64 transform of entries of 1e100 leaves residues no longer cancelled: these
    # matrices are not the rigid limit, 8.54e4, that the absolute ones gave); refinement in extended
    # precision does not contract the residual (cond(iωI − A) ~ 1e48 after balancing).
    system, delays = _stiff_secondary_bogie(1e100)
    with pytest.raises(rs.AccuracyError, match=r"^the frequency response of output 'M_1' of bogie at ω = 1 \[rad/s\] "
                                               r"cannot be computed to 1e-08 .*a unit mistake\?\)$") as info:
        rs.output_psd(system, "M_1", [1.0, 10.0], sides="one", per="rad", delays=delays)
    assert info.value.output == "M_1"
    # The reference: 250 digits, the same to 400 (the value the plain solve misses by 157 decades).
    assert _psd_by_mpmath(system, "M_1", 1.0, delays, 250) == pytest.approx(6.9548e159, rel=1e-4)


# -- the split's own rounding, and outputs below the rounding of their terms ---------------------
def mp_stable_variance(a, b, c, *, cut, w=None, delays=None, discrete=False, dps=50):
    r"""σ² of output row ``c`` from the stable part of (A, B) alone, exactly for these float64 matrices.

    The Riesz projector Π onto the eigenvalues left of ``cut`` (inside |λ| < ``cut`` in discrete time,
    for real eigenvalues there) is (I − sign(A − cut I))/2, the matrix sign function by Newton's iteration
    in mpmath (robust for Jordan blocks and complex pairs, no eigenvectors). The stable part solves the
    Lyapunov (Stein) equation of A' = A − (I − Π) (the removed modes moved left by 1, or to 0 in discrete
    time: the stable part is unchanged) with Π B. ``delays`` = (Δ [s], column k, column l) adds the
    delayed pair e^{A'Δ} X_kl and its transpose (continuous time).
    """
    mpmath.mp.dps = dps
    n = a.shape[0]
    am, bm, cm = (mpmath.matrix(np.asarray(m, float).tolist()) for m in (a, b, c))
    x = am - cut * mpmath.eye(n)
    for _ in range(300):
        step = (x + mpmath.inverse(x)) / 2
        done = mpmath.mnorm(step - x, 1) < mpmath.mpf(10) ** (10 - dps) * mpmath.mnorm(step, 1)
        x = step
        if done:
            break
    pi = (mpmath.eye(n) - x) / 2
    shifted = am * pi if discrete else am - (mpmath.eye(n) - pi)
    wm = mpmath.eye(b.shape[1]) if w is None else mpmath.matrix(np.asarray(w, float).tolist())
    bs = pi * bm

    def sylvester(q):  # A' X + X A'ᵀ + Q = 0 (or A' X A'ᵀ − X + Q = 0), Q not symmetric in general
        k = mpmath.zeros(n * n, n * n)
        for i in range(n):
            for j in range(n):
                for m in range(n):
                    if discrete:
                        for l in range(n):
                            k[i * n + j, m * n + l] += shifted[i, m] * shifted[j, l]
                    else:
                        k[i * n + j, m * n + j] += shifted[i, m]
                        k[i * n + j, i * n + m] += shifted[j, m]
                if discrete:
                    k[i * n + j, i * n + j] -= 1
        v = mpmath.lu_solve(k, mpmath.matrix([-q[i, j] for i in range(n) for j in range(n)]))
        return mpmath.matrix([[v[i * n + j] for j in range(n)] for i in range(n)])

    if delays is None:
        p = sylvester(bs * wm * bs.T)
    else:
        delta, first, second = delays
        b1, b2 = bs[:, first], bs[:, second]
        p = sylvester(b1 * b1.T) + sylvester(b2 * b2.T)
        cross = mpmath.expm(shifted * delta) * sylvester(b1 * b2.T)
        p = p + cross + cross.T
    return float((cm * p * cm.T)[0, 0])


def _integrator_lag_slow_mode(s, seed):
    """ẋ₁ = 0 (an integrator the noise does not excite), ẋ₂ = x₁ − s x₂ + x₃, ẋ₃ = −x₃ + w, y = s x₂, in
    coordinates rotated by a seeded random orthogonal Q (unrotated for ``seed=None``). The stable part
    has σ² = s/(2(1 + s)) (the lag s/(p + s) on the slow mode 1/(p + 1)); rotated, the float64 matrices
    differ from it by their rounding, so the reference is their own stable part, in mpmath."""
    a = np.array([[0.0, 0.0, 0.0], [1.0, -s, 1.0], [0.0, 0.0, -1.0]])
    b, c = np.array([[0.0], [0.0], [1.0]]), np.array([[0.0, s, 0.0]])
    if seed is not None:
        q, _ = np.linalg.qr(np.random.default_rng(seed).standard_normal((3, 3)))
        a, b, c = q @ a @ q.T, q @ b, c @ q.T
    return a, b, c


@pytest.mark.parametrize("s", [1e6, 1e8, 1e10, 1e12, 1e14])
@pytest.mark.parametrize("seed", [None, 2, 11])
def test_the_split_of_a_rotated_stiff_model_carries_its_own_rounding_into_the_estimate(s, seed):
    # Rotated, the Schur form and the decoupling solve that split off the integrator have a backward
    # error of ε s, which moves the slow mode's σ² by about ε s: 3e-10 at s = 1e6 … 2e-2 at 1e14. That
    # error used to be missing from the estimate (1e-16); now the first-order bound of _split_error
    # holds it (measured 1.1 to 80 times the true error). The reference is the stable part of the very
    # float64 matrices; its own error (50 digits, ~1e-30) and its rounding to float64 are below 2ε.
    a, b, c = _integrator_lag_slow_mode(s, seed)
    system = ct.ss(a, b, c, 0.0, inputs=["w"], outputs=["y"])
    exact = mp_stable_variance(a, b, c, cut=-0.25)
    loose = rs.covariance(system, rtol=0.5)  # the value and its estimate, whatever they are
    true_error = abs(loose.variance("y") / exact - 1)
    assert loose.removed_modes.size == 1
    assert true_error <= loose.relative_error("y") + 2 * np.finfo(float).eps
    if seed is None:
        # Block coordinates: the Schur vectors are a permutation, the split is exact, its bound ~ε_ld.
        assert loose.variance("y") == pytest.approx(s / (2 * (1 + s)), rel=4 * np.finfo(float).eps)
        assert loose.relative_error("y") < 1e-15
    try:
        strict = rs.covariance(system)  # the default rtol, 1e-8
    except rs.AccuracyError as exc:
        assert exc.output == "y" and "\n" not in str(exc)
        assert "splitting off the marginal mode(s)" in str(exc)  # the reason: the split, not the solve
        # For these models the bound was measured at most 80 times the true error, so a refusal at 1e-8
        # means a true error above 1e-10 here (a measured property of these seeds, kept as a check: in
        # general the bound may overestimate far more, and refuse numbers accurate to 1e-8; docs).
        assert true_error > 1e-10
        return
    assert abs(strict.variance("y") / exact - 1) <= 1e-8


@pytest.mark.parametrize("lag", [1e6, 1e8, 1e10])
@pytest.mark.parametrize("seed", [3, 5, 6])
def test_a_seen_integrator_the_noise_does_not_excite_behind_a_rotated_lag(lag, seed):
    # Five states: a stable part with a lag of rate `lag` fed by an integrator x₅ (A[0, 4] = lag) that
    # the noise does not excite (B[4] = 0): the stationary σ² is that of the stable part. In random
    # orthogonal coordinates this was up to 28 % off at a lag of 1e10 with an estimate of 2e-16; the
    # block-coordinate twin is exact, with an estimate near ε, and keeps its result.
    rng = np.random.default_rng(seed)
    stable = -np.diag(np.r_[lag, rng.uniform(0.5, 5, 3)]) + 0.3 * np.triu(rng.standard_normal((4, 4)), 1)
    b = np.vstack([rng.standard_normal((4, 1)), np.zeros((1, 1))])
    c = np.hstack([rng.standard_normal((1, 4)), np.zeros((1, 1))])
    c[0, 0] *= lag
    a = scipy.linalg.block_diag(stable, np.zeros((1, 1)))
    a[0, 4] = lag
    q, _ = np.linalg.qr(rng.standard_normal((5, 5)))
    alone = rs.covariance(ct.ss(stable, b[:4], c[:, :4], 0.0)).variance("y[0]")
    block = rs.covariance(ct.ss(a, b, c, 0.0))
    assert block.removed_modes.size == 1
    assert block.variance("y[0]") == alone  # the split is exact in block coordinates: the same numbers
    assert block.relative_error("y[0]") < 1e-15
    ar, br, cr = q @ a @ q.T, q @ b, c @ q.T
    try:
        rotated = rs.covariance(ct.ss(ar, br, cr, 0.0), rtol=0.5)
    except rs.RailstochError:  # refused (the split not resolved, or not even to 50 %): never a wrong number
        return
    exact = mp_stable_variance(ar, br, cr, cut=-0.25)
    # the reference's error and rounding below 2ε, as above
    assert abs(rotated.variance("y[0]") / exact - 1) <= rotated.relative_error("y[0]") + 2 * np.finfo(float).eps


@pytest.mark.parametrize("s", [1e8, 1e10])
@pytest.mark.parametrize("seed", [1, 2])
def test_the_split_bound_covers_delayed_inputs(s, seed):
    # The integrator–lag model with two slow modes, driven by one source at two inputs 0.3 s apart:
    # the split's rounding enters the delayed pair through e^{TΔ} as well (its Fréchet derivative).
    a = np.array([[0, 0, 0, 0], [1, -s, 1, 1], [0, 0, -1.0, 0], [0, 0, 0, -2.0]])
    b, c = np.array([[0, 0], [0, 0], [1.0, 0], [0, 1.0]]), np.array([[0, s, 0, 0]])
    q, _ = np.linalg.qr(np.random.default_rng(seed).standard_normal((4, 4)))
    a, b, c = q @ a @ q.T, q @ b, c @ q.T
    cov = rs.covariance(ct.ss(a, b, c, 0.0, inputs=["w1", "w2"], outputs=["y"]),
                        delays={"w1": 0.0, "w2": 0.3}, rtol=0.5)
    exact = mp_stable_variance(a, b, c, cut=-0.25, delays=(0.3, 0, 1))
    assert cov.removed_modes.size == 1
    # the reference's error and rounding below 2ε, as above
    assert abs(cov.variance("y") / exact - 1) <= cov.relative_error("y") + 2 * np.finfo(float).eps


@pytest.mark.parametrize("gain", [1e2, 1e4])
@pytest.mark.parametrize("seed", [1, 2])
def test_the_split_bound_covers_discrete_time(gain, seed):
    # x₁ constant (λ = 1, not excited) seen by y through x₂ (λ = 0.1) with a gain g, which a slow excited
    # mode x₃ (λ = 0.99) drives too; rotated, the split's rounding grows with g (‖A‖ ≈ g).
    a = np.array([[1.0, 0, 0], [gain, 0.1, gain], [0, 0, 0.99]])
    b, c = np.array([[0], [0], [1.0]]), np.array([[0, 1.0, 0]])
    q, _ = np.linalg.qr(np.random.default_rng(seed).standard_normal((3, 3)))
    a, b, c = q @ a @ q.T, q @ b, c @ q.T
    try:
        cov = rs.covariance(ct.ss(a, b, c, 0.0, 0.01, inputs=["w"], outputs=["y"]), rtol=0.5)
    except rs.SignalError as exc:  # the reordering cannot tell the mode at 1 from the margin: refused
        assert "cannot be split off to working precision" in str(exc)
        return
    exact = mp_stable_variance(a, b, c, cut=0.995, discrete=True)
    assert cov.removed_modes.size == 1
    # the reference's error and rounding below 2ε, as above
    assert abs(cov.variance("y") / exact - 1) <= cov.relative_error("y") + 2 * np.finfo(float).eps


@pytest.mark.parametrize("s", [1e8, 1e10, 1e12])
def test_an_output_the_noise_reaches_below_the_rounding_of_its_terms_is_refused(s):
    # ẋ₁ = −s x₁ + x₂, ẋ₂ = −x₂ + w, y = s x₁: stable, σ² = s/(2(1 + s)) ≈ 1/2. Rotated, y is the
    # difference of terms of size s² |P| ≈ s², so its variance lies below their float64 rounding
    # (n ε s² = 2.2 at 1e8): it used to be listed in `negligible` as 0.50004 (1e8), 0.132 (1e10) and
    # 2464 (1e12), with a relative error of 4.4 and more. The noise reaches it (C A B = s), so it is
    # an AccuracyError naming it.
    a = np.array([[-s, 1.0], [0.0, -1.0]])
    q, _ = np.linalg.qr(np.random.default_rng(1).standard_normal((2, 2)))
    system = ct.ss(q @ a @ q.T, q @ [[0.0], [1.0]], [[s, 0.0]] @ q.T, 0.0, inputs=["w"], outputs=["y"])
    with pytest.raises(rs.AccuracyError, match=r"^the variance of output 'y' is not resolved: .* \[output unit²\], "
                                               r"below the rounding .* yet the noise reaches it") as info:
        rs.covariance(system)
    assert info.value.output == "y" and "\n" not in str(info.value) and info.value.estimate >= 1


def test_an_output_the_noise_cannot_reach_is_an_exact_zero():
    # A block structure: y₂ sees x₂, which neither the noise nor x₁ drives; y₃ sees x₃, driven by x₂ only.
    # Every Markov parameter of y₂ and y₃ is an exact zero, so σ² = 0 exactly, with error 0 and relative
    # error 0 (it was nan: 0 · inf), and so are their covariances and the variance of their derivatives.
    # The same through the general route (two inputs) and through the split of a marginal mode.
    a = np.array([[-1.0, 0.0, 0.0], [0.0, -2.0, 0.0], [0.0, 3.0, -1e9]])
    c = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1e9]])
    for b, w in (([[1.0], [0.0], [0.0]], None), ([[1.0, 2.0], [0.0, 0.0], [0.0, 0.0]], [[1.0, 0.5], [0.5, 2.0]])):
        cov = rs.covariance(ct.ss(a, b, c, 0.0, outputs=["y1", "y2", "y3"]), noise_intensity=w)
        assert cov.negligible == ("y2", "y3")
        for name in ("y2", "y3"):
            assert cov.variance(name) == 0.0 and cov.relative_error(name) == 0.0 and cov.derivative_std(name) == 0.0
            assert cov.covariance("y1", name) == 0.0
        assert "y1" not in cov.negligible and cov.variance("y1") > 0
    marginal = np.array([[0.0, 0.0, 0.0], [0.0, -2.0, 0.0], [1.0, 0.0, -1.0]])  # x₁ an integrator, not excited
    cov = rs.covariance(ct.ss(marginal, [[0.0], [0.0], [1.0]], [[0.0, 1.0, 0.0], [0.0, 0.0, 1.0]], 0.0,
                              outputs=["y2", "y3"]))
    assert cov.removed_modes.size == 1 and cov.negligible == ("y2",) and cov.variance("y2") == 0.0
    assert cov.variance("y3") == pytest.approx(0.5, rel=1e-15)  # ẋ₃ = −x₃ + w: 1/2, to rounding
