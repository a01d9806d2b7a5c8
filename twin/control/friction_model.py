"""An identified drive model with Coulomb friction: Eq. 5.1's structure plus a dead band.

A leadscrew drive at the speeds of a 2 mm p-p, 0.2 Hz sine (~1 mm/s) needs about as much
voltage to overcome screw/nut friction as to move, so a linear model (the dissertation's
Eq. 5.3) drifts from the plant at every start and reversal - the model drift the
dissertation saw on its hardware (Fig. 5-8, 5-14) and named as future work ("a plant model
with friction and backlash", p.121).  :class:`CoulombTF` is the identified transfer
function with a Karnopp-style Coulomb friction on its velocity:

    dy_free(k+1) = [B(z) u(k+1-d) - (A'(z) - 1) dy(k+1)]     (A = (1 - z^-1) A')
    dy(k+1)      = 0                                  if |dy_free| <= F   (sticks)
                 = dy_free - F sign(dy_free)          otherwise            (slides)

with F = Vc * B(1): a friction of Vc volts.  It is a drop-in model for the Smith
predictor (same ``reset / output / step / copy`` as :class:`~twin.lti.DiscreteTF`).
:func:`fit_coulomb_arx` identifies it by least squares with one more regressor,
-sign(dy), over the samples where the drive moves.

Examples
--------
>>> import numpy as np
>>> from twin.lti import EQ_5_1
>>> m = CoulombTF(EQ_5_1.num, np.convolve([1, -1], [1, -0.8896]), coulomb_v=1.0)
>>> m.reset(0.0)
>>> _ = [m.step(0.8) for _ in range(200)]      # below the friction: it never moves
>>> m.output
0.0
>>> _ = [m.step(3.0) for _ in range(500)]      # above it it slides ...
>>> y1 = m.output
>>> round(float(m.step(3.0) - y1) / 0.002, 2)   # ... at (3 - 1) V x 3.46 mm/s/V
6.92
"""

from __future__ import annotations

import math

import numpy as np

from ..lti import ArxFit, DiscreteTF

__all__ = ["CoulombTF", "fit_coulomb_arx"]


