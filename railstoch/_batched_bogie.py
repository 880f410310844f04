r"""The bogie for many cases at once: batched model matrices and batched exact-delay covariances.

A case is a parameter set (the scenario's vehicle, track, drive and adhesion fields and the
bogie's) at one speed. The vertical bogie model and the drives of K parameter sets come from
their model functions (:func:`railstoch.bogie.bogie_model_matrices`,
:func:`railstoch.drive.drive_matrices`) with a leading set axis, through
:func:`railstoch.mechanics.state_matrices`; each case then picks its set.

Only the track's shaping filter depends on the speed. With :math:`(A_1, B_1, c_k, d_k)`
the filter at 1 m/s (rows :math:`c_k, d_k` of the :math:`k`-th derivative of the profile),
the filter at :math:`v` is realised by :math:`(vA_1, \sqrt v B_1, v^k c_k, v^{k-1/2} d_k)`:
its transfer function is :math:`H_1(s/v)/\sqrt v`, whose squared modulus is the temporal
spectrum :math:`S(\omega/v)/v`. The bogie's vertical model and the drives do not depend on
the speed; the series connection filter → vertical model → drives is written out as
block matrices with a leading case axis, without any interconnection call in the loop.

**Covariance.** With :math:`A = V\Lambda V^{-1}` and :math:`\tilde b_k = V^{-1}B_k` (the
column of the input ``w_k``, delayed by :math:`\tau_k = x_k/v`, all inputs carrying one
unit-intensity source), the stationary state covariance is :math:`P = V\tilde P V^H` with

.. math:: \tilde P_{ij} = \frac{-1}{\lambda_i + \bar\lambda_j}\Bigl(\sum_{k\le l}
          \tilde b_{ik}\, e^{\lambda_i(\tau_l-\tau_k)}\,\bar{\tilde b}_{jl}
          + \sum_{k>l} \tilde b_{ik}\, \overline{\tilde b_{jl}\, e^{\lambda_j(\tau_k-\tau_l)}}\Bigr),

the eigenbasis form of the exact-delay sum of :func:`railstoch.covariance` (the delayed
pieces :math:`e^{A\Delta}X_{kl}` carry :math:`e^{\lambda\Delta}`). Outputs follow as
:math:`(CV)\tilde P(CV)^H` and their derivatives as :math:`(CV\Lambda)\tilde P(CV\Lambda)^H`.

**Guard.** The states are scaled once per parameter set (the balancing of its :math:`A` at its
middle speed), and each case's result carries the estimate :math:`4n\,\epsilon\,\kappa(V)\,
(|CV||\tilde P||CV|^T)_{rr}/\sigma_r^2` of its relative error (the rounding of the
eigenvectors amplified by their condition and by any cancellation in the sums). A case
whose estimate exceeds :data:`GUARD_RTOL`, whose eigenvalues come within the stability
margin, or whose result is not finite is solved again by the per-case exact route
(:func:`~railstoch.bogie_system` and :func:`~railstoch.covariance` with the case's own
delays), and is reported.
"""

from __future__ import annotations

import dataclasses

import control as ct
import numpy as np
import scipy.linalg

from . import _batched
from ._errors import AccuracyError, ParameterError, SignalError, StabilityError
from ._validate import numerical_guard, scenario_argument
from .covariance import STABILITY_RTOL, covariance, output_index
from .parameters import check_speed
from .bogie import (Bogie, bogie_delays, bogie_model_matrices, bogie_system, overlap_message, profile_weights,
                    relative_to_profiles, wheelsets_overlap)
from .adhesion import speed_dependent
from .drive import drive_matrices
from .mechanics import MATRICES, BlockModel, state_matrices

__all__ = ["BogieCovariances", "bogie_covariances"]

#: Largest estimated relative error of a variance accepted from the eigenbasis route; above,
#: the speed is solved by the exact per-speed route. The estimate is a first-order bound
#: (found 3 to 30 times above the true error against the exact route); 1e-9 on σ² (5e-10
#: on σ) stays an order below the 1e-8 the routes are verified to agree within.
GUARD_RTOL = 1e-9

_EPS = float(np.finfo(float).eps)


