r"""Creep-force (adhesion) laws of the powered wheelset: the full law, its operating point,
its adhesion optimum and its linearisation at each running speed.

Every function takes an :class:`~railstoch.Adhesion` and arrays in SI units; the force
:math:`F` [N] is the longitudinal creep force of the whole wheelset (both wheels), a
function of the slip velocity :math:`w = r\dot\varphi_k - \dot x_0` [m/s], of the
normal load :math:`T` [N] of the wheelset (both wheels) and of the running speed
:math:`v` [m/s]. A normal load :math:`T \le 0` (the wheel lifts off) carries no
force: the contact takes no tension.

The laws, chosen by ``Adhesion.law``:

``"constant"`` (the paper's, eqs. 18–20; the default)
    :math:`F = \beta w T`: a constant creep slope :math:`\beta` [s/m], no optimum.

``"kalker"`` (Kalker's linear theory)
    :math:`F = k_x \dfrac{w}{v}\dfrac{T}{T_0}`, with :math:`k_x` [N] the longitudinal
    creep stiffness of the wheelset (twice Kalker's :math:`f_{11} = G a b c_{11}` of one
    wheel) at the static load :math:`T_0`, and :math:`\xi = w/v` the creepage. The
    stiffness is taken proportional to the load, so that at a fixed creepage
    :math:`\partial F/\partial T = F_0/T_0 = \mu_0`, as in the paper's :math:`\mu T`
    form. (With Hertzian contact :math:`f_{11} \propto ab \propto T^{2/3}` and the load
    sensitivity would be :math:`\tfrac23 F_0/T_0`; see ``docs/adhesion.md``.)

``"polach"`` (Polach, Wear 258 (2005) 992–1000, eqs. 2–4 there, with the reduction factors)
    For each wheel of load :math:`Q = T/2`,

    .. math::

        F_w = \frac{2Q\mu}{\pi}\left[\frac{k_A\varepsilon}{1 + (k_A\varepsilon)^2}
              + \arctan(k_S\varepsilon)\right],\qquad
        \varepsilon = \frac{2}{3}\frac{C\pi a^2 b}{Q\mu}\,\xi ,\qquad
        \mu = \mu_s\left[(1 - A)e^{-B|w|} + A\right],

    and :math:`F = 2F_w`. The contact semi-axes follow Hertz, :math:`a, b \propto
    Q^{1/3}`, from their values at the static load, so :math:`a^2 b \propto T` and
    :math:`\varepsilon` does not depend on the load: :math:`F \propto T` at a fixed
    creepage, and again :math:`\partial F/\partial T = F_0/T_0 = \mu_0`. The contact
    enters only through :math:`K_c = C a_0^2 b_0` [N] (one wheel at the static load);
    without :math:`C, a, b` it comes from the creep stiffness :math:`k_x`: with
    :math:`k_A = k_S = 1` Polach's law has Kalker's initial slope, which gives
    :math:`K_c = 3k_x/16`.

The operating point solves :math:`F(w_0, T_0, v) = F_{k0} = \mu_0 T_0` (the tractive
effort; ``adhesion_coefficient`` keeps its meaning of utilised adhesion, so
:math:`M_0 = r\mu_0 T_0` is the same for every law), and the drive model uses the
slope :math:`\partial F/\partial w` [N s/m] and the load sensitivity
:math:`\partial F/\partial T` at a fixed creepage [-] there, per speed.

Examples
--------
>>> from railstoch import default_scenario
>>> a = default_scenario().adhesion
>>> [float(x) for x in linearisation(a, 20.0)]  # [T0 β [N s/m], μ0 [-]]: the paper's constant law
[441450.0, 0.15]
"""

from __future__ import annotations

import dataclasses
import math
import operator

import numpy as np

from ._errors import ParameterError
from ._validate import real_array, shown

__all__ = [
    "ADHESION_LAWS",
    "ADHESION_PRESETS",
    "adhesion_optimum",
    "creep_force",
    "drive_columns",
    "linearisation",
    "operating_point",
    "speed_dependent",
    "summary_lines",
]

#: The creep-force laws, by the name of ``[adhesion] law``.
ADHESION_LAWS = ("constant", "kalker", "polach")

#: Recommended parameter sets of Polach's law (``[adhesion] preset``): maximum friction
#: :math:`\mu_s` (Polach's :math:`\mu_0`), :math:`A = \mu_\infty/\mu_s`, :math:`B` [s/m],
#: :math:`k_A`, :math:`k_S` [-]. Polach, "Creep forces in simulations of traction vehicles
#: running on adhesion limit", Wear 258 (2005) 992–1000, table of recommended parameters
#: for dry and wet rail (see ``docs/adhesion.md`` for the source check). The contact
#: (:math:`C, a, b` or the creep stiffness) is not part of a preset.
ADHESION_PRESETS = {
    "polach_dry": {"static_friction": 0.55, "friction_ratio": 0.40, "friction_decay": 0.60,
                   "adhesion_reduction": 1.00, "slip_reduction": 0.40},
    "polach_wet": {"static_friction": 0.30, "friction_ratio": 0.40, "friction_decay": 0.20,
                   "adhesion_reduction": 0.30, "slip_reduction": 0.10},
}

#: The fields a preset fills: the keys of every entry of :data:`ADHESION_PRESETS`.
PRESET_FIELDS = tuple(dict.fromkeys(key for values in ADHESION_PRESETS.values() for key in values))