class CoulombTF(DiscreteTF):
    """A DiscreteTF with an integrator whose velocity carries Coulomb friction.

    Parameters
    ----------
    num, den, delay, dt
        As :class:`~twin.lti.DiscreteTF`; ``den`` must contain the integrator (1 - z^-1).
    coulomb_v : float
        The friction as an equivalent motor voltage (V).
    """

    def __init__(self, num, den, delay: int = 2, dt: float = 0.002, coulomb_v: float = 0.0):
        den = np.asarray(den, dtype=float) / float(den[0])
        rest, remainder = np.polydiv(den, [1.0, -1.0])
        if np.max(np.abs(remainder)) > 1e-4 * np.max(np.abs(den)):
            raise ValueError("CoulombTF needs a denominator with an integrator")
        self.den_velocity = rest / rest[0]
        super().__init__(num, den, delay, dt)
        self.coulomb_v = coulomb_v

    @property
    def coulomb_v(self) -> float:
        """The friction as an equivalent motor voltage (V); may be changed while running
        (online identification)."""
        return self._coulomb_v

    @coulomb_v.setter
    def coulomb_v(self, volts: float) -> None:
        self._coulomb_v = float(volts)
        # the threshold on the velocity increment: friction voltage through the numerator
        self._friction = self._coulomb_v * float(np.sum(self.num))

    _VIEWS = DiscreteTF._VIEWS + ("_dy_head", "_dy_new", "_dy_old", "_dv_tail", "_dv1")

    def reset(self, y0: float = 0.0) -> None:
        self._dy = np.zeros(max(len(self.den_velocity) - 1, 1))
        self._dy_last = 0.0
        super().reset(y0)
        self._y_now = float(y0)

    def _bind_views(self) -> None:
        super()._bind_views()
        self._dy_head = self._dy[: len(self.den_velocity) - 1]
        self._dy_new, self._dy_old = self._dy[1:], self._dy[:-1]
        self._dv_tail = self.den_velocity[1:]
        # one velocity pole (Eq. 5.1's structure): its product on floats, as a 1-long dot makes it
        self._dv1 = float(self.den_velocity[1]) if len(self.den_velocity) == 2 else None

    @property
    def output(self) -> float:
        return self._y_now

    def step(self, u: float) -> float:
        self._u_new[:] = self._u_old
        self._u[0] = u
        # fixed views and ndarray.dot (see DiscreteTF.step): the same numbers, a third the cost
        friction = self._friction
        if self._dv1 is not None:
            free = float(self.num.dot(self._u_tail)) - self._dv1 * self._dy_last
        else:
            free = float(self.num.dot(self._u_tail) - self._dv_tail.dot(self._dy_head))
        if -friction <= free <= friction:         # |free| <= friction (NaN too: slides)
            dy = 0.0
        else:
            dy = free - math.copysign(friction, free)
        if self._dv1 is None:                     # one pole reads its last velocity alone
            if len(self._dy) > 1:
                self._dy_new[:] = self._dy_old
            self._dy[0] = dy
        self._dy_last = dy
        self._y_now += dy
        return self._y_now

    @property
    def state(self):
        raise TypeError("a friction model is not linear: it has no state for a linear analysis")

    def copy(self) -> "CoulombTF":
        return CoulombTF(self.num, self.den, self.delay, self.dt, self.coulomb_v)

    def with_friction_scale(self, scale: float) -> "CoulombTF":
        """The same model with its friction times ``scale`` (a model the plant has drifted from)."""
        return CoulombTF(self.num, self.den, self.delay, self.dt, self.coulomb_v * float(scale))

    def with_gain_scale(self, scale: float) -> "CoulombTF":
        """The gain times ``scale``, the friction voltage kept (it is the voltage that balances it)."""
        return CoulombTF(self.num * float(scale), self.den, self.delay, self.dt, self.coulomb_v)

    def linear(self) -> DiscreteTF:
        """The model without its friction."""
        return DiscreteTF(self.num, self.den, self.delay, self.dt)

    def __repr__(self) -> str:
        return super().__repr__()[:-1] + f", coulomb_v={self.coulomb_v:.3g})"


def fit_coulomb_arx(u: np.ndarray, y: np.ndarray, delay: int = 2, dt: float = 0.002,
                    moving_threshold: float = 0.0) -> tuple[CoulombTF, ArxFit]:
    """Least-squares fit of dy(k) = -a' dy(k-1) + b (u(k-d) + 2u(k-d-1) + u(k-d-2)) - F sign(dy(k)).

    The structure is Eq. 5.1's (integrator, one mechanical pole, numerator b(1, 2, 1)) plus
    the friction F; only samples where the drive moves (|dy| > ``moving_threshold``) enter
    the fit, since while it sticks the friction is whatever holds it.

    Returns
    -------
    (CoulombTF, ArxFit)
        The model and the fit statistics (one-step residual on moving samples; free-run
        simulation of the friction model over the whole record).
    """
    u = np.asarray(u, dtype=float)
    y = np.asarray(y, dtype=float)
    dy = np.diff(y, prepend=y[0])
    s = delay + 3
    U = u[s - delay: len(u) - delay] + 2 * u[s - delay - 1: len(u) - delay - 1] + u[s - delay - 2: len(u) - delay - 2]
    target = dy[s:]
    phi = np.column_stack([-dy[s - 1: len(y) - 1], U, -np.sign(target)])
    moving = np.abs(target) > moving_threshold
    theta, *_ = np.linalg.lstsq(phi[moving], target[moving], rcond=None)
    a1, b, friction = theta
    num = b * np.array([1.0, 2.0, 1.0])
    den = np.convolve([1.0, a1], [1.0, -1.0])
    coulomb_v = max(float(friction / np.sum(num)), 0.0)
    model = CoulombTF(num, den, delay, dt, coulomb_v)
    resid = target[moving] - phi[moving] @ theta
    ysim = model.simulate(u, y0=y[0])
    return model, ArxFit(model=model, residual_rms=float(np.sqrt(np.mean(resid ** 2))),
                         simulation_rms=float(np.sqrt(np.mean((ysim - y) ** 2))))
