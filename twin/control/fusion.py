"""Fusion: the encoders for speed, the late vision for truth.

The encoders are fast, smooth and relative; the display is slow, late and absolute.  Their
difference, the tool offset delta = (true tool point) - (encoder + nominal kinematics), is
what the machine's error map and lost motion make it: a function of position and
direction, slowly drifting with temperature (:mod:`~twin.control.error_map`).  The fusion
controller closes its PI on the encoders every cycle, corrected by an estimate of delta::

    y_hat(k) = q(k) + delta_map(q(k)) - (b/2) D(k)       q: encoder reading of cycle k

where delta_map is the learned map (offset, thermal scale, pitch and cross tables, the
screws' cyclic error) and -(b/2) D(k) the lost motion: along the *planned* play state
during a reversal's traverse (so the screw is driven through the play), along the play
state the encoders imply elsewhere (:mod:`~twin.control.reversal`).

**Learning delta from late vision** is :mod:`~twin.control.map_learning`'s: a frame captured
at cycle c measures delta(c) = y_vision(c) - q(c) against the encoder reading *of that cycle*,
however late it arrives (the controller keeps every cycle's reading and play state,
:class:`~twin.control.map_learning.CycleHistory`), fused on the capture timeline by one
Kalman filter per axis, robustly (a misfit is noise, an outlier refused, a jump re-learned, a
vision fault held and reported).  Without vision the controller runs on encoder + last map.

**Any path.**  The feedforward follows each screw's path, r - delta_map (the map's slopes
times the planned velocities: a cyclic error is a ripple of the screw's speed); a planned
stop keeps the integrator and puts it back at the restart (what it winds meanwhile against
static friction would turn each restart into a jump); the frames of a stop tell little of
that axis's map (the carriage may have slid on in its play).

**Pass to pass** (``pass_learning``, :mod:`~twin.control.pass_learning`): on a repeated path
a set-point correction per point of the pass, learned from each finished pass's error.

**The tool point from the camera's pose** (:meth:`FusionController.turn_tool`): with a tool
``d`` away from the camera and a target that shows the rotation, the map learns the camera's
yaw per position beside the offset (a :class:`~twin.control.tool_pose.YawModel` on the map's
knots, from each frame's rotation and the encoders at its capture) and the estimate is the
tool's: ``y_hat + (R(theta(q)) - I) d``.  The map itself keeps learning what the frames say
of the camera (their position at the nominal offset): the yaw is the one part of the tool's
error that only the rotation shows.

With ``learn_from_vision = False`` and a prior from a compensation table it is the encoder
path with a CNC's pitch, cross and backlash compensation applied
(``controller.compensation``): the same mechanism, measured once instead of live.
"""

from __future__ import annotations

import math

import numpy as np

from .applied_map import applied_state
from .error_map import ErrorMap
from .fusion_prior import FusionPrior
from .map_learning import CycleHistory, MapLearning
from .pass_learning import PassLearning
from .pi import PILaw
from .reversal import Play, ReversalCompensation
from .robust import RobustInnovations

__all__ = ["FusionController", "FusionPrior"]


def _rises(table: list[float]) -> list[float]:
    """Each interval's rise of a table on knots, as the hot loop's interpolation takes it."""
    return [b - a for a, b in zip(table, table[1:])]


