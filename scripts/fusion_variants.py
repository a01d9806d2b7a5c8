#!/usr/bin/env python
"""The fusion on machines and paths it was not tuned on: the beyond-the-circle table.

Each variant is one ``twin compare`` (emulated vision) of the set-ups a machine builder would
weigh against each other: the encoder path with a table measured on the same machine and path
(``encoder-pi+compensation``: a calibration pass first), the modified Smith predictor with its
corrector (``smith+corrector``), the fusion learning from nothing (``fusion``) and the fusion
starting from that table (``fusion+compensation``: the table is the fusion's own best case,
and it may start from it).  The claim checked, per variant: the fusion that starts from the
table is never worse, RMS or peak, than the better of the other two by more than 10 % or
0.1 um.  The figures are the scenario's own (true planar error after its warm-up; on a part
program over its feed moves, the contour error CNC users judge by).

    python scripts/fusion_variants.py [--only NAME,...] [--workers N] [--out DIR]

Writes ``DIR/variants.json`` (every figure) and ``DIR/variants.md`` (the table), default
``results/fusion-variants``; prints the table as it goes.  About 4 minutes on two cores.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from twin.analyses.compare import compare  # noqa: E402
from twin.analyses.engine import Pool  # noqa: E402
from twin.scenario import load_scenario  # noqa: E402

SETUPS = ["encoder-pi+compensation", "smith+corrector", "fusion", "fusion+compensation"]
EMULATED = ["sensor.kind='emulated'"]
SLOW_VISION = ["sensor.delay_ms=300", "sensor.interval_cycles=150"]
RANDOM = ["trajectory.kind='random'", "trajectory.axis='xy'", "trajectory.amplitude_mm=5", "trajectory.bandwidth_hz=0.3",
          "run.duration_s=30"]

#: (name, scenario, overrides): machines, paths and vision timings the fusion was not tuned on
VARIANTS = [
    ("as-built circle", "as-built", []),
    ("+ cyclic lead error 3 um", "as-built", ["machine.periodic_lead_error_um=3"]),
    ("+ squareness 1000 urad", "as-built", ["machine.squareness_urad=1000"]),
    ("+ lead error 100 / -60 um", "as-built", ["machine.lead_error_um=[100, -60]"]),
    ("+ straightness 30 um", "as-built", ["machine.straightness_um=30"]),
    ("+ backlash 50 um", "as-built", ["machine.backlash_um=50"]),
    ("+ backlash 10 / 30 um", "as-built", ["machine.backlash_um=[10, 30]"]),
    ("+ X carriage cyclic yaw 50 urad", "as-built", ["machine.yaw_cyclic_urad=[50, 0]"]),
    ("+ thermal ramp 2 ppm/s", "as-built", ["machine.thermal_ramp_ppm_per_s=2"]),
    ("as-built, vision 300 ms / 150 cycles", "as-built", SLOW_VISION),
    ("ballscrew stage circle", "ballscrew-stage", []),
    ("as-built, random path", "as-built", RANDOM),
    ("part program", "part-program", []),
    ("part program mirrored (square corner left)", "part-program",
     [f"trajectory.path='{ROOT / 'scenarios' / 'part-program-mirrored.nc'}'"]),
    ("part program + cyclic 3 um", "part-program", ["machine.periodic_lead_error_um=3"]),
    ("part program, vision 300 ms / 150", "part-program", SLOW_VISION),
    ("test piece", "test-piece", []),
    ("test piece + backlash 50, cyclic 2 um", "test-piece", ["machine.backlash_um=50",
                                                            "machine.periodic_lead_error_um=2"]),
]


def figures(m: dict) -> tuple[float | None, float | None]:
    """(RMS, peak) um a variant is judged by: feed contour on a part program, else true planar."""
    if m.get("status") != "ok":
        return None, None
    if m.get("trajectory") == "file":
        return m["rms_feed_contour_error_um"], m["max_feed_contour_error_um"]
    return m["rms_planar_error_um"], m["max_planar_error_um"]


def holds(ours: float | None, best: float | None) -> bool:
    """Within 10 % or 0.1 um of the better of the others."""
    return ours is not None and best is not None and ours <= max(1.1 * best, best + 0.1)


def judge(row: dict) -> dict:
    others = [row[n] for n in ("encoder-pi+compensation", "smith+corrector") if row[n][0] is not None]
    best = (min(o[0] for o in others), min(o[1] for o in others)) if others else (None, None)
    ours = row["fusion+compensation"]
    return {"best_other": best, "rms_holds": holds(ours[0], best[0]), "peak_holds": holds(ours[1], best[1])}


def cell(v) -> str:
    return "-" if v is None else f"{v:.2f}"


def table(results: list[dict]) -> str:
    head = ("| variant | figure | " + " | ".join(SETUPS) + " | holds |\n|---|---|" + "---|" * len(SETUPS) + "---|")
    lines = [head]
    for r in results:
        kind = "feed contour" if r["file"] else "planar"
        cells = " | ".join(f"{cell(r['setups'][n][0])} / {cell(r['setups'][n][1])}" for n in SETUPS)
        ok = "yes" if r["rms_holds"] and r["peak_holds"] else ("RMS only" if r["rms_holds"] else
                                                              "peak only" if r["peak_holds"] else "no")
        lines.append(f"| {r['name']} | {kind} | {cells} | {ok} |")
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--only", help="comma-separated variant names (default: all)")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--out", default=str(ROOT / "results" / "fusion-variants"))
    args = ap.parse_args(argv)
    chosen = VARIANTS if not args.only else [v for v in VARIANTS if v[0] in args.only.split(",")]
    if not chosen:
        print(f"--only {args.only!r}: no such variant; they are: {', '.join(v[0] for v in VARIANTS)}", file=sys.stderr)
        return 2
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    results = []
    t0 = time.time()
    with Pool(args.workers) as pool:
        for i, (name, scenario, overrides) in enumerate(chosen, start=1):
            s = load_scenario(scenario, EMULATED + overrides)
            rows = compare(s, SETUPS, pool=pool, table_path=out / f"table-{i:02d}.json")
            setups = {n: figures(m) for n, _, m in rows}
            result = {"name": name, "scenario": scenario, "overrides": overrides,
                      "file": s.trajectory.kind == "file", "setups": setups,
                      "status": {n: m["status"] for n, _, m in rows}}
            result.update(judge(setups))
            results.append(result)
            print(f"[{i}/{len(chosen)} {time.time() - t0:.0f} s] {name}: "
                  + ", ".join(f"{n} {cell(v[0])} / {cell(v[1])}" for n, v in setups.items())
                  + f"  -> {'holds' if result['rms_holds'] and result['peak_holds'] else 'DOES NOT HOLD'}",
                  flush=True)
            (out / "variants.json").write_text(json.dumps(results, indent=2) + "\n")   # what it has, if cut short
    text = table(results)
    (out / "variants.md").write_text(text + "\n")
    print(text)
    failed = [r["name"] for r in results if not (r["rms_holds"] and r["peak_holds"])]
    print(f"{len(results) - len(failed)} of {len(results)} variants hold"
          + (f"; not: {', '.join(failed)}" if failed else ""))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
