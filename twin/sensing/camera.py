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

Readout: the frame is rendered through the camera's own GL context into a buffer kept from
frame to frame, turned grey and flipped to image rows (the same pixels as
``mujoco.Renderer.render()``, without its copies).  With a **region of interest**
(``roi_px``, as industrial cameras read out a window) only a ``roi_px`` square of the sensor
is rendered: a second context whose offscreen buffer is the window's size renders the full
sensor's viewport shifted so the window falls on the buffer, so the projection, the pixel
pitch and the pixels are those of the full frame (a test compares them) while the
rasteriser only works on the window.  The noise is drawn for the window's pixels only, with
the same statistics.

Offscreen back-ends: ``MUJOCO_GL=egl`` (the default when unset) or ``MUJOCO_GL=osmesa``.
A missing or broken back-end raises :class:`~twin.errors.BackendError` with one line
naming the apt packages.

The image convention: rows run down, columns right, pixel centres at integer coordinates;
the optical axis passes through ``principal_px = ((W - 1) / 2, (H - 1) / 2)``.
"""

from __future__ import annotations

import contextlib
import math
import os
from concurrent.futures import Future, ThreadPoolExecutor
from typing import NamedTuple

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


class _NoiseAhead(NamedTuple):
    """A frame's unit noise being drawn ahead on the helper thread."""
    stream: np.random.Generator    # the noise stream its seed came from
    seed: int
    shape: tuple
    slot: int                      # its buffer (0 or 1, in turn)
    future: Future


_NOISE_THREAD = None
#: the noise buffer of frames whose noise is drawn when they are exposed (not ahead)
INLINE_SLOT = 2


def _noise_thread():
    """The one helper thread that draws frame noise beside the rendering."""
    global _NOISE_THREAD
    if _NOISE_THREAD is None:
        _NOISE_THREAD = ThreadPoolExecutor(1, thread_name_prefix="twin-frame-noise")
    return _NOISE_THREAD


@contextlib.contextmanager
def _offscreen_size(model: mujoco.MjModel, width: int, height: int):
    """The model's offscreen buffer size set to ``width x height`` while a context is made."""
    g = model.vis.global_
    saved = g.offwidth, g.offheight
    g.offwidth, g.offheight = int(width), int(height)
    try:
        yield
    finally:
        g.offwidth, g.offheight = saved


