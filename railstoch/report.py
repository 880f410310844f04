r"""Figures and a Markdown summary of an analysis, as written by ``railstoch analyze --out``.

Four figures, each a :class:`matplotlib.figure.Figure` (no pyplot state, any backend):

* :func:`spectrum_figure`: the track spectrum, spatial one-sided :math:`S(\Omega)`
  [m²/(rad/m)] against the wavenumber :math:`\Omega` [rad/m], with the wavelength
  :math:`\lambda = 2\pi/\Omega` [m] on a second axis;
* :func:`psd_figure`: the one-sided temporal PSDs of :math:`\tilde T` [N²/(rad/s)]
  and :math:`\tilde M` [(N m)²/(rad/s)] at each speed, by :func:`~railstoch.output_psd`
  on :func:`~railstoch.track_vehicle_system`. With rigid contact the PSD of
  :math:`\tilde T` is flat at high frequency: :math:`\tilde T` has a direct term in
  :math:`\ddot u`, which is white for an :math:`\Omega^{-4}` spectrum (its variance is
  infinite), so the flat tail is physics, not a numerical artefact;
* :func:`bode_figure`: the magnitude of the frequency responses
  :math:`u \to \tilde T` [N/m] and :math:`u \to \tilde M` [N m/m] of the vertical and
  drive models, drawn by python-control's own :func:`control.bode_plot`. With rigid
  contact the vertical model is driven by :math:`(u, \dot u, \ddot u)`, so
  :math:`G_{\tilde T u}(s) = G_u(s) + s\,G_{\dot u}(s) + s^2 G_{\ddot u}(s)`, an
  improper transfer function that has no state-space form: it is evaluated exactly on
  the frequency grid and plotted as a :class:`control.FrequencyResponseData`. These
  responses do not depend on the speed (only the track filter does);
* :func:`speed_figure`: :math:`\sigma_M` [N m] and the dynamic factor :math:`d` [-]
  against the speed [m/s].

:func:`summary_markdown` gives the results table with units and the full scenario it
came from; :func:`write_report` writes everything into a directory, all or nothing.
"""

from __future__ import annotations

import dataclasses
import math
import textwrap

import control as ct
import matplotlib as mpl
import numpy as np
from matplotlib.figure import Figure

from . import __version__
from ._errors import RailstochError
from ._output import check_output_directory, staged_directory
from ._validate import real_array, scenario_argument, shown
from .adhesion import speed_dependent
from .analysis import RESULT_UNITS, SpeedResult, result_warnings, route_summary
from .drive import drive_model
from .frequency import output_psd
from .parameters import check_speed
from .quantities import RESULT_HEADINGS, axis_label
from .scenario import SCHEMA
from .system import track_vehicle_system
from .vertical import vertical_model

__all__ = [
    "ReportError",
    "FIGURES",
    "bode_figure",
    "check_report_directory",
    "comparison_psd_figure",
    "comparison_speed_figure",
    "frequency_grid",
    "psd_figure",
    "variance_band",
    "spectrum_figure",
    "speed_figure",
    "summary_markdown",
    "write_comparison",
    "write_report",
]

#: File names written by :func:`write_report`, with what each shows.
FIGURES = {
    "spectrum.png": "track spectrum S(Ω), spatial, one-sided [m²/(rad/m)]",
    "psd.png": "one-sided PSDs of T̃ [N²/(rad/s)] and M̃ [(N m)²/(rad/s)] at each speed",
    "bode.png": "Bode magnitude of u → T̃ [N/m] and u → M̃ [N m/m]",
    "speed.png": "σ_M [N m] and dynamic factor d [-] against speed [m/s]",
}
SUMMARY = "summary.md"
#: What the loads are the loads of, said beside every table of them: the model is one wheelset.
LOADS_NOTE = ("T, σ_T and T0 are the force between the wheelset and the rails, both wheels together "
              "(T0 = the axle load); F_k is the tractive force of the wheelset, M the shaft torque of its drive")

_DPI = 110
#: Largest number of speeds whose PSD curves get a legend entry each.
_LEGEND_SPEEDS = 8


class ReportError(RailstochError):
    """The report cannot be written where it was asked for.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> with tempfile.TemporaryDirectory() as tmp:
    ...     check_report_directory(pathlib.Path(tmp) / "missing" / "out")  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    railstoch.report.ReportError: `--out` ...: the parent directory ... does not exist
    """


def _figure(nrows=1, *, height=4.2):
    fig = Figure(figsize=(7.5, height), dpi=_DPI, layout="constrained")
    axes = fig.subplots(nrows, 1, sharex=True, squeeze=False)[:, 0]
    return fig, axes


# -- frequency ranges ------------------------------------------------------------------------


