"""The error map learned from late vision, robustly: the fusion's learning half.

One capture-time Kalman filter per axis (:mod:`~twin.control.kalman`) over the map's
parameters (:mod:`~twin.control.error_map`) and the drift rates, fed every valid frame as a
measurement of delta = vision - encoder at its capture cycle, with the regressor of that
cycle's encoder reading and play state (:class:`CycleHistory`, which the controller writes
every cycle).  What a frame may do to the map is decided here (:mod:`~twin.control.robust`
has the statistics):

- a frame is **taken** (the Kalman update, down-weighted beyond Huber's bound) when its own
  innovation is within the gate *and* it agrees with the frame taken before it
  (:meth:`MapLearning._agree`: the offset cancels in the difference, so an outlier shows from
  the first frames, before the map is learned);
- with nothing to compare with (the start, a long gap) a frame is believed once the next one
  agrees with it;
- refused frames that agree with one another re-open the map (:meth:`MapLearning._reopen`)
  and are taken: the machine is not what the map says;
- three quarters of two seconds of frames refused are a **vision fault**: the map goes back
  to its last checkpoint (``CHECKPOINT_FRAMES`` frames taken in a row) and is held until
  that many frames in a row agree with it again;
- an axis that has not yet shown its play **borrows the other's** once that one is learned
  (:meth:`MapLearning._lend_play`): both nuts of a table are of one make.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import math

import numpy as np

from .error_map import ErrorMap
from .fusion_prior import FusionPrior
from .kalman import CaptureTimeKalman
from .reversal import Play
from .robust import RobustInnovations

__all__ = ["MapLearning", "CycleHistory"]


@dataclass
class CycleHistory:
    """What the controller knew at every cycle, for the frames that capture it (None until reached).

    ``q``: the encoder reading; ``d``: the play state; ``w``: (the widest plays the filter
    allows, the play state in them, the plays believed, the end of the play each nut last
    pushed at); ``adrift``: (n, 2) bool, an axis's planned stop, where
    the carriage may have slid on in its play.
    """

    n: int
    adrift: np.ndarray
    q: list = field(default_factory=list)
    d: list = field(default_factory=list)
    w: list = field(default_factory=list)

    def clear(self) -> None:
        self.q[:] = self.d[:] = self.w[:] = [None] * self.n
        if len(self.q) != self.n:
            self.q, self.d, self.w = ([None] * self.n for _ in range(3))


class MapLearning:
    """The map's filters and what frames may do to them (module doc).

    Parameters
    ----------
    error_map : ErrorMap
    prior : FusionPrior
    dt : float
    measurement_sigma_m : float
        1-sigma of one vision measurement per axis (the sensor's part of R).
    drift_m_per_sqrt_s : float
        Random-walk intensity of the offset beyond its rate; the scale gets ``drift / 0.05 m``,
        the tables a hundredth.
    drift_rate_sigma_m_s, drift_rate_change_m_s_per_sqrt_s : float
        The offset's rate of drift: its prior spread, and how fast it may change.
    robust : RobustInnovations
    history : CycleHistory
    learn : bool
        False: the map stays at the prior (frames are still judged, for the pass learning).
    anchor_life_cycles : int
        How long a frame taken vouches for the next.
    play_spread : float
        How far one axis' play may differ from the other's, as a fraction of it (1-sigma); 0:
        each axis learns its play on its own.
    """

    CHECKPOINT_FRAMES = 5
    #: a play known to this (1-sigma) is learned: it may lend itself to the other axis
    LEARNED_PLAY_M = 1e-6

    def __init__(self, error_map: ErrorMap, prior: FusionPrior, dt: float, measurement_sigma_m: float,
                 drift_m_per_sqrt_s: float, drift_rate_sigma_m_s: float, drift_rate_change_m_s_per_sqrt_s: float,
                 robust: RobustInnovations, history: CycleHistory, learn: bool = True, anchor_life_cycles: int = 1000,
                 play_spread: float = 0.3):
        self.map = error_map
        self.n = n = error_map.n_params
        self.r = float(measurement_sigma_m) ** 2
        self.robust = robust
        self.history = history
        self.learn = bool(learn)
        self._anchor_life = int(anchor_life_cycles)
        self.play_spread = float(play_spread)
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
            self.filters.append(CaptureTimeKalman(np.append(prior.mean[i], [0.0, 0.0]), p0, q, dt,
                                                  rates={error_map.OFFSET: n, error_map.SCALE: n + 1}))
        self.reset()

    def reset(self) -> None:
        for f in self.filters:
            f.reset()
        self.robust.reset()
        self.lost_frames = 0
        self.accepted_frames = 0
        self.taken: list = []             # (capture cycle, measured position) of the frames taken
        # per axis, the lowest and highest position a frame taken saw: how much of the screw the
        # map has been shown (a cyclic term needs turns of it to stand apart from the offset)
        self.span_m = [[math.inf, -math.inf], [math.inf, -math.inf]]
        self._anchor = None               # the last frame taken: what the next one must agree with
        # the map after the last CHECKPOINT_FRAMES frames taken in a row, each agreeing with the
        # one before (the prior until then): where a vision fault takes the map back to
        self._checkpoint = [(f.x.copy(), f.p.copy(), f.cycle) for f in self.filters]
        self._confirmed = 0
        self._rolled_back = False
        self._recovering = 0

    def _frame(self, m):
        """What the filters need of one valid frame: (capture cycle, z, h, R) per axis, or None."""
        c = int(m.capture_cycle)
        if not 0 <= c < len(self.history.q) or self.history.q[c] is None:
            return None
        qc, dc, (wc, ec, bc, sc) = self.history.q[c], self.history.d[c], self.history.w[c]
        zs, hs, rs = [], [], []
        j = self.map.lost_motion_index
        for i in (0, 1):
            h = np.zeros(self.n + 2)                  # the rates are not seen directly
            h[: self.n] = self.map.regressor(i, qc, dc[i])
            z = float(m.position_m[i] - qc[i])
            if abs(dc[i]) < 1.0:
                # the nut inside the play, off the end it last pushed at (sc): the carriage
                # stands, so the lost motion's term -b/2 d(b) is -b/2 sc + the nut's travel,
                # whatever b; linearized at the play believed (bc), its slope in b is -sc/2,
                # not -d/2 (taken as -d/2, a frame at a turn read with a play believed 3.5 um
                # taught 5 of a 20 um play and was trusted to 4 um)
                half = 0.5 * max(bc[i], Play.FLOOR_M)     # the play operator's half, as it took it
                h[j] = -0.5 * sc[i]
                z += half * (dc[i] - sc[i])
            hs.append(h)
            zs.append(z)
            # the sensor's variance and delta's variance from where the carriage sits in the play
            # (not yet engaged since the start or a turn, or adrift after a stop)
            unsure = 1.0 if self.history.adrift[c, i] else 1.0 - abs(ec[i])
            rs.append(self.r + (0.5 * wc[i] * unsure) ** 2)
        return c, zs, hs, rs, [float(m.position_m[0]), float(m.position_m[1])]

    def _innovations(self, frame):
        """(innovations, h P h', R with the misfit) of a frame at the filters' state."""
        c, zs, hs, rs, _ = frame
        nus, hphs = [], []
        for f, z, h in zip(self.filters, zs, hs):
            f.predict_to(c)
            nu, hph = f.innovation(z, h, 0.0)
            nus.append(nu)
            hphs.append(hph)
        return nus, hphs

    def measure(self, released: list) -> bool:
        """Learn from the frames released this cycle; whether the map changed."""
        changed = False
        robust = self.robust
        for m in released:
            if not m.valid:
                self.lost_frames += 1
                continue
            frame = self._frame(m)
            if frame is None:
                continue
            nus, hphs = self._innovations(frame)
            misfit = robust.misfit(nus, hphs, frame[3])
            if robust.fault:
                # the map is held (and was taken back): frames are only looked at until a stretch
                # of them agree with it and with one another; outliers that chance to agree with
                # each other once are not a recovery
                rs = [r + v for r, v in zip(frame[3], misfit)]
                clean = not robust.refuses(nus, [a + b for a, b in zip(hphs, rs)]) and (
                    self._anchor is None or self._agree(self._anchor, frame))
                self._recovering = self._recovering + 1 if clean else 0
                self._anchor = frame
                if self._recovering < self.CHECKPOINT_FRAMES:
                    robust.hold(frame, nus, frame[0])
                    continue
                robust.recovered()
                self._recovering = 0
                continue
            anchor = self._anchor
            if anchor is not None and frame[0] - anchor[0] > self._anchor_life:
                anchor = self._anchor = None          # too long ago to vouch for anything
            if anchor is None:
                # nothing to compare with (the start, a long gap): a frame is believed once the
                # next one agrees with it; before the map is learned its own innovation says little
                held = robust.candidate
                robust.candidate = frame
                if held is None:
                    continue
                if not self._agree(held, frame):
                    robust.hold(held, [0.0, 0.0], held[0])      # refused: the new one waits in its place
                    continue
                robust.candidate = None
                robust.taken()
                changed |= self._take(held, *self._innovations(held))
                changed |= self._take(frame, *self._innovations(frame))
                continue
            rs = [r + v for r, v in zip(frame[3], misfit)]
            if robust.refuses(nus, [a + b for a, b in zip(hphs, rs)]) or not self._agree(anchor, frame):
                self._confirmed = 0
                if not robust.hold(frame, nus, frame[0], self._agree):
                    continue
                # refused frames that agree with one another: the machine is not what the map
                # says (a jump, a start in an unknown state); open what can explain them, take them
                held = robust.release()
                self._reopen(held)
                for f in held:
                    changed |= self._take(f, *self._innovations(f))
                continue
            robust.taken()
            changed |= self._take(frame, nus, hphs)
            self._confirmed += 1
            if self._confirmed >= self.CHECKPOINT_FRAMES:
                self._checkpoint = [(f.x.copy(), f.p.copy(), f.cycle) for f in self.filters]
                self._confirmed = 0
        if robust.fault and not self._rolled_back:
            # the vision has been refused for seconds: what it taught since the last stretch of
            # frames that agreed is not to be trusted either (outliers that happened to agree at
            # the start, when the map is wide open); back to the map as it was then
            for f, (x, p, cycle) in zip(self.filters, self._checkpoint):
                f.x, f.p, f.cycle = x.copy(), p.copy(), cycle
            self._rolled_back = changed = True
        elif not robust.fault:
            self._rolled_back = False
        if changed and self.play_spread > 0:
            self._lend_play()
        return changed

    def _lend_play(self) -> None:
        """An axis whose play no frame has yet told apart from its offset (it has not reversed
        under the camera) takes the other axis's learned play as a measurement of its own, once.

        Both screws and nuts of a table are of one make and wear alike, so the first axis to
        reverse says what the second's play is to within ``play_spread`` of it: the second's
        first reversal is then driven through at about the right width, not at none (the
        whole play as error until the late frames show it, and for as long as they are lost,
        when a blackout falls on it).  Its own frames take over at its first reversal, the
        lent value weighing no more than a frame or two of them.  Taken only by a play known
        less well than it (so once; a table's play is kept; a roll-back to before it lends it again)."""
        j = self.map.lost_motion_index
        h = np.zeros(self.n + 2)
        h[j] = 1.0
        for lender, borrower in ((self.filters[0], self.filters[1]), (self.filters[1], self.filters[0])):
            p_lend = float(lender.p[j, j])
            if p_lend > self.LEARNED_PLAY_M ** 2:
                continue
            b = max(float(lender.x[j]), 0.0)
            r = (self.play_spread * b) ** 2 + p_lend + self.r
            if borrower.p[j, j] <= r:         # known as well already (a table, or lent before)
                continue
            nu, s = borrower.innovation(b, h, r)
            borrower.correct(nu, s, h, r)
            borrower.keep_nonnegative(j)

    def _agree(self, a, b) -> bool:
        """Whether two frames tell the same map: the difference of their innovations (at the
        current estimate) within the gate of its variance on both axes.  The offset, the map's
        least known part before it is learned, cancels in it, so an outlier shows against the
        frame before it from the very first frames, and outliers, which point anywhere, do not
        agree with one another while the frames of a real jump do.  Where the carriage sits in
        its play is one unknown for two frames in a row, not two independent ones: only the
        change of that uncertainty between them counts (counted apart, at the start, when it is
        the play's whole width, any two frames would agree)."""
        robust = self.robust
        for i, f in enumerate(self.filters):
            ha, hb = a[2][i], b[2][i]
            nu = (b[1][i] - float(hb @ f.x)) - (a[1][i] - float(ha @ f.x))
            dh = hb - ha
            play = np.sqrt(max(a[3][i] - self.r, 0.0)) - np.sqrt(max(b[3][i] - self.r, 0.0))
            var = float(dh @ f.p @ dh) + 2.0 * (self.r + robust.r_misfit[i]) + play * play
            if nu * nu > robust.gate2 * var:
                return False
        return True

    def _take(self, frame, nus, hphs) -> bool:
        """The Kalman update with one frame (down-weighted beyond Huber's bound)."""
        c, zs, hs, r0s, measured = frame
        self._anchor = frame
        robust = self.robust
        weighted = False
        for i, (f, h, nu, hph, r0) in enumerate(zip(self.filters, hs, nus, hphs, r0s)):
            r = r0 + robust.r_misfit[i]
            w = robust.weight(nu, hph + r)
            weighted |= w > 1.0
            r *= w
            if self.learn:
                f.correct(nu, hph + r, h, r)
                f.keep_nonnegative(self.map.lost_motion_index)
        robust.downweighted += int(weighted)
        self.accepted_frames += 1
        self.taken.append((c, measured))
        for span, v in zip(self.span_m, measured):
            span[0], span[1] = min(span[0], v), max(span[1], v)
        return self.learn

    def _reopen(self, frames) -> None:
        """Add back prior covariance on each axis so the frames' mean innovation is one sigma.

        The map's states are re-opened, not the play: a lost motion does not jump (it wears),
        while what does (the carriage slid inside its play at a hard stop, a lubrication
        change, a knock) the offset, the tables and the cyclic terms can take up; opening the
        play as well would let it absorb such a jump and be lost where it matters, at the
        next reversal."""
        j = self.map.lost_motion_index
        for i, f in enumerate(self.filters):
            nu2, hph, hp0h = [], [], []
            opened = f.p0.copy()
            opened[j, :] = opened[:, j] = 0.0
            for c, zs, hs, rs, _ in frames:
                f.predict_to(c)
                nu, s = f.innovation(zs[i], hs[i], rs[i] + self.robust.r_misfit[i])
                nu2.append(nu * nu)
                hph.append(s)
                hp0h.append(float(hs[i] @ opened @ hs[i]))
            scale = (np.mean(nu2) - np.mean(hph)) / max(np.mean(hp0h), 1e-30)
            if scale > 0:
                f.p = f.p + min(scale, 1.0) * opened
