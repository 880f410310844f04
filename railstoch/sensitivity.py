r"""Exact parameter sensitivities of σ_M and of the dynamic factor, from one adjoint solve.

For the stationary state covariance :math:`P` of the built-in model (track filter →
vertical model → drive, unit-intensity white noise :math:`w`),

.. math:: A P + P A^T + B B^T = 0, \qquad \sigma_y^2 = c_y P c_y^T ,

and the adjoint (observability) Gramian :math:`L` of the output,

.. math:: A^T L + L A + c_y^T c_y = 0 ,

the derivative of :math:`\sigma_y^2` with respect to any parameter :math:`\theta` is

.. math::

    \frac{\partial\sigma_y^2}{\partial\theta}
      = 2\,\Bigl[\langle L P, \partial_\theta A\rangle + \langle L B, \partial_\theta B\rangle
        + \langle c_y P, \partial_\theta c_y\rangle\Bigr],
    \qquad \langle X, Y\rangle = \textstyle\sum_{ij} X_{ij} Y_{ij},

so that two Lyapunov solves (one Schur form) give the derivatives with respect to
every parameter at once. The matrix derivatives :math:`\partial_\theta A`,
:math:`\partial_\theta B`, :math:`\partial_\theta c_y` come from the model's own
parameter → matrix functions (:func:`railstoch.vertical.vertical_matrices`,
:func:`railstoch.drive.drive_matrices`, the batched block formulas of
:mod:`railstoch._batched`) evaluated by **complex step**,
:math:`\partial_\theta A = \operatorname{Im} A(\theta + i h)/h` with
:math:`h = 10^{-20}|\theta|`: exact to rounding, because those functions are
analytic in their arguments (sums, products, a matrix inverse) and no difference of
nearly equal numbers is formed. At several speeds all parameters are perturbed in one
batched call through the whole cascade. At one speed each block is evaluated on the cases
of its own parameters only and the cascade is formed once, for the nominal parameters: the
gradient of σ² with respect to A, B and c (the matrices L P, L B, c P) is carried back
through the connection of the track filter and the vehicle (the product rule in reverse) and
meets each block's derivatives in one product.
For a bogie (``sensitivity(..., bogie=…)``) the delayed cross terms of the covariance are
differentiated too, through their own adjoints and the adjoint of the Fréchet derivative
of the delayed transition; its matrices and their derivatives come from one batched
complex-step build through the bogie's own model function.
A speed-dependent creep law, creep relaxation and a user's block are differentiated through
:mod:`railstoch._sensitivity_laws`. The derivation with units is in ``docs/sensitivity.md``.
"""

from __future__ import annotations

import collections
import dataclasses
import functools
import math
import threading
import warnings
import weakref

import numpy as np
import scipy.linalg

from . import _batched_bogie
from . import drive as _drive
from . import _sensitivity_laws
from . import vertical as _vertical
from ._batched import _block, block_statespace
from ._errors import AccuracyError, ParameterError, SignalError, StabilityError
from ._lyapunov import LyapunovSolver
from ._validate import guarded, instance
from ._warnings import PlausibilityWarning, UnloadingWarning
from .mechanics import state_matrices
from .bogie import BOGIE_FIELDS, Bogie, bogie_delays, bogie_model_matrices, bogie_system
from .adhesion import speed_dependent
from .analysis import unloading_at
from .covariance import DEFAULT_RTOL
from .loads import UNLOADING_SIGMAS, level
from .parameters import SECTIONS, SPEED_META, check_speed, parameter_table, scenario_plausibility, value_message
from .scenario import Scenario
from .spectra import RationalSpectrum, _poly_roots
from .system import explain_instability

__all__ = ["SensitivityResult", "sensitivity", "sensitivity_parameters"]

#: Relative complex step [-]: far below any change of the model over its parameters'
#: scales, far above the underflow threshold (the step is only ever multiplied).
COMPLEX_STEP = 1e-20

#: Speeds assembled together [-]: the perturbed matrices of one chunk are
#: (speeds × parameters × n × n) complex numbers, about 30 MB at 500 speeds.
CHUNK = 500

#: Scenario parameters entering the mean shaft torque M0 = r μ0 T0 (the chain rule of d).
M0_PARAMETERS = ("vehicle.wheel_radius", "adhesion.adhesion_coefficient", "adhesion.static_wheel_load")

_TRACK_OUTPUTS = ("u", "du", "ddu")


# -- the parameters ------------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class _Spectrum:
    """A rational spectrum in factored form, S = K Π(Ω² + z²)/Π(Ω² + p²).

    ``poles`` and ``zeros`` are groups of corner wavenumbers q [rad/m] (Re q > 0): a
    real corner alone, or a complex-conjugate pair, scaled together by one parameter,
    the modulus |q|.
    """

    gain: float
    poles: tuple
    zeros: tuple
    gain_unit: str


def _corner_groups(ascending):
    """Groups of corner wavenumbers of a polynomial in x = Ω² (roots x = -q²)."""
    roots = _poly_roots(ascending)
    q = np.sqrt(-roots.astype(complex))  # principal root: Re q >= 0
    groups, used = [], np.zeros(q.size, dtype=bool)
    order = np.argsort(np.abs(q), kind="stable")
    for i in order:
        if used[i]:
            continue
        used[i] = True
        if abs(q[i].imag) <= 1e-12 * abs(q[i]):
            groups.append((complex(q[i].real),))
            continue
        free = [j for j in order if not used[j]]
        j = min(free, key=lambda j: abs(q[j] - np.conj(q[i])))
        used[j] = True
        groups.append((complex(q[i]), complex(np.conj(q[i]))))
    return tuple(groups)


@functools.lru_cache(maxsize=64)
def _factored(spectrum):
    num, den = np.asarray(spectrum.numerator), np.asarray(spectrum.denominator)
    excess = 2 * (len(den) - len(num))
    return _Spectrum(gain=float(num[-1] / den[-1]), poles=_corner_groups(den), zeros=_corner_groups(num),
                     gain_unit=f"m²/(rad/m)·(rad/m)^{excess}")


def sensitivity_parameters(scenario, *, vertical=None, drive=None):
    """The parameters whose sensitivities :func:`sensitivity` gives: ``{name: (value, unit)}``.

    Every parameter of the scenario's ``vehicle``, ``track``, ``drive`` and ``adhesion``
    sections (as ``section.key``, an absent optional one left out), and the track
    spectrum in its factored form
    :math:`S(\\Omega) = K\\prod_j(\\Omega^2 + z_j^2)/\\prod_i(\\Omega^2 + p_i^2)`:
    ``irregularity.amplitude`` :math:`K`, the corner wavenumbers
    ``irregularity.pole_1`` … and ``irregularity.zero_1`` … [rad/m] by increasing size
    (a complex-conjugate pair is one parameter, its modulus). The running speed is a
    parameter too, added per speed by :func:`sensitivity`. With a user's ``vertical`` or
    ``drive`` block (as :func:`sensitivity` takes it), the block's own parameters in place of
    the fields of the built-in block it replaces.

    Examples
    --------
    >>> from railstoch import default_scenario
    >>> p = sensitivity_parameters(default_scenario())
    >>> p["drive.shaft_stiffness"], p["irregularity.pole_2"]
    ((3000000.0, 'N m/rad'), (0.8246, 'rad/m'))
    >>> len(p)  # 5 + 3 + 5 + 3 scenario fields (no contact stiffness: rigid), K and two corners
    19
    """
    scenario = instance("scenario", scenario, Scenario, "a Scenario")
    table = _parameter_table(scenario, _factored(scenario.irregularity))
    parts = _sensitivity_laws.parts_for(scenario, None, vertical, drive)
    return table if parts is None else parts.table(table)


@functools.lru_cache(maxsize=16)
def _table_layout(section_types):
    """``(section, key, "section.key", unit)`` of every parameter of the sections' dataclass types."""
    return tuple((section, key, f"{section}.{key}", meta["unit"])
                 for section, kind in zip(SECTIONS, section_types)
                 for key, meta in parameter_table(kind).items())


def _parameter_table(scenario, spec):
    out = {}
    sections = [getattr(scenario, section) for section in SECTIONS]
    objects = dict(zip(SECTIONS, sections))
    for section, key, name, unit in _table_layout(tuple(type(obj) for obj in sections)):
        value = getattr(objects[section], key)
        if value is not None and not isinstance(value, str):  # (a law's or a preset's name is no parameter)
            out[name] = (float(value), unit)
    out["irregularity.amplitude"] = (spec.gain, spec.gain_unit)
    for kind, groups in (("pole", spec.poles), ("zero", spec.zeros)):
        for i, group in enumerate(groups, 1):
            if abs(group[0]) > 0:  # a zero at Ω = 0 (a band's high-pass) is no parameter
                out[f"irregularity.{kind}_{i}"] = (float(abs(group[0])), "rad/m")
    return out


# -- the model, batched and analytic in every parameter --------------------------------------------


def _polymul(a, b):
    """Product of batched ascending polynomials, lists of arrays (N,)."""
    out = [0.0] * (len(a) + len(b) - 1)
    for i, x in enumerate(a):
        for j, y in enumerate(b):
            out[i + j] = out[i + j] + x * y
    return out


def _corner_poly(groups, scales, v):
    """Π over the groups of (s + v c q) or (s + v c q)(s + v c q̄), ascending in s."""
    poly = [1.0]
    for group, c in zip(groups, scales):
        if len(group) == 1:
            factor = [v * c * group[0].real, 1.0]
        else:
            q = group[0]
            factor = [(v * c) ** 2 * abs(q) ** 2, 2 * v * c * q.real, 1.0]
        poly = _polymul(poly, factor)
    return poly


def _track_filter(spec, p, v, n_cases):
    r"""Batched (A, B, C, D) of the shaping filter, analytic in K, the corners and v.

    :math:`H(s) = \sqrt{\pi K v^{2(n_p - n_z) - 1}}\,\prod(s + v z)/\prod(s + v p)`
    (``|H(iω)|² = π S(ω/v)/v``), in the controllable canonical form of
    :meth:`railstoch.RationalSpectrum.shaping_filter`, outputs u, du and ddu where finite.
    """
    pole_scales = [p[f"irregularity.pole_{i}"] / abs(g[0]) for i, g in enumerate(spec.poles, 1)]
    zero_scales = [p[f"irregularity.zero_{i}"] / abs(g[0]) if abs(g[0]) > 0 else 1.0
                   for i, g in enumerate(spec.zeros, 1)]
    a = _corner_poly(spec.poles, pole_scales, v)  # monic, degree n
    b0 = _corner_poly(spec.zeros, zero_scales, v)
    n, m = len(a) - 1, len(b0) - 1
    gain = np.sqrt(math.pi * p["irregularity.amplitude"] * v ** (2 * (n - m) - 1))
    b = [gain * c for c in b0]
    dtype = np.result_type(*[np.asarray(x) for x in (*a, *b, v)])
    A = np.zeros((n_cases, n, n), dtype=dtype)
    for j in range(n - 1):
        A[:, j, j + 1] = 1.0
    for j in range(n):
        A[:, n - 1, j] = -a[j]
    B = np.zeros((n_cases, n, 1), dtype=dtype)
    B[:, n - 1, 0] = 1.0
    n_rows = min(3, n - m + 1)  # u, du, ddu while the relative degree allows
    C = np.zeros((n_cases, n_rows, n), dtype=dtype)
    D = np.zeros((n_cases, n_rows, 1), dtype=dtype)
    for k in range(n_rows):
        c, d = C[:, k], D[:, k, 0]
        for j, bj in enumerate(b):
            if j + k < n:
                c[:, j + k] += bj
            else:  # ξ^(n) = -a·x + w
                for i in range(n):
                    c[:, i] -= bj * a[i]
                d += bj
    return A, B, C, D, _TRACK_OUTPUTS[:n_rows]


#: Parameter sets whose vertical and drive blocks :func:`_blocks` keeps [-]: the blocks do not
#: depend on the speed, and a few sets cover a session that explores one vehicle at many speeds,
#: one call at a time (each set holds K × (n × n) complex matrices, some tens of kB).
BLOCK_CACHE = 8

_block_cache = collections.OrderedDict()
_block_lock = threading.Lock()  # the store is shared by threads; building happens outside the lock