def _spectrum_corners(spectrum):
    """Corner wavenumbers [rad/m] of a rational spectrum: roots of N and D in Ω²."""
    corners = []
    for coefficients in (spectrum.numerator, spectrum.denominator):
        c = np.trim_zeros(np.asarray(coefficients, dtype=float), "b")
        if c.size > 1:
            corners.extend(np.sqrt(np.abs(np.roots(c[::-1]))))
    corners = np.asarray(corners, dtype=float)
    return corners[np.isfinite(corners) & (corners > 0)]


def frequency_grid(poles, *, points_per_decade=100, below=30.0, above=30.0):
    r"""A logarithmic grid [rad/s] spanning the given poles with margins.

    Parameters
    ----------
    poles : array_like
        Poles [1/s]; their moduli set the range.
    points_per_decade : int
        Resolution. The half-power band of a resonance of damping ratio
        :math:`\zeta` is about :math:`2\zeta/\ln 10 = 0.87\zeta` decades wide, so the
        default spacing of 0.01 decade puts a point inside the band of every
        resonance with :math:`\zeta > 0.012`.
    below, above : float
        Factors below the slowest and above the fastest pole modulus.

    Examples
    --------
    >>> w = frequency_grid([-1.0, -100.0], points_per_decade=10, below=10, above=10)
    >>> float(w[0]), float(w[-1]), w.size
    (0.1, 1000.0, 41)
    """
    moduli = np.abs(np.asarray(poles, dtype=complex))
    moduli = moduli[np.isfinite(moduli) & (moduli > 0)]
    if moduli.size == 0:
        moduli = np.array([1.0])
    lo = math.log10(moduli.min() / below)
    hi = math.log10(moduli.max() * above)
    return np.logspace(lo, hi, int(round((hi - lo) * points_per_decade)) + 1)


# -- figures -------------------------------------------------------------------------------------


def spectrum_figure(spectrum):
    r"""The spatial one-sided track spectrum :math:`S(\Omega)` [m²/(rad/m)], log-log.

    Parameters
    ----------
    spectrum : RationalSpectrum

    Returns
    -------
    matplotlib.figure.Figure

    Examples
    --------
    >>> from railstoch import get_spectrum
    >>> fig = spectrum_figure(get_spectrum("german-high"))
    >>> fig.axes[0].get_ylabel()
    'S(Ω) [m²/(rad/m)]'
    """
    corners = _spectrum_corners(spectrum)
    if corners.size == 0:
        corners = np.array([1.0])
    wavenumber = np.logspace(math.log10(corners.min() / 30), math.log10(corners.max() * 100), 400)
    fig, (ax,) = _figure()
    ax.loglog(wavenumber, spectrum(wavenumber), color="C0", label=f"{spectrum.name}")
    ax.set_xlabel("wavenumber Ω [rad/m]")
    ax.set_ylabel("S(Ω) [m²/(rad/m)]")
    ax.set_title(f"Track spectrum {spectrum.name} (spatial, one-sided)")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(title=f"σ_u = {math.sqrt(spectrum.variance()) * 1e3:.3g} [mm]")
    wavelength = ax.secondary_xaxis(
        "top", functions=(lambda x: 2 * np.pi / np.maximum(x, 1e-300), lambda x: 2 * np.pi / np.maximum(x, 1e-300))
    )
    wavelength.set_xlabel("wavelength λ = 2π/Ω [m]")
    if spectrum.source:
        ax.text(0.01, 0.02, textwrap.fill(spectrum.source, 60), transform=ax.transAxes, fontsize=7,
                color="0.3", ha="left", va="bottom")
    return fig


def _speed_label(v):
    return f"v = {v:g} [m/s] ({v * 3.6:.4g} [km/h])"


#: Share of each finite variance left outside the drawn frequency range, at either end [-]:
#: the PSD axes span what carries 99.8 % of every finite variance, widened by :data:`_CROP_MARGIN`.
_CROP_TAIL = 1e-3
#: Factor the drawn range extends beyond that band at either end [-], so that the slopes that
#: lead into and out of it stay visible.
_CROP_MARGIN = 3.0


def variance_band(omega, psd, tail=_CROP_TAIL):
    r"""The frequencies between which a one-sided PSD carries all but ``tail`` of its variance
    at either end (cumulative trapezoidal integral on the grid).

    Parameters
    ----------
    omega : array_like
        Increasing frequency grid (any unit).
    psd : array_like
        One-sided PSD on the grid.
    tail : float
        Share left out at each end [-].

    Returns
    -------
    tuple of float or None
        ``(low, high)``, or ``None`` where the PSD has no finite, positive integral on the grid.

    Examples
    --------
    A first-order spectrum :math:`1/(1 + \omega^2)`, whose cumulative integral
    :math:`\arctan\omega` puts the quantile :math:`q` at :math:`\tan(q\pi/2)`:

    >>> w = np.logspace(-6, 6, 20001)
    >>> low, high = variance_band(w, 1 / (1 + w**2))
    >>> round(low / math.tan(1e-3 * math.pi / 2), 2), round(high / math.tan((1 - 1e-3) * math.pi / 2), 2)
    (1.0, 1.0)
    """
    omega = np.asarray(omega, float)
    psd = np.asarray(psd, float)
    if not np.all(np.isfinite(psd)):
        return None
    cumulative = np.concatenate([[0.0], np.cumsum(0.5 * (psd[1:] + psd[:-1]) * np.diff(omega))])
    total = cumulative[-1]
    if not total > 0:
        return None
    # A PSD that falls slower than 1/ω over the top decade of the grid (a white-noise part, as
    # T̃ with rigid contact) has no finite variance: the grid's end would decide its band.
    decade = np.searchsorted(omega, omega[-1] / 10.0)
    if decade < omega.size - 1 and psd[decade] > 0 and psd[-1] > 0.1 * psd[decade]:
        return None
    share = cumulative / total
    return (float(np.interp(tail, share, omega)), float(np.interp(1 - tail, share, omega)))


