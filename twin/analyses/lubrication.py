"""The App. F experiment: open-loop swing and drift under four lubrication states.

The dissertation drove one axis open loop with a 20 V p-p, 0.5 Hz sine and measured the
peak-to-peak travel and the drift per period for no / light / medium / heavy lubricant
(6 / 8 / 13 / 14 mm p-p; drift 0 / 1 / 1 / 1.5 mm per period).  An open-loop integrator
drifts only if something is asymmetric; here it is the amplifier's offset voltage
(``machine.drive_offset_v``, 0.1 V by default in this experiment: 1 % of the range, a
typical untrimmed analogue drive), which friction partly hides - the more friction, the
less drift.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ..scenario import FRICTION_PRESETS, MachineConfig

__all__ = ["open_loop_swing", "lubrication_table", "PUBLISHED_APP_F", "add_arguments", "run_command"]

# App. F, p-p swing (mm) and drift (mm per period)
PUBLISHED_APP_F = {"dry": (6.0, 0.0), "light": (8.0, 1.0), "medium": (13.0, 1.0), "heavy": (14.0, 1.5)}


def open_loop_swing(friction: str, drive_offset_v: float = 0.1, periods: int = 4,
                    amplitude_v: float = 10.0, frequency_hz: float = 0.5, dt: float = 0.002) -> tuple[float, float]:
    """(peak-to-peak travel in mm, drift in mm per period) of the X axis, open loop."""
    from ..machine.table import XYTable  # noqa: PLC0415
    machine = dataclasses.replace(MachineConfig(), friction=friction, drive_offset_v=drive_offset_v)
    table = XYTable(machine, dt)
    table.remove_end_stops()
    table.reset([0.0, 0.0])
    n_period = int(round(1.0 / frequency_hz / dt))
    t = np.arange(periods * n_period) * dt
    u = amplitude_v * np.sin(2 * np.pi * frequency_hz * t)
    x = table.open_loop_x(u, "true").reshape(periods, n_period) * 1e3
    pp = float(np.mean(x.max(axis=1) - x.min(axis=1)))
    drift = float(np.mean(np.diff(x[:, 0]))) if periods > 1 else 0.0
    return pp, drift


def lubrication_table(drive_offset_v: float = 0.1, periods: int = 4) -> list[dict]:
    rows = []
    for preset in FRICTION_PRESETS:
        pp, drift = open_loop_swing(preset, drive_offset_v, periods)
        pub_pp, pub_drift = PUBLISHED_APP_F[preset]
        rows.append({"friction": preset, "pp_mm": pp, "drift_mm_per_period": drift,
                     "published_pp_mm": pub_pp, "published_drift_mm_per_period": pub_drift})
    return rows


def add_arguments(q, scenario_args) -> None:
    q.add_argument("--drive-offset-v", type=float, default=0.1, help="amplifier offset that makes it drift")


def run_command(args) -> int:
    import math  # noqa: PLC0415

    from ..errors import UsageError  # noqa: PLC0415
    from ..scenario import MachineConfig  # noqa: PLC0415
    lo, hi = {f.name: f for f in dataclasses.fields(MachineConfig)}["drive_offset_v"].metadata["range"]
    if not (math.isfinite(args.drive_offset_v) and lo <= args.drive_offset_v <= hi):
        raise UsageError(f"--drive-offset-v {args.drive_offset_v:g}: allowed {lo:g} to {hi:g} V "
                         "(as machine.drive_offset_v)")
    print("App. F: open loop, 20 V p-p 0.5 Hz sine on X, per lubrication state")
    print(f"{'friction':10s}{'p-p mm':>10s}{'published':>11s}{'drift mm/period':>17s}{'published':>11s}")
    for r in lubrication_table(args.drive_offset_v):
        print(f"{r['friction']:10s}{r['pp_mm']:10.2f}{r['published_pp_mm']:11.1f}"
              f"{r['drift_mm_per_period']:17.3f}{r['published_drift_mm_per_period']:11.1f}")
    return 0
