"""The LCD above the table: a pixel grid showing the desired position as a target.

The LCD is the MJCF plane ``lcd_screen`` carrying the 2-D texture ``lcd_texture``: one
texel is one LCD pixel (512 x 512 pixels of 0.264 mm, a 135 mm square).  The display
frame is the world frame; :class:`LCDDisplay` knows where every pixel centre lies in it
(from the plane's pose and size in the compiled model), draws the target at a commanded
position with sub-pixel precision and uploads the texture to a GL context only when the
picture changed and a frame is about to be rendered.

Upload: a moved target rewrites two ~20 x 20 pixel rectangles of the 512 x 512 panel, so
with ``partial_upload`` on only their bounding box goes to the GL texture
(``glTexSubImage2D`` of level 0: 0.2 ms instead of 2-4 ms for the whole texture and its
mipmaps).  The mipmaps then keep the old picture, so this is only right while the camera
*magnifies* the panel (an LCD pixel covers more than one camera pixel, so the sampler never
reads a mipmap); the camera parts turn it on only then, and the rendered frames are the
same to the bit (a test renders both ways).

The target is drawn *anti-aliased with a Gaussian pre-filter*: the intensity of a pixel
at distance rho from the centre is ``0.5 erfc((rho - R) / (sqrt 2 sigma_e))`` for a disc.
A box-filtered (area coverage) edge would alias at the pixel frequency and bias the
sub-pixel centroid by a few hundredths of a pixel depending on the phase; the Gaussian
edge (sigma_e = 0.7 px) is band-limited, so the sampled picture keeps the exact centre
to ~1e-5 px.  Choice of shape: a filled disc (the default) gives the most signal for its
size, is rotation invariant and its centroid is unchanged by defocus and blur; ring and
cross are offered for comparison.  None of these shows a rotation: the ``star`` is the disc
inside a Siemens star (an annulus of :data:`STAR_SPOKES` dark and bright sectors), whose
angular phase gives the camera's in-plane rotation (:mod:`twin.sensing.rotation`; the choice
is argued in ``docs/angles.md``).

Refresh: the panel latches the commanded position at its refresh instants (n / f); what a
camera sees at time t is the picture of the last refresh before t.

Examples
--------
>>> import mujoco
>>> from twin.machine.table import MODEL_PATH
>>> m = mujoco.MjModel.from_xml_path(str(MODEL_PATH))
>>> lcd = LCDDisplay(m)
>>> lcd.pitch_m
0.000264
>>> lcd.display_to_pixel([0.0, 0.0]).round(9).tolist()   # the centre lies between pixels
[255.5, 255.5]
"""

from __future__ import annotations

import math

import mujoco
import numpy as np
from scipy.special import erfc

__all__ = ["LCDDisplay", "TARGET_SHAPES", "ROTATION_TARGETS", "target_profile", "STAR_SPOKES",
           "STAR_INNER_PX", "STAR_OUTER_PX"]

TARGET_SHAPES = ("disc", "ring", "cross", "star")
#: the targets that show the camera's rotation as well as its offset
ROTATION_TARGETS = ("star",)
#: the star's bright sectors, and its annulus (LCD pixels from the centre): outside the disc's
#: measurement window, inside the camera's field (docs/angles.md: the Cramer-Rao bound chose them)
STAR_SPOKES = 24
STAR_INNER_PX = 16.0
STAR_OUTER_PX = 23.0

#: how far each refresh draws a target from where it is commanded, uniform over the square (LCD
#: pixels), per shape.  An 8-bit panel rounds a target drawn at each sub-pixel phase
#: differently: the star's 24 spokes read turned by a few urad (up to ~18) that change erratically
#: with the phase, ~0.03 px, and stay while the target dwells, so no averaging of frames at a pose
#: removes them (docs/angles.md).  Drawn at a new phase every refresh, the turn is noise that the
#: frames average.  The disc keeps its phase (its figures, measured so, stay what they were).
DITHER_PX = {"star": 1.0}
DITHER_SEED = 20111
#: Gaussian anti-aliasing pre-filter of the drawn edges, in LCD pixels (see module doc).
EDGE_SIGMA_PX = 0.7
#: ring width and cross arm half-width, as fractions of the target radius
RING_HALF_WIDTH = 0.25
CROSS_HALF_WIDTH = 0.2


def _edge(d: np.ndarray) -> np.ndarray:
    """Gaussian-filtered step: 1 inside (d < 0), 0 outside, 0.5 on the edge."""
    return 0.5 * erfc(d / (math.sqrt(2.0) * EDGE_SIGMA_PX))


