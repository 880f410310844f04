"""``railstoch sweep``: σ_M and the dynamic factor over speeds × varied parameters.

Writes ``DIR/sweep.csv`` (one row per case, SI units in the header, a ``status``
column) and the plots ``DIR/sigma_M.png`` and ``DIR/dynamic_factor.png``. Everything
is written into a temporary directory next to ``DIR`` and moved into place at the end,
so that a failed run leaves nothing behind. A sweep of more than :data:`MAX_CASES`
cases is refused unless ``--max-cases`` raises the limit.
"""

from __future__ import annotations

import re

import numpy as np
from matplotlib.figure import Figure

from .._errors import ParameterError
from .._validate import count, positive, shown
from .._output import check_output_directory, staged_directory, write_stdout
from .. import study
from ..study import (OUTPUT_UNITS, CsvSink, StudyResult, _unknown_field, make_grid, study_fields, study_warnings,
                     unloading_count, unloading_text)
from ..quantities import axis_label
from ._bogie import run_sweep
from ._common import add_force_argument, parse_speeds, run_sweep_call
from ._common import parse_vary as _parse_vary
from ._compare import add_arguments as add_scenarios_argument, bases, split_vary
from ._warnings import emit

#: At most this many curves are drawn one by one; above, the plot shows the envelope.
MAX_CURVES = 12
#: Default limit of the number of cases [-] (the library's); ``--max-cases`` raises it.
MAX_CASES = study.MAX_CASES
#: A Dask scheduler address: ``[protocol://]host:port``.
ADDRESS = re.compile(r"^([a-z][a-z0-9+.-]*://)?[^\s:/]+:\d{1,5}$")


def register(sub):
    parser = sub.add_parser(
        "sweep", help="σ_M and dynamic factor over speeds and varied parameters (CSV and plots)",
        description="Evaluate the Cartesian product of the speeds and of every --vary list; write "
                    "DIR/sweep.csv and plots of σ_M and d against speed.",
    )
    add_scenarios_argument(parser)
    parser.add_argument(
        "--speeds", metavar="SPEEDS",
        help="speeds [m/s]: a comma list '10,20,30' or a range 'start:stop:step' (stop included)",
    )
    parser.add_argument(
        "--vary", metavar="FIELD=VALUES", action="append", default=[],
        help="a scenario field and its values, e.g. track.stiffness=5e7:2e8:1e7 or "
             "adhesion.creep_slope=0.5,1,2 (SI units; repeatable); irregularity.spectrum=fra-1,fra-4,fra-6 "
             "compares track classes",
    )
    parser.add_argument("--out", metavar="DIR", required=True, help="new output directory")
    add_force_argument(parser)
    parser.add_argument(
        "--max-cases", type=int, default=MAX_CASES, metavar="N",
        help=f"refuse a sweep of more than N cases [-] (default {MAX_CASES})",
    )
    parser.add_argument(
        "--outputs", metavar="NAMES", default="M",
        help=f"comma list of outputs whose σ goes into the CSV (M always); from {', '.join(OUTPUT_UNITS)}",
    )
    parser.add_argument("--k", type=float, default=3.0, help="level of the dynamic factor [-] (default 3)")
    parser.add_argument("--chunk-size", type=int, default=100_000, help="cases per batch [-]")
    parser.add_argument(
        "--scheduler", metavar="ADDRESS", default=None,
        help="run on Dask: 'local' for an embedded cluster or a scheduler address tcp://host:port",
    )
    parser.set_defaults(run=run)


def parse_vary(items, scenario):
    """``{field: values}`` from the ``--vary FIELD=VALUES`` arguments."""
    return _parse_vary(items, study_fields(scenario), lambda name: _unknown_field(name, scenario))


