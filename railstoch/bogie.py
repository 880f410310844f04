r"""A bogie of N powered wheelsets on one track, each seeing the profile a wheelbase later.

The paper analyses one wheelset and names the next step in its concluding remarks: the
wheelsets of a bogie run over the same rail, shifted in time by their spacing over the
speed, and are coupled through the bogie frame. Upward displacements from static
equilibrium are positive: :math:`z_b` (the body share :math:`m` carried by the bogie,
bounce only), :math:`z_f` and :math:`\varphi` (frame bounce and pitch, pitch positive
nose-up), :math:`z_{k,i}` and :math:`z_{p,i}` (wheelset and co-moving track mass of
wheelset :math:`i = 1 \dots N`, 1 leading). Wheelset :math:`i` runs
:math:`x_i = (i - 1)a` behind the leading one (:math:`a` the wheelset spacing [m]), under
the frame point at lever arm :math:`l_i = ((N - 1)/2 - (i - 1))\,a` from the frame centre
(positive forward), which moves :math:`z_f + l_i\varphi`; it sees the profile
:math:`u_i(t) = u(t - x_i/v)`.

Forces (secondary suspension :math:`s_s, k_s`; primary :math:`s_v, k_v` per wheelset):

.. math::

    F_s &= s_s(z_f - z_b) + k_s(\dot z_f - \dot z_b)
        \qquad\text{[N], on the body, } -F_s \text{ on the frame}\\
    F_i &= s_v(z_{k,i} - z_f - l_i\varphi) + k_v(\dot z_{k,i} - \dot z_f - l_i\dot\varphi)
        \qquad\text{[N], on the frame at } l_i,\ -F_i \text{ on wheelset } i

and Newton's law for each body:

.. math::

    m\ddot z_b &= F_s, \qquad
    m_f\ddot z_f = -F_s + \sum_i F_i, \qquad
    J_f\ddot\varphi = \sum_i l_i F_i \quad\text{[N m]}, \\
    m_k\ddot z_{k,i} &= -F_i + \tilde T_i, \qquad
    m_p\ddot z_{p,i} = -\tilde T_i - s_p z_{p,i} - k_p\dot z_{p,i} .

**Rigid contact**, :math:`z_{p,i} = z_{k,i} - u_i`: adding the last two equations
eliminates :math:`\tilde T_i`,

.. math:: (m_k + m_p)\ddot z_{k,i} + k_p\dot z_{k,i} + s_p z_{k,i} + F_i
          = s_p u_i + k_p\dot u_i + m_p\ddot u_i ,

and :math:`\tilde T_i = m_k\ddot z_{k,i} + F_i`, with the direct term
:math:`m_k m_p/(m_k + m_p)\,\ddot u_i` (infinite variance under an :math:`\Omega^{-4}`
spectrum, as for one wheelset). **Hertz contact**: :math:`\tilde T_i = k_H(z_{p,i} + u_i -
z_{k,i})` and :math:`z_{p,i}` stays a coordinate. With :math:`N = 1` the frame has no
pitch (no lever arm holds it) and :math:`\varphi` is not a coordinate.

Each wheelset drives its own copy of the drive model through :math:`\tilde T_i`
(:mod:`railstoch.drive`), and each has its own copy of the track's shaping filter, driven
by the input ``w_i``; the inputs carry one and the same white noise, ``w_i`` delayed by
:math:`x_i/v` (:func:`bogie_delays`), which :func:`~railstoch.covariance` takes exactly.
Signal names carry the wheelset number: ``u_1``, ``T_1``, ``M_1``, ``F_k_1``, …; the
frame gives ``z_f``, ``phi``, ``dz_f``, ``dphi`` and the body ``z_b``.

:func:`bogie_system` measures the displacements from the profiles they ride on
(:func:`relative_to_profiles`): its states ``bogie_z_k_i-u_i`` (wheelset :math:`i` from its
own profile), ``bogie_z_f-u_mean`` and ``bogie_z_b-u_mean`` (from the mean of the profiles),
``bogie_phi-u_pitch`` (from their least-squares slope over the lever arms); the track masses'
``bogie_z_p_i`` and the velocities are as above. No transfer function changes.
"""

from __future__ import annotations

import dataclasses

import control as ct
import numpy as np

from ._errors import ParameterError, ScenarioError, SignalError
from ._validate import clip, nonnegative, positive, scenario_argument, shown
from .drive import drive_model
from .mechanics import MechanicalModel, to_statespace
from .parameters import GRAVITY, HARD_WIDENING, PLAUSIBLE_WIDENING, Track, Vehicle, _check, _quantity
from .quantities import SIGNAL_UNITS, signal_unit
from .system import connect_blocks

__all__ = ["Bogie", "bogie_delays", "bogie_mechanics", "bogie_model_matrices", "bogie_static_wheel_load",
           "bogie_system", "bogie_vertical_model"]