def target_profile(shape: str, dx: np.ndarray, dy: np.ndarray, radius_px: float) -> np.ndarray:
    """Intensity (0..1) of a target centred at the origin, at offsets dx, dy (LCD pixels).

    Parameters
    ----------
    shape : {"disc", "ring", "cross"}
    dx, dy : ndarray
        Offsets of the pixel centres from the target centre, in LCD pixels.
    radius_px : float
        Disc / ring radius, cross half-length.
    """
    if shape == "disc":
        return _edge(np.hypot(dx, dy) - radius_px)
    if shape == "ring":
        w = RING_HALF_WIDTH * radius_px
        return _edge(np.abs(np.hypot(dx, dy) - radius_px) - w)
    if shape == "cross":
        w = max(CROSS_HALF_WIDTH * radius_px, 1.0)
        # product of edges gives a bar; the union of two bars by max keeps the centre
        # symmetric under x <-> -x and y <-> -y, which is all the centroid needs
        bar_x = _edge(np.abs(dx) - radius_px) * _edge(np.abs(dy) - w)
        bar_y = _edge(np.abs(dy) - radius_px) * _edge(np.abs(dx) - w)
        return np.maximum(bar_x, bar_y)
    if shape == "star":
        return np.maximum(_edge(np.hypot(dx, dy) - radius_px), star_profile(dx, dy))
    raise ValueError(f"target shape {shape!r}: allowed {', '.join(TARGET_SHAPES)}")


def star_profile(dx: np.ndarray, dy: np.ndarray, spokes: int = STAR_SPOKES, inner_px: float = STAR_INNER_PX,
                 outer_px: float = STAR_OUTER_PX) -> np.ndarray:
    """The Siemens star's annulus (0..1): ``spokes`` bright sectors centred on the angles
    2 pi j / spokes, each edge a straight radial line filtered as the disc's edge is."""
    rho = np.hypot(dx, dy)
    psi = np.angle(np.exp(1j * spokes * np.arctan2(dy, dx)))          # spokes x angle, wrapped to (-pi, pi]
    # distance from the nearest radial edge (at psi = +-pi/2), across it: rho sin(angle off it)
    across = rho * np.sin((np.abs(psi) - 0.5 * np.pi) / spokes)
    return _edge(across) * _edge(inner_px - rho) * _edge(rho - outer_px)


