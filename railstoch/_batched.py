r"""Vectorised engine of the studies: block matrices, transfer polynomials, H2 integrals.

Every array here carries the case index first, shape ``(N, ...)``. Nothing in this
module knows about scenarios or files; :mod:`railstoch.study` feeds it parameter
arrays and turns its results into tables.

Three steps (documented with their derivations in ``docs/studies.md``):

1. :func:`vertical_arrays` and :func:`drive_arrays` give the matrices
   :math:`M, K, S, B, C_q, C_v, C_a, D` of the mechanical models for all cases at once,
   by calling the model functions :func:`railstoch.vertical.vertical_matrices` and
   :func:`railstoch.drive.drive_matrices` with array parameters: the equations are
   written once, for one case and for many.
2. :func:`block_transfer` turns a batch of mechanical models into the transfer
   polynomials of each output, :math:`N_y(s)/\Delta(s)`, by Cramer's rule on the
   polynomial matrix :math:`P(s) = s^2 M + s K + S` (a cyclic coordinate's column is
   divided by :math:`s`).
3. :func:`h2_integral` evaluates :math:`\frac{1}{2\pi}\int |b(i\omega)/a(i\omega)|^2 d\omega`
   by Åström's Routh-table recursion, which also decides Hurwitz stability (and, on request,
   bounds the rounding of its numerator recursion).

For the study engine's first-pass bound, :func:`enclose` and :func:`sup_ratio` bound suprema of
ratios of block polynomials on the imaginary axis from above, rigorously (:func:`ratio_bound`
for one pair).
"""

from __future__ import annotations

import math

import numpy as np

from . import adhesion as adhesion_laws
from . import drive, vertical
from .mechanics import MATRICES, cyclic_coordinates, state_matrices

__all__ = [
    "BlockArrays",
    "vertical_arrays",
    "drive_arrays",
    "block_statespace",
    "block_transfer",
    "polymul",
    "h2_integral",
    "ratio_bound",
    "frequency_grid",
    "enclose",
    "block_ratios",
    "sup_ratio",
]


class BlockArrays:
    """The dict of a model function with the case axis made explicit: N cases of one structure.

    Attributes ``mass``, ``damping``, ``stiffness`` (N, n, n), ``input_matrix``
    (N, n, p), ``cq``, ``cv``, ``ca`` (N, n_out, n), ``feedthrough`` (N, n_out, p);
    ``outputs``, ``units``, ``inputs``, ``coordinates`` and ``velocities`` name the rows
    and columns; ``cyclic`` lists the cyclic coordinates
    (:func:`railstoch.mechanics.cyclic_coordinates`, the one rule).
    """

    def __init__(self, *, mass, damping, stiffness, input_matrix, cq, cv, ca, feedthrough,
                 outputs, inputs, cyclic, units=None, coordinates=None, velocities=None):
        self.mass, self.damping, self.stiffness = mass, damping, stiffness
        self.input_matrix, self.cq, self.cv, self.ca, self.feedthrough = input_matrix, cq, cv, ca, feedthrough
        self.outputs, self.inputs, self.cyclic = tuple(outputs), tuple(inputs), tuple(cyclic)
        n = mass.shape[-1]
        self.units = tuple(units) if units is not None else ("",) * len(self.outputs)
        self.coordinates = tuple(coordinates) if coordinates is not None else tuple(f"q{i}" for i in range(n))
        self.velocities = tuple(velocities) if velocities is not None else tuple(f"dq{i}" for i in range(n))
        #: (largest Re λ, largest |λ|) [1/s] of each case's state matrix, once computed (study engine).
        self.eigenvalue_extremes = None

    def matrices(self):
        """The dict of a model function (batched), as :func:`railstoch.mechanics.state_matrices` takes it."""
        data = {key: getattr(self, key) for key in MATRICES}
        data.update(coordinates=self.coordinates, velocities=self.velocities, inputs=self.inputs,
                    outputs=self.outputs, units=self.units)
        return data

    def subset_inputs(self, columns):
        """The same block driven by the inputs ``columns`` only (their columns of B and D)."""
        if list(columns) == list(range(len(self.inputs))):
            return self
        arrays = {key: getattr(self, key) for key in MATRICES}
        arrays["input_matrix"] = arrays["input_matrix"][:, :, columns]
        arrays["feedthrough"] = arrays["feedthrough"][:, :, columns]
        return BlockArrays(**arrays, outputs=self.outputs, inputs=[self.inputs[j] for j in columns],
                           cyclic=self.cyclic, units=self.units, coordinates=self.coordinates,
                           velocities=self.velocities)

    def subset(self, index):
        """The cases ``index`` (an integer array) of the block."""
        return BlockArrays(**{key: getattr(self, key)[index] for key in MATRICES}, outputs=self.outputs,
                           inputs=self.inputs, cyclic=self.cyclic, units=self.units,
                           coordinates=self.coordinates, velocities=self.velocities)


