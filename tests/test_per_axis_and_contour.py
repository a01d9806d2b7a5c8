"""Per-axis machine errors and gains, the circle's direction and lead-in, the contour error.

One number still means both axes (and the same physics, bit for bit); ``[x, y]`` puts
each error on its own axis, which the geometry and the truth agree on; the contour error
is the distance from the path, which on a circle is the radial deviation.
"""

import numpy as np
import pytest

from twin.analyses.compare import compare, format_table, plot_compare
from twin.control.pi import PILaw
from twin.errors import ScenarioError
from twin.machine.as_built import predicted_true_position
from twin.scenario import axis_pair, load_scenario
from twin.sim.loop import simulate
from twin.sim.metrics import compute_metrics, contour_error_m
from twin.trajectories import make_trajectory

LINE = ["trajectory.amplitude_mm=10.0", "trajectory.frequency_hz=0.2", "run.duration_s=3.0", "run.warmup_s=0.5"]


def test_one_number_is_both_axes_bit_for_bit():
    keys = ["machine.lead_error_um", "machine.backlash_um", "machine.straightness_um"]
    one = simulate(load_scenario("default", LINE + ['trajectory.axis="xy"'] + [f"{k}=20.0" for k in keys]))
    two = simulate(load_scenario("default", LINE + ['trajectory.axis="xy"'] + [f"{k}=[20.0, 20.0]" for k in keys]))
    assert np.array_equal(one.true_m, two.true_m) and np.array_equal(one.voltage_v, two.voltage_v)


@pytest.mark.parametrize("text, words", [
    ("machine.backlash_um=[20, 0, 1]", "[x, y]"),
    ("machine.lead_error_um=[40, \"a\"]", "[x, y]"),
    ("machine.backlash_um=[20, -1]", "out of range"),
    ("machine.straightness_um=\"big\"", "one number (both axes) or [x, y]"),
    ("controller.axis_gain_scale=[1.0]", "list of 2"),
    ("controller.axis_gain_scale=[1.0, 0]", "out of range"),
    ("trajectory.direction=\"cw\"", "for trajectory.kind = 'circle'"),
])
def test_bad_per_axis_values_are_refused(text, words):
    with pytest.raises(ScenarioError) as exc:
        load_scenario("default", [text])
    assert words in str(exc.value)


def test_axis_pair_reads_one_number_or_two():
    assert axis_pair(3.0) == (3.0, 3.0) and axis_pair([1.0, 2.0]) == (1.0, 2.0)


def test_lead_error_on_x_alone_leaves_y_true():
    s = LINE + ['trajectory.axis="xy"', "machine.lead_error_um=[50.0, 0.0]"]
    r = simulate(load_scenario("default", s))
    keep = r.t_s >= 0.5
    gap = (r.true_m - r.encoder_m)[keep]
    predicted = (predicted_true_position(r.scenario.machine, r.encoder_m, r.t_s) - r.encoder_m)[keep]
    assert np.max(np.abs(gap[:, 0])) == pytest.approx(5e-6, rel=0.1)       # 50 um / 100 mm at 10 mm
    assert np.max(np.abs(gap[:, 1])) < 0.3e-6
    assert np.sqrt(np.mean((gap - predicted) ** 2)) < 0.2e-6


def test_straightness_per_axis_bows_only_its_own_axis():
    # the X axis bowed (along y), the Y axis straight: moving x bows y; moving y leaves x
    for axis, moving, bowed in (("x", 0, 1), ("y", 1, 0)):
        r = simulate(load_scenario("default", LINE + [f'trajectory.axis="{axis}"', "machine.straightness_um=[25.0, 0.0]"]))
        gap = (r.true_m - r.encoder_m)[r.t_s >= 0.5]
        if axis == "x":
            assert np.max(gap[:, bowed]) == pytest.approx(1e-6, rel=0.15)  # 25 (2 x 10 / 100)^2
        else:
            assert np.max(np.abs(gap[:, bowed])) < 0.05e-6


