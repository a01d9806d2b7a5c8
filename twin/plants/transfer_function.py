"""The dissertation's simulation plant: one discrete transfer function per axis.

``plant.kind = "transfer-function"`` replaces the MuJoCo table with the identified linear
model the dissertation simulated (Eq. 5.1 = 5.2, position in mm over voltage in V at
T = 2 ms), one independent copy per axis.  It has no machine errors, so the encoder and
the true position agree.

Examples
--------
>>> import numpy as np
>>> from twin.lti import EQ_5_1
>>> p = TransferFunctionPlant(EQ_5_1, dt=0.002)
>>> p.reset(np.array([1e-3, 0.0]))
>>> for _ in range(500):
...     p.step(np.array([1.0, 0.0]))
>>> round(float(p.true_position_m()[0] - 1e-3) * 1e3, 1)   # about 3.46 mm/s for 1 s
3.4
>>> bool(np.all(p.true_position_m() == p.encoder_position_m()))
True
"""

from __future__ import annotations

import numpy as np

from ..lti import EQ_5_1, DiscreteTF

__all__ = ["TransferFunctionPlant"]


class TransferFunctionPlant:
    """Two independent axes, each a :class:`~twin.lti.DiscreteTF` in mm per V.

    Parameters
    ----------
    tf : DiscreteTF
        The per-axis plant (copied for each axis); Eq. 5.1 by default.
    dt : float
        The control period; must equal ``tf.dt`` (the model is only valid at its own rate).
    n_axes : int
        Number of axes (2 for the XY table).
    disturbance_v : float
        1-sigma white Gaussian voltage disturbance added to each axis' input every
        period (process noise: load and amplifier noise); 0 for none.
    rng : numpy.random.Generator, optional
        The disturbance's random stream.
    """

    kind = "transfer-function"

    def __init__(self, tf: DiscreteTF = EQ_5_1, dt: float | None = None, n_axes: int = 2,
                 disturbance_v: float = 0.0, rng: np.random.Generator | None = None):
        if dt is not None and abs(dt - tf.dt) > 1e-12:
            from ..errors import UsageError  # noqa: PLC0415
            raise UsageError(f"plant.kind = 'transfer-function' is identified at T = {tf.dt * 1e3:g} ms "
                             f"({1 / tf.dt:g} Hz); set run.control_rate_hz = {1 / tf.dt:g}")
        self.tf = tf
        self.dt = tf.dt
        self.axes = [tf.copy() for _ in range(n_axes)]
        self.disturbance_v = float(disturbance_v)
        self.rng = rng or np.random.default_rng(0)

    def reset(self, position_m) -> None:
        """Rest at ``position_m`` (m), zero velocity, no input history."""
        pos = np.asarray(position_m, dtype=float)
        for ax, p in zip(self.axes, pos):
            ax.reset(p * 1e3)

    def step(self, voltage_v) -> None:
        """Apply the voltage (V, one per axis) for one period."""
        u_all = np.asarray(voltage_v, dtype=float)
        if self.disturbance_v:
            u_all = u_all + self.rng.normal(0.0, self.disturbance_v, len(self.axes))
        for ax, u in zip(self.axes, u_all):
            ax.step(float(u))

    def true_position_m(self) -> np.ndarray:
        return np.array([ax.output for ax in self.axes]) * 1e-3

    def encoder_position_m(self) -> np.ndarray:
        """The same as the true position: a linear model has no machine errors."""
        return self.true_position_m()