def _wheelset_count(name, value, unit):
    """``value`` as an int, or a :class:`~railstoch.ParameterError` unless it is an integer 1 … 4."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or not 1 <= value <= 4:
        raise ParameterError(f"`{name}` must be an integer from 1 to 4 [{unit}], got {value!r}"[:200])
    return int(value)


#: Where the typical ranges of the bogie come from. The domain notes cover one wheelset; the
#: bogie's ranges are estimates from the construction of built bogies and from the body's ride,
#: stated with their reasoning so that they can be checked against a vehicle's data.
_SPACING_SOURCE = ("estimate: wheelbase of Bo bogies of locomotives and EMUs 2.5–3.0 m, adjacent axles of Co "
                   "bogies from 1.8 m")
_FRAME_SOURCE = ("estimate: a bare frame of an EMU or locomotive bogie 2–4 t; frame-hung traction motors and "
                 "gearboxes (about 2–3 t per wheelset) bring a locomotive bogie's sprung frame to about 10 t")
#: The lightest frame admitted [kg], a hard bound of its own rather than the factors' 0.2 kg (an
#: estimate, stated so that it can be checked). A frame holds the axleboxes of wheelsets at least
#: a wheel diameter apart and carries the body share's weight and the tractive effort between
#: them; the lightest frames built for full-size vehicles weigh some hundreds of kg (aluminium
#: frames are made to save weight: one for the Y25 freight bogie saves 460 kg on the steel frame,
#: as the Railway Gazette reported, so that steel frame alone weighs more than 460 kg). 200 kg, a tenth of the
#: lightest typical wheelset (1.8 t), is below every frame of full size; a lighter value is no
#: bogie frame (3 kg is 3 t typed in kg) and is refused.
MIN_FRAME_MASS = 200.0

#: The least frame pitch inertia [kg m²]: the least frame (:data:`MIN_FRAME_MASS`) as a uniform
#: bar of 1 m, m L²/12 = 17 kg m², rounded down.
MIN_FRAME_PITCH_INERTIA = 15.0
#: The plausible range of the frame mass [kg]: the typical range widened by the factor 10 at the
#: top; at the bottom 500 kg, the lightest frames built (estimate, as above), so that a warning
#: band lies between the hard bound and the typical range, as for every other quantity.
_FRAME_PLAUSIBLE = (500.0, 1e4 * PLAUSIBLE_WIDENING)
_PITCH_SOURCE = ("estimate: J_f ≈ m_f L²/12 of a 3.5–4.5 m frame (1.5–4 t: 1.5e3–7e3 kg m²) plus frame-hung "
                 "motors near the axles, m l² each (2 × 2.5 t at 1.3 m: 8e3 kg m²)")
_SECONDARY_SOURCE = ("estimate: body bounce 0.8–1.5 Hz on the secondary suspension of a body share of 15–45 t per "
                     "bogie, s_s = m (2π f)²")
_SECONDARY_DAMPING_SOURCE = ("estimate: 10–30 % of critical damping of that body bounce, k_s = 2ζ√(s_s m)")


@dataclasses.dataclass(frozen=True)
class Bogie:
    """One bogie of ``wheelsets`` individually driven wheelsets.

    Each field is declared once with its unit, its check, its typical range and where that
    comes from, its plausible range and its hard bounds (:func:`railstoch.parameters.parameter_table`,
    the ``[bogie]`` rows of ``docs/scenario.md``), as the fields of the other parameter classes:
    a value beyond the hard bounds is a :class:`~railstoch.ParameterError` naming the field and
    its unit, one outside the plausible range a :class:`~railstoch.PlausibilityWarning` of the
    analyses.

    Parameters
    ----------
    wheelsets : int
        :math:`N`, 1 to 4 (2 for a Bo bogie, 3 for a Co bogie) [-].
    wheelset_spacing : float
        :math:`a` [m], between adjacent wheelsets (the wheelbase when N = 2); where the bogie
        meets its scenario it must exceed the wheel diameter :math:`2r` (:func:`check_bogie`).
    frame_mass : float
        :math:`m_f` [kg], at least 200 kg (:data:`MIN_FRAME_MASS`).
    frame_pitch_inertia : float
        :math:`J_f` [kg m²], about the frame's centre.
    secondary_stiffness : float
        :math:`s_s` [N/m], between the frame and the body share.
    secondary_damping : float
        :math:`k_s` [N s/m].

    Examples
    --------
    >>> b = Bogie(2, 2.6, 3000.0, 2500.0, 1.2e6, 3.0e4)
    >>> b.positions(), b.lever_arms()
    ((0.0, 2.6), (1.3, -1.3))
    >>> Bogie(5, 2.6, 3000.0, 2500.0, 1.2e6, 3.0e4)
    Traceback (most recent call last):
    ...
    railstoch.ParameterError: `wheelsets` must be an integer from 1 to 4 [-], got 5
    >>> Bogie(2, 2.6, 1e-30, 2500.0, 1.2e6, 3.0e4)
    Traceback (most recent call last):
    ...
    railstoch.ParameterError: `frame_mass` = 1e-30 [kg] is physically impossible for a rail vehicle: admissible 200 to 1e+08 [kg] (docs/scenario.md)
    """

    wheelsets: int = _quantity("-", _wheelset_count, admissible="an integer 1 … 4", symbol="N",
                               description="*optional section*: one bogie of $N$ = 1…4 driven wheelsets (2: Bo, 3: Co)")
    # The upper hard bound is where the numerics of the delayed noise stop, not the factor (3e4 m):
    # at the slowest admissible speed, 0.1 m/s, the delay a/v of 100 m is 1000 s, and every route
    # agreed there (N = 1 … 4, rigid and Hertz contact); at 1 km analyze_bogie's σ of the torque
    # rate came out NaN, at 3 km the routes parted, at 30 km the study called a stable case
    # unstable. A frame that holds wheelsets 100 m apart as one rigid body is no bogie anyway. The
    # lower bound follows the factors: a → 0 is a limit the tests approach (1 mm, on wheels smaller
    # still). With the scenario's wheels, a > 2r is checked where the bogie meets them (check_bogie).
    wheelset_spacing: float = _quantity("m", positive, (1.8, 3.0), _SPACING_SOURCE, hard=(1.8e-4, 100.0),
                                        symbol="a", description="between adjacent wheelsets, more than the wheel "
                                                                "diameter $2r$ ([vehicle] `wheel_radius` $r$)")
    # The hard bounds of the masses keep the mass matrix invertible: the widest ratio of its
    # diagonal entries they admit with those of [vehicle] and [track], 2e8 kg of body share over
    # 0.01 kg of track mass (Hertz contact), is 2e10, below the 1e12 at which railstoch.mechanics
    # calls a mass matrix singular (a test checks every corner); a 1e-30 kg frame was "singular".
    frame_mass: float = _quantity("kg", positive, (2e3, 1e4), _FRAME_SOURCE, plausible=_FRAME_PLAUSIBLE,
                                  hard=(MIN_FRAME_MASS, _FRAME_PLAUSIBLE[1] * HARD_WIDENING), symbol="m_f",
                                  description="the frame and what it carries on the primary suspension, ≥ 200 kg")
    # The lower hard bound follows the frame's: the lightest admitted frame (200 kg) as a uniform
    # bar of 1 m, shorter than any two wheelsets more than a wheel diameter apart with their axle
    # boxes, has m L²/12 = 17 kg m²; 15 kg m² lies below it (100 times below the typical range).
    frame_pitch_inertia: float = _quantity("kg m²", positive, (1.5e3, 1.5e4), _PITCH_SOURCE, symbol="J_f",
                                           hard=(MIN_FRAME_PITCH_INERTIA, 1.5e5 * HARD_WIDENING),
                                           description="about the frame's centre, ≥ 15 kg m²")
    # Both limits of s_s are legitimate ways to approach a simpler model, so the hard bounds are
    # where the numerics stop, not the factors: s_s → 0 leaves the body share on the damper alone
    # (its free position is split off; computed down to 1e-300 N/m), s_s → ∞ makes the frame ride
    # with the body (1e11 N/m in the tests; at 1e15 both routes agree, at 1e17 the exact route
    # misses its 1e-8 accuracy and the batched one flags the case inaccurate).
    secondary_stiffness: float = _quantity("N/m", positive, (4e5, 4e6), _SECONDARY_SOURCE, hard=(None, 1e15),
                                           symbol="s_s", description="frame to body share, > 0")
    secondary_damping: float = _quantity("N s/m", nonnegative, (1.5e4, 2.5e5), _SECONDARY_DAMPING_SOURCE,
                                         symbol="k_s", description="frame to body share, ≥ 0")

    def __post_init__(self):
        _check(self)

    def positions(self):
        """:math:`x_i` [m], each wheelset's distance behind the leading one."""
        return tuple(i * self.wheelset_spacing for i in range(self.wheelsets))

    def lever_arms(self):
        """:math:`l_i` [m], each wheelset's distance ahead of the frame centre."""
        n, a = self.wheelsets, self.wheelset_spacing
        return tuple(((n - 1) / 2 - i) * a for i in range(n))


