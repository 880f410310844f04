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

from ._errors import ParameterError
from .adhesion import law_name, linearisation, speed_dependent
from .mechanics import MechanicalModel, stack_matrix, to_statespace
from .parameters import Adhesion, Drive
from .quantities import SIGNAL_UNITS

__all__ = ["drive_matrices", "drive_mechanics", "drive_model"]


#: Outputs of the drive model and their units (the signal registry's), in the order of the
#: output matrices.
OUTPUTS = tuple((name, SIGNAL_UNITS[name]) for name in ("M", "M_total", "F_k", "omega", "omega_k", "twist"))

#: The further output of the drive with a motor-torque input (:func:`drive_model` with
#: ``motor_input=True``): the slip-velocity fluctuation :math:`r\dot\Phi_k` a traction
#: controller measures.
CONTROL_OUTPUTS = (("slip_velocity", SIGNAL_UNITS["slip_velocity"]),)


def drive_matrices(th, thk, s_c, kc, gamma, mu0, t0, beta, r, *, slope=None, sensitivity=None,
                   relaxation_time=None, motor_input=False):
    r"""Matrices of the drive model in the coordinates ``[twist, phi_k]`` (and
    ``creep_impulse`` with creep relaxation), the single source of its equations.

    Parameters are :math:`\Theta, \Theta_k` [kg m²], :math:`s_c` [N m/rad],
    :math:`k_c, \gamma` [N m s/rad], :math:`\mu_0` [-], :math:`T_0` [N],
    :math:`\beta` [s/m] and :math:`r` [m], each a scalar or an array of one common
    shape (N,); the matrices then have the case index first. The keywords, scalars or
    arrays (N,) too:

    slope : the creep-force slope :math:`\partial F/\partial w` [N s/m] (default
        :math:`T_0\beta`, the paper's);
    sensitivity : the load sensitivity :math:`\partial F/\partial T` [-] (default :math:`\mu_0`);
    relaxation_time : :math:`\tau = L/v` [s] of the creep relaxation (default none). The
        lagged creep-force fluctuation is the velocity :math:`\dot u` of a cyclic
        coordinate ``creep_impulse`` :math:`u` [N s],
        :math:`\tau\ddot u + \dot u = (\partial F/\partial w) r\dot\Phi_k +
        (\partial F/\partial T)\tilde T`, and it acts on the wheelset as
        :math:`r\dot u`;
    motor_input : a second input ``M_motor`` [N m], a torque on the drive-side disc, and
        the output ``slip_velocity`` [m/s].

    Returns
    -------
    dict
        As :func:`railstoch.vertical.vertical_matrices`.

    Examples
    --------
    >>> d = drive_matrices(450.0, 250.0, 3e6, 500.0, -2000.0, 0.15, 2e5, 2.0, 0.625)
    >>> d["stiffness"].tolist()
    [[3000000.0, 0.0], [-3000000.0, 0.0]]
    >>> lag = drive_matrices(450.0, 250.0, 3e6, 500.0, -2000.0, 0.15, 2e5, 2.0, 0.625, relaxation_time=1e-3)
    >>> lag["coordinates"], lag["damping"][2].tolist()  # ü + (u̇ - T0 β r Φ̇_k)/τ = μ0 T̃/τ
    (('twist', 'phi_k', 'creep_impulse'), [0.0, -250000000.0, 1000.0])
    """
    o, i = 0.0, 1.0
    slope = t0 * beta if slope is None else slope  # [N s/m]
    sens = mu0 if sensitivity is None else sensitivity  # [-]
    if relaxation_time is None:
        creep_damping = slope * r**2  # [N m s/rad]
        data = dict(
            coordinates=("twist", "phi_k"), velocities=("dtwist", "omega_k"), inputs=("T",),
            mass=stack_matrix([[th, th], [o, thk]]),
            damping=stack_matrix([[kc - gamma, -gamma], [-kc, creep_damping]]),
            stiffness=stack_matrix([[s_c, o], [-s_c, o]]),
            input_matrix=stack_matrix([[o], [-sens * r]]),
            #                  M        M_total  F_k            omega   omega_k  twist
            cq=stack_matrix([[s_c, o], [s_c, o], [o, o], [o, o], [o, o], [i, o]]),
            cv=stack_matrix([[o, o], [kc, o], [o, slope * r], [i, i], [o, i], [o, o]]),
            ca=stack_matrix([[o, o]] * 6),
            feedthrough=stack_matrix([[o], [o], [sens], [o], [o], [o]]),
        )
        motor = [[i], [o]]
        slip = [o, r]
    else:
        tau = relaxation_time
        data = dict(
            coordinates=("twist", "phi_k", "creep_impulse"), velocities=("dtwist", "omega_k", "creep_force"),
            inputs=("T",),
            # The lag equation divided by τ (ü + u̇/τ = ...): a mass matrix as well
            # conditioned as without the lag, however short τ is.
            mass=stack_matrix([[th, th, o], [o, thk, o], [o, o, i]]),
            damping=stack_matrix([[kc - gamma, -gamma, o], [-kc, o, r], [o, -slope * r / tau, i / tau]]),
            stiffness=stack_matrix([[s_c, o, o], [-s_c, o, o], [o, o, o]]),
            input_matrix=stack_matrix([[o], [o], [sens / tau]]),
            #                  M           M_total     F_k         omega      omega_k    twist
            cq=stack_matrix([[s_c, o, o], [s_c, o, o], [o, o, o], [o, o, o], [o, o, o], [i, o, o]]),
            cv=stack_matrix([[o, o, o], [kc, o, o], [o, o, i], [i, i, o], [o, i, o], [o, o, o]]),
            ca=stack_matrix([[o, o, o]] * 6),
            feedthrough=stack_matrix([[o], [o], [o], [o], [o], [o]]),
        )
        motor = [[i], [o], [o]]
        slip = [o, r, o]
    outputs = OUTPUTS
    if motor_input:
        outputs = OUTPUTS + CONTROL_OUTPUTS
        data["inputs"] = ("T", "M_motor")
        n = len(data["coordinates"])
        rows = [[data_row[0], m[0]] for data_row, m in zip(_rows(data["input_matrix"], n, 1), motor)]
        data["input_matrix"] = stack_matrix(rows)
        feed = [[x[0], o] for x in _rows(data["feedthrough"], len(OUTPUTS), 1)] + [[o, o]]
        data["feedthrough"] = stack_matrix(feed)
        for key, extra in (("cq", [o] * n), ("cv", slip), ("ca", [o] * n)):
            data[key] = stack_matrix(_rows(data[key], len(OUTPUTS), n) + [extra])
    data["outputs"] = tuple(name for name, _ in outputs)
    data["units"] = tuple(unit for _, unit in outputs)
    return data


