"""``twin stability``: how large may the model input corrector gain Kp2 be?

The loop of the modified Smith predictor (Fig. 6-13) -- plant G, model Gm, PI, the
corrector um = u + Kp2 em^, the vision delay and the intermittent interval -- is linear
(below the 10 V limit) and *periodic*: a vision sample every P control cycles.  Its
stability is decided by the **monodromy matrix** M, the state-transition matrix over one
interval: x(k0 + P) = M x(k0).  The loop is stable iff the spectral radius rho(M) < 1.

**How M is built.**  Not from a hand-derived state space (which could disagree with the
code) but from the twin's own classes by linearity: the plant
(:class:`~twin.plants.TransferFunctionPlant`), the PI (:class:`~twin.control.pi.PILaw`,
limit lifted), the :class:`~twin.control.smith.SmithPredictor` and the sensor timing
(:class:`~twin.timing.MeasurementSchedule`) are built with one *axis per state
variable*.  The axes are independent copies of the same loop, so setting the state of
axis i to the i-th unit vector and running P cycles on a zero reference gives column i
of M.  The state is every number the future depends on:

- plant and model transfer functions: input and output histories (``DiscreteTF.state``);
- the PI integrator;
- the model outputs remembered at cycles still awaiting their measurement
  (``SmithPredictor.model_output_at``, the window a delayed sample reaches back into);
- the Smith predictor's sample streams (plant and model samples of the path prediction,
  the held residual for ZOH; ``SmithPredictor.sample_streams``);
- the measurements in flight in the delay line (``MeasurementSchedule.in_flight``).

The sample *times* are not state: after a warm-up they repeat every interval.

The bound is found by scanning Kp2 on a log grid for the first gain with rho >= 1 and
bisecting.  At Kp2 = 0 rho is exactly 1: an offset of the model output never decays
(it is measured, held in the residual and cancels in x' = ym + em), so without the
corrector the model's integrator is marginal; the corrector is what makes it decay.

The bound is then checked by :func:`confirm` with the ordinary loop
(:func:`twin.loop.simulate`, ``plant.kind = "transfer-function"``) just below and just
above it.

:func:`appendix_b` reworks the dissertation's App. B (continuous models, no delay), and
:func:`robustness_map` draws the classic Smith predictor robustness picture: rho over
a grid of model velocity-gain and time-constant mismatch, per controller.

Examples
--------
With continuous, undelayed feedback the loop factors into the PI loop and the
model-corrector loop 1 + Kp2 Gm(z), whose root locus leaves the unit circle at
Kp2 ~ 70 V/mm for Eq. 5.3:

>>> setup = LoopSetup(delay_cycles=0, interval_cycles=1)
>>> round(kp2_bound(setup).kp2_max, 1)
69.9
"""

from __future__ import annotations

import dataclasses
import json
import math
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .lti import EQ_5_1, EQ_5_3, DiscreteTF

__all__ = [
    "LoopSetup",
    "monodromy",
    "spectral_radius",
    "BoundResult",
    "kp2_bound",
    "analytic_continuous_radius",
    "confirm",
    "appendix_b",
    "mismatched_model",
    "robustness_map",
    "setups_from_scenario",
    "run_stability",
    "DEFAULT_SETUP",
    "MARGINAL_TOL",
]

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
    """The sensor mechanism (:class:`twin.sensors.Sensor`) reading the plant exactly."""

    def __new__(cls, schedule):
        from .sensors import Sensor  # noqa: PLC0415

        class TruthSensor(Sensor):
            kind = "emulated"

            def read_frame(self, k, plant, reference_m):
                return plant.true_position_m(), True

        return TruthSensor(schedule)


