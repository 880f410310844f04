r"""Nonlinear time-domain run: the drive under the full creep-force law.

The linear model replaces the creep force by its tangent at the operating point,
:math:`F \approx F_0 + k_w\tilde w + k_T\tilde T` (slope :math:`k_w = \partial F/\partial w`
[N s/m], load sensitivity :math:`k_T = \partial F/\partial T` [-]; the paper's constant law
has :math:`k_w = T_0\beta`, :math:`k_T = \mu_0`). This module integrates the drive with the
**full** law instead,

.. math::

    F(t) = F\big(w_0 + \tilde w(t),\ \max(T_0 + \tilde T(t), 0),\ v\big),

the normal load clipped at zero when the wheel unloads (no tension in the contact), while
the track filter and the vertical model stay linear: :math:`\tilde T(t)` is the linear
realisation. The motor characteristic :math:`M = M_0 + \gamma\dot\Phi`, the elastic shaft,
an optional creep relaxation and an optional linear traction controller are linear too.

**Split into a linear run and a scalar residual.** Write the force as its tangent plus a
residual, :math:`F = F_0 + k_w\tilde w + k_T\tilde T + N(t)`. Everything but :math:`N` is
the linear model, so every state is the sum

.. math::

    x(t) = x_\mathrm{lin}(t) + x_N(t),\qquad
    \dot x_N = A_N x_N + b_N N(t),\quad x_N(0) = 0,

where :math:`x_\mathrm{lin}` is the realisation of :func:`railstoch.simulate` of the linear
system (the same exact discretisation, the same random numbers for the same ``rng`` and
step) and :math:`(A_N, b_N)` is the drive (with the controller and the relaxation lag, if
any) driven by a force :math:`N` at the contact: the drive's ``T`` input scaled by
:math:`1/k_T`. Only the scalar :math:`N` needs a per-step evaluation: the slip velocity
:math:`\tilde w = \tilde w_\mathrm{lin} + c_w x_N` enters the law, and the records of the
outputs (:math:`\tilde M`, :math:`\tilde\omega`, ...) are computed afterwards from the
sequence :math:`N_k` by compiled linear filters.

**Integrator: exponential Adams–Bashforth of order 2 (ETD2).** The residual path is
integrated in its modal coordinates :math:`\dot q_i = \lambda_i q_i + \beta_i N` with
:math:`N` extrapolated linearly over the step from its last two values,

.. math::

    q_{k+1} = e^{\lambda\Delta t} q_k + \beta\Big[\varphi_0 N_k
              + \varphi_1 (N_k - N_{k-1})\Big],\qquad
    \varphi_0 = \int_0^{\Delta t}\! e^{\lambda(\Delta t - s)}ds,\quad
    \varphi_1 = \frac{1}{\Delta t}\int_0^{\Delta t}\! e^{\lambda(\Delta t - s)} s\,ds ,

(Cox and Matthews [1]_; the first step uses :math:`N_{-1} = N_0`). The linear dynamics,
including the stiff creep damping :math:`k_w r^2/\Theta_k \approx 690` 1/s of the default
wheelset, is integrated exactly; the explicit part only carries the *departure* of the law
from its tangent, :math:`\partial N/\partial w = \partial F/\partial w - k_w`, which is zero
at the operating point. The step error is :math:`O(\Delta t^2)` when :math:`\tilde T(t)` is
continuous (Hertz contact); with rigid contact :math:`\tilde T` has a white-noise part that
enters the law through its mean over the step, the force is then the product of the slip with
a white noise, and the error falls as :math:`O(\Delta t)`. It is **stated with every result**:
the same realisation is run again at :math:`2\Delta t` (every other sample of the linear
record; with rigid contact, whose ``T`` is a step mean, the mean of two), and the Richardson
estimate of the rms error of the nonlinear record :math:`\tilde M` at :math:`\Delta t`,
:math:`\mathrm{rms}(\tilde M_{\Delta t} - \tilde M_{2\Delta t})/(2^p - 1)`, is reported as
the bound of the error of :math:`\sigma_M` (:math:`|\mathrm{std}(a) - \mathrm{std}(b)| \le
\mathrm{rms}(a - b)`). The plain difference of the two σ's is no estimate: it adds step
errors of random sign and does not fall steadily with the step.

**Statistics** are taken after a settling time (by default five times the slowest time
constant of the residual path), over which the nonlinear part, started at rest, forgets its
start; the linear record is stationary from its first sample. Both sample σ's are taken
about the sample mean, on the same samples; the shift of the mean of :math:`\tilde M` is
reported separately (the mean slip grows in macro-slip).

**Limitations.** The vertical model stays linear: the wheel's lift-off is seen only by the
creep force (the normal load is clipped), not by the vertical dynamics, so the unloading
share is where the whole model stops holding, not only the adhesion law. With rigid contact
:math:`\tilde T` has a white-noise part and no point values; the run uses its mean over
each step, so the unloading share and the creep force depend on the step (use a Hertz
contact, ``contact_stiffness``, for a step-independent answer).

References
----------
.. [1] S. M. Cox, P. C. Matthews, "Exponential time differencing for stiff systems",
   J. Computational Physics 176, 430–455, 2002.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import warnings

import control as ct
import numpy as np
import scipy.linalg
import scipy.signal

from ._errors import ParameterError, SignalError
from ._validate import (count, guarded, instance, names_argument, nonnegative, positive,
                        scenario_argument, shown)
from ._warnings import RailstochWarning, UnloadingWarning
from .adhesion import adhesion_optimum, contact_factor, creep_force, law_name, linearisation, operating_point
from .covariance import check_stability, covariance
from .drive import drive_model
from .parameters import check_speed
from .quantities import SIGNAL_UNITS
from .simulation import default_time_step, simulate
from .system import connect_blocks, track_vehicle_system
from .traction import traction_plant

__all__ = ["NonlinearRun", "plot_nonlinear", "simulate_nonlinear"]

#: Default settling time in units of the slowest time constant of the residual path [-]:
#: a transient decays to e⁻⁵ < 1 % of its start.
SETTLE_TIME_CONSTANTS = 5.0
#: Largest condition number of the (column-normalised) modal matrix of the residual path;
#: above it the per-step recursion works on the real state matrix instead (slower).
MODAL_CONDITION_LIMIT = 1e8
#: Step-error bound, as a fraction of the nonlinear σ_M, above which a run warns [-]: beyond
#: 5 % the step, not the physics, may decide the comparison with the linear σ_M.
STEP_ERROR_WARNING = 0.05
#: Largest Δt·max|λ| of the residual path for which the step-error estimate holds [-]: the
#: Richardson estimate assumes the error's leading term c·Δt^p, which needs a step below the
#: fastest time constant of the drive it integrates; beyond it the estimate can be small while
#: the run misses the dynamics altogether (Δt = 1 s gave an estimate under 5 % of σ_M).
RICHARDSON_STEP_LIMIT = 1.0
#: Default largest record [steps]: the per-step loop holds the linear record and the residual
#: as Python floats (~100 bytes a step).
MAX_STEPS = 20_000_000


# -- the creep law at one speed, as scalar Python math --------------------------------------


@dataclasses.dataclass(frozen=True)
class _Law:
    name: str
    force: object  # F(w, T) [N] for T > 0, scalar Python math
    w0: float  # operating slip velocity [m/s]
    f0: float  # F(w0, T0) [N]
    slope: float  # ∂F/∂w at the operating point [N s/m]
    sens: float  # ∂F/∂T at fixed creep [-]
    optimum: object  # T (array) → w_opt (array) [m/s]; inf without optimum
    t0: float  # static load T0 [N]


def _scalar_force(adhesion, speed):
    """``F(w, T)`` [N] of the law of ``adhesion`` at ``speed`` for one sample with T > 0, in
    scalar Python math (the per-step loop calls it once a step; the array law of
    :func:`railstoch.creep_force` costs microseconds a call). The same formulas as
    :mod:`railstoch.adhesion`, checked against it by the tests."""
    name = law_name(adhesion)
    if name == "constant":
        beta = adhesion.creep_slope

        def force(w, load):
            return beta * w * load
    elif name == "kalker":
        c = adhesion.creep_stiffness / (speed * adhesion.static_wheel_load)

        def force(w, load):
            return c * w * load
    elif name == "polach":
        mus, ratio, decay = adhesion.static_friction, adhesion.friction_ratio, adhesion.friction_decay
        ka, ks = adhesion.adhesion_reduction, adhesion.slip_reduction
        # ε = (4π/3) K_c (|w|/v) / (T0 μ): the Hertz scaling a² b ∝ T takes T out of ε
        scale = (4.0 * math.pi / 3.0) * contact_factor(adhesion) / (speed * adhesion.static_wheel_load)
        exp, atan, two_pi = math.exp, math.atan, 2.0 / math.pi

        def force(w, load):
            wa = -w if w < 0.0 else w
            mu = mus * ((1.0 - ratio) * exp(-decay * wa) + ratio)
            eps = scale * wa / mu
            kae = ka * eps
            f = two_pi * load * mu * (kae / (1.0 + kae * kae) + atan(ks * eps))
            return -f if w < 0.0 else f
    else:  # a law without a scalar form: the array law, one sample at a time (slow)
        def force(w, load):
            return float(creep_force(adhesion, w, load, speed))
    return force


def _optimum(adhesion, speed):
    """``T`` (array) → :math:`w_{opt}(T)` [m/s] of the law at ``speed`` (inf without optimum)."""
    t0 = adhesion.static_wheel_load
    loads = np.array([t0, 0.25 * t0, 0.5 * t0, 2.0 * t0])
    w_opt = np.asarray(adhesion_optimum(adhesion, loads, speed)[0], float)
    if np.all(w_opt == w_opt[0]) or np.allclose(w_opt, w_opt[0], rtol=1e-9, atol=0):
        value = float(w_opt[0])  # independent of the load (Polach's law with Hertz-scaled contact)
        return lambda load: np.full(np.shape(load), value)

    def per_sample(load):  # a law whose optimum moves with the load: per sample, in blocks
        load = np.asarray(load, float)
        out = np.full(load.shape, np.inf)
        loaded = load > 0
        idx = np.flatnonzero(loaded)
        for start in range(0, idx.size, 4096):
            part = idx[start:start + 4096]
            out[part] = adhesion_optimum(adhesion, load[part], speed)[0]
        return out

    return per_sample


def _creep_law(adhesion, speed):
    """The law of ``adhesion`` at ``speed`` with its operating point and tangent."""
    if law_name(adhesion) == "constant" and not adhesion.creep_slope > 0:
        raise ParameterError(f"`creep_slope` must be > 0 [s/m] for a nonlinear run, got {shown(adhesion.creep_slope)}")
    t0 = adhesion.static_wheel_load
    w0 = float(operating_point(adhesion, speed))  # raises beyond the adhesion optimum, naming the speed
    slope, sens = (float(x) for x in linearisation(adhesion, speed))
    force = _scalar_force(adhesion, speed)
    return _Law(law_name(adhesion), force, w0, force(w0, t0), slope, sens, _optimum(adhesion, speed), t0)


# -- the residual path: drive (+ controller, lag) driven by the force residual N -------------


def _residual_system(drive, sens, controller):
    """The drive block with its ``T`` input replaced by the force residual ``N`` [N]."""
    inputs = list(drive.input_labels)
    if "T" not in inputs:
        raise SignalError(f"the drive block must take the input T [N]; it takes {', '.join(inputs)}")
    j = inputs.index("T")
    b = np.array(drive.B, float)
    d = np.array(drive.D, float)
    b[:, j] /= sens  # N enters where k_T·T̃ does
    d[:, j] /= sens
    names = inputs.copy()
    names[j] = "N"
    block = ct.ss(drive.A, b, drive.C, d, inputs=names, outputs=drive.output_labels,
                  states=drive.state_labels, name=drive.name)
    if controller is None:
        return block
    return connect_blocks([block, controller], noise_inputs=("N",), name="drive_and_controller")


def _etd2_coefficients(a, b, dt):
    r"""(:math:`\Phi`, :math:`G_0`, :math:`G_1`) with :math:`G_0 = \int_0^h e^{A(h-s)}ds\,b`,
    :math:`G_1 = \frac1h\int_0^h e^{A(h-s)}s\,ds\,b`, from one block exponential."""
    n = a.shape[0]
    big = np.zeros((n + 2, n + 2))
    big[:n, :n] = a * dt
    big[:n, n] = b * dt
    big[n, n + 1] = 1.0
    e = scipy.linalg.expm(big)
    return e[:n, :n], e[:n, n], e[:n, n + 1]


class _ResidualPath:
    """ETD2 recursion of the residual path, in modal coordinates where they are well conditioned."""

    def __init__(self, system, dt, slip_row):
        a = np.asarray(system.A, float)
        b = np.asarray(system.B, float)[:, list(system.input_labels).index("N")]
        self.c = np.asarray(system.C, float)
        self.d = np.asarray(system.D, float)[:, list(system.input_labels).index("N")]
        self.dt = dt
        self.eig = np.linalg.eigvals(a)
        phi, g0, g1 = _etd2_coefficients(a, b, dt)
        self.phi, self.f0, self.f1 = phi, g0 + g1, -g1  # x_{k+1} = Φ x_k + f0 N_k + f1 N_{k-1}
        self.slip_row = np.asarray(slip_row, float)
        self.modal = self._modes(a)

    def _modes(self, a):
        lam, v = np.linalg.eig(a)
        v = v / np.linalg.norm(v, axis=0)
        cond = np.linalg.cond(v)
        if not np.isfinite(cond) or cond > MODAL_CONDITION_LIMIT:
            return False
        real = np.flatnonzero(lam.imag == 0)
        pairs = np.flatnonzero(lam.imag > 0)
        if len(real) + 2 * len(pairs) != lam.size:
            return False
        keep = np.concatenate([real, pairs])
        weight = np.where(np.isin(keep, pairs), 2.0, 1.0)  # Re(2q) for a conjugate pair
        w = np.linalg.inv(v)[keep]
        self.mu = np.exp(lam[keep] * self.dt)
        self.n_real = len(real)
        self.m0 = w @ self.f0
        self.m1 = w @ self.f1
        self.out = (self.c @ v[:, keep]) * weight
        self.slip = (self.slip_row @ v[:, keep]) * weight
        return True

    def residual(self, law, w_lin, t_lin):
        """The residual sequence :math:`N_k` [N] along the linear record (the per-step loop)."""
        if not self.modal:
            return _matrix_loop(self, law, w_lin, t_lin)
        loop = _modal_loop(self.n_real, len(self.mu) - self.n_real)

        def scalars(values):
            return [float(z.real) if i < self.n_real else complex(z) for i, z in enumerate(values)]

        args = (scalars(self.mu), scalars(self.slip * self.m0), scalars(self.slip * self.m1))
        return np.asarray(loop(w_lin.tolist(), t_lin.tolist(), *args, law.w0, law.t0, law.f0, law.slope,
                               law.sens, law.force))

    def outputs(self, residual, rows):
        """Records (k × len(rows)) of the outputs ``rows`` of the residual path for ``residual``."""
        k = residual.size
        rows = list(rows)
        prev = np.concatenate([residual[:1], residual[:-1]])
        ys = np.zeros((k, len(rows)))
        if self.modal:
            for i, mu in enumerate(self.mu):
                force = self.m0[i] * residual + self.m1[i] * prev
                if i < self.n_real:
                    force, mu = force.real, mu.real
                q = np.zeros(k, force.dtype)
                q[1:] = scipy.signal.lfilter([1.0], [1.0, -mu], force)[:-1]
                for j, row in enumerate(rows):
                    g = self.out[row, i]
                    ys[:, j] += g.real * q.real - g.imag * q.imag if i >= self.n_real else g.real * q
        else:
            n = self.phi.shape[0]
            x = np.zeros((k, n))
            xk = np.zeros(n)
            for j in range(k):
                x[j] = xk
                xk = self.phi @ xk + self.f0 * residual[j] + self.f1 * prev[j]
            ys = x @ self.c[rows].T
        return ys + np.outer(residual, self.d[rows])


@functools.cache
def _modal_loop(n_real, n_pairs):
    """The per-step loop for ``n_real`` real modes and ``n_pairs`` complex pairs, written out.

    Each mode is a scalar :math:`p_i` (a float for a real mode, a complex number for one mode
    of a conjugate pair), scaled by its share of the slip velocity, so that a step is a few
    scalar multiply-adds and one evaluation of the law, with no inner loop over the modes.
    """
    idx = range(n_real + n_pairs)
    unpack = "\n".join(f"    m{i}, a{i}, b{i} = mu[{i}], ca[{i}], cb[{i}]" for i in idx)
    start = "\n".join(f"    p{i} = {'0.0' if i < n_real else '0j'}" for i in idx)
    terms = [f"p{i}" if i < n_real else f"p{i}.real" for i in idx]
    update = "\n".join(f"        p{i} = m{i} * p{i} + a{i} * n + b{i} * prev" for i in idx)
    source = f"""
