r"""Sensitivities through a speed-dependent creep law, creep relaxation and a user's block.

:func:`railstoch.sensitivity` differentiates the model's matrices by complex step: every
parameter θ_j is moved by :math:`ih_j` in case j of one batched build. This module gives
that build the blocks whose matrices the plain route cannot form: the drive linearised at
the operating point of a Kalker or Polach law (or lagged by a creep relaxation) at each
speed, and a user's vertical or drive block.

The creep law (``docs/sensitivity.md``, "Adhesion laws and creep relaxation")
    The drive model takes the slope :math:`k = \partial F/\partial w` [N s/m] and the
    load sensitivity :math:`\kappa = \partial F/\partial T` [-] of the law
    :math:`F(w, T, v; \theta)` at its operating point :math:`w_0`,
    :math:`F(w_0, T_0, v; \theta) = \mu_0 T_0`. By the implicit function theorem

    .. math::

        \frac{dw_0}{d\theta} = \frac{\partial(\mu_0T_0)/\partial\theta - \partial F/\partial\theta}
                                    {\partial F/\partial w}\quad[\mathrm{m/s}/\theta],\qquad
        \frac{dk}{d\theta} = \frac{\partial^2F}{\partial w^2}\frac{dw_0}{d\theta}
                             + \frac{\partial^2F}{\partial w\,\partial\theta} .

    Both are formed by one complex step: :math:`\partial F/\partial\theta` of the law's own
    function (:func:`railstoch.adhesion.creep_force`'s arithmetic, complex-step safe) gives
    the complex operating point :math:`w_0 + ih\,dw_0/d\theta`, at which the *analytic*
    first derivative :math:`\partial F/\partial w` (written out below for each law and
    checked against the law's complex-step slope in the tests) is evaluated with the
    complex parameters: its imaginary part is :math:`h\,dk/d\theta`, exact to rounding
    (no second derivative is differenced). The laws are proportional to the load at a
    fixed slip velocity, so :math:`\kappa = F(w_0, T_0, v)/T_0`, analytic too. The relaxation
    time is :math:`\tau = L/v`. The drive's matrices then come from
    :func:`railstoch.drive.drive_matrices` with these complex columns, per speed.

A user's block
    A :class:`~railstoch.BlockModel` is run with the complex-step columns if its function is
    complex-analytic: detected by evaluating it once with complex parameters (a
    ``TypeError``, a ``ComplexWarning`` or a real-valued result means it is not) and
    confirmed against central differences of its matrices (a function that takes
    ``abs`` or ``real`` of a parameter passes the first test, not the second). Otherwise its
    second-order matrices are differentiated by central differences, step
    :data:`BLOCK_STEP` |θ| per parameter, and the derivative is carried into the state-space
    form and the cascade as the imaginary part of a complex matrix (exact from there on).
    A fixed :class:`control.StateSpace` has no parameters of its own.
"""

from __future__ import annotations

import collections
import dataclasses
import math
import threading
import types
import warnings

import control as ct
import numpy as np

from . import adhesion as adhesion_laws
from ._warnings import RailstochWarning
from . import drive as _drive
from . import vertical as _vertical
from ._batched import _block, block_statespace
from ._errors import ParameterError, SignalError
from .covariance import _check_finite
from .mechanics import MATRICES, BlockModel, state_matrices

__all__ = []

#: Relative step of the central differences of a user's block that is not complex-analytic [-]:
#: h = ε^(1/3)|θ| balances the truncation error h²|M‴|/6 against the rounding ε|M|/h for
#: matrices that vary on the scale of the parameter itself, both ~ε^(2/3) ≈ 4e-11 relative to
#: the matrices' scale; a parameter at 0 takes h = ε^(1/3) in its own unit.
BLOCK_STEP = float(np.finfo(float).eps) ** (1 / 3)

#: Largest disagreement accepted between the complex-step matrix derivatives of a user's block
#: and its central differences, relative to the scale of the central difference of each matrix
#: (its largest entry) [-]: 1e3 times their ~4e-11 accuracy; an ``abs`` or ``real`` in the
#: function gives a disagreement of order 1.
ANALYTIC_CHECK = 1e-7

#: Parameters of the built-in vertical model (the fields a user's vertical block replaces).
VERTICAL_KEYS = ("vehicle.sprung_mass", "vehicle.wheelset_mass", "vehicle.suspension_stiffness",
                 "vehicle.suspension_damping", "track.mass", "track.stiffness", "track.damping")