#: Keys of the optional ``[bogie]`` scenario section and their units (all required there),
#: from the declarations of :class:`Bogie`.
BOGIE_SCHEMA = {field.name: field.metadata["unit"] for field in dataclasses.fields(Bogie)}

#: The fields of a bogie a study can vary, with their units (``wheelsets`` is the structure
#: of the model, its outputs: one scenario per number of wheelsets).
BOGIE_FIELDS = {f"bogie.{key}": unit for key, unit in BOGIE_SCHEMA.items() if key != "wheelsets"}


def bogie_static_wheel_load(vehicle: Vehicle, bogie: Bogie):
    r"""Default static wheelset load of a bogie's wheelset, :math:`T_0 = ((m + m_f)/N + m_k)\,g` [N].

    ``vehicle.sprung_mass`` :math:`m` is the body share carried by the bogie, shared by its
    :math:`N` wheelsets with the frame mass :math:`m_f`.

    Examples
    --------
    >>> from railstoch import default_scenario
    >>> sc = default_scenario()
    >>> round(bogie_static_wheel_load(sc.vehicle, Bogie(2, 2.6, 3000.0, 2500.0, 1.2e6, 3.0e4)), 6)
    137340.0
    """
    return ((vehicle.sprung_mass + bogie.frame_mass) / bogie.wheelsets + vehicle.wheelset_mass) * GRAVITY


def wheelsets_overlap(wheelsets, spacing, wheel_radius):
    r"""Where adjacent wheelsets would overlap, :math:`a \le 2r` [-] (never with one wheelset).

    Two wheels of radius :math:`r` [m] on one rail, their axles :math:`a` [m] apart, overlap
    unless :math:`a > 2r`. ``spacing`` and ``wheel_radius`` are scalars or arrays of parameter
    sets; the result is a boolean array of their broadcast shape.

    Examples
    --------
    >>> wheelsets_overlap(2, [0.5, 1.25, 2.6], 0.625).tolist()
    [True, True, False]
    >>> wheelsets_overlap(1, 0.5, 0.625).tolist()
    False
    """
    a, r = np.broadcast_arrays(np.asarray(spacing, dtype=float), np.asarray(wheel_radius, dtype=float))
    return np.zeros(a.shape, bool) if wheelsets < 2 else ~(a > 2 * r)


def overlap_message(spacing, wheel_radius):
    """The one-line message of wheelsets ``spacing`` [m] apart whose wheels of ``wheel_radius``
    [m] would overlap (:func:`wheelsets_overlap`).

    Examples
    --------
    >>> overlap_message(0.5, 0.625)
    '`bogie.wheelset_spacing` 0.5 [m] must exceed the wheel diameter 2 r = 1.25 [m] of `vehicle.wheel_radius` r = 0.625 [m]: the wheels of adjacent wheelsets would overlap'
    """
    a, r = float(spacing), float(wheel_radius)
    return (f"`bogie.wheelset_spacing` {a:.12g} [m] must exceed the wheel diameter 2 r = {2 * r:.12g} [m] of "
            f"`vehicle.wheel_radius` r = {r:.12g} [m]: the wheels of adjacent wheelsets would overlap")


