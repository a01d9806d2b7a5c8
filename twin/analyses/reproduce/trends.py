"""The dissertation's qualitative findings, checked on our cells.

The simulation tables' claims (error rises with delay and interval; extrapolation beats
ZOH; the corrector helps everywhere) and the hardware's own orderings, which differ:
on the prototype extrapolation beats ZOH without delay (Table 6-3, 0 ms | 50) but loses
to it under delay (Table 6-7), the corrector still lowers every case of Table 6-9, and
interpolation (second order) + corrector is the best of Table 6-15 at 100 ms | 50.
"""

from __future__ import annotations

from .published import TOLERANCE

__all__ = ["check_trends"]


def _cell(rows, table, delay, interval, method):
    for r in rows:
        if (r["table"], r["delay_ms"], r["interval_cycles"], r["method"]) == (table, delay, interval, method):
            return r["ours_um"]
    return None


def check_trends(rows: list, source: str = "sim") -> list:
    """(claim, holds, detail) for each claim whose tables were run (``source``: "sim" or "hw")."""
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
    for t in (("6-1", "6-5") if source == "sim" else ()):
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
    if source == "hw":
        out += _hw_orderings(rows, have)
    if rows and source == "sim":
        n_out = sum(not r["within"] for r in rows)
        out.append((f"every cell within +-{100 * TOLERANCE:.0f}% of the published value", n_out == 0,
                    f"{len(rows) - n_out}/{len(rows)} cells within"))
    elif rows:
        for part in ("training", "validation"):
            cells = [r for r in rows if r["fit_set"] == part]
            if cells:
                n_in = sum(r["within"] for r in cells)
                free = [r for r in cells if not r.get("repeats_training")]
                extra = (f" ({sum(r['within'] for r in free)}/{len(free)} not repeating a training cell)"
                         if part == "validation" else "")
                out.append((f"every {part} cell within +-{100 * TOLERANCE:.0f}% of the hardware value",
                            n_in == len(cells), f"{n_in}/{len(cells)} cells within{extra}"))
    return out


def _versus_zoh(rows, table, cases, better: bool) -> tuple:
    """Extrapolations against ZOH at (delay, interval) ``cases``: all below (``better``) or all above."""
    fails, parts = [], []
    for d, i in cases:
        z = _cell(rows, table, d, i, "zoh")
        for m in ("foh", "soh", "toh"):
            v = _cell(rows, table, d, i, m)
            if v is None or z is None:
                continue
            parts.append(f"{m} {d}|{i} {v:.2f}")
            if (v < z) != better:
                fails.append(m)
        parts.append(f"zoh {d}|{i} {z:.2f}" if z is not None else "")
    return not fails, "; ".join(p for p in parts if p) + (f" (fails: {', '.join(fails)})" if fails else "")


def _hw_orderings(rows, have) -> list:
    out = []
    if "6-3" in have:
        ok, detail = _versus_zoh(rows, "6-3", [(0, 50)], better=True)
        out.append(("extrapolation beats ZOH without delay (Table 6-3, 0 ms | 50)", ok, detail))
    if "6-7" in have:
        ok, detail = _versus_zoh(rows, "6-7", [(100, 50), (200, 100)], better=False)
        out.append(("extrapolation loses to ZOH under delay (Table 6-7)", ok, detail))
    if "6-15" in have:
        cells = [(r["ours_um"], r["method"]) for r in rows
                 if (r["table"], r["delay_ms"], r["interval_cycles"]) == ("6-15", 100, 50)]
        best = min(cells) if cells else (None, None)
        out.append(("interp2 + corrector is the best of Table 6-15 at 100 ms | 50", best[1] == "interp2_m",
                    "; ".join(f"{m} {v:.2f}" for v, m in sorted(cells))))
    return out
