"""``twin bode``'s table, CSV and figure."""

from __future__ import annotations

import csv
import math
import os
from pathlib import Path

import numpy as np

from .curve import BodeCurve, _bw_text
from .dwell import DISSERTATION_BANDWIDTH_HZ, FLAGS, SATURATED_FRACTION, SETUP_LABELS, DwellPoint

__all__ = ["format_table", "write_csv", "read_csv", "plot_bode"]


_MARKS = {"voltage-limit": "V", "distortion": "D", "above-nyquist": "N", "stopped": "X"}


def _marks(p) -> str:
    return "".join(_MARKS[f] for f in p.flags) if p is not None else ""


def format_table(curves: list[BodeCurve], amplitude_mm: float = 1.0, linear: list[BodeCurve] | None = None,
                 freqz_bw_hz: float | None = None) -> str:
    """The dwells of every set-up with their flags, the bandwidths, and the linear reference."""
    lines = [f"closed-loop frequency response, sine dwell {2 * amplitude_mm:g} mm p-p on X, true output "
             f"(plant {curves[0].plant if curves else '?'})"]
    head = f"{'f Hz':>8s}" + "".join(f"{c.setup + ' dB':>22s}{'deg':>8s}{'':4s}" for c in curves)
    lines += [head, "-" * len(head)]
    freqs = sorted({p.frequency_hz for c in curves for p in c.points})
    rows = {c.setup: dict(zip(c.frequencies, zip(c.gain_db, c.phase_deg, c.sorted()))) for c in curves}
    for f in freqs:
        line = f"{f:8.3f}"
        for c in curves:
            g, ph, p = rows[c.setup].get(f, (math.nan, math.nan, None))
            line += f"{g:22.2f}{ph:8.1f} {_marks(p):3s}"
        lines.append(line)
    lines.append("flags (not a linear response; never interpolated across): "
                 + "; ".join(f"{m} {FLAGS[f]}" for f, m in _MARKS.items()))
    for c in curves:
        lines.append(f"  {c.label}: -3 dB bandwidth {_bw_text(c)} (dissertation {DISSERTATION_BANDWIDTH_HZ:g} Hz); "
                     + c.saturation_text())
        lines.append(f"    flagged: {c.flagged_text()}")
        if c.bandwidth[1] == "flagged" and any("voltage-limit" in p.flags for p in c.points):
            lines.append(f"    amplitude-limited at {2 * c.amplitude_mm:g} mm p-p: near -3 dB the drive cannot follow "
                         "this amplitude; the linear bandwidth is "
                         + ("the linear reference's (below)" if linear else "the linear reference's (twin bode)"))
    if linear:
        lines.append(f"linear reference: the same set-ups on the linear plant (Eq. 5.1), "
                     f"{2 * linear[0].amplitude_mm:g} mm p-p, -3 dB located by extra dwells")
        for c in linear:
            bw, how = c.bandwidth
            text = f"  {c.setup}: -3 dB bandwidth {_bw_text(c)}; {c.flagged_text()}"
            if c.setup == "baseline" and freqz_bw_hz and how == "interpolated":
                text += (f"; the dwells {bw:.3f} Hz against PI + Eq. 5.1's closed loop from its transfer "
                         f"function (freqz) {freqz_bw_hz:.3f} Hz: {100 * (bw / freqz_bw_hz - 1):+.3f} %")
            lines.append(text)
    return "\n".join(lines)


_FIELDS = ["setup", "controller", "sensor", "plant", "frequency_hz", "gain", "gain_db", "phase_deg", "periods",
           "settle_s", "max_abs_voltage_v", "touches_limit", "saturated", "saturated_fraction", "distortion", "rms_error_um",
           "bandwidth_hz", "bandwidth_how", "dissertation_bandwidth_hz", "voltage_limit_v", "amplitude_mm",
           "limited_fraction", "stuck_fraction", "aliased", "stopped", "flags", "linear_plant"]


