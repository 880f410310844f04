r"""Vertical model of the powered wheelset on the track (Fig. 1, eqs. 7–14, derived afresh).

Upward displacements from static equilibrium are positive: :math:`z` (sprung mass
:math:`m`), :math:`z_k` (wheelset :math:`m_k`), :math:`z_p` (track mass
:math:`m_p`); :math:`u` is the height of the rail unevenness under the wheel, and
:math:`\tilde T = T - T_0` the fluctuation of the wheelset–rail force (both wheels together) (compression
positive, acting upward on the wheelset). Newton's law for each mass:

.. math::

    m\ddot z &= s_v(z_k - z) + k_v(\dot z_k - \dot z) \\
    m_k\ddot z_k &= -s_v(z_k - z) - k_v(\dot z_k - \dot z) + \tilde T \\
    m_p\ddot z_p &= -\tilde T - s_p z_p - k_p\dot z_p

**Rigid contact** (the paper): :math:`z_p = z_k - u`. Adding the last two equations
eliminates :math:`\tilde T` and gives, in :math:`q = [z, z_k]`,

.. math::

    m\ddot z + k_v\dot z - k_v\dot z_k + s_v z - s_v z_k &= 0 \\
    (m_k + m_p)\ddot z_k - k_v\dot z + (k_v + k_p)\dot z_k - s_v z + (s_v + s_p) z_k
        &= s_p u + k_p\dot u + m_p\ddot u

(the printed eq. 8 has :math:`k_v - k_p`, a sign misprint that would make the
track damping destabilising), and :math:`\tilde T` from the wheelset equation (eq. 14):
:math:`\tilde T = m_k\ddot z_k + k_v(\dot z_k - \dot z) + s_v(z_k - z)`. Through
:math:`\ddot z_k` it has the direct term :math:`m_k m_p/(m_k + m_p)\,\ddot u`, so
under an :math:`\Omega^{-4}` spectrum its variance is infinite.

**Hertz contact**: a linearised contact spring :math:`k_H`,
:math:`\tilde T = k_H(z_p + u - z_k)`, makes :math:`z_p` a coordinate
:math:`q = [z, z_k, z_p]` with the single input :math:`u`.
"""

from __future__ import annotations

from .mechanics import MechanicalModel, stack_matrix, to_statespace
from .parameters import Track, Vehicle
from .quantities import SIGNAL_UNITS

__all__ = ["vertical_matrices", "vertical_mechanics", "vertical_model"]


#: Outputs of the vertical model and their units (the signal registry's), in the order of the
#: output matrices.
OUTPUTS = tuple((name, SIGNAL_UNITS[name]) for name in ("T", "z", "z_k", "z_p", "dz", "dz_k", "dz_p"))


