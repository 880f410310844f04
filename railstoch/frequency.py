r"""The frequency-domain route: output PSDs and variances by quadrature.

Two independent evaluations of the PSD of an output are provided:

* :func:`output_psd` from the frequency response :math:`G(i\omega)` of any
  state-space system driven by the unit-intensity white noise ``w``:
  two-sided :math:`|G|^2/(2\pi)` per [rad/s], one-sided :math:`|G|^2/\pi`.
* :func:`paper_psd`, the paper's route (eqs. 11–15, 23–25, 28): the temporal track
  spectrum :math:`g_{uu}` straight from its formula (no shaping filter), the frequency
  functions :math:`H(i\omega)` and :math:`\chi(i\omega)` of the vertical and torsional
  second-order models (eqs. 13, 24, no state-space form), chained through
  :math:`\tilde T`. Because the excitation is scalar, the spectral-density matrices of
  eqs. (10), (12), (23), (25) are of rank one and eqs. (15) and (28) reduce to
  :math:`g_{yy} = |G_{y\tilde T}|^2\,|G_{\tilde T u}|^2\,g_{uu}`.

:func:`variance_by_quadrature` integrates a one-sided PSD over
:math:`[0, \infty)` adaptively, splitting the axis at the natural frequencies and
the half-power band edges of the poles, so that sharp resonances are resolved. The
paper's eq. (29), :math:`\sigma^2 = 2\int_0^\infty g\,d\omega`, holds for its two-sided
:math:`g`; here the one-sided PSD is integrated once.
"""

from __future__ import annotations

import math
import warnings

import numpy as np
import scipy.integrate
import scipy.linalg

from ._errors import SignalError, SpectrumError
from .covariance import check_stability
from .mechanics import frequency_response

__all__ = [
    "output_psd",
    "output_variance_by_quadrature",
    "paper_psd",
    "quadrature_breakpoints",
    "variance_by_quadrature",
]


def _to_rad(frequency, per):
    if per == "rad":
        return np.asarray(frequency, dtype=float), 1.0
    if per == "cycle":
        return 2 * math.pi * np.asarray(frequency, dtype=float), 2 * math.pi
    raise SpectrumError(f"`per` must be 'rad' or 'cycle', got {per!r}")


def _sides_factor(sides):
    if sides == "one":
        return 2.0
    if sides == "two":
        return 1.0
    raise SpectrumError(f"`sides` must be 'one' or 'two', got {sides!r}")


def _state_space_response(system, output, omega):
    labels = list(system.output_labels)
    if output not in labels:
        raise SignalError(f"{system.name} has no output {output!r}; outputs are {', '.join(labels)}")
    i = labels.index(output)
    a = np.asarray(system.A, float)
    # A diagonal similarity (balancing) leaves G unchanged and evens out the state scales.
    _, (scale, _) = scipy.linalg.matrix_balance(a, permute=False, separate=True)
    a = a * scale[None, :] / scale[:, None]
    b = np.asarray(system.B, float) / scale[:, None]
    c = np.asarray(system.C, float)[i] * scale
    d = np.asarray(system.D, float)[i]
    n = a.shape[0]
    omega = np.atleast_1d(omega)
    lhs = 1j * omega[:, None, None] * np.eye(n) - a
    x = np.linalg.solve(lhs, np.broadcast_to(b, (omega.size, *b.shape)))
    return np.einsum("j,wjk->wk", c, x) + d  # (n_omega, n_inputs)


def output_psd(system, output, frequency, *, sides, per, noise_intensity=1.0):
    r"""Temporal PSD of a named output of a system driven by white noise ``w``.

    Parameters
    ----------
    system : control.StateSpace
        Driven by white noise of intensity ``noise_intensity`` at every input.
    output : str
        Output name.
    frequency : array_like
        :math:`\omega` [rad/s] (``per="rad"``) or :math:`f` [Hz] (``per="cycle"``).
    sides : {"one", "two"}
    per : {"rad", "cycle"}
    noise_intensity : float
        :math:`W` of :math:`E[w(t)w(s)] = W\delta(t-s)`.

    Returns
    -------
    ndarray
        PSD in [unit²/(rad/s)] or [unit²/Hz].

    Examples
    --------
    First-order filter :math:`G(s) = 1/(s + 2)` driven by unit white noise: one-sided
    :math:`|G|^2/\pi`, twice the two-sided value, and :math:`2\pi` times more per Hz:

    >>> import control as ct
    >>> sys = ct.ss([[-2.0]], [[1.0]], [[1.0]], [[0.0]], inputs=["w"], outputs=["x"])
    >>> one = float(output_psd(sys, "x", 0.0, sides="one", per="rad"))
    >>> two = float(output_psd(sys, "x", 0.0, sides="two", per="rad"))
    >>> hz = float(output_psd(sys, "x", 0.0, sides="one", per="cycle"))
    >>> round(one * math.pi, 12), round(one / two, 12), round(hz / one / (2 * math.pi), 12)
    (0.25, 2.0, 1.0)
    """
    omega, jacobian = _to_rad(frequency, per)
    g = _state_space_response(system, output, np.abs(omega).ravel())
    value = np.sum(np.abs(g) ** 2, axis=1) * noise_intensity / (2 * math.pi)
    return (value * _sides_factor(sides) * jacobian).reshape(np.shape(omega))


