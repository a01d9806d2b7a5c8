"""The direct position sensor: LCD target -> table camera -> OpenCV -> planar position.

One frame of :class:`CameraSensor`, at control cycle k (time t = k T):

1. the LCD shows the target at the reference it latched at its last refresh before t;
2. its texture is uploaded to the camera's GL context if the picture changed;
3. the camera renders the LCD from the tool point (with blur, noise, ...);
4. the detector finds the target's pixel; the calibration turns it into the error vector
   e = target - tool point, in the display frame;
5. the measured planar position at capture is ``shown - e``.

The timing (interval, delay, averaging, capture stamps) is the shared
:class:`~twin.sensing.timing.MeasurementSchedule` of :class:`~twin.sensing.sensors.Sensor`.

For a recorder: :attr:`CameraSensor.last_frame` (a downsampled uint8 frame),
:attr:`CameraSensor.last_detection` ((u, v) in that downsampled frame's pixels, or None),
:attr:`CameraSensor.last_shown_m`, and :attr:`CameraSensor.frames_for_recording`, a bounded
list of ``(capture_cycle, small_image, detection_or_None)`` kept every
``record_every``-th frame.
"""

from __future__ import annotations

from collections import deque

import cv2
import mujoco
import numpy as np

from .calibration import Calibration, get_calibration
from .camera import TableCamera
from .display import LCDDisplay
from .sensors import Sensor
from .timing import MeasurementSchedule
from .vision import TargetDetector

__all__ = ["CameraSensor", "build_camera_parts"]


def build_camera_parts(model: mujoco.MjModel, sensor_cfg, rng: np.random.Generator | None = None,
                       method: str = "moments"):
    """(display, camera, detector, calibration) for a model and a ``[sensor]`` config.

    Parameters
    ----------
    model : mujoco.MjModel
    sensor_cfg : twin.scenario.SensorConfig
    rng : numpy.random.Generator, optional
        The camera's noise stream.
    method : str
        Vision method (see :mod:`twin.sensing.vision`).
    """
    c = sensor_cfg
    display = LCDDisplay(model, target=c.target, target_radius_px=c.target_radius_px,
                         refresh_hz=c.display_refresh_hz)
    camera = TableCamera(model, c.camera_width_px, c.camera_height_px, read_noise_dn=c.read_noise_dn,
                         shot_noise=c.shot_noise, full_well_e=c.full_well_e, exposure_s=c.exposure_ms * 1e-3,
                         blur_subframes=c.blur_subframes, defocus_px=c.defocus_px,
                         distortion_k1=c.distortion_k1, rng=rng)
    # the window margin must hold the anti-aliased edge and the texture interpolation
    # (~2.6 LCD pixels beyond the half-maximum edge, at this camera's magnification) and
    # the optics' blur (3 sigma of defocus); intensity cut off by the window biases the
    # centroid
    home = mujoco.MjData(model)
    mujoco.mj_forward(model, home)
    distance = float(display._origin[2] - home.cam_xpos[camera.cam_id, 2])
    lcd_px = display.pitch_m * camera.focal_px / distance
    detector = TargetDetector(method=method, margin_px=int(np.ceil(2.6 * lcd_px + 3 * c.defocus_px + 2)))
    cal = get_calibration(display, camera, detector)
    detector.expected_area_px = cal.target_area_px
    return display, camera, detector, cal


