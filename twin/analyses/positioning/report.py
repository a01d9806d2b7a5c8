"""A positioning test as numbers: ``positioning.json``, ``positioning.csv``, the printed table.

``positioning.json``::

    {"test": {scenario, standard, plans: {AXIS: plan}, setups, instrument, timing},
     "axes": {AXIS: {"truth" | "camera" | "encoder": {A_um, A_up_um, A_down_um, B_um, B_mean_um,
                      R_um, R_up_um, R_down_um, E_um, E_up_um, E_down_um, M_um},
                     "camera_vs_truth": {FIGURE: camera - truth, ..., "agrees": bool},
                     "per_target": {P_mm, INSTRUMENT: {mean_up_um, mean_down_um, s_up_um, s_down_um, B_um}},
                     "largest_motion_in_a_reading_um", "status", "simulated_s", "wall_s",
                     "angles": {...}}},       where an angle is on
                                              (:mod:`~twin.analyses.positioning.angles`)
     "setups": {SETUP: {"axes": {...}}},        every set-up (``axes`` is the first one's)
     "injected": {...}}                         the scenario's machine errors

The camera agrees with the truth on a figure when they differ by at most
:data:`AGREE_UM` or :data:`AGREE_SHARE` of the truth's value.
"""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np

from ...machine.as_built import ANGLES, has_angles
from ...scenario import Scenario, axis_pair
from .angles import angular_figures, format_angles
from .evaluation import FIGURES, iso230_2, per_target
from .runs import INSTRUMENTS
from .table import deviations

__all__ = ["evaluate_axis", "injected_values", "format_report", "write_csv", "CSV_COLUMNS", "ANGLE_COLUMNS", "AGREE_UM",
           "AGREE_SHARE", "HEADLINE"]

AGREE_UM = 1.0
AGREE_SHARE = 0.10
#: a tool that moves more than this during a reading (truth) is not at rest: the report warns
MOVING_UM = 1.0
#: the figures the printed table shows
HEADLINE = ("A_um", "B_um", "R_um", "E_um", "M_um")


def _um(v):
    return None if v is None or not math.isfinite(v) else round(float(v) * 1e6, 4)


def evaluate_axis(plan, res: dict, machine=None) -> dict:
    """One axis of one set-up: the figures per instrument, the camera against the truth, per-target values;
    with ``machine`` (the scenario's ``[machine]``), the angles where they show
    (:func:`~twin.analyses.positioning.angles.angular_figures`)."""
    out = {"status": res["status"], "simulated_s": round(res["simulated_s"], 3), "wall_s": round(res["wall_s"], 3)}
    if res.get("stop_reason"):
        out["stop_reason"] = res["stop_reason"]
    targets = {"P_mm": plan.targets_mm.tolist()}
    for inst in INSTRUMENTS:
        d = deviations(plan, res["readings"], inst)
        figures = iso230_2(d["up"] * 1e6, d["down"] * 1e6) if res["status"] == "ok" else dict.fromkeys(FIGURES)
        out[inst] = {k: (None if v is None else round(v, 4)) for k, v in figures.items()}
        if figures["A_um"] is not None:
            t = per_target(d["up"], d["down"])
            targets[inst] = {k + "_um": [_um(v) for v in t[src]] for k, src in
                             (("mean_up", "mean_up"), ("mean_down", "mean_down"), ("s_up", "s_up"),
                              ("s_down", "s_down"), ("B", "B"))}
    truth, camera = out["truth"], out["camera"]
    if truth["A_um"] is not None and camera["A_um"] is not None:
        diff = {k: round(camera[k] - truth[k], 4) for k in FIGURES}
        agrees = all(abs(diff[k]) <= max(AGREE_UM, AGREE_SHARE * abs(truth[k])) for k in FIGURES)
        out["camera_vs_truth"] = {**diff, "agrees": agrees,
                                  "rule": f"|camera - truth| <= {AGREE_UM:g} um or {AGREE_SHARE:.0%} of the truth"}
    frames = res["readings"]["frames"]
    out["frames_per_reading"] = {"min": int(frames.min()), "max": int(frames.max())} if frames.size else None
    moving = res["readings"]["moving_m"]
    out["largest_motion_in_a_reading_um"] = _um(np.nanmax(moving)) if np.isfinite(moving).any() else None
    out["per_target"] = targets
    if machine is not None and res["status"] == "ok":
        block = angular_figures(plan, res["readings"], machine)
        if block is not None:
            out["angles"] = block
    return out


