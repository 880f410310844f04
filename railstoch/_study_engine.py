r"""The batched engine of the studies: σ of the cascade for arrays of cases.

The cascade w → track filter → vertical model → drive, each output a product of block
transfer functions whose variance is an H2 integral (the equation and its derivation are in
:mod:`railstoch.study` and ``docs/studies.md``): the block polynomials come from the mechanical
matrices of all cases at once (:mod:`railstoch._batched`), Åström's Routh-table recursion gives
the integral and decides stability, and the cases the batched route cannot serve go to the
per-case Lyapunov route.
"""

from __future__ import annotations

import collections
import copy
import functools
import math
import numbers
import warnings

import control as ct
import numpy as np

from . import _batched
from . import adhesion as adhesion_laws
from . import vertical as _vertical
from ._warnings import RailstochWarning
from ._errors import AccuracyError, ParameterError, SignalError, StabilityError
from ._study_fields import OUTPUT_UNITS, _base_values, case_scenario, mean_torque_and_factor, study_fields
from .mechanics import BlockModel, statespace_matrices
from .quantities import SIGNAL_UNITS, column_unit
from ._study_result import StudyResult
from .covariance import STABILITY_RTOL, covariance
from .loads import UNLOADING_SIGMAS, level
from .system import track_vehicle_system

__all__ = ["evaluate_chunk"]


#: Error estimate [-] (relative, of σ) above which a fast result is not used: the case
#: is solved again by the exact per-case route. The per-case solver is accurate to
#: ~2e-9 with Hertz contact over wide ranges (docs/studies.md), so beyond 1e-8 the exact
#: route is the better answer; below it the fast route is at least as good.
FAST_RTOL = 1e-8

#: Floor of every error estimate [-]: the rounding of the scaling, of the products of
#: the scaled factors and of Åström's recursion (n ≤ 13 steps), which the perturbed
#: evaluation sees only in part; measured against 40-digit references: ≤ 3e-13 on σ
#: with rigid contact, so 1e-12. Where the Routh rows cancel (close to the stability
#: boundary) the perturbed evaluation measures it.
RECURSION_RTOL = 1e-12

#: A coefficient of the scaled numerator at or above the denominator degree counts as
#: zero (no direct white-noise path, finite variance) when it is below this fraction of
#: the largest coefficient: products of rounded coefficients that cancel exactly in
#: exact arithmetic leave residues of a few ulp (1e-16) times the largest one.
DIRECT_TERM_RTOL = 1e-12


def _track_polynomials(spectrum):
    """Ascending ``(a1, b1)`` of the shaping filter at 1 m/s, read from its realisation,
    and its outputs; kept per spectrum (a spectrum is an immutable value)."""
    try:
        return _cached_track_polynomials(spectrum)
    except TypeError:  # an unhashable spectrum: built every time
        return _cached_track_polynomials.__wrapped__(spectrum)


@functools.lru_cache(maxsize=64)
def _cached_track_polynomials(spectrum):
    filt = spectrum.shaping_filter(1.0)
    a = np.asarray(filt.A, float)
    c = np.asarray(filt.C, float)
    a1 = np.concatenate([-a[-1, :], [1.0]])
    b1 = c[0].copy()
    a1.setflags(write=False)
    b1.setflags(write=False)
    return a1, b1, tuple(filt.output_labels)


def _powers(omega_ref, length):
    """The rows 1, ω_ref, ω_ref², … (``length``, N), each the previous one times ω_ref."""
    rows = np.empty((length, omega_ref.size))
    rows[0] = 1.0
    rows[1:] = omega_ref
    return np.cumprod(rows, axis=0)


def _scale(poly, powers):
    """Coefficients of p(ω_ref s̃) normalised to max |coefficient| 1, and the log factor.

    ``poly`` is (L, N), ascending coefficients per column; ``powers`` the rows of
    :func:`_powers` (at least L of them).
    """
    scaled = poly * powers[:poly.shape[0]]
    norm = np.max(np.abs(scaled), axis=0)
    norm = np.where(norm > 0, norm, 1.0)
    return scaled / norm, np.log(norm)


def _log_root_scale(poly):
    """log(|p_0/p_n|) and degree n, for the geometric mean of the root magnitudes."""
    with np.errstate(divide="ignore"):
        value = np.log(np.abs(poly[0])) - np.log(np.abs(poly[-1]))
    return value, poly.shape[0] - 1


def _numerator(num_parts, n):
    """The product of the numerator factors as n rows (ascending), whether it has a direct term
    (a coefficient of degree ≥ n above :data:`DIRECT_TERM_RTOL` of the largest), and whether a
    nonzero coefficient of degree ≥ n was left out (a rounding residue taken for zero)."""
    num = num_parts[0]
    for part in num_parts[1:]:
        num = _batched.polymul(num, part)
    if num.shape[0] > n:
        extra = np.max(np.abs(num[n:]), axis=0)
        direct = extra > DIRECT_TERM_RTOL * np.max(np.abs(num), axis=0)
        return num[:n], direct, extra > 0
    direct = np.zeros(num.shape[1], dtype=bool)
    return np.concatenate([num, np.zeros((n - num.shape[0], num.shape[1]))], axis=0), direct, direct


def _sigma_of(num_parts, den, log_gain, omega_ref, reverse_from=None, bound=False):
    """σ of the product of scaled polynomial factors over ``den`` (the product of the
    scaled denominators); ``inf`` for a direct term.

    σ, not σ², leaves the scaled integral: the gain is applied as ``exp(log_gain)``,
    so that σ of any representable size comes out without σ² under- or overflowing.
    The columns from ``reverse_from`` on are evaluated from the coefficient-reversed
    polynomials, :math:`I(b, a) = I(s^{n-1}b(1/s), s^n a(1/s))`.
    """
    n = den.shape[0] - 1
    num, direct, dropped = _numerator(num_parts, n)
    if reverse_from is not None:
        m = reverse_from
        num = np.concatenate([num[:, :m], num[::-1, m:]], axis=1)
        den = np.concatenate([den[:, :m], den[::-1, m:]], axis=1)
    out = _batched.h2_integral(num, den, bound=bound)
    integral, stable = out[0], out[1]
    with np.errstate(over="ignore", invalid="ignore"):
        sigma = np.sqrt(integral * omega_ref) * np.exp(log_gain)
    sigma = np.where(direct & stable, np.inf, sigma)
    if not bound:
        return sigma, stable
    # A residue taken for zero is no rounding the bound covers: no certificate there.
    return sigma, stable, np.where(dropped & ~direct, np.inf, out[2])


