"""How well does the camera see rotation, and what does a tilt do to it?

- :func:`angle_accuracy`: the star target's measured yaw at random static poses and yaws
  (the rendered camera, its noise), per frame, against the truth and against the
  Cramer-Rao bound of the same frames (:func:`cramer_rao`); the offset's accuracy beside it;
- :func:`moving_accuracy`: the same in a run (the as-built circle, motion blur on);
- :func:`tilt_shift`: pitch and roll tilt the camera; its view of the LCD moves by the
  stand-off times the angle, an error of the direct sensor itself.  Measured in the
  rendered camera against that formula;
- :func:`star_bias`: what the star's per-pose error depends on (the LCD's sub-pixel phase,
  the camera's, the yaw);
- :func:`write_angle_accuracy`: the yaw's 1-sigma into ``twin/sensing/camera_accuracy.json``
  (``angle_sigma_urad``: the emulated sensor's rotation noise and the yaw model's), the
  other entries left as they are.

``python -m twin.analyses.angles [--quick] [--write]`` prints the three tables
(docs/angles.md).
"""

from __future__ import annotations

import argparse
import json
import math
import time
from dataclasses import replace
from pathlib import Path

import cv2
import numpy as np

from ..machine.table import XYTable
from ..paths import atomic_write_text
from ..scenario import MachineConfig, SensorConfig
from ..sensing.sensors import CAMERA_ACCURACY_FILE
from .accuracy import camera_sensor_on, format_rows

__all__ = ["cramer_rao", "angle_accuracy", "moving_accuracy", "tilt_shift", "star_bias", "write_angle_accuracy",
           "stand_off_m", "main"]


def cramer_rao(irradiance: np.ndarray, centre_uv, read_noise_dn: float, full_well_e: float,
               shot_noise: bool = True) -> np.ndarray:
    """1-sigma Cramer-Rao bounds of (u px, v px, rotation rad) for one noisy frame of a
    noise-free picture, about ``centre_uv``: the inverse Fisher information of the image's
    gradients under the camera's Gaussian noise (read noise and shot noise per pixel)."""
    img = np.asarray(irradiance, dtype=np.float64)
    gu = cv2.Sobel(img, cv2.CV_64F, 1, 0, ksize=1) / 2.0        # central differences
    gv = cv2.Sobel(img, cv2.CV_64F, 0, 1, ksize=1) / 2.0
    vv, uu = np.mgrid[0:img.shape[0], 0:img.shape[1]]
    g_theta = -gu * (vv - centre_uv[1]) + gv * (uu - centre_uv[0])
    variance = read_noise_dn ** 2 + (img * 255.0 / full_well_e if shot_noise else 0.0)
    g = np.stack([gu, gv, g_theta]).reshape(3, -1)
    fisher = (g / np.ravel(variance + 0.0 * img)) @ g.T
    return np.sqrt(np.diag(np.linalg.inv(fisher)))


def _star_table(seed: int):
    table = XYTable(MachineConfig(), angle_joints=True)
    cam = camera_sensor_on(table, SensorConfig(kind="camera", target="star"), np.random.default_rng([seed, 2]))
    return table, cam