class _LiftedLoop:
    """The twin's loop objects with one axis per state variable (see the module doc)."""

    def __init__(self, setup: LoopSetup, n_axes: int, n_cycles: int):
        from .control.feedback import FeedbackController  # noqa: PLC0415
        from .control.pi import PILaw  # noqa: PLC0415
        from .control.smith import SmithPredictor  # noqa: PLC0415
        from .plants import TransferFunctionPlant  # noqa: PLC0415
        from .timing import MeasurementSchedule  # noqa: PLC0415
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
        """One control cycle, in :func:`twin.loop.simulate`'s order."""
        released = self.sensor.poll(k, self.plant, self.reference[k])
        u, _ = self.controller.update(k, released)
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
    from .control.path_prediction import samples_needed  # noqa: PLC0415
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


@dataclass
class BoundResult:
    """What :func:`kp2_bound` found: the stable range kp2_min < Kp2 < kp2_max."""

    setup: LoopSetup
    kp2_max: float                 # largest stable Kp2 (inf if stable to the end of the scan, 0 if never)
    kp2_min: float                 # smallest stable Kp2 (0 if Kp2 = 0 itself is stable)
    scan_kp2: np.ndarray
    scan_rho: np.ndarray
    rho_at_zero: float
    note: str = ""

    def as_dict(self) -> dict:
        return {"setup": self.setup.describe(), "label": self.setup.label, "kp2_max_v_per_mm": self.kp2_max,
                "kp2_min_v_per_mm": self.kp2_min, "rho_at_kp2_0": self.rho_at_zero, "note": self.note,
                "scan": [[float(k), float(r)] for k, r in zip(self.scan_kp2, self.scan_rho)]}


def _bisect(rho, stable_at, unstable_at, rtol):
    """The stability boundary between a stable and an unstable gain (either order)."""
    a, b = float(stable_at), float(unstable_at)
    while abs(b - a) > rtol * max(abs(a), abs(b)) and abs(b - a) > 1e-9:
        mid = 0.5 * (a + b)
        if rho(mid) < 1.0:
            a = mid
        else:
            b = mid
    return 0.5 * (a + b)


def kp2_bound(setup: LoopSetup, kp2_max_scan: float = 1000.0, n_scan: int = 31, rtol: float = 1e-4) -> BoundResult:
    """The stable range of Kp2 (rho(M) < 1): a log scan from 1e-3 V/mm, then bisection.

    ``kp2_min`` is above 0 when the loop without the corrector is unstable (Eq. 5.3's
    rounded coefficients put its integrator at 1.0000422: the model slowly runs away
    unless something pulls it back).  The first stable stretch of the scan is refined.
    """
    rho = lambda k: spectral_radius(setup.with_(kp2=float(k)))  # noqa: E731
    r0 = rho(0.0)
    scan = np.geomspace(1e-3, kp2_max_scan, n_scan)
    rhos = []
    first = last = None
    for i, k in enumerate(scan):
        r = rho(k)
        rhos.append(r)
        if r < 1.0:
            if first is None:
                first = i
            last = i
        elif first is not None:
            break
    scan = scan[:len(rhos)]
    if first is None:
        return BoundResult(setup, 0.0, 0.0, scan, np.array(rhos), r0,
                           f"unstable for every Kp2 scanned (1e-3 to {kp2_max_scan:g} V/mm)")
    if r0 < 1.0:
        kp2_min = 0.0
    else:
        kp2_min = _bisect(rho, scan[first], scan[first - 1] if first else 0.0, rtol)
    if last == len(scan) - 1 and rhos[-1] < 1.0:
        return BoundResult(setup, math.inf, kp2_min, scan, np.array(rhos), r0,
                           f"stable over the whole scan up to {kp2_max_scan:g} V/mm")
    kp2_max = _bisect(rho, scan[last], scan[last + 1], rtol)
    return BoundResult(setup, kp2_max, kp2_min, scan, np.array(rhos), r0)


# -- simulation check ---------------------------------------------------------------------

