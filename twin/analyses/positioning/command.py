"""``twin positioning-test SCENARIO [--axis x|y|xy] [--targets N] [--runs 5] [--span-mm A:B] [--controllers ...]
[--compensate camera|truth|calibrate] [--out DIR]``.

Writes ``DIR/positioning.json``, ``DIR/positioning.csv``, the standard's plot per axis
(``positioning-AXIS.png``, ``positioning-SETUP-AXIS.png`` past the first set-up) and the part
program of each axis's test cycle (``positioning-AXIS.nc``); prints the figures and the time
the test took.  With ``--compensate`` it goes on round the machine builder's loop
(:mod:`~twin.analyses.positioning.loop`).
"""

from __future__ import annotations

import shutil
import sys
import time
from pathlib import Path

from ...errors import UsageError
from ...paths import check_writable
from ...scenario import load_scenario
from ..compare import parse_setups
from ..engine import add_engine_arguments, pool_from_args
from .plan import PositioningPlan, parse_span
from .report import format_report
from .tasks import execute, positioning_document, positioning_tasks, write_positioning

__all__ = ["DEFAULT_SETUPS", "plans_from_args", "add_arguments", "run_command"]

DEFAULT_SETUPS = ("encoder-pi",)


def plans_from_args(s, args) -> dict:
    """``{axis: PositioningPlan}`` of the axes asked for.

    The program commands the tool point; the span is the carriages' travel about home, the
    tool ``machine.tool_offset_mm`` beyond it.  The reference (the tool point) must stay within
    the table's +-50 mm about the display centre as well (:data:`twin.trajectories.TRAVEL_LIMIT_MM`),
    so with a tool offset the default span is cut to what both allow.
    """
    from ...trajectories import TRAVEL_LIMIT_MM  # noqa: PLC0415
    axes = {"x": "x", "y": "y", "xy": "xy", "x,y": "xy", "both": "xy"}.get(args.axis.lower())
    if axes is None:
        raise UsageError(f"--axis {args.axis!r}: x, y or xy (both)")
    home = tuple(float(v) for v in s.machine.tool_offset_mm[:2])
    half = 0.5 * s.machine.travel_mm
    plans = {}
    for a in axes:
        d = home["xy".index(a)]
        span = parse_span(args.span_mm)
        if args.span_mm is None and d:
            room = TRAVEL_LIMIT_MM - args.overrun_mm
            span = (max(span[0], -room - d), min(span[1], room - d))
        if max(abs(span[0]), abs(span[1])) + args.overrun_mm > half:
            raise UsageError(f"--span-mm {span[0]:g}:{span[1]:g} with the {args.overrun_mm:g} mm overrun leaves the "
                             f"+-{half:g} mm travel: make the span smaller")
        reach = max(abs(span[0] + d), abs(span[1] + d)) + args.overrun_mm
        if reach > TRAVEL_LIMIT_MM:
            raise UsageError(f"--span-mm {span[0]:g}:{span[1]:g}: the tool point, {d:g} mm beyond the {a} carriage "
                             f"(machine.tool_offset_mm), reaches {reach:g} mm with the overrun, beyond the table's "
                             f"+-{TRAVEL_LIMIT_MM:g} mm: make the span smaller or shift it by the offset")
        plans[a] = PositioningPlan(a, span, args.targets, args.runs, args.feed_mm_min, args.dwell_s, args.settle_s,
                                   args.overrun_mm, s.run.seed, home)
    return plans