def check_bogie(scenario, bogie):
    """``bogie``, or a :class:`~railstoch.ParameterError` unless it fits the scenario's wheels.

    Where a :class:`Bogie` meets its scenario (the ``[bogie]`` section,
    :func:`bogie_system`, :func:`~railstoch.analyze_bogie`, the bogie's studies and
    sensitivities): its wheelsets must lie more than a wheel diameter apart,
    ``wheelset_spacing`` > 2 ``vehicle.wheel_radius``.

    Examples
    --------
    >>> from railstoch import default_scenario
    >>> check_bogie(default_scenario(), Bogie(2, 0.5, 3000.0, 2500.0, 1.2e6, 3.0e4))
    Traceback (most recent call last):
    ...
    railstoch.ParameterError: `bogie.wheelset_spacing` 0.5 [m] must exceed the wheel diameter 2 r = 1.25 [m] of `vehicle.wheel_radius` r = 0.625 [m]: the wheels of adjacent wheelsets would overlap
    """
    r = scenario.vehicle.wheel_radius
    if wheelsets_overlap(bogie.wheelsets, bogie.wheelset_spacing, r):
        raise ParameterError(overlap_message(bogie.wheelset_spacing, r))
    return bogie


def check_cases(scenario, cases, units):
    """A :class:`~railstoch.ParameterError` naming the first case of a bogie study whose
    wheelsets would overlap (:func:`wheelsets_overlap`).

    ``cases`` is ``{field: array}`` of the varied fields (a study's cases or parameter sets,
    ``units`` their units); a field it lacks is the scenario's (with none, the message is
    :func:`check_bogie`'s).

    Examples
    --------
    >>> from railstoch import default_scenario
    >>> sc = default_scenario().replace(bogie=Bogie(2, 2.6, 3000.0, 2500.0, 1.2e6, 3.0e4))
    >>> check_cases(sc, {"bogie.wheelset_spacing": [2.6, 1.2]}, {"bogie.wheelset_spacing": "m"})
    Traceback (most recent call last):
    ...
    railstoch.ParameterError: the case bogie.wheelset_spacing = 1.2 [m]: `bogie.wheelset_spacing` 1.2 [m] must exceed the wheel diameter 2 r = 1.25 [m] of `vehicle.wheel_radius` r = 0.625 [m]: the wheels of adjacent wheelsets would overlap
    """
    bogie = scenario.bogie
    a = cases.get("bogie.wheelset_spacing", bogie.wheelset_spacing)
    r = cases.get("vehicle.wheel_radius", scenario.vehicle.wheel_radius)
    bad = wheelsets_overlap(bogie.wheelsets, a, r)
    if bad.any():
        k = int(np.argmax(bad.ravel()))
        a, r = (np.broadcast_to(np.asarray(x, float), bad.shape).ravel()[k] for x in (a, r))
        case = ", ".join(f"{name} = {np.broadcast_to(np.asarray(v, float), bad.shape).ravel()[k]:.12g} "
                         f"[{units[name]}]" for name, v in cases.items())
        raise ParameterError((f"the case {case}: " if case else "") + overlap_message(a, r))


def check_grid(scenario, axes, units):
    """:func:`check_cases` of the Cartesian product of ``axes`` (``{field: values}``) before any
    case is computed: its closest wheelsets are the smallest spacing with the largest wheels."""
    if getattr(scenario, "bogie", None) is None:
        return
    corner = {}
    for name, pick in (("bogie.wheelset_spacing", np.min), ("vehicle.wheel_radius", np.max)):
        if np.size(axes.get(name, ())):
            corner[name] = pick(axes[name])
    check_cases(scenario, corner, units)


def parse_bogie_section(section, where):
    """The :class:`Bogie` of a scenario's ``[bogie]`` table, with one-line errors.

    Raises
    ------
    ScenarioError
        Naming ``[bogie]``, the key and its unit.

    Examples
    --------
    >>> parse_bogie_section({"wheelsets": 2, "wheelset_spacing": 2.6, "frame_mass": 3000.0,
    ...                      "frame_pitch_inertia": 2500.0, "secondary_stiffness": 1.2e6,
    ...                      "secondary_damping": 3.0e4}, "scenario x").lever_arms()
    (1.3, -1.3)
    """
    if not isinstance(section, dict):
        raise ScenarioError(f"{where}: [bogie] must be a table")
    for key in section:
        if key not in BOGIE_SCHEMA:
            raise ScenarioError(f"{where}: unknown key [bogie] {clip(key)!r}; valid keys: {', '.join(BOGIE_SCHEMA)}")
    for key, unit in BOGIE_SCHEMA.items():
        if key not in section:
            raise ScenarioError(f"{where}: missing key [bogie] {key} [{unit}]")
        value = section[key]
        if key != "wheelsets" and (isinstance(value, bool) or not isinstance(value, (int, float))):
            raise ScenarioError(f"{where}: [bogie] `{key}` must be a number [{unit}], got {shown(value)}")
    try:
        return Bogie(**{key: section[key] for key in BOGIE_SCHEMA})  # its checks make the numbers floats
    except ParameterError as exc:
        raise ScenarioError(f"{where}: [bogie] {exc}") from None


def _names(base, n):
    return [f"{base}_{i + 1}" for i in range(n)]


def bogie_mechanics(vehicle: Vehicle, track: Track, bogie: Bogie, *, name="bogie") -> MechanicalModel:
    r"""The vertical bogie model as a :class:`~railstoch.mechanics.MechanicalModel`.

    ``vehicle.sprung_mass`` is the body share carried by the bogie, its suspension the
    primary suspension of each wheelset; ``track`` applies to every wheelset.
    Coordinates ``z_b, z_f, [phi,] z_k_1 … z_k_N[, z_p_1 … z_p_N]``; inputs ``u_i``,
    ``du_i``, ``ddu_i`` (rigid contact) or ``u_i`` (Hertz) per wheelset; outputs
    ``T_1 … T_N`` [N], ``z_b``, ``z_f`` [m], ``phi`` [rad], ``dz_f`` [m/s],
    ``dphi`` [rad/s] (``phi`` and ``dphi`` for N ≥ 2 only), ``z_k_i`` [m].

    Examples
    --------
    >>> from railstoch import default_scenario
    >>> sc = default_scenario()
    >>> m = bogie_mechanics(sc.vehicle, sc.track, Bogie(2, 2.6, 3000.0, 2500.0, 1.2e6, 3.0e4))
    >>> m.coordinates
    ('z_b', 'z_f', 'phi', 'z_k_1', 'z_k_2')
    >>> m.inputs
    ('u_1', 'du_1', 'ddu_1', 'u_2', 'du_2', 'ddu_2')
    """
    return MechanicalModel.from_matrices(name, bogie_matrices(vehicle, track, bogie))