def angle_accuracy(n_poses: int = 20, frames: int = 8, seed: int = 0, span_mm: float = 20.0,
                   max_yaw_urad: float = 200.0) -> dict:
    """The star's yaw and offset, per frame, at ``n_poses`` random static poses.

    Each pose: the carriages anywhere in ``span_mm`` square, the camera turned by a random
    yaw up to ``max_yaw_urad``, the target on the camera (the tool on the reference);
    ``frames`` noisy frames of it.  Returns the yaw's RMS error, its bias (the mean error)
    and repeatability (the spread within a pose) in urad, the offset's RMS error in um,
    the Cramer-Rao bounds of the same frames, and the cost of a measured frame.
    """
    rng = np.random.default_rng([seed, 13])
    table, cam = _star_table(seed)
    errors, spread, offset_err, bounds, cost = [], [], [], [], 0.0
    for i in range(n_poses):
        q = rng.uniform(-0.5, 0.5, 2) * span_mm * 1e-3
        yaw = rng.uniform(-1.0, 1.0) * max_yaw_urad * 1e-6
        table.place(q, {"x_yaw": yaw})
        truth, true_yaw = table.true_position_m(), table.true_yaw_rad()
        pose = []
        for f in range(frames):
            t0 = time.perf_counter()
            # the frames at 10 Hz, each at a refresh of its own (the star's panel draws it at a
            # new sub-pixel phase each: docs/angles.md)
            pos, ok, _, det = cam.measure(table.data, i + 0.1 * f, truth)
            cost += time.perf_counter() - t0
            if ok and math.isfinite(cam.last_theta_rad):
                pose.append(cam.last_theta_rad - true_yaw)
                offset_err.append(pos - truth)
        errors += pose
        if len(pose) > 1:
            spread.append(np.std(pose, ddof=1))
        clean = cam.camera.irradiance(table.data)
        bounds.append(cramer_rao(clean, det.uv, cam.camera.read_noise_dn, cam.camera.full_well_e,
                                 cam.camera.shot_noise))
    cam.close()
    e = np.array(errors) * 1e6
    b = np.mean(bounds, axis=0)
    off = np.linalg.norm(np.array(offset_err), axis=1) * 1e6
    return {"poses": n_poses, "frames": len(e), "rms_urad": float(np.sqrt(np.mean(e ** 2))),
            "bias_urad": float(np.mean(e)), "repeatability_urad": float(np.sqrt(np.mean(np.square(spread))) * 1e6),
            "crb_urad": float(b[2] * 1e6), "offset_rms_um": float(np.sqrt(np.mean(off ** 2))),
            "offset_crb_um": float(np.hypot(b[0], b[1]) * cam.calibration.scale_um_per_px),
            "frame_ms": cost / max(1, n_poses * frames) * 1e3}


def moving_accuracy(duration_s: float = 12.0, blur_subframes: int = 4, overrides=()) -> dict:
    """The measured yaw and offset in a run: the as-built circle (3.1 mm/s), a yaw of 40 /
    25 urad per 100 mm and the tool 40, 30 mm from the camera, the star target, motion blur
    over the 1 ms exposure in ``blur_subframes`` renders."""
    from ..scenario import load_scenario  # noqa: PLC0415
    from ..sim.loop import simulate  # noqa: PLC0415
    from ..sim.metrics import compute_metrics  # noqa: PLC0415
    s = load_scenario("as-built", ["machine.yaw_urad=[40, 25]", "machine.tool_offset_mm=[40, 30, 0]",
                                   "sensor.target=\"star\"", "sensor.roi_px=0", "controller.kind=\"fusion\"",
                                   f"sensor.blur_subframes={blur_subframes}", f"run.duration_s={duration_s}",
                                   *overrides])
    v = compute_metrics(simulate(s))["vision"]
    return {"speed_mm_s": round(2 * math.pi * s.trajectory.radius_mm * s.trajectory.frequency_hz, 2),
            "blur_subframes": blur_subframes, "frames": v["angle_frames"], "rms_urad": v["rms_angle_error_urad"],
            "max_urad": v["max_angle_error_urad"], "offset_rms_um": v["rms_measurement_error_um"]}


def stand_off_m(table: XYTable) -> float:
    """The camera's optical centre below the LCD's surface (at home)."""
    table.place((0.0, 0.0))
    cam = table.data.cam_xpos[table._camera]
    return float(table.data.geom_xpos[table._lcd, 2] - cam[2])


