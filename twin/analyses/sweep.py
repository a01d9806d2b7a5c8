"""``twin sweep``: a scenario over the cartesian product of key values, in parallel, one CSV.

    twin sweep default --grid sensor.delay_ms=0,100,200 --grid controller.kind=smith,modified-smith

Each ``--grid KEY=V1,V2,...`` names a scenario key (as ``--set`` does) and its values
(TOML each; bare words are strings; commas inside ``[...]`` or quotes do not split).  The
grid is the product of all of them, last key fastest.  Every case's scenario is built,
and so validated, before anything runs; one representative of each distinct build (plant,
sensor, controller, rate) is also assembled, so a bad value fails at once with the usual
one-line exit-2 error and nothing written.

Cases run in a process pool over the machine's cores (``workers``) with a progress bar.
Each finished case is appended to ``DIR/sweep.csv`` at once (so an interrupted sweep keeps
the cases it finished); at the end the file is rewritten in grid order.  The CSV has one
row per case: ``case``, the grid keys, then the main metrics with the vision block
flattened (``vision_frames``, ...).  Wall-clock columns are left out: the file of a given
grid is the same byte for byte whatever the number of workers.

A caller may pass its own ``case_fn(scenario) -> dict`` (a top-level, picklable function)
to :func:`run_sweep` to compute other columns per case (the analyses do).

Examples
--------
>>> parse_grid(["sensor.delay_ms=0,100", "controller.kind=smith,modified-smith"])
[('sensor.delay_ms', [0, 100]), ('controller.kind', ['smith', 'modified-smith'])]
>>> split_values('[0, 1],[2, 3],"a,b"')
['[0, 1]', '[2, 3]', '"a,b"']
"""

from __future__ import annotations

import csv
import itertools
import json
import math
import os
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

from ..errors import ScenarioError, UsageError
from ..paths import check_writable
from ..sim.checks import aliasing_message
from .engine import Pool

__all__ = [
    "METRIC_COLUMNS",
    "split_values",
    "parse_grid",
    "SweepCase",
    "build_cases",
    "precheck",
    "aliasing_warning",
    "metrics_row",
    "run_sweep",
    "SweepResult",
    "format_summary",
]

# the main metrics, vision flattened; fixed so every row has the same columns
METRIC_COLUMNS = [
    "plant", "sensor", "controller", "trajectory",
    "rms_planar_error_um", "max_planar_error_um", "rms_axis_error_x_um", "rms_axis_error_y_um",
    "encoder_believed_rms_error_um", "rms_true_minus_encoder_um", "max_abs_voltage_v",
    "vision_frames", "vision_lost_frames", "vision_measurements", "vision_rms_measurement_error_um",
    "vision_max_measurement_error_um", "vision_delay_ms", "vision_interval_cycles",
    "worst_coupling_violation_um", "duration_s", "aliasing",
]


def split_values(text: str) -> list[str]:
    """Split on commas outside brackets and quotes."""
    out, depth, quote, cur = [], 0, None, []
    for ch in text:
        if quote:
            if ch == quote:
                quote = None
        elif ch in "\"'":
            quote = ch
        elif ch in "[{":
            depth += 1
        elif ch in "]}":
            depth -= 1
        elif ch == "," and depth == 0:
            out.append("".join(cur).strip())
            cur = []
            continue
        cur.append(ch)
    out.append("".join(cur).strip())
    return out


def parse_grid(specs) -> list[tuple[str, list]]:
    """``["key=v1,v2", ...]`` -> ``[(key, [v1, v2]), ...]`` with TOML values (bare words: strings)."""
    from ..scenario import SECTIONS, parse_override  # noqa: PLC0415
    grid, seen = [], set()
    for spec in specs:
        if "=" not in spec:
            raise ScenarioError(f"--grid '{spec}': expected KEY=V1,V2,..., e.g. --grid sensor.delay_ms=0,100,200")
        key, _, values = spec.partition("=")
        key = key.strip()
        if key in seen:
            raise ScenarioError(f"--grid {key}: given twice (list all its values in one --grid)")
        seen.add(key)
        parts = split_values(values)
        if not values.strip() or any(not p for p in parts):
            raise ScenarioError(f"--grid '{spec}': empty value (give V1,V2,... with no empty entries)")
        vals = [parse_override(f"{key}={p}")[2] for p in parts]
        section = key.split(".")[0]
        if section not in SECTIONS:
            raise ScenarioError(f"--grid {key}: unknown section [{section}]; allowed: {', '.join(SECTIONS)}")
        grid.append((key, vals))
    if not grid:
        raise UsageError("twin sweep: give at least one --grid KEY=V1,V2,...")
    return grid


