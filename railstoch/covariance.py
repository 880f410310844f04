r"""Stationary covariances from the Lyapunov equation, with MATLAB ``covar`` semantics.

For :math:`\dot x = A x + B w`, :math:`y = C x + D w`, driven by white noise of
intensity :math:`W` (:math:`E[w(t)w^T(s)] = W\delta(t-s)`), the stationary state
covariance :math:`P` solves

.. math:: A P + P A^T + B W B^T = 0

and the output covariance is :math:`C P C^T`, finite only for the outputs whose row
of :math:`D` is zero: an output with a direct white-noise path has an **infinite**
variance (reported per output, as ``inf``; its cross-covariances are ``nan``). A
system that is not asymptotically stable has no stationary state:
:func:`check_stability` raises :class:`~railstoch.StabilityError` naming the
offending eigenvalues instead of returning numbers.

The derivative of a finite output, :math:`\dot y = C A x + C B w`, has the finite
variance :math:`C A P A^T C^T` where :math:`C B W B^T C^T = 0`; it gives the Rice
rate of up-crossings of the level :math:`\bar y + k\sigma_y`,

.. math:: \nu^+ = \frac{1}{2\pi}\frac{\sigma_{\dot y}}{\sigma_y}\, e^{-k^2/2}
          \quad [1/\mathrm{s}].
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import scipy.linalg

from ._errors import SignalError, StabilityError

__all__ = [
    "CovarianceResult",
    "check_stability",
    "covariance",
    "upcrossing_rate",
]

#: Relative margin of asymptotic stability: eigenvalues with
#: Re λ >= -STABILITY_RTOL · max|λ| are taken as marginal. 1e-10 lies well above the
#: rounding error of the eigenvalues (about 1e-16 · ‖A‖) and far below any physical
#: decay rate of the models (the slowest, the track filter's v·Ω_r, is ≥ 1e-6 of the fastest).
STABILITY_RTOL = 1e-10


def _matrices(system):
    return (np.asarray(system.A, float), np.asarray(system.B, float),
            np.asarray(system.C, float), np.asarray(system.D, float))


def _scaled_lyapunov(a, q, d):
    """Solve A P + P Aᵀ + Q = 0 in the scaled state x̃ = x / d; return P."""
    a_s = a * d[None, :] / d[:, None]
    q_s = q / np.outer(d, d)
    p_s = scipy.linalg.solve_continuous_lyapunov(a_s, -q_s)
    p_s = (p_s + p_s.T) / 2
    return p_s * np.outer(d, d)


def _solve_lyapunov(a, q):
    r"""Stationary covariance, solved twice in scaled coordinates.

    The states of the track–vehicle models differ by many orders of magnitude
    (profile [m] ~1e-2, contact-spring forces ~1e9 [N/m] × 1e-5 [m]). The first
    solve uses the diagonal balancing of :math:`A`; the second rescales each state by
    its standard deviation :math:`\sqrt{P_{ii}}` so that the scaled covariance is a
    correlation matrix. Against quadrature this lowers the relative error of
    outputs that are differences of large correlated terms (the tractive-force
    fluctuation with Hertz contact) from ~1e-7 to ~1e-9.
    """
    _, (d, _) = scipy.linalg.matrix_balance(a, permute=False, separate=True)
    p = _scaled_lyapunov(a, q, np.asarray(d, dtype=float))
    sd = np.sqrt(np.clip(np.diag(p), 0.0, None))
    good = np.isfinite(sd) & (sd > 0)
    if np.all(good):
        p = _scaled_lyapunov(a, q, sd)
    return p


def format_eigenvalues(eig, limit=6):
    """Eigenvalues [1/s] as text, complex pairs as ``a ± bj``, the least stable first.

    Examples
    --------
    >>> format_eigenvalues(np.array([-1.0, 0.5 + 2j, 0.5 - 2j]))
    '0.5 ± 2j, -1'
    """
    eig = np.asarray(eig, dtype=complex)
    upper = eig[eig.imag >= 0]
    upper = upper[np.argsort(-upper.real)][:limit]
    return ", ".join(f"{z.real:.4g} ± {z.imag:.4g}j" if z.imag > 0 else f"{z.real:.4g}" for z in upper)


def check_stability(system):
    """Raise :class:`StabilityError` unless every pole of ``system`` has Re λ < 0.

    Returns the eigenvalues of ``A`` [1/s].

    Examples
    --------
    >>> import control as ct
    >>> check_stability(ct.ss([[-3.0]], [[1.0]], [[1.0]], [[0.0]])).real.tolist()
    [-3.0]
    >>> check_stability(ct.ss([[0.0]], [[1.0]], [[1.0]], [[0.0]], name="integrator"))
    Traceback (most recent call last):
    ...
    railstoch.StabilityError: integrator is marginally stable, no stationary response exists: eigenvalue(s) 0 [1/s] have Re λ >= 0
    """
    a = np.asarray(system.A, dtype=float)
    if a.size == 0:
        return np.empty(0, dtype=complex)
    eig = np.linalg.eigvals(a)
    scale = max(1.0, float(np.max(np.abs(eig))))
    bad = eig[eig.real >= -STABILITY_RTOL * scale]
    if bad.size:
        listed = format_eigenvalues(bad)
        kind = "unstable" if np.any(bad.real > STABILITY_RTOL * scale) else "marginally stable"
        name = getattr(system, "name", "system")
        raise StabilityError(
            f"{name} is {kind}, no stationary response exists: eigenvalue(s) {listed} [1/s] "
            "have Re λ >= 0"
        )
    return eig


@dataclasses.dataclass(frozen=True, eq=False)
class CovarianceResult:
    r"""Stationary covariance of named outputs.

    Attributes
    ----------
    outputs : tuple of str
        The output names, in the order of ``matrix``.
    matrix : ndarray
        Output covariance; ``inf`` on the diagonal for outputs with a direct
        white-noise path and ``nan`` for their cross-covariances.
    state_covariance : ndarray
        :math:`P`, the stationary state covariance.
    derivative_variance : ndarray
        Variance of each output's time derivative, ``inf`` where not finite.

    Examples
    --------
    First-order filter :math:`\dot x = -2x + w`: :math:`\sigma_x^2 = 1/4`, and
    :math:`\dot x` contains the white noise itself:

    >>> import control as ct
    >>> res = covariance(ct.ss([[-2.0]], [[1.0]], [[1.0]], [[0.0]], inputs=["w"], outputs=["x"]))
    >>> res.outputs, round(res.variance("x"), 12), round(res.std("x"), 12)
    (('x',), 0.25, 0.5)
    >>> res.derivative_std("x")
    inf
    """

    outputs: tuple[str, ...]
    matrix: np.ndarray
    state_covariance: np.ndarray
    derivative_variance: np.ndarray
    residual: float

    def _index(self, name):
        try:
            return self.outputs.index(name)
        except ValueError:
            raise SignalError(f"no output {name!r}; outputs are {', '.join(self.outputs)}") from None

    def variance(self, name):
        """Variance of output ``name`` (in its unit, squared); ``inf`` if not finite."""
        i = self._index(name)
        return float(self.matrix[i, i])

    def std(self, name):
        """Standard deviation of output ``name`` (in its unit); ``inf`` if not finite."""
        return math.sqrt(self.variance(name))

    def derivative_std(self, name):
        """Standard deviation of the time derivative of ``name`` [unit/s]; ``inf`` if not finite."""
        return math.sqrt(float(self.derivative_variance[self._index(name)]))


def covariance(system, outputs=None, *, noise_intensity=1.0):
    """Stationary covariance of the named outputs of a system driven by white noise.

    Parameters
    ----------
    system : control.StateSpace
        Continuous-time, asymptotically stable system.
    outputs : sequence of str, optional
        Output names; all outputs by default.
    noise_intensity : float or array_like
        :math:`W`, scalar or matrix (input units squared times seconds); 1 for the
        unit-intensity noise ``w`` of the shaping filters.

    Returns
    -------
    CovarianceResult

    Raises
    ------
    StabilityError
        If the system is unstable or marginally stable.

    Examples
    --------
    First-order filter :math:`\\dot x = -a x + w`, :math:`\\sigma^2 = 1/(2a)`:

    >>> import control as ct
    >>> sys = ct.ss([[-4.0]], [[1.0]], [[1.0], [-4.0]], [[0.0], [1.0]],
    ...             inputs=["w"], outputs=["x", "dx"])
    >>> res = covariance(sys)
    >>> res.variance("x"), res.variance("dx")
    (0.125, inf)
    """
    if not getattr(system, "isctime", lambda: True)():
        raise SignalError("covariance needs a continuous-time system")
    a, b, c, d = _matrices(system)
    labels = list(system.output_labels)
    names = labels if outputs is None else list(outputs)
    rows = []
    for name in names:
        if name not in labels:
            raise SignalError(f"{system.name} has no output {name!r}; outputs are {', '.join(labels)}")
        rows.append(labels.index(name))
    c, d = c[rows], d[rows]
    check_stability(system)
    w = np.atleast_2d(np.asarray(noise_intensity, dtype=float))
    if w.shape == (1, 1):
        w = w[0, 0] * np.eye(b.shape[1])
    if w.shape != (b.shape[1], b.shape[1]):
        raise SignalError(f"`noise_intensity` must be a scalar or a {b.shape[1]}×{b.shape[1]} matrix")
    q = b @ w @ b.T
    p = _solve_lyapunov(a, q)
    residual = float(np.linalg.norm(a @ p + p @ a.T + q) / max(np.linalg.norm(q), np.finfo(float).tiny))

    matrix = c @ p @ c.T
    direct = np.any(d != 0, axis=1)
    matrix[direct, :] = np.nan
    matrix[:, direct] = np.nan
    matrix[direct, direct] = np.inf
    ca = c @ a
    cb = c @ b
    dvar = np.einsum("ij,jk,ik->i", ca, p, ca)
    dvar[direct | np.any(np.abs(cb) > 0, axis=1)] = np.inf
    return CovarianceResult(tuple(names), matrix, p, dvar, residual)


def upcrossing_rate(sigma, sigma_derivative, k):
    r"""Rice rate [1/s] of up-crossings of the level :math:`\bar y + k\sigma`.

    Parameters
    ----------
    sigma : float
        :math:`\sigma_y`, standard deviation of the stationary Gaussian process.
    sigma_derivative : float
        :math:`\sigma_{\dot y}`, standard deviation of its derivative [unit/s].
    k : float
        Level above the mean in standard deviations [-].

    Examples
    --------
    >>> round(upcrossing_rate(1.0, 2 * math.pi, 0.0), 12)
    1.0
    """
    return sigma_derivative / (2 * math.pi * sigma) * math.exp(-0.5 * k * k)