def _sim_scenario(base, setup: LoopSetup, kp2: float, duration_s: float):
    """A scenario running ``setup`` in the ordinary loop on the transfer-function plant."""
    model = "eq5.1" if np.allclose(setup.model.den, EQ_5_1.den) and np.allclose(setup.model.num, EQ_5_1.num) else "eq5.3"
    return base.replace(
        run={"duration_s": float(duration_s), "warmup_s": min(1.0, 0.5 * duration_s)},
        plant={"kind": "transfer-function"},
        sensor={"kind": "emulated", "delay_ms": setup.delay_cycles * setup.dt * 1e3,
                "interval_cycles": setup.period, "noise_um": 0.0, "averaging": setup.averaging},
        controller={"kind": "modified-smith", "path_prediction": setup.path_prediction,
                    "corrector_gain": float(kp2), "kc": setup.kc_v_per_mm, "ti_s": setup.ti_s,
                    "model": model, "feedforward": False},
    )


def _envelope(err_um: np.ndarray, n_windows: int = 10) -> np.ndarray:
    w = np.array_split(np.abs(err_um), n_windows)
    return np.array([float(x.max()) for x in w])


def _growth_rate(t_s, err_um, volts, n_windows: int = 20) -> float:
    """Slope of the log error envelope (1/s) over the windows before the drive saturates."""
    idx = np.array_split(np.arange(len(t_s)), n_windows)[1:]
    tt, ee = [], []
    for i in idx:
        if volts[i].max() >= 9.99:
            break
        tt.append(t_s[i].mean())
        ee.append(np.log(max(float(np.abs(err_um[i]).max()), 1e-9)))
    if len(tt) < 3:
        return float("nan")
    return float(np.polyfit(tt, ee, 1)[0])


def confirm(setup: LoopSetup, kp2_max: float, factors=(0.9, 1.1), duration_s: float | None = None,
            base=None) -> list[dict]:
    """Run :func:`twin.loop.simulate` at ``factor * kp2_max`` and say bounded or diverging.

    The default 0.2 Hz 2 mm p-p sine (or ``base``'s trajectory) on the transfer-function
    plant with exact (noise-free) emulated vision.  The run is long enough for the
    predicted growth above the bound to reach 1e4 (at most 120 s).  Verdict: *diverging*
    when the error envelope of the last tenth of the run is over 10x the second tenth's or
    the error passes 1 mm; *bounded* otherwise.
    """
    from .loop import simulate  # noqa: PLC0415
    from .scenario import load_scenario  # noqa: PLC0415
    base = base or load_scenario("default")
    interval_s = setup.period * setup.dt
    rho_hi = spectral_radius(setup.with_(kp2=kp2_max * max(factors)))
    if duration_s is None:
        growth_per_s = math.log(max(rho_hi, 1.0 + 1e-9)) / interval_s
        duration_s = float(np.clip(math.log(1e4) / growth_per_s + 3.0, 10.0, 120.0))
    out = []
    for f in factors:
        kp2 = kp2_max * f
        s = _sim_scenario(base, setup, kp2, duration_s)
        r = simulate(s)
        err_um = np.linalg.norm(r.reference_m - r.true_m, axis=1) * 1e6
        env = _envelope(err_um)
        growth = env[-1] / max(env[1], 1e-12)
        diverging = bool(growth > 10.0 or env[-1] > 1000.0 or not np.all(np.isfinite(err_um)))
        rho = spectral_radius(setup.with_(kp2=kp2))
        out.append({"factor": f, "kp2_v_per_mm": kp2, "rho": rho,
                    "predicted_growth_per_s": math.log(rho) / interval_s,
                    "measured_growth_per_s": _growth_rate(r.t_s, err_um, np.abs(r.voltage_v).max(axis=1)),
                    "duration_s": duration_s, "early_max_error_um": float(env[1]),
                    "late_max_error_um": float(env[-1]), "growth": float(growth),
                    "max_abs_voltage_v": float(np.abs(r.voltage_v).max()),
                    "verdict": "diverging" if diverging else "bounded",
                    "t_s": r.t_s, "error_um": err_um})
    return out


# -- the dissertation's App. B ------------------------------------------------------------

#: App. B's continuous models (Eq. A.1-A.4): numerator and denominator in powers of s
APPB_G1 = ([0.000275, 0.00038255, 0.002], [1.0, 0.0455, 1.048e-7])
APPB_G2 = ([0.0003, 0.000361, 0.002], [1.0, 0.0455, 1.048e-7])
APPB_C1 = ([10.0, 1000.0], [1.0, 0.0])
APPB_BOUND = 10.775


