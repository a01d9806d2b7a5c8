"""twin bode: the fundamental fit, the bandwidth, the sine dwell against the analytic closed loop."""

import csv
import math

import numpy as np
import pytest

from twin.analyses.bode import (
    bandwidth_hz,
    bode,
    dwell_plan,
    fit_fundamental,
    parse_frequencies,
    snap_frequency,
)
from twin.cli import main
from twin.errors import UsageError
from twin.lti import EQ_5_1
from twin.scenario import load_scenario

TF = 'plant.kind="transfer-function"'
FAST = {"settle_s": 1.0, "min_periods": 2, "min_window_s": 0.5}


def _analytic_baseline(f_hz, dt=0.002, kc=10.0, ti=0.05):
    """T(z) = C G / (1 + C G) of the PI (backward-Euler integral) on Eq. 5.1, mm/mm."""
    zi = np.exp(-2j * np.pi * f_hz * dt)
    b, a = EQ_5_1.num, EQ_5_1.den
    g = zi ** 2 * (b[0] + b[1] * zi + b[2] * zi ** 2) / (a[0] + a[1] * zi + a[2] * zi ** 2)
    c = kc + kc * dt / ti / (1 - zi)
    return c * g / (1 + c * g)


@pytest.mark.parametrize("gain, phase, offset, slope", [(1.0, 0.0, 0.0, 0.0), (0.37, -1.2, 0.2, 0.05),
                                                        (2.5, 2.9, -1.0, 0.0)])
def test_fundamental_fit_is_exact_on_a_synthetic_sine(gain, phase, offset, slope):
    t = np.arange(0.0, 3.0, 0.002)
    f = 2.0
    y = gain * np.sin(2 * np.pi * f * t + phase) + offset + slope * (t - t.mean())
    p = fit_fundamental(t, y, f)
    assert p.amplitude == pytest.approx(gain, abs=1e-10)
    assert math.remainder(np.angle(p.phasor) - phase, 2 * np.pi) == pytest.approx(0.0, abs=1e-10)
    assert p.offset == pytest.approx(offset, abs=1e-10) and p.slope == pytest.approx(slope, abs=1e-10)
    assert p.residual_rms < 1e-10


def test_fundamental_fit_ignores_harmonics_over_whole_periods():
    t = np.arange(0, 400) * 0.002 * 5 / 4       # whole periods of 2 Hz, odd sample spacing
    y = 0.8 * np.sin(2 * np.pi * 2 * t - 0.4) + 0.3 * np.sin(2 * np.pi * 6 * t)
    p = fit_fundamental(t, y, 2.0, trend=False)
    assert p.amplitude == pytest.approx(0.8, abs=1e-9)
    assert np.angle(p.phasor) == pytest.approx(-0.4, abs=1e-9)
    assert p.residual_rms == pytest.approx(0.3 / math.sqrt(2), rel=1e-6)


def test_bandwidth_interpolation_and_edges():
    bw, how = bandwidth_hz([1.0, 10.0], [0.0, -6.0])
    assert how == "interpolated" and bw == pytest.approx(math.sqrt(10.0))
    # a resonant peak above 0 dB first, then the fall: the first crossing counts
    bw, how = bandwidth_hz([1, 2, 4, 8], [0.0, 4.0, -1.0, -9.0])
    assert how == "interpolated" and 4 < bw < 8
    assert bandwidth_hz([1, 2], [-4.0, -8.0])[1] == "below"
    assert bandwidth_hz([1, 2], [0.0, -1.0]) == (2.0, "above")