def psd_figure(scenario, speeds, *, per="rad"):
    r"""One-sided temporal PSDs of :math:`\tilde T` and :math:`\tilde M` at each speed.

    The frequency axis spans the band that carries all but 0.1 % of every finite
    variance at either end (:func:`variance_band`), widened by a factor 3 either way:
    the range that matters, not the decades of a grid around every pole.

    Parameters
    ----------
    scenario : Scenario
    speeds : sequence of float
        Running speeds [m/s].
    per : {"rad", "Hz"}
        Against the angular frequency :math:`\omega` [rad/s], PSDs per rad/s, or
        against the frequency :math:`f` [Hz], PSDs per Hz (:math:`2\pi` times larger).

    Returns
    -------
    matplotlib.figure.Figure
        Two log-log panels: :math:`S_{\tilde T}` [N²/(rad/s)] and
        :math:`S_{\tilde M}` [(N m)²/(rad/s)] against :math:`\omega` [rad/s] (or per Hz
        against :math:`f` [Hz]).

    Examples
    --------
    >>> from railstoch import default_scenario
    >>> fig = psd_figure(default_scenario(), [20.0])
    >>> [ax.get_ylabel() for ax in fig.axes]
    ['S_T(ω) [N²/(rad/s)]', 'S_M(ω) [(N m)²/(rad/s)]']
    >>> psd_figure(default_scenario(), [20.0], per="Hz").axes[1].get_xlabel()
    'frequency f [Hz]'
    """
    scenario_argument(scenario)
    if not isinstance(per, str) or per not in ("rad", "Hz"):
        raise ReportError(f"`per` must be 'rad' (ω [rad/s]) or 'Hz' (f [Hz]), got {shown(per)}")
    speeds = [check_speed("speeds", v) for v in real_array("speeds", speeds, "m/s")]
    systems = [track_vehicle_system(scenario, v, outputs=["T", "M"]) for v in speeds]
    omega = frequency_grid(np.concatenate([s.poles() for s in systems]))
    # Drawn against x = ω or f = ω/2π; a PSD per Hz is 2π times the one per rad/s.
    x, factor = (omega, 1.0) if per == "rad" else (omega / (2 * np.pi), 2 * np.pi)
    fig, (ax_t, ax_m) = _figure(2, height=6.4)
    # Up to _LEGEND_SPEEDS speeds get a legend; more get a colour scale (a colour bar).
    many = len(speeds) > _LEGEND_SPEEDS
    if many:
        norm = mpl.colors.Normalize(min(speeds), max(speeds))
        cmap = mpl.colormaps["viridis"]
        colors = [cmap(norm(v)) for v in speeds]
    else:
        colors = [f"C{i}" for i in range(len(speeds))]
    bands = []
    for v, system, color in zip(speeds, systems, colors):
        for ax, name in ((ax_t, "T"), (ax_m, "M")):
            psd = output_psd(system, name, omega, sides="one", per="rad") * factor
            ax.loglog(x, psd, color=color, label=_speed_label(v), lw=1.0 if many else 1.5)
            bands.append(variance_band(x, psd))
    _crop_to_variance((ax_t, ax_m), x, bands)
    contact = "rigid" if scenario.track.contact_stiffness is None else "Hertz"
    unit, variable = ("rad/s", "ω") if per == "rad" else ("Hz", "f")
    ax_t.set_ylabel(f"S_T({variable}) [N²/({unit})]" if per == "rad" else "S_T(f) [N²/Hz]")
    ax_m.set_ylabel(f"S_M({variable}) [(N m)²/({unit})]" if per == "rad" else "S_M(f) [(N m)²/Hz]")
    ax_m.set_xlabel("angular frequency ω [rad/s]" if per == "rad" else "frequency f [Hz]")
    ax_t.set_title(f"Wheelset–rail force fluctuation T̃ (both wheels), one-sided ({contact} contact)")
    ax_m.set_title("Shaft-torque fluctuation M̃, one-sided")
    # The note only where T̃ really has a white-noise part (a direct term from w).
    white = any(np.any(np.asarray(sys_.D)[sys_.output_labels.index("T")] != 0) for sys_ in systems)
    if white:
        ax_t.text(0.99, 0.04, f"flat tail: T̃ ∝ ü at high {variable}, white for an Ω⁻⁴ spectrum (σ_T = ∞)",
                  transform=ax_t.transAxes, ha="right", va="bottom", fontsize=7.5, color="0.3")
    for ax in (ax_t, ax_m):
        ax.grid(True, which="both", alpha=0.3)
        if not many:
            ax.legend(fontsize=8)
    if many:
        bar = fig.colorbar(mpl.cm.ScalarMappable(norm=norm, cmap=cmap), ax=[ax_t, ax_m], shrink=0.8)
        bar.set_label(axis_label("speed"))
    fig.suptitle(f"Output PSDs, spectrum {scenario.irregularity.name}; axis cropped to the band carrying "
                 f"{100 * (1 - 2 * _CROP_TAIL):g} % of each finite variance", fontsize="medium")
    return fig


