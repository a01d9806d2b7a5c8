"""Camera pixels -> display millimetres, calibrated with the display itself.

The LCD is the metrology reference: its pixel grid is known (0.264 mm pitch), so the
camera is calibrated by holding it still and stepping the target across the field by known
LCD pixels (a 7 x 5 raster at fractional pixel positions, so the sub-pixel drawing is
exercised too).  For every target position ``x_i`` (display frame, m) the detector gives a
pixel position ``u_i``; the model

    x_i = p + A d_i (1 + k1 |d_i|^2 / f^2),      d_i = u_i - c

is fitted by least squares: ``A`` (2 x 2: scale, rotation, shear and the mirror of a
camera looking up), ``k1`` radial distortion and ``p`` the camera's own position (a
nuisance here, and a check).  ``c`` is the principal point and ``f`` the focal length in
pixels, intrinsics of the camera; the principal point is the pixel that sees the tool
point (the optical centre *is* the tool point), so it must be known, not fitted.  The
fit is linear in (p, A) for a given k1, so k1 is found by a 1-D search (variable
projection).

Then, for a detection at pixel ``u``, :meth:`Calibration.offset_m` is the target minus the
tool point in the display frame: the error vector of Direct Position Sensing.

Calibrations are cached per camera configuration (memory, and JSON files under
``$TWIN_CACHE`` or ``~/.cache/twin``, like the identified model); the calibration's own
noise comes from a fixed seed of the configuration, so a cached and a fresh calibration
are the same numbers.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import asdict, dataclass, field

import mujoco
import numpy as np

from ..paths import atomic_write_text, cache_dir
from .camera import TableCamera, gl_backend
from .display import LCDDisplay
from .vision import TargetDetector

__all__ = ["Calibration", "calibrate", "calibration_key", "get_calibration", "CALIBRATION_VERSION"]

CALIBRATION_VERSION = 3
_MEMORY: dict[str, "Calibration"] = {}


@dataclass
class Calibration:
    """A fitted pixel -> display-frame mapping of one camera configuration.

    Attributes
    ----------
    key : str
        The configuration hash it belongs to.
    width, height : int
    principal_px : list of 2 floats
    focal_px : float
    a_m_per_px : 2x2 list
        Display-frame metres per pixel step along (u, v).
    k1 : float
        Fitted radial distortion (normalised radius).
    camera_position_m : list of 2 floats
        Where the fit puts the camera during calibration (a check, not used).
    residual_rms_m, residual_max_m : float
        Fit residuals.
    n_points : int
    target_area_px : float
        Mean half-maximum blob area of the target (the detector's size check).
    """

    key: str
    width: int
    height: int
    principal_px: list
    focal_px: float
    a_m_per_px: list
    k1: float
    camera_position_m: list
    residual_rms_m: float
    residual_max_m: float
    n_points: int
    target_area_px: float
    template: list | None = field(default=None, repr=False)
    template_center: list | None = None
    #: the star target (:mod:`twin.sensing.rotation`): its orientation in the image and the
    #: size of its harmonic with the camera at home (yaw zero), the mean of several frames
    star_orientation_rad: float | None = None
    star_amplitude: float | None = None

    @property
    def handedness(self) -> float:
        """sign(det A): -1 when the image is the display's mirror (a camera looking up)."""
        return float(np.sign(np.linalg.det(np.asarray(self.a_m_per_px))))

    def apply_template(self, detector: TargetDetector) -> None:
        """Give a template/phase detector the reference image taken during calibration."""
        if detector.method in ("template", "phase") and self.template is not None:
            detector.template = np.asarray(self.template, dtype=np.float32)
            detector.template_center = np.asarray(self.template_center, dtype=float)

    def offset_m(self, uv) -> np.ndarray:
        """Target minus tool point (display frame, m) for a detection at pixel ``uv``."""
        d = np.asarray(uv, dtype=float) - np.asarray(self.principal_px)
        r2 = (d[..., 0] ** 2 + d[..., 1] ** 2) / self.focal_px ** 2
        return (d * (1.0 + self.k1 * r2)[..., None]) @ np.asarray(self.a_m_per_px).T

    @property
    def scale_um_per_px(self) -> float:
        """Mean size of a camera pixel on the LCD."""
        return float(np.sqrt(abs(np.linalg.det(np.asarray(self.a_m_per_px)))) * 1e6)

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict) -> "Calibration":
        return cls(**d)


def _fit(points_m: np.ndarray, uv: np.ndarray, principal, focal_px):
    # only a new calibration fits: a cached one (and a render worker) never pays scipy.optimize
    from scipy.optimize import minimize_scalar  # noqa: PLC0415

    d = uv - np.asarray(principal)
    r2 = (d ** 2).sum(axis=1) / focal_px ** 2

    def solve(k1):
        g = d * (1.0 + k1 * r2)[:, None]
        design = np.column_stack([np.ones(len(g)), g])      # x = p + A g
        coef, *_ = np.linalg.lstsq(design, points_m, rcond=None)
        res = points_m - design @ coef
        return coef, res

    best = minimize_scalar(lambda k: float((solve(k)[1] ** 2).sum()), bounds=(-1.0, 1.0),
                           method="bounded", options={"xatol": 1e-10})
    k1 = float(best.x)
    coef, res = solve(k1)
    p = coef[0]
    a = coef[1:].T                                           # rows: display x, y
    return p, a, k1, res


