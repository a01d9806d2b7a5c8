"""Axis reversals: lost motion and the friction reversal, compensated from the reference.

At a reversal of an axis two things go wrong on a leadscrew drive, both known before they
happen because the reference is known a priori:

- **lost motion** (backlash): the nut must cross the play b before the carriage follows
  the other way; an encoder on the screw sees the nut move while the tool stands still;
- **the friction reversal** ("quadrant glitch"): the screw/nut friction flips sign with the
  screw's velocity; a loop that waits for its error to build up the opposite voltage lets
  the screw stick and then jump.

:class:`ReversalPlan` finds every reversal of each axis in the sampled reference and lays
out the **planned play state** D(k) in [-1, 1]: +1 while the axis moves in +, -1 in -,
crossing over a short traverse (a quintic step of ``traverse_s``, centred on the
reversal, so the carriage is at rest at the turning point while the nut crosses the play).
The compensation (as CNC controls do with backlash and quadrant-glitch compensation):

- the screw is commanded b/2 ahead of the carriage in the planned direction, so it is
  driven through the lost motion during the traverse (the controller adds -(b/2) D(k) to
  its feedback, i.e. +(b/2) D(k) to the screw's reference);
- the feedforward is the drive model inverted along that *screw* path: velocity gain,
  mechanical time constant and Coulomb friction switched with the screw's planned velocity,
  evaluated the model's input delay ahead (:meth:`ReversalCompensation.feedforward_v`);
- a **learned** correction per axis and reversal direction (:class:`ReversalLearning`):
  what the loop still gets wrong around a reversal repeats on every pass, so the
  feedback error of each pass is added, low-passed, to the next pass's feedforward
  (iterative learning control).

:class:`Play` is the play operator that tells where the carriage sits in the play from the
encoder history alone (the lost-motion regressor of :mod:`~twin.control.error_map`).

Examples
--------
>>> import numpy as np
>>> t = np.arange(0, 2.0, 0.002)
>>> r = np.column_stack([1e-3 * np.sin(np.pi * t), np.zeros_like(t)])   # x reverses at 0.5 s, 1.5 s
>>> plan = ReversalPlan(r, 0.002, traverse_s=0.02)
>>> [(k * 0.002, new) for k, new in plan.reversals[0]]
[(0.0, 1.0), (0.5, -1.0), (1.5, 1.0)]
>>> float(plan.direction[250, 0]), float(plan.direction[240, 0]), float(plan.direction[260, 0])
(0.0, 1.0, -1.0)
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["Play", "ReversalPlan", "ReversalCompensation", "ReversalLearning", "smooth_step", "drive_constants"]


def drive_constants(model, dt: float) -> tuple[float, float, float, int]:
    """(velocity gain m/s/V, mechanical time constant s, Coulomb friction V, input delay) of a
    drive model (:class:`~twin.lti.DiscreteTF` in mm per V, or its friction variant)."""
    gain = float(model.velocity_gain()) * 1e-3
    poles = np.real(model.poles())
    mechanical = [p for p in poles if 0.0 < p < 1.0 - 1e-9]
    tau = -dt / math.log(max(mechanical)) if mechanical else 0.0
    return gain, tau, float(getattr(model, "coulomb_v", 0.0)), int(model.delay)


def smooth_step(u: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Quintic step S(u) from 0 to 1 on [0, 1] and its first two derivatives in u (zero
    velocity and acceleration at both ends: the nut meets the carriage without a knock)."""
    u = np.clip(np.asarray(u, dtype=float), 0.0, 1.0)
    s = u ** 3 * (10.0 - 15.0 * u + 6.0 * u * u)
    ds = 30.0 * u * u * (1.0 - u) ** 2
    dds = 60.0 * u * (1.0 - u) * (1.0 - 2.0 * u)
    return s, ds, dds


