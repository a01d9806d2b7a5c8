"""``twin reproduce``: the dissertation's simulation tables re-run on the transfer-function plant.

Tables 5-1, 5-2, 5-3 (Smith predictor under delay, interval, both), 6-1, 6-5 (path
prediction by extrapolation), 6-9 (model input corrector), 6-11, 6-13 (both combined)
are re-run with ``plant.kind = "transfer-function"`` (Eq. 5.2 as the plant, Eq. 5.3 as
the model), ``sensor.kind = "emulated"``, the dissertation's PI (Kc = 10 V/mm,
Ti = 0.05 s) and its 0.2 Hz, 2 mm p-p sine on X, and printed beside the published
numbers (``published_tables.csv``, simulation rows, embedded below).

Method names of the tables map onto one mechanism (:class:`~twin.control.smith.SmithPredictor`):

=============  ====================================================================
``smith_zoh``  ``controller.kind = "smith"`` (held residual)
``zoh`` ...    ``controller.kind = "modified-smith"``, ``path_prediction = zoh/foh/soh/toh``,
               ``corrector_gain = 0``
``zoh_m`` ...  the same with the model input corrector, ``corrector_gain = CORRECTOR_GAIN_V_PER_MM``
interval 0     continuous feedback (a sample every cycle)
=============  ====================================================================

**Where the noise goes.**  The dissertation says its simulations have "Gaussian noise"
but not where.  Its own numbers locate it *outside* the feedback path: Table 6-1 has the
cubic extrapolation (TOH) at a 100-cycle interval at 4.63 um, *below* the continuous case
(4.67 um).  A cubic extrapolation multiplies sample noise by up to sqrt(69) ~ 8, so any
noise on the vision samples shows at once (here 1 um of sensor noise turns TOH at 50
cycles from 1.6 um into 12 um).  So by default (``noise = "recording"``) the vision
samples are clean (``sensor.noise_um = 0``) and Gaussian noise of ``RECORDING_NOISE_UM``
per axis is added to the recorded plant output the RMS is computed from, sized so that
the continuous case lands at ~5 um, in the dissertation's 4.67-6.42 um.  With
``noise = "sensor"`` the same-sized floor comes instead from the emulated sensor's noise
(``SENSOR_NOISE_UM``), in the loop: the honest camera-like case, which the dissertation's
numbers do not follow (see :func:`reproduce`'s ``noise``).

**Corrector gain.**  The dissertation gives no value for Kp2: "tuned heuristically so
that the model output maintain as close as the plant output" (p.100); Appendix B bounds
it below 10.775 for the undelayed continuous loop.  Delay lowers that bound a lot (the
held residual keeps pushing the model for the whole delay): here 2 V/mm diverges at
200 ms | 100 cycles.  ``CORRECTOR_GAIN_V_PER_MM = 1.0`` lowers the error in every case of
Table 6-9 and keeps a margin of 2 to that divergence.

Examples
--------
>>> sorted(SIM_TABLES)
['5-1', '5-2', '5-3', '6-1', '6-11', '6-13', '6-5', '6-9']
>>> method_overrides("soh_m")
{'kind': 'modified-smith', 'path_prediction': 'soh', 'corrector_gain': 1.0}
"""

from __future__ import annotations

import csv
import io
import json
import os
import sys
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

__all__ = [
    "SIM_TABLES",
    "CORRECTOR_GAIN_V_PER_MM",
    "RECORDING_NOISE_UM",
    "SENSOR_NOISE_UM",
    "published_rows",
    "method_overrides",
    "case_scenario",
    "run_case",
    "reproduce",
    "ReproduceResult",
    "format_table",
    "cli_main",
]

SIM_TABLES = ("5-1", "5-2", "5-3", "6-1", "6-5", "6-9", "6-11", "6-13")
TABLE_TITLES = {
    "5-1": "Smith predictor, delayed feedback",
    "5-2": "Smith predictor, intermittent feedback",
    "5-3": "Smith predictor, delayed and intermittent feedback",
    "6-1": "extrapolation, intermittent feedback",
    "6-5": "extrapolation, delayed and intermittent feedback",
    "6-9": "model input corrector",
    "6-11": "extrapolation + corrector, intermittent feedback",
    "6-13": "extrapolation + corrector, delayed and intermittent feedback",
}
CORRECTOR_GAIN_V_PER_MM = 1.0
RECORDING_NOISE_UM = 3.3      # per axis; continuous case sqrt(1.63^2 + 2 * 3.3^2) ~ 5.0 um planar
SENSOR_NOISE_UM = 10.0        # per axis, in the loop: continuous case ~ 4.9 um planar
DEFAULT_DURATION_S = 20.0     # four periods of the 0.2 Hz sine (1 s warm-up excluded)
TOLERANCE = 0.40

