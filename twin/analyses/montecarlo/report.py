"""The study's answer: one table, the CDF plot, the strict-JSON summary."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from .study import METRICS, run_status

__all__ = ["format_table", "plot_study", "strict"]


def strict(obj):
    """NaN and infinities as null, so the summary is strict JSON."""
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: strict(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [strict(v) for v in obj]
    return obj


def _num(v, width=8, digits=2) -> str:
    return f"{v:{width}.{digits}f}" if isinstance(v, (int, float)) and math.isfinite(v) else "-".rjust(width)


def _runner_up(e: dict) -> str | None:
    """The key after the driver with the largest S1 that also passes the test."""
    from .sensitivity import ALPHA  # noqa: PLC0415
    s = e["sensitivity"]
    rest = [k for k, v in s.items() if k != e["driver"] and v["p"] is not None and v["p"] < ALPHA]
    return max(rest, key=lambda k: s[k]["s1"]) if rest and e["driver"] else None


def _drivers_text(e: dict) -> str:
    """The driving key with (S1, rho), then the runner-up."""
    if not e["driver"]:
        return "none above chance"
    s = e["sensitivity"]
    text = f"{e['driver']} ({s[e['driver']]['s1']:.2f}, {s[e['driver']]['rho']:+.2f})"
    nxt = _runner_up(e)
    return text + (f"; then {nxt} ({s[nxt]['s1']:.2f}, {s[nxt]['rho']:+.2f})" if nxt else "")


def format_table(summary: dict) -> str:
    """One row per set-up: runs by status, P50 / P95 / max of true RMS and max error, the driving key."""
    head = (f"{'set-up':34s}{'ok':>5s}{'other':>7s} | {'true RMS um':^26s} | {'true max um':^26s} | driving key"
            f" (S1, rho)\n{'':34s}{'':>5s}{'':>7s} | {'P50':>8s}{'P95':>9s}{'max':>9s} | {'P50':>8s}{'P95':>9s}"
            f"{'max':>9s} |")
    lines = [head, "-" * 118]
    for name, e in summary.items():
        other = {k: v for k, v in e["status"].items() if k != "ok"}
        missing = e["machines"] - e["finished"]
        if missing:
            other["not run"] = missing
        rms, mx = e["rms_planar_error_um"], e["max_planar_error_um"]
        drv = _drivers_text(e)
        lines.append(f"{name:34s}{e['ok']:5d}{sum(other.values()):7d} | {_num(rms['p50'])} {_num(rms['p95'])} "
                     f"{_num(rms['max'])} | {_num(mx['p50'])} {_num(mx['p95'])} {_num(mx['max'])} | {drv}")
        if other:
            lines.append(f"{'':34s}   not in the statistics: " + ", ".join(f"{v} {k}" for k, v in other.items()))
    lines.append("true = the tool point against the display, over the machines whose run ended ok; S1 = share of "
                 "the error's rank variance the key explains alone (any shape), rho = Spearman")
    return "\n".join(lines)


def plot_study(rows: list[dict], summary: dict, path: Path, title: str) -> None:
    """Top: the CDF of true RMS and of true max error per set-up (P95 marked).
    Bottom: each set-up's true RMS against the key that drives it."""
    import textwrap  # noqa: PLC0415

    from matplotlib.ticker import FuncFormatter, LogLocator, NullFormatter  # noqa: PLC0415

    from ..plotting import plt, save_figure  # noqa: PLC0415
    names = list(summary)
    ncol = max(2, len(names))
    fig = plt.figure(figsize=(5.2 * ncol, 8.5), layout="constrained")
    grid = fig.add_gridspec(2, ncol)
    tops = [fig.add_subplot(grid[0, :ncol // 2]), fig.add_subplot(grid[0, ncol // 2:])]
    for ax, metric, label in zip(tops, METRICS, ("true RMS error (um)", "true max error (um)")):
        for i, name in enumerate(names):
            v = np.sort([r[metric] for r in rows if r["setup"] == name and run_status(r) == "ok"])
            if not v.size:
                continue
            p = np.arange(1, v.size + 1) / v.size
            p95 = summary[name][metric]["p95"]
            ax.step(v, p, where="post", color=f"C{i}", label=f"{name}: P95 {p95:.2f} um ({v.size} runs)")
            ax.plot([p95], [0.95], "o", color=f"C{i}", ms=5)
        ax.axhline(0.95, color="0.5", lw=0.8, ls="--")
        ax.set_xscale("log")
        ax.xaxis.set_major_locator(LogLocator(subs=(1.0, 2.0, 3.0, 5.0)))
        ax.xaxis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}"))
        ax.xaxis.set_minor_formatter(NullFormatter())
        ax.set_xlabel(label)
        ax.set_ylabel("fraction of machines")
        ax.set_ylim(0, 1.02)
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8, loc="lower right")
    for i, name in enumerate(names):
        ax = fig.add_subplot(grid[1, i])
        key = summary[name]["driver"]
        ok = [r for r in rows if r["setup"] == name and run_status(r) == "ok"]
        if key is None or not ok:
            ax.text(0.5, 0.5, f"{name}: no key above chance", ha="center", va="center", transform=ax.transAxes)
            ax.set_axis_off()
            continue
        s = summary[name]["sensitivity"][key]
        x, y = [r[key] for r in ok], [r["rms_planar_error_um"] for r in ok]
        nxt = _runner_up(summary[name])
        if nxt:                       # the second key as colour: what is left once the driver is known
            pts = ax.scatter(x, y, c=[r[nxt] for r in ok], s=9, cmap="viridis")
            fig.colorbar(pts, ax=ax, label=nxt)
        else:
            ax.plot(x, y, ".", color=f"C{i}", ms=4)
        ax.set_xlabel(key)
        ax.set_ylabel("true RMS error (um)")
        ax.set_title(f"{name}: driven by {key}\nS1 = {s['s1']:.2f}, rho = {s['rho']:+.2f}", fontsize=9)
        ax.grid(True, alpha=0.3)
    fig.suptitle("\n".join(textwrap.wrap(title, 110)), fontsize=10)
    save_figure(fig, path, dpi=110)