def write_csv(curves: list[BodeCurve], path: Path) -> None:
    """One row per dwell of every curve (the linear reference's too, ``linear_plant`` = 1)."""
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
                            DISSERTATION_BANDWIDTH_HZ, f"{p.voltage_limit_v:g}", f"{p.amplitude_mm:g}",
                            f"{p.limited_fraction:.4f}", f"{p.stuck_fraction:.4f}", int(p.aliased), int(p.stopped),
                            "+".join(p.flags), int(c.linear_plant)])
    os.replace(tmp, path)


def read_csv(path: Path) -> list[BodeCurve]:
    """The curves of a ``bode.csv`` (to re-plot or compare runs without re-running them)."""
    curves: dict = {}
    with open(path, newline="") as fh:
        for r in csv.DictReader(fh):
            lin = r.get("linear_plant") == "1"
            key = (r["setup"], lin)
            c = curves.get(key)
            if c is None:
                label = SETUP_LABELS["baseline"] if r["setup"] == "baseline" else \
                    f"{r['setup']}: {r['controller']}, {r['sensor']}"
                c = curves[key] = BodeCurve(r["setup"], label, r["controller"], r["sensor"], r["plant"],
                                            amplitude_mm=float(r.get("amplitude_mm") or 1.0), linear_plant=lin)
            c.points.append(DwellPoint(
                r["setup"], float(r["frequency_hz"]), float(r["gain"]), float(r["phase_deg"]), int(r["periods"]),
                float(r["settle_s"]), float(r["max_abs_voltage_v"]), float(r["saturated_fraction"]),
                float(r.get("voltage_limit_v") or 10.0), float(r["distortion"]), float(r["rms_error_um"]), 0.0,
                amplitude_mm=float(r.get("amplitude_mm") or 1.0),
                limited_fraction=float(r.get("limited_fraction") or 0.0),
                stuck_fraction=float(r.get("stuck_fraction") or 0.0), aliased=r.get("aliased") == "1",
                stopped=r.get("stopped") == "1"))
    return list(curves.values())


_FLAG_STYLE = {"voltage-limit": ("x", "voltage at its limit or held by anti-windup"),
               "distortion": ("s", "distorted: stick-slip or no sine"),
               "above-nyquist": ("^", "above the vision Nyquist frequency (aliased)"),
               "stopped": ("X", "stopped safely")}


