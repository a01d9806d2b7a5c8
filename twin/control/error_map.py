"""The tool offset's model: what the encoders cannot see, as a function of where the axes are.

delta = (true tool point) - (encoder + nominal kinematics), per axis, is what a machine's
error map and lost motion make it.  :class:`ErrorMap` writes it, for axis i with j the
other axis, as a linear model in its parameters::

    delta_i(q, d) = a_i + g_i q_i + P_i(q_i) + C_i(q_j) + W_i(q_i) - (b_i / 2) d_i

==========  ==========================================================================
a_i         offset at home: slowly drifting (thermal growth of the screw from its bearing)
g_i         scale drift: the position-proportional part of the same thermal growth
P_i(q_i)    pitch table: delta_i against the axis's own position, piecewise linear on
            knots (a CNC's pitch-error compensation table), zero at home
C_i(q_j)    cross table: delta_i against the *other* axis's position (squareness and
            straightness: a CNC's cross compensation table), zero at home
W_i(q_i)    cyclic error of the screw: sum over h = 1..H of s_ih sin(h w q_i) + c_ih cos(h w q_i),
            w = 2 pi / lead (a screw's runout, a wobbling nut: it repeats every turn, which
            no table with knots wider than a turn can hold; ISO 230-2 and ballbars see it,
            CNCs compensate it)
R_i(q)      residual: what no table of one axis can hold, a smooth surface of both positions
            (a carriage's yaw times the other carriage's Abbe arm), bilinear on a coarse
            grid of knots, zero along both home lines (so it never trades with the offset
            or a table there); optional
b_i         lost motion (backlash): the carriage trails the nut by b/2 in the direction of
            motion; ``d_i`` in [-1, 1] says where it sits in the play (+1 pushed forward
            after a move in +, -1 after a move in -; see :class:`~twin.control.reversal.Play`)
==========  ==========================================================================

q are the encoder readings (nominal kinematics), so the model is evaluated on what the
controller has every cycle.  Tables are zero at home because the offset a_i carries the
home value; without that the constant would be in three places at once.  Outside the knot
span a table holds its end value (as a CNC's does).

Examples
--------
>>> import numpy as np
>>> m = ErrorMap(Knots(-0.01, 0.0025, 9), Knots(-0.01, 0.0025, 9))
>>> m.n_params, m.labels(0)[:3]
(19, ['offset', 'scale', 'pitch@-10mm'])
>>> ErrorMap(Knots(-0.01, 0.0025, 9), Knots(-0.01, 0.0025, 9), harmonics=2).labels(1)[-5:]
['cyclic sin 1/turn', 'cyclic cos 1/turn', 'cyclic sin 2/turn', 'cyclic cos 2/turn', 'lost_motion']
>>> h = m.regressor(0, np.array([0.00125, 0.0]), 1.0)
>>> h[m.pitch_slice].round(3).tolist()     # halfway between the knots at 0 and +2.5 mm
[0.0, 0.0, 0.0, 0.0, 0.5, 0.0, 0.0, 0.0]
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["Knots", "ErrorMap", "knots_over"]


@dataclass(frozen=True)
class Knots:
    """Uniform knots ``start + spacing * i``, i = 0..count-1 (m); one of them is at home (0)."""

    start_m: float
    spacing_m: float
    count: int

    def __post_init__(self):
        if self.count < 2 or self.spacing_m <= 0:
            raise ValueError("a table needs at least two knots and a positive spacing")
        home = -self.start_m / self.spacing_m
        if abs(home - round(home)) > 1e-6 or not 0 <= round(home) < self.count:
            raise ValueError("the knots must include home (0) so a table can be zero there")

    @property
    def positions_m(self) -> np.ndarray:
        return self.start_m + self.spacing_m * np.arange(self.count)

    @property
    def home(self) -> int:
        """Index of the knot at home."""
        return int(round(-self.start_m / self.spacing_m))

    def interval(self, q: float) -> tuple[int, float]:
        """(i, w): q lies between knot i and i+1 at fraction w (clamped to the span)."""
        u = (q - self.start_m) / self.spacing_m
        if u <= 0.0:
            return 0, 0.0
        if u >= self.count - 1:
            return self.count - 2, 1.0
        i = int(u)
        return i, u - i

    def hats(self, q: float) -> np.ndarray:
        """The piecewise-linear basis (hat functions) at q: two neighbouring weights."""
        h = np.zeros(self.count)
        i, w = self.interval(q)
        h[i] += 1.0 - w
        h[i + 1] += w
        return h

    def interpolate(self, values, q) -> np.ndarray:
        """The table ``values`` (one per knot) at q (scalar or array), held at the ends."""
        return np.interp(q, self.positions_m, np.asarray(values, dtype=float))

    def to_dict(self) -> dict:
        return {"start_mm": self.start_m * 1e3, "spacing_mm": self.spacing_m * 1e3, "count": self.count}

    @classmethod
    def from_dict(cls, d: dict) -> "Knots":
        return cls(float(d["start_mm"]) * 1e-3, float(d["spacing_mm"]) * 1e-3, int(d["count"]))


def knots_over(lo_m: float, hi_m: float, spacing_m: float, margin_m: float | None = None) -> Knots:
    """Knots every ``spacing_m`` covering [lo, hi] plus a margin (default one spacing), home included."""
    margin = spacing_m if margin_m is None else margin_m
    i0 = int(np.floor(min(lo_m - margin, 0.0) / spacing_m + 1e-9))
    i1 = int(np.ceil(max(hi_m + margin, 0.0) / spacing_m - 1e-9))
    i1 = max(i1, i0 + 1)
    return Knots(i0 * spacing_m, spacing_m, i1 - i0 + 1)


class ErrorMap:
    """The linear model of delta per axis (module doc): layout, regressors, evaluation.

    Parameters
    ----------
    knots_x, knots_y : Knots
        Where the tables of each axis's position have their knots (the pitch table of x
        and the cross table of y against x share ``knots_x``).
    harmonics : int
        H, the harmonics of the screw's cyclic error (0: none).
    lead_m : float
        The screw's lead: the cyclic error's period along the axis (both screws alike).
    residual : (Knots, Knots), optional
        The coarse grid of the residual surface R_i (x knots, y knots); None: no residual.
    """

    def __init__(self, knots_x: Knots, knots_y: Knots, harmonics: int = 0, lead_m: float = 2e-3,
                 residual: tuple[Knots, Knots] | None = None):
        self.knots = (knots_x, knots_y)
        self.harmonics = int(harmonics)
        self.lead_m = float(lead_m)
        self._w = 2.0 * np.pi / self.lead_m
        nx, ny = knots_x.count - 1, knots_y.count - 1       # the home knot is not a parameter
        self._n_table = (nx, ny)
        self._layout = []
        for axis in (0, 1):
            n_self, n_other = self._n_table[axis], self._n_table[1 - axis]
            self._layout.append((2, 2 + n_self, 2 + n_self + n_other))
        self.cyclic_slice = slice(2 + nx + ny, 2 + nx + ny + 2 * self.harmonics)
        self.residual_knots = residual
        rx, ry = (0, 0) if residual is None else (residual[0].count - 1, residual[1].count - 1)
        self.residual_shape = (rx, ry)
        self.residual_slice = slice(self.cyclic_slice.stop, self.cyclic_slice.stop + rx * ry)
        self.n_params = self.residual_slice.stop + 1                     # the same count for both axes
        # which knots of each axis are parameters (all but home), as index arrays: the
        # filter's regressor and tables are made every frame, and np.delete/insert cost more
        self._off_home = tuple(np.delete(np.arange(k.count), k.home) for k in self.knots)
        self._residual_off_home = (None if residual is None else
                                   tuple(np.delete(np.arange(k.count), k.home) for k in residual))

    # -- layout -------------------------------------------------------------------------

    OFFSET, SCALE = 0, 1

    @property
    def lost_motion_index(self) -> int:
        return self.n_params - 1

    @property
    def pitch_slice(self) -> slice:
        """Pitch-table parameters of axis 0 (use :meth:`slices` for either axis)."""
        return self.slices(0)[0]

    def slices(self, axis: int) -> tuple[slice, slice]:
        """(pitch, cross) parameter slices of ``axis``."""
        p0, c0, c1 = self._layout[axis]
        return slice(p0, c0), slice(c0, c1)

    def labels(self, axis: int) -> list[str]:
        own, other = self.knots[axis], self.knots[1 - axis]
        names = "xy"
        pitch = [f"pitch@{q * 1e3:g}mm" for i, q in enumerate(own.positions_m) if i != own.home]
        cross = [f"cross({names[1 - axis]})@{q * 1e3:g}mm" for i, q in enumerate(other.positions_m) if i != other.home]
        cyclic = [f"cyclic {f} {h}/turn" for h in range(1, self.harmonics + 1) for f in ("sin", "cos")]
        residual = []
        if self.residual_knots is not None:
            kx, ky = self.residual_knots
            residual = [f"residual@({a * 1e3:g},{b * 1e3:g})mm" for i, a in enumerate(kx.positions_m) if i != kx.home
                        for j, b in enumerate(ky.positions_m) if j != ky.home]
        return ["offset", "scale"] + pitch + cross + cyclic + residual + ["lost_motion"]

    # -- the regressor ------------------------------------------------------------------

    def regressor(self, axis: int, q_m: np.ndarray, d: float) -> np.ndarray:
        """h such that delta_axis = h @ theta at encoder position ``q_m`` and play state ``d``."""
        h = np.zeros(self.n_params)
        h[self.OFFSET] = 1.0
        h[self.SCALE] = q_m[axis]
        pitch, cross = self.slices(axis)
        h[pitch] = self.knots[axis].hats(q_m[axis])[self._off_home[axis]]
        h[cross] = self.knots[1 - axis].hats(q_m[1 - axis])[self._off_home[1 - axis]]
        h[self.cyclic_slice] = self.cyclic_basis(q_m[axis])
        if self.residual_knots is not None:
            h[self.residual_slice] = self.residual_basis(q_m)
        h[self.lost_motion_index] = -0.5 * d
        return h

    def residual_basis(self, q_m) -> np.ndarray:
        """The residual surface's basis at (x, y): the products of the coarse grid's hats,
        home knots left out (x-major, as :meth:`labels` lists them)."""
        (kx, ky), (ox, oy) = self.residual_knots, self._residual_off_home
        return np.multiply.outer(kx.hats(q_m[0])[ox], ky.hats(q_m[1])[oy]).ravel()

    def residual_grid(self, axis_theta: np.ndarray) -> np.ndarray:
        """R_i of one axis's parameters on the whole coarse grid (home lines included, zero), m."""
        (kx, ky), (ox, oy) = self.residual_knots, self._residual_off_home
        grid = np.zeros((kx.count, ky.count))
        grid[np.ix_(ox, oy)] = np.asarray(axis_theta)[self.residual_slice].reshape(self.residual_shape)
        return grid

    def cyclic_basis(self, q):
        """[sin w q, cos w q, sin 2 w q, cos 2 w q, ...] at q (scalar: (2H,); array: (len, 2H))."""
        phase = np.multiply.outer(np.asarray(q, dtype=float), self._w * np.arange(1, self.harmonics + 1))
        return np.stack([np.sin(phase), np.cos(phase)], axis=-1).reshape(*np.shape(q), 2 * self.harmonics)

    def cyclic_m(self, axis_theta: np.ndarray, q) -> np.ndarray:
        """W_i(q) of one axis's parameters (m), at q (scalar or array)."""
        if not self.harmonics:
            return np.zeros(np.shape(q))
        return self.cyclic_basis(q) @ np.asarray(axis_theta)[self.cyclic_slice]

    def tables(self, axis: int, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(pitch, cross) tables of ``axis`` at every knot (home knot included, zero), m."""
        pitch, cross = self.slices(axis)
        return self._with_home(axis, theta[pitch]), self._with_home(1 - axis, theta[cross])

    def parameters_from_tables(self, axis: int, offset: float, scale: float, pitch_m, cross_m,
                               lost_motion_m: float) -> np.ndarray:
        """theta of ``axis`` from tables at this map's knots (pitch and cross taken relative
        to their home values, which move into the offset)."""
        theta = np.zeros(self.n_params)
        pitch_m, cross_m = np.asarray(pitch_m, float), np.asarray(cross_m, float)
        own, other = self.knots[axis], self.knots[1 - axis]
        theta[self.OFFSET] = offset + pitch_m[own.home] + cross_m[other.home]
        theta[self.SCALE] = scale
        p, c = self.slices(axis)
        theta[p] = np.delete(pitch_m - pitch_m[own.home], own.home)
        theta[c] = np.delete(cross_m - cross_m[other.home], other.home)
        theta[self.lost_motion_index] = lost_motion_m
        return theta

    def _with_home(self, axis: int, values) -> np.ndarray:
        """A table of ``axis``'s knots from its parameters: zero at home."""
        out = np.zeros(self.knots[axis].count)
        out[self._off_home[axis]] = values
        return out
