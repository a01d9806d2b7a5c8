"""The task engine's overhead: a tolerance study on 2 local Dask workers against the same cases
one after another in this process, both measured in this run.

    python -m benchmarks.bench_engine [--samples 200] [--out DIR]

The study is ``twin montecarlo as-built`` on emulated vision: machines drawn around the
as-built table, encoder PI and Smith + corrector on each.  The times are the engine's run
of the cases (``wall_time_s`` in ``montecarlo.json``: from the first case handed over to
the last one written, cluster start and shutdown included); the set-up before it
(validation, identification) and the plot after it are the same in both and left out.

    overhead = wall(2 workers) x 2 / wall(1 process) - 1

is what the engine costs beyond perfect division over the workers: starting the local
cluster and its worker processes (each imports twin and MuJoCo), sending cases and
results, and the tail where one worker has finished and the other is still running.
The two CSVs must be the same bytes.  The machine's load average is printed beside: the
wall-clock ratio means something only on an otherwise idle machine.  Under Linux's
autogroup scheduling (``/proc/sys/kernel/sched_autogroup_enabled``) the CPU is shared
between sessions first, so while other sessions keep the cores busy this command's
session gets the same share whether it runs one process or three, and no engine can
divide the wall time by its workers.  The CPU seconds of all the
processes (this one and the ended workers) are printed too: their ratio is the engine's
extra work, which other load barely moves.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import tempfile
from pathlib import Path

from twin.cli import main as twin

VARY = ["machine.squareness_urad=normal(0,300)", "machine.lead_error_um=normal(0,40)",
        "machine.straightness_um=normal(0,10)", "machine.backlash_um=uniform(5,40)",
        "machine.thermal_growth_ppm=uniform(0,20)", "sensor.delay_ms=uniform(50,300)"]
SETUPS = "encoder-pi,smith+corrector"
# 4 s warm-up + 10 s measured: half a revolution of the 20 s circle, which holds the whole
# pattern of squareness, lead and thermal errors on a circle (they repeat every half turn)
# and one reversal of each axis (backlash); the full 24 s costs 1.7x the CPU
DURATION_S = 14.0


def _cpu_s() -> float:
    """CPU seconds of this process and of its children that have ended (the local workers)."""
    me, kids = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return me.ru_utime + me.ru_stime + kids.ru_utime + kids.ru_stime


def study_argv(samples: int, duration_s: float = DURATION_S) -> list[str]:
    argv = ["montecarlo", "as-built", "--samples", str(samples), "--set", "sensor.kind=emulated",
            "--set", f"run.duration_s={duration_s:g}", "--controllers", SETUPS]
    for v in VARY:
        argv += ["--vary", v]
    return argv


def idle_cost(seconds: float = 10.0, workers: int = 2) -> dict:
    """CPU the local cluster's housekeeping takes while no case runs (cores: CPU s per s)."""
    import time  # noqa: PLC0415

    import psutil  # noqa: PLC0415 - comes with distributed

    from twin.analyses.engine import Pool  # noqa: PLC0415
    with Pool(workers) as pool:
        pool._local_client(workers)
        pool._client.submit(sum, [1], pure=False).result()      # started and connected
        me, kids = psutil.Process(), psutil.Process().children()
        time.sleep(2.0)

        def used(p):
            t = p.cpu_times()
            return t.user + t.system
        a, ka = used(me), [used(k) for k in kids]
        time.sleep(seconds)
        b, kb = used(me), [used(k) for k in kids]
    return {"this_process": (b - a) / seconds, "workers": sorted(((y - x) / seconds for x, y in zip(ka, kb)),
                                                                  reverse=True)[:workers]}


def measure(samples: int = 10, out: Path | None = None, workers: int = 2, duration_s: float = DURATION_S) -> dict:
    out = Path(out) if out else Path(tempfile.mkdtemp(prefix="bench-engine-"))
    runs = {}
    for name, n in (("serial", 1), (f"local{workers}", workers)):
        load, cpu0 = os.getloadavg()[0], _cpu_s()
        status = twin([*study_argv(samples, duration_s), "--workers", str(n), "--out", str(out / name)])
        cpu = _cpu_s() - cpu0
        if status != 0:
            raise SystemExit(f"bench_engine: twin montecarlo exited {status}")
        rec = json.loads((out / name / "montecarlo.json").read_text())
        runs[name] = {"wall_s": rec["wall_time_s"], "cases": rec["cases"], "engine": rec["engine"],
                      "cpu_s": cpu, "load_before": load, "load_after": os.getloadavg()[0]}
    serial, par = runs["serial"], runs[f"local{workers}"]
    same = (out / "serial" / "montecarlo.csv").read_bytes() == (out / f"local{workers}" / "montecarlo.csv").read_bytes()
    return {"samples": samples, "cases": serial["cases"], "workers": workers, "runs": runs,
            "cases_per_s_serial": serial["cases"] / serial["wall_s"],
            "cases_per_s_parallel": par["cases"] / par["wall_s"],
            "speedup": serial["wall_s"] / par["wall_s"],
            "overhead": par["wall_s"] * workers / serial["wall_s"] - 1.0,
            "cpu_overhead": par["cpu_s"] / serial["cpu_s"] - 1.0, "csv_identical": same, "out": str(out)}


def main(argv=None) -> dict:
    p = argparse.ArgumentParser(prog="python -m benchmarks.bench_engine")
    p.add_argument("--samples", type=int, default=10, help="machines drawn (default 10; the issue's figure: 200)")
    p.add_argument("--duration-s", type=float, default=DURATION_S, help=f"simulated time per case (default {DURATION_S:g})")
    p.add_argument("--out", default=None, help="keep both studies here (default a temporary folder)")
    a = p.parse_args(argv)
    idle = idle_cost()
    print(f"engine housekeeping, idle: {idle['this_process']:.3f} of a core here (scheduler, nannies), "
          + ", ".join(f"{w:.3f}" for w in idle["workers"]) + " in the workers")
    r = measure(a.samples, a.out, duration_s=a.duration_s)
    r["idle"] = idle
    print(f"engine: {r['samples']} as-built machines x {SETUPS} = {r['cases']} cases (emulated vision, "
          f"{a.duration_s:g} s each)")
    for name, run in r["runs"].items():
        print(f"  {name:8s} {run['engine']:22s} {run['wall_s']:7.1f} s  {run['cases'] / run['wall_s']:5.2f} cases/s"
              f"  CPU {run['cpu_s']:7.1f} s  (load average {run['load_before']:.1f} -> {run['load_after']:.1f})")
    print(f"  speed-up {r['speedup']:.2f}x on {r['workers']} workers; engine overhead "
          f"{100 * r['overhead']:+.1f} % (wall x workers / serial - 1; aim <= 10 %); "
          f"CPU overhead {100 * r['cpu_overhead']:+.1f} %; CSV identical: {r['csv_identical']}  ({r['out']})")
    return r


if __name__ == "__main__":
    main()