def calibrate(display: LCDDisplay, camera: TableCamera, detector: TargetDetector,
              data: mujoco.MjData | None = None, grid=(7, 5), frames_per_pose: int = 2,
              fill: float = 0.8, rng: np.random.Generator | None = None, key: str = "") -> Calibration:
    """Fit the camera's pixel -> display mapping by stepping the target on the LCD.

    Parameters
    ----------
    display, camera, detector
        On the same model; the display's picture is changed (and left cleared).
    data : mujoco.MjData, optional
        The state to film from; by default a fresh one (the camera at its home pose).
    grid : (int, int)
        Target positions across x and y.
    frames_per_pose : int
        Frames averaged per position (the noise of the fit falls as 1/sqrt).
    fill : float
        Fraction of the usable field the raster spans.
    rng : numpy.random.Generator, optional
        The camera noise during calibration (the camera's own stream is restored after).

    Returns
    -------
    Calibration
    """
    model = camera.model
    if data is None:
        data = mujoco.MjData(model)
        mujoco.mj_forward(model, data)
    cam_xy = data.cam_xpos[camera.cam_id, :2].copy()
    # where to put the targets: the field from the intrinsics and the LCD's height above
    # the camera (known to the twin), less the target's own size and a margin
    distance = float(display._origin[2] - data.cam_xpos[camera.cam_id, 2])
    half_field = 0.5 * camera.field_of_view_m(distance)
    reach = (display.radius_px + 3.0) * display.pitch_m + detector.margin_px * distance / camera.focal_px
    half_span = fill * (half_field - reach)
    if np.any(half_span <= 0):
        raise ValueError("the target does not fit in the camera's field: make it smaller")
    # a raster in LCD pixels around the pixel under the camera, with fractional phases
    centre_px = display.display_to_pixel(cam_xy)
    steps = np.abs(np.linalg.inv(display.pixel_axes_m) @ half_span)
    gx = np.linspace(-steps[0], steps[0], grid[0])
    gy = np.linspace(-steps[1], steps[1], grid[1])
    saved_rng = camera.rng
    camera.rng = rng if rng is not None else np.random.default_rng(0)
    pts, uvs, areas = [], [], []
    template = template_center = None
    # the raster is the star's disc alone (its spokes would leave the field); the star's own
    # orientation is measured after it, at the field's centre
    shape = display.target
    display.target = "disc" if shape == "star" else shape
    try:
        if detector.method in ("template", "phase"):
            # the reference of template/phase matching: the target at the field centre,
            # taken first so the raster below is measured with the method itself
            display.show(cam_xy)
            display.sync(camera.context)
            detector.set_template(camera.irradiance(data))
            template = np.round(detector.template, 3).tolist()
            template_center = detector.template_center.tolist()
        for j, oy in enumerate(gy):
            for i, ox in enumerate(gx):
                phase = np.array([(i * 0.29 + j * 0.13) % 1.0, (j * 0.37 + i * 0.07) % 1.0])
                target_px = np.round(centre_px + np.array([ox, oy])) + phase
                pos = display.pixel_to_display(target_px)
                display.show(pos)
                display.sync(camera.context)
                dets = []
                clean = camera.irradiance(data)
                for _ in range(frames_per_pose):
                    det = detector.detect(camera.expose(clean))
                    if det.valid:
                        dets.append(det)
                if len(dets) == frames_per_pose:
                    pts.append(pos)
                    uvs.append(np.mean([d.uv for d in dets], axis=0))
                    areas.append(np.mean([d.area_px for d in dets]))
        display.target = shape
        star = _star_reference(display, camera, detector, data, cam_xy) if shape == "star" else (None, None)
    finally:
        display.target = shape
        camera.rng = saved_rng
        display.clear()
    if len(pts) < 10:
        raise ValueError(f"calibration: only {len(pts)} of {grid[0] * grid[1]} target positions were found")
    pts, uvs = np.array(pts), np.array(uvs)
    p, a, k1, res = _fit(pts, uvs, camera.principal_px, camera.focal_px)
    resn = np.linalg.norm(res, axis=1)
    return Calibration(
        key=key, width=camera.width, height=camera.height,
        principal_px=camera.principal_px.tolist(), focal_px=float(camera.focal_px),
        a_m_per_px=a.tolist(), k1=k1, camera_position_m=p.tolist(),
        residual_rms_m=float(np.sqrt(np.mean(resn ** 2))), residual_max_m=float(resn.max()),
        n_points=len(pts), target_area_px=float(np.mean(areas)),
        template=template, template_center=template_center,
        star_orientation_rad=star[0], star_amplitude=star[1],
    )


