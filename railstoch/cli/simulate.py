"""``railstoch simulate``: a stationary realisation of u, T̃ and M̃ (CSV) and the Fig. 7 view (PNG).

Files written into the new directory ``--out DIR`` (an existing non-empty one is
refused unless ``--force``, which replaces it as a whole):

``realisation.csv``
    One header row ``time [s],u [m],T [N],M [N m]`` (``name [unit]``, as in every
    railstoch CSV), then one row per sample, SI units: by default the rail unevenness
    u [m], the wheelset–rail force fluctuation T̃ [N] (both wheels) and the shaft-torque
    fluctuation M̃ [N m]; ``--outputs`` picks other signals of the model (M̃ always).
    ``--decimate N`` writes every N-th sample only (no filtering; the statistics and
    the figure use every sample). With rigid contact ``T`` is the mean over the step
    that starts at ``time`` (T̃ has a white-noise component and no point values), see
    ``realisation.json``. Read it with ``numpy.loadtxt(path, delimiter=",", skiprows=1)``
    or ``pandas.read_csv(path)``.
``realisation.json``
    Scenario, speed, step, seed, per column its signal, header, unit and sampling
    (point or step mean), the Lyapunov σ and the sample σ of each column, M0 and the
    dynamic factor, the share of samples with T0 + T̃ < 0 (``unloading_share``: the
    wheel unloads) and the warnings.
``realisation.png``
    Fig. 7: M0 + M̃(t) and its histogram with the Gaussian density of the Lyapunov σ
    and the level M0 + 3σ.

With ``--nonlinear`` the drive is also integrated under the full creep-force law on the
same realisation (:func:`railstoch.simulate_nonlinear`); the comparison table (σ_M and σ_T
nonlinear next to linear and Lyapunov, the shares of time in macro-slip and with the wheel
unloaded, the step error) is printed, and ``--out DIR`` receives instead:

``nonlinear.csv``
    ``time [s],M_linear [N m],M [N m],T [N],slip_velocity [m/s],normal_load [N],creep_force [N]``:
    the linear and the nonlinear shaft-torque fluctuation, the linear T̃ (a step mean with
    rigid contact), and the nonlinear run's total slip velocity, clipped normal load and
    creep force; ``--decimate`` as above.
``nonlinear.json``
    Scenario, speed, step, seed, law, the σ table, the shares, the step error and its order.
``nonlinear.png``
    Both records of M0 + M̃ (linear and nonlinear), a zoom window and the slip velocity.

Everything is first written to a temporary directory beside ``DIR`` and moved
into place only when complete, so an error leaves nothing partial behind.
"""

from __future__ import annotations

import json
import math
import sys

import numpy as np

from .._errors import ParameterError, StabilityError
from .._output import ProgressBar, check_output_directory, staged_directory, write_stdout
from .._validate import count, numerical_guard, positive
from ..covariance import covariance
from ..loads import dynamic_factor
from ..nonlinear import MAX_STEPS as NONLINEAR_MAX_STEPS
from ..nonlinear import plot_nonlinear, run_warnings, simulate_nonlinear
from ..parameters import check_speed, scenario_plausibility
from ..quantities import OUTPUT_UNITS
from ..simulation import SIGNAL_UNITS, ZOOM_SAMPLES, default_time_step, iter_simulate, plot_realisation
from ..system import explain_instability, track_vehicle_system
from ._common import add_force_argument, add_scenario_argument, csv_header, parse_names, scenario_from
from ._profile import simulate_profile
from ._warnings import emit, quiet

#: Default CSV columns (``--outputs``); every column is headed ``name [unit]``.
OUTPUTS = ("u", "T", "M")
#: Signals ``--outputs`` may name, with their units: the model's outputs (not its input w).
SIGNALS = OUTPUT_UNITS
#: Largest record accepted [samples]: 2·10⁸ rows are ~15 GB of CSV.
MAX_STEPS = 200_000_000
#: Steps per streamed block (CSV writing, progress, histogram accumulation).
BLOCK = 262_144
FILES = ("realisation.csv", "realisation.json", "realisation.png")
#: Records up to this many steps keep M̃ in memory for the plot (16 MB); longer ones are
#: drawn from a streamed min/max envelope of 2000 bins.
KEEP_STEPS = 2_000_000


