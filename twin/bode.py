"""``twin bode``: closed-loop frequency response by sine dwell (dissertation p.111-114).

For each frequency f the scenario runs a sine of ``amplitude_mm`` (default 1 mm = the
dissertation's 2 mm peak-to-peak) on X; after a settling time the **true** tool output
and the reference are each fitted by least squares with sin, cos, an offset and a linear
trend at f over a whole number of periods, and

    gain = |Y(f)| / |R(f)|,    phase = arg Y(f) - arg R(f).

The -3 dB bandwidth is where the gain first falls through -3 dB, interpolated linearly in
dB against log f between the two dwell frequencies around it.  Two set-ups on one figure:

- ``baseline``: PI on the encoder, continuous feedback (the classic system, Fig. 6-23/24);
- ``direct-sensing``: vision with 100 ms delay and a 50-cycle interval, modified Smith
  predictor with second-order interpolation and the model input corrector at 1 V/mm
  (Fig. 6-25/26).  ``sensor.kind = "emulated"`` unless ``camera=True``.

The dissertation found 4.5 Hz for both.

**Dwell length.**  Transients of these loops die in well under a second, independent of
the dwell frequency, so every dwell settles for ``settle_s`` (3 s) and then measures whole
periods: at least ``min_periods`` (3) and at least ``min_window_s`` (2 s), but no more
than ``max_window_s`` (100 s), and never less than one period.  At 0.01 Hz that is one
100 s period (103 s simulated); the whole default sweep is about 420 s of simulated time
per set-up.  Each frequency is moved to the nearest one whose period is a whole number
of control cycles (10 Hz stays 10 Hz; 7 Hz becomes 7.04 Hz), so the window holds whole
periods exactly.

**Saturation.**  At 1 mm amplitude, 10 V and ~3.5 mm/s/V the drive cannot move faster
than ~35 mm/s, i.e. a sine above ~5.5 Hz cannot be followed at all and the PI clips
earlier.  Each dwell records the largest |u| and the fraction of the window spent at the
voltage limit; dwells that touch the limit are marked on the plot, and the first of them
is named in the report.

**Aliasing.**  The 10 Hz vision cannot resolve references above 5 Hz: the direct-sensing
curve above that is not a linear frequency response (see ``twin aliasing``); the command
warns.

Examples
--------
>>> import numpy as np
>>> t = np.arange(0, 2.0, 0.002)
>>> y = 0.5 * np.sin(2 * np.pi * 3.0 * t - 0.3) + 0.1
>>> p = fit_fundamental(t, y, 3.0)
>>> round(abs(p.phasor), 6), round(float(np.angle(p.phasor)), 6)
(0.5, -0.3)
>>> round(snap_frequency(7.0, 0.002), 4)       # 71 cycles a period
7.0423
>>> dwell_plan(0.01, 0.002)
(3.0, 1)
"""

from __future__ import annotations

import csv
import math
import os
import sys
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .errors import UsageError

__all__ = [
    "DISSERTATION_BANDWIDTH_HZ",
    "SETUPS",
    "default_frequencies",
    "parse_frequencies",
    "snap_frequency",
    "dwell_plan",
    "Fundamental",
    "fit_fundamental",
    "setup_scenario",
    "dwell_scenario",
    "DwellPoint",
    "run_dwell",
    "BodeCurve",
    "bandwidth_hz",
    "bode",
    "warn_aliased_dwells",
    "format_table",
    "write_csv",
    "read_csv",
    "plot_bode",
]

DISSERTATION_BANDWIDTH_HZ = 4.5
SETUPS = ("baseline", "direct-sensing")
SETUP_LABELS = {
    "baseline": "baseline: encoder PI, continuous",
    "direct-sensing": "direct sensing: 100 ms | 50 cycles, modified-smith/interp2 + corrector 1 V/mm",
}
SETTLE_S = 3.0
MIN_PERIODS = 3
MIN_WINDOW_S = 2.0
MAX_WINDOW_S = 100.0
SATURATED_FRACTION = 0.01     # of the window's cycles at the voltage limit


def default_frequencies(f_min: float = 0.01, f_max: float = 10.0, n: int = 14) -> list[float]:
    """``n`` log-spaced frequencies from f_min to f_max (Hz)."""
    return [float(f) for f in np.logspace(math.log10(f_min), math.log10(f_max), n)]