# the simulation rows of ../shared/spec/published_tables.csv (Wong 2011)
_PUBLISHED = """table,delay_ms,interval_cycles,method,rms_um
5-1,0,0,smith_zoh,5.27
5-1,100,0,smith_zoh,11.89
5-1,200,0,smith_zoh,18.47
5-1,300,0,smith_zoh,24.96
5-1,400,0,smith_zoh,31.29
5-1,500,0,smith_zoh,37.44
5-2,0,0,smith_zoh,6.42
5-2,0,50,smith_zoh,6.95
5-2,0,100,smith_zoh,10.39
5-2,0,150,smith_zoh,18.14
5-2,0,200,smith_zoh,22.20
5-2,0,250,smith_zoh,27.05
5-3,0,0,smith_zoh,5.27
5-3,100,50,smith_zoh,15.13
5-3,200,100,smith_zoh,26.39
5-3,300,150,smith_zoh,35.65
5-3,400,200,smith_zoh,44.90
5-3,500,250,smith_zoh,53.40
6-1,0,0,zoh,4.67
6-1,0,0,foh,4.67
6-1,0,0,soh,4.67
6-1,0,0,toh,4.67
6-1,0,50,zoh,7.47
6-1,0,50,foh,5.02
6-1,0,50,soh,4.75
6-1,0,50,toh,4.73
6-1,0,100,zoh,13.74
6-1,0,100,foh,6.35
6-1,0,100,soh,4.64
6-1,0,100,toh,4.63
6-5,0,0,zoh,4.78
6-5,100,50,zoh,13.65
6-5,100,50,foh,10.86
6-5,100,50,soh,10.66
6-5,100,50,toh,10.63
6-5,200,100,zoh,24.75
6-5,200,100,foh,17.94
6-5,200,100,soh,16.75
6-5,200,100,toh,16.75
6-9,100,0,zoh,10.80
6-9,100,0,zoh_m,8.20
6-9,200,0,zoh,17.09
6-9,200,0,zoh_m,12.01
6-9,0,50,zoh,8.05
6-9,0,50,zoh_m,6.99
6-9,0,100,zoh,14.67
6-9,0,100,zoh_m,10.75
6-9,100,50,zoh,14.09
6-9,100,50,zoh_m,10.27
6-9,200,100,zoh,25.49
6-9,200,100,zoh_m,18.58
6-11,0,0,zoh_m,4.78
6-11,0,0,zoh,4.67
6-11,0,0,foh_m,4.78
6-11,0,0,foh,4.67
6-11,0,0,soh_m,4.78
6-11,0,0,soh,4.67
6-11,0,0,toh_m,4.78
6-11,0,0,toh,4.67
6-11,0,50,zoh_m,6.12
6-11,0,50,zoh,7.47
6-11,0,50,foh_m,4.69
6-11,0,50,foh,5.02
6-11,0,50,soh_m,4.81
6-11,0,50,soh,4.75
6-11,0,50,toh_m,4.70
6-11,0,50,toh,4.73
6-11,0,100,zoh_m,9.70
6-11,0,100,zoh,13.74
6-11,0,100,foh_m,4.76
6-11,0,100,foh,6.35
6-11,0,100,soh_m,4.57
6-11,0,100,soh,4.64
6-11,0,100,toh_m,4.43
6-11,0,100,toh,4.63
6-13,0,0,zoh,4.78
6-13,100,50,zoh_m,9.66
6-13,100,50,zoh,13.65
6-13,100,50,foh_m,7.99
6-13,100,50,foh,10.86
6-13,100,50,soh_m,8.01
6-13,100,50,soh,10.66
6-13,100,50,toh_m,7.99
6-13,100,50,toh,10.63
6-13,200,100,zoh_m,17.80
6-13,200,100,zoh,24.75
6-13,200,100,foh_m,11.95
6-13,200,100,foh,17.94
6-13,200,100,soh_m,11.68
6-13,200,100,soh,16.75
6-13,200,100,toh_m,11.49
6-13,200,100,toh,16.75
"""


