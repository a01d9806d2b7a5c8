"""``twin tradeoff``: the dissertation's Fig. 7-1 made quantitative.

Averaging N camera frames per measurement lowers the vision measurement error, but the
frames take time: the processing time grows with N, and with it the feedback delay and
the intermittent interval (no output during processing).  The prediction error grows;
their sum has an optimal operating point (Wong 2011, p.118-119, Fig. 7-1).

**Timing model** (:class:`TimingModel`)::

    processing time  T(N) = base_ms + N * frame_ms
    delay            = T(N)                    (capture to release)
    interval         = T(N) / control period   (the dissertation's delay = interval)

``frame_ms`` is the cost of one more frame (exposure/readout at the camera's frame rate
plus its share of processing); ``base_ms`` the rest (transfer, fitting, hand-over).
The defaults, 60 ms + 20 ms per frame, put N = 2 at the dissertation's 100 ms | 50 cycles.

**Accuracy model** (:class:`CameraAccuracy`): per camera configuration the per-axis
1-sigma error of one measurement averaging N frames is::

    sigma(N)^2 = sigma_sys^2 + sigma_rand^2 / N

``sigma_rand`` is the frame-to-frame noise averaging removes, ``sigma_sys`` what it does
not (calibration residual, pixel-locking of the centroid, the drawn target's sub-pixel
error).  Both are fitted to the *camera path's measured accuracy*: static poses rendered
through the table camera and measured with OpenCV, N = 1, 4, 16 frames, the same procedure
as :func:`twin.accuracy.accuracy_table` but at each swept configuration
(:func:`measure_accuracy`, cached under ``$TWIN_CACHE``).  ``accuracy = "model"`` instead
scales ``twin/camera_accuracy.json`` (the emulated sensor's default noise) by the square
root of the pixel size, with no floor: no rendering, for quick runs and tests.

**The sweep** runs the scenario (its plant, trajectory and controller; a PI or encoder
scenario is switched to ``modified-smith/interp2+corrector`` with emulated vision) at every
N with ``sensor.kind = "emulated"``, ``averaging = 1`` and ``noise_um = sigma(N)``:

- *prediction error*: the tracking error with perfect measurements at that timing
  (noise 0): what delay and interval cost;
- *vision error*: the RMS planar measurement error the sensor reported;
- *total*: the tracking error with the noisy measurements (mean square over seeds).

and reports the N with the lowest total per camera.  ``--camera`` re-runs the optimum of
the scenario's own camera with the rendered camera (``sensor.kind = "camera"``,
``averaging = N``) as a check of the emulation (MuJoCo plant only).

Examples
--------
>>> t = TimingModel(base_ms=60.0, frame_ms=20.0)
>>> t.processing_ms(2), t.interval_cycles(2, 0.002)
(100.0, 50)
>>> a = CameraAccuracy("640x480", sigma_sys_um=0.1, sigma_rand_um=1.0)
>>> round(a.sigma_um(4), 4)
0.5099
"""

from __future__ import annotations

import hashlib
import json
import math
import os
from concurrent.futures import ProcessPoolExecutor
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

__all__ = [
    "TimingModel",
    "CameraAccuracy",
    "measure_accuracy",
    "model_accuracy",
    "camera_accuracies",
    "tradeoff_scenario",
    "TradeoffResult",
    "run_tradeoff",
    "plot_tradeoff",
    "DEFAULT_NS",
]

DEFAULT_NS = (1, 2, 3, 4, 6, 8, 12, 16)
ACCURACY_VERSION = 1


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


@dataclass
class CameraAccuracy:
    """sigma(N)^2 = sigma_sys^2 + sigma_rand^2 / N, per axis, um."""

    label: str
    sigma_sys_um: float
    sigma_rand_um: float
    source: str = ""
    measured: list = field(default_factory=list)     # [[N, per-axis sigma um], ...]
    config: dict = field(default_factory=dict)

    def sigma_um(self, n: int) -> float:
        return float(math.sqrt(self.sigma_sys_um ** 2 + self.sigma_rand_um ** 2 / max(1, n)))