def add_arguments(q, scenario_args) -> None:
    scenario_args(q)
    q.add_argument("--axis", default="xy", help="x, y or xy (both, the default: a compensation needs both)")
    q.add_argument("--targets", type=int, default=11, help="target positions per axis (default 11; ISO: >= 5)")
    q.add_argument("--runs", type=int, default=5, help="bidirectional runs (default 5, as the standard)")
    q.add_argument("--span-mm", default=None, metavar="A:B",
                   help="measurement travel of the carriages about home, e.g. --span-mm=-40:40 (with \"=\" when A "
                        "is negative; default -45:45, cut so that a tool machine.tool_offset_mm beyond stays on the "
                        "table; the targets are the tool point's)")
    q.add_argument("--feed-mm-min", type=float, default=600.0, help="feed between targets (default 600)")
    q.add_argument("--dwell-s", type=float, default=1.2, help="rest at each target (default 1.2 s)")
    q.add_argument("--settle-s", type=float, default=0.5, help="part of the dwell before reading (default 0.5 s)")
    q.add_argument("--overrun-mm", type=float, default=2.0, help="overrun past the end targets (default 2)")
    q.add_argument("--controllers", default=None, metavar="A,B,...",
                   help="set-ups as in twin compare (default encoder-pi: the machine on its encoders)")
    q.add_argument("--compensate", choices=("camera", "truth", "calibrate"), default=None,
                   help="go round the loop: measure (this test, read by the camera or the truth, or a twin "
                        "calibrate pass), write the compensation, measure again, positioning and circular test")
    q.add_argument("--export", default="linuxcnc,twincat,csv", metavar="FORMATS",
                   help="with --compensate: the CNC files to write (linuxcnc, twincat, csv; default all) besides "
                        "compensation.json; linuxcnc and twincat are run back through controller.compensation")
    q.add_argument("--no-circular", action="store_true", help="with --compensate: leave the circular test out")
    q.add_argument("--radius-mm", type=float, default=None, help="with --compensate: the circle's radius "
                                                                  "(default the scenario's circle)")
    q.add_argument("--circle-feed-mm-min", type=float, default=None,
                   help="with --compensate: the circle's feed (default the scenario's circle, else 200 mm/min)")
    q.add_argument("--out", metavar="DIR", help="output folder (default results/positioning-SCENARIO)")
    add_engine_arguments(q, workers_default=None)


def run_command(args) -> int:
    from ...sim.provenance import write_provenance  # noqa: PLC0415
    t0 = time.perf_counter()
    s = load_scenario(args.scenario, args.set)
    plans = plans_from_args(s, args)
    setups = parse_setups(args.controllers) if args.controllers else list(DEFAULT_SETUPS)
    out = Path(args.out) if args.out else Path("results") / f"positioning-{s.name}"
    check_writable(out, "--out")
    pool = pool_from_args(args, close_behind=True)
    existed = out.exists()
    try:
        if args.compensate:
            from .loop import run_loop  # noqa: PLC0415
            status = run_loop(s, plans, args, pool, out)
            write_provenance(out, s, args)
            return status
        serial = not pool.remote and pool.workers <= 1
        tasks = positioning_tasks(s, setups, plans, out, bars=serial)      # every scenario checked before any run
    except UsageError:
        if not existed:                 # bad input leaves nothing behind (the part programs were written to check it)
            shutil.rmtree(out, ignore_errors=True)
        raise
    print(f"twin: positioning test of {', '.join(plans)} on {s.name}: {len(tasks)} runs of "
          f"{tasks[0][4].run.duration_s:.0f} s simulated, on {pool.describe(len(tasks))}", file=sys.stderr)
    results: dict = {name: {} for name in setups}
    for task, res in execute(tasks, pool):
        results[task[2]][task[3].axis] = res
    doc = positioning_document(s, setups, plans, results, time.perf_counter() - t0)
    plots = write_positioning(doc, results, plans, out)
    write_provenance(out, s, args)
    print(format_report(doc))
    print(f"wrote {out / 'positioning.json'}, {out / 'positioning.csv'}, "
          f"{', '.join(p.name for p in plots)} and the part programs positioning-AXIS.nc in {out}; "
          f"{doc['test']['timing']['command_wall_s']:.1f} s wall in all")
    return 0 if all(a["status"] == "ok" for rec in doc["setups"].values() for a in rec["axes"].values()) else 1
