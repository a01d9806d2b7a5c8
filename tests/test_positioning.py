"""``twin positioning-test``: the ISO 230-2:2014 evaluation by hand, the test cycle, the readings, the table, the loop."""

from __future__ import annotations

import json
from types import SimpleNamespace

import numpy as np
import pytest

from twin.analyses.positioning import PositioningPlan, iso230_2, per_target, table_from_test
from twin.analyses.positioning.runs import dwell_segments, read_dwells
from twin.cli import main
from twin.toolpath import plan_program

# -- the evaluation against a hand computation ---------------------------------------------

# Three targets, five approaches each way (um).  Every set is chosen so that its standard
# deviation (n - 1 = 4 in the denominator) is a whole number:
#   target 1  up   1 1 3 3 2    mean 2, deviations -1 -1 1 1 0, sum of squares 4, s = 1
#             down 6 6 6 6 6    mean 6, s = 0
#   target 2  up   4 4 4 4 4    mean 4, s = 0
#             down 8 8 10 10 9  mean 9, s = 1
#   target 3  up  -2 -2 2 2 0   mean 0, sum of squares 16, s = 2
#             down 3 3 5 5 4    mean 4, s = 1
UP = [[1, 1, 3, 3, 2], [4, 4, 4, 4, 4], [-2, -2, 2, 2, 0]]
DOWN = [[6, 6, 6, 6, 6], [8, 8, 10, 10, 9], [3, 3, 5, 5, 4]]
# By hand:
#   B_i = x̄↑ - x̄↓ = -4, -5, -4           B = max |B_i| = 5        B̄ = -13/3
#   R_i↑ = 4 s↑ = 4, 0, 8  (R↑ = 8)        R_i↓ = 0, 4, 4  (R↓ = 4)
#   R_i = max(2s↑ + 2s↓ + |B_i|, R_i↑, R_i↓) = max(6, 4, 0), max(7, 0, 4), max(10, 8, 4) = 6, 7, 10: R = 10
#   E↑ = 4 - 0 = 4    E↓ = 9 - 4 = 5    E = max(2, 4, 0, 6, 9, 4) - min(...) = 9 - 0 = 9
#   x̄_i = 4, 6.5, 2:  M = 4.5
#   A↑: x̄↑ + 2s↑ = 4, 4, 4; x̄↑ - 2s↑ = 0, 4, -4: A↑ = 4 - (-4) = 8
#   A↓: x̄↓ + 2s↓ = 6, 11, 6; x̄↓ - 2s↓ = 6, 7, 2: A↓ = 11 - 2 = 9
#   A = max(4, 11) - min(-4, 2) = 15
BY_HAND = {"A_um": 15.0, "A_up_um": 8.0, "A_down_um": 9.0, "B_um": 5.0, "B_mean_um": -13.0 / 3.0, "R_um": 10.0,
           "R_up_um": 8.0, "R_down_um": 4.0, "E_um": 9.0, "E_up_um": 4.0, "E_down_um": 5.0, "M_um": 4.5}


def test_the_evaluation_matches_the_hand_computation():
    figures = iso230_2(UP, DOWN)
    assert figures.keys() == BY_HAND.keys()
    for key, value in BY_HAND.items():
        assert figures[key] == pytest.approx(value, abs=1e-12), key
    t = per_target(UP, DOWN)
    assert t["s_up"].tolist() == pytest.approx([1.0, 0.0, 2.0])
    assert t["R"].tolist() == pytest.approx([6.0, 7.0, 10.0])


def test_a_missing_reading_gives_no_figures_and_one_run_no_repeatability():
    up = np.array(UP, dtype=float)
    up[1, 2] = np.nan
    assert all(v is None for v in iso230_2(up, DOWN).values())
    with pytest.raises(ValueError, match="two approaches"):
        iso230_2([[1.0]], [[2.0]])


# -- the test cycle ------------------------------------------------------------------------