def _distinct(polys, inverse):
    """The distinct columns of the polynomials ``polys`` (taken together) and the index that
    spreads them back, composed with ``inverse`` (``None``: one column per combination)."""
    stacked = np.concatenate(polys, axis=0)
    distinct, back = np.unique(stacked, axis=1, return_inverse=True)
    back = back.ravel()
    rows = np.cumsum([0] + [q.shape[0] for q in polys])
    return [distinct[a:b] for a, b in zip(rows[:-1], rows[1:])], back if inverse is None else back[inverse]


def _second_pass_estimate(first, second, stable, stable_second):
    """The error estimate [-] of the first evaluation from the second (perturbed) one: the largest
    relative change of a σ, ``inf`` where the perturbation changes the stability verdict, plus
    :data:`RECURSION_RTOL`; NaN for the unstable cases."""
    error = np.zeros(len(stable))
    for key, one in first.items():
        two = second[key]
        both_inf = np.isinf(one) & np.isinf(two)
        with np.errstate(invalid="ignore", divide="ignore"):
            rel = np.abs(two - one) / np.abs(one)
        # 0/0 (an output that is identically zero in both) is exact; any other
        # non-finite ratio (a zero, NaN or a one-sided inf) is no estimate at all.
        rel = np.where(both_inf | ((one == 0) & (two == 0)), 0.0, rel)
        rel = np.where(np.isfinite(rel), rel, np.inf)
        error = np.maximum(error, rel)
    # A perturbation within the rounding bounds that changes the stability verdict:
    # the case is on the stability boundary as far as the fast route can tell.
    error = np.where(stable_second, error, np.inf)
    return np.where(stable, error + RECURSION_RTOL, np.nan)


#: Cases per parameter combination [-] from which the first evaluation is certified by its bound
#: (:meth:`_Engine._first_pass_bound`) and the second one runs only where it does not certify:
#: the bound's speed-independent factors (an enclosure on a frequency grid per block,
#: :func:`_batched.enclose`) cost ~35 µs per combination, the second evaluation ~0.2 µs per case
#: (measured on the built-in 9-state sweep): the bound pays from ~170 cases per combination on.
CERTIFY_CASES = 256

#: Whether the built-in Hertz-contact model gets the first-pass bound: its cofactor expansion
#: cancels terms of order k_H², exactly, which the bound cannot see, so that it certified 0.9 % of
#: the benchmark's Hertz cases and would only add its cost; off (the tests switch it on).
CERTIFY_HERTZ = False

#: The first pass of a chunk (:data:`BATCH` cases) that certifies less than this share of its cases
#: [-] leaves the bound out of the chunk's further passes, which then run both evaluations side
#: by side: where the block polynomials cancel (a stiff Hertz contact), the bound, which cannot
#: see that the cancellation is exact, certifies few cases and would only add its cost.
CERTIFY_SHARE = 0.5

#: The first-pass bound certifies a case where it is below FAST_RTOL / CERTIFY_SAFETY [-]. The bound
#: is an upper bound of the error of the polynomial route from the block matrices (M, K, S, B, C as
#: given); the factor 2 is a margin, not a derivation. It does not cover the difference between the
#: blocks and the rounded state-space realisation (A holds M⁻¹K) that the exact route solves: in
#: ordinary cases that is below 1e-13, but at extreme admissible parameters (eigenvalues spread over
#: 5e9) the realisation alone moved σ by 1.2e-6 while the polynomial route agreed with an independent
#: 30-digit frequency-domain reference from the block matrices to 5e-15 (docs/studies.md).
CERTIFY_SAFETY = 2.0


#: Laplace scaling of the second evaluation relative to the first [-]: not a power of 2,
#: so that the scaled coefficients, their products and every step of the Routh
#: recursion round differently from the first evaluation (a factor 4, as once used
#: here, scales every coefficient exactly and rounds almost identically).
SECOND_SCALING = 3.0


#: Fixed signs of the perturbation of the block-polynomial coefficients (the Thue–Morse
#: sequence: no period that could line up with the even/odd structure of the Routh
#: recursion). Their only job is to move the coefficients in a direction unrelated to
#: the physics.
_SIGNS = np.array([1.0 - 2.0 * (bin(j).count("1") % 2) for j in range(64)])


#: Relative size of the perturbation [-]: the deterministic rounding bound γ_m ≈ m·u
#: of a sum of products (m = FORMATION_OPS, u = 2⁻⁵³ the unit roundoff), applied to the
#: sum of the magnitudes of the terms. (The probabilistic bound √m·u was tried first:
#: with it, the actual error reached 0.55 of the estimate in 150 wide-range cases.)
PERTURBATION = _batched.FORMATION_OPS * np.finfo(float).eps / 2


def _perturbed(poly, bound, size=PERTURBATION):
    """``poly`` with each coefficient moved by its rounding bound, with fixed signs."""
    return poly + (size * _SIGNS[:poly.shape[0], None]) * bound


def _perturbation(block):
    """The relative perturbation [-] of a block's polynomials: :data:`PERTURBATION` for up to
    three coordinates, from :func:`railstoch._batched.formation_ops` beyond."""
    ops = _batched.formation_ops(block.mass.shape[-1])
    return PERTURBATION if ops == _batched.FORMATION_OPS else ops * np.finfo(float).eps / 2


#: The sections whose fields the built-in models may read (:func:`_batched.vertical_arrays`,
#: :func:`_batched.drive_arrays`): a superset of their parameters decides which cases share a block.
VERTICAL_SECTIONS = ("vehicle.", "track.")
DRIVE_SECTIONS = ("drive.", "adhesion.", "vehicle.wheel_radius")

#: The outputs of the track filter: the profile and its derivatives, ``s^p`` times it.
TRACK_POWERS = {"u": 0, "du": 1, "ddu": 2}
TRACK_UNITS = {name: SIGNAL_UNITS[name] for name in TRACK_POWERS}

#: At most this share of distinct parameter combinations in a pass for the block polynomials to
#: be formed once per combination [-]: above it, the gather costs more than it saves.
DISTINCT_SHARE = 0.5


def _checked_block(model, block, p, keys):
    """``block`` (the user's matrices of N cases), refused in one line where no exact route could take it:
    a non-finite entry, or a mass matrix that cannot be inverted (`state_matrices` inverts it)."""
    mass = block.mass
    bad = ~np.all(np.isfinite(np.concatenate([getattr(block, key).reshape(len(mass), -1)
                                              for key in _batched.MATRICES], axis=1)), axis=1)
    what = "has a non-finite matrix entry"
    if not bad.any():
        sv = np.linalg.svd(mass, compute_uv=False)
        bad = ~(sv[:, -1] > sv[:, 0] * mass.shape[-1] * np.finfo(float).eps)
        what = ("has a singular mass matrix (every coordinate needs its inertia; first-order dynamics "
                "take mass τ, damping 1)")
    if bad.any():
        i = int(np.argmax(bad))
        case = ", ".join(f"{field} = {np.broadcast_to(p[field], bad.shape)[i]:g}" for field in dict.fromkeys(keys)
                         if field in p and _numeric(np.broadcast_to(p[field], bad.shape)[i]))
        raise ParameterError(f"block {model.name!r} {what} at {case or 'its defaults'}")
    return block


