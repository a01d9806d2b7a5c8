"""The table camera: offscreen rendering of the LCD and the image formation of a real sensor.

:class:`TableCamera` renders the MJCF camera ``table_camera`` (on the top carriage, looking
up at the LCD) through :class:`mujoco.Renderer` and turns the picture into what an 8-bit
monochrome industrial camera would deliver:

1. motion blur: the average of ``blur_subframes`` renders with the camera moved along its
   velocity over the exposure (centred on the capture instant, so the blurred centroid is
   the position at capture for a steady velocity);
2. defocus: a Gaussian blur of ``defocus_px`` (sigma, camera pixels);
3. radial lens distortion ``k1`` (normalised radius r = |pixel - centre| / focal length):
   the pixel seen at r_d in the image shows the ideal ray at r_d (1 + k1 r_d^2);
4. the sensor: shot noise (a rendered 255 is the full well, so the variance in grey
   levels is value * 255 / full_well) plus Gaussian read noise, both drawn as one
   Gaussian (Poisson is Gaussian to within 1 % above ~20 e-; one draw is half the cost),
   then quantised to 8 bits with clipping.

Offscreen back-ends: ``MUJOCO_GL=egl`` (the default when unset) or ``MUJOCO_GL=osmesa``.
A missing or broken back-end raises :class:`~twin.errors.BackendError` with one line
naming the apt packages.

The image convention: rows run down, columns right, pixel centres at integer coordinates;
the optical axis passes through ``principal_px = ((W - 1) / 2, (H - 1) / 2)``.
"""

from __future__ import annotations

import math
import os

import cv2
import mujoco
import numpy as np

from ..errors import BackendError

__all__ = ["TableCamera", "gl_backend", "make_renderer", "BACKEND_HINTS"]

#: the one-line fix for each back-end when it cannot start
BACKEND_HINTS = {
    "egl": "no EGL: install libegl1 libegl-mesa0 (or set MUJOCO_GL=osmesa with libosmesa6)",
    "osmesa": "no OSMesa: install libosmesa6 (or set MUJOCO_GL=egl with libegl1 libegl-mesa0)",
}


def gl_backend() -> str:
    """The offscreen back-end asked for: ``$MUJOCO_GL``, ``egl`` when unset."""
    return (os.environ.get("MUJOCO_GL", "").strip().lower()) or "egl"


def _use_backend(backend: str) -> None:
    """Make ``mujoco.Renderer`` use ``backend`` even if mujoco was imported before it was chosen.

    mujoco picks its GL context class when it is first imported (GLFW when MUJOCO_GL is
    unset, which cannot work headless); twin imports mujoco early (the table), so the
    class is swapped here for the one asked for.
    """
    from mujoco.rendering.classic import gl_context  # noqa: PLC0415

    if getattr(gl_context, "_MUJOCO_GL", None) == backend and hasattr(gl_context, "GLContext"):
        return
    try:
        if backend == "egl":
            from mujoco.egl import GLContext  # noqa: PLC0415
        else:
            from mujoco.osmesa import GLContext  # noqa: PLC0415
    except Exception as exc:  # ImportError, OSError from ctypes, PyOpenGL platform clash
        raise BackendError(f"{BACKEND_HINTS[backend]} [{_one_line(exc)}]") from None
    gl_context.GLContext = GLContext
    gl_context._MUJOCO_GL = backend


def _one_line(exc: BaseException) -> str:
    text = str(exc).strip().splitlines()
    return f"{type(exc).__name__}: {text[0] if text else ''}"[:160]


def make_renderer(model: mujoco.MjModel, height: int, width: int) -> mujoco.Renderer:
    """An offscreen :class:`mujoco.Renderer` on the back-end of :func:`gl_backend`.

    Raises
    ------
    BackendError
        The back-end is unknown, missing or broken (one line naming the apt package).
    """
    backend = gl_backend()
    if backend not in BACKEND_HINTS:
        raise BackendError(f"MUJOCO_GL={backend!r} cannot render offscreen: use MUJOCO_GL=egl "
                           "(libegl1 libegl-mesa0) or MUJOCO_GL=osmesa (libosmesa6)")
    if width > model.vis.global_.offwidth or height > model.vis.global_.offheight:
        raise ValueError(f"camera {width}x{height} is larger than the model's offscreen buffer "
                         f"{model.vis.global_.offwidth}x{model.vis.global_.offheight} (<visual><global offwidth offheight>)")
    _use_backend(backend)
    try:
        renderer = mujoco.Renderer(model, height, width)
    except Exception as exc:
        raise BackendError(f"{BACKEND_HINTS[backend]} [{_one_line(exc)}]") from None
    return renderer


