r"""Stationary covariances of any linear model driven by white noise, with MATLAB ``covar`` semantics.

**The model.** :math:`\dot x = A x + B u`, :math:`y = C x + D u` in continuous time, or
:math:`x_{k+1} = A x_k + B u_k`, :math:`y_k = C x_k + D u_k` in discrete time (the
sampling time ``dt`` of the system), a ``control.StateSpace`` or ``TransferFunction``.
Every input is a white-noise source, declared by the caller (see :func:`noise_model`):
:math:`u_i(t) = \xi_i(t - \tau_i)` with :math:`E[\xi(t)\xi^T(s)] = W\delta(t-s)`, and
the optional delays :math:`\tau_i` let several inputs carry one and the same source,
each a wheelbase later (the trailing wheelset of a bogie sees the profile
:math:`\tau = a/v` after the leading one).

**Without delays** the stationary state covariance solves the Lyapunov equation

.. math:: A P + P A^T + B W B^T = 0 \qquad\text{or}\qquad A P A^T - P + B W B^T = 0 .

**With delays**, group the inputs by delay :math:`\tau_1 < \dots < \tau_K`
(:math:`B_k`, :math:`W_{kl}` the blocks of the groups). Writing
:math:`x(t) = \int_0^\infty e^{A\sigma} \sum_k B_k \xi_k(t - \sigma - \tau_k)\,d\sigma`,
the term of :math:`E[x x^T]` from the groups :math:`k < l` is non-zero only where
:math:`\sigma = \rho + \Delta`, :math:`\Delta = \tau_l - \tau_k \ge 0`, which gives

.. math:: P = \sum_k X_{kk} + \sum_{k<l} \left(e^{A\Delta_{kl}} X_{kl}
          + (e^{A\Delta_{kl}} X_{kl})^T\right),
          \qquad A X_{kl} + X_{kl} A^T + B_k W_{kl} B_l^T = 0,

exact, with no Padé approximation (in discrete time :math:`A^{\Delta}` with
:math:`\Delta` in steps, and :math:`A X A^T - X + B_k W_{kl} B_l^T = 0`). The order
matters: the leading group's solution is propagated by :math:`e^{A\Delta}`.

**Outputs.** The output covariance is :math:`C P C^T` plus the direct terms: in
discrete time :math:`\sum_k D_k W_{kk} D_k^T` and, with delays, the correlation of
the state with the later copies of the source, :math:`C A^{d_k - d_l - 1} B_l W_{lk}
D_k^T` for :math:`d_k > d_l`; in continuous time an output is **infinite** exactly
where :math:`\sum_k (D_k W_{kk} D_k^T)_{ii} > 0` (a direct white-noise path; its
cross-covariances are ``nan``), as MATLAB's ``covar`` returns. The derivative of a
finite output, :math:`\dot y = C A x + C B u`, has the variance
:math:`C A P A^T C^T` where no white noise reaches it (:math:`C B_k W_{kk} B_k^T C^T =
0`); it gives the Rice rate of up-crossings of the level :math:`\bar y + k\sigma_y`,

.. math:: \nu^+ = \frac{1}{2\pi}\frac{\sigma_{\dot y}}{\sigma_y}\, e^{-k^2/2}
          \quad [1/\mathrm{s}].

**Stability and marginal modes.** A system with an eigenvalue of positive real part
(outside the unit circle) raises :class:`~railstoch.StabilityError`. Marginal and
unstable modes that the noise does not excite, or that do not reach the requested
outputs (the rotation angle of a free wheelset, which no force or torque output
depends on), are split off by an ordered real Schur form and a decoupling Sylvester
solve, and reported in :attr:`CovarianceResult.removed_modes`; they are refused
only when they would reach an output. A decaying mode is marginal only where its own
eigenvector residual, in extended precision, cannot separate it from zero: a slow mode
behind a far stiffer one keeps its variance. The split's own rounding (the reordered Schur
form, the decoupling solve) is carried into the error estimate by a first-order bound
(:func:`_split_error`): exact in block coordinates, of order :math:`\epsilon s` relative in
rotated coordinates with a lag of rate :math:`s`, where the accuracy guard then refuses.

**Accuracy.** Every solve is refined in extended precision until the estimated
error of each requested variance is below ``rtol`` (relative; see
:mod:`railstoch._lyapunov`); the estimate is returned with the result, and where
it cannot be met :class:`~railstoch.AccuracyError` names the output. A negative
variance is never returned, nor one beyond the float range: a model of extreme
magnitudes is solved in units scaled by powers of 2 (exact), and a variance that float64
cannot hold is an :class:`~railstoch.AccuracyError` naming its standard deviation. An output
whose variance lies below the rounding of the terms it is summed from is ``negligible`` only
where the noise does not reach it (:func:`_noise_reach`): exactly (its Markov parameters are
exact zeros; its variance is then 0, exactly) or to the rounding of the matrices; one the noise
reaches is an :class:`~railstoch.AccuracyError` naming it.
"""

from __future__ import annotations

import dataclasses
import math
import numbers
import warnings

import control as ct
import numpy as np
import scipy.linalg

from ._errors import AccuracyError, RailstochError, SignalError, StabilityError
from ._lyapunov import _TRSYL, ZERO_RTOL, LyapunovSolver

__all__ = [
    "CovarianceResult",
    "NoiseModel",
    "check_stability",
    "covariance",
    "noise_model",
    "upcrossing_rate",
]

#: Relative margin of asymptotic stability: eigenvalues with
#: Re λ >= -STABILITY_RTOL · max|λ| are taken as marginal. 1e-10 lies well above the
#: rounding error of the eigenvalues (about 1e-16 · ‖A‖) and far below any physical
#: decay rate of the models (the slowest, the track filter's v·Ω_r, is ≥ 1e-6 of the fastest).
#: In discrete time the margin is |λ| >= 1 - STABILITY_RTOL.
STABILITY_RTOL = 1e-10

#: A mode inside the STABILITY_RTOL margin whose decay rate still exceeds its own rounding
#: error, MARGIN_ROUNDING · n · ε · ‖A‖_F · κ(λ) (A balanced, κ(λ) the eigenvalue's condition number),
#: is stable, not marginal: a stiff model (a creep-relaxation pole at -2e10 1/s beside the
#: sprung-mass bounce at -1 1/s) keeps its slow modes. A true zero eigenvalue is computed to
#: within about ε · ‖A‖ · κ(λ) (a Jordan block: κ = ∞), so it stays marginal with a factor of 100.
MARGIN_ROUNDING = 100.0

#: Relative accuracy asked of every variance by default: far below any engineering need
#: and reached by the refinement for every model we know (eigenvalue spreads up to 1e10).
DEFAULT_RTOL = 1e-8

#: A Markov parameter C₂ T₂₂ᵏ B₂ of the marginal block counts as zero, the marginal modes then not
#: reaching the outputs, where it is at most this many times its own rounding error bound
#: (:func:`_reach_rounding`: the first-order perturbation bound of the invariant subspaces, built
#: from their residuals and the separation of the blocks, with n ε floors for every product). 1: the
#: bound itself. A decoupled mode measures at most 0.2 of it (rotated integrators and rigid bodies
#: that no output sees, random orthogonal coordinates, lags up to 1e14 [1/s]), a coupled one at least
#: 10 times it; of the two errors, refusing a mode that might be decoupled is the safe one (a
#: StabilityError, not a variance without the mode's infinite part).
DECOUPLED_ROUNDING = 1.0

#: Relative tolerances for accepting a user's intensity matrix: symmetry and positive
#: semi-definiteness up to rounding of its entries.
INTENSITY_RTOL = 1e-12

#: Largest magnitude of an entry of A, B, C, D [in their units]: the error estimates of the
#: solve sum squares and products of entries (|C| |P| |C|ᵀ, ‖A‖_F²) over up to n² ~ 1e8 terms,
#: which stay below the float64 maximum 1.8e308 for entries up to √(1.8e308/1e8) ≈ 1.3e150.
#: No physical model in SI units comes near (the stiffest, a creep relaxation, has ~1e10 [1/s]).
LARGEST_ENTRY = 1e150

#: Decay rates [1/s] below which time is rescaled: LAPACK's Sylvester solver ``trsyl`` perturbs a
#: diagonal sum below its safe minimum (about 1e-292) to avoid an overflow, so a model whose
#: largest |A| entry is below 1/LARGEST_ENTRY is solved in time units of 2^k s, where its
#: entries are of order 1 (exact: P solves (αA)P + P(αA)ᵀ + αBWBᵀ = 0 as well).
SLOWEST_RATE = 1.0 / LARGEST_ENTRY

#: Range of an output's magnitude |C||P||C|ᵀ [unit²] within which its variance is computed unscaled:
#: 2^∓900 leaves a factor 2^100 ≈ 1e37 to the float range 2^-1022 … 2^1024 for the error estimates and
#: zero levels formed from it (n ε |C||P||C|ᵀ, corrections of ~1e-12 of it) before any of them becomes
#: subnormal or overflows. Beyond it the solve is repeated in scaled units (powers of 2, exact), and the
#: variance is either within the float range or an AccuracyError naming σ, never a silent 0, ``inf``
#: or a subnormal number of a few digits.
VARIANCE_RANGE = (2.0**-900, 2.0**900)

_EPS = float(np.finfo(float).eps)
_TINY = float(np.finfo(float).tiny)
_LONG_EPS = float(np.finfo(np.longdouble).eps)
_HUGE = float(np.finfo(float).max)

#: The inputs of a system without delays, as one group (delay 0, every input).
_ONE_GROUP = ((0.0, slice(None)),)
#: No removed modes (shared, read-only).
_NO_MODES = np.empty(0, dtype=complex)
_NO_MODES.setflags(write=False)
#: The largest element, without the keyword handling of ``ndarray.max`` (a hot path).
_max = np.maximum.reduce


# -- the system and its noise -----------------------------------------------------------------
def _as_statespace(system):
    if isinstance(system, ct.TransferFunction):
        return ct.ss(system)
    if isinstance(system, ct.StateSpace):
        return system
    raise SignalError(
        f"the system must be a control.StateSpace or control.TransferFunction, got {type(system).__name__}"
    )


def _is_discrete(system):
    return bool(system.isdtime(strict=True))


def _names(value, what):
    if isinstance(value, str):
        return [value]
    try:
        names = list(value)
    except TypeError:
        raise SignalError(f"`{what}` must be a name or a list of names, got {type(value).__name__}") from None
    for name in names:
        if not isinstance(name, str):
            raise SignalError(f"`{what}` must hold signal names (str), got {name!r}")
    return names


def _rows(system, outputs):
    index = system.output_index  # {name: row}, python-control's own map of the output labels
    if outputs is None:
        names = list(index)
        return names, list(range(len(names)))
    names = _names(outputs, "outputs")
    rows = []
    for name in names:
        row = index.get(name)
        if row is None:
            raise SignalError(f"{system.name} has no output {name!r}; outputs are {', '.join(index)}")
        rows.append(row)
    return names, rows


def _real(value, what, unit):
    if type(value) is not float and (isinstance(value, bool) or not isinstance(value, numbers.Real)):
        raise SignalError(f"`{what}` must be a real number [{unit}], got {value!r}"[:200])
    value = float(value)
    if not math.isfinite(value):
        raise SignalError(f"`{what}` must be finite [{unit}], got {value:g}")
    return value