def plot_bode(curves: list[BodeCurve], path: Path, title: str = "", nyquist_hz: float | None = None,
              linear: list[BodeCurve] | None = None, freqz=None, freqz_bw_hz: float | None = None) -> None:
    """Magnitude and phase of every set-up, flagged dwells marked, -3 dB and 4.5 Hz marked;
    the linear reference dashed and the freqz closed loop as a thin black line."""
    from ..plotting import plt, save_figure  # noqa: PLC0415
    fig, (ax_m, ax_p) = plt.subplots(2, 1, figsize=(10.5, 9.5), sharex=True)
    colors = ["tab:blue", "tab:orange", "tab:green", "tab:red"]
    every = list(curves) + list(linear or [])
    allf = [p.frequency_hz for c in every for p in c.points] or [0.01, 10.0]
    xlim = (min(allf) / 1.4, max(allf) * 1.4)
    used_flags = set()
    for i, c in enumerate(every):
        col = colors[[x.setup for x in curves].index(c.setup) % len(colors)] if c.setup in [x.setup for x in curves] \
            else colors[i % len(colors)]
        f, g, ph = c.frequencies, c.gain_db, c.phase_deg
        if not f.size:
            continue
        bw, how = c.bandwidth
        style = dict(ls="--", lw=1.0, ms=3, alpha=0.9) if c.linear_plant else dict(ls="-", lw=1.3, ms=4)
        show = np.isfinite(g) & (g > -60)            # a stuck table's -120 dB would flatten the plot
        ax_m.semilogx(f[show], g[show], marker="o", color=col,
                      label=f"{c.label}\n-3 dB: {_bw_text(c)}", **style)
        ax_p.semilogx(f[show], ph[show], marker="o", color=col, label=c.label, **style)
        for p, gi, phi in zip(c.sorted(), g, ph):
            for fl in p.flags:
                used_flags.add(fl)
                m = _FLAG_STYLE[fl][0]
                ax_m.plot(p.frequency_hz, max(gi, -58.0) if np.isfinite(gi) else -58.0, m, color="k", ms=9,
                          mfc="none", mew=1.2)
                ax_p.plot(p.frequency_hz, phi, m, color="k", ms=9, mfc="none", mew=1.2)
        if bw is not None and how == "interpolated":
            ax_m.axvline(bw, color=col, ls=":" if c.linear_plant else "--", lw=0.9)
            ax_m.annotate(f"{bw:.2f} Hz", xy=(bw, -3.0), xytext=(4, -14 - 12 * i), textcoords="offset points",
                          color=col, fontsize=8)
    if freqz is not None:
        b, a, dt = freqz
        from .linear import closed_loop_response  # noqa: PLC0415
        ff = np.logspace(np.log10(xlim[0]), np.log10(min(xlim[1], 0.5 / dt)), 400)
        t = closed_loop_response(b, a, dt, ff)
        ph0 = np.degrees(np.unwrap(np.angle(t)))
        label = "PI + Eq. 5.1 from its transfer function (freqz)" + (
            f": -3 dB at {freqz_bw_hz:.2f} Hz" if freqz_bw_hz else "")
        ax_m.semilogx(ff, 20 * np.log10(np.abs(t)), color="k", lw=0.8, label=label)
        ax_p.semilogx(ff, ph0, color="k", lw=0.8, label=label)
    for fl in _FLAG_STYLE:
        if fl in used_flags:
            ax_m.plot([], [], _FLAG_STYLE[fl][0], color="k", ms=8, mfc="none", label=_FLAG_STYLE[fl][1])
    ax_m.axhline(-3.0, color="0.4", ls=":", lw=1)
    ax_m.annotate("-3 dB", xy=(xlim[0], -3.0), xytext=(3, 2), textcoords="offset points", fontsize=8, color="0.3")
    for ax in (ax_m, ax_p):
        ax.axvline(DISSERTATION_BANDWIDTH_HZ, color="k", lw=1.2, alpha=0.5)
        ax.set_xlim(*xlim)
        if nyquist_hz and nyquist_hz < xlim[1]:
            ax.axvspan(nyquist_hz, xlim[1], color="0.92", zorder=0)
    finite = [c.gain_db[np.isfinite(c.gain_db) & (c.gain_db > -60)] for c in every if c.points]
    lo = min([float(x.min()) for x in finite if x.size] + [-15.0])
    hi = max([float(x.max()) for x in finite if x.size] + [3.0] + ([9.0] if freqz is not None else []))
    ax_m.set_ylim(max(lo - 3, -60), hi + 2)
    ax_m.annotate(f"dissertation\n{DISSERTATION_BANDWIDTH_HZ:g} Hz", xy=(DISSERTATION_BANDWIDTH_HZ, hi + 2),
                  xytext=(-4, -4), textcoords="offset points", ha="right", va="top", fontsize=8)
    if nyquist_hz and nyquist_hz < xlim[1]:
        ax_p.annotate(f"above the vision\nNyquist {nyquist_hz:g} Hz:\naliased", xy=(xlim[1], ax_p.get_ylim()[1]),
                      xytext=(-4, -4), textcoords="offset points", ha="right", va="top", fontsize=8, color="0.3")
    ax_m.set_ylabel("output / input (dB)")
    ax_m.set_title(title or "closed-loop frequency response (true output)", fontsize=10)
    ax_m.legend(fontsize=6.5, loc="lower left")
    ax_m.grid(True, which="both", alpha=0.3)
    ax_p.set_ylabel("phase (deg)")
    ax_p.set_xlabel("frequency (Hz)")
    ax_p.grid(True, which="both", alpha=0.3)
    ax_p.legend(fontsize=6.5, loc="lower left")
    save_figure(fig, path, dpi=120)