def _fit_accuracy(ns, sig) -> tuple[float, float]:
    """sigma^2 = a + b / N, a, b >= 0, least squares on relative error (each N counts alike).

    >>> [round(v, 3) for v in _fit_accuracy([1, 4, 16], [1.0, 0.5, 0.25])]
    [0.0, 1.0]
    """
    ns = np.asarray(ns, dtype=float)
    y = np.asarray(sig, dtype=float) ** 2
    design = np.column_stack([np.ones_like(ns), 1.0 / ns]) / y[:, None]
    best = None
    for cols in ((0, 1), (1,), (0,)):
        coef, *_ = np.linalg.lstsq(design[:, cols], np.ones_like(y), rcond=None)
        if np.any(coef < 0):
            continue
        full = np.zeros(2)
        full[list(cols)] = coef
        res = float(np.sum((design @ full - 1.0) ** 2))
        if best is None or res < best[0] - 1e-15:
            best = (res, full)
    a, b = best[1]
    return float(math.sqrt(a)), float(math.sqrt(b))


def _camera_key(cfg: dict, ns, n_poses, seed) -> str:
    import mujoco  # noqa: PLC0415
    from .camera import gl_backend  # noqa: PLC0415
    src = json.dumps({"v": ACCURACY_VERSION, "cfg": cfg, "ns": list(ns), "poses": n_poses, "seed": seed,
                      "mujoco": mujoco.__version__, "gl": gl_backend()}, sort_keys=True)
    return hashlib.sha1(src.encode()).hexdigest()[:16]


def measure_accuracy(sensor_overrides: dict, ns=(1, 4, 16), n_poses: int = 16, seed: int = 0,
                     use_cache: bool = True) -> CameraAccuracy:
    """Render and measure one camera configuration at N = ``ns`` frames and fit sigma(N).

    The procedure of :func:`twin.accuracy.accuracy_table`: the table placed at random
    static poses over 20 x 20 mm, the target up to 2 mm off, N frames of the same picture
    averaged, the error against the truth.  Cached per configuration under
    ``$TWIN_CACHE`` (or ``~/.cache/twin``).
    """
    from dataclasses import replace  # noqa: PLC0415

    from .accuracy import _random_poses, _sensor  # noqa: PLC0415 - the same procedure
    from .calibration import cache_dir  # noqa: PLC0415
    from .scenario import SensorConfig  # noqa: PLC0415
    from .table import XYTable  # noqa: PLC0415
    cfg = replace(SensorConfig(kind="camera"), **sensor_overrides)
    cfg_d = {k: v for k, v in asdict(cfg).items() if k.startswith(("camera_", "read_noise", "shot", "full_well",
                                                                    "exposure", "blur", "defocus", "distortion",
                                                                    "target"))}
    label = f"{cfg.camera_width_px}x{cfg.camera_height_px}, {cfg.read_noise_dn:g} DN"
    key = _camera_key(cfg_d, ns, n_poses, seed)
    path = cache_dir() / f"tradeoff-accuracy-{key}.json"
    if use_cache and path.is_file():
        try:
            return CameraAccuracy(**json.loads(path.read_text()))
        except (OSError, ValueError, TypeError):
            pass
    table = XYTable()
    s = _sensor(table, cfg, np.random.default_rng([seed, 3]))
    poses, offs = _random_poses(n_poses, seed, offset_mm=2.0)
    measured = []
    try:
        for n_avg in ns:
            errs = []
            for i, (p, o) in enumerate(zip(poses, offs)):
                table.reset(p)
                truth = table.true_position_m()
                meas = []
                for _ in range(n_avg):
                    pos, ok, _, _ = s.measure(table.data, float(i), truth + o)
                    if ok:
                        meas.append(pos)
                if meas:
                    errs.append(np.mean(meas, axis=0) - truth)
            e = np.array(errs).reshape(-1, 2) * 1e6
            measured.append([int(n_avg), float(np.sqrt(np.mean(e ** 2)))])    # per axis
    finally:
        s.close()
    sys_um, rand_um = _fit_accuracy([m[0] for m in measured], [m[1] for m in measured])
    acc = CameraAccuracy(label, sys_um, rand_um,
                         f"rendered: {n_poses} static poses x N = {', '.join(str(n) for n in ns)} frames, fitted",
                         measured, cfg_d)
    if use_cache:
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            tmp = path.with_name(f"{path.name}.{os.getpid()}.tmp")
            tmp.write_text(json.dumps(asdict(acc)))
            os.replace(tmp, path)
        except OSError:
            pass
    return acc