def _numeric(value):
    """Whether a scenario field's value is a number (None, a name, a flag are not)."""
    return isinstance(value, numbers.Real) and not isinstance(value, bool)


#: The outputs of the built-in vertical model, which the built-in drive may take as inputs.
VERTICAL_SIGNALS = tuple(name for name, _ in _vertical.OUTPUTS)


def drive_depends_on_speed(scenario):
    """Whether the built-in drive changes with the speed (a speed-dependent adhesion law or
    creep relaxation); then its block polynomials are formed per case, not per combination."""
    return adhesion_laws.speed_dependent(scenario.adhesion)


class _Part:
    """One mechanical block of the cascade (``role`` "vertical" or "drive") for the engine.

    ``model`` is ``None`` (the built-in model of the scenario), a
    :class:`~railstoch.mechanics.BlockModel` or a fixed :class:`control.StateSpace`.
    ``keys`` are the study fields its matrices depend on (in the order of ``build``).
    """

    def __init__(self, role, model, scenario, hertz, base):
        self.role, self.model = role, model
        self.fixed = None
        if model is None:
            present = [name for name, value in base.items() if _numeric(value)]
            if role == "vertical":
                self.keys = tuple(name for name in present if name.startswith(VERTICAL_SECTIONS))
                self.build = lambda p, n: _batched.vertical_arrays(p, n, hertz)
            else:
                # A speed-dependent drive (adhesion law, creep relaxation) has the speed among
                # its keys: its polynomials are then formed per case.
                self.keys = tuple(name for name in present if name.startswith(DRIVE_SECTIONS)) + (
                    ("speed",) if drive_depends_on_speed(scenario) else ())
                adhesion = scenario.adhesion  # its law; the values of the cases come in p
                self.build = lambda p, n: _batched.drive_arrays(p, n, p.get("speed"), adhesion)
            # The signals of the built-in model, from the model function itself (one case at the
            # base values and the scenario's first speed).
            probe = self.build({**{name: value for name, value in base.items() if _numeric(value)},
                                "speed": float(scenario.speeds[0])}, 1)
            self.outputs, self.units = probe.outputs, probe.units
            produced = VERTICAL_SIGNALS if role == "drive" else TRACK_POWERS
            # the inputs the cascade drives (a further input, a motor-torque input say, is not driven)
            self.inputs = tuple(name for name in probe.inputs if name in produced)
        elif isinstance(model, BlockModel):
            links = model.links()
            for key, field in links.items():
                if field != "speed" and not _numeric(base.get(field)):
                    valid = ", ".join(name for name, value in base.items() if _numeric(value))
                    raise ParameterError(f"parameter `{key}` of block {model.name!r} follows {field!r}, which is "
                                         f"no study field of this scenario; valid fields: speed, {valid}")
            self.keys = tuple(links.get(key, f"{role}.{key}") for key in model.parameters)
            names = tuple(model.parameters)
            self.build = lambda p, n: _checked_block(
                model, _batched._block(model.matrices({k: p[f] for k, f in zip(names, self.keys)}), n), p, self.keys)
            self.outputs, self.units, self.inputs = model.outputs, model.output_units, model.inputs
        elif isinstance(model, ct.StateSpace):
            if not model.isctime():
                raise SignalError(f"the {role} block {model.name!r} must be continuous-time")
            data = statespace_matrices(model, units=SIGNAL_UNITS)
            self.keys = ()
            self.fixed = _batched._block(data, 1)
            self.outputs, self.units, self.inputs = data["outputs"], data["units"], data["inputs"]
        else:
            raise SignalError(f"`{role}` must be a railstoch.BlockModel or a control.StateSpace, got {model!r}")
        self.outputs, self.units = tuple(self.outputs), tuple(self.units)
        self.unit_of = dict(zip(self.outputs, self.units))
        self.memo = None

    def statespace(self, scenario, case):
        """The block of one case as a ``StateSpace`` for the exact route (None: built-in)."""
        if self.model is None or isinstance(self.model, ct.StateSpace):
            return self.model
        values = {key: case[field] for key, field in zip(self.model.parameters, self.keys) if field in case}
        return self.model.statespace(scenario, **values)

    def arrays(self, p, n):
        """``(block, inverse, key)``: the block for the distinct parameter combinations of the
        cases, the index of each case's combination (``None``: one per case) and the key of
        the combinations' values for the memo (``None``: not kept)."""
        if self.fixed is not None:
            return self.fixed, np.zeros(n, dtype=np.intp), ("fixed",)
        if n > 1:
            change = np.zeros(n - 1, dtype=bool)
            for name in self.keys:
                a = p[name]
                if a.strides[0]:  # a broadcast base value (stride 0) is the same in every case
                    change |= a[1:] != a[:-1]
            # A grid repeats each combination over consecutive speeds: one block per run of them.
            if np.count_nonzero(change) + 1 <= DISTINCT_SHARE * n:
                first = np.flatnonzero(np.concatenate([[True], change]))
                inverse = np.cumsum(np.concatenate([[0], change]))
                key = np.stack([p[name][first] for name in self.keys], axis=1).tobytes()
                memo = self.memo  # read once: threads of one process may share the engine
                if memo is not None and memo[0] == key:
                    return memo[1], inverse, key
                # (the speed goes along, that of the first case of each run, for a model function
                # that reads it; one whose matrices depend on it has it among its keys)
                sub = {name: p[name][first] for name in self.keys + ("speed",) if name in p}
                return self.build(sub, len(first)), inverse, key
        key = np.stack([p[name] for name in self.keys], axis=1).tobytes() if n == 1 else None
        memo = self.memo
        if key is not None and memo is not None and memo[0] == key:
            return memo[1], None, key
        return self.build(p, n), None, key

    def polynomials(self, block, key, input_polys, outputs, guard):
        """Block polynomials ``(den, {y: [num per input]}, den_abs, nums_abs)``; ``input_polys``
        gives, per input, either the power ``p`` of ``s^p x`` or ``None`` (the input is a
        signal of its own, a numerator per input is returned). ``key`` identifies the
        parameter combinations: the last block's polynomials are reused for the same key
        (``evaluate`` called again on the same parameters, speeds aside)."""
        memo = self.memo
        if key is not None and memo is not None and memo[0] == key and memo[2] == guard:
            return memo[3]
        # The inputs the cascade drives, by name: a further input of a built-in block (one that
        # no block of the cascade produces, such as a motor-torque ripple) is not driven here.
        columns = [block.inputs.index(name) for name in self.inputs]
        if all(x is not None for x in input_polys):
            out = _transfer(block.subset_inputs(columns), tuple(input_polys), outputs, guard)
            result = (out[0], {y: [q] for y, q in out[1].items()}, out[2], {y: [q] for y, q in out[3].items()})
        else:
            den = den_abs = None
            nums = {y: [] for y in outputs}
            nums_abs = {y: [] for y in outputs}
            for j in columns:
                one = block.subset_inputs([j])
                d, q, d_abs, q_abs = _transfer(one, (0,), outputs, guard)
                den, den_abs = d, d_abs
                for y in outputs:
                    nums[y].append(q[y])
                    nums_abs[y].append(q_abs[y])
            result = (den, nums, den_abs, nums_abs)
        if key is not None:
            self.memo = (key, block, guard, result)
        return result