def parse_frequencies(text: str | None) -> list[float]:
    """``"0.1,1,4.5"`` (a list, Hz) or ``"0.01:10:14"`` (f_min:f_max:n, log spaced)."""
    if not text:
        return default_frequencies()
    try:
        if ":" in text:
            parts = text.split(":")
            if len(parts) != 3:
                raise ValueError
            f0, f1, n = float(parts[0]), float(parts[1]), int(parts[2])
            if not (0 < f0 < f1) or n < 2:
                raise ValueError
            return default_frequencies(f0, f1, n)
        fs = sorted({float(x) for x in text.split(",") if x.strip()})
    except ValueError:
        raise UsageError(f"--frequencies {text!r}: expected Hz values like 0.1,1,4.5 or F_MIN:F_MAX:N "
                         "like 0.01:10:14") from None
    if not fs or fs[0] <= 0:
        raise UsageError(f"--frequencies {text!r}: frequencies must be positive Hz values")
    return fs


def snap_frequency(f_hz: float, dt: float) -> float:
    """The frequency nearest f_hz whose period is a whole number (>= 4) of control cycles."""
    n = max(4, int(round(1.0 / (f_hz * dt))))
    return 1.0 / (n * dt)


def dwell_plan(f_hz: float, dt: float, settle_s: float = SETTLE_S, min_periods: int = MIN_PERIODS,
               min_window_s: float = MIN_WINDOW_S, max_window_s: float = MAX_WINDOW_S) -> tuple[float, int]:
    """(settling time s, periods measured) of a dwell at f_hz (see the module doc)."""
    period = 1.0 / f_hz
    n = max(int(min_periods), math.ceil(min_window_s / period - 1e-9))
    if n * period > max_window_s:
        n = max(1, int(math.floor(max_window_s / period + 1e-9)))
    settle = math.ceil(settle_s / dt - 1e-9) * dt
    return round(settle, 9), int(n)


@dataclass
class Fundamental:
    """y ~ |phasor| sin(w t + arg phasor) + offset + slope t, over the fitted window."""

    phasor: complex
    offset: float
    slope: float
    residual_rms: float

    @property
    def amplitude(self) -> float:
        return abs(self.phasor)


def fit_fundamental(t: np.ndarray, y: np.ndarray, f_hz: float, trend: bool = True) -> Fundamental:
    """Least-squares sin/cos (+ offset, + linear trend) fit at f_hz."""
    t = np.asarray(t, float)
    y = np.asarray(y, float)
    w = 2 * np.pi * f_hz
    cols = [np.sin(w * t), np.cos(w * t), np.ones_like(t)]
    if trend:
        cols.append(t - t.mean())
    a = np.column_stack(cols)
    c, *_ = np.linalg.lstsq(a, y, rcond=None)
    res = y - a @ c
    return Fundamental(complex(c[0], c[1]), float(c[2]), float(c[3]) if trend else 0.0,
                       float(np.sqrt(np.mean(res ** 2))))


# -- set-ups and dwells ---------------------------------------------------------------------

def setup_scenario(base, setup: str, camera: bool = False, delay_ms: float = 100.0, interval_cycles: int = 50,
                   path_prediction: str = "interp2", corrector_gain: float = 1.0):
    """``base`` under one of :data:`SETUPS` (everything else, plant included, kept)."""
    if setup == "baseline":
        return base.replace(sensor={"kind": "encoder", "delay_ms": 0.0, "interval_cycles": 1},
                            controller={"kind": "pi", "path_prediction": "zoh", "corrector_gain": 0.0})
    if setup == "direct-sensing":
        return base.replace(sensor={"kind": "camera" if camera else "emulated", "delay_ms": float(delay_ms),
                                    "interval_cycles": int(interval_cycles)},
                            controller={"kind": "modified-smith", "path_prediction": path_prediction,
                                        "corrector_gain": float(corrector_gain)})
    raise UsageError(f"unknown bode set-up '{setup}': allowed {', '.join(SETUPS)}")


def dwell_scenario(s, f_hz: float, amplitude_mm: float = 1.0, **plan):
    """The scenario of one dwell: a sine at f_hz on X, long enough for the plan."""
    settle, n = dwell_plan(f_hz, s.control_period_s, **plan)
    duration = settle + n / f_hz
    return s.replace(run={"duration_s": duration, "warmup_s": settle},
                     trajectory={"kind": "sine", "frequency_hz": f_hz, "amplitude_mm": float(amplitude_mm),
                                 "axis": "x"}), settle, n