def register(sub):
    parser = sub.add_parser(
        "simulate",
        help="stationary time-domain realisation (CSV) and the Fig. 7 view (PNG) at one speed",
    )
    add_scenario_argument(parser)
    parser.add_argument("--speed", required=True, type=float, metavar="V", help="running speed [m/s]")
    parser.add_argument("--duration", type=float, metavar="T", help="record length [s]; required without --profile")
    parser.add_argument(
        "--dt", type=float, metavar="DT",
        help="time step [s]; default 0.2/max|λ| of the model (about 31 samples per period of its "
             "fastest mode). Any step is exact and unbiased; the step decides what the record resolves",
    )
    parser.add_argument("--seed", type=int, metavar="N", help="random seed (an integer >= 0); fresh if omitted")
    parser.add_argument(
        "--outputs", metavar="NAMES", default=",".join(OUTPUTS),
        help=f"comma list of the signals written to the CSV (M always), default {','.join(OUTPUTS)}; from "
             f"{', '.join(SIGNALS)}",
    )
    parser.add_argument("--decimate", type=int, default=1, metavar="N",
                        help="write every N-th sample to the CSV [-] (default 1: all); statistics and figure "
                             "use every sample")
    parser.add_argument("--out", required=True, metavar="DIR", help="new output directory")
    add_force_argument(parser)
    parser.add_argument(
        "--profile", metavar="CSV",
        help="drive the model with this measured record (position [m], level [m]) at --speed instead of "
             "random noise, no fit; σ_M of the record is shown beside the Lyapunov σ_M of its fitted filter",
    )
    parser.add_argument(
        "--nonlinear", action="store_true",
        help="also integrate the drive under the full creep-force law (normal load clipped at 0) on the same "
             "realisation; prints σ_M, σ_T nonlinear next to linear, the macro-slip and unloading shares and "
             "the step error, and writes nonlinear.csv/.json/.png instead",
    )
    parser.set_defaults(run=run)


class _Envelope:
    """Min/max of a streamed record over bins of ``size`` consecutive samples."""

    def __init__(self, size):
        self.size, self.t, self.lo, self.hi, self.count = size, [], [], [], 0

    def add(self, time, values):
        index = (self.count + np.arange(values.size)) // self.size
        starts = np.flatnonzero(np.r_[True, index[1:] != index[:-1]])
        lo = np.minimum.reduceat(values, starts)
        hi = np.maximum.reduceat(values, starts)
        first = 0
        if self.t and index[0] == (self.count - 1) // self.size:  # continues the last bin
            self.lo[-1] = min(self.lo[-1], lo[0])
            self.hi[-1] = max(self.hi[-1], hi[0])
            first = 1
        self.t.extend(time[starts[first:]])
        self.lo.extend(lo[first:])
        self.hi.extend(hi[first:])
        self.count += values.size

    def result(self):
        return np.asarray(self.t), np.asarray(self.lo), np.asarray(self.hi)


def _json_ready(value):
    """``value`` with every non-finite float as ``None`` (JSON null), as in ``analyze --json``."""
    if isinstance(value, dict):
        return {key: _json_ready(item) for key, item in value.items()}
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def _histogram_edges(sigma):
    return np.linspace(-6 * sigma, 6 * sigma, 121)


