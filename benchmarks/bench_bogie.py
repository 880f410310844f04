"""Speed of the batched bogie route against the per-speed routes, measured in the same run.

    python benchmarks/bench_bogie.py

A sweep of a Bo bogie (two wheelsets 2.6 m apart, default vehicle) over 1000 speeds from
1 to 100 m/s, outputs M_1, M_2 (and T_1, T_2 with Hertz contact), for both contacts:

(a) :func:`railstoch.bogie_covariances`: the model matrices with a speed axis and one batched
    eigenbasis evaluation of the exact-delay covariance, with its accuracy guard.
(b) The per-speed exact route: :func:`railstoch.bogie_system` (python-control
    interconnection) and :func:`railstoch.covariance` with ``delays`` at each speed.
(c) Frequency-domain quadrature with the exact phase e^{-iωτ}
    (:func:`railstoch.output_variance_by_quadrature`, ``rtol=1e-10``) of each σ² on the
    interconnected system.

(b) is timed on every 50th speed (20 speeds), (c) on every 200th (5 speeds; seconds each), both
given per speed; every route's σ is compared with (a)'s at those speeds. Goals: (a) at most 1 ms per speed on one core, at least
100x faster than (c) at the same accuracy. CPU time of the calling thread
(``time.thread_time``): the batched arrays are small, BLAS runs them on one thread.

**Study.** :func:`railstoch.sweep` of the same bogie scenario (Hertz contact) over 10⁴ cases:
10 wheelset spacings × 10 secondary stiffnesses (100 parameter sets) × 100 speeds, outputs
σ_M and σ_T of both wheelsets, against the per-case exact route (:func:`railstoch.bogie_system`
and :func:`railstoch.covariance` with the case's delays) timed on 40 of the cases, in cases/s;
the largest relative difference of σ on those cases is printed beside it.

    python benchmarks/bench_bogie.py --study     # the study part only

**A user's drive.** The same sweep with a user's geared drive (:class:`railstoch.BlockModel`, three
inertias, five states per wheelset) on every wheelset: 10 gear-stage stiffnesses × 10 motor slopes
(100 parameter sets of the block) × 100 speeds, rigid contact, outputs σ_M and the motor-side torque
of both wheelsets, against the per-case exact route with the case's own block
(:meth:`railstoch.BlockModel.statespace`, :func:`railstoch.bogie_system`, :func:`railstoch.covariance`)
on 40 of the cases.

    python benchmarks/bench_bogie.py --block     # the user's-drive part only
"""

from __future__ import annotations

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("MKL_NUM_THREADS", "1")

import dataclasses  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
import warnings  # noqa: E402

import numpy as np  # noqa: E402

import railstoch as rs  # noqa: E402

from _models import GEARED  # noqa: E402
from _timing import best_of  # noqa: E402

SPEEDS = np.linspace(1.0, 100.0, 1000)
SUBSET = SPEEDS[::50]
QUAD_SUBSET = SPEEDS[::200]  # quadrature takes seconds per speed: five speeds
BO = rs.Bogie(2, wheelset_spacing=2.6, frame_mass=3000.0, frame_pitch_inertia=2500.0, secondary_stiffness=1.2e6,
              secondary_damping=3.0e4)


def per_speed_exact(sc, outputs):
    out = []
    for v in SUBSET:
        cov = rs.covariance(rs.bogie_system(sc, BO, v, outputs=outputs), delays=rs.bogie_delays(BO, v))
        out.append([cov.std(name) for name in outputs])
    return np.array(out)


#: Warnings of the quadrature route: where QUADPACK stops short of the asked 1e-10.
QUAD_NOTES = []


def per_speed_quadrature(sc, outputs):
    out = []
    for v in QUAD_SUBSET:
        system = rs.bogie_system(sc, BO, v, outputs=outputs)
        delays = rs.bogie_delays(BO, v)
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", RuntimeWarning)
            out.append([np.sqrt(rs.output_variance_by_quadrature(system, name, delays=delays, rtol=1e-10))
                        for name in outputs])
        QUAD_NOTES.extend(f"{v:g} m/s: {w.message}" for w in caught)
    return np.array(out)


def report(title, res, outputs, subset, t_fast, t_exact, exact):
    """Print a sweep's rate against the per-case exact route on ``subset`` and their agreement."""
    count = len(res)
    sigma = np.array([res[f"sigma_{name}"][subset] for name in outputs]).T
    fast_rate, exact_rate = count / t_fast, subset.size / t_exact
    routes = {route: int(np.count_nonzero(res["route"] == route)) for route in ("batched", "lyapunov")}
    print(f"\n{title}, outputs {', '.join(outputs)}")
    print(f"{'route':>22} {'cases/s':>10} {'ratio':>8} {'max|Δσ|/σ':>10}")
    print(f"{'sweep (batched)':>22} {fast_rate:10.0f} {fast_rate / exact_rate:7.0f}x {np.max(np.abs(sigma / exact - 1)):10.1e}")
    print(f"{'per-case exact':>22} {exact_rate:10.0f} {1:7.0f}x")
    print(f"{'':>22} routes of the sweep's cases: {routes}")


