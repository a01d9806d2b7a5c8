"""The PI law of every controller: C(s) = Kc (1 + 1 / (Ti s)), discretised at T.

Backward-Euler integral with anti-windup by conditional integration: while the output
sits at the voltage limit and the error would push it further, the integrator holds
(the dissertation's LabVIEW PID does the same).

Examples
--------
>>> import numpy as np
>>> pi = PILaw(kc_v_per_m=10_000.0, ti_s=0.05, dt=0.002, limit_v=10.0)
>>> [round(u, 3) for u in pi.update(np.array([1e-4, 0.0]))]   # 0.1 mm error
[1.04, 0.0]
"""

from __future__ import annotations

import numpy as np

__all__ = ["PILaw"]


class PILaw:
    """Two independent axes of PI with saturation and anti-windup.

    Parameters
    ----------
    kc_v_per_m : float or sequence of float
        Proportional gain in V per metre (the scenario's V/mm x 1000); one per axis for
        axes tuned apart (a servo mismatch), the integral time being the same.
    ti_s : float
        Integral time.
    dt : float
        Control period.
    limit_v : float
        Symmetric voltage limit.
    """

    def __init__(self, kc_v_per_m: float, ti_s: float, dt: float, limit_v: float = 10.0, n_axes: int = 2):
        kc = np.broadcast_to(np.asarray(kc_v_per_m, dtype=float), (n_axes,))
        self.kc = kc.tolist()                        # per axis, V/m
        self.ki_dt = [k * dt / ti_s for k in self.kc]
        self.limit = float(limit_v)
        self.n_axes = n_axes
        self.reset()

    def reset(self) -> None:
        self._integral = [0.0] * self.n_axes
        self.limited = False      # the last update clipped an output or held an integrator

    @property
    def integral(self) -> np.ndarray:
        """The integrator state per axis (V); assign to set it."""
        return np.array(self._integral)

    @integral.setter
    def integral(self, value) -> None:
        self._integral = np.asarray(value, dtype=float).reshape(self.n_axes).tolist()

    def update(self, error_m, feedforward_v=0.0) -> list[float]:
        """Voltage per axis for this cycle from the error (m) plus any feedforward (V).

        Floats in a new list: the loop keeps it as its row of the voltage log."""
        # plain Python floats per axis: on two-element arrays numpy's per-call overhead is
        # most of the cost of the whole control law (the loop hands a float64 array and 0.0:
        # tolist of it is the asarray(float) copy's numbers, without the copy)
        if type(error_m) is list:                      # the controllers' floats, as they are
            errors = error_m
        else:
            errors = (error_m.tolist() if type(error_m) is np.ndarray and error_m.dtype == np.float64
                      else np.asarray(error_m, dtype=float).tolist())
        if type(feedforward_v) is float:
            ffs = [feedforward_v] * self.n_axes
        elif type(feedforward_v) is list:
            ffs = feedforward_v
        else:
            ffs = ([float(feedforward_v)] * self.n_axes if np.isscalar(feedforward_v)
                   else np.asarray(feedforward_v, dtype=float).tolist())
        kc, ki_dt, limit, integral = self.kc, self.ki_dt, self.limit, self._integral
        out = []
        limited = False
        for i in range(self.n_axes):           # by index: zip/enumerate cost more than the law
            e = errors[i]
            held = integral[i]
            trial = held + ki_dt[i] * e
            u = kc[i] * e + trial + ffs[i]
            # integrate only inside the limit, or where the error pulls the output back
            if (u > limit or u < -limit) and u * e > 0.0:
                u -= trial - held
                limited = True                  # anti-windup holds the integrator
            else:
                integral[i] = trial
            if u > limit:
                u, limited = limit, True
            elif u < -limit:
                u, limited = -limit, True
            out.append(u)
        self.limited = limited
        return out