def _transfer(block, powers, outputs, guard):
    if guard:
        return _batched.block_transfer(block, powers, outputs, bounds=True)
    den, nums = _batched.block_transfer(block, powers, outputs)
    return den, nums, np.zeros_like(den), {y: np.zeros_like(q) for y, q in nums.items()}


def _spread(poly, inverse):
    return poly if inverse is None else poly[:, inverse]


#: A block of at most this many cases (the distinct combinations of a chunk, or a fixed block)
#: has the extremes of its eigenvalues computed for all its cases at once, and kept [-].
EIGEN_CACHE_CASES = 256


#: Engines by the structure of the model (the spectrum, which optional fields are set, the
#: outputs, the user's blocks), at most :data:`ENGINE_CACHE` of them: a call of :func:`evaluate`
#: on a scenario of a structure seen before reuses its checks, the track filter's polynomials
#: and the last block polynomials (kept with the parameter values they belong to), so that it
#: has no fixed cost of milliseconds.
_ENGINES = collections.OrderedDict()
ENGINE_CACHE = 32


def engine_for(scenario, outputs, derivative_outputs, *, vertical=None, drive=None):
    """The :class:`_Engine` of a scenario and outputs: the cached one of its structure, with the
    scenario's own values (a shallow copy; the blocks and their memos are shared)."""
    base = _base_values(scenario, vertical=vertical, drive=drive)
    if drive is not None and (message := adhesion_laws.replaced_law_message(scenario.adhesion)):
        warnings.warn(message, RailstochWarning, stacklevel=4)
    key = (scenario.irregularity, tuple((name, value) for name, value in base.items() if not _numeric(value)),
           drive_depends_on_speed(scenario), adhesion_laws.law_name(scenario.adhesion),
           tuple(outputs), tuple(derivative_outputs), id(vertical), id(drive))
    try:
        engine = _ENGINES.get(key)
    except TypeError:  # an unhashable spectrum: no cache
        return _Engine(scenario, outputs, derivative_outputs, vertical=vertical, drive=drive)
    if engine is None or engine.vertical.model is not vertical or engine.drive.model is not drive:
        engine = _Engine(scenario, outputs, derivative_outputs, vertical=vertical, drive=drive)
        _ENGINES[key] = engine
        while len(_ENGINES) > ENGINE_CACHE:
            _ENGINES.popitem(last=False)
        return engine
    _ENGINES.move_to_end(key)
    if engine.scenario is scenario:
        return engine
    view = copy.copy(engine)
    view.scenario, view.base = scenario, base
    return view


