"""metrics.json and the time-series file of a run.

Errors are of the **true** tool point in the display (world) frame unless named
otherwise; RMS over the run after ``run.warmup_s``.  Files are written to a temporary
name and renamed, so a crash never leaves a half-written file.

Two errors of the true tool point: the **planar** error ``|reference(t) - true(t)|``
holds the lag along the path as well as the deviation from it; the **contour** error
(:func:`contour_error_m`) is the distance from the reference *path*, normal to it, what
the part's shape keeps.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np

from ..paths import atomic_write_text
from .result import RunResult

__all__ = ["compute_metrics", "contour_error_m", "write_outputs", "format_summary", "CONTOUR_WINDOW_S"]

#: how far along the reference (in time, either side) the nearest point of the path is looked for
CONTOUR_WINDOW_S = 0.5


def _rms(x: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.square(x)))) if x.size else float("nan")


def contour_error_m(reference_m: np.ndarray, true_m: np.ndarray, window_cycles: int) -> np.ndarray:
    """Distance of each true point from the reference path, normal to it (m).

    The path is the polyline through the reference samples; for cycle k only the part
    within ``window_cycles`` of k is searched (a path that crosses itself, or a circle run
    many times, is matched near where the tool is meant to be).  The nearest sample is
    found first, then the exact distance to the two segments beside it: on a path sampled
    every control cycle the nearest point lies on one of them.
    """
    ref = np.asarray(reference_m, dtype=float)
    p = np.asarray(true_m, dtype=float)
    n, last = len(p), len(ref) - 1
    if n == 0 or last < 0:
        return np.zeros(0)
    px, py, rx, ry = (np.ascontiguousarray(a) for a in (p[:, 0], p[:, 1], ref[:, 0], ref[:, 1]))
    best_d2 = np.full(n, np.inf)
    best_off = np.zeros(n, dtype=int)
    w = int(window_cycles)
    stride = max(1, int(np.sqrt(w)))
    # coarse: every stride-th sample of the window (slices, no copies) ...
    for off in range(-w, w + 1, stride):
        k0, k1 = max(0, -off), min(n, last + 1 - off)      # cycles k whose k + off is a sample
        if k1 <= k0:
            continue
        d2 = (rx[k0 + off:k1 + off] - px[k0:k1]) ** 2 + (ry[k0 + off:k1 + off] - py[k0:k1]) ** 2
        held = best_d2[k0:k1]
        better = d2 < held
        held[better] = d2[better]
        best_off[k0:k1][better] = off
    # ... then every sample around the coarse best
    centre, k = best_off.copy(), np.arange(n)
    for off in range(-stride + 1, stride):
        j = k + centre + off
        ok = (j >= 0) & (j <= last) & (np.abs(centre + off) <= w)
        d2 = (rx[np.clip(j, 0, last)] - px) ** 2 + (ry[np.clip(j, 0, last)] - py) ** 2
        better = ok & (d2 < best_d2)
        best_d2[better] = d2[better]
        best_off[better] = (centre + off)[better]
    best_j = np.clip(np.arange(n) + best_off, 0, last)
    dist = np.sqrt(best_d2)
    for a_off, b_off in ((-1, 0), (0, 1)):
        a, b = np.clip(best_j + a_off, 0, last), np.clip(best_j + b_off, 0, last)
        seg = ref[b] - ref[a]
        length2 = np.sum(seg * seg, axis=1)
        with np.errstate(invalid="ignore", divide="ignore"):
            u = np.where(length2 > 0, np.sum((p - ref[a]) * seg, axis=1) / length2, 0.0)
        foot = ref[a] + np.clip(u, 0.0, 1.0)[:, None] * seg
        dist = np.fmin(dist, np.linalg.norm(p - foot, axis=1))
    return dist


def compute_metrics(r: RunResult) -> dict:
    s = r.scenario
    keep = r.t_s >= s.run.warmup_s
    err = r.reference_m - r.true_m
    planar = np.linalg.norm(err, axis=1)[keep]
    enc_err = np.linalg.norm(r.reference_m - r.encoder_m, axis=1)[keep]
    gap = np.linalg.norm(r.true_m - r.encoder_m, axis=1)[keep]
    window = int(round(CONTOUR_WINDOW_S / s.control_period_s))
    contour = contour_error_m(r.reference_m, r.true_m, window)[keep]
    m = {
        "scenario": s.name,
        "plant": s.plant.kind,
        "sensor": s.sensor.kind,
        "controller": s.controller_label,
        "trajectory": s.trajectory.kind,
        "duration_s": float(r.n * s.control_period_s),
        "wall_time_s": r.wall_time_s,
        "real_time_factor": float(r.n * s.control_period_s / r.wall_time_s) if r.wall_time_s > 0 else None,
        "rms_planar_error_um": _rms(planar) * 1e6,
        "max_planar_error_um": float(planar.max() * 1e6) if planar.size else float("nan"),
        "rms_axis_error_um": {"x": _rms(err[keep, 0]) * 1e6, "y": _rms(err[keep, 1]) * 1e6},
        "rms_contour_error_um": _rms(contour) * 1e6,
        "max_contour_error_um": float(contour.max() * 1e6) if contour.size else float("nan"),
        "encoder_believed_rms_error_um": _rms(enc_err) * 1e6,
        "rms_true_minus_encoder_um": _rms(gap) * 1e6,
        "max_abs_voltage_v": float(np.abs(r.voltage_v).max()) if r.n else 0.0,
        "vision": None,
        "interrupted": r.interrupted,
        "seed": s.run.seed,
    }
    if r.coupling_violation_m is not None and r.n:
        v = r.coupling_violation_m
        m["coupling_violation_rms_um"] = {
            name: _rms(v[:, i]) * 1e6 for i, name in enumerate(
                ("x_lead", "y_lead", "x_nut", "y_nut", "x_bow", "y_bow"))}
    if s.sensor.kind != "encoder":
        log = r.measurements
        valid = log[:, 6] > 0.5 if log.size else np.zeros(0, bool)
        e = np.linalg.norm(log[valid, 2:4] - log[valid, 4:6], axis=1) if log.size else np.zeros(0)
        m["vision"] = {
            "frames": int(r.sensor_stats.get("frames", 0)),
            "lost_frames": int(r.sensor_stats.get("lost_frames", 0)),
            "measurements": int(len(log)),
            "rms_measurement_error_um": _rms(e) * 1e6,
            "max_measurement_error_um": float(e.max() * 1e6) if e.size else float("nan"),
            "delay_ms": s.sensor.delay_ms,
            "interval_cycles": s.interval,
        }
    return m


def write_outputs(r: RunResult, out_dir: Path, metrics: dict | None = None) -> dict:
    """Write ``metrics.json``, ``timeseries.csv`` and ``measurements.csv`` into out_dir."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    metrics = metrics or compute_metrics(r)
    cols = np.column_stack([
        r.t_s, r.reference_m * 1e3, r.true_m * 1e3, r.encoder_m * 1e3, r.feedback_m * 1e3, r.voltage_v])
    header = "t_s,ref_x_mm,ref_y_mm,true_x_mm,true_y_mm,encoder_x_mm,encoder_y_mm,feedback_x_mm,feedback_y_mm,u_x_v,u_y_v"
    tmp = out_dir / "timeseries.csv.tmp"
    np.savetxt(tmp, cols, delimiter=",", header=header, comments="", fmt="%.9g")
    os.replace(tmp, out_dir / "timeseries.csv")
    if r.measurements.size:
        meas = r.measurements.copy()
        dt = r.scenario.control_period_s
        meas_out = np.column_stack([meas[:, 0] * dt, meas[:, 1] * dt, meas[:, 2:6] * 1e3, meas[:, 6]])
        tmp = out_dir / "measurements.csv.tmp"
        np.savetxt(tmp, meas_out, delimiter=",", comments="", fmt="%.9g",
                   header="capture_s,release_s,measured_x_mm,measured_y_mm,true_x_mm,true_y_mm,valid")
        os.replace(tmp, out_dir / "measurements.csv")
    atomic_write_text(out_dir / "metrics.json", json.dumps(metrics, indent=2) + "\n")
    return metrics