class PresetValue(float):
    """A field value that ``Adhesion.preset`` filled in, not one the user gave: a float that
    remembers where it came from.

    ``dataclasses.replace`` hands every field value back to ``Adhesion`` as it is, so a copy
    with another preset (or law) can tell the values to fill again from those to keep; a
    plain ``float(value)`` is a value given. In every computation it is the float it holds.

    Examples
    --------
    >>> x = PresetValue(0.55)
    >>> x, x == 0.55, type(x * 2) is float, type(x * np.float64(2.0)) is np.float64
    (0.55, True, True, True)
    """

    __slots__ = ()

    # Arithmetic as the plain float's, to the type of the result: Python would try the float
    # methods of a subclass first and turn a NumPy scalar operand into a float (0.0 then
    # divides with a ZeroDivisionError, not to inf as NumPy's).
    def __neg__(self):
        return -float(self)

    def __pos__(self):
        return float(self)

    def __abs__(self):
        return abs(float(self))


def _plain_float_operator(op, reflected):
    if reflected:
        return lambda self, other: op(other, float(self))
    return lambda self, other: op(self.__float__(), other)


for _name in ("add", "sub", "mul", "truediv", "floordiv", "mod", "pow"):
    setattr(PresetValue, f"__{_name}__", _plain_float_operator(getattr(operator, _name), False))
    setattr(PresetValue, f"__r{_name}__", _plain_float_operator(getattr(operator, _name), True))
setattr(PresetValue, "__divmod__", _plain_float_operator(divmod, False))
setattr(PresetValue, "__rdivmod__", _plain_float_operator(divmod, True))
del _name


#: Step of the complex-step derivative [in units of the variable]: the derivative
#: Im f(x + ih)/h has no subtraction, so its error is O(h²) relative with no rounding
#: penalty; 1e-30 of the variable puts the O(h²) term far below the double precision.
_COMPLEX_STEP = 1e-30

#: Most iterations of the safeguarded Newton iteration for the optimum and for the operating
#: point [-]. Each iteration either takes Newton's step inside the bracket or, where that step
#: leaves it, halves the bracket in log w; the grid's bracket is ln(10)/6 = 0.38 wide, so 60
#: halvings alone would bring it below 3e-19 (under one unit in the last place of log w). Newton's
#: steps converge quadratically from the grid's bracket: 3 to 5 iterations in the laws tested.
_ITERATIONS = 60

#: The iteration stops where Newton's step in x = log w is below this many units of rounding of x
#: [-]: the computed function is itself only known to some ε|F| there, so a step below a few ε
#: is rounding noise, not progress.
_STEP_ULPS = 4.0

#: A bracket narrower than this fraction of w [-] in which Newton's steps no longer shrink is halved
#: from there on: Newton's steps wander within the computed function's rounding band (some 1e-13 of
#: w where the slope has collapsed, at 99.999 % of the optimum, or at a nearly double maximum), while
#: the halvings reach rounding in a dozen steps. On the ordinary rising branch the steps converge
#: quadratically and never stall.
_STALL_WIDTH = 1e-11

#: Iterations of the last call of :func:`_newton` (for the tests of its convergence) [-].
_last_iterations = 0

#: Bracket of the slip velocity searched for the optimum [m/s]: from far below any
#: micro-slip to a wheel spinning at 1000 m/s.
_W_LOW, _W_HIGH = 1e-12, 1e3

#: Points of the log grid on which the first fall of F(w) is looked for [-]: 6 per
#: decade over the 15 decades, so that the optimum and the minimum after it (the fall of
#: the friction coefficient, over 1/B ~ 1 m/s, and the slow rise of arctan(k_S ε) towards
#: μ_s A T, decades further) never fall into one grid step.
_GRID = 6 * 15 + 1


def law_name(adhesion):
    """The law of ``adhesion`` by name (``None`` is the paper's ``"constant"``).

    Examples
    --------
    >>> from railstoch import default_scenario
    >>> law_name(default_scenario().adhesion)
    'constant'
    """
    return getattr(adhesion, "law", None) or "constant"


def replaced_law_message(adhesion):
    """The warning for a user's drive block under a scenario whose creep law is not the paper's
    (or has a relaxation length), or ``None``: the block replaces the drive and with it the creep
    law, whose per-speed linearisation it does not receive (its links read the fields as they are,
    e.g. ``adhesion.creep_slope``, 0 [s/m] when a law file leaves it out).

    Examples
    --------
    >>> from railstoch import default_scenario
    >>> replaced_law_message(default_scenario().adhesion) is None
    True
    """
    if not speed_dependent(adhesion):
        return None
    relaxation = getattr(adhesion, "relaxation_length", None)
    law = f"creep law {law_name(adhesion)!r}" + (f" with relaxation_length {relaxation:g} [m]" if relaxation else "")
    return (f"the scenario's {law} does not enter a user's drive block: the block replaces the drive and its "
            f"creep law (its parameters read the fields as they are, adhesion.creep_slope = "
            f"{adhesion.creep_slope:g} [s/m]); write the law's linearisation into the block (a parameter linked "
            "to 'speed') or use the built-in drive")


def speed_dependent(adhesion):
    """Whether the linearised drive depends on the running speed: a law other than the
    paper's constant one, or a creep relaxation length.

    Examples
    --------
    >>> from railstoch import default_scenario
    >>> speed_dependent(default_scenario().adhesion)
    False
    """
    return law_name(adhesion) != "constant" or getattr(adhesion, "relaxation_length", None) is not None


def _speed(speed):
    v = real_array("speed", speed, "m/s", keep_shape=True)
    if not np.all(v > 0):
        raise ParameterError(f"`speed` must be > 0 [m/s], got {shown(v[~(v > 0)].ravel()[0])}")
    return v


