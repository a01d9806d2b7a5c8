"""The one simulation loop: where plant, sensor, controller and recorder meet.

Every control cycle k (period T)::

    y_true(k), y_enc(k)          read the plant (depends on inputs up to k-1)
    released = sensor.poll(k)    capture if due; measurements whose delay has passed
    u(k) = controller(k, ...)    PI on the feedback estimate
    plant.step(u(k))             physics for one period

An interrupted run (Ctrl-C) keeps the cycles done so far: :func:`simulate` returns a
:class:`RunResult` marked ``interrupted`` rather than losing them.
"""

from __future__ import annotations

import time

import numpy as np

from ..scenario import Scenario
from .assembly import Parts, assemble
from .result import VIOLATION_STRIDE, RunResult

__all__ = ["simulate"]


def simulate(scenario: Scenario, progress=None, parts: Parts | None = None) -> RunResult:
    """Run a scenario headless and return its time series.

    Parameters
    ----------
    scenario : Scenario
    progress : callable, optional
        ``progress(k_done, n_total)`` called every few hundred cycles (a progress bar).
    parts : Parts, optional
        Pre-assembled parts (benchmarks reuse them).
    """
    s = scenario
    p = parts or assemble(s)
    n = s.n_cycles
    dt = s.control_period_s
    plant, sensor, controller, ref = p.plant, p.sensor, p.controller, p.reference
    plant.reset(ref[0])
    sensor.reset()
    controller.reset(plant.encoder_position_m() if sensor.kind == "encoder" else ref[0])
    has_violation = hasattr(plant, "coupling_violation_m")
    true = np.empty((n, 2))
    enc = np.empty((n, 2))
    fb = np.empty((n, 2))
    u_log = np.empty((n, 2))
    carriage = np.empty((n, 2))
    viol = np.empty(((n + VIOLATION_STRIDE - 1) // VIOLATION_STRIDE, 6)) if has_violation else None
    has_carriage = hasattr(plant, "carriage_position_m")
    done = 0
    interrupted = False
    t0 = time.perf_counter()
    try:
        for k in range(n):
            true[k] = plant.true_position_m()
            enc[k] = plant.encoder_position_m()
            released = sensor.poll(k, plant, ref[k])
            u, y_hat = controller.update(k, released)
            fb[k] = y_hat
            u_log[k] = u
            if has_carriage:
                carriage[k] = plant.carriage_position_m()
            if has_violation and k % VIOLATION_STRIDE == 0:
                viol[k // VIOLATION_STRIDE] = plant.coupling_violation_m()
            plant.step(u)
            done = k + 1
            if progress is not None and (done % 500 == 0 or done == n):
                progress(done, n)
    except KeyboardInterrupt:
        interrupted = True
    wall = time.perf_counter() - t0
    m = done
    return RunResult(
        scenario=s, t_s=np.arange(m) * dt, reference_m=ref[:m].copy(), true_m=true[:m], encoder_m=enc[:m],
        feedback_m=fb[:m], voltage_v=u_log[:m], carriage_m=carriage[:m] if has_carriage else true[:m],
        coupling_violation_m=viol[:(m + VIOLATION_STRIDE - 1) // VIOLATION_STRIDE] if has_violation else None,
        measurements=sensor.log_array(), wall_time_s=wall, interrupted=interrupted,
        sensor_stats={"frames": sensor.frames, "lost_frames": sensor.lost_frames},
        model=p.model, camera_frames=list(getattr(sensor, "frames_for_recording", ())),
    )
