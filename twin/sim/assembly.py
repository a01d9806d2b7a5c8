"""Scenario -> the parts of one run: plant, sensor, controller, reference.

The only module that knows every kind of plant, sensor and controller; the loop gets
the assembled parts and never looks at the scenario's kinds.
"""

from __future__ import annotations

import json
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..control import EncoderReading, FeedbackController, HeldMeasurement, PILaw
from ..control.gate import fault_window
from ..errors import UsageError
from ..lti import EQ_5_1
from ..scenario import Scenario
from ..sensing.faults import SensorFaults
from ..sensing.sensors import EmulatedSensor, EncoderSensor, Sensor
from ..sensing.timing import MeasurementSchedule
from ..trajectories import Trajectory, make_trajectory
from .safety import check_envelope

__all__ = ["Parts", "assemble", "lookahead_cycles", "calibration_parts", "load_compensation", "open_loop_parts",
           "controller_context", "check_controller"]


@dataclass
class Parts:
    plant: object
    sensor: Sensor
    controller: object         # a twin.Controller: FeedbackController, FusionController, a plug-in's adapter
    trajectory: Trajectory
    reference: np.ndarray      # (n_cycles + lookahead + 1, 2) m
    model: object = None       # the Smith model, if any


def lookahead_cycles(s: Scenario) -> int:
    """How far past the run the reference must be known (interpolation looks ahead)."""
    return s.delay_cycles + 4 * s.interval + 2


def _rng(s: Scenario, stream: int) -> np.random.Generator:
    # independent, reproducible streams per purpose (noise, camera, ...)
    return np.random.default_rng([s.run.seed, stream])


def build_plant(s: Scenario):
    if s.plant.kind == "mujoco":
        from ..machine.drive import DriveParameters
        from ..machine.table import XYTable
        return XYTable(s.machine, s.control_period_s, encoder_lines=s.sensor.encoder_lines,
                       drive=DriveParameters.from_config(s.drive), axes=s.axes)
    from ..plants import TransferFunctionPlant  # noqa: PLC0415 - only when asked for
    return TransferFunctionPlant(EQ_5_1, dt=s.control_period_s)


def build_sensor(s: Scenario, trajectory: Trajectory, plant, releases: bool | None = None) -> Sensor:
    if s.sensor.kind == "encoder":
        # a PI on the encoders (with or without a compensation table) is handed the reading
        # of every cycle directly; only the predictors (and plug-ins) read the sensor's measurements
        return EncoderSensor(releases=s.controller.kind != "pi" if releases is None else releases)
    schedule = MeasurementSchedule(s.interval, s.delay_cycles, s.sensor.averaging)
    # the faults draw from their own stream: the frames' noise is the same with or without them
    faults = SensorFaults.from_config(s.sensor, s.control_period_s, _rng(s, 3))
    if s.sensor.kind == "emulated":
        noise = None if s.sensor.noise_um < 0 else s.sensor.noise_um * 1e-6
        return EmulatedSensor(schedule, noise, _rng(s, 1), faults, *_emulated_pose(s, plant))
    from ..sensing.camera_sensor import CameraSensor  # noqa: PLC0415 - pulls in rendering
    return CameraSensor.from_scenario(s, schedule, trajectory, plant, _rng(s, 2), faults)


def _emulated_pose(s: Scenario, plant) -> tuple:
    """(tool offset, angle noise) of an emulated camera on a table whose pose matters (a tool
    offset, an angle, a target that shows rotation); (None, None): the true tool point."""
    from ..sensing.display import ROTATION_TARGETS  # noqa: PLC0415
    from ..sensing.sensors import camera_angle_accuracy_urad  # noqa: PLC0415
    offset = np.asarray(s.machine.tool_offset_mm, dtype=float) * 1e-3
    rotation = s.sensor.target in ROTATION_TARGETS
    if not hasattr(plant, "view_point_m") or not (np.any(offset[:2]) or plant.has_angles or rotation):
        return None, None
    return offset, camera_angle_accuracy_urad() * 1e-6 if rotation else None


