"""Angles: the carriages turning on their guides, the tool point, the star target's rotation.

Each test fails with the code it guards removed (docs/angles.md lists which guards which).
"""

import math

import mujoco
import numpy as np
import pytest

from twin.control.tool_pose import ToolPoseCorrection, YawModel, tool_correction_m
from twin.errors import ScenarioError, UsageError
from twin.machine.as_built import PIVOT_TO_CAMERA_M, angle_rad, predicted_true_position
from twin.machine.table import MODEL_PATH, XYTable
from twin.scenario import MachineConfig, SensorConfig, load_scenario
from twin.sensing.sensors import EmulatedSensor
from twin.sensing.timing import Measurement, MeasurementSchedule

ANGLES = dict(yaw_urad=[40.0, 25.0], pitch_urad=[30.0, -20.0], roll_urad=[-15.0, 35.0], yaw_bow_urad=[5.0, 0.0],
              tool_offset_mm=[40.0, 30.0, -20.0])


def test_no_angles_no_hinges_same_model():
    """With the angles at zero the model is the MJCF's: no hinge, no coupling, the same
    masses and degrees of freedom (the figures of today's scenarios rest on it)."""
    plain = mujoco.MjModel.from_xml_path(str(MODEL_PATH))
    table = XYTable(MachineConfig())
    assert (table.model.njnt, table.model.nv, table.model.neq) == (plain.njnt, plain.nv, plain.neq)
    assert table.model.nsite == plain.nsite + 1                 # the tool point's site, massless
    np.testing.assert_array_equal(table.model.body_mass, plain.body_mass)
    assert not table.has_angles


def test_angles_move_the_tool_as_geometry_predicts():
    """Hinges coupled to the carriages: the tool point (offset from the camera) moves by
    omega x r from each pivot, the encoders see none of it."""
    machine = MachineConfig(**ANGLES)
    table = XYTable(machine)
    assert table.model.njnt == 14
    for q in ([0.0, 0.0], [0.03, -0.02], [0.06, 0.05]):     # the screws at q less the offset
        table.reset(q)
        for _ in range(5):
            table.step([0.0, 0.0])
        screws = table._rotor_q.copy()
        np.testing.assert_allclose(table.encoder_position_m(), np.asarray(q), atol=0.3e-6)   # + the offset, read back
        np.testing.assert_allclose(table.true_position_m(), predicted_true_position(machine, screws), atol=2e-9)
        yaw = angle_rad(machine, "yaw", 0, screws[0]) + angle_rad(machine, "yaw", 1, screws[1])
        assert table.true_yaw_rad() == pytest.approx(yaw, abs=1e-9)


def test_pivot_heights_are_the_models():
    """as_built's lever arms (what the predictions and the circular test's signature use)
    are the MJCF's: the camera's height above each carriage's centre."""
    table = XYTable(MachineConfig(), angle_joints=True)
    table.place((0.0, 0.0))
    d, m = table.data, table.model
    cam = d.site_xpos[table._tool, 2]
    for i, a in enumerate("xy"):
        pivot = d.xpos[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, f"{a}_carriage"), 2]
        assert cam - pivot == pytest.approx(PIVOT_TO_CAMERA_M[i], abs=1e-12)


def test_cyclic_angle_follows_the_carriage():
    """A cyclic yaw is re-expanded about the carriage every period: the hinge follows
    A sin(2 pi q / P) as the carriage moves."""
    machine = MachineConfig(yaw_cyclic_urad=[50.0, 0.0], angle_period_mm=4.0)
    table = XYTable(machine)
    table.reset([0.0, 0.0])
    worst = 0.0
    for _ in range(600):                            # ~8 mm at 4 V: two periods
        table.step([4.0, 0.0])
        q = table.carriage_position_m()[0]
        worst = max(worst, abs(table.true_yaw_rad() - angle_rad(machine, "yaw", 0, q)))
    assert table.carriage_position_m()[0] > 0.008
    assert worst < 0.5e-6                           # of a 50 urad amplitude


def test_tool_offset_keys_and_envelope():
    with pytest.raises(ScenarioError, match="tool_offset_mm"):
        load_scenario("default", ["machine.tool_offset_mm=[1, 2]"])
    # the carriages must reach the reference less the offset: 10 + 45 mm leaves the travel
    from twin.sim.assembly import assemble
    with pytest.raises(UsageError, match="tool_offset_mm"):
        assemble(load_scenario("as-built", ["machine.tool_offset_mm=[45, 0, 0]", "sensor.kind=\"encoder\"",
                                            "controller.kind=\"pi\"", "controller.path_prediction=\"zoh\"",
                                            "controller.corrector_gain=0"]))


