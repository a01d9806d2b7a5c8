"""The dissertation's qualitative findings, checked on our cells."""

from __future__ import annotations

from .published import TOLERANCE

__all__ = ["check_trends"]


def _cell(rows, table, delay, interval, method):
    for r in rows:
        if (r["table"], r["delay_ms"], r["interval_cycles"], r["method"]) == (table, delay, interval, method):
            return r["ours_um"]
    return None


def check_trends(rows: list) -> list:
    """(claim, holds, detail) for each claim whose tables were run."""
    out = []
    have = {r["table"] for r in rows}

    def series(table, pick):
        pts = sorted((pick(r), r["ours_um"]) for r in rows if r["table"] == table)
        return pts

    def rising(table, pick, label):
        pts = series(table, pick)
        ok = all(b[1] > a[1] for a, b in zip(pts, pts[1:]))
        out.append((f"error rises with {label} (Table {table})", ok,
                    " < ".join(f"{v:.2f}" for _, v in pts)))

    if "5-1" in have:
        rising("5-1", lambda r: r["delay_ms"], "delay")
    if "5-2" in have:
        rising("5-2", lambda r: r["interval_cycles"], "interval")
    if "5-3" in have:
        rising("5-3", lambda r: r["delay_ms"], "delay + interval")
    if {"5-1", "5-2"} <= have:
        pairs = []
        for d in (100, 200, 300, 400, 500):
            a, b = _cell(rows, "5-1", d, 0, "smith_zoh"), _cell(rows, "5-2", 0, d // 2, "smith_zoh")
            pairs.append((d, a, b))
        ok = all(a > b for _, a, b in pairs)
        out.append(("delay hurts more than the same time of interval (5-1 vs 5-2)", ok,
                    "; ".join(f"{d} ms {a:.2f} vs {d // 2} cycles {b:.2f}" for d, a, b in pairs)))
    for t in ("6-1", "6-5"):
        if t not in have:
            continue
        fails, n = [], 0
        for d, i in sorted({(r["delay_ms"], r["interval_cycles"]) for r in rows if r["table"] == t}):
            if i == 0:
                continue
            z = _cell(rows, t, d, i, "zoh")
            for m in ("foh", "soh", "toh"):
                v = _cell(rows, t, d, i, m)
                n += 1
                if not v < z:
                    fails.append(f"{m} {d}|{i}: {v:.2f} >= zoh {z:.2f}")
        out.append((f"extrapolation beats ZOH on intermittent feedback (Table {t})", not fails,
                    f"{n - len(fails)}/{n} cells" + (": " + "; ".join(fails) if fails else "")))
    if "6-9" in have:
        fails, parts = [], []
        for d, i in sorted({(r["delay_ms"], r["interval_cycles"]) for r in rows if r["table"] == "6-9"}):
            z, zm = _cell(rows, "6-9", d, i, "zoh"), _cell(rows, "6-9", d, i, "zoh_m")
            parts.append(f"{d}|{i}: {z:.2f} -> {zm:.2f} ({100 * (zm - z) / z:+.0f}%)")
            if not zm < z:
                fails.append(f"{d}|{i}")
        out.append(("the corrector lowers the error in every case (Table 6-9)", not fails, "; ".join(parts)))
    if rows:
        n_out = sum(not r["within"] for r in rows)
        out.append((f"every cell within +-{100 * TOLERANCE:.0f}% of the published value", n_out == 0,
                    f"{len(rows) - n_out}/{len(rows)} cells within"))
    return out
