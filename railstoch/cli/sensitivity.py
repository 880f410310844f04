"""``railstoch sensitivity``: which parameter matters — elasticities of σ_M and d, ranked."""

from __future__ import annotations

import json

import numpy as np

from .._output import staged_directory, write_stdout
from .._validate import count, positive
from ..parameters import scenario_plausibility
from ..quantities import axis_label
from ..report import ReportError, _figure, check_report_directory
from ..sensitivity import _unloading_message, sensitivity
from ._common import add_force_argument, add_scenario_argument, parse_speeds, scenario_from
from ._warnings import emit, quiet

#: Parameters drawn against speed in ``elasticity_speed.png`` [-].
TOP_PARAMETERS = 6

#: Files written with ``--out``.
FIGURES = ("tornado.png", "elasticity_speed.png")


def register(sub):
    parser = sub.add_parser("sensitivity", help="exact elasticities of σ_M and d to every parameter, ranked")
    add_scenario_argument(parser)
    parser.add_argument(
        "--speeds", metavar="SPEEDS",
        help="speeds [m/s]: a comma list '10,20,30' or a range 'start:stop:step' (stop included)",
    )
    parser.add_argument("--k", type=float, default=3.0, metavar="K",
                        help="level of the dynamic factor d = 1 + kσ_M/M0 in standard deviations [-] (default 3)")
    parser.add_argument("--top", type=int, default=None, metavar="N",
                        help="show the N parameters of largest |elasticity| per speed (default all)")
    parser.add_argument("--json", action="store_true", help="print one JSON object instead of the table")
    parser.add_argument(
        "--out", metavar="DIR",
        help="also write tornado.png (elasticities at each speed) and elasticity_speed.png (the top "
        "parameters against speed) into the new directory DIR; all or nothing (the parent must exist)",
    )
    add_force_argument(parser)
    parser.set_defaults(run=run)


def format_table(scenario, result, top=None):
    """The ranked elasticities at each speed as a readable text table with units."""
    lines = [f"railstoch sensitivity of {scenario.source}: spectrum {scenario.irregularity.name}, "
             f"{'rigid' if scenario.track.contact_stiffness is None else 'Hertz'} contact, "
             f"{_law(scenario.adhesion)}"
             f"M0 = {result.mean_shaft_torque:.6g} [N m], d = 1 + kσ_M/M0 with k = {result.k:g}; "
             "elasticity e = (θ/σ_M) ∂σ_M/∂θ [-]: a 1 % increase of θ changes σ_M by about e %"]
    y = result.outputs[0]  # M, or M_1 of a bogie (its leading wheelset)
    for s, v in enumerate(result.speeds):
        lines.append("")
        lines.append(f"at v = {v:g} [m/s]: σ_{y} = {result.sigma[y][s]:.6g} [N m], "
                     f"d = {result.dynamic_factor[s]:.6f} [-]")
        lines.append(f"{'parameter':<32} {'value':>12} {'unit':<24} {'∂σ_M/∂θ':>12} {'e(σ_M)':>10} {'e(d)':>10}")
        ranked = result.ranked(s)[:top] if top else result.ranked(s)
        for name, e in ranked:
            j = result.parameters.index(name)
            lines.append(f"{name:<32} {result.values[s, j]:12.5g} {'[' + result.units[j] + ']':<24} "
                         f"{result.d_sigma[y][s, j]:12.5g} {_fixed(e)} {_fixed(result.elasticity_dynamic_factor[s, j])}")
    return "\n".join(lines)


def _law(adhesion):
    """The creep law of the header where it is not the paper's constant one without relaxation:
    its name, preset and relaxation length, linearised per speed ("" for the paper's)."""
    law = adhesion.law or "constant"
    if law == "constant" and adhesion.relaxation_length is None:
        return ""
    text = f"creep law {law!r}" + (f" (preset {adhesion.preset!r})" if adhesion.preset else "")
    if adhesion.relaxation_length is not None:
        text += f" with relaxation length {adhesion.relaxation_length:g} [m]"
    return text + " linearised at each speed, "


#: Most speeds drawn side by side in the tornado figure [-]; more are thinned evenly.
TORNADO_SPEEDS = 5


def _fixed(value):
    """An elasticity with five decimals; one that rounds to zero is shown as 0, without a sign."""
    return f"{value if abs(value) >= 5e-6 else 0.0:10.5f}"