def appendix_b() -> dict:
    """App. B's continuous analysis, reproduced and redone with the loop the twin builds.

    App. B takes the denominator of its Eq. A.5, 1 + G1 C1 - G2 C1 - C2 G2, and finds
    the Kp2 where an eigenvalue reaches zero: 10.775.  This returns that number from
    the polynomial (a real root crossing s = 0), and the right-most closed-loop pole of
    the loop of Fig. 6-13 without delay, x' = ym + (y - ym) = y and um = u + Kp2 (y - ym),
    whose characteristic polynomial factors as (1 + C1 G1)(1 + Kp2 G2).
    """
    (n1, d1), (n2, d2), (cn, cd) = APPB_G1, APPB_G2, APPB_C1

    def appb_poly(k):
        # (1 + C1 G1 - C1 G2 - Kp2 G2) * cd * d (d1 == d2)
        return np.polyadd(np.polyadd(np.polymul(cd, d1), np.polymul(cn, np.polysub(n1, n2))),
                          -k * np.polymul(cd, n2))

    def max_real(k):
        r = np.roots(np.trim_zeros(appb_poly(k), "f"))
        r = r[np.abs(r) > 1e-12]        # the common factor s (C1's integrator cancels)
        return float(np.max(r.real))

    lo, hi = 1.0, 100.0
    if max_real(lo) >= 0:
        crossing = float("nan")
    else:
        for _ in range(200):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if max_real(mid) < 0 else (lo, mid)
        crossing = 0.5 * (lo + hi)
    # the twin's structure, undelayed: (1 + C1 G1) and (1 + Kp2 G2)
    pi_loop = np.polyadd(np.polymul(cd, d1), np.polymul(cn, n1))
    pi_poles = np.roots(pi_loop)
    corr_rightmost = max(float(np.max(np.roots(np.polyadd(d2, k * np.asarray(n2))).real)) for k in np.geomspace(1e-3, 1e4, 50))
    vel_gain = n1[-1] / d1[-2]
    return {
        "published_bound_v_per_mm": APPB_BOUND,
        "appb_polynomial_bound_v_per_mm": crossing,
        "twin_structure_pi_loop_poles": [complex(p) for p in pi_poles],
        "twin_structure_pi_loop_stable": bool(np.all(pi_poles.real < 0)),
        "twin_structure_corrector_rightmost_pole_max_over_kp2": corr_rightmost,
        "appb_velocity_gain_mm_s_per_v": vel_gain,
        "eq51_velocity_gain_mm_s_per_v": EQ_5_1.velocity_gain(),
        "appb_mechanical_pole_rad_s": d1[1],
        "eq51_mechanical_pole_rad_s": -math.log(abs(EQ_5_1.poles()[1])) / EQ_5_1.dt,
    }


# -- robustness to model mismatch ---------------------------------------------------------

def mismatched_model(plant: DiscreteTF, gain_ratio: float, tau_ratio: float) -> DiscreteTF:
    """The plant with its velocity gain x gain_ratio and its mechanical time constant x tau_ratio.

    >>> m = mismatched_model(EQ_5_1, 2.0, 1.0)
    >>> round(m.velocity_gain() / EQ_5_1.velocity_gain(), 2)
    2.0
    """
    p0 = float(np.real(plant.poles()[1]))
    tau0 = -plant.dt / math.log(p0)
    p = math.exp(-plant.dt / (tau0 * tau_ratio))
    num = plant.num * gain_ratio * (1.0 - p) / (1.0 - p0)
    return DiscreteTF(num, np.convolve([1.0, -1.0], [1.0, -p]), plant.delay, plant.dt)


#: controllers of the robustness map: label -> (path_prediction, Kp2)
ROBUSTNESS_CONTROLLERS = {"smith (zoh)": ("zoh", 0.0), "zoh_m (Kp2 1)": ("zoh", 1.0),
                          "interp2_m (Kp2 1)": ("interp2", 1.0)}


