"""The main job: σ of the shaft torque, mean torque and dynamic factor at each speed."""

from __future__ import annotations

import dataclasses
import math
import warnings

import numpy as np

from ._errors import AccuracyError, ParameterError, StabilityError
from ._validate import guarded, instance, real_array, shown
from ._warnings import PlausibilityWarning, RailstochWarning, UnloadingWarning
from .covariance import covariance, upcrossing_rate
from .loads import UNLOADING_SIGMAS, dynamic_factor, exceedance_probability, level
from .parameters import check_speed, scenario_plausibility
from .quantities import RENAMED_RESULTS, RESULT_UNITS  # the SpeedResult fields, declared once in the registry
from .scenario import Scenario
from .study import evaluate
from .system import explain_instability, track_vehicle_system

__all__ = ["SpeedResult", "analyze", "RESULT_UNITS", "ROUTES", "UNLOADING_SIGMAS", "choose_route", "result_warnings",
           "route_summary", "unloading_message"]


#: The numerical routes of :func:`analyze`, as recorded in :attr:`SpeedResult.route`.
ROUTES = {
    "lyapunov": "one Lyapunov equation per speed (track_vehicle_system, covariance)",
    "batched": "all speeds at once by the batched engine, with its error estimate and exact fallback (docs/studies.md)",
}

#: Fewest speeds for which ``method="auto"`` takes the batched engine [-]. Its fixed cost
#: (the engine set up for the scenario, ~3 ms of CPU) is about that of one Lyapunov solve
#: with the build of its system (~3 ms), while each further speed costs it microseconds:
#: measured (benchmarks/bench_analyze.py, rigid and Hertz contact) lyapunov/batched = 0.85–0.9
#: at one speed, 1.5–1.9 at two, 22 at 32. One speed stays with the single Lyapunov solve.
AUTO_BATCHED_SPEEDS = 2


@dataclasses.dataclass(frozen=True)
class SpeedResult:
    """Results at one running speed, SI units (see :data:`RESULT_UNITS`).

    ``sigma_T`` and ``sigma_F_k`` are ``inf`` where the process
    has a white-noise component (rigid contact under an Ω⁻⁴ spectrum).
    ``exceedance_probability`` is that of :math:`M_0 + k\\sigma_M` and
    ``upcrossing_rate`` the Rice rate of up-crossings of that level.
    ``unloading_ratio`` is :math:`3\\sigma_T/T_0` [-]: at 1 or more the wheel unloads
    (``inf`` with rigid contact, where σ_T is infinite; see :attr:`wheel_unloads`).
    The standard deviations are named ``sigma_<signal>`` as in the studies (``sigma_M``,
    ``sigma_T``, ``sigma_F_k``, ``sigma_u``); the former names ``sigma_shaft_torque``,
    ``sigma_wheel_force``, ``sigma_tractive_force`` and ``sigma_unevenness`` still read, with a
    ``DeprecationWarning``.
    ``route`` names the numerical route that produced the figures (see :data:`ROUTES`):
    ``"lyapunov"`` (one Lyapunov solve at this speed) or ``"batched"`` (the batched study
    engine). A speed the batched engine hands back to the exact solver because its error
    estimate is too large says ``"lyapunov"``.

    Examples
    --------
    >>> from railstoch import default_scenario
    >>> [r] = analyze(default_scenario(), [20.0])
    >>> r.speed, RESULT_UNITS["sigma_M"]
    (20.0, 'N m')
    >>> r.as_dict()["sigma_T"] is None  # inf with rigid contact: JSON null
    True
    >>> r.route  # one speed: one Lyapunov solve is the cheaper route
    'lyapunov'
    """

    speed: float
    sigma_M: float
    mean_shaft_torque: float
    dynamic_factor: float
    sigma_T: float
    sigma_F_k: float
    sigma_u: float
    exceedance_probability: float
    upcrossing_rate: float
    k: float = 3.0
    unloading_ratio: float = math.nan
    route: str = "lyapunov"

    @property
    def wheel_unloads(self):
        """True where :math:`3\\sigma_T \\ge T_0` with a finite σ_T: the linear contact model
        no longer holds."""
        return math.isfinite(self.unloading_ratio) and self.unloading_ratio >= 1.0

    def as_dict(self):
        """The fields as a dict, with non-finite values as ``None`` (JSON null)."""
        # A plain copy of the attributes (in field order): dataclasses.asdict deep-copies
        # every float, 10x the engine's time on 20 000 speeds.
        values = dict(self.__dict__)
        for key, value in values.items():
            if isinstance(value, float) and not math.isfinite(value):
                values[key] = None
        return values


