"""Every path that can fail is checked before the work starts: one line, exit 2, nothing written.

One test per defect found by trying the twin as a hostile new user would (issue 12).
"""

from __future__ import annotations

import subprocess
import sys

import pytest

from twin.cli import main


def _refused(argv, capsys, words, out=None):
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "Traceback" not in err, err
    assert words in err, err
    if out is not None:
        assert not out.exists(), "nothing half-written"


@pytest.mark.parametrize("extra, words", [
    (["--frequencies", "nan"], "positive, finite"),
    (["--frequencies", "1,nan"], "positive, finite"),
    (["--frequencies", "1:inf:3"], "--frequencies"),
    (["--settle-s", "inf"], "--settle-s inf"),
    (["--max-window-s", "nan"], "--max-window-s nan"),
    (["--frequencies", "0.0001"], "--frequencies: 0.0001 Hz needs a dwell"),   # not run.duration_s
    (["--delay-ms", "nan"], "--delay-ms"),
])
def test_bode_arguments(extra, words, tmp_path, capsys):
    out = tmp_path / "bode"
    _refused(["bode", "default", *extra, "--out", str(out)], capsys, words, out)


@pytest.mark.parametrize("extra, words", [
    (["--duration-s", "-1"], "--duration-s -1"),
    (["--duration-s", "nan"], "--duration-s nan"),
])
def test_identify_duration(extra, words, capsys):
    _refused(["identify", "default", *extra], capsys, words)


def test_identify_json_naming_a_folder_is_refused_before_the_fit(tmp_path, capsys):
    _refused(["identify", "default", "--json", str(tmp_path)], capsys, "is a folder")
    assert not list(tmp_path.iterdir()), "no .tmp left"


def test_rerun_naming_a_folder_is_refused_before_the_run(tmp_path, capsys):
    folder = tmp_path / "rec"
    folder.mkdir()
    out = tmp_path / "out"
    _refused(["run", "default", "--set", "run.duration_s=0.5", "--set", "run.warmup_s=0.1", "--out", str(out),
              "--rerun", str(folder)], capsys, "--rerun", out)
    assert not list(tmp_path.glob("*.tmp"))


def test_out_naming_a_file_is_refused(tmp_path, capsys):
    f = tmp_path / "file"
    f.write_text("x")
    _refused(["run", "default", "--out", str(f)], capsys, "is a file, not a folder")


def test_non_utf8_scenario_file(tmp_path, capsys):
    f = tmp_path / "latin1.toml"
    f.write_bytes(b'[run]\nsummary = "caf\xe9"\n')
    _refused(["run", str(f)], capsys, "not UTF-8")
    p = subprocess.run([sys.executable, "-m", "twin.cli", "list"], capture_output=True, text=True)
    assert p.returncode == 0


def test_a_folder_given_as_scenario(tmp_path, capsys):
    _refused(["run", str(tmp_path)], capsys, "is a folder")


@pytest.mark.parametrize("value", ['[[nan, "dry"]]', '[[-1.0, "dry"]]', '[[inf, "dry"]]'])
def test_friction_schedule_times_must_be_finite(value, tmp_path, capsys):
    _refused(["run", "default", "--set", f"machine.friction_schedule={value}", "--out", str(tmp_path / "o")],
             capsys, "finite time >= 0", tmp_path / "o")


def test_lubrication_offset(capsys):
    _refused(["lubrication", "--drive-offset-v", "nan"], capsys, "--drive-offset-v nan")
    _refused(["lubrication", "--drive-offset-v", "5"], capsys, "allowed -2 to 2 V")


@pytest.mark.parametrize("controllers, words", [
    ("", "--controllers ''"),                     # it ran the defaults
    ("smith,", "--controllers 'smith,'"),
    ("smith,smith", "smith given twice"),         # one row was lost in compare.json
])
def test_compare_controllers(controllers, words, tmp_path, capsys):
    out = tmp_path / "c"
    _refused(["compare", "default", "--controllers", controllers, "--out", str(out)], capsys, words, out)


@pytest.mark.parametrize("grid, words", [
    ("sensordelay=1,2", "--grid 'sensordelay=1'"),
    ("sensor.delay_ms=1,{", "--grid 'sensor.delay_ms={'"),
])
def test_a_bad_grid_key_is_reported_as_grid(grid, words, tmp_path, capsys):
    _refused(["sweep", "default", "--grid", grid, "--out", str(tmp_path / "s")], capsys, words)
    assert "--set" not in capsys.readouterr().err


def test_blackouts_must_be_intervals(capsys):
    _refused(["run", "default", "--set", 'sensor.kind="emulated"', "--set", "sensor.blackouts=[[1.0]]"],
             capsys, "[t0_s, t1_s]")


def test_a_sweep_case_outside_the_travel_is_refused_before_any_runs(tmp_path, capsys):
    out = tmp_path / "s"
    _refused(["sweep", "default", "--grid", "trajectory.center_mm=[0, 0],[49.5, 0]", "--out", str(out)],
             capsys, "--grid case trajectory.center_mm=[49.5, 0.0]: the reference leaves the soft travel", out)