#: Arguments of :func:`railstoch.drive.drive_matrices`, as parameter names.
DRIVE_KEYS = ("drive.motor_inertia", "drive.wheelset_inertia", "drive.shaft_stiffness", "drive.shaft_damping",
              "drive.motor_torque_slope", "adhesion.adhesion_coefficient", "adhesion.static_wheel_load",
              "adhesion.creep_slope", "vehicle.wheel_radius")



# -- the creep law -----------------------------------------------------------------------------------


def _law(adhesion, blocks):
    """A stand-in of ``adhesion`` whose fields in ``blocks`` (``"adhesion.<field>"``) are the
    (complex) columns: the law's functions read the fields by attribute."""
    values = {f.name: getattr(adhesion, f.name) for f in dataclasses.fields(adhesion)}
    for key in values:
        if f"adhesion.{key}" in blocks:
            values[key] = blocks[f"adhesion.{key}"]
    return types.SimpleNamespace(**values)


def creep_slope(law, w, t, v):
    r""":math:`\partial F/\partial w` [N s/m] of the law of ``law`` for w > 0, written out
    (analytic in every argument and parameter, so that a complex step through it is exact).

    Kalker :math:`F = k_x (w/v)(T/T_0)`: :math:`k_x T/(v T_0)`. Polach
    :math:`F = (2T\mu/\pi)\,\Sigma(\varepsilon)`, :math:`\Sigma = q/(1 + q^2) + \arctan(k_S\varepsilon)`,
    :math:`q = k_A\varepsilon`, :math:`\varepsilon = c\,w/(v\mu)`, :math:`c = 4\pi K_c/(3T_0)`,
    :math:`\mu = \mu_s[(1 - A)e^{-Bw} + A]`:

    .. math::

        \frac{\partial F}{\partial w} = \frac{2T}{\pi}\Bigl[\mu'\Sigma + \mu\,\Sigma'(\varepsilon)
            \frac{c}{v\mu}\Bigl(1 - \frac{w\mu'}{\mu}\Bigr)\Bigr],\quad
        \mu' = -\mu_s(1 - A)B e^{-Bw},\quad
        \Sigma' = \frac{k_A(1 - q^2)}{(1 + q^2)^2} + \frac{k_S}{1 + (k_S\varepsilon)^2} .
    """
    name = adhesion_laws.law_name(law)
    if name == "kalker":
        return law.creep_stiffness * t / (v * law.static_wheel_load)
    if name == "constant":
        return law.creep_slope * t
    return adhesion_laws._polach_slope(law, w, t, v)


def law_columns(adhesion, blocks, speed):
    r"""Slope :math:`\partial F/\partial w` [N s/m], load sensitivity [-] and relaxation time
    :math:`L/v` [s] (``None`` without relaxation) of the drive, complex arrays (S, K).

    ``blocks`` maps ``"adhesion.<field>"`` to the complex-step columns (K,), ``speed`` is
    (S, K) complex; their imaginary parts carry the steps. The operating point of each
    speed is the law's own (:func:`railstoch.adhesion.operating_point`), its derivative
    the implicit-function one of the module docstring.
    """
    law = _law(adhesion, blocks)
    name = adhesion_laws.law_name(adhesion)
    mu0, t0 = law.adhesion_coefficient, law.static_wheel_load
    shape = np.shape(speed)
    if name == "constant":  # the paper's slope T0 β, exactly as linearisation() forms it
        slope = np.broadcast_to(t0 * law.creep_slope, shape)
        sens = np.broadcast_to(mu0 + 0j, shape)
    else:
        v = np.real(speed[:, 0])
        w0 = adhesion_laws.operating_point(adhesion, v)[:, None]  # (S, 1) real [m/s]
        nominal = adhesion.static_wheel_load
        f_w = creep_slope(adhesion, w0, nominal, v[:, None])  # (S, 1) [N s/m]
        # G(θ) = μ0 T0 − F(w0, T0, v; θ) = 0 defines w0(θ); Im G(θ + ih) = h ∂G/∂θ.
        residual = mu0 * t0 - adhesion_laws._force(law, w0, t0, speed)
        w0c = w0 + 1j * (residual.imag / f_w)
        slope = creep_slope(law, w0c, t0, speed)
        sens = adhesion_laws._force(law, w0c, t0, speed) / t0  # F ∝ T at a fixed w: ∂F/∂T = F/T
    tau = None
    if adhesion.relaxation_length is not None:
        tau = law.relaxation_length / speed
    return slope, sens, tau


