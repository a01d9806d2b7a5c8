"""The recording's saved layout: which views a viewer opens, and how."""

from __future__ import annotations

from typing import Sequence

import rerun.blueprint as rrb

from .style import CAMERA_ENTITY

__all__ = ["build_blueprint"]


# -- blueprint --------------------------------------------------------------------------
def build_blueprint(*, has_vision: bool = False, has_camera: bool = False, has_lcd: bool = False,
                    compare_labels: Sequence[str] = (), xy_centre_mm=(0.0, 0.0), xy_span_mm: float = 20.0
                    ) -> rrb.Blueprint:
    """The saved layout: 3D table + XY paths | time series | camera, LCD, info.

    The XY paths sit in a 3D view seen from straight above (``xy_centre_mm``, high enough
    to take in ``xy_span_mm``): a rerun 2D view draws +y downwards, as images do, which
    would mirror every squareness error.
    """
    eye = rrb.EyeControls3D(position=(0.28, -0.32, 0.16), look_target=(0.0, 0.0, -0.01), eye_up=(0.0, 0.0, 1.0))
    cx, cy = (float(v) for v in xy_centre_mm)
    top = rrb.EyeControls3D(position=(cx, cy, 3.0 * max(float(xy_span_mm), 1.0)), look_target=(cx, cy, 0.0),
                            eye_up=(0.0, 1.0, 0.0))
    left = [rrb.Spatial3DView(origin="world", name="table (3D, m)", eye_controls=eye),
            rrb.Spatial3DView(origin="xy", name="XY paths (mm, +y up)", eye_controls=top, line_grid=False)]
    series = [rrb.TimeSeriesView(origin="position/x", name="X position (mm)"),
              rrb.TimeSeriesView(origin="position/y", name="Y position (mm)"),
              rrb.TimeSeriesView(origin="error", name="error (um)")]
    tabs = [rrb.TimeSeriesView(origin="voltage", name="motor voltage (V)")]
    if has_vision:
        tabs.insert(0, rrb.TimeSeriesView(origin="vision/timing", name="capture vs release (s, ms)"))
        tabs.insert(1, rrb.TimeSeriesView(origin="vision", contents=["vision/measured/**", "vision/released/**"],
                                          name="measured at capture / release (mm)"))
        tabs.insert(2, rrb.TimeSeriesView(origin="vision/error_um", name="measurement error (um)"))
    if compare_labels:
        series.append(rrb.TimeSeriesView(origin="compare/planar_error_um", name="planar error by controller (um)"))
    series.append(rrb.Tabs(*tabs))
    right = []
    if has_camera:
        right.append(rrb.Spatial2DView(origin=CAMERA_ENTITY, name="table camera"))
    if has_lcd:
        right.append(rrb.Spatial2DView(origin="lcd", name="LCD texture"))
    right.append(rrb.TextDocumentView(origin="info", name="run"))
    columns = [rrb.Vertical(*left, row_shares=[3, 2]), rrb.Vertical(*series)]
    columns.append(rrb.Vertical(*right))
    return rrb.Blueprint(rrb.Horizontal(*columns, column_shares=[3, 3, 2]),
                         rrb.TimePanel(state="expanded"), collapse_panels=False)