def _blocks(blocks, n_blocks, hertz, key=None):
    """The vertical and the drive block, and their batched ``(A, B, C, D)``, for the parameter
    columns ``blocks`` (K cases each, real or complex).

    They come from the model functions (:func:`railstoch.vertical.vertical_matrices`,
    :func:`railstoch.drive.drive_matrices`, the formulas of :func:`railstoch._batched.block_statespace`)
    and depend on no speed: the last :data:`BLOCK_CACHE` parameter sets are kept, keyed by
    their exact values, so that a second call for the same vehicle (at another speed) builds
    only the speed-dependent track filter and the cascade. The kept arrays are read-only.
    ``key`` identifies ``blocks`` where the caller has it at hand (their names and values).
    """
    if key is None:
        names = sorted(blocks)
        values = [np.asarray(blocks[name]) for name in names]
        key = (tuple(names), tuple((value.dtype.str, value.shape) for value in values),
               b"".join(value.tobytes() for value in values))
    key = (hertz, n_blocks, key)
    with _block_lock:
        found = _block_cache.get(key)
        if found is not None:
            _block_cache.move_to_end(key)
            return found
    vkeys = ("vehicle.sprung_mass", "vehicle.wheelset_mass", "vehicle.suspension_stiffness",
             "vehicle.suspension_damping", "track.mass", "track.stiffness", "track.damping")
    kh = blocks["track.contact_stiffness"] if hertz else None
    vert = _block(_vertical.vertical_matrices(*[blocks[k] for k in vkeys], kh), n_blocks)
    dkeys = ("drive.motor_inertia", "drive.wheelset_inertia", "drive.shaft_stiffness", "drive.shaft_damping",
             "drive.motor_torque_slope", "adhesion.adhesion_coefficient", "adhesion.static_wheel_load",
             "adhesion.creep_slope", "vehicle.wheel_radius")
    drv = _block(_drive.drive_matrices(*[blocks[k] for k in dkeys]), n_blocks)
    matrices = block_statespace(vert), block_statespace(drv)
    for x in (*matrices[0], *matrices[1]):
        x.setflags(write=False)
    found = (vert, drv, *matrices)
    with _block_lock:
        _block_cache[key] = found
        while len(_block_cache) > BLOCK_CACHE:
            _block_cache.popitem(last=False)
    return found


def _system(spec, track, blocks, n_blocks, hertz, outputs, block_key=None, parts=None):
    """Batched (A, B, C, D), shape (S, K, …), of the interconnection track → vertical → drive.

    ``blocks`` maps the vehicle, track, drive and adhesion parameters to arrays (K,) (the
    vertical and drive blocks do not depend on the speed and are built once for all
    speeds); ``track`` maps the spectrum parameters and ``speed`` to arrays (S, K). Real
    or complex. States and output rows as :func:`railstoch.track_vehicle_system`
    (displacements relative to the profile).

    ``parts``, if given, is the callable ``parts(blocks, speed)`` that gives the vertical
    and the drive block in place of :func:`_blocks`, as ``(vertical, drive, (Av, Bv, Cv, Dv),
    (Ad, Bd, Cd, Dd))``, their matrices of shape (K, …) or, per speed, (S, K, …): a drive
    whose linearised creep law depends on the speed, a user's block
    (:mod:`railstoch._sensitivity_laws`).
    """
    n_speeds = np.shape(track["speed"])[0]
    flat = {key: np.ravel(value) for key, value in track.items()}
    At, Bt, Ct, Dt, track_out = _track_filter(spec, flat, flat["speed"], flat["speed"].size)
    At, Bt, Ct, Dt = (x.reshape(n_speeds, n_blocks, *x.shape[1:]) for x in (At, Bt, Ct, Dt))
    if parts is None:
        vert, drv, (Av, Bv, Cv, Dv), (Ad, Bd, Cd, Dd) = _blocks(blocks, n_blocks, hertz, block_key)
    else:
        vert, drv, (Av, Bv, Cv, Dv), (Ad, Bd, Cd, Dd) = parts(blocks, track["speed"])
    missing = [u for u in vert.inputs if u not in track_out]
    if missing:
        raise SignalError(
            "input 'ddu' of the vertical model is produced by no block (the rail acceleration is not a finite "
            "signal for a spectrum falling only as Ω⁻²; use a Hertz contact, `contact_stiffness` [N/m])")
    sel = [track_out.index(u) for u in vert.inputs]
    Cts, Dts = Ct[..., sel, :], Dt[..., sel, :]
    iT = vert.outputs.index("T")
    CvT, DvT = Cv[..., iT:iT + 1, :], Dv[..., iT:iT + 1, :]
    nt, nv, nd = At.shape[-1], Av.shape[-1], Ad.shape[-1]
    n = nt + nv + nd
    t, vv, d = slice(0, nt), slice(nt, nt + nv), slice(nt + nv, n)
    dtype = np.result_type(At, Av, Ad, Bv, Bd, Ct)
    lead = (n_speeds, n_blocks)
    A = np.zeros((*lead, n, n), dtype=dtype)
    A[..., t, t] = At
    A[..., vv, t] = Bv @ Cts
    A[..., vv, vv] = Av
    BdDvT = Bd @ DvT
    A[..., d, t] = BdDvT @ Cts
    A[..., d, vv] = Bd @ CvT
    A[..., d, d] = Ad
    B = np.concatenate([Bt, Bv @ Dts, BdDvT @ Dts], axis=-2)
    Crows, Drows = [], []
    zeros = lambda k: np.zeros((*lead, 1, k), dtype=dtype)  # noqa: E731
    wide = lambda x: np.broadcast_to(x, (*lead, *x.shape[-2:]))  # noqa: E731
    for y in outputs:
        if y in drv.outputs:
            i = drv.outputs.index(y)
            Dy = Dd[..., i:i + 1, :]
            Crows.append(np.concatenate([Dy @ DvT @ Cts, wide(Dy @ CvT), wide(Cd[..., i:i + 1, :])], axis=-1))
            Drows.append(Dy @ DvT @ Dts)
        elif y in vert.outputs:
            i = vert.outputs.index(y)
            Crows.append(np.concatenate([Dv[..., i:i + 1, :] @ Cts, wide(Cv[..., i:i + 1, :]), zeros(nd)], axis=-1))
            Drows.append(Dv[..., i:i + 1, :] @ Dts)
        else:
            i = track_out.index(y)
            Crows.append(np.concatenate([Ct[..., i:i + 1, :], zeros(nv), zeros(nd)], axis=-1))
            Drows.append(Dt[..., i:i + 1, :])
    C = np.concatenate(Crows, axis=-2)
    D = np.concatenate(Drows, axis=-2)
    # Displacements z, z_k relative to the profile u (system._relative_to_profile): T = I - E,
    # T⁻¹ = I + E exactly (E² = 0), E holding the u row in the rows of z and z_k.
    u_row = Ct[..., track_out.index("u"), :]  # (S, K, nt)
    rows = slice(nt, nt + 2)
    A[..., rows, :] -= np.einsum("skt,sktj->skj", u_row, A[..., t, :])[..., None, :]
    # (T A) E: column block t gains (T A)[:, rows] @ u_row.
    # (The sum over the columns of z and z_k written out: the same addition, without a reduction's overhead.)
    A[..., t] += (A[..., :, nt:nt + 1] + A[..., :, nt + 1:nt + 2]) * u_row[..., None, :]
    EB = np.einsum("skt,sktj->skj", u_row, B[..., t, :])[..., None, :]
    B = B.copy()
    B[..., rows, :] -= EB
    C = C.copy()
    C[..., t] += (C[..., :, nt:nt + 1] + C[..., :, nt + 1:nt + 2]) * u_row[..., None, :]
    return A, B, C, D


# -- one speed: the nominal cascade and its adjoint -------------------------------------------------
#
# At one speed the derivatives of all parameters need not pass through the cascade one by
# one. The system is the track filter (its parameters: the spectrum's and the speed) in series
# with the vehicle, the vertical model → drive (the other parameters, no speed): so the
# vehicle with its complex-step derivatives is built once and kept, and each call forms the
# series connection and the similarity transform for the nominal case only, in real
# arithmetic. The gradient of each σ² with respect to A, B, c (⟨L P, ·⟩ + ⟨L B, ·⟩ + ⟨c P, ·⟩)
# is carried back through that connection (the product rule, in reverse) to the filter's and
# the vehicle's matrices, where it meets their derivatives in one product each.

_VERTICAL_KEYS = ("vehicle.sprung_mass", "vehicle.wheelset_mass", "vehicle.suspension_stiffness",
                  "vehicle.suspension_damping", "track.mass", "track.stiffness", "track.damping")
_DRIVE_KEYS = ("drive.motor_inertia", "drive.wheelset_inertia", "drive.shaft_stiffness", "drive.shaft_damping",
               "drive.motor_torque_slope", "adhesion.adhesion_coefficient", "adhesion.static_wheel_load",
               "adhesion.creep_slope", "vehicle.wheel_radius")

#: The blocks of the one-speed route (:func:`_part`, :func:`_vehicle`), kept by their exact
#: parameter values, the last :data:`PART_CACHE` of them: the vertical model and the drive each
#: on their own (a change of the drive alone builds the drive alone) and the vehicle they form.
#: Each holds some kB.
PART_CACHE = 3 * BLOCK_CACHE

#: Track filters of the one-speed route (:func:`_track_part`) kept [-]: a filter depends on the
#: speed, so a session that runs through the speeds one call at a time would only churn a
#: larger store; a few cover a designer's loop over vehicles at fixed speeds.
TRACK_CACHE = 4

_part_cache = collections.OrderedDict()
_track_cache = collections.OrderedDict()


def _forget_blocks():
    """Empty the stores of built blocks and filters (the next call builds every one anew)."""
    with _block_lock:
        _block_cache.clear()
        _part_cache.clear()
        _track_cache.clear()


def _kept(key, build, store=_part_cache, size=PART_CACHE):
    """``build()``, kept in ``store`` under ``key`` (its arrays made read-only)."""
    with _block_lock:
        found = store.get(key)
        if found is not None:
            store.move_to_end(key)
            return found
    found = build()
    for x in found:
        if isinstance(x, np.ndarray):
            x.setflags(write=False)
        elif isinstance(x, list):
            for y in x:
                y.setflags(write=False)
    with _block_lock:
        store[key] = found
        while len(store) > size:
            store.popitem(last=False)
    return found


def _cases(values):
    """Complex-step columns: row j is parameter j in every case, case 0 nominal, case 1 + j with
    parameter j moved by i·step; and the steps."""
    n = values.size
    steps = _steps(values)
    columns = np.empty((n, n + 1), dtype=complex)
    columns[:] = values[:, None]
    diagonal = np.arange(n)
    columns[diagonal, diagonal + 1] += 1j * steps
    return columns, steps


def _split_cases(matrices, steps):
    """(the nominal matrices, real) and their derivatives, one row of all four flattened per
    parameter (the order A, B, C, D), from the complex-step cases of ``matrices``."""
    nominal = [np.ascontiguousarray(x[0].real) for x in matrices]
    flat = np.concatenate([x[1:].imag.reshape(steps.size, -1) for x in matrices], axis=1)
    flat /= steps[:, None]
    return nominal, flat


def _part(kind, values, hertz):
    """``(inputs, outputs, [A, B, C, D], [dA, dB, dC, dD])`` of the vertical model
    (``kind="vertical"``, ``values`` in the order of _VERTICAL_KEYS and the contact stiffness
    with ``hertz``) or the drive (_DRIVE_KEYS): the nominal matrices and their derivatives in the
    block's own parameters (parameter axis first), from its complex-step cases (case 0 nominal).

    Through the model's own functions (:func:`railstoch.vertical.vertical_matrices`,
    :func:`railstoch.drive.drive_matrices`) and the one state-space builder
    (:func:`railstoch.mechanics.state_matrices`), as :func:`_blocks` builds them."""
    def build():
        columns, steps = _cases(values)
        if kind == "vertical":
            data = _vertical.vertical_matrices(*columns[:7], columns[7] if hertz else None)
        else:
            data = _drive.drive_matrices(*columns)
        nominal, derivatives = _nominal_and_derivatives(state_matrices(data)[:4], steps)
        return tuple(data["inputs"]), tuple(data["outputs"]), nominal, derivatives

    return _kept((kind, hertz, values.tobytes()), build)