def test_dwell_plan_and_frequency_grid():
    assert dwell_plan(0.01, 0.002) == (3.0, 1)           # one 100 s period at the bottom
    assert dwell_plan(10.0, 0.002) == (3.0, 20)          # 2 s of whole periods at the top
    assert dwell_plan(0.05, 0.002)[1] == 3
    assert snap_frequency(10.0, 0.002) == pytest.approx(10.0)
    assert 1 / (snap_frequency(7.0, 0.002) * 0.002) == pytest.approx(71)
    f = parse_frequencies(None)
    assert f[0] == pytest.approx(0.01) and f[-1] == pytest.approx(10.0) and len(f) == 14
    assert parse_frequencies("0.1:10:3") == pytest.approx([0.1, 1.0, 10.0])
    assert parse_frequencies("4.5,0.1,1") == [0.1, 1.0, 4.5]
    for bad in ("abc", "1:2", "0,1", "-1,2", "10:1:5"):
        with pytest.raises(UsageError):
            parse_frequencies(bad)


def test_transfer_function_bode_matches_the_analytic_closed_loop():
    s = load_scenario("default", [TF])
    (curve,) = bode(s, setups=("baseline",), frequencies=[0.2, 2.0, 25.0], amplitude_mm=0.1, workers=1,
                    progress=False, warn=False, **FAST)
    pts = curve.sorted()
    assert [p.frequency_hz for p in pts] == pytest.approx([0.2, 2.0, 25.0])
    for p in pts:
        t = _analytic_baseline(p.frequency_hz)
        assert p.gain == pytest.approx(abs(t), rel=1e-4)
        assert p.phase_deg == pytest.approx(np.degrees(np.angle(t)), abs=0.05)
        assert not p.touches_limit
    g = curve.gain_db
    assert abs(g[0]) < 0.1                   # follows at low frequency
    assert g[-1] < -15                       # falls at high frequency
    bw, how = curve.bandwidth
    assert how == "interpolated" and 2.0 < bw < 25.0


def test_saturation_is_detected_at_high_frequency():
    s = load_scenario("default", [TF])
    (curve,) = bode(s, setups=("baseline",), frequencies=[0.2, 10.0], amplitude_mm=1.0, workers=1,
                    progress=False, warn=False, **FAST)
    low, high = curve.sorted()
    assert not low.saturated and low.max_abs_voltage_v < 1.0
    assert high.saturated and high.saturated_fraction > 0.05 and curve.first_saturated_hz == pytest.approx(10.0)


def test_cli_writes_table_csv_and_png_and_warns_above_nyquist(tmp_path, capsys):
    out = tmp_path / "bode"
    rc = main(["bode", "default", "--set", TF, "--frequencies", "0.5,2,8", "--settle-s", "1", "--min-periods", "2",
               "--workers", "1", "--out", str(out)])
    assert rc == 0
    cap = capsys.readouterr()
    assert "baseline" in cap.out and "direct-sensing" in cap.out and "bandwidth" in cap.out
    assert "4.5 Hz" in cap.out
    assert "warning" in cap.err and "Nyquist" in cap.err and "8.06 Hz" in cap.err
    every = list(csv.DictReader((out / "bode.csv").open()))
    rows = [r for r in every if r["linear_plant"] == "0"]
    assert len(rows) == 6 and {r["setup"] for r in rows} == {"baseline", "direct-sensing"}
    assert {r["sensor"] for r in rows} == {"encoder", "emulated"}
    assert {r["setup"] for r in every if r["linear_plant"] == "1"} == {"baseline", "direct-sensing"}
    assert (out / "bode.png").stat().st_size > 10_000