def vertical_matrices(m, mk, sv, kv, mp, sp, kp, kh=None):
    """Matrices of the vertical model, the single source of its equations.

    Parameters are :math:`m, m_k` [kg], :math:`s_v` [N/m], :math:`k_v` [N s/m],
    :math:`m_p` [kg], :math:`s_p` [N/m], :math:`k_p` [N s/m] and :math:`k_H` [N/m]
    (``None``: rigid contact), each a scalar or an array of one common shape (N,);
    the matrices then have the case index first (the batched study engine uses
    this).

    Returns
    -------
    dict
        ``coordinates``, ``velocities``, ``inputs``, ``outputs``, ``units`` and the
        arrays ``mass``, ``damping``, ``stiffness``, ``input_matrix``, ``cq``,
        ``cv``, ``ca``, ``feedthrough`` of :class:`~railstoch.mechanics.MechanicalModel`.

    Examples
    --------
    >>> d = vertical_matrices(2e4, 2.5e3, 2e6, 4e4, 300.0, 1e8, 1e5)
    >>> d["inputs"], d["mass"].tolist()
    (('u', 'du', 'ddu'), [[20000.0, 0.0], [0.0, 2800.0]])
    """
    o, i = 0.0, 1.0
    if kh is None:
        data = dict(
            coordinates=("z", "z_k"), velocities=("dz", "dz_k"), inputs=("u", "du", "ddu"),
            mass=stack_matrix([[m, o], [o, mk + mp]]),
            damping=stack_matrix([[kv, -kv], [-kv, kv + kp]]),
            stiffness=stack_matrix([[sv, -sv], [-sv, sv + sp]]),
            input_matrix=stack_matrix([[o, o, o], [sp, kp, mp]]),
            #      T        z  z_k z_p dz dz_k dz_p
            cq=stack_matrix([[-sv, sv], [i, o], [o, i], [o, i], [o, o], [o, o], [o, o]]),
            cv=stack_matrix([[-kv, kv], [o, o], [o, o], [o, o], [i, o], [o, i], [o, i]]),
            ca=stack_matrix([[o, mk], [o, o], [o, o], [o, o], [o, o], [o, o], [o, o]]),
            feedthrough=stack_matrix([[o, o, o], [o, o, o], [o, o, o], [-i, o, o],
                                      [o, o, o], [o, o, o], [o, -i, o]]),
        )
    else:
        data = dict(
            coordinates=("z", "z_k", "z_p"), velocities=("dz", "dz_k", "dz_p"), inputs=("u",),
            mass=stack_matrix([[m, o, o], [o, mk, o], [o, o, mp]]),
            damping=stack_matrix([[kv, -kv, o], [-kv, kv, o], [o, o, kp]]),
            stiffness=stack_matrix([[sv, -sv, o], [-sv, sv + kh, -kh], [o, -kh, sp + kh]]),
            input_matrix=stack_matrix([[o], [kh], [-kh]]),
            cq=stack_matrix([[o, -kh, kh], [i, o, o], [o, i, o], [o, o, i], [o, o, o], [o, o, o], [o, o, o]]),
            cv=stack_matrix([[o, o, o], [o, o, o], [o, o, o], [o, o, o], [i, o, o], [o, i, o], [o, o, i]]),
            ca=stack_matrix([[o, o, o]] * 7),
            feedthrough=stack_matrix([[kh], [o], [o], [o], [o], [o], [o]]),
        )
    data["outputs"] = tuple(name for name, _ in OUTPUTS)
    data["units"] = tuple(unit for _, unit in OUTPUTS)
    return data


def vertical_mechanics(vehicle: Vehicle, track: Track, *, name="vertical") -> MechanicalModel:
    """The vertical model as a :class:`~railstoch.mechanics.MechanicalModel`.

    Inputs ``u`` [m], ``du`` [m/s], ``ddu`` [m/s²] (rigid contact) or ``u`` only
    (Hertz contact); outputs ``T`` [N], ``z``, ``z_k``, ``z_p`` [m] and
    ``dz``, ``dz_k``, ``dz_p`` [m/s].

    Examples
    --------
    >>> from railstoch import default_scenario
    >>> sc = default_scenario()
    >>> vertical_mechanics(sc.vehicle, sc.track).coordinates
    ('z', 'z_k')
    """
    data = vertical_matrices(
        vehicle.sprung_mass, vehicle.wheelset_mass, vehicle.suspension_stiffness,
        vehicle.suspension_damping, track.mass, track.stiffness, track.damping, track.contact_stiffness,
    )
    return MechanicalModel.from_matrices(name, data)


def vertical_model(vehicle: Vehicle, track: Track, *, name="vertical"):
    """The vertical model as a labelled :class:`control.StateSpace`.

    Examples
    --------
    >>> from railstoch import default_scenario
    >>> sc = default_scenario()
    >>> vertical_model(sc.vehicle, sc.track).input_labels
    ['u', 'du', 'ddu']
    """
    return to_statespace(vertical_mechanics(vehicle, track, name=name))