def paper_psd(scenario, speed, output, frequency, *, sides, per):
    r"""PSD of ``output`` by the paper's frequency-domain route, without state space.

    Parameters
    ----------
    scenario : Scenario
    speed : float
        Running speed [m/s].
    output : str
        An output of the vertical model (``T``, ``z``, …) or of the drive model
        (``M``, ``F_k``, …).
    frequency : array_like
        [rad/s] or [Hz] as ``per`` says.
    sides, per : str
        The convention, as in :func:`output_psd`.

    Examples
    --------
    The paper's route agrees with the state-space route:

    >>> from railstoch import default_scenario, track_vehicle_system
    >>> sc = default_scenario()
    >>> w = np.array([5.0, 50.0, 500.0])
    >>> a = paper_psd(sc, 20.0, "M", w, sides="one", per="rad")
    >>> b = output_psd(track_vehicle_system(sc, 20.0), "M", w, sides="one", per="rad")
    >>> bool(np.allclose(a, b, rtol=1e-8))
    True
    """
    from .drive import drive_mechanics
    from .vertical import vertical_mechanics

    omega, jacobian = _to_rad(frequency, per)
    w = np.abs(omega).ravel()
    vertical = vertical_mechanics(scenario.vehicle, scenario.track)
    drive = drive_mechanics(scenario.drive, scenario.adhesion, scenario.vehicle.wheel_radius)
    derivative = {"u": lambda s: np.ones_like(s), "du": lambda s: s, "ddu": lambda s: s**2}
    s = 1j * w
    excitation = np.stack([derivative[name](s) for name in vertical.inputs], axis=1)  # (n_w, n_in)
    g_vertical = np.einsum("wok,wk->wo", frequency_response(vertical, w), excitation)
    vertical_outputs = [o.name for o in vertical.outputs]
    drive_outputs = [o.name for o in drive.outputs]
    if output in vertical_outputs:
        g = g_vertical[:, vertical_outputs.index(output)]
    elif output in drive_outputs:
        g_t = g_vertical[:, vertical_outputs.index("T")]
        g = frequency_response(drive, w)[:, drive_outputs.index(output), 0] * g_t
    else:
        raise SignalError(f"no output {output!r}; outputs are {', '.join(vertical_outputs + drive_outputs)}")
    g_uu = scenario.irregularity.psd(w, domain="temporal", sides="one", per="rad", speed=speed)
    value = np.abs(g) ** 2 * g_uu  # one-sided per rad/s
    return (value * jacobian * _sides_factor(sides) / 2).reshape(np.shape(omega))


def quadrature_breakpoints(poles):
    r"""Natural frequencies and half-power band edges [rad/s] of the given poles.

    Examples
    --------
    A pole pair :math:`-1 \pm 10i`: the band edges 9 and 11, the damped frequency 10 and
    the natural frequency :math:`\sqrt{101}` [rad/s]:

    >>> [round(float(x), 6) for x in quadrature_breakpoints([-1.0 + 10.0j, -1.0 - 10.0j])]
    [9.0, 10.0, 10.049876, 11.0]
    """
    poles = np.asarray(poles, dtype=complex)
    points = [np.abs(poles), np.abs(poles.imag), np.abs(poles.imag) + np.abs(poles.real),
              np.abs(np.abs(poles.imag) - np.abs(poles.real))]
    points = np.unique(np.concatenate(points))
    return points[points > 0]


def variance_by_quadrature(psd, breakpoints=(), *, rtol=1e-10):
    r"""Integrate a one-sided PSD per [rad/s] over :math:`[0, \infty)`.

    The axis is split at ``breakpoints``; each piece is integrated adaptively
    (QUADPACK), the last one, to infinity, after the usual transformation. A coarse
    first pass estimates the total so that pieces that contribute little are not
    driven to a relative accuracy below their rounding error: the absolute
    tolerance of each piece is ``rtol`` times that estimate, divided by the number of
    pieces.

    Parameters
    ----------
    psd : callable
        :math:`S(\omega)`, one-sided per [rad/s], taking an array of :math:`\omega`.
    breakpoints : sequence of float
        Frequencies [rad/s] at which to split the axis (resonances).
    rtol : float
        Relative accuracy requested of the total.

    Returns
    -------
    float
        :math:`\int_0^\infty S\,d\omega`.

    Examples
    --------
    >>> round(variance_by_quadrature(lambda w: 1 / (1 + w**2), [1.0]) / (math.pi / 2), 10)
    1.0
    """
    edges = np.unique(np.asarray([b for b in breakpoints if b > 0], dtype=float))
    pieces = list(zip(np.concatenate([[0.0], edges]), np.concatenate([edges, [np.inf]])))
    scalar = lambda x: float(np.asarray(psd(np.array([x]))).ravel()[0])  # noqa: E731

    def integrate(epsabs, epsrel):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", scipy.integrate.IntegrationWarning)
            results = [scipy.integrate.quad(scalar, lo, hi, epsabs=epsabs, epsrel=epsrel, limit=400)
                       for lo, hi in pieces]
        return sum(r[0] for r in results), sum(r[1] for r in results)

    estimate, _ = integrate(0.0, 1e-6)
    total, error = integrate(rtol * abs(estimate) / len(pieces), rtol)
    if not error <= 10 * rtol * abs(total):
        warnings.warn(
            f"quadrature reached a relative accuracy of {error / abs(total):.1e} only, asked {rtol:.0e}",
            RuntimeWarning,
            stacklevel=2,
        )
    return total


def output_variance_by_quadrature(system, output, *, noise_intensity=1.0):
    """Variance of a named output by quadrature of its PSD (cross-check of Lyapunov).

    Examples
    --------
    >>> import control as ct
    >>> sys = ct.ss([[-2.0]], [[1.0]], [[1.0]], [[0.0]], inputs=["w"], outputs=["x"])
    >>> round(output_variance_by_quadrature(sys, "x"), 10)  # Lyapunov: 1/(2·2)
    0.25
    """
    eig = check_stability(system)
    return variance_by_quadrature(
        lambda w: output_psd(system, output, w, sides="one", per="rad", noise_intensity=noise_intensity),
        quadrature_breakpoints(eig),
    )

