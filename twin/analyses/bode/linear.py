"""The linear closed loop computed from transfer functions: what the dwells must agree with.

The baseline is PI on continuous feedback.  With the PI law as :class:`~twin.control.pi.PILaw`
discretises it (proportional plus a backward-Euler integral, ``u(k) = Kc e(k) + I(k)``,
``I(k) = I(k-1) + Kc T / Ti e(k)``) and a plant ``G(z)`` in mm per V with its input delay
(Eq. 5.1: ``z^-2 (b0 + b1 z^-1 + b2 z^-2) / (1 + a1 z^-1 + a2 z^-2)``), the loop the twin runs
(read y(k), compute u(k) from r(k) - y(k), apply it for one period) is

    C(z) = ((Kc + Ki) - Kc z^-1) / (1 - z^-1),    T(z) = C G / (1 + C G)

and :func:`closed_loop_response` evaluates it with :func:`scipy.signal.freqz`, an
independent route from the dwells' least-squares fits.

Examples
--------
>>> round(linear_bandwidth_hz(*closed_loop(10.0, 0.05, 0.002)), 2)   # PI + Eq. 5.1
9.69
"""

from __future__ import annotations

import numpy as np
from scipy import signal
from scipy.optimize import brentq

from ...lti import EQ_5_1, DiscreteTF

__all__ = ["closed_loop", "closed_loop_response", "linear_bandwidth_hz"]


def closed_loop(kc_v_per_mm: float, ti_s: float, dt: float, plant: DiscreteTF = EQ_5_1):
    """(b, a, dt): T(z) of PI + ``plant`` as polynomials in z^-1."""
    ki = kc_v_per_mm * dt / ti_s
    c_num, c_den = np.array([kc_v_per_mm + ki, -kc_v_per_mm]), np.array([1.0, -1.0])
    g_num = np.concatenate([np.zeros(plant.delay), plant.num])   # z^-delay (b0 + b1 z^-1 + ...)
    l_num, l_den = np.convolve(c_num, g_num), np.convolve(c_den, plant.den)
    n = max(len(l_num), len(l_den))
    l_num, l_den = np.pad(l_num, (0, n - len(l_num))), np.pad(l_den, (0, n - len(l_den)))
    return l_num, l_den + l_num, dt


def closed_loop_response(b, a, dt: float, f_hz) -> np.ndarray:
    """T at the frequencies ``f_hz`` (complex, output / reference)."""
    return signal.freqz(b, a, worN=np.atleast_1d(np.asarray(f_hz, dtype=float)), fs=1.0 / dt)[1]


def linear_bandwidth_hz(b, a, dt: float, level_db: float = -3.0) -> float | None:
    """The first frequency where |T| falls through ``level_db`` (None below Nyquist if never)."""
    f = np.linspace(1e-3, 0.5 / dt, 20001)
    g = 20 * np.log10(np.abs(closed_loop_response(b, a, dt, f)))
    below = np.nonzero(g < level_db)[0]
    if not below.size:
        return None
    i = int(below[0])
    if i == 0:
        return float(f[0])

    def gap(x):
        return 20 * np.log10(abs(closed_loop_response(b, a, dt, x)[0])) - level_db

    return float(brentq(gap, f[i - 1], f[i], xtol=1e-9))