def _toml(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, list):
        return "[" + ", ".join(_toml(x) for x in v) + "]"
    return repr(v)


def _cell(v) -> str:
    if isinstance(v, float):
        return f"{v:.6g}"
    if isinstance(v, list):
        return _toml(v)
    return str(v)


@dataclass
class SweepCase:
    index: int
    values: dict          # grid key -> value (as the scenario holds it)
    scenario: object


def build_cases(scenario: str, grid: list[tuple[str, list]], overrides=()) -> list[SweepCase]:
    """Every case's validated scenario, in grid order (a bad key or value raises here)."""
    from ..scenario import load_scenario  # noqa: PLC0415
    load_scenario(scenario, list(overrides))       # the base alone first: its own errors
    keys = [k for k, _ in grid]
    cases = []
    for i, combo in enumerate(itertools.product(*[v for _, v in grid])):
        sets = list(overrides) + [f"{k}={_toml(v)}" for k, v in zip(keys, combo)]
        try:
            s = load_scenario(scenario, sets)
        except ScenarioError as exc:
            where = ", ".join(f"{k}={_toml(v)}" for k, v in zip(keys, combo))
            raise ScenarioError(f"--grid case {where}: {exc}") from None
        values = {k: getattr(getattr(s, k.split(".")[0]), k.split(".")[1]) for k in keys}
        cases.append(SweepCase(i, values, s))
    return cases


def precheck(cases: list[SweepCase]) -> None:
    """Assemble one case of each distinct build so errors found there come before any run.

    Also identifies the MuJoCo drive once, here, rather than in every worker.
    """
    from ..sim.assembly import assemble  # noqa: PLC0415
    seen = set()
    for c in cases:
        s = c.scenario
        sig = (s.plant.kind, s.sensor.kind, s.controller.kind, s.controller.model, s.machine.friction,
               s.run.control_rate_hz)
        if sig in seen:
            continue
        seen.add(sig)
        short = s.replace(run={"duration_s": min(s.run.duration_s, 0.05), "warmup_s": 0.0})
        try:
            assemble(short)
        except UsageError as exc:
            where = ", ".join(f"{k}={_toml(v)}" for k, v in c.values.items())
            raise UsageError(f"--grid case {where}: {exc}") from None


def aliasing_warning(cases: list[SweepCase]) -> str | None:
    """One line for the cases whose reference exceeds the vision Nyquist frequency."""
    hits = [(c, aliasing_message(c.scenario)) for c in cases]
    hits = [(c, m) for c, m in hits if m]
    if not hits:
        return None
    c, m = hits[0]
    where = ", ".join(f"{k}={_toml(v)}" for k, v in c.values.items())
    return f"{len(hits)} of {len(cases)} cases alias; e.g. case {c.index} ({where}): {m}"


def metrics_row(s) -> dict:
    """The default per-case function: run the scenario, flatten the main metrics."""
    from ..sim.loop import simulate  # noqa: PLC0415
    from ..sim.metrics import compute_metrics  # noqa: PLC0415
    r = simulate(s)
    m = compute_metrics(r)
    v = m.get("vision") or {}
    row = {k: m.get(k) for k in METRIC_COLUMNS if k in m}
    row["rms_axis_error_x_um"] = m["rms_axis_error_um"]["x"]
    row["rms_axis_error_y_um"] = m["rms_axis_error_um"]["y"]
    for k in ("frames", "lost_frames", "measurements", "rms_measurement_error_um", "max_measurement_error_um",
              "delay_ms", "interval_cycles"):
        row[f"vision_{k}"] = v.get(k, "")
    cv = m.get("coupling_violation_rms_um")
    row["worst_coupling_violation_um"] = max(cv.values()) if cv else ""
    row["aliasing"] = int(aliasing_message(s) is not None)
    row["_interrupted"] = bool(r.interrupted)
    return row


