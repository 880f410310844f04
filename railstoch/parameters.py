r"""Physical parameters of the powered wheelset, the track and the drive, in SI units.

Each class is a frozen dataclass validated on construction; a bad value raises
:class:`~railstoch.ParameterError` naming the field and its unit. The operating
point of the drive follows the paper's eqs. (1)–(3) and the torque balance
:math:`M_0 = r\mu_0 T_0`.
"""

from __future__ import annotations

import dataclasses

from ._errors import ParameterError
from ._validate import finite, nonnegative, positive

__all__ = [
    "GRAVITY",
    "Vehicle",
    "Track",
    "Drive",
    "Adhesion",
    "adhesion_coefficient_from_tractive_effort",
    "operating_creep",
    "operating_angular_velocity",
    "mean_shaft_torque",
]

#: Standard gravity [m/s²], for the default static wheel load (m + m_k) g.
GRAVITY = 9.81


def _check(obj, spec):
    for field, (check, unit) in spec.items():
        object.__setattr__(obj, field, check(field, getattr(obj, field), unit))


@dataclasses.dataclass(frozen=True)
class Vehicle:
    """One powered wheelset and its share of the vehicle (Fig. 1).

    Parameters
    ----------
    sprung_mass : float
        :math:`m` [kg], superstructure mass carried by the wheelset.
    wheelset_mass : float
        :math:`m_k` [kg].
    suspension_stiffness : float
        :math:`s_v` [N/m].
    suspension_damping : float
        :math:`k_v` [N s/m].
    wheel_radius : float
        :math:`r` [m].

    Examples
    --------
    >>> v = Vehicle(sprung_mass=20000.0, wheelset_mass=2500.0, suspension_stiffness=2.0e6,
    ...             suspension_damping=4.0e4, wheel_radius=0.625)
    >>> round(v.static_wheel_load, 6)  # (m + m_k) g [N]
    220725.0
    """

    sprung_mass: float
    wheelset_mass: float
    suspension_stiffness: float
    suspension_damping: float
    wheel_radius: float

    def __post_init__(self):
        _check(self, {
            "sprung_mass": (positive, "kg"),
            "wheelset_mass": (positive, "kg"),
            "suspension_stiffness": (positive, "N/m"),
            "suspension_damping": (nonnegative, "N s/m"),
            "wheel_radius": (positive, "m"),
        })

    @property
    def static_wheel_load(self):
        """Default static wheel–rail force :math:`T_0 = (m + m_k) g` [N]."""
        return (self.sprung_mass + self.wheelset_mass) * GRAVITY


@dataclasses.dataclass(frozen=True)
class Track:
    """The track mass moving with the wheelset, its support and the contact (Fig. 1).

    Parameters
    ----------
    mass : float
        :math:`m_p` [kg].
    stiffness : float
        :math:`s_p` [N/m].
    damping : float
        :math:`k_p` [N s/m].
    contact_stiffness : float or None
        Linearised Hertz contact stiffness :math:`k_H` [N/m]; ``None`` for the
        paper's rigid contact.

    Examples
    --------
    >>> Track(mass=300.0, stiffness=1.0e8, damping=1.0e5).contact_stiffness is None
    True
    >>> Track(300.0, 1.0e8, 1.0e5, contact_stiffness=1.4e9).contact_stiffness
    1400000000.0
    """

    mass: float
    stiffness: float
    damping: float
    contact_stiffness: float | None = None

    def __post_init__(self):
        spec = {"mass": (positive, "kg"), "stiffness": (positive, "N/m"), "damping": (nonnegative, "N s/m")}
        if self.contact_stiffness is not None:
            spec["contact_stiffness"] = (positive, "N/m")
        _check(self, spec)


@dataclasses.dataclass(frozen=True)
class Drive:
    """Torsional drive model (Fig. 5), quantities referred to the axle.

    Parameters
    ----------
    motor_inertia : float
        :math:`\\Theta` [kg m²], drive side (rotor and gearing referred to the axle).
    wheelset_inertia : float
        :math:`\\Theta_k` [kg m²].
    shaft_stiffness : float
        :math:`s_c` [N m/rad].
    shaft_damping : float
        :math:`k_c` [N m s/rad].
    motor_torque_slope : float
        :math:`\\gamma = dM/d\\dot\\varphi` [N m s/rad] (eq. 4): negative on a natural
        characteristic, zero under ideal torque control, positive is destabilising.

    Examples
    --------
    >>> d = Drive(motor_inertia=450.0, wheelset_inertia=250.0, shaft_stiffness=3.0e6,
    ...           shaft_damping=500.0, motor_torque_slope=-2000.0)
    >>> d.shaft_stiffness
    3000000.0
    >>> Drive(450.0, 250.0, -3.0, 500.0, -2000.0)
    Traceback (most recent call last):
    ...
    railstoch.ParameterError: `shaft_stiffness` must be > 0 [N m/rad], got -3.0
    """

    motor_inertia: float
    wheelset_inertia: float
    shaft_stiffness: float
    shaft_damping: float
    motor_torque_slope: float

    def __post_init__(self):
        _check(self, {
            "motor_inertia": (positive, "kg m²"),
            "wheelset_inertia": (positive, "kg m²"),
            "shaft_stiffness": (positive, "N m/rad"),
            "shaft_damping": (nonnegative, "N m s/rad"),
            "motor_torque_slope": (finite, "N m s/rad"),
        })