def _adhesion(adhesion):
    """``adhesion`` if it is an :class:`~railstoch.Adhesion` (by its fields), else a ParameterError."""
    if not all(hasattr(adhesion, key) for key in ("adhesion_coefficient", "static_wheel_load", "creep_slope")):
        raise ParameterError(f"`adhesion` must be a railstoch Adhesion, got {shown(adhesion)}")
    return adhesion


def contact_factor(adhesion):
    r""":math:`K_c = C a_0^2 b_0` [N] of Polach's law (one wheel at the static load), from
    ``contact_shear_stiffness`` and the semi-axes, or else :math:`3k_x/16` from the creep
    stiffness (Polach's law with :math:`k_A = k_S = 1` then has Kalker's initial slope)."""
    c = adhesion.contact_shear_stiffness
    if c is not None:
        return c * adhesion.contact_semi_axis_a**2 * adhesion.contact_semi_axis_b
    return 3.0 * adhesion.creep_stiffness / 16.0


def _friction(adhesion, w_abs):
    """Polach's falling friction coefficient μ(|w|) [-]."""
    a = adhesion.friction_ratio
    return adhesion.static_friction * ((1.0 - a) * np.exp(-adhesion.friction_decay * w_abs) + a)


def _force(adhesion, w, t, v):
    """The law for arrays ``w``, ``t``, ``v`` (real or complex: complex-step safe); a force beyond
    the float range is ``inf``, not a warning."""
    with np.errstate(over="ignore", divide="ignore", invalid="ignore"):
        return _force_terms(adhesion, w, t, v)


def _force_terms(adhesion, w, t, v):
    law = law_name(adhesion)
    loaded = np.real(t) > 0
    if law == "constant":
        f = adhesion.creep_slope * w * t
    elif law == "kalker":
        f = adhesion.creep_stiffness * (w / v) * (t / adhesion.static_wheel_load)
    else:
        sign = np.where(np.real(w) < 0, -1.0, 1.0)
        w_abs = w * sign  # |w|, analytic in w (no abs of a complex number)
        mu = _friction(adhesion, w_abs)
        # ε = (2/3) C π a² b ξ / (Q μ) with Q = T/2 and a² b = a0² b0 T/T0 (Hertz):
        eps = (4.0 * np.pi / 3.0) * contact_factor(adhesion) * (w_abs / v) / (adhesion.static_wheel_load * mu)
        ka, ks = adhesion.adhesion_reduction, adhesion.slip_reduction
        q = ka * eps
        # q/(1 + q²), written as (1/q)/(1 + 1/q²) for |q| > 1 so that q = inf gives 0, not inf/inf
        adhesive = np.where(np.abs(q) > 1, (1.0 / q) / (1.0 + (1.0 / q) ** 2), q / (1.0 + q**2))
        shape = adhesive + np.arctan(ks * eps)
        f = sign * (2.0 * t * mu / np.pi) * shape
    return np.where(loaded, f, 0.0)


def creep_force(adhesion, slip_velocity, normal_load, speed):
    r"""The full creep-force law of ``adhesion.law``: the wheelset's longitudinal creep
    force :math:`F` [N].

    Parameters
    ----------
    adhesion : Adhesion
        The law and its parameters.
    slip_velocity : array_like
        :math:`w = r\dot\varphi_k - \dot x_0` [m/s] (positive in traction).
    normal_load : array_like
        :math:`T` [N], both wheels; :math:`T \le 0` gives :math:`F = 0` (no tension).
    speed : array_like
        Running speed :math:`v` [m/s], > 0.

    Returns
    -------
    ndarray
        :math:`F` [N], the broadcast shape of the arguments; odd in :math:`w`.

    Examples
    --------
    The paper's law :math:`F = \beta w T` at the operating creep :math:`\mu_0/\beta`
    carries the tractive effort :math:`\mu_0 T_0`:

    >>> from railstoch import default_scenario
    >>> a = default_scenario().adhesion
    >>> float(creep_force(a, 0.075, a.static_wheel_load, 20.0)), 0.15 * a.static_wheel_load
    (33108.75, 33108.75)
    >>> creep_force(a, 0.075, [1e5, -1.0], 20.0).tolist()  # an unloaded wheel carries nothing
    [15000.0, 0.0]
    """
    adhesion = _adhesion(adhesion)
    v = _speed(speed)
    w = real_array("slip_velocity", slip_velocity, "m/s", keep_shape=True)
    t = real_array("normal_load", normal_load, "N", keep_shape=True)
    try:
        np.broadcast_shapes(w.shape, t.shape, v.shape)
    except ValueError:
        raise ParameterError(f"`slip_velocity` [m/s], `normal_load` [N] and `speed` [m/s] must have broadcastable "
                             f"shapes, got {w.shape}, {t.shape}, {v.shape}") from None
    return _force(adhesion, w, t, v)


def _slope(adhesion, w, t, v):
    """∂F/∂w [N s/m] by a complex step (exact to rounding)."""
    hw = _COMPLEX_STEP * np.maximum(np.abs(w), 1e-300)
    return np.imag(_force(adhesion, w + 1j * hw, t, v)) / hw


def _derivatives(adhesion, w, t, v):
    """∂F/∂w [N s/m] and ∂F/∂T [-] by complex steps (exact to rounding)."""
    ht = _COMPLEX_STEP * np.abs(t)
    return _slope(adhesion, w, t, v), np.imag(_force(adhesion, w, t + 1j * ht, v)) / ht