def build_model(s: Scenario):
    """The Smith predictor's model of one axis, in mm per V."""
    from ..lti import EQ_5_3
    choice = s.controller.model
    if choice == "auto":
        choice = "eq5.3" if s.plant.kind == "transfer-function" else "identified"
    if choice == "eq5.1":
        model = EQ_5_1.copy()
    elif choice == "eq5.3":
        model = EQ_5_3.copy()
    else:
        from .identification import identified_model  # noqa: PLC0415 - runs a sweep the first time
        model = identified_model(s, with_friction=choice == "identified")
    scale = s.controller.model_friction_scale
    if scale != 1.0:
        model = model.with_friction_scale(scale)    # the scenario refuses a scale on a linear model
    gain = s.controller.model_gain_scale
    # a model identified in another lubrication state (App. F): its speed per volt is off
    return model if gain == 1.0 else model.with_gain_scale(gain)


def build_estimator(s: Scenario, reference: np.ndarray):
    if s.controller.kind == "pi":
        if s.sensor.kind == "encoder":
            return EncoderReading(), None     # the same numbers as holding each cycle's measurement
        return HeldMeasurement(s.controller.innovation_gate_um * 1e-6, reference,
                               fault_window(s.interval, s.control_period_s)), None
    try:
        from ..control.smith import SmithPredictor  # noqa: PLC0415
    except ImportError as exc:  # pragma: no cover - until the predictors land
        raise UsageError(f"controller.kind = '{s.controller.kind}' is not available in this build: {exc}") from None
    model = build_model(s)
    return SmithPredictor.from_scenario(s, model, reference), model


#: notes on CNC files already shown by this process (a file read for every run says them once)
_NOTED: set = set()


def load_compensation(path: str):
    """The compensation table at ``path`` (``controller.compensation``); UsageError if unusable.

    ``compensation.json`` is the twin's own; a CNC's file (LinuxCNC ``.ini``, TwinCAT
    ``.lis``, plain ``.csv``: :mod:`twin.control.compensation_formats`) is read as that CNC
    reads it, and what the twin's table cannot hold of it is said once on stderr."""
    from ..control.compensation import CompensationTable  # noqa: PLC0415
    hint = "(write one with `twin calibrate SCENARIO --out DIR`)"
    if Path(path).suffix.lower() != ".json":
        from ..control.compensation_formats import read_table  # noqa: PLC0415
        try:
            table, notes = read_table(path)
        except OSError as exc:
            raise UsageError(f"controller.compensation = {path!r}: cannot read it ({exc.strerror}) {hint}") from None
        except (ValueError, KeyError) as exc:
            raise UsageError(f"controller.compensation = {path!r}: {exc} (or export one with `twin calibrate "
                             "SCENARIO --export linuxcnc,twincat,csv`)") from None
        for note in notes:
            if (path, note) not in _NOTED:
                _NOTED.add((path, note))
                print(f"twin: note: {note}", file=sys.stderr)
        return table
    try:
        data = json.loads(Path(path).read_text())
    except OSError as exc:
        raise UsageError(f"controller.compensation = {path!r}: cannot read it ({exc.strerror}) {hint}") from None
    except ValueError as exc:
        raise UsageError(f"controller.compensation = {path!r}: not JSON ({exc}) {hint}") from None
    try:
        return CompensationTable.from_dict(data)
    except ValueError as exc:
        raise UsageError(f"controller.compensation = {path!r}: {exc} {hint}") from None


def vision_sigma_m(s: Scenario) -> float:
    """1-sigma per axis of one vision measurement, as the fusion's filter takes it: the
    sensor's noise (emulated) or the camera path's measured accuracy, with a 0.1 um floor
    for what the map cannot hold."""
    from ..sensing.sensors import camera_accuracy_um  # noqa: PLC0415
    noise_um = s.sensor.noise_um if s.sensor.kind == "emulated" and s.sensor.noise_um >= 0 else camera_accuracy_um()
    return float(np.hypot(noise_um, 0.1)) * 1e-6


def fusion_knots(reference: np.ndarray, spacing_m: float):
    """The learned map's knots: over where the path goes, every ``spacing_m`` or finer on a
    small path (at least eight intervals over its longer side, no finer than 0.5 mm)."""
    from ..control.error_map import knots_over  # noqa: PLC0415
    extent = float(np.max(reference.max(axis=0) - reference.min(axis=0)))
    h = min(spacing_m, max(extent / 8.0, 0.5e-3))
    return [knots_over(float(reference[:, i].min()), float(reference[:, i].max()), h) for i in (0, 1)]