def study_benchmark():
    """Cases/s of a bogie sweep over 10⁴ (parameter set, speed) cases against the per-case exact route."""
    clock = time.thread_time
    base = rs.default_scenario()
    sc = base.replace(track=dataclasses.replace(base.track, contact_stiffness=1.4e9), bogie=BO)
    speeds = np.linspace(2.0, 100.0, 100)
    vary = {"bogie.wheelset_spacing": np.linspace(1.8, 3.6, 10), "bogie.secondary_stiffness": np.geomspace(4e5, 4e6, 10)}
    outputs = ["M_1", "M_2", "T_1", "T_2"]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        rs.sweep(sc, speeds[:5], {k: v[:2] for k, v in vary.items()}, outputs=("M", "T"))  # warm-up
        t_fast, res = best_of(lambda: rs.sweep(sc, speeds, vary, outputs=("M", "T")), 3, clock)
    count = len(res)
    subset = np.linspace(0, count - 1, 40).astype(int)

    def per_case():
        out = []
        for row in subset:
            case = rs.case_scenario(sc, {name: float(res[name][row]) for name in vary})
            v = float(res["speed"][row])
            cov = rs.covariance(rs.bogie_system(case, case.bogie, v, outputs=outputs),
                                delays=rs.bogie_delays(case.bogie, v))
            out.append([cov.std(name) for name in outputs])
        return np.array(out)

    t_exact, exact = best_of(per_case, 1, clock)
    report(f"bogie sweep, Hertz contact: {count} cases ({len(vary['bogie.wheelset_spacing'])} spacings x "
           f"{len(vary['bogie.secondary_stiffness'])} secondary stiffnesses x {speeds.size} speeds)",
           res, outputs, subset, t_fast, t_exact, exact)


def block_benchmark():
    """Cases/s of a bogie sweep with a user's drive block against the per-case exact route with the case's block."""
    clock = time.thread_time
    sc = rs.default_scenario().replace(bogie=BO)
    speeds = np.linspace(2.0, 100.0, 100)
    vary = {"drive.s2": np.geomspace(1e6, 8e6, 10), "drive.gamma": np.linspace(-6000.0, -500.0, 10)}
    outputs = ["M_1", "M_2", "M_motor_1", "M_motor_2"]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        rs.sweep(sc, speeds[:5], {k: v[:2] for k, v in vary.items()}, outputs=("M", "M_motor"), drive=GEARED)
        t_fast, res = best_of(lambda: rs.sweep(sc, speeds, vary, outputs=("M", "M_motor"), drive=GEARED), 3, clock)
    count = len(res)
    subset = np.linspace(0, count - 1, 40).astype(int)

    def per_case():
        out = []
        for row in subset:
            drive = GEARED.statespace(sc, **{name.split(".", 1)[1]: float(res[name][row]) for name in vary})
            v = float(res["speed"][row])
            cov = rs.covariance(rs.bogie_system(sc, BO, v, drive=drive, outputs=outputs), delays=rs.bogie_delays(BO, v))
            out.append([cov.std(name) for name in outputs])
        return np.array(out)

    t_exact, exact = best_of(per_case, 1, clock)
    report(f"bogie sweep with a user's geared drive (5 states per wheelset), rigid contact: {count} cases "
           f"(10 gear stiffnesses x 10 motor slopes x {speeds.size} speeds)", res, outputs, subset, t_fast, t_exact,
           exact)


def main():
    if "--study" in sys.argv[1:]:
        study_benchmark()
        return
    if "--block" in sys.argv[1:]:
        block_benchmark()
        return
    clock = time.thread_time
    base = rs.default_scenario()
    hertz = base.replace(track=dataclasses.replace(base.track, contact_stiffness=1.4e9))
    print(f"Bo bogie, {SPEEDS.size} speeds {SPEEDS[0]:g}…{SPEEDS[-1]:g} m/s; the exact per-speed route on "
          f"{SUBSET.size} of them, quadrature on {QUAD_SUBSET.size}")
    print(f"{'contact':>8} {'batched':>12} {'exact/speed':>12} {'quad/speed':>12} {'vs exact':>9} {'vs quad':>9}"
          f" {'fallbacks':>9} {'max|Δσ|/σ exact':>16} {'quad':>9}")
    print(f"{'':>8} {'[ms/speed]':>12} {'[ms]':>12} {'[ms]':>12} {'[x]':>9} {'[x]':>9} {'[-]':>9} {'[-]':>16} {'[-]':>9}")
    for label, sc, outputs in (("rigid", base, ["M_1", "M_2"]), ("Hertz", hertz, ["M_1", "M_2", "T_1", "T_2"])):
        rs.bogie_covariances(sc, SPEEDS[:10], BO, outputs=outputs)  # warm-up (imports, caches)
        t_fast, fast = best_of(lambda: rs.bogie_covariances(sc, SPEEDS, BO, outputs=outputs), 3, clock)
        t_exact, exact = best_of(lambda: per_speed_exact(sc, outputs), 1, clock)
        t_quad, quad = best_of(lambda: per_speed_quadrature(sc, outputs), 1, clock)
        sigma = np.array([fast.std(name) for name in outputs]).T
        per_fast = t_fast / SPEEDS.size
        per_exact = t_exact / SUBSET.size
        per_quad = t_quad / QUAD_SUBSET.size
        print(f"{label:>8} {1e3 * per_fast:12.3f} {1e3 * per_exact:12.2f} {1e3 * per_quad:12.1f} "
              f"{per_exact / per_fast:9.0f} {per_quad / per_fast:9.0f} {int(fast.exact.sum()):9d} "
              f"{np.max(np.abs(sigma[::50] / exact - 1)):16.1e} {np.max(np.abs(sigma[::200] / quad - 1)):9.1e}")
        for note in dict.fromkeys(QUAD_NOTES):
            print(f"{'':>8} quadrature, {note}")
        QUAD_NOTES.clear()
    study_benchmark()
    block_benchmark()


if __name__ == "__main__":
    main()