def law_drive(adhesion, blocks, speed):
    """The built-in drive with the law of ``adhesion`` linearised at each speed and case:
    ``(signals, (A, B, C, D))``, matrices (S, K, …)."""
    slope, sens, tau = law_columns(adhesion, blocks, speed)
    kwargs = {"slope": slope, "sensitivity": sens}
    if tau is not None:
        kwargs["relaxation_time"] = tau
    data = _drive.drive_matrices(*[blocks[key] for key in DRIVE_KEYS], **kwargs)
    a, b, c, d, _ = state_matrices(data)
    return types.SimpleNamespace(inputs=data["inputs"], outputs=data["outputs"]), (a, b, c, d)


#: Built-in vertical blocks kept for a law's drive (:func:`_builtin_vertical`) [-]: the vertical
#: model does not depend on the speed or the law, so a session that runs one vehicle through the
#: speeds one call at a time builds it once; each holds K × (n × n) complex matrices, some kB.
VERTICAL_CACHE = 8

_vertical_cache = collections.OrderedDict()
_vertical_lock = threading.Lock()


def _builtin_vertical(blocks, n_cases, hertz):
    """The built-in vertical block and its batched matrices for the complex-step columns, kept by
    their exact values (the last :data:`VERTICAL_CACHE`; the arrays read-only)."""
    keys = VERTICAL_KEYS + (("track.contact_stiffness",) if hertz else ())
    columns = [np.asarray(blocks[k]) for k in keys]
    key = (hertz, n_cases, tuple((c.dtype.str, c.shape) for c in columns), b"".join(c.tobytes() for c in columns))
    with _vertical_lock:
        found = _vertical_cache.get(key)
        if found is not None:
            _vertical_cache.move_to_end(key)
            return found
    kh = blocks["track.contact_stiffness"] if hertz else None
    vert = _block(_vertical.vertical_matrices(*[blocks[k] for k in VERTICAL_KEYS], kh), n_cases)
    matrices = block_statespace(vert)
    for x in matrices:
        x.setflags(write=False)
    found = (vert, matrices)
    with _vertical_lock:
        _vertical_cache[key] = found
        while len(_vertical_cache) > VERTICAL_CACHE:
            _vertical_cache.popitem(last=False)
    return found


def _builtin_drive(blocks, n_cases):
    drv = _block(_drive.drive_matrices(*[blocks[k] for k in DRIVE_KEYS]), n_cases)
    return drv, block_statespace(drv)


# -- a user's block ----------------------------------------------------------------------------------