def residual_knots(reference: np.ndarray, spacing_m: float):
    """The residual surface's coarse grid: over where the path goes, every ``spacing_m`` or
    coarser (six intervals at most over the path's longer side: the surface is a few tenths
    of a micrometre, learned from the same frames as the tables); None for ``spacing_m`` 0."""
    from ..control.error_map import knots_over  # noqa: PLC0415
    if spacing_m <= 0:
        return None
    extent = float(np.max(reference.max(axis=0) - reference.min(axis=0)))
    h = max(spacing_m, extent / 6.0)
    return tuple(knots_over(float(reference[:, i].min()), float(reference[:, i].max()), h, 0.0) for i in (0, 1))


def build_pass_learning(s: Scenario, trajectory: Trajectory, model, pi: PILaw):
    """Learning from pass to pass (``controller.pass_learning``), or None (off, or one pass)."""
    from ..control.pass_learning import PassLearning, closed_loop_response  # noqa: PLC0415
    c = s.controller
    starts = trajectory.pass_starts_s(s.run.duration_s)
    if not c.pass_learning or len(starts) < 2:
        return None
    length = float(np.min(np.diff(starts)))
    loops = [closed_loop_response(model, kc, ki, s.control_period_s) for kc, ki in zip(pi.kc, pi.ki_dt)]
    gap = max(1.0, s.sensor.delay_ms * 1e-3 + 4 * s.interval * s.control_period_s)
    return PassLearning(starts, length, s.control_period_s, loops, c.pass_learning_gain, c.pass_learning_cutoff_hz,
                        max_gap_s=gap)


def build_fusion(s: Scenario, reference: np.ndarray, trajectory: Trajectory):
    """The fusion controller, or (``compensation`` on the encoder path) the same controller
    with a fixed table for its map and no live learning."""
    from ..control.error_map import ErrorMap  # noqa: PLC0415
    from ..control.fusion import FusionController, FusionPrior  # noqa: PLC0415
    from ..control.reversal import (ReversalCompensation, ReversalLearning, ReversalPlan,  # noqa: PLC0415
                                    drive_constants)
    from ..control.robust import RobustInnovations  # noqa: PLC0415
    c = s.controller
    dt = s.control_period_s
    table = load_compensation(c.compensation) if c.compensation else None
    live = c.kind == "fusion"
    lead = s.drive.lead_mm * 1e-3
    if live:
        error_map = ErrorMap(*fusion_knots(reference, c.map_spacing_mm * 1e-3), harmonics=c.cyclic_harmonics,
                             lead_m=lead, residual=residual_knots(reference, c.residual_spacing_mm * 1e-3))
        prior = (FusionPrior.given_table(error_map, table.parameters(error_map), table.measured_m,
                                         has_cyclic=table.harmonics > 0) if table is not None
                 else FusionPrior(error_map))
    else:
        error_map = table.error_map()
        prior = FusionPrior(error_map, table.parameters(error_map))
    model = build_model(s)
    gain, tau, coulomb, delay = drive_constants(model, dt)
    plan = ReversalPlan(reference, dt, c.traverse_ms * 1e-3)
    pi = PILaw([c.kc * 1e3 * g for g in c.axis_gain_scale], c.ti_s, dt, limit_v=s.drive.voltage_limit_v)
    passes = build_pass_learning(s, trajectory, model, pi)
    learning = (ReversalLearning(plan, c.reversal_learning_v_per_mm * 1e3)
                if c.reversal_compensation and c.reversal_learning_v_per_mm > 0 and passes is None else None)
    reversal = ReversalCompensation(plan, gain, tau, coulomb, delay,
                                    5e-6 if c.reversal_compensation else 0.05e-3, learning, c.reversal_compensation)
    gate = c.gate_sigma if c.innovation_gate_um > 0 else float("inf")   # innovation_gate_um = 0: every gate off
    robust = RobustInnovations(2, gate, misfit_cap_m=c.misfit_cap_um * 1e-6,
                               fault_frames=fault_window(s.interval, dt))
    controller = FusionController(pi, error_map, reversal, reference, dt, prior, vision_sigma_m(s),
                                  c.drift_um_per_sqrt_s * 1e-6, learn_from_vision=live,
                                  horizon_cycles=s.delay_cycles + 2 * s.interval, robust=robust,
                                  pass_learning=passes, play_spread=c.play_spread)
    return controller, model