class Play:
    """Play operator per axis: where the carriage sits in the play, from the encoder.

    The carriage (held by its guideway friction) stays put while the nut moves inside the
    play and is dragged once the nut reaches either end: z = clamp(z, q - b/2, q + b/2),
    with q the encoder reading.  The play state is d = (q - z) / (b/2) in [-1, 1].
    """

    #: the narrowest play the operator works with: a play model needs some width to say a direction
    FLOOR_M = 0.5e-6

    def __init__(self, n_axes: int = 2, floor_m: float = FLOOR_M):
        self.n_axes = n_axes
        self.floor_m = float(floor_m)
        self.reset(np.zeros(n_axes))

    def reset(self, position_m) -> None:
        self.z = [float(v) for v in position_m]          # carriage centred in the play
        self._q = list(self.z)
        self._pushed = [False] * self.n_axes              # has the nut reached the carriage yet?
        # the end of the play each nut last pushed at (0: none); a new list when one changes, so
        # that the fusion's history keeps it per cycle without a copy
        self.side = [0.0] * self.n_axes
        self._backlash, self._half = None, []

    def update(self, q_m, backlash_m) -> list[float]:
        """Play state of every axis after the encoder reads ``q_m`` (backlash per axis).

        ``backlash_m``: a new list whenever the plays change, never the same list changed in
        place (the halves are kept for the list object: two calls a cycle, a comparison of
        values would cost the fusion more than the rest of this method).  A new play keeps
        where the carriage sits *in* the play (d) once the nut has pushed it: a carriage pushed
        to one end stays at that end whatever the play is believed to be (taking z as it was
        would put it mid-play when the play is believed wider, and a map learning the play
        would learn from that artefact); a carriage never pushed since the start stays where
        it is (z), wherever the ends are believed to be.
        """
        if backlash_m is not self._backlash:               # the halves, once per new list of plays
            half = [0.5 * max(float(b), self.floor_m) for b in backlash_m]
            if self._half:
                self.z = [q - (q - z) / old * new if pushed else z
                          for q, z, old, new, pushed in zip(self._q, self.z, self._half, half, self._pushed)]
            self._backlash, self._half = backlash_m, half
        self._q = q_m
        out = []
        z_all = self.z
        for i, half in enumerate(self._half):
            q, z = float(q_m[i]), z_all[i]
            # z = min(max(z, q - half), q + half), without the two calls (the same ties and NaNs)
            lo = q - half
            if lo > z:
                z = lo
                self._pushed[i] = True
                if self.side[i] != 1.0:
                    self.side = self.side[:i] + [1.0] + self.side[i + 1:]
            hi = q + half
            if hi < z:
                z = hi
                self._pushed[i] = True
                if self.side[i] != -1.0:
                    self.side = self.side[:i] + [-1.0] + self.side[i + 1:]
            z_all[i] = z
            out.append((q - z) / half)
        return out