def bogie_matrices(vehicle: Vehicle, track: Track, bogie: Bogie):
    r"""The matrices of the vertical bogie model of one case, from the parameter classes.

    The dict of a model function (as :func:`railstoch.vertical.vertical_matrices`):
    ``coordinates``, ``velocities``, ``inputs``, ``outputs``, ``units`` and the arrays
    ``mass``, ``damping``, ``stiffness``, ``input_matrix``, ``cq``, ``cv``, ``ca``,
    ``feedthrough``; see :func:`bogie_mechanics` for the names. The equations are
    :func:`bogie_model_matrices`' (which also takes arrays of parameters).

    Examples
    --------
    >>> from railstoch import default_scenario
    >>> sc = default_scenario()
    >>> d = bogie_matrices(sc.vehicle, sc.track, Bogie(2, 2.6, 3000.0, 2500.0, 1.2e6, 3.0e4))
    >>> d["mass"].shape, d["outputs"][:3]
    ((5, 5), ('T_1', 'T_2', 'z_b'))
    """
    return bogie_model_matrices(
        bogie.wheelsets, vehicle.sprung_mass, vehicle.wheelset_mass, vehicle.suspension_stiffness,
        vehicle.suspension_damping, track.mass, track.stiffness, track.damping, bogie.wheelset_spacing,
        bogie.frame_mass, bogie.frame_pitch_inertia, bogie.secondary_stiffness, bogie.secondary_damping,
        kh=track.contact_stiffness)


def bogie_model_matrices(wheelsets, m, mk, sv, kv, mp, sp, kp, a, mf, jf, ss, ks, *, kh=None):
    r"""Matrices of the vertical bogie model, the single source of its equations.

    Parameters
    ----------
    wheelsets : int
        :math:`N`, 1 to 4 [-] (the structure of the model: one number for every case).
    m, mk : float or ndarray
        Body share and wheelset mass [kg].
    sv, kv : float or ndarray
        Primary suspension stiffness [N/m] and damping [N s/m], per wheelset.
    mp, sp, kp : float or ndarray
        Co-moving track mass [kg], stiffness [N/m] and damping [N s/m].
    a : float or ndarray
        Wheelset spacing [m] (the lever arms :math:`l_i = ((N - 1)/2 - (i - 1))a`).
    mf, jf : float or ndarray
        Frame mass [kg] and pitch inertia [kg m²].
    ss, ks : float or ndarray
        Secondary suspension stiffness [N/m] and damping [N s/m].
    kh : float or ndarray, optional
        Hertz contact stiffness [N/m]; ``None``: rigid contact.

    Each parameter is a scalar or an array of one common shape (K,): the matrices then have
    the case index first, as for every model function (:mod:`railstoch.mechanics`), and
    :func:`~railstoch.mechanics.state_matrices` builds the state-space form of all cases.

    Returns
    -------
    dict
        ``coordinates``, ``velocities``, ``inputs``, ``outputs``, ``units`` and the arrays
        ``mass``, ``damping``, ``stiffness``, ``input_matrix``, ``cq``, ``cv``, ``ca``,
        ``feedthrough``.

    Examples
    --------
    Two wheelset spacings at once:

    >>> import numpy as np
    >>> d = bogie_model_matrices(2, 1.5e4, 2.5e3, 2e6, 4e4, 300.0, 1e8, 1e5, np.array([2.0, 3.0]),
    ...                          3000.0, 2500.0, 1.2e6, 3.0e4)
    >>> d["stiffness"].shape, d["stiffness"][:, 2, 2].tolist()
    ((2, 5, 5), [4000000.0, 9000000.0])
    """
    n = int(wheelsets)
    hertz = kh is not None
    params = [m, mk, sv, kv, mp, sp, kp, a, mf, jf, ss, ks] + ([kh] if hertz else [])
    batch = np.broadcast_shapes(*(np.shape(x) for x in params))
    # Real entries give float64; complex ones (a complex-step derivative) keep their imaginary part.
    dtype = np.result_type(float, *(np.asarray(x) for x in params))

    def column(x):
        """A parameter as an array of the batch shape, with two trailing axes for the matrices."""
        return np.broadcast_to(np.asarray(x, dtype=dtype), batch)[..., None, None]

    a_ = np.asarray(a, dtype=dtype)
    arms = [((n - 1) / 2 - i) * a_ for i in range(n)]
    pitch = n >= 2
    coords = ["z_b", "z_f"] + (["phi"] if pitch else []) + _names("z_k", n) + (_names("z_p", n) if hertz else [])
    index = {c: k for k, c in enumerate(coords)}
    size = len(coords)
    mass = np.zeros((*batch, size, size), dtype=dtype)
    damping = np.zeros_like(mass)
    stiffness = np.zeros_like(mass)
    per_input = 1 if hertz else 3
    inputs = [f"{s}_{i + 1}" for i in range(n) for s in (("u",) if hertz else ("u", "du", "ddu"))]
    forcing = np.zeros((*batch, size, len(inputs)), dtype=dtype)

    def spring(k_matrix, coefficient, rows):
        """Add coefficient·(g·q)·g to a matrix: the generalised force of a spring or damper
        whose elongation is g·q, with g the dict {coordinate: weight} (weights may be arrays)."""
        g = np.zeros((*batch, size), dtype=dtype)
        for coord, weight in rows.items():
            g[..., index[coord]] += weight
        k_matrix += column(coefficient) * (g[..., :, None] * g[..., None, :])

    def put(matrix, row, col, value):
        matrix[..., row, col] = value

    put(mass, index["z_b"], index["z_b"], m)
    put(mass, index["z_f"], index["z_f"], mf)
    if pitch:
        put(mass, index["phi"], index["phi"], jf)
    spring(stiffness, ss, {"z_f": 1.0, "z_b": -1.0})
    spring(damping, ks, {"z_f": 1.0, "z_b": -1.0})
    for i in range(n):
        zk = f"z_k_{i + 1}"
        primary = {zk: 1.0, "z_f": -1.0}
        if pitch:
            primary["phi"] = -arms[i]
        spring(stiffness, sv, primary)
        spring(damping, kv, primary)
        k = index[zk]
        if hertz:
            zp = index[f"z_p_{i + 1}"]
            put(mass, k, k, mk)
            put(mass, zp, zp, mp)
            spring(stiffness, kh, {zk: 1.0, f"z_p_{i + 1}": -1.0})
            stiffness[..., zp, zp] += sp
            damping[..., zp, zp] += kp
            put(forcing, k, i, kh)                            # k_H u_i lifts the wheelset …
            put(forcing, zp, i, -np.asarray(kh, dtype=dtype))  # … and pushes the track mass down
        else:
            put(mass, k, k, np.asarray(mk, dtype=dtype) + mp)
            stiffness[..., k, k] += sp
            damping[..., k, k] += kp
            for j, value in enumerate((sp, kp, mp)):
                put(forcing, k, per_input * i + j, value)

    outputs, units = [], []
    rows = []  # (cq, cv, ca, d) of each output, arrays of the batch shape
    n_in = len(inputs)

    def row():
        return (np.zeros((*batch, size), dtype=dtype), np.zeros((*batch, size), dtype=dtype),
                np.zeros((*batch, size), dtype=dtype), np.zeros((*batch, n_in), dtype=dtype))

    sv_, kv_ = np.asarray(sv, dtype=dtype), np.asarray(kv, dtype=dtype)
    for i in range(n):
        k = index[f"z_k_{i + 1}"]
        disp, vel, acc, feed = row()
        if hertz:
            zp = index[f"z_p_{i + 1}"]
            kh_ = np.asarray(kh, dtype=dtype)
            disp[..., zp], disp[..., k] = kh_, -kh_
            feed[..., i] = kh_
        else:
            # T̃_i = m_k z̈_k,i + F_i, F_i = s_v(z_k,i − z_f − l_i φ) + k_v(…)˙
            disp[..., k], disp[..., index["z_f"]] = sv_, -sv_
            vel[..., k], vel[..., index["z_f"]] = kv_, -kv_
            if pitch:
                disp[..., index["phi"]], vel[..., index["phi"]] = -sv_ * arms[i], -kv_ * arms[i]
            acc[..., k] = mk
        outputs.append(f"T_{i + 1}")
        units.append(SIGNAL_UNITS["T"])
        rows.append((disp, vel, acc, feed))

    def unit_row(coord, slot):
        parts = row()
        parts[slot][..., index[coord]] = 1.0
        return parts

    # (output, its coordinate, 0 displacement / 1 velocity); the units are the registry's
    frame = [("z_b", "z_b", 0), ("z_f", "z_f", 0), ("dz_f", "z_f", 1)]
    if pitch:
        frame += [("phi", "phi", 0), ("dphi", "phi", 1)]
    frame += [(f"z_k_{i + 1}", f"z_k_{i + 1}", 0) for i in range(n)]
    for name, coord, slot in frame:
        outputs.append(name)
        units.append(signal_unit(name))
        rows.append(unit_row(coord, slot))
    cq, cv, ca, feedthrough = (np.stack([r[j] for r in rows], axis=-2) for j in range(4))
    return dict(coordinates=tuple(coords), velocities=tuple(f"d{c}" for c in coords), inputs=tuple(inputs),
                outputs=tuple(outputs), units=tuple(units), mass=mass, damping=damping, stiffness=stiffness,
                input_matrix=forcing, cq=cq, cv=cv, ca=ca, feedthrough=feedthrough)


