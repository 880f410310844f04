"""Speed of the covariance engine against baselines measured in the same run.

    python benchmarks/bench_covariance.py

(a) One :func:`railstoch.covariance` call on the 11-state Hertz-contact track–vehicle–drive
    system (output ``M``: stability check, scaling, refinement, error estimate, derivative
    variance) against a bare ``scipy.linalg.solve_continuous_lyapunov`` on the same matrices,
    which checks nothing. Goal: at most 2x the bare solve. Also shown: the arithmetic no call can
    skip (balancing, one real Schur form, the solve and one refinement step by ``trsyl`` with their
    orthogonal transformations, the residual product and the output forms in ``longdouble``),
    called straight from LAPACK: what removing Python overhead could at most approach.
(b) Two wheelsets over the same track, the trailing one a wheelbase of 2.6 m behind at
    20 m/s (two 11-state chains, inputs ``w1`` and ``w2`` carrying one source, τ = 0.13 s):
    the covariance of M1 and M2 with exact delays against quadrature of their cross-spectral
    density with the exact phase, at equal accuracy (both within 1e-9 of each other).
    Goal: >= 100x faster.
(c) A marginal mode to split off: the drive written with the wheelset's rotation angle as a state
    (a zero eigenvalue no output sees), in the 12-state chain at 20 m/s, against the built-in
    11-state chain without it (the same σ_M): the cost of the ordered Schur form, the decoupling,
    the reach test and the first-order bound of the split's own rounding, which only such a model
    pays. Shown with its error estimate (the bound included).

Timings are the best of a few repetitions (``time.perf_counter``); the numbers depend on the
machine, the ratios much less.
"""

from __future__ import annotations

import dataclasses
import time

import control as ct
import numpy as np
import scipy.linalg

import railstoch as rs

from _timing import best_of


def hertz_system(speed=20.0):
    sc = rs.default_scenario()
    sc = sc.replace(track=dataclasses.replace(sc.track, contact_stiffness=1.4e9))
    return rs.track_vehicle_system(sc, speed, outputs=["M", "T"])


def irreducible_part(a, b, c):
    """The LAPACK and longdouble work of one covariance call, with no checks and no bookkeeping."""
    lapack = scipy.linalg.lapack
    a_bal, _, _, d, _ = lapack.dgebal(a, scale=1, permute=0)
    t, _, _, _, u, _, _ = lapack.dgees(lambda re, im: None, a_bal, compute_v=1, sort_t=0)
    b_long = (b[:, 0] / d).astype(np.longdouble)
    f_long = np.multiply.outer(b_long, b_long)
    y, _, _ = lapack.dtrsyl(t, t, -(u.T @ f_long.astype(float) @ u), "N", "T")
    x_long = (u @ y @ u.T).astype(np.longdouble)
    ax = np.dot(a_bal.astype(np.longdouble), x_long)
    r = (ax + ax.T + f_long).astype(float)
    y, _, _ = lapack.dtrsyl(t, t, -(u.T @ r @ u), "N", "T")
    x_long += u @ y @ u.T
    rows = np.concatenate((c, c @ a)).astype(np.longdouble) * d
    return np.dot(np.dot(rows, x_long), rows.T)


def wheelset_pair(speed=20.0, wheelbase=2.6):
    one = hertz_system(speed)
    pair = ct.append(one[["M"], :], one[["M"], :])
    return ct.ss(pair.A, pair.B, pair.C, pair.D, inputs=["w1", "w2"], outputs=["M1", "M2"]), wheelbase / speed


def angle_drive_system(speed=20.0):
    """The chain with the drive written as x = [θ, φ_k, θ̇, φ̇_k]: φ_k enters no force and no output."""
    sc = rs.default_scenario()
    mech = rs.drive_mechanics(sc.drive, sc.adhesion, sc.vehicle.wheel_radius)
    minv = np.linalg.inv(mech.mass)
    n = len(mech.coordinates)
    a = np.block([[np.zeros((n, n)), np.eye(n)], [-minv @ mech.stiffness, -minv @ mech.damping]])
    b = np.vstack([np.zeros((n, 1)), minv @ mech.input_matrix])
    cq, cv, _, d = mech.output_matrices()
    m = [o.name for o in mech.outputs].index("M")
    angles = ct.ss(a, b, np.hstack([cq, cv])[[m]], d[[m]], inputs=["T"], outputs=["M"], name="angle_drive")
    return (rs.track_vehicle_system(sc, speed, drive=angles, outputs=["M"]),
            rs.track_vehicle_system(sc, speed, outputs=["M"]))


def main():
    sys = hertz_system()
    a = np.asarray(sys.A)
    q = np.asarray(sys.B) @ np.asarray(sys.B).T
    n_calls = 2000

    def bare():
        for _ in range(n_calls):
            scipy.linalg.solve_continuous_lyapunov(a, -q)

    def engine():
        for _ in range(n_calls):
            rs.covariance(sys, "M")

    b, c = np.asarray(sys.B), np.asarray(sys[["M"], :].C)

    def floor():
        for _ in range(n_calls):
            irreducible_part(a, b, c)

    # CPU time of this thread: both sides run single-threaded at n = 11, and the machines are shared.
    t_bare, _ = best_of(bare, 5, clock=time.thread_time)
    t_engine, _ = best_of(engine, 5, clock=time.thread_time)
    t_floor, _ = best_of(floor, 5, clock=time.thread_time)
    print(f"(a) {sys.nstates}-state system, one call: covariance {t_engine / n_calls * 1e6:.1f} us, "
          f"bare solve_continuous_lyapunov {t_bare / n_calls * 1e6:.1f} us, "
          f"ratio {t_engine / t_bare:.2f} (goal <= 2); "
          f"its irreducible LAPACK and longdouble part {t_floor / n_calls * 1e6:.1f} us "
          f"({t_floor / t_bare:.2f} x bare)")

    pair, tau = wheelset_pair()
    delays = {"w1": 0.0, "w2": tau}
    t_exact, cov = best_of(lambda: rs.covariance(pair, delays=delays), 20)
    t_quad, quad = best_of(
        lambda: rs.output_covariance_by_quadrature(pair, "M1", "M2", delays=delays, rtol=1e-10), 1)
    scale = cov.std("M1") * cov.std("M2")
    agreement = abs(cov.covariance("M1", "M2") - quad) / scale
    print(f"(b) delayed pair ({pair.nstates} states, tau = {tau:.3f} s): covariance {t_exact * 1e3:.2f} ms, "
          f"quadrature {t_quad * 1e3:.0f} ms, ratio {t_quad / t_exact:.0f}x (goal >= 100); "
          f"agreement {agreement:.1e} of sigma1 sigma2, rho(M1, M2) = {cov.correlation('M1', 'M2'):.4f}")

    split, plain = angle_drive_system()
    n_split = 200
    t_split, with_angle = best_of(lambda: [rs.covariance(split, "M") for _ in range(n_split)][-1], 5,
                                  clock=time.thread_time)
    t_plain, _ = best_of(lambda: [rs.covariance(plain, "M") for _ in range(n_split)][-1], 5, clock=time.thread_time)
    print(f"(c) rotation angle as a state ({split.nstates} states, {with_angle.removed_modes.size} mode split off): "
          f"covariance {t_split / n_split * 1e6:.0f} us, without the angle ({plain.nstates} states) "
          f"{t_plain / n_split * 1e6:.0f} us, ratio {t_split / t_plain:.1f}; "
          f"estimated relative error of sigma_M^2 {with_angle.relative_error('M'):.1e}")


if __name__ == "__main__":
    main()