class _PlotData:
    """Accumulates σ_M and d per speed, per combination or as an envelope."""

    def __init__(self, grid, each=None):
        self.n_speeds = len(grid.axes[-1][1])
        self.combos = len(grid) // self.n_speeds
        self.each = self.combos <= MAX_CURVES if each is None else each
        shape = (self.combos, self.n_speeds) if self.each else (self.n_speeds,)
        self.data = {}
        for key in ("sigma_M", "dynamic_factor"):
            if self.each:
                self.data[key] = np.full(shape, np.nan)
            else:
                self.data[key] = {"min": np.full(shape, np.inf), "max": np.full(shape, -np.inf),
                                  "sum": np.zeros(shape), "count": np.zeros(shape)}
        self.offset = 0
        self.unstable = 0

    def __call__(self, part):
        rows = self.offset + np.arange(len(part))
        combo, speed = np.divmod(rows, self.n_speeds)
        self.unstable += int(np.count_nonzero(~part["stable"]))
        for key, acc in self.data.items():
            values = part[key]
            if self.each:
                acc[combo, speed] = values
            else:
                ok = np.isfinite(values)
                np.minimum.at(acc["min"], speed[ok], values[ok])
                np.maximum.at(acc["max"], speed[ok], values[ok])
                np.add.at(acc["sum"], speed[ok], values[ok])
                np.add.at(acc["count"], speed[ok], 1)
        self.offset += len(part)


def _values(grid, combo):
    """The varied values of one combination, as legend text (the fields are in the legend title)."""
    axes = grid.axes[:-1]
    idx = np.unravel_index(combo, [len(v) for _, v in axes])
    return [f"{values[i]:.4g}" for (_, values), i in zip(axes, idx)]


def _legend_title(entries):
    base, grid, _ = entries[0]
    fields = study_fields()
    keys = [("scenario" if key == "scenario" else "spectrum") for key in base.labels]
    keys += [f"{name} [{fields[name]}]" for name, _ in grid.axes[:-1]]
    return ", ".join(keys)