def model_accuracy(width: int, height: int, read_noise_dn: float | None = None) -> CameraAccuracy:
    """No rendering: ``camera_accuracy.json``'s sigma, x sqrt(pixel size ratio), no floor.

    ``read_noise_dn`` scales it as 0.8 x the ratio to the file's read noise (2 DN), the
    trend :func:`twin.accuracy.accuracy_table` measures (0.9 um per axis at 10 DN, 1.8 at 20).
    """
    from .sensors import CAMERA_ACCURACY_FILE, camera_accuracy_um  # noqa: PLC0415
    try:
        ref = json.loads(CAMERA_ACCURACY_FILE.read_text())["camera"]
        w0, rn0 = float(ref["width_px"]), float(ref["read_noise_dn"])
    except (OSError, KeyError, ValueError):
        w0, rn0 = 640.0, 2.0
    sigma = camera_accuracy_um() * math.sqrt(w0 / width)
    if read_noise_dn is not None:
        # the measured trend: about linear in read noise once it dominates shot noise
        sigma *= max(1.0, 0.8 * read_noise_dn / rn0)
    rn = rn0 if read_noise_dn is None else read_noise_dn
    return CameraAccuracy(f"{width}x{height}, {rn:g} DN", 0.0, float(sigma),
                          "model: camera_accuracy.json x sqrt(pixel size), 1/sqrt(N)", [], {})


def camera_accuracies(cameras, accuracy: str = "measured", ns=(1, 4, 16), n_poses: int = 16,
                      seed: int = 0, printer=None) -> list[CameraAccuracy]:
    """One :class:`CameraAccuracy` per ``(width, height, read_noise_dn)``."""
    out = []
    for w, h, rn in cameras:
        if accuracy == "model":
            out.append(model_accuracy(w, h, rn))
        else:
            if printer:
                printer(f"  measuring the camera path at {w}x{h}, {rn:g} DN (N = {', '.join(map(str, ns))}; cached) ...")
            out.append(measure_accuracy({"camera_width_px": int(w), "camera_height_px": int(h),
                                         "read_noise_dn": float(rn)}, ns, n_poses, seed))
    return out


# -- the sweep ----------------------------------------------------------------------------

def tradeoff_scenario(s):
    """The scenario with vision and a predictor (a PI or encoder scenario gets interp2 + corrector)."""
    from .reproduce import CORRECTOR_GAIN_V_PER_MM  # noqa: PLC0415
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
    from .loop import simulate  # noqa: PLC0415
    from .metrics import compute_metrics  # noqa: PLC0415
    s, = args
    m = compute_metrics(simulate(s))
    return {"rms_um": m["rms_planar_error_um"],
            "vision_um": (m["vision"] or {}).get("rms_measurement_error_um", float("nan")),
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
                 workers: int = 2, progress: bool = False) -> TradeoffResult:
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
        from .progress import progress_bar  # noqa: PLC0415
        bar = progress_bar(len(jobs), "tradeoff", "run")
    results = []
    if workers > 1 and len(jobs) > 1:
        with ProcessPoolExecutor(max_workers=workers) as ex:
            for r in ex.map(_run_point, jobs):
                results.append(r)
                if bar:
                    bar.update()
    else:
        for job in jobs:
            results.append(_run_point(job))
            if bar:
                bar.update()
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
    """Spectral radius of the linear loop (Eq. 5.1 plant, Eq. 5.3 model) at this timing (twin.stability)."""
    from .stability import LoopSetup, spectral_radius  # noqa: PLC0415
    c = s.controller
    p = timing.interval_cycles(n, s.control_period_s)
    pp = c.path_prediction if c.kind == "modified-smith" else "zoh"
    return spectral_radius(LoopSetup(kc_v_per_mm=c.kc, ti_s=c.ti_s, delay_cycles=p, interval_cycles=p,
                                     path_prediction=pp, kp2=c.corrector_gain,
                                     interpolation_anchor=c.interpolation_anchor))


def camera_check(s, timing: TimingModel, n: int, duration_s: float | None = None) -> dict:
    """The optimum re-run with the rendered camera (``averaging = N``), beside the emulation."""
    from .loop import simulate  # noqa: PLC0415
    from .metrics import compute_metrics  # noqa: PLC0415
    s, _ = tradeoff_scenario(s)
    e = _point_scenario(s, timing, n, 0.0, s.run.seed, duration_s)
    c = e.replace(sensor={"kind": "camera", "averaging": int(n)})
    m = compute_metrics(simulate(c))
    return {"N": n, "total_um": m["rms_planar_error_um"],
            "vision_um": (m["vision"] or {}).get("rms_measurement_error_um"),
            "lost_frames": (m["vision"] or {}).get("lost_frames"), "wall_time_s": m["wall_time_s"]}