@dataclasses.dataclass(frozen=True, eq=False)
class BogieCovariances:
    r"""Output covariances of a bogie at many speeds.

    Attributes
    ----------
    speeds : ndarray
        The speeds [m/s], shape (S,).
    outputs : tuple of str
        Output names, in the order of the last two axes of ``matrix``.
    matrix : ndarray
        Covariance of the outputs at each speed, shape (S, r, r); ``inf`` on the diagonal
        for an output with a direct white-noise path, ``nan`` for its cross-covariances.
    derivative_variance : ndarray
        Variance of each output's time derivative, shape (S, r); ``inf`` where not finite.
    error_estimate : ndarray
        Estimated relative error of each variance, shape (S, r).
    exact : ndarray of bool
        Speeds solved by the per-speed exact route because the batched guard refused them.
    inaccurate : ndarray of bool
        Speeds the guard refused and the exact route could not solve to its accuracy either
        (:class:`~railstoch.AccuracyError`): the batched values are kept, with their
        ``error_estimate``.

    Examples
    --------
    >>> from railstoch import Bogie, default_scenario
    >>> res = bogie_covariances(default_scenario(), [10.0, 20.0], Bogie(2, 2.6, 3000.0, 2500.0, 1.2e6, 3.0e4),
    ...                         outputs=["M_1", "M_2"])
    >>> res.std("M_1").shape, bool(res.exact.any())
    ((2,), False)
    >>> bool(abs(res.correlation("M_1", "M_2")[0]) < 1)
    True
    """

    speeds: np.ndarray
    outputs: tuple[str, ...]
    matrix: np.ndarray
    derivative_variance: np.ndarray
    error_estimate: np.ndarray
    exact: np.ndarray
    inaccurate: np.ndarray = None

    def _index(self, name):
        return output_index(self.outputs, name)

    def variance(self, name):
        """Variance of output ``name`` at each speed (its unit squared)."""
        i = self._index(name)
        return self.matrix[:, i, i].copy()

    def std(self, name):
        """Standard deviation of output ``name`` at each speed (its unit)."""
        return np.sqrt(self.variance(name))

    def derivative_std(self, name):
        """Standard deviation of the time derivative of ``name`` at each speed [unit/s]."""
        return np.sqrt(self.derivative_variance[:, self._index(name)])

    def covariance(self, a, b):
        """Cross-covariance of outputs ``a`` and ``b`` at each speed."""
        return self.matrix[:, self._index(a), self._index(b)].copy()

    def correlation(self, a, b):
        """Correlation coefficient of outputs ``a`` and ``b`` at each speed [-]."""
        i, j = self._index(a), self._index(b)
        with np.errstate(invalid="ignore", divide="ignore"):
            return self.matrix[:, i, j] / np.sqrt(self.matrix[:, i, i] * self.matrix[:, j, j])


def default_outputs(bogie, drive_outputs):
    """``T_i``, ``M_i``, ``F_k_i`` (if the drive has it) per wheelset, ``z_f`` and ``phi`` (N ≥ 2)."""
    n = bogie.wheelsets
    outputs = [f"{s}_{i + 1}" for s in ("T", "M") for i in range(n)]
    outputs += [f"F_k_{i + 1}" for i in range(n) if "F_k" in drive_outputs]
    return outputs + (["z_f", "phi"] if n >= 2 else ["z_f"])


#: The scenario fields of the built-in drive's model function (:func:`railstoch.drive.drive_matrices`), in order.
DRIVE_KEYS = ("drive.motor_inertia", "drive.wheelset_inertia", "drive.shaft_stiffness", "drive.shaft_damping",
              "drive.motor_torque_slope", "adhesion.adhesion_coefficient", "adhesion.static_wheel_load",
              "adhesion.creep_slope", "vehicle.wheel_radius")
#: The fields of the bogie's vertical model function (:func:`railstoch.bogie.bogie_model_matrices`), in order.
VERTICAL_KEYS = ("vehicle.sprung_mass", "vehicle.wheelset_mass", "vehicle.suspension_stiffness",
                 "vehicle.suspension_damping", "track.mass", "track.stiffness", "track.damping",
                 "bogie.wheelset_spacing", "bogie.frame_mass", "bogie.frame_pitch_inertia",
                 "bogie.secondary_stiffness", "bogie.secondary_damping")


def parameter_values(scenario, bogie, sets=None):
    """``{field: array (K,)}`` of every numeric field the bogie's models read: the scenario's
    and ``bogie``'s values, replaced by the arrays of ``sets`` (K parameter sets) where given."""
    values = {}
    for section in ("vehicle", "track", "drive", "adhesion"):
        obj = getattr(scenario, section)
        for f in dataclasses.fields(obj):
            values[f"{section}.{f.name}"] = getattr(obj, f.name)
    for f in dataclasses.fields(bogie):
        values[f"bogie.{f.name}"] = getattr(bogie, f.name)
    sets = {} if sets is None else sets
    count = len(next(iter(sets.values()))) if sets else 1
    out = {}
    for name, value in values.items():
        if name in sets:
            out[name] = np.asarray(sets[name], float)
        elif isinstance(value, (int, float, np.floating, np.integer)) and not isinstance(value, bool):
            out[name] = np.full(count, float(value))
    overlap = wheelsets_overlap(bogie.wheelsets, out["bogie.wheelset_spacing"], out["vehicle.wheel_radius"])
    if overlap.any():  # every route of a bogie passes here (a study names its case before)
        k = int(np.argmax(overlap))
        raise ParameterError(overlap_message(out["bogie.wheelset_spacing"][k], out["vehicle.wheel_radius"][k]))
    return out, count


