"""Cost of the exact sensitivities against baselines measured in the same run.

    python benchmarks/bench_sensitivity.py            # (a), (b) and (c)
    python benchmarks/bench_sensitivity.py --quick    # smaller sizes, for a smoke run

(a) All parameters' sensitivities at one speed (:func:`railstoch.sensitivity`, ~20
    parameters, from one Schur form, two Lyapunov solves, the nominal system and the
    adjoint of its connection), for a vehicle seen in an earlier call (its speed-independent
    vertical and drive blocks and their complex-step derivatives are kept; the track filter at
    a new speed is the unit-speed one scaled by the powers of v of its entries), for a new one
    (built anew) and for one whose drive alone is new, with the pieces of each route (the
    Schur form of the cascade, the blocks' model functions), against
    (a1) one covariance solve of a system already built (``covariance(sys, ["M"])``),
    (a2) the σ_M of one speed as :func:`railstoch.analyze` gets it (build the system
         with ``track_vehicle_system`` and solve), and
    (a3) the naive alternative: central finite differences, two builds and solves per
         parameter. Goal: ≤ 3× one covariance solve.
    For a vehicle not seen before, σ_M alone needs the vehicle's matrices as well: against
    (a4) the floor of that value on any route through the model functions (their nominal case and
         the builder, one case, real, plus (a1); the cascade not counted), and
    (a5) the library's own one-speed call, ``analyze(scenario, [speed])``.
(b) 10⁴ speeds in one call against 10⁴ × (a) one speed at a time, and against the σ_M
    of the batched study engine for the same speeds (``analyze(method="batched")``).
(c) The same for Hertz contact (11 states).
(d) A bogie of two wheelsets with exact delays (``sensitivity(..., bogie=…)``, its matrices and
    their derivatives from one batched complex-step build) against one covariance solve with
    delays, and against the former route in the same run: central differences of the matrices,
    two ``bogie_system`` builds per parameter.
(e) Polach's law (dry preset) with creep relaxation, linearised at each speed: one speed against
    one covariance solve and against the paper's law in the same run, and 10⁴ speeds.

CPU time of this thread (``time.thread_time``): the matrices are small, BLAS runs them
on the calling thread, and a shared machine disturbs thread time far less than wall time.
"""

from __future__ import annotations

import argparse
import dataclasses
import time

import numpy as np

import railstoch as rs
import importlib

from railstoch._lyapunov import LyapunovSolver
from railstoch.sensitivity import sensitivity_parameters

sens = importlib.import_module("railstoch.sensitivity")

from _timing import best_of


def finite_differences(sc, speed):
    """∂σ_M/∂θ the naive way for the scenario-section parameters: two systems per parameter."""
    out = {}
    for name, (value, _) in sensitivity_parameters(sc).items():
        section, _, key = name.partition(".")
        if section == "irregularity":
            continue
        h = 1e-5 * abs(value)
        sig = []
        for x in (value - h, value + h):
            changed = sc.replace(**{section: dataclasses.replace(getattr(sc, section), **{key: x})})
            sig.append(rs.covariance(rs.track_vehicle_system(changed, speed), ["M"]).std("M"))
        out[name] = (sig[1] - sig[0]) / (2 * h)
    return out


def _parts(sc):
    """The one-speed route's pieces: (spectrum, names, values, vertical and drive values, hertz)."""
    spec = sens._factored(sc.irregularity)
    table = sensitivity_parameters(sc)
    names = (*table, "speed")
    base = np.array([v for v, _ in table.values()])
    hertz = sc.track.contact_stiffness is not None
    vkeys = sens._VERTICAL_KEYS + (("track.contact_stiffness",) if hertz else ())
    v_values = base[[names.index(k) for k in vkeys]]
    d_values = base[[names.index(k) for k in sens._DRIVE_KEYS]]
    return spec, names, base, v_values, d_values, hertz


