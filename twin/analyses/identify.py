"""``twin identify``: the ARX fit of the twin's drive beside the dissertation's Eq. 5.1.

The sweep and the fits are :func:`twin.sim.identification.identify` (a run needs the
identified model too); this module is the report and the command.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from ..errors import UsageError
from ..lti import EQ_5_1
from ..paths import atomic_write_text, check_writable
from ..scenario import load_scenario
from ..sim.identification import IdentificationReport, identify

__all__ = ["format_report", "add_arguments", "run_command"]


def format_report(rep: IdentificationReport) -> str:
    g = EQ_5_1
    lines = [
        "ARX fit of the twin (sine sweep 0.01-10 Hz, 20 V p-p, T = 2 ms, X axis, position in mm)",
        f"  twin     G(z) = {rep.model.describe()}",
        f"  Eq. 5.1  G(z) = {g.describe()}",
        "",
        f"  {'':28s}{'twin':>12s}{'Eq. 5.1':>12s}{'tolerance':>14s}",
        f"  {'mechanical pole':28s}{rep.mechanical_pole:12.4f}{0.889583:12.4f}{'+-0.02':>14s}",
        f"  {'integrator pole':28s}{abs(rep.model.poles()[0]):12.4f}{abs(g.poles()[0]):12.4f}{'':>14s}",
        f"  {'velocity gain (mm/s/V)':28s}{rep.velocity_gain_mm_s_v:12.3f}{g.velocity_gain():12.3f}{'+-15 %':>14s}",
        f"  {'time constant (ms)':28s}{-2.0 / np.log(rep.mechanical_pole):12.1f}{-2.0 / np.log(0.889583):12.1f}",
        f"  {'one-step residual RMS (mm)':28s}{rep.fit.residual_rms:12.2e}",
        f"  {'free-run RMS, fit sweep (mm)':28s}{rep.fit.simulation_rms:12.3f}",
        f"  {'validation RMS (mm)':28s}{rep.validation_rms_mm:12.3f}{0.09:12.2f}{'(sw; hw 0.11)':>14s}",
        "",
        "  within Eq. 5.1 tolerances: " + ("yes" if rep.within_tolerance else "NO" if rep.dissertation_drive
                                            else "no (not expected: this is another drive)"),
        "",
        "The same structure with Coulomb friction, input delay chosen by validation",
        "(the Smith predictor's model on the twin):",
        f"  G(z) = {rep.friction_model.describe()}, friction {rep.friction_model.coulomb_v:.3f} V",
        f"  {'mechanical pole':28s}{float(np.real(rep.friction_model.poles()[-1])):12.4f}",
        f"  {'velocity gain, sliding':28s}{rep.friction_model.linear().velocity_gain():12.3f} mm/s/V",
        f"  {'free-run RMS, fit sweep (mm)':28s}{rep.friction_fit.simulation_rms:12.3f}",
        f"  {'validation RMS (mm)':28s}{rep.friction_validation_rms_mm:12.3f}",
        "",
        "Against the drive's own parameters ([drive], [axes]: motor, screw, moving mass; friction aside):",
        f"  {'':28s}{'fit':>12s}{'drive':>12s}{'tolerance':>14s}",
        f"  {'mechanical pole':28s}{float(np.real(rep.friction_model.poles()[-1])):12.4f}{rep.drive_pole:12.4f}"
        f"{'+-0.02':>14s}",
        f"  {'velocity gain (mm/s/V)':28s}{rep.friction_model.linear().velocity_gain():12.3f}"
        f"{rep.drive_gain_mm_s_v:12.3f}{'+-15 %':>14s}",
        "  the fit matches the drive: " + ("yes" if rep.matches_drive else "NO"),
    ]
    if not rep.dissertation_drive:
        lines.append("  (not the dissertation's drive: Eq. 5.1 above is for scale; the verdict is against the drive)")
    return "\n".join(lines)


def add_arguments(q, scenario_args) -> None:
    scenario_args(q)
    q.add_argument("--duration-s", type=float, default=120.0, help="sweep length (default 120 s)")
    q.add_argument("--json", metavar="FILE", help="also write the fitted model as JSON")


#: the sweep's length: at least 10 s (a shorter 0.01-10 Hz sweep leaves the fit under 3 s
#: per decade of frequency), at most an hour (the longest run a scenario allows)
DURATION_RANGE_S = (10.0, 3600.0)


def run_command(args) -> int:
    import math  # noqa: PLC0415
    s = load_scenario(args.scenario, args.set)
    lo, hi = DURATION_RANGE_S
    if not (math.isfinite(args.duration_s) and lo <= args.duration_s <= hi):
        raise UsageError(f"--duration-s {args.duration_s:g}: the sweep takes {lo:g} to {hi:g} s "
                         "(default 120, the dissertation's)")
    check_writable(args.json, "--json", is_dir=False)
    rep = identify(s.machine, duration_s=args.duration_s, drive=s.drive, axes=s.axes)
    print(format_report(rep))
    if args.json:
        m = rep.model
        atomic_write_text(Path(args.json), json.dumps({
            "num": m.num.tolist(), "den": m.den.tolist(), "delay": m.delay, "dt": m.dt,
            "velocity_gain_mm_s_v": rep.velocity_gain_mm_s_v, "mechanical_pole": rep.mechanical_pole,
            "validation_rms_mm": rep.validation_rms_mm}, indent=2))
    return 0 if rep.ok else 1
