"""``make demo`` in parallel against its serial run.

Both are the demo's own command, ``twin compare as-built`` with its plot and recording,
timed from outside as a user waits for it:

- serial: the set-ups one after another, every frame rendered in the loop
  (``--workers 1 --set sensor.render_worker="off"``: the demo before the set-ups ran in
  parallel);
- parallel: the demo as it runs now (set-ups over the cores, one local worker per core,
  each measuring its frames in its own loop, the calibration pass beside the others).

The serial run is not one core's work: the software renderer (Mesa's llvmpipe) rasterises
on every core, so its CPU time over its wall time says how far apart the two can be at
best: parallel / serial >= (CPU / cores) / serial wall, printed as the bound.

The tables must all be the same (the runs are deterministic wherever they run).  Each kind
runs ``REPEATS`` times, in turn, and the fastest counts: a shared host's speed wanders by
a fifth between runs (the same command, 24-30 s), more than the differences measured.

Run ``python -m benchmarks.bench_demo`` (or ``make bench``); ``--set KEY=VALUE`` measures a
variant of the demo (``--set sensor.roi_px=192``: the camera set-ups on a region of interest).
"""

from __future__ import annotations

import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from twin.sensing.frame_worker import usable_cores

__all__ = ["AIM", "measure", "main"]

AIM = 0.6
#: runs of each kind; the fastest counts (a shared host's speed wanders by 20 % between runs)
REPEATS = 2
DEMO = ["compare", "as-built"]


def _twin(args: list[str], out: Path) -> tuple[float, float, dict]:
    """(wall s, CPU s of the command and every process it started, its table)."""
    cmd = [sys.executable, "-m", "twin.cli", *DEMO, "--out", str(out), "--rerun", str(out / "as-built.rrd"), *args]
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, env=dict(os.environ))
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    table = json.loads((out / "compare.json").read_text())
    return wall, cpu, {n: (m["rms_planar_error_um"], m["max_planar_error_um"]) for n, m in table.items()}


def measure(settings: list[str] = (), repeats: int = REPEATS) -> dict:
    """Serial and parallel demo, each the fastest of ``repeats`` (taken in turn, so both see
    the same spells of a shared host's speed); ``settings``: ``KEY=VALUE`` overrides for
    both (a variant)."""
    extra = [a for kv in settings for a in ("--set", kv)]
    serial_runs, parallel_runs = [], []
    with tempfile.TemporaryDirectory(prefix="twin-bench-demo-") as tmp:
        for i in range(repeats):
            serial_runs.append(_twin(["--workers", "1", "--set", 'sensor.render_worker="off"', *extra],
                                     Path(tmp) / f"serial{i}"))
            parallel_runs.append(_twin(extra, Path(tmp) / f"parallel{i}"))
    serial_s, serial_cpu, serial = min(serial_runs, key=lambda r: r[0])
    parallel_s, parallel_cpu, parallel = min(parallel_runs, key=lambda r: r[0])
    cores = usable_cores()
    return {"serial_s": serial_s, "parallel_s": parallel_s, "demo_parallel_over_serial": parallel_s / serial_s,
            "serial_cpu_s": serial_cpu, "parallel_cpu_s": parallel_cpu, "cores": cores, "repeats": repeats,
            "serial_walls_s": [r[0] for r in serial_runs], "parallel_walls_s": [r[0] for r in parallel_runs],
            # the serial run's CPU spread perfectly over the cores, with nothing left serial
            "demo_parallel_over_serial_bound": min(1.0, serial_cpu / cores / serial_s),
            "same_table": all(r[2] == serial for r in serial_runs + parallel_runs), "table_um": parallel}


def main(settings: list[str] = ()) -> dict:
    r = measure(settings)
    print("make demo (twin compare as-built, its default set-ups, plot and recording"
          + (f"; {' '.join(settings)}" if settings else "") + "), wall time from outside:")

    def walls(key):
        return " / ".join(f"{w:.1f}" for w in r[key])

    print(f"  serial (one set-up after another, frames in the loop)  {r['serial_s']:7.1f} s   "
          f"(CPU of all its processes {r['serial_cpu_s']:.1f} s; fastest of {walls('serial_walls_s')} s)")
    print(f"  parallel (set-ups over the cores, a worker each)        {r['parallel_s']:7.1f} s   "
          f"(CPU {r['parallel_cpu_s']:.1f} s; fastest of {walls('parallel_walls_s')} s)")
    ok = "ok" if r["demo_parallel_over_serial"] <= AIM else "MISSED"
    print(f"  parallel / serial {r['demo_parallel_over_serial']:.2f}x  (aim <= {AIM}x: {ok}; at best "
          f"{r['demo_parallel_over_serial_bound']:.2f}x on {r['cores']} cores: the serial run's CPU over them); "
          f"same table: {'yes' if r['same_table'] else 'NO'}")
    return r


if __name__ == "__main__":  # pragma: no cover
    import argparse
    parser = argparse.ArgumentParser(description="make demo in parallel against its serial run")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                        help="a scenario override for both runs (a variant, e.g. sensor.roi_px=192)")
    main(parser.parse_args().set)
