"""Speed of the batched study engine against baselines measured in the same run.

    python benchmarks/bench_study.py            # (a), (b) and (c)
    python benchmarks/bench_study.py --quick    # smaller sizes, for a smoke run

(a) A 1000-speed sweep of the default scenario: the hand-written python-control loop
    (build the three blocks, ``ct.interconnect``, ``ct.lyap`` per speed) against one
    :func:`railstoch.evaluate` call. Goal: >= 100x faster per speed.
(b) 1e5 random parameter sets (speed, track stiffness, creep slope, motor slope, sprung
    mass, adhesion coefficient), rigid (9 states) and Hertz contact (11 states), on one
    core. Goal: >= 3e5 evaluations per second.
(c) 1e6 cases (a grid) on a Dask LocalCluster against the local batched run.
(d) The targets of the one-representation engine, on one core (CPU time of the calling
    thread, ``time.thread_time``, which the other users of a shared machine disturb far
    less than the wall clock), each against a baseline measured in the same run:
    a built-in sweep (1000 speeds x 100 parameter combinations), 9 states (goal >= 1e6
    cases/s) and 11 states (goal >= 7e5), against ``covariance`` per case and against the
    same engine with both evaluations for every case (no first-pass bound); a user's
    5-state geared drive (a BlockModel) over 1e5 distinct parameter sets against
    ``covariance`` per case (goal >= 50x per case, values equal to 1e-9); 10 cases in
    one ``evaluate`` call (goal < 1 ms) against ten ``covariance`` calls.

Timings are the best of a few repetitions (``time.perf_counter`` unless said); the
numbers depend on the machine, the ratios much less.
"""

from __future__ import annotations

import argparse
import os
import time

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # one core: no BLAS threads (set before numpy loads)
os.environ.setdefault("OMP_NUM_THREADS", "1")

import control as ct
import numpy as np

import railstoch as rs
from railstoch import _study_engine, _study_fields
from railstoch.distributed import _close, connect, sweep_distributed
from railstoch.study import make_grid
from railstoch.drive import drive_model
from railstoch.vertical import vertical_model

from _models import GEARED
from _timing import best_of


def python_control_loop(scenario, speeds):
    """σ_M per speed the straightforward way: three blocks, interconnect, lyap."""
    out = []
    for v in speeds:
        track = scenario.irregularity.shaping_filter(v, name="track")
        vert = vertical_model(scenario.vehicle, scenario.track)
        drive = drive_model(scenario.drive, scenario.adhesion, scenario.vehicle.wheel_radius)
        sys = ct.interconnect([track, vert, drive], inplist=["w"], outlist=["M"], inputs=["w"], outputs=["M"],
                              ignore_outputs=[o for o in ("z", "z_k", "z_p", "dz", "dz_k", "dz_p",
                                                          "M_total", "F_k", "omega", "omega_k", "twist")])
        a, b, c = np.asarray(sys.A), np.asarray(sys.B), np.asarray(sys.C)
        p = ct.lyap(a, b @ b.T, method="scipy")
        out.append(float(np.sqrt(c @ p @ c.T)[0, 0]))
    return np.array(out)