def published_rows(tables=None) -> list[dict]:
    """The published simulation cells of ``tables`` (all by default), in table order."""
    rows = []
    for r in csv.DictReader(io.StringIO(_PUBLISHED)):
        if tables is None or r["table"] in tables:
            rows.append({"table": r["table"], "delay_ms": int(r["delay_ms"]),
                         "interval_cycles": int(r["interval_cycles"]), "method": r["method"],
                         "published_um": float(r["rms_um"])})
    return rows


def method_overrides(method: str, corrector_gain: float = CORRECTOR_GAIN_V_PER_MM) -> dict:
    """The ``[controller]`` keys of a table's method name."""
    if method == "smith_zoh":
        return {"kind": "smith", "path_prediction": "zoh", "corrector_gain": 0.0}
    base, corr = (method[:-2], True) if method.endswith("_m") else (method, False)
    if base not in ("zoh", "foh", "soh", "toh", "interp1", "interp2", "interp3"):
        raise ValueError(f"unknown method {method!r}")
    return {"kind": "modified-smith", "path_prediction": base,
            "corrector_gain": float(corrector_gain) if corr else 0.0}


def case_scenario(delay_ms: float, interval_cycles: int, method: str, duration_s: float = DEFAULT_DURATION_S,
                  noise: str = "recording", corrector_gain: float = CORRECTOR_GAIN_V_PER_MM, seed: int = 0):
    """The scenario of one table cell (the default scenario on the transfer-function plant)."""
    from .scenario import load_scenario  # noqa: PLC0415
    s = load_scenario("default")
    sensor_noise = SENSOR_NOISE_UM if noise == "sensor" else 0.0
    return s.replace(
        run={"duration_s": float(duration_s), "seed": int(seed)},
        plant={"kind": "transfer-function"},
        machine={"friction": "light"},
        sensor={"kind": "emulated", "delay_ms": float(delay_ms), "interval_cycles": int(interval_cycles),
                "noise_um": float(sensor_noise)},
        controller={**method_overrides(method, corrector_gain), "kc": 10.0, "ti_s": 0.05, "model": "auto"},
    )


def run_case(case: tuple) -> dict:
    """Run one (delay_ms, interval_cycles, method, duration_s, noise, corrector_gain) cell.

    Returns the planar RMS error with the recording noise (``rms_um``, the number compared
    with the table) and without it (``rms_clean_um``), in um.
    """
    from .loop import simulate  # noqa: PLC0415
    from .metrics import compute_metrics  # noqa: PLC0415
    delay_ms, interval, method, duration_s, noise, gain = case
    s = case_scenario(delay_ms, interval, method, duration_s, noise, gain)
    r = simulate(s)
    m = compute_metrics(r)
    keep = r.t_s >= s.run.warmup_s
    err = (r.reference_m - r.true_m)[keep]
    clean = float(np.sqrt(np.mean(np.sum(err ** 2, axis=1)))) * 1e6
    if noise == "recording":
        # the same noise sequence for every cell (common random numbers): cells differ by control only
        n = np.random.default_rng([s.run.seed, 99]).normal(0.0, RECORDING_NOISE_UM * 1e-6, err.shape)
        rms = float(np.sqrt(np.mean(np.sum((err - n) ** 2, axis=1)))) * 1e6
    else:
        rms = m["rms_planar_error_um"]
    return {"rms_um": rms, "rms_clean_um": clean, "rms_x_um": m["rms_axis_error_um"]["x"],
            "max_um": m["max_planar_error_um"], "max_abs_voltage_v": m["max_abs_voltage_v"]}


@dataclass
class ReproduceResult:
    """What :func:`reproduce` found: one row per published cell, the trend checks, the misses."""

    rows: list
    trends: list                      # (name, holds: bool, detail)
    outside: list                     # rows beyond +-TOLERANCE
    settings: dict = field(default_factory=dict)
    files: list = field(default_factory=list)

    @property
    def all_trends_hold(self) -> bool:
        return all(ok for _, ok, _ in self.trends)

    def table(self, name: str) -> list:
        return [r for r in self.rows if r["table"] == name]


def _progress(total: int, enabled: bool):
    if not enabled:
        return None
    from .progress import progress_bar  # noqa: PLC0415
    return progress_bar(total, "reproduce", "run")