def _vehicle(v_values, d_values, hertz):
    """``(inputs, outputs, [A, B, C, D], derivatives)`` of the vehicle: the vertical model
    (:func:`_part`) driving the drive through its wheel force T, states (vertical, drive),
    outputs the drive's then the vertical model's, and the derivatives in the vertical then
    the drive parameters (rows; the four matrices flattened).

    The connection is that of :func:`_system`; its derivatives follow from each block's
    complex-step derivatives by the product rule (a vertical parameter moves the vertical
    block only, a drive parameter the drive only)."""
    def build():
        v_in, v_out, (Av, Bv, Cv, Dv), (dAv, dBv, dCv, dDv) = _part("vertical", v_values, hertz)
        _, d_out, (Ad, Bd, Cd, Dd), (dAd, dBd, dCd, dDd) = _part("drive", d_values, hertz)
        iT = v_out.index("T")
        CvT, DvT, dCvT, dDvT = Cv[iT:iT + 1], Dv[iT:iT + 1], dCv[:, iT:iT + 1], dDv[:, iT:iT + 1]
        nv, nd, n_y = Av.shape[0], Ad.shape[0], Cd.shape[0]
        pv, pd = dAv.shape[0], dAd.shape[0]
        n, p, nu, ny = nv + nd, pv + pd, Bv.shape[1], n_y + Cv.shape[0]
        v, d = slice(0, nv), slice(nv, n)
        A = np.zeros((n, n))
        A[v, v], A[d, v], A[d, d] = Av, Bd @ CvT, Ad
        B = np.concatenate([Bv, Bd @ DvT])
        C = np.zeros((ny, n))
        C[:n_y, v], C[:n_y, d], C[n_y:, v] = Dd @ CvT, Cd, Cv
        D = np.concatenate([Dd @ DvT, Dv])
        # The derivatives written into their rows of the flat array (views: no concatenation).
        flat = np.zeros((p, n * n + n * nu + ny * n + ny * nu))
        sizes = np.cumsum([0, n * n, n * nu, ny * n])
        dA, dB, dC, dD = (flat[:, i:j].reshape(p, *shape) for i, j, shape in zip(
            sizes, [*sizes[1:], flat.shape[1]], ((n, n), (n, nu), (ny, n), (ny, nu))))
        dA[:pv, v, v], dA[:pv, d, v] = dAv, Bd @ dCvT
        dA[pv:, d, v], dA[pv:, d, d] = dBd @ CvT, dAd
        dB[:pv, v], dB[:pv, d], dB[pv:, d] = dBv, Bd @ dDvT, dBd @ DvT
        dC[:pv, :n_y, v], dC[:pv, n_y:, v] = Dd @ dCvT, dCv
        dC[pv:, :n_y, v], dC[pv:, :n_y, d] = dDd @ CvT, dCd
        dD[:pv, :n_y], dD[:pv, n_y:], dD[pv:, :n_y] = Dd @ dDvT, dDv, dDd @ DvT
        return v_in, (*d_out, *v_out), [A, B, C, D], flat

    return _kept(("vehicle", hertz, v_values.tobytes(), d_values.tobytes()), build)


def _nominal_and_derivatives(cases, steps):
    """The nominal matrices (real) and their derivatives (one per parameter) of complex-step cases."""
    return ([np.ascontiguousarray(x[0].real) for x in cases],
            [x[1:].imag / steps.reshape(-1, *(1,) * (x.ndim - 1)) for x in cases])


def _track_part(spec, names, values, v):
    """``(outputs, [A, B, C, D], derivatives)`` of the track filter of :func:`_track_filter` at
    the speed ``v``, derivatives in the spectrum's parameters ``names`` then the speed.

    Every entry of the filter's matrices is homogeneous in v: with every corner scaled by v the
    companion coefficients are a_j(v) = v^(n-j) a_j(1), the numerator's b_j(v) = g(v) v^(m-j)
    b0_j(1) with the gain g(v) = √(πK) v^e, e = n - m - ½, so that A[n-1, j] goes as v^(n-j),
    C[k, i] (u, du, ddu: Σ_j b_j ξ^(j+k) with ξ^(n) = -a·x + w) as v^(e+m+k-i) and D[k] as
    v^(e+m-n+k) (:func:`_unit_track`). So the filter and its derivatives in the spectrum's
    parameters at unit speed are kept per spectrum, and a new speed costs one power per entry:
    M(v) = M(1)·v^E, ∂M(v)/∂θ = ∂M(1)/∂θ·v^E and ∂M(v)/∂v = M(v)·E/v, elementwise."""
    def build():
        outputs, shapes, nominal1, derivatives1, exponents = _unit_track(spec, names, values)
        scale = v ** exponents
        nominal = nominal1 * scale
        flat = np.empty((derivatives1.shape[0] + 1, nominal.size))
        np.multiply(derivatives1, scale, out=flat[:-1])
        np.multiply(nominal, exponents / v, out=flat[-1])
        matrices, start = [], 0
        for shape in shapes:
            size = shape[0] * shape[1]
            matrices.append(nominal[start:start + size].reshape(shape))
            start += size
        return outputs, matrices, flat

    return _kept((spec, values.tobytes(), v), build, _track_cache, TRACK_CACHE)


def _track_cases(spec, names, values, v):
    """:func:`_track_part` by complex step through the filter's polynomials at the speed ``v``
    (the reference of :func:`_unit_track`; the derivative in the speed by a complex step too).

    The filter's coefficients at unit speed are kept per spectrum (and its complex-step
    cases, :func:`_unit_filter`); the speed enters through its powers and the companion form."""
    a1, b1, pk, cases, exponent, n_rows = _unit_filter(spec, names, values)
    n, m = a1.shape[0] - 1, b1.shape[0] - 1
    speed = np.full(cases, v, dtype=complex)
    step = COMPLEX_STEP * v
    speed[-1] += 1j * step
    powers = speed ** np.arange(max(n, m) + 1)[:, None]  # (power, case)
    a = a1 * powers[n::-1]
    b = (np.sqrt(pk * speed ** exponent) * b1) * powers[m::-1]
    A = np.zeros((cases, n, n), dtype=complex)
    A[:, np.arange(n - 1), np.arange(1, n)] = 1.0
    A[:, n - 1] = -a[:n].T
    B = np.zeros((cases, n, 1), dtype=complex)
    B[:, n - 1, 0] = 1.0
    # Row k (u, du, ddu): Σ_j b_j ξ^(j+k), with ξ^(n) = -a·x + w (as _track_filter, the same operations).
    C = np.zeros((cases, n_rows, n), dtype=complex)
    D = np.zeros((cases, n_rows, 1), dtype=complex)
    for k in range(n_rows):
        top = min(m, n - 1 - k)
        C[:, k, k:k + top + 1] = b[:top + 1].T
        if m + k >= n:
            C[:, k] -= b[n - k][:, None] * a[:n].T
            D[:, k, 0] = b[n - k]
    steps = np.append(_steps(values), step)
    return (_TRACK_OUTPUTS[:n_rows], *_split_cases((A, B, C, D), steps))


@functools.lru_cache(maxsize=16)
def _unit_track_cached(spec, names, key):
    values = np.frombuffer(key)
    outputs, matrices, flat = _track_cases(spec, names, values, 1.0)
    n, n_rows = matrices[0].shape[0], matrices[2].shape[0]
    m = _unit_filter(spec, names, values)[1].shape[0] - 1  # the numerator's degree
    e = n - m - 0.5  # the gain's power of v
    j = np.arange(n)
    exponents = [np.zeros((n, n)), np.zeros((n, 1)), np.zeros((n_rows, n)), np.zeros((n_rows, 1))]
    exponents[0][n - 1] = n - j  # A[n-1, j] = -a_j(v); the ones above the diagonal stay 1
    exponents[2][:] = e + m + np.arange(n_rows)[:, None] - j
    exponents[3][:, 0] = e + m - n + np.arange(n_rows)
    shapes = tuple(x.shape for x in matrices)
    nominal = np.concatenate([x.ravel() for x in matrices])
    exponents = np.concatenate([x.ravel() for x in exponents])
    derivatives = np.ascontiguousarray(flat[:-1])  # the spectrum's rows (the speed's is formed per speed)
    for x in (nominal, exponents, derivatives):
        x.setflags(write=False)
    return outputs, shapes, nominal, derivatives, exponents


def _unit_track(spec, names, values):
    """``(outputs, the matrices' shapes, the matrices A, B, C, D flattened, their derivatives in the
    spectrum's parameters (rows), the power of v of each entry)`` of the filter at unit speed."""
    return _unit_track_cached(spec, names, np.ascontiguousarray(values, dtype=float).tobytes())


@functools.lru_cache(maxsize=16)
def _unit_filter_cached(spec, names, key):
    values = np.frombuffer(key)
    columns, _ = _cases(values)
    cases = values.size + 1
    p = dict(zip(names, columns))
    # As _track_filter at v = 1: the corner polynomials of every case (the speed's case nominal).
    pole_scales = [p[f"irregularity.pole_{i}"] / abs(g[0]) for i, g in enumerate(spec.poles, 1)]
    zero_scales = [p[f"irregularity.zero_{i}"] / abs(g[0]) if abs(g[0]) > 0 else 1.0
                   for i, g in enumerate(spec.zeros, 1)]
    a1 = _corner_poly(spec.poles, pole_scales, 1.0)
    b1 = _corner_poly(spec.zeros, zero_scales, 1.0)
    n, m = len(a1) - 1, len(b1) - 1
    stack = lambda poly: np.stack([np.broadcast_to(np.asarray(c, dtype=complex), (cases,)) for c in poly])  # noqa: E731
    a1, b1 = stack(a1), stack(b1)
    a1, b1 = np.concatenate([a1, a1[:, :1]], axis=1), np.concatenate([b1, b1[:, :1]], axis=1)  # + the speed's
    pk = math.pi * np.append(p["irregularity.amplitude"], p["irregularity.amplitude"][0])
    for x in (a1, b1, pk):
        x.setflags(write=False)
    return a1, b1, pk, cases + 1, 2 * (n - m) - 1, min(3, n - m + 1)


def _unit_filter(spec, names, values):
    """``(a(1), b0(1), πK, the number of cases, 2(n-m)-1, output rows)`` of the
    filter at unit speed, per complex-step case (rows: ascending powers of s; columns: the
    nominal case, one per spectrum parameter, and the speed's case, nominal here)."""
    return _unit_filter_cached(spec, names, np.ascontiguousarray(values, dtype=float).tobytes())


@functools.lru_cache(maxsize=32)
def _selection(track_out, v_out, outputs):
    """The output rows of the system from the filter's outputs and the vehicle's: S_t, S_V."""
    s_t, s_v = np.zeros((len(outputs), len(track_out))), np.zeros((len(outputs), len(v_out)))
    for i, y in enumerate(outputs):
        if y in v_out:
            s_v[i, v_out.index(y)] = 1.0
        else:
            s_t[i, track_out.index(y)] = 1.0
    return s_t, s_v


def _white_noise_message(output, v, hertz):
    """The refusal of an output of infinite variance (a white-noise component) at ``v`` [m/s]."""
    cause = ("with rigid contact the wheel force does; set track.contact_stiffness [N/m]" if not hertz
             else "a feedthrough from the track's white noise: its spectrum falls too slowly for this signal, "
                  "or a block passes its input straight through")
    return f"σ of output {output!r} is infinite at {v:g} [m/s]: it has a white-noise component ({cause})"


@functools.lru_cache(maxsize=32)
def _wiring(track_out, v_in, V_out, outputs):
    """How the filter feeds the vehicle at one speed: ``(sel, i_u, (S_t, S_V))``, the filter's rows
    that are the vehicle's inputs (a slice where they are its first ones: a view), the row of ``u``
    and the output selection of :func:`_selection`."""
    if any(u not in track_out for u in v_in):
        raise SignalError(
            "input 'ddu' of the vertical model is produced by no block (the rail acceleration is not a finite "
            "signal for a spectrum falling only as Ω⁻²; use a Hertz contact, `contact_stiffness` [N/m])")
    sel = [track_out.index(u) for u in v_in]
    if sel == list(range(len(sel))):  # the filter's first outputs (always, u du ddu or u): a view
        sel = slice(0, len(sel))
    return sel, track_out.index("u"), _selection(track_out, V_out, outputs)


@functools.lru_cache(maxsize=32)
def _layout(names, hertz):
    """The rows of ``names`` that the filter and the vehicle take (``(the spectrum's, the filter's
    (the spectrum's and the speed, last), the vehicle's, the number of the vertical model's)``),
    or ``None`` if a block's parameter is not among them."""
    index = {name: j for j, name in enumerate(names)}
    vkeys = _VERTICAL_KEYS + (("track.contact_stiffness",) if hertz else ())
    if any(key not in index for key in (*vkeys, *_DRIVE_KEYS)):
        return None
    t_idx = [j for j, name in enumerate(names[:-1]) if name.startswith("irregularity.")]
    return t_idx, [*t_idx, len(names) - 1], [index[key] for key in (*vkeys, *_DRIVE_KEYS)], len(vkeys)