def _polach_slope(adhesion, w, t, v):
    r""":math:`\partial F/\partial w` [N s/m] of Polach's law for w > 0, written out (analytic in
    every argument and parameter, so that a complex step through it is exact; the formula is
    that of :func:`railstoch._sensitivity_laws.creep_slope`)."""
    mu_s, ratio = adhesion.static_friction, adhesion.friction_ratio
    falling = (1.0 - ratio) * np.exp(-adhesion.friction_decay * w)
    mu = mu_s * (falling + ratio)
    dmu = -mu_s * adhesion.friction_decay * falling
    c = (4.0 * math.pi / 3.0) * contact_factor(adhesion) / adhesion.static_wheel_load
    eps = c * w / (v * mu)
    deps = c / (v * mu) * (1.0 - w * dmu / mu)
    ka, ks = adhesion.adhesion_reduction, adhesion.slip_reduction
    q = ka * eps
    shape = q / (1.0 + q**2) + np.arctan(ks * eps)
    dshape = ka * (1.0 - q**2) / (1.0 + q**2) ** 2 + ks / (1.0 + (ks * eps) ** 2)
    return (2.0 * t / math.pi) * (dmu * shape + mu * dshape * deps)


def _curvature(adhesion, w, t, v):
    """∂²F/∂w² [N s²/m²] of Polach's law: a complex step of its written-out slope."""
    hw = _COMPLEX_STEP * w
    with np.errstate(over="ignore", divide="ignore", invalid="ignore"):
        return np.imag(_polach_slope(adhesion, w + 1j * hw, t, v)) / hw


def _newton(fun, derivative, low, high, start):
    r"""The zero of ``fun`` in each bracket [``low``, ``high``] (arrays of slip velocities
    [m/s], ``fun(low) < 0 <= fun(high)``) by Newton's iteration in w, safeguarded: the bracket
    shrinks to the last points of either sign, and a step that leaves it (or is not finite) is
    replaced by the bisection of the bracket in log w. Stops where every step is below
    :data:`_STEP_ULPS` units of rounding of w.

    The zero is that of the computed ``fun`` (the derivative only steers the steps), so it is
    the point where the sign of ``fun`` changes to rounding, the point a bisection of that sign
    converges to.
    """
    low, high = low.copy(), high.copy()
    w = np.clip(start, low, high)
    active = np.ones(w.shape, dtype=bool)
    tolerance = _STEP_ULPS * np.finfo(float).eps
    previous = np.full(w.shape, np.inf)
    bisecting = np.zeros(w.shape, dtype=bool)
    global _last_iterations
    with np.errstate(over="ignore", divide="ignore", invalid="ignore"):
        for _last_iterations in range(1, _ITERATIONS + 1):
            f = fun(w)
            below = f < 0
            low = np.where(below, w, low)
            high = np.where(below, high, w)
            new = w - f / derivative(w)
            outside = ~((new >= low) & (new <= high))  # (NaN is outside)
            new = np.where(outside | bisecting, np.sqrt(low * high), new)
            step = np.abs(new - w)
            small = step <= tolerance * w
            # Inside the band where the computed function is rounding noise (near the optimum, where
            # the slope collapses, some 1e-13 of w) Newton's steps stop shrinking: from there on the
            # bracket is halved in log w, as a bisection of the computed sign would (a dozen halvings
            # from the stall width to rounding), so the root is that of the sign change to rounding.
            bisecting |= ~small & (step >= previous) & (high - low <= _STALL_WIDTH * w)
            new = np.where(bisecting, np.sqrt(low * high), new)
            previous = step
            w = np.where(active, new, w)
            active &= ~small
            if not active.any():
                break
    return w


def _start(x_low, x_high, f_low, f_high):
    """Where the straight line through the bracket's ends (x = log w) crosses 0 [m/s]."""
    with np.errstate(divide="ignore", invalid="ignore"):
        share = np.clip(f_low / (f_low - f_high), 0.0, 1.0)
    return np.exp(x_low + np.where(np.isfinite(share), share, 0.5) * (x_high - x_low))


def _grid():
    """The log grid of slip velocities searched, ln w [ln(m/s)]."""
    return np.log(np.logspace(np.log10(_W_LOW), np.log10(_W_HIGH), _GRID))


def _on_grid(adhesion, v):
    """``(grid, F, ∂F/∂w)`` of Polach's law at the static load on the log grid, per speed ``v``
    (1-D; rows the speeds): one complex step gives both (the force as its real part, exact to
    O(h²) = 1e-60 relative, the slope as :func:`_slope` forms it)."""
    grid = _grid()
    w = np.exp(grid)
    hw = _COMPLEX_STEP * w
    with np.errstate(over="ignore", divide="ignore", invalid="ignore"):
        f = _force(adhesion, (w + 1j * hw)[None, :], np.full((v.size, 1), adhesion.static_wheel_load), v[:, None])
    return grid, f.real, f.imag / hw


#: Golden-section steps of the search for a dip between grid points [-]: each shrinks the
#: interval by 0.618, so 60 take the grid's two cells (0.77 in ln w) below 2e-13 of ln w, far
#: inside the width of any dip the golden section could find and the Newton bracket then refines.
_GOLDEN_STEPS = 60