@dataclasses.dataclass(frozen=True, eq=False)
class NoiseModel:
    r"""The white-noise sources at the inputs of a system.

    Input :math:`i` carries :math:`\xi_i(t - \tau_i)`, with
    :math:`E[\xi(t)\xi^T(s)] = W\delta(t - s)`.

    Attributes
    ----------
    inputs : tuple of str
        Input names, in the order of the system's inputs.
    intensity : ndarray
        :math:`W` [input unit² s] (continuous) or [input unit²] per sample (discrete),
        symmetric positive semi-definite.
    delays : ndarray
        :math:`\tau_i` [s], zero for undelayed inputs.

    Examples
    --------
    Two inputs carrying one source, the second 0.35 s later:

    >>> import control as ct
    >>> sys = ct.ss([[-1.0]], [[1.0, 1.0]], [[1.0]], [[0.0, 0.0]], inputs=["w1", "w2"])
    >>> model = noise_model(sys, delays={"w1": 0.0, "w2": 0.35})
    >>> model.intensity.tolist(), model.delays.tolist()
    ([[1.0, 1.0], [1.0, 1.0]], [0.0, 0.35])
    """

    inputs: tuple[str, ...]
    intensity: np.ndarray
    delays: np.ndarray

    def groups(self):
        """Input indices grouped by delay, the least delayed first, with each group's delay [s]."""
        if not self.delays.any():
            return [(0.0, slice(None))]
        values = np.unique(self.delays)
        return [(float(t), np.flatnonzero(self.delays == t)) for t in values]


def _block(w, i, j):
    """The block W[i, j] of a matrix for index arrays or slices."""
    return w[i][:, j]


def _check_intensity_matrix(w, n):
    if w.shape != (n, n):
        raise SignalError(f"`noise_intensity` must be a scalar, a dict by input name or a {n}×{n} matrix, "
                          f"got shape {w.shape}")
    if not np.all(np.isfinite(w)):
        raise SignalError("`noise_intensity` must be finite")
    scale = max(float(np.max(np.abs(w))), np.finfo(float).tiny)
    if np.max(np.abs(w - w.T)) > INTENSITY_RTOL * scale:
        raise SignalError("`noise_intensity` must be symmetric, "
                          f"max |W - Wᵀ| = {np.max(np.abs(w - w.T)):.3g}")
    low = float(np.min(np.linalg.eigvalsh((w + w.T) / 2)))
    if low < -INTENSITY_RTOL * scale * n:
        raise SignalError(f"`noise_intensity` must be positive semi-definite, its least eigenvalue is {low:.3g}")
    return (w + w.T) / 2


def _per_input(mapping, what, unit, inputs):
    """Values [unit] of a dict by input name, checked finite and >= 0, and which inputs it names."""
    values = np.zeros(len(inputs))
    named = np.zeros(len(inputs), dtype=bool)
    for name, value in mapping.items():
        if name not in inputs:
            raise SignalError(f"`{what}` names input {name!r}, but the inputs are {', '.join(inputs)}")
        value = _real(value, f"{what}[{name!r}]", unit)
        if value < 0:
            raise SignalError(f"`{what}[{name!r}]` must be >= 0 [{unit}], got {value:g}")
        values[inputs.index(name)] = value
        named[inputs.index(name)] = True
    return values, named


def noise_model(system, noise_intensity=None, delays=None):
    r"""Resolve which inputs of ``system`` carry which white noise.

    Every input of the system must be declared a noise source, in one of these ways
    (anything else is a :class:`~railstoch.SignalError` naming the undeclared input,
    never silently merged with another source):

    * the system has a single input, or the input is railstoch's own ``w``;
    * ``noise_intensity`` is a dict ``{input: intensity}`` (independent sources);
    * ``noise_intensity`` is a matrix over all inputs, in their order;
    * the input is a key of ``delays``: the inputs named there carry **one and the
      same** source, each delayed by its value [s] (only differences matter).

    Parameters
    ----------
    system : control.StateSpace or control.TransferFunction
    noise_intensity : float, dict or array_like, optional
        :math:`W` [input unit² s]; 1 by default. A scalar is the intensity of every
        source (and of the common source of the delayed inputs); a dict gives
        independent sources by name (delayed inputs of one source must share one
        value); a matrix is the intensity of :math:`\xi` over all inputs.
    delays : dict, optional
        ``{input: delay [s]}``, finite and non-negative; in discrete time each delay
        must be a whole number of sampling periods.

    Returns
    -------
    NoiseModel

    Examples
    --------
    >>> import control as ct
    >>> sys = ct.ss([[-1.0]], [[1.0, 1.0]], [[1.0]], [[0.0, 0.0]], inputs=["w", "F"], name="drive")
    >>> noise_model(sys)
    Traceback (most recent call last):
    ...
    railstoch.SignalError: input 'F' of drive is not declared a noise source; name every noise input in `noise_intensity` (a dict by input name or a 2×2 matrix) or in `delays`, or remove the input
    >>> noise_model(sys, {"w": 1.0, "F": 4.0}).intensity.tolist()
    [[1.0, 0.0], [0.0, 4.0]]
    """
    system = _as_statespace(system)
    inputs = tuple(system.input_labels)
    n = len(inputs)
    if delays is None and (n == 1 or inputs == ("w",)) and (
            noise_intensity is None or isinstance(noise_intensity, numbers.Real)):
        # The common case, one source at one input: no declaration to check.
        value = 1.0 if noise_intensity is None else _real(noise_intensity, "noise_intensity", "input unit² s")
        if value < 0:
            raise SignalError(f"`noise_intensity` must be >= 0 [input unit² s], got {value:g}")
        return NoiseModel(inputs, np.array([[value]]), np.zeros(1))
    tau = np.zeros(n)
    grouped = np.zeros(n, dtype=bool)
    if delays is not None:
        if not isinstance(delays, dict) or not delays:
            raise SignalError("`delays` must be a non-empty dict {input name: delay [s]}")
        tau, grouped = _per_input(delays, "delays", "s", inputs)
        if _is_discrete(system):
            dt = float(system.dt)
            steps = tau / dt
            if np.any(np.abs(steps - np.round(steps)) > 1e-9 * np.maximum(1.0, steps)):
                raise SignalError(f"in discrete time every delay must be a whole number of sampling periods "
                                  f"dt = {dt:g} [s], got {', '.join(f'{t:g}' for t in tau[grouped])} [s]")

    if noise_intensity is None:
        noise_intensity = 1.0
    if isinstance(noise_intensity, dict):
        values, declared = _per_input(noise_intensity, "noise_intensity", "input unit² s", inputs)
        if np.any(grouped):
            common = values[grouped & declared]
            if common.size and np.ptp(common) > 0:
                raise SignalError("the delayed inputs carry one source: give them one `noise_intensity`, got "
                                  + ", ".join(f"{inputs[i]}={values[i]:g}" for i in np.flatnonzero(grouped)))
            common_value = float(common[0]) if common.size else 1.0
            values[grouped] = common_value
            declared |= grouped
        w = np.diag(values)
        if np.any(grouped):
            w[np.ix_(grouped, grouped)] = values[grouped][0]
    elif np.ndim(noise_intensity) == 0:
        value = _real(noise_intensity if isinstance(noise_intensity, numbers.Real) else
                      float(np.asarray(noise_intensity)), "noise_intensity", "input unit² s")
        if value < 0:
            raise SignalError(f"`noise_intensity` must be >= 0 [input unit² s], got {value:g}")
        declared = grouped.copy()
        if n == 1:
            declared[:] = True
        if "w" in inputs:
            declared[inputs.index("w")] = True
        w = value * np.eye(n)
        w[np.ix_(grouped, grouped)] = value
    else:
        try:
            w = np.array(noise_intensity, dtype=float)
        except (TypeError, ValueError):
            raise SignalError("`noise_intensity` must be a number, a dict by input name or a matrix") from None
        w = _check_intensity_matrix(np.atleast_2d(w), n)
        declared = np.ones(n, dtype=bool)
    missing = [inputs[i] for i in np.flatnonzero(~declared)]
    if missing:
        raise SignalError(
            f"input {missing[0]!r} of {system.name} is not declared a noise source; name every noise input in "
            f"`noise_intensity` (a dict by input name or a {n}×{n} matrix) or in `delays`, or remove the input"
        )
    return NoiseModel(inputs, w, tau)


# -- stability ---------------------------------------------------------------------------------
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


def _any_marginal(real, imag, discrete):
    """Whether any eigenvalue (given by its parts) is marginal or unstable: :func:`_margin`, in one comparison."""
    if not discrete:
        # max |λ| <= max |Re λ| + max |Im λ| (= max Im λ, the pairs being conjugate), and where
        # every Re λ < 0, max |Re λ| = -min Re λ: well clear of the margin even for that bound,
        # the system is asymptotically stable without forming |λ|.
        real_list = real.tolist()  # a few numbers: Python's max and min are cheaper than numpy's
        if max(real_list) < -STABILITY_RTOL * max(1.0, max(imag.tolist()) - min(real_list)):
            return False
    modulus_max = float(_max(np.hypot(real, imag)))  # |λ|, as abs() of the complex eigenvalue
    if discrete:
        return modulus_max >= 1.0 - STABILITY_RTOL
    return bool(_max(real) >= -STABILITY_RTOL * max(1.0, modulus_max))


def _margin(eig, discrete):
    """True where an eigenvalue is marginal or unstable; second array: strictly unstable."""
    if discrete:
        mod = np.abs(eig)
        return mod >= 1.0 - STABILITY_RTOL, mod > 1.0 + STABILITY_RTOL
    scale = max(1.0, float(np.max(np.abs(eig)))) if eig.size else 1.0
    return eig.real >= -STABILITY_RTOL * scale, eig.real > STABILITY_RTOL * scale


def _marginal_modes(a, discrete):
    """Eigenvalues of ``a`` and the masks of :func:`_margin`, where a continuous-time mode that
    the margin flags but whose decay rate is far above its own rounding error is stable
    (``MARGIN_ROUNDING``)."""
    eig = np.linalg.eigvals(a)
    bad, unstable = _margin(eig, discrete)
    if discrete or not np.any(bad & ~unstable):
        return eig, bad, unstable  # nothing to tell apart: no eigenvectors needed
    # Balanced first (a similarity: the same eigenvalues), so that ‖A‖ measures the rounding of
    # the eigenvalues and not the spread of the model's units.
    balanced = scipy.linalg.matrix_balance(a, permute=False)[0]
    eig, left, right = scipy.linalg.eig(balanced, left=True, right=True)
    bad, unstable = _margin(eig, False)
    overlap = np.abs(np.einsum("ij,ij->j", left.conj(), right))
    kappa = np.divide(np.linalg.norm(left, axis=0) * np.linalg.norm(right, axis=0), overlap,
                      out=np.full(eig.shape, np.inf), where=overlap > 0)
    floor = MARGIN_ROUNDING * a.shape[0] * _EPS * np.linalg.norm(balanced) * kappa
    marginal = bad & (eig.real >= -floor)
    # The floor bounds the rounding of any eigenvalue of a matrix of that norm; a graded one (a
    # stiffness 1e13 times that of the slow part) resolves its slow eigenvalues far better. A mode
    # inside the floor that decays is stable where its own residual, in extended precision, says so.
    suspect = marginal & ~unstable & (eig.real < 0)
    if np.count_nonzero(suspect):
        marginal[suspect] = ~_resolved(balanced, eig[suspect], right[:, suspect], kappa[suspect])
    return eig, marginal, unstable