def _one_speed(scenario, spec, names, base, v, hertz, outputs, extra=()):
    """σ (n_out,) and ∂σ/∂θ (n_out, P) of each output at the one speed ``v`` [m/s], and σ of each
    output of ``extra`` (its variance alone: c P cᵀ with the same P).

    The same numbers as :func:`_chunk` for one speed (the same model functions, complex
    step, cascade and similarity transform; the same solves), with the parameters' derivatives
    carried through the connection by its adjoint instead of one complex case each: the
    built-in blocks under the paper's constant creep law (a law's drive, built per speed, or a
    user's block reaches :func:`_system` as its ``parts`` instead). Returns ``None`` where a
    parameter of the blocks is missing from ``names`` (the general route then serves).
    """
    layout = _layout(names, hertz)
    if layout is None:
        return None
    t_idx, t_rows, V_idx, n_vert = layout
    n_par = len(names)
    track_out, (At, Bt, Ct, Dt), dtrack = _track_part(spec, tuple(names[j] for j in t_idx), base[t_idx], v)
    v_in, V_out, (AV, BV, CV, DV), dV = _vehicle(base[V_idx[:n_vert]], base[V_idx[n_vert:]], hertz)
    sel, i_u, (s_t, s_v) = _wiring(track_out, v_in, V_out, outputs + extra)
    Cts, Dts = Ct[sel], Dt[sel]
    u_row = Ct[i_u]
    nt = At.shape[0]
    n = nt + AV.shape[0]
    t, V = slice(0, nt), slice(nt, n)
    # The series connection filter → vehicle, as _system forms it, with the displacements z, z_k
    # (the vehicle's first two states) measured from the profile: A' = T A T⁻¹, B' = T B,
    # c' = c T⁻¹ with T = I - E, T⁻¹ = I + E, E the u row in the rows of z and z_k. A has no
    # block [t, V], so the transform moves the block [V, t] of A, the rows z, z_k of B and the
    # columns t of c only (the same operations in the same order as _system).
    X = BV @ Cts
    X[:2] -= u_row @ At
    w = AV[:, 0] + AV[:, 1]
    X += w[:, None] * u_row
    a = np.zeros((n, n))
    a[t, t] = At
    a[V, t] = X
    a[V, V] = AV
    BVD = BV @ Dts
    BVD[:2] -= u_row @ Bt
    b = np.concatenate([Bt, BVD])
    c_V = s_v @ CV
    c_t = s_t @ Ct + s_v @ (DV @ Cts)
    cz = c_V[:, 0] + c_V[:, 1]
    c_t += cz[:, None] * u_row
    c = np.concatenate([c_t, c_V], axis=1)
    D = s_t @ Dt + s_v @ (DV @ Dts)
    n_out = len(outputs)
    if np.count_nonzero(D[:n_out]):
        i = int(np.flatnonzero(D[:n_out, 0])[0])
        raise ParameterError(_white_noise_message(outputs[i], v, hertz))
    if extra:  # (their rows for the variance alone; the adjoint is of the outputs')
        c, c_extra, s_t, s_v, cz = c[:n_out], c[n_out:], s_t[:n_out], s_v[:n_out], cz[:n_out]
    P, Ls = _gramians(a, b, c, lambda: _unstable(scenario, v), v)
    Ls = Ls[0][None] if n_out == 1 else np.stack(Ls)  # (outputs, n, n)
    cp = c @ P
    var = (cp * c).sum(axis=1)
    # The gradient of each σ² with respect to A', B', c' is 2 (L P, L B, c P in its own row).
    GA = Ls @ P
    GB = Ls @ b
    if n_out == 1:
        GC = cp[None]
    else:
        GC = np.zeros((n_out, n_out, n))
        GC[np.arange(n_out), np.arange(n_out)] = cp
    # Back through the transform and the connection (the product rule in reverse), to the
    # gradient with respect to the filter's matrices (g_u: its u row through E) and the vehicle's.
    GX, GBV, GCt = GA[:, V, t], GB[:, V], GC[:, :, t]
    GXz, GBz = GX[:, 0] + GX[:, 1], GBV[:, 0] + GBV[:, 1]
    gAt = GA[:, t, t] - u_row[:, None] * GXz[:, None, :]
    gBt = GB[:, t] - u_row[:, None] * GBz[:, None, :]
    g_u = w @ GX - GXz @ At.T - GBz * Bt[:, 0] + cz @ GCt
    gAV = GA[:, V, V].copy()
    GXu = GX @ u_row
    gAV[:, :, 0] += GXu
    gAV[:, :, 1] += GXu
    gBV = GX @ Cts.T + GBV @ Dts.T
    svGCt = s_v.T @ GCt
    gCts = BV.T @ GX + DV.T @ svGCt
    gCV = GC[:, :, V].copy()
    GCu = GCt @ u_row
    gCV[:, :, 0] += GCu
    gCV[:, :, 1] += GCu
    gCt = s_t.T @ GCt
    gCt[:, sel] += gCts
    gCt[:, i_u] += g_u
    gDt = np.zeros((n_out, *Dt.shape))
    gDt[:, sel] = BV.T @ GBV
    g_track = np.concatenate([gAt.reshape(n_out, -1), gBt.reshape(n_out, -1), gCt.reshape(n_out, -1),
                              gDt.reshape(n_out, -1)], axis=1)
    g_vehicle = np.concatenate([gAV.reshape(n_out, -1), gBV.reshape(n_out, -1),
                                (s_v.T @ gCV).reshape(n_out, -1), (svGCt @ Cts.T).reshape(n_out, -1)], axis=1)
    dvar = np.zeros((n_out, n_par))
    dvar[:, t_rows] = g_track @ dtrack.T
    dvar[:, V_idx] = g_vehicle @ dV.T
    sd = np.sqrt(var)
    sd_extra = np.sqrt((c_extra @ P * c_extra).sum(axis=1)) if extra else None  # (one row: T)
    return sd, dvar / sd[:, None], sd_extra  # ∂σ = ∂σ²/(2σ), ∂σ² = 2 (…)

# -- the solves --------------------------------------------------------------------------------------


#: Most refinement steps of one Schur-form Lyapunov solve [-]: a contraction by 1e-2 per step
#: (cond·ε = 1e-2, the worst seen: the TB/T 3352 fit at 0.1 m/s) reaches ε in eight.
REFINEMENT_STEPS = 8

EPS = float(np.finfo(float).eps)


def _balance(a):
    """The diagonal scaling d (powers of 2: exact) that balances ``a``, LAPACK ``gebal``."""
    _, (scale, _) = scipy.linalg.matrix_balance(a, permute=False, separate=True)
    return scale


def _gramians(a, b, c, unstable, speed=math.nan):
    """P (A P + P Aᵀ + B Bᵀ = 0) and one L per output row (Aᵀ L + L A + cᵀ c = 0), one Schur form.

    Both through :class:`~railstoch._lyapunov.LyapunovSolver`, the solver of
    :func:`~railstoch.covariance`: balanced coordinates D⁻¹ A D (D of powers of 2, so the
    scaling is exact; the track's slow states and the contact's stiff ones differ by orders
    of magnitude), one real Schur form for A and, transposed, for Aᵀ, each solution refined
    with its residual in extended precision until the variance it gives (c P cᵀ, bᵀ L b)
    is accurate to ``covariance.DEFAULT_RTOL``; by then the correction has shrunk P and L as
    a whole to rounding (each step multiplies the error by cond·ε). P and L are returned in
    the original coordinates.

    ``unstable()`` raises if an eigenvalue has Re λ >= 0: the diagonal of the standardised
    real Schur form holds the real parts of all eigenvalues (a 2×2 block has equal diagonal
    entries, LAPACK ``dgees``).
    """
    solver = LyapunovSolver(a)
    if max(solver.eigenvalue_parts[0].tolist()) >= 0:
        unstable()
    adjoint = solver.transposed()
    refs = [_refine_gramian(solver, b, c.astype(np.longdouble))]
    b_rows = b.T.astype(np.longdouble)
    refs += [_refine_gramian(adjoint, row[:, None], b_rows) for row in c]
    for ref in refs:
        variances, errors = ref.forms.diagonal().tolist(), ref.errors.diagonal().tolist()
        if not (np.count_nonzero(ref.converged) == ref.converged.size
                and all(e <= DEFAULT_RTOL * abs(v) for e, v in zip(errors, variances))):
            wr = np.abs(solver.eigenvalue_parts[0])
            raise AccuracyError(
                f"the Lyapunov solve of the sensitivities does not converge at {speed:g} [m/s] (the real parts "
                f"of the eigenvalues spread over {wr.max() / wr.min():.1e} [-]); covariance() still gives σ",
                output=None, estimate=math.inf)
    return refs[0].solution.astype(float), [ref.solution.astype(float) for ref in refs[1:]]


def _refine_gramian(solver, b, rows):
    """The refined solution of (op A) X + X (op A)ᵀ + B Bᵀ = 0 and its forms on ``rows``."""
    if b.shape[1] == 1:
        return solver.refine_noise(b[:, 0], 1.0, rows, DEFAULT_RTOL)
    b_long = b.astype(np.longdouble)
    return solver.refine(np.dot(b_long, b_long.T), rows, rows, rtol=DEFAULT_RTOL, symmetric=True)


def _sylvester(t, u, rhs, trans):
    """X with op(A) X + X op(A)ᵀ + rhs = 0 from the real Schur form A = U T Uᵀ, op(A) = A
    (``trans="N"``) or Aᵀ (``"T"``); LAPACK ``trsyl`` on T."""
    f = u.T @ (-rhs) @ u
    x, scale, info = scipy.linalg.lapack.dtrsyl(t, t, f, trana=trans, tranb="N" if trans == "T" else "T")
    if info < 0:
        raise np.linalg.LinAlgError(f"trsyl failed (info {info})")
    return u @ (x / scale) @ u.T


def _refined(a, t, u, rhs, trans, speed, *, symmetric=False):
    """The solve of :func:`_sylvester`, refined with the residual in extended precision.

    The Schur solve alone is accurate to about cond·ε (1e-12 relative in the usual cases, far
    worse where the track's slowest pole and the contact's fastest are 10⁶ apart); each
    correction multiplies the error by that factor, until the correction stops mattering.
    """
    x = _sylvester(t, u, rhs, trans)
    op = (a.T if trans == "T" else a).astype(np.longdouble)
    for _ in range(REFINEMENT_STEPS):
        if symmetric:
            x = (x + x.T) / 2
        x_long = x.astype(np.longdouble)
        residual = op @ x_long + x_long @ op.T + rhs
        correction = _sylvester(t, u, residual.astype(float), trans)
        x = x + correction
        if np.abs(correction).max() <= 4 * EPS * np.abs(x).max():
            return (x + x.T) / 2 if symmetric else x
    spread = np.abs(np.diag(t)).max() / np.abs(np.diag(t)).min()
    raise AccuracyError(
        f"the Lyapunov solve of the sensitivities does not converge at {speed:g} [m/s] (the real parts of "
        f"the eigenvalues spread over {spread:.1e} [-]); covariance() still gives σ", output=None,
        estimate=math.inf)


def _unstable(scenario, v):
    raise StabilityError(explain_instability(scenario, v) or (
        f"scenario {scenario.source} at {v:g} [m/s] is not asymptotically stable"))


