"""Discrete-time SISO transfer functions and ARX identification (numpy only).

The dissertation's plant and model are discrete transfer functions at T = 2 ms with an
input delay of two samples::

    G(z) = z^-2 (b0 z^2 + b1 z + b2) / (z^2 + a1 z + a2)

:class:`DiscreteTF` runs such a system sample by sample (it is the Smith predictor's
model and the transfer-function plant); :func:`fit_arx` identifies one from input/output
records by least squares, theta = (Phi^T Phi)^-1 Phi^T y, as the dissertation does.

Examples
--------
>>> g = EQ_5_1
>>> round(g.velocity_gain(), 2)         # mm/s per V
3.46
>>> [round(float(abs(p)), 4) for p in g.poles()]
[1.0, 0.8896]
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["DiscreteTF", "fit_arx", "EQ_5_1", "EQ_5_3", "ArxFit"]


class DiscreteTF:
    """y(k) = sum b_i u(k - delay - i) - sum a_j y(k - j), in the units of the data.

    Parameters
    ----------
    num : sequence
        b0, b1, ... of the numerator in powers of z^-1 (after the delay).
    den : sequence
        1, a1, a2, ... of the denominator in powers of z^-1.
    delay : int
        Pure input delay in samples.
    dt : float
        Sample period in seconds.
    """

    def __init__(self, num, den, delay: int = 0, dt: float = 0.002):
        den = np.asarray(den, dtype=float)
        self.num = np.asarray(num, dtype=float) / den[0]
        self.den = den / den[0]
        self.delay = int(delay)
        if self.delay < 1 or len(self.den) < 2:
            raise ValueError("DiscreteTF needs an input delay of at least one sample and a dynamic denominator")
        self.dt = float(dt)
        self.reset()

    def reset(self, y0: float = 0.0) -> None:
        """Rest at output y0 (an integrating plant can rest anywhere)."""
        self._u = np.zeros(self.delay + len(self.num) - 1)   # u(k), u(k-1), ...
        self._y = np.full(len(self.den) - 1, float(y0))       # y(k), y(k-1), ...
        self._bind_views()

    # fixed views for step(), which runs every cycle: slicing anew each call was most of its
    # cost (the state arrays are only ever written in place, so the views stay true); a copy
    # or a pickle gets views of its own arrays
    _VIEWS = ("_u_tail", "_u_new", "_u_old", "_y_new", "_y_old", "_den_tail")

    def _bind_views(self) -> None:
        self._u_tail = self._u[self.delay - 1:]
        self._u_new, self._u_old = self._u[1:], self._u[:-1]
        self._y_new, self._y_old = self._y[1:], self._y[:-1]
        self._den_tail = self.den[1:]

    def __getstate__(self) -> dict:
        return {k: v for k, v in self.__dict__.items() if k not in self._VIEWS}

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        self._bind_views()

    @property
    def output(self) -> float:
        """The current output y(k), which depends only on past inputs."""
        return float(self._y[0])

    @property
    def state(self) -> tuple[np.ndarray, np.ndarray]:
        """The filter's memory, live: (u(k), u(k-1), ...) and (y(k), y(k-1), ...).

        Writing into these arrays sets the state; linear analyses (``twin stability``)
        perturb it in place.
        """
        return self._u, self._y

    def step(self, u: float) -> float:
        """Feed u(k) and return y(k + 1) = sum b_i u(k+1-d-i) - sum a_j y(k+1-j)."""
        self._u_new[:] = self._u_old
        self._u[0] = u
        # ndarray.dot: the same products and sums as ``@`` (one BLAS dot), at a third the call cost
        y = float(self.num.dot(self._u_tail) - self._den_tail.dot(self._y))
        self._y_new[:] = self._y_old
        self._y[0] = y
        return y

    def simulate(self, u: np.ndarray, y0: float = 0.0) -> np.ndarray:
        """Output y(0..n-1) for input u(0..n-1), starting at rest at y0 (y(0) = y0)."""
        self.reset(y0)
        y = np.empty(len(u))
        for k, uk in enumerate(u):
            y[k] = self.output
            self.step(uk)
        return y

    def poles(self) -> np.ndarray:
        p = np.roots(self.den)
        return p[np.argsort(-np.abs(p))]

    def velocity_gain(self) -> float:
        """Output units per second per input unit in steady motion (integrating systems)."""
        rest, remainder = np.polydiv(self.den, [1.0, -1.0])
        if np.max(np.abs(remainder)) > 1e-4 * np.max(np.abs(self.den)):
            raise ValueError("the system has no integrator, so no velocity gain")
        return float(np.sum(self.num) / np.sum(rest) / self.dt)

    def copy(self) -> "DiscreteTF":
        return DiscreteTF(self.num, self.den, self.delay, self.dt)

    def with_gain_scale(self, scale: float) -> "DiscreteTF":
        """The same dynamics with the numerator (the gain, e.g. the velocity gain of an
        integrating model) times ``scale``: a model of a drive that has since sped up or slowed down."""
        return DiscreteTF(self.num * float(scale), self.den, self.delay, self.dt)

    def __repr__(self) -> str:
        n = " + ".join(f"{b:.6g} z^-{i + self.delay}" for i, b in enumerate(self.num))
        d = " + ".join(f"{a:.6g} z^-{j}" for j, a in enumerate(self.den))
        return f"DiscreteTF(({n}) / ({d}), dt={self.dt})"

    def describe(self) -> str:
        """The dissertation's notation: z^-d (b0 z^2 + b1 z + b2) / (z^2 + a1 z + a2)."""
        nb = len(self.num) - 1
        num = " + ".join(f"{b:.6g} z^{nb - i}" if nb - i else f"{b:.6g}" for i, b in enumerate(self.num))
        na = len(self.den) - 1
        den = " ".join((f"{'+' if a >= 0 else '-'} {abs(a):.6g}" + (f" z^{na - j}" if na - j else ""))
                       if j else f"z^{na}" for j, a in enumerate(self.den))
        return f"z^-{self.delay} ({num}) / ({den})"