def _run_case(task):
    index, case_fn, s = task
    try:
        return index, case_fn(s), None
    except KeyboardInterrupt:
        return index, None, "interrupted"
    except Exception as exc:  # noqa: BLE001 - one failed case must not lose the others
        return index, None, f"{type(exc).__name__}: {exc}"


@dataclass
class SweepResult:
    keys: list
    rows: list                 # dicts in grid order (finished cases only)
    n_cases: int
    failed: list = field(default_factory=list)     # (case index, message)
    interrupted: bool = False
    wall_time_s: float = 0.0
    csv_path: Path | None = None


def run_sweep(cases: list[SweepCase], keys: list[str], out_csv: Path | None = None, workers: int = 2,
              progress: bool = True, case_fn=metrics_row, columns=None) -> SweepResult:
    """Run every case; rows appended to ``out_csv`` as they finish, rewritten in order at the end.

    ``case_fn(scenario) -> dict`` must be a top-level function (it is sent to the workers).
    ``columns``: the metric columns (default :data:`METRIC_COLUMNS` for :func:`metrics_row`,
    else the keys of the first row).
    """
    t0 = time.perf_counter()
    header = None
    if columns is None and case_fn is metrics_row:
        columns = METRIC_COLUMNS
    if columns is not None:
        header = ["case", *keys, *columns, "error"]
    rows: dict = {}
    failed = []
    fh = writer = None
    if out_csv is not None:
        out_csv = Path(out_csv)
        out_csv.parent.mkdir(parents=True, exist_ok=True)
        fh = open(out_csv, "w", newline="")
        writer = csv.writer(fh)
        if header:
            writer.writerow(header)
            fh.flush()

    def emit(index, row, err):
        nonlocal header
        case = cases_by_index[index]
        if err is None and row.pop("_interrupted", False):
            raise KeyboardInterrupt
        if err is not None:
            failed.append((index, err))
            row = {}
        rows[index] = (row, err)
        if header is None:
            if err is not None:
                return              # columns unknown until a case succeeds; the final rewrite has it
            header = ["case", *keys, *(k for k in row if not k.startswith("_")), "error"]
            if writer:
                writer.writerow(header)
                for i, (r0, e0) in rows.items():
                    if e0 is not None:
                        writer.writerow(_line(header, cases_by_index[i], r0, e0))
        if writer:
            writer.writerow(_line(header, case, row, err))
            fh.flush()

    cases_by_index = {c.index: c for c in cases}
    bar = None
    if progress:
        from ..progress import progress_bar  # noqa: PLC0415
        bar = progress_bar(len(cases), "sweep", "case")
    interrupted = False
    tasks = [(c.index, case_fn, c.scenario) for c in cases]
    try:
        with Pool(workers) as pool:
            for index, row, err in pool.map_unordered(_run_case, tasks):
                if err == "interrupted":
                    raise KeyboardInterrupt
                emit(index, row, err)
                if bar:
                    bar.update()
    except KeyboardInterrupt:
        interrupted = True
    finally:
        if bar:
            bar.close()
        if fh:
            fh.close()
    if header is None:
        header = ["case", *keys, "error"]
    if out_csv is not None and rows:
        # the same file whatever the order the workers finished in
        tmp = out_csv.with_name(out_csv.name + ".tmp")
        with open(tmp, "w", newline="") as f2:
            w = csv.writer(f2)
            w.writerow(header)
            for i in sorted(rows):
                row, err = rows[i]
                w.writerow(_line(header, cases_by_index[i], row, err))
        os.replace(tmp, out_csv)
    result_rows = []
    for i in sorted(rows):
        row, err = rows[i]
        result_rows.append({"case": i, **cases_by_index[i].values, **row, "error": err or ""})
    return SweepResult(keys, result_rows, len(cases), failed, interrupted, time.perf_counter() - t0, out_csv)