# -- the result ------------------------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True, eq=False)
class SensitivityResult:
    r"""Sensitivities of the output σ and of the dynamic factor at each speed, SI units.

    Attributes
    ----------
    speeds : ndarray (S,)
        Running speeds [m/s].
    parameters : tuple of str
        ``section.key`` of each parameter (see :func:`sensitivity_parameters`), then ``speed``.
    values : ndarray (S, P)
        The parameter values (the speed column varies) in ``units``.
    units : tuple of str
    outputs : tuple of str
        Output signals (``M`` the shaft torque).
    sigma : dict of ndarray (S,)
        σ of each output [its unit].
    d_sigma : dict of ndarray (S, P)
        :math:`\partial\sigma/\partial\theta` [output unit / parameter unit].
    elasticity : dict of ndarray (S, P)
        :math:`(\theta/\sigma)\,\partial\sigma/\partial\theta` [-].
    k : float
        Level of the dynamic factor [-].
    mean_shaft_torque : float
        :math:`M_0` [N m].
    dynamic_factor, d_dynamic_factor, elasticity_dynamic_factor : ndarray or None
        :math:`d = 1 + k\sigma_M/M_0` (S,), :math:`\partial d/\partial\theta` (S, P) and
        :math:`(\theta/d)\,\partial d/\partial\theta` (S, P); ``None`` without ``M``.
    derivatives : dict or None
        ``{"track", "vertical", "drive": how its matrix derivatives were formed}`` where a
        creep law, relaxation or a user's block is differentiated (``None`` otherwise: complex
        step throughout).
    unloading_ratio : ndarray (S,) or None
        :math:`3\sigma_T/T_0` [-] with a contact stiffness (σ_T from the same state covariance;
        at 1 or more the wheel unloads, :class:`~railstoch.UnloadingWarning`); ``None`` with rigid
        contact, where σ_T is infinite.

    Examples
    --------
    >>> from railstoch import default_scenario
    >>> res = sensitivity(default_scenario(), [30.0])
    >>> name, e = res.ranked(0)[0]
    >>> name, round(e, 3)  # 1 % faster: σ_M up 1.43 %
    ('speed', 1.428)
    """

    speeds: np.ndarray
    parameters: tuple
    values: np.ndarray
    units: tuple
    outputs: tuple
    sigma: dict
    d_sigma: dict
    elasticity: dict
    k: float
    mean_shaft_torque: float
    dynamic_factor: np.ndarray | None
    d_dynamic_factor: np.ndarray | None
    elasticity_dynamic_factor: np.ndarray | None
    derivatives: dict | None = None
    unloading_ratio: np.ndarray | None = None

    def ranked(self, index, output=None, *, of="sigma"):
        """``[(parameter, elasticity), …]`` at speed number ``index``, largest magnitude first.

        ``of="sigma"`` ranks the elasticities of σ of ``output`` (the first output by
        default), ``of="dynamic_factor"`` those of d.
        """
        output = self.outputs[0] if output is None else output
        if of == "dynamic_factor":
            if self.elasticity_dynamic_factor is None:
                raise ParameterError("the dynamic factor needs a shaft-torque output, 'M' (or 'M_i' of a bogie) [N m]")
            row = self.elasticity_dynamic_factor[index]
        elif of == "sigma":
            row = self.elasticity[self._output(output)][index]
        else:
            raise ParameterError(f"`of` must be 'sigma' or 'dynamic_factor', got {of!r}")
        order = sorted(range(len(self.parameters)), key=lambda j: (-abs(row[j]), j))
        return [(self.parameters[j], float(row[j])) for j in order]

    def _output(self, output):
        if output not in self.outputs:
            raise ParameterError(f"output {output!r} was not computed; outputs: {', '.join(self.outputs)}")
        return output

    def as_dicts(self):
        """One JSON-ready dict per speed: ``speed``, ``sigma_<output>``, ``dynamic_factor`` and
        ``sensitivity``: ``{parameter: {"value", "unit", "d_sigma_<output>", "elasticity"
        (of σ of the first output), "elasticity_<output>", "d_dynamic_factor",
        "elasticity_dynamic_factor"}}``, SI units; ``<output>`` is the signal's name
        (``sigma_M``, ``d_sigma_M``, ``d_sigma_T_1``), as in every railstoch output
        (:mod:`railstoch.quantities`)."""
        rows = []
        first = self.outputs[0]
        for s, v in enumerate(self.speeds):
            row = {"speed": float(v)}
            for y in self.outputs:
                row[f"sigma_{y}"] = float(self.sigma[y][s])
            if self.dynamic_factor is not None:
                row["mean_shaft_torque"] = self.mean_shaft_torque
                row["dynamic_factor"] = float(self.dynamic_factor[s])
            table = {}
            for j, name in enumerate(self.parameters):
                entry = {"value": float(self.values[s, j]), "unit": self.units[j]}
                for y in self.outputs:
                    entry[f"d_sigma_{y}"] = float(self.d_sigma[y][s, j])
                entry["elasticity"] = float(self.elasticity[first][s, j])
                for y in self.outputs[1:]:
                    entry[f"elasticity_{y}"] = float(self.elasticity[y][s, j])
                if self.dynamic_factor is not None:
                    entry["d_dynamic_factor"] = float(self.d_dynamic_factor[s, j])
                    entry["elasticity_dynamic_factor"] = float(self.elasticity_dynamic_factor[s, j])
                table[name] = entry
            row["sensitivity"] = table
            rows.append(row)
        return rows


# -- the public function ----------------------------------------------------------------------------------


def _outputs(outputs):
    if type(outputs) is tuple and all(type(y) is str for y in outputs):
        return _known_outputs(outputs)  # (a tuple of names: its check kept)
    known = (*_drive.OUTPUTS, *_vertical.OUTPUTS)
    return _sensitivity_laws.checked_outputs(outputs, [name for name, _ in known] + ["u", "du"])


def _bogie_outputs(outputs):
    """A bogie's ``outputs`` as a tuple of distinct signal names (``("M_1",)`` by default), or a
    one-line ParameterError; a name the bogie lacks is refused where its system is built."""
    return _sensitivity_laws.checked_outputs(("M_1",) if outputs is None else outputs, None, "M_1")


@functools.lru_cache(maxsize=64)
def _known_outputs(outputs):
    known = (*_drive.OUTPUTS, *_vertical.OUTPUTS)
    return _sensitivity_laws.checked_outputs(outputs, [name for name, _ in known] + ["u", "du"])


@guarded("the sensitivities of the scenario")
def sensitivity(scenario, speeds=None, outputs=None, *, k=3.0, bogie=None, vertical=None, drive=None):
    r"""Exact sensitivities of σ of each output and of the dynamic factor to every parameter.

    At each speed one Schur form of the system matrix serves two Lyapunov solves, the
    state covariance :math:`P` and the adjoint :math:`L` of each output; every
    parameter's :math:`\partial\sigma/\partial\theta` then follows from the parameter
    derivatives of the system matrices (complex step through the model's own matrix
    functions), see ``docs/sensitivity.md``. Parameters that enter only through
    :math:`M_0 = r\mu_0T_0` reach the dynamic factor :math:`d = 1 + k\sigma_M/M_0` by
    the chain rule.

    Parameters
    ----------
    scenario : Scenario
        The built-in model (rigid or Hertz contact), with any creep law (``"kalker"``,
        ``"polach"`` and its presets: the law's parameters are parameters too, its
        linearisation at the operating point of each speed is differentiated through the
        implicit function) and creep relaxation (``relaxation_length``).
    speeds : sequence of float, optional
        Running speeds [m/s]; the scenario's own by default. Any number: the matrices
        are built batched, about ten thousand speeds in a few seconds.
    outputs : sequence of str, optional
        Output signals, ``("M",)`` (shaft torque [N m]) by default; any of the drive's
        and the vertical model's outputs and ``u``, ``du``, of finite variance. With a
        ``bogie``, its signals (``("M_1",)`` by default, ``M_2``, ``T_1`` …).
    k : float
        Level of the dynamic factor [-], >= 0.
    bogie : Bogie, optional
        By default the scenario's ``[bogie]`` section, if it has one. The scenario's
        wheelset as one of the bogie's (:func:`~railstoch.bogie_system`),
        with the exact delays of the track seen by each wheelset: the parameters gain the
        bogie's (``bogie.wheelset_spacing`` …), the derivatives include those of the
        delayed cross terms. Its matrices' derivatives are complex steps through its model
        function, as for one wheelset, one speed at a time; each wheelset's drive takes the
        scenario's creep law (linearised at each speed) and creep relaxation.
    vertical, drive : BlockModel or control.StateSpace, optional
        A user's block in place of the built-in one, as in :func:`~railstoch.evaluate`:
        a :class:`~railstoch.BlockModel`'s parameters given by numbers are parameters
        ``"drive.<name>"`` (``"vertical.<name>"``) and replace the scenario's fields of the
        block it stands for; those that follow a field or the speed add to that field's
        derivative. Its matrices are differentiated by complex step if its function is
        complex-analytic, else by central differences (``result.derivatives`` says which).
        A fixed ``StateSpace`` has no parameters of its own. With a ``bogie``, a ``drive`` (single
        input ``T``, output ``M``, as :func:`~railstoch.bogie_system` takes it) serves every
        wheelset; a ``vertical`` block is refused (the bogie's vertical model is its own).

    Returns
    -------
    SensitivityResult

    Raises
    ------
    ParameterError
        For a bad speed, output or ``k``, or an output of infinite variance (one with
        a white-noise component, e.g. ``T`` with rigid contact).
    StabilityError
        If the system is not asymptotically stable at a speed.

    Examples
    --------
    The shaft torque is proportional to μ0 and so is M0: the dynamic factor does not
    depend on μ0 at all.

    >>> from railstoch import default_scenario
    >>> res = sensitivity(default_scenario(), [20.0, 30.0])
    >>> j = res.parameters.index("adhesion.adhesion_coefficient")
    >>> [round(float(e), 9) for e in res.elasticity["M"][:, j]]
    [1.0, 1.0]
    >>> [abs(round(float(e), 9)) for e in res.elasticity_dynamic_factor[:, j]]
    [0.0, 0.0]
    >>> round(float(res.sigma["M"][1]), 2)  # as analyze()
    184.17

    Under Kalker's law the slope k_x/v does not depend on μ0 either (σ_M ∝ μ0 again); the
    creep stiffness k_x is a parameter, the paper's β enters nothing:

    >>> import dataclasses
    >>> sc = default_scenario()
    >>> kalker = sc.replace(adhesion=dataclasses.replace(sc.adhesion, law="kalker", creep_stiffness=3.6e7))
    >>> res = sensitivity(kalker, [20.0])
    >>> e = dict(res.ranked(0))
    >>> round(e["adhesion.adhesion_coefficient"], 9), e["adhesion.creep_slope"]
    (1.0, 0.0)
    """
    scenario = instance("scenario", scenario, Scenario, "a Scenario")
    if bogie is None:  # the scenario's own [bogie] section, if it has one
        bogie = getattr(scenario, "bogie", None)
    parts = _sensitivity_laws.parts_for(scenario, bogie, vertical, drive)  # a law's drive, a user's block
    if parts is not None:
        outputs = parts.outputs(outputs)
    elif bogie is None:
        outputs = _outputs(("M",) if outputs is None else outputs)
    else:
        outputs = _bogie_outputs(outputs)
    k = level(k)
    prepared = _prepare(scenario)
    speeds = prepared.speeds.copy() if speeds is None else _checked_speeds(speeds)
    # The messages are kept, the warnings are emitted on every call.
    for message in prepared.messages(speeds):
        warnings.warn(message, PlausibilityWarning, stacklevel=3)
    if bogie is not None:
        return _bogie_sensitivity(scenario, bogie, speeds, outputs, k, drive=drive)
    spec = prepared.spec
    if parts is None:
        names, units, base = prepared.names, prepared.units, prepared.base
    else:
        table = parts.table(dict(prepared.table))
        names = (*table, "speed")
        units = tuple(unit for _, unit in table.values()) + ("m/s",)
        base = np.array([value for value, _ in table.values()])
    hertz = prepared.hertz
    n_par = len(names)
    S = speeds.size
    d_sigma = {y: np.zeros((S, n_par)) for y in outputs}
    sigma = {y: np.zeros(S) for y in outputs}
    # With a contact stiffness the wheel force T has a finite σ_T, from the same P: the check of
    # wheel unloading (3σ_T ≥ T0), as analyze() makes it.
    extra = ("T",) if hertz and "T" not in outputs else ()
    # One speed of the built-in model: the nominal connection and its adjoint (None where it does
    # not apply: then the chunks; a law's drive or a user's block comes as ``parts``, through them).
    one = (_one_speed(scenario, spec, names, base, float(speeds[0]), hertz, outputs, extra)
           if S == 1 and parts is None else None)
    if one is not None:
        for i, y in enumerate(outputs):
            sigma[y][0], d_sigma[y][0] = one[0][i], one[1][i]
        sigma_t = one[2] if extra else sigma.get("T")
    else:
        sigma.update({y: np.zeros(S) for y in extra})
        for start in range(0, S, CHUNK):
            v = speeds[start:start + CHUNK]
            _chunk(scenario, spec, names, base, v, hertz, outputs, sigma, d_sigma, start, parts, extra)
        sigma_t = sigma.pop("T") if extra else sigma.get("T")
    ratio = sigma_t * (UNLOADING_SIGMAS / scenario.adhesion.static_wheel_load) if hertz else None
    result = _result(scenario, speeds, names, units, base, outputs, sigma, d_sigma, k, prepared.mean_shaft_torque,
                     ratio)
    if ratio is not None and (ratio[0] >= 1.0 if S == 1 else ratio.max() >= 1.0):
        warnings.warn(_unloading_message(scenario, result), UnloadingWarning, stacklevel=3)
    return result if parts is None else dataclasses.replace(result, derivatives=parts.derivatives())


def _unloading_message(scenario, result):
    """The wheel-unloading warning of a :class:`SensitivityResult`, or ``None`` (as
    :func:`railstoch.analysis.unloading_message` for an analysis)."""
    if result.unloading_ratio is None:
        return None
    return unloading_at(scenario, [float(v) for v, r in zip(result.speeds, result.unloading_ratio) if r >= 1.0])


#: Speed tuples of one to this many plain floats whose check is kept [-] (one-speed loops).
SPEEDS_KEPT = 16

