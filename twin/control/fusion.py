"""Fusion: the encoders for speed, the late vision for truth.

The encoders are fast, smooth and relative; the display is slow, late and absolute.  Their
difference, the tool offset delta = (true tool point) - (encoder + nominal kinematics), is
what the machine's error map and lost motion make it: a function of position and
direction, slowly drifting with temperature (:mod:`~twin.control.error_map`).  The fusion
controller closes its PI on the encoders every cycle, corrected by an estimate of delta::

    y_hat(k) = q(k) + delta_map(q(k)) - (b/2) D(k)       q: encoder reading of cycle k

where delta_map is the learned map (offset, thermal scale, pitch and cross tables) and
-(b/2) D(k) the lost motion along the *planned* play state (so the screw is driven
through the play at each reversal: :mod:`~twin.control.reversal`).

**Learning delta from late vision.**  A vision measurement captured at cycle c gives
delta(c) = y_vision(c) - q(c) exactly against the encoder reading *of that cycle*, however
late it arrives: the controller keeps the encoder history, and the play state the
encoders imply (where the carriage sits in the play), for every cycle.  Each such
delta(c) is a measurement of the map's parameters with the regressor h(q(c), d(c));
:class:`~twin.control.kalman.CaptureTimeKalman` fuses them on the capture timeline
(exact for this problem; its module doc argues why), one filter per axis, with a
random walk on the offset and thermal scale (the drift) and an innovation gate.  A frame
lost by the sensor, or one the gate rejects on either axis, is counted
(:attr:`FusionController.lost_frames`, :attr:`FusionController.rejected_frames`) and
changes nothing: without vision the controller runs on encoder + last map.

With ``learn_from_vision = False`` and a prior from a compensation table it is the encoder
path with a CNC's pitch, cross and backlash compensation applied
(``controller.compensation``): the same mechanism, measured once instead of live.
"""

from __future__ import annotations

import numpy as np

from .error_map import ErrorMap
from .kalman import CaptureTimeKalman
from .pi import PILaw
from .reversal import Play, ReversalCompensation

__all__ = ["FusionController", "FusionPrior"]


class FusionPrior:
    """Mean and covariance of the map's parameters before any vision, per axis.

    The tables get a **smoothness prior**: each is zero at home and leaves it along a line
    whose slope is within ``slope_sigma`` (a pitch or squareness error of a few hundred ppm
    or urad is usual; 2000 is generous), bending by at most about ``curvature_sigma_per_m``
    (the slope itself a random walk along the axis, either side of home: a bow of 10 um over
    100 mm is 0.008 per metre).  Knots far from home may be far off, neighbours follow one
    another: a few samples near one knot cannot throw another about, noise in each knot's
    frames averages over its neighbours, and the map learned where the axes have been
    extends along its trend beyond.

    Parameters
    ----------
    error_map : ErrorMap
    mean : ndarray (2, n), optional
        Default zero (nothing known); from a compensation table, what it measured.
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
    lost_motion_sigma_m : float
        Of the lost motion.
    """

    def __init__(self, error_map: ErrorMap, mean: np.ndarray | None = None, offset_sigma_m: float = 50e-6,
                 scale_sigma: float = 1e-4, slope_sigma: float = 2e-3, curvature_sigma_per_m: float = 0.2,
                 knot_sigma_m: float = 0.05e-6, lost_motion_sigma_m: float = 50e-6):
        n = error_map.n_params
        self.mean = np.zeros((2, n)) if mean is None else np.asarray(mean, dtype=float).reshape(2, n)
        self.covariance = []
        for axis in (0, 1):
            p = np.zeros((n, n))
            p[error_map.OFFSET, error_map.OFFSET] = offset_sigma_m ** 2
            p[error_map.SCALE, error_map.SCALE] = scale_sigma ** 2
            p[error_map.lost_motion_index, error_map.lost_motion_index] = lost_motion_sigma_m ** 2
            for sl, knots in zip(error_map.slices(axis), (error_map.knots[axis], error_map.knots[1 - axis])):
                p[sl, sl] = (_smooth_table_covariance(knots, slope_sigma, curvature_sigma_per_m)
                             + knot_sigma_m ** 2 * np.eye(knots.count - 1))
            self.covariance.append(p)

    def scaled(self, factor: float) -> "FusionPrior":
        """The same mean with every spread times ``factor`` (a table measured once: trusted more)."""
        out = object.__new__(FusionPrior)
        out.mean = self.mean.copy()
        out.covariance = [c * factor ** 2 for c in self.covariance]
        return out


