"""Cost of the whole loop against bare physics, for the default encoder scenario.

Both are measured in this run on this machine.  The bare loop is ``mj_step`` over the
same physics steps on the same compiled model, replaying the voltages the loop applied:
the same motion, so the solver meets the same friction and contact constraints.  (A
table left at rest costs the solver about a quarter less, which would inflate the ratio:
2.5x instead of 1.9x here.)  What the ratio shows is the Python around the physics:
sensor, controller, logging, and the loop's ``mj_kinematics`` after each step, which the
bare loop leaves out.
"""

from __future__ import annotations

import time

import mujoco
import numpy as np

from twin.sim.assembly import assemble
from twin.sim.loop import simulate
from twin.scenario import load_scenario


def measure(duration_s: float = 10.0, repeats: int = 3) -> dict:
    s = load_scenario("default", [f"run.duration_s={duration_s}"])
    best_loop = float("inf")
    for _ in range(repeats):
        parts = assemble(s)
        t0 = time.perf_counter()
        run = simulate(s, parts=parts)
        best_loop = min(best_loop, time.perf_counter() - t0)
    table = assemble(s).plant
    m, d = table.model, table.data
    n, substeps = s.n_cycles, table.n_substeps
    ctrl = d.ctrl[table._ctrl_slice]          # one view, as the loop holds
    volts = list(run.voltage_v)

    def replay(steps):
        for k in range(steps):
            ctrl[:] = volts[k]
            mujoco.mj_step(m, d, nstep=substeps)

    # the replay must move the table as the loop did, or it is not the same physics
    table.reset(run.reference_m[0])
    replay(n - 1)
    drift_m = float(np.max(np.abs(table.carriage_position_m() - run.carriage_m[-1])))
    best_bare = float("inf")
    for _ in range(repeats):
        table.reset(run.reference_m[0])
        t0 = time.perf_counter()
        replay(n)
        best_bare = min(best_bare, time.perf_counter() - t0)
    return {"simulated_s": duration_s, "physics_steps": n * table.n_substeps, "loop_s": best_loop,
            "bare_mj_step_s": best_bare, "real_time_factor": duration_s / best_loop,
            "loop_over_bare": best_loop / best_bare, "replay_end_difference_m": drift_m}


def main() -> dict:
    r = measure()
    print("loop benchmark: default encoder scenario (10 s, 500 Hz control, "
          f"{r['physics_steps']} physics steps)")
    print(f"  whole loop         {r['loop_s'] * 1e3:8.1f} ms   real-time factor {r['real_time_factor']:.1f}x")
    print(f"  bare mj_step loop  {r['bare_mj_step_s'] * 1e3:8.1f} ms")
    print(f"  loop / bare        {r['loop_over_bare']:8.2f}x")
    print(f"  (bare loop replays the loop's voltages; carriages at the last cycle differ by "
          f"{r['replay_end_difference_m'] * 1e6:.2f} um)")
    return r


if __name__ == "__main__":
    main()
