"""Comparisons in one run: several scenario files and track classes side by side.

``railstoch analyze a.toml b.toml`` and ``railstoch sweep a.toml b.toml --vary
irregularity.spectrum=fra-1,fra-4,fra-6 …`` evaluate every combination of the scenario
files and the listed spectra (the *bases* of the comparison); the results carry which
base they belong to, and the figures overlay the bases.

A spectrum listed in ``--vary irregularity.spectrum`` replaces the scenario's own. The
FRA spectra need a longest wavelength λ0: the scenario's own if it has an FRA spectrum,
else :data:`FRA_LONGEST_WAVELENGTH`; the label of each base says which.
"""

from __future__ import annotations

import dataclasses
import json
import math

from .._errors import ParameterError, SpectrumError
from .._output import write_stdout
from .._validate import positive, shown
from ..analysis import analyze, result_warnings
from ..parameters import scenario_plausibility
from ..report import check_report_directory, write_comparison
from ..scenario import default_scenario, load_scenario
from ..spectra import FRA_OMEGA_C, get_spectrum, spectrum_names
from ._common import parse_speeds
from ._warnings import emit, quiet

#: Fields of ``--vary`` whose values are names, not numbers: each value is a base of the comparison.
CATEGORICAL = ("irregularity.spectrum",)

#: λ0 [m] of an FRA spectrum listed in ``--vary irregularity.spectrum`` for a scenario without an
#: FRA spectrum of its own: 300 m, the value of the template, near the upper end of the FRA
#: validity range (1.524–304.8 m).
FRA_LONGEST_WAVELENGTH = 300.0


@dataclasses.dataclass(frozen=True)
class Base:
    """One scenario of a comparison, with what tells it from the others."""

    scenario: object
    labels: dict  # {"scenario": path, "irregularity.spectrum": name}: only the keys that differ

    def label(self):
        return ", ".join(str(value) for value in self.labels.values()) or "base scenario"


def add_arguments(parser):
    """Several scenario files (positional) for a comparison."""
    parser.add_argument(
        "scenarios", nargs="*", metavar="SCENARIO",
        help="scenario TOML files (SI units); the embedded default scenario if none; several are "
             "compared in one run (overlaid figures)",
    )


def split_vary(items):
    """``(categorical, numeric)``: ``{field: names}`` of the categorical ``--vary`` items, and the others."""
    categorical, numeric = {}, []
    for item in items:
        name, sep, text = item.partition("=")
        if name.strip() not in CATEGORICAL:
            numeric.append(item)
            continue
        name = name.strip()
        if name in categorical:
            raise ParameterError(f"--vary {name} is given twice")
        names = [value.strip() for value in text.split(",") if value.strip()]
        if not sep or not names:
            raise ParameterError(f"--vary {name} needs spectrum names, e.g. {name}=fra-1,fra-4,fra-6; "
                                 f"valid names: {', '.join(spectrum_names())}")
        if len(set(names)) != len(names):
            raise ParameterError(f"--vary {name}: a name is given twice in {shown(text)}")
        categorical[name] = names
    return categorical, numeric


def _own_longest_wavelength(spectrum):
    """λ0 [m] of an FRA spectrum, from its denominator Ω0² Ωc² + (Ω0² + Ωc²) Ω² + Ω⁴; else None."""
    if not spectrum.name.startswith("fra-"):
        return None
    omega_0 = math.sqrt(spectrum.denominator[0]) / FRA_OMEGA_C
    return float(f"{2 * math.pi / omega_0:.12g}")  # the λ0 of the file, to the rounding of the round trip


def _with_spectrum(scenario, name):
    longest = _own_longest_wavelength(scenario.irregularity)
    wavelength = (longest or FRA_LONGEST_WAVELENGTH) if name.startswith("fra-") else None
    try:
        spectrum = get_spectrum(name, longest_wavelength=wavelength)
    except SpectrumError as exc:
        raise ParameterError(f"--vary irregularity.spectrum: {exc}") from None
    label = f"{name} (λ0 = {wavelength:g} [m])" if wavelength is not None else name
    return scenario.replace(irregularity=spectrum), label


def bases(paths, categorical, speeds=None):
    """The bases of a comparison: every scenario file with every listed spectrum (checked at
    ``speeds`` [m/s] instead of the file's, when a ``--speeds`` replaces them).

    Examples
    --------
    >>> [b.label() for b in bases([], {"irregularity.spectrum": ["german-low", "fra-4"]})]
    ['german-low', 'fra-4 (λ0 = 300 [m])']
    """
    scenarios = [load_scenario(path, speeds=speeds) for path in paths] if paths else [default_scenario()]
    spectra = categorical.get("irregularity.spectrum")
    out = []
    for scenario in scenarios:
        labels = {"scenario": scenario.source} if len(scenarios) > 1 else {}
        if spectra is None:
            out.append(Base(scenario, labels))
            continue
        for name in spectra:
            changed, label = _with_spectrum(scenario, name)
            out.append(Base(changed, {**labels, "irregularity.spectrum": label}))
    return out


def is_comparison(args):
    """True when ``analyze`` is given several scenario files or ``--vary irregularity.spectrum``."""
    return len(getattr(args, "scenarios", None) or ()) > 1 or bool(getattr(args, "vary", None))


def run_analyze_comparison(args, format_table):
    """``railstoch analyze a.toml b.toml [--vary irregularity.spectrum=…]``: one table (or one JSON
    entry) per scenario, and with ``--out`` the overlaid figures of :func:`~railstoch.report.write_comparison`."""
    categorical, numeric = split_vary(args.vary or [])
    if numeric:
        raise ParameterError(f"analyze compares scenarios and spectra only (--vary {', '.join(CATEGORICAL)}); "
                             f"vary {shown(numeric[0].partition('=')[0])} with railstoch sweep")
    speeds = parse_speeds(args.speeds) if args.speeds is not None else None
    the_bases = bases(args.scenarios, categorical, speeds)
    k = positive("k", args.k, "-")
    if args.out is not None:
        check_report_directory(args.out, force=args.force)  # fail before the computation, not after it
    method = getattr(args, "method", "auto")  # the route is chosen by the work (railstoch.analyze), not the syntax
    entries, messages = [], []
    for base in the_bases:
        chosen = speeds if speeds is not None else base.scenario.speeds
        with quiet(scenario_plausibility(base.scenario, chosen)):
            results = analyze(base.scenario, chosen, k=k, method=method)
        warnings = result_warnings(base.scenario, results)
        entries.append((base, results, warnings))
        messages += [f"{base.label()}: {message}" for message in warnings]
    if args.out is not None:
        write_comparison([(base.label(), base.scenario, results) for base, results, _ in entries], args.out,
                         force=args.force, psd_per="Hz" if args.hz else "rad")
    if args.json:
        document = {"scenarios": [
            {"label": base.label(), "scenario": base.scenario.source, "spectrum": base.scenario.irregularity.name,
             "results": [r.as_dict() for r in results], "warnings": warnings}
            for base, results, warnings in entries]}
        write_stdout(json.dumps(document, allow_nan=False) + "\n")
    else:
        write_stdout("\n\n".join(f"== {base.label()}\n{format_table(base.scenario, results)}"
                                 for base, results, _ in entries) + "\n")
    emit("analyze", messages)
    return 0