def _smooth_table_covariance(knots, slope_sigma: float, curvature_sigma_per_m: float) -> np.ndarray:
    """Covariance of a table (home knot left out) that is zero at home, with a slope at home
    ~ N(0, slope_sigma^2) shared by both sides, and on each side a slope that random-walks by
    N(0, curvature_sigma^2 h) per knot spacing h: the table integrates the slope."""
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


class FusionController:
    """PI on the encoders + the learned tool offset, with reversal compensation.

    Has :class:`~twin.control.feedback.FeedbackController`'s interface (``reset``,
    ``update(k, released, encoder_m) -> (u, y_hat)``).

    Parameters
    ----------
    pi : PILaw
    error_map : ErrorMap
    reversal : ReversalCompensation
    reference : ndarray (n, 2)
        The a priori reference at every cycle.
    dt : float
    prior : FusionPrior
    measurement_sigma_m : float
        1-sigma of one vision measurement per axis (R of the filter).
    drift_m_per_sqrt_s : float
        Random-walk intensity of the offset (thermal drift) beyond its rate; the scale
        gets ``drift / 0.05 m`` (the same drift at 50 mm from home), the tables a hundredth.
    drift_rate_sigma_m_s, drift_rate_change_m_s_per_sqrt_s : float
        The offset's rate of drift (a screw warming at a steady pace): its prior spread,
        and how fast it may change (integrated random walk, :mod:`~twin.control.kalman`).
    horizon_cycles : int
        How far past its last capture the offset is carried on at its rate (the frames
        in flight and one lost); beyond that it is held: without vision the controller runs
        on encoder + last map.
    gate_sigma : float
        Innovation gate: a frame whose innovation on either axis is beyond this many
        standard deviations is rejected ...
    max_rejected_in_a_row : int
        ... unless this many frames in a row were: then the model is what is wrong, and
        the frame is taken with the offset's uncertainty raised to match it.
    learn_from_vision : bool
        False: the map stays at the prior (a fixed compensation table).
    """

    def __init__(self, pi: PILaw, error_map: ErrorMap, reversal: ReversalCompensation, reference: np.ndarray,
                 dt: float, prior: FusionPrior, measurement_sigma_m: float = 0.3e-6,
                 drift_m_per_sqrt_s: float = 0.05e-6, gate_sigma: float = 5.0, max_rejected_in_a_row: int = 3,
                 learn_from_vision: bool = True, drift_rate_sigma_m_s: float = 0.1e-6,
                 drift_rate_change_m_s_per_sqrt_s: float = 2e-9, horizon_cycles: int = 150):
        self.pi = pi
        self.map = error_map
        self.reversal = reversal
        self.reference = np.asarray(reference, dtype=float)
        self._ref = self.reference.tolist()
        self.dt = float(dt)
        self.prior = prior
        self.r = float(measurement_sigma_m) ** 2
        self.learn = bool(learn_from_vision)
        self.max_rejected_in_a_row = int(max_rejected_in_a_row)
        #: the reversal learning learns from a pass only while the lost motion is known this well (3 sigma)
        self.trusted_lost_motion_m = 2e-6
        n = error_map.n_params
        self.n = n
        self.horizon = int(horizon_cycles)
        # the filter's state: the map's parameters and, last, the rates of drift of the
        # offset and of the thermal scale (the scale's as the offset's 50 mm from home)
        q = np.full(n + 2, (0.01 * drift_m_per_sqrt_s) ** 2)
        q[error_map.OFFSET] = drift_m_per_sqrt_s ** 2
        q[error_map.SCALE] = (drift_m_per_sqrt_s / 0.05) ** 2
        q[error_map.lost_motion_index] = 0.0
        q[n] = drift_rate_change_m_s_per_sqrt_s ** 2
        q[n + 1] = (drift_rate_change_m_s_per_sqrt_s / 0.05) ** 2
        self.filters = []
        for i in (0, 1):
            p0 = np.zeros((n + 2, n + 2))
            p0[:n, :n] = prior.covariance[i]
            p0[n, n] = drift_rate_sigma_m_s ** 2
            p0[n + 1, n + 1] = (drift_rate_sigma_m_s / 0.05) ** 2
            self.filters.append(CaptureTimeKalman(np.append(prior.mean[i], [0.0, 0.0]), p0, q, dt, gate_sigma,
                                                  rates={error_map.OFFSET: n, error_map.SCALE: n + 1}))
        self._knots = error_map.knots
        self.play = Play(2)
        self.engaged = Play(2)          # the play operator with the widest play the filter allows
        n_hist = self._n_hist = len(self.reference)
        # per cycle (None until reached), as Python lists: the hot loop writes them every cycle
        self._q_hist: list = [None] * n_hist             # encoder reading of every cycle
        self._d_hist: list = [None] * n_hist             # play state of every cycle
        # (widest plays, play state in them) of every cycle: the variance of delta from not
        # knowing where the carriage sits, made of them only for the cycles a frame captures
        self._w_hist: list = [None] * n_hist
        self.reset(np.zeros(2))

    # -- the controller interface ------------------------------------------------------

    def reset(self, position_m) -> None:
        self.pi.reset()
        for f in self.filters:
            f.reset()
        n_hist = len(self._q_hist)
        self._q_hist[:] = [None] * n_hist
        self._d_hist[:] = [None] * n_hist
        self._w_hist[:] = [None] * n_hist
        self._play_started = False
        self.lost_frames = 0
        self.rejected_frames = 0
        self.reacquired_frames = 0
        self.accepted_frames = 0
        self._rejected_in_a_row = 0
        self._tables_from_state()
        self.reversal.reset()

    def update(self, k: int, released: list, encoder_m=None) -> tuple[list[float], list[float]]:
        """(voltage, feedback estimate) for cycle k, per axis (V, m), as new lists of floats."""
        if encoder_m is None:
            raise ValueError("the fusion controller needs the encoder reading of every cycle")
        q = encoder_m if type(encoder_m) is list else np.asarray(encoder_m, dtype=float).tolist()
        if not self._play_started:
            self.play.reset(q)
            self.engaged.reset(q)
            self._play_started = True
        d = self.play.update(q, self._backlash)
        # where the carriage sits in the play is certain only once the nut has crossed the
        # widest play the filter allows (3 sigma above its estimate) since the start or the
        # last turn; until then a frame says less about the map than its noise suggests
        wide = self._backlash_upper
        d_wide = self.engaged.update(q, wide)
        if k < self._n_hist:
            self._q_hist[k] = q
            self._d_hist[k] = d
            self._w_hist[k] = (wide, d_wide)
        trusted = self._trusted
        if released and self.learn:
            self._measure(released)
            if self._backlash_upper is not wide:     # a frame taken: this cycle's width was the one before
                trusted = [w - b < self.trusted_lost_motion_m for w, b in zip(wide, self._backlash)]
        reversal = self.reversal
        lost = reversal.lost_motion_m(k, d)
        mapped = self._mapped(q, k)
        y_hat = [mapped[0] + lost[0], mapped[1] + lost[1]]
        r = self._ref[k if k < self._n_hist else self._n_hist - 1]
        u = self.pi.update([r[0] - y_hat[0], r[1] - y_hat[1]], reversal.feedforward_v(k))
        if reversal.records(k):
            # what the reversal learning corrects: the tool's error as encoders + map + play
            # model see it (inside the play a late nut costs the tool nothing)
            b = self._backlash
            reversal.record(k, [r[0] - mapped[0] + 0.5 * b[0] * d[0], r[1] - mapped[1] + 0.5 * b[1] * d[1]],
                            trusted)
        return u, y_hat

    # -- learning ------------------------------------------------------------------------

    def _measure(self, released: list) -> None:
        changed = False
        for m in released:
            if not m.valid:
                self.lost_frames += 1
                continue
            c = int(m.capture_cycle)
            if not 0 <= c < len(self._q_hist) or self._q_hist[c] is None:
                continue
            qc, dc, (wc, ec) = self._q_hist[c], self._d_hist[c], self._w_hist[c]
            uc = [(0.5 * w * (1.0 - abs(e))) ** 2 for w, e in zip(wc, ec)]   # delta's variance from the play
            hs, nus, ss, rs = [], [], [], []
            for i, f in enumerate(self.filters):
                f.predict_to(c)
                h = np.zeros(self.n + 2)                  # the rates are not seen directly
                h[: self.n] = self.map.regressor(i, qc, dc[i])
                rs.append(self.r + float(uc[i]))
                nu, s = f.innovation(float(m.position_m[i] - qc[i]), h, rs[i])
                hs.append(h)
                nus.append(nu)
                ss.append(s)
            if any(nu * nu > f.gate ** 2 * s for nu, s, f in zip(nus, ss, self.filters)):
                self._rejected_in_a_row += 1
                if self._rejected_in_a_row <= self.max_rejected_in_a_row:
                    self.rejected_frames += 1
                    continue
                # frame after frame disagrees: the model is what is wrong (a jump in the
                # machine, a start in an unknown state), so let the offset re-learn
                self.reacquired_frames += 1
                for i, f in enumerate(self.filters):
                    grow = nus[i] ** 2 - ss[i]
                    if grow > 0:
                        f.p[self.map.OFFSET, self.map.OFFSET] += grow
                        nus[i], ss[i] = f.innovation(float(m.position_m[i] - qc[i]), hs[i], rs[i])
            self._rejected_in_a_row = 0
            for f, h, nu, s, r in zip(self.filters, hs, nus, ss, rs):
                f.correct(nu, s, h, r)
                f.keep_nonnegative(self.map.lost_motion_index)
            self.accepted_frames += 1
            changed = True
        if changed:
            self._tables_from_state()

    def _tables_from_state(self) -> None:
        """Cache the map as plain tables (the hot loop evaluates it every cycle), and what
        follows from the lost motion learned; all of it changes only when a frame is taken."""
        self._tables = []
        n, j = self.n, self.map.lost_motion_index
        xs = [f.x.tolist() for f in self.filters]
        for i, (f, x) in enumerate(zip(self.filters, xs)):
            pitch, cross = (t.tolist() for t in self.map.tables(i, f.x[:n]))
            # each interval's rise, as the interpolation would take it every cycle
            rises = [[t[m + 1] - t[m] for m in range(len(t) - 1)] for t in (pitch, cross)]
            self._tables.append((x[self.map.OFFSET], x[n], f.cycle or 0, x[self.map.SCALE], x[n + 1],
                                 pitch, rises[0], cross, rises[1]))
        self._backlash = [max(0.0, x[j]) for x in xs]
        self._backlash_upper = [b + 3.0 * float(np.sqrt(f.p[j, j])) for b, f in zip(self._backlash, self.filters)]
        # the reversal learning learns from a pass only while the lost motion is known
        # well (a fixed table's lost motion does not change from pass to pass: every pass teaches)
        self._trusted = [not self.learn or w - b < self.trusted_lost_motion_m
                         for w, b in zip(self._backlash_upper, self._backlash)]
        self.reversal.set_backlash(self._backlash)

    def _mapped(self, q: list[float], k: int) -> list[float]:
        """Encoder + the map, per axis, at cycle k: q_i + delta_map_i(q)."""
        # each axis's position is looked up once in its knots: it is one axis's pitch
        # table and the other's cross table
        x, y = q
        at_x, at_y = self._knots[0].interval(x), self._knots[1].interval(y)
        tables_x, tables_y = self._tables
        return [self._mapped_axis(tables_x, x, at_x, at_y, k), self._mapped_axis(tables_y, y, at_y, at_x, k)]

    def _mapped_axis(self, tables: tuple, q: float, own: tuple[int, float], other: tuple[int, float], k: int) -> float:
        """q + delta_map of one axis, from its tables and where it and the other axis are in their knots."""
        offset, rate, cycle, scale, scale_rate, pitch, pitch_rise, cross, cross_rise = tables
        ahead = k - cycle                     # carried on at the rates, not for ever
        ahead = (0 if ahead < 0 else ahead if ahead < self.horizon else self.horizon) * self.dt
        (i, w), (j, v) = own, other
        return q + (offset + rate * ahead + (scale + scale_rate * ahead) * q + pitch[i] + w * pitch_rise[i]
                    + cross[j] + v * cross_rise[j])

    # -- what it has learned -------------------------------------------------------------

    @property
    def parameters(self) -> np.ndarray:
        """(2, n) current estimates of the map's parameters (m; the scale dimensionless)."""
        return np.array([f.x[: self.n] for f in self.filters])

    @property
    def drift_rate_m_s(self) -> list[float]:
        """The offset's rate of drift per axis, as learned."""
        return [float(f.x[self.n]) for f in self.filters]

    @property
    def backlash_m(self) -> list[float]:
        return list(self._backlash)

    @property
    def limited(self) -> bool:
        """Whether the last voltage sat at its limit or the integrator was held (anti-windup)."""
        return self.pi.limited

    def stats(self) -> dict:
        """What metrics.json reports: frames taken, rejected by the gate (``rejected``, as the
        other estimators count theirs; ``reacquired``: taken after a run of rejections) and
        lost; the lost motion and drift learned (the compensated encoder takes no frames)."""
        return {"learns_from_vision": self.learn, "accepted_frames": self.accepted_frames,
                "rejected": self.rejected_frames, "reacquired": self.reacquired_frames, "stale": 0,
                "lost_frames": self.lost_frames,
                "backlash_um": {"x": self._backlash[0] * 1e6, "y": self._backlash[1] * 1e6},
                "drift_rate_nm_s": {"x": self.drift_rate_m_s[0] * 1e9, "y": self.drift_rate_m_s[1] * 1e9}}
