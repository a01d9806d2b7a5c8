"""The command line: bad input is one line and exit 2; good input writes metrics.json."""

import json
import subprocess
import sys

import pytest

from twin.cli import main


@pytest.mark.parametrize("argv, words", [
    (["run", "default", "--set", "sensor.frobnicate=1"], "unknown key sensor.frobnicate"),
    (["run", "default", "--set", "sensor.delay_ms=\"slow\""], "expected a number"),
    (["run", "default", "--set", "sensor.delay_ms=-3"], "out of range"),
    (["run", "default", "--set", "controller.kind=\"lqr\""], "allowed values"),
    (["run", "/nonexistent/scenario.toml"], "not found"),
    (["run", "no-such-scenario"], "unknown scenario"),
    (["run", "default", "--set", "nonsense"], "KEY=VALUE"),
    (["run", "default", "--set", "controller.kind=\"smith\"", "--set", "controller.model=\"eq5.1\"",
      "--set", "controller.model_friction_scale=0.9"], "needs a model with friction"),
    (["compare", "default", "--controllers", "encoder-pi@continuous"], "already continuous"),
    (["run", "default", "--set", "machine.periodic_lead_error_um=nan"], "finite"),
    (["run", "default", "--set", "plant.kind=\"transfer-function\"", "--set", "controller.kind=\"smith\"",
      "--set", "controller.friction_adaptation=0.3"], "needs a model with friction"),
    (["run", "default", "--set", "sensor.averaging=4"], "do not fit in an interval"),
])
def test_bad_input_is_one_line_and_exit_2(argv, words, capsys, tmp_path):
    out = tmp_path / "out"
    assert main(argv + ["--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and words in err
    assert not out.exists(), "nothing half-written"


def test_bad_toml_file(tmp_path, capsys):
    f = tmp_path / "broken.toml"
    f.write_text("[run\nduration_s = ")
    assert main(["run", str(f)]) == 2
    assert "not valid TOML" in capsys.readouterr().err


def test_no_traceback_from_the_console_script(tmp_path):
    p = subprocess.run([sys.executable, "-m", "twin.cli", "run", "default", "--set", "run.seed=-1"],
                       capture_output=True, text=True)
    assert p.returncode == 2
    assert "Traceback" not in p.stderr and "run.seed" in p.stderr


def test_run_writes_metrics_and_timeseries(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["run", "default", "--set", "run.duration_s=1.5", "--set", "run.warmup_s=0.5", "--out", str(out)]) == 0
    m = json.loads((out / "metrics.json").read_text())
    for key in ("scenario", "plant", "sensor", "controller", "duration_s", "wall_time_s", "real_time_factor",
                "rms_planar_error_um", "max_planar_error_um", "rms_axis_error_um", "encoder_believed_rms_error_um",
                "vision"):
        assert key in m
    assert m["vision"] is None and m["duration_s"] == pytest.approx(1.5)
    rows = (out / "timeseries.csv").read_text().splitlines()
    assert rows[0].startswith("t_s,ref_x_mm") and len(rows) == 1 + 750
    assert "true RMS planar error" in capsys.readouterr().out


def test_list_shows_the_scenarios(capsys):
    assert main(["list"]) == 0
    assert "default" in capsys.readouterr().out


@pytest.mark.parametrize("argv", [
    ["run", "default", "--out", "/proc/twin-out"],
    ["run", "default", "--rerun", "/proc/twin.rrd"],
    ["compare", "default", "--out", "/proc/twin-out"],
    ["sweep", "default", "--grid", "run.seed=1,2", "--out", "/proc/twin-out"],
])
def test_unwritable_output_is_bad_input(argv, capsys):
    assert main(argv) == 2
    assert "cannot write there" in capsys.readouterr().err