class CameraSensor(Sensor):
    """Position measured by filming the LCD target from the table.

    Parameters
    ----------
    schedule : MeasurementSchedule
    display : LCDDisplay
    camera : TableCamera
    detector : TargetDetector
    calibration : Calibration
    control_period_s : float
    trajectory : callable, optional
        ``r(t)``: what the display latches at its refresh instants; None: the reference
        handed to :meth:`read_frame` is shown at once.
    record_every : int
        Keep every N-th frame in :attr:`frames_for_recording`.
    record_max : int
        At most this many kept frames (the oldest are dropped).
    record_scale : int
        Downsampling of the kept frames.
    faults : twin.sensing.faults.SensorFaults, optional
        Vision faults, applied by :meth:`Sensor.poll` as for every sensor.
    """

    kind = "camera"

    def __init__(self, schedule: MeasurementSchedule, display: LCDDisplay, camera: TableCamera,
                 detector: TargetDetector, calibration: Calibration, control_period_s: float,
                 trajectory=None, record_every: int = 5, record_max: int = 400, record_scale: int = 4,
                 faults=None):
        super().__init__(schedule, faults)
        self.display = display
        self.camera = camera
        self.detector = detector
        self.calibration = calibration
        self.dt = float(control_period_s)
        self.trajectory = trajectory
        self.record_every = max(1, int(record_every))
        self.record_scale = max(1, int(record_scale))
        self.frames_for_recording: deque = deque(maxlen=int(record_max))
        self.last_frame: np.ndarray | None = None
        self.last_detection: tuple[float, float] | None = None
        self.last_full_detection = None
        self.last_shown_m: np.ndarray | None = None
        self.last_error_m: np.ndarray | None = None
        self._tool = mujoco.mj_name2id(camera.model, mujoco.mjtObj.mjOBJ_SITE, "tool")
        self._vel = np.zeros(6)

    @classmethod
    def from_scenario(cls, s, schedule: MeasurementSchedule, trajectory, plant,
                      rng: np.random.Generator, faults=None) -> "CameraSensor":
        """Build on a :class:`~twin.machine.table.XYTable` from the scenario's ``[sensor]`` keys."""
        display, camera, detector, cal = build_camera_parts(plant.model, s.sensor, rng)
        return cls(schedule, display, camera, detector, cal, s.control_period_s, trajectory, faults=faults)

    def reset(self) -> None:
        super().reset()
        self.display.clear()
        self.frames_for_recording.clear()
        self.last_frame = self.last_detection = self.last_full_detection = None
        self.last_shown_m = self.last_error_m = None

    def close(self) -> None:
        """Free the GL context."""
        self.camera.close()

    # -- one frame ----------------------------------------------------------------------
    def tool_velocity_m_s(self, data: mujoco.MjData) -> np.ndarray:
        """World linear velocity of the tool point (for motion blur)."""
        mujoco.mj_objectVelocity(self.camera.model, data, mujoco.mjtObj.mjOBJ_SITE, self._tool, self._vel, 0)
        return self._vel[3:].copy()

    def measure(self, data: mujoco.MjData, t_s: float, commanded):
        """Show, render, detect at time t.  Returns (position m, valid, frame, detection)."""
        shown = self.display.update(t_s, commanded)
        self.display.sync(self.camera.context)
        # cameras are placed by mj_camlight, not mj_kinematics: after XYTable.step the
        # camera pose would be one physics substep old (a 0.5 ms lag: 17 um at 33 mm/s)
        mujoco.mj_camlight(self.camera.model, data)
        vel = self.tool_velocity_m_s(data) if self.camera.blur_subframes > 1 else None
        frame = self.camera.capture(data, vel)
        det = self.detector.detect(frame)
        self.last_shown_m = shown
        if not det.valid:
            self.last_error_m = None
            return np.full(2, np.nan), False, frame, det
        e = self.calibration.offset_m(det.uv)
        self.last_error_m = e
        return shown - e, True, frame, det

    def read_frame(self, k: int, plant, reference_m: np.ndarray) -> tuple[np.ndarray, bool]:
        commanded = self.trajectory if self.trajectory is not None else reference_m
        pos, ok, frame, det = self.measure(plant.data, k * self.dt, commanded)
        self._keep_for_recording(k, frame, det)
        return pos, ok

    def _keep_for_recording(self, k, frame, det):
        s = self.record_scale
        small = cv2.resize(frame, (frame.shape[1] // s, frame.shape[0] // s), interpolation=cv2.INTER_AREA)
        self.last_frame = small
        self.last_full_detection = det
        # the detection in the small frame's pixel coordinates (centres at integers)
        self.last_detection = ((det.u + 0.5) / s - 0.5, (det.v + 0.5) / s - 0.5) if det.valid else None
        if self.frames % self.record_every == 0:
            self.frames_for_recording.append((int(k), small, self.last_detection))

    @property
    def image_centre_small(self) -> tuple[float, float]:
        """The optical centre (the tool point) in :attr:`last_frame` pixels."""
        c = self.camera.principal_px
        s = self.record_scale
        return ((c[0] + 0.5) / s - 0.5, (c[1] + 0.5) / s - 0.5)
