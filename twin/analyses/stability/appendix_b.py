"""The dissertation's App. B (continuous models, no delay), reproduced and redone with the loop the twin builds."""

from __future__ import annotations

import math

import numpy as np

from ...lti import EQ_5_1

__all__ = ["APPB_BOUND", "appendix_b"]


#: App. B's continuous models (Eq. A.1-A.4): numerator and denominator in powers of s
APPB_G1 = ([0.000275, 0.00038255, 0.002], [1.0, 0.0455, 1.048e-7])


APPB_G2 = ([0.0003, 0.000361, 0.002], [1.0, 0.0455, 1.048e-7])


APPB_C1 = ([10.0, 1000.0], [1.0, 0.0])


APPB_BOUND = 10.775


def appendix_b() -> dict:
    """App. B's continuous analysis, reproduced and redone with the loop the twin builds.

    App. B takes the denominator of its Eq. A.5, 1 + G1 C1 - G2 C1 - C2 G2, and finds
    the Kp2 where an eigenvalue reaches zero: 10.775.  This returns that number from
    the polynomial (a real root crossing s = 0), and the right-most closed-loop pole of
    the loop of Fig. 6-13 without delay, x' = ym + (y - ym) = y and um = u + Kp2 (y - ym),
    whose characteristic polynomial factors as (1 + C1 G1)(1 + Kp2 G2).
    """
    (n1, d1), (n2, d2), (cn, cd) = APPB_G1, APPB_G2, APPB_C1

    def appb_poly(k):
        # (1 + C1 G1 - C1 G2 - Kp2 G2) * cd * d (d1 == d2)
        return np.polyadd(np.polyadd(np.polymul(cd, d1), np.polymul(cn, np.polysub(n1, n2))),
                          -k * np.polymul(cd, n2))

    def max_real(k):
        r = np.roots(np.trim_zeros(appb_poly(k), "f"))
        r = r[np.abs(r) > 1e-12]        # the common factor s (C1's integrator cancels)
        return float(np.max(r.real))

    lo, hi = 1.0, 100.0
    if max_real(lo) >= 0:
        crossing = float("nan")
    else:
        for _ in range(200):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if max_real(mid) < 0 else (lo, mid)
        crossing = 0.5 * (lo + hi)
    # the twin's structure, undelayed: (1 + C1 G1) and (1 + Kp2 G2)
    pi_loop = np.polyadd(np.polymul(cd, d1), np.polymul(cn, n1))
    pi_poles = np.roots(pi_loop)
    corr_rightmost = max(float(np.max(np.roots(np.polyadd(d2, k * np.asarray(n2))).real)) for k in np.geomspace(1e-3, 1e4, 50))
    vel_gain = n1[-1] / d1[-2]
    return {
        "published_bound_v_per_mm": APPB_BOUND,
        "appb_polynomial_bound_v_per_mm": crossing,
        "twin_structure_pi_loop_poles": [complex(p) for p in pi_poles],
        "twin_structure_pi_loop_stable": bool(np.all(pi_poles.real < 0)),
        "twin_structure_corrector_rightmost_pole_max_over_kp2": corr_rightmost,
        "appb_velocity_gain_mm_s_per_v": vel_gain,
        "eq51_velocity_gain_mm_s_per_v": EQ_5_1.velocity_gain(),
        "appb_mechanical_pole_rad_s": d1[1],
        "eq51_mechanical_pole_rad_s": -math.log(abs(EQ_5_1.poles()[1])) / EQ_5_1.dt,
    }
