r"""Vertical model of the powered wheelset on the track (Fig. 1, eqs. 7–14, derived afresh).

Upward displacements from static equilibrium are positive: :math:`z` (sprung mass
:math:`m`), :math:`z_k` (wheelset :math:`m_k`), :math:`z_p` (track mass
:math:`m_p`); :math:`u` is the height of the rail unevenness under the wheel, and
:math:`\tilde T = T - T_0` the fluctuation of the wheel–rail force (compression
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

import numpy as np

from .mechanics import MechanicalModel, OutputEquation, to_statespace
from .parameters import Track, Vehicle

__all__ = ["vertical_mechanics", "vertical_model"]


def vertical_mechanics(vehicle: Vehicle, track: Track, *, name="vertical") -> MechanicalModel:
    """The vertical model as a :class:`~railstoch.mechanics.MechanicalModel`.

    Inputs ``u`` [m], ``du`` [m/s], ``ddu`` [m/s²] (rigid contact) or ``u`` only
    (Hertz contact); outputs ``T`` [N], ``z``, ``z_k``, ``z_p`` [m] and
    ``dz``, ``dz_k``, ``dz_p`` [m/s].

    Examples
    --------
    >>> from railstoch import default_scenario
    >>> sc = default_scenario()
    >>> vertical_mechanics(sc.vehicle, sc.track).inputs
    ('u', 'du', 'ddu')
    >>> hertz = Track(sc.track.mass, sc.track.stiffness, sc.track.damping, contact_stiffness=1.4e9)
    >>> vertical_mechanics(sc.vehicle, hertz).coordinates, vertical_mechanics(sc.vehicle, hertz).inputs
    (('z', 'z_k', 'z_p'), ('u',))
    """
    m, mk = vehicle.sprung_mass, vehicle.wheelset_mass
    sv, kv = vehicle.suspension_stiffness, vehicle.suspension_damping
    mp, sp, kp = track.mass, track.stiffness, track.damping
    if track.contact_stiffness is None:
        return MechanicalModel(
            name=name,
            coordinates=("z", "z_k"),
            velocities=("dz", "dz_k"),
            inputs=("u", "du", "ddu"),
            mass=[[m, 0.0], [0.0, mk + mp]],
            damping=[[kv, -kv], [-kv, kv + kp]],
            stiffness=[[sv, -sv], [-sv, sv + sp]],
            input_matrix=[[0.0, 0.0, 0.0], [sp, kp, mp]],
            outputs=(
                OutputEquation("T", "N", displacement=(-sv, sv), velocity=(-kv, kv), acceleration=(0.0, mk)),
                OutputEquation("z", "m", displacement=(1.0, 0.0)),
                OutputEquation("z_k", "m", displacement=(0.0, 1.0)),
                OutputEquation("z_p", "m", displacement=(0.0, 1.0), feedthrough=(-1.0, 0.0, 0.0)),
                OutputEquation("dz", "m/s", velocity=(1.0, 0.0)),
                OutputEquation("dz_k", "m/s", velocity=(0.0, 1.0)),
                OutputEquation("dz_p", "m/s", velocity=(0.0, 1.0), feedthrough=(0.0, -1.0, 0.0)),
            ),
        )
    kh = track.contact_stiffness
    return MechanicalModel(
        name=name,
        coordinates=("z", "z_k", "z_p"),
        velocities=("dz", "dz_k", "dz_p"),
        inputs=("u",),
        mass=np.diag([m, mk, mp]),
        damping=[[kv, -kv, 0.0], [-kv, kv, 0.0], [0.0, 0.0, kp]],
        stiffness=[[sv, -sv, 0.0], [-sv, sv + kh, -kh], [0.0, -kh, sp + kh]],
        input_matrix=[[0.0], [kh], [-kh]],
        outputs=(
            OutputEquation("T", "N", displacement=(0.0, -kh, kh), feedthrough=(kh,)),
            OutputEquation("z", "m", displacement=(1.0, 0.0, 0.0)),
            OutputEquation("z_k", "m", displacement=(0.0, 1.0, 0.0)),
            OutputEquation("z_p", "m", displacement=(0.0, 0.0, 1.0)),
            OutputEquation("dz", "m/s", velocity=(1.0, 0.0, 0.0)),
            OutputEquation("dz_k", "m/s", velocity=(0.0, 1.0, 0.0)),
            OutputEquation("dz_p", "m/s", velocity=(0.0, 0.0, 1.0)),
        ),
    )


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
