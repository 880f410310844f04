"""``railstoch simulate --profile CSV``: the model driven by a measured record, beside its fitted filter.

The record (position [m], level [m]; checked and detrended by
:func:`railstoch.read_profile`) is run over at ``--speed`` with no fit
(:func:`railstoch.record_response`); the spectrum fitted to the same record gives
the Lyapunov σ beside it. The files of ``simulate`` are written, all or nothing:

``realisation.csv``
    ``time_s,u_m,T_N,M_Nm``: the response to the record at :math:`t_k = k\\Delta x/v`,
    from rest (the first ``settle_time_s`` are the start-up transient). With rigid
    contact ``T_N`` contains :math:`m\\ddot u`, estimated from the samples.
``realisation.json``
    Scenario, profile, speed, the record's σ (settled part) and the fitted filter's
    Lyapunov σ of each column, their ratio for M and the record's own relative
    standard error of σ_M, the fit (poles, zeros, criterion, error per decade), M0,
    the dynamic factors and the warnings.
``realisation.png``
    Fig. 7 of the record: M0 + M̃(t) and its histogram with the Gaussian density of
    the fitted filter's σ_M.
"""

from __future__ import annotations

import json
import math

import numpy as np

from .._errors import ParameterError
from .._output import check_output_directory, staged_directory, write_stdout
from .._validate import numerical_guard
from ..loads import dynamic_factor
from ..measured import ProfileError, fit_spectrum, read_profile, record_response
from ..parameters import check_speed, scenario_plausibility
from ..quantities import SIGNAL_UNITS, csv_header
from ..simulation import plot_realisation
from ._common import scenario_from
from ._warnings import emit, quiet

#: CSV columns: signal, header ``name [unit]``, as in ``simulate``.
COLUMNS = tuple((name, csv_header(name, SIGNAL_UNITS[name])) for name in ("u", "T", "M"))
FILES = ("realisation.csv", "realisation.json", "realisation.png")


def _finite(value):
    return value if math.isfinite(value) else None