def tilt_shift(angles_urad=(-60.0, -30.0, 30.0, 60.0), poses: int = 12, frames: int = 2, seed: int = 0) -> list[dict]:
    """The apparent shift a tilt gives the rendered camera, against stand-off x angle.

    For each hinge (X's pitch and roll, Y's pitch and roll) and angle: the camera's
    measured position minus its true optical centre, tilted less level at the same pose (the
    calibration's own error cancels), averaged over ``poses`` positions within 0.1 mm (the
    rendering's sub-pixel error, ~0.1 um, changes with the picture's phase against the
    pixels) and ``frames`` frames each.  The target stays where it is drawn (a target
    redrawn 1 um away is the same 8-bit picture: the panel's own quantisation).  A tilt
    about y moves the view along +x, about x along -y: the optical axis turns with the
    camera and meets the LCD ``stand-off x angle`` away.
    """
    table, cam = _star_table(seed)
    h = stand_off_m(table)
    rng = np.random.default_rng([seed, 17])
    places = rng.uniform(-1e-4, 1e-4, (poses, 2))

    def seen(q, angles):
        table.place(q, angles)
        centre = table.camera_position_m()
        got = [cam.measure(table.data, 0.0, (0.0, 0.0))[0] for _ in range(frames)]
        return np.mean(got, axis=0) - centre

    level = [seen(q, {}) for q in places]
    rows = []
    for hinge, about_y in (("x_pitch", True), ("x_roll", False), ("y_pitch", False), ("y_roll", True)):
        for a in angles_urad:
            diffs = np.array([seen(q, {hinge: a * 1e-6}) - lv for q, lv in zip(places, level)]) * 1e6
            shift, spread = diffs.mean(axis=0), diffs.std(axis=0, ddof=1) / math.sqrt(poses)
            formula = h * a                                # um: m x urad
            along = shift[0] if about_y else -shift[1]
            rows.append({"hinge": hinge, "angle_urad": a, "shift_um": round(float(along), 3),
                         "+-_um": round(float(spread[0] if about_y else spread[1]), 3),
                         "across_um": round(float(shift[1] if about_y else shift[0]), 3),
                         "stand_off_x_angle_um": round(formula, 3), "ratio": round(float(along) / formula, 3)})
    cam.close()
    return rows


def star_bias(steps: int = 6, frames: int = 48, seed: int = 0) -> list[dict]:
    """What the star's per-pose error depends on: each pose's mean error over ``frames``
    frames (the camera's noise on: with it off, the camera's own 8-bit quantisation is not
    dithered and gives errors a real, noisy frame does not have), over five scans:

    - **the LCD's phase**: camera and target moved together over one LCD pixel (the panel
      redraws the 8-bit star at each sub-pixel position), along x at y home and at y 13 mm,
      along y at x home and y -20 mm;
    - **the camera's phase**: the camera moved over one camera pixel, the picture held;
    - **the yaw**: -100 .. 100 urad at home.

    Returns one row per scan: each pose's mean error (urad), the standard error of one such
    mean (the frames' noise), the RMS of the means and what of it the noise does not explain.
    """
    table, cam = _star_table(seed)
    cam.display.dither_px = 0.0           # the star drawn where it is put: each phase's own turn
    lcd, px = cam.display.pitch_m, cam.calibration.scale_um_per_px * 1e-6
    refresh = [0]

    def error(q, yaw=0.0, redraw=True):
        table.place(np.asarray(q, dtype=float), {"x_yaw": yaw})
        truth = table.true_position_m()
        refresh[0] += redraw              # a new refresh instant: the panel draws the target where it is now
        e = []
        for _ in range(frames):
            cam.measure(table.data, float(refresh[0]), truth)
            e.append((cam.last_theta_rad - table.true_yaw_rad()) * 1e6)
        return float(np.mean(e)), float(np.std(e, ddof=1) / math.sqrt(frames))

    f = np.arange(steps) / steps
    scans = [("LCD phase along x, y at home", [error((v * lcd, 0.0)) for v in f]),
             ("LCD phase along x, y 13 mm", [error((v * lcd, 0.013)) for v in f]),
             ("LCD phase along y, x at home, y -20 mm", [error((0.0, -0.02 + v * lcd)) for v in f])]
    error((0.013, 0.013))                 # the picture drawn there, then held
    scans.append(("camera phase along y, picture held at (13, 13) mm",
                  [error((0.013, 0.013 + v * px), redraw=False) for v in f]))
    scans.append(("yaw -100 .. 100 urad at home", [error((0.0, 0.0), y * 1e-6) for y in np.linspace(-100, 100, steps)]))
    cam.close()
    rows = []
    for name, got in scans:
        m, se = np.array([a for a, _ in got]), float(np.sqrt(np.mean(np.square([b for _, b in got]))))
        spread = float(np.std(m, ddof=1))
        beyond = math.sqrt(max(spread ** 2 - se ** 2, 0.0))
        rows.append({"scan": name, "error_urad": " ".join(f"{v:+.1f}" for v in m), "+-_urad": round(se, 2),
                     "spread_urad": round(spread, 2), "beyond_noise_urad": round(beyond, 2)})
    return rows


