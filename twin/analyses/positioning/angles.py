"""What a carriage's angles do to a positioning test: the yaw per target and the Abbe error.

ISO 230-2 reads the tool point.  A carriage that turns on its guides (``machine.yaw_urad``,
``pitch_urad``, ``roll_urad``) moves a tool ``machine.tool_offset_mm`` from the camera by
``omega x d`` (yaw x the offset in the plane, pitch and roll x ``dz``): the Abbe error, which
the deviation at the tool point carries and the deviation at the camera's optical centre
does not.  Per axis this module reports, where the test shows them:

- **the yaw** at each target: the camera's measured rotation (a star target,
  ``sensor.target = "star"``: the released measurement's ``theta_rad``, the mean of its
  frames in each reading window), the plant's true one over the same frames, and the
  injected (:mod:`twin.machine.as_built`'s geometry at the carriages' nominal positions);
  their slopes per 100 mm, fitted over the targets (the measured slope's standard error
  from the scatter of the targets' means about the line: the star's error repeats at a pose,
  so the readings at one target are not independent);
- **the Abbe error**: tool - camera (the true tool point less the optical centre plus its
  nominal offset, from the model at each frame), the injected (the geometry's
  ``omega x d``) and what the camera's measured yaw makes of it (``(R(theta) - I) d``),
  along the axis and across it, per target and as a slope per 100 mm;
- **the ISO figures three more ways**: at the camera's point (the truth less the Abbe
  error: what the test would give with the tool at the camera), the camera with its
  measured yaw (its reading plus ``(R(theta) - I) d``: the tool point as the direct sensor
  sees it); the truth (at the tool) and the camera with the rotation ignored are the test's
  own rows.

Nothing here when no angle is on (a star target on a machine without angles included): the
test's figures are then what they were.
"""

from __future__ import annotations

import math

import numpy as np

from ...control.tool_pose import tool_correction_m
from ...machine.as_built import angular_displacement_m, has_angles, rotation_vectors
from .evaluation import iso230_2
from .table import deviations

__all__ = ["angular_figures", "format_angles", "VIEWS", "SPAN_MM"]

#: the slopes are given per this much travel (as the machine's angle keys)
SPAN_MM = 100.0
#: the extra views of the test's figures, and their names in the report
VIEWS = {"tool": "at the tool (truth)", "camera_point": "at the camera's point (truth)",
         "camera": "camera, rotation ignored", "camera_with_yaw": "camera with its measured yaw"}


def _fit(q_mm: np.ndarray, v: np.ndarray) -> tuple[float | None, float | None]:
    """Slope per :data:`SPAN_MM` of ``v`` against ``q_mm`` (NaN left out), and its standard error
    from the residuals (None with fewer than three points)."""
    ok = np.isfinite(v)
    if ok.sum() < 2:
        return None, None
    q, y = q_mm[ok], v[ok]
    a = np.column_stack([q, np.ones_like(q)])
    coef, *_ = np.linalg.lstsq(a, y, rcond=None)
    se = None
    if ok.sum() > 2:
        resid = y - a @ coef
        sxx = float(np.sum((q - q.mean()) ** 2))
        se = float(math.sqrt(np.sum(resid ** 2) / (ok.sum() - 2) / sxx)) * SPAN_MM
    return float(coef[0]) * SPAN_MM, se


def _per_target(plan, values: np.ndarray) -> np.ndarray:
    """The mean over every run and direction of ``values`` (one per approach) at each target."""
    out = np.full(plan.targets, np.nan)
    idx = np.array([ap.target for ap in plan.approaches()])
    for i in range(plan.targets):
        v = values[idx == i]
        if np.isfinite(v).any():
            out[i] = float(np.nanmean(v))
    return out


def _r(v, digits=4):
    return None if v is None or not math.isfinite(v) else round(float(v), digits)


def _list(a, scale, digits=4):
    return [_r(v * scale, digits) for v in a]


def _iso(plan, positions_m: np.ndarray) -> dict:
    d = deviations(plan, {"view": positions_m}, "view")
    f = iso230_2(d["up"] * 1e6, d["down"] * 1e6)
    return {k: _r(v) for k, v in f.items()}