def plot_tradeoff(res: TradeoffResult, path: Path) -> None:
    from .plotting import plt, save_figure  # noqa: PLC0415
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.6), gridspec_kw={"width_ratios": [1.6, 1]})
    ax = axes[0]
    ns = np.array(res.ns)
    ax.plot(ns, res.prediction_um, "k-o", ms=4, lw=2, label="prediction error (perfect measurements)")
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for i, cam in enumerate(res.cameras):
        c = colors[i % len(colors)]
        ax.plot(ns, res.vision_um[i], "--", color=c, marker=".", label=f"vision error, {cam.label}")
        ax.plot(ns, res.total_um[i], "-", color=c, marker="o", ms=4, label=f"total tracking error, {cam.label}")
        o = res.optimum[i]
        ax.plot([o["N"]], [o["total_um"]], "*", color=c, ms=16, mec="k")
    if res.rho is not None and np.any(res.rho >= 1.0):
        bad = ns[res.rho >= 1.0]
        ax.axvspan(bad.min() / 1.1, ns.max() * 1.1, color="0.85", zorder=0,
                   label="linear loop unstable at this timing (rho >= 1)")
    finite = np.concatenate([res.prediction_um, res.total_um.ravel(), res.vision_um.ravel()])
    ok = res.rho < 1.0 if res.rho is not None else np.ones(len(ns), bool)
    shown = np.concatenate([res.prediction_um[ok], res.total_um[:, ok].ravel(), res.vision_um.ravel()])
    shown = shown[np.isfinite(shown) & (shown > 0)] if shown.size else finite
    if shown.size:
        ax.set_ylim(shown.min() / 1.5, shown.max() * 2.0)
    ax.set_xscale("log", base=2)
    ax.set_yscale("log")
    ax.set_xticks(ns)
    ax.set_xticklabels([str(n) for n in ns])
    ax.set_xlabel("frames averaged per measurement N")
    ax.set_ylabel("RMS planar error [um]")
    ax.set_title(f"{res.scenario}: {res.timing.describe()}", fontsize=9)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=7, loc="upper left")
    top = ax.secondary_xaxis("top")
    top.set_xticks(ns)
    top.set_xticklabels([f"{res.timing.processing_ms(n):.0f}" for n in ns], fontsize=7)
    top.set_xlabel("processing time = delay = interval [ms]", fontsize=8)
    ax = axes[1]
    labels = [c.label for c in res.cameras]
    x = np.arange(len(labels))
    ax.bar(x, [o["total_um"] for o in res.optimum], color=[colors[i % len(colors)] for i in x], alpha=0.7)
    for i, o in enumerate(res.optimum):
        ax.text(i, o["total_um"], f"N = {o['N']}\n{o['total_um']:.2f} um\n(N=1: {o['total_at_N1_um']:.2f})",
                ha="center", va="bottom", fontsize=8)
    ax.set_xticks(x)
    ax.set_xticklabels([f"{c.label}\nsigma1 {c.sigma_um(1):.2f} um" for c in res.cameras], fontsize=7)
    ax.set_ylabel("total tracking error at the optimum [um]")
    ax.set_title("optimal operating point per camera", fontsize=9)
    ax.margins(y=0.35)
    save_figure(fig, path)


def _parse_cameras(text: str | None, s) -> list:
    if not text:
        return [(s.sensor.camera_width_px, s.sensor.camera_height_px, s.sensor.read_noise_dn)]
    out = []
    for item in text.split(","):
        item = item.strip()
        res, _, noise = item.partition("@")
        try:
            w, h = (int(v) for v in res.lower().split("x"))
            rn = float(noise.rstrip("DNdn ")) if noise else s.sensor.read_noise_dn
        except ValueError:
            from .errors import UsageError  # noqa: PLC0415
            raise UsageError(f"--cameras {item!r}: expected WIDTHxHEIGHT[@READ_NOISE_DN], e.g. 640x480@20") from None
        out.append((w, h, rn))
    return out


def res_kp2(s) -> float:
    return tradeoff_scenario(s)[0].controller.corrector_gain


def add_arguments(q, scenario_args) -> None:
    scenario_args(q)
    q.add_argument("--n", default=",".join(map(str, DEFAULT_NS)), metavar="N1,N2,...", help="frames averaged")
    q.add_argument("--cameras", default="320x240,640x480,1280x960,640x480@20", metavar="WxH[@DN],...",
                   help="camera resolutions [and read noise], default the three resolutions at the scenario's "
                        "read noise and a noisier 640x480 sensor at 20 DN")
    q.add_argument("--base-ms", type=float, default=TimingModel.base_ms, help="processing time besides the frames")
    q.add_argument("--frame-ms", type=float, default=TimingModel.frame_ms, help="processing time per frame averaged")
    q.add_argument("--accuracy", choices=("measured", "model"), default="measured",
                   help="measured: render and measure each camera (cached); model: scale camera_accuracy.json")
    q.add_argument("--seeds", type=int, default=3, help="noise seeds per point")
    q.add_argument("--duration-s", type=float, default=None, help="simulated time per run (default the scenario's)")
    q.add_argument("--camera", action="store_true", help="re-run the scenario camera's optimum with the rendered camera")
    q.add_argument("--workers", type=int, default=2)
    q.add_argument("--out", metavar="DIR", help="output folder (default results/tradeoff-SCENARIO)")