#: Lowest PSD drawn, relative to the largest in the drawn range [-].
_Y_DECADES = 1e-8


def _crop_to_variance(axes, x, bands):
    """Horizontal limits of the (shared-x) ``axes``: the union of the variance ``bands`` (None
    where a curve has none), widened by :data:`_CROP_MARGIN`; vertical limits to fit."""
    bands = [b for b in bands if b is not None]
    if bands:
        axes[-1].set_xlim(max(x[0], min(b[0] for b in bands) / _CROP_MARGIN),
                          min(x[-1], max(b[1] for b in bands) * _CROP_MARGIN))
        for ax in axes:
            ax.autoscale(axis="y")  # to the curves within the drawn range
            _fit_y_to_xlim(ax)


def _fit_y_to_xlim(ax):
    """Vertical limits from the parts of the curves inside the horizontal limits (log axes)."""
    lo, hi = ax.get_xlim()
    values = []
    for line in ax.get_lines():
        xd, yd = (np.asarray(d, float) for d in line.get_data())
        inside = (xd >= lo) & (xd <= hi) & np.isfinite(yd) & (yd > 0)
        values.append(yd[inside])
    values = np.concatenate(values) if values else np.empty(0)
    if values.size:
        # Eight decades below the peak: what lies lower carries no visible share of a variance.
        ax.set_ylim(max(values.min(), values.max() * _Y_DECADES) / 2, values.max() * 2)


def _bode_speed(scenario):
    """The speed [m/s] of the Bode figure's drive: ``None`` for the paper's law (no speed enters),
    the scenario's first speed for a law whose linearisation depends on it."""
    return float(scenario.speeds[0]) if speed_dependent(scenario.adhesion) else None


def _vertical_drive_response(scenario, omega):
    """Frequency responses u → T̃ [N/m] and u → M̃ [N m/m] on ``omega`` [rad/s]."""
    vertical = vertical_model(scenario.vehicle, scenario.track)
    drive = drive_model(scenario.drive, scenario.adhesion, scenario.vehicle.wheel_radius, speed=_bode_speed(scenario))
    s = 1j * omega
    # Each input of the vertical model is a derivative of u: u ↦ 1, du ↦ s, ddu ↦ s².
    derivative = {"u": np.ones_like(s), "du": s, "ddu": s**2}
    g_vertical = ct.frequency_response(vertical, omega).complex  # (outputs, inputs, omega)
    t_row = vertical.output_labels.index("T")
    g_t = sum(g_vertical[t_row, j] * derivative[name] for j, name in enumerate(vertical.input_labels))
    m_row = drive.output_labels.index("M")
    g_m = ct.frequency_response(drive, omega).complex[m_row, drive.input_labels.index("T")] * g_t
    return ct.FrequencyResponseData(
        np.stack([g_t, g_m])[:, None, :], omega, inputs=["u"], outputs=["T", "M"], name="u→(T, M)"
    )