def reproduce(tables=None, out_dir: str | Path | None = "results/reproduce", workers: int = 2,
              duration_s: float | None = None, noise: str = "recording",
              corrector_gain: float = CORRECTOR_GAIN_V_PER_MM, progress: bool = True) -> ReproduceResult:
    """Re-run the simulation tables and compare them with the published numbers.

    Parameters
    ----------
    tables : list of str, optional
        Any of :data:`SIM_TABLES` (all by default).
    out_dir : path or None
        Where the per-table CSV and PNG, ``reproduce.csv`` and ``trends.json`` go (None: nowhere).
    workers : int
        Processes running cells in parallel (1: in this process).
    duration_s : float
        Simulated time per cell (default 20 s = four periods of the sine).
    noise : "recording" or "sensor"
        Where the dissertation's Gaussian noise goes (see the module docstring).
    corrector_gain : float
        Kp2 of the ``*_m`` methods, V/mm.
    """
    from .errors import UsageError  # noqa: PLC0415
    tables = list(SIM_TABLES) if not tables else list(tables)
    bad = [t for t in tables if t not in SIM_TABLES]
    if bad:
        raise UsageError(f"unknown table {', '.join(bad)}: the simulation tables are {', '.join(SIM_TABLES)}")
    if noise not in ("recording", "sensor"):
        raise UsageError(f"noise = {noise!r}: allowed 'recording', 'sensor'")
    duration_s = DEFAULT_DURATION_S if duration_s is None else float(duration_s)
    rows = published_rows(tables)
    keys = sorted({(r["delay_ms"], r["interval_cycles"], r["method"]) for r in rows})
    cases = [(d, i, m, duration_s, noise, corrector_gain) for d, i, m in keys]
    results: dict = {}
    bar = _progress(len(cases), progress)
    if workers > 1 and len(cases) > 1:
        with ProcessPoolExecutor(max_workers=workers) as ex:
            for key, res in zip(keys, ex.map(run_case, cases)):
                results[key] = res
                if bar:
                    bar.update()
    else:
        for key, case in zip(keys, cases):
            results[key] = run_case(case)
            if bar:
                bar.update()
    if bar:
        bar.close()
    for r in rows:
        res = results[(r["delay_ms"], r["interval_cycles"], r["method"])]
        r["ours_um"] = res["rms_um"]
        r["ours_clean_um"] = res["rms_clean_um"]
        r["diff_um"] = r["ours_um"] - r["published_um"]
        r["diff_pct"] = 100.0 * r["diff_um"] / r["published_um"]
        r["within"] = abs(r["diff_pct"]) <= 100 * TOLERANCE
    outside = [r for r in rows if not r["within"]]
    trends = check_trends(rows)
    settings = {"duration_s": duration_s, "warmup_s": 1.0, "noise": noise,
                "recording_noise_um": RECORDING_NOISE_UM if noise == "recording" else 0.0,
                "sensor_noise_um": SENSOR_NOISE_UM if noise == "sensor" else 0.0,
                "corrector_gain_v_per_mm": corrector_gain, "plant": "Eq. 5.2", "model": "Eq. 5.3",
                "kc_v_per_mm": 10.0, "ti_s": 0.05, "tolerance": TOLERANCE}
    result = ReproduceResult(rows, trends, outside, settings)
    if out_dir is not None:
        result.files = write_outputs(result, Path(out_dir), tables)
    return result


# -- the dissertation's claims ------------------------------------------------------------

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


# -- output ---------------------------------------------------------------------------------

def format_table(rows: list, table: str) -> str:
    """One table as text: case, method, ours, published, difference."""
    lines = [f"Table {table}: {TABLE_TITLES.get(table, '')} (RMS planar error, um)",
             f"  {'delay|interval':>15} {'method':>9} {'ours':>8} {'published':>9} {'diff':>8} {'diff %':>7}"
             f" {'no-noise':>8}"]
    for r in rows:
        if r["table"] != table:
            continue
        flag = "" if r["within"] else "  <- outside +-40%"
        lines.append(f"  {str(r['delay_ms']) + ' ms|' + str(r['interval_cycles']):>15} {r['method']:>9}"
                     f" {r['ours_um']:8.2f} {r['published_um']:9.2f} {r['diff_um']:+8.2f} {r['diff_pct']:+6.0f}%"
                     f" {r['ours_clean_um']:8.2f}{flag}")
    return "\n".join(lines)