def _line(header, case: SweepCase, row: dict, err) -> list:
    vals = {"case": case.index, **case.values, **row, "error": err or ""}
    out = []
    for k in header:
        v = vals.get(k, "")
        out.append("" if v is None or (isinstance(v, float) and math.isnan(v)) else _cell(v))
    return out


def format_summary(res: SweepResult, metric: str = "rms_planar_error_um", limit: int = 40) -> str:
    """One line per case: the grid values and the headline metric."""
    keys = res.keys
    widths = [max(len(k), 8) for k in keys]
    head = f"{'case':>5s}  " + "  ".join(f"{k:>{w}s}" for k, w in zip(keys, widths)) + f"  {metric:>20s}"
    lines = [head, "-" * len(head)]
    for r in res.rows[:limit]:
        v = r.get(metric, "")
        vtxt = f"{v:20.3f}" if isinstance(v, (int, float)) and v != "" else f"{(r['error'] or v)!s:>20s}"
        lines.append(f"{r['case']:5d}  " + "  ".join(f"{_cell(r[k]):>{w}s}" for k, w in zip(keys, widths)) + f"  {vtxt}")
    if len(res.rows) > limit:
        lines.append(f"  ... {len(res.rows) - limit} more in the CSV")
    return "\n".join(lines)


# -- command line ---------------------------------------------------------------------------

def add_arguments(q, scenario_args) -> None:
    """``twin sweep SCENARIO --grid KEY=V1,V2,... [--grid ...] [--set ...] [--out DIR] [--workers N]``"""
    scenario_args(q)
    q.add_argument("--grid", action="append", default=[], metavar="KEY=V1,V2,...",
                   help="a scenario key and its values (TOML each); repeat for more keys: the grid is the product")
    q.add_argument("--out", metavar="DIR", help="output folder (default results/sweep-SCENARIO)")
    q.add_argument("--workers", type=int, default=None, help="processes (default: every core)")
    q.add_argument("--metric", default="rms_planar_error_um", help="the column printed per case")


def run_command(args) -> int:
    from ..scenario import load_scenario  # noqa: PLC0415
    grid = parse_grid(args.grid)
    base = load_scenario(args.scenario, args.set)
    workers = args.workers if args.workers is not None else (os.cpu_count() or 1)
    if workers < 1:
        raise UsageError(f"--workers {workers}: at least 1")
    if args.metric not in METRIC_COLUMNS:
        raise UsageError(f"--metric {args.metric}: one of {', '.join(METRIC_COLUMNS)}")
    cases = build_cases(args.scenario, grid, args.set)
    precheck(cases)
    from ..sim.provenance import default_output_dir, write_provenance  # noqa: PLC0415
    out = Path(args.out) if args.out else default_output_dir(base, "sweep-", json.dumps(args.grid))
    check_writable(out, "--out")
    msg = aliasing_warning(cases)
    if msg:
        print(f"twin: warning: {msg}", file=sys.stderr)
    keys = [k for k, _ in grid]
    print(f"sweep {base.name}: {len(cases)} cases ({' x '.join(f'{len(v)} {k}' for k, v in grid)}), "
          f"{min(workers, len(cases))} workers", file=sys.stderr)
    write_provenance(out, base, args)
    res = run_sweep(cases, keys, out / "sweep.csv", workers=workers)
    print(format_summary(res, args.metric))
    tmp = out / "sweep.json.tmp"
    tmp.write_text(json.dumps({"scenario": base.name, "set": list(args.set), "grid": [[k, v] for k, v in grid],
                               "cases": len(cases), "finished": len(res.rows), "failed": res.failed,
                               "interrupted": res.interrupted, "workers": workers,
                               "wall_time_s": res.wall_time_s}, indent=2) + "\n")
    os.replace(tmp, out / "sweep.json")
    print(f"wrote {out / 'sweep.csv'} ({len(res.rows)} of {len(cases)} cases) in {res.wall_time_s:.1f} s")
    if res.interrupted:
        print(f"twin: interrupted: {out / 'sweep.csv'} holds the {len(res.rows)} cases finished", file=sys.stderr)
        return 130
    if res.failed:
        for i, err in res.failed:
            print(f"twin: case {i} failed: {err}", file=sys.stderr)
        return 1
    return 0
