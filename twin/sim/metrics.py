"""metrics.json and the time-series file of a run.

Errors are of the **true** tool point in the display (world) frame unless named
otherwise; RMS over the run after ``run.warmup_s``.  Files are written to a temporary
name and renamed, so a crash never leaves a half-written file.

Two errors of the true tool point: the **planar** error ``|reference(t) - true(t)|``
holds the lag along the path as well as the deviation from it; the **contour** error
(:func:`contour_error_m`) is the distance from the reference *path*, normal to it, what
the part's shape keeps.

Every run has a ``status``: ``"ok"``, ``"safe-stop"`` (with ``stop_reason`` and
``stop_time_s``; :mod:`twin.sim.safety`) or ``"interrupted"``.  A stopped run's tracking
figures (``rms_planar_error_um``, ``max_planar_error_um``, ``rms_axis_error_um``, the contour errors,
``encoder_believed_rms_error_um``) are ``null``: they describe a run that did not track,
so they are kept apart under ``until_stop``.  ``metrics.json`` is strict JSON: a number
that does not exist (the RMS of no cycles) is ``null``, never ``NaN``.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np

from ..paths import atomic_write_text
from ..trajectories import make_trajectory
from .feed import feed_figures, feed_mask, per_pass
from .result import RunResult

__all__ = ["compute_metrics", "contour_error_m", "write_outputs", "format_summary", "CONTOUR_WINDOW_S",
           "json_safe", "figure", "TRACKING_FIGURES", "status_text"]

#: how far along the reference (in time, either side) the nearest point of the path is looked for
CONTOUR_WINDOW_S = 0.5

#: the keys that say how well a run tracked: null for a stopped run
TRACKING_FIGURES = ("rms_planar_error_um", "max_planar_error_um", "rms_axis_error_um", "rms_contour_error_um",
                    "max_contour_error_um", "rms_feed_contour_error_um", "max_feed_contour_error_um",
                    "encoder_believed_rms_error_um")


def _rms(x: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.square(x)))) if x.size else float("nan")


def _max(x: np.ndarray) -> float:
    return float(np.max(x)) if x.size else float("nan")


def json_safe(obj):
    """``obj`` with every non-finite float (and numpy scalar) made JSON: NaN / inf -> None."""
    if isinstance(obj, dict):
        return {k: json_safe(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [json_safe(v) for v in obj]
    if isinstance(obj, (bool, np.bool_)):
        return bool(obj)
    if isinstance(obj, (int, np.integer)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        return float(obj) if np.isfinite(obj) else None
    return obj


def figure(m: dict, key: str) -> float:
    """A metric as a float for arithmetic: NaN where ``metrics.json`` has null."""
    v = m.get(key)
    return float("nan") if v is None else float(v)


def status_text(m: dict) -> str:
    """``ok``, ``safe-stop 3.21 s following-error`` or ``interrupted``: one cell of a table."""
    st = m.get("status", "ok")
    if st == "safe-stop":
        return f"safe-stop {m['stop_time_s']:.2f} s {m['stop_reason']}"
    if st == "ok" and m.get("vision_faults"):
        return "ok, vision fault: ran on its encoders"
    return st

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
    # start from each cycle's own reference point (offset 0), so the search never ends on a point
    # further than it: where the reference stands still (a dwell) every coarse sample is alike
    # and the best of them may lie further along the window than the fine search reaches
    m = min(n, last + 1)
    best_d2 = np.full(n, np.inf)
    best_d2[:m] = (rx[:m] - px[:m]) ** 2 + (ry[:m] - py[:m]) ** 2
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
    dt = s.control_period_s
    keep = r.t_s >= s.run.warmup_s
    stopped = r.status == "safe-stop"
    err = r.reference_m - r.true_m
    planar_all = np.linalg.norm(err, axis=1)
    planar = planar_all[keep]
    enc_err = np.linalg.norm(r.reference_m - r.encoder_m, axis=1)[keep]
    gap = np.linalg.norm(r.true_m - r.encoder_m, axis=1)[keep]
    window = int(round(CONTOUR_WINDOW_S / s.control_period_s))
    contour_all = contour_error_m(r.reference_m, r.true_m, window)
    contour = contour_all[keep]
    trajectory = make_trajectory(s.trajectory, seed=s.run.seed)
    feed = feed_mask(trajectory, r.t_s)
    m = {
        "scenario": s.name,
        "plant": s.plant.kind,
        "sensor": s.sensor.kind,
        "controller": s.controller_label,
        "trajectory": s.trajectory.kind,
        "status": r.status,
        "stop_reason": r.stop_reason,
        "stop_time_s": r.stop_time_s,
        "duration_s": float(r.n * dt),
        "wall_time_s": r.wall_time_s,
        "real_time_factor": float(r.n * dt / r.wall_time_s) if r.wall_time_s > 0 else None,
        "rms_planar_error_um": _rms(planar) * 1e6,
        "max_planar_error_um": _max(planar) * 1e6,
        "rms_axis_error_um": {"x": _rms(err[keep, 0]) * 1e6, "y": _rms(err[keep, 1]) * 1e6},
        "rms_contour_error_um": _rms(contour) * 1e6,
        "max_contour_error_um": _max(contour) * 1e6,
        **feed_figures(contour_all, keep & feed),
        "encoder_believed_rms_error_um": _rms(enc_err) * 1e6,
        "rms_true_minus_encoder_um": _rms(gap) * 1e6,
        "max_abs_voltage_v": float(np.abs(r.voltage_v).max()) if r.n else 0.0,
        "voltage_limited_fraction": (float(np.mean(r.voltage_limited[keep])) if r.voltage_limited is not None
                                     and keep.any() else None),
        "vision": None,
        "interrupted": r.interrupted,
        "seed": s.run.seed,
    }
    if r.safety:
        m["safety"] = dict(r.safety)
        m["safety"]["max_abs_position_mm"] = {a: float(np.abs(r.true_m[:, i]).max()) * 1e3 if r.n else None
                                              for i, a in enumerate("xy")}
    if stopped:
        k_stop = int(round(r.stop_time_s / dt))
        before = planar_all[: k_stop]
        before = before[r.t_s[: k_stop] >= s.run.warmup_s] if np.any(r.t_s[: k_stop] >= s.run.warmup_s) else before
        travel = np.linalg.norm(r.true_m[k_stop:] - r.true_m[k_stop], axis=1) if k_stop < r.n else np.zeros(0)
        m["until_stop"] = {"rms_planar_error_um": _rms(before) * 1e6, "max_planar_error_um": _max(before) * 1e6,
                           "error_at_stop_um": float(planar_all[k_stop]) * 1e6 if k_stop < r.n else None,
                           "stopping_distance_um": _max(travel) * 1e6}
        for key in TRACKING_FIGURES:
            m[key] = None
    if r.coupling_violation_m is not None and r.n:
        v = r.coupling_violation_m
        m["coupling_violation_rms_um"] = {
            name: _rms(v[:, i]) * 1e6 for i, name in enumerate(
                ("x_lead", "y_lead", "x_nut", "y_nut", "x_bow", "y_bow"))}
    if s.sensor.kind != "encoder":
        m["vision"] = _vision(r, int(round(r.stop_time_s / dt)) + 1 if stopped else r.n)
    if "learns_from_vision" in r.estimator_stats:
        m["fusion"] = dict(r.estimator_stats)
        if "yaw_map" in m["fusion"] and r.measurements.size:
            m["fusion"]["yaw_map"] = {**m["fusion"]["yaw_map"], **_learned_yaw(r, m["fusion"]["yaw_map"])}
    # vision the controller refused for seconds: never a silent figure (a predictor is stopped,
    # the fusion falls back to its encoders and says so here)
    m["vision_faults"] = 0 if s.controller.kind == "python" else int(r.estimator_stats.get("vision_faults", 0) or 0)
    if s.controller.kind == "python":
        m["controller_stats"] = dict(r.estimator_stats)      # what the plug-in's stats() said
    m["per_period"] = per_period(r)
    passes = per_pass(trajectory, r.t_s, contour_all, planar_all, feed, r.n * dt,
                      int(round(r.stop_time_s / dt)) if stopped else None)
    if passes is not None:
        m["per_pass"] = passes
    return json_safe(m)


def reference_period_s(s) -> float | None:
    """One period of the reference (a revolution of the circle), or None if it has none."""
    t = s.trajectory
    if t.kind in ("sine", "circle", "ramp") and t.frequency_hz > 0:
        return 1.0 / t.frequency_hz
    return None


def per_period(r: RunResult) -> list[dict] | None:
    """True planar error RMS and max in each period of the reference from t = 0, warm-up
    included (the learning curve: a learning controller improves from one to the next)."""
    period = reference_period_s(r.scenario)
    if period is None or not r.n:
        return None
    planar = np.linalg.norm(r.reference_m - r.true_m, axis=1)
    index = np.floor(r.t_s / period + 1e-9).astype(int)
    out = []
    for i in range(int(index[-1]) + 1):
        e = planar[index == i]
        if e.size:
            out.append({"period": i + 1, "t0_s": i * period,
                        "t1_s": min((i + 1) * period, r.n * r.scenario.control_period_s),
                        "rms_planar_error_um": _rms(e) * 1e6, "max_planar_error_um": _max(e) * 1e6})
    return out


def _vision(r: RunResult, polled: int) -> dict:
    """The vision block: what the frames and measurements went through."""
    s = r.scenario
    log = r.measurements
    delivered = log[:, 1] < polled if log.size else np.zeros(0, bool)
    valid = delivered & (log[:, 6] > 0.5) if log.size else np.zeros(0, bool)
    e = np.linalg.norm(log[valid, 2:4] - log[valid, 4:6], axis=1) if log.size else np.zeros(0)
    st, est = r.sensor_stats, r.estimator_stats
    return {
        "frames": int(st.get("frames", 0)),
        "lost_frames": int(st.get("lost_frames", 0)),
        "measurements": int(st.get("measurements", int(delivered.sum()))),   # delivered to the controller
        "dropped": int(st.get("dropped", 0)),
        "late": int(st.get("late", 0)),
        "out_of_order": int(st.get("out_of_order", 0)),
        "lost": int(st.get("lost", 0)),
        "rejected": int(est.get("rejected", 0)),
        "reacquired": int(est.get("reacquired", 0)),
        "stale": int(est.get("stale", 0)),
        "outliers_injected": int(st.get("outliers", 0)),
        "in_flight_at_end": int(st.get("in_flight", 0)),
        "rms_measurement_error_um": _rms(e) * 1e6,
        "max_measurement_error_um": _max(e) * 1e6,
        **_angle_errors(log[valid] if log.size else log),
        "delay_ms": s.delay_cycles * s.control_period_s * 1e3,         # as applied: whole control cycles
        "requested_delay_ms": s.sensor.delay_ms,
        "delay_jitter_ms": s.sensor.delay_jitter_ms,
        "interval_cycles": s.interval,
        "innovation_gate_um": s.controller.innovation_gate_um,
    }


def _learned_yaw(r: RunResult, yaw_map: dict) -> dict:
    """The yaw the fusion's map learned (its tables at the end), at each frame's capture
    encoders from the warm-up on, against the true yaw there (urad): what the tool point's
    correction rests on.  Null without true rotations."""
    from ..control.error_map import Knots  # noqa: PLC0415
    log = r.measurements
    dt = r.scenario.control_period_s
    caps = log[:, 0].astype(int) if log.shape[1] > 8 else np.zeros(0, int)
    keep = (caps >= 0) & (caps < r.n) & (caps * dt >= r.scenario.run.warmup_s) & np.isfinite(
        log[:, 8] if log.shape[1] > 8 else np.zeros(len(log)))
    if not np.any(keep):
        return {"learned_rms_error_urad": None, "true_rms_urad": None, "frames_compared": 0}
    q = r.encoder_m[caps[keep]]
    kx, ky = (Knots.from_dict(yaw_map["knots"][a]) for a in "xy")
    learned = (yaw_map["at_tool_home_urad"] + kx.interpolate(yaw_map["table_urad"]["x"], q[:, 0])
               + ky.interpolate(yaw_map["table_urad"]["y"], q[:, 1]))
    true = log[keep, 8] * 1e6
    return {"learned_rms_error_urad": _rms(learned - true), "true_rms_urad": _rms(true),
            "true_spread_urad": float(np.std(true)), "frames_compared": int(keep.sum())}


def _angle_errors(rows: np.ndarray) -> dict:
    """The measured rotation against the true one (urad), over the valid measurements that
    carry one; null where the sensor measures none (a target without a rotation mark)."""
    a = rows[:, 7] - rows[:, 8] if rows.size and rows.shape[1] > 8 else np.zeros(0)
    a = a[np.isfinite(a)]
    return {"rms_angle_error_urad": _rms(a) * 1e6 if a.size else None,
            "max_angle_error_urad": _max(np.abs(a)) * 1e6 if a.size else None,
            "angle_frames": int(a.size)}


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
        meas_out = np.column_stack([meas[:, 0] * dt, meas[:, 1] * dt, meas[:, 2:6] * 1e3, meas[:, 6],
                                    meas[:, 7:9] * 1e6])
        # a lost frame has no measured position: empty cells (valid = 0), as compare.csv
        # leaves a missing figure, never a literal nan
        rows = ["capture_s,release_s,measured_x_mm,measured_y_mm,true_x_mm,true_y_mm,valid,"
                "measured_theta_urad,true_theta_urad"]
        rows += [",".join("" if v != v else f"{v:.9g}" for v in row) for row in meas_out.tolist()]
        atomic_write_text(out_dir / "measurements.csv", "\n".join(rows) + "\n")
    atomic_write_text(out_dir / "metrics.json", json.dumps(json_safe(metrics), indent=2, allow_nan=False) + "\n")
    return metrics


def _um(v, width: int = 10) -> str:
    return f"{v:{width}.2f}" if v is not None else "-".rjust(width)


def format_summary(m: dict) -> str:
    """The few lines ``twin run`` prints of a run's metrics."""
    lines = [f"scenario {m['scenario']}: plant {m['plant']}, sensor {m['sensor']}, controller {m['controller']}"]
    st = m.get("status", "ok")
    if st == "safe-stop":
        safety = m.get("safety") or {}
        u = m.get("until_stop") or {}
        lines += [
            f"  status: SAFE STOP at {m['stop_time_s']:.3f} s, {m['stop_reason']}"
            + (f" ({safety['stop_detail']})" if safety.get("stop_detail") else "")
            + "; braked, drives ramped to zero, table held",
            "  no tracking figure: the run was stopped (until the stop: RMS "
            f"{_um(u.get('rms_planar_error_um'), 0)} um, max {_um(u.get('max_planar_error_um'), 0)} um; "
            f"the table stopped {_um(u.get('stopping_distance_um'), 0)} um past where the stop was triggered)",
        ]
    else:
        lines += [
            f"  status: {st}",
            f"  true RMS planar error      {_um(m['rms_planar_error_um'])} um   "
            f"(max {_um(m['max_planar_error_um'], 0)} um)",
            f"  true RMS contour error     {_um(m.get('rms_contour_error_um'))} um   "
            f"(max {_um(m.get('max_contour_error_um'), 0)} um, normal to the path)",
            *([f"  over the feed moves        {_um(m.get('rms_feed_contour_error_um'))} um   "
               f"(max {_um(m.get('max_feed_contour_error_um'), 0)} um; no rapids, no dwells)"]
              if m.get("trajectory") == "file" else []),
            f"  encoder-believed RMS error {_um(m['encoder_believed_rms_error_um'])} um",
        ]
    lines.append(f"  true - encoder RMS         {_um(m['rms_true_minus_encoder_um'])} um   "
                 "(what the encoder cannot see)")
    frac = m.get("voltage_limited_fraction")
    if frac:
        lines.append(f"  voltage at its limit or held by anti-windup {100 * frac:.1f} % of the cycles after the warm-up"
                     + (": saturated, not a linear tracking figure" if frac >= 0.01 else ""))
    if m.get("vision"):
        v = m["vision"]
        lines.append(f"  vision: {v['measurements']} measurements delivered; {v['lost']} lost, {v['dropped']} dropped, "
                     f"{v['late']} late, {v['out_of_order']} out of order, {v['rejected']} rejected by the gate"
                     + (f" ({v['reacquired']} re-acquired)" if v.get("reacquired") else ""))
        lines.append(f"          measurement error RMS {_um(v['rms_measurement_error_um'], 0)} um, "
                     f"max {_um(v['max_measurement_error_um'], 0)} um; delay {v['delay_ms']:g} ms"
                     + (f" (asked {v['requested_delay_ms']:g} ms: whole control cycles)"
                        if abs(v['delay_ms'] - v['requested_delay_ms']) > 1e-9 else ""))
    if m.get("fusion"):
        f = m["fusion"]
        lost = f["backlash_um"]
        lines.append(f"  fusion: {f['accepted_frames']} frames taken ({f.get('downweighted', 0)} down-weighted, "
                     f"{f.get('reacquired', 0)} after re-opening the map), {f['rejected']} refused as outliers, "
                     f"{f['lost_frames']} lost; lost motion learned x {lost['x']:.2f} um, y {lost['y']:.2f} um"
                     if f["learns_from_vision"] else
                     f"  compensation table: lost motion x {lost['x']:.2f} um, y {lost['y']:.2f} um (no live learning)")
        if f.get("vision_faults"):
            lines.append(f"  VISION FAULT: frames refused for 2 s or more in a row ({f['vision_faults']} time(s), first "
                         f"at {f['first_fault_s']:.2f} s; {f['refused_while_faulty']} frames refused meanwhile): the "
                         "map was held, the table ran on its encoders + the map learned before")
    for p in m.get("per_pass") or []:
        lines.append(f"  pass {p['pass']:3d}  {p['t0_s']:7.2f}-{p['t1_s']:7.2f} s  feed contour RMS "
                     f"{_um(p['rms_feed_contour_error_um'])} um, max {_um(p['max_feed_contour_error_um'], 0)} um"
                     + ("" if p["complete"] else "  (not finished)"))
    if "coupling_violation_rms_um" in m:
        worst = max(m["coupling_violation_rms_um"].values())
        lines.append(f"  worst coupling violation   {worst:10.4f} um RMS")
    rtf = m.get("real_time_factor")
    lines.append(f"  {m['duration_s']:.1f} s simulated in {m['wall_time_s']:.2f} s"
                 + (f" ({rtf:.1f}x real time)" if rtf else ""))
    if st == "interrupted":
        lines.append("  INTERRUPTED: results hold the cycles done so far")
    return "\n".join(lines)