def loop(wl, tl, mu, ca, cb, w0, t0, f0, slope, sens, force):
{unpack}
{start}
    c = f0 - slope * w0
    out = []
    push = out.append
    load = t0 + tl[0]
    w = w0 + wl[0]
    prev = (force(w, load) if load > 0.0 else 0.0) - c - slope * w - sens * tl[0]  # N_-1 = N_0
    for x, t in zip(wl, tl):
        w = w0 + x + {' + '.join(terms) or '0.0'}
        load = t0 + t
        n = (force(w, load) if load > 0.0 else 0.0) - c - slope * w - sens * t
{update}
        prev = n
        push(n)
    return out
"""
    namespace = {}
    exec(compile(source, f"<railstoch.nonlinear loop of {n_real} real modes, {n_pairs} pairs>", "exec"),
         namespace)  # the source above, for this number of modes
    return namespace["loop"]


def _matrix_loop(path, law, w_lin, t_lin):
    """The per-step loop on the real state (used when the modal matrix is ill-conditioned)."""
    phi, f0, f1, c = path.phi, path.f0, path.f1, path.slip_row
    x = np.zeros(phi.shape[0])
    out = np.empty(w_lin.size)
    prev = None
    for k in range(w_lin.size):
        w = law.w0 + w_lin[k] + float(c @ x)
        load = law.t0 + t_lin[k]
        n = (law.force(w, load) if load > 0.0 else 0.0) - law.f0 - law.slope * (w - law.w0) - law.sens * t_lin[k]
        prev = n if prev is None else prev
        x = phi @ x + f0 * n + f1 * prev
        prev = n
        out[k] = n
    return out


# -- the run -------------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True, eq=False)
class NonlinearRun:
    r"""A nonlinear run next to the linear one on the same realisation.

    Attributes
    ----------
    speed : float
        :math:`v` [m/s].
    dt : float
        Step :math:`\Delta t` [s].
    law : str
        The creep-force law (``adhesion.law``).
    time : ndarray
        Sample times [s] (the whole record, settling included).
    settle : float
        Time [s] before which the statistics ignore the record.
    linear : dict of ndarray
        The linear records: ``M`` [N m], ``T`` [N], ``slip_velocity`` [m/s] (fluctuations)
        and any further output asked for.
    nonlinear : dict of ndarray
        The nonlinear records: ``M`` [N m] (fluctuation), ``slip_velocity`` [m/s] (total
        :math:`w_0 + \tilde w`), ``normal_load`` [N] (total, clipped at 0), ``creep_force``
        [N] (total: the law's value :math:`F(w, T, v)`; with a ``relaxation_length`` the force
        on the wheelset follows it with the lag :math:`L/v`) and the further outputs.
    sigma : dict
        Per quantity ``"M"`` [N m], ``"T"`` [N]: ``{"lyapunov", "record", "linear",
        "nonlinear"}`` (the Lyapunov σ, the exact σ of the recorded value, the sample σ of
        the linear and of the nonlinear record); ``T``'s nonlinear σ is that of the clipped
        load. With rigid contact ``T`` is recorded as the mean over each step: its Lyapunov
        σ is ``inf``, its ``record`` σ the finite, step-dependent σ of the step mean.
    mean_shift : float
        Mean of the nonlinear :math:`\tilde M` minus that of the linear one [N m].
    macro_slip_share : float
        Share of the samples with :math:`|w| \ge w_\mathrm{opt}(T)`, beyond the adhesion
        optimum of the law at the sample's load [-] (0 for laws without an optimum).
    unloading_share : float
        Share of the samples with :math:`T_0 + \tilde T \le 0` [-].
    step_error : float
        Bound on the error of the nonlinear σ_M from the step [N m] (NaN when not
        computed): the Richardson estimate of the rms error of the nonlinear record,
        :math:`\mathrm{rms}(\tilde M_{\Delta t} - \tilde M_{2\Delta t})/(2^p - 1)`, which bounds
        the error of its sample σ (:math:`|\mathrm{std}(a) - \mathrm{std}(b)| \le
        \mathrm{rms}(a - b)`). The difference of the two σ's themselves is no estimate:
        it mixes errors of random sign and does not scale with the step.
    sigma_coarse : float
        Nonlinear σ_M of the same realisation at the step :math:`2\Delta t` [N m].
    method : str
        How the residual path was stepped (``"modal"`` or ``"matrix"``).
    operating_slip : float
        :math:`w_0` [m/s], the slip velocity of the operating point.
    optimum_slip : float
        :math:`w_{opt}` [m/s], the slip velocity of the adhesion optimum at the static load
        (``inf`` for laws without an optimum).
    order : int
        Order :math:`p` of the step error: 2 with a Hertz contact, 1 with rigid contact
        (its :math:`\tilde T` has a white-noise part; see the module notes).
    fastest_rate : float
        :math:`\max|\lambda|` [1/s] of the residual path (drive, relaxation lag and
        controller): the step-error estimate holds for
        :math:`\Delta t\max|\lambda| \le` :data:`RICHARDSON_STEP_LIMIT`.

    Examples
    --------
    >>> import railstoch as rs
    >>> run = rs.simulate_nonlinear(rs.default_scenario(), 20.0, duration=2.0, rng=1)
    >>> sorted(run.sigma), sorted(run.sigma["M"]), run.law, run.method
    (['M', 'T'], ['linear', 'lyapunov', 'nonlinear', 'record'], 'constant', 'modal')
    >>> run.nonlinear["M"].shape == run.time.shape
    True
    """

    speed: float
    dt: float
    law: str
    time: np.ndarray
    settle: float
    linear: dict
    nonlinear: dict
    sigma: dict
    mean_shift: float
    macro_slip_share: float
    unloading_share: float
    step_error: float
    sigma_coarse: float
    method: str
    operating_slip: float
    optimum_slip: float
    order: int
    fastest_rate: float = math.nan

    def table(self):
        """The comparison as lines of text (σ's, shares, step error).

        Examples
        --------
        >>> import railstoch as rs
        >>> run = rs.simulate_nonlinear(rs.default_scenario(), 20.0, duration=1.0, rng=1)
        >>> print(run.table()[0])
        quantity     Lyapunov σ  linear run σ  nonlinear σ
        """
        lines = [f"{'quantity':<12} {'Lyapunov σ':>10} {'linear run σ':>13} {'nonlinear σ':>12}"]
        for name, unit in ((name, SIGNAL_UNITS[name]) for name in ("M", "T")):
            s = self.sigma[name]
            exact = s["lyapunov"] if math.isfinite(s["lyapunov"]) else s["record"]
            lines.append(f"{name + ' [' + unit + ']':<12} {exact:>10.6g} {s['linear']:>13.6g} "
                         f"{s['nonlinear']:>12.6g}")
        if not math.isfinite(self.sigma["T"]["lyapunov"]):
            lines.append(f"(rigid contact: T̃ is recorded as its mean over each step of {self.dt:.3g} [s]; its "
                         "σ is that of the step mean, the Lyapunov σ of T̃ being infinite)")
        lines.append(f"nonlinear mean of M̃ minus linear: {self.mean_shift:.6g} [N m]")
        lines.append(f"macro-slip (|w| beyond the adhesion optimum): {self.macro_slip_share:.4%} of the time")
        lines.append(f"wheel unloaded (T0 + T̃ <= 0): {self.unloading_share:.4%} of the time")
        if math.isfinite(self.step_error):
            lines.append(f"step error of the nonlinear σ_M: at most {self.step_error:.3g} [N m] (Richardson, "
                         f"Δt = {self.dt:.3g} [s] vs 2Δt, order {self.order})")
        return lines


def _default_settle(path):
    slowest = float(np.min(np.abs(path.eig.real))) if path.eig.size else math.inf
    return SETTLE_TIME_CONSTANTS / slowest if slowest > 0 else 0.0


def _linear_models(scenario, speed, controller, recorded):
    """The linear system (input ``w``, outputs ``recorded``) and the drive block at ``speed``.

    With a ``controller`` the system is the closed loop of :func:`railstoch.traction_plant`
    and the controller, connected by signal names, and the drive block has the input
    ``M_motor``.
    """
    a, r = scenario.adhesion, scenario.vehicle.wheel_radius
    drive = drive_model(scenario.drive, a, r, speed=speed, motor_input=controller is not None)
    _check_outputs(recorded, drive)
    if controller is None:
        return track_vehicle_system(scenario, speed, outputs=recorded), drive
    if not controller.isctime():
        raise SignalError("the controller must be a continuous-time control.StateSpace")
    if list(controller.output_labels) != ["M_motor"]:
        raise SignalError(f"the controller must have the one output 'M_motor' [N m]; it has "
                          f"{', '.join(controller.output_labels)}")
    measured = list(controller.input_labels)
    for name in measured:
        if name not in drive.output_labels:
            raise SignalError(f"the controller's input {name!r} is no drive output; the drive measures "
                              f"{', '.join(drive.output_labels)}")
    plant = traction_plant(scenario, speed, outputs=list(dict.fromkeys(recorded + measured)))
    closed = ct.interconnect([plant, controller], inputs=["w"], outputs=recorded, name="closed_loop")
    return closed, drive


def _check_finite(residual, dt):
    bad = np.flatnonzero(~np.isfinite(residual))
    if bad.size:
        raise ParameterError(
            f"the nonlinear run diverged at t = {bad[0] * dt:.4g} [s]: the step `dt` = {dt:.3g} [s] is too long "
            "for the law's departure from its tangent (the explicit part of the step); shorten `dt` [s]")


def run_warnings(run):
    """The warnings of a :class:`NonlinearRun`, as one-line messages (the command prints them)."""
    messages = []
    if run.unloading_share > 0:
        messages.append(f"the wheel is unloaded (T0 + T̃ <= 0) {run.unloading_share:.3%} of the time: the creep force "
                        "is 0 there, but the vertical model stays linear and no longer holds")
    if run.dt * run.fastest_rate > RICHARDSON_STEP_LIMIT:
        messages.append(f"the step Δt = {run.dt:.3g} [s] is longer than the drive's fastest time constant "
                        f"{1.0 / run.fastest_rate:.3g} [s]: the run does not resolve it and its step-error estimate "
                        "does not hold; shorten `dt` [s]")
    if math.isfinite(run.step_error) and run.step_error > STEP_ERROR_WARNING * run.sigma["M"]["nonlinear"]:
        messages.append(f"the step error of the nonlinear σ_M may be up to {run.step_error:.3g} [N m] "
                        f"({run.step_error / run.sigma['M']['nonlinear']:.0%} of it): shorten `dt` [s]")
    return messages


def _check_outputs(recorded, drive):
    for name in recorded:
        if name != "T" and name not in drive.output_labels:
            raise SignalError(f"the drive has no output {name!r}; outputs are {', '.join(drive.output_labels)}")


def _coarse_record(path_system, law, rec, w_lin, t_lin, dt, r, names, factor=2):
    """Nonlinear M̃ of the same realisation at the step ``factor``·Δt (every ``factor``-th sample)."""
    k = (len(rec) // factor) * factor
    w2 = w_lin[:k:factor]
    if "T" in rec.step_mean:  # a step mean over factor·Δt is the mean of the step means
        t2 = t_lin[:k].reshape(-1, factor).mean(axis=1)
    else:
        t2 = t_lin[:k:factor]
    path = _ResidualPath(path_system, factor * dt, r * np.asarray(path_system.C, float)[names.index("omega_k")])
    ys = path.outputs(path.residual(law, w2, t2), [names.index("M")])
    return rec["M"][:k:factor] + ys[:, 0]


def _method_order(step_mean_load):
    r"""Order of the step error of the nonlinear run [-]: 2, or 1 when ``T`` is a step mean.

    With a Hertz contact :math:`\tilde T(t)` is continuous and the ETD2 step is of order
    2. With rigid contact :math:`\tilde T` has a white-noise part, which enters the law
    through its mean over the step: the creep force is then a product of the slip with a
    white noise, and the step error falls only as :math:`\Delta t` (measured: the rms
    record differences between Δt, 2Δt and 4Δt fall by 1.9–2.3 per halving with rigid
    contact, by 3.4–5 with Hertz contact).

    Examples
    --------
    >>> _method_order(False), _method_order(True)
    (2, 1)
    """
    return 1 if step_mean_load else 2


@guarded("the nonlinear run")
def simulate_nonlinear(scenario, speed, *, dt=None, duration=None, n_steps=None, rng=None, controller=None,
                       outputs=(), settle=None, error_estimate=True, max_steps=MAX_STEPS):
    r"""Run the drive under the full creep-force law beside the linear model, on one realisation.

    The track filter and the vertical model are the linear model's, realised by
    :func:`railstoch.simulate` (the same record for the same ``rng`` and step); the drive
    is integrated with the full law of ``scenario.adhesion`` with the normal load clipped at
    zero (see the module notes for the method, its step error and its limitations).

    Parameters
    ----------
    scenario : Scenario
        Vehicle, track, irregularity, drive and adhesion data (a wheelset scenario).
    speed : float
        :math:`v` [m/s].
    dt : float, optional
        Step [s]; by default :func:`railstoch.default_time_step` of the linear system.
    duration : float, optional
        Record length [s]; or give ``n_steps``.
    n_steps : int, optional
        Number of samples.
    rng : numpy.random.Generator, int or None
        Source of randomness (SPEC 7), as for :func:`railstoch.simulate`.
    controller : control.StateSpace, optional
        A linear traction controller: inputs named after drive outputs it measures (e.g.
        ``slip_velocity`` [m/s] or ``omega_k`` [rad/s]), one output ``M_motor`` [N m] added
        to the motor torque; the same object that closes the linear loop by signal names.
    outputs : sequence of str
        Further drive outputs to record (``omega``, ``omega_k``, ``twist``, ...).
    settle : float, optional
        Time [s] left out of the statistics; by default five times the slowest time
        constant of the drive.
    error_estimate : bool
        Also run at :math:`2\Delta t` for the Richardson estimate of the step error.
    max_steps : int
        Largest record accepted [steps].

    Returns
    -------
    NonlinearRun

    Warns
    -----
    UnloadingWarning
        If the wheel is unloaded part of the time.
    RailstochWarning
        If the step-error bound exceeds :data:`STEP_ERROR_WARNING` of the nonlinear σ_M.

    Examples
    --------
    The paper's constant law departs from its tangent only by the product β w̃ T̃, second
    order in σ_w̃/w0 and σ_T̃/T0 (1.6 % each for the default scenario at 10 m/s): the nonlinear
    σ_M is the linear one of the same realisation to a fraction of a percent (at 30 m/s,
    where both ratios are 6 %, to about 1.5 %).

    >>> import railstoch as rs
    >>> run = rs.simulate_nonlinear(rs.default_scenario(), 10.0, duration=5.0, rng=2)
    >>> s = run.sigma["M"]
    >>> bool(abs(s["nonlinear"] / s["linear"] - 1) < 0.01)
    True
    """
    scenario_argument(scenario)
    if scenario.bogie is not None:
        raise ParameterError("the nonlinear run drives one wheelset; the scenario has a [bogie] section")
    v = check_speed("speed", speed)
    if controller is not None:
        instance("controller", controller, ct.StateSpace, "a control.StateSpace with the output M_motor")
    extra = names_argument("outputs", outputs)
    max_steps = count("max_steps", max_steps, minimum=2, unit="steps")
    law = _creep_law(scenario.adhesion, v)
    r = scenario.vehicle.wheel_radius
    t0 = scenario.adhesion.static_wheel_load
    if not law.sens > 0:
        raise ParameterError(f"the load sensitivity ∂F/∂T of the law must be > 0 [-] for a nonlinear run, "
                             f"got {law.sens!r}")

    recorded = list(dict.fromkeys(["T", "M", "omega_k", *extra]))
    system, drive = _linear_models(scenario, v, controller, recorded)
    check_stability(system)  # names the closed loop, or the scenario's own system
    residual_system = _residual_system(drive, law.sens, controller)
    res_outputs = list(residual_system.output_labels)
    check_stability(residual_system)
    dt = default_time_step(system) if dt is None else positive("dt", dt, "s")

    path = _ResidualPath(residual_system, dt, r * np.asarray(residual_system.C, float)[res_outputs.index("omega_k")])
    settle = _default_settle(path) if settle is None else nonnegative("settle", settle, "s")
    if duration is not None and n_steps is None and not positive("duration", duration, "s") / dt <= max_steps:
        # simulate's advice to stream does not apply: the nonlinear run keeps its whole record
        raise ParameterError(f"`duration` / `dt` = {duration / dt:.6g} steps, more than `max_steps` = {max_steps}: "
                             "raise `dt` [s], shorten `duration` [s] or pass a larger `max_steps`")
    rec = simulate(system, dt=dt, duration=duration, n_steps=n_steps, rng=rng, max_steps=max_steps)
    first = int(math.ceil(settle / dt - 1e-9))
    if rec.values.shape[0] - first < 2:
        raise ParameterError(f"the record of {len(rec)} steps of {dt:.6g} [s] is not longer than `settle` = "
                             f"{settle:g} [s]: lengthen `duration` [s] or shorten `settle` [s]")
    w_lin = r * rec["omega_k"]
    t_lin = rec["T"]
    residual = path.residual(law, w_lin, t_lin)
    _check_finite(residual, dt)
    wanted = list(dict.fromkeys(["M", "omega_k", *extra]))
    ys = path.outputs(residual, [res_outputs.index(name) for name in wanted])

    def nonlinear(name):
        return rec[name] + ys[:, wanted.index(name)]

    m_nl = nonlinear("M")
    slip = law.w0 + w_lin + ys[:, wanted.index("omega_k")] * r
    load = np.maximum(t0 + t_lin, 0.0)
    # the tangent plus the residual is the law's force; where the wheel is unloaded it is 0 exactly
    force = np.where(load > 0, law.f0 + law.slope * (slip - law.w0) + law.sens * t_lin + residual, 0.0)
    keep = slice(first, None)
    cov = covariance(system, outputs=["M", "T"])
    sigma = {
        "M": {"lyapunov": cov.std("M"), "record": math.sqrt(rec.record_variance["M"]),
              "linear": float(np.std(rec["M"][keep])), "nonlinear": float(np.std(m_nl[keep]))},
        "T": {"lyapunov": cov.std("T"), "record": math.sqrt(rec.record_variance["T"]),
              "linear": float(np.std(t_lin[keep])), "nonlinear": float(np.std(load[keep] - t0))},
    }
    w_opt = np.asarray(law.optimum(load[keep]), float)
    macro = float(np.mean(np.abs(slip[keep]) >= w_opt))
    unloaded = float(np.mean(t0 + t_lin[keep] <= 0.0))
    step_error = coarse = math.nan
    order = _method_order("T" in rec.step_mean)
    if error_estimate:
        m2 = _coarse_record(residual_system, law, rec, w_lin, t_lin, dt, r, res_outputs)
        start = -(-first // 2)
        coarse = float(np.std(m2[start:]))
        # Richardson: the record at Δt is off by about (M(Δt) - M(2Δt))/(2^p - 1); its rms bounds
        # the error of the sample σ, |std(a) - std(b)| <= rms(a - b).
        step_error = float(np.sqrt(np.mean((m_nl[: 2 * m2.size : 2][start:] - m2[start:]) ** 2))) / (2**order - 1)
    lin = {"M": rec["M"], "T": t_lin, "slip_velocity": w_lin, **{name: rec[name] for name in extra}}
    nl = {"M": m_nl, "slip_velocity": slip, "normal_load": load, "creep_force": force,
          **{name: nonlinear(name) for name in extra}}
    run = NonlinearRun(
        speed=v, dt=dt, law=law.name, time=rec.time, settle=first * dt, linear=lin, nonlinear=nl, sigma=sigma,
        mean_shift=float(np.mean(m_nl[keep]) - np.mean(rec["M"][keep])), macro_slip_share=macro,
        unloading_share=unloaded, step_error=float(step_error), sigma_coarse=float(coarse), order=order,
        method="modal" if path.modal else "matrix", operating_slip=law.w0,
        optimum_slip=float(law.optimum(np.array([t0]))[0]), fastest_rate=float(np.max(np.abs(path.eig))),
    )
    for message in run_warnings(run):
        warnings.warn(message, UnloadingWarning if message.startswith("the wheel") else RailstochWarning,
                      stacklevel=3)
    return run


# -- the figure ------------------------------------------------------------------------------


#: Samples drawn in the zoom panel of :func:`plot_nonlinear` (about 0.6 s at the default step).
ZOOM_SAMPLES = 2000


@guarded("the nonlinear-run figure")
def plot_nonlinear(run, *, mean_torque=None, title=None, zoom_samples=ZOOM_SAMPLES):
    r"""Both records of a :class:`NonlinearRun`: linear and nonlinear shaft torque, and the slip.

    Top: :math:`M_0 + \tilde M(t)` of the linear and of the nonlinear run over the whole
    record (a min/max envelope for long records); middle: a zoom window of the first
    ``zoom_samples`` samples after the settling time; bottom: the slip velocity of both runs
    in the same window.

    Parameters
    ----------
    run : NonlinearRun
    mean_torque : float, optional
        :math:`M_0` [N m] added to both fluctuations (0 by default: fluctuations only).
    title : str, optional
    zoom_samples : int
        Samples in the zoom window [-].

    Returns
    -------
    matplotlib.figure.Figure

    Examples
    --------
    >>> import matplotlib
    >>> matplotlib.use("Agg")
    >>> import railstoch as rs
    >>> sc = rs.default_scenario()
    >>> run = rs.simulate_nonlinear(sc, 20.0, duration=1.0, rng=1, error_estimate=False)
    >>> fig = plot_nonlinear(run, mean_torque=sc.mean_shaft_torque)
    >>> len(fig.axes)
    3
    """
    from matplotlib.figure import Figure

    instance("run", run, NonlinearRun, "a NonlinearRun (simulate_nonlinear)")
    m0 = 0.0 if mean_torque is None else float(mean_torque)
    zoom_samples = count("zoom_samples", zoom_samples, minimum=2, unit="samples")
    t = run.time
    fig = Figure(figsize=(10, 8), layout="constrained")
    ax, axz, axs = fig.subplots(3, 1)
    records = (("linear", run.linear["M"], "C0"), ("nonlinear", run.nonlinear["M"], "C3"))
    bins = 2000
    for label, m, color in records:
        s = run.sigma["M"]["linear" if label == "linear" else "nonlinear"]
        text = f"{label}, σ = {s:.4g} [N m]"
        if t.size > 50 * bins:
            parts = np.array_split(np.arange(t.size), bins)
            tb = np.array([t[p[0]] for p in parts])
            ax.fill_between(tb, m0 + np.array([m[p].min() for p in parts]), m0 + np.array([m[p].max() for p in parts]),
                            color=color, alpha=0.4, linewidth=0.5, label=text + ", min/max")
        else:
            ax.plot(t, m0 + m, color=color, linewidth=0.5, alpha=0.8, label=text)
    ax.axvspan(t[0], run.settle, color="0.85", zorder=0, label="settling (not in the statistics)")
    ax.set_xlim(t[0], t[-1])
    ax.set_xlabel("time t [s]")
    ax.set_ylabel(f"M0 + M̃ [{SIGNAL_UNITS['M']}]" if mean_torque is not None else f"M̃ [{SIGNAL_UNITS['M']}]")
    ax.legend(loc="lower right", fontsize="small")
    first = int(round(run.settle / run.dt))
    window = slice(first, min(t.size, first + zoom_samples))
    for label, m, color in records:
        axz.plot(t[window], m0 + m[window], color=color, linewidth=0.9, label=label)
    axz.set_xlabel("time t [s]")
    axz.set_ylabel(ax.get_ylabel())
    axz.set_title(f"zoom: {t[window][0]:.4g} to {t[window][-1]:.4g} [s]", fontsize="small", loc="left")
    axz.legend(loc="lower right", fontsize="small")
    axs.plot(t[window], run.operating_slip + run.linear["slip_velocity"][window], color="C0", linewidth=0.9,
             label="linear")
    axs.plot(t[window], run.nonlinear["slip_velocity"][window], color="C3", linewidth=0.9, label="nonlinear")
    if math.isfinite(run.optimum_slip):
        axs.axhline(run.optimum_slip, color="k", linestyle="--", linewidth=1.0,
                    label=f"adhesion optimum at T0, {run.optimum_slip:.3g} [m/s]")
    axs.set_xlabel("time t [s]")
    axs.set_ylabel(f"slip velocity w [{SIGNAL_UNITS['slip_velocity']}]")
    axs.legend(loc="lower right", fontsize="small")
    for axis in (ax, axz, axs):
        axis.grid(True, alpha=0.3)
    fig.suptitle(title or (f"nonlinear run, law {run.law!r}, v = {run.speed:g} [m/s], Δt = {run.dt:.3g} [s]; "
                           f"macro-slip {run.macro_slip_share:.2%}, unloaded {run.unloading_share:.2%}"))
    return fig