def _hidden_fall(adhesion, v, grid, slope):
    """A fall of Polach's F(w) between two grid points of rising F, per speed (1-D).

    A dip narrower than the grid's cell leaves every grid point rising, but ∂F/∂ln w = w ∂F/∂w
    has a local minimum inside it, so the grid values of w ∂F/∂w have a discrete local minimum at
    a neighbouring point: for each interior such point the golden section finds the minimum of
    w ∂F/∂w over its two cells, and where that minimum is negative F falls there. Returns
    ``(x_before, x_fall, f_fall)``: ln w of the grid point before the earliest such fall (rising
    F) and of the minimum (falling F) [ln(m/s)], and -∂F/∂w there [N s/m] (``inf`` where none).
    """
    h = np.exp(grid)[None, :] * slope  # ∂F/∂ln w [N] on the grid
    interior = (h[:, 1:-1] > 0) & (h[:, 1:-1] <= h[:, :-2]) & (h[:, 1:-1] <= h[:, 2:])
    rows, cells = np.nonzero(interior)
    x_before = np.full(v.shape, np.inf)
    x_fall = np.full(v.shape, np.inf)
    f_fall = np.full(v.shape, np.inf)
    if rows.size == 0:
        return x_before, x_fall, f_fall
    a, b = grid[cells], grid[cells + 2]
    t0, vr = np.full(rows.shape, adhesion.static_wheel_load), v[rows]

    def lnw_slope(x):
        w = np.exp(x)
        return w * _slope(adhesion, w, t0, vr)

    ratio = (math.sqrt(5.0) - 1.0) / 2.0
    c, d = b - ratio * (b - a), a + ratio * (b - a)
    hc, hd = lnw_slope(c), lnw_slope(d)
    for _ in range(_GOLDEN_STEPS):
        left = hc < hd  # the minimum lies in [a, d]: d becomes the upper end, c the inner point
        a, b = np.where(left, a, c), np.where(left, d, b)
        inner, inner_h = np.where(left, c, d), np.where(left, hc, hd)
        point = np.where(left, b - ratio * (b - a), a + ratio * (b - a))
        h_point = lnw_slope(point)
        c, hc = np.where(left, point, inner), np.where(left, h_point, inner_h)
        d, hd = np.where(left, inner, point), np.where(left, inner_h, h_point)
    x_min = np.where(hc < hd, c, d)
    falling = np.minimum(hc, hd) < 0
    # The earliest fall per speed (candidates come in ascending cells, row by row).
    for r, x0, xm, fm in zip(rows[falling], grid[cells[falling]], x_min[falling],
                             -np.minimum(hc, hd)[falling] / np.exp(x_min[falling])):
        if xm < x_fall[r]:
            x_before[r], x_fall[r], f_fall[r] = x0, xm, fm
    return x_before, x_fall, f_fall


def _optimum(adhesion, v, on_grid=None, hidden=None):
    """The first maximum of Polach's F(w) at the static load, per speed ``v`` (1-D): ``(w_opt,
    found)`` [m/s], ``found`` False where F does not fall up to :data:`_W_HIGH`."""
    t0 = np.full(v.shape, adhesion.static_wheel_load)
    # The first fall of F(w) on a log grid brackets the first maximum; Newton's iteration on the
    # sign of the slope (the complex-step slope, the function the bracket is found with; its
    # derivative, the curvature, only steers the steps) refines it.
    grid, _, slope = _on_grid(adhesion, v) if on_grid is None else on_grid
    falls = ~(slope > 0)
    found = falls.any(axis=1)
    first = np.where(found, falls.argmax(axis=1), 1)
    below = np.maximum(first - 1, 0)
    rows = np.arange(v.size)
    x_low, x_high = grid[below], grid[first]
    f_low, f_high = -slope[rows, below], -slope[rows, first]
    # A fall between two rising grid points (a dip narrower than the grid) comes first.
    x_before, x_fall, f_fall = _hidden_fall(adhesion, v, grid, slope) if hidden is None else hidden
    hidden = x_fall < np.where(found, x_high, np.inf)
    found |= hidden
    x_low, x_high = np.where(hidden, x_before, x_low), np.where(hidden, x_fall, x_high)
    f_low = np.where(hidden, -slope[rows, np.clip(np.searchsorted(grid, x_before), 0, grid.size - 1)], f_low)
    f_high = np.where(hidden, f_fall, f_high)
    start = _start(x_low, x_high, f_low, f_high)
    w_opt = _newton(lambda w: -_slope(adhesion, w, t0, v), lambda w: -_curvature(adhesion, w, t0, v),
                    np.exp(x_low), np.exp(x_high), start)
    return w_opt, found