def _resolved(a, eig, right, kappa):
    r"""Where a decaying eigenvalue of ``a`` is certified stable by its eigenvector's residual.

    :math:`\hat\lambda` is an exact eigenvalue of :math:`A + E` with
    :math:`\lVert E\rVert = \eta = \lVert A\hat x - \hat\lambda\hat x\rVert / \lVert\hat x\rVert`
    (the residual in ``longdouble``, plus its own rounding), so an eigenvalue of :math:`A` lies within
    :math:`\kappa(\lambda)\,\eta` of it to first order; ``MARGIN_ROUNDING`` times that bound covers
    the higher orders and the error of :math:`\kappa` itself. A rounded zero eigenvalue has a
    residual of about :math:`\epsilon \lVert A\rVert` and stays marginal; the slow mode of a graded
    matrix has one of about :math:`\epsilon\,|\lambda|` and is kept.
    """
    a_long = a.astype(np.longdouble)
    x = right.astype(np.clongdouble)
    lam = eig.astype(np.clongdouble)
    residual = np.linalg.norm((a_long @ x - x * lam).astype(complex), axis=0)
    rounding = (a.shape[0] + 2) * _LONG_EPS * np.linalg.norm(
        (np.abs(a_long) @ np.abs(x) + np.abs(x) * np.abs(lam)).astype(float), axis=0)
    size = np.linalg.norm(right, axis=0)
    with np.errstate(divide="ignore", invalid="ignore"):
        bound = MARGIN_ROUNDING * kappa * (residual + rounding) / size
    return -eig.real > bound


def _stability_error(system, bad, unstable, discrete, extra=""):
    kind = "unstable" if np.any(unstable) else "marginally stable"
    name = getattr(system, "name", "system")
    where = "have |λ| >= 1" if discrete else "[1/s] have Re λ >= 0"
    if not np.any(unstable):  # marginal: a decaying eigenvalue inside its own rounding bound counts too
        where += " to within their rounding error"
    return StabilityError(f"{name} is {kind}, no stationary response exists: eigenvalue(s) "
                          f"{format_eigenvalues(bad)} {where}{extra}")


def check_stability(system):
    r"""Raise :class:`StabilityError` unless every pole of ``system`` is asymptotically stable.

    Continuous time: :math:`\mathrm{Re}\,\lambda < 0`; discrete time: :math:`|\lambda| < 1`.
    Returns the eigenvalues of ``A``
    ([1/s] in continuous time).

    Examples
    --------
    >>> import control as ct
    >>> check_stability(ct.ss([[-3.0]], [[1.0]], [[1.0]], [[0.0]])).real.tolist()
    [-3.0]
    >>> check_stability(ct.ss([[0.0]], [[1.0]], [[1.0]], [[0.0]], name="integrator"))
    Traceback (most recent call last):
    ...
    railstoch.StabilityError: integrator is marginally stable, no stationary response exists: eigenvalue(s) 0 [1/s] have Re λ >= 0 to within their rounding error
    """
    system = _as_statespace(system)
    a = np.asarray(system.A, dtype=float)
    if a.size == 0:
        return np.empty(0, dtype=complex)
    discrete = _is_discrete(system)
    eig, bad, unstable = _marginal_modes(a, discrete)
    if np.any(bad):
        raise _stability_error(system, eig[bad], unstable[bad], discrete)
    return eig


def _quasi_triangular_eigenvalues(t):
    """Eigenvalues of a real Schur form, from its 1×1 and 2×2 diagonal blocks."""
    n = t.shape[0]
    eig = np.empty(n, dtype=complex)
    sub = np.abs(np.diag(t, -1)) > 0 if n > 1 else np.zeros(0, dtype=bool)
    i = 0
    while i < n:
        if i < n - 1 and sub[i]:
            a, b, c, d = t[i, i], t[i, i + 1], t[i + 1, i], t[i + 1, i + 1]
            mean, det = (a + d) / 2, a * d - b * c
            root = np.sqrt(complex(mean * mean - det))
            eig[i], eig[i + 1] = mean + root, mean - root
            i += 2
        else:
            eig[i] = t[i, i]
            i += 1
    return eig


def _split_marginal(system, a, b_noise, c, discrete, modes):
    r"""Split off the marginal modes that do not reach the outputs ``c``; return the stable part.

    ``modes`` is :func:`_marginal_modes` of ``a`` (eigenvalues and masks), computed once by
    the caller that decided a split is needed; ``c`` holds the requested output rows.

    Ordered real Schur form :math:`A = U T U^T` with the stable eigenvalues first,
    decoupled by :math:`T_{11} Y - Y T_{22} + T_{12} = 0`: in
    :math:`\zeta_1 = U_1^T x - Y U_2^T x`, :math:`\zeta_2 = U_2^T x` the two parts evolve
    independently, and the marginal part reaches the outputs only through the Markov
    parameters :math:`C_2 T_{22}^k B_2`, :math:`C_2 = C V`, :math:`B_2 = U_2^T B`, where
    :math:`V = U_1 Y + U_2` spans the right invariant subspace of the marginal modes
    (:math:`A V = V T_{22}`) and :math:`U_2^T` the left one (:math:`U_2^T A = T_{22} U_2^T`).
    Where each lies within ``DECOUPLED_ROUNDING`` times its rounding error bound
    (:func:`_reach_rounding`) the part is removed. The bound is the mode's own: an integrator
    seen through a lag of rate :math:`s` has :math:`C_2 B_2 = 1` whatever :math:`s`, with a bound of
    a few :math:`\epsilon`, where a scale of :math:`\lVert C A\rVert \sim s^2` once hid it.
    """
    if discrete:
        def keep(x, y=None):
            z = x if y is None else complex(x, y)
            return abs(z) < 1.0 - STABILITY_RTOL
    else:
        eigenvalues, marginal, _ = modes
        slowest = float(np.max(eigenvalues.real[~marginal], initial=-np.inf))  # the slowest stable mode
        fastest = float(np.min(eigenvalues.real[marginal]))  # the marginal ones lie above every stable one
        # halfway between, so that the Schur form's own rounding of an eigenvalue cannot move it across
        cut = 0.5 * (slowest + fastest) if math.isfinite(slowest) else slowest

        def keep(x, y=None):
            return (x.real if y is None else x) <= cut
    t, u, n1 = scipy.linalg.schur(a, output="real", sort=keep)
    eig = _quasi_triangular_eigenvalues(t)
    bad, unstable = _margin(eig, discrete)
    if not discrete:
        bad = np.arange(eig.size) >= n1  # the ordered form: the marginal modes last
        _check_reordering(system, eig[n1:], eigenvalues[marginal])
    elif n1 == eig.size:  # the reordered form's own rounding put every |λ| inside the margin
        raise _extreme_error(system, "its marginal modes cannot be split off to working precision (the reordered "
                                     f"Schur form has |λ| < 1 for every eigenvalue, {format_eigenvalues(eig)})")
    t11, t12, t22 = t[:n1, :n1], t[:n1, n1:], t[n1:, n1:]
    u1, u2 = u[:, :n1], u[:, n1:]
    y = scipy.linalg.solve_sylvester(t11, -t22, -t12) if n1 else np.zeros((0, t22.shape[0]))
    v = u1 @ y + u2  # A V = V T₂₂: the right invariant subspace of the marginal modes
    step = max(1.0, float(np.linalg.norm(t22, 2)))
    markov, bounds = _reach_rounding(a, b_noise, c, t11, t22, y, v, u2, step)
    # Removed where every Markov parameter is an exact zero or within its (finite) bound; a bound that
    # is not finite (no separation) certifies nothing, and the mode is refused.
    if not all(m == 0 or (math.isfinite(e) and m <= DECOUPLED_ROUNDING * e) for m, e in zip(markov, bounds)):
        raise _stability_error(system, eig[bad], unstable[bad], discrete,
                               ", excited by the noise and seen at the requested outputs")
    return t11, u1, y, u2, t22, eig[bad]


def _separation(t11, t22):
    r""":math:`\mathrm{sep}_F(T_{11}, T_{22}) = \sigma_{\min}(I \otimes T_{11} - T_{22}^T \otimes I)`, the
    smallest singular value of the Sylvester operator; exact (an SVD) for up to 400 unknowns, else
    LAPACK's estimate ``trsen`` (within a small factor of it, LAPACK Users' Guide §4.8.1)."""
    n1, n2 = t11.shape[0], t22.shape[0]
    if n1 == 0:
        return math.inf  # no stable part: the marginal subspace is the whole space, exactly
    if n1 * n2 <= 400:
        operator = np.kron(np.eye(n2), t11) - np.kron(t22.T, np.eye(n1))
        return float(scipy.linalg.svdvals(operator)[-1])
    t = np.block([[t11, np.zeros((n1, n2))], [np.zeros((n2, n1)), t22]])
    select = np.r_[np.ones(n1, dtype=np.int32), np.zeros(n2, dtype=np.int32)]
    *_, sep, info = scipy.linalg.lapack.dtrsen(select, t, np.eye(n1 + n2), job="V", wantq=0,
                                               lwork=2 * n1 * n2, liwork=n1 * n2)
    return float(sep) if info == 0 else 0.0  # (no estimate: no separation certified)


def _reach_rounding(a, b, c, t11, t22, y, v, u2, step):
    r"""The Markov parameters :math:`\lVert C V G^k U_2^T B\rVert` (:math:`G = T_{22}/\mathrm{step}`,
    the power divided out so that it cannot overflow) and a first-order bound of their rounding error.

    The computed :math:`V` and :math:`W = U_2^T` are exact invariant subspaces of matrices within
    :math:`\eta_V = \lVert A V - V T_{22}\rVert + n\epsilon\lVert\,|A||V| + |V||T_{22}|\,\rVert` and
    :math:`\eta_W = \lVert W A - T_{22} W\rVert + n\epsilon\lVert\,|W||A| + |T_{22}||W|\,\rVert` of
    :math:`A` (residuals in extended precision; the :math:`n\epsilon` terms are the rounding of
    :math:`A` itself, entry by entry, and of the products), so they lie within
    :math:`\eta_V (1 + \lVert Y\rVert)/\mathrm{sep}` and :math:`\eta_W/\mathrm{sep}` of the exact ones, and
    :math:`T_{22}` within :math:`\eta_V` (Stewart's perturbation bound of invariant subspaces, Golub
    and Van Loan, *Matrix Computations*, §7.2.4 and §7.6.3; sep of :func:`_separation`). Each residual
    is that of these very subspaces, not the normwise :math:`\epsilon\lVert A\rVert`: a graded model
    (an integrator behind a lag of 1e14 [1/s]) has both of order :math:`\epsilon`, where
    :math:`\epsilon\lVert A\rVert` would be 0.02. The products with :math:`C` and :math:`B` add
    :math:`n\epsilon\,|C||V|\,|G^k|\,|W||B|` (their rounding, and that of :math:`C`, :math:`B` themselves).
    """
    n = a.shape[0]
    n2 = t22.shape[0]
    norm = np.linalg.norm
    a_long, v_long, w_long, t22_long = (m.astype(np.longdouble) for m in (a, v, u2.T, t22))
    rounding = n * _EPS
    eta_v = float(norm((a_long @ v_long - v_long @ t22_long).astype(float))) + rounding * float(
        norm(np.abs(a) @ np.abs(v) + np.abs(v) @ np.abs(t22)))
    eta_w = float(norm((w_long @ a_long - t22_long @ w_long).astype(float))) + rounding * float(
        norm(np.abs(u2.T) @ np.abs(a) + np.abs(t22) @ np.abs(u2.T)))
    sep = _separation(t11, t22)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        d_v = eta_v * (1.0 + float(norm(y, 2))) / sep if sep > 0 else math.inf
        d_w = eta_w / sep if sep > 0 else math.inf
    d_t = eta_v / step
    c_size, b_size = float(norm(c, 2)), float(norm(b, 2))
    c2, b2 = c @ v, u2.T @ b
    c2_abs, b2_abs = np.abs(c) @ np.abs(v), np.abs(u2.T) @ np.abs(b)
    markov, bounds = [], []
    term, term_abs, left = b2, b2_abs, c2
    with np.errstate(over="ignore", invalid="ignore"):
        for k in range(n2):
            # G = T₂₂ / step: C V Gᵏ W B, its left factor C V Gᵏ and the powers of |G| for the products
            markov.append(float(norm(c2 @ term, 2)))
            bounds.append(c_size * d_v * float(norm(term, 2)) + float(norm(left, 2)) * d_w * b_size
                          + k * float(norm(c2, 2)) * d_t * float(norm(b2, 2))
                          + rounding * float(norm(c2_abs @ term_abs, 2)))
            term, term_abs, left = (t22 @ term) / step, (np.abs(t22) @ term_abs) / step, (left @ t22) / step
    return markov, bounds