def _bilinear(grid: list, i: int, w: float, j: int, v: float) -> float:
    """A surface on a grid of knots (lists) at fraction w past knot i of x and v past knot j of y."""
    return (1.0 - w) * ((1.0 - v) * grid[i][j] + v * grid[i][j + 1]) + w * ((1.0 - v) * grid[i + 1][j]
                                                                         + v * grid[i + 1][j + 1])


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
        1-sigma of one vision measurement per axis (the sensor's part of R).
    drift_m_per_sqrt_s : float
        Random-walk intensity of the offset (thermal drift) beyond its rate; the scale
        gets ``drift / 0.05 m`` (the same drift at 50 mm from home), the tables a hundredth.
    gate_sigma : float
        Refusal of outliers, in standard deviations (used when ``robust`` is not given).
    learn_from_vision : bool
        False: the map stays at the prior (a fixed compensation table).
    drift_rate_sigma_m_s, drift_rate_change_m_s_per_sqrt_s : float
        The offset's rate of drift (a screw warming at a steady pace): its prior spread,
        and how fast it may change (integrated random walk, :mod:`~twin.control.kalman`).
    horizon_cycles : int
        How far past its last capture the offset is carried on at its rate (the frames
        in flight and one lost); beyond that it is held: without vision the controller runs
        on encoder + last map.
    robust : RobustInnovations, optional
        Misfit variance, down-weighting, refusal, re-opening, the vision fault
        (:mod:`~twin.control.robust`).
    pass_learning : PassLearning, optional
        Learning from pass to pass on a repeated path (:mod:`~twin.control.pass_learning`).
    play_spread : float
        How far one axis' play may differ from the other's (a fraction): the first axis to
        reverse lends its learned play to the other (:class:`~twin.control.map_learning.MapLearning`).
    """

    #: screw turns the frames must have seen on an axis before its cyclic terms are applied
    CYCLIC_TURNS = 2.0
    #: a cyclic pair whose prior spread is below this was measured (a table): applied from the start
    CYCLIC_KNOWN_M = 1e-6

    def __init__(self, pi: PILaw, error_map: ErrorMap, reversal: ReversalCompensation, reference: np.ndarray,
                 dt: float, prior: FusionPrior, measurement_sigma_m: float = 0.3e-6,
                 drift_m_per_sqrt_s: float = 0.05e-6, gate_sigma: float = 5.0, learn_from_vision: bool = True,
                 drift_rate_sigma_m_s: float = 0.1e-6, drift_rate_change_m_s_per_sqrt_s: float = 2e-9,
                 horizon_cycles: int = 150, robust: RobustInnovations | None = None,
                 pass_learning: PassLearning | None = None, play_spread: float = 0.3):
        self.pi = pi
        self.map = error_map
        self.reversal = reversal
        self.reference = np.asarray(reference, dtype=float)
        self._ref = self.reference.tolist()
        self.dt = float(dt)
        self.prior = prior
        self.learn = bool(learn_from_vision)
        self.pass_learning = pass_learning
        #: the reversal learning learns from a pass only while the lost motion is known this well (3 sigma)
        self.trusted_lost_motion_m = 2e-6
        self.n = error_map.n_params
        self.horizon = int(horizon_cycles)
        self._knots = error_map.knots
        self._spacing = (error_map.knots[0].spacing_m, error_map.knots[1].spacing_m)
        self._slopes = (0.0, 0.0, 0.0, 0.0)
        self._cyclic = error_map.cyclic_slice
        self._harmonics = error_map.harmonics
        self._residual_knots = error_map.residual_knots
        self._residual = None                 # per axis, the residual surface on its grid (lists)
        self._w = 2.0 * math.pi / error_map.lead_m
        self.play = Play(2)
        self.engaged = Play(2)          # the play operator with the widest play the filter allows
        # the integrator across a planned stop: kept at the stop, put back at the restart (cycle ->
        # [(axis, "stop" | "restart")]): what it winds up meanwhile against static friction only
        # holds the axis still, and at the restart the friction feedforward takes that role
        self._integrator_events: dict[int, list] = {}
        # per axis, the cycles of a planned stop and a little after the restart: where the
        # carriage may have slid on inside its play when the nut stopped harder than the
        # guideway's friction can stop it (a square corner stops an axis at once: 2 mm/s into
        # 20 um of play slides ~8 um); a frame of then says little of that axis's map
        self._adrift = np.zeros((len(reference), 2), dtype=bool)
        settle = int(round(0.05 / dt))
        for axis, stops in enumerate(reversal.plan.standstills):
            for a, b in stops:
                self._integrator_events.setdefault(a, []).append((axis, "stop"))
                self._integrator_events.setdefault(b, []).append((axis, "restart"))
                self._adrift[a: b + settle, axis] = True
        if pass_learning is not None:
            pass_learning.hold_where(self._adrift)
        self._n_hist = len(self.reference)
        # per cycle, as Python lists: the hot loop writes them every cycle, a frame reads its own
        self.history = CycleHistory(self._n_hist, self._adrift)
        robust = robust if robust is not None else RobustInnovations(2, gate_sigma)
        #: how long a frame taken vouches for the next (two seconds, or ten frames at least)
        life = max(int(round(2.0 / dt)), 10 * max(1, int(horizon_cycles) // 3))
        self.learning = MapLearning(error_map, prior, dt, measurement_sigma_m, drift_m_per_sqrt_s,
                                    drift_rate_sigma_m_s, drift_rate_change_m_s_per_sqrt_s, robust, self.history,
                                    self.learn, life, play_spread)
        self.filters = self.learning.filters
        self.robust = robust
        self.yaw = None
        self.tool_offset_m = (0.0, 0.0)
        self._yaw_tables = None
        self.reset(np.zeros(2))

    def turn_tool(self, offset_m, yaw) -> None:
        """Estimate the tool point ``offset_m`` (m, from the optical centre) from the camera's
        pose: ``yaw`` (a :class:`~twin.control.tool_pose.YawModel` on this map's knots, maybe
        seeded by a table) is learned from the frames' rotations while the map learns."""
        if yaw.knots is None or any(a != b for a, b in zip(yaw.knots, self._knots)):
            raise ValueError("the fusion's yaw must be a YawModel on the map's own knots")
        self.yaw = yaw
        self.tool_offset_m = (float(offset_m[0]), float(offset_m[1]))
        yaw.reset()
        self._cache_yaw()

    # -- the controller interface ------------------------------------------------------

    def reset(self, position_m) -> None:
        self.pi.reset()
        self.learning.reset()
        self.history.clear()
        self._play_started = False
        self._held_integral = [None, None]
        self._pass_settled = True
        self._tables_from_state()
        self.reversal.reset()
        if self.yaw is not None:
            self.yaw.reset()
            self._cache_yaw()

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
            history = self.history
            history.q[k] = q
            history.d[k] = d
            history.w[k] = (wide, d_wide, self._backlash, self.play.side)
        trusted = self._trusted
        if released and self.yaw is not None and self.learn:
            self._learn_yaw(released)
        if released and (self.learn or self.pass_learning is not None):
            if self.learning.measure(released):
                self._tables_from_state()
            if self._backlash_upper is not wide:     # a frame taken: this cycle's width was the one before
                trusted = [w - b < self.trusted_lost_motion_m for w, b in zip(wide, self._backlash)]
        reversal = self.reversal
        lost = reversal.lost_motion_m(k, d)
        mapped = self._mapped(q, k)
        y_hat = [mapped[0] + lost[0], mapped[1] + lost[1]]
        r = self._ref[k if k < self._n_hist else self._n_hist - 1]
        setpoint = r
        learning = self.pass_learning
        if learning is not None:
            if learning.due(k):
                learning.finish(k, self._pass_residuals(), self._pass_settled)
                self._pass_settled = True
            if self._pass_settled and not (trusted[0] and trusted[1]) or self.robust.fault:
                self._pass_settled = False
            learning.record(k, [r[0] - y_hat[0], r[1] - y_hat[1]])
            c = learning.correction(k)
            setpoint = [r[0] + c[0], r[1] + c[1]]
        events = self._integrator_events.get(k)
        if events is not None:
            self._stop_or_restart(events)
        u = self.pi.update([setpoint[0] - y_hat[0], setpoint[1] - y_hat[1]],
                           self._map_feedforward(k, reversal.feedforward_v(k)))
        if reversal.records(k):
            # what the reversal learning corrects: the tool's error as encoders + map + play
            # model see it (inside the play a late nut costs the tool nothing)
            b = self._backlash
            reversal.record(k, [r[0] - mapped[0] + 0.5 * b[0] * d[0], r[1] - mapped[1] + 0.5 * b[1] * d[1]],
                            trusted)
        return u, y_hat

    def _learn_yaw(self, released) -> None:
        """The frames' rotations, each at the encoders of its capture, into the yaw; held while
        the vision is at fault (as the map is)."""
        if self.robust.fault:
            return
        changed = False
        history = self.history.q
        for m in released:
            c = int(m.capture_cycle)
            if m.valid and math.isfinite(m.theta_rad) and 0 <= c < self._n_hist and history[c] is not None:
                changed |= self.yaw.update(history[c], m.theta_rad)
        if changed:
            self._cache_yaw()

    def _cache_yaw(self) -> None:
        yaw = self.yaw
        tx, ty = yaw.tables()
        self._yaw_tables = (float(yaw.mean[0]), tx, _rises(tx), ty, _rises(ty))

    def _stop_or_restart(self, events) -> None:
        integral = self.pi.integral
        for axis, what in events:
            if what == "stop":
                self._held_integral[axis] = integral[axis]
            elif self._held_integral[axis] is not None:
                integral[axis] = self._held_integral[axis]
        self.pi.integral = integral

    # -- learning ------------------------------------------------------------------------

    def _pass_residuals(self) -> list:
        """(capture cycle, y_hat as the map stands now - vision) of the pass's frames: what the
        map still gets wrong along the pass, for the pass learning."""
        out = []
        for c, measured in self.learning.taken:
            est = self._estimate_now(self.history.q[c], c)
            out.append((c, [est[0] - measured[0], est[1] - measured[1]]))
        self.learning.taken = []
        return out

    def _estimate_now(self, q: list[float], c: int) -> list[float]:
        """y_hat of an earlier cycle c with the map as it stands, at the camera (the yaw's
        turn of the tool left out, as the frames it is compared with leave it): its drift taken
        back to c at the learned rates, the lost motion along the plan as the loop applies it."""
        out = []
        plan = self.reversal.plan.direction
        for i, f in enumerate(self.filters):
            x = self._states[i]                      # the map as the loop applies it
            back = (c - (f.cycle or 0)) * self.dt
            offset = x[self.map.OFFSET] + x[self.n] * back
            scale = x[self.map.SCALE] + x[self.n + 1] * back
            h = self.map.regressor(i, np.asarray(q), 0.0)
            value = q[i] + float(h[2: self.n - 1] @ x[2: self.n - 1]) + offset + scale * q[i]
            b = self._backlash[i]
            d = plan[min(c, len(plan) - 1), i] if self.reversal.drive_through else self.history.d[c][i]
            out.append(value - 0.5 * b * d)
        return out

    def _tables_from_state(self) -> None:
        """Cache the map as plain tables (the hot loop evaluates it every cycle), and what
        follows from the lost motion learned; all of it changes only when a frame is taken."""
        self._tables = []
        n, j = self.n, self.map.lost_motion_index
        self._states = states = [self._applied_state(i, f) for i, f in enumerate(self.filters)]
        xs = [x.tolist() for x in states]
        start, width = self._cyclic.start, 2 * self._harmonics
        for i, (f, x) in enumerate(zip(self.filters, xs)):
            pitch, cross = (t.tolist() for t in self.map.tables(i, states[i][:n]))
            cyclic = x[start: start + width]
            self._tables.append((x[self.map.OFFSET], x[n], f.cycle or 0, x[self.map.SCALE], x[n + 1],
                                 pitch, _rises(pitch), cross, _rises(cross), cyclic if any(cyclic) else []))
        if self._residual_knots is not None:
            grids = [self.map.residual_grid(x) for x in states]
            self._residual = [g.tolist() for g in grids] if any(g.any() for g in grids) else None
        self._backlash = [max(0.0, x[j]) for x in xs]
        self._backlash_upper = [b + 3.0 * float(np.sqrt(f.p[j, j])) for b, f in zip(self._backlash, self.filters)]
        # the reversal learning learns from a pass only while the lost motion is known
        # well (a fixed table's lost motion does not change from pass to pass: every pass teaches)
        self._trusted = [not self.learn or w - b < self.trusted_lost_motion_m
                         for w, b in zip(self._backlash_upper, self._backlash)]
        self.reversal.set_backlash(self._backlash)

    def _applied_state(self, axis: int, f) -> np.ndarray:
        """The map the loop applies (:func:`~twin.control.applied_map.applied_state`): the
        cyclic pairs and the residual the data does not ask for left out; a fixed table as it is."""
        if not self.learn or not (self._harmonics or self._residual_knots):
            return f.x
        low, high = self.learning.span_m[axis]
        return applied_state(f.x, f.p, f.p0, self.map, high - low, self.CYCLIC_TURNS, self.CYCLIC_KNOWN_M)

    def _mapped(self, q: list[float], k: int) -> list[float]:
        """Encoder + the map, per axis, at cycle k: q_i + delta_map_i(q); the map's slopes
        along both axes are left in ``self._slopes`` (for the feedforward)."""
        # each axis's position is looked up once in its knots: it is one axis's pitch
        # table and the other's cross table
        x, y = q
        at_x, at_y = self._knots[0].interval(x), self._knots[1].interval(y)
        tables_x, tables_y = self._tables
        hx, hy = self._spacing
        mx, own_x, cross_x = self._mapped_axis(tables_x, x, at_x, at_y, k, hx, hy)
        my, own_y, cross_y = self._mapped_axis(tables_y, y, at_y, at_x, k, hy, hx)
        if self._residual is not None:
            # the residual surface, bilinear on its coarse grid (its slopes left out of the feedforward)
            (i, w), (j, v) = self._residual_knots[0].interval(x), self._residual_knots[1].interval(y)
            gx, gy = self._residual
            mx += _bilinear(gx, i, w, j, v)
            my += _bilinear(gy, i, w, j, v)
        self._slopes = (own_x, cross_x, own_y, cross_y)
        if self._yaw_tables is not None:
            # the tool turned about the camera by the yaw where the carriages are: (R - I) d
            # (its slope is left out of the feedforward's: |d| dtheta/dq is 2e-5 for a yaw of
            # 40 urad per 100 mm, 2e-4 for a 10 urad cyclic yaw of 20 mm period)
            a, tx, rx, ty, ry = self._yaw_tables
            (i, w), (j, v) = at_x, at_y
            theta = a + tx[i] + w * rx[i] + ty[j] + v * ry[j]
            dx, dy = self.tool_offset_m
            c, s = math.cos(theta) - 1.0, math.sin(theta)
            mx += dx * c - dy * s
            my += dx * s + dy * c
        return [mx, my]

    def _mapped_axis(self, tables: tuple, q: float, own: tuple[int, float], other: tuple[int, float], k: int,
                     h_own: float, h_other: float) -> tuple[float, float, float]:
        """q + delta_map of one axis, from its tables and where it and the other axis are in
        their knots; and the map's slope along the axis itself and along the other."""
        offset, rate, cycle, scale, scale_rate, pitch, pitch_rise, cross, cross_rise, cyclic = tables
        ahead = k - cycle                     # carried on at the rates, not for ever
        ahead = (0 if ahead < 0 else ahead if ahead < self.horizon else self.horizon) * self.dt
        (i, w), (j, v) = own, other
        g = scale + scale_rate * ahead
        value = q + offset + rate * ahead + g * q + pitch[i] + w * pitch_rise[i] + cross[j] + v * cross_rise[j]
        # a table is held beyond its end knots: no slope there
        slope = g + (pitch_rise[i] / h_own if 0.0 < w < 1.0 else 0.0)
        if cyclic:
            # sin(h a), cos(h a) by the angle-addition recurrence: one sin and cos a cycle
            a = self._w * q
            s1, c1 = math.sin(a), math.cos(a)
            sh, ch = s1, c1
            for n in range(0, len(cyclic), 2):
                harmonic = self._w * (n // 2 + 1)
                value += cyclic[n] * sh + cyclic[n + 1] * ch
                slope += harmonic * (cyclic[n] * ch - cyclic[n + 1] * sh)
                sh, ch = sh * c1 + ch * s1, ch * c1 - sh * s1
        return value, slope, (cross_rise[j] / h_other if 0.0 < v < 1.0 else 0.0)

    def _map_feedforward(self, k: int, u: list[float]) -> list[float]:
        """The feedforward along the *screw's* path: the tool follows r, so each screw runs
        r - delta_map, whose velocity differs from r's by the map's slopes times the
        velocities (a cyclic error of 3 um at a 2 mm lead is a 1 % ripple of the screw's
        speed: without it the PI would need ~0.7 um of error to make that voltage)."""
        v = self.reversal.planned_velocity(k)
        own_x, cross_x, own_y, cross_y = self._slopes
        kff = self.reversal.kff
        return [u[0] - kff * (own_x * v[0] + cross_x * v[1]), u[1] - kff * (own_y * v[1] + cross_y * v[0])]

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

    @property
    def rejected_frames(self) -> int:
        return self.robust.refused

    @property
    def reacquired_frames(self) -> int:
        return self.robust.reopened

    @property
    def accepted_frames(self) -> int:
        return self.learning.accepted_frames

    @property
    def lost_frames(self) -> int:
        return self.learning.lost_frames

    def stats(self) -> dict:
        """What metrics.json reports: frames taken, refused as outliers (``rejected``, as the
        other estimators count theirs; ``reacquired``: taken after re-opening the map for a
        run of refused frames that agreed), down-weighted and lost; the misfit the map leaves,
        the vision faults; the lost motion, drift and cyclic error learned; the pass learning."""
        robust = self.robust.stats(self.dt)
        out = {"learns_from_vision": self.learn, "accepted_frames": self.accepted_frames,
               "rejected": robust.pop("refused"), "reacquired": robust.pop("reopened"), "stale": 0,
               "lost_frames": self.lost_frames, **robust,
               "backlash_um": {"x": self._backlash[0] * 1e6, "y": self._backlash[1] * 1e6},
               "drift_rate_nm_s": {"x": self.drift_rate_m_s[0] * 1e9, "y": self.drift_rate_m_s[1] * 1e9}}
        if self._harmonics:
            theta = self.parameters
            out["cyclic_um"] = {a: [float(math.hypot(*theta[i, self._cyclic][2 * h: 2 * h + 2])) * 1e6
                                    for h in range(self._harmonics)] for i, a in enumerate("xy")}
        if self.pass_learning is not None:
            out["pass_learning"] = list(self.pass_learning.history)
        if self.yaw is not None:
            bx, by = self.yaw.slopes_rad_per_m
            tx, ty = self.yaw.tables()
            # the yaw where the tool is at home (encoder zero), its tables on the map's knots
            out["yaw_map"] = {"rotations_used": self.yaw.used, "rotations_rejected": self.yaw.rejected,
                              "at_tool_home_urad": float(self.yaw.mean[0]) * 1e6,
                              "curvature_chosen": self.yaw.curvatures[self.yaw.best],
                              "slope_urad_per_100mm": {"x": bx * 1e5, "y": by * 1e5},
                              "knots": {a: k.to_dict() for a, k in zip("xy", self._knots)},
                              "table_urad": {"x": [v * 1e6 for v in tx], "y": [v * 1e6 for v in ty]}}
        return out
