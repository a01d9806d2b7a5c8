"""What one run produced: :class:`RunResult`, the loop's output and every analysis's input."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..scenario import Scenario

__all__ = ["RunResult", "VIOLATION_STRIDE", "first_with_blackouts"]

# The coupling violation is a statistic of the physics, not a signal the loop uses:
# sampling it every 10th cycle keeps its RMS honest at a tenth of the cost.
VIOLATION_STRIDE = 10


@dataclass
class RunResult:
    """Everything one run produced, SI units, one row per control cycle."""

    scenario: Scenario
    t_s: np.ndarray
    reference_m: np.ndarray
    true_m: np.ndarray
    encoder_m: np.ndarray
    feedback_m: np.ndarray
    voltage_v: np.ndarray
    carriage_m: np.ndarray
    coupling_violation_m: np.ndarray | None   # every VIOLATION_STRIDE-th cycle
    measurements: np.ndarray          # sensor log rows (see Sensor.log)
    wall_time_s: float
    interrupted: bool = False
    sensor_stats: dict = field(default_factory=dict)
    model: object = None
    metrics: dict | None = None       # compute_metrics(), when the caller asked for it (twin.run)
    status: str = "ok"                # "ok" | "safe-stop" | "interrupted" (twin.sim.loop)
    stop_reason: str | None = None    # twin.sim.safety.STOP_REASONS, for a safe stop
    stop_time_s: float | None = None  # when the stop was triggered
    voltage_limited: np.ndarray | None = None   # per cycle: a voltage at its limit or held by anti-windup
    estimator_stats: dict = field(default_factory=dict)   # rejected / reacquired / stale samples
    safety: dict = field(default_factory=dict)            # SafetyMonitor.summary()
    #: camera runs: (capture cycle, downsampled frame, detected target (u, v) px or None), every few frames
    camera_frames: list = field(default_factory=list)

    @property
    def n(self) -> int:
        return len(self.t_s)

    @property
    def planar_error_um(self) -> np.ndarray:
        """|reference - true| at every cycle, um (what ``rms_planar_error_um`` summarises)."""
        return np.linalg.norm(self.reference_m - self.true_m, axis=1) * 1e6


def first_with_blackouts(results) -> RunResult | None:
    """The first of ``results`` whose vision had blackouts (a set-up on the encoders runs
    without the sensor's faults, so a comparison's first row may have none); None if none did."""
    return next((r for r in results if r.scenario.sensor.blackouts), None)
