"""The trade-off itself: processing time T(N), one emulated run per N, the optimum per camera."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

import numpy as np

from .vision_error import CameraAccuracy, model_accuracy

__all__ = ["DEFAULT_NS", "TimingModel", "tradeoff_scenario", "TradeoffResult", "run_tradeoff"]


DEFAULT_NS = (1, 2, 3, 4, 6, 8, 12, 16)


@dataclass(frozen=True)
class TimingModel:
    """Processing time, delay and interval as functions of the frames averaged."""

    base_ms: float = 60.0
    frame_ms: float = 20.0

    def processing_ms(self, n: int) -> float:
        return float(self.base_ms + n * self.frame_ms)

    def interval_cycles(self, n: int, dt_s: float) -> int:
        return max(1, int(round(self.processing_ms(n) * 1e-3 / dt_s)))

    def describe(self) -> str:
        return f"T(N) = {self.base_ms:g} ms + N x {self.frame_ms:g} ms; delay = interval = T(N)"


def tradeoff_scenario(s):
    """The scenario with vision and a predictor (a PI or encoder scenario gets interp2 + corrector)."""
    from ..reproduce import CORRECTOR_GAIN_V_PER_MM  # noqa: PLC0415
    changes = {}
    notes = []
    if s.controller.kind == "pi":
        changes["controller"] = {"kind": "modified-smith", "path_prediction": "interp2",
                                 "corrector_gain": CORRECTOR_GAIN_V_PER_MM}
        notes.append(f"controller pi -> modified-smith/interp2+corrector (Kp2 {CORRECTOR_GAIN_V_PER_MM:g} V/mm)")
    if s.sensor.kind == "encoder":
        notes.append("sensor encoder -> emulated vision")
    return (s.replace(**changes) if changes else s), notes


def _point_scenario(s, timing: TimingModel, n: int, noise_um: float, seed: int, duration_s):
    dt = s.control_period_s
    run = {"seed": int(seed)}
    if duration_s:
        run["duration_s"] = float(duration_s)
        run["warmup_s"] = min(s.run.warmup_s, 0.5 * float(duration_s))
    return s.replace(run=run, sensor={"kind": "emulated", "delay_ms": timing.processing_ms(n),
                                      "interval_cycles": timing.interval_cycles(n, dt),
                                      "noise_um": float(noise_um), "averaging": 1})


def _run_point(args) -> dict:
    from ...sim.loop import simulate  # noqa: PLC0415
    from ...sim.metrics import compute_metrics, figure  # noqa: PLC0415
    s, = args
    m = compute_metrics(simulate(s))
    return {"rms_um": figure(m, "rms_planar_error_um"),      # NaN for a run stopped safely
            "vision_um": figure(m["vision"] or {}, "rms_measurement_error_um"),
            "max_v": m["max_abs_voltage_v"]}


@dataclass
class TradeoffResult:
    ns: list
    timing: TimingModel
    cameras: list                      # CameraAccuracy
    prediction_um: np.ndarray          # (n_N,)
    vision_um: np.ndarray              # (n_cam, n_N) measured by the emulated sensor, planar RMS
    total_um: np.ndarray               # (n_cam, n_N)
    optimum: list                      # per camera: {"N", "total_um", ...}
    scenario: str = ""
    notes: list = field(default_factory=list)
    camera_check: dict | None = None
    rho: np.ndarray | None = None      # (n_N,) linear loop's spectral radius (Eq. 5.1 / 5.3)

    def as_dict(self) -> dict:
        return {"scenario": self.scenario, "timing": asdict(self.timing), "timing_model": self.timing.describe(),
                "N": list(self.ns), "processing_ms": [self.timing.processing_ms(n) for n in self.ns],
                "prediction_error_um": self.prediction_um.tolist(),
                "linear_spectral_radius": None if self.rho is None else self.rho.tolist(),
                "cameras": [{**asdict(c), "sigma_per_axis_um": [c.sigma_um(n) for n in self.ns],
                             "vision_error_um": self.vision_um[i].tolist(),
                             "total_error_um": self.total_um[i].tolist(), "optimum": self.optimum[i]}
                            for i, c in enumerate(self.cameras)],
                "notes": self.notes, "camera_check": self.camera_check}


def run_tradeoff(s, ns=DEFAULT_NS, cameras: list[CameraAccuracy] | None = None,
                 timing: TimingModel = TimingModel(), seeds: int = 3, duration_s: float | None = None,
                 workers: int = 2, progress: bool = False, scheduler: str | None = None) -> TradeoffResult:
    """Sweep N for each camera; prediction, vision and total error; the optimum per camera."""
    s, notes = tradeoff_scenario(s)
    if cameras is None:
        cameras = [model_accuracy(s.sensor.camera_width_px, s.sensor.camera_height_px, s.sensor.read_noise_dn)]
    ns = [int(n) for n in ns]
    jobs, keys = [], []
    for j, n in enumerate(ns):
        jobs.append((_point_scenario(s, timing, n, 0.0, s.run.seed, duration_s),))
        keys.append(("pred", None, j, 0))
        for i, cam in enumerate(cameras):
            for seed in range(seeds):
                jobs.append((_point_scenario(s, timing, n, cam.sigma_um(n), s.run.seed + seed, duration_s),))
                keys.append(("total", i, j, seed))
    bar = None
    if progress:
        from ...progress import progress_bar  # noqa: PLC0415
        bar = progress_bar(len(jobs), "tradeoff", "run")
    from ..engine import Pool  # noqa: PLC0415
    with Pool(workers, scheduler) as pool:
        results = pool.map(_run_point, jobs, progress=bar.update if bar else None)
    if bar:
        bar.close()
    pred = np.full(len(ns), np.nan)
    ms = np.zeros((len(cameras), len(ns)))
    vis = np.zeros((len(cameras), len(ns)))
    for (kind, i, j, _), r in zip(keys, results):
        if kind == "pred":
            pred[j] = r["rms_um"]
        else:
            ms[i, j] += r["rms_um"] ** 2 / seeds
            vis[i, j] += r["vision_um"] ** 2 / seeds
    total = np.sqrt(ms)
    vis = np.sqrt(vis)
    rho = np.array([_linear_rho(s, timing, n) for n in ns])
    optimum = []
    for i, cam in enumerate(cameras):
        j = int(np.argmin(total[i]))
        optimum.append({"N": ns[j], "total_um": float(total[i, j]), "processing_ms": timing.processing_ms(ns[j]),
                        "interval_cycles": timing.interval_cycles(ns[j], s.control_period_s),
                        "vision_um": float(vis[i, j]), "prediction_um": float(pred[j]),
                        "at_edge": j in (0, len(ns) - 1), "total_at_N1_um": float(total[i, 0])})
    return TradeoffResult(ns, timing, cameras, pred, vis, total, optimum, s.name, notes, rho=rho)


def _linear_rho(s, timing: TimingModel, n: int) -> float:
    """Spectral radius of the linear loop (Eq. 5.1 plant, Eq. 5.3 model) at this timing (twin.analyses.stability)."""
    from ..stability import LoopSetup, spectral_radius  # noqa: PLC0415
    c = s.controller
    p = timing.interval_cycles(n, s.control_period_s)
    pp = c.path_prediction if c.kind == "modified-smith" else "zoh"
    return spectral_radius(LoopSetup(kc_v_per_mm=c.kc, ti_s=c.ti_s, delay_cycles=p, interval_cycles=p,
                                     path_prediction=pp, kp2=c.corrector_gain,
                                     interpolation_anchor=c.interpolation_anchor))


def camera_check(s, timing: TimingModel, n: int, duration_s: float | None = None) -> dict:
    """The optimum re-run with the rendered camera (``averaging = N``), beside the emulation."""
    from ...sim.loop import simulate  # noqa: PLC0415
    from ...sim.metrics import compute_metrics, figure  # noqa: PLC0415
    s, _ = tradeoff_scenario(s)
    e = _point_scenario(s, timing, n, 0.0, s.run.seed, duration_s)
    c = e.replace(sensor={"kind": "camera", "averaging": int(n)})
    m = compute_metrics(simulate(c))
    return {"N": n, "total_um": figure(m, "rms_planar_error_um"),
            "vision_um": (m["vision"] or {}).get("rms_measurement_error_um"),
            "lost_frames": (m["vision"] or {}).get("lost_frames"), "wall_time_s": m["wall_time_s"]}