# Eq. 5.1 = 5.2 (the plant in the dissertation's simulations) and Eq. 5.3 (its model),
# position in mm over voltage in V at T = 2 ms.
EQ_5_1 = DiscreteTF([0.000190997, 0.00038199, 0.000190997], [1.0, -1.88958, 0.889583], delay=2)
EQ_5_3 = DiscreteTF([0.000175, 0.000351, 0.000175], [1.0, -1.90535, 0.905346], delay=2)


@dataclass
class ArxFit:
    """The result of :func:`fit_arx`."""

    model: DiscreteTF
    residual_rms: float      # one-step-ahead residual on the fitted data
    simulation_rms: float    # free-run simulation of the model against the data


def fit_arx(u: np.ndarray, y: np.ndarray, na: int = 2, nb: int = 3, delay: int = 2,
            dt: float = 0.002, integrator: bool = True, symmetric_numerator: bool = False) -> ArxFit:
    """Least-squares ARX fit of y(k) = sum b_i u(k-d-i) - sum a_j y(k-j).

    With ``integrator=True`` the denominator is constrained to (1 - z^-1) A'(z), the
    structure of Eq. 5.1 (a motor position has an integrator), by fitting the
    differenced output.  With ``symmetric_numerator=True`` the numerator is constrained
    to b (1 + 2 z^-1 + z^-2), the form of Eqs. 5.1 and 5.3 (a Tustin-discretised motor);
    it keeps friction's nonlinearity from being absorbed into spurious zeros.

    Parameters
    ----------
    u, y : arrays
        Input and output records of equal length at period ``dt``.
    na, nb, delay : int
        Denominator order, numerator length and input delay in samples.

    Returns
    -------
    ArxFit
    """
    u = np.asarray(u, dtype=float)
    y = np.asarray(y, dtype=float)
    target = np.diff(y, prepend=y[0]) if integrator else y
    na_fit = na - 1 if integrator else na
    start = max(na_fit, delay + nb - 1) + 1
    rows = []
    for j in range(1, na_fit + 1):
        rows.append(-target[start - j: len(y) - j])
    shape = np.array([1.0, 2.0, 1.0]) if symmetric_numerator else None
    if symmetric_numerator:
        nb = 3
    lagged = [u[start - delay - i: len(u) - delay - i] for i in range(nb)]
    if symmetric_numerator:
        rows.append(sum(c * x for c, x in zip(shape, lagged)))
    else:
        rows.extend(lagged)
    phi = np.column_stack(rows)
    rhs = target[start:]
    theta, *_ = np.linalg.lstsq(phi, rhs, rcond=None)
    a = np.concatenate(([1.0], theta[:na_fit]))
    b = theta[na_fit] * shape if symmetric_numerator else theta[na_fit:]
    resid = rhs - phi @ theta
    den = np.convolve(a, [1.0, -1.0]) if integrator else a
    model = DiscreteTF(b, den, delay=delay, dt=dt)
    ysim = model.simulate(u, y0=y[0])
    return ArxFit(model=model, residual_rms=float(np.sqrt(np.mean(resid ** 2))),
                  simulation_rms=float(np.sqrt(np.mean((ysim - y) ** 2))))