class UserBlock:
    """A user's vertical or drive block (``role``) for :func:`railstoch.sensitivity`.

    ``columns`` maps each parameter of a :class:`~railstoch.BlockModel` to the parameter
    of the sensitivity whose column it takes: ``"<role>.<name>"`` for a parameter given by a
    number, the study field it follows (``"adhesion.creep_slope"``), or ``"speed"``.
    ``derivatives`` says how its matrices were differentiated, once known.
    """

    def __init__(self, role, model):
        self.role, self.model = role, model
        self.derivatives = None
        if isinstance(model, BlockModel):
            self.columns = {key: value if isinstance(value, str) else f"{role}.{key}"
                            for key, value in model.parameters.items()}
            self.table = {f"{role}.{key}": (float(value), model.units[key])
                          for key, value in model.parameters.items() if not isinstance(value, str)}
            inputs, outputs = model.inputs, model.outputs
            self.fixed = None
        elif isinstance(model, ct.StateSpace):
            if not model.isctime():
                raise SignalError(f"the {role} block {model.name!r} must be continuous-time")
            self.columns, self.table = {}, {}
            inputs, outputs = tuple(model.input_labels), tuple(model.output_labels)
            self.fixed = tuple(np.asarray(m, dtype=float) for m in (model.A, model.B, model.C, model.D))
            self.derivatives = "none (a fixed StateSpace has no parameters)"
        else:
            raise SignalError(f"`{role}` must be a railstoch.BlockModel or a control.StateSpace, got {model!r}")
        name = getattr(model, "name", role)
        if role == "drive":
            if "T" not in inputs:
                raise SignalError(f"the drive block {name!r} must take the input 'T' [N]; its inputs are "
                                  f"{', '.join(inputs)}")
            self.input_columns = [inputs.index("T")]  # a further input (a motor torque) is not driven
            self.inputs = ("T",)
        else:
            if "T" not in outputs:
                raise SignalError(f"the vertical block {name!r} must produce the output 'T' [N]; its outputs are "
                                  f"{', '.join(outputs)}")
            bad = [u for u in inputs if u not in ("u", "du", "ddu")]
            if bad:
                raise SignalError(f"the vertical block {name!r} has the input {bad[0]!r}, which the track does not "
                                  "produce (u [m], du [m/s], ddu [m/s²])")
            self.input_columns = list(range(len(inputs)))
            self.inputs = tuple(inputs)
        self.outputs = tuple(outputs)

    def links(self):
        """The study fields (and ``"speed"``) a BlockModel's parameters follow."""
        return {value for value in self.columns.values() if not value.startswith(f"{self.role}.")}

    def matrices(self, blocks, speed):
        """``(signals, (A, B, C, D))`` for the complex-step columns ``blocks`` (K,) and ``speed``
        (S, K): (K, …), or (S, K, …) for a block that follows the speed."""
        signals = types.SimpleNamespace(inputs=self.inputs, outputs=self.outputs)
        n_cases = np.shape(speed)[1]
        if self.fixed is not None:
            a, b, c, d = self.fixed
            b, d = b[:, self.input_columns], d[:, self.input_columns]
            self._check(a, b, c, d)
            return signals, tuple(np.broadcast_to(m, (n_cases, *m.shape)) for m in (a, b, c, d))
        per_speed = "speed" in self.columns.values()
        lead = np.shape(speed) if per_speed else (n_cases,)

        def column(name):
            return np.broadcast_to(speed if name == "speed" else blocks[name], lead)

        data = self._complex_step({key: column(name) for key, name in self.columns.items()}, lead)
        reference = self._central_differences({key: column(name) for key, name in self.columns.items()}, lead)
        if data is not None and _agrees(data, reference):
            self.derivatives = "complex step"
        else:
            self.derivatives = (f"central differences (step {BLOCK_STEP:.1e} relative; the matrices function is "
                                "not complex-analytic)")
            data = reference
        a, b, c, d, _ = state_matrices(data)
        b, d = b[..., self.input_columns], d[..., self.input_columns]
        self._check(*(np.real(m[..., 0, :, :]) for m in (a, b, c, d)))  # the nominal case (case 0)
        return signals, (a, b, c, d)

    def _check(self, *matrices):
        """The one-line SignalError of :func:`railstoch.covariance` for nominal matrices of the block
        that hold a nan, an infinity or an entry beyond ``covariance.LARGEST_ENTRY`` (whose solves
        would overflow: the stability test would then name an instability the model does not have)."""
        _check_finite(types.SimpleNamespace(name=f"block {getattr(self.model, 'name', self.role)!r}"), *matrices)

    def _call(self, values, lead):
        flat = {key: np.ravel(value) for key, value in values.items()}
        data = self.model.matrices(flat)
        n = math.prod(lead)
        out = dict(data)
        for key in MATRICES:
            m = np.asarray(data[key])
            out[key] = np.broadcast_to(m, (n, *m.shape[-2:])).reshape(*lead, *m.shape[-2:])
        return out

    def _complex_step(self, values, lead):
        """The function on the complex columns, or None if it is not complex-analytic."""
        with warnings.catch_warnings():
            warnings.simplefilter("error", np.exceptions.ComplexWarning)
            try:
                data = self._call(values, lead)
            except (TypeError, np.exceptions.ComplexWarning):
                return None
        if not any(np.iscomplexobj(data[key]) for key in MATRICES):
            return None
        return data

    def _central_differences(self, values, lead):
        """The matrices M0 + i Σ_c Im(θ_c) ∂M/∂θ_c, ∂M/∂θ_c by central differences of the function."""
        real = {key: np.real(value) for key, value in values.items()}
        # Every case of a column holds the same real value (the speed per speed, in axis 0).
        distinct = sorted(set(self.columns.values()))
        base = {key: value[..., :1] for key, value in real.items()}  # (…, 1)
        cases = [base]
        steps = {}
        for name in distinct:
            keys = [key for key, col in self.columns.items() if col == name]
            theta = base[keys[0]]
            h = BLOCK_STEP * np.where(theta != 0, np.abs(theta), 1.0)
            # the width the function sees: θ ± h rounded, so that the rounding of θ ± h does not enter
            steps[name] = ((theta + h) - (theta - h)) / 2
            for sign in (1.0, -1.0):
                cases.append({key: value + (sign * h if key in keys else 0.0) for key, value in base.items()})
        stacked = {key: np.concatenate([case[key] for case in cases], axis=-1) for key in base}
        lead_fd = (*lead[:-1], len(cases))
        data = self._call(stacked, lead_fd)
        imag = {name: np.imag(values[next(k for k, c in self.columns.items() if c == name)]) for name in distinct}
        out = dict(data)
        for key in MATRICES:
            m = data[key]
            nominal = m[..., :1, :, :]
            total = np.zeros((*lead, *m.shape[-2:]), dtype=complex)
            total += nominal
            for i, name in enumerate(distinct):
                h = steps[name][..., None, None]
                derivative = (m[..., 1 + 2 * i:2 + 2 * i, :, :] - m[..., 2 + 2 * i:3 + 2 * i, :, :]) / (2 * h)
                total = total + 1j * imag[name][..., None, None] * derivative
            out[key] = total
        return out