def simulate_profile(args):
    """Run ``simulate --profile``; the options of a random realisation are refused."""
    for option, value in (("--duration", args.duration), ("--dt", args.dt), ("--seed", args.seed)):
        if value is not None:
            raise ParameterError(f"`{option}` does not go with `--profile`: the record sets the time axis "
                                 "(t = x/v [s], duration = length/speed) and there is no random seed")
    scenario = scenario_from(args, (check_speed("speed", args.speed),))  # checked at the speed simulated
    if getattr(scenario, "bogie", None) is not None:
        raise ParameterError(f"`--profile` drives the single-wheelset model; {scenario.source} has a [bogie] "
                             "section, which a measured record does not drive yet (remove it for the record)")
    speed = check_speed("speed", args.speed)
    record = read_profile(args.profile)
    out = check_output_directory(args.out, force=args.force)  # fail before the computation, not after it
    messages = scenario_plausibility(scenario, [speed])
    try:  # the record runs without a fit; a record that cannot be fitted is still run, with a warning
        fit = fit_spectrum(record)
    except ProfileError as exc:
        fit = False
        messages.append(f"no fitted filter to compare with ({exc}); fit the record in a scenario "
                        "(`spectrum = \"measured\"`, `shortest_wavelength`, `longest_wavelength` [m])")
    with quiet(messages), numerical_guard(f"the response to {record.source} at {speed:g} [m/s]"):
        result = record_response(scenario, speed, record, fit=fit, outputs=[name for name, _ in COLUMNS])
    response, fit = result.response, result.fit
    m0 = scenario.mean_shaft_torque
    sigma_record = result.sigma_record["M"]
    sigma_filter = result.sigma_filter["M"] if fit is not None else math.nan
    first = int(math.ceil(result.settle_time / response.dt))
    settled = response["M"][first:]
    scale = sigma_filter if fit is not None else sigma_record  # of the Gaussian drawn and the histogram
    edges = np.linspace(-6 * scale, 6 * scale, 121)
    density = np.histogram(settled, bins=edges)[0] / (settled.size * np.diff(edges))
    summary = {
        "scenario": scenario.source,
        "profile": str(args.profile),
        "spectrum": "measured record (time domain, no fit)",
        "contact": "rigid" if scenario.track.contact_stiffness is None else "hertz",
        "speed_m_s": speed,
        "record": {"length_m": record.length, "spacing_m": record.spacing, "n_samples": int(record.level.size),
                   "removed_line": {"level_m": record.trend[0], "gradient_m_per_m": record.trend[1]},
                   "resampled": record.resampled},
        "dt_s": response.dt,
        "n_steps": len(response),
        "duration_s": len(response) * response.dt,
        "settle_time_s": result.settle_time,
        "columns": {name: {"header": header, "unit": SIGNAL_UNITS[name], "sampling": "point"}
                    for name, header in COLUMNS},
        "record_sigma": {name: result.sigma_record[name] for name, _ in COLUMNS},
        "fitted_filter_lyapunov_sigma": {name: _finite(result.sigma_filter.get(name, math.nan))
                                         for name, _ in COLUMNS},
        "sigma_M_ratio_record_to_filter": _finite(result.ratio),
        "fitted_filter_sigma_M_through_record_sampling": _finite(result.sigma_hold),
        "sigma_M_ratio_record_to_filter_through_sampling": _finite(result.ratio_hold),
        "sigma_M_share_unresolved_by_record": _finite(result.unresolved_share),
        "sigma_M_record_relative_standard_error": _finite(result.relative_standard_error),
        "fit": None if fit is None else fit.summary(),
        "mean_shaft_torque_Nm": m0,
        "dynamic_factor_record": dynamic_factor(sigma_record, m0),
        "dynamic_factor_fitted_filter": None if fit is None else dynamic_factor(sigma_filter, m0),
        "warnings": messages,
    }
    with staged_directory(out, force=args.force) as tmp:
        with open(tmp / "realisation.csv", "w", encoding="ascii", newline="\n") as csv:
            csv.write(",".join([csv_header("time", "s")] + [header for _, header in COLUMNS]) + "\n")
            table = np.column_stack([response.time] + [response[name] for name, _ in COLUMNS])
            row_format = ",".join(["%.9g"] * (1 + len(COLUMNS))) + "\n"
            csv.write(row_format * table.shape[0] % tuple(table.ravel().tolist()))
        title = f"{scenario.source}: record {record.source}, v = {speed:g} [m/s], Δt = Δx/v = {response.dt:.3g} [s]"
        fig = plot_realisation(response.time[first:], settled, m0, scale, title=title,
                               histogram=(edges, density))
        fig.savefig(tmp / "realisation.png", dpi=120)
        (tmp / "realisation.json").write_text(json.dumps(summary, indent=2, allow_nan=False) + "\n",
                                              encoding="utf-8")
    lines = [
        f"railstoch simulation of {scenario.source} at {speed:g} [m/s] over the record {record.source}: "
        f"{record.length:.6g} [m] at {record.spacing:.6g} [m], {len(response)} steps of {response.dt:.6g} [s] "
        f"(the first {result.settle_time:.3g} [s] dropped: the model starts at rest)",
    ]
    if fit is None:
        lines += [f"σ_M: record {sigma_record:.6g} [N m]; no fitted filter (see the warning)",
                  f"M0 = {m0:.6g} [N m], d = {summary['dynamic_factor_record']:.5f} (record)"]
    else:
        lines += [
            f"σ_M: record {sigma_record:.6g} [N m], fitted filter (Lyapunov) {sigma_filter:.6g} [N m], "
            f"ratio {result.ratio:.4f}; the record alone knows σ_M to ±{result.relative_standard_error:.1%} (1σ)",
            f"σ_M of the fitted filter through the record's sampling (linear interpolation, Δx = "
            f"{record.spacing:.6g} [m]): {result.sigma_hold:.6g} [N m], ratio {result.ratio_hold:.4f}; "
            f"{result.unresolved_share:.1%} of its σ_M² comes from wavelengths under {4 * record.spacing:.3g} [m], "
            "which the record does not resolve",
            fit.summary_line(),
            f"M0 = {m0:.6g} [N m], d = {summary['dynamic_factor_record']:.5f} (record), "
            f"{summary['dynamic_factor_fitted_filter']:.5f} (fitted filter)",
        ]
    lines += [f"wrote {out / name}" for name in FILES]
    write_stdout("\n".join(lines) + "\n")
    emit("simulate", messages)
    return 0