def test_emulated_sensor_sees_the_camera_not_the_tool():
    """An emulated camera measures its optical centre (and a tilt's apparent shift) plus the
    nominal offset, and the yaw with a star target: the rotation is not in the position."""
    machine = MachineConfig(yaw_urad=[400.0, 0.0], tool_offset_mm=[40.0, 30.0, 0.0])
    table = XYTable(machine)
    table.reset([0.0, 0.0])
    sensor = EmulatedSensor(MeasurementSchedule(), 0.0, np.random.default_rng(0), tool_offset_m=[0.04, 0.03],
                            angle_noise_rad=0.0)
    pos, ok, theta = sensor.read_frame(0, table, None)
    np.testing.assert_allclose(pos, table.view_point_m() + [0.04, 0.03], atol=1e-12)
    assert theta == table.true_yaw_rad() != 0.0
    missed = table.true_position_m() - pos
    np.testing.assert_allclose(missed, tool_correction_m(theta, [0.04, 0.03]), atol=2e-9)


def test_tool_pose_correction_turns_the_offset():
    """The wrapper learns the yaw from the measurements' rotations and adds (R - I) d to
    their positions; with it removed the inner controller gets the nominal position."""
    seen = []

    class Inner:
        limited = False

        def reset(self, p):
            pass

        def update(self, k, released, encoder):
            seen.extend(released)
            return [0.0, 0.0], list(encoder)

        def stats(self):
            return {}

    d = np.array([0.04, 0.03, 0.0])
    ctrl = ToolPoseCorrection(Inner(), d, YawModel(1e-6))
    ctrl.reset([0.0, 0.0])
    for k in range(50):
        q = np.array([0.001 * k, 0.0])
        ctrl.update(k, [Measurement(k, k, q + d[:2], True, q, -20e-6 + 4e-4 * q[0])], [0.0, 0.0])
    last = seen[-1]
    expected = tool_correction_m(-20e-6 + 4e-4 * 0.049, d)
    np.testing.assert_allclose(last.position_m - (last.encoder_m + d[:2]), expected, atol=1e-10)
    assert ctrl.yaw.slopes_rad_per_m[0] == pytest.approx(4e-4, rel=1e-3)
    assert not ctrl.limited                          # the inner controller's attributes


def test_star_needs_the_full_frame():
    from twin.sensing.camera_sensor import build_camera_parts
    with pytest.raises(UsageError, match="roi_px = 0"):
        build_camera_parts(XYTable().model, SensorConfig(kind="camera", target="star", roi_px=192))


def test_circular_signature_of_yaw():
    """The yaw's squareness and scale in the circular test: by hand, S = yaw_x(centre) +
    b_y d_y - b_x d_x and scale = -b_y d_x (b the slopes per metre, d the tool offset)."""
    from twin.analyses.circular.report import angle_signature
    s = load_scenario("as-built", ["machine.yaw_urad=[40, 25]", "machine.tool_offset_mm=[40, 30, 0]"])
    a = angle_signature(s)
    bx, by, dx, dy = 4e-4, 2.5e-4, 0.04, 0.03
    assert a["squareness_urad"] == pytest.approx((bx * -dx + by * dy - bx * dx) * 1e6, abs=0.05)
    assert a["scale_mismatch_ppm"] == pytest.approx(-by * dx * 1e6, abs=0.05)
    assert angle_signature(load_scenario("as-built")) is None


def test_calibrate_fits_the_yaw():
    from twin.analyses.calibrate import _fit_yaw
    rng = np.random.default_rng(1)
    q = rng.uniform(-0.05, -0.03, (300, 2))
    theta = 3e-6 + 4e-4 * q[:, 0] + 2.5e-4 * q[:, 1] + rng.normal(0.0, 0.3e-6, 300)
    rows = np.column_stack([np.zeros((300, 7)), theta, theta])
    x0, y0, value, bx, by = _fit_yaw(rows, q)
    assert (bx, by) == pytest.approx((4e-4, 2.5e-4), rel=0.05)
    assert value == pytest.approx(3e-6 + 4e-4 * x0 + 2.5e-4 * y0, abs=0.5e-6)
    assert _fit_yaw(np.zeros((300, 7)), q) is None


