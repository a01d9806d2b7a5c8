"""Vision faults: what a real camera link does to measurements, for the estimators to survive.

:class:`SensorFaults` decides, per measurement, what goes wrong between the frame and the
controller; :class:`~twin.sensing.sensors.Sensor` applies it (every vision sensor, camera
and emulated alike, since the faults live in the shared :meth:`Sensor.poll` and
:class:`~twin.sensing.timing.MeasurementSchedule`, not in one sensor or one estimator):

- **drop** (``drop_probability``): the measurement is lost on its way and never released
  (a full queue, a dropped packet);
- **delay jitter** (``delay_jitter_ms`` = J): the measurement's delay is the nominal delay
  plus a uniform draw in [-J, +J], rounded to whole control cycles and never before its
  capture; when J exceeds half the interval, a later capture can overtake an earlier one,
  so measurements **arrive out of order** (image processing time that varies with the
  image);
- **outlier** (``outlier_probability``, ``outlier_um``): the measurement is off by
  ``outlier_um`` in a uniformly random direction, and still says it is valid (a
  reflection or a dust speck taken for the target: the detector cannot tell);
- **blackout** (``blackouts = [[t0_s, t1_s], ...]``): every frame captured in [t0, t1) has
  lost the target (valid False), as when something covers the LCD.

The random decisions come from their own stream, one fixed block of draws per
measurement, so switching one fault on does not change the noise of the frames or the
draws of the others, and a scenario without faults consumes none.

Examples
--------
>>> import numpy as np
>>> f = SensorFaults(control_period_s=0.002, blackouts_s=[[1.0, 2.0]])
>>> f.in_blackout(499), f.in_blackout(500), f.in_blackout(1000)
(False, True, False)
>>> f.active
True
>>> SensorFaults(control_period_s=0.002).active
False
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

__all__ = ["SensorFaults", "Fate"]


class Fate(NamedTuple):
    """What happens to one measurement on its way to the controller."""

    dropped: bool
    extra_delay_cycles: int
    offset_m: np.ndarray | None     # the outlier's error, None for a good measurement


@dataclass
class SensorFaults:
    """Per-measurement fault decisions.

    Parameters
    ----------
    control_period_s : float
    drop_probability : float
    delay_jitter_s : float
        Half-width of the uniform delay variation.
    outlier_probability : float
    outlier_m : float
        An outlier's distance from the true measurement.
    blackouts_s : list of [t0, t1]
        Capture-time intervals with the target lost.
    rng : numpy.random.Generator
        The faults' own stream.
    """

    control_period_s: float
    drop_probability: float = 0.0
    delay_jitter_s: float = 0.0
    outlier_probability: float = 0.0
    outlier_m: float = 0.0
    blackouts_s: list = field(default_factory=list)
    rng: np.random.Generator | None = None

    def __post_init__(self):
        dt = float(self.control_period_s)
        # a frame captured at cycle k (time k dt) is blacked out when t0 <= k dt < t1
        self._blackout_cycles = [(math.ceil(t0 / dt - 1e-9), math.ceil(t1 / dt - 1e-9))
                                 for t0, t1 in self.blackouts_s]
        self._jitter_cycles = self.delay_jitter_s / dt
        if self.rng is None:
            self.rng = np.random.default_rng(0)

    @classmethod
    def from_config(cls, sensor_cfg, control_period_s: float, rng: np.random.Generator) -> "SensorFaults":
        """From a scenario's ``[sensor]`` keys."""
        c = sensor_cfg
        return cls(control_period_s, c.drop_probability, c.delay_jitter_ms * 1e-3, c.outlier_probability,
                   c.outlier_um * 1e-6, [list(b) for b in c.blackouts], rng)

    @property
    def active(self) -> bool:
        """True when any fault can happen (a fault-free sensor skips all of this)."""
        return bool(self.drop_probability > 0 or self.delay_jitter_s > 0
                    or (self.outlier_probability > 0 and self.outlier_m > 0) or self._blackout_cycles)

    @property
    def per_measurement(self) -> bool:
        """True when measurements need a :meth:`fate` (drops, jitter, outliers)."""
        return bool(self.drop_probability > 0 or self.delay_jitter_s > 0
                    or (self.outlier_probability > 0 and self.outlier_m > 0))

    def in_blackout(self, k: int) -> bool:
        """Whether a frame captured at cycle k has lost the target."""
        return any(a <= k < b for a, b in self._blackout_cycles)

    def fate(self) -> Fate:
        """Draw one measurement's fate: four uniforms, always, in a fixed order."""
        u_drop, u_jitter, u_outlier, u_angle = self.rng.random(4)
        dropped = bool(u_drop < self.drop_probability)
        extra = int(round((2.0 * u_jitter - 1.0) * self._jitter_cycles)) if self._jitter_cycles else 0
        offset = None
        if self.outlier_m > 0 and u_outlier < self.outlier_probability:
            a = 2.0 * math.pi * u_angle
            offset = self.outlier_m * np.array([math.cos(a), math.sin(a)])
        return Fate(dropped, extra, offset)
