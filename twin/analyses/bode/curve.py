"""The dwells of one set-up as a frequency response: :class:`BodeCurve`, the -3 dB bandwidth, :func:`bode`."""

from __future__ import annotations

import math
import sys
from dataclasses import dataclass, field

import numpy as np

from .dwell import (
    SATURATED_FRACTION,
    SETUP_LABELS,
    SETUPS,
    DwellPoint,
    default_frequencies,
    dwell_scenario,
    run_dwell,
    setup_scenario,
    snap_frequency,
)

__all__ = ["BodeCurve", "bandwidth_hz", "bode", "warn_aliased_dwells"]


@dataclass
class BodeCurve:
    setup: str
    label: str
    controller: str
    sensor: str
    plant: str
    points: list = field(default_factory=list)
    interrupted: bool = False     # Ctrl-C: the points hold the dwells finished before it

    def sorted(self) -> list:
        return sorted(self.points, key=lambda p: p.frequency_hz)

    @property
    def frequencies(self) -> np.ndarray:
        return np.array([p.frequency_hz for p in self.sorted()])

    @property
    def gain_db(self) -> np.ndarray:
        return np.array([p.gain_db for p in self.sorted()])

    @property
    def phase_deg(self) -> np.ndarray:
        """Unwrapped across frequencies, starting from the branch nearest 0 deg."""
        ph = np.unwrap(np.radians([p.phase_deg for p in self.sorted()]))
        if ph.size:
            ph -= 2 * np.pi * np.round(ph[0] / (2 * np.pi))
        return np.degrees(ph)

    @property
    def bandwidth(self) -> tuple[float | None, str]:
        return bandwidth_hz(self.frequencies, self.gain_db)

    @property
    def first_saturated_hz(self) -> float | None:
        sat = [p.frequency_hz for p in self.sorted() if p.saturated]
        return sat[0] if sat else None

    @property
    def first_touch_hz(self) -> float | None:
        sat = [p.frequency_hz for p in self.sorted() if p.touches_limit]
        return sat[0] if sat else None

    def saturation_text(self) -> str:
        sat, touch = self.first_saturated_hz, self.first_touch_hz
        lim = f"{self.points[0].voltage_limit_v:g} V" if self.points else "the limit"
        if sat is None and touch is None:
            return "no saturation"
        parts = []
        if sat is not None:
            parts.append(f"saturates (>= {100 * SATURATED_FRACTION:g} % of the window at {lim}) from {sat:.2f} Hz")
        if touch is not None and (sat is None or touch < sat):
            parts.append(f"touches {lim} briefly from {touch:.2f} Hz")
        return "; ".join(parts)


def bandwidth_hz(f: np.ndarray, gain_db: np.ndarray, level_db: float = -3.0) -> tuple[float | None, str]:
    """(bandwidth, how): the first fall through ``level_db``, interpolated in dB vs log f.

    ``how`` is ``"interpolated"``, ``"below"`` (the first point is already under the
    level: bandwidth < f[0]) or ``"above"`` (never under it: bandwidth > f[-1]).
    """
    f = np.asarray(f, float)
    g = np.asarray(gain_db, float)
    if not f.size:
        return None, "above"
    if g[0] < level_db:
        return float(f[0]), "below"
    for i in range(1, len(f)):
        if g[i] < level_db <= g[i - 1]:
            x0, x1 = math.log10(f[i - 1]), math.log10(f[i])
            a = (g[i - 1] - level_db) / (g[i - 1] - g[i])
            return float(10 ** (x0 + a * (x1 - x0))), "interpolated"
    return float(f[-1]), "above"


def _bw_text(curve: BodeCurve) -> str:
    bw, how = curve.bandwidth
    if bw is None:
        return "n/a"
    return {"interpolated": f"{bw:.2f} Hz", "below": f"< {bw:g} Hz", "above": f"> {bw:g} Hz"}[how]


