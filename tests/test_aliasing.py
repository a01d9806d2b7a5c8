"""Aliasing: a 7 Hz reference against 10 Hz vision is measured as 3 Hz, and the twin warns."""

import io

import numpy as np
import pytest

from twin.analyses.aliasing import alias_frequency, aliasing_demo, demo_scenario, dominant_frequency
from twin.sim.checks import aliasing_message, vision_nyquist_hz, warn_aliasing
from twin.cli import main
from twin.scenario import load_scenario

TF = 'plant.kind="transfer-function"'


def test_alias_arithmetic_and_the_dominant_frequency():
    assert alias_frequency(7.0, 10.0) == pytest.approx(3.0)
    assert alias_frequency(13.0, 10.0) == pytest.approx(3.0)
    assert alias_frequency(4.0, 10.0) == pytest.approx(4.0)
    t = np.arange(300) * 0.1
    x = np.sin(2 * np.pi * 7.0 * t + 0.4) + 0.05 * np.sin(2 * np.pi * 1.0 * t)
    assert dominant_frequency(t, x) == pytest.approx(3.0, abs=0.01)
    tt = np.arange(3000) * 0.002
    assert dominant_frequency(tt, np.cos(2 * np.pi * 7.0 * tt), f_max=20.0) == pytest.approx(7.0, abs=0.01)


def test_seven_hz_against_ten_hz_vision_is_measured_as_the_three_hz_alias():
    base = load_scenario("default", [TF, "sensor.noise_um=0"])
    s = demo_scenario(base, frequency_hz=7.0, duration_s=4.0, amplitude_mm=0.25)
    assert s.interval == 50 and vision_nyquist_hz(s) == pytest.approx(5.0)
    d = aliasing_demo(s)
    assert d.sample_rate_hz == pytest.approx(10.0) and d.expected_alias_hz == pytest.approx(3.0)
    assert d.measured_dominant_hz == pytest.approx(3.0, abs=0.05)
    # the closed loop, fed the alias, carries it: the beat of 7 Hz and 3 Hz in the true output
    assert d.output_alias_amp_mm > 0.2 * d.output_reference_amp_mm > 0
    assert d.warning and "7 Hz" in d.warning and "Nyquist frequency 5 Hz" in d.warning


def test_the_start_up_warning():
    s = load_scenario("default", ["sensor.kind=emulated", "sensor.interval_cycles=50", "trajectory.frequency_hz=7"])
    stream = io.StringIO()
    assert warn_aliasing(s, stream)
    assert stream.getvalue().startswith("twin: warning: the reference contains 7 Hz, above the vision Nyquist")
    assert aliasing_message(s.replace(trajectory={"frequency_hz": 3.0})) is None
    assert aliasing_message(s.replace(sensor={"kind": "encoder"})) is None        # no vision, no Nyquist
    assert aliasing_message(s.replace(sensor={"interval_cycles": 20})) is None    # 25 Hz vision resolves 7 Hz


def test_run_warns_at_start_up(tmp_path, capsys):
    assert main(["run", "default", "--set", TF, "--set", "sensor.kind=emulated", "--set", "sensor.interval_cycles=50",
                 "--set", "trajectory.frequency_hz=7", "--set", "trajectory.amplitude_mm=0.1",
                 "--set", "run.duration_s=1", "--set", "run.warmup_s=0.2",
                 "--set", "controller.following_error_limit_um=0",     # PI on aliased vision swings
                 "--out", str(tmp_path / "r")]) == 0
    assert "warning" in capsys.readouterr().err


def test_cli_demo_writes_the_plot_and_warns(tmp_path, capsys):
    out = tmp_path / "alias"
    assert main(["aliasing", "default", "--set", TF, "--duration-s", "3", "--out", str(out)]) == 0
    cap = capsys.readouterr()
    assert "twin: warning:" in cap.err and "expect aliasing" in cap.err
    assert "dominant frequency of the vision samples" in cap.out
    assert (out / "aliasing.png").stat().st_size > 10_000
    rows = (out / "aliasing_samples.csv").read_text().splitlines()
    assert rows[0] == "capture_s,measured_x_mm" and len(rows) > 15


def test_cli_demo_bad_input_exits_2(tmp_path, capsys):
    out = tmp_path / "alias"
    assert main(["aliasing", "default", "--controller", "encoder-pi", "--out", str(out)]) == 2
    assert main(["aliasing", "default", "--frequency-hz", "-1", "--out", str(out)]) == 2
    assert main(["aliasing", "default", "--set", TF, "--camera", "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 3 and not out.exists()
