"""The stable range of the corrector gain Kp2 (scan and bisection), and its check by simulation."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ...lti import EQ_5_1
from .lifted_loop import LoopSetup, spectral_radius

__all__ = ["BoundResult", "kp2_bound", "confirm"]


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
    """Run :func:`twin.sim.loop.simulate` at ``factor * kp2_max`` and say bounded or diverging.

    The default 0.2 Hz 2 mm p-p sine (or ``base``'s trajectory) on the transfer-function
    plant with exact (noise-free) emulated vision.  The run is long enough for the
    predicted growth above the bound to reach 1e4 (at most 120 s).  Verdict: *diverging*
    when the error envelope of the last tenth of the run is over 10x the second tenth's or
    the error passes 1 mm; *bounded* otherwise.
    """
    from ...scenario import load_scenario  # noqa: PLC0415
    from ...sim.loop import simulate  # noqa: PLC0415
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
