"""twin sweep: the grid, validation before any run, parallel == serial, rows kept on interrupt."""

import csv

import pytest

from twin.cli import main
from twin.errors import ScenarioError
from twin.analyses.sweep import METRIC_COLUMNS, build_cases, parse_grid, run_sweep, split_values

TF = ["--set", "plant.kind=transfer-function", "--set", "sensor.kind=emulated", "--set", "sensor.noise_um=0.5",
      "--set", "sensor.interval_cycles=50", "--set", "run.duration_s=2.5", "--set", "run.warmup_s=0.5"]
GRID = ["--grid", "sensor.delay_ms=0,100", "--grid", "controller.kind=smith,modified-smith"]


def _rows(path):
    return list(csv.DictReader(path.open()))


def test_grid_parsing():
    assert split_values('1, 2 ,3') == ["1", "2", "3"]
    assert split_values('[0.0, 1.0],[2, 3]') == ["[0.0, 1.0]", "[2, 3]"]
    assert parse_grid(["trajectory.center_mm=[0, 0],[5, 5]", "controller.kind=smith,\"pi\""]) == [
        ("trajectory.center_mm", [[0, 0], [5, 5]]), ("controller.kind", ["smith", "pi"])]
    for bad in (["sensor.delay_ms"], ["sensor.delay_ms="], ["sensor.delay_ms=1,,2"], ["nosection=1"],
                ["sensor.delay_ms=1", "sensor.delay_ms=2"], ["bogus.key=1"]):
        with pytest.raises(ScenarioError):
            parse_grid(bad)


def test_cases_are_the_product_last_key_fastest():
    grid = parse_grid(["sensor.delay_ms=0,100", "controller.kind=smith,modified-smith"])
    cases = build_cases("default", grid, ["sensor.kind=emulated", "sensor.interval_cycles=50"])
    assert [(c.values["sensor.delay_ms"], c.values["controller.kind"]) for c in cases] == [
        (0.0, "smith"), (0.0, "modified-smith"), (100.0, "smith"), (100.0, "modified-smith")]
    assert all(c.scenario.sensor.interval_cycles == 50 for c in cases)


def test_sweep_writes_one_row_per_case_and_parallel_equals_serial(tmp_path, capsys):
    par, ser = tmp_path / "par", tmp_path / "ser"
    assert main(["sweep", "default", *TF, *GRID, "--workers", "2", "--out", str(par)]) == 0
    assert main(["sweep", "default", *TF, *GRID, "--workers", "1", "--out", str(ser)]) == 0
    out = capsys.readouterr().out
    assert "rms_planar_error_um" in out and "4 of 4 cases" in out
    rows = _rows(par / "sweep.csv")
    assert len(rows) == 4 and [r["case"] for r in rows] == ["0", "1", "2", "3"]
    assert list(rows[0])[:3] == ["case", "sensor.delay_ms", "controller.kind"]
    assert set(METRIC_COLUMNS) <= set(rows[0])
    assert rows[0]["vision_frames"] and float(rows[0]["vision_rms_measurement_error_um"]) > 0
    assert float(rows[2]["rms_planar_error_um"]) > float(rows[0]["rms_planar_error_um"])   # delay hurts
    # deterministic: the same bytes whatever the number of workers
    assert (par / "sweep.csv").read_bytes() == (ser / "sweep.csv").read_bytes()
    assert (par / "sweep.json").exists()


@pytest.mark.parametrize("argv, words", [
    (["--grid", "sensor.frobnicate=1,2"], "unknown key sensor.frobnicate"),
    (["--grid", "nosuch.key=1,2"], "unknown section"),
    (["--grid", "sensor.delay_ms=0,-5"], "out of range"),
    (["--grid", "controller.kind=smith,lqr"], "allowed values"),
    (["--grid", "sensor.delay_ms"], "KEY=V1,V2"),
    (["--grid", "run.control_rate_hz=500,1000"], "control_rate_hz"),    # found by assembling, before any run
    ([], "--grid"),
])
def test_bad_grid_exits_2_before_any_run_and_writes_nothing(argv, words, tmp_path, capsys):
    out = tmp_path / "sweep"
    assert main(["sweep", "default", *TF, *argv, "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and words in err and "Traceback" not in err
    assert not out.exists()


def test_sweep_warns_when_a_case_aliases(tmp_path, capsys):
    out = tmp_path / "sweep"
    assert main(["sweep", "default", *TF, "--set", "trajectory.amplitude_mm=0.1",
                 "--grid", "trajectory.frequency_hz=1,7", "--workers", "1", "--out", str(out)]) == 0
    err = capsys.readouterr().err
    assert "warning" in err and "1 of 2 cases alias" in err and "Nyquist" in err
    assert [r["aliasing"] for r in _rows(out / "sweep.csv")] == ["0", "1"]


# top-level so a pool could pickle them
def _metric_of_delay(s):
    return {"delay": s.sensor.delay_ms, "twice": 2 * s.sensor.delay_ms}


def _fails_on_100(s):
    if s.sensor.delay_ms == 100:
        raise RuntimeError("boom")
    return {"delay": s.sensor.delay_ms}


_calls = []


def _interrupt_on_third(s):
    _calls.append(s.sensor.delay_ms)
    if len(_calls) == 3:
        raise KeyboardInterrupt
    return {"delay": s.sensor.delay_ms}


def _cases():
    grid = parse_grid(["sensor.delay_ms=0,50,100,150"])
    return build_cases("default", grid, ["sensor.kind=emulated"]), [k for k, _ in grid]


def test_custom_case_function_and_a_failed_case_kept(tmp_path):
    cases, keys = _cases()
    res = run_sweep(cases, keys, tmp_path / "a.csv", workers=1, progress=False, case_fn=_metric_of_delay)
    assert [r["twice"] for r in res.rows] == [0, 100, 200, 300]
    res = run_sweep(cases, keys, tmp_path / "b.csv", workers=1, progress=False, case_fn=_fails_on_100)
    rows = _rows(tmp_path / "b.csv")
    assert len(rows) == 4 and res.failed == [(2, "RuntimeError: boom")]
    assert rows[2]["error"] == "RuntimeError: boom" and rows[3]["delay"] == "150"


def test_an_interrupted_sweep_keeps_the_cases_it_finished(tmp_path):
    cases, keys = _cases()
    _calls.clear()
    res = run_sweep(cases, keys, tmp_path / "c.csv", workers=1, progress=False, case_fn=_interrupt_on_third)
    assert res.interrupted and len(res.rows) == 2
    rows = _rows(tmp_path / "c.csv")
    assert [r["sensor.delay_ms"] for r in rows] == ["0", "50"]
