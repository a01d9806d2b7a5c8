"""The tool point from the camera's pose: offset and rotation, and the tool's offset from the camera.

A camera measures where its optical centre ``c`` is against the display; the tool point is
``c + R(theta) d`` for a tool ``d`` from it (``machine.tool_offset_mm``) and the camera's yaw
``theta``.  A sensor releases ``c + d`` (the rotation ignored) and, with a star target, the
measured ``theta`` (:attr:`twin.sensing.timing.Measurement.theta_rad`); this module turns
the two into the tool point:

- :class:`YawModel` learns the yaw as a function of position from each measurement's
  rotation and the encoders latched at its capture (a Bayesian least-squares fit, updated
  measurement by measurement, with an outlier gate).  A carriage's yaw is a function of where
  it is (ISO 230-1): the model averages the frames' noise (~9 urad each) down, and is there
  between frames and where vision is lost.  Two bases, one mechanism: linear in position,
  ``theta(q) = a + b_x q_x + b_y q_y`` (a compensation table's yaw, which a CNC loads as
  slopes), or **the map's**: ``theta(q) = a + Y_x(q_x) + Y_y(q_y)``, piecewise linear on the
  fusion map's knots with the map's smoothness prior, so a bow or a cyclic yaw is learned where
  the path goes as the map learns the offset (:class:`~twin.control.fusion.FusionController`
  holds one);
- :func:`tool_correction_m` is ``(R(theta) - I) d``, what the nominal offset misses;
- :class:`ToolPoseCorrection` wraps any controller: each released measurement's position
  gets the correction at the yaw its model gives at the capture's encoders, and (a
  compensation table's yaw, on the encoder path) the encoder reading gets the correction at
  the table's yaw where the encoders are.

Examples
--------
>>> import numpy as np
>>> yaw = YawModel(sigma_rad=8e-6)
>>> rng = np.random.default_rng(0)
>>> for q in rng.uniform(-0.05, -0.03, (400, 2)):
...     _ = yaw.update(q, 4e-4 * q[0] + 2.5e-4 * q[1] + rng.normal(0, 8e-6))
>>> abs(yaw.predict([-0.04, -0.03]) * 1e6 + 23.5) < 1.0     # -16 - 7.5 urad
True
>>> tool_correction_m(-23.5e-6, [0.04, 0.03]).round(9).tolist()    # (R - I) d: 0.7 um, -0.94 um
[7.05e-07, -9.4e-07]
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["YawModel", "tool_correction_m", "ToolPoseCorrection"]


def tool_correction_m(theta_rad: float, offset_m) -> np.ndarray:
    """``(R(theta) - I) d``: where a tool ``d`` from the camera is, beyond its nominal offset,
    when the camera has turned by ``theta`` (rad, counter-clockwise)."""
    dx, dy = float(offset_m[0]), float(offset_m[1])
    c, s = math.cos(theta_rad) - 1.0, math.sin(theta_rad)
    return np.array([dx * c - dy * s, dx * s + dy * c])


class YawModel:
    """The camera's yaw as a function of position, learned from measured rotations.

    Parameters
    ----------
    sigma_rad : float
        1-sigma noise of one measured rotation.
    prior_rad : float
        Prior spread of the yaw at the first measurement's position (linear) or at home (knots).
    prior_slope_rad_per_m : float
        Prior spread of each slope (1e-3 rad/m: 100 urad per 100 mm).
    gate_sigma : float
        A rotation further than this many sigmas from the model (its noise and the model's
        own uncertainty together) is left out, once the model has seen 10 rotations.
    knots : (Knots, Knots), optional
        The map's knots per axis: the yaw is then ``a + Y_x(q_x) + Y_y(q_y)``, tables zero at
        home, piecewise linear, held beyond the end knots (as the map's tables are).  Without:
        linear in position.
    curvature : float or tuple of float
        With knots, how far a table's slope may bend (the map prior's random walk of the slope
        along the axis, in :func:`~twin.control.fusion_prior.smooth_table_covariance`'s units:
        1 is a slope change of 1.25e-4 rad/m a 2.5 mm step, so the hypotheses are made for
        the map's default knot spacing, ``controller.map_spacing_mm``).  Several values are several hypotheses, all updated with every rotation; the
        one with the most evidence (the product of its predictive densities of the rotations
        so far) is the model's.  The default (1, 10): a yaw nearly linear over the path, or
        one that bends within a few millimetres (a rail's bolt pitch), since no single
        value serves both: on the as-built circle (emulated, 64 s, 600 frames of 9 urad), 1 learns a linear yaw
        to 0.54 urad RMS along the path and a 10 urad cyclic yaw of 20 mm period to 5.3, 10 the
        same to 0.94 and 0.96.
    knot_sigma_rad : float or tuple of float
        With knots, each knot's own spread beyond the smooth trend (a local twist of a rail),
        per hypothesis.

    Examples
    --------
    >>> from twin.control.error_map import knots_over
    >>> kx, ky = knots_over(-0.02, 0.02, 0.0025), knots_over(-0.03, 0.01, 0.0025)
    >>> yaw = YawModel(9e-6, knots=(kx, ky))
    >>> rng = np.random.default_rng(1)
    >>> bow = lambda x: 2e-5 * (x / 0.02) ** 2                        # a bow of 20 urad along x
    >>> circle = lambda a: (0.02 * np.cos(a), -0.01 + 0.02 * np.sin(a))   # a 20 mm circle
    >>> for a in rng.uniform(0, 2 * np.pi, 600):
    ...     q = circle(a)
    ...     _ = yaw.update(q, 4e-4 * q[0] + bow(q[0]) + rng.normal(0, 9e-6))
    >>> err = [yaw.predict(circle(a)) - (4e-4 * circle(a)[0] + bow(circle(a)[0])) for a in np.linspace(0, 6.2, 50)]
    >>> bool(np.sqrt(np.mean(np.square(err))) < 2e-6)        # ~1 urad along the path (the frames: 9)
    True
    """

    def __init__(self, sigma_rad: float, prior_rad: float = 1e-3, prior_slope_rad_per_m: float = 1e-3,
                 gate_sigma: float = 5.0, knots=None, curvature=(1.0, 10.0),
                 knot_sigma_rad=(0.5e-6, 0.3e-6)):
        self.sigma2 = float(sigma_rad) ** 2
        self.gate_sigma = float(gate_sigma)
        self.knots = None if knots is None else tuple(knots)
        #: the hypotheses' curvatures (None: linear)
        self.curvatures = None if knots is None else tuple(float(c) for c in np.atleast_1d(curvature))
        if self.knots is None:
            priors = [np.diag([prior_rad ** 2, prior_slope_rad_per_m ** 2, prior_slope_rad_per_m ** 2])]
        else:
            from .fusion_prior import smooth_table_covariance  # noqa: PLC0415  (one prior for every table)
            curvatures = np.atleast_1d(curvature).astype(float)
            sigmas = np.broadcast_to(np.atleast_1d(knot_sigma_rad).astype(float), curvatures.shape)
            priors = []
            for c, k_sigma in zip(curvatures, sigmas):
                blocks = [smooth_table_covariance(k, prior_slope_rad_per_m, c) + k_sigma ** 2 * np.eye(k.count - 1)
                          for k in self.knots]
                p = np.zeros((1 + sum(len(b) for b in blocks),) * 2)
                p[0, 0] = prior_rad ** 2
                nx = len(blocks[0])
                p[1: 1 + nx, 1: 1 + nx] = blocks[0]
                p[1 + nx:, 1 + nx:] = blocks[1]
                priors.append(p)
            self._off_home = tuple(np.delete(np.arange(k.count), k.home) for k in self.knots)
        self._priors = [(np.zeros(len(p)), p) for p in priors]
        self._seeded_origin = None
        self.reset()

    def reset(self) -> None:
        self._means = [m.copy() for m, _ in self._priors]
        self._covs = [p.copy() for _, p in self._priors]
        self.log_evidence = np.zeros(len(self._priors))
        self.best = 0
        # linear: positions are taken from the first one seen (conditioning) or the seeded
        # prior's; knots: from home
        self.origin = (0.0, 0.0) if self.knots is not None else self._seeded_origin
        self.used = 0
        self.rejected = 0

    @property
    def mean(self) -> np.ndarray:
        """The parameters of the hypothesis with the most evidence."""
        return self._means[self.best]

    @property
    def cov(self) -> np.ndarray:
        return self._covs[self.best]

    def _row(self, q) -> np.ndarray:
        if self.knots is None:
            return np.array([1.0, float(q[0]) - self.origin[0], float(q[1]) - self.origin[1]])
        (kx, ky), (ox, oy) = self.knots, self._off_home
        return np.concatenate(([1.0], kx.hats(float(q[0]))[ox], ky.hats(float(q[1]))[oy]))

    def condition(self, positions_m, theta_rad, sigma_rad) -> None:
        """Take ``theta_rad`` at each of ``positions_m`` as known to ``sigma_rad`` (one, or one
        each) and make that the prior (a compensation table's yaw where it measured: what a
        reset returns to, the linear model's origin with it)."""
        if self.origin is None:
            self.origin = (float(positions_m[0][0]), float(positions_m[0][1]))
        self._seeded_origin = self.origin
        h = np.array([self._row(q) for q in positions_m])
        noise = np.diag(np.broadcast_to(np.square(np.asarray(sigma_rad, dtype=float)), (len(h),)))
        priors = []
        for mean, cov in zip(self._means, self._covs):
            s = h @ cov @ h.T + noise
            gain = np.linalg.solve(s, h @ cov).T
            mean = mean + gain @ (np.asarray(theta_rad, dtype=float) - h @ mean)
            cov = cov - gain @ h @ cov
            priors.append((mean, 0.5 * (cov + cov.T)))
        self._priors = priors
        self.reset()

    def update(self, q_m, theta_rad: float) -> bool:
        """Take one measured rotation at encoder position ``q_m``; False if gated out (by the
        hypothesis with the most evidence)."""
        if not math.isfinite(theta_rad):
            return False
        if self.origin is None:
            self.origin = (float(q_m[0]), float(q_m[1]))
        h = self._row(q_m)
        steps = []
        for mean, cov in zip(self._means, self._covs):
            ph = cov @ h
            steps.append((ph, float(h @ ph) + self.sigma2, theta_rad - float(h @ mean)))
        _, s, innovation = steps[self.best]
        if self.used >= 10 and innovation * innovation > self.gate_sigma ** 2 * s:
            self.rejected += 1
            return False
        for i, (ph, s, innovation) in enumerate(steps):
            gain = ph / s
            self._means[i] = self._means[i] + gain * innovation
            self._covs[i] = self._covs[i] - np.outer(gain, ph)
            self.log_evidence[i] -= 0.5 * (innovation * innovation / s + math.log(s))
        self.best = int(np.argmax(self.log_evidence))
        self.used += 1
        return True

    def predict(self, q_m) -> float:
        """The yaw (rad) at encoder position ``q_m``; 0 before any rotation was measured."""
        if self.origin is None:
            return 0.0
        return float(self._row(q_m) @ self.mean)

    def tables(self) -> tuple[list[float], list[float]]:
        """With knots: the yaw's table of each axis at every knot, home included, rad (the
        offset ``a`` in neither): what a loop evaluates every cycle."""
        out, at = [], 1
        for k, off in zip(self.knots, self._off_home):
            t = np.zeros(k.count)
            t[off] = self.mean[at: at + k.count - 1]
            at += k.count - 1
            out.append(t.tolist())
        return out[0], out[1]

    @property
    def slopes_rad_per_m(self) -> tuple[float, float]:
        """The yaw's change per metre along x and along y (with knots: the least-squares line
        through each table over its knots)."""
        if self.knots is None:
            return float(self.mean[1]), float(self.mean[2])
        return tuple(float(np.polyfit(k.positions_m, t, 1)[0]) for k, t in zip(self.knots, self.tables()))


class ToolPoseCorrection:
    """A controller whose tool point comes from the camera's pose (module doc).

    Parameters
    ----------
    inner : controller
        Any controller of the loop (``update(k, released, encoder) -> (u, y_hat)``).
    offset_m : array_like
        The tool's offset from the optical centre (``machine.tool_offset_mm``), m.
    yaw : YawModel, optional
        Learned from the released measurements' rotations; corrects their positions.
    table_yaw : callable, optional
        ``table_yaw(q) -> rad``: a compensation table's yaw; corrects the encoder reading
        (the encoder path, which has no rotation of its own).
    """

    def __init__(self, inner, offset_m, yaw: YawModel | None = None, table_yaw=None):
        self.inner = inner
        self.offset_m = np.asarray(offset_m, dtype=float)[:2]
        self.yaw = yaw
        self.table_yaw = table_yaw

    _OWN = ("inner", "offset_m", "yaw", "table_yaw")

    def __getattr__(self, name):            # limited, estimator, ... are the inner controller's
        return getattr(self.__dict__["inner"], name)

    def __setattr__(self, name, value):     # and so is what a caller sets (an analysis's estimator)
        if name in self._OWN:
            object.__setattr__(self, name, value)
        else:
            setattr(self.inner, name, value)

    def reset(self, position_m) -> None:
        if self.yaw is not None:
            self.yaw.reset()
        self.inner.reset(position_m)

    def update(self, k: int, released, encoder):
        if self.yaw is not None and released:
            out = []
            for m in released:
                if m.valid:
                    q = m.encoder_m if m.encoder_m is not None else m.position_m
                    self.yaw.update(q, m.theta_rad)
                    m = m._replace(position_m=m.position_m + tool_correction_m(self.yaw.predict(q), self.offset_m))
                out.append(m)
            released = out
        if self.table_yaw is not None:
            corr = tool_correction_m(self.table_yaw(encoder), self.offset_m)
            encoder = [float(encoder[0]) + float(corr[0]), float(encoder[1]) + float(corr[1])]
        return self.inner.update(k, released, encoder)

    def stats(self) -> dict:
        out = dict(self.inner.stats())
        if self.yaw is not None:
            bx, by = self.yaw.slopes_rad_per_m
            out["yaw_model"] = {"rotations_used": self.yaw.used, "rotations_rejected": self.yaw.rejected,
                                "slope_urad_per_100mm": {"x": bx * 1e5, "y": by * 1e5}}
        return out
