"""``twin bode``'s table, CSV and figure."""

from __future__ import annotations

import csv
import math
import os
from pathlib import Path

import numpy as np

from .curve import BodeCurve, _bw_text
from .dwell import DISSERTATION_BANDWIDTH_HZ, SATURATED_FRACTION, SETUP_LABELS, DwellPoint

__all__ = ["format_table", "write_csv", "read_csv", "plot_bode"]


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
    from ..plotting import plt, save_figure  # noqa: PLC0415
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
