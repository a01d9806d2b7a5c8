"""The monodromy matrix of the periodic loop, built from the twin's own loop objects with one axis per state variable."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import numpy as np

from ...lti import EQ_5_1, EQ_5_3, DiscreteTF

__all__ = ["MARGINAL_TOL", "LoopSetup", "DEFAULT_SETUP", "monodromy", "spectral_radius", "analytic_continuous_radius"]


#: rho within this of 1 counts as marginal (bounded), e.g. the model's integrator at Kp2 = 0
MARGINAL_TOL = 1e-7


@dataclass
class LoopSetup:
    """One linear loop: plant, model, PI, corrector and vision timing.

    Attributes
    ----------
    plant, model : DiscreteTF
        Per-axis plant and Smith model, mm per V.
    kc_v_per_mm, ti_s : float
        The PI.
    delay_cycles, interval_cycles, averaging : int
        Vision timing (capture to release, captures apart, frames per measurement).
    path_prediction : str
        ``zoh`` ... ``interp3`` as in ``controller.path_prediction``.
    kp2 : float
        Model input corrector gain, V/mm.
    interpolation_anchor : str
        ``reference`` or ``tracking-error``, as ``controller.interpolation_anchor``.
    label : str
    """

    plant: DiscreteTF = field(default_factory=EQ_5_1.copy)
    model: DiscreteTF = field(default_factory=EQ_5_3.copy)
    kc_v_per_mm: float = 10.0
    ti_s: float = 0.05
    delay_cycles: int = 50
    interval_cycles: int = 50
    averaging: int = 1
    path_prediction: str = "zoh"
    kp2: float = 0.0
    interpolation_anchor: str = "reference"
    label: str = ""

    @property
    def period(self) -> int:
        return max(1, int(self.interval_cycles))

    @property
    def dt(self) -> float:
        return self.plant.dt

    def with_(self, **changes) -> "LoopSetup":
        return dataclasses.replace(self, **changes)

    def describe(self) -> str:
        timing = ("continuous (every cycle, no delay)" if self.period == 1 and self.delay_cycles == 0
                  else f"{self.delay_cycles * self.dt * 1e3:g} ms delay, {self.period}-cycle interval")
        return (f"{self.path_prediction}, {timing}, PI Kc {self.kc_v_per_mm:g} V/mm Ti {self.ti_s:g} s")


#: the issue's default: Eq. 5.1 plant, Eq. 5.3 model, PI 10 V/mm 0.05 s, 100 ms | 50 cycles, ZOH
DEFAULT_SETUP = LoopSetup(label="zoh_m, 100 ms | 50 cycles")


class _TruthSensor:
    """The sensor mechanism (:class:`twin.sensing.sensors.Sensor`) reading the plant exactly."""

    def __new__(cls, schedule):
        from ...sensing.sensors import Sensor  # noqa: PLC0415

        class TruthSensor(Sensor):
            kind = "emulated"

            def read_frame(self, k, plant, reference_m):
                return plant.true_position_m(), True

        return TruthSensor(schedule)


class _LiftedLoop:
    """The twin's loop objects with one axis per state variable (see the module doc)."""

    def __init__(self, setup: LoopSetup, n_axes: int, n_cycles: int):
        from ...control.feedback import FeedbackController  # noqa: PLC0415
        from ...control.pi import PILaw  # noqa: PLC0415
        from ...control.smith import SmithPredictor  # noqa: PLC0415
        from ...plants import TransferFunctionPlant  # noqa: PLC0415
        from ...sensing.timing import MeasurementSchedule  # noqa: PLC0415
        dt = setup.dt
        self.n = n_axes
        self.reference = np.zeros((n_cycles + 8 * setup.period + setup.delay_cycles + 8, n_axes))
        self.plant = TransferFunctionPlant(setup.plant, dt=dt, n_axes=n_axes)
        self.schedule = MeasurementSchedule(setup.period, setup.delay_cycles, setup.averaging)
        self.sensor = _TruthSensor(self.schedule)
        self.estimator = SmithPredictor(setup.model, setup.path_prediction, setup.kp2, self.reference,
                                        setup.delay_cycles, setup.period, n_axes=n_axes,
                                        interpolation_anchor=setup.interpolation_anchor)
        self.pi = PILaw(setup.kc_v_per_mm * 1e3, setup.ti_s, dt, limit_v=np.inf, n_axes=n_axes)
        self.controller = FeedbackController(self.pi, self.estimator, self.reference, dt, 0.0)
        self.plant.reset(np.zeros(n_axes))
        self.sensor.reset()
        self.controller.reset(np.zeros(n_axes))

    def step(self, k: int) -> None:
        """One control cycle, in :func:`twin.sim.loop.simulate`'s order."""
        released = self.sensor.poll(k, self.plant, self.reference[k])
        u, _ = self.controller.update(k, released, self.plant.encoder_position_m())
        self.plant.step(u)

    # -- the state as named slots ------------------------------------------------------
    def slots(self, k: int) -> list:
        """(name, getter, setter) for every state number at the start of cycle k."""
        out = []

        def arr_slots(name, arr_of_axis, length):
            for j in range(length):
                out.append((f"{name}[{j}]", (lambda j=j: np.array([arr_of_axis(i)[j] for i in range(self.n)])),
                            (lambda v, j=j: [arr_of_axis(i).__setitem__(j, v[i]) for i in range(self.n)])))

        for name, tfs in (("plant", self.plant.axes), ("model", self.estimator.models)):
            for part, idx in (("u", 0), ("y", 1)):
                arr_slots(f"{name}.{part}", lambda i, tfs=tfs, idx=idx: tfs[i].state[idx], len(tfs[0].state[idx]))
        pi = self.pi
        out.append(("pi.integral", lambda: pi.integral, lambda v: setattr(pi, "integral", v)))
        est = self.estimator
        in_flight = self.schedule.in_flight()
        # the model outputs a measurement in flight will be paired with (captured before k)
        for c in sorted({int(m.capture_cycle) for m in in_flight if m.capture_cycle < k}):
            out.append((f"ym_hist[k{c - k}]", (lambda c=c: est.model_output_at(c).copy()),
                        (lambda v, c=c: est.model_output_at(c).__setitem__(slice(None), v))))
        for name, dq in zip(("plant_samples", "model_samples"), est.sample_streams):
            for j in range(len(dq)):
                out.append((f"{name}[{j}]", (lambda dq=dq, j=j: np.array(dq[j], dtype=float)),
                            (lambda v, dq=dq, j=j: dq.__setitem__(j, np.array(v, dtype=float)))))
        for j in range(len(in_flight)):
            out.append((f"in_flight[{j}]", (lambda j=j: self.schedule.in_flight()[j].position_m * 1e3),
                        (lambda v, j=j: self._set_in_flight(j, v))))
        return out

    def _set_in_flight(self, j, value_mm):
        m = self.schedule.in_flight()[j]
        self.schedule.replace_in_flight(j, m._replace(position_m=np.asarray(value_mm, dtype=float) * 1e-3))