#: frames averaged for the star's reference orientation at each drawn phase (the mean's noise
#: is a yaw offset for good: 64 phases x 16 frames of ~9 urad, 0.3 urad)
STAR_REFERENCE_FRAMES = 16
#: the drawn star's sub-pixel phases, per axis, its reference orientation is the mean over.  An
#: 8-bit panel rounds the star drawn at each phase differently, and the rounding turns it by a
#: few urad that change erratically with the phase (the panel draws it at a new phase every
#: refresh, :data:`~twin.sensing.display.DITHER_PX`): one phase's turn would be a yaw offset
STAR_PHASES = 8


def _star_reference(display, camera, detector, data, cam_xy) -> tuple[float, float]:
    """(orientation rad, harmonic size) of the star at the field's centre (the camera at home:
    yaw zero by definition), the mean over the star drawn at :data:`STAR_PHASES`^2 sub-pixel
    phases, :data:`STAR_REFERENCE_FRAMES` frames each."""
    from .rotation import disc_window, wrap_sector  # noqa: PLC0415

    star = detector.star
    centre_px = np.floor(display.display_to_pixel(cam_xy))
    angles, sizes = [], []
    for i in range(STAR_PHASES):
        for j in range(STAR_PHASES):
            display.show(display.pixel_to_display(centre_px + np.array([i, j], dtype=float) / STAR_PHASES))
            display.sync(camera.context)
            clean = camera.irradiance(data)
            for _ in range(STAR_REFERENCE_FRAMES):
                frame = camera.expose(clean)
                x0, y0, x1, y1 = disc_window(frame.shape, camera.principal_px, detector.star_window_px)
                det = detector.detect(frame[y0:y1, x0:x1])
                if not det.valid:
                    raise ValueError(f"calibration: the star's disc was not found at the field's centre ({det.reason})")
                a, size = star.measure(frame.astype(np.float32), (det.u + x0, det.v + y0))
                angles.append(a)
                sizes.append(size)
    # within one sector about the first (a star near a sector's edge would wrap)
    angles = [angles[0] + wrap_sector(a - angles[0], star.spokes) for a in angles]
    return float(np.mean(angles)), float(np.mean(sizes))


def calibration_key(model: mujoco.MjModel, camera: TableCamera, display: LCDDisplay,
                    detector: TargetDetector, frames_per_pose: int = 2) -> str:
    """A hash of everything that changes the calibration of this camera set-up."""
    cid, tid = camera.cam_id, display.tex_id
    mat = int(model.geom_matid[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "lcd_screen")])
    parts = {
        "v": CALIBRATION_VERSION, "mujoco": mujoco.__version__, "gl": gl_backend(),
        "res": [camera.width, camera.height], "fovy": float(model.cam_fovy[cid]),
        "cam_pos": model.cam_pos[cid].tolist(), "cam_quat": model.cam_quat[cid].tolist(),
        "tex": [int(model.tex_width[tid]), int(model.tex_height[tid])],
        "lcd": [display._origin.tolist(), float(display.pitch_x_m)],
        "mat": model.mat_rgba[mat].tolist() + [float(model.mat_emission[mat])],
        "light": model.vis.headlight.ambient.tolist() + model.vis.headlight.diffuse.tolist(),
        "samples": int(model.vis.quality.offsamples),      # multisampling changes edge pixels
        "optics": [camera.defocus_px, camera.distortion_k1, camera.read_noise_dn, camera.shot_noise,
                   camera.full_well_e],
        "target": [display.target, display.radius_px], "margin": detector.margin_px,
        **({"star": [STAR_PHASES, STAR_REFERENCE_FRAMES]} if display.target == "star" else {}),
        "method": detector.method,
        "frames": frames_per_pose,
    }
    return hashlib.sha1(json.dumps(parts, sort_keys=True).encode()).hexdigest()[:16]


def get_calibration(display: LCDDisplay, camera: TableCamera, detector: TargetDetector,
                    use_disk: bool = True, frames_per_pose: int = 2) -> Calibration:
    """The calibration of this set-up: from memory, from disk, or made now (~1 s)."""
    key = calibration_key(camera.model, camera, display, detector, frames_per_pose)
    if key in _MEMORY:
        _MEMORY[key].apply_template(detector)
        return _MEMORY[key]
    path = cache_dir() / f"calibration-{key}.json"
    cal = None
    if use_disk and path.is_file():
        try:
            cal = Calibration.from_dict(json.loads(path.read_text()))
        except (OSError, ValueError, TypeError):
            cal = None  # a damaged cache file is simply remade
    if cal is None:
        seed = int(key[:8], 16)
        cal = calibrate(display, camera, detector, frames_per_pose=frames_per_pose,
                        rng=np.random.default_rng(seed), key=key)
        if use_disk:
            try:
                path.parent.mkdir(parents=True, exist_ok=True)
                atomic_write_text(path, json.dumps(cal.to_dict()))
            except OSError:
                pass  # a read-only home only costs a recalibration next time
    cal.apply_template(detector)
    _MEMORY[key] = cal
    return cal