def _deprecated_alias(old, new):
    def get(self):
        warnings.warn(f"SpeedResult.{old} is deprecated: use SpeedResult.{new} (one name per quantity, "
                      "sigma_<signal>: railstoch.quantities)", DeprecationWarning, stacklevel=2)
        return getattr(self, new)

    return property(get, doc=f"Deprecated alias of :attr:`{new}`.")


for _old, _new in RENAMED_RESULTS.items():
    setattr(SpeedResult, _old, _deprecated_alias(_old, _new))


@guarded("the analysis (σ_M, d) of the scenario")
def analyze(scenario, speeds=None, *, k=3.0, method="auto", vertical=None, drive=None):
    """σ of the shaft torque, mean torque and dynamic factor of a scenario at each speed.

    Parameters
    ----------
    scenario : Scenario
    speeds : sequence of float, optional
        Running speeds [m/s]; the scenario's own by default.
    k : float
        Level of the dynamic factor in standard deviations [-], >= 0 (3 in eq. 30).
    method : {"auto", "lyapunov", "batched"}
        The numerical route. ``"lyapunov"`` solves the Lyapunov equation of the
        interconnected system (:func:`~railstoch.track_vehicle_system`,
        :func:`~railstoch.covariance`) at each speed. ``"batched"`` evaluates all
        speeds at once with the study engine of :mod:`railstoch.study` (transfer
        polynomials of the cascade; the same variances to about 1e-11, see
        ``docs/studies.md``). ``"auto"`` (default) decides by the work: the batched
        engine for :data:`AUTO_BATCHED_SPEEDS` or more speeds of the built-in blocks,
        the Lyapunov route for fewer speeds; with replacement blocks the Lyapunov
        route unless ``"batched"`` is asked for. Each result records its route in
        :attr:`SpeedResult.route`.
    vertical, drive : control.StateSpace, optional
        Replacement blocks honouring the signal contract (see
        :func:`~railstoch.track_vehicle_system`), on either route.

    Returns
    -------
    list of SpeedResult

    Raises
    ------
    StabilityError
        If the system is not asymptotically stable, naming the eigenvalues.

    Examples
    --------
    >>> from railstoch import default_scenario
    >>> [r] = analyze(default_scenario(), [20.0])
    >>> r.sigma_T
    inf
    >>> bool(1.0 < r.dynamic_factor < 2.0)
    True
    >>> [b] = analyze(default_scenario(), [20.0], method="batched")
    >>> bool(abs(b.sigma_M / r.sigma_M - 1) < 1e-9), r.route, b.route
    (True, 'lyapunov', 'batched')
    >>> [x.route for x in analyze(default_scenario(), [10.0, 20.0, 30.0])]  # several speeds: one batch
    ['batched', 'batched', 'batched']
    """
    instance("scenario", scenario, Scenario, "a railstoch Scenario (load_scenario, default_scenario)")
    if getattr(scenario, "bogie", None) is not None:  # one wheelset's model would silently misread the data
        raise ParameterError(f"scenario {scenario.source} has a [bogie] section: use railstoch.analyze_bogie "
                             "(or railstoch.bogie_covariances) for its wheelsets")
    k = level(k)
    speeds = scenario.speeds if speeds is None else tuple(real_array("speeds", speeds, "m/s", min_size=0))
    speeds = tuple(check_speed("speed", v) for v in speeds)
    for message in scenario_plausibility(scenario, speeds):
        warnings.warn(message, PlausibilityWarning, stacklevel=2)
    method = choose_route(method, len(speeds), vertical=vertical, drive=drive)
    if method == "lyapunov":
        rows = [_lyapunov_row(scenario, v, vertical, drive) + ("lyapunov",) for v in speeds]
    else:
        rows = _batched_rows(scenario, speeds, k, vertical, drive) if speeds else []
    m0 = scenario.mean_shaft_torque
    t0 = scenario.adhesion.static_wheel_load
    results = [
        SpeedResult(
            speed=float(v),
            sigma_M=sigma_m,
            mean_shaft_torque=m0,
            dynamic_factor=dynamic_factor(sigma_m, m0, k),
            sigma_T=sigma_t,
            sigma_F_k=sigma_f,
            sigma_u=sigma_u,
            exceedance_probability=exceedance_probability(k),
            upcrossing_rate=upcrossing_rate(sigma_m, sigma_rate, k),
            k=float(k),
            unloading_ratio=UNLOADING_SIGMAS * sigma_t / t0,
            route=route,
        )
        for v, (sigma_m, sigma_t, sigma_f, sigma_u, sigma_rate, route) in zip(speeds, rows)
    ]
    message = unloading_message(scenario, results)
    if message:
        warnings.warn(message, UnloadingWarning, stacklevel=2)
    return results