def block_values(block, values, count, sets, scenario):
    """``{parameter: array (K,)}`` of a user's drive block for K parameter sets: a parameter given
    by a number is the study field ``"drive.<name>"`` (its default where ``sets`` has none), one
    that follows a field takes that field's values, one that follows ``"speed"`` the speed of
    each set (``sets["speed"]``; the scenario's first speed without sets)."""
    sets = {} if sets is None else sets
    out = {}
    for key, default in block.parameters.items():
        if default == "speed":
            speed = sets.get("speed")
            out[key] = (np.asarray(speed, float) if speed is not None
                        else np.full(count, float(scenario.speeds[0])))
        elif isinstance(default, str):
            if default not in values:
                valid = ", ".join(name for name in values if not name.startswith("drive."))
                raise ParameterError(f"parameter `{key}` of block {block.name!r} follows {default!r}, which is no "
                                     f"study field of this bogie scenario; valid fields: speed, {valid}")
            out[key] = values[default]
        else:
            field = f"drive.{key}"
            out[key] = np.asarray(sets[field], float) if field in sets else np.full(count, float(default))
    return out


def _checked_drive(block, arrays, values):
    """``arrays`` (the user's drive block for K parameter sets), refused in one line where no route could
    take it: a non-finite matrix entry, or a mass matrix that cannot be inverted."""
    entries = np.concatenate([getattr(arrays, key).reshape(len(arrays.mass), -1) for key in MATRICES],
                             axis=1)
    bad = ~np.all(np.isfinite(entries), axis=1)
    what = "has a non-finite matrix entry"
    if not bad.any():
        sv = np.linalg.svd(arrays.mass, compute_uv=False)
        bad = ~(sv[:, -1] > sv[:, 0] * arrays.mass.shape[-1] * _EPS)
        what = ("has a singular mass matrix (every coordinate needs its inertia; first-order dynamics "
                "take mass τ, damping 1)")
    if bad.any():
        k = int(np.argmax(bad))
        case = ", ".join(f"{key} = {np.broadcast_to(v, bad.shape)[k]:g}" for key, v in values.items())
        raise ParameterError(f"block {block.name!r} {what} at {case}")
    return arrays