def adhesion_optimum(adhesion, normal_load, speed):
    r"""The adhesion optimum: the slip velocity :math:`w_{opt}` [m/s] of the largest creep
    force and that force :math:`F_{max}` [N], at the load :math:`T` [N] and speed
    :math:`v` [m/s].

    For Polach's law the first maximum of :math:`F(w)`: the first fall of :math:`F` on a log
    grid of :math:`w` brackets it, and Newton's iteration on :math:`\partial F/\partial w = 0`
    (safeguarded by the bracket) finds it to rounding; laws without an optimum
    (constant, Kalker) give ``(inf, inf)``. A fall between two grid points of rising
    :math:`F` (a dip narrower than the grid) is found by a golden-section search of the
    least :math:`w\,\partial F/\partial w` round each of its discrete minima on the grid.
    Polach's law without falling friction (:math:`A = 1` or :math:`B = 0`) and with
    :math:`k_S \ge 0.13165\,k_A` rises towards :math:`\mu_s T` without reaching it:
    ``(inf, μ_s T)``; with a smaller :math:`k_S` the hump of the adhesion term still makes a
    first maximum.

    Examples
    --------
    >>> from railstoch import Adhesion
    >>> dry = Adhesion(creep_slope=0.0, adhesion_coefficient=0.3, static_wheel_load=2e5,
    ...                law="polach", preset="polach_dry", creep_stiffness=3.6e7)
    >>> w_opt, f_max = adhesion_optimum(dry, 2e5, 20.0)
    >>> round(float(w_opt), 3), round(float(f_max) / 2e5, 3)  # [m/s], utilisable adhesion [-]
    (0.474, 0.409)
    """
    adhesion = _adhesion(adhesion)
    v = _speed(speed)
    t = real_array("normal_load", normal_load, "N", keep_shape=True)
    try:
        shape = np.broadcast_shapes(v.shape, t.shape)
    except ValueError:
        raise ParameterError(f"`normal_load` [N] and `speed` [m/s] must have broadcastable shapes, "
                             f"got {t.shape}, {v.shape}") from None
    if law_name(adhesion) != "polach":
        return np.full(shape, np.inf), np.full(shape, np.inf)
    v, t = np.broadcast_to(v, shape).ravel(), np.broadcast_to(t, shape).ravel()
    # At a fixed w the law is proportional to T (Hertz scaling): search at T0, scale by T.
    distinct, inverse = np.unique(v, return_inverse=True)
    w_opt, found = (x[inverse.ravel()] for x in _optimum(adhesion, distinct))
    return _with_force(adhesion, w_opt, found, t, v, shape)


def _with_force(adhesion, w_opt, found, t, v, shape):
    """``(w_opt, F_max)`` of :func:`adhesion_optimum` from the optimum's slip velocity."""
    f_max = _force(adhesion, w_opt, t, v)
    # No fall up to 1000 m/s: F rises towards its limit μ T without reaching it.
    limit = adhesion.static_friction * (adhesion.friction_ratio if adhesion.friction_decay > 0 else 1.0)
    w_opt = np.where(found, w_opt, np.inf)
    f_max = np.where(found, f_max, limit * np.where(t > 0, t, 0.0))
    return w_opt.reshape(shape), f_max.reshape(shape)


def operating_point(adhesion, speed):
    r"""The operating slip velocity :math:`w_0` [m/s]: :math:`F(w_0, T_0, v) = F_{k0} =
    \mu_0 T_0`, per speed.

    Constant law :math:`\mu_0/\beta` (eq. 2), Kalker :math:`\mu_0 T_0 v/k_x`; Polach by
    Newton's iteration on the rising branch below the optimum, safeguarded by a bracket
    from the log grid of :func:`adhesion_optimum`.

    Raises
    ------
    ParameterError
        If the tractive effort :math:`\mu_0 T_0` is beyond the adhesion optimum at a
        speed (the wheelset would slip away: no operating point), naming the speed and
        the optimum; or, for a Polach law without a maximum, not reached below the
        highest slip velocity searched (1000 m/s).

    Examples
    --------
    >>> from railstoch import Adhesion
    >>> k = Adhesion(creep_slope=0.0, adhesion_coefficient=0.15, static_wheel_load=2e5,
    ...              law="kalker", creep_stiffness=3.6e7)
    >>> operating_point(k, [10.0, 20.0]).tolist()  # μ0 T0 v / k_x [m/s]
    [0.008333333333333333, 0.016666666666666666]
    >>> wet = Adhesion(creep_slope=0.0, adhesion_coefficient=0.25, static_wheel_load=2e5,
    ...                law="polach", preset="polach_wet", creep_stiffness=3.6e7)
    >>> operating_point(wet, 20.0)
    Traceback (most recent call last):
    ...
    railstoch.ParameterError: at `speed` 20 [m/s] the tractive effort μ0 T0 = 5e+04 [N] is beyond the adhesion optimum F_max = 4.58e+04 [N] (utilisable adhesion 0.229 [-] at slip velocity 1.3 [m/s]): lower `adhesion_coefficient` or `tractive_effort`
    """
    adhesion = _adhesion(adhesion)
    v = _speed(speed)
    law = law_name(adhesion)
    mu0, t0 = adhesion.adhesion_coefficient, adhesion.static_wheel_load
    if law == "constant":
        if adhesion.creep_slope == 0:
            raise ParameterError("`creep_slope` must be > 0 [s/m] for an operating creep to exist")
        return np.broadcast_to(mu0 / adhesion.creep_slope, v.shape).copy()
    if law == "kalker":
        return mu0 * t0 * v / adhesion.creep_stiffness
    effort = mu0 * t0
    shape, flat = v.shape, v.ravel()
    distinct, inverse = np.unique(flat, return_inverse=True)
    inverse = inverse.ravel()
    t0s = np.full(distinct.shape, t0)
    grid, force, slope = _on_grid(adhesion, distinct)
    # The bracket: the grid's last point below the effort and the next one, where that lies on the
    # rising branch (every grid point up to it rising; F is increasing there). Elsewhere (the
    # effort near or beyond the optimum) the optimum decides, and closes the bracket.
    reached = force >= effort
    rising = np.cumprod(slope > 0, axis=1, dtype=bool)
    rows = np.arange(distinct.size)
    first = reached.argmax(axis=1)
    decided = reached[rows, first] & rising[rows, first]
    hidden = _hidden_fall(adhesion, distinct, grid, slope)
    decided &= ~(hidden[1] < grid[first])
    x_top = np.full(distinct.shape, np.inf)  # where the rising branch ends, ln w_opt
    f_top = np.full(distinct.shape, np.inf)
    if not decided.all():
        near = np.flatnonzero(~decided)
        w_found, found = _optimum(adhesion, distinct[near], (grid, force[near], slope[near]),
                                  tuple(x[near] for x in hidden))
        w_opt, f_max = _with_force(adhesion, w_found, found, t0s[near], distinct[near], near.shape)
        beyond = np.zeros(distinct.shape, dtype=bool)
        beyond[near] = ~(effort < f_max)
        if np.any(beyond):
            i = np.flatnonzero(beyond[inverse])[0]  # the first speed given that is beyond
            j = np.flatnonzero(near == inverse[i])[0]
            vi, wi, fi = flat[i], w_opt[j], f_max[j]
            raise ParameterError(
                f"at `speed` {vi:.4g} [m/s] the tractive effort μ0 T0 = {effort:.3g} [N] is beyond the adhesion "
                f"optimum F_max = {fi:.3g} [N] (utilisable adhesion {fi / t0:.3g} [-] at slip velocity {wi:.3g} "
                "[m/s]): lower `adhesion_coefficient` or `tractive_effort`")
        # No optimum (F rises towards μ T without a maximum): the bracket ends at the search's
        # highest slip velocity, with the force there, and an effort F does not reach below it is
        # refused (Newton would stop at that end and return it as the root).
        endless = ~np.isfinite(w_opt)
        if np.any(endless):
            f_end = _force(adhesion, np.full(near.shape, _W_HIGH), t0s[near], distinct[near])
            f_max = np.where(endless, f_end, f_max)
            short = np.zeros(distinct.shape, dtype=bool)
            short[near] = endless & ~(effort < f_end)
            if np.any(short):
                i = np.flatnonzero(short[inverse])[0]
                j = np.flatnonzero(near == inverse[i])[0]
                raise ParameterError(
                    f"at `speed` {flat[i]:.4g} [m/s] the tractive effort μ0 T0 = {effort:.6g} [N] is not reached "
                    f"below a slip velocity of {_W_HIGH:g} [m/s] (F = {f_end[j]:.6g} [N] there, rising towards "
                    f"its limit without a maximum): lower `adhesion_coefficient` or `tractive_effort`")
        x_top[near] = np.log(np.where(endless, _W_HIGH, w_opt))
        f_top[near] = f_max
        # The effort reached on the grid below the optimum, or only between the grid and the optimum.
        reached &= grid[None, :] < x_top[:, None]
        first = np.where(reached.any(axis=1), reached.argmax(axis=1),
                         np.searchsorted(grid, x_top))  # (the grid's first point past the optimum)
    inside = first < grid.size
    x_high = np.where(inside & (grid[np.minimum(first, grid.size - 1)] < x_top),
                      grid[np.minimum(first, grid.size - 1)], x_top)
    f_high = np.where(x_high < x_top, force[rows, np.minimum(first, grid.size - 1)], f_top)
    below = np.maximum(first - 1, 0)
    x_low, f_low = grid[below], force[rows, below]
    start = _start(x_low, x_high, f_low - effort, f_high - effort)
    w0 = _newton(lambda w: _force(adhesion, w, t0s, distinct) - effort,
                 lambda w: _polach_slope(adhesion, w, t0s, distinct), np.exp(x_low), np.exp(x_high), start)
    return w0[inverse].reshape(shape)