def write_angle_accuracy(path: Path | None = None, **kwargs) -> dict:
    """Measure the yaw's per-frame accuracy (:func:`angle_accuracy`) and write it into
    ``camera_accuracy.json`` as ``angle_sigma_urad`` (the other entries are kept)."""
    path = Path(path or CAMERA_ACCURACY_FILE)
    acc = angle_accuracy(**kwargs)
    data = json.loads(path.read_text()) if path.is_file() else {}
    data["angle_sigma_urad"] = round(acc["rms_urad"], 3)
    data["angle_how"] = ("twin.analyses.angles.angle_accuracy(): the star target, random static poses and yaws, "
                         f"{acc['frames']} frames; Cramer-Rao bound {acc['crb_urad']:.2f} urad")
    atomic_write_text(path, json.dumps(data, indent=2) + "\n")
    return acc


def main(argv=None) -> int:
    """``python -m twin.analyses.angles [--quick] [--write] [--only ...]``."""
    ap = argparse.ArgumentParser(prog="python -m twin.analyses.angles", description=main.__doc__)
    ap.add_argument("--quick", action="store_true", help="fewer poses and frames (a smoke run)")
    ap.add_argument("--only", choices=("static", "moving", "tilt", "bias"), action="append")
    ap.add_argument("--write", action="store_true", help=f"write angle_sigma_urad into {CAMERA_ACCURACY_FILE.name}")
    a = ap.parse_args(argv)
    poses, frames = (6, 4) if a.quick else (20, 8)
    if a.write:
        acc = write_angle_accuracy(n_poses=poses, frames=frames)
        print(f"camera yaw accuracy {acc['rms_urad']:.2f} urad per frame (bound {acc['crb_urad']:.2f}) "
              f"-> {CAMERA_ACCURACY_FILE}")
        return 0
    only = set(a.only or ("static", "moving", "tilt", "bias"))
    if "static" in only:
        print("the star target, static, per frame (rendered camera, 640 x 480, 2 DN read noise, shot noise):")
        print(format_rows([angle_accuracy(n_poses=poses, frames=frames)]))
    if "moving" in only:
        print("\nmoving: the as-built circle, yaw 40 / 25 urad per 100 mm, tool 40, 30 mm from the camera:")
        print(format_rows([moving_accuracy(6.0 if a.quick else 12.0, b) for b in (1, 4)]))
    if "tilt" in only:
        print("\na tilt's apparent shift in the rendered camera against stand-off x angle "
              f"(stand-off {stand_off_m(XYTable()) * 1e3:.1f} mm):")
        print(format_rows(tilt_shift(poses=4 if a.quick else 12)))
    if "bias" in only:
        print("\nthe star's error per pose (the mean of 48 frames) over the LCD's sub-pixel phase, the camera's and "
              "the yaw:")
        print(format_rows(star_bias(frames=16 if a.quick else 48)))
    return 0


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
