"""Position sensors: what the controller is told about where the tool is.

Every sensor shares one timing mechanism (:class:`~twin.sensing.timing.MeasurementSchedule`) and
differs only in how one frame is read:

- :class:`EncoderSensor`: the encoders + nominal kinematics, every cycle, no delay;
- :class:`EmulatedSensor`: the true tool position plus Gaussian noise of the camera
  path's measured accuracy, with the camera's delay and interval but no rendering;
- :class:`twin.sensing.camera_sensor.CameraSensor`: renders the LCD through the table camera and
  measures with OpenCV (the real path).

A plant passed to :meth:`Sensor.poll` needs ``true_position_m()`` and
``encoder_position_m()``.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from .timing import Measurement, MeasurementSchedule

__all__ = ["Sensor", "EncoderSensor", "EmulatedSensor", "CAMERA_ACCURACY_FILE", "camera_accuracy_um"]

CAMERA_ACCURACY_FILE = Path(__file__).resolve().parent / "camera_accuracy.json"


def camera_accuracy_um() -> float:
    """Per-axis 1-sigma accuracy of the rendered camera path, as last measured.

    Written by ``python -m twin.analyses.accuracy --write`` (a static grid with the
    rendered camera); the emulated sensor's default noise.  Falls back to 1 um if the
    file is absent (it is generated, not tracked).
    """
    try:
        return float(json.loads(CAMERA_ACCURACY_FILE.read_text())["per_axis_sigma_um"])
    except (OSError, KeyError, ValueError):
        return 1.0


class Sensor:
    """Base: reads frames on the schedule, averages, delays, and logs what it measured.

    ``log`` holds one row per measurement: capture cycle, release cycle, measured x, y,
    true x, y at capture (mean over the averaged frames), valid.
    """

    kind = "abstract"

    def __init__(self, schedule: MeasurementSchedule):
        self.schedule = schedule
        self.log: list[tuple] = []
        self._frames: list[tuple[np.ndarray, bool, np.ndarray]] = []
        self.frames = 0
        self.lost_frames = 0

    def reset(self) -> None:
        self.schedule.reset()
        self.log.clear()
        self._frames.clear()
        self.frames = 0
        self.lost_frames = 0

    def read_frame(self, k: int, plant, reference_m: np.ndarray) -> tuple[np.ndarray, bool]:
        """One frame's planar position (m, display frame) and whether it is valid."""
        raise NotImplementedError

    def poll(self, k: int, plant, reference_m: np.ndarray) -> list[Measurement]:
        """Capture if due, and return the measurements released at cycle k."""
        s = self.schedule
        if s.is_capture(k):
            pos, ok = self.read_frame(k, plant, reference_m)
            self._add_frame(k, pos, ok, plant.true_position_m())
        return s.release(k)

    def _add_frame(self, k: int, pos, ok: bool, truth) -> None:
        """Count the frame captured at cycle k (truth: the tool then) and submit the
        measurement it closes.  A sensor that measures its frames elsewhere calls it once
        per frame, in capture order, before the measurement's release cycle."""
        s = self.schedule
        self.frames += 1
        self.lost_frames += not ok
        self._frames.append((pos, ok, truth))
        if s.closes_measurement(k):
            if len(self._frames) == 1:  # the common case, without numpy reductions
                pos, ok, truth = self._frames[0]
                good = [pos] if ok else []
            else:
                good = [p for p, v, _ in self._frames if v]
                truth = np.mean([t for _, _, t in self._frames], axis=0)
                pos = np.mean(good, axis=0) if good else None
            if not good:
                pos = np.full(2, np.nan)
            s.submit(k, pos, bool(good))
            self.log.append((s.stamp_cycle(k), k + s.delay_cycles, *pos, *truth, bool(good)))
            self._frames.clear()

    def log_array(self) -> np.ndarray:
        return np.array(self.log, dtype=float).reshape(-1, 7)


class EncoderSensor(Sensor):
    """The classic path: encoder counts through the nominal kinematics, every cycle."""

    kind = "encoder"

    def __init__(self):
        super().__init__(MeasurementSchedule(1, 0, 1))

    def read_frame(self, k, plant, reference_m):
        return plant.encoder_position_m(), True

    def poll(self, k, plant, reference_m):
        # every cycle, no delay, no averaging: the schedule's bookkeeping would be pure cost
        self.frames += 1
        return [Measurement(k, k, plant.encoder_position_m())]


class EmulatedSensor(Sensor):
    """Truth + Gaussian noise with the camera's timing; no rendering (for fast sweeps).

    Parameters
    ----------
    schedule : MeasurementSchedule
    noise_m : float
        Per-axis 1-sigma noise; by default the camera path's measured accuracy.
    rng : numpy.random.Generator
    """

    kind = "emulated"

    def __init__(self, schedule: MeasurementSchedule, noise_m: float | None = None,
                 rng: np.random.Generator | None = None):
        super().__init__(schedule)
        self.noise_m = camera_accuracy_um() * 1e-6 if noise_m is None else float(noise_m)
        self.rng = rng or np.random.default_rng(0)

    def read_frame(self, k, plant, reference_m):
        return plant.true_position_m() + self.rng.normal(0.0, self.noise_m, 2), True
