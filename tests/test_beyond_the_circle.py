"""The fusion off the circle it was built on: errors outside the old map, part programs, passes.

Short seeded runs on emulated vision, each asserting a claim of the beyond-the-circle work:
the screws' cyclic error is learned and corrected, the play is learned on a part program, a
repeated path gets better pass by pass, the figures over feed moves leave the rapids out, a
table is trusted only where it measured, and vision that is nothing but outliers is a fault,
reported and handled, never a silent figure.
"""

from __future__ import annotations

import numpy as np
import pytest

from twin.analyses.compare import setup_overrides
from twin.control.error_map import ErrorMap, Knots
from twin.control.fusion_prior import FusionPrior
from twin.control.gate import InnovationGate
from twin.control.pass_learning import PassLearning
from twin.control.reversal import Play, ReversalPlan
from twin.control.robust import RobustInnovations
from twin.errors import UsageError
from twin.scenario import load_scenario
from twin.sim.loop import simulate
from twin.sim.metrics import compute_metrics, contour_error_m

EMULATED = "sensor.kind='emulated'"
FUSION = "controller.kind='fusion'"


def run(scenario: str, *overrides: str) -> dict:
    s = load_scenario(scenario, [EMULATED, *overrides])
    return compute_metrics(simulate(s))


# -- the parts ------------------------------------------------------------------------------

def test_cyclic_basis_is_the_screw_turn_and_its_harmonics():
    em = ErrorMap(Knots(-0.01, 0.0025, 9), Knots(-0.01, 0.0025, 9), harmonics=2, lead_m=2e-3)
    q = np.array([0.3e-3, -4.1e-3])
    h = em.regressor(1, q, 0.0)[em.cyclic_slice]
    w = 2 * np.pi * q[1] / 2e-3
    assert np.allclose(h, [np.sin(w), np.cos(w), np.sin(2 * w), np.cos(2 * w)])
    theta = np.zeros(em.n_params)
    theta[em.cyclic_slice] = [3e-6, 0.0, 0.0, 1e-6]
    assert em.cyclic_m(theta, q[1]) == pytest.approx(3e-6 * np.sin(w) + 1e-6 * np.cos(2 * w))


def test_a_table_is_the_prior_only_where_it_measured():
    em = ErrorMap(Knots(-0.02, 0.0025, 17), Knots(-0.02, 0.0025, 17))
    pitch = em.slices(0)[0]
    at = np.delete(em.knots[0].positions_m, em.knots[0].home)
    machine = 400e-6 * at + 10e-6 * (2 * at / 0.1) ** 2     # a lead error and a bow
    theta = np.zeros((2, em.n_params))
    theta[0, pitch] = 400e-6 * np.clip(at, -0.01, 0.01) + 10e-6 * (2 * np.clip(at, -0.01, 0.01) / 0.1) ** 2
    p = FusionPrior.given_table(em, theta, measured_m=((-0.01, 0.01), (-0.01, 0.01)))   # measured on +-10 mm
    inside = np.abs(at) <= 0.01 + 1e-9
    sd = np.sqrt(np.diag(p.covariance[0]))[pitch]
    assert np.allclose(p.mean[0, pitch][inside], theta[0, pitch][inside], atol=0.3e-6)   # taken where it measured
    assert sd[inside].max() < 0.2e-6 < sd[~inside].min()                # and trusted there only
    assert np.all(np.diff(sd[at > 0.01]) > 0) and sd[-1] > 2 * sd[inside].max()   # ever less further out
    # beyond, the table's trend carried on, not its end value held (which is 4 um off at 20 mm)
    assert abs(p.mean[0, pitch][-1] - machine[-1]) < 0.25 * abs(theta[0, pitch][-1] - machine[-1])


def test_play_keeps_a_pushed_carriage_at_its_end_and_an_untouched_one_where_it_is():
    play = Play(1)
    play.reset([0.0])
    assert play.update([5e-6], [20e-6]) == [0.5]          # inside the play: the carriage untouched
    wider = [40e-6]
    assert play.update([5e-6], wider) == [0.25]           # believed wider: it stays where it is
    play.update([100e-6], wider)                          # the nut pushes it: at the + end
    assert play.update([100e-6], [10e-6]) == [pytest.approx(1.0)]   # a narrower play keeps it at that end