class _Readout:
    """One GL context that renders a window of the sensor (at most its buffer's size)."""

    def __init__(self, model: mujoco.MjModel, width: int, height: int, sensor_size: tuple[int, int]):
        self.width, self.height = int(width), int(height)
        self.sensor_w, self.sensor_h = sensor_size
        if (self.width, self.height) == sensor_size:
            self.renderer = make_renderer(model, self.height, self.width)
        else:
            # a buffer the window's size: the rasteriser works on nothing outside it
            with _offscreen_size(model, self.width, self.height):
                self.renderer = make_renderer(model, self.height, self.width)
        self._rgb = {}

    @property
    def context(self) -> mujoco.MjrContext:
        """Its MjrContext, made current (a texture upload goes to the current context)."""
        self.renderer._gl_context.make_current()
        return self.renderer._mjr_context

    def grey(self, data: mujoco.MjData, cam_id: int, x0: int, y0: int, w: int, h: int) -> np.ndarray:
        """uint8 (h, w): sensor pixels x0:x0+w, y0:y0+h (rows down) of the full sensor's view."""
        r = self.renderer
        r.update_scene(data, camera=cam_id)
        ctx = self.context
        # GL's rows run up: the window's bottom edge sits at sensor_h - (y0 + h)
        mujoco.mjr_render(mujoco.MjrRect(-x0, -(self.sensor_h - y0 - h), self.sensor_w, self.sensor_h), r.scene, ctx)
        rgb = self._rgb.get((h, w))
        if rgb is None:
            rgb = self._rgb[(h, w)] = np.empty((h, w, 3), np.uint8)
        mujoco.mjr_readPixels(rgb, None, mujoco.MjrRect(0, 0, w, h), ctx)
        # grey first, then flip: a third of the bytes to move, the same pixels
        return cv2.flip(cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY), 0)

    def close(self) -> None:
        if self.renderer is not None:
            self.renderer.close()
            self.renderer = None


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
    roi_px : int
        Side of the region-of-interest window read out (0: the full frame); see
        :meth:`window_at`.
    """

    def __init__(self, model: mujoco.MjModel, width: int = 640, height: int = 480,
                 camera: str = "table_camera", read_noise_dn: float = 2.0, shot_noise: bool = True,
                 full_well_e: float = 1e4, exposure_s: float = 1e-3, blur_subframes: int = 1,
                 defocus_px: float = 0.0, distortion_k1: float = 0.0,
                 rng: np.random.Generator | None = None, roi_px: int = 0):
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
        self.full_window = (0, 0, self.width, self.height)
        self._full = _Readout(model, self.width, self.height, (self.width, self.height))
        self.renderer = self._full.renderer
        # what a window must render around itself so blur and distortion see real pixels
        shift = 0.0 if self._maps is None else float(np.max(np.hypot(
            self._maps[0] - np.arange(self.width), self._maps[1] - np.arange(self.height)[:, None])))
        self._pad = int(math.ceil(shift + 4.0 * self.defocus_px)) + (2 if shift or self.defocus_px else 0)
        roi = int(roi_px)
        self.roi_size = None if roi <= 0 or (roi >= self.width and roi >= self.height) else (
            min(roi, self.width), min(roi, self.height))
        self._roi = None
        if self.roi_size is not None:
            w, h = self.roi_size
            self._roi = _Readout(model, min(w + 2 * self._pad, self.width), min(h + 2 * self._pad, self.height),
                                 (self.width, self.height))
        self._noise = {}           # unit-noise buffers by (frame shape, slot), reused frame to frame
        self._ahead: _NoiseAhead | None = None      # the next frame's noise, being drawn
        self._slot = 0
        self._shot_lut = None
        self.renders = 0

    # -- plumbing -----------------------------------------------------------------------
    @property
    def context(self) -> mujoco.MjrContext:
        """The full frame's GL context, made current (the Python Renderer has no public
        texture upload; an upload goes to the current context)."""
        return self._full.context

    def context_for(self, window=None) -> mujoco.MjrContext:
        """The GL context, made current, that renders ``window`` (None: the full frame)."""
        return self._readout(window).context

    def _readout(self, window) -> _Readout:
        return self._full if window is None or tuple(window) == self.full_window or self._roi is None else self._roi

    def close(self) -> None:
        for r in (self._roi, self._full):
            if r is not None:
                r.close()
        self._roi = None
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

    def window_at(self, uv) -> tuple[int, int, int, int]:
        """The region of interest ``(x0, y0, w, h)`` centred on pixel ``uv`` (column, row),
        kept on the sensor; its origin on the detector's 4-pixel coarse grid.  The full
        frame when the camera has no region of interest."""
        if self.roi_size is None:
            return self.full_window
        w, h = self.roi_size
        x0 = int(round((float(uv[0]) - 0.5 * (w - 1)) / 4.0)) * 4
        y0 = int(round((float(uv[1]) - 0.5 * (h - 1)) / 4.0)) * 4
        return (min(max(x0, 0), self.width - w), min(max(y0, 0), self.height - h), w, h)

    def _raw(self, data: mujoco.MjData, velocity_m_s=None, window=None) -> np.ndarray:
        """The noise-free picture of ``window``: the uint8 render itself when there are no
        optics, else float32 after blur, defocus and distortion."""
        x0, y0, w, h = window or self.full_window
        readout = self._readout(window)
        # the rendered area: the window, widened for blur and distortion, on the sensor
        rx0, ry0 = max(x0 - self._pad, 0), max(y0 - self._pad, 0)
        rw, rh = min(x0 + w + self._pad, self.width) - rx0, min(y0 + h + self._pad, self.height) - ry0
        n = self.blur_subframes
        if n == 1 or velocity_m_s is None or self.exposure_s <= 0:
            self.renders += 1
            img = readout.grey(data, self.cam_id, rx0, ry0, rw, rh)
        else:
            v = np.zeros(3)
            v[: len(velocity_m_s)] = velocity_m_s
            home = data.cam_xpos[self.cam_id].copy()
            acc = np.zeros((rh, rw), np.float32)
            try:
                for i in range(n):
                    tau = ((i + 0.5) / n - 0.5) * self.exposure_s
                    data.cam_xpos[self.cam_id] = home + v * tau
                    self.renders += 1
                    acc += readout.grey(data, self.cam_id, rx0, ry0, rw, rh)
            finally:
                data.cam_xpos[self.cam_id] = home
            img = acc / n
        if self.defocus_px > 0:
            img = cv2.GaussianBlur(img.astype(np.float32, copy=False), (0, 0), self.defocus_px)
        if self._maps is not None:
            mx, my = self._maps
            if (rx0, ry0, rw, rh) != self.full_window:
                mx, my = mx[y0:y0 + h, x0:x0 + w] - np.float32(rx0), my[y0:y0 + h, x0:x0 + w] - np.float32(ry0)
            img = cv2.remap(img.astype(np.float32, copy=False), mx, my, cv2.INTER_LINEAR,
                            borderMode=cv2.BORDER_CONSTANT)
        elif (rx0, ry0, rw, rh) != (x0, y0, w, h):
            img = img[y0 - ry0: y0 - ry0 + h, x0 - rx0: x0 - rx0 + w]
        return img

    def irradiance(self, data: mujoco.MjData, velocity_m_s=None, window=None) -> np.ndarray:
        """The noise-free image (float32 grey levels) after blur, defocus and distortion.

        Parameters
        ----------
        data : mujoco.MjData
            Kinematics must be current (``cam_xpos``); it is restored after the sub-frames.
        velocity_m_s : array_like, optional
            The camera's world velocity; with ``blur_subframes > 1`` the exposure is
            sampled along it.
        window : tuple, optional
            ``(x0, y0, w, h)`` of a region of interest (:meth:`window_at`); None: the full frame.
        """
        return self._raw(data, velocity_m_s, window).astype(np.float32)

    def expose(self, irradiance: np.ndarray) -> np.ndarray:
        """Sensor noise and 8-bit quantisation of a noise-free image."""
        img = np.array(irradiance, dtype=np.float32)          # a copy: the input is kept
        return self._expose(img, self._draw_noise(self._next_seed(), img.shape, INLINE_SLOT))

    @property
    def noisy(self) -> bool:
        """Whether the sensor adds noise (read noise or shot noise)."""
        return self.read_noise_dn > 0 or self.shot_noise

    def _next_seed(self) -> int | None:
        """This frame's noise seed from the camera's stream (None: a noiseless sensor).

        The seed of noise drawn ahead (:meth:`_draw_ahead`) comes first: whoever takes the
        next seed takes the seeds in the stream's order."""
        if self._has_ahead():
            ahead, self._ahead = self._ahead, None
            ahead.future.result()            # its buffer is not written behind anyone's back
            return ahead.seed
        if self.noisy:
            return int(self.rng.integers(2**31 - 1))
        return None

    def _draw_noise(self, seed: int | None, shape, slot: int = INLINE_SLOT) -> np.ndarray | None:
        """Unit Gaussian noise for a frame of ``shape``, from ``seed`` (into buffer ``slot``:
        0 and 1 take turns for the noise drawn ahead, :data:`INLINE_SLOT` is for noise drawn
        where it is needed, which must not overwrite noise waiting for its frame)."""
        if seed is None:
            return None
        # OpenCV's generator is ~5x faster than numpy's for a full frame; it is re-seeded
        # from our stream every frame, so runs stay reproducible (the seed is per thread)
        buf = self._noise.get((shape, slot))
        if buf is None:
            buf = self._noise[(shape, slot)] = np.empty(shape, np.float32)
        cv2.setRNGSeed(seed)
        cv2.randn(buf, 0.0, 1.0)
        return buf

    def _draw_ahead(self, shape) -> None:
        """Start drawing the next frame's noise on the helper thread, for a frame of ``shape``
        (a frame of another shape draws its own from the same seed: the same numbers as
        drawn then).  Nothing while another stream's noise waits."""
        if self._ahead is not None:
            return
        seed = self._next_seed()
        if seed is None:
            return
        self._slot ^= 1                      # the other buffer: the last one may still be in use
        future = _noise_thread().submit(self._draw_noise, seed, shape, self._slot)
        self._ahead = _NoiseAhead(self.rng, seed, shape, self._slot, future)

    def _has_ahead(self) -> bool:
        """Whether noise drawn ahead from the current stream waits (a calibration lends the
        camera another stream for a while: what was drawn from this one waits for it; a
        stream replaced for good leaves it waiting, and frames then draw their own)."""
        return self._ahead is not None and self._ahead.stream is self.rng

    def _take_ahead(self, shape) -> np.ndarray | None:
        """The noise drawn ahead (:meth:`_draw_ahead`), for a frame of ``shape``."""
        if not self._has_ahead():
            return self._draw_noise(self._next_seed(), shape, INLINE_SLOT)
        ahead, self._ahead = self._ahead, None
        unit = ahead.future.result()
        return unit if ahead.shape == shape else self._draw_noise(ahead.seed, shape, ahead.slot)

    def _expose(self, img: np.ndarray, noise: np.ndarray | None) -> np.ndarray:
        """:meth:`expose` of a float32 image (overwritten) or of the uint8 render itself, with
        the frame's unit noise (overwritten)."""
        if noise is not None:
            if self.shot_noise and img.dtype == np.uint8:
                # 256 grey levels, 256 sigmas: the same float32 operations, on a table
                noise *= cv2.LUT(img, self._sigma_table())
            elif self.shot_noise:
                noise *= cv2.sqrt(img * np.float32(255.0 / self.full_well_e) + np.float32(self.read_noise_dn ** 2))
            else:
                noise *= np.float32(self.read_noise_dn)
            noise += img                                      # level + noise (the sum commutes)
            img = noise
        elif img.dtype == np.uint8:
            return img.copy()
        np.clip(img, 0.0, 255.0, out=img)
        img += 0.5                                            # round half up, then truncate
        return img.astype(np.uint8)

    def _sigma_table(self) -> np.ndarray:
        if self._shot_lut is None:
            levels = np.arange(256, dtype=np.float32)
            self._shot_lut = cv2.sqrt(levels * np.float32(255.0 / self.full_well_e)
                                      + np.float32(self.read_noise_dn ** 2)).reshape(256)
        return self._shot_lut

    def capture(self, data: mujoco.MjData, velocity_m_s=None, window=None) -> np.ndarray:
        """One camera frame: uint8, height x width (or the window's h x w).

        The frame's noise does not depend on the picture, so it is drawn on a helper thread
        ahead of the frame: the next frame's starts once this one is rendered, and is drawn
        while this one is exposed and measured and the physics runs, not while the software
        rasteriser wants both cores (the first frame's is drawn beside its render).  Seeds come from
        the stream in the same order as drawn one by one, so the numbers are the same.
        """
        if not self.noisy:
            return self._expose(self._raw(data, velocity_m_s, window), None)
        x0, y0, w, h = window or self.full_window
        self._draw_ahead((h, w))             # the first frame's, beside its render
        raw = self._raw(data, velocity_m_s, window)
        unit = self._take_ahead((h, w))
        self._draw_ahead((h, w))             # the next one's, beside this one's exposure and measurement
        return self._expose(raw, unit)

    def wait_ahead(self) -> None:
        """Until the noise drawn ahead is in (a benchmark charges it to the frame)."""
        if self._ahead is not None:
            self._ahead.future.result()

    def field_of_view_m(self, distance_m: float) -> np.ndarray:
        """Width and height of the field seen at a distance (ideal pinhole)."""
        return np.array([self.width, self.height]) * distance_m / self.focal_px
