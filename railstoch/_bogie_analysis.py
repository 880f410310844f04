"""σ of the shaft torque, mean torque and dynamic factor of every wheelset of a bogie scenario.

The per-wheelset counterpart of :func:`railstoch.analyze` for a scenario with a ``[bogie]``
section, through the batched exact-delay route (:func:`railstoch.bogie_covariances`).
"""

from __future__ import annotations

import dataclasses
import math
import warnings

import numpy as np

from ._batched_bogie import bogie_covariances
from ._errors import AccuracyError, SignalError
from ._validate import scenario_argument
from ._warnings import PlausibilityWarning, UnloadingWarning
from .analysis import SpeedResult, unloading_message
from .covariance import upcrossing_rate
from .loads import UNLOADING_SIGMAS, dynamic_factor, exceedance_probability, level
from .parameters import check_speed, scenario_plausibility

__all__ = ["BogieSpeedResult", "analyze_bogie"]


@dataclasses.dataclass(frozen=True)
class BogieSpeedResult:
    """One speed of a bogie analysis.

    Attributes
    ----------
    result : SpeedResult
        The most loaded wheelset's (largest σ_M).
    wheelsets : tuple of SpeedResult
        One per wheelset, in wheelset order (1 = leading).
    positions : tuple of float
        Their distances behind the leading wheelset [m].
    most_loaded : int
        The number of the most loaded wheelset (1 = leading).

    Examples
    --------
    >>> from railstoch import Bogie, default_scenario
    >>> sc = default_scenario().replace(bogie=Bogie(2, 2.6, 3000.0, 2500.0, 1.2e6, 3.0e4))
    >>> [r] = analyze_bogie(sc, [20.0])
    >>> [w["position"] for w in r.as_dict()["wheelsets"]]
    [0.0, 2.6]
    >>> r.result.sigma_M == max(w.sigma_M for w in r.wheelsets)
    True
    """

    result: SpeedResult
    wheelsets: tuple
    positions: tuple
    most_loaded: int

    def as_dict(self):
        """The result's fields, plus ``"wheelsets"``: position, σ_M, σ_T (``None`` if infinite), d."""
        out = self.result.as_dict()
        out["wheelsets"] = [
            {"position": x, "sigma_M": r.as_dict()["sigma_M"],
             "sigma_T": r.as_dict()["sigma_T"], "dynamic_factor": r.as_dict()["dynamic_factor"]}
            for x, r in zip(self.positions, self.wheelsets)
        ]
        return out


def bogie_outputs(n, drive_has_tractive=True):
    """Outputs the analysis needs: M_i, T_i, F_k_i per wheelset and the profile u_1."""
    outputs = [f"{s}_{i + 1}" for s in ("M", "T") for i in range(n)]
    outputs += [f"F_k_{i + 1}" for i in range(n)] if drive_has_tractive else []
    return outputs + ["u_1"]


def analyze_bogie(scenario, speeds=None, *, k=3.0):
    """σ_M, σ_T, mean torque and dynamic factor of every wheelset of a bogie scenario at each speed.

    The bogie counterpart of :func:`~railstoch.analyze` for a scenario with a ``[bogie]``
    section, through :func:`~railstoch.bogie_covariances` (exact delays).

    Parameters
    ----------
    scenario : Scenario
        With ``scenario.bogie`` set.
    speeds : sequence of float, optional
        Running speeds [m/s]; the scenario's own by default.
    k : float
        Level of the dynamic factor in standard deviations [-].

    Returns
    -------
    list of BogieSpeedResult

    Examples
    --------
    >>> from railstoch import Bogie, default_scenario
    >>> sc = default_scenario().replace(bogie=Bogie(3, 2.0, 6000.0, 9000.0, 3.0e6, 9.0e4))
    >>> rows = analyze_bogie(sc, [10.0, 30.0])
    >>> [len(r.wheelsets) for r in rows], rows[0].wheelsets[0].sigma_T
    ([3, 3], inf)
    """
    bogie = scenario_argument(scenario).bogie
    if bogie is None:
        raise SignalError(f"scenario {scenario.source} has no [bogie] section")
    k = level(k)
    speeds = scenario.speeds if speeds is None else tuple(speeds)
    speeds = tuple(check_speed("speed", v) for v in speeds)
    for message in scenario_plausibility(scenario, speeds):  # the bogie's fields among them
        warnings.warn(message, PlausibilityWarning, stacklevel=2)
    n = bogie.wheelsets
    if not speeds:
        return []
    cov = bogie_covariances(scenario, speeds, bogie, outputs=bogie_outputs(n))
    if cov.inaccurate.any():
        s = int(np.flatnonzero(cov.inaccurate)[0])
        worst = int(np.argmax(cov.error_estimate[s]))
        raise AccuracyError(
            f"at {speeds[s]:g} [m/s] neither the batched bogie route (estimated relative error "
            f"{cov.error_estimate[s, worst]:.2g}) nor the exact route reaches the accuracy asked",
            output=cov.outputs[worst], estimate=float(cov.error_estimate[s, worst]))
    m0 = scenario.mean_shaft_torque
    t0 = scenario.adhesion.static_wheel_load
    sigma_u = cov.std("u_1")
    out = []
    for s, v in enumerate(speeds):
        rows = []
        for i in range(n):
            sigma_m = float(cov.std(f"M_{i + 1}")[s])
            sigma_t = float(cov.std(f"T_{i + 1}")[s])
            rows.append(SpeedResult(
                speed=float(v), sigma_M=sigma_m, mean_shaft_torque=m0,
                dynamic_factor=dynamic_factor(sigma_m, m0, k), sigma_T=sigma_t,
                sigma_F_k=float(cov.std(f"F_k_{i + 1}")[s]), sigma_u=float(sigma_u[s]),
                exceedance_probability=exceedance_probability(k),
                upcrossing_rate=upcrossing_rate(sigma_m, float(cov.derivative_std(f"M_{i + 1}")[s]), k),
                k=float(k), unloading_ratio=UNLOADING_SIGMAS * sigma_t / t0 if math.isfinite(sigma_t) else math.inf,
                route="lyapunov" if cov.exact[s] else "batched",
            ))
        worst = int(np.argmax([r.sigma_M for r in rows]))
        out.append(BogieSpeedResult(rows[worst], tuple(rows), bogie.positions(), worst + 1))
    # Per speed the wheelset nearest to unloading (largest 3σ_T/T0) speaks for the warning, as
    # analyze() warns for its one wheelset (and the command line for the bogie).
    message = unloading_message(scenario, [max(r.wheelsets, key=lambda w: w.unloading_ratio) for r in out])
    if message:
        warnings.warn(message, UnloadingWarning, stacklevel=2)
    return out