def tornado_figure(result, top=None):
    """Horizontal bars of the elasticities of σ_M, largest magnitude (at the highest speed)
    first, one bar per speed (at most :data:`TORNADO_SPEEDS`, evenly chosen)."""
    order = [name for name, _ in result.ranked(int(np.argmax(result.speeds)))]
    order = order[:top] if top else order
    shown = np.unique(np.linspace(0, len(result.speeds) - 1, min(len(result.speeds), TORNADO_SPEEDS)).round()
                      .astype(int))
    n = len(shown)
    fig, (ax,) = _figure(1, height=0.26 * len(order) * (1 + 0.15 * n) + 1.4)
    y = np.arange(len(order))[::-1]
    height = 0.8 / n
    for i, s in enumerate(shown):
        values = [result.elasticity[result.outputs[0]][s, result.parameters.index(name)] for name in order]
        ax.barh(y + (n - 1 - 2 * i) * height / 2, values, height=height, label=f"{result.speeds[s]:g} m/s")
    ax.set_yticks(y, order, fontsize=8)
    ax.axvline(0.0, color="k", lw=0.8)
    ax.set_xlabel("elasticity (θ/σ_M) ∂σ_M/∂θ [-]: % change of σ_M per % change of θ")
    ax.set_title("Which parameter matters: elasticities of σ_M")
    ax.grid(True, axis="x", alpha=0.3)
    ax.legend(fontsize=8, title="speed", title_fontsize=8)
    return fig


def speed_figure(result, top=TOP_PARAMETERS):
    """Elasticities of σ_M and of d against speed for the ``top`` parameters (largest mean |e| of σ_M)."""
    y = result.outputs[0]
    mean = np.abs(result.elasticity[y]).mean(axis=0)
    chosen = [j for j in np.argsort(-mean, kind="stable")[:top]]
    fig, (ax_s, ax_d) = _figure(2, height=5.6)
    order = np.argsort(result.speeds, kind="stable")  # (speeds as given, drawn in ascending order)
    speeds = result.speeds[order]
    for j in chosen:
        style = "o-" if len(result.speeds) <= 30 else "-"
        ax_s.plot(speeds, result.elasticity[y][order, j], style, ms=3, label=result.parameters[j])
        ax_d.plot(speeds, result.elasticity_dynamic_factor[order, j], style, ms=3)
    ax_s.set_ylabel("(θ/σ_M) ∂σ_M/∂θ [-]")
    ax_d.set_ylabel("(θ/d) ∂d/∂θ [-]")
    ax_d.set_xlabel(axis_label("speed"))
    ax_s.set_title("Elasticities of σ_M against speed")
    ax_d.set_title(f"Elasticities of the dynamic factor d = 1 + {result.k:g}σ_M/M0")
    ax_s.legend(fontsize=7, ncol=2)
    for ax in (ax_s, ax_d):
        ax.axhline(0.0, color="k", lw=0.6)
        ax.grid(True, alpha=0.3)
    return fig


def write_figures(result, directory, *, force=False, top=None):
    """Write :data:`FIGURES` into ``directory``, all or nothing; returns the paths."""
    target = check_report_directory(directory, force=force)
    with staged_directory(target, force=force, error=ReportError) as staging:
        figures = {"tornado.png": tornado_figure(result, top), "elasticity_speed.png": speed_figure(result)}
        for name, fig in figures.items():
            fig.savefig(staging / name)
    return [target / name for name in figures]


def run(args):
    given = parse_speeds(args.speeds) if args.speeds is not None else None
    scenario = scenario_from(args, given)  # a file's speeds that --speeds replaces are not checked
    speeds = given if given is not None else scenario.speeds
    k = positive("k", args.k, "-")
    top = None if args.top is None else count("top", args.top, unit="parameters")
    if args.out is not None:
        check_report_directory(args.out, force=args.force)  # fail before the computation, not after it
    messages = scenario_plausibility(scenario, speeds)
    with quiet(messages):
        result = sensitivity(scenario, speeds, k=k)
    unloading = _unloading_message(scenario, result)
    if unloading:
        messages = [*messages, unloading]
    if args.out is not None:
        # Written before anything is printed: on an error stdout stays empty.
        write_figures(result, args.out, force=args.force, top=top)
    if args.json:
        write_stdout(json.dumps({"results": result.as_dicts(), "warnings": messages}, allow_nan=False) + "\n")
    else:
        write_stdout(format_table(scenario, result, top) + "\n")
    emit("sensitivity", messages)
    return 0
