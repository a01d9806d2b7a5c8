"""The runs of a positioning test, and each target read three ways.

One run per axis and controller set-up executes the whole test cycle
(:class:`~twin.analyses.positioning.plan.PositioningPlan`, a G-code program) on the
scenario's machine.  At every dwell the position is read over the dwell's last part (after
``settle_s``) by three instruments at once:

- **truth**: the twin's true tool point, averaged over the reading window: the laser
  interferometer's role (the reference instrument of the standard);
- **camera**: the direct-sensing vision, the mean of the frames captured in the window
  (their capture time, not their late release): the instrument under test;
- **encoder**: the encoders through the nominal kinematics, averaged over the window: what
  the control believes (its own servo error only).

A set-up that closes its loop on the encoders (``encoder-pi``, ``encoder-pi+compensation``)
has no vision of its own: the measuring vision (:func:`~twin.analyses.calibrate.measuring_sensor`:
the scenario's vision without its faults, else the rendered camera at 100 ms / 50 cycles)
is put beside it and records every frame without taking part in the loop.  A vision set-up
is read by its own vision.  The deviation is along the tested axis; the other axis's
deviation at the same readings (``perpendicular``) is kept as well: the camera sees the
straightness that an interferometer set up for positioning does not.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from ...errors import UsageError
from ...scenario import Scenario
from ..calibrate import measuring_sensor
from ..compare import TABLE_TO_MEASURE, setup_overrides
from .plan import PositioningPlan

__all__ = ["positioning_scenario", "instrument_scenario", "simulate_measured", "run_axis", "read_dwells",
           "dwell_segments", "poses_matter", "record_tool_minus_camera", "INSTRUMENTS"]

INSTRUMENTS = ("truth", "camera", "encoder")
#: the run's reference comes to rest at the target for at least this share of the dwell
_DWELL_SHARE = 0.8


def positioning_scenario(s: Scenario, setup: str, plan: PositioningPlan, program: Path) -> Scenario:
    """The scenario of one set-up running ``program`` (the plan's cycle) on ``s``'s machine."""
    from ...toolpath import load_toolpath  # noqa: PLC0415
    over = setup_overrides(setup, s)
    if over["controller"].get("compensation") == TABLE_TO_MEASURE:
        raise UsageError(f"set-up '{setup}' needs a compensation table here: give one with --set "
                         "controller.compensation='\"FILE\"' (compensation.json or a CNC file), or let "
                         "--compensate measure it")
    sc = s.replace(**over).replace(trajectory={"kind": "file", "path": str(program), "center_mm": [0.0, 0.0],
                                               "repeat": 1})
    duration = load_toolpath(sc.trajectory).duration_s + 0.5
    return sc.replace(run={"duration_s": duration, "warmup_s": 0.0})


def instrument_scenario(sc: Scenario, s: Scenario) -> Scenario:
    """The measuring vision beside a set-up that has none (module doc): ``sc`` with the
    sensor of ``s``'s measuring vision (for building that sensor only)."""
    return sc.replace(sensor=measuring_sensor(s), controller={"kind": "pi", "compensation": "", "path_prediction": "zoh",
                                                              "corrector_gain": 0.0})


def dwell_segments(reference_m: np.ndarray, min_cycles: int) -> list[tuple[int, int]]:
    """[start, end) cycle ranges over which the reference is at rest for ``min_cycles`` or more."""
    ref = np.asarray(reference_m, dtype=float)
    still = np.concatenate([[False], np.all(ref[1:] == ref[:-1], axis=1)])
    edges = np.flatnonzero(np.diff(np.concatenate([[0], still.astype(int), [0]])))
    out = []
    for a, b in zip(edges[::2], edges[1::2]):
        a = max(a - 1, 0)                     # the cycle that arrived belongs to the rest
        if b - a >= min_cycles:
            out.append((int(a), int(b)))
    return out


def read_dwells(r, plan: PositioningPlan, tool_minus_camera=None) -> dict:
    """The readings of one run: arrays over the plan's approaches (NaN where the run never got there).

    Returns ``{"t_s": (N,), "frames": (N,), "moving_m": (N,), "truth" | "camera" | "encoder": (N, 2)
    positions in m, "theta_rad", "true_theta_rad": (N,), "abbe_m": (N, 2)}``; ``moving_m`` is how
    far the tool moved along the axis during the reading (the standard reads an axis at rest;
    the encoder may hunt inside the play while the tool stands still, so it is the truth's, as
    an interferometer checks its reading).  ``theta_rad``: the camera's measured rotation, the
    mean over its frames in the window (NaN: a target that shows none), ``true_theta_rad`` the
    plant's over the same frames (over every frame where none measured it); ``abbe_m``: how
    far the tool point is from where it would be were nothing turned (the optical centre plus
    the nominal tool offset), over the same frames, from ``tool_minus_camera``
    (:func:`simulate_measured`'s record; NaN without one).
    """
    dt = r.scenario.control_period_s
    approaches = plan.approaches()
    n = len(approaches)
    out = {"t_s": np.full(n, np.nan), "frames": np.zeros(n, dtype=int), "moving_m": np.full(n, np.nan)}
    for name in INSTRUMENTS:
        out[name] = np.full((n, 2), np.nan)
    out["theta_rad"], out["true_theta_rad"] = np.full(n, np.nan), np.full(n, np.nan)
    out["abbe_m"] = np.full((n, 2), np.nan)
    poses = None if tool_minus_camera is None or not len(tool_minus_camera) else np.asarray(tool_minus_camera)
    segments = dwell_segments(r.reference_m, int(_DWELL_SHARE * plan.dwell_s / dt))
    read = max(1, int(round((plan.dwell_s - plan.settle_s) / dt)))
    log = r.measurements
    valid = log[:, 6] > 0.5 if log.size else np.zeros(0, dtype=bool)
    caps = log[valid, 0].astype(int) if log.size else np.zeros(0, dtype=int)
    measured = log[valid, 2:4] if log.size else np.zeros((0, 2))
    # a log without the rotation's columns (a stand-in's) measured none
    theta = log[valid, 7:9] if log.size and log.shape[1] >= 9 else np.full((len(measured), 2), np.nan)
    targets = plan.targets_mm * 1e-3
    k = 0
    for a, b in segments:
        if k == n:
            break
        expected = np.array(plan.home_mm, dtype=float) * 1e-3
        expected[plan.index] = targets[approaches[k].target]
        if not np.allclose(r.reference_m[a + 1], expected, atol=1e-9, rtol=0.0):
            continue                          # a rest that is not the next reading (the end of the program)
        k += 1
        if b < a + read:
            continue
        w0, i = b - read, k - 1
        out["t_s"][i] = b * dt
        out["truth"][i] = r.true_m[w0:b].mean(axis=0)
        out["encoder"][i] = r.encoder_m[w0:b].mean(axis=0)
        out["moving_m"][i] = np.ptp(r.true_m[w0:b, plan.index])     # at rest? (an interferometer's stability check)
        in_window = (caps >= w0) & (caps < b)
        out["frames"][i] = int(in_window.sum())
        if in_window.any():
            out["camera"][i] = measured[in_window].mean(axis=0)
            seen = theta[in_window]
            measured_theta = np.isfinite(seen[:, 0])
            if measured_theta.any():                    # the true rotation over the frames that measured it
                out["theta_rad"][i] = float(seen[measured_theta, 0].mean())
                out["true_theta_rad"][i] = float(seen[measured_theta, 1].mean())
            elif np.isfinite(seen[:, 1]).any():          # a target that shows none: the truth over every frame
                out["true_theta_rad"][i] = float(np.nanmean(seen[:, 1]))
        if poses is not None:
            at = (poses[:, 0] >= w0) & (poses[:, 0] < b)
            if at.any():
                out["abbe_m"][i] = poses[at, 1:3].mean(axis=0) - _offset_m(r.scenario)[:2]
    return out


def _offset_m(s: Scenario) -> np.ndarray:
    """The tool offset from the optical centre, [dx, dy, dz] in m (``machine.tool_offset_mm``)."""
    return np.asarray(s.machine.tool_offset_mm, dtype=float) * 1e-3


def poses_matter(s: Scenario) -> bool:
    """Whether the tool point is not simply the optical centre: a tool offset or an angle on."""
    from ...machine.as_built import has_angles  # noqa: PLC0415
    return bool(np.any(s.machine.tool_offset_mm)) or has_angles(s.machine)


def record_tool_minus_camera(sensor, rows: list) -> None:
    """Have ``sensor`` note, at each capture, the true tool point less the true optical centre
    (``(capture cycle, dx, dy)`` appended to ``rows``), read from the plant as it captures: the
    Abbe error the camera's point misses, judged by the model, not by a formula."""
    poll, schedule = sensor.poll, sensor.schedule

    def noted(k, plant, reference_m):
        if schedule.is_capture(k):
            rows.append((k, *(plant.true_position_m() - plant.camera_position_m())))
        return poll(k, plant, reference_m)

    sensor.poll = noted


def simulate_measured(sc: Scenario, instrument: Scenario | None, make_progress=None, tool_minus_camera=None):
    """Run ``sc`` with the measuring vision of ``instrument`` beside it (None: its own sensor);
    the RunResult.  ``make_progress``: None or a callable making a ``simulate`` progress callback;
    ``tool_minus_camera``: a list the sensor fills at its captures (:func:`record_tool_minus_camera`)."""
    from ...sim.assembly import assemble, build_sensor  # noqa: PLC0415
    from ...sim.loop import simulate  # noqa: PLC0415
    from ...sim.safety import check_envelope  # noqa: PLC0415
    parts = assemble(sc)
    if instrument is not None:
        check_envelope(instrument, parts.reference)          # the camera must see the target all along
        parts.sensor = build_sensor(instrument, parts.trajectory, parts.plant)
    if tool_minus_camera is not None and hasattr(parts.plant, "camera_position_m"):
        record_tool_minus_camera(parts.sensor, tool_minus_camera)
    try:
        return simulate(sc, progress=make_progress() if make_progress else None, parts=parts)
    finally:
        if hasattr(parts.sensor, "close"):
            parts.sensor.close()


def run_axis(task) -> dict:
    """One set-up's test on one axis (a picklable task for :class:`~twin.analyses.engine.Pool`).

    ``task`` = ``(setup, plan, scenario, instrument, make_progress)``: ``instrument`` the
    scenario of the measuring vision (None: the set-up's own vision reads), ``make_progress``
    None or a callable making a ``simulate`` progress callback.  Returns the readings
    (:func:`read_dwells`), the run's status, simulated and wall seconds.
    """
    setup, plan, sc, instrument, make_progress = task
    program = Path(sc.trajectory.path)
    if not program.is_file():                 # a worker elsewhere (a Dask cluster): the same program
        plan.write_program(program.parent)
    t0 = time.perf_counter()
    poses = [] if poses_matter(sc) else None
    r = simulate_measured(sc, instrument, make_progress, poses)
    readings = read_dwells(r, plan, poses)
    return {"setup": setup, "axis": plan.axis, "status": r.status, "stop_reason": r.stop_reason,
            "readings": readings, "simulated_s": float(r.t_s[-1] + sc.control_period_s) if r.n else 0.0,
            "wall_s": time.perf_counter() - t0, "loop_wall_s": r.wall_time_s,
            "vision": "rendered camera" if (instrument or sc).sensor.kind == "camera" else (instrument or sc).sensor.kind}
