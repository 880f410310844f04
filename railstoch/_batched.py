r"""Vectorised engine of the studies: block matrices, transfer polynomials, H2 integrals.

Every array here carries the case index first, shape ``(N, ...)``. Nothing in this
module knows about scenarios or files; :mod:`railstoch.study` feeds it parameter
arrays and turns its results into tables.

Three steps (documented with their derivations in ``docs/studies.md``):

1. :func:`vertical_arrays` and :func:`drive_arrays` give the matrices
   :math:`M, K, S, B, C_q, C_v, C_a, D` of the mechanical models for all cases at once.
   They follow :func:`railstoch.vertical.vertical_mechanics` and
   :func:`railstoch.drive.drive_mechanics` entry by entry; the test suite checks
   them against those functions, the single source of the models, for random cases.
2. :func:`block_transfer` turns a batch of mechanical models into the transfer
   polynomials of each output, :math:`N_y(s)/\Delta(s)`, by Cramer's rule on the
   polynomial matrix :math:`P(s) = s^2 M + s K + S` (a cyclic coordinate's column is
   divided by :math:`s`).
3. :func:`h2_integral` evaluates :math:`\frac{1}{2\pi}\int |b(i\omega)/a(i\omega)|^2 d\omega`
   by Åström's Routh-table recursion, which also decides Hurwitz stability.
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "BlockArrays",
    "vertical_arrays",
    "drive_arrays",
    "block_statespace",
    "block_transfer",
    "polymul",
    "h2_integral",
]


class BlockArrays:
    """Batched matrices of one :class:`~railstoch.mechanics.MechanicalModel` structure.

    Attributes ``mass``, ``damping``, ``stiffness`` (N, n, n), ``input_matrix``
    (N, n, p), ``cq``, ``cv``, ``ca`` (N, n_out, n), ``feedthrough`` (N, n_out, p);
    ``outputs`` and ``inputs`` name the rows and columns; ``cyclic`` lists the cyclic
    coordinates (zero column of S and of C_q, as in
    :meth:`~railstoch.mechanics.MechanicalModel.cyclic_coordinates`).
    """

    def __init__(self, *, mass, damping, stiffness, input_matrix, cq, cv, ca, feedthrough,
                 outputs, inputs, cyclic):
        self.mass, self.damping, self.stiffness = mass, damping, stiffness
        self.input_matrix, self.cq, self.cv, self.ca, self.feedthrough = input_matrix, cq, cv, ca, feedthrough
        self.outputs, self.inputs, self.cyclic = tuple(outputs), tuple(inputs), tuple(cyclic)


def _zeros(n_cases, *shape):
    return np.zeros((n_cases, *shape))


# -- step 1: the model matrices, following vertical.py and drive.py entry by entry ----------

VERTICAL_OUTPUTS = ("T", "z", "z_k", "z_p", "dz", "dz_k", "dz_p")
DRIVE_OUTPUTS = ("M", "M_total", "F_k", "omega", "omega_k", "twist")


def vertical_arrays(p, n_cases, hertz):
    """Batched matrices of :func:`railstoch.vertical.vertical_mechanics`.

    ``p`` maps ``"vehicle.sprung_mass"`` … to arrays of shape (N,).
    """
    m, mk = p["vehicle.sprung_mass"], p["vehicle.wheelset_mass"]
    sv, kv = p["vehicle.suspension_stiffness"], p["vehicle.suspension_damping"]
    mp, sp, kp = p["track.mass"], p["track.stiffness"], p["track.damping"]
    N = n_cases
    if not hertz:
        M, K, S = _zeros(N, 2, 2), _zeros(N, 2, 2), _zeros(N, 2, 2)
        M[:, 0, 0], M[:, 1, 1] = m, mk + mp
        K[:, 0, 0], K[:, 0, 1], K[:, 1, 0], K[:, 1, 1] = kv, -kv, -kv, kv + kp
        S[:, 0, 0], S[:, 0, 1], S[:, 1, 0], S[:, 1, 1] = sv, -sv, -sv, sv + sp
        B = _zeros(N, 2, 3)
        B[:, 1, 0], B[:, 1, 1], B[:, 1, 2] = sp, kp, mp
        cq, cv, ca, d = _zeros(N, 7, 2), _zeros(N, 7, 2), _zeros(N, 7, 2), _zeros(N, 7, 3)
        cq[:, 0, 0], cq[:, 0, 1], cv[:, 0, 0], cv[:, 0, 1], ca[:, 0, 1] = -sv, sv, -kv, kv, mk   # T
        cq[:, 1, 0] = 1.0                                                                         # z
        cq[:, 2, 1] = 1.0                                                                         # z_k
        cq[:, 3, 1], d[:, 3, 0] = 1.0, -1.0                                                       # z_p
        cv[:, 4, 0] = 1.0                                                                         # dz
        cv[:, 5, 1] = 1.0                                                                         # dz_k
        cv[:, 6, 1], d[:, 6, 1] = 1.0, -1.0                                                       # dz_p
        inputs = ("u", "du", "ddu")
    else:
        kh = p["track.contact_stiffness"]
        M, K, S = _zeros(N, 3, 3), _zeros(N, 3, 3), _zeros(N, 3, 3)
        M[:, 0, 0], M[:, 1, 1], M[:, 2, 2] = m, mk, mp
        K[:, 0, 0], K[:, 0, 1], K[:, 1, 0], K[:, 1, 1], K[:, 2, 2] = kv, -kv, -kv, kv, kp
        S[:, 0, 0], S[:, 0, 1], S[:, 1, 0], S[:, 1, 1] = sv, -sv, -sv, sv + kh
        S[:, 1, 2], S[:, 2, 1], S[:, 2, 2] = -kh, -kh, sp + kh
        B = _zeros(N, 3, 1)
        B[:, 1, 0], B[:, 2, 0] = kh, -kh
        cq, cv, ca, d = _zeros(N, 7, 3), _zeros(N, 7, 3), _zeros(N, 7, 3), _zeros(N, 7, 1)
        cq[:, 0, 1], cq[:, 0, 2], d[:, 0, 0] = -kh, kh, kh                                       # T
        cq[:, 1, 0], cq[:, 2, 1], cq[:, 3, 2] = 1.0, 1.0, 1.0                                     # z, z_k, z_p
        cv[:, 4, 0], cv[:, 5, 1], cv[:, 6, 2] = 1.0, 1.0, 1.0                                     # dz, dz_k, dz_p
        inputs = ("u",)
    return BlockArrays(mass=M, damping=K, stiffness=S, input_matrix=B, cq=cq, cv=cv, ca=ca, feedthrough=d,
                       outputs=VERTICAL_OUTPUTS, inputs=inputs, cyclic=())


def drive_arrays(p, n_cases):
    """Batched matrices of :func:`railstoch.drive.drive_mechanics`."""
    th, thk = p["drive.motor_inertia"], p["drive.wheelset_inertia"]
    sc, kc, gamma = p["drive.shaft_stiffness"], p["drive.shaft_damping"], p["drive.motor_torque_slope"]
    mu0, t0, beta = p["adhesion.adhesion_coefficient"], p["adhesion.static_wheel_load"], p["adhesion.creep_slope"]
    r = p["vehicle.wheel_radius"]
    creep_damping = t0 * beta * r**2
    N = n_cases
    M, K, S = _zeros(N, 2, 2), _zeros(N, 2, 2), _zeros(N, 2, 2)
    M[:, 0, 0], M[:, 0, 1], M[:, 1, 1] = th, th, thk
    K[:, 0, 0], K[:, 0, 1], K[:, 1, 0], K[:, 1, 1] = kc - gamma, -gamma, -kc, creep_damping
    S[:, 0, 0], S[:, 1, 0] = sc, -sc
    B = _zeros(N, 2, 1)
    B[:, 1, 0] = -mu0 * r
    cq, cv, ca, d = _zeros(N, 6, 2), _zeros(N, 6, 2), _zeros(N, 6, 2), _zeros(N, 6, 1)
    cq[:, 0, 0] = sc                                   # M
    cq[:, 1, 0], cv[:, 1, 0] = sc, kc                  # M_total
    cv[:, 2, 1], d[:, 2, 0] = t0 * beta * r, mu0       # F_k
    cv[:, 3, 0], cv[:, 3, 1] = 1.0, 1.0                # omega
    cv[:, 4, 1] = 1.0                                  # omega_k
    cq[:, 5, 0] = 1.0                                  # twist
    return BlockArrays(mass=M, damping=K, stiffness=S, input_matrix=B, cq=cq, cv=cv, ca=ca, feedthrough=d,
                       outputs=DRIVE_OUTPUTS, inputs=("T",), cyclic=(1,))


def block_statespace(block):
    """Batched ``(A, B, C, D)`` of a block, the formulas of :func:`railstoch.mechanics.to_statespace`."""
    minv = np.linalg.inv(block.mass)
    n = block.mass.shape[1]
    kept = [i for i in range(n) if i not in block.cyclic]
    k = len(kept)
    N = block.mass.shape[0]
    A = np.zeros((N, k + n, k + n))
    A[:, np.arange(k), k + np.array(kept, dtype=int)] = 1.0
    A[:, k:, :k] = -(minv @ block.stiffness)[:, :, kept]
    A[:, k:, k:] = -minv @ block.damping
    B = np.concatenate([np.zeros((N, k, len(block.inputs))), minv @ block.input_matrix], axis=1)
    C = np.concatenate([(block.cq - block.ca @ minv @ block.stiffness)[:, :, kept],
                        block.cv - block.ca @ minv @ block.damping], axis=2)
    D = block.feedthrough + block.ca @ minv @ block.input_matrix
    return A, B, C, D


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


def _det(matrix):
    """Determinant of a small square matrix of batched polynomials (nested lists)."""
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
                term = polymul(entry, minor(row + 1, cols[:j] + cols[j + 1:]))
                if j % 2:
                    term = -term
                total = term if total is None else _polyadd(total, term)
            memo[key] = total if total is not None else np.zeros((1, matrix[0][0].shape[1]))
        return memo[key]

    return minor(0, tuple(range(n)))


def block_transfer(block, input_powers, outputs):
    r"""Transfer polynomials from one scalar excitation to named outputs of a block.

    The block's inputs are :math:`r_j = s^{p_j} x` for one scalar signal :math:`x`
    (``input_powers`` gives :math:`p_j`: the track outputs ``u``, ``du``, ``ddu`` are
    :math:`x, s x, s^2 x`). Returns ``(den, {name: num})``, arrays (L, N) of ascending
    coefficients, with :math:`y/x = N_y(s)/\Delta(s)`,
    :math:`\Delta = \det\tilde P(s)` and
    :math:`N_y = c_y^T \operatorname{adj}(\tilde P)\, b + d_y \Delta`, where
    :math:`\tilde P(s) = s^2M + sK + S` with each cyclic column divided by :math:`s`
    (whose coordinate is then replaced by its velocity, :math:`c_j = C_{v,j} + s C_{a,j}`).
    """
    N, n, _ = block.mass.shape
    cyc = set(block.cyclic)
    mass = np.moveaxis(block.mass, 0, -1)
    damping = np.moveaxis(block.damping, 0, -1)
    stiffness = np.moveaxis(block.stiffness, 0, -1)
    P = [[None] * n for _ in range(n)]
    for i in range(n):
        for j in range(n):
            entries = (stiffness[i, j], damping[i, j], mass[i, j])
            P[i][j] = np.stack(entries[1:] if j in cyc else entries)
    width = max(input_powers) + 1
    b = np.zeros((n, width, N))
    d = np.zeros((block.feedthrough.shape[1], width, N))
    for j, power in enumerate(input_powers):
        b[:, power] += block.input_matrix[:, :, j].T
        d[:, power] += block.feedthrough[:, :, j].T
    den = _det(P)
    cramer = []
    for i in range(n):
        replaced = [[b[r] if c == i else P[r][c] for c in range(n)] for r in range(n)]
        cramer.append(_det(replaced))
    nums = {}
    for name in outputs:
        y = block.outputs.index(name)
        num = polymul(d[y], den)
        for i in range(n):
            if i in cyc:
                c = np.stack([block.cv[:, y, i], block.ca[:, y, i]])
            else:
                c = np.stack([block.cq[:, y, i], block.cv[:, y, i], block.ca[:, y, i]])
            num = _polyadd(num, polymul(c, cramer[i]))
        nums[name] = num
    return den, nums


# -- step 3: the H2 integral ----------------------------------------------------------------------


def h2_integral(num, den):
    r"""Batched :math:`I = \frac{1}{2\pi}\int_{-\infty}^{\infty}|b(i\omega)/a(i\omega)|^2 d\omega`.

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

    Returns
    -------
    integral : ndarray (N,)
        NaN where ``den`` is not Hurwitz.
    stable : ndarray of bool (N,)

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
    b = np.array(num[::-1], dtype=float)
    sign = np.where(a[0] < 0, -1.0, 1.0)
    a *= sign
    stable = a[0] > 0
    total = np.zeros(N)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        for k in range(n, 0, -1):
            a1 = a[1]
            stable &= a1 > 0
            alpha = a[0] / a1
            beta = b[0] / a1
            total += beta * beta / (2 * alpha)
            new_a = np.zeros((k + 1, N))
            new_a[:k] = a[1:k + 1]
            new_a[1:k:2] -= alpha * a[3:k + 2:2]
            new_b = b[1:k].copy()
            new_b[1::2] -= beta * a[3:k + 1:2]
            a, b = new_a, new_b
    stable &= np.isfinite(total)
    return np.where(stable, total, np.nan), stable
