"""What the fusion knows of the error map before any vision: nothing, or a table where it measured.

:class:`FusionPrior` is the mean and covariance of the map's parameters
(:mod:`~twin.control.error_map`) per axis.  Knowing nothing, it is zero with spreads wide
enough for any sloppy machine and a **smoothness** structure on the tables (see the class).
A compensation table measured before (``twin calibrate``) is folded in as what it is, a set
of measurements of the map *where the calibration went*: :meth:`FusionPrior.given_table`
conditions the wide prior on the table's values at the knots inside its measured span, each
as a measurement with the table's own uncertainty.  Inside that span the prior is the table,
held tightly; beyond it the smooth prior carries the table's trend out and widens with the
distance, so frames there teach the map what the table never saw (a table measured on a
10 mm circle, run on 20 mm, is trusted on 10 mm only).

Examples
--------
>>> import numpy as np
>>> from twin.control.error_map import ErrorMap, Knots
>>> em = ErrorMap(Knots(-0.02, 0.0025, 17), Knots(-0.02, 0.0025, 17))
>>> wide = FusionPrior(em)
>>> theta = np.zeros((2, em.n_params)); theta[0, em.slices(0)[0]] = 1e-6     # +1 um on every x pitch knot
>>> p = FusionPrior.given_table(em, theta, measured_m=((-0.01, 0.01), (-0.01, 0.01)))
>>> sd = np.sqrt(np.diag(p.covariance[0]))[em.slices(0)[0]] * 1e6       # um, x pitch knots at -20 .. +20 mm
>>> bool(sd[8] < 0.3 < sd[0] and sd[8] < 0.3 < sd[-1])                  # tight where measured, wide beyond
True
"""

from __future__ import annotations

import numpy as np

from .error_map import ErrorMap

__all__ = ["FusionPrior", "TABLE_SIGMA", "smooth_table_covariance"]

#: 1-sigma a measured table is trusted to, per kind of parameter (m; the scale dimensionless):
#: its knots to a few tenths of a micrometre (one pass of 10 Hz vision, ~0.3 um a frame, 20-50
#: frames a knot, plus what the machine has drifted since), its lost motion to half a
#: micrometre, its offset to a few micrometres (the screw's temperature at home moves it)
TABLE_SIGMA = {"offset": 3e-6, "scale": 2e-5, "knot": 0.25e-6, "cyclic": 0.25e-6, "lost_motion": 0.5e-6}