def cli(args) -> int:
    from .errors import UsageError  # noqa: PLC0415
    from .metrics import atomic_write_text  # noqa: PLC0415
    from .scenario import load_scenario  # noqa: PLC0415
    s = load_scenario(args.scenario, args.set)
    try:
        ns = sorted({int(v) for v in args.n.split(",") if v.strip()})
    except ValueError:
        raise UsageError(f"--n {args.n!r}: expected integers, e.g. 1,2,4,8") from None
    if not ns or ns[0] < 1:
        raise UsageError("--n: frames averaged must be >= 1")
    timing = TimingModel(args.base_ms, args.frame_ms)
    out = Path(args.out) if args.out else Path("results") / f"tradeoff-{s.name}"
    out.mkdir(parents=True, exist_ok=True)
    print(f"twin tradeoff {s.name}: {timing.describe()}")
    cams = camera_accuracies(_parse_cameras(args.cameras, s), args.accuracy, printer=print)
    for c in cams:
        meas = ", ".join(f"N={n}: {v:.3f}" for n, v in c.measured)
        print(f"  {c.label:18s} sigma(N)^2 = {c.sigma_sys_um:.3f}^2 + {c.sigma_rand_um:.3f}^2 / N um per axis"
              f" ({c.source}{'; measured ' + meas if meas else ''})")
    res = run_tradeoff(s, ns, cams, timing, seeds=args.seeds, duration_s=args.duration_s, workers=args.workers,
                       progress=True)
    for note in res.notes:
        print(f"  note: {note}")
    head = f"  {'N':>3s} {'T ms':>6s} {'rho':>7s} {'pred um':>8s}" + "".join(f" | {c.label[:18]:>18s} vis/total" for c in cams)
    print(head)
    for j, n in enumerate(ns):
        row = f"  {n:3d} {timing.processing_ms(n):6.0f} {res.rho[j]:7.4f} {res.prediction_um[j]:8.3f}"
        row += "".join(f" | {res.vision_um[i, j]:13.3f} {res.total_um[i, j]:9.3f}" for i in range(len(cams)))
        print(row)
    bad = [n for n, r in zip(ns, res.rho) if r >= 1.0]
    if bad:
        print(f"  N = {', '.join(map(str, bad))}: the linear loop is unstable at that timing (rho >= 1, twin.stability):"
              f" Kp2 = {res_kp2(s):g} V/mm is above the bound there")
    for c, o in zip(cams, res.optimum):
        edge = " (at the edge of the sweep)" if o["at_edge"] else ""
        print(f"  optimum {c.label:18s}: N = {o['N']} ({o['processing_ms']:.0f} ms | {o['interval_cycles']} cycles), "
              f"total {o['total_um']:.3f} um (N = 1: {o['total_at_N1_um']:.3f} um){edge}")
    if args.camera:
        own = [i for i, c in enumerate(cams) if c.label.startswith(f"{s.sensor.camera_width_px}x{s.sensor.camera_height_px},")
               and f"{s.sensor.read_noise_dn:g} DN" in c.label]
        if s.plant.kind != "mujoco":
            print("  --camera: the rendered camera needs plant.kind = 'mujoco'; skipped")
        elif own:
            o = res.optimum[own[0]]
            chk = camera_check(s, timing, o["N"], args.duration_s)
            res.camera_check = chk
            print(f"  rendered camera at N = {chk['N']}: total {chk['total_um']:.3f} um (emulated {o['total_um']:.3f}), "
                  f"vision {chk['vision_um']:.3f} um (emulated {o['vision_um']:.3f}), lost frames {chk['lost_frames']}")
    plot_tradeoff(res, out / "tradeoff.png")
    atomic_write_text(out / "tradeoff.json", json.dumps(res.as_dict(), indent=2) + "\n")
    print(f"  wrote {out / 'tradeoff.png'}, {out / 'tradeoff.json'}")
    return 0