def format_report(result: ReproduceResult, tables=None) -> str:
    tables = tables or sorted({r["table"] for r in result.rows}, key=SIM_TABLES.index)
    st = result.settings
    head = (f"twin reproduce: transfer-function plant (Eq. 5.2), model Eq. 5.3, PI Kc = 10 V/mm, Ti = 0.05 s, "
            f"0.2 Hz 2 mm p-p sine, {st['duration_s']:g} s per run ({st['warmup_s']:g} s warm-up), "
            f"noise: {st['noise']} ({max(st['recording_noise_um'], st['sensor_noise_um']):g} um/axis), "
            f"corrector Kp2 = {st['corrector_gain_v_per_mm']:g} V/mm")
    parts = [head, ""]
    for t in tables:
        parts += [format_table(result.rows, t), ""]
    parts.append("Trends (the dissertation's claims):")
    for name, ok, detail in result.trends:
        parts.append(f"  [{'holds' if ok else 'FAILS'}] {name}: {detail}")
    if result.outside:
        parts.append("Cells outside +-40%:")
        for r in result.outside:
            parts.append(f"  Table {r['table']} {r['delay_ms']} ms|{r['interval_cycles']} {r['method']}: "
                         f"ours {r['ours_um']:.2f} vs {r['published_um']:.2f} ({r['diff_pct']:+.0f}%)")
    else:
        parts.append("No cell outside +-40%.")
    return "\n".join(parts)


_FIELDS = ["table", "delay_ms", "interval_cycles", "method", "published_um", "ours_um", "diff_um", "diff_pct",
           "within", "ours_clean_um"]


def _write_csv(path: Path, rows: list) -> None:
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=_FIELDS, extrasaction="ignore")
        w.writeheader()
        for r in rows:
            w.writerow({k: (f"{r[k]:.4f}" if isinstance(r[k], float) else r[k]) for k in _FIELDS})
    os.replace(tmp, path)


def _plot(path: Path, rows: list, table: str) -> None:
    from .plotting import plt, save_figure  # noqa: PLC0415
    labels = [f"{r['delay_ms']}|{r['interval_cycles']}\n{r['method']}" for r in rows]
    x = np.arange(len(rows))
    fig, ax = plt.subplots(figsize=(max(6.0, 0.55 * len(rows) + 2), 4.2))
    ax.bar(x - 0.2, [r["published_um"] for r in rows], 0.4, label="published (sim)", color="0.6")
    ax.bar(x + 0.2, [r["ours_um"] for r in rows], 0.4, label="ours", color="tab:blue")
    ax.errorbar(x - 0.2, [r["published_um"] for r in rows],
                yerr=[[TOLERANCE * r["published_um"] for r in rows]] * 2, fmt="none", ecolor="k",
                capsize=2, lw=0.8, label="+-40%")
    ax.set_xticks(x, labels, fontsize=7)
    ax.set_ylabel("RMS planar error (um)")
    ax.set_xlabel("delay ms | interval cycles, method")
    ax.set_title(f"Table {table}: {TABLE_TITLES.get(table, '')}")
    ax.legend(fontsize=8)
    save_figure(fig, path, dpi=110)


def write_outputs(result: ReproduceResult, out_dir: Path, tables) -> list:
    out_dir.mkdir(parents=True, exist_ok=True)
    files = []
    for t in tables:
        rows = result.table(t)
        p = out_dir / f"table_{t}.csv"
        _write_csv(p, rows)
        files.append(p)
        p = out_dir / f"table_{t}.png"
        _plot(p, rows, t)
        files.append(p)
    p = out_dir / "reproduce.csv"
    _write_csv(p, result.rows)
    files.append(p)
    p = out_dir / "trends.json"
    data = {"settings": result.settings,
            "trends": [{"claim": n, "holds": ok, "detail": d} for n, ok, d in result.trends],
            "outside_tolerance": [{k: r[k] for k in _FIELDS} for r in result.outside]}
    tmp = p.with_name(p.name + ".tmp")
    tmp.write_text(json.dumps(data, indent=2) + "\n")
    os.replace(tmp, p)
    files.append(p)
    p = out_dir / "report.txt"
    p.write_text(format_report(result, tables) + "\n")
    files.append(p)
    return files


def cli_main(tables=None, out_dir: str | Path = "results/reproduce", workers: int = 2,
             duration_s: float | None = None, noise: str = "recording", stream=None) -> int:
    """What ``twin reproduce [TABLE ...] [--out DIR]`` runs: prints the report, writes the files.

    Returns the exit status (0; bad table names raise :class:`~twin.errors.UsageError`).
    """
    stream = stream or sys.stdout
    result = reproduce(tables, out_dir, workers=workers, duration_s=duration_s, noise=noise)
    print(format_report(result, tables or None), file=stream)
    print(f"\nwrote {len(result.files)} files to {out_dir}", file=stream)
    return 0
