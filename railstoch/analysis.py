"""The main job: σ of the shaft torque, mean torque and dynamic factor at each speed."""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from ._errors import StabilityError
from .covariance import check_stability, upcrossing_rate
from .loads import dynamic_factor, exceedance_probability
from .system import track_vehicle_system

__all__ = ["SpeedResult", "analyze", "RESULT_UNITS"]

#: Units of the :class:`SpeedResult` fields, for tables and files.
RESULT_UNITS = {
    "speed": "m/s",
    "sigma_shaft_torque": "N m",
    "mean_shaft_torque": "N m",
    "dynamic_factor": "-",
    "sigma_wheel_force": "N",
    "sigma_tractive_force": "N",
    "sigma_unevenness": "m",
    "exceedance_probability": "-",
    "upcrossing_rate": "1/s",
}


@dataclasses.dataclass(frozen=True)
class SpeedResult:
    """Results at one running speed, SI units (see :data:`RESULT_UNITS`).

    ``sigma_wheel_force`` and ``sigma_tractive_force`` are ``inf`` where the process
    has a white-noise component (rigid contact under an Ω⁻⁴ spectrum).
    ``exceedance_probability`` is that of :math:`M_0 + k\\sigma_M` and
    ``upcrossing_rate`` the Rice rate of up-crossings of that level.
    """

    speed: float
    sigma_shaft_torque: float
    mean_shaft_torque: float
    dynamic_factor: float
    sigma_wheel_force: float
    sigma_tractive_force: float
    sigma_unevenness: float
    exceedance_probability: float
    upcrossing_rate: float
    k: float = 3.0

    def as_dict(self):
        """The fields as a dict, with non-finite values as ``None`` (JSON null)."""
        return {
            key: (value if not isinstance(value, float) or math.isfinite(value) else None)
            for key, value in dataclasses.asdict(self).items()
        }


def analyze(scenario, speeds=None, *, k=3.0):
    """Lyapunov analysis of a scenario at each speed.

    The speeds are evaluated together by the batched engine of :mod:`railstoch.study`
    (the same variances as :func:`~railstoch.covariance` on
    :func:`~railstoch.track_vehicle_system`, see ``docs/studies.md``).

    Parameters
    ----------
    scenario : Scenario
    speeds : sequence of float, optional
        Running speeds [m/s]; the scenario's own by default.
    k : float
        Level of the dynamic factor in standard deviations [-] (3 in eq. 30).

    Returns
    -------
    list of SpeedResult

    Raises
    ------
    StabilityError
        If the system is not asymptotically stable.

    Examples
    --------
    >>> from railstoch import default_scenario
    >>> [r] = analyze(default_scenario(), [20.0])
    >>> r.sigma_wheel_force
    inf
    >>> bool(1.0 < r.dynamic_factor < 2.0)
    True
    """
    speeds = scenario.speeds if speeds is None else tuple(speeds)
    if not speeds:
        return []
    from .study import evaluate

    study = evaluate(scenario, {"speed": speeds}, outputs=("M", "T", "F_k", "u"), k=k,
                     derivative_outputs=("M",))
    unstable = np.flatnonzero(~study["stable"])
    if unstable.size:
        # The exact route names the eigenvalues exactly as covariance() does.
        v = float(study["speed"][unstable[0]])
        check_stability(track_vehicle_system(scenario, v, outputs=["M"]))
        raise StabilityError(
            f"the system at speed {v:g} [m/s] is not asymptotically stable: max Re λ = "
            f"{study['max_real_eigenvalue'][unstable[0]]:.6g} [1/s]"
        )
    m0 = scenario.mean_shaft_torque
    results = []
    for i, v in enumerate(speeds):
        sigma_m = float(study["sigma_M"][i])
        results.append(
            SpeedResult(
                speed=float(v),
                sigma_shaft_torque=sigma_m,
                mean_shaft_torque=m0,
                dynamic_factor=dynamic_factor(sigma_m, m0, k),
                sigma_wheel_force=float(study["sigma_T"][i]),
                sigma_tractive_force=float(study["sigma_F_k"][i]),
                sigma_unevenness=float(study["sigma_u"][i]),
                exceedance_probability=exceedance_probability(k),
                upcrossing_rate=upcrossing_rate(sigma_m, float(study["sigma_rate_M"][i]), k),
                k=float(k),
            )
        )
    return results