class LCDDisplay:
    """The LCD panel: geometry, target drawing and texture upload.

    Parameters
    ----------
    model : mujoco.MjModel
        Its ``tex_data`` is edited in place.
    target : {"disc", "ring", "cross"}
    target_radius_px : float
        In LCD pixels.
    refresh_hz : float
        Panel refresh rate; the commanded position is latched at n / refresh_hz.
    texture, geom : str
        Names of the LCD texture and plane in the MJCF.
    level : float
        Grey level of the target, 0..1 of the texture range.

    Attributes
    ----------
    pitch_m : float
        Pixel pitch (square pixels).
    shown_m : ndarray or None
        The position the panel currently shows (display frame, m).
    uploads, redraws : int
        Counters (the benchmark reads them).
    partial_upload : bool
        Upload only the changed rectangle (see the module doc); off by default.
    """

    def __init__(self, model: mujoco.MjModel, target: str = "disc", target_radius_px: float = 6.0,
                 refresh_hz: float = 60.0, texture: str = "lcd_texture", geom: str = "lcd_screen",
                 level: float = 1.0, dither_px: float | None = None):
        if target not in TARGET_SHAPES:
            raise ValueError(f"target shape {target!r}: allowed {', '.join(TARGET_SHAPES)}")
        self.model = model
        self.target = target
        self.radius_px = float(target_radius_px)
        self.refresh_hz = float(refresh_hz)
        self.level = float(level)
        self.tex_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_TEXTURE, texture)
        gid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, geom)
        if self.tex_id < 0 or gid < 0:
            raise ValueError(f"the model has no texture {texture!r} / geom {geom!r} for the LCD")
        self.width = int(model.tex_width[self.tex_id])
        self.height = int(model.tex_height[self.tex_id])
        nch = int(model.tex_nchannel[self.tex_id])
        adr = int(model.tex_adr[self.tex_id])
        # a view into the model: drawing here is what the renderer uploads
        self.pixels = model.tex_data[adr: adr + self.width * self.height * nch].reshape(
            self.height, self.width, nch)
        # pose of the plane in the world: the LCD is fixed, so the model's static pose is
        # its pose (a scratch MjData avoids touching the caller's state)
        d = mujoco.MjData(model)
        mujoco.mj_kinematics(model, d)
        self._origin = d.geom_xpos[gid].copy()
        self._rot = d.geom_xmat[gid].reshape(3, 3).copy()
        half = model.geom_size[gid, :2]
        self.pitch_x_m = 2.0 * half[0] / self.width
        self.pitch_y_m = 2.0 * half[1] / self.height
        self.pitch_m = round(float(self.pitch_x_m), 12)
        # texture column i runs along the plane's local +x, row j along its local -y (row 0
        # is the top of the image, at local +y); pixel centres sit at half-integers
        self._a = np.array([[self._rot[0, 0] * self.pitch_x_m, -self._rot[0, 1] * self.pitch_y_m],
                            [self._rot[1, 0] * self.pitch_x_m, -self._rot[1, 1] * self.pitch_y_m]])
        self._a_inv = np.linalg.inv(self._a)
        self._b = self._origin[:2] - self._a @ np.array([self.width / 2 - 0.5, self.height / 2 - 0.5])
        self._rect = None          # (r0, r1, c0, c1) of the target drawn now
        self._latched_refresh = None
        self._latched_m = None
        self.shown_m = None
        self.dirty = True
        self._changed = None       # (r0, r1, c0, c1) changed since the last upload; None: all
        self._uploaded_to = None   # the MjrContext of the last upload
        self.partial_upload = False
        #: each refresh draws the target this far (LCD pixels, uniform over the square) from
        #: where it is commanded; what the panel shows is where it was drawn (default: the star
        #: one pixel, the others none; :data:`DITHER_PX`)
        self.dither_px = DITHER_PX.get(target, 0.0) if dither_px is None else float(dither_px)
        self.uploads = 0
        self.redraws = 0
        self.clear()

    # -- geometry -----------------------------------------------------------------------
    def pixel_to_display(self, ij) -> np.ndarray:
        """Display-frame position (m) of LCD pixel coordinates (column, row), centres at integers."""
        ij = np.asarray(ij, dtype=float)
        return ij @ self._a.T + self._b

    def display_to_pixel(self, xy) -> np.ndarray:
        """LCD pixel coordinates (column, row) of a display-frame position (m)."""
        xy = np.asarray(xy, dtype=float)
        return (xy - self._b) @ self._a_inv.T

    @property
    def target_reach_px(self) -> float:
        """How far from its centre the drawn target reaches, in LCD pixels (edge filter included)."""
        return max(self.radius_px, STAR_OUTER_PX if self.target == "star" else 0.0) + 5.0 * EDGE_SIGMA_PX + 1.0

    def fits(self, positions_m) -> np.ndarray:
        """Whether the whole target, drawn at each position (m, display frame), is on the panel."""
        c = self.display_to_pixel(np.reshape(np.asarray(positions_m, dtype=float), (-1, 2)))
        r = self.target_reach_px
        # pixel centres sit at integers: the panel spans -0.5 .. width - 0.5
        return ((c[:, 0] - r >= -0.5) & (c[:, 0] + r <= self.width - 0.5)
                & (c[:, 1] - r >= -0.5) & (c[:, 1] + r <= self.height - 0.5))

    @property
    def pixel_axes_m(self) -> np.ndarray:
        """2x2: display-frame displacement (m) of one pixel step along column, row."""
        return self._a.copy()

    # -- drawing ------------------------------------------------------------------------
    def clear(self) -> None:
        """All pixels black."""
        self.pixels[:] = 0
        self._rect = None
        self.shown_m = None
        self._latched_refresh = None
        self._latched_m = None
        self.dirty = True
        self._changed = None

    def show(self, position_m) -> bool:
        """Draw the target at a display-frame position now; False if it was already there.

        Only the rectangle of the old target and of the new one is rewritten (dirty-rect
        redraw: ~20 x 20 pixels instead of 512 x 512).
        """
        position_m = np.asarray(position_m, dtype=float).reshape(2)
        if self.shown_m is not None and np.array_equal(position_m, self.shown_m):
            return False
        c = self.display_to_pixel(position_m)
        reach = self.target_reach_px
        c0, c1 = int(math.floor(c[0] - reach)), int(math.ceil(c[0] + reach)) + 1
        r0, r1 = int(math.floor(c[1] - reach)), int(math.ceil(c[1] + reach)) + 1
        if c1 <= 0 or r1 <= 0 or c0 >= self.width or r0 >= self.height:
            raise ValueError(f"target at {np.round(position_m * 1e3, 3).tolist()} mm is off the LCD")
        c0, r0 = max(c0, 0), max(r0, 0)
        c1, r1 = min(c1, self.width), min(r1, self.height)
        if self._rect is not None:
            a0, a1, b0, b1 = self._rect
            self.pixels[a0:a1, b0:b1] = 0
            self._mark_changed(self._rect)
        cols = np.arange(c0, c1) - c[0]
        rows = np.arange(r0, r1) - c[1]
        img = target_profile(self.target, cols[None, :], rows[:, None], self.radius_px)
        self.pixels[r0:r1, c0:c1] = np.rint(255.0 * self.level * img).astype(np.uint8)[..., None]
        self._rect = (r0, r1, c0, c1)
        self._mark_changed(self._rect)
        self.shown_m = position_m.copy()
        self.redraws += 1
        return True

    def _mark_changed(self, rect) -> None:
        if not self.dirty:
            self._changed = rect
        elif self._changed is not None:
            a, b = self._changed, rect
            self._changed = (min(a[0], b[0]), max(a[1], b[1]), min(a[2], b[2]), max(a[3], b[3]))
        self.dirty = True

    def refresh_index(self, t_s: float) -> int:
        """The index n of the last refresh at or before t (n / refresh_hz <= t)."""
        # a small tolerance so t = n / f computed in floating point counts as that refresh
        return int(math.floor(t_s * self.refresh_hz + 1e-9))

    def update(self, t_s: float, commanded) -> np.ndarray:
        """Bring the panel to time t and return the position it shows.

        Parameters
        ----------
        t_s : float
        commanded : callable or array_like
            ``commanded(t) -> (2,)`` position (m) to latch at a refresh instant t (a
            :class:`~twin.trajectories.Trajectory` works), or a fixed position.
        """
        self.show(self.latch(t_s, commanded))
        return self.shown_m.copy()

    def latch(self, t_s: float, commanded) -> np.ndarray:
        """The position the panel shows at time t (latched at its last refresh), without
        drawing it: what :meth:`update` draws, for a panel drawn elsewhere (a worker's copy)."""
        n = self.refresh_index(t_s)
        if n != self._latched_refresh or self._latched_m is None:
            t_ref = n / self.refresh_hz
            pos = commanded(t_ref) if callable(commanded) else commanded
            self._latched_m = np.array(pos, dtype=float).reshape(-1, 2)[0]
            if self.dither_px > 0.0:
                # a sub-pixel phase of its own at every refresh, the same for a given refresh
                u = np.random.default_rng([DITHER_SEED, n]).random(2) - 0.5
                self._latched_m = self._latched_m + self._a @ (self.dither_px * u)
            self._latched_refresh = n
        return self._latched_m

    # -- GL -----------------------------------------------------------------------------
    def sync(self, mjr_context) -> bool:
        """Upload the texture to a GL context if the picture changed; True if uploaded.

        Call it just before rendering a frame, with the context current: redraws between
        frames cost one upload.  Another context than the last one gets the whole texture.
        """
        if not self.dirty and mjr_context is self._uploaded_to:
            return False
        if self.partial_upload and self._changed is not None and mjr_context is self._uploaded_to:
            self._upload_rect(mjr_context, *self._changed)
        else:
            mujoco.mjr_uploadTexture(self.model, mjr_context, self.tex_id)
        self._uploaded_to = mjr_context
        self.dirty = False
        self._changed = None
        self.uploads += 1
        return True

    def _upload_rect(self, mjr_context, r0: int, r1: int, c0: int, c1: int) -> None:
        """Level 0 of the texture, rows r0:r1 and columns c0:c1 (texture row = pixel row)."""
        from OpenGL import GL  # noqa: PLC0415 - after the GL back-end is chosen (PYOPENGL_PLATFORM)

        rect = np.ascontiguousarray(self.pixels[r0:r1, c0:c1])
        GL.glBindTexture(GL.GL_TEXTURE_2D, int(mjr_context.texture[self.tex_id]))
        GL.glPixelStorei(GL.GL_UNPACK_ALIGNMENT, 1)
        GL.glTexSubImage2D(GL.GL_TEXTURE_2D, 0, c0, r0, c1 - c0, r1 - r0,
                           GL.GL_RGB if rect.shape[2] == 3 else GL.GL_RGBA, GL.GL_UNSIGNED_BYTE, rect)

    def image(self) -> np.ndarray:
        """The panel's picture (rows x columns, grey uint8): a copy, for recording."""
        return self.pixels[..., 0].copy()