def test_a_reversal_across_a_stop_crosses_the_play_just_before_the_axis_moves():
    dt = 0.002
    t = np.arange(0.0, 3.0, dt)
    x = np.interp(t, [0.0, 1.0, 2.0, 3.0], [0.0, 1e-3, 1e-3, 0.0])     # out, a 1 s stop, back
    plan = ReversalPlan(np.column_stack([x, np.zeros_like(x)]), dt, traverse_s=0.03)
    back = [k for k, new in plan.reversals[0] if new < 0][0]
    assert 1.9 < back * dt < 2.0                          # not at 1.5 s, mid-stop
    (stop, restart), = plan.standstills[0]
    assert stop * dt == pytest.approx(1.0, abs=0.01) and restart <= back + plan.width


def test_robust_misfit_is_noise_outliers_are_refused_jumps_reopen():
    r = RobustInnovations(1, gate_sigma=5.0, huber_k=3.0, window=24, confirm=3, fault_frames=8)
    rng = np.random.default_rng(0)
    for nu in 3e-6 * np.sin(np.arange(40)):               # a 3 um misfit the map cannot hold
        r.misfit([nu], [0.0], [(0.3e-6) ** 2])
    assert 1e-6 < np.sqrt(r.r_misfit[0]) < 4e-6
    assert r.refuses([200e-6], [r.r_misfit[0] + (0.3e-6) ** 2])
    agree = lambda a, b: abs(a - b) < 2e-6                # noqa: E731 - frames here are numbers
    assert not any(r.hold(nu, [nu], k, agree) for k, nu in enumerate(rng.choice([-200e-6, 200e-6], 2)))
    r.taken()
    assert [r.hold(v, [v], k, agree) for k, v in enumerate([30e-6, 30.5e-6, 31e-6])] == [False, False, True]
    r.release()
    for k in range(8):                                    # frames that never agree: a fault
        r.hold(200e-6 * (-1) ** k, [0.0], k, agree)
    assert r.fault and r.stats(0.002)["vision_faults"] == 1


def test_predictors_gate_never_reacquires_outliers_that_disagree():
    g = InnovationGate(50e-6, confirm=3, fault_frames=8)
    g.reset(np.zeros(2))
    rng = np.random.default_rng(1)
    outliers = [200e-6 * np.array([np.cos(a), np.sin(a)]) for a in rng.uniform(0, 2 * np.pi, 12)]
    assert not any(g.accept(v) for v in outliers)
    assert g.fault and g.reacquired == 0


def test_pass_learning_holds_its_correction_through_an_axis_stop():
    pl = PassLearning([0.0, 1.0], 1.0, 0.002, lambda f: np.ones_like(f, dtype=complex), gain=1.0, cutoff_hz=50.0)
    held = np.zeros((1000, 2), dtype=bool)
    held[200:400, 0] = True
    pl.hold_where(held)
    for k in range(500):
        pl.record(k, [1e-6 * np.sin(2 * np.pi * k / 500), 0.0])
    pl.finish(500, [])
    c = np.array([pl.correction(k)[0] for k in range(500, 1000)])
    assert np.ptp(c[200:400]) == 0.0 and c[199] == c[200]              # held at its value at the stop
    assert abs(c[100] - 1e-6 * np.sin(2 * np.pi * 100 / 500)) < 0.05e-6  # learned elsewhere


def test_contour_error_is_never_more_than_the_distance_to_the_reference_point():
    # a reference that stands still (a dwell) then moves off: every coarse sample of the dwell
    # is alike, and the nearest point must still be found
    t = np.arange(0.0, 2.0, 0.002)
    ref = np.column_stack([np.where(t < 1.0, 0.0, (t - 1.0) * 3e-3), np.zeros_like(t)])
    true = ref + np.array([-8e-6, 1e-6])
    c = contour_error_m(ref, true, 250)
    assert np.all(c <= np.linalg.norm(ref - true, axis=1) + 1e-15)