#: Agreement asked of the marginal eigenvalues of the reordered Schur form with those found
#: before [relative to the largest |λ|]: the reordering moves an eigenvalue by its rounding,
#: about n ε ‖A‖ κ; 1e-6 leaves room for κ ~ 1e8, and an eigenvalue that moved further (a
#: model of extreme magnitudes: a stiffness of 1e30 [N/m] puts modes at 1e13 and 1e-1 [1/s])
#: means the split-off part is not the marginal one.
REORDER_RTOL = 1e-6


def _check_reordering(system, removed, marginal):
    """Raise unless the modes the Schur reordering split off are the marginal modes found before."""
    scale = max(1.0, float(np.max(np.abs(marginal), initial=0.0)), float(np.max(np.abs(removed), initial=0.0)))
    far = [z for z in removed if not np.min(np.abs(marginal - z), initial=np.inf) <= REORDER_RTOL * scale]
    if removed.size != marginal.size or far:
        shown_modes = format_eigenvalues(np.asarray(far or removed))
        raise _extreme_error(system, "its marginal modes cannot be split off to working precision (the reordered "
                                     f"Schur form has eigenvalue(s) {shown_modes} [1/s] among them)")


#: Factor on the first-order bound of the split's own rounding (:func:`_split_error`). The bound takes
#: every first-order term entry by entry in absolute value, so it is at least the first-order error
#: itself; 2 covers the higher orders (relative size about ‖E‖/sep, below 1e-6 wherever the bound
#: passes a tolerance of 1e-8) and the few digits of the float64 Gramians it is formed with.
SPLIT_SAFETY = 2.0


def _split_error(solver, t11, p, b1, w, groups, rows1, split):
    r"""Bound of the error that the split's rounding adds to each variance :math:`g P g^T` of the kept part.

    The kept model :math:`(T_{11}, B_1, G_1)` (:math:`B_1 = \mathrm{fl}((U_1^T - Y U_2^T) B)`,
    :math:`G_1 = G U_1`) is the stable part of :math:`(A, B, G)` only up to the rounding of the Schur
    form, its reordering and the decoupling solve. With :math:`N = [U_1, V]`, :math:`V = U_1 Y + U_2`
    (exact coordinates :math:`x = N\zeta`) and :math:`M = [U_1^T - Y U_2^T; U_2^T] \approx N^{-1}`,
    :math:`\Gamma = MN - I`, the exact model in those coordinates is :math:`\hat A = N^{-1} A N =
    (I - \Gamma + \Gamma^2) M A N`, :math:`\hat B = N^{-1} B`, :math:`\hat G = G N`, all formed in
    extended precision (plus :math:`(2n+4)\,\epsilon_{ld}` of the magnitudes of the products). Its
    blocks differ from :math:`\mathrm{diag}(T_{11}, T_{22})` by :math:`E`: the stable part of
    :math:`\hat A` is, to first order, :math:`(T_{11} + E_{11} + E_{12}X,\; \hat B_1 + Z\hat B_2,\;
    \hat G_1 + \hat G_2 X)` with :math:`T_{22}X - XT_{11} = -E_{21}`, :math:`ZT_{22} - T_{11}Z = -E_{12}`
    (the invariant subspaces of :math:`\hat A`, Golub and Van Loan §7.2.4). A change
    :math:`\delta T, \delta B, \delta g` moves :math:`\sigma^2 = g P g^T = \mathrm{tr}(L Q)`
    (:math:`T^T L + L T + g^T g = 0`, :math:`Q = B W B^T`) by
    :math:`2\,\mathrm{tr}(L\,\delta T P) + 2\,\mathrm{tr}(L\,\delta B W B^T) + 2\,\delta g P g^T`
    (discrete time: :math:`2\,\mathrm{tr}(L\,\delta T P T^T)`, :math:`T^T L T - L + g^T g = 0`); the
    bound sums each term entry by entry in absolute value, times ``SPLIT_SAFETY``. With delays,
    :math:`Q` holds the delayed pieces :math:`\Phi B_k W_{kl} B_l^T` (:math:`\Phi = e^{T\Delta}`), whose
    change :math:`\delta\Phi = \int_0^\Delta e^{T(\Delta-s)}\,\delta T\,e^{Ts}\,ds` enters through
    :math:`J = \int_0^\Delta e^{Ts} F L e^{T(\Delta-s)}\,ds`, the upper right block of
    :math:`\exp(\Delta\,[[T, FL], [0, T]])` (discrete: :math:`\sum_i T^{\Delta-1-i} F L T^i`).

    Where the marginal mode sits in a block of its own and the stable part is triangular (the
    integrators and lags of the tests) the Schur vectors are a permutation and :math:`E` is the
    rounding of the decoupling solve alone; a dense stable block rounds at its own (graded) scale;
    in rotated coordinates with a stiff lag of rate
    :math:`s`, :math:`E \sim \epsilon s`, and so is the bound relative to a slow mode's variance.
    Returns the bound of each row of ``rows1`` [their unit²].
    """
    a, b, rows, t22, u1, y, u2, proj = split
    discrete = solver.discrete
    ld = np.longdouble
    n, k = a.shape[0], t11.shape[0]
    nmat = np.concatenate((u1.astype(ld), np.dot(u1.astype(ld), y.astype(ld)) + u2.astype(ld)), axis=1)
    mmat = np.concatenate((proj, u2.T)).astype(ld)
    gamma = np.dot(mmat, nmat) - np.eye(n, dtype=ld)
    inverse = mmat - np.dot(gamma, mmat) + np.dot(gamma, np.dot(gamma, mmat))  # N⁻¹ to second order in Γ
    a_hat = np.dot(inverse, np.dot(a.astype(ld), nmat))
    b_hat = np.dot(inverse, b.astype(ld))
    g_hat = np.dot(rows.astype(ld), nmat)
    ulp = (2 * n + 4) * _LONG_EPS
    abs_m, abs_n = np.abs(mmat.astype(float)), np.abs(nmat.astype(float))
    r_a = ulp * (abs_m @ np.abs(a) @ abs_n)
    r_b = ulp * (abs_m @ np.abs(b))
    r_g = ulp * (np.abs(rows.astype(float)) @ abs_n)
    a_hat[:k, :k] -= t11
    a_hat[k:, k:] -= t22
    e = a_hat.astype(float)
    e11, e12, e21 = e[:k, :k], e[:k, k:], e[k:, :k]
    # X and Z from the computed residuals, plus the part that the rounding of those residuals can
    # change, solved from its bound (keeping the residual's own structure: a marginal state that A does
    # not couple keeps a zero column, where a normwise bound would spread the others over it). T₁₁ and
    # T₂₂ are blocks of the ordered real Schur form, quasi-triangular: LAPACK's trsyl solves
    # T₂₂X − XT₁₁ = −E₂₁ and T₁₁Z − ZT₂₂ = E₁₂ on them directly.
    def sylvester(left, right, rhs):
        solution, scale, _ = _TRSYL(left, right, rhs, "N", "N", -1)
        return solution / scale

    x_abs = np.abs(sylvester(t22, t11, -e21)) + np.abs(sylvester(t22, t11, r_a[k:, :k]))
    z_abs = np.abs(sylvester(t11, t22, e12)) + np.abs(sylvester(t11, t22, r_a[:k, k:]))
    d_t = np.abs(e11) + r_a[:k, :k] + np.abs(e12) @ x_abs
    d_b = np.abs((b_hat[:k] - b1.astype(ld)).astype(float)) + r_b[:k] + z_abs @ np.abs(b_hat[k:].astype(float))
    d_g = np.abs((g_hat[:, :k] - rows1).astype(float)) + r_g[:, :k] + np.abs(g_hat[:, k:].astype(float)) @ x_abs
    if not np.all(np.isfinite(d_t)) or not np.all(np.isfinite(d_b)) or not np.all(np.isfinite(d_g)):
        return np.full(rows1.shape[0], math.inf)

    # The pieces of Q: (Φ or None, B_k, W_kl, B_l, δB_k, δB_l, Δ), as the solve assembles them.
    pieces = []
    for i, (tau_k, idx_k) in enumerate(groups):
        for tau_l, idx_l in groups[i:]:
            w_kl = _block(w, idx_k, idx_l)
            if np.count_nonzero(w_kl):
                delta = tau_l - tau_k
                phi = None if delta == 0 else _transition(solver, t11, delta)[0].astype(float)
                pieces.append((phi, b1[:, idx_k], w_kl, b1[:, idx_l], d_b[:, idx_k], d_b[:, idx_l], delta))
    adjoint = None if discrete else solver.transposed()
    g_rows = rows1.astype(float)
    bound = np.empty(g_rows.shape[0])
    for i, g in enumerate(g_rows):
        q = np.outer(g, g)
        if discrete:
            with warnings.catch_warnings():  # an ill-conditioned Stein solve: a large Gramian, a large bound
                warnings.simplefilter("ignore", scipy.linalg.LinAlgWarning)
                gram = scipy.linalg.solve_discrete_lyapunov(t11.T, q)
        else:
            gram = adjoint.solve(q)
        total = np.sum(d_t * np.abs(gram @ t11 @ p if discrete else gram @ p))
        total += float(d_g[i] @ np.abs(p @ g))
        for phi, b_k, w_kl, b_l, db_k, db_l, delta in pieces:
            if phi is None:  # a variance piece B_k W_kk B_kᵀ
                total += np.sum(db_k * np.abs(gram @ b_k @ w_kl))
                continue
            # A delayed pair and its transpose: both B's and the transition change.
            total += np.sum(db_k * np.abs(phi.T @ gram @ b_l @ w_kl.T)) + np.sum(db_l * np.abs(gram @ phi @ b_k @ w_kl))
            fl = (b_k @ w_kl @ b_l.T) @ gram
            if discrete:
                powers = [np.eye(k)]
                for _ in range(int(delta) - 1):
                    powers.append(powers[-1] @ t11)
                j = sum(powers[int(delta) - 1 - m] @ fl @ powers[m] for m in range(int(delta)))
            else:
                # The upper right block of exp(Δ [[T, FL], [0, T]]): the Fréchet derivative of the
                # exponential at TΔ in the direction FL Δ, in float64 (a bound needs its size, not its
                # last digits; the extended-precision series of the block, whose norm holds FL, took
                # many squarings: 0.4–2 s per call on a bogie of three or four wheelsets).
                j = scipy.linalg.expm_frechet(t11 * delta, fl * delta, compute_expm=False, check_finite=False)
            total += np.sum(d_t * np.abs(j.T))
        bound[i] = 2.0 * SPLIT_SAFETY * total
    return bound


# -- the result --------------------------------------------------------------------------------
def output_index(outputs, name):
    """Position of output ``name`` in ``outputs``, or a :class:`SignalError` naming the outputs."""
    if not isinstance(name, str):
        raise SignalError(f"an output is named by a str, got {name!r}")
    try:
        return outputs.index(name)
    except ValueError:
        raise SignalError(f"no output {name!r}; outputs are {', '.join(outputs)}") from None