def linearisation(adhesion, speed):
    r"""Slope :math:`\partial F/\partial w` [N s/m] and load sensitivity
    :math:`\partial F/\partial T` at a fixed creepage [-] of the law at its operating
    point, per speed.

    The paper's constant law gives :math:`(T_0\beta, \mu_0)` exactly, at every speed;
    Kalker's :math:`(k_x/v, \mu_0)`; Polach's law its complex-step derivatives at
    :math:`w_0` (exact to rounding). They replace :math:`T_0\beta` and :math:`\mu_0` of
    eq. (20) in the drive model.

    Returns
    -------
    slope, load_sensitivity : ndarray
        The shape of ``speed``.

    Examples
    --------
    >>> from railstoch import Adhesion
    >>> k = Adhesion(creep_slope=0.0, adhesion_coefficient=0.15, static_wheel_load=2e5,
    ...              law="kalker", creep_stiffness=3.6e7)
    >>> [x.tolist() for x in linearisation(k, [10.0, 40.0])]  # k_x/v [N s/m], μ0 [-]
    [[3600000.0, 900000.0], [0.15, 0.15]]
    """
    adhesion = _adhesion(adhesion)
    v = _speed(speed)
    law = law_name(adhesion)
    mu0, t0 = adhesion.adhesion_coefficient, adhesion.static_wheel_load
    if law == "constant":
        # The very expression of the paper's drive model, t0 * beta: bit-identical figures.
        return np.broadcast_to(t0 * adhesion.creep_slope, v.shape).copy(), np.full(v.shape, mu0)
    if law == "kalker":
        return adhesion.creep_stiffness / v, np.full(v.shape, mu0)
    w0 = operating_point(adhesion, v)
    return _derivatives(adhesion, w0, np.full(v.shape, t0), v)