def test_backlash_per_axis_plays_on_its_axis_only():
    r = simulate(load_scenario("default", LINE + ['trajectory.axis="xy"', "machine.backlash_um=[0.0, 20.0]"]))
    gap = (r.true_m - r.encoder_m)[r.t_s >= 0.5]
    assert np.ptp(gap[:, 1]) == pytest.approx(20e-6, rel=0.15) and np.ptp(gap[:, 0]) < 1e-6
    assert max(compute_metrics(r)["coupling_violation_rms_um"].values()) < 0.1


def test_pi_gain_per_axis():
    pi = PILaw([10e3, 12e3], 0.05, 0.002)
    assert pi.update(np.array([1e-4, 1e-4])) == pytest.approx([1.04, 1.248])
    # one number is both, as before
    assert PILaw(10e3, 0.05, 0.002).update(np.array([1e-4, 0.0])) == pytest.approx([1.04, 0.0])


def test_circle_direction_and_lead_in():
    base = {"kind": "circle", "radius_mm": 10.0, "frequency_hz": 0.25}
    s = load_scenario("default", ['trajectory.kind="circle"'])
    ccw = make_trajectory(s.trajectory.__class__(**base))
    cw = make_trajectory(s.trajectory.__class__(**base, direction="cw"))
    t = np.linspace(0, 4, 101)
    a, b = ccw(t), cw(t)
    assert np.allclose(a[:, 0], -b[:, 0]) and np.allclose(a[:, 1], b[:, 1])   # mirrored about x = 0
    assert np.allclose(a[0], [0.0, -0.01])                                    # both start at the bottom
    # a 90 deg lead-in: one second (at 0.25 rev/s) before the bottom point, coming from 90 deg back
    led = make_trajectory(s.trajectory.__class__(**base, lead_in_deg=90.0))
    assert np.allclose(led(np.array([1.0]))[0], [0.0, -0.01])
    assert np.allclose(led(np.array([0.0]))[0], [-0.01, 0.0])
    assert np.allclose(led(t + 1.0), a)


def test_contour_error_on_a_circle_is_the_radial_deviation():
    th = np.linspace(0, 4 * np.pi, 20001)
    ref = 0.01 * np.column_stack([np.cos(th), np.sin(th)])
    radius = 0.01 + 3e-6 * np.sin(5 * th)
    tool = radius[:, None] * np.column_stack([np.cos(th - 0.01), np.sin(th - 0.01)])   # lagging along the path
    d = contour_error_m(ref, tool, 250)
    assert np.allclose(d[100:], np.abs(radius - 0.01)[100:], atol=2e-9)
    planar = np.linalg.norm(ref - tool, axis=1)
    assert planar.mean() > 30 * d.mean()                 # the lag along the path is not contour error


def test_contour_error_in_metrics_and_compare_on_a_circle(tmp_path):
    s = load_scenario("default", ['trajectory.kind="circle"', "trajectory.frequency_hz=0.5", "run.duration_s=3.0",
                                  "run.warmup_s=0.5", "machine.squareness_urad=300"])
    rows = compare(s, ["encoder-pi"], both_directions=True)
    m = rows[0][2]
    assert 0 < m["rms_contour_error_um"] <= m["rms_planar_error_um"]
    assert m["max_contour_error_um"] <= m["max_planar_error_um"] + 1e-9
    # G of the last revolution; H against the run the other way round
    c = m["circle"]
    assert c["G_um"]["ccw"] > 0 and c["G_um"]["bidirectional"] >= c["G_um"]["ccw"] - 1e-9 and c["H_um"] >= 0
    table = format_table(rows)
    assert "G um" in table.splitlines()[0] and "contour RMS" in table.splitlines()[0]
    plot_compare(rows, tmp_path / "compare.png")
    assert (tmp_path / "compare.png").stat().st_size > 10_000
    # a sine is no circle: no G columns
    sine = compare(load_scenario("default", ["run.duration_s=1.0", "run.warmup_s=0.2"]), ["encoder-pi"])
    assert "circle" not in sine[0][2] and "G um" not in format_table(sine)