def _agrees(data, reference):
    """Whether the complex-step matrices match the central differences': their imaginary parts
    (the derivatives) to :data:`ANALYTIC_CHECK`, their real parts (the nominal matrices, which the
    complex step leaves exact to O(h²)) to rounding, each relative to the matrix's scale per case."""
    for key in MATRICES:
        a, b = np.asarray(data[key]), np.asarray(reference[key])
        for part, tol in ((np.imag, ANALYTIC_CHECK), (np.real, 1e-12)):
            x, y = part(a), part(b)
            scale = np.max(np.abs(y), axis=(-2, -1), keepdims=True)
            if not np.all(np.abs(x - y) <= tol * scale):
                return False
    return True


# -- the parts of the cascade --------------------------------------------------------------------------


def parts_for(scenario, bogie=None, vertical=None, drive=None):
    """The :class:`Parts` of a scenario and the user's blocks, or ``None`` where the plain batched
    build of :func:`railstoch.sensitivity` forms the model (the paper's law, no relaxation, the
    built-in blocks); a one-line ParameterError for what is not covered with a bogie."""
    hertz = scenario.track.contact_stiffness is not None
    if bogie is not None:
        if vertical is not None:
            raise ParameterError("a bogie's vertical model is its own (frame and wheelsets coupled through the "
                                 "secondary suspension): give sensitivity no `vertical` block with a `bogie`")
        if drive is not None:
            bogie_drive(drive)  # the signals a bogie's drive needs, checked before any work
            if message := adhesion_laws.replaced_law_message(scenario.adhesion):
                warnings.warn(message, RailstochWarning, stacklevel=5)
        return None  # (the bogie's route: railstoch.sensitivity._bogie_sensitivity, with bogie_parts)
    if vertical is not None or drive is not None:
        if drive is not None and (message := adhesion_laws.replaced_law_message(scenario.adhesion)):
            warnings.warn(message, RailstochWarning, stacklevel=5)
        return Parts(scenario, hertz, vertical, drive)
    if not adhesion_laws.speed_dependent(scenario.adhesion):
        return None
    return Parts(scenario, hertz)


def bogie_drive(drive):
    """A user's drive for every wheelset of a bogie as a :class:`UserBlock`: it must have the single
    input ``T`` [N] and the output ``M`` [N m], as :func:`railstoch.bogie_system` takes it."""
    block = UserBlock("drive", drive)
    inputs = drive.inputs if isinstance(drive, BlockModel) else tuple(drive.input_labels)
    if inputs != ("T",) or "M" not in block.outputs:
        raise SignalError(f"the drive block {getattr(drive, 'name', 'drive')!r} of a bogie must have the single input "
                          f"'T' [N] and the output 'M' [N m]; it has inputs {', '.join(inputs)} and outputs "
                          f"{', '.join(block.outputs)}")
    return block