def _rows(matrix, n_rows, n_cols):
    """The entries of a (possibly batched) matrix as nested rows of scalars or arrays (N,)."""
    return [[matrix[..., j, k] for k in range(n_cols)] for j in range(n_rows)]


def _linearised(adhesion, speed, name):
    """Keyword arguments of :func:`drive_matrices` for the law of ``adhesion`` at ``speed``."""
    if not speed_dependent(adhesion):
        return {}
    if speed is None:
        what = (f"law {law_name(adhesion)!r}" if law_name(adhesion) != "constant"
                else "creep relaxation (`relaxation_length`)")
        raise ParameterError(f"{name}: the drive model with {what} depends on the running speed: give `speed` [m/s]")
    slope, sens = (float(x) for x in linearisation(adhesion, speed))
    kwargs = {"slope": slope, "sensitivity": sens}
    if adhesion.relaxation_length is not None:
        kwargs["relaxation_time"] = adhesion.relaxation_length / float(speed)
    return kwargs


def drive_mechanics(drive: Drive, adhesion: Adhesion, wheel_radius: float, *, speed=None, motor_input=False,
                    name="drive") -> MechanicalModel:
    """The drive model as a :class:`~railstoch.mechanics.MechanicalModel`.

    Input ``T`` [N] (wheelset–rail force fluctuation, both wheels); outputs ``M`` [N m] (elastic
    shaft-torque fluctuation :math:`s_c\\theta`), ``M_total`` [N m] (elastic plus
    damping torque :math:`s_c\\theta + k_c\\dot\\theta`), ``F_k`` [N] (tractive-force
    fluctuation :math:`\\mu_0\\tilde T + T_0\\beta r\\dot\\Phi_k`, with the law's load
    sensitivity and slope in place of :math:`\\mu_0` and :math:`T_0\\beta`), ``omega`` and
    ``omega_k`` [rad/s] (angular-velocity fluctuations of the drive side and of the
    wheelset) and ``twist`` [rad].

    ``speed`` [m/s] is needed (and used) only where the linearised law depends on it: a
    law other than the paper's constant one, or a ``relaxation_length``. With
    ``motor_input=True`` the model has the further input ``M_motor`` [N m] (a torque on
    the drive-side disc, for a traction controller) and the output ``slip_velocity`` [m/s].

    Examples
    --------
    >>> from railstoch import default_scenario
    >>> sc = default_scenario()
    >>> m = drive_mechanics(sc.drive, sc.adhesion, sc.vehicle.wheel_radius)
    >>> m.coordinates, m.inputs, m.cyclic_coordinates()
    (('twist', 'phi_k'), ('T',), [1])
    """
    data = drive_matrices(
        drive.motor_inertia, drive.wheelset_inertia, drive.shaft_stiffness, drive.shaft_damping,
        drive.motor_torque_slope, adhesion.adhesion_coefficient, adhesion.static_wheel_load,
        adhesion.creep_slope, wheel_radius, motor_input=motor_input, **_linearised(adhesion, speed, name),
    )
    return MechanicalModel.from_matrices(name, data)


def drive_model(drive: Drive, adhesion: Adhesion, wheel_radius: float, *, speed=None, motor_input=False,
                name="drive"):
    """The drive model as a labelled :class:`control.StateSpace` (states ``twist``,
    ``dtwist``, ``omega_k``, and ``creep_force`` with creep relaxation).

    ``speed`` [m/s] and ``motor_input`` as in :func:`drive_mechanics`: the default model
    has the one input ``T``, so that :func:`~railstoch.covariance` sees no free input.

    Examples
    --------
    >>> from railstoch import default_scenario
    >>> sc = default_scenario()
    >>> sys = drive_model(sc.drive, sc.adhesion, sc.vehicle.wheel_radius)
    >>> sys.state_labels
    ['twist', 'dtwist', 'omega_k']
    >>> bool((sys.poles().real < 0).all())
    True
    >>> plant = drive_model(sc.drive, sc.adhesion, sc.vehicle.wheel_radius, motor_input=True)
    >>> plant.input_labels, plant.output_labels[-1]
    (['T', 'M_motor'], 'slip_velocity')
    """
    return to_statespace(drive_mechanics(drive, adhesion, wheel_radius, speed=speed, motor_input=motor_input,
                                         name=name))