def choose_route(method, n_speeds, *, vertical=None, drive=None):
    """The route :func:`analyze` takes: ``method`` checked, and ``"auto"`` decided by the work.

    Parameters
    ----------
    method : {"auto", "lyapunov", "batched"}
    n_speeds : int
        Number of speeds to evaluate [-].
    vertical, drive : control.StateSpace, optional
        Replacement blocks: ``"auto"`` keeps them on the Lyapunov route.

    Returns
    -------
    str
        ``"lyapunov"`` or ``"batched"``.

    Examples
    --------
    >>> choose_route("auto", 1), choose_route("auto", 40), choose_route("lyapunov", 40)
    ('lyapunov', 'batched', 'lyapunov')
    """
    custom = vertical is not None or drive is not None
    if not isinstance(method, str) or method not in ("auto", *ROUTES):
        raise ParameterError(f"`method` must be 'auto', 'lyapunov' or 'batched', got {shown(method)}")
    if method == "auto":
        return "batched" if n_speeds >= AUTO_BATCHED_SPEEDS and not custom else "lyapunov"
    return method


def route_summary(results):
    """One line naming the route(s) that produced ``results`` (for tables and reports).

    Examples
    --------
    >>> from railstoch import default_scenario
    >>> route_summary(analyze(default_scenario(), [20.0]))
    'route: lyapunov, one Lyapunov equation per speed (track_vehicle_system, covariance)'
    """
    routes = [r.route for r in results]
    if not routes:
        return ""
    main = max(ROUTES, key=routes.count)
    text = f"route: {main}, {ROUTES[main]}"
    others = [r.speed for r in results if r.route != main]
    if others:
        text += (f"; lyapunov at {', '.join(f'{v:g}' for v in others)} [m/s], where the batched engine's "
                 "error estimate sent the speed to the exact solver")
    return text


def unloading_message(scenario, results):
    """The wheel-unloading warning for a list of :class:`SpeedResult`, or ``None``.

    Examples
    --------
    >>> from railstoch import default_scenario
    >>> unloading_message(default_scenario(), analyze(default_scenario(), [20.0])) is None
    True
    """
    return unloading_at(scenario, [r.speed for r in results if r.wheel_unloads])