def bogie_vertical_model(vehicle: Vehicle, track: Track, bogie: Bogie, *, name="bogie"):
    """The vertical bogie model as a labelled :class:`control.StateSpace`.

    Examples
    --------
    >>> from railstoch import default_scenario
    >>> sc = default_scenario()
    >>> sys = bogie_vertical_model(sc.vehicle, sc.track, Bogie(2, 2.6, 3000.0, 2500.0, 1.2e6, 3.0e4))
    >>> sys.nstates, sys.output_labels[:2]
    (10, ['T_1', 'T_2'])
    """
    return to_statespace(bogie_mechanics(vehicle, track, bogie, name=name))


def bogie_delays(bogie: Bogie, speed):
    """``{"w_i": x_i / v}`` [s]: the delay of each wheelset's copy of the track noise.

    Examples
    --------
    >>> bogie_delays(Bogie(3, 2.0, 3000.0, 2500.0, 1.2e6, 3.0e4), 20.0)
    {'w_1': 0.0, 'w_2': 0.1, 'w_3': 0.2}
    """
    speed = positive("speed", speed, "m/s")
    return {f"w_{i + 1}": x / speed for i, x in enumerate(bogie.positions())}


def _suffixed(block, suffix, name):
    """A copy of ``block`` whose signal names carry ``_suffix`` (``T`` → ``T_2``)."""
    return ct.ss(block.A, block.B, block.C, block.D, inputs=[f"{s}_{suffix}" for s in block.input_labels],
                 outputs=[f"{s}_{suffix}" for s in block.output_labels], states=list(block.state_labels),
                 name=name)


#: The displacement coordinates of the vertical bogie model measured from the profile, and the
#: combination of the wheelsets' profiles each is measured from (:func:`profile_weights`).
PROFILE_LABELS = {"z_b": "u_mean", "z_f": "u_mean", "phi": "u_pitch"}