def bogie_parts(scenario, drive):
    """The :class:`Parts` of a bogie with a user's ``drive`` for every wheelset (``None``: the built-in
    drive, which :func:`railstoch.sensitivity._bogie_build` forms itself): its parameter table and how
    its matrices were differentiated. The bogie's vertical model is always its own."""
    if drive is None:
        return None
    parts = Parts(scenario, scenario.track.contact_stiffness is not None)
    parts.drive = bogie_drive(drive)
    return parts


class Parts:
    """The ``parts`` callable of :func:`railstoch.sensitivity._system`: the vertical and the drive
    block for the complex-step columns, built-in (the drive linearised per speed where its law
    needs it) or a user's."""

    def __init__(self, scenario, hertz, vertical=None, drive=None):
        self.adhesion = scenario.adhesion
        self.hertz = hertz
        self.vertical = None if vertical is None else UserBlock("vertical", vertical)
        self.drive = None if drive is None else UserBlock("drive", drive)

    def __call__(self, blocks, speed):
        n_cases = np.shape(speed)[1]
        if self.vertical is None:
            vert, vmat = _builtin_vertical(blocks, n_cases, self.hertz)
        else:
            vert, vmat = self.vertical.matrices(blocks, speed)
        if self.drive is not None:
            drv, dmat = self.drive.matrices(blocks, speed)
        elif adhesion_laws.speed_dependent(self.adhesion):
            drv, dmat = law_drive(self.adhesion, blocks, speed)
        else:
            drv, dmat = _builtin_drive(blocks, n_cases)
        return vert, drv, vmat, dmat

    def derivatives(self):
        """``{role: how its matrices were differentiated}``."""
        out = {"track": "complex step"}
        for role in ("vertical", "drive"):
            part = getattr(self, role)
            out[role] = "complex step" if part is None else part.derivatives
        return out

    def table(self, table):
        """The parameter table of the scenario adapted to the blocks: a user's block replaces the
        fields of the built-in one it stands for (those it does not follow) by its own."""
        out = dict(table)
        links = set()
        for part in (self.vertical, self.drive):
            if part is not None:
                links |= part.links()
        if self.vertical is not None:
            for key in (*VERTICAL_KEYS, "track.contact_stiffness"):
                if key not in links:
                    out.pop(key, None)
            out.update(self.vertical.table)
        if self.drive is not None:
            for key in [k for k in out if k.startswith("drive.")]:
                if key not in links:
                    out.pop(key)
            out.update(self.drive.table)
        for part in (self.vertical, self.drive):
            for field in part.links() if part is not None else ():
                if field != "speed" and field not in out:
                    raise ParameterError(f"parameter of block {part.model.name!r} follows {field!r}, which is no "
                                         f"parameter of this scenario; valid: speed, {', '.join(out)}")
        return out

    def outputs(self, outputs):
        """The outputs, checked against the signals of the blocks."""
        drive_outputs = self.drive.outputs if self.drive is not None else tuple(y for y, _ in _drive.OUTPUTS)
        vertical_outputs = self.vertical.outputs if self.vertical is not None else tuple(
            y for y, _ in _vertical.OUTPUTS)
        names = list(dict.fromkeys((*drive_outputs, *vertical_outputs, "u", "du")))
        return checked_outputs(("M",) if outputs is None else outputs, names)


def checked_outputs(outputs, names, example="M"):
    """``outputs`` (a name or a sequence of names) as a tuple of distinct names among ``names``
    (``None``: any strings, a bogie's names being checked where its system is built), or a
    one-line ParameterError."""
    if isinstance(outputs, str):
        outputs = (outputs,)
    try:
        outputs = tuple(outputs)
    except TypeError:
        raise ParameterError(f"`outputs` must be a sequence of signal names, got {outputs!r}") from None
    if not outputs:
        raise ParameterError(f"`outputs` must name at least one signal, e.g. ('{example}',) [N m]")
    for y in outputs:
        if names is None:
            if not isinstance(y, str):
                raise ParameterError(f"`outputs` must be signal names, e.g. ('{example}',) [N m], got {y!r}")
        elif y not in names:
            raise ParameterError(f"unknown output {y!r}; available: {', '.join(names)}")
    if len(set(outputs)) != len(outputs):
        raise ParameterError(f"`outputs` must be distinct, got {list(outputs)}")
    return outputs