def format_summary(m: dict) -> str:
    """The few lines ``twin run`` prints of a run's metrics."""
    lines = [
        f"scenario {m['scenario']}: plant {m['plant']}, sensor {m['sensor']}, controller {m['controller']}",
        f"  true RMS planar error      {m['rms_planar_error_um']:10.2f} um   (max {m['max_planar_error_um']:.2f} um)",
        f"  true RMS contour error     {m['rms_contour_error_um']:10.2f} um   (max {m['max_contour_error_um']:.2f} um, "
        "normal to the path)",
        f"  encoder-believed RMS error {m['encoder_believed_rms_error_um']:10.2f} um",
        f"  true - encoder RMS         {m['rms_true_minus_encoder_um']:10.2f} um   (what the encoder cannot see)",
    ]
    if m.get("vision"):
        v = m["vision"]
        lines.append(f"  vision: {v['measurements']} measurements, {v['lost_frames']} lost frames, "
                     f"measurement error RMS {v['rms_measurement_error_um']:.2f} um, max {v['max_measurement_error_um']:.2f} um")
    if "coupling_violation_rms_um" in m:
        worst = max(m["coupling_violation_rms_um"].values())
        lines.append(f"  worst coupling violation   {worst:10.4f} um RMS")
    lines.append(f"  {m['duration_s']:.1f} s simulated in {m['wall_time_s']:.2f} s ({m['real_time_factor']:.1f}x real time)")
    if m.get("interrupted"):
        lines.append("  INTERRUPTED: results hold the cycles done so far")
    return "\n".join(lines)