def bode_figure(scenario):
    r"""Bode magnitude of :math:`u \to \tilde T` [N/m] and :math:`u \to \tilde M` [N m/m].

    Drawn by :func:`control.bode_plot` from a :class:`control.FrequencyResponseData`
    of the vertical and drive models (see the module notes for the rigid-contact
    case).

    Parameters
    ----------
    scenario : Scenario

    Returns
    -------
    matplotlib.figure.Figure

    Examples
    --------
    >>> from railstoch import default_scenario
    >>> fig = bode_figure(default_scenario())
    >>> [ax.get_ylabel() for ax in fig.axes]
    ['|T̃/u| [N/m]', '|M̃/u| [N m/m]']
    """
    scenario_argument(scenario)
    poles = np.concatenate([
        vertical_model(scenario.vehicle, scenario.track).poles(),
        drive_model(scenario.drive, scenario.adhesion, scenario.vehicle.wheel_radius, speed=_bode_speed(scenario)).poles(),
    ])
    omega = frequency_grid(poles, below=100.0, above=30.0)
    response = _vertical_drive_response(scenario, omega)
    fig, axes = _figure(2, height=6.0)
    contact = "rigid" if scenario.track.contact_stiffness is None else "Hertz"
    plot = ct.bode_plot(response, ax=axes.reshape(2, 1), plot_phase=False, dB=False, Hz=False)
    plot.set_plot_title(f"Bode magnitude of u → T̃ and u → M̃, vertical + drive model ({contact} contact)")
    speed = _bode_speed(scenario)
    axes[0].set_title("from the rail unevenness u [m] (independent of the speed)" if speed is None else
                      f"from the rail unevenness u [m], the creep law linearised at {speed:g} m/s", fontsize=9)
    axes[0].set_ylabel("|T̃/u| [N/m]")
    axes[1].set_ylabel("|M̃/u| [N m/m]")
    axes[1].set_xlabel("angular frequency ω [rad/s]")
    for ax in axes:
        ax.grid(True, which="both", alpha=0.3)
    return fig


def speed_figure(results):
    r"""Standard deviation :math:`\sigma_M` [N m] and dynamic factor :math:`d` [-] against speed.

    Parameters
    ----------
    results : sequence of SpeedResult

    Returns
    -------
    matplotlib.figure.Figure

    Examples
    --------
    >>> from railstoch import analyze, default_scenario
    >>> fig = speed_figure(analyze(default_scenario(), [10.0, 20.0]))
    >>> [ax.get_ylabel() for ax in fig.axes]
    ['σ_M [N m]', 'd = 1 + 3σ_M/M0 [-]']
    """
    speeds = np.array([r.speed for r in results])
    sigma = np.array([r.sigma_M for r in results])
    factor = np.array([r.dynamic_factor for r in results])
    k = results[0].k if results else 3.0
    fig, (ax_s, ax_d) = _figure(2, height=5.6)
    ax_s.plot(speeds, sigma, "o-", color="C0")
    ax_d.plot(speeds, factor, "s-", color="C3")
    ax_s.set_ylabel(axis_label("sigma_M"))
    ax_d.set_ylabel(f"d = 1 + {k:g}σ_M/M0 [-]")
    ax_d.set_xlabel(axis_label("speed"))
    if results:
        ax_s.set_title(f"Shaft-torque fluctuation, M0 = {results[0].mean_shaft_torque:.6g} [N m]")
    ax_d.set_title(f"Dynamic factor (level M0 + {k:g}σ_M)")
    kmh = ax_s.secondary_xaxis("top", functions=(lambda v: v * 3.6, lambda v: v / 3.6))
    kmh.set_xlabel("speed [km/h]")
    ax_s.set_ylim(bottom=0.0)  # a standard deviation: the axis starts at 0
    for ax in (ax_s, ax_d):
        ax.grid(True, alpha=0.3)
    return fig


# -- summary -------------------------------------------------------------------------------------

def _format(value):
    if value is None:
        return "—"
    if isinstance(value, float):
        return "∞" if math.isinf(value) else f"{value:.6g}"
    return str(value)


def _scenario_rows(scenario):
    units = {section: {key.rstrip("?"): unit for key, unit in keys.items()} for section, keys in SCHEMA.items()}
    rows = []
    for section in ("vehicle", "track", "drive", "adhesion"):
        obj = getattr(scenario, section)
        for field in dataclasses.fields(obj):
            value = getattr(obj, field.name)
            if value is None and section == "adhesion":
                continue  # a parameter of another adhesion law, or no creep relaxation
            shown = ("none (rigid contact)" if value is None else value if isinstance(value, str)
                     else _format(float(value)))
            rows.append((section, field.name, shown, units.get(section, {}).get(field.name, "")))
    return rows