def _plot(path, entries, key, ylabel, title, source):
    """σ_M or d against speed: every (base, combination) as a curve, or per base an envelope."""
    each = entries[0][2].each
    curves = sum(acc.combos for _, _, acc in entries) if each else 2 * len(entries)
    # The legend goes below the axes, never over the curves: one row per two entries.
    rows = -(-curves // 2) if curves > 1 else 0
    fig = Figure(figsize=(7.5, 4.8 + 0.2 * rows), layout="constrained")
    ax = fig.subplots()
    styles = ("-", "--", ":", "-.")
    unstable = 0
    for number, (base, grid, acc) in enumerate(entries):
        speeds = grid.axes[-1][1]
        data = acc.data[key]
        unstable += acc.unstable
        if each:
            for combo in range(acc.combos):
                label = ", ".join(list(map(str, base.labels.values())) + _values(grid, combo)) or "base scenario"
                if not np.any(np.isfinite(data[combo])):
                    label += " — unstable at every speed"
                ax.plot(speeds, data[combo], marker="." if len(speeds) < 30 else None,
                        linestyle=styles[(number if len(entries) > 1 else combo // 10) % len(styles)], label=label)
        else:
            with np.errstate(invalid="ignore", divide="ignore"):
                mean = np.where(data["count"] > 0, data["sum"] / data["count"], np.nan)
            lo = np.where(data["count"] > 0, data["min"], np.nan)
            hi = np.where(data["count"] > 0, data["max"], np.nan)
            prefix = f"{base.label()}: " if base.labels else ""
            color = f"C{number % 10}"
            ax.fill_between(speeds, lo, hi, alpha=0.3, color=color,
                            label=f"{prefix}min … max over {acc.combos} combinations")
            ax.plot(speeds, mean, color=color, label=f"{prefix}mean over the stable combinations")
    if rows:
        handles, labels = ax.get_legend_handles_labels()
        long_labels = max(len(text) for text in labels) > 40
        fig.legend(handles, labels, loc="outside lower center", ncols=1 if long_labels else 2, fontsize="small",
                   frameon=False, title=_legend_title(entries) if each else None, title_fontsize="small")
    ax.set_xlabel(axis_label("speed"))
    ax.set_ylabel(ylabel)
    note = f"; {unstable} unstable cases not drawn" if unstable else ""
    ax.set_title(f"{title} — {source}{note}", fontsize="medium")
    ax.grid(True, alpha=0.3)
    fig.savefig(path, dpi=110)
    return fig


def _tagged(part, labels):
    """A chunk's result with the columns that name its base first (a comparison's CSV)."""
    if not labels:
        return part
    columns = {key: np.full(len(part), str(value)) for key, value in labels.items()}
    columns.update(part.columns)
    return StudyResult(columns, {**dict.fromkeys(labels, ""), **part.units})


def run(args):
    categorical, numeric = split_vary(args.vary)
    speeds = parse_speeds(args.speeds) if args.speeds is not None else None
    the_bases = bases(args.scenarios, categorical, speeds)  # a file's speeds that --speeds replaces are not checked
    if len(the_bases) == 1 and not categorical and the_bases[0].scenario.bogie is not None:
        scenario = the_bases[0].scenario
        return run_sweep(args, scenario, speeds if speeds is not None else scenario.speeds)
    if any(base.scenario.bogie is not None for base in the_bases):
        raise ParameterError("a comparison (several scenario files, --vary irregularity.spectrum) takes "
                             "wheelset scenarios only; sweep a scenario with a [bogie] section on its own")
    positive("k", args.k, "-")
    # σ_T always: it gives the unloading_ratio column 3σ_T/T0.
    outputs = tuple(dict.fromkeys(["M"] + [o.strip() for o in args.outputs.split(",") if o.strip()] + ["T"]))
    for name in outputs:
        if name not in OUTPUT_UNITS:
            raise ParameterError(f"unknown output {name!r}; outputs: {', '.join(OUTPUT_UNITS)}")
    count("chunk-size", args.chunk_size, unit="cases")
    limit = count("max-cases", args.max_cases, unit="cases")
    if args.scheduler is not None and args.scheduler != "local" and not ADDRESS.match(args.scheduler):
        raise ParameterError(f"--scheduler must be 'local' or a scheduler address tcp://host:port, "
                             f"got {shown(args.scheduler)}")
    grids = []
    for base in the_bases:
        where = f" (scenario {base.label()})" if base.labels else ""
        try:
            vary = parse_vary(numeric, base.scenario)
            grids.append(make_grid(base.scenario, speeds if speeds is not None else base.scenario.speeds, vary))
        except ParameterError as exc:
            raise ParameterError(f"{exc}{where}") from None
    total = sum(len(grid) for grid in grids)
    if total > limit:
        kind = "speeds × varied values" + (" × compared scenarios" if len(grids) > 1 else "")
        raise ParameterError(
            f"the sweep has {total:.4g} cases ({kind}), more than --max-cases {limit}; "
            "narrow the ranges, or raise --max-cases if you mean it"
        )
    messages = []
    for base, grid in zip(the_bases, grids):
        prefix = f"{base.label()}: " if base.labels else ""
        messages += [prefix + m for m in study_warnings(base.scenario, dict(grid.axes))]
    unloading, inaccurate = [0], [0]
    out = check_output_directory(args.out, force=args.force)
    each = sum(len(grid) // len(grid.axes[-1][1]) for grid in grids) <= MAX_CURVES
    with staged_directory(out, force=args.force) as tmp:
        entries = [(base, grid, _PlotData(grid, each)) for base, grid in zip(the_bases, grids)]
        with open(tmp / "sweep.csv", "w", encoding="utf-8", newline="") as fh:
            csv_sink = CsvSink(fh)
            for base, grid, plot_data in entries:
                def sink(part, labels=base.labels, plot_data=plot_data):
                    csv_sink(_tagged(part, labels))
                    plot_data(part)
                    unloading[0] += unloading_count(part)
                    inaccurate[0] += int(np.count_nonzero(part["status"] == "inaccurate"))

                vary = dict(grid.axes[:-1])
                run_sweep_call(base.scenario, grid.axes[-1][1], vary, args, outputs, sink, limit, messages)
        first = the_bases[0].scenario
        source = (f"{first.source}, {first.irregularity.name}" if len(the_bases) == 1
                  else f"{len(the_bases)} scenarios compared")
        _plot(tmp / "sigma_M.png", entries, "sigma_M", axis_label("sigma_M"), "Shaft-torque σ_M", source)
        _plot(tmp / "dynamic_factor.png", entries, "dynamic_factor", f"d = 1 + {args.k:g}σ_M/M0 [-]",
              "Dynamic factor d", source)
    unstable_cases = sum(acc.unstable for _, _, acc in entries)
    unstable = f", {unstable_cases} unstable (status column)" if unstable_cases else ""
    write_stdout(f"railstoch sweep: {total} cases{unstable} -> {out / 'sweep.csv'}, "
                 f"{out / 'sigma_M.png'}, {out / 'dynamic_factor.png'}\n")
    if unloading[0]:
        messages.append(unloading_text(unloading[0], total))
    if inaccurate[0]:
        messages.append(f"{inaccurate[0]} of {total} cases are solved to less than the accuracy asked "
                        "by either route (status inaccurate, error_estimate column)")
    emit("sweep", messages)
    return 0