@dataclasses.dataclass(frozen=True)
class Adhesion:
    """Linearised adhesion (creep) law at the operating point (Fig. 2, eqs. 1–3, 18–20).

    Parameters
    ----------
    creep_slope : float
        :math:`\\beta = d\\mu/d(r\\dot\\varphi_k - \\dot x_0)` [s/m].
    adhesion_coefficient : float
        :math:`\\mu_0` [-], the operating adhesion (connection) coefficient, 0 < μ0 < 1.
    static_wheel_load : float
        :math:`T_0` [N], the static wheel–rail force.

    Examples
    --------
    >>> a = Adhesion(creep_slope=2.0, adhesion_coefficient=0.15, static_wheel_load=220725.0)
    >>> operating_creep(a)  # μ0/β [m/s]
    0.075
    >>> Adhesion(creep_slope=2.0, adhesion_coefficient=1.2, static_wheel_load=2e5)
    Traceback (most recent call last):
    ...
    railstoch.ParameterError: `adhesion_coefficient` must be < 1 [-] (μ0 = F_k0/T0), got 1.2
    """

    creep_slope: float
    adhesion_coefficient: float
    static_wheel_load: float

    def __post_init__(self):
        _check(self, {
            "creep_slope": (nonnegative, "s/m"),
            "adhesion_coefficient": (positive, "-"),
            "static_wheel_load": (positive, "N"),
        })
        if not self.adhesion_coefficient < 1:
            raise ParameterError(
                f"`adhesion_coefficient` must be < 1 [-] (μ0 = F_k0/T0), got {self.adhesion_coefficient!r}"
            )


def adhesion_coefficient_from_tractive_effort(tractive_effort, static_wheel_load):
    r"""Operating adhesion coefficient :math:`\mu_0 = F_{k0}/T_0` [-] (eq. 1).

    Parameters
    ----------
    tractive_effort : float
        :math:`F_{k0}` [N], the tractive effort of one wheelset.
    static_wheel_load : float
        :math:`T_0` [N].

    Examples
    --------
    >>> adhesion_coefficient_from_tractive_effort(30000.0, 200000.0)
    0.15
    """
    f = positive("tractive_effort", tractive_effort, "N")
    t0 = positive("static_wheel_load", static_wheel_load, "N")
    return f / t0


def operating_creep(adhesion: Adhesion):
    r"""Operating creep (slip) velocity :math:`r\dot\varphi_{k0} - \dot x_0 = \mu_0/\beta` [m/s] (eq. 2).

    Examples
    --------
    >>> operating_creep(Adhesion(creep_slope=2.0, adhesion_coefficient=0.15, static_wheel_load=2e5))
    0.075
    """
    if adhesion.creep_slope == 0:
        raise ParameterError("`creep_slope` must be > 0 [s/m] for an operating creep to exist")
    return adhesion.adhesion_coefficient / adhesion.creep_slope


def operating_angular_velocity(adhesion: Adhesion, speed, wheel_radius):
    r"""Wheelset angular velocity at the operating point (eq. 3) [rad/s].

    .. math:: \dot\varphi_{k0} = \frac{1}{r}\left(\frac{\mu_0}{\beta} + \dot x_0\right)

    Examples
    --------
    >>> a = Adhesion(creep_slope=2.0, adhesion_coefficient=0.15, static_wheel_load=2e5)
    >>> round(operating_angular_velocity(a, 20.0, 0.625), 6)
    32.12
    """
    v = positive("speed", speed, "m/s")
    r = positive("wheel_radius", wheel_radius, "m")
    return (operating_creep(adhesion) + v) / r


def mean_shaft_torque(adhesion: Adhesion, wheel_radius):
    r"""Mean shaft torque :math:`M_0 = r\mu_0 T_0` [N m] (torque balance before eq. 4).

    Examples
    --------
    >>> a = Adhesion(creep_slope=2.0, adhesion_coefficient=0.15, static_wheel_load=200000.0)
    >>> round(mean_shaft_torque(a, wheel_radius=0.625), 6)
    18750.0
    """
    r = positive("wheel_radius", wheel_radius, "m")
    return r * adhesion.adhesion_coefficient * adhesion.static_wheel_load