def profile_weights(states, wheelsets, spacing):
    r"""The profile combination each displacement of the bogie is measured from, :math:`W` [-, 1/m].

    Quasi-statically (the profile's wavelengths long against the bogie) every wheelset follows
    its own profile, :math:`z_{k,i} \approx u_i`, and the frame and the body share sit on the
    primary springs where they balance: :math:`z_f + l_i\varphi` the least-squares fit of the
    :math:`u_i` over the lever arms (equal primary springs),

    .. math:: z_b \approx z_f \approx \bar u = \frac1N\sum_i u_i, \qquad
              \varphi \approx \psi = \frac{\sum_i l_i u_i}{\sum_i l_i^2}

    (:math:`\sum_i l_i = 0`; with two wheelsets :math:`\psi = (u_1 - u_2)/a`, the chord's
    slope, and the fit is exact). Row ``r`` of the result holds the weights of :math:`u_1 \dots
    u_N` in the profile of ``states[r]``: :math:`e_i` for ``z_k_i``, :math:`1/N` for ``z_f``
    and ``z_b``, :math:`l_i/\sum_j l_j^2` for ``phi``, zero for every other state (the track
    masses' ``z_p_i`` are deflections of the track from its rest, the velocities stay
    absolute).

    Parameters
    ----------
    states : sequence of str
        State names of the vertical bogie model (:func:`bogie_model_matrices`' coordinates and
        velocities, in :func:`~railstoch.mechanics.state_matrices`' order).
    wheelsets : int
        :math:`N` [-].
    spacing : float or ndarray
        :math:`a` [m], a scalar or an array of cases (K,), real or complex.

    Returns
    -------
    ndarray
        Shape ``(*spacing.shape, len(states), N)``.

    Examples
    --------
    >>> profile_weights(["z_f", "phi", "z_k_1", "z_k_2", "dz_f"], 2, 2.0).tolist()
    [[0.5, 0.5], [0.5, -0.5], [1.0, 0.0], [0.0, 1.0], [0.0, 0.0]]
    """
    n = int(wheelsets)
    spacing = np.asarray(spacing)
    weights = np.zeros((*spacing.shape, len(states), n), dtype=np.result_type(float, spacing))
    centred = np.array([(n - 1) / 2 - i for i in range(n)])  # l_i / a
    for r, name in enumerate(states):
        if name in ("z_b", "z_f"):
            weights[..., r, :] = 1.0 / n
        elif name == "phi":
            weights[..., r, :] = centred / (centred @ centred) / spacing[..., None]
        elif name.startswith("z_k_"):
            weights[..., r, int(name[4:]) - 1] = 1.0
    return weights


def relative_to_profiles(a, b, c, rows, filters, profile, weights, *, copy=True):
    r"""``(T A T⁻¹, T B, C T⁻¹)``: the bogie's displacements measured from their profiles.

    At long wavelengths the body share, the frame and the wheelsets ride on the profile
    while the forces depend on the small differences (suspension deflections, the contact
    compression :math:`k_H(z_{p,i} + u_i - z_{k,i})`); in absolute coordinates the covariance
    of such a difference is the difference of nearly equal covariances, and at walking pace
    all its digits are lost. The similarity transform :math:`\tilde x_r = x_r - \sum_i
    W_{ri} u_i` (:func:`profile_weights`; :math:`u_i = c\,x_{F,i}` the profile of wheelset
    :math:`i`, a strictly proper output of its copy of the track filter, a combination of
    that copy's states only) is :math:`T = I - E`, with :math:`E` nonzero only in the rows
    of the vehicle's displacements and the columns of the filters' states, so that
    :math:`E^2 = 0` and :math:`T^{-1} = I + E` exactly. It changes no transfer function and
    no output, and makes every force an exact combination of small states.

    Parameters
    ----------
    a, b, c : ndarray
        The system's matrices, with any leading case axes ((..., n, n), (..., n, m),
        (..., r, n)), real or complex.
    rows : sequence of int
        The states measured from the profile (rows of ``weights``).
    filters : sequence of sequence of int
        The states of each wheelset's filter copy, in the order of the columns of ``profile``.
    profile : ndarray
        :math:`c`, the filter's row of ``u``, (..., nf).
    weights : ndarray
        :math:`W`, (..., len(rows), N).
    copy : bool
        ``False``: transform ``a``, ``b``, ``c`` in place where their dtype allows (a builder's
        own arrays).

    Returns
    -------
    tuple of ndarray
        The transformed ``a``, ``b``, ``c`` (``d`` is unchanged).

    Examples
    --------
    A mass on a spring riding on a first-order profile: its displacement from the profile.

    >>> import numpy as np
    >>> a = np.array([[-1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [4.0, -4.0, -0.4]])
    >>> b, c = np.array([[1.0], [0.0], [0.0]]), np.array([[0.0, 1.0, 0.0]])
    >>> at, bt, ct = relative_to_profiles(a, b, c, [1], [[0]], np.array([1.0]), np.array([[1.0]]))
    >>> at.tolist(), ct.tolist()
    ([[-1.0, 0.0, 0.0], [1.0, 0.0, 1.0], [0.0, -4.0, -0.4]], [[1.0, 1.0, 0.0]])
    """
    rows = np.asarray(rows, dtype=np.intp)
    columns = np.concatenate([np.asarray(f, dtype=np.intp) for f in filters])
    profile = np.asarray(profile)
    # E[rows, filter i] = W[:, i] c
    e = (weights[..., :, :, None] * profile[..., None, None, :]).reshape(*weights.shape[:-1], columns.size)
    rows, columns = _contiguous(rows), _contiguous(columns)  # slices where they can be: views, not copies
    dtype = np.result_type(a, b, c, e)
    a, b, c = (np.array(x, dtype=dtype) if copy else np.asarray(x, dtype=dtype) for x in (a, b, c))
    a[..., rows, :] -= e @ a[..., columns, :]          # T A
    a[..., :, columns] += a[..., :, rows] @ e          # (T A)(I + E)
    b[..., rows, :] -= e @ b[..., columns, :]
    c[..., :, columns] += c[..., :, rows] @ e
    return a, b, c