def drive_columns(p, speed, adhesion):
    """Per-case arguments of :func:`railstoch.drive.drive_matrices` for the study engine.

    ``p`` maps ``"drive.motor_inertia"`` … ``"adhesion.creep_slope"``,
    ``"vehicle.wheel_radius"`` and any other ``section.field`` to arrays (N,);
    ``speed`` [m/s] is the array (N,) of the cases' speeds, ``adhesion`` the base
    scenario's :class:`~railstoch.Adhesion` (its law and its fields not in ``p``).
    Returns ``(args, kwargs)`` with the slope, load sensitivity and relaxation time
    :math:`L/v` per case; for the paper's law without relaxation exactly the arguments
    of today's drive model (no keyword).

    Examples
    --------
    >>> import dataclasses
    >>> import numpy as np
    >>> from railstoch import default_scenario
    >>> sc = default_scenario()
    >>> p = {f"{section}.{f.name}": np.full(2, float(getattr(getattr(sc, section), f.name)))
    ...      for section in ("vehicle", "drive", "adhesion")
    ...      for f in dataclasses.fields(getattr(sc, section)) if getattr(getattr(sc, section), f.name) is not None}
    >>> args, kwargs = drive_columns(p, np.array([10.0, 20.0]), sc.adhesion)
    >>> len(args), kwargs
    (9, {})
    """
    keys = ("drive.motor_inertia", "drive.wheelset_inertia", "drive.shaft_stiffness", "drive.shaft_damping",
            "drive.motor_torque_slope", "adhesion.adhesion_coefficient", "adhesion.static_wheel_load",
            "adhesion.creep_slope", "vehicle.wheel_radius")
    speed = np.asarray(speed, dtype=float)
    n = speed.shape[0]
    args = [np.broadcast_to(np.asarray(p[key], dtype=float), (n,)) for key in keys]
    fields = [f.name for f in dataclasses.fields(adhesion)]
    # A field the base scenario leaves unset but the cases give (a relaxation length varied
    # from none): the base takes the first case's value, the others count as varied.
    unset = {f: float(np.ravel(p[f"adhesion.{f}"])[0]) for f in fields
             if getattr(adhesion, f) is None and f"adhesion.{f}" in p}
    if unset:
        adhesion = dataclasses.replace(adhesion, **unset)
    if not speed_dependent(adhesion):
        return args, {}
    varied = {f: p[f"adhesion.{f}"] for f in fields if f"adhesion.{f}" in p
              and not np.all(np.asarray(p[f"adhesion.{f}"]) == getattr(adhesion, f))}
    if varied:
        # Linearise each distinct set of the varied law parameters once, over its speeds.
        columns = np.stack([np.broadcast_to(np.asarray(a, dtype=float), (n,)) for a in varied.values()], axis=1)
        sets, which = np.unique(columns, axis=0, return_inverse=True)
        which = which.ravel()
        slope, sens = np.empty(n), np.empty(n)
        for j, values in enumerate(sets):
            case = dataclasses.replace(adhesion, **{f: float(x) for f, x in zip(varied, values)})
            rows = np.flatnonzero(which == j)
            slope[rows], sens[rows] = linearisation(case, speed[rows])
        length = np.asarray(p.get("adhesion.relaxation_length", adhesion.relaxation_length), dtype=float) \
            if adhesion.relaxation_length is not None else None
    else:
        # A grid repeats each speed for every parameter set: linearise the distinct speeds once.
        distinct, inverse = np.unique(speed, return_inverse=True)
        slope, sens = (x[inverse.ravel()] for x in linearisation(adhesion, distinct))
        length = adhesion.relaxation_length
    kwargs = {"slope": slope, "sensitivity": sens}
    if adhesion.relaxation_length is not None:
        kwargs["relaxation_time"] = np.broadcast_to(length, (n,)) / speed
    return args, kwargs


def summary_lines(adhesion, speeds):
    """Text lines naming the law and giving its linearisation per speed (none for the paper's
    constant law without relaxation, whose figures are the scenario's β and μ0).

    Examples
    --------
    >>> from railstoch import Adhesion
    >>> k = Adhesion(creep_slope=0.0, adhesion_coefficient=0.15, static_wheel_load=2e5,
    ...              law="kalker", creep_stiffness=3.6e7)
    >>> print("\\n".join(summary_lines(k, [10.0, 20.0])))
    adhesion law 'kalker', linearised at the operating point of each speed:
      v = 10 [m/s]: w0 = 0.008333 [m/s], ∂F/∂w = 3.6e+06 [N s/m], ∂F/∂T = 0.15 [-]
      v = 20 [m/s]: w0 = 0.01667 [m/s], ∂F/∂w = 1.8e+06 [N s/m], ∂F/∂T = 0.15 [-]
    """
    if not speed_dependent(adhesion):
        return []
    speeds = _speed(np.atleast_1d(np.asarray(speeds, dtype=float)))
    law = law_name(adhesion)
    preset = f" (preset {adhesion.preset!r})" if getattr(adhesion, "preset", None) else ""
    lines = [f"adhesion law {law!r}{preset}, linearised at the operating point of each speed:"]
    w0 = operating_point(adhesion, speeds)
    slope, sens = linearisation(adhesion, speeds)
    w_opt, f_max = adhesion_optimum(adhesion, adhesion.static_wheel_load, speeds)
    for i, v in enumerate(speeds):
        line = (f"  v = {v:g} [m/s]: w0 = {w0[i]:.4g} [m/s], ∂F/∂w = {slope[i]:.4g} [N s/m], "
                f"∂F/∂T = {sens[i]:.4g} [-]")
        if np.isfinite(f_max[i]):
            line += (f", optimum F_max/T0 = {f_max[i] / adhesion.static_wheel_load:.4g} [-] "
                     f"at w = {w_opt[i]:.4g} [m/s]")
        if adhesion.relaxation_length is not None:
            line += f", relaxation time L/v = {adhesion.relaxation_length / v:.3g} [s]"
        lines.append(line)
    return lines