def summary_markdown(scenario, results, *, figures=FIGURES):
    """The results table with units and the scenario it came from, as Markdown.

    Parameters
    ----------
    scenario : Scenario
    results : sequence of SpeedResult
    figures : dict of str to str
        Figure files to list, with their descriptions.

    Returns
    -------
    str

    Examples
    --------
    >>> from railstoch import analyze, default_scenario
    >>> sc = default_scenario()
    >>> text = summary_markdown(sc, analyze(sc, [20.0]))
    >>> text.splitlines()[0]
    '# railstoch analysis of `<default>`'
    >>> "| speed v [m/s] |" in text
    True
    """
    spectrum = scenario_argument(scenario).irregularity
    contact = "rigid" if scenario.track.contact_stiffness is None else "Hertz"
    lines = [
        f"# railstoch analysis of `{scenario.source}`",
        "",
        f"railstoch {__version__}; stationary covariances of the track-filter → vertical → drive model; "
        f"{contact} wheel–rail contact; spectrum `{spectrum.name}`; "
        f"M0 = {scenario.mean_shaft_torque:.6g} [N m].",
        "",
        *([f"Numerical {route_summary(results)}.", ""] if results else []),
        "## Results",
        "",
    ]
    keys = list(RESULT_UNITS)
    lines.append("| " + " | ".join(f"{RESULT_HEADINGS[k]} [{RESULT_UNITS[k]}]" for k in keys) + " |")
    lines.append("|" + "|".join("---:" for _ in keys) + "|")
    for r in results:
        row = dataclasses.asdict(r)
        lines.append("| " + " | ".join(_format(row[k]) for k in keys) + " |")
    lines.append("")
    k = results[0].k if results else 3.0
    lines.append(f"k = {k:g}: d = 1 + kσ_M/M0 (eq. 30); ν⁺ is the Rice rate of up-crossings of M0 + kσ_M. "
                 f"{LOADS_NOTE}.")
    if any(math.isinf(r.sigma_T) for r in results):
        lines.append("")
        lines.append("σ_T, σ_Fk = ∞: with rigid contact the wheelset–rail force has a white-noise component "
                     "(set `track.contact_stiffness` [N/m] for a Hertz contact).")
    messages = result_warnings(scenario, results)
    if messages:
        lines += ["", "## Warnings", ""]
        lines += [f"- {message}" for message in messages]
    lines += [
        "",
        "## Scenario",
        "",
        f"Source: `{scenario.source}`",
        "",
        f"Irregularity spectrum: `{spectrum.name}`" + (f" ({spectrum.source})" if spectrum.source else ""),
        "",
        f"- numerator coefficients (ascending powers of Ω²): {', '.join(f'{c:.6g}' for c in spectrum.numerator)}",
        f"- denominator coefficients (ascending powers of Ω²): {', '.join(f'{c:.6g}' for c in spectrum.denominator)}",
        f"- σ_u = {math.sqrt(spectrum.variance()):.6g} [m]",
        "",
        "| section | key | value | unit |",
        "|---|---|---:|---|",
    ]
    for section, key, value, unit in _scenario_rows(scenario):
        lines.append(f"| {section} | `{key}` | {value} | [{unit}] |")
    lines.append(f"| analysis | `speeds` | {', '.join(f'{v:g}' for v in scenario.speeds)} | [m/s] |")
    if results and tuple(r.speed for r in results) != tuple(scenario.speeds):
        lines.append("")
        lines.append(f"Speeds analysed (command line): {', '.join(f'{r.speed:g}' for r in results)} [m/s].")
    if figures:
        lines += ["", "## Figures"]
        for name, text in figures.items():
            lines += ["", f"![{text}]({name})", "", f"`{name}`: {text}"]
    lines.append("")
    return "\n".join(lines)


# -- writing -------------------------------------------------------------------------------------


def check_report_directory(directory, *, force=False):
    """Check that a report can be written to ``directory``; return it as a Path.

    Raises
    ------
    ReportError
        If ``directory`` exists but is not a directory, is a non-empty directory and
        ``force`` is false, or its parent does not exist.

    Examples
    --------
    >>> check_report_directory("report-out").name
    'report-out'
    """
    return check_output_directory(directory, force=force, error=ReportError)


def write_report(scenario, results, directory, *, force=False, psd_per="rad"):
    """Write the four figures and ``summary.md`` into ``directory``, all or nothing.

    Everything is first written into a temporary directory next to ``directory``
    and moved into place at the end; on any error nothing is left behind. An
    existing non-empty ``directory`` is refused unless ``force`` is true, and then
    replaced as a whole.

    Parameters
    ----------
    scenario : Scenario
    results : sequence of SpeedResult
        From :func:`~railstoch.analyze`; their speeds are those plotted.
    directory : str or path-like
        Target directory; its parent must exist.
    force : bool
        Replace an existing non-empty ``directory`` (one holding files only).
    psd_per : {"rad", "Hz"}
        The PSD figure against ω [rad/s] per rad/s, or against f [Hz] per Hz
        (:func:`psd_figure`).

    Returns
    -------
    list of pathlib.Path
        The files written.

    Raises
    ------
    ReportError
        If ``directory`` is an existing file, its parent does not exist, or writing fails.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> from railstoch import analyze, default_scenario
    >>> sc = default_scenario()
    >>> with tempfile.TemporaryDirectory() as tmp:
    ...     paths = write_report(sc, analyze(sc, [20.0]), pathlib.Path(tmp) / "out")
    ...     sorted(p.name for p in paths)
    ['bode.png', 'psd.png', 'spectrum.png', 'speed.png', 'summary.md']
    """
    scenario_argument(scenario)
    target = check_report_directory(directory, force=force)
    if not results:
        raise ReportError("no results to report (no speeds)")
    speeds = [r.speed for r in results]
    with staged_directory(target, force=force, error=ReportError) as staging:
        figures = {
            "spectrum.png": spectrum_figure(scenario.irregularity),
            "psd.png": psd_figure(scenario, speeds, per=psd_per),
            "bode.png": bode_figure(scenario),
            "speed.png": speed_figure(results),
        }
        for name, fig in figures.items():
            fig.savefig(staging / name)
        (staging / SUMMARY).write_text(summary_markdown(scenario, results), encoding="utf-8")
        names = [*figures, SUMMARY]
    return [target / name for name in names]