_speeds_lock = threading.Lock()

_FLOATS = (float, np.float64)


@functools.lru_cache(maxsize=64)
def _checked_speed_tuple(key):
    speeds = np.array([check_speed("speeds", v) for v in key])
    speeds.setflags(write=False)
    return speeds


def _checked_speeds(speeds):
    """``speeds`` [m/s] checked, as a new float array (the check of a short tuple of floats kept)."""
    if isinstance(speeds, (list, tuple)) and 0 < len(speeds) <= SPEEDS_KEPT and all(
            type(v) in _FLOATS for v in speeds):  # (exactly floats: 1 == 1.0 == True would share a key)
        return _checked_speed_tuple(tuple(speeds)).copy()  # (the result's own array)
    try:
        speeds = np.array([check_speed("speeds", v) for v in np.atleast_1d(np.asarray(speeds, dtype=object))])
    except TypeError:
        raise ParameterError(f"`speeds` must be a sequence of numbers [m/s], got {speeds!r}") from None
    if speeds.size == 0:
        raise ParameterError("`speeds` must hold at least one speed [m/s]")
    return speeds


class _Prepared:
    """What :func:`sensitivity` derives from a scenario alone: the factored spectrum, the
    parameter table (names, units, values), the contact, the checked speeds of its own and
    the plausibility messages of its sections."""

    def __init__(self, scenario):
        self.scenario = weakref.ref(scenario)
        self.spec = _factored(scenario.irregularity)
        self.table = _parameter_table(scenario, self.spec)
        self.names = (*self.table, "speed")
        self.units = tuple(unit for _, unit in self.table.values()) + ("m/s",)
        self.base = np.array([value for value, _ in self.table.values()])
        self.base.setflags(write=False)
        self.hertz = scenario.track.contact_stiffness is not None
        self.mean_shaft_torque = scenario.mean_shaft_torque
        self._speeds = None
        self._messages = None
        self._speed_messages = {}

    @property
    def speeds(self):
        if self._speeds is None:
            speeds = _checked_speeds(self.scenario().speeds)
            speeds.setflags(write=False)
            self._speeds = speeds
        return self._speeds

    def messages(self, speeds):
        """``scenario_plausibility(scenario, speeds)``: the scenario's own messages kept, that of
        the speeds' range formed as scenario_plausibility forms it and kept for the first
        :data:`SPEEDS_KEPT` ranges (it depends on the lowest and the highest speed only)."""
        if self._messages is None:
            self._messages = tuple(scenario_plausibility(self.scenario(), ()))  # (no speeds: the sections')
        low, high = (float(speeds[0]),) * 2 if speeds.size == 1 else (float(speeds.min()), float(speeds.max()))
        found = self._speed_messages.get((low, high))
        if found is None:
            message = value_message("speeds", low, high, SPEED_META)
            found = (*self._messages, message) if message else self._messages
            if len(self._speed_messages) < SPEEDS_KEPT:  # (a loop over speeds does not grow it)
                self._speed_messages[(low, high)] = found
        return found


#: The prepared parts of each scenario, by the Scenario object (compared by identity: a
#: Scenario is an immutable value, frozen with frozen sections); an entry goes with its object.
_prepared = weakref.WeakKeyDictionary()


def _prepare(scenario):
    with _speeds_lock:
        found = _prepared.get(scenario)
    if found is None:
        found = _Prepared(scenario)
        with _speeds_lock:
            _prepared[scenario] = found
    return found


def _result(scenario, speeds, names, units, base, outputs, sigma, d_sigma, k, m0=None, unloading_ratio=None):
    """The result, with the elasticities and the dynamic factor of the first shaft torque
    output (``M``, or ``M_i`` of a bogie) through M0 = r μ0 T0 (``m0``, the scenario's by default)."""
    S, n_par = speeds.size, len(names)
    values = np.empty((S, n_par))
    values[:, :-1] = base
    values[:, -1] = speeds
    elasticity = {y: values * d_sigma[y] / sigma[y][:, None] for y in outputs}
    m0 = scenario.mean_shaft_torque if m0 is None else m0
    d = dd = ed = None
    torque = next((y for y in outputs if y == "M" or (y.startswith("M_") and y[2:].isdigit())), None)
    if torque is not None:
        d = 1.0 + k * sigma[torque] / m0
        dlog_m0 = np.zeros(n_par)
        rows = _m0_rows(names)
        dlog_m0[rows] = 1.0 / base[rows]
        dd = k / m0 * (d_sigma[torque] - sigma[torque][:, None] * dlog_m0[None, :])
        ed = values * dd / d[:, None]
    return SensitivityResult(
        speeds=speeds, parameters=names, values=values, units=units, outputs=outputs, sigma=sigma,
        d_sigma=d_sigma, elasticity=elasticity, k=k, mean_shaft_torque=float(m0), dynamic_factor=d,
        d_dynamic_factor=dd, elasticity_dynamic_factor=ed, unloading_ratio=unloading_ratio)


@functools.lru_cache(maxsize=32)
def _m0_rows(names):
    """The rows of :data:`M0_PARAMETERS` in ``names``."""
    return [names.index(name) for name in M0_PARAMETERS]


def _steps(base):
    return COMPLEX_STEP * np.where(base != 0, np.abs(base), 1.0)


def _chunk(scenario, spec, names, base, v, hertz, outputs, sigma, d_sigma, start, parts=None, extra=()):
    """Fill ``sigma`` and ``d_sigma`` for the speeds ``v`` (rows ``start``…), and ``sigma`` of the
    outputs ``extra`` (their variance alone, c P cᵀ with the same P).

    Case 0 is the nominal model, case 1 + j the model with parameter j moved by a
    complex step: one batched build gives the matrices and all their derivatives.
    ``parts`` as in :func:`_system`.
    """
    S, n_par = v.size, len(names)
    K = n_par + 1
    steps = _steps(base)
    # Row j: parameter j in every case, moved by i·step in case 1 + j.
    columns = np.empty((n_par - 1, K), dtype=complex)
    columns[:] = base[:, None]
    diagonal = np.arange(n_par - 1)
    columns[diagonal, diagonal + 1] += 1j * steps
    blocks, track, rows = {}, {}, []
    every_speed = columns[:, None, :] if S == 1 else np.broadcast_to(columns[:, None, :], (n_par - 1, S, K))
    for j, name in enumerate(names[:-1]):
        if name.startswith("irregularity."):
            track[name] = every_speed[j]
        else:
            blocks[name] = columns[j]
            rows.append(j)
    block_key = (tuple(blocks), columns[rows].tobytes())  # the blocks' parameters: names and values
    speed = np.repeat(v[:, None], K, axis=1).astype(complex)
    speed[:, -1] += 1j * COMPLEX_STEP * v
    track["speed"] = speed
    Ac, Bc, Cc, Dc = _system(spec, track, blocks, K, hertz, outputs + extra, block_key, parts)
    n_out = len(outputs)
    if extra:
        C_extra = Cc[:, 0, n_out:].real
        Cc, Dc = Cc[:, :, :n_out], Dc[:, :, :n_out]
    A, B, C, D = Ac[:, 0].real, Bc[:, 0].real, Cc[:, 0].real, Dc[:, 0].real
    h = np.empty((S, n_par))
    h[:, :-1] = steps
    h[:, -1] = COMPLEX_STEP * v
    h = h[:, :, None, None]
    dA, dB, dC = Ac[:, 1:].imag / h, Bc[:, 1:].imag / h, Cc[:, 1:].imag / h
    if np.count_nonzero(D):
        i, s = np.argwhere(D[..., 0].T != 0)[0]  # the first output that has one, at its first speed
        raise ParameterError(_white_noise_message(outputs[i], v[s], hertz))
    if S == 1:  # one speed: through its Schur form directly
        p, ls = _gramians(np.ascontiguousarray(A[0]), B[0], C[0], lambda: _unstable(scenario, v[0]), v[0])
        P, Ls = p[None], np.stack(ls)[None]
    else:
        P, Ls = _batched_gramians(A, B, C)
        for s in np.flatnonzero(~np.isfinite(P).all(axis=(1, 2)) | ~np.isfinite(Ls).all(axis=(1, 2, 3))):
            p, ls = _gramians(A[s], B[s], C[s], lambda: _unstable(scenario, v[s]), v[s])
            P[s], Ls[s] = p, np.stack(ls)
    # The inner products as matrix products over the flattened matrices (one BLAS call each).
    dA, dB = dA.reshape(S, n_par, -1), dB.reshape(S, n_par, -1)
    for i, y in enumerate(outputs):
        c = C[:, i, None, :]
        cp = c @ P  # (S, 1, n)
        var = (cp @ np.swapaxes(c, 1, 2))[:, 0, 0]
        lp, lb = Ls[:, i] @ P, Ls[:, i] @ B
        dvar = 2.0 * ((dA @ lp.reshape(S, -1, 1)) + (dB @ lb.reshape(S, -1, 1))
                      + (dC[:, :, i] @ np.swapaxes(cp, 1, 2)))[..., 0]
        sd = np.sqrt(var)
        sigma[y][start:start + S] = sd
        d_sigma[y][start:start + S] = dvar / (2.0 * sd[:, None])
    for i, y in enumerate(extra):
        c = C_extra[:, i, None, :]
        sigma[y][start:start + S] = np.sqrt((c @ P @ np.swapaxes(c, 1, 2))[:, 0, 0])


#: Largest relative residual ‖A X + X Aᵀ + F‖/(‖A‖‖X‖ + ‖F‖) accepted from the batched
#: eigenvector solve after its refinement [-]; a case above it (eigenvectors too ill-conditioned
#: for the diagonalisation) is solved again through its Schur form. 1e-15 is a few ε: what the
#: backward-stable Schur route itself achieves.
BATCH_RESIDUAL = 1e-15

#: Largest condition κ = ‖V‖_F ‖V⁻¹‖_F of the eigenvectors accepted by the batched solve [-]. The
#: diagonal solve in the eigenbasis loses accuracy with κ, and a normwise residual does not see an
#: error that sits in the directions carrying a small output's variance (a spectrum with three
#: equal corners, κ ≈ 1e9–1e10: σ of the creep force 1.5 % off with a residual of 1e-16). Measured
#: against the Schur route, the elasticities of the diagonalisation (two refinement steps) agreed
#: to 1e-12 or better wherever κ ≤ 2e8 (the built-in vehicle 5e2 rigid, 7e3 Hertz, a custom
#: spectrum 2e4, Polach's law with creep relaxation 1e7–2e8: to 4e-16), and were 1.2e-11 off at
#: 1.6e9, 4.3e-9 at 7.5e9 (the TB/T 3352 fit under Hertz contact) and 2.4e-5 at 2.4e10 (the three
#: equal corners): 1e9 keeps every case of the first kind, and the cases above it take the Schur
#: route (the TB/T fit at nearly every speed, spectra with repeated corners).
BATCH_EIGENVECTOR_CONDITION = 1e9

#: Largest relative disagreement |tr(Bᵀ L B) − c P cᵀ|/(c P cᵀ) of the two solves' variance of
#: each output accepted from the batched solve [-]: P and L solve different equations for the
#: same σ², so their disagreement bounds the error of the worse of them from below. 1e-10 is a
#: hundredth of the accuracy the Schur route refines every variance to (DEFAULT_RTOL); the
#: cases the eigenvector condition keeps disagree by 2e-12 at most (the built-in vehicle, rigid
#: and Hertz contact, the German and a custom spectrum, 0.1–200 m/s).
BATCH_CONSISTENCY = 1e-10