def test_pass_learning_set_ups_need_a_learning_path():
    s = load_scenario("part-program", [EMULATED])
    assert setup_overrides("fusion+pass-learning", s)["controller"]["pass_learning"] is True
    over = setup_overrides("encoder-pi+compensation+pass-learning", s)
    assert over["controller"]["pass_learning"] and over["sensor"]["kind"] == "emulated"
    with pytest.raises(UsageError, match="pass-learning"):
        setup_overrides("smith+pass-learning", s)


# -- the runs -------------------------------------------------------------------------------

def test_the_screws_cyclic_error_is_learned_and_corrected():
    """A 3 um once-per-turn lead error, one revolution of a 5 mm circle to learn, 4 s judged:
    the map learns its amplitude on both screws and the fusion with it beats the one without."""
    case = ["machine.periodic_lead_error_um=3", "trajectory.radius_mm=5", "trajectory.frequency_hz=0.1",
            "run.duration_s=14", "run.warmup_s=10", FUSION]
    with_it = run("as-built", *case)
    without = run("as-built", *case, "controller.cyclic_harmonics=0")
    assert with_it["fusion"]["cyclic_um"]["x"][0] == pytest.approx(3.0, rel=0.1)
    assert with_it["fusion"]["cyclic_um"]["y"][0] == pytest.approx(3.0, rel=0.1)
    assert with_it["rms_planar_error_um"] < 0.5 * without["rms_planar_error_um"]
    assert with_it["rms_planar_error_um"] < 0.6


@pytest.fixture(scope="module")
def part_program():
    return run("part-program", FUSION)


def test_the_play_is_learned_on_a_part_program(part_program):
    """The issue's figure: the lost motion learned on the part program within 10 % of the 20 um injected."""
    lost = part_program["fusion"]["backlash_um"]
    assert lost["x"] == pytest.approx(20.0, rel=0.1) and lost["y"] == pytest.approx(20.0, rel=0.1)


def test_feed_figures_leave_the_rapids_out(part_program):
    m = part_program
    assert m["rms_feed_contour_error_um"] < m["rms_contour_error_um"] < m["rms_planar_error_um"]
    assert m["max_feed_contour_error_um"] < 15.0                   # was 38.8 um before this work
    circle = run("default", "trajectory.kind='circle'", "trajectory.frequency_hz=1", "run.duration_s=2")
    assert circle["rms_feed_contour_error_um"] == circle["rms_contour_error_um"]


def test_a_repeated_path_gets_better_pass_by_pass(tmp_path):
    """A small program four times over: per_pass holds each pass; the first, run while the map
    is learned, is not learned from; with pass learning the last pass's error is below the
    same run's without it."""
    program = tmp_path / "square.nc"
    program.write_text("G21 G90 G64\nG0 X-3 Y-3\nG1 X3 F300\nG1 Y3\nG3 X-3 Y3 I-3 J0\nG1 Y-3\nG0 X0 Y0\nM30\n")
    case = [f"trajectory.path='{program}'", "trajectory.kind='file'", "trajectory.repeat=4", "run.duration_s=26",
            "run.warmup_s=0.5", FUSION]
    plain = run("part-program", *case)
    learned = run("part-program", *case, "controller.pass_learning=true")
    passes = [p for p in learned["per_pass"] if p["complete"]]
    history = learned["fusion"]["pass_learning"]
    assert len(passes) == 4 and not history[0]["learned"] and all(p["learned"] for p in history[1:3])
    assert passes[-1]["rms_feed_contour_error_um"] < 0.5 * passes[0]["rms_feed_contour_error_um"]
    assert passes[-1]["rms_planar_error_um"] < 0.9 * plain["per_pass"][3]["rms_planar_error_um"]


def test_vision_of_outliers_only_is_a_fault_never_a_figure():
    """All frames 200 um off: the fusion reports a vision fault and falls back to its encoders
    (the figure is the encoder path's, not hundreds of um); a predictor stops safely."""
    outliers = ["sensor.outlier_probability=1.0", "sensor.outlier_um=200", "run.duration_s=10", "run.warmup_s=4"]
    fusion = run("as-built", *outliers, FUSION)
    assert fusion["fusion"]["vision_faults"] >= 1 and fusion["rms_planar_error_um"] < 30.0
    smith = run("as-built", *outliers)
    assert smith["status"] == "safe-stop" and smith["stop_reason"] == "vision-fault"