class FusionPrior:
    """Mean and covariance of the map's parameters before any vision, per axis.

    The tables get a **smoothness prior**: each is zero at home and leaves it along a line
    whose slope is within ``slope_sigma`` (a pitch or squareness error of a few hundred ppm
    or urad is usual; 2000 is generous), bending by at most about ``curvature_sigma_per_m``
    (the slope itself a random walk along the axis, either side of home: a bow of 10 um over
    100 mm is 0.008 per metre).  Knots far from home may be far off, neighbours follow one
    another: a few samples near one knot cannot throw another about, noise in each knot's
    frames averages over its neighbours, and the map learned where the axes have been
    extends along its trend beyond.  The screw's cyclic error gets ``cyclic_sigma_m`` on
    its first harmonic and that over h on the h-th (runout is mostly once a turn).

    Parameters
    ----------
    error_map : ErrorMap
    mean : ndarray (2, n), optional
        Default zero (nothing known).
    offset_sigma_m : float
        Prior spread of the offset at home.
    scale_sigma : float
        Of the thermal scale (dimensionless).
    slope_sigma : float
        Of each table's slope at home (dimensionless).
    curvature_sigma_per_m : float
        Of its bending (change of slope per metre, per square root of a metre of travel).
    knot_sigma_m : float
        Of each knot on its own, beyond the smooth trend (a local pitch deviation).
    cyclic_sigma_m : float
        Of the cyclic error's first harmonic (sine and cosine each).
    lost_motion_sigma_m : float
        Of the lost motion.
    residual_sigma_m : float
        Of the residual surface at each of its knots, neighbours correlated over one knot
        spacing (a squared-exponential kernel along each axis): smooth, and small beside
        the tables (what a working machine's separable map leaves is a fraction of a
        micrometre over the display, a carriage's yaw of tens of urad on a 10 mm arm).
    """

    def __init__(self, error_map: ErrorMap, mean: np.ndarray | None = None, offset_sigma_m: float = 50e-6,
                 scale_sigma: float = 1e-4, slope_sigma: float = 2e-3, curvature_sigma_per_m: float = 0.2,
                 knot_sigma_m: float = 0.05e-6, cyclic_sigma_m: float = 5e-6, lost_motion_sigma_m: float = 50e-6,
                 residual_sigma_m: float = 0.5e-6):
        n = error_map.n_params
        self.mean = np.zeros((2, n)) if mean is None else np.asarray(mean, dtype=float).reshape(2, n)
        self.covariance = []
        harmonic = np.repeat(np.arange(1, error_map.harmonics + 1), 2)
        for axis in (0, 1):
            p = np.zeros((n, n))
            p[error_map.OFFSET, error_map.OFFSET] = offset_sigma_m ** 2
            p[error_map.SCALE, error_map.SCALE] = scale_sigma ** 2
            p[error_map.lost_motion_index, error_map.lost_motion_index] = lost_motion_sigma_m ** 2
            for sl, knots in zip(error_map.slices(axis), (error_map.knots[axis], error_map.knots[1 - axis])):
                p[sl, sl] = (smooth_table_covariance(knots, slope_sigma, curvature_sigma_per_m)
                             + knot_sigma_m ** 2 * np.eye(knots.count - 1))
            c = error_map.cyclic_slice
            p[c, c] = np.diag((cyclic_sigma_m / harmonic) ** 2)
            if error_map.residual_knots is not None:
                r = error_map.residual_slice
                kx, ky = error_map.residual_knots
                p[r, r] = residual_sigma_m ** 2 * np.kron(_kernel(kx), _kernel(ky))
            self.covariance.append(p)

    @classmethod
    def given_table(cls, error_map: ErrorMap, table_theta: np.ndarray, measured_m, has_cyclic: bool = False,
                    sigma: dict | None = None, **wide) -> "FusionPrior":
        """The wide prior conditioned on a measured table (module doc).

        Parameters
        ----------
        error_map : ErrorMap
            The fusion's map (its knots may reach beyond the table's).
        table_theta : ndarray (2, n)
            The table's values as this map's parameters (the table held beyond its knots).
        measured_m : ((x_lo, x_hi), (y_lo, y_hi))
            Where the calibration measured, per axis (m).
        has_cyclic : bool
            Whether the table measured the cyclic error (else that stays at the wide prior).
        sigma : dict, optional
            How far the table is trusted (:data:`TABLE_SIGMA`'s keys).
        **wide
            The wide prior's keywords.
        """
        sig = dict(TABLE_SIGMA, **(sigma or {}))
        out = cls(error_map, **wide)
        theta = np.asarray(table_theta, dtype=float).reshape(2, error_map.n_params)
        for axis in (0, 1):
            rows, spread = [error_map.OFFSET, error_map.SCALE, error_map.lost_motion_index], \
                [sig["offset"], sig["scale"], sig["lost_motion"]]
            for sl, knots, (lo, hi) in zip(error_map.slices(axis), (error_map.knots[axis], error_map.knots[1 - axis]),
                                           (measured_m[axis], measured_m[1 - axis])):
                at = np.delete(knots.positions_m, knots.home)
                inside = np.flatnonzero((at >= lo - 1e-9) & (at <= hi + 1e-9))
                rows += list(np.arange(sl.start, sl.stop)[inside])
                spread += [sig["knot"]] * len(inside)
            if has_cyclic:
                rows += list(range(error_map.cyclic_slice.start, error_map.cyclic_slice.stop))
                spread += [sig["cyclic"]] * (2 * error_map.harmonics)
            rows = np.array(rows)
            # Bayes with the table's values at `rows` as measurements of them, noise `spread`
            p = out.covariance[axis]
            s = p[np.ix_(rows, rows)] + np.diag(np.square(spread))
            gain = np.linalg.solve(s, p[rows]).T                # P H' S^-1 (S symmetric)
            out.mean[axis] = out.mean[axis] + gain @ (theta[axis, rows] - out.mean[axis, rows])
            post = p - gain @ p[rows]
            out.covariance[axis] = 0.5 * (post + post.T)
        return out

    def scaled(self, factor: float) -> "FusionPrior":
        """The same mean with every spread times ``factor``."""
        out = object.__new__(FusionPrior)
        out.mean = self.mean.copy()
        out.covariance = [c * factor ** 2 for c in self.covariance]
        return out


def _kernel(knots) -> np.ndarray:
    """Squared-exponential correlation of a coarse grid's knots (home left out), over one spacing."""
    at = np.delete(knots.positions_m, knots.home) / knots.spacing_m
    return np.exp(-0.5 * np.subtract.outer(at, at) ** 2)


def smooth_table_covariance(knots, slope_sigma: float, curvature_sigma_per_m: float) -> np.ndarray:
    """Covariance of a table (home knot left out) that is zero at home, with a slope at home
    ~ N(0, slope_sigma^2) shared by both sides, and on each side a slope that random-walks by
    N(0, curvature_sigma^2 h^3) per knot spacing h (``curvature_sigma_per_m`` in these units:
    the map's 0.2 is a slope change of 2.5e-5 a 2.5 mm step): the table integrates the slope."""
    h = knots.spacing_m
    steps = np.delete(np.arange(knots.count) - knots.home, knots.home)
    n_side = int(np.max(np.abs(steps)))
    # the table at each knot as a linear map of [slope at home, bends on the + side, bends on the - side]
    a = np.zeros((len(steps), 1 + 2 * n_side))
    for row, j in enumerate(steps):
        side = 1 if j > 0 else 1 + n_side
        a[row, 0] = h * j
        for i in range(1, abs(j)):            # the bend after the i-th step acts on the remaining ones
            a[row, side + i - 1] = np.sign(j) * h * (abs(j) - i)
    sigma = np.r_[slope_sigma, np.full(2 * n_side, curvature_sigma_per_m * np.sqrt(h) * h)]
    return (a * sigma ** 2) @ a.T
