"""One published cell as a scenario, and all of them run: :func:`reproduce`."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .published import SIM_TABLES, TOLERANCE, published_rows
from .report import ReproduceResult, write_outputs
from .trends import check_trends

__all__ = ["CORRECTOR_GAIN_V_PER_MM", "RECORDING_NOISE_UM", "SENSOR_NOISE_UM", "DEFAULT_DURATION_S", "method_overrides", "case_scenario", "run_case", "reproduce"]


CORRECTOR_GAIN_V_PER_MM = 1.0


RECORDING_NOISE_UM = 3.3      # per axis; continuous case sqrt(1.63^2 + 2 * 3.3^2) ~ 5.0 um planar


SENSOR_NOISE_UM = 10.0        # per axis, in the loop: continuous case ~ 4.9 um planar


DEFAULT_DURATION_S = 20.0     # four periods of the 0.2 Hz sine (1 s warm-up excluded)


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
    from ...scenario import load_scenario  # noqa: PLC0415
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
    from ...sim.loop import simulate  # noqa: PLC0415
    from ...sim.metrics import compute_metrics, figure  # noqa: PLC0415
    delay_ms, interval, method, duration_s, noise, gain = case
    s = case_scenario(delay_ms, interval, method, duration_s, noise, gain)
    r = simulate(s)
    m = compute_metrics(r)
    if r.status != "ok":                 # stopped safely: no tracking figure to set beside the table's
        nan = float("nan")
        return {"rms_um": nan, "rms_clean_um": nan, "rms_x_um": nan, "max_um": nan,
                "max_abs_voltage_v": m["max_abs_voltage_v"], "status": m["status"]}
    keep = r.t_s >= s.run.warmup_s
    err = (r.reference_m - r.true_m)[keep]
    clean = float(np.sqrt(np.mean(np.sum(err ** 2, axis=1)))) * 1e6
    if noise == "recording":
        # the same noise sequence for every cell (common random numbers): cells differ by control only
        n = np.random.default_rng([s.run.seed, 99]).normal(0.0, RECORDING_NOISE_UM * 1e-6, err.shape)
        rms = float(np.sqrt(np.mean(np.sum((err - n) ** 2, axis=1)))) * 1e6
    else:
        rms = figure(m, "rms_planar_error_um")
    return {"rms_um": rms, "rms_clean_um": clean, "rms_x_um": m["rms_axis_error_um"]["x"],
            "max_um": figure(m, "max_planar_error_um"), "max_abs_voltage_v": m["max_abs_voltage_v"],
            "status": m["status"]}


def _progress(total: int, enabled: bool):
    if not enabled:
        return None
    from ...progress import progress_bar  # noqa: PLC0415
    return progress_bar(total, "reproduce", "run")


def reproduce(tables=None, out_dir: str | Path | None = "results/reproduce", workers: int = 2,
              duration_s: float | None = None, noise: str = "recording",
              corrector_gain: float = CORRECTOR_GAIN_V_PER_MM, progress: bool = True,
              scheduler: str | None = None) -> ReproduceResult:
    """Re-run the simulation tables and compare them with the published numbers.

    Parameters
    ----------
    tables : list of str, optional
        Any of :data:`SIM_TABLES` (all by default).
    out_dir : path or None
        Where the per-table CSV and PNG, ``reproduce.csv`` and ``trends.json`` go (None: nowhere).
    workers : int
        Local worker processes running cells in parallel (1: in this process).
    scheduler : str, optional
        A Dask scheduler address to send the cells to (see :mod:`twin.analyses.engine`).
    duration_s : float
        Simulated time per cell (default 20 s = four periods of the sine).
    noise : "recording" or "sensor"
        Where the dissertation's Gaussian noise goes (see the module docstring).
    corrector_gain : float
        Kp2 of the ``*_m`` methods, V/mm.
    """
    from ...errors import UsageError  # noqa: PLC0415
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
    bar = _progress(len(cases), progress)
    from ..engine import Pool  # noqa: PLC0415
    with Pool(workers, scheduler) as pool:
        results = dict(zip(keys, pool.map(run_case, cases, progress=bar.update if bar else None)))
    if bar:
        bar.close()
    for r in rows:
        res = results[(r["delay_ms"], r["interval_cycles"], r["method"])]
        r["ours_um"] = res["rms_um"]
        r["ours_clean_um"] = res["rms_clean_um"]
        r["status"] = res.get("status", "ok")          # "safe-stop": no figure (NaN) beside theirs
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