def _rho_case(args):
    setup, g, t = args
    return spectral_radius(setup.with_(model=mismatched_model(setup.plant, g, t)))


def robustness_map(setup: LoopSetup = DEFAULT_SETUP, controllers: dict | None = None,
                   gains=None, taus=None, workers: int = 2, progress: bool = False) -> dict:
    """rho over a grid of model mismatch (velocity gain ratio x time-constant ratio) per controller.

    Returns ``{"gains", "taus", "rho": {label: (n_tau, n_gain) array}, "tolerance": {...}}``
    where ``tolerance[label]`` gives the stable gain-ratio range at the true time constant
    and the stable tau-ratio range at the true gain (grid resolution).
    """
    controllers = controllers or ROBUSTNESS_CONTROLLERS
    gains = np.geomspace(0.5, 2.0, 13) if gains is None else np.asarray(gains, dtype=float)
    taus = np.geomspace(0.25, 4.0, 13) if taus is None else np.asarray(taus, dtype=float)
    cases, keys = [], []
    for label, (pp, kp2) in controllers.items():
        s = setup.with_(path_prediction=pp, kp2=kp2)
        for i, t in enumerate(taus):
            for j, g in enumerate(gains):
                cases.append((s, float(g), float(t)))
                keys.append((label, i, j))
    bar = None
    if progress:
        from .progress import progress_bar  # noqa: PLC0415
        bar = progress_bar(len(cases), "robustness", "case")
    rho = {label: np.full((len(taus), len(gains)), np.nan) for label in controllers}
    if workers > 1:
        with ProcessPoolExecutor(max_workers=workers) as ex:
            for key, r in zip(keys, ex.map(_rho_case, cases, chunksize=4)):
                rho[key[0]][key[1], key[2]] = r
                if bar:
                    bar.update()
    else:
        for key, case in zip(keys, cases):
            rho[key[0]][key[1], key[2]] = _rho_case(case)
            if bar:
                bar.update()
    if bar:
        bar.close()
    tol = {}
    ig = int(np.argmin(np.abs(np.log(gains))))
    it = int(np.argmin(np.abs(np.log(taus))))
    for label, r in rho.items():
        ok = r < 1.0 + MARGINAL_TOL
        tol[label] = {"gain_ratio": _stable_range(gains, ok[it, :], ig),
                      "tau_ratio": _stable_range(taus, ok[:, ig], it),
                      "stable_fraction": float(ok.mean())}
    return {"gains": gains, "taus": taus, "rho": rho, "tolerance": tol, "setup": setup.describe()}


def _stable_range(values, ok, centre):
    """The contiguous stable stretch of a grid line through the centre (None if the centre fails)."""
    if not ok[centre]:
        return None
    lo = hi = centre
    while lo > 0 and ok[lo - 1]:
        lo -= 1
    while hi < len(ok) - 1 and ok[hi + 1]:
        hi += 1
    return [float(values[lo]), float(values[hi]), lo == 0, hi == len(ok) - 1]


# -- the command ----------------------------------------------------------------------------