def bench_speed_sweep(n_speeds, repeat):
    sc = rs.default_scenario()
    speeds = np.linspace(1.0, 100.0, n_speeds)
    t_loop, loop = best_of(lambda: python_control_loop(sc, speeds), 1)
    t_batch, res = best_of(lambda: rs.evaluate(sc, {"speed": speeds}), repeat)
    dev = np.max(np.abs(res["sigma_M"] / loop - 1))
    sample = np.arange(0, n_speeds, max(n_speeds // 20, 1))
    core = np.array([rs.covariance(rs.track_vehicle_system(sc, speeds[i], outputs=["M"])).std("M") for i in sample])
    dev_core = np.max(np.abs(res["sigma_M"][sample] / core - 1))
    print(f"(a) {n_speeds}-speed sweep, default scenario ({sc.irregularity.name}, rigid contact, 9 states)")
    print(f"    python-control loop : {t_loop:9.4f} s  ({t_loop / n_speeds * 1e3:8.3f} ms per speed)")
    print(f"    batched evaluate    : {t_batch:9.4f} s  ({t_batch / n_speeds * 1e6:8.3f} µs per speed)")
    print(f"    speed-up per speed  : {t_loop / t_batch:9.1f} x   (goal >= 100 x)")
    print(f"    max |σ_M batched / σ_M loop - 1| = {dev:.2e} (the loop's unscaled lyap loses digits at low speed)")
    print(f"    max |σ_M batched / σ_M covariance() - 1| = {dev_core:.2e} ({len(sample)} speeds)")


def random_cases(rng, n, hertz):
    cases = {
        "speed": rng.uniform(5.0, 70.0, n),
        "track.stiffness": rng.uniform(5e7, 2e8, n),
        "adhesion.creep_slope": rng.uniform(0.5, 5.0, n),
        "drive.motor_torque_slope": rng.uniform(-5000.0, 0.0, n),
        "vehicle.sprung_mass": rng.uniform(1.6e4, 2.2e4, n),
        "adhesion.adhesion_coefficient": rng.uniform(0.1, 0.35, n),
    }
    if hertz:
        cases["track.contact_stiffness"] = rng.uniform(1e9, 2e9, n)
    return cases


def bench_parameter_sets(n, repeat):
    rng = np.random.default_rng(2026)
    print(f"(b) {n} random parameter sets, one core (σ_M, M0, d per case)")
    for hertz in (False, True):
        sc = rs.default_scenario()
        if hertz:
            t = sc.track
            sc = sc.replace(track=rs.Track(t.mass, t.stiffness, t.damping, 1.4e9))
        states = rs.track_vehicle_system(sc, 10.0).nstates
        cases = random_cases(rng, n, hertz)
        elapsed, res = best_of(lambda: rs.evaluate(sc, cases), repeat)
        routes = {str(r): int(c) for r, c in zip(*np.unique(res["route"], return_counts=True))}
        unstable = int(np.count_nonzero(~res["stable"]))
        print(f"    {'Hertz' if hertz else 'rigid'} contact, {states} states: {elapsed:7.3f} s, "
              f"{n / elapsed:12.4g} evaluations/s (goal >= 3e5); routes {routes}, unstable {unstable}, "
              f"largest error estimate {np.nanmax(res['error_estimate']):.1e}")
        # The same engine without the rounding bounds of the error estimate (its second
        # evaluation then differs by the scaling alone): the cost of the accuracy guard.
        arrays = _study_fields._as_cases(sc, cases)
        unguarded = _study_engine._Engine(sc, ("M",), (), guard=False)
        t_plain, _ = best_of(lambda: _study_engine._evaluate_arrays(unguarded, arrays, 3.0), repeat)
        print(f"        without the error estimate: {t_plain:7.3f} s, {n / t_plain:12.4g} evaluations/s; "
              f"the guard costs {elapsed / t_plain - 1:+.0%}")


def bench_dask(n_cases, n_workers, chunk_size):
    try:
        import distributed  # noqa: F401
    except ImportError:
        print("(c) skipped: dask[distributed] is not installed (pip install 'railstoch[dask]')")
        return

    sc = rs.default_scenario()
    n_speeds = 1000
    n_stiff = max(n_cases // (n_speeds * 10), 1)
    vary = {"track.stiffness": np.linspace(5e7, 2e8, n_stiff), "adhesion.creep_slope": np.linspace(0.5, 5.0, 10)}
    speeds = np.linspace(1.0, 100.0, n_speeds)
    grid = make_grid(sc, speeds, vary)
    n = len(grid)
    print(f"(c) {n} cases on Dask (LocalCluster, {n_workers} worker processes × 1 thread, chunks of {chunk_size}; "
          f"{os.cpu_count()} cores)")
    t = time.perf_counter()
    local = rs.sweep(sc, speeds, vary, chunk_size=chunk_size)
    t_local = time.perf_counter() - t
    t = time.perf_counter()
    client, _ = connect("local", n_workers=n_workers, processes=True)
    t_start = time.perf_counter() - t
    try:
        sweep_distributed(grid, chunk_size=chunk_size, scheduler=client)  # warm the workers' imports
        t = time.perf_counter()
        remote = sweep_distributed(grid, chunk_size=chunk_size, scheduler=client)
        t_dask = time.perf_counter() - t
    finally:
        _close(client)
    same = all(np.array_equal(local[k], remote[k], equal_nan=local[k].dtype.kind == "f") for k in local.columns)
    print(f"    local batched run   : {t_local:8.3f} s  ({n / t_local:10.4g} cases/s)")
    print(f"    cluster start-up    : {t_start:8.3f} s  (once per session)")
    print(f"    Dask run            : {t_dask:8.3f} s  ({n / t_dask:10.4g} cases/s)")
    print(f"    Dask / local        : {t_dask / t_local:8.3f}   (start-up included: {(t_dask + t_start) / t_local:.3f})")
    print(f"    results identical to the local run: {same}")


def covariance_per_case(sc, cases, indices, drive=None):
    """σ_M of the cases ``indices`` by ``covariance`` on each case's own system."""
    out = []
    for i in indices:
        case = {k: float(a[i]) for k, a in cases.items()}
        fields = {k: x for k, x in case.items() if not (drive is not None and k.startswith("drive."))}
        one = rs.case_scenario(sc, fields)
        block = None
        if drive is not None:
            block = drive.statespace(one, **{k.split(".", 1)[1]: x for k, x in case.items() if k.startswith("drive.")})
        system = rs.track_vehicle_system(one, case["speed"], drive=block, outputs=["M"])
        out.append(rs.covariance(system).std("M"))
    return np.array(out)


def count_second_evaluations(run):
    """Cases that got the second (perturbed) evaluation in ``run()``: the columns of the engine's
    evaluations beyond the first one of each case."""
    columns = []
    evaluate = _study_engine._Engine._pass

    def counted(self, dens, *args, **kwargs):
        columns.append(dens["drive"].shape[1])
        return evaluate(self, dens, *args, **kwargs)

    _study_engine._Engine._pass = counted
    try:
        res = run()
    finally:
        _study_engine._Engine._pass = evaluate
    return sum(columns) - len(res)


def bench_targets(n_speeds, n_sets, repeat):
    clock = time.thread_time
    print(f"(d) the targets, one core (CPU time of this thread, best of {repeat})")
    speeds = np.linspace(1.0, 100.0, n_speeds)
    vary = {"track.stiffness": np.linspace(5e7, 2e8, 10), "adhesion.creep_slope": np.linspace(0.5, 5.0, 10)}
    for hertz, goal in ((False, 1e6), (True, 7e5)):
        sc = rs.default_scenario()
        if hertz:
            t = sc.track
            sc = sc.replace(track=rs.Track(t.mass, t.stiffness, t.damping, 1.4e9))
        states = rs.track_vehicle_system(sc, 10.0).nstates
        n = n_speeds * 100
        elapsed, res = best_of(lambda: rs.sweep(sc, speeds, vary), repeat, clock)
        # The same sweep with both evaluations for every case (no first-pass bound), and how many
        # cases the bound certified (their second evaluation skipped), in untimed runs.
        certify = _study_engine.CERTIFY_CASES
        _study_engine.CERTIFY_CASES = 10**18
        try:
            t_both, both = best_of(lambda: rs.sweep(sc, speeds, vary), repeat, clock)
        finally:
            _study_engine.CERTIFY_CASES = certify
        second = count_second_evaluations(lambda: rs.sweep(sc, speeds, vary))
        same = np.array_equal(res["sigma_M"], both["sigma_M"]) and np.array_equal(res["route"], both["route"])
        grid = make_grid(sc, speeds, vary)
        cases = grid.cases(0, len(grid))
        sample = np.arange(0, n, max(n // 50, 1))
        t_cov, ref = best_of(lambda: covariance_per_case(sc, cases, sample), 1, clock)
        dev = np.max(np.abs(res["sigma_M"][sample] / ref - 1))
        per_cov = t_cov / len(sample)
        print(f"    built-in sweep, {states} states, {n} cases: {n / elapsed:10.4g} cases/s (goal >= {goal:.0e}); "
              f"covariance per case {1 / per_cov:8.4g} cases/s, ratio {per_cov / (elapsed / n):7.0f}x; "
              f"max |Δσ_M|/σ_M = {dev:.1e} over {len(sample)} cases; routes {sorted(str(r) for r in set(res['route']))}")
        print(f"        both evaluations for every case: {n / t_both:10.4g} cases/s; the first-pass bound certified "
              f"{1 - second / n:.1%} of the cases: {t_both / elapsed:.2f}x the rate of both evaluations; "
              f"σ_M and routes identical: {same}")
    sc = rs.default_scenario()
    rng = np.random.default_rng(2027)
    cases = {
        "speed": rng.uniform(2.0, 90.0, n_sets), "drive.th_m": rng.uniform(150.0, 600.0, n_sets),
        "drive.s1": 10 ** rng.uniform(6.0, 7.0, n_sets), "drive.s2": 10 ** rng.uniform(6.0, 6.8, n_sets),
        "drive.gamma": rng.uniform(-8000.0, -500.0, n_sets), "adhesion.creep_slope": rng.uniform(0.5, 5.0, n_sets),
    }
    elapsed, res = best_of(lambda: rs.evaluate(sc, cases, drive=GEARED), repeat, clock)
    sample = np.arange(0, n_sets, max(n_sets // 100, 1))
    t_cov, ref = best_of(lambda: covariance_per_case(sc, cases, sample, drive=GEARED), 1, clock)
    dev = np.max(np.abs(res["sigma_M"][sample] / ref - 1))
    per_cov, per_fast = t_cov / len(sample), elapsed / n_sets
    print(f"    user's 5-state geared drive, {n_sets} distinct parameter sets: {n_sets / elapsed:10.4g} cases/s; "
          f"covariance per case {1 / per_cov:8.4g} cases/s: {per_cov / per_fast:7.0f}x per case (goal >= 50x); "
          f"max |Δσ_M|/σ_M = {dev:.1e} over {len(sample)} cases (goal <= 1e-9); "
          f"routes { {str(r): int(c) for r, c in zip(*np.unique(res['route'], return_counts=True))} }")
    ten = {"speed": np.linspace(10.0, 55.0, 10)}
    rs.evaluate(sc, ten)  # the first call builds the engine of this scenario (cached per scenario)
    t_ten, res = best_of(lambda: rs.evaluate(sc, ten), 20 * repeat, clock)
    fresh = iter([sc.replace(speeds=(20.0,)) for _ in range(repeat)])  # new objects: no engine cached yet
    t_first, _ = best_of(lambda: rs.evaluate(next(fresh), ten), repeat, clock)
    t_cov, ref = best_of(lambda: covariance_per_case(sc, ten, range(10)), repeat, clock)
    print(f"    10 cases in one evaluate call: {t_ten * 1e3:6.3f} ms (goal < 1 ms), on a new scenario object "
          f"{t_first * 1e3:6.3f} ms; ten covariance calls {t_cov * 1e3:7.3f} ms ({t_cov / t_ten:5.0f}x); "
          f"max |Δσ_M|/σ_M = {np.max(np.abs(res['sigma_M'] / ref - 1)):.1e}")


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="smaller sizes")
    parser.add_argument("--workers", type=int, default=2, help="Dask worker processes for (c)")
    parser.add_argument("--targets", action="store_true", help="only (d), the targets")
    args = parser.parse_args()
    if args.targets:
        bench_targets(100 if args.quick else 1000, 10_000 if args.quick else 100_000, 3 if args.quick else 5)
        return
    if args.quick:
        bench_speed_sweep(100, 3)
        bench_parameter_sets(10_000, 3)
        bench_dask(100_000, args.workers, 25_000)
        bench_targets(100, 10_000, 3)
    else:
        bench_speed_sweep(1000, 5)
        bench_parameter_sets(100_000, 5)
        bench_dask(1_000_000, args.workers, 100_000)
        bench_targets(1000, 100_000, 5)


if __name__ == "__main__":
    main()