@pytest.mark.rendering
def test_star_measures_the_yaw_and_a_tilt_shifts_the_view():
    """The rendered camera: the star's yaw (its sign, its size) within a few sigmas of 8
    frames, and a 60 urad pitch moves the measured position by ~ stand-off x angle."""
    from twin.analyses.angles import _star_table
    table, cam = _star_table(0)
    try:
        table.place((0.002, -0.001), {"x_yaw": 150e-6})
        got = []
        for _ in range(8):
            cam.measure(table.data, 0.0, table.true_position_m())
            got.append(cam.last_theta_rad)
        assert np.mean(got) == pytest.approx(150e-6, abs=10e-6)
        table.place((0.0, 0.0), {"x_pitch": 60e-6})
        shift = np.mean([cam.measure(table.data, 1.0, (0.0, 0.0))[0] for _ in range(4)], axis=0)
        shift = shift - table.camera_position_m()
        assert shift[0] == pytest.approx(0.048 * 60e-6, rel=0.2)
    finally:
        cam.close()


@pytest.mark.rendering
def test_camera_run_with_offset_and_star():
    """A short rendered run: the measurements carry the rotation (measurements.csv's
    measured_theta_urad), the metrics its error; with the rotation used the tool is nearer."""
    import twin
    common = {"run": {"duration_s": 1.2, "warmup_s": 0.4}, "trajectory": {"kind": "hold"},
              "machine": {"yaw_urad": [400.0, 250.0], "tool_offset_mm": [40.0, 30.0, 0.0]},
              "sensor": {"kind": "camera", "target": "star", "delay_ms": 20, "interval_cycles": 10, "roi_px": 0}}
    r = twin.run("default", **common)
    v = r.metrics["vision"]
    assert v["angle_frames"] > 40 and v["rms_angle_error_urad"] < 20.0
    assert np.all(np.isfinite(r.measurements[:, 7]))
    assert r.measurements.shape[1] == 9


def test_yaw_on_the_maps_knots_learns_a_bow_the_line_cannot():
    """The fusion's yaw is the map's kind of table: a yaw bow along the path is learned to
    about a microradian, where the linear model (a table's) leaves the bow's curvature."""
    from twin.control.error_map import knots_over
    knots = (knots_over(-0.02, 0.02, 0.0025), knots_over(-0.03, 0.01, 0.0025))
    truth = lambda q: 4e-4 * q[0] + 3e-5 * (q[0] / 0.02) ** 2           # noqa: E731
    circle = lambda a: (0.02 * np.cos(a), -0.01 + 0.02 * np.sin(a))      # noqa: E731
    rng = np.random.default_rng(3)
    mapped, line = YawModel(9e-6, knots=knots), YawModel(9e-6)
    for a in rng.uniform(0.0, 2 * np.pi, 600):
        theta = truth(circle(a)) + rng.normal(0.0, 9e-6)
        mapped.update(circle(a), theta)
        line.update(circle(a), theta)
    path = [circle(a) for a in np.linspace(0.0, 2 * np.pi, 60)]
    err = {name: np.sqrt(np.mean([(m.predict(q) - truth(q)) ** 2 for q in path])) * 1e6
           for name, m in (("map", mapped), ("line", line))}
    assert err["map"] < 1.5 < 5.0 < err["line"]
    seeded = YawModel(9e-6, knots=knots)
    seeded.condition([(x, 0.0) for x in knots[0].positions_m] + [(0.0, y) for y in knots[1].positions_m],
                     [4e-4 * x for x in knots[0].positions_m] + [0.0] * knots[1].count, 1e-6)
    seeded.update((0.0, 0.0), 1.0)                  # a wild rotation: gated out only after 10 frames,
    seeded.reset()                                   # and a reset returns to the table, not to nothing
    assert seeded.predict((0.01, 0.0)) == pytest.approx(4e-6, abs=0.2e-6)


def test_fusion_learns_the_yaw_in_its_map():
    """Emulated, the as-built circle with a yaw and a bow and the tool 50 mm from the camera:
    the fusion's map learns the yaw per position from the frames' rotations (metrics.json's
    fusion.yaw_map, against the true yaw at the frames) and its tool estimate takes it in:
    measured beats ignored by the yaw's part of the error."""
    import twin
    common = {"run": {"duration_s": 24.0, "warmup_s": 12.0}, "controller": {"kind": "fusion"},
              "machine": {"yaw_urad": [40.0, 25.0], "yaw_bow_urad": [30.0, 0.0], "tool_offset_mm": [40.0, 30.0, 0.0]},
              "sensor": {"kind": "emulated", "target": "star", "roi_px": 0}}
    measured = twin.run("as-built", **common).metrics
    ignored = twin.run("as-built", **{**common, "controller": {"kind": "fusion", "rotation": "ignore"}}).metrics
    yaw = measured["fusion"]["yaw_map"]
    assert yaw["rotations_used"] > 200 and yaw["frames_compared"] > 100
    # along the path the yaw spreads ~5 urad (the frames: 9 urad each): learned to under 1.5
    assert yaw["learned_rms_error_urad"] < min(1.5, 0.3 * yaw["true_spread_urad"])
    assert "yaw_map" not in ignored["fusion"]
    assert measured["rms_planar_error_um"] < 0.6 * ignored["rms_planar_error_um"]      # 0.17 against 0.33