def _contiguous(index):
    """``index`` (increasing integers) as a slice where it is a contiguous range."""
    if index.size and np.array_equal(index, np.arange(index[0], index[0] + index.size)):
        return slice(int(index[0]), int(index[0]) + index.size)
    return index


def relative_label(state, wheelsets):
    """The name of a state of the vertical bogie model measured from its profile (``z_k_2`` →
    ``z_k_2-u_2``, ``z_f`` → ``z_f-u_mean``, ``phi`` → ``phi-u_pitch``), or ``state``.

    Examples
    --------
    >>> [relative_label(s, 2) for s in ("z_b", "phi", "z_k_2", "z_p_2", "dz_k_2")]
    ['z_b-u_mean', 'phi-u_pitch', 'z_k_2-u_2', 'z_p_2', 'dz_k_2']
    """
    if state.startswith("z_k_"):
        return f"{state}-u_{state[4:]}"
    if state == "phi" and wheelsets < 2:
        return state
    return f"{state}-{PROFILE_LABELS[state]}" if state in PROFILE_LABELS else state


def bogie_system(scenario, bogie: Bogie, speed, *, drive=None, outputs=None):
    r"""The complete bogie model at one speed: N track filters, the bogie, N drives.

    Parameters
    ----------
    scenario : Scenario
        Vehicle (body share and primary suspension), track, irregularity, drive and
        adhesion data, applied to every wheelset.
    bogie : Bogie
    speed : float
        Running speed :math:`v` [m/s].
    drive : control.StateSpace, optional
        A user's drive model (input ``T``, output ``M``, as for
        :func:`~railstoch.track_vehicle_system`), used for every wheelset; by default the
        scenario's drive, its creep law linearised at ``speed``.
    outputs : sequence of str, optional
        External outputs; by default ``T_i``, ``M_i``, ``F_k_i`` per wheelset and the frame
        bounce and pitch.

    Returns
    -------
    control.StateSpace
        Inputs ``w_1 … w_N``, which carry one white-noise source delayed by
        :func:`bogie_delays`: pass ``delays=bogie_delays(bogie, speed)`` to
        :func:`~railstoch.covariance`. The displacements are measured from the profiles
        they ride on (states ``bogie_z_k_i-u_i``, ``bogie_z_f-u_mean``, ``bogie_z_b-u_mean``,
        ``bogie_phi-u_pitch``; :func:`relative_to_profiles`), exact down to walking pace.

    Examples
    --------
    >>> from railstoch import covariance, default_scenario
    >>> sc = default_scenario()
    >>> bo = Bogie(2, 2.6, 3000.0, 2500.0, 1.2e6, 3.0e4)
    >>> sys = bogie_system(sc, bo, 20.0, outputs=["M_1", "M_2"])
    >>> sys.input_labels
    ['w_1', 'w_2']
    >>> cov = covariance(sys, delays=bogie_delays(bo, 20.0))
    >>> bool(abs(cov.std("M_1") / cov.std("M_2") - 1) < 0.5)
    True
    """
    scenario_argument(scenario)
    check_bogie(scenario, bogie)
    speed = positive("speed", speed, "m/s")
    n = bogie.wheelsets
    base_drive = drive if drive is not None else drive_model(scenario.drive, scenario.adhesion,
                                                              scenario.vehicle.wheel_radius, speed=speed)
    if "M" not in base_drive.output_labels or base_drive.input_labels != ["T"]:
        raise SignalError(f"the drive model {base_drive.name!r} must have the single input 'T' [N] and the output "
                          f"'M' [N m]; it has inputs {', '.join(base_drive.input_labels)} and outputs "
                          f"{', '.join(base_drive.output_labels)}")
    track = scenario.irregularity.shaping_filter(speed, name="track")
    vertical = bogie_vertical_model(scenario.vehicle, scenario.track, bogie)
    blocks = [vertical]
    for i in range(n):
        k = str(i + 1)
        filt = _suffixed(track, k, f"track_{k}")
        consumed = [label for label in filt.output_labels if label in vertical.input_labels]
        blocks.append(filt[consumed, :] if len(consumed) < len(filt.output_labels) else filt)
        blocks.append(_suffixed(base_drive, k, f"drive_{k}"))
    if outputs is None:
        outputs = [f"{s}_{i + 1}" for s in ("T", "M") for i in range(n)]
        outputs += [f"F_k_{i + 1}" for i in range(n) if "F_k" in base_drive.output_labels]
        outputs += ["z_f", "phi"] if n >= 2 else ["z_f"]
    system = connect_blocks(blocks, outputs=list(outputs), noise_inputs=[f"w_{i + 1}" for i in range(n)],
                            name="bogie")
    # The displacements measured from the profiles they ride on (relative_to_profiles).
    labels = list(system.state_labels)
    states = [label.removeprefix("bogie_") for label in vertical.state_labels]
    weights = profile_weights(states, n, bogie.wheelset_spacing)
    moved = [r for r in range(len(states)) if np.any(weights[r])]
    rows = [labels.index(f"bogie_{states[r]}") for r in moved]
    filters = [[k for k, label in enumerate(labels) if label.startswith((f"track_{i + 1}_", f"track_{i + 1}$"))]
               for i in range(n)]
    profile = np.asarray(track.C, dtype=float)[track.output_labels.index("u")]
    a, b, c = relative_to_profiles(np.asarray(system.A, dtype=float), np.asarray(system.B, dtype=float),
                                   np.asarray(system.C, dtype=float), rows, filters, profile, weights[moved])
    for r in moved:
        labels[labels.index(f"bogie_{states[r]}")] = f"bogie_{relative_label(states[r], n)}"
    return ct.ss(a, b, c, system.D, inputs=system.input_labels, outputs=system.output_labels, states=labels,
                 name=system.name)