def injected_values(s: Scenario) -> dict:
    """The scenario's machine errors that a positioning test sees (um, urad, ppm)."""
    mc = s.machine
    lead, backlash, straight = (axis_pair(v) for v in (mc.lead_error_um, mc.backlash_um, mc.straightness_um))
    return {"lead_error_um": {"x": lead[0], "y": lead[1]}, "over_travel_mm": mc.travel_mm,
            "backlash_um": {"x": backlash[0], "y": backlash[1]}, "squareness_urad": mc.squareness_urad,
            "straightness_um": {"x": straight[0], "y": straight[1]},
            "periodic_lead_error_um": mc.periodic_lead_error_um, "thermal_growth_ppm": mc.thermal_growth_ppm,
            "thermal_ramp_ppm_per_s": mc.thermal_ramp_ppm_per_s, **_injected_angles(mc)}


def _injected_angles(mc) -> dict:
    """The angle keys and the tool offset, where an angle is on (nothing otherwise)."""
    if not has_angles(mc):
        return {}
    keys = [f"{kind}{term}_urad" for kind in ANGLES for term in ("", "_bow", "_cyclic")]
    return {"angles_urad": {k: dict(zip("xy", axis_pair(getattr(mc, k)))) for k in keys},
            "angle_period_mm": mc.angle_period_mm, "tool_offset_mm": list(mc.tool_offset_mm)}


def _f(v, width=9):
    return ("-" if v is None else f"{v:.2f}").rjust(width)


def format_report(doc: dict) -> str:
    """The figures of every set-up and axis, truth / camera / encoder side by side."""
    t = doc["test"]
    lines = [f"ISO 230-2 positioning test, {t['scenario']}: {t['runs']} bidirectional runs, vision {t['instrument']}"]
    for axis, plan in t["plans"].items():
        p = plan["targets_mm"]
        lines.append(f"  {axis}: {len(p)} targets {p[0]:g} .. {p[-1]:g} mm (uneven), dwell {plan['dwell_s']:g} s "
                     f"read over its last {plan['read_s']:g} s, overrun {plan['overrun_mm']:g} mm, "
                     f"feed {plan['feed_mm_min']:g} mm/min")
    head = f"{'set-up':26s}{'axis':>5s}{'view':>9s}" + "".join(f"{k.removesuffix('_um'):>9s}" for k in HEADLINE) + \
        f"{'B mean':>9s}{'R up':>9s}{'R down':>9s}{'A up':>9s}{'A down':>9s}"
    lines += [head, "-" * len(head)]
    for name, rec in doc["setups"].items():
        for axis, a in rec["axes"].items():
            if a["status"] != "ok":
                lines.append(f"{name:26s}{axis:>5s}   {a['status']}" + (f" ({a['stop_reason']})" if a.get("stop_reason")
                                                                        else "") + ": no figures")
                continue
            for inst in INSTRUMENTS:
                f = a[inst]
                lines.append(f"{name if inst == 'truth' else '':26s}{axis if inst == 'truth' else '':>5s}{inst:>9s}"
                             + "".join(_f(f[k]) for k in HEADLINE)
                             + "".join(_f(f[k]) for k in ("B_mean_um", "R_up_um", "R_down_um", "A_up_um", "A_down_um")))
            cvt = a.get("camera_vs_truth")
            if cvt:
                worst = max(FIGURES, key=lambda k: abs(cvt[k]))
                lines.append(f"{'':40s}camera - truth: largest {worst.removesuffix('_um')} {cvt[worst]:+.2f} um; "
                             f"{'within' if cvt['agrees'] else 'NOT within'} {AGREE_UM:g} um or "
                             f"{AGREE_SHARE:.0%} on every figure")
            moving = a.get("largest_motion_in_a_reading_um")
            if moving is not None and moving > MOVING_UM:
                lines.append(f"{'':40s}warning: the tool moved up to {moving:.2f} um during a reading: not at "
                             "rest; lengthen --dwell-s / --settle-s")
            if a.get("angles"):
                lines += format_angles(axis, a["angles"])
            lines.append(f"{'':40s}test took {a['simulated_s']:.1f} s simulated, {a['wall_s']:.1f} s wall")
    inj = doc["injected"]
    lines.append(f"injected: lead error x {inj['lead_error_um']['x']:g} / y {inj['lead_error_um']['y']:g} um over "
                 f"{inj['over_travel_mm']:g} mm, backlash x {inj['backlash_um']['x']:g} / y {inj['backlash_um']['y']:g} um, "
                 f"squareness {inj['squareness_urad']:g} urad, thermal {inj['thermal_growth_ppm']:g} ppm "
                 f"+ {inj['thermal_ramp_ppm_per_s']:g} ppm/s")
    lines.append("um; truth = the tool point (interferometer's role), camera = direct sensing (the instrument under "
                 "test), encoder = what the control believes; B mean signed (ISO 230-2:2014)")
    return "\n".join(lines)