class ReversalPlan:
    """Reversals of each axis of a sampled reference and the planned play state D(k).

    Parameters
    ----------
    reference_m : ndarray (n, 2)
    dt : float
    traverse_s : float
        Duration of the nut's crossing of the play, centred on each reversal.
    still_m_s : float
        Below this reference speed an axis is standing still (no direction).
    """

    def __init__(self, reference_m: np.ndarray, dt: float, traverse_s: float = 0.03, still_m_s: float = 1e-9):
        r = np.asarray(reference_m, dtype=float)
        n, n_axes = r.shape
        self.dt = float(dt)
        self.width = max(2, int(round(traverse_s / dt)))
        self.velocity = np.gradient(r, dt, axis=0)
        self.acceleration = np.gradient(self.velocity, dt, axis=0)
        self.direction = np.zeros((n, n_axes))        # D(k)
        self.rate = np.zeros((n, n_axes))             # dD/dt
        self.rate2 = np.zeros((n, n_axes))            # d2D/dt2
        self.reversals: list[list[tuple[int, float]]] = []
        for i in range(n_axes):
            events = self._events(self.velocity[:, i], still_m_s)
            self.reversals.append(events)
            self._lay_out(i, events, n)
        #: per axis, (first cycle at rest, first cycle moving again) of every planned stop of
        #: 50 ms or more that the axis starts again from (a corner, a dwell, another axis's move)
        self.standstills = [self._stops(np.abs(self.velocity[:, i]) <= still_m_s, self.rate[:, i] == 0.0)
                            for i in range(n_axes)]

    def _events(self, v: np.ndarray, still: float) -> list[tuple[int, float]]:
        """(cycle, new direction) at the start and at every sign change of the motion."""
        sign = np.where(v > still, 1.0, np.where(v < -still, -1.0, 0.0))
        moving = np.flatnonzero(sign)
        if not moving.size:
            return []
        changes = np.flatnonzero(sign[moving][1:] != sign[moving][:-1]) + 1
        events = [(int(moving[0]), float(sign[moving[0]]))]
        for j in changes:
            last, first = int(moving[j - 1]), int(moving[j])
            # the turning point lies between the last cycle of the old direction and the first of
            # the new; across a standstill (a corner, a dwell) the nut crosses the play just before
            # the axis moves again, so that it is engaged then, not floating for the whole stop
            # with an integrator winding up against friction
            k = (last + first + 1) // 2 if first - last <= self.width else first - self.width // 2
            events.append((k, float(sign[moving[j]])))
        return events

    def _stops(self, still: np.ndarray, no_traverse: np.ndarray) -> list[tuple[int, int]]:
        at_rest = np.concatenate([[False], still & no_traverse, [False]])
        edges = np.flatnonzero(np.diff(at_rest.astype(np.int8)))
        shortest = int(round(0.05 / self.dt))
        n = len(still)
        return [(int(a), int(b)) for a, b in zip(edges[::2], edges[1::2]) if b - a >= shortest and 0 < a and b < n]

    def _lay_out(self, i: int, events, n: int) -> None:
        w, dt = self.width, self.dt
        level = 0.0
        for j, (k, new) in enumerate(events):
            start = 0 if k == 0 else max(0, k - w // 2)
            nxt = events[j + 1][0] - w // 2 if j + 1 < len(events) else n
            idx = np.arange(start, min(nxt, n))
            s, ds, dds = smooth_step((idx - start) / w)
            jump = new - level
            self.direction[idx, i] = level + jump * s
            self.rate[idx, i] = jump * ds / (w * dt)
            self.rate2[idx, i] = jump * dds / (w * dt) ** 2
            level = new


class ReversalLearning:
    """Iterative learning of the feedforward around each reversal, per axis and direction.

    A window of ``before_s`` .. ``after_s`` about each reversal holds a correction voltage
    profile u_j(tau) for reversals into direction j.  During a pass the feedback error e(tau)
    is recorded; when the window closes the profile becomes
    ``Q[u(tau) + gain * e(tau + lead)]`` with Q a zero-phase moving average of
    ``smoothing_s`` (P-type ILC with a lead for the drive's lag and a Q-filter for
    robustness).

    Parameters
    ----------
    plan : ReversalPlan
    gain_v_per_m : float
        Learning gain (V per m of feedback error); 0 disables learning.
    """

    def __init__(self, plan: ReversalPlan, gain_v_per_m: float, before_s: float = 0.1, after_s: float = 0.5,
                 lead_s: float = 0.02, smoothing_s: float = 0.02):
        dt = plan.dt
        self.plan = plan
        self.gain = float(gain_v_per_m)
        self.before = int(round(before_s / dt))
        self.length = self.before + int(round(after_s / dt))
        self.lead = int(round(lead_s / dt))
        self.smooth = max(1, int(round(smoothing_s / dt)))
        n, n_axes = plan.direction.shape
        # which window (axis, direction) each cycle belongs to, and where in it
        self._window = np.full((n, n_axes), -1, dtype=int)
        self._tau = np.zeros((n, n_axes), dtype=int)
        self._ends: list[dict[int, tuple[int, int]]] = [dict() for _ in range(n_axes)]
        for i, events in enumerate(plan.reversals):
            for k, new in events[1:]:             # the start from rest is not a reversal
                lo, hi = k - self.before, min(k - self.before + self.length, n)
                if lo < 0:
                    continue
                self._window[lo:hi, i] = 0 if new > 0 else 1
                self._tau[lo:hi, i] = np.arange(hi - lo)
                self._ends[i][hi - 1] = (lo, 0 if new > 0 else 1)
        self._window_rows, self._tau_rows = self._window.tolist(), self._tau.tolist()   # read every cycle
        # the cycles inside some window: the others have nothing to record and no correction
        self._inside = np.any(self._window >= 0, axis=1).tolist()
        self._no_correction = [0.0] * n_axes
        self.profiles = np.zeros((n_axes, 2, self.length))     # V, [axis, direction, tau]
        self._profile_rows = self.profiles.tolist()             # the same, read every cycle (see _learn)
        self.passes = np.zeros((n_axes, 2), dtype=int)
        self.skipped = np.zeros(n_axes, dtype=int)
        self._error = np.zeros((n_axes, self.length))
        self._clean = [True] * n_axes

    def reset(self) -> None:
        """Keep what was learned (a new run on the same machine starts from it)."""
        self._error[:] = 0.0

    def correction_v(self, k: int, axis: int) -> float:
        return self.corrections_v(k)[axis]

    def corrections_v(self, k: int) -> list[float]:
        """The learned correction of cycle k, per axis (V)."""
        if k >= len(self._inside) or not self._inside[k]:
            return self._no_correction
        rows, taus = self._profile_rows, self._tau_rows[k]
        return [rows[i][w][taus[i]] if w >= 0 else 0.0 for i, w in enumerate(self._window_rows[k])]

    def records(self, k: int) -> bool:
        """Whether :meth:`record` of cycle k would use the error: learning, and inside a
        window (a window ends inside itself: outside all of them there is nothing to do)."""
        return self.gain != 0.0 and k < len(self._inside) and self._inside[k]

    def record(self, k: int, error_m, trusted=None) -> None:
        """Error of cycle k; learns when a window ends, unless some cycle of it was not
        ``trusted`` (per axis: the pass ran on a compensation still being learned, and what
        went wrong then will not repeat)."""
        if not self.records(k):
            return
        window, taus = self._window_rows[k], self._tau_rows[k]
        for i in range(len(error_m)):
            if window[i] >= 0:
                tau = taus[i]
                if tau == 0:
                    self._clean[i] = True
                self._error[i, tau] = error_m[i]
                if trusted is not None and not trusted[i]:
                    self._clean[i] = False
            end = self._ends[i].get(k)
            if end is not None:
                if self._clean[i]:
                    self._learn(i, end[1])
                else:
                    self.skipped[i] += 1

    def _learn(self, axis: int, direction: int) -> None:
        e = self._error[axis]
        shifted = np.empty_like(e)
        shifted[: self.length - self.lead] = e[self.lead:]
        shifted[self.length - self.lead:] = e[-1]
        u = self.profiles[axis, direction] + self.gain * shifted
        kernel = np.ones(self.smooth) / self.smooth
        pad = self.smooth
        u = np.convolve(np.pad(u, pad, mode="edge"), kernel, mode="same")[pad:-pad]
        u *= smooth_step(np.arange(self.length) / (0.1 * self.length))[0] * smooth_step(
            (self.length - 1 - np.arange(self.length)) / (0.1 * self.length))[0]   # fades in and out
        self.profiles[axis, direction] = u
        self._profile_rows[axis][direction] = u.tolist()
        self.passes[axis, direction] += 1
        self._error[axis] = 0.0


class ReversalCompensation:
    """Lost-motion traverse + friction-reversal feedforward along the planned screw path.

    Parameters
    ----------
    plan : ReversalPlan
    velocity_gain_m_s_per_v : float
        The drive model's velocity gain.
    time_constant_s : float
        Its mechanical time constant.
    coulomb_v : float
        Its Coulomb friction, as a voltage.
    delay_cycles : int
        Its input delay: the feedforward is evaluated this far ahead.
    friction_band_m_s : float
        The friction feedforward follows tanh(v / band) of the screw's planned velocity.
    learning : ReversalLearning, optional
    drive_through : bool
        False: no compensation (for comparison): the lost motion follows the play state the
        encoders imply, and the feedforward follows the reference alone with the friction
        smoothed over ``friction_band_m_s`` (what ``FeedbackController`` does).
    """

    def __init__(self, plan: ReversalPlan, velocity_gain_m_s_per_v: float, time_constant_s: float,
                 coulomb_v: float, delay_cycles: int = 1, friction_band_m_s: float = 5e-6,
                 learning: ReversalLearning | None = None, drive_through: bool = True):
        self.plan = plan
        self.drive_through = bool(drive_through)
        if not self.drive_through:
            delay_cycles, time_constant_s, learning = 0, 0.0, None
        self.kff = 1.0 / float(velocity_gain_m_s_per_v)
        self.tau = float(time_constant_s)
        self.coulomb_v = float(coulomb_v)
        self.band = float(friction_band_m_s)
        self.learning = learning
        n, n_axes = plan.direction.shape
        ahead = np.minimum(np.arange(n) + int(delay_cycles), n - 1)
        # the parts of the feedforward that do not depend on the lost motion, once
        self._v_ref = plan.velocity[ahead].tolist()
        self._ff_ref = (self.kff * (plan.velocity + self.tau * plan.acceleration))[ahead].tolist()
        # per metre of half-play: the traverse's velocity and acceleration feedforward
        through = 1.0 if self.drive_through else 0.0
        self._rate = (through * plan.rate[ahead]).tolist()
        self._ff_rate = (through * self.kff * (plan.rate + self.tau * plan.rate2))[ahead].tolist()
        self._direction = plan.direction.tolist()
        self.n = n
        self.n_axes = n_axes
        self.backlash_m = [0.0] * n_axes
        self._used = [0.0] * n_axes

    def set_backlash(self, backlash_m) -> None:
        """The lost motion to drive through (per axis, m); taken up between traverses."""
        self.backlash_m = [max(0.0, float(b)) for b in backlash_m]

    def reset(self) -> None:
        self._used = list(self.backlash_m)
        if self.learning is not None:
            self.learning.reset()

    def lost_motion_m(self, k: int, play_state) -> list[float]:
        """The offset of the carriage from the nut, per axis: -(b/2) D(k) along the planned
        play state during a traverse (so the loop drives the screw through the play), and
        -(b/2) d, the play state the encoders imply, everywhere else (without compensation:
        always).  Outside a traverse the two agree while the screw follows the plan; when it
        does not (a correction against the direction of the last move, at a standstill, pulls
        the nut back into the play) the carriage stays where it is, and the estimate with it."""
        if not self.drive_through:
            return [-0.5 * b * d for b, d in zip(self.backlash_m, play_state)]
        if k >= self.n:
            k = self.n - 1
        rate, direction, used, backlash = self._rate[k], self._direction[k], self._used, self.backlash_m
        out = []
        for i in range(self.n_axes):
            if rate[i] == 0.0:
                used[i] = backlash[i]         # never change b in mid-traverse
                out.append(-0.5 * backlash[i] * play_state[i])
            else:
                out.append(-0.5 * used[i] * direction[i])
        return out

    def planned_velocity(self, k: int) -> list[float]:
        """The reference's velocity per axis, the model's delay ahead (m/s)."""
        return self._v_ref[k if k < self.n else self.n - 1]

    def feedforward_v(self, k: int) -> list[float]:
        """Voltage feedforward of cycle k per axis (after :meth:`lost_motion_m` of k)."""
        if k >= self.n:
            k = self.n - 1
        v_ref, rate, ff_ref, ff_rate = self._v_ref[k], self._rate[k], self._ff_ref[k], self._ff_rate[k]
        coulomb, band, used = self.coulomb_v, self.band, self._used
        learned = self.learning.corrections_v(k) if self.learning is not None else None
        out = []
        for i in range(self.n_axes):
            half = 0.5 * used[i]
            v = v_ref[i] + half * rate[i]
            u = ff_ref[i] + half * ff_rate[i] + coulomb * math.tanh(v / band)
            if learned is not None:
                u += learned[i]
            out.append(u)
        return out

    def records(self, k: int) -> bool:
        """Whether :meth:`record` of cycle k would use the error (a caller may skip making it)."""
        return self.learning is not None and self.learning.records(k)

    def record(self, k: int, error_m, trusted=None) -> None:
        """The tool's error at cycle k, for the learning (see :meth:`ReversalLearning.record`)."""
        if self.learning is not None:
            self.learning.record(k, error_m, trusted)