def test_the_cycle_has_uneven_targets_and_is_the_program_the_twin_runs(tmp_path):
    plan = PositioningPlan("y", (-20.0, 20.0), targets=6, runs=2, dwell_s=0.6, settle_s=0.3, seed=3)
    p = plan.targets_mm
    assert p[0] == -20.0 and p[-1] == 20.0 and np.all(np.diff(p) > 0)
    assert np.ptp(np.diff(p)) > 0.5                   # not evenly spaced: periodic errors read at other phases
    program = plan.write_program(tmp_path)
    path = plan_program(program, rapid_mm_min=1500, max_feed_mm_min=1500, acceleration_mm_s2=200,
                        junction_deviation_mm=0.01)
    dt = 0.002
    ref = path.position_mm(np.arange(0, path.duration_s + 0.5, dt)) * 1e-3
    assert np.all(ref[:, 0] == 0.0)                   # the other axis stays at home
    assert ref[:, 1].min() * 1e3 == pytest.approx(-22.0) and ref[:, 1].max() * 1e3 == pytest.approx(22.0)  # overrun
    rests = dwell_segments(ref, int(0.8 * plan.dwell_s / dt))
    assert abs(ref[rests[-1][0] + 1, 1]) * 1e3 == pytest.approx(22.0)    # the end of the program, at the overrun
    rests = rests[:-1]
    assert len(rests) == len(plan.approaches()) == 2 * 2 * 6
    for (a, b), ap in zip(rests, plan.approaches()):
        assert ref[a + 1, 1] * 1e3 == pytest.approx(p[ap.target], abs=1e-9)
        before = ref[a - 5, 1] * 1e3
        assert (before < p[ap.target]) == (ap.direction == "+")   # approached from below in +, above in -


# -- the readings and the table, on a run made up by hand --------------------------------

def _made_up_run(plan, tmp_path, pitch, backlash_m, perp):
    """A RunResult stand-in: the plan's reference, the tool off it by ``pitch(q) -+ b/2`` along the
    axis (the sign of the last commanded move) and ``perp(q)`` across, 5 um more while it settles
    (before the reading window), frames of the truth."""
    program = plan.write_program(tmp_path)
    path = plan_program(program, rapid_mm_min=1500, max_feed_mm_min=1500, acceleration_mm_s2=200,
                        junction_deviation_mm=0.01)
    dt = 0.002
    ref = path.position_mm(np.arange(0, path.duration_s + 0.5, dt)) * 1e-3
    i = plan.index
    v = np.diff(ref[:, i], prepend=ref[0, i])
    last = np.sign(v)
    for k in range(1, len(last)):                    # hold the last direction through the rests
        if last[k] == 0:
            last[k] = last[k - 1]
    true = ref.copy()
    true[:, i] += pitch(ref[:, i]) - 0.5 * backlash_m * last
    true[:, 1 - i] += perp(ref[:, i])
    for a, _ in dwell_segments(ref, int(0.8 * plan.dwell_s / dt)):     # settling: 5 um off for 0.2 s after arriving
        true[a:a + int(0.2 / dt), i] += 5e-6
    caps = np.arange(0, len(ref), 50)
    log = np.column_stack([caps, caps + 50, true[caps], true[caps], np.ones(len(caps))])
    return SimpleNamespace(scenario=SimpleNamespace(control_period_s=dt), reference_m=ref, true_m=true,
                           encoder_m=ref.copy(), measurements=log)