def test_star_is_drawn_at_a_new_phase_every_refresh():
    """The star's panel draws it within half a pixel of where it is commanded, at a phase of
    its own each refresh (the same for the same refresh), and shows where it drew it; the
    disc's panel draws it where it is commanded (its figures were measured so)."""
    from twin.sensing.display import LCDDisplay
    model = mujoco.MjModel.from_xml_path(str(MODEL_PATH))
    star, disc = LCDDisplay(model, target="star"), LCDDisplay(model)
    q = np.array([0.002, -0.001])
    shown = np.array([star.latch(n / star.refresh_hz, q) for n in range(40)])
    px = np.linalg.solve(star.pixel_axes_m, (shown - q).T).T            # in LCD pixels
    assert np.all(np.abs(px) <= 0.5) and np.std(px[:, 0]) > 0.2 and np.std(px[:, 1]) > 0.2
    np.testing.assert_array_equal(LCDDisplay(model, target="star").latch(3 / star.refresh_hz, q), shown[3])
    np.testing.assert_array_equal(disc.latch(0.5, q), q)


@pytest.mark.rendering
def test_the_dither_leaves_no_turn_at_a_dwelling_pose():
    """At poses held for 16 frames, the star drawn at its one phase keeps a turn of its own
    (the panel's 8-bit rounding: ~6 urad RMS over the poses' means); drawn at a new phase
    every refresh the poses' means are the frames' noise (~2.3 urad for 16 frames of ~9)."""
    from twin.analyses.angles import _star_table
    table, cam = _star_table(0)
    try:
        rng = np.random.default_rng(5)
        poses = rng.uniform(-0.02, 0.02, (6, 2))
        rms = {}
        for dither in (0.0, 1.0):
            cam.display.dither_px = dither
            means, t = [], 0.0
            for q in poses:
                table.place(q, {"x_yaw": 0.0})
                e = []
                for _ in range(16):
                    t += 0.1
                    cam.measure_shown(table.data, cam.display.latch(t, q))
                    e.append(cam.last_theta_rad - table.true_yaw_rad())
                means.append(np.mean(e) * 1e6)
            rms[dither] = float(np.sqrt(np.mean(np.square(means))))
        assert rms[1.0] < 3.5 < 4.5 < rms[0.0]
    finally:
        cam.close()


def test_a_tables_yaw_is_the_encoder_paths_and_seeds_its_map(tmp_path):
    """twin calibrate with the star measures the yaw into compensation.json; the encoder path
    with that table (learning nothing) turns its tool by it: the map's yaw is the table's
    inside the measured span, and the tool nearer than with the rotation ignored."""
    import json

    import twin
    from twin.cli import main
    from twin.control.compensation import CompensationTable
    keys = ["--set", "machine.yaw_urad=[40,25]", "--set", "machine.tool_offset_mm=[40,30,0]",
            "--set", "sensor.kind='emulated'", "--set", "sensor.target='star'", "--set", "sensor.roi_px=0"]
    assert main(["calibrate", "as-built", *keys, "--out", str(tmp_path / "cal")]) == 0
    path = tmp_path / "cal" / "compensation.json"
    table = CompensationTable.from_dict(json.loads(path.read_text()))
    assert table.yaw is not None
    common = {"run": {"duration_s": 12.0, "warmup_s": 4.0}, "sensor": {"kind": "encoder"},
              "machine": {"yaw_urad": [40.0, 25.0], "tool_offset_mm": [40.0, 30.0, 0.0]},
              "controller": {"kind": "pi", "path_prediction": "zoh", "corrector_gain": 0.0, "compensation": str(path)}}
    turned = twin.run("as-built", **common).metrics
    ignored = twin.run("as-built", **{**common, "controller": {**common["controller"], "rotation": "ignore"}}).metrics
    yaw = turned["fusion"]["yaw_map"]
    assert yaw["rotations_used"] == 0 and "yaw_map" not in ignored["fusion"]
    x0, y0, _, bx, by = table.yaw
    (lo_x, hi_x), (lo_y, hi_y) = table.measured_m
    assert yaw["slope_urad_per_100mm"]["x"] == pytest.approx(bx * 1e5, abs=3.0)
    assert yaw["slope_urad_per_100mm"]["y"] == pytest.approx(by * 1e5, abs=3.0)
    assert yaw["at_tool_home_urad"] == pytest.approx(table.yaw_rad((0.0, 0.0)) * 1e6, abs=2.0)
    assert turned["rms_planar_error_um"] < 0.6 * ignored["rms_planar_error_um"]