def _warmup_cycles(setup: LoopSetup) -> int:
    from ...control.path_prediction import samples_needed  # noqa: PLC0415
    p = setup.period
    cycles = setup.delay_cycles + setup.averaging + p * (samples_needed(setup.path_prediction) + 2)
    return p * math.ceil(cycles / p)


def monodromy(setup: LoopSetup) -> tuple[np.ndarray, list[str]]:
    """The state-transition matrix over one vision interval, and the state's names.

    Built by running the twin's own loop objects on unit initial states (module doc).
    """
    k0 = _warmup_cycles(setup)
    p = setup.period
    probe = _LiftedLoop(setup, 1, k0 + p)
    for k in range(k0):
        probe.step(k)
    names = [s[0] for s in probe.slots(k0)]
    n = len(names)
    loop = _LiftedLoop(setup, n, k0 + p)
    for k in range(k0):                    # a zero state: only the schedule's phase matters
        loop.step(k)
    slots = loop.slots(k0)
    if [s[0] for s in slots] != names:     # pragma: no cover - the warm-up is deterministic
        raise RuntimeError("the lifted loop's state layout is not steady")
    eye = np.eye(n)
    for i, (_, _, set_) in enumerate(slots):
        set_(eye[i])
    for k in range(k0, k0 + p):
        loop.step(k)
    after = loop.slots(k0 + p)
    if [s[0] for s in after] != names:
        raise RuntimeError(f"the state layout changed over one interval: {names} -> {[s[0] for s in after]}")
    m = np.array([get() for _, get, _ in after])
    return m, names


def spectral_radius(setup: LoopSetup) -> float:
    """rho of the monodromy matrix: < 1 stable, > 1 unstable."""
    m, _ = monodromy(setup)
    return float(np.max(np.abs(np.linalg.eigvals(m))))


def analytic_continuous_radius(setup: LoopSetup) -> float:
    """rho for continuous undelayed feedback from the two factors of the characteristic polynomial.

    With a sample every cycle and no delay, x' = ym + (y - ym) = y, so the loop is the
    PI loop 1 + C(z) G(z) and, separately, the model-corrector loop 1 + Kp2 Gm(z).
    An independent check of :func:`monodromy` (the test suite compares them).
    """
    def poly(tf: DiscreteTF):
        # G(z) = z^-d (b0 + b1 z^-1 + ...) / (1 + a1 z^-1 + ...) as num(z) / den(z)
        nb, na = len(tf.num), len(tf.den)
        order = max(tf.delay + nb - 1, na - 1)
        num = np.zeros(order + 1)
        num[tf.delay: tf.delay + nb] = tf.num
        den = np.zeros(order + 1)
        den[:na] = tf.den
        return num, den
    gn, gd = poly(setup.plant)
    kc = setup.kc_v_per_mm
    ki = kc * setup.dt / setup.ti_s
    # backward-Euler PI: C(z) = kc + ki z / (z - 1) = ((kc + ki) z - kc) / (z - 1)
    cn, cd = np.array([kc + ki, -kc]), np.array([1.0, -1.0])
    pi_loop = np.polyadd(np.polymul(cd, gd), np.polymul(cn, gn))
    mn, md = poly(setup.model)
    corr = np.polyadd(md, setup.kp2 * mn)
    roots = np.concatenate([np.roots(pi_loop), np.roots(corr)])
    return float(np.max(np.abs(roots)))