class _Engine:
    """The structure of a scenario's model, fixed once; evaluates batches of cases."""

    def __init__(self, scenario, outputs, derivative_outputs, *, guard=True, vertical=None, drive=None):
        self.scenario = scenario
        # guard=False (benchmarks only) skips the rounding bounds: the second evaluation
        # then differs from the first by its scaling alone, as before the error estimate.
        self.guard = guard
        self.hertz = scenario.track.contact_stiffness is not None
        self.outputs = tuple(outputs)
        self.derivative_outputs = tuple(derivative_outputs)
        self.base = _base_values(scenario, vertical=vertical, drive=drive)
        self.fields = study_fields(scenario, vertical=vertical, drive=drive)
        self.vertical = _Part("vertical", vertical, scenario, self.hertz, self.base)
        self.drive = _Part("drive", drive, scenario, self.hertz, self.base)
        self.a1, self.b1, self.track_outputs = _track_polynomials(scenario.irregularity)
        wanted = list(dict.fromkeys(self.outputs + self.derivative_outputs + ("M",)))
        self.units = {y: TRACK_UNITS[y] for y in self.track_outputs if y in TRACK_UNITS}
        for part in (self.vertical, self.drive):
            for y, unit in part.unit_of.items():
                if y in self.units:
                    raise SignalError(f"signal {y!r} is produced by two blocks of the cascade")
                self.units[y] = unit
        for name in wanted:
            if name not in self.units:
                known = OUTPUT_UNITS if vertical is None and drive is None else self.units
                raise SignalError(f"no output {name!r}; outputs are {', '.join(known)}")
        if vertical is None and (not self.hertz and "ddu" not in self.track_outputs or any(
                y in TRACK_POWERS and y not in self.track_outputs for y in wanted)):
            # The signal contract is broken (rigid contact needs `ddu`): the exact build
            # raises the core's SignalError with its explanation.
            track_vehicle_system(scenario, scenario.speeds[0], outputs=[y for y in wanted if y in OUTPUT_UNITS])
            raise SignalError(f"the track filter of {scenario.irregularity.name!r} lacks an output of {wanted}")
        for name in self.vertical.inputs:
            if name not in TRACK_POWERS or name not in self.track_outputs:
                raise SignalError(f"input {name!r} of the vertical block is not an output of the track filter "
                                  f"({', '.join(self.track_outputs)})")
        for name in self.drive.inputs:
            if name not in self.vertical.outputs:
                raise SignalError(f"input {name!r} of the drive block is not an output of the vertical block "
                                  f"({', '.join(self.vertical.outputs)})")
        self.track_poles = np.roots(self.a1[::-1])
        self.wanted = wanted
        self.vertical_wanted = [y for y in wanted if y in self.vertical.outputs]
        self.drive_wanted = [y for y in wanted if y in self.drive.outputs]
        if self.drive_wanted:
            self.vertical_wanted += [y for y in self.drive.inputs if y not in self.vertical_wanted]

    def parameters(self, cases, n):
        p = {}
        for name, value in self.base.items():
            if name in cases:
                p[name] = cases[name]
            elif _numeric(value):  # (a field that names a choice, a law say, is structure, not a value)
                p[name] = np.broadcast_to(float(value), (n,))  # read only: the model functions compute
        p["speed"] = cases["speed"]
        return p

    def prepare(self, cases):
        """The block polynomials of the distinct parameter combinations of ``cases``.

        Everything but the track filter is independent of the speed, so a grid, which
        repeats each combination over consecutive speeds, needs the blocks, their
        polynomials and the products of the vertical and drive polynomials once per
        combination (or once, for a fixed block). Returns ``None`` where the cases are
        mostly distinct (then each pass of :data:`BATCH` cases forms its own).
        """
        n = len(cases["speed"])
        p = self.parameters(cases, n)
        keys = tuple(dict.fromkeys(self.vertical.keys + self.drive.keys))
        if n > 1 and keys:
            change = np.zeros(n - 1, dtype=bool)
            for key in keys:
                if key in cases:  # the other fields are the base scenario's, the same in every case
                    change |= cases[key][1:] != cases[key][:-1]
            if np.count_nonzero(change) + 1 > DISTINCT_SHARE * n:
                return None
            first = np.flatnonzero(np.concatenate([[True], change]))
            inverse = np.cumsum(np.concatenate([[0], change]))
        elif keys:
            first, inverse = np.zeros(1, dtype=np.intp), np.zeros(1, dtype=np.intp)
        else:
            first, inverse = np.zeros(1, dtype=np.intp), np.zeros(n, dtype=np.intp)
        sub = {name: a[first] for name, a in p.items()}
        certify = (self.guard and len(first) * CERTIFY_CASES <= n
                   and (CERTIFY_HERTZ or not (self.hertz and self.vertical.model is None)))
        return self._blocks(sub, len(first), certify), inverse

    def _blocks(self, p, n, certify=False):
        """Block arrays and the per-combination polynomials of the cases ``p`` (``n`` of them)."""
        vert, vinv, vkey = self.vertical.arrays(p, n)
        drv, dinv, dkey = self.drive.arrays(p, n)
        vpowers = tuple(TRACK_POWERS[name] for name in self.vertical.inputs)
        dv, nv, dv_abs, nv_abs = self.vertical.polynomials(vert, vkey, vpowers, self.vertical_wanted, self.guard)
        dd, nd, dd_abs, nd_abs = self.drive.polynomials(drv, dkey, (None,) * len(self.drive.inputs),
                                                        self.drive_wanted or [self.drive.outputs[0]], self.guard)
        raw = dv, dv_abs, dd, dd_abs, nv_abs, nd_abs  # of the distinct blocks
        dv, dv_abs = _spread(dv, vinv), _spread(dv_abs, vinv)
        dd, dd_abs = _spread(dd, dinv), _spread(dd_abs, dinv)
        nv = {y: _spread(q[0], vinv) for y, q in nv.items()}
        nv_abs = {y: _spread(q[0], vinv) for y, q in nv_abs.items()}
        nd = {y: [_spread(q, dinv) for q in qs] for y, qs in nd.items()}
        nd_abs = {y: [_spread(q, dinv) for q in qs] for y, qs in nd_abs.items()}
        # The second evaluation: every block polynomial moved by its rounding bound,
        # with fixed signs (see _perturbed); the change of σ estimates the error.
        passes = []
        sizes = _perturbation(vert), _perturbation(drv)
        for perturb in (False, True):
            def move(poly, bound, size):
                return _perturbed(poly, bound, size) if perturb else poly
            dv_p, dd_p = move(dv, dv_abs, sizes[0]), move(dd, dd_abs, sizes[1])
            nv_p = {y: move(q, nv_abs[y], sizes[0]) for y, q in nv.items()}
            # Speed-independent products, formed once per combination: the denominator of the
            # drive outputs and, for each, the numerator through all the drive's inputs.
            dens = {"vertical": dv_p, "drive": _batched.polymul(dv_p, dd_p)}
            nums = {y: q for y, q in nv_p.items() if y in self.vertical_wanted}
            for y, qs in nd.items():
                if y in self.drive_wanted:
                    total = None
                    for x, q, a in zip(self.drive.inputs, qs, nd_abs[y]):
                        term = _batched.polymul(nv_p[x], move(q, a, sizes[1]))
                        total = term if total is None else _batched._polyadd(total, term)
                    nums[y] = total
            passes.append((dens, nums))
        out = {"vert": vert, "vinv": vinv, "drv": drv, "dinv": dinv, "passes": passes,
               "in_range": (_batched.in_float_range(vert), _batched.in_float_range(drv))}
        if certify:
            out["ratios"] = self._ratios(raw, vinv, dinv, sizes)
        return out

    def _ratios(self, raw, vinv, dinv, sizes):
        r"""Per parameter combination, the speed-independent factors of the first-pass bound
        (docs/studies.md, "The first-pass bound"): for each level's denominator
        :math:`Δ`, ``(γ, S)`` with :math:`|Δ^*(iω) - Δ(iω)| \le γ S |Δ(iω)|` for every ω,
        and for each wanted output, ``(γ, S)`` with :math:`|N^* - N| \le γ \bar N`
        coefficient by coefficient and :math:`S \ge \sup_ω \bar N(ω)/|Δ(iω)|` (Δ of the
        output's level). The enclosures are formed once per distinct block on one frequency
        grid (:func:`railstoch._batched.enclose`) and combined per combination
        (:func:`railstoch._batched.sup_ratio`)."""
        gv, gd = sizes
        u = _batched._U1
        dv, dv_abs, dd, dd_abs, nv_abs, nd_abs = raw
        grid = _batched.frequency_grid(dv, dd)
        vertical_names = list(dict.fromkeys(
            [x for x in self.drive.inputs if self.drive_wanted] + [y for y in self.wanted if y in self.vertical.outputs]))
        drive_names = [(y, j) for y in self.drive_wanted for j in range(len(self.drive.inputs))]

        (dv, dv_abs, *vertical_bars), vinv = _distinct([dv, dv_abs] + [nv_abs[x][0] for x in vertical_names], vinv)
        ratios_v = _batched.block_ratios(*_batched.enclose([dv_abs] + vertical_bars, dv, grid))
        bar_v, up_v = (ratios_v[0], vinv), {x: (q, vinv) for x, q in zip(vertical_names, ratios_v[1:])}
        (dd, dd_abs, *drive_bars), dinv = _distinct([dd, dd_abs] + [nd_abs[y][j] for y, j in drive_names], dinv)
        ratios_d = _batched.block_ratios(*_batched.enclose([dd_abs] + drive_bars, dd, grid))
        bar_d, up_d = (ratios_d[0], dinv), {key: (q, dinv) for key, q in zip(drive_names, ratios_d[1:])}
        length = 2 * (dv.shape[0] + dd.shape[0])  # the rounding of the product Δ_v Δ_d
        out = {"levels": {"vertical": (gv, _batched.sup_ratio([[bar_v]])),
                          "drive": (gv + gd + gv * gd + length * u, _batched.sup_ratio([[bar_v, bar_d]]))},
               "numerators": {}}
        for y in self.wanted:
            if y in self.track_outputs:
                continue
            if y in self.drive.outputs:
                # N̄_y = Σ_x N̄_{v,x} N̄_{d,y,x} over Δ_v Δ_d
                terms = [[up_v[x], up_d[(y, j)]] for j, x in enumerate(self.drive.inputs)]
                length = max(nv_abs[x][0].shape[0] for x in self.drive.inputs) + max(q.shape[0] for q in nd_abs[y])
                gamma = gv + gd + gv * gd + 2 * (length + len(self.drive.inputs)) * u
                out["numerators"][y] = (gamma, _batched.sup_ratio(terms))
            else:
                out["numerators"][y] = (gv, _batched.sup_ratio([[up_v[y]]]))
        return out

    def track_norm(self, power):
        r"""An upper bound of :math:`\sqrt{T_p}`, :math:`T_p = \frac{1}{2π}\int |H_1(iω)|^2 ω^{2p} dω`
        [m²/s^{2p+1}·s^{2p}…] (the track filter at 1 m/s), so that :math:`\|H_v s^p\|_2 = v^p
        \sqrt{T_p}`; ``inf`` where the integral diverges."""
        cache = self.__dict__.setdefault("_track_norms", {})
        if power not in cache:
            num = np.concatenate([np.zeros(power), self.b1])
            n = len(self.a1) - 1
            if num.shape[0] > n:
                value = math.inf if np.any(num[n:] != 0) else None
                num = num[:n]
            else:
                value = None
                num = np.concatenate([num, np.zeros(n - num.shape[0])])
            if value is None:
                integral, stable, relative = _batched.h2_integral(num[:, None], self.a1[:, None], bound=True)
                value = math.sqrt(integral[0]) * (1 + relative[0]) * (1 + 1e-12) if stable[0] else math.inf
            cache[power] = value
        return cache[power]

    def track_ratios(self):
        r"""``(K_a, K_b)``: bounds of :math:`\sup_ω \sum_j|a_{1,j}|ω^j/|a_1(iω)|` and of the same for
        :math:`b_1`, the track filter's share of the first-pass bound (speed-independent)."""
        if getattr(self, "_track_ratios", None) is None:
            self._track_ratios = tuple(float(_batched.ratio_bound(np.abs(q)[:, None], q[:, None])[0])
                                       for q in (self.a1, self.b1))
        return self._track_ratios

    def run(self, cases, prepared=None):
        n = len(cases["speed"])
        v = cases["speed"]
        if prepared is None:
            blocks = self._blocks(self.parameters(cases, n), n)
            index = None
        else:
            blocks, index = prepared
        def spread(pass_, columns=None):
            at = index if columns is None else (columns if index is None else index[columns])
            return ({key: _spread(q, at) for key, q in pass_[0].items()},
                    {y: _spread(q, at) for y, q in pass_[1].items()})

        ratios = blocks.get("ratios")
        if ratios is not None and blocks.get("certified_share", 1.0) < CERTIFY_SHARE:
            ratios = None  # the bound certified too few cases of the chunk's first pass to pay
        # (the second evaluation's polynomials are spread to the cases only where it runs)
        passes = [spread(blocks["passes"][0]), spread(blocks["passes"][1]) if ratios is None else None]
        vpow = (1.0 / v)[None, :] ** np.arange(len(self.a1))[:, None]
        at = self.a1[:, None] * vpow
        bt = self.b1[:, None] * vpow[:len(self.b1)]

        logs = [_log_root_scale(q) for q in (at, passes[0][0]["drive"])]
        log_ref = sum(x for x, _ in logs) / sum(d for _, d in logs)
        omega_0 = np.exp(np.where(np.isfinite(log_ref), log_ref, 0.0))
        log_v = np.log(v)
        d1, n1 = passes[0]
        if ratios is None:
            d2, n2 = passes[1]
            # Both evaluations side by side: the N cases, then the same N cases again for the
            # second evaluation (perturbed, scaled by SECOND_SCALING, recursion reversed), so
            # that every operation below runs once, on 2N columns.
            dens_p = {key: np.concatenate([d1[key], d2[key]], axis=1) for key in d1}
            nums_p = {y: np.concatenate([n1[y], n2[y]], axis=1) for y in n1}
            result, stable_now, _ = self._pass(
                dens_p, nums_p, np.concatenate([at, at], axis=1), np.concatenate([bt, bt], axis=1),
                np.concatenate([log_v, log_v]), np.concatenate([omega_0, omega_0 * SECOND_SCALING]), n)
            first = {key: q[:n] for key, q in result.items()}
            second = {key: q[n:] for key, q in result.items()}
            stable, stable_second = stable_now[:n], stable_now[n:]
            error = _second_pass_estimate(first, second, stable, stable_second)
        else:
            # The first evaluation with its bound; the second only for the cases it does not certify.
            first, stable, bounds = self._pass(d1, n1, at, bt, log_v, omega_0, None, bound=True)
            bound = self._first_pass_bound(first, bounds, ratios, index, v)
            error = np.where(stable, bound, np.nan)
            rest = np.flatnonzero(stable & ~(bound <= FAST_RTOL / CERTIFY_SAFETY))
            if "certified_share" not in blocks:
                blocks["certified_share"] = 1 - rest.size / n
            if rest.size:
                d2, n2 = spread(blocks["passes"][1], rest)
                second, stable_second, _ = self._pass(d2, n2, at[:, rest], bt[:, rest], log_v[rest],
                                                      omega_0[rest] * SECOND_SCALING, 0)
                error[rest] = _second_pass_estimate({key: q[rest] for key, q in first.items()}, second,
                                                    stable[rest], stable_second)
        if index is None:
            blocks_of = ((blocks["vert"], blocks["vinv"]), (blocks["drv"], blocks["dinv"]))
        else:  # the cases' combinations, through the chunk's index
            blocks_of = tuple((blocks[b], index if blocks[i] is None else blocks[i][index])
                              for b, i in (("vert", "vinv"), ("drv", "dinv")))
        # A block outside the float range of relative roundings (_batched.in_float_range): neither
        # the bound nor the perturbed evaluation sees an underflowed term, so the exact route decides.
        for ok, (_, at) in zip(blocks["in_range"], blocks_of):
            if not ok.all():
                ok = ok[at] if at is not None else ok if ok.size == error.size else np.repeat(ok[:1], error.size)
                error = np.where(ok, error, np.inf)
        trusted = stable & (error <= FAST_RTOL)
        return first, stable, trusted, error, (v,) + blocks_of

    def _pass(self, dens_p, nums_p, at, bt, log_v, omega_ref, reverse_from, bound=False):
        """σ of the wanted outputs (and their derivatives) for the columns of ``dens_p``/``nums_p``
        (the block polynomials), ``at``/``bt`` (the track filter's at each column's speed) and
        ``omega_ref`` (the Laplace scaling); the columns from ``reverse_from`` on are evaluated
        from the reversed polynomials. Returns ``(sigmas, stable, bounds)``; with ``bound=True``
        ``bounds`` has, per output, ``(level, δ_recursion, Σ|log|, length of the denominator,
        power of s)``: the running bound of the recursion and the size of the logarithms of
        the gain."""
        m = at.shape[1]
        lengths = [at.shape[0], bt.shape[0], dens_p["drive"].shape[0]] + [q.shape[0] for q in nums_p.values()]
        powers = _powers(omega_ref, max(lengths))
        at_s, lat = _scale(at, powers)
        bt_s, lbt = _scale(bt, powers)
        # The denominators of the three levels, shared by their outputs.
        den_of = {"track": (at_s, 0.0)}
        for name in ("vertical", "drive"):
            if name == "vertical" and not any(y in self.vertical.outputs for y in self.wanted):
                continue
            q, lq = _scale(dens_p[name], powers)
            den_of[name] = (_batched.polymul(at_s, q), lq)
        result = {}
        bounds = {}
        stable_now = None
        log_omega = np.log(omega_ref)
        for y in self.wanted:
            for deriv in (False, True):
                if deriv and y not in self.derivative_outputs:
                    continue
                nums = [bt_s]
                log_gain = lbt - lat - 0.5 * log_v
                name = ("track" if y in self.track_outputs else "vertical" if y in self.vertical.outputs
                        else "drive")
                den, lden = den_of[name]
                log_gain = log_gain - lden
                if bound:
                    logs = np.abs(lbt) + np.abs(lat) + 0.5 * np.abs(log_v) + np.abs(lden)
                power = TRACK_POWERS.get(y, 0) if y in self.track_outputs else 0
                if power or deriv:
                    power += int(deriv)
                    shift = np.zeros((power + 1, m))
                    shift[power] = 1.0
                    nums.append(shift)
                    log_gain = log_gain + power * log_omega
                    if bound:
                        logs = logs + power * np.abs(log_omega)
                if y in nums_p:
                    q, lq = _scale(nums_p[y], powers)
                    nums.append(q)
                    log_gain = log_gain + lq
                    if bound:
                        logs = logs + np.abs(lq)
                out = _sigma_of(nums, den, log_gain, omega_ref, reverse_from=reverse_from, bound=bound)
                result[(y, deriv)] = out[0]
                if bound:
                    bounds[(y, deriv)] = (name, out[2], logs, den.shape[0], power)
                if y == "M" and not deriv:
                    stable_now = out[1]
        return result, stable_now, bounds

    def _first_pass_bound(self, sigmas, bounds, ratios, index, v):
        """The bound [-] of the relative error of every σ of the first evaluation (the largest over
        the outputs), from the per-combination factors ``ratios`` (spread to the cases by
        ``index``), the track filter's norms and the running bounds of the recursion; its
        derivation is in docs/studies.md, "The first-pass bound"."""
        k_a, k_b = self.track_ratios()
        u = _batched._U1
        lt = max(len(self.a1), len(self.b1))
        worst = None
        for key, sigma in sigmas.items():
            name, recursion, logs, length = bounds[key][:4]
            g_den, s_den = ratios["levels"].get(name, (0.0, 1.0))
            if name != "track":
                s_den = _spread(s_den[None, :], index)[0]
            # ρ: the coefficient-wise rounding of the evaluation at a speed, relative to the
            # magnitudes: the track filter's coefficients (1/v and its powers), the powers of
            # ω_ref, the scaling, the products, and the Routh recursion's backward error 1.01 n u.
            rho = (3 * lt + 3 * length + 12) * u
            gain = u * (3 * logs + 4)  # the logarithms of the gain and exp, sqrt
            with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
                # |Ã(iω) − A*(iω)| ≤ e |A(iω)|: the block denominators' formation, the evaluation.
                e = g_den * s_den + rho * k_a * s_den * (1 + g_den)
                f = (1 + e) / (1 - e)
                slack = (1 + recursion) * (1 + gain)
                if key[0] in ratios["numerators"]:
                    # ‖(B̂ − B*)/Ã‖ ≤ (γ_N + ρ K_b) S v^p √T_p / (1 − e): the numerator's formation
                    # and evaluation, against the track's own ‖H_v s^p‖ = v^p √T_p.
                    g_num, s_num = ratios["numerators"][key[0]]
                    s_num = _spread(s_num[None, :], index)[0]
                    track = self.track_norm(bounds[key][4]) * v ** bounds[key][4]
                    r = (g_num + rho * k_b * (1 + g_num)) * s_num * track / (1 - e) * slack / sigma
                else:  # a track output: B = b_1 s^p, rounded relatively
                    r = rho * k_b
                high = f * (1 + r) / ((1 - recursion) * (1 - gain))
                low = (1 - r) / (f * slack)
                total = np.maximum(high - 1, 1 / low - 1)
            total = np.where((e < 1) & (low > 0), total, np.inf)
            # An output without a white-noise path reported as such (inf), or identically zero:
            # nothing to bound, as in the second-pass estimate.
            total = np.where(np.isinf(sigma) | (sigma == 0), 0.0, total)
            total = np.where(np.isnan(total), np.inf, total)
            worst = total if worst is None else np.maximum(worst, total)
        return worst
    def max_real_eigenvalue(self, v, vert, drive, index):
        """Largest Re λ [1/s] of the interconnected system for the cases ``index``."""
        if index.size == 0:
            return np.empty(0), np.empty(0)
        # The track filter's poles are v times those at 1 m/s (v > 0 keeps their order).
        speeds = v[index]
        parts = [(speeds * self.track_poles.real.max(), speeds * np.abs(self.track_poles).max())]
        for block, inverse in (vert, drive):
            # A sweep repeats each block for every speed (only the track filter depends on
            # it): the eigenvalues of the distinct mechanical systems only, then spread out.
            ids = index if inverse is None else inverse[index]
            cached = getattr(block, "eigenvalue_extremes", None)
            if cached is None and block.mass.shape[0] <= EIGEN_CACHE_CASES:
                # A chunk's or a fixed block: few combinations, the eigenvalues of all of them once.
                eig = np.linalg.eigvals(_batched.block_statespace(block)[0])
                cached = block.eigenvalue_extremes = (eig.real.max(axis=1), np.abs(eig).max(axis=1))
            if cached is not None:
                parts.append((cached[0][ids], cached[1][ids]))
                continue
            first, spread = np.unique(ids, return_inverse=True)
            eig = np.linalg.eigvals(_batched.block_statespace(block.subset(first))[0])
            parts.append((eig.real.max(axis=1)[spread.ravel()], np.abs(eig).max(axis=1)[spread.ravel()]))
        return (np.max([re for re, _ in parts], axis=0), np.max([mag for _, mag in parts], axis=0))

    def exact_case(self, case):
        """σ² of the outputs of one case by the core solver (see :func:`_exact_case`)."""
        fields = {k: x for k, x in case.items() if k == "speed" or k.split(".")[0] in _SCENARIO_SECTIONS
                  and not (self.drive.model is not None and k.startswith("drive."))
                  and not (self.vertical.model is not None and k.startswith("vertical."))}
        sc = case_scenario(self.scenario, fields)
        return _exact_case(sc, case, self.wanted, self.derivative_outputs,
                           vertical=self.vertical.statespace(sc, case), drive=self.drive.statespace(sc, case))


