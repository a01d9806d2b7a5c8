"""The compensation a positioning test measures: pitch per direction, backlash, cross errors.

A machine builder loads the mean unidirectional deviations of an ISO 230-2 test into the
CNC's bidirectional pitch compensation: at each target the correction is minus the mean
deviation of the direction it is approached from.  In the twin's table
(:class:`~twin.control.compensation.CompensationTable`) that is, per tested axis,

    pitch(P_i) = x̄_i = (x̄_i↑ + x̄_i↓) / 2          backlash b = -B̄ = mean_i (x̄_i↓ - x̄_i↑)

on uniform knots (``spacing_mm``) over the travel, linear between the targets and held
beyond the end ones (as a CNC does between its own points).  The camera measures both
axes at every reading, so a test also gives what an interferometer set up for positioning
does not: the other axis's deviation along the tested one (mean of both directions at each
target), which is the cross table of that axis; its linear part along Y is the squareness
(the Y guideway's tilt, :mod:`~twin.control.compensation`).  An axis not tested is left
uncompensated (its pitch held at the deviation the other test read at home).

``instrument`` chooses whose readings: ``"camera"`` (direct sensing as the calibration
instrument) or ``"truth"`` (the interferometer's role, the reference).
"""

from __future__ import annotations

import numpy as np

from ...control.compensation import CompensationTable
from ...control.compensation_formats import table_from_errors
from ...control.error_map import knots_over

__all__ = ["deviations", "table_from_test"]


def deviations(plan, readings: dict, instrument: str) -> dict:
    """Deviations of one instrument, one row per target, one column per run (m):
    ``{"up": x_ij↑, "down": x_ij↓, "perp_up", "perp_down"}`` (perp: the other axis's)."""
    m, n = plan.targets, plan.runs
    out = {k: np.full((m, n), np.nan) for k in ("up", "down", "perp_up", "perp_down")}
    targets = plan.targets_mm * 1e-3
    pos = readings[instrument]
    for k, ap in enumerate(plan.approaches()):
        key = "up" if ap.direction == "+" else "down"
        out[key][ap.target, ap.run - 1] = pos[k, plan.index] - targets[ap.target]
        out["perp_" + key][ap.target, ap.run - 1] = pos[k, 1 - plan.index] - plan.other_mm * 1e-3
    return out


def table_from_test(tests: dict, instrument: str = "camera", spacing_mm: float = 2.5,
                    calibration: dict | None = None) -> CompensationTable:
    """The table of a positioning test (module doc): ``tests = {axis index: (plan, readings)}``."""
    h = spacing_mm * 1e-3
    knots, along, home_value = {}, {}, {}
    for axis, (plan, readings) in tests.items():
        d = deviations(plan, readings, instrument)
        if np.isnan(d["up"]).any() or np.isnan(d["down"]).any():
            raise RuntimeError(f"the test of {plan.axis} has readings missing ({instrument}): no table from it")
        p = plan.targets_mm * 1e-3
        k = knots_over(float(p[0]), float(p[-1]), h, 0.0)
        q = k.positions_m
        knots[axis] = k
        along[axis] = (q, np.interp(q, p, d["up"].mean(axis=1)), np.interp(q, p, d["down"].mean(axis=1)))
        perp = 0.5 * (d["perp_up"].mean(axis=1) + d["perp_down"].mean(axis=1))
        home_value[1 - axis] = float(np.interp(0.0, p, perp))
        along[("cross", 1 - axis)] = (p, perp)
    axes = {a: along[a] for a in (0, 1) if a in along}
    for axis in (0, 1):                    # untested: held at what the other test read at home
        if axis not in axes and axis in home_value:
            axes[axis] = (np.array([0.0]), np.array([home_value[axis]]), np.array([home_value[axis]]))
    cross = {}
    for axis in (0, 1):
        if ("cross", axis) in along and (1 - axis) in knots:
            p, perp = along[("cross", axis)]
            q = knots[1 - axis].positions_m
            cross[axis] = (q, np.interp(q, p, perp))
    info = {"source": "positioning test (ISO 230-2)", "instrument": instrument, "spacing_mm": spacing_mm,
            "axes": ["xy"[a] for a in sorted(tests)], **(calibration or {})}
    table, _ = table_from_errors(axes, cross, info, "positioning test")
    return table