def test_the_first_seconds_are_not_jumpy_while_the_cyclic_terms_are_unknown():
    """Before the screw has turned a few times a cyclic term trades with the offset, the slope
    and the lost motion; applying only part of that split put jumps of a few micrometres into
    every run's first seconds (y 2.5-4.8 um RMS at 0.75-2 s on as-built).  Applied conditioned
    on the unasked-for harmonics being zero, the start is as smooth as a map without them."""
    def start_rms_um(harmonics: int) -> float:
        s = load_scenario("as-built", [EMULATED, FUSION, "run.duration_s=2.5", "run.warmup_s=0.5",
                                       f"controller.cyclic_harmonics={harmonics}"])
        r = simulate(s)
        window = (r.t_s >= 0.75) & (r.t_s < 2.0)
        return float(np.sqrt(np.mean(np.sum((r.reference_m - r.true_m)[window] ** 2, axis=1)))) * 1e6
    with_terms, without = start_rms_um(2), start_rms_um(0)
    assert with_terms < 1.0 and with_terms < 1.5 * without + 0.1, (with_terms, without)


def test_the_second_axis_reverses_on_the_play_the_first_learned():
    """On as-built X reverses first (5 s) and Y at 10 s, inside a blackout: with nothing to go
    on, Y's first reversal used to run at no play at all (its 20 um as error for the second the
    vision was lost); lent X's learned play it is driven through at about the right width."""
    def y_rms_um(spread: float) -> float:
        s = load_scenario("as-built", [EMULATED, FUSION, "run.duration_s=11.5", "run.warmup_s=0.5",
                                       "sensor.blackouts=[[9.8, 11.0]]", f"controller.play_spread={spread}"])
        r = simulate(s)
        window = (r.t_s >= 9.8) & (r.t_s < 11.0)
        return float(np.sqrt(np.mean((r.reference_m - r.true_m)[window, 1] ** 2))) * 1e6
    lent, alone = y_rms_um(0.3), y_rms_um(0.0)
    assert alone > 8.0 and lent < 0.2 * alone, (lent, alone)


def test_the_residual_surface_learns_what_no_table_of_one_axis_holds():
    """The X carriage's cyclic yaw (50 urad, 20 mm period) turns the Y carriage above it about
    the X carriage: the camera moves in x by the yaw at x times the arm at y, a function of
    both positions that the pitch and cross tables cannot hold (counted as misfit, it cost
    the fusion 0.28 against 0.09 um RMS in x).  The residual surface learns it; on a machine
    without it the surface is not applied and changes nothing."""
    def x_rms_um(*case):
        return run("as-built", "run.duration_s=36", "run.warmup_s=22", FUSION, *case)["rms_axis_error_um"]["x"]
    yaw = "machine.yaw_cyclic_urad=[50, 0]"
    assert x_rms_um(yaw) < 0.6 * x_rms_um(yaw, "controller.residual_spacing_mm=0")
    assert x_rms_um() == pytest.approx(x_rms_um("controller.residual_spacing_mm=0"), rel=0.1)


def test_a_frame_inside_the_play_does_not_teach_the_play_wrong():
    """With 30 % of frames dropped, the frame at X's first turn (5 s) is the one that says what
    the play is: read with the slope -d/2 at the 3.5 um then believed it taught 5 of the 20 um
    and the frames after it were refused against that (X ran on 5 um until its next reversal
    at 15 s).  The carriage stands while the nut is in the play: its slope is that of the end
    the nut left, and the play is learned from the frames after the turn."""
    faults = ["run.seed=1", "sensor.drop_probability=0.3", "sensor.delay_jitter_ms=50",
              "sensor.outlier_probability=0.05", "sensor.outlier_um=200", "run.duration_s=12", "run.warmup_s=4"]
    lost = run("as-built", FUSION, *faults)["fusion"]["backlash_um"]
    assert lost["x"] == pytest.approx(20.0, rel=0.1), lost