@pytest.mark.parametrize("extra, words", [
    (["--frequencies", "abc"], "--frequencies"),
    (["--setups", "baseline,fast"], "--setups"),
    (["--camera"], "camera"),                             # no table to film on the TF plant
    (["--path-prediction", "cubic"], "--path-prediction"),
    (["--set", "sensor.delay_ms=-1"], "sensor.delay_ms"),
])
def test_cli_bad_input_exits_2_and_writes_nothing(extra, words, tmp_path, capsys):
    out = tmp_path / "bode"
    assert main(["bode", "default", "--set", TF, *extra, "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and words in err
    assert not out.exists()


# -- when it is not linear (issue 12) --------------------------------------------------------


def _dwell(setup, f, amplitude_mm, *overrides):
    from twin.analyses.bode import run_dwell, setup_scenario
    from twin.analyses.bode.dwell import dwell_scenario
    s = setup_scenario(load_scenario("default", list(overrides)), setup)
    f = snap_frequency(f, s.control_period_s)
    ds, settle, n = dwell_scenario(s, f, amplitude_mm, **FAST)
    return run_dwell((setup, ds, f, settle, n))


def test_a_dwell_held_by_anti_windup_is_flagged():
    """2 mm p-p at 3.45 Hz on the table: the output never reaches 10 V (9.99 V), the
    integrator is held by anti-windup: not linear, flagged."""
    p = _dwell("baseline", 3.45, 1.0)
    assert not p.touches_limit and p.max_abs_voltage_v > 9.5
    assert p.limited_fraction > 0.05 and "voltage-limit" in p.flags


def test_stick_slip_is_flagged():
    """0.1 mm p-p at 5.4 Hz: the table never breaks away (-120 dB): flagged, not a gain."""
    p = _dwell("baseline", 5.4, 0.05)
    assert p.gain_db < -60 and p.stuck_fraction > 0.9 and "distortion" in p.flags
    assert _dwell("baseline", 0.5, 1.0).linear


def test_above_the_vision_nyquist_is_flagged():
    p = _dwell("direct-sensing", 8.0, 0.05, TF)
    assert p.aliased and "above-nyquist" in p.flags


def test_bandwidth_is_never_interpolated_across_a_flagged_dwell():
    f, g = [1, 2, 4, 8], [0.0, 1.0, -1.0, -9.0]
    assert bandwidth_hz(f, g)[1] == "interpolated"
    assert bandwidth_hz(f, g, flagged=[False, False, True, False]) == (2.0, "flagged")
    assert bandwidth_hz(f, g, flagged=[False, False, False, True]) == (4.0, "flagged")
    # a flagged stick-slip dwell at -117 dB is no fall through -3 dB
    bw, how = bandwidth_hz([0.1, 1, 10], [-117.0, 0.0, -6.0], flagged=[True, False, False])
    assert how == "interpolated" and 1 < bw < 10
    assert bandwidth_hz([1, 2], [0, -1], flagged=[True, True]) == (None, "none")


def test_two_mm_pp_is_amplitude_limited_and_the_linear_reference_matches_freqz():
    """On the linear plant at 0.1 mm p-p, with the -3 dB crossing located by extra dwells,
    the baseline's bandwidth is PI + Eq. 5.1's closed loop from its transfer function."""
    from twin.analyses.bode import closed_loop, format_table, linear_bandwidth_hz, linear_reference
    s = load_scenario("default", [TF])
    (curve,) = bode(s, setups=("baseline",), frequencies=[1.0, 5.0, 12.0], amplitude_mm=1.0, workers=1,
                    progress=False, warn=False, refine=True, **FAST)
    assert curve.bandwidth[1] == "flagged"            # 5 and 12 Hz sit at the voltage limit
    linear, freqz_bw = linear_reference(s, ("baseline",), [1.0, 5.0, 12.0], workers=1, progress=False, **FAST)
    bw, how = linear[0].bandwidth
    assert freqz_bw == pytest.approx(linear_bandwidth_hz(*closed_loop(10.0, 0.05, 0.002)))
    assert freqz_bw == pytest.approx(9.69, abs=0.01)              # the independent calculation
    assert how == "interpolated" and bw == pytest.approx(freqz_bw, rel=0.005)
    assert len(linear[0].points) > 3 and all(p.linear for p in linear[0].points)
    text = format_table([curve], 1.0, linear, freqz_bw)
    assert "amplitude-limited at 2 mm p-p" in text and "freqz" in text