def unloading_at(scenario, speeds):
    """The wheel-unloading warning for the ``speeds`` [m/s] at which 3σ_T reaches T0, or ``None``
    if there are none (the one text of :func:`unloading_message` and of the sensitivities)."""
    if not speeds:
        return None
    return (f"3σ_T reaches the static wheelset load T0 = {scenario.adhesion.static_wheel_load:.6g} [N] at "
            f"{', '.join(f'{v:g}' for v in speeds)} [m/s]: the wheel unloads and the linear "
            "contact model no longer holds there")


def result_warnings(scenario, results):
    """Every warning about an analysis, as one-line messages: implausible parameters and
    speeds, and wheel unloading (the list the command line prints and writes).

    Examples
    --------
    >>> from railstoch import default_scenario
    >>> result_warnings(default_scenario(), analyze(default_scenario(), [20.0]))
    []
    """
    messages = scenario_plausibility(scenario, [r.speed for r in results])
    message = unloading_message(scenario, results)
    return messages + ([message] if message else [])


def _lyapunov_row(scenario, speed, vertical=None, drive=None):
    """(σ_M, σ_T, σ_Fk, σ_u, σ_Ṁ) at one speed from the Lyapunov equation."""
    wanted = ["M", "T", "F_k", "u"]
    system = track_vehicle_system(scenario, speed, vertical=vertical, drive=drive)
    try:
        cov = covariance(system, [y for y in wanted if y in system.output_labels])
    except StabilityError as exc:
        raise StabilityError(explain_instability(scenario, speed, vertical=vertical, drive=drive)
                             or str(exc)) from None
    std = lambda y: cov.std(y) if y in cov.outputs else math.nan  # noqa: E731 (a custom drive may lack F_k)
    return std("M"), std("T"), std("F_k"), std("u"), cov.derivative_std("M")


def _batched_rows(scenario, speeds, k, vertical=None, drive=None):
    """The same rows, and each one's route, for all speeds at once from the batched study engine."""
    produced = {"u"}  # the track filter's; a replacement block may lack T or F_k (σ NaN, as per speed)
    for block, builtin in ((vertical, ("T",)), (drive, ("M", "F_k"))):
        produced |= set(builtin) if block is None else set(getattr(block, "output_labels", builtin))
    wanted = tuple(y for y in ("M", "T", "F_k", "u") if y in produced or y == "M")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RailstochWarning)  # analyze() gives its own, per speed
        study = evaluate(scenario, {"speed": speeds}, outputs=wanted, k=k, derivative_outputs=("M",),
                         vertical=vertical, drive=drive)
    unstable = np.flatnonzero(~study["stable"])
    if unstable.size:
        # The exact route names the eigenvalues exactly as covariance() does.
        v = float(study["speed"][unstable[0]])
        raise StabilityError(explain_instability(scenario, v, vertical=vertical, drive=drive) or (
            f"scenario {scenario.source} at {v:g} [m/s] is not asymptotically stable: max Re λ = "
            f"{study['max_real_eigenvalue'][unstable[0]]:.6g} [1/s]"))
    inaccurate = np.flatnonzero(study["status"] == "inaccurate")
    if inaccurate.size:
        i = inaccurate[0]
        raise AccuracyError(
            f"at {float(study['speed'][i]):g} [m/s] neither the batched engine (estimated relative error "
            f"{float(study['error_estimate'][i]):.2g}) nor the Lyapunov solve reaches the accuracy asked",
            output="M", estimate=float(study["error_estimate"][i]))
    columns = ("sigma_M", "sigma_T", "sigma_F_k", "sigma_u", "sigma_rate_M")
    missing = np.full(len(speeds), math.nan)
    values = [study[c] if c in study.columns else missing for c in columns]
    # The engine's own fallback (route "lyapunov") is the per-case Lyapunov solve.
    routes = study["route"]
    return [tuple(float(v[i]) for v in values) + (str(routes[i]),) for i in range(len(speeds))]