@dataclasses.dataclass(frozen=True, eq=False)
class CovarianceResult:
    r"""Stationary covariance of named outputs.

    Attributes
    ----------
    outputs : tuple of str
        The output names, in the order of ``matrix``.
    matrix : ndarray
        Output covariance; ``inf`` on the diagonal for outputs with a direct
        white-noise path (continuous time) and ``nan`` for their cross-covariances.
    state_covariance : ndarray
        :math:`P`, the stationary state covariance; where marginal modes were removed,
        that of the asymptotically stable part of the state.
    derivative_variance : ndarray
        Variance of each output's time derivative, ``inf`` where not finite, ``nan``
        in discrete time and where its estimated relative error exceeds ``rtol``
        (:meth:`derivative_std` then raises :class:`AccuracyError`).
    residual : float
        Largest relative residual of the refined Lyapunov (Sylvester) solutions.
    error : ndarray
        Estimated absolute error of each entry of ``matrix`` (0 where infinite).
    removed_modes : ndarray
        Eigenvalues of the marginal or unstable modes that neither the noise excites
        nor the outputs see, split off before the solve.
    dt : float or None
        Sampling time [s] of a discrete-time system.
    negligible : tuple of str
        Outputs the noise does not reach. Where every Markov parameter
        :math:`c_i A^k B` is an exact zero (a block structure), the variance, its covariances and
        the derivative's variance are exactly 0, with error 0. Where they are only within their
        rounding (a decoupling that holds to the rounding of rotated matrices), the variance is at
        most :math:`n\,\epsilon\,(|C||P||C|^T)_{ii}` (ε the float64 unit round-off), reported
        (≥ 0) with that level as its absolute error, no relative accuracy asked of it (its
        ``relative_error`` is then 1 or more). An output the noise reaches whose variance lies
        below that level is not listed here: the call raises :class:`AccuracyError` for it.
    derivative_relative_error : ndarray
        Estimated relative error of each entry of ``derivative_variance`` (0 where infinite).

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
    error: np.ndarray = None
    removed_modes: np.ndarray = dataclasses.field(default_factory=lambda: np.empty(0, dtype=complex))
    dt: float | None = None
    negligible: tuple[str, ...] = ()
    derivative_relative_error: np.ndarray = None

    def _index(self, name):
        return output_index(self.outputs, name)

    def variance(self, name):
        """Variance of output ``name`` (in its unit, squared); ``inf`` if not finite."""
        i = self._index(name)
        return float(self.matrix[i, i])

    def std(self, name):
        """Standard deviation of output ``name`` (in its unit); ``inf`` if not finite."""
        return math.sqrt(self.variance(name))

    def covariance(self, a, b):
        """Cross-covariance :math:`E[\\tilde y_a \\tilde y_b]` (product of the units); ``nan`` if either is infinite.

        Examples
        --------
        >>> import control as ct
        >>> sys = ct.ss([[-1.0]], [[1.0]], [[1.0], [2.0]], [[0.0], [0.0]], inputs=["w"], outputs=["a", "b"])
        >>> res = covariance(sys)
        >>> round(res.covariance("a", "b"), 12), round(res.correlation("a", "b"), 12)
        (1.0, 1.0)
        """
        return float(self.matrix[self._index(a), self._index(b)])

    def correlation(self, a, b):
        """Correlation coefficient of outputs ``a`` and ``b`` [-]; ``nan`` if either is infinite or zero."""
        i, j = self._index(a), self._index(b)
        denominator = math.sqrt(self.matrix[i, i] * self.matrix[j, j])
        if not math.isfinite(denominator) or denominator == 0:
            return math.nan
        return float(self.matrix[i, j] / denominator)

    def relative_error(self, name):
        """Estimated relative error of the variance of ``name`` [-] (0 where infinite)."""
        i = self._index(name)
        v = self.matrix[i, i]
        if not math.isfinite(v):
            return 0.0
        if v > 0:
            return float(self.error[i, i] / v)
        return math.inf if self.error[i, i] > 0 else 0.0  # an exact zero (an output the noise cannot reach)

    def derivative_std(self, name):
        """Standard deviation of the time derivative of ``name`` [unit/s]; ``inf`` if not finite."""
        if self.dt is not None:
            raise SignalError("a discrete-time system has no time derivative of its outputs")
        i = self._index(name)
        value = float(self.derivative_variance[i])
        if math.isnan(value):
            estimate = float(self.derivative_relative_error[i])
            raise AccuracyError(
                f"the variance of the time derivative of output {name!r} is accurate to {estimate:.1e} "
                "(relative) only: the system is too ill-conditioned for the Lyapunov solve; rescale its "
                "states or pass a larger `rtol`", output=name, estimate=estimate)
        return math.sqrt(value)


# -- the engine --------------------------------------------------------------------------------
def covariance(system, outputs=None, *, noise_intensity=None, delays=None, rtol=DEFAULT_RTOL):
    r"""Stationary covariance of the named outputs of a system driven by white noise.

    Semantics as MATLAB's ``covar``; see the module documentation for the equations.

    Parameters
    ----------
    system : control.StateSpace or control.TransferFunction
        Continuous or discrete time (its ``dt``); every input a declared noise source.
    outputs : str or sequence of str, optional
        Output name or names; all outputs by default.
    noise_intensity : float, dict or array_like, optional
        :math:`W` (input units squared times seconds; per sample in discrete time);
        1 by default, the unit-intensity noise ``w`` of the shaping filters. See
        :func:`noise_model` for the forms and the declaration rule.
    delays : dict, optional
        ``{input: delay [s]}``: the named inputs carry one and the same source, each
        delayed by its value. Exact, no Padé approximation.
    rtol : float
        Relative accuracy required of every finite variance; :class:`AccuracyError`
        where the estimate cannot be brought below it.

    Returns
    -------
    CovarianceResult

    Raises
    ------
    StabilityError
        If a marginal or unstable mode is excited by the noise and seen by an output.
    AccuracyError
        If the estimated relative error of a requested variance exceeds ``rtol`` (the rounding of
        a marginal mode's split included), or the noise reaches an output whose variance lies
        below the rounding of the terms it is summed from.
    SignalError
        For an unknown output, an undeclared input or an invalid intensity or delay.

    Examples
    --------
    First-order filter :math:`\dot x = -a x + w`, :math:`\sigma^2 = 1/(2a)`:

    >>> import control as ct
    >>> sys = ct.ss([[-4.0]], [[1.0]], [[1.0], [-4.0]], [[0.0], [1.0]],
    ...             inputs=["w"], outputs=["x", "dx"])
    >>> res = covariance(sys)
    >>> res.variance("x"), res.variance("dx")
    (0.125, inf)

    One source through two inputs, the second :math:`\tau` later: for
    :math:`y = x_1 - x_2`, :math:`\dot x_i = -x_i + w(t - \tau_i)`,
    :math:`\sigma_y^2 = 1 - e^{-\tau}`:

    >>> two = ct.ss(-np.eye(2), np.eye(2), [[1.0, -1.0]], [[0.0, 0.0]], inputs=["w1", "w2"], outputs=["y"])
    >>> res = covariance(two, "y", delays={"w1": 0.0, "w2": 0.5})
    >>> bool(abs(res.variance("y") - (1 - math.exp(-0.5))) < 1e-14)
    True
    """
    system = _as_statespace(system)
    rtol = _real(rtol, "rtol", "-")
    if not 0 < rtol < 1:
        raise SignalError(f"`rtol` must be in (0, 1) [-], got {rtol:g}")
    # Extreme but finite entries (a stiffness of 1e300 [N/m]) make LAPACK fail or an intermediate
    # over- or underflow: one line naming the range of A, no traceback and no RuntimeWarning.
    # (Intermediates that leave the float range are caught by the checks of their results.)
    try:
        with np.errstate(all="ignore"):
            return _covariance(system, outputs, noise_intensity, delays, rtol)
    except RailstochError:
        raise
    except (np.linalg.LinAlgError, ArithmeticError, ValueError) as exc:
        detail = " ".join(str(exc).split())[:120] or type(exc).__name__
        raise _extreme_error(system, f"a numerical routine failed ({detail})") from None


def _extreme_error(system, reason):
    """The one-line error for a numerical failure of the solve, naming the range of A's entries."""
    text = ""
    a = np.abs(np.asarray(system.A, dtype=float))
    if a.size and np.all(np.isfinite(a)) and np.any(a > 0):
        i, j = np.unravel_index(int(np.argmax(a)), a.shape)
        labels = list(system.state_labels)
        text = (f"; the entries of its A span {float(a[a > 0].min()):.2g} to {float(a[i, j]):.2g} (the largest in "
                f"the row of state {labels[i]!r}, column {labels[j]!r})")
    return SignalError(f"cannot compute the covariance of {system.name}: {reason}{text}; "
                       "a parameter of extreme magnitude (a unit mistake?)")


def _covariance(system, outputs, noise_intensity, delays, rtol):
    """:func:`covariance` after its checks of ``system`` and ``rtol``."""
    discrete = _is_discrete(system)
    names, rows = _rows(system, outputs)
    if (delays is None and not discrete and rows and system.ninputs == 1
            and (noise_intensity is None or isinstance(noise_intensity, numbers.Real))):
        result = _one_source(system, names, rows, noise_intensity, rtol)
        if result is not None:
            return result
    noise = noise_model(system, noise_intensity, delays)
    a, b, c, d = (np.asarray(m, dtype=float) for m in (system.A, system.B, system.C, system.D))
    c, d = c.take(rows, axis=0), d.take(rows, axis=0)
    _check_finite(system, a, b, c, d)
    w = noise.intensity
    groups = _ONE_GROUP if delays is None else noise.groups()  # no delays: one group of every input
    if discrete:
        groups = [(int(round(t / float(system.dt))), idx) for t, idx in groups]
    top = float(_max(np.abs(a), axis=None)) if a.size and not discrete else 1.0
    if not (top == 0 or top >= SLOWEST_RATE):  # decay rates far below anything LAPACK resolves
        return _general(system, names, a, b, c, d, w, groups, discrete, rtol, scaled=True)
    result = _general(system, names, a, b, c, d, w, groups, discrete, rtol, scaled=False)
    if result is None:  # a variance beyond the float range: solved again in scaled units
        result = _general(system, names, a, b, c, d, w, groups, discrete, rtol, scaled=True)
    return result


def _scales(m, axis):
    """Powers of 2 that bring the largest |entry| along ``axis`` of ``m`` into [1/2, 1) (1 for a zero row)."""
    top = np.max(np.abs(m), axis=axis, initial=0.0)
    return np.array([math.ldexp(1.0, math.frexp(x)[1]) if x > 0 else 1.0 for x in np.atleast_1d(top).tolist()])


def _general(system, names, a, b, c, d, w, groups, discrete, rtol, *, scaled):
    r"""The general route, on the matrices of the requested outputs.

    ``scaled``: solved in units in which :math:`A`, :math:`B` and each output row
    :math:`[C_i\;D_i]` have entries of order 1, by powers of 2 (exact): time by
    :math:`\alpha` (:math:`\tilde A = \alpha A`, delays :math:`\tau/\alpha`), the state by
    :math:`\beta` (:math:`\tilde B = B/\beta`), output :math:`i` by :math:`\gamma_i\beta`. Then
    :math:`P = \alpha\beta^2\tilde P` and :math:`E[y_i y_j] = \alpha\beta^2\gamma_i\gamma_j
    E[\tilde y_i\tilde y_j]`, which the float range may not hold although the scaled solve does: a
    variance beyond it is an :class:`AccuracyError` naming the standard deviation, never a
    variance of 0 or ``inf``. Unscaled, returns ``None`` where an output's magnitude leaves
    :data:`VARIANCE_RANGE`, within which it is computed to full precision.
    """
    n = a.shape[0]
    n_out = c.shape[0]
    if scaled:
        time = float(_scales(a, None)[0]) if not discrete else 1.0
        if math.frexp(time)[1] % 2 == 0:  # time = 2^e with e odd: made even, so that √α is exact
            time *= 2.0
        alpha = 1.0 / time
        beta = float(_scales(b, None)[0])
        gamma = _scales(np.concatenate((c, d), axis=1), 1)
        a, b = a * alpha, b / beta
        c, d = c / gamma[:, None], d / (gamma * beta)[:, None]
        if not discrete:
            groups = [(tau / alpha, idx) for tau, idx in groups]
    white, white_derivative = _white_noise_paths(b, c, d, w, groups, discrete)
    reach = (a, b, c, w, len(groups) > 1)  # the whole model, for the outputs below their zero level

    # The forms C P Cᵀ and C A P Aᵀ Cᵀ are evaluated in extended precision; so is C A.
    c_long = c.astype(np.longdouble)
    form_rows = c_long if discrete else np.concatenate((c_long, np.dot(c_long, a.astype(np.longdouble))))
    removed = _NO_MODES
    back = None  # maps the solved coordinates back to the original ones where modes were removed
    split_share = None  # the split's bound relative to each output's variance, where modes were removed
    solver = LyapunovSolver(a, discrete=discrete) if n else None
    if n:
        modes = _marginal_modes(a, discrete) if _any_marginal(*solver.eigenvalue_parts, discrete) else None
        if modes is not None and np.any(modes[1]):
            b_noise = b @ _psd_sqrt(w)
            t11, u1, y_dec, u2, t22, removed = _split_marginal(system, a, b_noise, c, discrete, modes)
            # ζ₁ = (U₁ᵀ − Y U₂ᵀ) x; the outputs see x through C U₁ ζ₁ once the marginal part is gone.
            proj = u1.T - y_dec @ u2.T
            split = (a, b, form_rows, t22, u1, y_dec, u2, proj)
            a, b, c = t11, proj @ b, c @ u1
            form_rows = form_rows @ u1.astype(np.longdouble)
            back = u1
            n = a.shape[0]
            solver = LyapunovSolver(a, discrete=discrete) if n else None

    p, form_total, form_error, residual, magnitudes = _state_covariance(solver, a, b, w, groups, form_rows,
                                                                       rtol, n)
    if back is not None and n:
        # The split's own rounding: the kept model (T₁₁, (U₁ᵀ − Y U₂ᵀ)B, C U₁) is not exactly the stable
        # part of (A, B, C); its first-order effect on every form is added to the estimate.
        bound = _split_error(solver, a, p, b, w, groups, form_rows, split)
        form_error = form_error + np.sqrt(np.outer(bound, bound))
        with np.errstate(divide="ignore", invalid="ignore"):
            split_share = bound[:len(names)] / np.abs(form_total.diagonal()[:len(names)])
    extra = _discrete_direct_terms(a, b, c, d, w, groups) if discrete else None
    state = p if back is None else back @ p @ back.T
    if not scaled:
        if not _within_range(magnitudes, form_total, n_out):
            return None
    else:
        # Back to the caller's units: output row i by γ_i β √α, derivative row i by γ_i β / √α.
        root = math.sqrt(alpha)
        factor = gamma * beta * root
        factor = factor if discrete else np.concatenate((factor, gamma * beta / root))
        outer = np.multiply.outer(factor, factor)
        zero = (ZERO_RTOL * max(n, 1)) * magnitudes.diagonal()
        reached = np.abs(form_total.diagonal()) > zero
        with np.errstate(all="ignore"):
            unscaled = form_total * outer
        for i, name in enumerate(names):
            v = float(unscaled[i, i])
            if reached[i] and not white[i] and not _TINY <= v <= _HUGE:
                sigma_log10 = (0.5 * math.log2(abs(float(form_total[i, i]))) + math.log2(factor[i])) * math.log10(2)
                raise AccuracyError(
                    f"the variance of output {name!r} is beyond the float64 range (σ = {_power_of_ten(sigma_log10)} "
                    f"in its unit, σ² {'<' if v < _TINY else '>'} {_TINY if v < _TINY else _HUGE:.3g}); "
                    "express the output in a unit that brings σ nearer 1 (scale its row of C)",
                    output=name, estimate=math.inf)
        with np.errstate(all="ignore"):
            form_error = form_error * outer
            magnitudes = magnitudes * outer
            for i in range(n_out, form_total.shape[0]):  # a derivative variance beyond the range: unknown
                if reached[i] and not _TINY <= float(unscaled[i, i]) <= _HUGE:
                    form_error[i, i] = math.inf
        form_total = unscaled
        state = state * (alpha * beta * beta)
        removed = removed / alpha if removed.size else removed
        extra = extra * np.multiply.outer(gamma * beta, gamma * beta) if discrete else None
    try:
        return _result(names, n, form_total, form_error, magnitudes, white, white_derivative, rtol, state, residual,
                       removed, float(system.dt) if discrete else None, extra, reach)
    except AccuracyError as exc:
        if split_share is not None and exc.output in names and exc.estimate is not None:
            share = float(split_share[names.index(exc.output)])
            if share > 0.5 * exc.estimate:  # the split's own rounding is most of the error: say so
                raise AccuracyError(
                    f"the variance of output {exc.output!r} is accurate to {exc.estimate:.1e} (relative) only, "
                    f"{rtol:.0e} asked: splitting off the marginal mode(s) {format_eigenvalues(removed)} "
                    f"{'' if discrete else '[1/s] '}rounds at {share:.1e} of it in these coordinates (a stiff "
                    "coordinate mixed with the others); write each stiff coordinate in a state of its own, or "
                    "pass a larger `rtol`", output=exc.output, estimate=exc.estimate) from None
        slow = None if discrete or solver is None else _unresolved_slow_mode(exc, solver, 1.0 if not scaled else alpha,
                                                                             rtol)
        if slow is None:
            raise
        raise slow from None


#: LAPACK's ``dlamch('P')``, 2⁻⁵²: the relative precision with which ``trsyl`` sets its smallest divisor.
_LAPACK_PRECISION = 2.0**-52


def _unresolved_slow_mode(exc, solver, alpha, rtol):
    r"""An :class:`AccuracyError` naming the slowest mode where the float64 solve cannot resolve it, or ``None``.

    LAPACK's ``trsyl`` replaces a diagonal sum :math:`\lambda_i + \lambda_j` of the Schur form below
    :math:`s_{\min} = 2^{-52}\max_{kl}|T_{kl}|` by :math:`s_{\min}` (to avoid an overflow): a mode decaying at
    :math:`r < s_{\min}/2` has its variance :math:`1/(2r)` solved as :math:`1/s_{\min}`, each solve off by
    :math:`\eta = 1 - 2r/s_{\min}` relative, and the refinement contracts by that same factor, which stalls it
    (``CONTRACTION`` 1/2) for :math:`r < s_{\min}/4`. That is the figure the refusal gives, with the rates
    [1/s] (``alpha``: the factor of the scaled time units) instead of an estimate of ``inf``.
    """
    if exc.estimate is None or math.isfinite(exc.estimate) or solver.n == 0:
        return None
    real = np.abs(np.asarray(solver.eigenvalue_parts[0], dtype=float))
    rate = float(np.min(real))
    floor = _LAPACK_PRECISION * float(np.max(np.abs(solver.t)))
    if not 2.0 * rate < floor:
        return None
    eta = 1.0 - 2.0 * rate / floor
    fastest = float(np.max(real)) / alpha
    return AccuracyError(
        f"the variance of output {exc.output!r} is accurate to {eta:.1e} (relative) only, {rtol:.0e} asked: its "
        f"slowest mode decays at {rate / alpha:.3g} [1/s], below the {0.5 * floor / alpha:.3g} [1/s] to which a "
        f"Lyapunov solve in float64 resolves the rates of this model (2^-53 of the largest entry of its Schur form; "
        f"its fastest mode decays at {fastest:.3g} [1/s]); a time constant this long beside the others is a unit "
        "mistake, or a free mode (a decay rate of 0, split off where no output sees it)", output=exc.output, estimate=eta)


def _within_range(magnitudes, forms, n_out):
    """Whether every output's form and its magnitude lie inside :data:`VARIANCE_RANGE`."""
    low, high = VARIANCE_RANGE
    values = magnitudes.diagonal()[:n_out].tolist() + forms.diagonal()[:n_out].tolist()
    return all(low <= m <= high for m in values[:n_out]) and all(abs(v) <= high for v in values[n_out:])


def _power_of_ten(log10):
    """A positive number given by its decimal logarithm, as text (it may lie beyond the float range)."""
    exponent = math.floor(log10)
    return f"{10 ** (log10 - exponent):.3g}e{exponent:+d}"


def _one_source(system, names, rows, noise_intensity, rtol):
    r"""The common case, one noise input in continuous time without delays, in fewer steps.

    The same checks and the same arithmetic as the general route of :func:`covariance`
    (every number bit for bit the same), with fewer array round trips: one input of
    intensity :math:`W` needs no noise declaration and no grouping, :math:`B W B^T` is an
    outer product, the finiteness of :math:`A`, :math:`B`, :math:`C` is one sum of squares,
    stability is read off the Schur form that the solve needs anyway. Returns
    ``None`` where the general route is needed: a direct path :math:`D \ne 0`, marginal
    modes to split off, or no states.
    """
    if noise_intensity is None:
        weight = 1.0
    else:
        weight = _real(noise_intensity, "noise_intensity", "input unit² s")
        if weight < 0:
            raise SignalError(f"`noise_intensity` must be >= 0 [input unit² s], got {weight:g}")
    a = np.asarray(system.A, dtype=float)
    n = a.shape[0]
    d = np.asarray(system.D, dtype=float)
    if np.count_nonzero(d):  # a direct path, perhaps to another output
        d = d.take(rows, axis=0)
        if np.count_nonzero(d):
            return None
    else:
        d = d[:len(rows)]  # zeros of the requested outputs' shape
    if n == 0:
        return None
    b = np.asarray(system.B, dtype=float)
    c = np.asarray(system.C, dtype=float).take(rows, axis=0)
    # One finiteness check of A, B and C: a sum of squares is below LARGEST_ENTRY² where every
    # entry is finite and within it, and otherwise (or for many large entries) the exact check tells.
    a_flat, b_flat, c_flat = a.ravel(), b.ravel(), c.ravel()  # (views; a 1-D dot is one BLAS call)
    if not np.dot(a_flat, a_flat) + np.dot(b_flat, b_flat) + np.dot(c_flat, c_flat) < LARGEST_ENTRY**2:
        _check_finite(system, a, b, c, d)
    # The form rows [C; C A] in extended precision, C A formed in place.
    n_out = len(rows)
    form_rows = np.empty((2 * n_out, n), dtype=np.longdouble)
    form_rows[:n_out] = c
    np.dot(form_rows[:n_out], a.astype(np.longdouble), out=form_rows[n_out:])
    cb = np.dot(c, b)
    solver = LyapunovSolver(a)
    if _any_marginal(*solver.eigenvalue_parts, False):
        return None  # (the general route tells marginal from stiff, _marginal_modes)
    ref = solver.refine_noise(b[:, 0], weight, form_rows, rtol)
    forms, errors = ref.forms, ref.errors
    if np.count_nonzero(cb):
        if not _within_range(ref.magnitudes, forms, n_out):
            return None  # (the general route solves it in scaled units)
        # The derivative of an output that the noise reaches through C B is white.
        white = np.zeros(n_out, dtype=bool)
        white_derivative = _white_noise_paths(b, c, d, np.array([[weight]]), _ONE_GROUP, False)[1]
        return _result(names, n, forms, errors, ref.magnitudes, white, white_derivative, rtol,
                       ref.solution.astype(float), ref.residual, _NO_MODES, None, None,
                       (a, b, c, np.array([[weight]]), False))
    # As _result does, for outputs without white parts.
    values, errs = forms.diagonal().tolist(), errors.diagonal().tolist()
    zero_rtol = ZERO_RTOL * n
    magnitudes = ref.magnitudes.diagonal().tolist()
    low, high = VARIANCE_RANGE
    if not all(low <= m <= high for m in magnitudes[:n_out]):
        return None  # a variance beyond the float range (the general route solves it in scaled units)
    zero = [zero_rtol * m for m in magnitudes]
    if any(abs(values[i]) <= zero[i] for i in range(n_out)):  # an output the noise does not reach
        white = np.zeros(n_out, dtype=bool)
        return _result(names, n, forms, errors, ref.magnitudes, white, white, rtol,
                       ref.solution.astype(float), ref.residual, _NO_MODES, None, None,
                       (a, b, c, np.array([[weight]]), False))
    dvar, d_estimate = [], []
    for i in range(n_out, 2 * n_out):
        v, e, z = max(values[i], 0.0), errs[i], zero[i]
        estimate = 0.0 if e == 0 else e / max(v, z) if max(v, z) > 0 else math.inf
        d_estimate.append(estimate)
        dvar.append(v if estimate <= rtol else math.nan)
    if n_out == 1:  # one output: the same float operations on Python numbers, fewer array round trips
        cov = np.array([[values[0]]])
        err = np.array([[errs[0] + (0.5 * _EPS) * abs(values[0])]])
    else:
        cov = forms[:n_out, :n_out].copy()
        err = errors[:n_out, :n_out] + (0.5 * _EPS) * np.abs(cov)  # the value itself is rounded to float64
    # The test of _check_accuracy on the diagonal, in the same float operations (no variance here
    # is zero: each is above its zero level); where it fails, that function names the output.
    if not all(0 < v and (e + (0.5 * _EPS) * v) / v <= rtol for v, e in zip(values[:n_out], errs)):
        _check_accuracy(names, cov, err, [False] * n_out, rtol)
    return _fast_result(tuple(names), cov, ref.solution.astype(float), np.array(dvar), ref.residual, err,
                        np.array(d_estimate))


_RESULT_FIELDS = tuple(field.name for field in dataclasses.fields(CovarianceResult))


def _fast_result(outputs, matrix, state, dvar, residual, error, d_estimate):
    """A :class:`CovarianceResult` without removed modes, negligible outputs or a sampling time.

    The same object as the dataclass's own ``__init__`` builds, its fields set at once: the frozen
    ``__init__`` sets its ten fields one ``object.__setattr__`` call at a time, a few per cent of a
    call on the common route.
    """
    result = object.__new__(CovarianceResult)
    result.__dict__.update(zip(_RESULT_FIELDS, (outputs, matrix, state, dvar, residual, error, _NO_MODES, None, (),
                                                d_estimate)))
    return result


def _check_finite(system, *matrices):
    """Raise :class:`SignalError` naming the first of A, B, C, D that holds a nan or an infinity,
    or an entry beyond :data:`LARGEST_ENTRY`."""
    for label, m in zip("ABCD", matrices):
        bad = ~np.isfinite(m)
        if np.count_nonzero(bad):
            raise SignalError(f"the matrices of {system.name} must be finite, {label} holds {m[bad][0]}")
    for label, m in zip("ABCD", matrices):
        big = np.abs(m) > LARGEST_ENTRY
        if np.count_nonzero(big):
            raise SignalError(f"the matrices of {system.name} must have entries within ±{LARGEST_ENTRY:.0e} (the error "
                              f"estimates of the covariance square them), {label} holds {m[big][0]:.3g}; "
                              "a parameter of extreme magnitude (a unit mistake?)")


def _result(names, n, form_total, form_error, magnitudes, white, white_derivative, rtol, state, residual,
            removed, dt, extra, reach):
    """The result from the forms of the output rows (and, in continuous time, of their derivative rows).

    ``extra`` holds the direct terms of a discrete output covariance (``None`` in continuous time);
    ``reach`` the matrices ``(A, B, C, W, delayed)`` of the whole model (before any split, in the units
    solved in) by which an output below its zero level is told reached or not (:func:`_noise_reach`).
    """
    n_out = len(names)
    discrete = extra is not None
    # Per output and derivative, as Python numbers: a few of them, so this is the cheap way.
    values, errors = form_total.diagonal().tolist(), form_error.diagonal().tolist()
    # Zero to working precision: below the float64 rounding of the terms it is summed from, which the
    # rounding of the system's own matrices perturbs as much. Such an output is negligible only where
    # the noise does not reach it (exactly, or to the rounding of the matrices); one it reaches is
    # unresolved, and refused below unless a direct term (discrete time) resolves its sum.
    zero = [(ZERO_RTOL * n) * m for m in magnitudes.diagonal().tolist()]
    white_list = white.tolist()
    below = [abs(values[i]) <= zero[i] and not white_list[i] for i in range(n_out)]
    reach_of = [_noise_reach(reach, i) if z else None for i, z in enumerate(below)]
    negligible = [r is not None and r[0] != "reached" for r in reach_of]
    exact = [r is not None and r[0] == "exact" for r in reach_of]
    cov = form_total[:n_out, :n_out].copy()
    err = form_error[:n_out, :n_out]
    if any(below):
        err = err.copy()
        for i in (i for i, z in enumerate(below) if z):
            err[i, i] = max(err[i, i], zero[i])
            cov[i, i] = max(cov[i, i], 0.0)
        for i in (i for i, z in enumerate(exact) if z):  # y_i ≡ 0: its variance and covariances are exact zeros
            cov[i, :] = cov[:, i] = 0.0
            err[i, :] = err[:, i] = 0.0
    if discrete:
        cov += extra
        err = err + np.abs(extra) * 4 * _EPS
        dvar = np.full(n_out, np.nan)
        d_estimate = np.full(n_out, np.nan)
    else:
        # The derivative rows follow the output rows: the variances are the rest of the diagonal.
        # Their accuracy is judged as that of the outputs (against the zero level likewise); one
        # that misses rtol is NaN, and asking for it (`derivative_std`) raises AccuracyError.
        dvar_list, d_list = [], []
        for i, is_white in enumerate(white_derivative.tolist()):
            v, e, z = max(values[n_out + i], 0.0), errors[n_out + i], zero[n_out + i]
            estimate = 0.0 if is_white or e == 0 else e / max(v, z) if max(v, z) > 0 else math.inf
            if exact[i]:  # the derivative of an output that is exactly 0
                v, estimate = 0.0, 0.0
            d_list.append(estimate)
            dvar_list.append(math.inf if is_white else v if estimate <= rtol else math.nan)
        dvar, d_estimate = np.array(dvar_list), np.array(d_list)

    err = err + (0.5 * _EPS) * np.abs(cov)  # the value itself is rounded to float64
    for i, r in enumerate(reach_of):
        if r is not None and r[0] == "reached":
            v, e = float(cov[i, i]), float(err[i, i])
            estimate = e / v if v > 0 else math.inf
            if not estimate <= rtol:
                raise AccuracyError(
                    f"the variance of output {names[i]!r} is not resolved: the solve gives {v:.3g} [output unit²], "
                    f"below the rounding {zero[i]:.3g} [output unit²] of the terms it is summed from, yet the noise "
                    f"reaches it (a Markov parameter C Aᵏ B is {r[1]:.1e} times its rounding); write each stiff "
                    "coordinate in a state of its own, or rescale the states", output=names[i], estimate=estimate)
    _check_accuracy(names, cov, err, [w or z for w, z in zip(white_list, below)], rtol)
    if np.count_nonzero(white):
        cov[white, :] = np.nan
        cov[:, white] = np.nan
        cov[white, white] = np.inf
        err[white, :] = 0.0
        err[:, white] = 0.0
    return CovarianceResult(tuple(names), cov, state, dvar, residual, err, removed, dt,
                            tuple(name for name, z in zip(names, negligible) if z), d_estimate)


def _integers(m):
    """The entries of a float64 matrix as Python integers, all times one power of 2 (exact), as an object array."""
    flat = np.asarray(m, dtype=float).ravel().tolist()
    parts = [math.frexp(x) for x in flat]
    low = min((e for x, (_, e) in zip(flat, parts) if x != 0), default=0)
    return np.array([int(f * 2**53) << (e - low) if x != 0 else 0 for x, (f, e) in zip(flat, parts)],
                    dtype=object).reshape(np.shape(m))


def _noise_reach(reach, i):
    r"""Whether the noise reaches output ``i``: ``("exact",)``, ``("rounding",)`` or ``("reached", ratio)``.

    ``"exact"``: every Markov parameter :math:`c_i A^k B_j` (:math:`k < n`, every input :math:`j` that
    carries noise) is an exact zero, evaluated in integers from the float64 entries (each a dyadic
    rational, so without rounding): :math:`y_i \equiv 0` (Cayley–Hamilton), with delays too; a block
    structure gives these zeros. ``"rounding"``: each :math:`\lVert c_i A^k B W^{1/2}\rVert` (each delayed
    column on its own) is within ``DECOUPLED_ROUNDING`` times its rounding bound :math:`(k+2)\,n\,\epsilon
    \,|c_i||A|^k|B||W^{1/2}|`, the rule by which a marginal mode is split off as not reaching the outputs:
    the noise reaches the output only through couplings at the rounding level of the matrices, and its
    variance, quadratic in them, is of order :math:`\epsilon^2` of the magnitudes, far below the zero level.
    Otherwise the output is reached, with the largest ratio of a Markov parameter to its bound.
    """
    a, b, c, w, delayed = reach
    n = a.shape[0]
    live = np.flatnonzero(np.any(w != 0, axis=1))
    if live.size == 0 or n == 0 or not np.count_nonzero(c[i]):
        return ("exact",)
    a_int, b_int = _integers(a), _integers(b[:, live])
    row = _integers(c[i])
    for _ in range(n):
        if any(row.dot(b_int)):
            break
        row = row.dot(a_int)
    else:
        return ("exact",)
    if delayed:
        b_noise = b[:, live] * np.sqrt(np.abs(np.diag(w)[live]))
    else:
        b_noise = b @ _psd_sqrt(w)
    a_abs, b_abs = np.abs(a), np.abs(b_noise)
    row, row_abs = c[i].astype(float), np.abs(c[i]).astype(float)
    worst = 0.0
    for k in range(n):
        markov = float(np.linalg.norm(row @ b_noise))
        bound = (k + 2) * n * _EPS * float(np.linalg.norm(row_abs @ b_abs))
        if markov > 0:
            worst = max(worst, markov / bound if bound > 0 else math.inf)
        top = float(np.max(row_abs @ a_abs, initial=0.0))
        if not top > 0 or not math.isfinite(top):
            break
        row, row_abs = (row @ a) / top, (row_abs @ a_abs) / top  # the power divided out: no overflow
    return ("rounding",) if worst <= DECOUPLED_ROUNDING else ("reached", worst)


def _white_noise_paths(b, c, d, w, groups, discrete):
    r"""Outputs with a direct white-noise path, and outputs whose derivative has one.

    Per group, :math:`D_k W_{kk} D_k^T` and :math:`C B_k W_{kk} B_k^T C^T`; each is
    zero where :math:`D` (or :math:`C B`) is, and is then not formed. Only continuous
    time has either: a discrete output has no white part and no derivative.
    """
    white = np.zeros(c.shape[0], dtype=bool)
    if discrete:
        return white, white
    cb = c @ b
    has_direct, has_derivative_path = np.count_nonzero(d), np.count_nonzero(cb)
    if not (has_direct or has_derivative_path):
        return white, white.copy()
    w_max = float(np.max(np.abs(w))) if w.size else 0.0

    def reaches(m):
        """Rows of m through which the noise passes: Σ_k (M_k W_kk M_kᵀ)_ii above rounding."""
        total = 0.0
        for _, idx in groups:
            total = total + np.einsum("ij,jk,ik->i", m[:, idx], _block(w, idx, idx), m[:, idx])
        return total > INTENSITY_RTOL * np.maximum(np.einsum("ij,ij->i", m, m) * w_max, _TINY)

    if has_direct:
        white = reaches(d)
    return white, (white | reaches(cb)) if has_derivative_path else white.copy()


def _noise_term(b, w):
    """B W Bᵀ in extended precision; for one input the outer product, the same numbers as the matrix product."""
    if b.shape[1] == 1:
        column = b[:, 0].astype(np.longdouble)
        weight = float(w[0, 0])
        return np.multiply.outer(column if weight == 1.0 else column * weight, column)
    b_long = b.astype(np.longdouble)
    return np.dot(np.dot(b_long, w.astype(np.longdouble)), b_long.T)  # as ``@``, bit for bit, and cheaper


def _psd_sqrt(w):
    vals, vecs = np.linalg.eigh(w)
    return vecs * np.sqrt(np.clip(vals, 0.0, None))


def _expm_long(a, delta, extra_squarings=0):
    """e^{AΔ} in extended precision: Taylor series of degree 18 after scaling by 2^-s, ‖AΔ/2^s‖₁ ≤ 1/2.

    The truncation error of the series is below 0.5^19/19! ≈ 1.6e-23 relative, under the
    longdouble rounding; the s squarings then keep the relative accuracy of a stable A's
    exponential to a few ulps of longdouble per squaring.
    """
    m = a.astype(np.longdouble) * np.longdouble(delta)
    norm = float(np.max(np.sum(np.abs(m), axis=0)))
    s = max(0, math.ceil(math.log2(norm)) + 1) + extra_squarings if norm > 0 else 0
    x = m / np.longdouble(2.0**s)
    eye = np.eye(a.shape[0], dtype=np.longdouble)
    t = eye.copy()
    for k in range(18, 0, -1):  # Horner: I + X(I + X/2(I + …))
        t = eye + (x @ t) / np.longdouble(k)
    for _ in range(s):
        t = t @ t
    return t


def _transition(solver, a, delta):
    """e^{AΔ} (continuous, Δ [s]) or A^Δ (discrete, Δ in steps), and a second evaluation.

    In continuous time both are computed in extended precision from the balanced matrix,
    with one squaring more for the second; the difference of the forms built from the two
    estimates the error that the transition matrix contributes. In discrete time both are
    A^Δ in extended precision, exact to its rounding.
    """
    if solver.discrete:
        phi = np.linalg.matrix_power(a.astype(np.longdouble), int(delta))
        return phi, phi
    d = solver.d
    ratio = (d[:, None] / d[None, :]).astype(np.longdouble)
    return _expm_long(solver.a, delta) * ratio, _expm_long(solver.a, delta, extra_squarings=1) * ratio


def _state_covariance(solver, a, b, w, groups, rows, rtol, n):
    """P and the forms rows·P·rowsᵀ with their error estimates, for grouped (delayed) inputs."""
    m = rows.shape[0]
    if n == 0:
        return np.zeros((0, 0)), np.zeros((m, m)), np.zeros((m, m)), 0.0, np.zeros((m, m))
    if len(groups) == 1:
        ref = solver.refine(_noise_term(b, w), rows, rows, rtol=rtol, symmetric=True)
        return ref.solution.astype(float), ref.forms, ref.errors, ref.residual, ref.magnitudes
    b_long, w_long = b.astype(np.longdouble), w.astype(np.longdouble)
    pieces = []
    for k, (tau_k, idx_k) in enumerate(groups):
        for tau_l, idx_l in groups[k:]:
            w_kl = _block(w_long, idx_k, idx_l)
            if w_kl.any():
                pieces.append((tau_l - tau_k, (b_long[:, idx_k], w_kl, b_long[:, idx_l]), tau_l == tau_k))
    pieces.sort(key=lambda piece: not piece[2])  # the variance terms first: they set the scale
    transitions = {delta: _transition(solver, a, delta) for delta, _, same in pieces if not same}
    # Each of the K pieces is asked for rtol/K of the scale, so that their estimates add up to
    # rtol; where the delayed terms cancel part of the variance terms, the scale of the total
    # is smaller than that of the pieces and the assembly is repeated once, tighter.
    share = rtol / len(pieces)
    for _ in range(2):
        p, total, error, residual, magnitudes = _assemble(solver, rows, pieces, transitions, share, rtol)
        # A variance that is zero to working precision is judged against that level instead.
        v = np.maximum(np.abs(np.diag(total)), (ZERO_RTOL * n) * np.diag(magnitudes))
        need = rtol * np.sqrt(np.outer(v, v))
        if np.all(error <= need) or not np.all(np.isfinite(error)):
            break
        with np.errstate(divide="ignore", invalid="ignore"):
            share = share * max(float(np.min(np.where(error > 0, need / error, np.inf))), 1e-6) / 2
    return p.astype(float), total, error, residual, magnitudes


def _assemble(solver, rows, pieces, transitions, rtol, settle_rtol):
    r"""Solve every piece of the delayed covariance and add them up, with their error estimates.

    A cross piece :math:`E = e^{A\Delta} X_{kl}` is not formed as a product: since
    :math:`e^{A\Delta}` commutes with :math:`A`, it solves
    :math:`A E + E A^T + (e^{A\Delta} B_k) W_{kl} B_l^T = 0` directly, and only the vectors
    :math:`e^{A\Delta} B_k` are needed; the error they carry is estimated from their second
    evaluation, through one more solve.
    """
    n, m = solver.n, rows.shape[0]
    p = np.zeros((n, n), dtype=np.longdouble)
    total = np.zeros((m, m))
    error = np.zeros((m, m))
    magnitudes = np.zeros((m, m))
    residual = 0.0

    def add(ref, cross=False, extra_error=0.0):
        nonlocal p, total, error, magnitudes, residual
        if cross:  # the piece and its transpose
            p += ref.solution + ref.solution.T
            total += ref.forms + ref.forms.T
            error += ref.errors + ref.errors.T + extra_error
            magnitudes += ref.magnitudes + ref.magnitudes.T
        else:
            p += ref.solution
            total += ref.forms
            error += ref.errors
            magnitudes += ref.magnitudes
        residual = max(residual, ref.residual)

    def scale_of_total():
        # A variance that is zero to working precision is judged against that level instead.
        v = np.maximum(np.abs(np.diag(total)), (ZERO_RTOL * n) * np.diag(magnitudes))
        return np.sqrt(np.outer(v, v))

    # The variance pieces, each judged by its own scale. One whose corrections stall at that scale
    # (a piece that hardly reaches an output which the others excite, such as the middle wheelset
    # of a bogie and the frame pitch: its forms are rounding noise of no weight in the sum) is
    # solved again, judged by the scale of the sum of all the pieces.
    variance = [b_k @ w_kl @ b_l.T for _, (b_k, w_kl, b_l), same in pieces if same]
    first = [solver.refine(f, rows, rows, rtol=rtol, symmetric=True, settle_rtol=settle_rtol) for f in variance]
    if not all(ref.converged.all() for ref in first):
        for ref in first:
            total += ref.forms
            magnitudes += ref.magnitudes
        scales = scale_of_total()
        total[...] = 0.0
        magnitudes[...] = 0.0
        first = [ref if ref.converged.all() else
                 solver.refine(f, rows, rows, rtol=rtol, scales=scales, symmetric=True, settle_rtol=settle_rtol)
                 for f, ref in zip(variance, first)]
    for ref in first:
        add(ref)
    diag_scale = scale_of_total()
    for delta, (b_k, w_kl, b_l), same in pieces:
        if not same:
            phi, phi_check = transitions[delta]
            ref = solver.refine((phi @ b_k) @ w_kl @ b_l.T, rows, rows, rtol=rtol, scales=diag_scale,
                                symmetric=False, settle_rtol=settle_rtol)
            shift = solver.solve((((phi - phi_check) @ b_k) @ w_kl @ b_l.T).astype(float))
            phi_err = np.abs(rows.astype(float) @ shift @ rows.astype(float).T)
            add(ref, cross=True, extra_error=phi_err + phi_err.T)
    return p, total, error, residual, magnitudes


def _discrete_direct_terms(a, b, c, d, w, groups):
    """Direct terms of a discrete output covariance: D W Dᵀ and the delayed state–input correlation."""
    out = np.zeros((c.shape[0], c.shape[0]))
    for steps_k, idx_k in groups:
        out += d[:, idx_k] @ _block(w, idx_k, idx_k) @ d[:, idx_k].T
        for steps_l, idx_l in groups:
            if steps_k > steps_l:
                term = c @ np.linalg.matrix_power(a, steps_k - steps_l - 1) @ b[:, idx_l] \
                    @ _block(w, idx_l, idx_k) @ d[:, idx_k].T
                out += term + term.T
    return out


def _check_accuracy(names, cov, err, white, rtol):
    # A few outputs: plain floats, whose division gives inf or nan as numpy's would, without warnings.
    variances, errors, whites = cov.diagonal().tolist(), err.diagonal().tolist(), list(white)
    for name, v, e, is_white in zip(names, variances, errors, whites):
        estimate = e / abs(v) if v != 0 else (math.inf if e > 0 else 0.0)
        if not is_white and not estimate <= rtol:
            raise AccuracyError(
                f"the variance of output {name!r} is accurate to {estimate:.1e} (relative) only, "
                f"{rtol:.0e} asked: the system is too ill-conditioned for the Lyapunov solve; "
                "rescale its states or pass a larger `rtol`",
                output=name, estimate=estimate,
            )
    for name, v, is_white in zip(names, variances, whites):
        if not is_white and v < 0:  # pragma: no cover - excluded by the estimate above, kept as a guard
            raise AccuracyError(f"the variance of output {name!r} came out negative ({v:.3g})",
                                output=name, estimate=math.inf)


def upcrossing_rate(sigma, sigma_derivative, k):
    r"""Rice rate [1/s] of up-crossings of the level :math:`\bar y + k\sigma`.

    Parameters
    ----------
    sigma : float
        :math:`\sigma_y > 0`, standard deviation of the stationary Gaussian process.
    sigma_derivative : float
        :math:`\sigma_{\dot y} \ge 0`, standard deviation of its derivative [unit/s].
    k : float
        Level above the mean in standard deviations [-], finite.

    Examples
    --------
    >>> round(upcrossing_rate(1.0, 2 * math.pi, 0.0), 12)
    1.0
    >>> upcrossing_rate(-1.0, 1.0, 3.0)
    Traceback (most recent call last):
    ...
    railstoch.SignalError: `sigma` must be > 0 [unit], got -1
    """
    sigma = _real(sigma, "sigma", "unit")
    if sigma_derivative != math.inf:  # an infinite rate is the honest answer for a white derivative
        sigma_derivative = _real(sigma_derivative, "sigma_derivative", "unit/s")
    k = _real(k, "k", "-")
    if not sigma > 0:
        raise SignalError(f"`sigma` must be > 0 [unit], got {sigma:g}")
    if not sigma_derivative >= 0:
        raise SignalError(f"`sigma_derivative` must be >= 0 [unit/s], got {sigma_derivative:g}")
    return sigma_derivative / (2 * math.pi * sigma) * math.exp(-0.5 * k * k)
