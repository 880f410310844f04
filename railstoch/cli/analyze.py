"""``railstoch analyze``: σ of the shaft torque, mean torque and dynamic factor per speed."""

from __future__ import annotations

import json
import math

from .._errors import ParameterError
from ..adhesion import summary_lines
from .._output import write_stdout
from .._validate import positive
from ..analysis import ROUTES, analyze, result_warnings, route_summary, unloading_message
from ..measured import command_irregularity
from ..parameters import scenario_plausibility
from ..quantities import RESULT_HEADINGS, RESULT_UNITS
from ..report import LOADS_NOTE, check_report_directory, write_report
from ._common import add_force_argument, parse_speeds, scenario_from
from ._compare import add_arguments as add_scenarios_argument, is_comparison, run_analyze_comparison
from ._warnings import emit, quiet

#: Columns of the readable table: field, heading, unit (from the registry), format.
TABLE = tuple((key, RESULT_HEADINGS[key], RESULT_UNITS[key], fmt) for key, fmt in (
    ("speed", "{:9.2f}"),
    ("sigma_M", "{:11.2f}"),
    ("mean_shaft_torque", "{:11.1f}"),
    ("dynamic_factor", "{:9.5f}"),
    ("sigma_T", "{:11.1f}"),
    ("sigma_F_k", "{:11.1f}"),
    ("upcrossing_rate", "{:11.5f}"),
))


def register(sub):
    parser = sub.add_parser("analyze", help="Lyapunov analysis of a scenario at each speed")
    add_scenarios_argument(parser)
    parser.add_argument(
        "--speeds", metavar="SPEEDS",
        help="speeds [m/s]: a comma list '10,20,30' or a range 'start:stop:step' (stop included)",
    )
    parser.add_argument("--k", type=float, default=3.0, metavar="K",
                        help="level of the dynamic factor d = 1 + kσ_M/M0 in standard deviations [-] "
                             "(default 3, eq. 30)")
    parser.add_argument("--method", choices=("auto", *ROUTES), default="auto",
                        help="numerical route: 'lyapunov' (one Lyapunov equation per speed), 'batched' (all speeds "
                             "at once by the study engine, the same variances to ~1e-11) or 'auto' (default: "
                             "batched for two or more speeds, else lyapunov); every result names its route")
    parser.add_argument("--json", action="store_true", help="print one JSON object instead of the table")
    parser.add_argument(
        "--out", metavar="DIR",
        help="also write the figures (PNG) and summary.md into the new directory DIR; all or nothing "
        "(the parent of DIR must exist)",
    )
    add_force_argument(parser)
    parser.add_argument("--vary", metavar="irregularity.spectrum=NAMES", action="append",
                        help="compare track classes, e.g. irregularity.spectrum=fra-1,fra-4,fra-6 (with several "
                             "scenario files: every file with every spectrum)")
    parser.add_argument("--hz", action="store_true",
                        help="with --out: draw the PSDs against the frequency f [Hz], per Hz (default ω [rad/s])")
    parser.set_defaults(run=run)


def format_table(scenario, results):
    """The results as a readable text table with units."""
    lines = [
        f"railstoch analysis of {scenario.source}: spectrum {scenario.irregularity.name}, "
        f"{'rigid' if scenario.track.contact_stiffness is None else 'Hertz'} contact, "
        f"M0 = {scenario.mean_shaft_torque:.6g} [N m], d = 1 + kσ_M/M0 with k = {results[0].k:g}"
        if results else f"M0 = {scenario.mean_shaft_torque:.6g} [N m]",
    ]
    widths = [max(len(fmt.format(0.0)), len(heading)) for _, heading, _, fmt in TABLE]
    lines.append(" ".join(f"{h:>{w}}" for (_, h, _, _), w in zip(TABLE, widths)))
    lines.append(" ".join(f"{'[' + u + ']':>{w}}" for (_, _, u, _), w in zip(TABLE, widths)))
    for r in results:
        row = r.as_dict()
        cells = []
        for (key, _, _, fmt), w in zip(TABLE, widths):
            value = row[key]
            cells.append(f"{'inf' if value is None else fmt.format(value):>{w}}")
        lines.append(" ".join(cells))
    lines += summary_lines(scenario.adhesion, [r.speed for r in results])
    lines.append(f"{LOADS_NOTE}.")
    if results:
        lines.append(f"{route_summary(results)}.")
    unloading = unloading_message(scenario, results)
    if unloading:
        lines.append(f"warning: {unloading}")
    if any(not math.isfinite(r.sigma_T) for r in results):
        lines.append("σ_T, σ_Fk = inf: with rigid contact the wheelset–rail force has a white-noise component "
                     "(set track.contact_stiffness for a Hertz contact)")
    return "\n".join(lines)


def run(args):
    if args.hz and args.out is None:  # an option that would change nothing is an error, not ignored
        raise ParameterError("--hz draws the PSD figure of --out DIR against f [Hz]; give --out DIR")
    if is_comparison(args):
        return run_analyze_comparison(args, format_table)
    given = parse_speeds(args.speeds) if args.speeds is not None else None
    scenario = scenario_from(args, given)  # a file's speeds that --speeds replaces are not checked
    speeds = given if given is not None else scenario.speeds
    k = positive("k", args.k, "-")
    if scenario.bogie is not None:
        from ._bogie import run_analyze  # imported here: _bogie imports this module

        if args.method == "lyapunov":  # an option that would change nothing is an error, not ignored
            raise ParameterError("--method lyapunov: a [bogie] scenario has one route, the batched exact-delay "
                                 "covariances (speeds its guard refuses are solved exactly); give --method auto")
        return run_analyze(args, scenario, speeds, k)
    if args.out is not None:
        check_report_directory(args.out, force=args.force)  # fail before the computation, not after it
    with quiet(scenario_plausibility(scenario, speeds)):
        results = analyze(scenario, speeds, k=k, method=args.method)
    messages = result_warnings(scenario, results)
    irregularity, irregularity_lines, note = command_irregularity(scenario.irregularity)
    messages = messages + [note] if note else messages
    if args.out is not None:
        # Written before anything is printed: on an error stdout stays empty.
        write_report(scenario, results, args.out, force=args.force, psd_per="Hz" if args.hz else "rad")
    if args.json:
        write_stdout(json.dumps({"results": [r.as_dict() for r in results], "warnings": messages,
                                 **irregularity}, allow_nan=False) + "\n")
    else:
        write_stdout("\n".join([format_table(scenario, results), *irregularity_lines]) + "\n")
    emit("analyze", messages)
    return 0