#: Binary exponent budget of one block's polynomial terms [-]. Every term of Δ and N_y is a
#: product of at most k = n + 1 matrix entries (n coordinates: n entries of P̃, or n - 1 of P̃
#: with one of b, times one of c or d), so its magnitude lies between the smallest product of
#: at most k of the entries (the least prefix sum of their binary logarithms in increasing
#: order) and the largest (in decreasing order, times the number of terms). Keeping both within
#: 2^±(1022/3) leaves the product of two blocks' polynomials, and their Laplace scaling by up to
#: 2^±340, inside the normal range (2^-1022 … 2^1023), where every rounding is relative as the
#: error bounds assume: a term that underflowed to a subnormal or to zero is an absolute error
#: that neither the first-pass bound nor the perturbed evaluation sees.
FLOAT_RANGE_EXPONENT = 1022 / 3


def in_float_range(block):
    """Per case of ``block`` (:class:`BlockArrays`), whether its polynomials can be formed with
    relative roundings only (:data:`FLOAT_RANGE_EXPONENT`); ``False`` sends a case to the exact
    route (a user's block in extreme units, e.g. every entry scaled by 1e-100)."""
    n_cases, n = block.mass.shape[0], block.mass.shape[-1]
    flat = np.abs(np.concatenate([getattr(block, key).reshape(n_cases, -1) for key in MATRICES], axis=1))
    finite = np.isfinite(flat).all(axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        logs = np.log2(np.where((flat > 0) & np.isfinite(flat), flat, 1.0))  # a zero entry is no factor
    k = min(n + 1, logs.shape[1])
    terms = math.log2(math.factorial(n) * 3.0 ** n * (n + 1))
    # Every product of k entries lies within 2^±k·max|log2|: most cases pass on that alone.
    ok = finite & (k * np.abs(logs).max(axis=1, initial=0.0) + terms <= FLOAT_RANGE_EXPONENT)
    rest = np.flatnonzero(finite & ~ok)
    if rest.size:
        part = logs[rest]
        low = np.minimum(np.cumsum(np.sort(np.minimum(part, 0.0), axis=1)[:, :k], axis=1).min(axis=1), 0.0)
        high = np.cumsum(-np.sort(-np.maximum(part, 0.0), axis=1)[:, :k], axis=1).max(axis=1)
        ok[rest] = (low >= -FLOAT_RANGE_EXPONENT) & (high + terms <= FLOAT_RANGE_EXPONENT)
    return ok


def _zeros(n_cases, *shape):
    return np.zeros((n_cases, *shape))


# -- step 1: the model matrices, from the model functions themselves --------------------------

VERTICAL_OUTPUTS = tuple(name for name, _ in vertical.OUTPUTS)
DRIVE_OUTPUTS = tuple(name for name, _ in drive.OUTPUTS)


def _block(data, n_cases):
    """The :class:`BlockArrays` of the dict of a model function for ``n_cases`` cases."""
    # A matrix whose entries are all constants comes back without the case axis: add it.
    arrays = {key: np.broadcast_to(data[key], (n_cases, *np.shape(data[key])[-2:])).copy() for key in MATRICES}
    return BlockArrays(**arrays, outputs=data["outputs"], inputs=data["inputs"],
                       cyclic=cyclic_coordinates(arrays["stiffness"], arrays["cq"]), units=data.get("units"),
                       coordinates=data.get("coordinates"), velocities=data.get("velocities"))



def _column(p, key, n_cases):
    return np.broadcast_to(np.asarray(p[key], dtype=float), (n_cases,))


def vertical_arrays(p, n_cases, hertz):
    """Batched matrices of :func:`railstoch.vertical.vertical_mechanics`, from
    :func:`railstoch.vertical.vertical_matrices` (the same equations, array parameters).

    ``p`` maps ``"vehicle.sprung_mass"`` … to arrays of shape (N,).
    """
    keys = ("vehicle.sprung_mass", "vehicle.wheelset_mass", "vehicle.suspension_stiffness",
            "vehicle.suspension_damping", "track.mass", "track.stiffness", "track.damping")
    args = [_column(p, key, n_cases) for key in keys]
    kh = _column(p, "track.contact_stiffness", n_cases) if hertz else None
    return _block(vertical.vertical_matrices(*args, kh), n_cases)


def drive_arrays(p, n_cases, speed=None, adhesion=None):
    """Batched matrices of :func:`railstoch.drive.drive_mechanics`, from
    :func:`railstoch.drive.drive_matrices`; with ``speed`` (N,) [m/s] and the scenario's
    ``adhesion``, the per-case linearisation of its law (:func:`railstoch.adhesion.drive_columns`)."""
    if adhesion is not None and adhesion_laws.speed_dependent(adhesion):
        args, kwargs = adhesion_laws.drive_columns(p, np.broadcast_to(speed, (n_cases,)), adhesion)
        return _block(drive.drive_matrices(*args, **kwargs), n_cases)
    keys = ("drive.motor_inertia", "drive.wheelset_inertia", "drive.shaft_stiffness", "drive.shaft_damping",
            "drive.motor_torque_slope", "adhesion.adhesion_coefficient", "adhesion.static_wheel_load",
            "adhesion.creep_slope", "vehicle.wheel_radius")
    return _block(drive.drive_matrices(*[_column(p, key, n_cases) for key in keys]), n_cases)


def block_statespace(block):
    """Batched ``(A, B, C, D)`` of a block, by :func:`railstoch.mechanics.state_matrices` (the one builder)."""
    return state_matrices(block.matrices())[:4]


# -- step 2: transfer polynomials by Cramer's rule ----------------------------------------------
# Polynomials are arrays (L, N): coefficient j (ascending powers of s) of every case in
# row j, so that every operation runs over contiguous rows.


def polymul(a, b):
    """Product of batched polynomials, arrays (L, N) of ascending coefficients."""
    out = np.zeros((a.shape[0] + b.shape[0] - 1, a.shape[1]))
    for i in range(a.shape[0]):
        out[i:i + b.shape[0]] += a[i] * b
    return out


def _polyadd(a, b):
    if a.shape[0] < b.shape[0]:
        a, b = b, a
    out = a.copy()
    out[:b.shape[0]] += b
    return out


def _trim(poly):
    """``poly`` without its highest coefficients that are zero in every case; ``None``
    if it is zero in every case (a structural zero: skipped, which changes no result,
    as adding or multiplying an exact zero rounds nothing)."""
    nonzero = np.flatnonzero(np.any(poly != 0, axis=1))
    if nonzero.size == 0:
        return None
    return poly[:nonzero[-1] + 1]


def _det(matrix, absolute=False):
    """Determinant of a small square matrix of batched polynomials (nested lists).

    ``None`` entries are zero; the result is ``None`` if every term is.
    With ``absolute=True`` every term of the cofactor expansion is added with a plus
    sign (the entries must then be the absolute values): the result bounds, coefficient
    by coefficient, the magnitudes that the signed expansion sums, which is what its
    rounding error is proportional to.
    """
    n = len(matrix)
    memo = {}

    def minor(row, cols):
        if row == n - 1:
            return matrix[row][cols[0]]
        key = (row, cols)
        if key not in memo:
            total = None
            for j, col in enumerate(cols):
                entry = matrix[row][col]
                if entry is None:
                    continue
                sub = minor(row + 1, cols[:j] + cols[j + 1:])
                if sub is None:
                    continue
                term = polymul(entry, sub)
                if j % 2 and not absolute:
                    term = -term
                total = term if total is None else _polyadd(total, term)
            memo[key] = total
        return memo[key]

    return minor(0, tuple(range(n)))


def block_transfer(block, input_powers, outputs, *, bounds=False):
    r"""Transfer polynomials from one scalar excitation to named outputs of a block.

    The block's inputs are :math:`r_j = s^{p_j} x` for one scalar signal :math:`x`
    (``input_powers`` gives :math:`p_j`: the track outputs ``u``, ``du``, ``ddu`` are
    :math:`x, s x, s^2 x`). Returns ``(den, {name: num})``, arrays (L, N) of ascending
    coefficients, with :math:`y/x = N_y(s)/\Delta(s)`,
    :math:`\Delta = \det\tilde P(s)` and
    :math:`N_y = c_y^T \operatorname{adj}(\tilde P)\, b + d_y \Delta`, where
    :math:`\tilde P(s) = s^2M + sK + S` with each cyclic column divided by :math:`s`
    (whose coordinate is then replaced by its velocity, :math:`c_j = C_{v,j} + s C_{a,j}`).

    With ``bounds=True`` it returns ``(den, nums, den_abs, nums_abs)``: the same
    expansions with every entry replaced by its absolute value and every term added,
    :math:`\bar\Delta` and :math:`\bar N_y`. The rounding error of a coefficient of
    :math:`\Delta` or :math:`N_y` is at most :math:`m u` times the same coefficient of
    :math:`\bar\Delta` or :math:`\bar N_y`, with :math:`m` = :data:`FORMATION_OPS`
    and :math:`u` the unit roundoff (a sum of products: Higham, *Accuracy and Stability
    of Numerical Algorithms*, 2nd ed., sec. 3.1), and with high probability at most
    :math:`\sqrt{m}\,u` times it (Higham and Mary, SIAM J. Sci. Comput. 41, 2019,
    A2815): where the signed terms cancel, the bound is much larger than the
    coefficient itself.
    """
    P, b, d, c = _polynomial_matrices(block, input_powers, outputs)
    den, nums = _expand(P, b, d, c, block.mass.shape[0], absolute=False)
    if not bounds:
        return den, nums
    magnitude = lambda x: None if x is None else np.abs(x)  # noqa: E731
    P, b = [[magnitude(x) for x in row] for row in P], [magnitude(x) for x in b]
    d = {y: magnitude(x) for y, x in d.items()}
    c = {y: [magnitude(x) for x in row] for y, row in c.items()}
    den_abs, nums_abs = _expand(P, b, d, c, block.mass.shape[0], absolute=True)
    return den, nums, den_abs, nums_abs



#: Roundings behind one coefficient of a block polynomial [-]: the matrix entries (one
#: addition, e.g. s_v + k_H), the products of three polynomial entries of a 3×3 cofactor
#: expansion (two multiplications), the sum of at most 3! = 6 expansion terms of up to
#: three coefficient products each (≤ 18 additions) and the output combination (one
#: product, at most 3 + 1 added Cramer terms): fewer than 32.
FORMATION_OPS = 32


def formation_ops(n_coordinates):
    """Roundings behind one coefficient of the polynomials of a block of ``n_coordinates`` [-].

    :data:`FORMATION_OPS` for up to three coordinates (the count above); beyond, the
    cofactor expansion has n! instead of 3! terms, and the count grows with them: a
    conservative count (the memoised expansion adds fewer terms in sequence), so that a
    user's larger block gets an error estimate at least as safe as the built-in ones.
    """
    return FORMATION_OPS * max(1, math.factorial(n_coordinates) // math.factorial(3))


def _polynomial_matrices(block, input_powers, outputs):
    """The entries of P̃(s), b(s), d_y(s) and c_y(s), structural zeros as ``None``."""
    N, n, _ = block.mass.shape
    cyc = set(block.cyclic)
    mass = np.moveaxis(block.mass, 0, -1)
    damping = np.moveaxis(block.damping, 0, -1)
    stiffness = np.moveaxis(block.stiffness, 0, -1)
    P = [[None] * n for _ in range(n)]
    for i in range(n):
        for j in range(n):
            entries = (stiffness[i, j], damping[i, j], mass[i, j])
            P[i][j] = _trim(np.stack(entries[1:] if j in cyc else entries))
    width = max(input_powers) + 1
    b = np.zeros((n, width, N))
    d = np.zeros((block.feedthrough.shape[1], width, N))
    for j, power in enumerate(input_powers):
        b[:, power] += block.input_matrix[:, :, j].T
        d[:, power] += block.feedthrough[:, :, j].T
    b = [_trim(b[r]) for r in range(n)]
    ds, cs = {}, {}
    for name in outputs:
        y = block.outputs.index(name)
        ds[name] = _trim(d[y])
        cs[name] = [_trim(np.stack([block.cv[:, y, i], block.ca[:, y, i]]) if i in cyc
                          else np.stack([block.cq[:, y, i], block.cv[:, y, i], block.ca[:, y, i]]))
                    for i in range(n)]
    return P, b, ds, cs


def _expand(P, b, d, c, n_cases, absolute):
    """Δ and N_y by cofactor expansion (every term added with ``absolute``)."""
    n = len(P)
    den = _det(P, absolute)
    cramer = {}
    nums = {}
    for name, dy in d.items():
        num = polymul(dy, den) if dy is not None else None
        for i, ci in enumerate(c[name]):
            if ci is None:
                continue
            if i not in cramer:
                cramer[i] = _det([[b[r] if col == i else P[r][col] for col in range(n)] for r in range(n)], absolute)
            if cramer[i] is None:
                continue
            term = polymul(ci, cramer[i])
            num = term if num is None else _polyadd(num, term)
        nums[name] = num if num is not None else np.zeros((1, n_cases))
    return den, nums


#: The unit roundoff u = 2⁻⁵³ with a margin of 1 % [-], for the running bounds: it covers the
#: products of (1 + u) factors of the first-order terms (u² ≈ 1e-32 relative) many times over.
_U1 = 1.01 * np.finfo(float).eps / 2


#: Grid points per decade of frequency for :func:`enclose` [-]: neighbouring points a ratio
#: 1.023 apart, so that the second-order remainder of the enclosure is 0.5·0.023²·d(d-1) ≈ 1.1e-2
#: (degree d = 7) of Σ|p_j|ω^j: the enclosure holds down to |p(iω)| of that size, i.e. through
#: resonances of a damping ratio of about 1 % (a block's; where it fails, the bound is infinite).
RATIO_POINTS_PER_DECADE = 100

#: The frequency range of :func:`ratio_bound` reaches this factor beyond the root bounds [-]:
#: past it the ratio's tails are monotone and bounded in closed form.
RATIO_TAIL = 8.0


def _first_last(nonzero):
    """Index of the first and of the last True row of each column (rows, -1 where none)."""
    rows = np.arange(nonzero.shape[0])[:, None]
    first = np.where(nonzero, rows, nonzero.shape[0]).min(axis=0)
    last = np.where(nonzero, rows, -1).max(axis=0)
    return first, last


def _root_bounds(poly):
    """Fujiwara's bounds ``(lo, hi)`` of the magnitudes of the nonzero roots of each column."""
    m, d = _first_last(poly != 0)
    cols = np.arange(poly.shape[1])
    j = np.arange(poly.shape[0])[:, None]
    aps = np.abs(poly)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        pm = aps[np.minimum(m, poly.shape[0] - 1), cols]
        pd = aps[np.maximum(d, 0), cols]
        above = (j < d) & (j >= m)
        below = (j > m) & (j <= d)
        hi = 2 * np.max(np.where(above, (aps / pd) ** (1.0 / np.where(above, d - j, 1)), 0.0), axis=0)
        lo = 0.5 / np.max(np.where(below, (aps / pm) ** (1.0 / np.where(below, j - m, 1)), 0.0), axis=0)
    return lo[d > m], hi[d > m]


def frequency_grid(*polys):
    """The logarithmic grid [rad/s] of :func:`enclose` for the polynomials ``polys``: from
    :data:`RATIO_TAIL` times below the smallest of Fujiwara's lower root bounds to as far
    above the largest upper bound, :data:`RATIO_POINTS_PER_DECADE` points per decade."""
    bounds = [_root_bounds(p) for p in polys]
    lo = np.concatenate([b[0] for b in bounds])
    hi = np.concatenate([b[1] for b in bounds])
    lo, hi = lo[np.isfinite(lo) & (lo > 0)], hi[np.isfinite(hi) & (hi > 0)]
    low = (lo.min() if lo.size else 1.0) / RATIO_TAIL
    high = (hi.max() if hi.size else 1.0) * RATIO_TAIL
    high = max(high, low * 10)
    points = int(math.ceil(math.log10(high / low) * RATIO_POINTS_PER_DECADE)) + 1
    return np.geomspace(low, high, points)


def enclose(uppers, poly, grid):
    r"""Bounds of :math:`U(\omega)` (each of ``uppers``, non-negative coefficients) from above and
    of :math:`|p(i\omega)|` from below, on every interval of ``grid`` and beyond its ends.

    All (L, N) ascending, divided by the largest :math:`|p_j|` of their column (ratios of
    them are unchanged). On :math:`[\omega_a, \omega_b]`: :math:`U \le U(\omega_b)` and
    :math:`|p(i\omega)| \ge \min_{0 \le t \le h}|p(i\omega_a) + i t p'(i\omega_a)|
    - h^2 \max|p''|/2` with :math:`|p''| \le \sum_j j(j-1)|p_j|\omega_b^{j-2}` (Taylor with
    remainder, :math:`h = \omega_b - \omega_a`), less the rounding of the evaluation. Beyond
    :math:`\omega_{\max}`: :math:`U(\omega) \le U(\omega_{\max})(\omega/\omega_{\max})^{d_U}`
    and :math:`|p(i\omega)| \ge (\omega/\omega_{\max})^{d}(|p_d|\omega_{\max}^d -
    \sum_{j<d}|p_j|\omega_{\max}^j)`; below :math:`\omega_{\min}` the same with the lowest
    orders. Returns ``(ups, low)``: dicts with ``"mid"`` (intervals, N), ``"hi"``, ``"lo"`` (N,)
    and the orders ``"d"`` (degree) and ``"m"`` (lowest order).
    """
    length = max([poly.shape[0]] + [u.shape[0] for u in uppers])
    count = poly.shape[1]

    def padded(q):
        out = np.zeros((length, count))
        out[:q.shape[0]] = q
        return out

    norm = np.max(np.abs(poly), axis=0)
    norm = np.where(norm > 0, norm, 1.0)
    p = padded(poly) / norm
    aps = np.abs(p)
    m, d = _first_last(p != 0)
    xa, xb = grid[:-1, None], grid[1:, None]
    h = xb - xa
    ends = grid[[0, -1]][:, None]
    with np.errstate(over="ignore", invalid="ignore", divide="ignore", under="ignore"):
        z0 = np.zeros((xa.shape[0], count), complex)
        z1 = np.zeros_like(z0)
        ia = 1j * xa
        for k in range(length - 1, -1, -1):
            z1 = z1 * ia + z0
            z0 = z0 * ia + p[k]
        z1 = 1j * z1  # d/dω of p(iω)
        a0 = np.zeros((xb.shape[0], count))
        a1 = np.zeros_like(a0)
        a2 = np.zeros_like(a0)  # Σ|p_j| x^j, its derivative and half its second derivative at x_b
        for k in range(length - 1, -1, -1):
            a2 = a2 * xb + a1
            a1 = a1 * xb + a0
            a0 = a0 * xb + aps[k]
        tstar = np.clip(-(z0.real * z1.real + z0.imag * z1.imag) / (np.abs(z1) ** 2), 0.0, h)
        tstar = np.where(np.isfinite(tstar), tstar, 0.0)
        gamma = 4 * length * _U1
        mid = np.abs(z0 + tstar * z1) - h * h * a2 - gamma * (a0 + h * a1) * (1 + 2 * length)
        # The tails: |p_d| x^d − Σ_{j<d} |p_j| x^j at ω_max, |p_m| x^m − Σ_{j>m} |p_j| x^j at ω_min.
        j = np.arange(length)[:, None]
        pw_hi, pw_lo = ends[1] ** j, ends[0] ** j
        top = aps[np.maximum(d, 0), np.arange(count)]
        bottom = aps[np.minimum(m, length - 1), np.arange(count)]
        hi = (top * ends[1] ** d - np.sum(np.where(j < d, aps * pw_hi, 0.0), axis=0)) * (1 - gamma)
        lo = (bottom * ends[0] ** m - np.sum(np.where(j > m, aps * pw_lo, 0.0), axis=0)) * (1 - gamma)
        low = {"mid": mid, "hi": hi, "lo": lo, "d": d, "m": m}
        ups = []
        for upper in uppers:
            u = padded(upper) / norm
            mu, du = _first_last(u != 0)
            value = np.zeros((xb.shape[0], count))
            for k in range(length - 1, -1, -1):
                value = value * xb + u[k]
            factor = 1 + gamma
            ups.append({"mid": value * factor, "hi": np.sum(u * pw_hi, axis=0) * factor,
                        "lo": np.sum(u * pw_lo, axis=0) * factor, "d": du, "m": mu,
                        "zero": du < 0})
    return ups, low


def block_ratios(ups, low):
    """The enclosures of :func:`enclose` as ratios ``U/|p|`` per interval and at the ends (with
    the tails' exponents ``"d"``, ``"m"``): ``inf`` where the lower bound of ``|p|`` is not
    positive; a factor of :func:`sup_ratio`."""
    out = []
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
        for up in ups:
            ratio = {}
            for key in ("mid", "hi", "lo"):
                value = np.where(low[key] > 0, up[key] / low[key], np.inf)
                ratio[key] = np.where(np.isnan(value), np.inf, value)
            ratio.update(d=up["d"] - low["d"], m=up["m"] - low["m"], zero=up["zero"])
            out.append(ratio)
    return out


def sup_ratio(terms):
    r"""An upper bound of :math:`\sup_{\omega>0} \sum_t \prod_i U_{t,i}(\omega)/|p_{t,i}(i\omega)|`
    per column: ``terms`` is a list of lists of ``(ratio, inverse)``, each ``ratio`` a factor of
    :func:`block_ratios` (enclosures on one grid) and ``inverse`` the index of its column for
    each result column (``None``: the same columns). Within the grid, interval by interval;
    beyond it, :math:`U/|p| \le` its value at the end times :math:`(\omega/\omega_{\max})^{d}` (at
    most 1 for the product when the exponents sum to :math:`\le 0`), below it the same with
    :math:`m \ge 0`. ``inf`` where an enclosure fails or the ratio is unbounded at 0 or ∞."""

    if len(terms) == 1 and len(terms[0]) == 1 and terms[0][0][1] is not None:
        # one factor: its bound on its own columns, then spread
        ratio, inverse = terms[0][0]
        return sup_ratio([[(ratio, None)]])[inverse]

    def take(factor, key):
        ratio, inverse = factor
        return ratio[key] if inverse is None else ratio[key][..., inverse]

    with np.errstate(over="ignore", invalid="ignore"):
        values = {}
        for key in ("mid", "hi", "lo", "d", "m", "zero"):
            per_term = []
            for term in terms:
                parts = [take(factor, key) for factor in term]
                if key == "zero":
                    per_term.append(np.logical_or.reduce(parts))
                elif key in ("d", "m"):
                    per_term.append(np.add.reduce(parts))
                else:
                    per_term.append(np.multiply.reduce(parts))
            values[key] = per_term
        zero = values["zero"]
        mid = np.add.reduce([np.where(z, 0.0, q) for z, q in zip(zero, values["mid"])])
        hi = np.add.reduce([np.where(z, 0.0, q) for z, q in zip(zero, values["hi"])])
        lo = np.add.reduce([np.where(z, 0.0, q) for z, q in zip(zero, values["lo"])])
        d = np.maximum.reduce([np.where(z, -(10**6), q) for z, q in zip(zero, values["d"])])
        m = np.minimum.reduce([np.where(z, 10**6, q) for z, q in zip(zero, values["m"])])
        result = np.maximum(np.max(mid, axis=0), np.maximum(np.where(d <= 0, hi, np.inf), np.where(m >= 0, lo, np.inf)))
        result = result * (1 + 1e-12)
    all_zero = np.logical_and.reduce(zero)
    result = np.where(np.isnan(result), np.inf, result)
    return np.where(all_zero, 0.0, result)


def ratio_bound(upper, poly):
    r"""An upper bound of :math:`\sup_{\omega > 0} U(\omega)/|p(i\omega)|` per column.

    ``upper`` (L, N) are the coefficients of :math:`U` (non-negative), ``poly`` those of
    :math:`p`, ascending: :func:`sup_ratio` of the enclosure (:func:`enclose`) on the grid of
    :func:`frequency_grid`. Rigorous, not sampled; ``inf`` where the enclosure fails
    (:math:`p` has a zero on or too close to the imaginary axis, or :math:`U` is of lower
    order at 0 or of higher degree than :math:`p`).

    Examples
    --------
    :math:`\sup \omega/|i\omega + 1| = 1` (approached as :math:`\omega \to \infty`; the
    tail bound at :math:`8\cdot2 = 16` times the root is :math:`1/(1 - 1/16)`):

    >>> import numpy as np
    >>> bound = ratio_bound(np.array([[0.0], [1.0]]), np.array([[1.0], [1.0]]))[0]
    >>> bool(1.0 <= bound <= 16 / 15 * (1 + 1e-9))
    True
    """
    ups, low = enclose([upper], poly, frequency_grid(poly))
    return sup_ratio([[(block_ratios(ups, low)[0], None)]])


# -- step 3: the H2 integral ----------------------------------------------------------------------


def h2_integral(num, den, bound=False):
    r"""Batched :math:`I = \frac{1}{2\pi}\int_{-\infty}^{\infty}|b(i\omega)/a(i\omega)|^2 d\omega`.

    ``num`` may also be (k, n, N): k numerators over the same denominators, whose recursion
    then runs once; the integrals (and bounds) are then (k, N).

    Åström's algorithm (K. J. Åström, *Introduction to Stochastic Control Theory*,
    Academic Press 1970, ch. 5, sec. 2): with :math:`a` of degree :math:`n` and
    :math:`b` of degree :math:`\le n-1` (**ascending** coefficients, arrays
    ``den`` (n+1, N) and ``num`` (n, N)), write :math:`a^k = a^k_0 s^k + a^k_1 s^{k-1}
    + \dots` (descending indices as in the book) and
    :math:`G_k = a^k_1 s^{k-1} + a^k_3 s^{k-3} + \dots`; then

    .. math::

        \alpha_k = a^k_0/a^k_1,\quad \beta_k = b^k_1/a^k_1,\quad
        a^{k-1} = G_k + (a^k - G_k - \alpha_k s\,G_k),\quad
        b^{k-1} = b^k - \beta_k G_k,\quad
        I = \sum_{k=1}^{n} \frac{\beta_k^2}{2\alpha_k}.

    :math:`a^{k-1}` is the next pair of rows of the Routh table (coefficients
    :math:`a^k_1, a^k_2 - \alpha_k a^k_3, a^k_3, a^k_4 - \alpha_k a^k_5, \dots`), and
    :math:`a` is Hurwitz exactly when every :math:`a^k_1 > 0` (with :math:`a_0 > 0`),
    the first column of the Routh table.

    With ``bound=True`` a third array is returned: a bound [-] of the relative error of
    :math:`\sqrt{I}` that the rounding of the numerator recursion (:math:`\beta_k`,
    :math:`b^{k-1}`) and of the sum causes, computed alongside (running error analysis,
    Higham sec. 3.3): each :math:`b^k_i` carries :math:`e_i \ge |\hat b^k_i - b^k_i|`, with
    :math:`e_\beta = e_0/a_1 + u|\hat\beta|` and :math:`e' = e + a_j(e_\beta + u|\hat\beta|)
    + u|\hat b'|` for an updated entry, and
    :math:`|\hat I - I| \le \sum_k (2|\hat\beta_k| + e_{\beta_k})e_{\beta_k}/(2\alpha_k)
    + (n+3)u\hat I`. The denominator recursion needs no such bound: for a Hurwitz
    :math:`a` every Routh entry is positive, so that each computed step is the exact step
    of its input with :math:`a^k_0` and the updated :math:`a^k_{2j}` moved by at most
    :math:`u(1+2u)` of themselves, and the inverse step (:math:`c_0 = \alpha c_1`,
    :math:`c_{2j} = a'_{2j-1} + \alpha a'_{2j}`) adds positive terms only: the computed
    recursion is the exact one of a denominator :math:`\tilde a` with
    :math:`|\tilde a_j - a_j| \le 1.01\,n u\,a_j` (``docs/studies.md``), whose effect the
    caller bounds. The a-values above are those of :math:`\tilde a`, exact.

    Returns
    -------
    integral : ndarray (N,)
        NaN where ``den`` is not Hurwitz.
    stable : ndarray of bool (N,)
    relative : ndarray (N,), only with ``bound=True``
        ``inf`` where the bound does not hold (unstable, or the error could reach ``I``).

    Examples
    --------
    :math:`\frac{1}{2\pi}\int d\omega/(\omega^2 + 4) = 1/4`:

    >>> import numpy as np
    >>> h2_integral(np.array([[1.0]]), np.array([[2.0], [1.0]]))[0].tolist()
    [0.25]
    """
    n = den.shape[0] - 1
    N = den.shape[1]
    a = np.zeros((n + 2, N))
    a[:n + 1] = den[::-1]
    several = num.ndim == 3  # several numerators over the same denominator: (k, n, N)
    sign = np.where(a[0] < 0, -1.0, 1.0)
    a *= sign
    stable = a[0] > 0
    # In place: a step drops the first row (a^{k-1}_j = a^k_{j+1}) and updates every other one
    # of the rest, so that the rows are views of one array (a[k + 1] is the zero padding row).
    b = np.array(num[..., ::-1, :] if several else num[::-1], dtype=float)
    if several:
        b = np.ascontiguousarray(np.moveaxis(b, 0, 1))  # rows first: b[i] is (k, N)
    if bound:
        e = np.zeros_like(b)  # bounds of |b̂ - b| (the exact recursion on the same a, see below)
        e_betas = []
    alphas, betas = [], []
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        for k in range(n, 0, -1):
            a1 = a[1]
            stable &= a1 > 0
            alpha = a[0] / a1
            beta = b[0] / a1
            alphas.append(alpha)
            betas.append(beta)
            if bound:
                abs_beta = np.abs(beta)
                e_beta = e[0] / a1 + _U1 * abs_beta
                e_betas.append(e_beta)
            if k > 1:
                a[2:k + 1:2] -= alpha * a[3:k + 2:2]
            if k > 2:
                odd = a[3:k + 1:2, None, :] if several else a[3:k + 1:2]
                b[2:k:2] -= beta * odd
                if bound:
                    e[2:k:2] += odd * (e_beta + _U1 * abs_beta) + _U1 * np.abs(b[2:k:2])
            a, b = a[1:], b[1:k]
            if bound:
                e = e[1:k]
        alpha = np.array(alphas)
        beta = np.array(betas)
        if several:
            alpha = alpha[:, None, :]
        total = np.sum(beta * beta / alpha, axis=0) * 0.5
        if bound:
            e_beta = np.array(e_betas)
            # |Î - I| ≤ Σ (2|β̂| + e_β) e_β / (2α) + γ_{n+3} Î (n + 3 roundings of a sum of
            # positive terms of three operations each)
            error = np.sum((2 * np.abs(beta) + e_beta) * e_beta / alpha, axis=0) * 0.5 + (n + 3) * _U1 * total
            relative = np.where(error < total, 0.5 * error / (total - error), np.inf)
    first = total[0] if several else total
    stable &= np.isfinite(first)  # (the first numerator's: the others are bounds of the caller's)
    integral = np.where(stable, total, np.nan)
    if not bound:
        return integral, stable
    return integral, stable, np.where(stable, relative, np.inf)
