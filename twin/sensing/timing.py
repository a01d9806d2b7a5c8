"""When measurements are taken and when they arrive: the dissertation's V(z).

A frame is captured every ``interval`` control cycles and its measurement is released
``delay`` cycles later; delay and interval are independent.  Averaging N frames takes N
consecutive captures (one per cycle) and releases their mean ``delay`` cycles after the
last of them, stamped with the middle capture time.

Examples
--------
>>> s = MeasurementSchedule(interval_cycles=50, delay_cycles=50)
>>> [k for k in range(160) if s.is_capture(k)]
[0, 50, 100, 150]
"""

from __future__ import annotations

import heapq
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

__all__ = ["Measurement", "MeasurementSchedule"]


class Measurement(NamedTuple):
    """One sensor reading as the controller receives it (immutable; a named tuple because
    the encoder path makes one every cycle and a frozen dataclass costs 5x more to build).

    Attributes
    ----------
    capture_cycle : int
        Control cycle at which the (middle) frame was captured.
    release_cycle : int
        Control cycle at which the controller may first use it.
    position_m : ndarray, shape (2,)
        Measured planar tool position in the display frame at capture (nan if lost).
    valid : bool
        False when the target was lost: no number is better than a wrong one.
    """

    capture_cycle: int
    release_cycle: int
    position_m: np.ndarray
    valid: bool = True


@dataclass
class MeasurementSchedule:
    """Captures every ``interval_cycles`` cycles, releases ``delay_cycles`` later."""

    interval_cycles: int = 1
    delay_cycles: int = 0
    averaging: int = 1
    _pending: list = field(default_factory=list, repr=False)
    _seq: int = field(default=0, repr=False)

    def __post_init__(self):
        self.interval_cycles = max(1, int(self.interval_cycles))
        if self.averaging > self.interval_cycles and self.interval_cycles > 1:
            raise ValueError("averaging more frames than fit in one interval")

    def is_capture(self, k: int) -> bool:
        """True at every cycle whose frame belongs to a measurement."""
        return (k % self.interval_cycles) < self.averaging

    def closes_measurement(self, k: int) -> bool:
        """True at the cycle of the last frame of a measurement."""
        return (k % self.interval_cycles) == self.averaging - 1

    def stamp_cycle(self, k_last: int) -> int:
        """The capture time a measurement ending at k_last is stamped with (mid-frame)."""
        return k_last - (self.averaging - 1) // 2

    def submit(self, k_last: int, position_m, valid: bool = True) -> None:
        m = Measurement(self.stamp_cycle(k_last), k_last + self.delay_cycles,
                        np.asarray(position_m, dtype=float), bool(valid))
        heapq.heappush(self._pending, (m.release_cycle, self._seq, m))
        self._seq += 1

    def release(self, k: int) -> list[Measurement]:
        """Measurements whose release time has come, oldest first."""
        out = []
        while self._pending and self._pending[0][0] <= k:
            out.append(heapq.heappop(self._pending)[2])
        return out

    def in_flight(self) -> list[Measurement]:
        """The measurements submitted and not yet released, in release order."""
        return [e[2] for e in sorted(self._pending, key=lambda e: (e[0], e[1]))]

    def replace_in_flight(self, j: int, measurement: Measurement) -> None:
        """Put ``measurement`` in the place of ``in_flight()[j]`` (same release slot)."""
        entry = sorted(self._pending, key=lambda e: (e[0], e[1]))[j]
        idx = self._pending.index(entry)
        self._pending[idx] = (entry[0], entry[1], measurement)   # same keys: the heap holds

    def reset(self) -> None:
        self._pending.clear()
        self._seq = 0