def bench_one_speed(sc, label, repeat):
    clock = time.thread_time
    speed = 30.0
    fast = 30 * repeat  # calls of well under a millisecond: many repeats, so that the best is the cost
    system = rs.track_vehicle_system(sc, speed)
    t_cov, cov = best_of(lambda: rs.covariance(system, ["M"]), fast, clock)
    t_build, _ = best_of(lambda: rs.covariance(rs.track_vehicle_system(sc, speed), ["M"]), repeat, clock)
    t_again, res = best_of(lambda: rs.sensitivity(sc, [speed]), fast, clock)
    others = iter(speed * (1.0 + 1e-9 * np.arange(1, 100_000)))  # the same physics, but a speed not seen

    def new_speed():  # the same vehicle at another speed: the vehicle is kept, the track filter built
        return rs.sensitivity(sc, [next(others)])

    t_sens, _ = best_of(new_speed, fast, clock)

    def cold():  # a vehicle not seen before: every kept block (and the track filter) is built anew
        sens._forget_blocks()
        return rs.sensitivity(sc, [speed])

    t_cold, _ = best_of(cold, fast, clock)
    drives = iter(np.linspace(400.0, 600.0, 100_000))

    def new_drive():  # one drive parameter changed: the vertical model and the track filter are kept
        return rs.sensitivity(sc.replace(drive=dataclasses.replace(sc.drive, shaft_damping=next(drives))), [speed])

    t_drive, _ = best_of(new_drive, fast, clock)
    t_fd, fd = best_of(lambda: finite_differences(sc, speed), 1, clock)
    n_par = len(res.parameters)
    # The pieces of the one-speed route.
    spec, names, base, v_values, d_values, hertz = _parts(sc)
    t_idx = [j for j, name in enumerate(names[:-1]) if name.startswith("irregularity.")]
    t_names = tuple(names[j] for j in t_idx)
    t_vehicle, _ = best_of(lambda: sens._forget_blocks() or sens._vehicle(v_values, d_values, hertz), fast, clock)
    t_track, _ = best_of(lambda: sens._forget_blocks() or sens._track_part(spec, t_names, base[t_idx], speed),
                         fast, clock)
    t_track_cs, _ = best_of(lambda: sens._track_cases(spec, t_names, base[t_idx], speed), fast, clock)
    d_values_new = iter(d_values + np.arange(1, 100_000)[:, None] * 1e-9 * d_values)

    def drive_blocks():  # the drive's part and the vehicle it forms with a kept vertical model
        sens._vehicle(v_values, next(d_values_new), hertz)

    t_drive_blocks, _ = best_of(drive_blocks, fast, clock)
    # The model functions and the state-space builder on the blocks' complex-step cases: what a new
    # vehicle costs at least on this route, however the rest is arranged.
    v_cases, _ = sens._cases(v_values)
    d_cases, _ = sens._cases(d_values)
    t_models, _ = best_of(lambda: (rs.mechanics.state_matrices(rs.vertical.vertical_matrices(
        *v_cases[:7], v_cases[7] if hertz else None)), rs.mechanics.state_matrices(rs.drive.drive_matrices(*d_cases))),
        fast, clock)
    # σ_M alone of a vehicle not seen before, the value whose gradient the sensitivities are: (a4) its
    # floor on any route through the model functions, their nominal case alone (the same model
    # functions and builder, real, one case) and one covariance solve, the cascade not counted;
    # (a5) through the library's own call for one speed, analyze() (its default route), each call a
    # new sprung mass so that nothing of an earlier call is reused.
    t_nominal, _ = best_of(lambda: (rs.mechanics.state_matrices(rs.vertical.vertical_matrices(
        *v_values[:7], v_values[7] if hertz else None)), rs.mechanics.state_matrices(rs.drive.drive_matrices(
            *d_values))), fast, clock)
    masses = iter(sc.vehicle.sprung_mass * (1.0 + 1e-9 * np.arange(1, 100_000)))
    t_analyze, _ = best_of(lambda: rs.analyze(sc.replace(vehicle=dataclasses.replace(
        sc.vehicle, sprung_mass=next(masses))), [speed]), repeat, clock)
    t_one, _ = best_of(lambda: sens._one_speed(sc, spec, names, base, speed, hertz, ("M",)), fast, clock)
    a = np.asarray(system.A, dtype=float)
    b = np.asarray(system.B, dtype=float)
    c = np.asarray(system.C, dtype=float)[[system.output_labels.index("M")]]
    t_solves, _ = best_of(lambda: sens._gramians(a, b, c, lambda: None), fast, clock)
    # The balanced real Schur form of the n×n cascade alone: the most that forming it from the
    # blocks' kept Schur forms (the cascade is block lower-triangular) could save per call.
    t_schur, _ = best_of(lambda: LyapunovSolver(a), fast, clock)
    dev = max(abs(fd[name] / res.d_sigma["M"][0, res.parameters.index(name)] - 1) for name in fd
              if abs(res.elasticity["M"][0, res.parameters.index(name)]) > 1e-2)
    print(f"(a) {label}: all {n_par} sensitivities at {speed:g} m/s, σ_M = {res.sigma['M'][0]:.6g} N m "
          f"(covariance: {cov.std('M'):.6g})")
    print(f"    sensitivity(), same vehicle as before {t_sens * 1e3:8.3f} ms   (at another speed; "
          f"at the same speed again {t_again * 1e3:.3f} ms = {t_again / t_cov:.2f}x (a1))")
    print(f"    sensitivity(), a new vehicle          {t_cold * 1e3:8.3f} ms   (its blocks built: "
          f"+{(t_cold - t_sens) * 1e3:.3f} ms)")
    print(f"    sensitivity(), one drive value new    {t_drive * 1e3:8.3f} ms   (the drive and the vehicle built)")
    print(f"    (a1) covariance() of a built system   {t_cov * 1e3:8.3f} ms   ratio {t_sens / t_cov:6.2f}x "
          f"same vehicle, {t_cold / t_cov:6.2f}x new vehicle, {t_drive / t_cov:6.2f}x new drive (goal <= 3x)")
    print(f"         of which P and L (Schur form, two refined solves) {t_solves * 1e3:.3f} ms = "
          f"{t_solves / t_cov:.2f}x (a1); the connection, transform and adjoint "
          f"{(t_one - t_solves) * 1e3:.3f} ms; the checks, table and result {(t_again - t_one) * 1e3:.3f} ms")
    print(f"         of which the Schur form of the {a.shape[0]}×{a.shape[0]} cascade (gebal, gees) {t_schur * 1e3:.3f} ms "
          f"= {t_schur / t_cov:.2f}x (a1)")
    print(f"         a new vehicle's blocks and derivatives {t_vehicle * 1e3:.3f} ms, a new drive's "
          f"{t_drive_blocks * 1e3:.3f} ms; of them the model functions and state_matrices on the complex-step "
          f"cases {t_models * 1e3:.3f} ms = {t_models / t_cov:.2f}x (a1)")
    print(f"         the track filter at a new speed {t_track * 1e3:.3f} ms from the unit-speed one "
          f"(by complex step at that speed {t_track_cs * 1e3:.3f} ms)")
    met = [what for what, t in (("same speed again", t_again), ("another speed", t_sens), ("new drive", t_drive),
                                ("new vehicle", t_cold)) if t <= 3 * t_cov]
    print(f"    goal <= 3x (a1) met for: {', '.join(met) if met else 'none'}")
    print(f"    (a2) track_vehicle_system + covariance {t_build * 1e3:7.3f} ms   ratio {t_sens / t_build:6.2f}x "
          f"same vehicle, {t_cold / t_build:6.2f}x new vehicle")
    t_floor = t_nominal + t_cov
    print(f"    σ_M alone of a new vehicle: (a4) floor {t_floor * 1e3:.3f} ms (the model functions and state_matrices "
          f"on the nominal case {t_nominal * 1e3:.3f} ms + (a1)), (a5) analyze() {t_analyze * 1e3:.3f} ms")
    print(f"    a new vehicle's sensitivities: {t_cold / t_floor:.2f}x (a4), {t_cold / t_analyze:.2f}x (a5); "
          f"a new drive's {t_drive / t_floor:.2f}x (a4) (goal <= 3x of the value alone: "
          f"{'met' if max(t_cold, t_drive) <= 3 * t_floor else 'not met'})")
    print(f"    (a3) central differences, {len(fd)} params {t_fd * 1e3:8.1f} ms   ratio {t_sens / t_fd:6.3f}x "
          f"(max rel. deviation from the exact values {dev:.1e} for |e| > 1e-2)")