def bode(base, setups=SETUPS, frequencies=None, amplitude_mm: float = 1.0, camera: bool = False,
         workers: int = 2, progress: bool = True, delay_ms: float = 100.0, interval_cycles: int = 50,
         path_prediction: str = "interp2", corrector_gain: float = 1.0, warn: bool = True,
         scheduler: str | None = None, **plan) -> list[BodeCurve]:
    """Sine-dwell every frequency under every set-up; one :class:`BodeCurve` per set-up.

    Every dwell's scenario is built (and so validated) before any runs.  With
    ``workers > 1`` (or a ``scheduler``) dwells run on the task engine
    (:mod:`twin.analyses.engine`: spawned workers, so no GL context is shared), longest first.  Ctrl-C stops the sweep: the curves keep the dwells already finished
    and are marked ``interrupted``.
    """
    freqs = frequencies or default_frequencies()
    dt = base.control_period_s
    curves, tasks = [], []
    for name in setups:
        s = setup_scenario(base, name, camera, delay_ms, interval_cycles, path_prediction, corrector_gain)
        label = SETUP_LABELS[name] if name == "baseline" else (
            f"direct sensing: {delay_ms:g} ms | {interval_cycles} cycles, {s.controller_label}"
            + (f" {corrector_gain:g} V/mm" if corrector_gain > 0 else "") + f", {s.sensor.kind}")
        curves.append(BodeCurve(name, label, s.controller_label, s.sensor.kind, s.plant.kind))
        for f in sorted({snap_frequency(f, dt) for f in freqs}):
            ds, settle, n = dwell_scenario(s, f, amplitude_mm, **plan)
            tasks.append((name, ds, f, settle, n))
    if warn:
        warn_aliased_dwells(tasks)
    _prewarm_models([t[1] for t in tasks])
    by_name = {c.setup: c for c in curves}
    tasks.sort(key=lambda t: -t[1].run.duration_s)   # longest first: the pool ends together
    bar = None
    if progress:
        from ...progress import progress_bar  # noqa: PLC0415
        bar = progress_bar(len(tasks), "bode", "dwell")

    def take(p: DwellPoint) -> None:
        if p.interrupted:
            raise KeyboardInterrupt
        by_name[p.setup].points.append(p)
        if bar:
            bar.update()

    from ..engine import Pool  # noqa: PLC0415
    try:
        with Pool(workers, scheduler) as pool:
            for p in pool.map_unordered(run_dwell, tasks):
                take(p)
    except KeyboardInterrupt:
        for c in curves:
            c.interrupted = True
    finally:
        if bar:
            bar.close()
    return curves


def warn_aliased_dwells(tasks, stream=None) -> list:
    """One start-up warning per set-up whose dwells exceed the vision Nyquist frequency."""
    from ...sim.checks import aliasing_message, vision_nyquist_hz  # noqa: PLC0415
    out = []
    for name in dict.fromkeys(t[0] for t in tasks):
        mine = [t for t in tasks if t[0] == name]
        hits = sorted(t[2] for t in mine if aliasing_message(t[1]))
        if hits:
            s = mine[0][1]
            msg = (f"{name}: {len(hits)} of {len(mine)} dwells ({', '.join(f'{f:.3g}' for f in hits)} Hz) are above "
                   f"the vision Nyquist frequency {vision_nyquist_hz(s):g} Hz (one frame every {s.interval} cycles): "
                   "expect aliasing there")
            print(f"twin: warning: {msg}", file=stream or sys.stderr)
            out.append(msg)
    return out


def _prewarm_models(scenarios) -> None:
    """Assemble one short copy of each distinct set-up here, before any dwell runs.

    Build-time errors (no GL backend for the camera, a plant at the wrong rate) then come
    before any run, and the MuJoCo drive is identified once here rather than in every
    worker (the model is cached).
    """
    from ...sim.assembly import assemble  # noqa: PLC0415
    seen = set()
    for s in scenarios:
        key = (s.plant.kind, s.sensor.kind, s.controller.kind, s.controller.model, s.machine.friction)
        if key not in seen:
            seen.add(key)
            assemble(s.replace(run={"duration_s": 0.05, "warmup_s": 0.0}))