def _batched_gramians(A, B, C):
    r"""P and the L of every output row for all speeds at once, by diagonalisation.

    With :math:`A = V\Lambda V^{-1}`, :math:`A X + X A^T + F = 0` becomes
    :math:`\tilde X_{ij} = -\tilde F_{ij}/(\lambda_i + \lambda_j)` for
    :math:`\tilde X = V^{-1} X V^{-T}` (and with :math:`V^T`, :math:`V^{-T}` exchanged for
    :math:`A^T`); two refinement steps with the residual in extended precision follow. Its
    accuracy degrades with the condition of V, so each case is checked three ways: the
    condition of V (:data:`BATCH_EIGENVECTOR_CONDITION`), its final residual
    (:data:`BATCH_RESIDUAL`) and the agreement of each output's variance from P and from its L
    (:data:`BATCH_CONSISTENCY`); a case that fails one, or an unstable one, comes back as NaN and
    is solved through its Schur form (which also names an instability).
    """
    lam, V = np.linalg.eig(A)
    with np.errstate(all="ignore"):
        W = np.linalg.inv(V)
        conditioned = (np.linalg.norm(V, axis=(1, 2)) * np.linalg.norm(W, axis=(1, 2))
                       <= BATCH_EIGENVECTOR_CONDITION)
        denom = lam[:, :, None] + lam[:, None, :]
        a_long = A.astype(np.longdouble)
        a_norm = np.linalg.norm(A, axis=(1, 2))

        def diagonal_solve(F, left, right):
            return np.real(right @ (-(left @ F @ np.swapaxes(left, 1, 2)) / denom) @ np.swapaxes(right, 1, 2))

        def solve(F, transpose):
            left, right = (np.swapaxes(V, 1, 2), np.swapaxes(W, 1, 2)) if transpose else (W, V)
            op = np.swapaxes(a_long, 1, 2) if transpose else a_long
            X = diagonal_solve(F, left, right)
            for _ in range(2):
                x_long = X.astype(np.longdouble)
                residual = op @ x_long + x_long @ np.swapaxes(op, 1, 2) + F
                X = X + diagonal_solve(residual.astype(float), left, right)
            X = (X + np.swapaxes(X, 1, 2)) / 2
            x_long = X.astype(np.longdouble)
            residual = np.linalg.norm((op @ x_long + x_long @ np.swapaxes(op, 1, 2) + F).astype(float), axis=(1, 2))
            scale = a_norm * np.linalg.norm(X, axis=(1, 2)) + np.linalg.norm(F, axis=(1, 2))
            good = (residual <= BATCH_RESIDUAL * scale) & (lam.real.max(axis=1) < 0) & conditioned
            X[~good] = np.nan
            return X

        P = solve(B @ np.swapaxes(B, 1, 2), False)
        Ls = np.stack([solve(C[:, i, :, None] * C[:, i, None, :], True) for i in range(C.shape[1])], axis=1)
        # σ² of each output twice: c P cᵀ and tr(Bᵀ L B).
        by_p = np.einsum("sri,sij,srj->sr", C, P, C)
        by_l = np.einsum("sim,srij,sjm->sr", B, Ls, B)
        P[~(np.abs(by_l - by_p) <= BATCH_CONSISTENCY * np.abs(by_p)).all(axis=1)] = np.nan
    return P, Ls


# -- the bogie: two or more wheelsets over one track, exact delays ------------------------------------------

#: Units of the bogie's parameters (the fields of :class:`~railstoch.Bogie` but the count), from
#: :data:`railstoch.bogie.BOGIE_FIELDS`.
BOGIE_UNITS = {name.partition(".")[2]: unit for name, unit in BOGIE_FIELDS.items()}

#: Relative step of the central differences of the bogie's matrices [-], the route kept only as
#: the baseline of ``benchmarks/bench_sensitivity.py`` (d) and as a cross-check in the tests
#: (:func:`_bogie_central_derivatives`): the matrices are affine or quadratic in each parameter
#: apart from M⁻¹ and the spectral factor, so the truncation error h²|A‴|/6|A′| is ~1e-10 and the
#: rounding ε/h ~2e-11 relative to the matrices' scale. :func:`sensitivity` differentiates by
#: complex step (:func:`_bogie_cases`).
BOGIE_STEP = 1e-5

#: The scenario's and the bogie's fields of the bogie's vertical model function
#: (:func:`railstoch.bogie.bogie_model_matrices`) and of the drive's
#: (:func:`railstoch.drive.drive_matrices`), in their argument order.
_BOGIE_VERTICAL_KEYS = _batched_bogie.VERTICAL_KEYS
_BOGIE_DRIVE_KEYS = _batched_bogie.DRIVE_KEYS


def _bogie_cases(scenario, bogie, names, values, outputs, drive=None):
    r"""The bogie system's (A, B, C, D) for the nominal parameters and their derivatives, from one
    batched build (:func:`_bogie_build`) of P + 1 complex-step cases (case 0 nominal, case 1 + j
    parameter j moved by i·h_j, h_j = 10⁻²⁰|θ_j|): ``(a, b, c, d)`` real and ``(d_a, d_b, d_c)``
    with the parameter axis first. ``names`` are the parameters of :func:`sensitivity` (``speed``
    last), ``values`` their values; ``drive`` a user's drive for every wheelset
    (:class:`railstoch._sensitivity_laws.UserBlock`) or ``None``.
    """
    columns, steps = _cases(values)
    a, b, c, d = _bogie_build(scenario, bogie, dict(zip(names, columns)), values.size + 1, outputs, drive)
    (a0, b0, c0, d0), (d_a, d_b, d_c, _) = _nominal_and_derivatives((a, b, c, d), steps)
    return (a0, b0, c0, d0), (d_a, d_b, d_c)