class TableCamera:
    """The camera on the table: rendering plus optics and sensor effects.

    Parameters
    ----------
    model : mujoco.MjModel
    width, height : int
        Resolution in pixels.
    camera : str
        MJCF camera name.
    read_noise_dn : float
        Read noise, 1 sigma, grey levels.
    shot_noise : bool
    full_well_e : float
        Electrons at a rendered 255.
    exposure_s : float
        Exposure time (spans the motion-blur sub-frames).
    blur_subframes : int
        Renders averaged over the exposure; 1 = no motion blur.
    defocus_px : float
        Gaussian defocus sigma in pixels (0: sharp).
    distortion_k1 : float
        Radial distortion coefficient (0: an ideal pinhole).
    rng : numpy.random.Generator
        The noise stream.
    """

    def __init__(self, model: mujoco.MjModel, width: int = 640, height: int = 480,
                 camera: str = "table_camera", read_noise_dn: float = 2.0, shot_noise: bool = True,
                 full_well_e: float = 1e4, exposure_s: float = 1e-3, blur_subframes: int = 1,
                 defocus_px: float = 0.0, distortion_k1: float = 0.0,
                 rng: np.random.Generator | None = None):
        self.model = model
        self.width, self.height = int(width), int(height)
        self.cam_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, camera)
        if self.cam_id < 0:
            raise ValueError(f"the model has no camera {camera!r}")
        self.read_noise_dn = float(read_noise_dn)
        self.shot_noise = bool(shot_noise)
        self.full_well_e = float(full_well_e)
        self.exposure_s = float(exposure_s)
        self.blur_subframes = max(1, int(blur_subframes))
        self.defocus_px = float(defocus_px)
        self.distortion_k1 = float(distortion_k1)
        self.rng = rng if rng is not None else np.random.default_rng(0)
        fovy = math.radians(float(model.cam_fovy[self.cam_id]))
        #: focal length in pixels (square pixels: MuJoCo's fovy is the vertical field)
        self.focal_px = 0.5 * self.height / math.tan(0.5 * fovy)
        self.principal_px = np.array([(self.width - 1) / 2.0, (self.height - 1) / 2.0])
        self._maps = self._distortion_maps() if self.distortion_k1 else None
        self.renderer = make_renderer(model, self.height, self.width)
        self.renders = 0

    # -- plumbing -----------------------------------------------------------------------
    @property
    def context(self) -> mujoco.MjrContext:
        """The renderer's GL context (the Python Renderer has no public texture upload)."""
        return self.renderer._mjr_context

    def close(self) -> None:
        if self.renderer is not None:
            self.renderer.close()
            self.renderer = None

    def __del__(self):  # pragma: no cover - interpreter shutdown order is not ours
        try:
            self.close()
        except Exception:
            pass

    def _distortion_maps(self):
        c = self.principal_px
        u, v = np.meshgrid(np.arange(self.width, dtype=np.float64), np.arange(self.height, dtype=np.float64))
        du, dv = u - c[0], v - c[1]
        scale = 1.0 + self.distortion_k1 * (du * du + dv * dv) / self.focal_px ** 2
        return ((c[0] + du * scale).astype(np.float32), (c[1] + dv * scale).astype(np.float32))

    # -- images -------------------------------------------------------------------------
    def render_rgb(self, data: mujoco.MjData) -> np.ndarray:
        """One bare render of the scene (uint8 RGB): the benchmark's baseline."""
        self.renderer.update_scene(data, camera=self.cam_id)
        self.renders += 1
        return self.renderer.render()

    def _grey(self, data) -> np.ndarray:
        return cv2.cvtColor(self.render_rgb(data), cv2.COLOR_RGB2GRAY)

    def irradiance(self, data: mujoco.MjData, velocity_m_s=None) -> np.ndarray:
        """The noise-free image (float32 grey levels) after blur, defocus and distortion.

        Parameters
        ----------
        data : mujoco.MjData
            Kinematics must be current (``cam_xpos``); it is restored after the sub-frames.
        velocity_m_s : array_like, optional
            The camera's world velocity; with ``blur_subframes > 1`` the exposure is
            sampled along it.
        """
        n = self.blur_subframes
        if n == 1 or velocity_m_s is None or self.exposure_s <= 0:
            img = self._grey(data).astype(np.float32)
        else:
            v = np.zeros(3)
            v[: len(velocity_m_s)] = velocity_m_s
            home = data.cam_xpos[self.cam_id].copy()
            acc = np.zeros((self.height, self.width), np.float32)
            try:
                for i in range(n):
                    tau = ((i + 0.5) / n - 0.5) * self.exposure_s
                    data.cam_xpos[self.cam_id] = home + v * tau
                    acc += self._grey(data)
            finally:
                data.cam_xpos[self.cam_id] = home
            img = acc / n
        if self.defocus_px > 0:
            img = cv2.GaussianBlur(img, (0, 0), self.defocus_px)
        if self._maps is not None:
            img = cv2.remap(img, self._maps[0], self._maps[1], cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT)
        return img

    def expose(self, irradiance: np.ndarray) -> np.ndarray:
        """Sensor noise and 8-bit quantisation of a noise-free image."""
        img = np.array(irradiance, dtype=np.float32)          # a copy: the input is kept
        if self.read_noise_dn > 0 or self.shot_noise:
            # OpenCV's generator is ~5x faster than numpy's for a full frame; it is
            # re-seeded from our stream every frame, so runs stay reproducible
            cv2.setRNGSeed(int(self.rng.integers(2**31 - 1)))
            noise = np.empty_like(img)
            cv2.randn(noise, 0.0, 1.0)
            if self.shot_noise:
                sigma = cv2.sqrt(img * np.float32(255.0 / self.full_well_e) + np.float32(self.read_noise_dn ** 2))
                noise *= sigma
            else:
                noise *= np.float32(self.read_noise_dn)
            img += noise
        np.clip(img, 0.0, 255.0, out=img)
        img += 0.5                                            # round half up, then truncate
        return img.astype(np.uint8)

    def capture(self, data: mujoco.MjData, velocity_m_s=None) -> np.ndarray:
        """One camera frame: uint8, height x width."""
        return self.expose(self.irradiance(data, velocity_m_s))

    def field_of_view_m(self, distance_m: float) -> np.ndarray:
        """Width and height of the field seen at a distance (ideal pinhole)."""
        return np.array([self.width, self.height]) * distance_m / self.focal_px