def run(args):
    if args.nonlinear:
        return run_nonlinear(args)
    if args.profile is not None:
        return simulate_profile(args)
    if args.duration is None:
        raise ParameterError("`--duration` [s] is required (or `--profile` CSV, whose length sets it)")
    scenario = scenario_from(args, (check_speed("speed", args.speed),))  # checked at the speed simulated
    if scenario.bogie is not None:
        from ._bogie import run_simulate  # imported here: _bogie imports this module

        if args.outputs != ",".join(OUTPUTS) or args.decimate != 1:  # not silently ignored
            raise ParameterError("--outputs and --decimate are for a wheelset scenario; a bogie realisation "
                                 "([bogie] section) writes its own columns, every sample")
        return run_simulate(args, scenario)
    speed = check_speed("speed", args.speed)
    duration = positive("duration", args.duration, "s")
    columns = parse_names(args.outputs, "outputs", SIGNALS, always=("M",))
    decimate = count("decimate", args.decimate, unit="samples")
    recorded = tuple(dict.fromkeys(columns + ("T",)))  # T̃ always: the unloading share
    messages = scenario_plausibility(scenario, [speed])
    with quiet(messages):
        try:
            with numerical_guard(f"the model of {scenario.source} at {speed:g} [m/s]"):
                system = track_vehicle_system(scenario, speed, outputs=list(recorded))
                dt = default_time_step(system) if args.dt is None else positive("dt", args.dt, "s")
                cov = covariance(system)
        except StabilityError as exc:
            # The same explanation as `analyze`: which block, which parameters.
            raise StabilityError(explain_instability(scenario, speed) or str(exc)) from None
    steps = duration / dt
    if not steps <= MAX_STEPS:
        raise ParameterError(
            f"`duration` / `dt` = {steps:.6g} steps; at most {MAX_STEPS} (raise `dt` [s] or shorten `duration` [s])"
        )
    n_steps = int(round(steps))
    if n_steps < 2:
        raise ParameterError(f"`duration` = {duration:g} [s] holds fewer than 2 steps of `dt` = {dt:.6g} [s]")
    if args.seed is not None and args.seed < 0:
        raise ParameterError(f"`seed` must be an integer >= 0, got {args.seed}")
    seed = args.seed if args.seed is not None else int(np.random.SeedSequence().entropy % 2**63)

    out = check_output_directory(args.out, force=args.force)  # fail before the computation, not after it
    headers = {"time": "s", **{name: SIGNAL_UNITS[name] for name in columns}}

    m0 = scenario.mean_shaft_torque
    sigma_m = cov.std("M")
    edges = _histogram_edges(sigma_m)
    counts = np.zeros(edges.size - 1)
    outside = 0
    unloaded = 0  # samples with T0 + T̃ < 0: the wheel would pull on the rail
    t0 = scenario.adhesion.static_wheel_load
    sums = dict.fromkeys(columns, 0.0)
    envelope = _Envelope(max(1, -(-n_steps // 2000)))
    kept_t, kept_m, zoom = [], [], None
    keep_all = n_steps <= KEEP_STEPS
    progress = ProgressBar(n_steps, "steps", enabled=sys.stdout.isatty() and n_steps > 4 * BLOCK)

    with staged_directory(out, force=args.force) as tmp, numerical_guard(f"the realisation at {speed:g} [m/s]"):
        blocks = iter_simulate(system, dt=dt, n_steps=n_steps, rng=seed, chunk_size=BLOCK)
        step_mean = ()
        record_variance = {}
        with open(tmp / "realisation.csv", "w", encoding="utf-8", newline="\n") as csv:
            csv.write(",".join(csv_header(name, unit) for name, unit in headers.items()) + "\n")
            row_format = ",".join(["%.9g"] * (1 + len(columns))) + "\n"  # 9 significant digits
            start = 0
            for block in blocks:
                step_mean, record_variance = block.step_mean, block.record_variance
                rows = slice((-start) % decimate, None, decimate)  # the samples k = 0, N, 2N, …
                start += len(block)
                table = np.column_stack([block.time[rows]] + [block[name][rows] for name in columns])
                # one %-format over the block: the same text as numpy.savetxt, twice as fast
                csv.write(row_format * table.shape[0] % tuple(table.ravel().tolist()))
                m = block["M"]
                counts += np.histogram(m, bins=edges)[0]
                outside += int(np.sum((m < edges[0]) | (m > edges[-1])))
                unloaded += int(np.count_nonzero(t0 + block["T"] < 0))
                for name in columns:
                    sums[name] += float(np.sum(block[name] ** 2))
                if keep_all:
                    kept_t.append(block.time)
                    kept_m.append(m)
                else:
                    envelope.add(block.time, m)
                    if zoom is None:  # the first samples, drawn one by one below the envelope
                        zoom = (block.time[:ZOOM_SAMPLES].copy(), m[:ZOOM_SAMPLES].copy())
                progress.update(len(block))
        progress.close()

        density = counts / (n_steps * np.diff(edges))
        title = (f"{scenario.source}: {scenario.irregularity.name}, v = {speed:g} [m/s], "
                 f"Δt = {dt:.3g} [s], seed {seed}")
        if keep_all:
            fig = plot_realisation(np.concatenate(kept_t), np.concatenate(kept_m), m0, sigma_m,
                                   title=title, histogram=(edges, density))
        else:
            fig = plot_realisation((), (), m0, sigma_m, title=title, histogram=(edges, density),
                                   envelope=envelope.result(), zoom_samples=zoom)
        fig.savefig(tmp / "realisation.png", dpi=120)

        sample_sigma = {name: math.sqrt(total / n_steps) for name, total in sums.items()}
        if unloaded:
            messages.append(
                f"{unloaded / n_steps:.3%} of the samples have T0 + T < 0 (T0 = {t0:.6g} [N]): the wheel "
                "unloads and the linear contact model no longer holds there")
        summary = {
            "scenario": scenario.source,
            "spectrum": scenario.irregularity.name,
            "contact": "rigid" if scenario.track.contact_stiffness is None else "hertz",
            "speed_m_s": speed,
            "dt_s": dt,
            "n_steps": n_steps,
            "duration_s": n_steps * dt,
            "seed": seed,
            "decimate": decimate,
            "csv_rows": -(-n_steps // decimate),
            "columns": {name: {"header": csv_header(name, SIGNAL_UNITS[name]), "unit": SIGNAL_UNITS[name],
                               "sampling": "step mean" if name in step_mean else "point"}
                        for name in columns},
            "lyapunov_sigma": {name: (cov.std(name) if math.isfinite(cov.std(name)) else None)
                               for name in columns},
            "record_sigma": {name: math.sqrt(record_variance[name]) for name in columns},
            "sample_sigma": sample_sigma,
            "mean_shaft_torque_Nm": m0,
            "dynamic_factor": dynamic_factor(sigma_m, m0),
            "histogram_outside_6_sigma": outside,
            "static_wheel_load_N": t0,
            "unloading_share": unloaded / n_steps,
            "warnings": messages,
        }
        (tmp / "realisation.json").write_text(json.dumps(_json_ready(summary), indent=2, allow_nan=False) + "\n",
                                              encoding="utf-8")

    lines = [
        f"railstoch simulation of {scenario.source} at {speed:g} [m/s]: {n_steps} steps of {dt:.6g} [s], seed {seed}",
        f"σ_M: Lyapunov {sigma_m:.6g} [N m], sample {sample_sigma['M']:.6g} [N m]; "
        f"M0 = {m0:.6g} [N m], d = {summary['dynamic_factor']:.5f}",
        f"wheel unloading (T0 + T < 0): {unloaded / n_steps:.4%} of the samples",
    ] + [f"wrote {out / name}" for name in FILES]
    write_stdout("\n".join(lines) + "\n")
    emit("simulate", messages)
    return 0


#: Files of ``--nonlinear``.
NONLINEAR_FILES = ("nonlinear.csv", "nonlinear.json", "nonlinear.png")
#: Columns of ``nonlinear.csv``: (header name, unit, record). The totals ``normal_load``
#: (T0 + T) and ``creep_force`` (F_k0 + F_k) carry the units of their fluctuations' signals.
NONLINEAR_COLUMNS = tuple((name, SIGNAL_UNITS[signal], record) for name, signal, record in (
    ("M_linear", "M", ("linear", "M")), ("M", "M", ("nonlinear", "M")), ("T", "T", ("linear", "T")),
    ("slip_velocity", "slip_velocity", ("nonlinear", "slip_velocity")),
    ("normal_load", "T", ("nonlinear", "normal_load")), ("creep_force", "F_k", ("nonlinear", "creep_force"))))


def run_nonlinear(args):
    """``simulate --nonlinear``: the linear and the nonlinear run on one realisation."""
    if args.profile is not None:
        raise ParameterError("--nonlinear runs on a random realisation of the spectrum; it takes no --profile")
    if args.outputs != ",".join(OUTPUTS):  # not silently ignored
        raise ParameterError("--outputs is not for --nonlinear: nonlinear.csv has its own columns")
    if args.duration is None:
        raise ParameterError("`--duration` [s] is required")
    scenario = scenario_from(args, (check_speed("speed", args.speed),))  # checked at the speed simulated
    if scenario.bogie is not None:
        raise ParameterError("--nonlinear drives one wheelset; the scenario has a [bogie] section")
    speed = check_speed("speed", args.speed)
    duration = positive("duration", args.duration, "s")
    decimate = count("decimate", args.decimate, unit="samples")
    if args.dt is not None:
        positive("dt", args.dt, "s")
    if args.seed is not None and args.seed < 0:
        raise ParameterError(f"`seed` must be an integer >= 0, got {args.seed}")
    seed = args.seed if args.seed is not None else int(np.random.SeedSequence().entropy % 2**63)
    messages = scenario_plausibility(scenario, [speed])
    out = check_output_directory(args.out, force=args.force)  # fail before the computation, not after it
    with quiet(messages):
        try:
            with numerical_guard(f"the nonlinear run of {scenario.source} at {speed:g} [m/s]"):
                nl = simulate_nonlinear(scenario, speed, dt=args.dt, duration=duration, rng=seed,
                                        max_steps=NONLINEAR_MAX_STEPS)
        except StabilityError as exc:
            raise StabilityError(explain_instability(scenario, speed) or str(exc)) from None
    messages.extend(run_warnings(nl))
    m0 = scenario.mean_shaft_torque
    n_steps = nl.time.size
    with staged_directory(out, force=args.force) as tmp, numerical_guard(f"the nonlinear run at {speed:g} [m/s]"):
        rows = slice(None, None, decimate)
        table = np.column_stack([nl.time[rows]] + [getattr(nl, part)[key][rows]
                                                   for _, _, (part, key) in NONLINEAR_COLUMNS])
        header = ",".join([csv_header("time", "s")] + [csv_header(name, unit) for name, unit, _ in NONLINEAR_COLUMNS])
        with open(tmp / "nonlinear.csv", "w", encoding="utf-8", newline="\n") as csv:
            csv.write(header + "\n")
            row_format = ",".join(["%.9g"] * table.shape[1]) + "\n"
            for start in range(0, table.shape[0], BLOCK):
                block = table[start:start + BLOCK]
                csv.write(row_format * block.shape[0] % tuple(block.ravel().tolist()))
        title = (f"{scenario.source}: {scenario.irregularity.name}, law {nl.law!r}, v = {speed:g} [m/s], "
                 f"Δt = {nl.dt:.3g} [s], seed {seed}")
        plot_nonlinear(nl, mean_torque=m0, title=title).savefig(tmp / "nonlinear.png", dpi=120)
        summary = {
            "scenario": scenario.source,
            "spectrum": scenario.irregularity.name,
            "contact": "rigid" if scenario.track.contact_stiffness is None else "hertz",
            "law": nl.law,
            "speed_m_s": speed,
            "dt_s": nl.dt,
            "n_steps": n_steps,
            "settle_s": nl.settle,
            "seed": seed,
            "decimate": decimate,
            "columns": [csv_header("time", "s")] + [csv_header(name, unit) for name, unit, _ in NONLINEAR_COLUMNS],
            "sigma_M_Nm": nl.sigma["M"],
            "sigma_T_N": nl.sigma["T"],
            "mean_shift_M_Nm": nl.mean_shift,
            "mean_shaft_torque_Nm": m0,
            "operating_slip_m_s": nl.operating_slip,
            "macro_slip_share": nl.macro_slip_share,
            "unloading_share": nl.unloading_share,
            "step_error_sigma_M_Nm": nl.step_error,
            "step_error_order": nl.order,
            "sigma_M_at_2dt_Nm": nl.sigma_coarse,
            "warnings": messages,
        }
        (tmp / "nonlinear.json").write_text(json.dumps(_json_ready(summary), indent=2, allow_nan=False) + "\n",
                                            encoding="utf-8")
    lines = [
        f"railstoch nonlinear run of {scenario.source} at {speed:g} [m/s]: law {nl.law!r}, {n_steps} steps of "
        f"{nl.dt:.6g} [s], seed {seed}; statistics after {nl.settle:.3g} [s]",
        *nl.table(),
    ] + [f"wrote {out / name}" for name in NONLINEAR_FILES]
    write_stdout("\n".join(lines) + "\n")
    emit("simulate", messages)
    return 0