class BogieMatrices:
    """The bogie's A, B, C, D with a leading case axis, built from the speed-independent blocks.

    ``sets`` (``{field: array (K,)}``, fields as in :func:`railstoch.study_fields` of a bogie
    scenario) gives K parameter sets; each case is one of them at one speed. Without it, the
    one parameter set of ``scenario`` and ``bogie``. The vertical model and the drive of every
    set come from their model functions (:func:`railstoch.bogie.bogie_model_matrices`,
    :func:`railstoch.drive.drive_matrices`) through :func:`railstoch.mechanics.state_matrices`.
    ``drive`` is ``None`` (the built-in drive), a fixed :class:`control.StateSpace`, or a user's
    :class:`~railstoch.BlockModel` whose matrices function is called once with the arrays (K,)
    of its parameters (:func:`block_values`); :meth:`drive_system` gives the drive of one set
    for the exact route.
    """

    def __init__(self, scenario, bogie, drive=None, sets=None):
        self.bogie = bogie
        n = bogie.wheelsets
        values, count = parameter_values(scenario, bogie, sets)
        self.sets = count
        self.spacing = values["bogie.wheelset_spacing"]  # (K,) [m]: the delays of each set
        hertz = scenario.track.contact_stiffness is not None
        vdata = bogie_model_matrices(n, *(values[key] for key in VERTICAL_KEYS),
                                     kh=values["track.contact_stiffness"] if hertz else None)
        av, bv, cv, dv, self.vert_states = state_matrices(vdata)
        self.vert_inputs, self.vert_outputs = list(vdata["inputs"]), list(vdata["outputs"])
        if drive is None:
            if speed_dependent(scenario.adhesion):
                raise ParameterError("an adhesion `law` other than 'constant' and `relaxation_length` [m] are for one "
                                     "wheelset: the bogie model has the paper's constant creep slope (a bogie's "
                                     "sensitivities and bogie_system take the law at each speed)")
            ddata = drive_matrices(*(values[key] for key in DRIVE_KEYS))
            ad, bd, cd, dd, _ = state_matrices(ddata)
            self.drive_outputs = list(ddata["outputs"])
            self.drive_units = dict(zip(ddata["outputs"], ddata["units"]))
        elif isinstance(drive, BlockModel):
            if "M" not in drive.outputs or drive.inputs != ("T",):
                raise SignalError(f"the drive block {drive.name!r} must have the single input 'T' [N] and the "
                                  f"output 'M' [N m]")
            self.drive_values = block_values(drive, values, count, sets, scenario)
            block = _checked_drive(drive, _batched._block(drive.matrices(self.drive_values), count),
                                   self.drive_values)
            ad, bd, cd, dd, _ = state_matrices(block.matrices())
            self.drive_outputs = list(drive.outputs)
            self.drive_units = dict(zip(drive.outputs, drive.output_units))
        elif isinstance(drive, ct.StateSpace):
            if "M" not in drive.output_labels or drive.input_labels != ["T"]:
                raise SignalError(f"the drive model {drive.name!r} must have the single input 'T' [N] and the "
                                  f"output 'M' [N m]")
            ad, bd, cd, dd = (np.broadcast_to(np.asarray(m, float), (count, *np.shape(m)))
                              for m in (drive.A, drive.B, drive.C, drive.D))
            self.drive_outputs = list(drive.output_labels)
            self.drive_units = {}
        else:
            raise SignalError(f"the drive of a bogie must be a railstoch.BlockModel or a control.StateSpace (input "
                              f"'T', output 'M'), got {type(drive).__name__}")
        self.drive = drive
        filt = scenario.irregularity.shaping_filter(1.0)
        per = [label[:-2] for label in self.vert_inputs[:len(self.vert_inputs) // n]]  # u, du, ddu
        rows = [filt.output_labels.index(label) for label in per]
        self.a1, self.b1 = np.asarray(filt.A, float), np.asarray(filt.B, float)
        self.c1, self.d1 = np.asarray(filt.C, float)[rows], np.asarray(filt.D, float)[rows]
        self.powers = np.array([("u", "du", "ddu").index(label) for label in per], float)
        self.filter_labels = list(filt.output_labels)
        self.filter_c, self.filter_d = np.asarray(filt.C, float), np.asarray(filt.D, float)
        self.profile = self.filter_c[self.filter_labels.index("u")]  # u = c x_F at every speed (v⁰ c)
        # per parameter set: (K, nv, nv) …
        self.av, self.bv, self.cv, self.dv = av, bv, cv, dv
        self.ad, self.bd, self.cd, self.dd = ad, bd, cd, dd
        nf, nv, nd = self.a1.shape[0], av.shape[-1], ad.shape[-1]
        self.sizes = nf, nv, nd
        self.n = n * nf + nv + n * nd
        self.p = len(per)
        self.t_rows = [self.vert_outputs.index(f"T_{i + 1}") for i in range(n)]

    def drive_system(self, k):
        """The drive of parameter set ``k`` as a ``StateSpace`` for the exact route (``None``: the built-in)."""
        if isinstance(self.drive, BlockModel):
            return self.drive.statespace(**{key: float(v[k]) for key, v in self.drive_values.items()})
        return self.drive

    def _slices(self):
        n = self.bogie.wheelsets
        nf, nv, nd = self.sizes
        f = [slice(i * nf, (i + 1) * nf) for i in range(n)]
        v = slice(n * nf, n * nf + nv)
        d = [slice(n * nf + nv + i * nd, n * nf + nv + (i + 1) * nd) for i in range(n)]
        return f, v, d

    def build(self, speeds, outputs, sets=None):
        """(A, B, C, D) of the cases: shapes (S, n, n), (S, n, N), (S, r, n), (S, r, N).

        Case ``s`` is the parameter set ``sets[s]`` (all 0 by default) at ``speeds[s]``.
        """
        v = np.asarray(speeds, float)
        s_count, n_w = v.size, self.bogie.wheelsets
        k = np.zeros(s_count, dtype=np.intp) if sets is None else np.asarray(sets, dtype=np.intp)
        av, bv, cv, dv = self.av[k], self.bv[k], self.cv[k], self.dv[k]
        ad, bd, cd, dd = self.ad[k], self.bd[k], self.cd[k], self.dd[k]
        nf, nv, nd = self.sizes
        fs, vs, ds = self._slices()
        p = self.p
        # The vertical model's inputs U = Cf x_F + Df w, per speed: (S, N p, N nf) and (S, N p, N).
        cf = np.zeros((s_count, n_w * p, n_w * nf))
        df = np.zeros((s_count, n_w * p, n_w))
        scale_c = v[:, None] ** self.powers[None, :]
        scale_d = v[:, None] ** (self.powers[None, :] - 0.5)
        for i in range(n_w):
            cf[:, i * p:(i + 1) * p, fs[i]] = scale_c[:, :, None] * self.c1[None]
            df[:, i * p:(i + 1) * p, i] = scale_d * self.d1[None, :, 0]
        a = np.zeros((s_count, self.n, self.n))
        b = np.zeros((s_count, self.n, n_w))
        for i in range(n_w):
            a[:, fs[i], fs[i]] = v[:, None, None] * self.a1[None]
            b[:, fs[i], i] = np.sqrt(v)[:, None] * self.b1[None, :, 0]
        a[:, vs, :n_w * nf] = bv @ cf
        a[:, vs, vs] = av
        b[:, vs, :] = bv @ df
        # T_i = Cv_T x_V + Dv_T U
        t_c = np.zeros((s_count, n_w, self.n))
        t_d = np.zeros((s_count, n_w, n_w))
        t_c[:, :, :n_w * nf] = dv[:, self.t_rows] @ cf
        t_c[:, :, vs] = cv[:, self.t_rows]
        t_d[:] = dv[:, self.t_rows] @ df
        for i in range(n_w):
            a[:, ds[i], :] += bd[:, :, 0:1] * t_c[:, i:i + 1, :]
            a[:, ds[i], ds[i]] += ad
            b[:, ds[i], :] = bd[:, :, 0:1] * t_d[:, i:i + 1, :]
        c = np.zeros((s_count, len(outputs), self.n))
        d = np.zeros((s_count, len(outputs), n_w))
        drive_labels = self.drive_outputs
        for r, name in enumerate(outputs):
            base, _, index = name.rpartition("_")
            if name in self.vert_outputs:
                j = self.vert_outputs.index(name)
                c[:, r, :n_w * nf] = (dv[:, None, j] @ cf)[:, 0]
                c[:, r, vs] = cv[:, j]
                d[:, r] = (dv[:, None, j] @ df)[:, 0]
            elif base in drive_labels and index.isdigit() and 1 <= int(index) <= n_w:
                i, o = int(index) - 1, drive_labels.index(base)
                c[:, r] = dd[:, o, 0:1] * t_c[:, i]
                c[:, r, ds[i]] += cd[:, o]
                d[:, r] = dd[:, o, 0:1] * t_d[:, i]
            elif base in self.filter_labels and index.isdigit() and 1 <= int(index) <= n_w:
                i, k_row = int(index) - 1, self.filter_labels.index(base)
                power = ("u", "du", "ddu").index(base)
                c[:, r, fs[i]] = v[:, None] ** power * self.filter_c[k_row][None]
                d[:, r, i] = v ** (power - 0.5) * self.filter_d[k_row, 0]
            else:
                raise SignalError(f"the bogie has no output {name!r}; outputs are T_i, M_i and the other "
                                  f"drive outputs per wheelset, {', '.join(self.vert_outputs[n_w:])}")
        a, b, c = relative_blocks(a, b, c, self.vert_states, n_w, self.spacing[k], vs, fs, self.profile)
        return a, b, c, d


def relative_blocks(a, b, c, states, wheelsets, spacing, vertical, filters, profile):
    """``(a, b, c)`` of block-ordered bogie systems (:class:`BogieMatrices`, and the sensitivities'
    builder) with the vertical model's displacements measured from their profiles
    (:func:`railstoch.bogie.relative_to_profiles`, the transform of :func:`~railstoch.bogie_system`).

    ``states`` are the vertical model's state names, in the slice ``vertical`` of the states;
    ``filters`` the slices of the N filter copies; ``spacing`` (K,) [m] each case's wheelset
    spacing and ``profile`` (nf,) or (K, nf) the filter's row of ``u``.
    """
    # (E per case even where the spacings are equal: each case's matrices the same, bit for bit,
    # whatever cases it is built with)
    weights = profile_weights(states, wheelsets, spacing)
    moved = [r for r in range(len(states)) if np.any(weights[..., r, :])]
    return relative_to_profiles(a, b, c, [vertical.start + r for r in moved],
                                [range(f.start, f.stop) for f in filters], profile, weights[..., moved, :],
                                copy=False)


def _state_scaling(a):
    """Diagonal scaling of the states: the balancing of one representative A."""
    with np.errstate(invalid="ignore", over="ignore"):  # entries near the float range's ends (1e-300)
        _, (scale, _) = scipy.linalg.matrix_balance(a, permute=False, separate=True)
    return scale


def _inverse(matrices):
    """Inverses of a stack of matrices; NaN for a singular one (its cases go to the exact route)."""
    try:
        return np.linalg.inv(matrices)
    except np.linalg.LinAlgError:
        out = np.full(matrices.shape, np.nan, dtype=np.result_type(matrices, float))
        for index in np.ndindex(matrices.shape[:-2]):
            try:
                out[index] = np.linalg.inv(matrices[index])
            except np.linalg.LinAlgError:
                pass
        return out


def _eig(block):
    """Eigenvalues, unit eigenvectors, their inverse and the first-order eigenvalue error bounds
    of a matrix or a stack of matrices (leading axes)."""
    lam, vec = np.linalg.eig(block)
    inv = _inverse(vec)
    # |δλ_i| ≲ ε ‖A‖ ‖x_i‖ ‖y_i‖ (x_i unit, y_i the row of V⁻¹ with y_i x_i = 1)
    error = _EPS * np.linalg.norm(block, 2, axis=(-2, -1))[..., None] * np.linalg.norm(inv, axis=-1)
    return lam, vec, inv, error


def block_eigenvectors(mats, a, speeds, sets=None, first=None):
    """Eigenvalues (S, n), eigenvectors (S, n, n) and eigenvalue error bounds (S, n) of the
    block lower-triangular A = [[A_F], [A_VF, A_V], [A_DF, A_DV, A_D]] (filters, vertical
    model, drives), from the eigendecompositions of its diagonal blocks: the filter's at one
    speed scaled by v, the vertical model's and the drive's once per parameter set (case
    ``first[k]`` of set ``k``; ``sets[s]`` the set of case ``s``, all 0 by default). A mode of a
    block above reaches the blocks below through (λ − A_V)⁻¹ and (λ − A_D)⁻¹.
    """
    n_w = mats.bogie.wheelsets
    fs, vs, ds = mats._slices()
    nf, nv, nd = mats.sizes
    count, n = a.shape[0], a.shape[1]
    if sets is None:
        sets, first = np.zeros(count, dtype=np.intp), np.zeros(1, dtype=np.intp)
    lam_f, vec_f, _, err_f = (x[sets] for x in _eig(a[first][:, fs[0], fs[0]] / speeds[first][:, None, None]))
    lam_v, vec_v, inv_v, err_v = (x[sets] for x in _eig(a[first][:, vs, vs]))
    lam_d, vec_d, inv_d, err_d = (x[sets] for x in _eig(a[first][:, ds[0], ds[0]]))
    lam = np.zeros((count, n), complex)
    err = np.zeros((count, n))
    vec = np.zeros((count, n, n), complex)
    f_cols = np.arange(n_w * nf)
    lam[:, f_cols] = speeds[:, None] * np.tile(lam_f, n_w)
    err[:, f_cols] = speeds[:, None] * np.tile(err_f, n_w)
    for i in range(n_w):
        vec[:, fs[i], fs[i]] = vec_f
    # vertical components of the filter modes: x_V = W (W⁻¹ A_VF x_F)/(λ − μ)
    forcing = a[:, vs, :n_w * nf] @ vec[:, :n_w * nf, :n_w * nf]                     # (S, nv, F modes)
    modal = (inv_v @ forcing) / (lam[:, None, f_cols] - lam_v[:, :, None])
    vec[:, vs, f_cols] = vec_v @ modal
    v_cols = np.arange(n_w * nf, n_w * nf + nv)
    lam[:, v_cols], err[:, v_cols] = lam_v, err_v
    vec[:, vs, v_cols] = vec_v
    d_cols = np.arange(n_w * nf + nv, n)
    lam[:, d_cols] = np.tile(lam_d, n_w)
    err[:, d_cols] = np.tile(err_d, n_w)
    upper = np.arange(n_w * nf + nv)
    for i in range(n_w):
        vec[:, ds[i], d_cols[i * nd:(i + 1) * nd]] = vec_d
        forcing = a[:, ds[i], :][:, :, upper] @ vec[:, upper][:, :, upper]             # (S, nd, upper modes)
        modal = (inv_d @ forcing) / (lam[:, None, upper] - lam_d[:, :, None])
        vec[:, ds[i], upper] = vec_d @ modal
    vec /= np.linalg.norm(vec, axis=1, keepdims=True)
    return lam, vec, err


def eigen_covariances(lam, vec, lam_error, b, c, delays):
    """Output covariances, derivative variances and error estimates by the eigenbasis formula.

    ``lam`` (S, n), ``vec`` (S, n, n) the eigendecomposition of A, ``lam_error`` (S, n) bounds
    of the eigenvalue errors, ``b`` (S, n, N) (input columns in order of increasing delay),
    ``c`` (S, r, n), ``delays`` (S, N) [s]. Returns (cov (S, r, r), dvar (S, r), estimate (S, r),
    ok (S,)): ``ok`` false where an eigenvalue lies within the stability margin or the
    decomposition is not finite.
    """
    ok = np.all(np.isfinite(lam), axis=1) & np.all(np.isfinite(vec), axis=(1, 2))
    ok &= np.max(lam.real, axis=1) < -STABILITY_RTOL * np.max(np.abs(lam), axis=1)
    vec = np.where(ok[:, None, None], vec, np.eye(vec.shape[1]))
    lam = np.where(ok[:, None], lam, -1.0)
    inv = _inverse(vec)  # a singular basis gives NaN: that case goes to the exact route
    ok &= np.all(np.isfinite(inv), axis=(1, 2))
    bt = inv @ b                                         # (S, n, N)
    n_w = b.shape[2]
    # lead_l = Σ_{k≤l} b̃_k e^{λ(τ_l − τ_k)};  trail_k = Σ_{l<k} b̃_l e^{λ(τ_k − τ_l)}
    lead = np.zeros_like(bt)
    trail = np.zeros_like(bt)
    for l in range(n_w):
        for k in range(l + 1):
            lead[:, :, l] += bt[:, :, k] * np.exp(lam * (delays[:, l] - delays[:, k])[:, None])
    for k in range(n_w):
        for l in range(k):
            trail[:, :, k] += bt[:, :, l] * np.exp(lam * (delays[:, k] - delays[:, l])[:, None])
    m = lead @ bt.conj().transpose(0, 2, 1) + bt @ trail.conj().transpose(0, 2, 1)
    denominator = lam[:, :, None] + lam.conj()[:, None, :]
    ptil = -m / denominator
    y = c @ vec
    yd = y * lam[:, None, :]
    cov = np.real(y @ ptil @ y.conj().transpose(0, 2, 1))
    dvar = np.real(np.einsum("sri,sij,srj->sr", yd, ptil, yd.conj()))
    # first-order error: rounding amplified by the basis' condition, and the eigenvalue errors
    kappa = np.linalg.norm(vec, axis=(1, 2)) * np.linalg.norm(inv, axis=(1, 2))
    weight = np.abs(ptil) * (4 * vec.shape[1] * _EPS * kappa[:, None, None]
                             + (lam_error[:, :, None] + lam_error[:, None, :]) / np.abs(denominator))
    ay = np.abs(y)
    var = np.diagonal(cov, axis1=1, axis2=2)
    with np.errstate(divide="ignore", invalid="ignore"):
        estimate = np.einsum("sri,sij,srj->sr", ay, weight, ay) / var
    estimate = np.where(np.isfinite(estimate), estimate, np.inf)
    return cov, dvar, estimate, ok


def bogie_covariances(scenario, speeds, bogie=None, *, outputs=None, drive=None, guard_rtol=GUARD_RTOL):
    r"""Exact covariances of a bogie's outputs at many speeds at once (the fast sweep route).

    The same quantities as :func:`~railstoch.covariance` of
    :func:`~railstoch.bogie_system` with ``delays=bogie_delays(bogie, v)`` at each speed
    (agreeing to 1e-8 or better, ``docs/derivation.md`` §8), from the model matrices built
    with a speed axis and one batched eigendecomposition. Speeds the accuracy guard refuses
    are solved by that exact route and flagged in ``exact``.

    Parameters
    ----------
    scenario : Scenario
        Vehicle (body share and primary suspension), track, irregularity, drive and adhesion.
    speeds : sequence of float
        Running speeds [m/s].
    bogie : Bogie, optional
        The scenario's own ``[bogie]`` by default.
    outputs : sequence of str, optional
        As :func:`~railstoch.bogie_system`; ``T_i``, ``M_i``, ``F_k_i``, ``z_f`` and
        ``phi`` by default.
    drive : control.StateSpace or BlockModel, optional
        A user's drive model (input ``T``, output ``M``) for every wheelset: fixed, or a
        :class:`~railstoch.BlockModel` at its defaults and the scenario's fields it follows
        (at each speed, for a parameter that follows ``"speed"``).
    guard_rtol : float
        Largest estimated relative error of a variance accepted from the batched route [-].

    Returns
    -------
    BogieCovariances

    Examples
    --------
    >>> from railstoch import Bogie, bogie_delays, bogie_system, covariance, default_scenario
    >>> sc, bo = default_scenario(), Bogie(2, 2.6, 3000.0, 2500.0, 1.2e6, 3.0e4)
    >>> fast = bogie_covariances(sc, [5.0, 25.0, 60.0], bo, outputs=["M_1", "M_2"])
    >>> one = covariance(bogie_system(sc, bo, 25.0, outputs=["M_2"]), delays=bogie_delays(bo, 25.0))
    >>> bool(abs(fast.std("M_2")[1] / one.std("M_2") - 1) < 1e-9)
    True
    """
    scenario_argument(scenario)
    if bogie is None:
        bogie = getattr(scenario, "bogie", None)
        if bogie is None:
            raise SignalError("the scenario has no [bogie] section; pass a Bogie")
    if not isinstance(bogie, Bogie):
        raise SignalError(f"`bogie` must be a railstoch Bogie, got {type(bogie).__name__}")
    speeds = np.array([check_speed("speed", v) for v in np.atleast_1d(np.asarray(speeds, float))])
    if isinstance(drive, BlockModel) and "speed" in drive.links().values():
        # a drive that follows the speed: one parameter set per speed
        mats, sets = BogieMatrices(scenario, bogie, drive, {"speed": speeds}), np.arange(speeds.size)
    else:
        mats, sets = BogieMatrices(scenario, bogie, drive), None
    outputs = tuple(default_outputs(bogie, mats.drive_outputs) if outputs is None else outputs)
    if not outputs:
        raise SignalError("no outputs requested")
    res = case_covariances(mats, speeds, outputs, lambda k: (scenario, bogie), sets=sets, guard_rtol=guard_rtol)
    return BogieCovariances(speeds, outputs, res.cov, res.dvar, res.estimate, res.exact, res.inaccurate)


@dataclasses.dataclass
class CaseCovariances:
    """The arrays of :func:`case_covariances`, one row per case."""

    cov: np.ndarray
    dvar: np.ndarray
    estimate: np.ndarray
    exact: np.ndarray
    inaccurate: np.ndarray
    unstable: np.ndarray
    max_real_eigenvalue: np.ndarray


def _middle_cases(sets, count):
    """For each parameter set, the middle one of its cases (in case order)."""
    order = np.argsort(sets, kind="stable")
    sizes = np.bincount(sets, minlength=count)
    starts = np.concatenate([[0], np.cumsum(sizes)[:-1]])
    return order[starts + sizes // 2]


def case_covariances(mats, speeds, outputs, case_model, *, sets=None, guard_rtol=GUARD_RTOL, flag_unstable=False):
    r"""Exact-delay covariances of the bogie's outputs for cases = (parameter set, speed) pairs.

    ``mats`` holds the K parameter sets (:class:`BogieMatrices`), ``sets`` (S,) the set of
    each case (all 0 by default), ``speeds`` (S,) [m/s]. One batched eigenbasis evaluation,
    guarded: a case whose error estimate exceeds ``guard_rtol``, whose eigenvalues come
    within the stability margin or whose result is not finite is solved again by the
    per-case exact route, :func:`~railstoch.bogie_system` and :func:`~railstoch.covariance`
    with :func:`~railstoch.bogie_delays`, on ``case_model(k)`` → ``(scenario, bogie)`` of its
    set, and flagged in ``exact``. With ``flag_unstable`` a case that is not asymptotically
    stable is flagged in ``unstable`` (NaN results) instead of raising
    :class:`~railstoch.StabilityError`.
    """
    count, r = speeds.size, len(outputs)
    sets = np.zeros(count, dtype=np.intp) if sets is None else np.asarray(sets, dtype=np.intp)
    cov = np.full((count, r, r), np.nan)
    dvar = np.full((count, r), np.nan)
    estimate = np.full((count, r), np.inf)
    exact = np.zeros(count, bool)
    inaccurate = np.zeros(count, bool)
    unstable = np.zeros(count, bool)
    max_re = np.full(count, np.nan)
    if count == 0:
        return CaseCovariances(cov, dvar, estimate, exact, inaccurate, unstable, max_re)
    a, b, c, d = mats.build(speeds, outputs, sets)
    # The states scaled once per parameter set: the balancing of its A at its middle speed.
    first = _middle_cases(sets, mats.sets)
    present = np.bincount(sets, minlength=mats.sets) > 0
    scale = np.ones((mats.sets, a.shape[1]))
    for k in np.flatnonzero(present):
        scale[k] = _state_scaling(a[first[k]])
    # Every copy of the filter and of the drive scaled as the first: block_eigenvectors decomposes
    # the first copy's block for all of them. (The copies' balancing can differ: the frame's
    # displacements are measured from a combination of the profiles that weighs them differently,
    # the middle wheelset of three not at all in the pitch.)
    fs, _, ds = mats._slices()
    for copies in (fs, ds):
        for block in copies[1:]:
            scale[:, block] = scale[:, copies[0]]
    scale = scale[sets]
    a = a / scale[:, :, None] * scale[:, None, :]
    b = b / scale[:, :, None]
    c = c * scale[:, None, :]
    # x_i/v [s], x_i = (i - 1) a of the case's own spacing
    delays = (np.arange(mats.bogie.wheelsets)[None, :] * mats.spacing[sets][:, None]) / speeds[:, None]
    lam, vec, lam_error = block_eigenvectors(mats, a, speeds, sets, first)
    with np.errstate(invalid="ignore"):
        max_re = np.max(lam.real, axis=1)
        magnitude = np.max(np.abs(lam), axis=1)
    cov, dvar, estimate, ok = eigen_covariances(lam, vec, lam_error, b, c, delays)
    if flag_unstable:
        # Clearly unstable, beyond the margin of the study engine by more than the eigenvalue's own
        # error bound: no exact solve. A marginal case goes to the exact route, which decides.
        with np.errstate(invalid="ignore"):
            unstable = np.max(lam.real - lam_error, axis=1) > STABILITY_RTOL * np.maximum(1.0, magnitude)
    # Direct white-noise paths: an output with D ≠ 0 is infinite; a derivative with C B ≠ 0 too.
    white = np.any(d != 0, axis=2)
    white_rate = np.any(np.abs(c @ b) > 0, axis=2) | white
    finite = ~white
    bad = ~ok | np.any(~(estimate <= guard_rtol) & finite, axis=1) | np.any(~np.isfinite(cov) & finite[:, :, None]
                                                                            & finite[:, None, :], axis=(1, 2))
    for s in np.flatnonzero(bad & ~unstable):
        v = float(speeds[s])
        scenario, bogie = case_model(int(sets[s]))
        try:
            with numerical_guard(f"the bogie model at {v:g} [m/s] by the exact route"):
                res = covariance(bogie_system(scenario, bogie, v, drive=mats.drive_system(int(sets[s])),
                                              outputs=list(outputs)),
                                 delays=bogie_delays(bogie, v))
        except AccuracyError:
            if not ok[s]:
                if not flag_unstable:
                    raise
                cov[s], dvar[s] = np.nan, np.nan  # no batched values to keep: none was computed
            inaccurate[s] = True
            continue
        except StabilityError:
            if not flag_unstable:
                raise
            unstable[s] = exact[s] = True  # the exact route decided it
            continue
        cov[s] = res.matrix
        dvar[s] = res.derivative_variance
        estimate[s] = [res.relative_error(name) for name in outputs]
        exact[s] = True
    fast = ~exact
    both = white[:, :, None] | white[:, None, :]
    cov = np.where(fast[:, None, None] & both, np.nan, cov)
    diag = np.arange(r)
    cov[:, diag, diag] = np.where(fast[:, None] & white, np.inf, cov[:, diag, diag])
    dvar = np.where(fast[:, None] & white_rate, np.inf, np.maximum(dvar, 0.0))
    estimate = np.where(fast[:, None] & white, 0.0, estimate)
    cov[:, diag, diag] = np.maximum(cov[:, diag, diag], 0.0)
    cov[unstable], dvar[unstable], estimate[unstable] = np.nan, np.nan, np.nan
    return CaseCovariances(cov, dvar, estimate, exact, inaccurate, unstable, max_re)
