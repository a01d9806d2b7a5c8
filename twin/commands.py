"""The higher-level ``twin`` commands (compare, lubrication, reproduce, ...), for the CLI.

EXTRA_COMMANDS maps a command name to (help, add_arguments(parser, scenario_args), run(args)).
"""

from __future__ import annotations

import json
from pathlib import Path

__all__ = ["EXTRA_COMMANDS"]


def _compare_args(q, scenario_args):
    scenario_args(q)
    q.add_argument("--controllers", default=None, metavar="A,B,...",
                   help="set-ups, default: " + ",".join(__import__("twin.compare", fromlist=["x"]).DEFAULT_SETUPS))
    q.add_argument("--out", metavar="DIR", help="output folder (default results/compare-SCENARIO)")
    q.add_argument("--rerun", metavar="FILE.rrd", help="also write a recording with every tool path")


def _compare(args) -> int:
    from .compare import DEFAULT_SETUPS, compare, format_table, plot_compare, write_csv  # noqa: PLC0415
    from .metrics import atomic_write_text  # noqa: PLC0415
    from .scenario import load_scenario  # noqa: PLC0415
    from .progress import cycle_progress  # noqa: PLC0415
    s = load_scenario(args.scenario, args.set)
    setups = [c.strip() for c in args.controllers.split(",")] if args.controllers else list(DEFAULT_SETUPS)
    out = Path(args.out) if args.out else Path("results") / f"compare-{s.name}"
    from .paths import check_writable  # noqa: PLC0415
    check_writable(out, "--out")
    check_writable(args.rerun, "--rerun", is_dir=False)

    def progress(name, i, n):
        return cycle_progress(f"[{i + 1}/{n}] {name}", s.n_cycles)

    rows = compare(s, setups, progress)
    out.mkdir(parents=True, exist_ok=True)
    print(format_table(rows))
    write_csv(rows, out / "compare.csv")
    atomic_write_text(out / "compare.json", json.dumps({n: m for n, _, m in rows}, indent=2) + "\n")
    plot_compare(rows, out / "compare.png")
    print(f"wrote {out / 'compare.csv'}, {out / 'compare.png'}")
    if args.rerun:
        from .recording import write_recording  # noqa: PLC0415
        best = min(rows[1:] or rows, key=lambda row: row[2]["rms_planar_error_um"])
        write_recording(best[1], Path(args.rerun), extra_paths={n: r for n, r, _ in rows})
        print(f"wrote {args.rerun} (open it with: rerun {args.rerun})")
    return 0


def _lubrication_args(q, scenario_args):
    q.add_argument("--drive-offset-v", type=float, default=0.1, help="amplifier offset that makes it drift")


def _lubrication(args) -> int:
    from .lubrication import lubrication_table  # noqa: PLC0415
    print("App. F: open loop, 20 V p-p 0.5 Hz sine on X, per lubrication state")
    print(f"{'friction':10s}{'p-p mm':>10s}{'published':>11s}{'drift mm/period':>17s}{'published':>11s}")
    for r in lubrication_table(args.drive_offset_v):
        print(f"{r['friction']:10s}{r['pp_mm']:10.2f}{r['published_pp_mm']:11.1f}"
              f"{r['drift_mm_per_period']:17.3f}{r['published_drift_mm_per_period']:11.1f}")
    return 0


def _reproduce_args(q, scenario_args):
    q.add_argument("tables", nargs="*", metavar="TABLE", help="e.g. 5-1 6-9 (default: every simulation table)")
    q.add_argument("--out", default="results/reproduce", metavar="DIR")
    q.add_argument("--workers", type=int, default=2)
    q.add_argument("--duration-s", type=float, default=None, help="simulated time per cell")


def _reproduce(args) -> int:
    from .reproduce import cli_main  # noqa: PLC0415
    return cli_main(args.tables or None, args.out, workers=args.workers, duration_s=args.duration_s)


EXTRA_COMMANDS: dict = {
    "reproduce": ("the dissertation's simulation tables, ours beside theirs", _reproduce_args, _reproduce),
    "compare": ("one scenario under several controller set-ups", _compare_args, _compare),
    "lubrication": ("App. F: open-loop swing and drift per lubrication state", _lubrication_args, _lubrication),
}


def _lazy(module: str, attr: str):
    """``module.attr`` imported when the command runs, not when the CLI starts."""
    def call(*args):
        import importlib  # noqa: PLC0415
        return getattr(importlib.import_module(module, __package__), attr)(*args)
    return call


# the analyses: their arguments and run functions live in their own modules
EXTRA_COMMANDS.update({
    "bode": ("closed-loop frequency response by sine dwell, baseline vs direct sensing",
             _lazy(".bode", "cli_args"), _lazy(".bode", "cli_run")),
    "sweep": ("a scenario over a grid of key values, in parallel, one CSV",
              _lazy(".sweep", "cli_args"), _lazy(".sweep", "cli_run")),
    "aliasing": ("a reference above the vision Nyquist frequency: the alias and the beat",
                 _lazy(".aliasing", "cli_args"), _lazy(".aliasing", "cli_run")),
    "stability": ("largest model input corrector gain Kp2 from the periodic loop's poles; mismatch map",
                  _lazy(".stability", "add_arguments"), _lazy(".stability", "cli")),
    "tradeoff": ("Fig. 7-1: frames averaged vs vision error, prediction error and tracking error",
                 _lazy(".tradeoff", "add_arguments"), _lazy(".tradeoff", "cli")),
    "drift": ("a plant whose lubrication changes mid-run: residual with and without the corrector",
              _lazy(".drift", "add_arguments"), _lazy(".drift", "cli")),
})
