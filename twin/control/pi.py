"""The PI law of every controller: C(s) = Kc (1 + 1 / (Ti s)), discretised at T.

Backward-Euler integral with anti-windup by conditional integration: while the output
sits at the voltage limit and the error would push it further, the integrator holds
(the dissertation's LabVIEW PID does the same).

Examples
--------
>>> import numpy as np
>>> pi = PILaw(kc_v_per_m=10_000.0, ti_s=0.05, dt=0.002, limit_v=10.0)
>>> pi.update(np.array([1e-4, 0.0])).round(3).tolist()   # 0.1 mm error
[1.04, 0.0]
"""

from __future__ import annotations

import numpy as np

__all__ = ["PILaw"]


class PILaw:
    """Two independent axes of PI with saturation and anti-windup.

    Parameters
    ----------
    kc_v_per_m : float
        Proportional gain in V per metre (the scenario's V/mm x 1000).
    ti_s : float
        Integral time.
    dt : float
        Control period.
    limit_v : float
        Symmetric voltage limit.
    """

    def __init__(self, kc_v_per_m: float, ti_s: float, dt: float, limit_v: float = 10.0, n_axes: int = 2):
        self.kc = float(kc_v_per_m)
        self.ki_dt = self.kc * dt / ti_s
        self.limit = float(limit_v)
        self.n_axes = n_axes
        self.reset()

    def reset(self) -> None:
        self.integral = np.zeros(self.n_axes)

    def update(self, error_m: np.ndarray, feedforward_v: np.ndarray | float = 0.0) -> np.ndarray:
        """Voltage for this cycle from the error (m) plus any feedforward (V)."""
        trial = self.integral + self.ki_dt * error_m
        u = self.kc * error_m + trial + feedforward_v
        # integrate only where the output is inside the limit or the error pulls it back
        winding = (u * error_m > 0.0) & (np.abs(u) > self.limit)
        if winding.any():
            trial[winding] = self.integral[winding]
            u = self.kc * error_m + trial + feedforward_v
        self.integral = trial
        return np.clip(u, -self.limit, self.limit)
