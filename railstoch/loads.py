r"""Dynamic factor and exceedance probability of the shaft torque (eq. 30).

For a stationary Gaussian torque :math:`M_c = M_0 + \tilde M`, the level
:math:`M_0 + k\sigma_M` is exceeded with probability
:math:`1 - \Phi(k) = \tfrac12\operatorname{erfc}(k/\sqrt 2)` (0.00135 for
:math:`k = 3`: the paper's "probability of 0.9986" is :math:`\Phi(3) = 0.99865`),
and the dynamic factor is

.. math:: d = \frac{M_0 + k\sigma_M}{M_0} = 1 + k\frac{\sigma_M}{M_0}.
"""

from __future__ import annotations

import math

from ._errors import ParameterError
from ._validate import finite, nonnegative

__all__ = ["dynamic_factor", "exceedance_probability"]


def dynamic_factor(sigma_torque, mean_torque, k=3.0):
    """Dynamic factor :math:`d = 1 + k\\sigma_M/M_0` [-] (eq. 30).

    Parameters
    ----------
    sigma_torque : float
        :math:`\\sigma_M` [N m].
    mean_torque : float
        :math:`M_0` [N m], nonzero.
    k : float
        Level in standard deviations [-]; the paper takes 3.

    Examples
    --------
    >>> dynamic_factor(1000.0, 20000.0)
    1.15
    """
    sigma = nonnegative("sigma_torque", sigma_torque, "N m")
    m0 = finite("mean_torque", mean_torque, "N m")
    if m0 == 0:
        raise ParameterError("`mean_torque` must be nonzero [N m] for a dynamic factor")
    return 1.0 + finite("k", k, "-") * sigma / abs(m0)


def exceedance_probability(k):
    """Probability [-] that a Gaussian process exceeds its mean plus ``k`` standard deviations.

    Examples
    --------
    >>> round(exceedance_probability(3.0), 5)
    0.00135
    """
    return 0.5 * math.erfc(finite("k", k, "-") / math.sqrt(2.0))