def setups_from_scenario(s=None) -> list[LoopSetup]:
    """The set-ups ``twin stability`` analyses: the scenario's, interp2 on the same timing, continuous.

    Without a scenario the issue's default set-up (100 ms | 50 cycles, ZOH + corrector).
    A scenario gives its vision timing, PI gains, path prediction, interpolation anchor and
    model (``auto`` -> Eq. 5.3; ``identified`` -> its linear ARX; the plant of the analysis is
    always Eq. 5.1).
    """
    if s is None:
        main = DEFAULT_SETUP
    else:
        c = s.controller
        model = EQ_5_3.copy()
        if c.model == "eq5.1":
            model = EQ_5_1.copy()
        elif c.model in ("identified", "identified-linear"):
            # the analysis is linear: the identified model's linear ARX (its friction term
            # is a nonlinearity the monodromy matrix cannot hold)
            from .identify import identified_model  # noqa: PLC0415
            model = identified_model(s, with_friction=False)
        pp = c.path_prediction if c.kind == "modified-smith" else "zoh"
        delay, interval = s.delay_cycles, s.interval
        main = LoopSetup(model=model, kc_v_per_mm=c.kc, ti_s=c.ti_s, delay_cycles=delay,
                         interval_cycles=interval, averaging=s.sensor.averaging, path_prediction=pp,
                         interpolation_anchor=c.interpolation_anchor)
        anchor = " (tracking-error)" if pp.startswith("interp") and c.interpolation_anchor != "reference" else ""
        main.label = f"{pp}_m{anchor}, {delay * main.dt * 1e3:g} ms | {interval} cycles ({s.name})"
    out = [main]
    if main.path_prediction != "interp2" and (main.delay_cycles or main.period > 1):
        out.append(main.with_(path_prediction="interp2",
                              label=f"interp2_m{' (tracking-error)' if main.interpolation_anchor != 'reference' else ''}, "
                                    f"{main.delay_cycles * main.dt * 1e3:g} ms | {main.period} cycles"))
    if main.delay_cycles or main.period > 1:
        out.append(main.with_(delay_cycles=0, interval_cycles=1, averaging=1, path_prediction="zoh",
                              label="continuous feedback (no delay, every cycle)"))
    return out


def plot_stability(bounds: list[BoundResult], sims: list[dict], path: Path) -> None:
    from .plotting import plt, save_figure  # noqa: PLC0415
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.5))
    ax = axes[0]
    for b in bounds:
        line, = ax.loglog(b.scan_kp2, b.scan_rho, "o-", ms=3, label=f"{b.setup.label}: Kp2 < {b.kp2_max:.4g}")
        if math.isfinite(b.kp2_max):
            ax.axvline(b.kp2_max, color=line.get_color(), ls=":", lw=1)
    ax.axhline(1.0, color="k", lw=0.8)
    ax.set_xlabel("model input corrector Kp2 [V/mm]")
    ax.set_ylabel("spectral radius of the monodromy matrix")
    ax.set_title("closed-loop poles over one vision interval")
    ax.legend(fontsize=8)
    ax.grid(True, which="both", alpha=0.3)
    ax = axes[1]
    for c in sims:
        ax.semilogy(c["t_s"], np.maximum(c["error_um"], 1e-3),
                    label=f"Kp2 = {c['kp2_v_per_mm']:.3g} ({c['factor']:g} x bound, rho {c['rho']:.4f}): {c['verdict']}")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("|reference - true| [um]")
    ax.set_title(f"twin.loop.simulate, {bounds[0].setup.label}")
    ax.legend(fontsize=8)
    ax.grid(True, which="both", alpha=0.3)
    save_figure(fig, path)


def plot_robustness(rob: dict, path: Path) -> None:
    from .plotting import plt, save_figure  # noqa: PLC0415
    labels = list(rob["rho"])
    fig, axes = plt.subplots(1, len(labels), figsize=(4.6 * len(labels), 4.3), squeeze=False)
    g, t = rob["gains"], rob["taus"]
    m53 = (EQ_5_3.velocity_gain() / EQ_5_1.velocity_gain(),
           math.log(abs(EQ_5_1.poles()[1])) / math.log(abs(EQ_5_3.poles()[1])))
    for ax, label in zip(axes[0], labels):
        r = rob["rho"][label]
        im = ax.pcolormesh(g, t, np.clip(r, 0.8, 1.2), cmap="RdYlGn_r", vmin=0.8, vmax=1.2, shading="nearest")
        ax.contour(g, t, r, levels=[1.0 + MARGINAL_TOL], colors="k", linewidths=1.2)
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.plot([1.0], [1.0], "k+", ms=10, label="exact model")
        ax.plot([m53[0]], [m53[1]], "bx", ms=8, label="Eq. 5.3")
        ax.set_xlabel("model / plant velocity gain")
        ax.set_ylabel("model / plant time constant")
        ax.set_title(label)
        ax.legend(fontsize=7, loc="lower left")
        fig.colorbar(im, ax=ax, label="spectral radius (clipped 0.8-1.2)")
    fig.suptitle("stable (green) / unstable (red) model mismatch, black line rho = 1 (yellow plateau without the "
                 f"corrector: rho = 1, the model's integrator is marginal): {rob['setup']}", fontsize=9)
    save_figure(fig, path)


