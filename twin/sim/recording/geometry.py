"""The table's boxes as the recording draws them, read once from the MJCF."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


# -- the table's geometry, read from the MJCF -----------------------------------------------
@dataclass
class _Box:
    centre: np.ndarray        # world position at rest (m)
    half: np.ndarray          # half sizes (m)
    rgba: tuple


@dataclass
class _Geometry:
    base: _Box
    lcd_screen: _Box
    lcd_bezel: _Box
    x_carriage: _Box
    y_carriage: _Box
    camera_body: _Box
    tool_rest: np.ndarray     # tool site, world, at rest (m)
    fovy_deg: float


_GEOMETRY: _Geometry | None = None


def _table_geometry() -> _Geometry:
    """Boxes of the table at rest (all joints zero), from ``models/xy_table.xml``."""
    global _GEOMETRY
    if _GEOMETRY is not None:
        return _GEOMETRY
    import mujoco

    from ...machine.table import MODEL_PATH

    m = mujoco.MjModel.from_xml_path(str(MODEL_PATH))
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)

    def box(name: str, flat: bool = False) -> _Box:
        g = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, name)
        size = m.geom_size[g].copy()
        gtype = m.geom_type[g]
        if gtype == mujoco.mjtGeom.mjGEOM_PLANE:
            half = np.array([size[0], size[1], 0.0002])
        elif gtype == mujoco.mjtGeom.mjGEOM_CYLINDER:
            half = np.array([size[0], size[0], size[1]])
        else:
            half = size[:3]
        mat = m.geom_matid[g]
        rgba = m.mat_rgba[mat] if mat >= 0 else m.geom_rgba[g]
        return _Box(d.geom_xpos[g].copy(), half, tuple(int(round(255 * c)) for c in rgba))

    cam = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_CAMERA, "table_camera")
    tool = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, "tool")
    _GEOMETRY = _Geometry(
        base=box("base"), lcd_screen=box("lcd_screen"), lcd_bezel=box("lcd_bezel"),
        x_carriage=box("x_carriage"), y_carriage=box("y_carriage"), camera_body=box("camera_body"),
        tool_rest=d.site_xpos[tool].copy(), fovy_deg=float(m.cam_fovy[cam]))
    return _GEOMETRY