def bench_many_speeds(sc, label, n_speeds, repeat, tag="(b)"):
    clock = time.thread_time
    speeds = np.linspace(1.0, 100.0, n_speeds)
    t_all, res = best_of(lambda: rs.sensitivity(sc, speeds), repeat, clock)
    sample = speeds[:: max(n_speeds // 50, 1)]
    t_one, _ = best_of(lambda: [rs.sensitivity(sc, [v]) for v in sample], 1, clock)
    t_one *= n_speeds / sample.size
    t_batched, ref = best_of(lambda: rs.analyze(sc, speeds, method="batched"), repeat, clock)
    dev = np.max(np.abs(res.sigma["M"] / np.array([r.sigma_M for r in ref]) - 1))
    print(f"{tag} {label}: {n_speeds} speeds × {len(res.parameters)} parameters")
    print(f"    sensitivity(all speeds)              {t_all:8.3f} s   ({t_all / n_speeds * 1e6:7.1f} µs per speed)")
    print(f"    one call per speed (extrapolated)     {t_one:8.3f} s   ratio {t_all / t_one:6.3f}x")
    print(f"    σ_M alone, batched study engine       {t_batched:8.3f} s   ratio {t_all / t_batched:6.1f}x "
          f"(σ_M agrees to {dev:.1e})")


def bench_bogie(repeat):
    clock = time.thread_time
    sc = rs.default_scenario()
    bo = rs.Bogie(2, 2.6, 3000.0, 2500.0, 1.2e6, 3.0e4)
    speed = 30.0
    system = rs.bogie_system(sc, bo, speed, outputs=["M_1"])
    delays = rs.bogie_delays(bo, speed)
    t_cov, cov = best_of(lambda: rs.covariance(system, ["M_1"], delays=delays), repeat, clock)
    t_build, _ = best_of(lambda: rs.covariance(rs.bogie_system(sc, bo, speed, outputs=["M_1"]), ["M_1"],
                                               delays=delays), repeat, clock)
    t_sens, res = best_of(lambda: rs.sensitivity(sc, [speed], bogie=bo), repeat, clock)
    speeds = np.array([speed])
    t_old, old = best_of(lambda: sens._bogie_sensitivity(sc, bo, speeds, ("M_1",), 3.0,
                                                         sens._bogie_central_derivatives),
                         max(repeat // 2, 1), clock)
    t_build_d, _ = best_of(lambda: sens._bogie_cases(sc, bo, res.parameters, res.values[0], ("M_1",)), repeat,
                           clock)
    n_par = len(res.parameters)
    dev = np.max(np.abs(res.elasticity["M_1"] - old.elasticity["M_1"]))
    print(f"(d) bogie of 2 wheelsets, exact delays, {system.nstates} states: all {n_par} sensitivities of σ_M1 "
          f"at {speed:g} m/s (σ_M1 = {res.sigma['M_1'][0]:.6g}, covariance: {cov.std('M_1'):.6g} N m)")
    print(f"    sensitivity(bogie=…)                 {t_sens * 1e3:8.1f} ms   (of it the complex-step build of "
          f"{n_par + 1} cases {t_build_d * 1e3:.1f} ms)")
    print(f"    former route, central differences    {t_old * 1e3:8.1f} ms   ratio {t_sens / t_old:6.3f}x "
          f"({2 * n_par} bogie_system builds; elasticities agree to {dev:.1e})")
    print(f"    covariance() with delays, built       {t_cov * 1e3:8.3f} ms   ratio {t_sens / t_cov:6.1f}x")
    print(f"    bogie_system + covariance()           {t_build * 1e3:8.3f} ms   ratio {t_sens / t_build:6.1f}x")


def bench_polach(repeat, n_speeds):
    clock = time.thread_time
    paper = rs.default_scenario()
    sc = paper.replace(adhesion=dataclasses.replace(paper.adhesion, law="polach", preset="polach_dry",
                                                    creep_stiffness=3.6e7, relaxation_length=0.05))
    speed = 30.0
    system = rs.track_vehicle_system(sc, speed)
    t_cov, cov = best_of(lambda: rs.covariance(system, ["M"]), repeat, clock)
    t_build, _ = best_of(lambda: rs.covariance(rs.track_vehicle_system(sc, speed), ["M"]), repeat, clock)
    t_sens, res = best_of(lambda: rs.sensitivity(sc, [speed]), repeat, clock)
    t_paper, _ = best_of(lambda: rs.sensitivity(paper, [speed]), repeat, clock)
    t_w0, _ = best_of(lambda: rs.operating_point(sc.adhesion, speed), repeat, clock)
    print(f"(e) Polach's law (dry preset), relaxation length 0.05 m: all {len(res.parameters)} sensitivities at "
          f"{speed:g} m/s, σ_M = {res.sigma['M'][0]:.6g} N m (covariance: {cov.std('M'):.6g})")
    print(f"    sensitivity()                         {t_sens * 1e3:8.3f} ms   (the paper's law: {t_paper * 1e3:.3f} ms;"
          f" of it the operating point {t_w0 * 1e3:.3f} ms)")
    print(f"    covariance() of a built system        {t_cov * 1e3:8.3f} ms   ratio {t_sens / t_cov:6.2f}x")
    print(f"    build + covariance (analyze)          {t_build * 1e3:8.3f} ms   ratio {t_sens / t_build:6.2f}x")
    speeds = np.linspace(5.0, 90.0, n_speeds)
    t_all, many = best_of(lambda: rs.sensitivity(sc, speeds), 1, clock)
    t_batched, ref = best_of(lambda: rs.analyze(sc, speeds, method="batched"), 1, clock)
    dev = np.max(np.abs(many.sigma["M"] / np.array([r.sigma_M for r in ref]) - 1))
    print(f"    {n_speeds} speeds in one call               {t_all:8.3f} s   σ_M alone, batched engine "
          f"{t_batched:.3f} s, ratio {t_all / t_batched:.1f}x (σ_M agrees to {dev:.1e})")


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--quick", action="store_true")
    args = parser.parse_args()
    repeat = 3 if args.quick else 7
    n_speeds = 1000 if args.quick else 10_000
    sc = rs.default_scenario()
    hertz = sc.replace(track=dataclasses.replace(sc.track, contact_stiffness=1.4e9))
    bench_one_speed(sc, "rigid contact, 9 states", repeat)
    bench_one_speed(hertz, "Hertz contact, 11 states", repeat)
    bench_many_speeds(sc, "rigid contact", n_speeds, 1 if not args.quick else 2)
    bench_many_speeds(hertz, "Hertz contact", n_speeds, 1 if not args.quick else 2, "(c)")
    bench_bogie(repeat)
    bench_polach(repeat, n_speeds)


if __name__ == "__main__":
    main()
