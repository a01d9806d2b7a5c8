"""The innovation gate: an outlier is a measurement that jumps where nothing can jump.

An estimator hands the gate, for each new vision measurement, a quantity that should
change only slowly from one measurement to the next, as a planar vector
(:func:`gated_quantity`).  The **innovation** is its jump from the last accepted one; a
jump larger than ``gate_m`` is rejected as an outlier.

Which quantity: vision minus the encoders + nominal kinematics latched at the same
capture.  The two differ by the machine's errors only (squareness, lead, straightness,
thermal growth, backlash), which change with the position, slowly, whatever the loop,
the friction or the model do: on the as-built table by at most 15 um between two
frames 100 ms apart (a backlash reversal), on a perfect machine by the camera's noise.
The Smith residual y - ym is no good here: it moves with everything the model gets
wrong (up to 190 um between frames on the rough screw, 650 um once the drifting plant's
lubrication changes), which a fixed gate would cut as outliers.  Without a latched
encoder the residual it is.

A real change larger than the gate (the model drifting during a long blackout, a
lubrication change, a loop that is really oscillating) must not lock the estimator out
for ever, holding a stale value while the plant runs away: after ``confirm`` - 1
consecutive rejections the next measurement is accepted whatever it says (*re-acquired*),
and the gate starts again from it.  Outliers that are rare and independent (5 % of the
frames: one in 8000 has two before it) almost never come three in a row, so almost none
gets through; a real jump costs ``confirm`` - 1 samples.

Examples
--------
>>> import numpy as np
>>> g = InnovationGate(50e-6)
>>> g.reset(np.zeros(2))
>>> g.accept(np.array([10e-6, 0.0])), g.accept(np.array([210e-6, 0.0])), g.accept(np.array([12e-6, 0.0]))
(True, False, True)
>>> g.rejected
1
>>> [g.accept(np.array([300e-6 + i * 1e-6, 0.0])) for i in range(3)]   # a real jump: re-acquired at the third
[False, False, True]
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["InnovationGate", "gated_quantity"]


def gated_quantity(measurement, fallback_mm) -> np.ndarray:
    """What the gate watches for one measurement, in m: vision minus the latched encoder,
    or ``fallback_mm`` (the residual, mm) when the measurement carries no encoder."""
    enc = getattr(measurement, "encoder_m", None)
    if enc is None:
        return np.asarray(fallback_mm, dtype=float) * 1e-3
    return np.asarray(measurement.position_m, dtype=float)[: len(enc)] - enc


class InnovationGate:
    """Accept or reject measurements by the jump of a slowly varying quantity.

    Parameters
    ----------
    gate_m : float
        Largest accepted jump (planar norm, m); 0 switches the gate off.
    confirm : int
        The measurement after ``confirm`` - 1 consecutive rejections is accepted.
    """

    def __init__(self, gate_m: float, confirm: int = 3):
        self.gate_m = float(gate_m)
        self.confirm = max(1, int(confirm))
        self.reset(None)

    @property
    def on(self) -> bool:
        return self.gate_m > 0

    def reset(self, value) -> None:
        """Start from ``value`` (None: accept the first measurement unconditionally)."""
        self._last = None if value is None else np.asarray(value, dtype=float).copy()
        self._in_a_row = 0
        self.rejected = 0
        self.reacquired = 0

    def accept(self, value) -> bool:
        """Whether the measurement giving ``value`` is used; updates the gate's state."""
        v = np.asarray(value, dtype=float)
        if not self.on or self._last is None:
            self._take(v)
            return True
        if _dist(v, self._last) <= self.gate_m:
            self._take(v)
            return True
        if self._in_a_row + 1 >= self.confirm:
            self.reacquired += 1
            self._take(v)
            return True
        self._in_a_row += 1
        self.rejected += 1
        return False

    def _take(self, v: np.ndarray) -> None:
        self._last = v.copy()
        self._in_a_row = 0


def _dist(a: np.ndarray, b: np.ndarray) -> float:
    return math.hypot(*(a - b)[:2]) if a.size >= 2 else abs(float(a[0] - b[0]))