def calibration_parts(s: Scenario) -> Parts:
    """A calibration pass: the scenario's vision records every frame while a PI closes the
    loop on the encoders alone (the machine as it is before any compensation)."""
    parts = assemble(s.replace(controller={"kind": "pi", "compensation": "", "path_prediction": "zoh",
                                           "corrector_gain": 0.0, "rotation": "ignore"}))
    parts.controller.estimator = EncoderReading()
    return parts


def controller_context(s: Scenario, reference: np.ndarray):
    """What a controller may know before the run (:class:`twin.ControllerContext`)."""
    from ..control.contract import ControllerContext  # noqa: PLC0415
    from ..sensing.sensors import camera_accuracy_um  # noqa: PLC0415
    vision = s.sensor.kind != "encoder"
    noise_um = (s.sensor.noise_um if s.sensor.kind == "emulated" and s.sensor.noise_um >= 0 else camera_accuracy_um())
    known = reference.view()
    known.flags.writeable = False                  # the loop's own reference, read-only
    return ControllerContext(
        control_period_s=s.control_period_s, n_cycles=s.n_cycles, reference_m=known,
        voltage_limit_v=s.drive.voltage_limit_v, delay_s=s.delay_cycles * s.control_period_s if vision else 0.0,
        delay_cycles=s.delay_cycles if vision else 0, interval_cycles=s.interval if vision else 1,
        vision_noise_m=noise_um * 1e-6 if vision else 0.0, sensor_kind=s.sensor.kind, seed=s.run.seed,
        _drive_model=lambda: build_model(s))


def check_controller(s: Scenario) -> None:
    """A plug-in controller (``controller.kind = "python"``) made and reset once, here, before
    any run: an entry that cannot be imported or a factory that fails is bad input (exit 2)
    before the work, not an error on a worker.  Other kinds: nothing to do."""
    if s.controller.kind != "python":
        return
    from .plugin import build_plugin  # noqa: PLC0415
    reference = make_trajectory(s.trajectory, seed=s.run.seed).sample(s.n_cycles, s.control_period_s,
                                                                      lookahead_cycles(s))
    build_plugin(s, controller_context(s, reference)).reset(reference[0])


def open_loop_parts(s: Scenario, releases: bool | None = None) -> Parts:
    """Plant, sensor and reference, no controller (yet); a reference outside the travel
    or the LCD is refused here, first.  ``releases``: whether an encoder sensor hands its
    readings on as measurements (default: as the scenario's controller needs)."""
    trajectory = make_trajectory(s.trajectory, seed=s.run.seed)
    reference = trajectory.sample(s.n_cycles, s.control_period_s, lookahead_cycles(s))
    check_envelope(s, reference)
    plant = build_plant(s)
    return Parts(plant, build_sensor(s, trajectory, plant, releases), None, trajectory, reference)