def run_stability(scenario=None, out_dir: Path | str = "results/stability", simulate_check: bool = True,
                  robustness: bool = True, grid: int = 13, workers: int = 2, progress: bool = True,
                  printer=print) -> dict:
    """``twin stability``: bounds, App. B, the confirming simulations, the robustness map."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    setups = setups_from_scenario(scenario)
    printer("twin stability: largest model input corrector gain Kp2 (plant Eq. 5.1, model "
            f"{'Eq. 5.3' if np.allclose(setups[0].model.den, EQ_5_3.den) else 'as the scenario'}, "
            f"PI Kc {setups[0].kc_v_per_mm:g} V/mm, Ti {setups[0].ti_s:g} s)")
    printer("  from the spectral radius of the monodromy matrix of the periodic discrete loop")
    bounds = []
    for su in setups:
        b = kp2_bound(su)
        bounds.append(b)
        printer(f"  {su.label:46s} {b.kp2_min:7.2g} < Kp2 < {b.kp2_max:8.4g} V/mm   (rho at Kp2 = 0: {b.rho_at_zero:.6f})"
                + (f"  {b.note}" if b.note else ""))
    if any(b.rho_at_zero > 1.0 for b in bounds):
        printer("  rho > 1 at Kp2 = 0: Eq. 5.3's rounded coefficients put its integrator at "
                f"{float(np.max(np.abs(EQ_5_3.poles()))):.7f}, so without the corrector the model slowly runs away; "
                "a small Kp2 pulls it back")
    ab = appendix_b()
    printer("\n  App. B (continuous models A.1-A.4, no delay): published Kp2 < 10.775")
    printer(f"    its polynomial 1 + G1 C1 - G2 C1 - Kp2 G2 loses stability at Kp2 = "
            f"{ab['appb_polynomial_bound_v_per_mm']:.8f} (a real root through s = 0): reproduced")
    printer("    but for the loop of Fig. 6-13 (x' = ym + em, um = u + Kp2 em) without delay the polynomial is")
    printer("    (1 + C1 G1)(1 + Kp2 G2): Kp2 moves only the model's own poles, which stay in the left half plane")
    printer(f"    for every Kp2 >= 0 (right-most {ab['twin_structure_corrector_rightmost_pole_max_over_kp2']:.3g} "
            "rad/s), so continuous undelayed feedback has no finite bound;")
    printer(f"    with those models even the PI loop 1 + C1 G1 is {'stable' if ab['twin_structure_pi_loop_stable'] else 'UNSTABLE'}"
            f" (A.1's velocity gain {ab['appb_velocity_gain_mm_s_per_v']:.3g} mm/s/V and pole "
            f"{ab['appb_mechanical_pole_rad_s']:.3g} rad/s against Eq. 5.1's {ab['eq51_velocity_gain_mm_s_per_v']:.3g}"
            f" mm/s/V and {ab['eq51_mechanical_pole_rad_s']:.3g} rad/s).")
    cont = [b for b in bounds if b.setup.period == 1 and b.setup.delay_cycles == 0]
    if cont:
        printer(f"    In discrete time (Eq. 5.1/5.3, 2 ms, the model's z^-2) the continuous-feedback bound is "
                f"{cont[0].kp2_max:.4g} V/mm, from 1 + Kp2 Gm(z) alone.")
    summary = {"bounds": [b.as_dict() for b in bounds], "appendix_b": {k: (v if not isinstance(v, list) else
                                                                          [str(x) for x in v]) for k, v in ab.items()}}
    sims = []
    main = bounds[0]
    if simulate_check and math.isfinite(main.kp2_max) and main.kp2_max > 0:
        printer(f"\n  check with twin.loop.simulate (transfer-function plant, exact vision), {main.setup.label}:")
        sims = confirm(main.setup, main.kp2_max, base=None)
        for c in sims:
            printer(f"    Kp2 = {c['kp2_v_per_mm']:8.4g} ({c['factor']:.2f} x bound): rho {c['rho']:.5f}, "
                    f"max error {c['early_max_error_um']:9.3g} um early -> {c['late_max_error_um']:9.3g} um at the end "
                    f"of {c['duration_s']:.0f} s (x{c['growth']:.3g}), max |u| {c['max_abs_voltage_v']:.2f} V: "
                    f"{c['verdict'].upper()}")
            if c["verdict"] == "diverging":
                printer(f"      growth before saturation {c['measured_growth_per_s']:.3f} /s simulated, "
                        f"{c['predicted_growth_per_s']:.3f} /s from rho")
        summary["simulations"] = [{k: v for k, v in c.items() if k not in ("t_s", "error_um")} for c in sims]
    files = []
    plot_stability(bounds, sims, out / "stability.png")
    files.append(out / "stability.png")
    if robustness:
        n = max(3, int(grid))
        rob = robustness_map(setups[0], gains=np.geomspace(0.5, 2.0, n), taus=np.geomspace(0.25, 4.0, n),
                             workers=workers, progress=progress)
        printer(f"\n  robustness to model mismatch ({setups[0].describe()}; grid {n} x {n}, "
                "velocity gain 0.5-2x, time constant 0.25-4x):")
        for label, t in rob["tolerance"].items():
            printer(f"    {label:20s} stable gain ratio {_fmt_range(t['gain_ratio'])} at the true time constant, "
                    f"time-constant ratio {_fmt_range(t['tau_ratio'])} at the true gain; "
                    f"{100 * t['stable_fraction']:.0f} % of the grid stable")
        plot_robustness(rob, out / "robustness.png")
        files.append(out / "robustness.png")
        summary["robustness"] = {"gains": rob["gains"].tolist(), "taus": rob["taus"].tolist(),
                                 "rho": {k: v.tolist() for k, v in rob["rho"].items()}, "tolerance": rob["tolerance"]}
    from .metrics import atomic_write_text  # noqa: PLC0415
    atomic_write_text(out / "stability.json", json.dumps(summary, indent=2, default=str) + "\n")
    files.append(out / "stability.json")
    printer("\n  wrote " + ", ".join(str(f) for f in files))
    summary["files"] = [str(f) for f in files]
    summary["_bounds"] = bounds
    summary["_sims"] = sims
    return summary


def _fmt_range(r) -> str:
    if r is None:
        return "none (unstable even with the exact model)"
    lo, hi, lo_edge, hi_edge = r
    return f"{'<=' if lo_edge else ''}{lo:.2f}-{hi:.2f}{'+' if hi_edge else ''}"


# -- command line (registered in twin.commands) -------------------------------------------

def add_arguments(q, scenario_args) -> None:
    q.add_argument("scenario", nargs="?", default=None, metavar="SCENARIO",
                   help="take timing, PI, path prediction and model from a scenario (default: the issue's "
                        "set-up, 100 ms | 50 cycles, ZOH + corrector)")
    q.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="override a scenario key")
    q.add_argument("--out", default="results/stability", metavar="DIR")
    q.add_argument("--grid", type=int, default=13, help="robustness grid points per axis (default 13)")
    q.add_argument("--no-robustness", action="store_true", help="skip the model-mismatch map")
    q.add_argument("--no-sims", action="store_true", help="skip the confirming simulations")
    q.add_argument("--workers", type=int, default=2)


def cli(args) -> int:
    s = None
    if args.scenario is not None:
        from .scenario import load_scenario  # noqa: PLC0415
        s = load_scenario(args.scenario, args.set)
    elif args.set:
        from .errors import UsageError  # noqa: PLC0415
        raise UsageError("twin stability: --set needs a SCENARIO")
    run_stability(s, args.out, simulate_check=not args.no_sims, robustness=not args.no_robustness,
                  grid=args.grid, workers=args.workers)
    return 0