def _bogie_build(scenario, bogie, p, n_cases, outputs, drive=None):
    r"""The bogie system's (A, B, C, D) of ``n_cases`` cases, shapes (K, n, n), (K, n, N), (K, r, n),
    (K, r, N), real or complex: ``p`` maps parameters of :func:`sensitivity` to arrays (K,), the
    spectrum's and ``speed`` among them; a field of the scenario or the bogie that ``p`` lacks
    keeps its value.

    The vertical model and the drives come from their model functions
    (:func:`railstoch.bogie.bogie_model_matrices`, :func:`railstoch.drive.drive_matrices`, the
    latter with a speed-dependent law's linearisation at the speed of each case,
    :func:`railstoch._sensitivity_laws.law_drive`, or a user's ``drive`` block) through
    :func:`railstoch.mechanics.state_matrices`, the track filters from :func:`_track_filter`
    (analytic in the spectrum's parameters and the speed): all analytic in every parameter, so
    ``Im M(θ + ih)/h`` is each matrix's derivative to rounding. The states are those of
    :class:`railstoch._batched_bogie.BogieMatrices` (the N filters, the vertical model, the N
    drives); the connection is written out as block matrices (the same system as
    :func:`~railstoch.bogie_system`, in another order of its states).
    """
    fixed, _ = _batched_bogie.parameter_values(scenario, bogie)
    columns = {key: np.broadcast_to(value, (n_cases,)) for key, value in fixed.items()}
    columns.update(p)
    n_w = bogie.wheelsets
    hertz = scenario.track.contact_stiffness is not None
    vdata = bogie_model_matrices(n_w, *(columns[key] for key in _BOGIE_VERTICAL_KEYS),
                                 kh=columns["track.contact_stiffness"] if hertz else None)
    av, bv, cv, dv, vstates = state_matrices(vdata)
    if drive is not None:
        # A user's drive for every wheelset (complex step where its function is analytic, else
        # central differences carried as the imaginary part: UserBlock.matrices), per case.
        drv, (ad, bd, cd, dd) = drive.matrices(columns, columns["speed"][None])
        if ad.ndim == 4:  # a block that follows the speed: (1, K, …)
            ad, bd, cd, dd = (x[0] for x in (ad, bd, cd, dd))
        d_out = drv.outputs
    elif speed_dependent(scenario.adhesion):
        # The law linearised at the operating point of the speed, per case (the slope, the load
        # sensitivity and the relaxation time complex in the law's parameters and the speed).
        drv, (ad, bd, cd, dd) = _sensitivity_laws.law_drive(scenario.adhesion, columns, columns["speed"][None])
        ad, bd, cd, dd = (x[0] for x in (ad, bd, cd, dd))
        d_out = drv.outputs
    else:
        ddata = _drive.drive_matrices(*(columns[key] for key in _BOGIE_DRIVE_KEYS))
        ad, bd, cd, dd, _ = state_matrices(ddata)
        d_out = ddata["outputs"]
    spec = _factored(scenario.irregularity)
    at, bt, ct, dt, track_out = _track_filter(spec, p, p["speed"], n_cases)
    v_in, v_out = vdata["inputs"], vdata["outputs"]
    per = [label.rpartition("_")[0] for label in v_in[:len(v_in) // n_w]]  # u, du, ddu (u: Hertz)
    if any(label not in track_out for label in per):
        raise SignalError(
            "input 'ddu' of the vertical model is produced by no block (the rail acceleration is not a finite "
            "signal for a spectrum falling only as Ω⁻²; use a Hertz contact, `contact_stiffness` [N/m])")
    rows = [track_out.index(label) for label in per]
    c1, d1 = ct[:, rows], dt[:, rows]
    nf, nv, nd, n_p = at.shape[-1], av.shape[-1], ad.shape[-1], len(per)
    n = n_w * (nf + nd) + nv
    fs = [slice(i * nf, (i + 1) * nf) for i in range(n_w)]
    vs = slice(n_w * nf, n_w * nf + nv)
    ds = [slice(n_w * nf + nv + i * nd, n_w * nf + nv + (i + 1) * nd) for i in range(n_w)]
    dtype = np.result_type(at, av, ad)
    # The vertical model's inputs U = Cf x_F + Df w: (K, N p, N nf) and (K, N p, N).
    cf = np.zeros((n_cases, n_w * n_p, n_w * nf), dtype=dtype)
    df = np.zeros((n_cases, n_w * n_p, n_w), dtype=dtype)
    a = np.zeros((n_cases, n, n), dtype=dtype)
    b = np.zeros((n_cases, n, n_w), dtype=dtype)
    for i in range(n_w):
        cf[:, i * n_p:(i + 1) * n_p, fs[i]] = c1
        df[:, i * n_p:(i + 1) * n_p, i] = d1[:, :, 0]
        a[:, fs[i], fs[i]] = at
        b[:, fs[i], i] = bt[:, :, 0]
    a[:, vs, :n_w * nf] = bv @ cf
    a[:, vs, vs] = av
    b[:, vs] = bv @ df
    # T_i = Cv_T x_V + Dv_T U, the input of drive i.
    t_rows = [v_out.index(f"T_{i + 1}") for i in range(n_w)]
    t_c = np.zeros((n_cases, n_w, n), dtype=dtype)
    t_c[:, :, :n_w * nf] = dv[:, t_rows] @ cf
    t_c[:, :, vs] = cv[:, t_rows]
    t_d = dv[:, t_rows] @ df
    for i in range(n_w):
        a[:, ds[i]] += bd[:, :, 0:1] * t_c[:, i:i + 1]
        a[:, ds[i], ds[i]] += ad
        b[:, ds[i]] = bd[:, :, 0:1] * t_d[:, i:i + 1]
    c = np.zeros((n_cases, len(outputs), n), dtype=dtype)
    d = np.zeros((n_cases, len(outputs), n_w), dtype=dtype)
    for r, name in enumerate(outputs):
        base, _, index = name.rpartition("_")
        i = int(index) - 1 if index.isdigit() and 1 <= int(index) <= n_w else None
        if name in v_out:
            j = v_out.index(name)
            c[:, r, :n_w * nf] = (dv[:, j:j + 1] @ cf)[:, 0]
            c[:, r, vs] = cv[:, j]
            d[:, r] = (dv[:, j:j + 1] @ df)[:, 0]
        elif base in d_out and i is not None:
            o = d_out.index(base)
            c[:, r] = dd[:, o, 0:1] * t_c[:, i]
            c[:, r, ds[i]] += cd[:, o]
            d[:, r] = dd[:, o, 0:1] * t_d[:, i]
        elif base in track_out and i is not None:
            k = track_out.index(base)
            c[:, r, fs[i]] = ct[:, k]
            d[:, r, i] = dt[:, k, 0]
        else:
            raise SignalError(f"the bogie has no output {name!r}; outputs are T_i, M_i and the other drive "
                              f"outputs per wheelset, u_i, du_i, {', '.join(v_out[n_w:])}")
    # The displacements measured from their profiles, as in bogie_system.
    a, b, c = _batched_bogie.relative_blocks(a, b, c, vstates, n_w, columns["bogie.wheelset_spacing"], vs, fs,
                                             ct[:, track_out.index("u")])
    return a, b, c, d


def _with_parameter(scenario, bogie, name, value):
    """(scenario, bogie) with one parameter of :func:`sensitivity` (not the speed) changed."""
    section, _, key = name.partition(".")
    if section == "bogie":
        return scenario, dataclasses.replace(bogie, **{key: value})
    if section != "irregularity":
        return scenario.replace(**{section: dataclasses.replace(getattr(scenario, section), **{key: value})}), bogie
    spec = _factored(scenario.irregularity)
    gain = value if key == "amplitude" else spec.gain

    def poly(groups, kind):
        out = np.array([1.0])
        for i, group in enumerate(groups, 1):
            c = value / abs(group[0]) if key == f"{kind}_{i}" else 1.0
            for q in group:  # (x + (c q)²), x = Ω²; a conjugate pair multiplies out real
                out = np.polynomial.polynomial.polymul(out, [(c * q) ** 2, 1.0])
        return np.real(out)

    spectrum = RationalSpectrum(tuple(gain * poly(spec.zeros, "zero")), tuple(poly(spec.poles, "pole")),
                                name=scenario.irregularity.name)
    return scenario.replace(irregularity=spectrum), bogie


def _bogie_matrices(scenario, bogie, speed, outputs):
    sys = bogie_system(scenario, bogie, speed, outputs=list(outputs))
    return (np.asarray(sys.A, dtype=float), np.asarray(sys.B, dtype=float), np.asarray(sys.C, dtype=float),
            np.asarray(sys.D, dtype=float))


def _bogie_central_derivatives(scenario, bogie, names, values, outputs):
    """As :func:`_bogie_cases` (in the states of :func:`~railstoch.bogie_system`), the derivatives by
    central differences of the system's matrices, 2 builds per parameter (a forward difference
    for a non-negative parameter at 0, where the matrices are affine in it): the former route,
    kept for the benchmark's baseline and the tests."""
    speed = values[-1]
    dA, dB, dC = [], [], []
    for j, name in enumerate(names):
        value = values[j]
        h = BOGIE_STEP * (abs(value) if value != 0 else 1.0)
        points = (value - h, value + h) if value != 0 else (value, value + h)
        built = []
        for x in points:
            if name == "speed":
                built.append(_bogie_matrices(scenario, bogie, x, outputs))
            else:
                sc, bo = _with_parameter(scenario, bogie, name, x)
                built.append(_bogie_matrices(sc, bo, speed, outputs))
        (a0, b0, c0, _), (a1, b1, c1, _) = built
        width = points[1] - points[0]
        dA.append((a1 - a0) / width)
        dB.append((b1 - b0) / width)
        dC.append((c1 - c0) / width)
    return _bogie_matrices(scenario, bogie, speed, outputs), (np.array(dA), np.array(dB), np.array(dC))


def _delayed_solve(a, t, u, rhs, trans, speed, *, symmetric=False):
    """The solve of :func:`_sylvester` refined with the residual in extended precision, the solution
    kept in extended precision (``longdouble``): the sum of the corrections is not rounded back to
    float64, so that a form g X cᵀ far smaller than |g||X||c|ᵀ (the wheel force of a Hertz contact,
    a difference of large stiff terms) keeps its accuracy. Each correction shrinks the error by the
    solve's cond·ε; the corrections stop mattering once they are below ε of the largest entry
    and no longer shrink (they then stand at the rounding of the extended-precision residual), or
    once they are below ε_long = 2⁻⁶⁴ of it."""
    rhs = np.asarray(rhs, dtype=np.longdouble)
    x = _sylvester(t, u, rhs.astype(float), trans).astype(np.longdouble)
    op = (a.T if trans == "T" else a).astype(np.longdouble)
    floor = float(np.finfo(np.longdouble).eps)
    previous = math.inf
    for _ in range(REFINEMENT_STEPS):
        if symmetric:
            x = (x + x.T) / 2
        residual = op @ x + x @ op.T + rhs
        correction = _sylvester(t, u, residual.astype(float), trans)
        x = x + correction
        size, scale = float(np.abs(correction).max()), float(np.abs(x).max())
        if size <= floor * scale or (size <= EPS * scale and size > 0.5 * previous):
            return (x + x.T) / 2 if symmetric else x
        previous = size
    spread = np.abs(np.diag(t)).max() / np.abs(np.diag(t)).min()
    raise AccuracyError(
        f"the Lyapunov solve of the sensitivities does not converge at {speed:g} [m/s] (the real parts of "
        f"the eigenvalues spread over {spread:.1e} [-]); covariance() still gives σ", output=None,
        estimate=math.inf)


def _delayed_gradient(a, b, c, taus, d_a, d_b, d_c, d_taus, unstable, speed, extra=None):
    r"""σ² of the output row ``c`` and its gradient, inputs ``b[:, i]`` carrying one white noise
    delayed by ``taus[i]`` (increasing); and the σ² alone of each row of ``extra`` (r, n) or
    ``None``, from the same X_ij and e^{Aδ} (the wheel forces of the unloading check).

    σ² = Σ_i c X_ii cᵀ + 2 Σ_{i<j} c e^{Aδ_ij} X_ij cᵀ with A X_ij + X_ij Aᵀ + b_i b_jᵀ = 0 and
    δ_ij = τ_j − τ_i; each form's derivative by its adjoint (Aᵀ L + L A + cᵀ g = 0, g = c e^{Aδ})
    and the derivative of e^{Aδ} by the adjoint of its Fréchet derivative,
    ⟨M, L_exp(Aδ, Z)⟩ = ⟨L_exp(Aᵀδ, M), Z⟩ — one Fréchet derivative per pair, not per parameter;
    along the delay itself (Z = A) it is c A e^{Aδ} X cᵀ, formed as that product. The solutions
    X and Λ are kept in extended precision (:func:`_delayed_solve`) and the forms and the
    inner products with the derivatives formed in it.
    """
    t, u = scipy.linalg.schur(a, output="real", check_finite=False)
    if not np.all(np.diag(t) < 0):
        unstable()
    n_in = b.shape[1]
    var = np.longdouble(0.0)
    grad = np.zeros(d_a.shape[0])
    c_long, b_long = c.astype(np.longdouble), b.astype(np.longdouble)
    flat_a = d_a.reshape(d_a.shape[0], -1)
    ca = c_long @ a.astype(np.longdouble)
    # (the right-hand sides formed in extended precision: the Lyapunov operator's condition, up to
    # 1e5 with a Hertz contact, would amplify the float64 rounding of b_i b_jᵀ into the solutions)
    l0 = _delayed_solve(a, t, u, np.outer(c_long, c_long), "T", speed, symmetric=True)
    rows = None if extra is None else extra.astype(np.longdouble)
    var_rows = None if extra is None else np.zeros(extra.shape[0], dtype=np.longdouble)
    for i in range(n_in):
        for j in range(i, n_in):
            x = _delayed_solve(a, t, u, np.outer(b_long[:, i], b_long[:, j]), "N", speed, symmetric=i == j)
            xc = x @ c_long
            delta = taus[j] - taus[i]
            weight = 1.0 if i == j else 2.0
            if i == j:
                g, lam = c_long, l0
            else:
                # e^{Aᵀδ} and W = L_exp(Aᵀδ, cᵀ (X cᵀ)ᵀ) from one scaling and squaring (below).
                e_t, w = scipy.linalg.expm_frechet(a.T * delta, np.outer(c, xc.astype(float)))
                e = e_t.T.astype(np.longdouble)
                g = c_long @ e
                lam = _delayed_solve(a, t, u, np.outer(c_long, g), "T", speed)
            var += weight * (g @ xc)
            if rows is not None:  # Σ weight · r e^{Aδ} X rᵀ per row r (e = I on the diagonal)
                xr = x @ rows.T
                var_rows += weight * np.einsum("ri,ir->r", rows if i == j else rows @ e, xr)
            # g ∂X cᵀ = tr(Λ (∂A X + X ∂Aᵀ + ∂b_i b_jᵀ + b_i ∂b_jᵀ))
            # (the products in extended precision, rounded once; their inner products with the
            # derivatives, one matrix-vector product each, in float64)
            term = (flat_a @ (lam.T @ x.T + lam @ x).astype(float).ravel()
                    + d_b[:, :, i] @ (lam.T @ b[:, j]).astype(float) + d_b[:, :, j] @ (lam @ b[:, i]).astype(float))
            # ∂c (e X cᵀ) + (g X) ∂cᵀ
            term += d_c @ (x @ g).astype(float) if i == j else d_c @ (e @ xc).astype(float)
            term += d_c @ (x.T @ g).astype(float)
            if i != j:
                # c ∂(e^{Aδ}) X cᵀ = ⟨W, ∂A⟩ δ + c A e^{Aδ} X cᵀ ∂δ, W = L_exp(Aᵀδ, cᵀ (X cᵀ)ᵀ)
                term += delta * (flat_a @ w.ravel()) + (d_taus[:, j] - d_taus[:, i]) * float(ca @ e @ xc)
            grad += weight * term
    if extra is None:
        return float(var), grad
    return float(var), grad, var_rows.astype(float)


def _bogie_sensitivity(scenario, bogie, speeds, outputs, k, derivatives=_bogie_cases, drive=None):
    """The sensitivities of :func:`sensitivity` for the bogie (one speed at a time): the matrices
    and their derivatives from ``derivatives`` (:func:`_bogie_cases`, complex step; the benchmark
    passes :func:`_bogie_central_derivatives` for its baseline), the delayed cross terms by
    :func:`_delayed_gradient`. ``drive``: a user's drive block for every wheelset, or ``None``."""
    bogie = instance("bogie", bogie, Bogie, "a railstoch Bogie")
    parts = _sensitivity_laws.bogie_parts(scenario, drive)
    table = _parameter_table(scenario, _factored(scenario.irregularity))
    for key, unit in BOGIE_UNITS.items():
        table[f"bogie.{key}"] = (float(getattr(bogie, key)), unit)
    if parts is not None:
        table = parts.table(table)
        derivatives = functools.partial(derivatives, drive=parts.drive)
    names = (*table, "speed")
    units = tuple(unit for _, unit in table.values()) + ("m/s",)
    base = np.array([value for value, _ in table.values()])
    n_par, S = len(names), speeds.size
    sigma = {y: np.zeros(S) for y in outputs}
    d_sigma = {y: np.zeros((S, n_par)) for y in outputs}
    # With a contact stiffness the wheel forces T_i have a finite σ: the unloading check, their
    # variances alone from the first output's solves (rows appended to its system).
    wheel_forces = [f"T_{i + 1}" for i in range(bogie.wheelsets)] if scenario.track.contact_stiffness else []
    extra = tuple(y for y in wheel_forces if y not in outputs)
    forces = np.zeros((S, len(extra)))
    n_out = len(outputs)
    for s, v in enumerate(speeds):
        values = np.append(base, v)
        (a, b, c, d), (d_a, d_b, d_c) = derivatives(scenario, bogie, names, values, outputs + extra)
        for i, y in enumerate(outputs):
            if np.any(d[i] != 0):
                raise ParameterError(_white_noise_message(y, v, scenario.track.contact_stiffness is not None))
        delays = bogie_delays(bogie, v)
        taus = np.array([delays[f"w_{i + 1}"] for i in range(bogie.wheelsets)])
        positions = np.array(bogie.positions())
        d_taus = np.zeros((n_par, taus.size))  # τ_i = x_i / v, x_i = (i - 1) a
        d_taus[names.index("bogie.wheelset_spacing")] = positions / bogie.wheelset_spacing / v
        d_taus[-1] = -taus / v
        # Balanced coordinates (as in _gramians): every form of the gradient is invariant.
        bal = _balance(a)
        a, b, c = a * bal[None, :] / bal[:, None], b / bal[:, None], c * bal[None, :]
        d_a, d_b, d_c = d_a * bal[None, None, :] / bal[None, :, None], d_b / bal[None, :, None], d_c * bal
        for i, y in enumerate(outputs):
            got = _delayed_gradient(a, b, c[i], taus, d_a, d_b, d_c[:, i], d_taus,
                                    lambda: _unstable_bogie(scenario, v), v, c[n_out:] if i == 0 and extra else None)
            var, grad = got[:2]
            if i == 0 and extra:
                forces[s] = got[2]
            if not var > 0:
                raise AccuracyError(
                    f"the variance of output {y!r} of the bogie at {v:g} [m/s] comes out {var:.3g}, not positive: "
                    "it is a difference of large terms beyond the precision of the delayed solves (covariance() "
                    "with the delays estimates its error)", output=y, estimate=math.inf)
            sd = math.sqrt(var)
            sigma[y][s] = sd
            d_sigma[y][s] = grad / (2.0 * sd)
    ratio = None
    if wheel_forces:  # 3σ_T/T0 of the most loaded wheelset (outputs, or from the first output's X_ij)
        known = {y: sigma[y] ** 2 for y in outputs if y in wheel_forces}
        worst = np.max([known[y] if y in known else forces[:, extra.index(y)] for y in wheel_forces], axis=0)
        ratio = UNLOADING_SIGMAS * np.sqrt(np.maximum(worst, 0.0)) / scenario.adhesion.static_wheel_load
    result = _result(scenario, speeds, names, units, base, outputs, sigma, d_sigma, k, None, ratio)
    message = _unloading_message(scenario, result)
    if message:
        warnings.warn(message, UnloadingWarning, stacklevel=4)
    return result if parts is None else dataclasses.replace(result, derivatives=parts.derivatives())


def _unstable_bogie(scenario, v):
    raise StabilityError(f"scenario {scenario.source} with the bogie at {v:g} [m/s] is not asymptotically stable")