def test_readings_recover_the_errors_and_the_table_holds_them(tmp_path):
    plans = {0: PositioningPlan("x", (-30.0, 30.0), targets=5, runs=2, dwell_s=0.6, settle_s=0.3),
             1: PositioningPlan("y", (-30.0, 30.0), targets=5, runs=2, dwell_s=0.6, settle_s=0.3)}
    squareness = 250e-6
    errors = {0: (lambda q: 6e-6 + 40e-6 * q / 0.05, 20e-6, lambda q: 2e-6 * (q / 0.03) ** 2),
              1: (lambda q: -25e-6 * q / 0.05, 10e-6, lambda q: -squareness * q)}
    tests = {}
    for axis, plan in plans.items():
        pitch, b, perp = errors[axis]
        r = _made_up_run(plan, tmp_path / plan.axis, pitch, b, perp)
        readings = read_dwells(r, plan)
        assert readings["frames"].min() >= 3           # frames captured in each reading window
        tests[axis] = (plan, readings)
        up = np.zeros((plan.targets, plan.runs))
        down = np.zeros_like(up)
        for k, ap in enumerate(plan.approaches()):
            dev = (readings["camera"][k, axis] - plan.targets_mm[ap.target] * 1e-3) * 1e6
            (up if ap.direction == "+" else down)[ap.target, ap.run - 1] = dev
        f = iso230_2(up, down)
        assert f["B_mean_um"] == pytest.approx(-b * 1e6, abs=1e-6)
        assert f["M_um"] == pytest.approx(abs(pitch(0.03) - pitch(-0.03)) * 1e6, abs=1e-6)
        assert f["R_up_um"] == pytest.approx(0.0, abs=1e-6)
    table = table_from_test(tests, "camera", spacing_mm=2.5)
    assert table.backlash_m[0] == pytest.approx(20e-6, abs=1e-9)
    assert table.backlash_m[1] == pytest.approx(10e-6, abs=1e-9)
    assert table.squareness_rad == pytest.approx(squareness, rel=1e-6)
    for q in (-0.03, -0.01, 0.02):               # on the targets' line the table is the pitch error
        assert table.delta_m([q, 0.0], (1.0, 0.0))[0] == pytest.approx(errors[0][0](q) - 10e-6, abs=2e-7)
        assert table.delta_m([0.0, q], (0.0, -1.0))[1] == pytest.approx(errors[1][0](q) + 5e-6, abs=2e-7)
    assert table.delta_m([0.02, 0.0])[1] == pytest.approx(2e-6 * (0.02 / 0.03) ** 2, abs=2e-7)   # straightness


# -- the command ---------------------------------------------------------------------------

SHORT = ["--axis", "x", "--targets", "3", "--runs", "2", "--span-mm=-6:6", "--dwell-s", "0.6", "--settle-s", "0.3",
         "--workers", "1", "--set", "sensor.kind='emulated'", "--set", "sensor.interval_cycles=25"]


