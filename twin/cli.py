"""The ``twin`` command line.

Exit status: 0 success; 2 bad input (one line on stderr naming the key or file and what
is allowed, no traceback, nothing written); 1 anything else.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from .errors import UsageError
from .paths import check_writable
from .progress import cycle_progress

__all__ = ["main"]


class _Parser(argparse.ArgumentParser):
    """argparse that reports bad usage as a UsageError (one line, exit 2)."""

    def error(self, message):  # noqa: D401 - argparse API
        raise UsageError(f"{self.prog}: {message} (see `{self.prog} --help`)")


def cmd_list(args) -> int:
    from .scenario import list_scenarios  # noqa: PLC0415
    rows = list_scenarios()
    width = max((len(n) for n, _ in rows), default=0)
    for name, summary in rows:
        print(f"{name:<{width}}  {summary}")
    return 0


def _run_one(s, out: Path | None, rerun: Path | None, quiet: bool = False):
    from .aliasing import warn_aliasing  # noqa: PLC0415
    from .loop import simulate  # noqa: PLC0415
    from .metrics import compute_metrics, write_outputs  # noqa: PLC0415
    warn_aliasing(s)
    result = simulate(s, progress=None if quiet else cycle_progress(s.name, s.n_cycles))
    metrics = compute_metrics(result)
    if out is not None:
        write_outputs(result, out, metrics)
    if rerun is not None:
        from .recording import write_recording  # noqa: PLC0415
        write_recording(result, rerun, **_recording_extras(result))
    return result, metrics


def _recording_extras(result) -> dict:
    sensor = getattr(result, "sensor", None)
    frames = getattr(sensor, "frames_for_recording", None)
    return {"camera_frames": frames} if frames else {}


def _summary(m: dict) -> str:
    lines = [
        f"scenario {m['scenario']}: plant {m['plant']}, sensor {m['sensor']}, controller {m['controller']}",
        f"  true RMS planar error      {m['rms_planar_error_um']:10.2f} um   (max {m['max_planar_error_um']:.2f} um)",
        f"  encoder-believed RMS error {m['encoder_believed_rms_error_um']:10.2f} um",
        f"  true - encoder RMS         {m['rms_true_minus_encoder_um']:10.2f} um   (what the encoder cannot see)",
    ]
    if m.get("vision"):
        v = m["vision"]
        lines.append(f"  vision: {v['measurements']} measurements, {v['lost_frames']} lost frames, "
                     f"measurement error RMS {v['rms_measurement_error_um']:.2f} um, max {v['max_measurement_error_um']:.2f} um")
    if "coupling_violation_rms_um" in m:
        worst = max(m["coupling_violation_rms_um"].values())
        lines.append(f"  worst coupling violation   {worst:10.4f} um RMS")
    lines.append(f"  {m['duration_s']:.1f} s simulated in {m['wall_time_s']:.2f} s ({m['real_time_factor']:.1f}x real time)")
    if m.get("interrupted"):
        lines.append("  INTERRUPTED: results hold the cycles done so far")
    return "\n".join(lines)


def cmd_run(args) -> int:
    from .scenario import load_scenario  # noqa: PLC0415
    s = load_scenario(args.scenario, args.set)
    out = Path(args.out) if args.out else Path("results") / s.name
    rerun = Path(args.rerun) if args.rerun else None
    check_writable(out, "--out")
    check_writable(rerun, "--rerun", is_dir=False)
    result, m = _run_one(s, out, rerun)
    print(_summary(m))
    print(f"  wrote {out / 'metrics.json'}" + (f" and {rerun}" if rerun else ""))
    return 130 if result.interrupted else 0


def cmd_identify(args) -> int:
    from .identify import format_report, identify  # noqa: PLC0415
    from .scenario import load_scenario  # noqa: PLC0415
    s = load_scenario(args.scenario, args.set)
    rep = identify(s.machine, duration_s=args.duration_s)
    print(format_report(rep))
    if args.json:
        m = rep.model
        Path(args.json).write_text(json.dumps({"num": m.num.tolist(), "den": m.den.tolist(), "delay": m.delay,
                                               "dt": m.dt, "velocity_gain_mm_s_v": rep.velocity_gain_mm_s_v,
                                               "mechanical_pole": rep.mechanical_pole,
                                               "validation_rms_mm": rep.validation_rms_mm}, indent=2))
    return 0 if rep.within_tolerance else 1


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(prog="twin", description="Digital twin of a Direct Position Sensing XY table.")
    sub = p.add_subparsers(dest="command", parser_class=_Parser, metavar="COMMAND")
    sub.required = True

    q = sub.add_parser("list", help="the named scenarios")
    q.set_defaults(fn=cmd_list)

    def scenario_args(q):
        q.add_argument("scenario", metavar="SCENARIO", help="a .toml path or a name from `twin list`")
        q.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                       help="override a scenario key with a TOML value, e.g. sensor.delay_ms=100")

    q = sub.add_parser("run", help="run one scenario headless")
    scenario_args(q)
    q.add_argument("--out", metavar="DIR", help="output folder (default results/SCENARIO)")
    q.add_argument("--rerun", metavar="FILE.rrd", help="also write a rerun recording")
    q.set_defaults(fn=cmd_run)

    q = sub.add_parser("identify", help="ARX fit of the twin's drive against Eq. 5.1")
    scenario_args(q)
    q.add_argument("--duration-s", type=float, default=120.0, help="sweep length (default 120 s)")
    q.add_argument("--json", metavar="FILE", help="also write the fitted model as JSON")
    q.set_defaults(fn=cmd_identify)

    from .commands import EXTRA_COMMANDS  # noqa: PLC0415 - compare, reproduce, ...
    for name, (help_text, add_args, fn) in EXTRA_COMMANDS.items():
        q = sub.add_parser(name, help=help_text)
        add_args(q, scenario_args)
        q.set_defaults(fn=fn)
    return p


def main(argv: list[str] | None = None) -> int:
    try:
        args = build_parser().parse_args(argv)
        return args.fn(args)
    except UsageError as exc:
        print(f"twin: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("twin: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