def with_tool_pose(s: Scenario, controller, reference: np.ndarray):
    """The controller with its tool point from the camera's pose, where ``controller.rotation``
    asks for (or ``auto`` finds) a rotation to turn the tool offset by: the fusion (and the
    encoder path with a table, the same controller) learns the yaw in its map
    (:meth:`~twin.control.fusion.FusionController.turn_tool`, a table's yaw its prior where it
    measured); any other controller is wrapped in
    :class:`~twin.control.tool_pose.ToolPoseCorrection`, which corrects the measurements with
    a yaw of the same kind, on the knots the fusion's map would have over this reference."""
    from ..sensing.display import ROTATION_TARGETS  # noqa: PLC0415
    offset = np.asarray(s.machine.tool_offset_mm, dtype=float) * 1e-3
    rotation = s.controller.rotation
    if rotation == "ignore" or not np.any(offset[:2]):
        return controller
    vision = s.sensor.kind != "encoder" and s.sensor.target in ROTATION_TARGETS
    table = load_compensation(s.controller.compensation) if s.controller.compensation else None
    table_yaw = table.yaw_rad if table is not None and table.yaw is not None else None
    fusion = hasattr(controller, "turn_tool")
    learns = vision and (not fusion or controller.learn)
    if not learns and table_yaw is None:
        if rotation == "measured":
            raise UsageError("controller.rotation = 'measured' needs a rotation: sensor.target = 'star' (a camera "
                             "or emulated sensor) for a controller that learns from vision, or a compensation table "
                             "measured with one (the encoder path learns nothing from vision)")
        return controller
    from ..control.tool_pose import ToolPoseCorrection, YawModel  # noqa: PLC0415
    from ..sensing.sensors import camera_angle_accuracy_urad  # noqa: PLC0415
    sigma = camera_angle_accuracy_urad() * 1e-6
    if fusion:
        yaw = YawModel(sigma, knots=controller.map.knots)
        if table_yaw is not None:
            # the table's yaw where it measured, as a pass of vision knows it: its value at the
            # middle to 1 urad, its slope along each axis to 5 urad per 100 mm (the ends of the
            # measured span; 200 frames of ~9 urad over a 20 mm circle)
            (x0, x1), (y0, y1) = table.measured_m
            xc, yc = 0.5 * (x0 + x1), 0.5 * (y0 + y1)
            at = [(xc, yc), (x0, yc), (x1, yc), (xc, y0), (xc, y1)]
            ends = [5e-5 * (x1 - x0) / np.sqrt(2.0)] * 2 + [5e-5 * (y1 - y0) / np.sqrt(2.0)] * 2
            if min(x1 - x0, y1 - y0) > 0.0:
                yaw.condition(at, [table_yaw(q) for q in at], [1e-6] + [max(e, 0.2e-6) for e in ends])
        controller.turn_tool(offset, yaw)
        return controller
    yaw = YawModel(sigma, knots=fusion_knots(reference, s.controller.map_spacing_mm * 1e-3)) if vision else None
    return ToolPoseCorrection(controller, offset, yaw, None if vision else table_yaw)


def assemble(s: Scenario) -> Parts:
    """The parts of a run; a reference outside the travel or the LCD is refused here, first."""
    if s.controller.compensation and s.controller.kind in ("smith", "modified-smith"):
        # a table is for the encoder path and the fusion's map; a Smith predictor closes its
        # loop on vision (it ran the compensated encoder loop under the Smith label before)
        raise UsageError(f"controller.compensation applies to controller.kind = 'pi' on the encoders or 'fusion', "
                         f"not to '{s.controller.kind}' (a Smith predictor closes its loop on vision): leave it '' "
                         "(twin compare's +compensation set-ups take it from the scenario)")
    parts = open_loop_parts(s)
    plant, sensor, trajectory, reference = parts.plant, parts.sensor, parts.trajectory, parts.reference
    if s.controller.kind == "python":
        from .plugin import build_plugin  # noqa: PLC0415
        parts.controller = build_plugin(s, controller_context(s, reference))
        return parts
    if s.controller.kind == "fusion" or s.controller.compensation:
        controller, model = build_fusion(s, reference, trajectory)
        return Parts(plant, sensor, with_tool_pose(s, controller, reference), trajectory, reference, model)
    estimator, model = build_estimator(s, reference)
    # one gain per axis: the scenario's Kc, times each axis' scale (a servo mismatch)
    kc = [s.controller.kc * 1e3 * g for g in s.controller.axis_gain_scale]
    pi = PILaw(kc, s.controller.ti_s, s.control_period_s, limit_v=s.drive.voltage_limit_v)
    ff = friction = 0.0
    if s.controller.feedforward or s.controller.friction_feedforward:
        # feedforward from what the controller knows of the drive: its model (the Smith
        # model, or the same identified model for PI)
        drive = model or build_model(s)
        if s.controller.feedforward:
            ff = 1.0 / (drive.velocity_gain() * 1e-3)   # mm/s per V -> V per m/s
        if s.controller.friction_feedforward:
            friction = getattr(drive, "coulomb_v", 0.0)
    controller = FeedbackController(pi, estimator, reference, s.control_period_s, ff, friction)
    return Parts(plant, sensor, with_tool_pose(s, controller, reference), trajectory, reference, model)