CSV_COLUMNS = ("axis", "run", "direction", "target_mm", "deviation_truth_um", "deviation_camera_um",
               "deviation_encoder_um", "setup", "perpendicular_truth_um", "perpendicular_camera_um",
               "perpendicular_encoder_um", "camera_frames", "time_s")


#: the columns after :data:`CSV_COLUMNS` where an angle is on: the camera's and the true yaw over the
#: reading, the Abbe error (tool - camera's point, along and across the axis)
ANGLE_COLUMNS = ("yaw_camera_urad", "yaw_true_urad", "abbe_along_um", "abbe_across_um")


def _cells(values, scale) -> list[str]:
    return ["" if not np.isfinite(v) else f"{v * scale:.4f}" for v in values]


def write_csv(rows_by_setup: dict, path: Path, angles: bool = False) -> None:
    """``positioning.csv``: one row per set-up, axis, target and run (``rows_by_setup[setup][axis] = (plan, res)``);
    ``angles``: with :data:`ANGLE_COLUMNS` (an angle on)."""
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(CSV_COLUMNS + (ANGLE_COLUMNS if angles else ()))
        for setup, by_axis in rows_by_setup.items():
            for axis, (plan, res) in by_axis.items():
                rd = res["readings"]
                for k, ap in enumerate(plan.approaches()):
                    target = plan.targets_mm[ap.target]
                    dev = [(rd[inst][k, plan.index] - target * 1e-3) * 1e6 for inst in INSTRUMENTS]
                    perp = [(rd[inst][k, 1 - plan.index] - plan.other_mm * 1e-3) * 1e6 for inst in INSTRUMENTS]
                    w.writerow([axis, ap.run, ap.direction, f"{target:.3f}"]
                               + ["" if not np.isfinite(v) else f"{v:.4f}" for v in dev] + [setup]
                               + ["" if not np.isfinite(v) else f"{v:.4f}" for v in perp]
                               + [int(rd["frames"][k]), "" if not np.isfinite(rd["t_s"][k]) else f"{rd['t_s'][k]:.3f}"]
                               + (_cells((rd["theta_rad"][k], rd["true_theta_rad"][k]), 1e6)
                                  + _cells((rd["abbe_m"][k, plan.index], rd["abbe_m"][k, 1 - plan.index]), 1e6)
                                  if angles else []))
    tmp.replace(path)