# -- comparisons -----------------------------------------------------------------------------------

#: File names written by :func:`write_comparison`, with what each shows.
COMPARISON_FIGURES = {
    "speed.png": "σ_M [N m] and dynamic factor d [-] against speed [m/s], every scenario overlaid",
    "psd.png": "one-sided PSDs of T̃ and M̃ of every scenario at its highest speed, overlaid",
}


def _entries(entries, size, form, results_at=None):
    """``entries`` as a list of ``size``-tuples (results of analyze() at ``results_at``), or a
    one-line :class:`ReportError` naming their form."""
    if not isinstance(entries, (list, tuple)) or not entries or not all(
            isinstance(entry, (list, tuple)) and len(entry) == size for entry in entries):
        raise ReportError(f"`entries` must be a non-empty list of {form}, got {shown(entries)}")
    for entry in entries if results_at is not None else ():
        results = entry[results_at]
        if not isinstance(results, (list, tuple)) or not all(isinstance(r, SpeedResult) for r in results):
            raise ReportError(f"`entries` must be a non-empty list of {form} (the results of analyze()), "
                              f"got {shown(results)}")
    return list(entries)


def _overlay_style(number, marker=False):
    """Colour, line style and marker of curve ``number`` of an overlay: curves that coincide
    (two scenarios with the same result) stay distinguishable."""
    style = dict(color=f"C{number % 10}", linestyle=("-", "--", ":", "-.")[number % 4])
    if marker:
        style.update(marker="osv^D"[number % 5], markersize=5, fillstyle="none")
    return style