_SCENARIO_SECTIONS = ("vehicle", "track", "drive", "adhesion")


def _exact_case(scenario, case, wanted, derivative_outputs, *, vertical=None, drive=None):
    """σ² of the outputs of one case by the core solver, or None if it is unstable.

    ``scenario`` is the case's own (:func:`case_scenario`); ``vertical`` and ``drive`` the
    case's user blocks (``None``: the built-in models)."""
    system = track_vehicle_system(scenario, case["speed"], outputs=wanted, vertical=vertical, drive=drive)
    try:
        cov = covariance(system)
    except StabilityError:
        return None
    out = {(y, False): cov.variance(y) for y in wanted}
    for y in derivative_outputs:
        value = float(cov.derivative_variance[cov.outputs.index(y)])
        if math.isnan(value):
            cov.derivative_std(y)  # raises AccuracyError: the derivative misses its accuracy
        out[(y, True)] = value
    return out


#: Cases per vectorised pass [-]: about forty rows of this length are live at once, so
#: 4096 keeps them in the level-2 cache (measured: 1.5x the rate of passes of 1e5 cases).
BATCH = 4096


def _evaluate_arrays(engine, arrays, k, margins=False):
    # Extreme parameters (a user's stiffness of 1e200 [N m/rad]) over- or underflow intermediates:
    # their non-finite results send the case to the exact route or to a one-line error, without a
    # RuntimeWarning from every NumPy operation on the way.
    with np.errstate(over="ignore", invalid="ignore", divide="ignore", under="ignore"):
        return _evaluate_arrays_checked(engine, arrays, k, margins)