def angular_figures(plan, readings: dict, machine) -> dict | None:
    """The ``angles`` block of one axis (module doc), or None when there is nothing to show."""
    if not has_angles(machine):
        return None
    i, d = plan.index, np.asarray(machine.tool_offset_mm, dtype=float) * 1e-3
    home = np.array(plan.home_mm) * 1e-3
    q_mm = plan.targets_mm - plan.home_mm[i]                     # the carriage's nominal position
    carriages = np.zeros((plan.targets, 2))
    carriages[:, i] = q_mm * 1e-3
    wx, wy = rotation_vectors(machine, carriages)
    injected_yaw = wx[:, 2] + wy[:, 2]
    injected_abbe = (angular_displacement_m(machine, carriages, d) - angular_displacement_m(machine, carriages))[:, :2]
    theta, true_theta = readings["theta_rad"], readings["true_theta_rad"]
    measured_abbe = np.array([tool_correction_m(t, d) if math.isfinite(t) else (np.nan, np.nan) for t in theta])
    yaw = {"measured": _per_target(plan, theta), "true": _per_target(plan, true_theta), "injected": injected_yaw}
    abbe = {"true": readings["abbe_m"], "measured": measured_abbe}
    per_target = {k: np.column_stack([_per_target(plan, v[:, 0]), _per_target(plan, v[:, 1])]) for k, v in abbe.items()}
    per_target["injected"] = injected_abbe
    axis = plan.axis
    out = {"tool_offset_mm": [float(v) for v in machine.tool_offset_mm], "tool_home_mm": (home * 1e3).tolist(),
           "per_target": {"P_mm": plan.targets_mm.tolist(), "carriage_mm": q_mm.tolist(),
                          **{f"yaw_{k}_urad": _list(v, 1e6, 3) for k, v in yaw.items()},
                          **{f"abbe_{k}_along_um": _list(v[:, i], 1e6) for k, v in per_target.items()},
                          **{f"abbe_{k}_across_um": _list(v[:, 1 - i], 1e6) for k, v in per_target.items()}}}
    slopes: dict = {}
    for k, v in yaw.items():
        slope, se = _fit(q_mm, v * 1e6)
        slopes[k] = _r(slope, 3)
        if k == "measured":
            slopes["measured_se"] = _r(se, 3)
    if slopes["measured"] is not None and slopes["injected"]:
        slopes["measured_vs_injected"] = _r(slopes["measured"] / slopes["injected"] - 1.0, 4)
    out["yaw_per_100mm_urad"] = slopes
    out["abbe_per_100mm_um"] = {f"{k}_{side}": _r(_fit(q_mm, v[:, j] * 1e6)[0]) for k, v in per_target.items()
                                for side, j in (("along", i), ("across", 1 - i))}
    views = {"tool": readings["truth"]}
    if np.isfinite(readings["abbe_m"]).all():
        views["camera_point"] = readings["truth"] - readings["abbe_m"]
    views["camera"] = readings["camera"]
    if np.isfinite(theta).all():
        views["camera_with_yaw"] = readings["camera"] + measured_abbe
    out["figures_um"] = {k: _iso(plan, v) for k, v in views.items()}
    frames = np.isfinite(theta)
    if frames.any():
        err = (theta - true_theta)[frames] * 1e6
        out["yaw_reading_error_urad"] = {"readings": int(frames.sum()), "rms": _r(float(np.sqrt(np.mean(err ** 2))), 3),
                                         "per_target_rms": _r(float(np.sqrt(np.nanmean(
                                             (yaw["measured"] - yaw["true"]) ** 2))) * 1e6, 3)}
    out["note"] = (f"yaw: the camera's in-plane rotation, zero at its calibration (home); the slopes are fitted "
                   f"over the {plan.targets} targets' means against the {axis} carriage's position; abbe: the tool "
                   "point less the optical centre plus the nominal offset (true: the model's; injected: the "
                   "geometry's omega x d; measured: (R(theta) - I) d of the camera's yaw)")
    return out


def _f(v, width=10, fmt=".2f"):
    return ("-" if v is None else format(v, fmt)).rjust(width)


def format_angles(axis: str, a: dict) -> list[str]:
    """The printed lines of one axis's ``angles`` block, measured / true / injected side by side."""
    pad = " " * 4
    d = a["tool_offset_mm"]
    y, ab = a["yaw_per_100mm_urad"], a["abbe_per_100mm_um"]
    lines = [f"{pad}angles of {axis}: the tool ({d[0]:+.1f}, {d[1]:+.1f}, {d[2]:+.1f}) mm from the camera's optical "
             f"centre",
             f"{pad}{'':40s}{'measured':>10s}{'true':>10s}{'injected':>10s}"]
    extra = ""
    if y["measured"] is not None:
        extra = f"   measured +- {y['measured_se']:.2f}" if y.get("measured_se") is not None else ""
        if y.get("measured_vs_injected") is not None:
            extra += f", {y['measured_vs_injected']:+.1%} of the injected"
    lines.append(f"{pad}{'yaw per 100 mm of ' + axis + ' (urad)':40s}{_f(y['measured'])}{_f(y['true'])}"
                 f"{_f(y['injected'])}{extra}")
    e = a.get("yaw_reading_error_urad")
    if e:
        lines.append(f"{pad}the camera's yaw less the true: {e['rms']:.2f} urad RMS a reading ({e['readings']} "
                     f"readings), {e['per_target_rms']:.2f} a target's mean")
    for side in ("along", "across"):
        lines.append(f"{pad}{f'tool - camera {side} {axis}, per 100 mm (um)':40s}{_f(ab.get('measured_' + side))}"
                     f"{_f(ab.get('true_' + side))}{_f(ab.get('injected_' + side))}")
    head = f"{pad}{'figures (um)':40s}" + "".join(f"{k:>9s}" for k in ("A", "B", "R", "E", "M"))
    lines.append(head)
    for view, f in a["figures_um"].items():
        lines.append(f"{pad}{VIEWS[view]:40s}" + "".join(_f(f[k + '_um'], 9) for k in ("A", "B", "R", "E", "M")))
    return lines
