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

The two tables must be the same (the runs are deterministic wherever they run).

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


def measure(settings: list[str] = ()) -> dict:
    """Serial and parallel demo; ``settings``: ``KEY=VALUE`` overrides for both (a variant)."""
    extra = [a for kv in settings for a in ("--set", kv)]
    with tempfile.TemporaryDirectory(prefix="twin-bench-demo-") as tmp:
        serial_s, serial_cpu, serial = _twin(["--workers", "1", "--set", 'sensor.render_worker="off"', *extra],
                                             Path(tmp) / "serial")
        parallel_s, parallel_cpu, parallel = _twin(extra, Path(tmp) / "parallel")
    cores = usable_cores()
    return {"serial_s": serial_s, "parallel_s": parallel_s, "demo_parallel_over_serial": parallel_s / serial_s,
            "serial_cpu_s": serial_cpu, "parallel_cpu_s": parallel_cpu, "cores": cores,
            # the serial run's CPU spread perfectly over the cores, with nothing left serial
            "demo_parallel_over_serial_bound": min(1.0, serial_cpu / cores / serial_s),
            "same_table": serial == parallel, "table_um": parallel}


def main(settings: list[str] = ()) -> dict:
    r = measure(settings)
    print("make demo (twin compare as-built, its default set-ups, plot and recording"
          + (f"; {' '.join(settings)}" if settings else "") + "), wall time from outside:")
    print(f"  serial (one set-up after another, frames in the loop)  {r['serial_s']:7.1f} s   "
          f"(CPU of all its processes {r['serial_cpu_s']:.1f} s)")
    print(f"  parallel (set-ups over the cores, a worker each)        {r['parallel_s']:7.1f} s   "
          f"(CPU {r['parallel_cpu_s']:.1f} s)")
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