@dataclass
class DwellPoint:
    setup: str
    frequency_hz: float
    gain: float
    phase_deg: float            # in (-180, 180]; BodeCurve unwraps across frequencies
    periods: int
    settle_s: float
    max_abs_voltage_v: float
    saturated_fraction: float   # of the window's cycles at the voltage limit
    voltage_limit_v: float
    distortion: float           # RMS of what the fit leaves / RMS of the fundamental
    rms_error_um: float         # |reference - true| over the window
    wall_time_s: float
    interrupted: bool = False

    @property
    def gain_db(self) -> float:
        return 20 * math.log10(self.gain) if self.gain > 0 else -math.inf

    @property
    def touches_limit(self) -> bool:
        """|u| reached the voltage limit at least once in the window."""
        return self.max_abs_voltage_v >= self.voltage_limit_v * (1 - 1e-6)

    @property
    def saturated(self) -> bool:
        """At the limit for at least SATURATED_FRACTION of the window: saturation bends the curve."""
        return self.saturated_fraction >= SATURATED_FRACTION


def run_dwell(task: tuple) -> DwellPoint:
    """One dwell: ``(setup, scenario, f_hz, settle_s, periods)``; picklable for a process pool."""
    from .assembly import assemble  # noqa: PLC0415
    from .loop import simulate  # noqa: PLC0415
    setup, s, f, settle, n = task
    parts = assemble(s)
    limit = float(getattr(getattr(parts.controller, "pi", None), "limit", 10.0))
    r = simulate(s, parts=parts)
    dt = s.control_period_s
    k0 = int(round(settle / dt))
    k1 = k0 + int(round(n / (f * dt)))
    k1 = min(k1, r.n)
    t = r.t_s[k0:k1]
    ref = fit_fundamental(t, r.reference_m[k0:k1, 0], f)
    out = fit_fundamental(t, r.true_m[k0:k1, 0], f)
    ratio = out.phasor / ref.phasor
    u = np.abs(r.voltage_v[k0:k1, 0])
    err = np.linalg.norm(r.reference_m[k0:k1] - r.true_m[k0:k1], axis=1)
    return DwellPoint(
        setup=setup, frequency_hz=f, gain=float(abs(ratio)), phase_deg=float(np.degrees(np.angle(ratio))),
        periods=n, settle_s=settle, max_abs_voltage_v=float(u.max()) if u.size else 0.0,
        saturated_fraction=float(np.mean(u >= limit * (1 - 1e-6))) if u.size else 0.0, voltage_limit_v=limit,
        distortion=out.residual_rms / (out.amplitude / math.sqrt(2)) if out.amplitude > 0 else math.inf,
        rms_error_um=float(np.sqrt(np.mean(err ** 2))) * 1e6 if err.size else math.nan,
        wall_time_s=r.wall_time_s, interrupted=r.interrupted or k1 - k0 < 4)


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
         **plan) -> list[BodeCurve]:
    """Sine-dwell every frequency under every set-up; one :class:`BodeCurve` per set-up.

    Every dwell's scenario is built (and so validated) before any runs.  With
    ``workers > 1`` dwells run in a process pool (spawned, so no GL context is shared),
    longest first.  Ctrl-C stops the sweep: the curves keep the dwells already finished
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
        from .progress import progress_bar  # noqa: PLC0415
        bar = progress_bar(len(tasks), "bode", "dwell")

    def take(p: DwellPoint) -> None:
        if p.interrupted:
            raise KeyboardInterrupt
        by_name[p.setup].points.append(p)
        if bar:
            bar.update()

    from .sweep import Pool  # noqa: PLC0415
    try:
        with Pool(workers) as pool:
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
    from .aliasing import aliasing_message, vision_nyquist_hz  # noqa: PLC0415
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
    from .assembly import assemble  # noqa: PLC0415
    seen = set()
    for s in scenarios:
        key = (s.plant.kind, s.sensor.kind, s.controller.kind, s.controller.model, s.machine.friction)
        if key not in seen:
            seen.add(key)
            assemble(s.replace(run={"duration_s": 0.05, "warmup_s": 0.0}))


# -- output ---------------------------------------------------------------------------------

def format_table(curves: list[BodeCurve], amplitude_mm: float = 1.0) -> str:
    lines = [f"closed-loop frequency response, sine dwell {2 * amplitude_mm:g} mm p-p on X, true output "
             f"(plant {curves[0].plant if curves else '?'})"]
    head = f"{'f Hz':>8s}" + "".join(f"{c.setup + ' dB':>22s}{'deg':>8s}" for c in curves)
    lines += [head, "-" * len(head)]
    freqs = sorted({p.frequency_hz for c in curves for p in c.points})
    rows = {c.setup: dict(zip(c.frequencies, zip(c.gain_db, c.phase_deg, c.sorted()))) for c in curves}
    for f in freqs:
        line = f"{f:8.3f}"
        for c in curves:
            g, ph, p = rows[c.setup].get(f, (math.nan, math.nan, None))
            mark = "  " if p is None else (" S" if p.saturated else (" s" if p.touches_limit else "  "))
            line += f"{g:20.2f}{mark}{ph:8.1f}"
        lines.append(line)
    lines.append(f"S: the voltage sat at its limit for >= {100 * SATURATED_FRACTION:g} % of the dwell (saturation bends "
                 "the curve); s: it touched the limit briefly")
    for c in curves:
        lines.append(f"  {c.label}: -3 dB bandwidth {_bw_text(c)} (dissertation {DISSERTATION_BANDWIDTH_HZ:g} Hz); "
                     + c.saturation_text())
    return "\n".join(lines)


_FIELDS = ["setup", "controller", "sensor", "plant", "frequency_hz", "gain", "gain_db", "phase_deg", "periods",
           "settle_s", "max_abs_voltage_v", "touches_limit", "saturated", "saturated_fraction", "distortion", "rms_error_um",
           "bandwidth_hz", "bandwidth_how", "dissertation_bandwidth_hz", "voltage_limit_v"]


def write_csv(curves: list[BodeCurve], path: Path) -> None:
    path = Path(path)
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(_FIELDS)
        for c in curves:
            bw, how = c.bandwidth
            for p, gdb, ph in zip(c.sorted(), c.gain_db, c.phase_deg):
                w.writerow([c.setup, c.controller, c.sensor, c.plant, f"{p.frequency_hz:.6g}", f"{p.gain:.6g}",
                            f"{gdb:.4f}", f"{ph:.3f}", p.periods, f"{p.settle_s:g}", f"{p.max_abs_voltage_v:.4f}",
                            int(p.touches_limit), int(p.saturated), f"{p.saturated_fraction:.4f}", f"{p.distortion:.4g}",
                            f"{p.rms_error_um:.3f}", f"{bw:.4g}" if bw else "", how,
                            DISSERTATION_BANDWIDTH_HZ, f"{p.voltage_limit_v:g}"])
    os.replace(tmp, path)


def read_csv(path: Path) -> list[BodeCurve]:
    """The curves of a ``bode.csv`` (to re-plot or compare runs without re-running them)."""
    curves: dict = {}
    with open(path, newline="") as fh:
        for r in csv.DictReader(fh):
            c = curves.get(r["setup"])
            if c is None:
                label = SETUP_LABELS["baseline"] if r["setup"] == "baseline" else \
                    f"{r['setup']}: {r['controller']}, {r['sensor']}"
                c = curves[r["setup"]] = BodeCurve(r["setup"], label, r["controller"], r["sensor"], r["plant"])
            c.points.append(DwellPoint(
                r["setup"], float(r["frequency_hz"]), float(r["gain"]), float(r["phase_deg"]), int(r["periods"]),
                float(r["settle_s"]), float(r["max_abs_voltage_v"]), float(r["saturated_fraction"]),
                float(r.get("voltage_limit_v") or 10.0), float(r["distortion"]), float(r["rms_error_um"]), 0.0))
    return list(curves.values())


def plot_bode(curves: list[BodeCurve], path: Path, title: str = "", nyquist_hz: float | None = None) -> None:
    """Magnitude and phase of every set-up, -3 dB and 4.5 Hz marked, saturated dwells flagged."""
    from .plotting import plt, save_figure  # noqa: PLC0415
    fig, (ax_m, ax_p) = plt.subplots(2, 1, figsize=(10, 8.5), sharex=True)
    colors = ["tab:blue", "tab:orange", "tab:green", "tab:red"]
    allf = [p.frequency_hz for c in curves for p in c.points] or [0.01, 10.0]
    xlim = (min(allf) / 1.4, max(allf) * 1.4)
    for i, c in enumerate(curves):
        col = colors[i % len(colors)]
        f, g, ph = c.frequencies, c.gain_db, c.phase_deg
        if not f.size:
            continue
        bw, how = c.bandwidth
        fs = c.first_saturated_hz
        ax_m.semilogx(f, g, "o-", color=col, ms=4, lw=1.3,
                      label=f"{c.label}\n-3 dB: {_bw_text(c)}; {c.saturation_text()}")
        ax_p.semilogx(f, ph, "o-", color=col, ms=4, lw=1.3, label=c.label)
        touch = np.array([p.touches_limit and not p.saturated for p in c.sorted()], bool)
        if touch.any():
            ax_m.plot(f[touch], g[touch], "+", color="k", ms=9, mew=1.2)
            ax_p.plot(f[touch], ph[touch], "+", color="k", ms=9, mew=1.2)
        sat = np.array([p.saturated for p in c.sorted()], bool)
        if sat.any():
            ax_m.plot(f[sat], g[sat], "x", color="k", ms=9, mew=1.5)
            ax_p.plot(f[sat], ph[sat], "x", color="k", ms=9, mew=1.5)
            ax_m.annotate(f"saturates\nfrom {fs:.2g} Hz", xy=(fs, float(g[sat][0])), xytext=(-95, -38 - 30 * i),
                          textcoords="offset points", color=col, fontsize=8,
                          arrowprops={"arrowstyle": "->", "color": col, "lw": 0.8})
        if bw is not None and how == "interpolated":
            ax_m.axvline(bw, color=col, ls="--", lw=0.9)
            ax_m.annotate(f"{bw:.2f} Hz", xy=(bw, -3.0), xytext=(4, -14 - 12 * i), textcoords="offset points",
                          color=col, fontsize=8)
    ax_m.plot([], [], "x", color="k", ms=8, label=f"voltage at its limit >= {100 * SATURATED_FRACTION:g} % of the dwell")
    ax_m.plot([], [], "+", color="k", ms=8, label="voltage touched its limit briefly")
    ax_m.axhline(-3.0, color="0.4", ls=":", lw=1)
    ax_m.annotate("-3 dB", xy=(xlim[0], -3.0), xytext=(3, 2), textcoords="offset points", fontsize=8, color="0.3")
    for ax in (ax_m, ax_p):
        ax.axvline(DISSERTATION_BANDWIDTH_HZ, color="k", lw=1.2, alpha=0.5)
        ax.set_xlim(*xlim)
        if nyquist_hz and nyquist_hz < xlim[1]:
            ax.axvspan(nyquist_hz, xlim[1], color="0.92", zorder=0)
    finite = [c.gain_db[np.isfinite(c.gain_db)] for c in curves if c.points]
    lo = min([float(x.min()) for x in finite if x.size] + [-15.0])
    hi = max([float(x.max()) for x in finite if x.size] + [3.0])
    ax_m.set_ylim(max(lo - 3, -60), hi + 2)
    ax_m.annotate(f"dissertation\n{DISSERTATION_BANDWIDTH_HZ:g} Hz", xy=(DISSERTATION_BANDWIDTH_HZ, hi + 2),
                  xytext=(-4, -4), textcoords="offset points", ha="right", va="top", fontsize=8)
    if nyquist_hz and nyquist_hz < xlim[1]:
        ax_p.annotate(f"above the vision\nNyquist {nyquist_hz:g} Hz:\naliased", xy=(xlim[1], ax_p.get_ylim()[1]),
                      xytext=(-4, -4), textcoords="offset points", ha="right", va="top", fontsize=8, color="0.3")
    ax_m.set_ylabel("output / input (dB)")
    ax_m.set_title(title or "closed-loop frequency response (true output)")
    ax_m.legend(fontsize=7.5, loc="lower left")
    ax_m.grid(True, which="both", alpha=0.3)
    ax_p.set_ylabel("phase (deg)")
    ax_p.set_xlabel("frequency (Hz)")
    ax_p.grid(True, which="both", alpha=0.3)
    ax_p.legend(fontsize=7.5, loc="lower left")
    save_figure(fig, path, dpi=120)


# -- command line ---------------------------------------------------------------------------

def cli_args(q, scenario_args) -> None:
    """``twin bode SCENARIO [--set ...] [--frequencies ...] [--camera] ...``"""
    scenario_args(q)
    q.add_argument("--frequencies", metavar="LIST|F0:F1:N",
                   help="dwell frequencies, Hz: 0.1,1,4.5 or 0.01:10:14 (default 14 log spaced, 0.01 to 10)")
    q.add_argument("--amplitude-mm", type=float, default=1.0, help="sine amplitude (default 1 = 2 mm p-p)")
    q.add_argument("--setups", default=",".join(SETUPS), metavar="A,B", help=f"of {', '.join(SETUPS)}")
    q.add_argument("--camera", action="store_true",
                   help="direct sensing through the rendered camera (default: the emulated sensor)")
    q.add_argument("--delay-ms", type=float, default=100.0, help="direct sensing: image processing time")
    q.add_argument("--interval-cycles", type=int, default=50, help="direct sensing: cycles between frames")
    q.add_argument("--path-prediction", default="interp2", help="direct sensing: the predictor's path prediction")
    q.add_argument("--corrector-gain", type=float, default=1.0, help="direct sensing: Kp2, V/mm")
    q.add_argument("--settle-s", type=float, default=SETTLE_S, help="settling before each dwell's window")
    q.add_argument("--min-periods", type=int, default=MIN_PERIODS, help="periods measured at least")
    q.add_argument("--max-window-s", type=float, default=MAX_WINDOW_S, help="longest measuring window")
    q.add_argument("--workers", type=int, default=2, help="processes (default 2)")
    q.add_argument("--out", metavar="DIR", help="output folder (default results/bode-SCENARIO)")


def cli_run(args) -> int:
    from .scenario import PATH_PREDICTIONS, load_scenario  # noqa: PLC0415
    base = load_scenario(args.scenario, args.set)
    freqs = parse_frequencies(args.frequencies)
    setups = [x.strip() for x in args.setups.split(",") if x.strip()]
    bad = [x for x in setups if x not in SETUPS]
    if bad or not setups:
        raise UsageError(f"--setups {args.setups}: allowed {', '.join(SETUPS)}")
    if args.path_prediction not in PATH_PREDICTIONS:
        raise UsageError(f"--path-prediction {args.path_prediction!r}: allowed {', '.join(PATH_PREDICTIONS)}")
    if not 0 < args.amplitude_mm <= 50:
        raise UsageError(f"--amplitude-mm {args.amplitude_mm:g}: allowed above 0 up to 50")
    if args.settle_s < 0 or args.min_periods < 1 or args.max_window_s <= 0 or args.workers < 1:
        raise UsageError("--settle-s >= 0, --min-periods >= 1, --max-window-s > 0 and --workers >= 1")
    if max(freqs) * base.control_period_s > 0.25:
        raise UsageError(f"--frequencies: at most {0.25 / base.control_period_s:g} Hz (four control cycles a period)")
    out = Path(args.out) if args.out else Path("results") / f"bode-{base.name}"
    _check_out(out)
    # every set-up scenario built (validated) before any run: bad combinations exit 2 here
    for name in setups:
        setup_scenario(base, name, args.camera, args.delay_ms, args.interval_cycles, args.path_prediction,
                       args.corrector_gain)
    curves = bode(base, setups, freqs, args.amplitude_mm, args.camera, args.workers, True, args.delay_ms,
                  args.interval_cycles, args.path_prediction, args.corrector_gain,
                  settle_s=args.settle_s, min_periods=args.min_periods, max_window_s=args.max_window_s)
    out.mkdir(parents=True, exist_ok=True)
    print(format_table(curves, args.amplitude_mm))
    write_csv(curves, out / "bode.csv")
    nyq = None
    if "direct-sensing" in setups:
        nyq = 0.5 / (max(1, args.interval_cycles) * base.control_period_s)
    title = (f"closed-loop response, {2 * args.amplitude_mm:g} mm p-p sine dwell, true output, "
             f"plant {base.plant.kind}, friction {base.machine.friction}")
    plot_bode(curves, out / "bode.png", title, nyq)
    print(f"wrote {out / 'bode.csv'}, {out / 'bode.png'}")
    if any(c.interrupted for c in curves):
        print("twin: interrupted: the files hold the dwells finished so far", file=sys.stderr)
        return 130
    return 0


def _check_out(out: Path) -> None:
    from .paths import check_writable  # noqa: PLC0415
    check_writable(out, "--out")