def test_the_command_writes_the_figures_the_csv_and_the_plot(tmp_path, capsys):
    out = tmp_path / "pt"
    assert main(["positioning-test", "uncompensated", *SHORT, "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "camera - truth" in text and "simulated" in text
    doc = json.loads((out / "positioning.json").read_text())
    x = doc["axes"]["x"]
    for inst in ("truth", "camera", "encoder"):
        assert set(x[inst]) >= {"A_um", "A_up_um", "A_down_um", "B_um", "B_mean_um", "R_um", "R_up_um", "R_down_um",
                                "E_um", "M_um"}
    assert x["camera_vs_truth"]["agrees"] and x["largest_motion_in_a_reading_um"] < 0.1     # read at rest
    assert x["truth"]["M_um"] > 5.0           # 60 um over 100 mm: 7.2 um between the end targets 12 mm apart
    assert x["encoder"]["M_um"] < 0.5         # the encoders see none of it
    assert doc["injected"]["lead_error_um"]["x"] == 60.0
    rows = (out / "positioning.csv").read_text().splitlines()
    assert rows[0].startswith("axis,run,direction,target_mm,deviation_truth_um,deviation_camera_um,deviation_encoder_um")
    assert len(rows) == 1 + 2 * 2 * 3
    assert (out / "positioning-x.png").stat().st_size > 0 and (out / "positioning-x.nc").is_file()


def test_the_loop_compensates_and_the_linuxcnc_file_does_what_the_table_does(tmp_path, capsys):
    out = tmp_path / "loop"
    assert main(["positioning-test", "uncompensated", *SHORT, "--compensate", "camera", "--no-circular",
                 "--export", "linuxcnc,csv", "--out", str(out)]) == 0
    doc = json.loads((out / "loop.json").read_text())
    assert list(doc["stages"]) == ["before", "after-twin", "after-linuxcnc"]
    assert doc["checks"]["A_truth_before_over_after"]["x"] > 3.0
    assert doc["checks"]["B_truth_after_um"]["x"] < 2.0
    assert doc["exports"]["read_back_um"]["linuxcnc"]["along_axes"] < 0.002      # the table it came from, to 1 nm
    assert doc["exports"]["read_back_um"]["csv"]["along_axes"] < 0.002           # compensation.csv: both axes
    # the runs: a 1 nm difference in the command can move a stop by a stick-slip of the nut's friction
    assert doc["checks"]["same_figures_as_table_um"]["linuxcnc"] < 0.5
    comp = out / "compensation"
    rows = [line.split() for line in (comp / "compensation-x.type0.comp").read_text().splitlines()]
    nominal = [float(r[0]) for r in rows]
    assert all(len(r) == 3 for r in rows) and nominal == sorted(nominal) and len(set(nominal)) == len(nominal)
    assert "COMP_FILE_TYPE = 0" in (comp / "linuxcnc.ini").read_text()
    assert "no cross compensation" in capsys.readouterr().out


@pytest.mark.parametrize("argv, words", [
    (["--axis", "z"], "--axis"),
    (["--span-mm", "10:5"], "--span-mm"),
    (["--span-mm=-49:49"], "travel"),
    (["--runs", "1"], "--runs"),
    (["--compensate", "camera", "--export", "fanuc"], "--export"),
    (["--controllers", "encoder-pi+compensation"], "needs a compensation table"),
])
def test_bad_input_is_one_line_exit_2_and_leaves_nothing(argv, words, tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["positioning-test", "default", *argv, "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and words in err
    assert not out.exists()


# -- the angles (issue 28): yaw per target, the Abbe error at the tool ----------------------

ANGLES = ["--set", "machine.yaw_urad=[40, 25]", "--set", "machine.tool_offset_mm=[40, 30, 0]",
          "--set", "sensor.target='star'", "--set", "sensor.roi_px=0"]


def test_the_angles_show_where_they_act_and_the_abbe_error_is_yaw_times_the_offset(tmp_path, capsys):
    out = tmp_path / "angles"
    assert main(["positioning-test", "default", *SHORT, *ANGLES, "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "yaw per 100 mm of x" in text and "at the camera's point (truth)" in text
    doc = json.loads((out / "positioning.json").read_text())
    x = doc["axes"]["x"]
    a, pt = x["angles"], x["angles"]["per_target"]
    # the program commands the tool point: the carriages about home, the tool 40, 30 mm beyond
    assert doc["test"]["plans"]["x"]["home_mm"] == [40.0, 30.0]
    assert pt["P_mm"][0] == 34.0 and pt["carriage_mm"][0] == -6.0
    # the yaw the X carriage turns by: 40 urad per 100 mm of its travel, zero at home
    assert pt["yaw_injected_urad"][0] == pytest.approx(-2.4, abs=1e-9)
    assert a["yaw_per_100mm_urad"]["injected"] == pytest.approx(40.0, rel=1e-6)
    assert a["yaw_per_100mm_urad"]["true"] == pytest.approx(40.0, rel=0.01)       # the model turns as injected
    # the camera's reading of it: 6 frames a reading of 9 urad each, over 12 mm: within its standard error
    y = a["yaw_per_100mm_urad"]
    assert abs(y["measured"] - 40.0) < 4.0 * y["measured_se"]
    # the Abbe error the model makes (tool less the optical centre, at each frame) is the geometry's
    # omega x d: along x -yaw dy, across +yaw dx, to 2 nm
    yaw = np.array(pt["yaw_injected_urad"]) * 1e-6
    assert np.allclose(pt["abbe_true_along_um"], -yaw * 30e-3 * 1e6, atol=0.002)
    assert np.allclose(pt["abbe_true_across_um"], yaw * 40e-3 * 1e6, atol=0.002)
    assert np.allclose(pt["abbe_injected_along_um"], -yaw * 30e-3 * 1e6, atol=1e-4)
    # the figures at the camera's point are the tool's less that error; the test's own rows are beside them
    f = a["figures_um"]
    assert set(f) == {"tool", "camera_point", "camera", "camera_with_yaw"}
    assert f["tool"]["A_um"] == x["truth"]["A_um"] and f["camera"]["M_um"] == x["camera"]["M_um"]
    truth = x["per_target"]["truth"]
    mean_tool = 0.5 * (np.array(truth["mean_up_um"]) + np.array(truth["mean_down_um"]))
    assert f["tool"]["M_um"] == pytest.approx(np.ptp(mean_tool), abs=1e-3)
    assert f["camera_point"]["M_um"] == pytest.approx(np.ptp(mean_tool - np.array(pt["abbe_true_along_um"])), abs=1e-3)
    assert doc["injected"]["angles_urad"]["yaw_urad"] == {"x": 40.0, "y": 25.0}
    rows = (out / "positioning.csv").read_text().splitlines()
    assert rows[0].endswith(",time_s,yaw_camera_urad,yaw_true_urad,abbe_along_um,abbe_across_um")
    first = rows[1].split(",")                  # the first reading: at -6 mm from home, the X yaw -2.4 urad
    assert float(first[-3]) == pytest.approx(-2.4, abs=0.05) and float(first[-2]) == pytest.approx(0.072, abs=0.003)
    assert (out / "positioning-x-angles.png").stat().st_size > 0


def test_nothing_about_angles_without_them(tmp_path, capsys):
    out = tmp_path / "plain"
    assert main(["positioning-test", "default", *SHORT, "--set", "machine.tool_offset_mm=[0, 0, 0]",
                 "--out", str(out)]) == 0
    assert "angles of" not in capsys.readouterr().out
    doc = json.loads((out / "positioning.json").read_text())
    assert "angles" not in doc["axes"]["x"] and "angles_urad" not in doc["injected"]
    assert "home_mm" not in doc["test"]["plans"]["x"]
    assert "yaw" not in (out / "positioning.csv").read_text().splitlines()[0]
    assert not (out / "positioning-x-angles.png").exists()


def test_a_tool_offset_moves_the_program_and_cuts_the_default_span(tmp_path, capsys):
    from twin.analyses.positioning.command import plans_from_args
    from twin.scenario import load_scenario
    s = load_scenario("default", ["machine.tool_offset_mm=[40, -30, 0]"])
    args = SimpleNamespace(axis="xy", span_mm=None, targets=5, runs=2, feed_mm_min=600.0, dwell_s=1.2, settle_s=0.5,
                           overrun_mm=2.0)
    plans = plans_from_args(s, args)
    # the carriages over -45 .. 8 and -18 .. 45 about home: the tool (40, -30) mm beyond stays within +-48
    assert plans["x"].span_mm == (-45.0, 8.0) and plans["y"].span_mm == (-18.0, 45.0)
    assert plans["x"].targets_mm[[0, -1]].tolist() == [-5.0, 48.0] and plans["x"].other_mm == -30.0
    assert "G1 X-7.000 Y-30 F600" in plans["x"].program()
    out = tmp_path / "out"
    assert main(["positioning-test", "default", "--set", "machine.tool_offset_mm=[40, 0, 0]", "--span-mm=-40:40",
                 "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "tool_offset_mm" in err and not out.exists()


def test_a_pitch_moves_a_tool_above_the_camera_by_pitch_times_its_height(tmp_path, capsys):
    out = tmp_path / "pitch"
    assert main(["positioning-test", "default", *SHORT, "--span-mm=-20:20", "--set", "machine.pitch_urad=[30, 0]",
                 "--set", "machine.tool_offset_mm=[0, 0, 20]", "--out", str(out)]) == 0
    a = json.loads((out / "positioning.json").read_text())["axes"]["x"]["angles"]
    pt = a["per_target"]
    # X's pitch turns about y: a point dz above the camera moves along +x by pitch x dz
    pitch = np.array(pt["carriage_mm"]) * 1e-3 * 30e-6 / 0.1
    assert np.allclose(pt["abbe_injected_along_um"], pitch * 20e-3 * 1e6, atol=1e-4)
    assert np.allclose(pt["abbe_true_along_um"], pitch * 20e-3 * 1e6, atol=0.002)
    assert a["abbe_per_100mm_um"]["true_along"] == pytest.approx(0.6, abs=0.01)      # 30 urad x 20 mm per 100 mm
    assert a["yaw_per_100mm_urad"]["measured"] is None and "camera_with_yaw" not in a["figures_um"]   # no star
    assert "angles of x" in capsys.readouterr().out