def comparison_speed_figure(entries):
    r"""σ_M [N m] and the dynamic factor d [-] against speed, several scenarios overlaid.

    Parameters
    ----------
    entries : sequence of (str, sequence of SpeedResult)
        A label and the results of :func:`~railstoch.analyze` for each scenario.

    Returns
    -------
    matplotlib.figure.Figure

    Examples
    --------
    >>> from railstoch import analyze, default_scenario, get_spectrum
    >>> sc = default_scenario()
    >>> low = sc.replace(irregularity=get_spectrum("german-low"))
    >>> fig = comparison_speed_figure([("high", analyze(sc, [10.0, 20.0])), ("low", analyze(low, [10.0, 20.0]))])
    >>> [ax.get_ylabel() for ax in fig.axes[:2]], len(fig.legends[0].get_texts())
    (['σ_M [N m]', 'd = 1 + 3σ_M/M0 [-]'], 2)
    """
    entries = _entries(entries, 2, "(label, list of SpeedResult)", results_at=1)
    fig, (ax_s, ax_d) = _figure(2, height=5.6 + 0.2 * -(-len(entries) // 2))
    k = 3.0
    for number, (label, results) in enumerate(entries):
        speeds = [r.speed for r in results]
        k = results[0].k if results else k
        style = _overlay_style(number, marker=True)
        ax_s.plot(speeds, [r.sigma_M for r in results], label=label, **style)
        ax_d.plot(speeds, [r.dynamic_factor for r in results], **style)
    ax_s.set_ylabel(axis_label("sigma_M"))
    ax_d.set_ylabel(f"d = 1 + {k:g}σ_M/M0 [-]")
    ax_d.set_xlabel(axis_label("speed"))
    ax_s.set_title("Shaft-torque fluctuation")
    ax_d.set_title(f"Dynamic factor (level M0 + {k:g}σ_M)")
    ax_s.set_ylim(bottom=0.0)
    for ax in (ax_s, ax_d):
        ax.grid(True, alpha=0.3)
    # below the axes, never over the curves
    fig.legend(loc="outside lower center", ncols=2, fontsize="small", frameon=False)
    return fig


def comparison_psd_figure(entries, *, per="rad"):
    r"""One-sided PSDs of :math:`\tilde T` and :math:`\tilde M`, several scenarios overlaid.

    Parameters
    ----------
    entries : sequence of (str, Scenario, float)
        A label, the scenario and the speed [m/s] of each curve.
    per : {"rad", "Hz"}
        As for :func:`psd_figure`.

    Returns
    -------
    matplotlib.figure.Figure
        Cropped like :func:`psd_figure` to the band carrying the variances.

    Examples
    --------
    >>> from railstoch import default_scenario, get_spectrum
    >>> sc = default_scenario()
    >>> low = sc.replace(irregularity=get_spectrum("german-low"))
    >>> fig = comparison_psd_figure([("high", sc, 20.0), ("low", low, 20.0)])
    >>> fig.axes[1].get_ylabel(), len(fig.legends[0].get_texts())
    ('S_M(ω) [(N m)²/(rad/s)]', 2)
    """
    if not isinstance(per, str) or per not in ("rad", "Hz"):
        raise ReportError(f"`per` must be 'rad' (ω [rad/s]) or 'Hz' (f [Hz]), got {shown(per)}")
    entries = _entries(entries, 3, "(label, scenario, speed [m/s])")
    systems = [track_vehicle_system(scenario_argument(sc), check_speed("speed", v), outputs=["T", "M"])
               for _, sc, v in entries]
    omega = frequency_grid(np.concatenate([s.poles() for s in systems]))
    x, factor = (omega, 1.0) if per == "rad" else (omega / (2 * np.pi), 2 * np.pi)
    fig, (ax_t, ax_m) = _figure(2, height=6.4 + 0.2 * -(-len(entries) // 2))
    bands = []
    for number, ((label, _, v), system) in enumerate(zip(entries, systems)):
        style = _overlay_style(number)
        for ax, name in ((ax_t, "T"), (ax_m, "M")):
            psd = output_psd(system, name, omega, sides="one", per="rad") * factor
            ax.loglog(x, psd, label=f"{label}, v = {v:g} [m/s]" if ax is ax_t else None, **style)
            bands.append(variance_band(x, psd))
    _crop_to_variance((ax_t, ax_m), x, bands)
    unit = "rad/s" if per == "rad" else "Hz"
    variable = "ω" if per == "rad" else "f"
    ax_t.set_ylabel(f"S_T({variable}) [N²/({unit})]" if per == "rad" else "S_T(f) [N²/Hz]")
    ax_m.set_ylabel(f"S_M({variable}) [(N m)²/({unit})]" if per == "rad" else "S_M(f) [(N m)²/Hz]")
    ax_m.set_xlabel("angular frequency ω [rad/s]" if per == "rad" else "frequency f [Hz]")
    ax_t.set_title("Wheelset–rail force fluctuation T̃ (both wheels), one-sided")
    ax_m.set_title("Shaft-torque fluctuation M̃, one-sided")
    for ax in (ax_t, ax_m):
        ax.grid(True, which="both", alpha=0.3)
    fig.legend(loc="outside lower center", ncols=2, fontsize="small", frameon=False)
    return fig


def write_comparison(entries, directory, *, force=False, psd_per="rad"):
    """Write the overlaid figures and a ``summary.md`` of several analyses, all or nothing.

    Parameters
    ----------
    entries : sequence of (str, Scenario, sequence of SpeedResult)
        A label, the scenario and its results for each scenario compared.
    directory : str or path-like
        Target directory, as for :func:`write_report`.
    force : bool
        Replace an existing non-empty ``directory``.
    psd_per : {"rad", "Hz"}
        As for :func:`psd_figure`.

    Returns
    -------
    list of pathlib.Path

    Examples
    --------
    >>> import tempfile, pathlib
    >>> from railstoch import analyze, default_scenario, get_spectrum
    >>> sc = default_scenario()
    >>> low = sc.replace(irregularity=get_spectrum("german-low"))
    >>> with tempfile.TemporaryDirectory() as tmp:
    ...     paths = write_comparison([("high", sc, analyze(sc, [20.0])), ("low", low, analyze(low, [20.0]))],
    ...                              pathlib.Path(tmp) / "out")
    ...     sorted(p.name for p in paths)
    ['psd.png', 'speed.png', 'summary.md']
    """
    target = check_report_directory(directory, force=force)
    entries = [(label, scenario_argument(sc), list(results))
               for label, sc, results in _entries(entries, 3, "(label, scenario, list of SpeedResult)", results_at=2)]
    if not entries or any(not results for _, _, results in entries):
        raise ReportError("no results to report (no scenarios or no speeds)")
    lines = [f"# railstoch comparison of {len(entries)} scenarios", "", LOADS_NOTE + ".", ""]
    for name, text in COMPARISON_FIGURES.items():
        lines += [f"![{text}]({name})", "", f"`{name}`: {text}", ""]
    for label, scenario, results in entries:
        part = summary_markdown(scenario, results, figures={})
        # each scenario's summary one heading level down
        lines += [f"## {label}", ""] + ["#" + line if line.startswith("#") else line for line in part.splitlines()[1:]]
    with staged_directory(target, force=force, error=ReportError) as staging:
        figures = {
            "speed.png": comparison_speed_figure([(label, results) for label, _, results in entries]),
            "psd.png": comparison_psd_figure([(label, sc, results[-1].speed) for label, sc, results in entries],
                                             per=psd_per),
        }
        for name, fig in figures.items():
            fig.savefig(staging / name)
        (staging / SUMMARY).write_text("\n".join(lines) + "\n", encoding="utf-8")
        names = [*figures, SUMMARY]
    return [target / name for name in names]
