r"""Torsional model of the drive (Fig. 5, eqs. 16–22 and 26, derived afresh).

Angles are measured from the steady rotation at the operating point,
:math:`\Phi = \varphi - \dot\varphi_0 t - M_0/s_c` (drive side) and
:math:`\Phi_k = \varphi_k - \dot\varphi_{k0} t` (wheelset), with
:math:`\dot\varphi_0 = \dot\varphi_{k0}` (eq. 17; the printed
:math:`\dot\varphi_{t,0}` in the first relation is :math:`\dot\varphi_{k0}`). With the
motor characteristic linearised, :math:`M = M_0 + \gamma\dot\Phi` (eq. 4), and the
tractive force linearised, :math:`\mu T \approx \mu_0 T_0 + \mu_0\tilde T + T_0\beta r\dot\Phi_k`
(eq. 20), Newton's law for the two discs gives the printed eq. (21):

.. math::

    \Theta\ddot\Phi + (k_c - \gamma)\dot\Phi - k_c\dot\Phi_k + s_c\Phi - s_c\Phi_k &= 0 \\
    \Theta_k\ddot\Phi_k - k_c\dot\Phi + (k_c + T_0\beta r^2)\dot\Phi_k - s_c\Phi + s_c\Phi_k
        &= -\mu_0 r\tilde T

The shaft transmits :math:`M_c = s_c(\varphi - \varphi_k) = M_0 + s_c(\Phi - \Phi_k)`,
so the elastic torque fluctuation is :math:`\tilde M = s_c(\Phi - \Phi_k)`; the
printed eq. (26) has :math:`s_c(\Phi_k - \Phi)`, the opposite sign (same variance,
but the realisation :math:`M_0 + \tilde M` of Fig. 7 needs this sign).

The absolute angle does not enter the forces, so the model is written in the
coordinates :math:`q = [\theta, \Phi_k]` with the shaft twist
:math:`\theta = \Phi - \Phi_k`; :math:`\Phi_k` is then cyclic and not a state, and the
three states :math:`\theta, \dot\theta, \dot\Phi_k` are asymptotically stable whenever
the drive is (the four-state form in :math:`[\Phi, \Phi_k]` has an eigenvalue at 0).
Substituting :math:`\Phi = \theta + \Phi_k`:

.. math::

    \Theta\ddot\theta + \Theta\ddot\Phi_k + (k_c - \gamma)\dot\theta - \gamma\dot\Phi_k + s_c\theta &= 0 \\
    \Theta_k\ddot\Phi_k - k_c\dot\theta + T_0\beta r^2\dot\Phi_k - s_c\theta &= -\mu_0 r\tilde T
"""

from __future__ import annotations

from .mechanics import MechanicalModel, OutputEquation, to_statespace
from .parameters import Adhesion, Drive

__all__ = ["drive_mechanics", "drive_model"]


def drive_mechanics(drive: Drive, adhesion: Adhesion, wheel_radius: float, *, name="drive") -> MechanicalModel:
    """The drive model as a :class:`~railstoch.mechanics.MechanicalModel`.

    Input ``T`` [N] (wheel–rail force fluctuation); outputs ``M`` [N m] (elastic
    shaft-torque fluctuation :math:`s_c\\theta`), ``M_total`` [N m] (elastic plus
    damping torque :math:`s_c\\theta + k_c\\dot\\theta`), ``F_k`` [N] (tractive-force
    fluctuation :math:`\\mu_0\\tilde T + T_0\\beta r\\dot\\Phi_k`), ``omega`` and
    ``omega_k`` [rad/s] (angular-velocity fluctuations of the drive side and of the
    wheelset) and ``twist`` [rad].

    Examples
    --------
    >>> from railstoch import default_scenario
    >>> sc = default_scenario()
    >>> m = drive_mechanics(sc.drive, sc.adhesion, sc.vehicle.wheel_radius)
    >>> m.coordinates, m.inputs, m.cyclic_coordinates()
    (('twist', 'phi_k'), ('T',), [1])
    """
    th, thk = drive.motor_inertia, drive.wheelset_inertia
    sc, kc, gamma = drive.shaft_stiffness, drive.shaft_damping, drive.motor_torque_slope
    mu0, t0, beta = adhesion.adhesion_coefficient, adhesion.static_wheel_load, adhesion.creep_slope
    r = wheel_radius
    creep_damping = t0 * beta * r**2  # [N m s/rad]
    return MechanicalModel(
        name=name,
        coordinates=("twist", "phi_k"),
        velocities=("dtwist", "omega_k"),
        inputs=("T",),
        mass=[[th, th], [0.0, thk]],
        damping=[[kc - gamma, -gamma], [-kc, creep_damping]],
        stiffness=[[sc, 0.0], [-sc, 0.0]],
        input_matrix=[[0.0], [-mu0 * r]],
        outputs=(
            OutputEquation("M", "N m", displacement=(sc, 0.0)),
            OutputEquation("M_total", "N m", displacement=(sc, 0.0), velocity=(kc, 0.0)),
            OutputEquation("F_k", "N", velocity=(0.0, t0 * beta * r), feedthrough=(mu0,)),
            OutputEquation("omega", "rad/s", velocity=(1.0, 1.0)),
            OutputEquation("omega_k", "rad/s", velocity=(0.0, 1.0)),
            OutputEquation("twist", "rad", displacement=(1.0, 0.0)),
        ),
    )


def drive_model(drive: Drive, adhesion: Adhesion, wheel_radius: float, *, name="drive"):
    """The drive model as a labelled :class:`control.StateSpace` (states ``twist``,
    ``dtwist``, ``omega_k``).

    Examples
    --------
    >>> from railstoch import default_scenario
    >>> sc = default_scenario()
    >>> sys = drive_model(sc.drive, sc.adhesion, sc.vehicle.wheel_radius)
    >>> sys.state_labels
    ['twist', 'dtwist', 'omega_k']
    >>> bool((sys.poles().real < 0).all())
    True
    """
    return to_statespace(drive_mechanics(drive, adhesion, wheel_radius, name=name))