def _evaluate_arrays_checked(engine, arrays, k, margins):
    n = len(arrays["speed"])
    prepared = engine.prepare(arrays)
    if n <= BATCH:
        return _evaluate_block(engine, arrays, k, margins, prepared)
    return StudyResult.concatenate(
        _evaluate_block(engine, {name: a[start:start + BATCH] for name, a in arrays.items()}, k, margins,
                        None if prepared is None else (prepared[0], prepared[1][start:start + BATCH]))
        for start in range(0, n, BATCH)
    )


def _evaluate_block(engine, arrays, k, margins, prepared=None):
    n = len(arrays["speed"])
    sigmas, stable, trusted, error, (v, vert, drive) = engine.run(arrays, prepared)
    route = np.full(n, "batched", dtype="<U8")
    # Unstable by Routh: confirm with the eigenvalues, with the core solver's margin.
    unstable_idx = np.flatnonzero(~stable)
    max_re = np.full(n, np.nan)
    re, mag = engine.max_real_eigenvalue(v, vert, drive, unstable_idx)
    confirmed = re >= -STABILITY_RTOL * np.maximum(1.0, mag)
    max_re[unstable_idx[confirmed]] = re[confirmed]
    # A marginal mode (Re λ within the margin of 0, e.g. the free rotation of a drive with
    # neither creep damping nor motor slope) may be one that neither the noise nor the outputs
    # reach: the core solver splits such a mode off and answers, so these cases go to it.
    marginal = confirmed & (re <= STABILITY_RTOL * np.maximum(1.0, mag))
    if margins:
        stable_idx = np.flatnonzero(stable)
        max_re[stable_idx] = engine.max_real_eigenvalue(v, vert, drive, stable_idx)[0]  # the stability margin
    suspect = np.flatnonzero((stable & ~trusted))
    suspect = np.union1d(suspect, unstable_idx[~confirmed | marginal])
    stable = stable.copy()
    inaccurate = np.zeros(n, dtype=bool)
    for i in suspect:
        case = {name: float(a[i]) for name, a in arrays.items()}
        try:
            exact = engine.exact_case(case)
        except AccuracyError:
            # Neither route reaches its accuracy: keep the fast numbers with their
            # estimate, flagged, rather than stop the whole study at this case.
            inaccurate[i] = stable[i]
            continue
        route[i] = "lyapunov"
        error[i] = np.nan
        if exact is None:
            stable[i] = False
            r, _ = engine.max_real_eigenvalue(v, vert, drive, np.array([i]))
            max_re[i] = r[0]
            continue
        if not stable[i]:  # unstable by Routh, stable by the exact route (a marginal, unreached mode)
            max_re[i] = engine.max_real_eigenvalue(v, vert, drive, np.array([i]))[0][0] if margins else np.nan
        stable[i] = True
        for key in sigmas:
            sigmas[key][i] = math.sqrt(exact[key]) if exact[key] >= 0 else math.nan
    columns, units = {}, {}
    for name, a in arrays.items():
        columns[name] = a
        units[name] = engine.fields[name]
    for y in engine.outputs:
        columns[f"sigma_{y}"] = np.where(stable, sigmas[(y, False)], np.nan)
        units[f"sigma_{y}"] = engine.units[y]
    for y in engine.derivative_outputs:
        columns[f"sigma_rate_{y}"] = np.where(stable, sigmas[(y, True)], np.nan)
        units[f"sigma_rate_{y}"] = f"{engine.units[y]}/s"
    p = engine.parameters(arrays, n)
    columns["mean_shaft_torque"], columns["dynamic_factor"] = mean_torque_and_factor(p, columns["sigma_M"], k)
    columns["stable"] = stable
    columns["max_real_eigenvalue"] = max_re
    columns["status"] = np.where(stable, np.where(inaccurate, "inaccurate", "ok"), "unstable")
    if "T" in engine.outputs:
        # 3σ_T/T0 [-]: the wheel unloads at 1 or more (inf with rigid contact, σ_T = inf).
        columns["unloading_ratio"] = UNLOADING_SIGMAS * columns["sigma_T"] / p["adhesion.static_wheel_load"]
    columns["route"] = route
    columns["error_estimate"] = np.where(route == "batched", error, np.nan)
    units.update((name, column_unit(name)) for name in columns if name not in units)
    return StudyResult(columns, units)


def evaluate_chunk(grid, start, stop, *, outputs=("M",), k=3.0, derivative_outputs=(), margins=True):
    """:func:`evaluate` on the cases ``start`` … ``stop - 1`` of a :class:`CaseGrid`."""
    engine = engine_for(grid.scenario, tuple(dict.fromkeys(("M",) + tuple(outputs))), tuple(derivative_outputs),
                        vertical=grid.vertical, drive=grid.drive)
    return _evaluate_arrays(engine, grid.cases(start, stop), level(k), margins)
