"""Run every benchmark, print each ratio against its aim, write ``results/bench.json``.

Every ratio is measured against a baseline taken in the same run on the same machine.
``python -m benchmarks [NAME ...]`` runs some of them (loop, camera, demo).
"""

import importlib
import json
import os
import sys
import time
from pathlib import Path

from twin.paths import atomic_write_text

BENCHES = ("bench_loop", "bench_camera", "bench_demo")
OUT = Path("results") / "bench.json"


def _aims(fig: dict) -> list[tuple[str, float, str, float]]:
    """(figure, value, comparison, aim) for every ratio the issue names."""
    rows = []
    for key, op, aim in (("camera_loop_rtf_10hz", ">=", 8.0), ("camera_loop_rtf_30hz", ">=", 3.0),
                         ("measurement_over_bare_render", "<=", 1.2),
                         ("roi_measurement_over_bare_full_render", "<=", 1.0),
                         ("demo_parallel_over_serial", "<=", 0.6)):
        if key in fig:
            rows.append((key, fig[key], op, aim))
    loop = fig.get("loop", {})
    for name, ratio in fig.get("loop_over_bare", {}).items():
        rows.append((f"loop_over_bare[{name}]", ratio, "<=", loop[name]["aim"]))
    return rows


def main(names) -> int:
    figures: dict = {"load_before": os.getloadavg()}
    t0 = time.perf_counter()
    for name in names:
        mod = importlib.import_module(f"benchmarks.{name}")
        figures.update(mod.main() or {})
        print()
    figures["load_after"] = os.getloadavg()
    figures["bench_wall_s"] = time.perf_counter() - t0
    print("aims (each ratio against a baseline measured in this run):")
    met = True
    for key, value, op, aim in _aims(figures):
        ok = value >= aim if op == ">=" else value <= aim
        met &= ok
        print(f"  {key:46s}{value:8.2f}   aim {op} {aim:<5g} {'ok' if ok else 'MISSED'}")
    if "serial_parallel_identical" in figures:
        same = all(figures["serial_parallel_identical"].values())
        met &= same
        print(f"  {'camera loop vs worker: bit-identical metrics':46s}{'yes' if same else 'NO':>8s}")
    la, lb = figures["load_before"], figures["load_after"]
    print(f"  machine load (1/5/15 min) before {la[0]:.2f} {la[1]:.2f} {la[2]:.2f}, after {lb[0]:.2f} {lb[1]:.2f} {lb[2]:.2f}")
    OUT.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_text(OUT, json.dumps(figures, indent=2, default=float) + "\n")
    print(f"wrote {OUT}")
    return 0 if met else 1


if __name__ == "__main__":
    picked = [f"bench_{n.removeprefix('bench_')}" for n in sys.argv[1:]] or list(BENCHES)
    unknown = [n for n in picked if n not in BENCHES]
    if unknown:
        print(f"unknown benchmark {', '.join(unknown)}: use {', '.join(b.removeprefix('bench_') for b in BENCHES)}")
        raise SystemExit(2)
    # a missed aim is a figure, not a failure of the command: the figures are the output
    main(picked)
