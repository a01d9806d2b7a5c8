"""The vision error against frames averaged, sigma(N)^2 = sigma_sys^2 + sigma_rand^2 / N: measured on the rendered camera, or scaled from its accuracy file."""

from __future__ import annotations

import hashlib
import json
import math
import os
from dataclasses import asdict, dataclass, field

import numpy as np

__all__ = ["CameraAccuracy", "measure_accuracy", "model_accuracy", "camera_accuracies"]


ACCURACY_VERSION = 1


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

    from ...sensing.camera import gl_backend  # noqa: PLC0415
    src = json.dumps({"v": ACCURACY_VERSION, "cfg": cfg, "ns": list(ns), "poses": n_poses, "seed": seed,
                      "mujoco": mujoco.__version__, "gl": gl_backend()}, sort_keys=True)
    return hashlib.sha1(src.encode()).hexdigest()[:16]


def _accuracy_entry(sensor_overrides: dict, ns, n_poses: int, seed: int):
    """(sensor config, its camera keys, label, cache file) of one camera configuration."""
    from dataclasses import replace  # noqa: PLC0415

    from ...paths import cache_dir  # noqa: PLC0415
    from ...scenario import SensorConfig  # noqa: PLC0415
    cfg = replace(SensorConfig(kind="camera"), **sensor_overrides)
    cfg_d = {k: v for k, v in asdict(cfg).items() if k.startswith(("camera_", "read_noise", "shot", "full_well",
                                                                    "exposure", "blur", "defocus", "distortion",
                                                                    "target"))}
    label = f"{cfg.camera_width_px}x{cfg.camera_height_px}, {cfg.read_noise_dn:g} DN"
    return cfg, cfg_d, label, cache_dir() / f"tradeoff-accuracy-{_camera_key(cfg_d, ns, n_poses, seed)}.json"


def measure_accuracy(sensor_overrides: dict, ns=(1, 4, 16), n_poses: int = 16, seed: int = 0,
                     use_cache: bool = True) -> CameraAccuracy:
    """Render and measure one camera configuration at N = ``ns`` frames and fit sigma(N).

    The procedure of :func:`twin.analyses.accuracy.accuracy_table`: the table placed at random
    static poses over 20 x 20 mm, the target up to 2 mm off, N frames of the same picture
    averaged, the error against the truth.  Cached per configuration under
    ``$TWIN_CACHE`` (or ``~/.cache/twin``).
    """
    from ...machine.table import XYTable  # noqa: PLC0415
    from ..accuracy import camera_sensor_on, random_poses  # noqa: PLC0415 - the same procedure
    cfg, cfg_d, label, path = _accuracy_entry(sensor_overrides, ns, n_poses, seed)
    if use_cache and path.is_file():
        try:
            return CameraAccuracy(**json.loads(path.read_text()))
        except (OSError, ValueError, TypeError):
            pass
    table = XYTable()
    s = camera_sensor_on(table, cfg, np.random.default_rng([seed, 3]))
    poses, offs = random_poses(n_poses, seed, offset_mm=2.0)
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
    trend :func:`twin.analyses.accuracy.accuracy_table` measures (0.9 um per axis at 10 DN, 1.8 at 20).
    """
    from ...sensing.sensors import CAMERA_ACCURACY_FILE, camera_accuracy_um  # noqa: PLC0415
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
            overrides = {"camera_width_px": int(w), "camera_height_px": int(h), "read_noise_dn": float(rn)}
            if printer:
                cached = _accuracy_entry(overrides, ns, n_poses, seed)[3].is_file()
                printer(f"  camera path at {w}x{h}, {rn:g} DN (N = {', '.join(map(str, ns))}): " +
                        ("from the cache" if cached else "rendering and measuring (kept in the cache) ..."))
            out.append(measure_accuracy(overrides, ns, n_poses, seed))
    return out
