"""Vision faults (drops, jitter, outliers, blackouts): injected, counted, and survived."""

from __future__ import annotations

import numpy as np
import pytest

from twin.control.gate import InnovationGate
from twin.control.smith import SmithPredictor
from twin.lti import EQ_5_3
from twin.scenario import load_scenario
from twin.sensing.faults import SensorFaults
from twin.sensing.timing import Measurement, MeasurementSchedule
from twin.sim.loop import simulate
from twin.sim.metrics import compute_metrics

# the dissertation's sine on the linear plant with the camera's timing: fast, and exact
TF_VISION = ['plant.kind="transfer-function"', 'sensor.kind="emulated"', "sensor.delay_ms=100",
             "sensor.interval_cycles=50", 'controller.kind="smith"', "sensor.noise_um=0.5"]
ALL_FAULTS = ["sensor.drop_probability=0.3", "sensor.delay_jitter_ms=50", "sensor.outlier_probability=0.05",
              "sensor.outlier_um=200", "sensor.blackouts=[[10.0, 11.0]]"]


def _run(*overrides, scenario="default"):
    r = simulate(load_scenario(scenario, list(overrides)))
    return r, compute_metrics(r)


# -- the mechanism ---------------------------------------------------------------------------


def test_blackout_takes_frames_captured_in_its_window_only():
    f = SensorFaults(0.002, blackouts_s=[[1.0, 1.5]])
    lost = [k for k in range(2000) if f.in_blackout(k)]
    assert lost[0] == 500 and lost[-1] == 749 and len(lost) == 250        # [t0, t1), whole cycles


def test_jitter_moves_releases_and_counts_late_and_out_of_order():
    s = MeasurementSchedule(interval_cycles=10, delay_cycles=50)
    extra = [0, 30, -20, 0, 5]              # the second is overtaken by the third
    for i, e in enumerate(extra):
        s.submit(10 * i, np.zeros(2), extra_delay_cycles=e)
    s.submit(50, np.zeros(2), dropped=True)
    got = [m for k in range(200) for m in s.release(k)]
    assert [m.capture_cycle for m in got] == [0, 20, 30, 10, 40]          # arrival order
    assert [m.release_cycle for m in got] == [50, 50, 80, 90, 95]
    assert s.late == 2 and s.out_of_order == 1 and s.dropped == 1 and s.released == 5
    s.submit(0, np.zeros(2), extra_delay_cycles=-500)                     # never before its capture
    assert s.release(0)[0].release_cycle == 0


def test_fault_draws_are_their_own_stream():
    """With faults on, a delivered measurement is the very one the fault-free run made."""
    base = TF_VISION + ["run.duration_s=6"]
    clean, _ = _run(*base)
    faulty, m = _run(*base, "sensor.drop_probability=0.4", "sensor.delay_jitter_ms=20")
    assert m["vision"]["dropped"] > 0
    noise = {int(row[0]): row[2:4] - row[4:6] for row in clean.measurements}     # measured - true
    for row in faulty.measurements:
        np.testing.assert_allclose(row[2:4] - row[4:6], noise[int(row[0])], rtol=0, atol=1e-15)


def test_counts_in_metrics_and_the_outliers_are_200_um_off():
    r, m = _run(*TF_VISION, "run.duration_s=30", *ALL_FAULTS[:4])
    v = m["vision"]
    made = v["measurements"] + v["dropped"] + v["in_flight_at_end"]
    assert made == 30 * 10 and 0.2 < v["dropped"] / made < 0.4
    assert v["late"] > 0.3 * v["measurements"] and v["out_of_order"] == 0     # +-50 ms < half the interval
    err = np.linalg.norm(r.measurements[:, 2:4] - r.measurements[:, 4:6], axis=1) * 1e6
    outliers = np.sum(err > 100)
    assert outliers == v["outliers_injected"] > 5
    assert np.all(np.abs(err[err > 100] - 200) < 5)
    assert v["rejected"] == v["outliers_injected"]            # each one caught by the gate, no good one lost


def test_out_of_order_arrivals_are_used_by_capture_stamp():
    """Jitter beyond half the interval: measurements overtake each other; the estimator
    keeps the newest capture and discards the older one that arrives after it."""
    r, m = _run(*TF_VISION, "run.duration_s=20", "sensor.interval_cycles=10", "sensor.delay_jitter_ms=60")
    v = m["vision"]
    assert v["out_of_order"] > 10
    assert v["stale"] == v["out_of_order"]
    clean = compute_metrics(simulate(load_scenario("default", TF_VISION + ["run.duration_s=20",
                                                                           "sensor.interval_cycles=10"])))
    assert m["status"] == "ok" and m["rms_planar_error_um"] < 3 * clean["rms_planar_error_um"]


def test_smith_pairs_by_capture_not_arrival():
    sp = SmithPredictor(EQ_5_3, "foh", delay_cycles=50, interval_cycles=50)
    sp.reset(np.zeros(2))
    for k in range(300):
        rel = []
        if k == 120:                 # captured at 100, on time would be 150: early, and the
            rel = [Measurement(100, 120, np.array([2e-6, 0.0]))]
        if k == 130:                 # one captured at 50 arrives after it: stale
            rel = [Measurement(50, 130, np.array([1e-6, 0.0]))]
        sp.estimate(k, rel)
        sp.after_control(k, np.zeros(2))
    assert sp.stale == 1
    assert list(sp.sample_streams[0])[-1][0] == pytest.approx(2e-3)
    assert list(sp._t) == [150]                 # the node sits at capture + latency, not at 120


def test_gate_rejects_a_jump_and_reacquires_a_real_one():
    g = InnovationGate(50e-6)
    g.reset(None)
    seq = [0, 10, 250, 12, 400, 401, 402, 403]
    got = [g.accept(np.array([v * 1e-6, 0.0])) for v in seq]
    assert got == [True, True, False, True, False, False, True, True]
    assert g.rejected == 3 and g.reacquired == 1
    off = InnovationGate(0.0)
    off.reset(None)
    assert all(off.accept(np.array([v * 1e-6, 0.0])) for v in seq)


def test_gate_rejects_nothing_without_faults():
    """The gate watches vision minus the latched encoder, which only the machine's geometry
    moves: fault-free runs keep every sample (so their figures are unchanged)."""
    for over, scen in ((['sensor.kind="emulated"'], "as-built"), (['sensor.kind="emulated"'], "rough-screw"),
                       (["run.duration_s=10"], "drifting-plant")):
        r, m = _run(*over, scenario=scen)
        assert m["status"] == "ok" and m["vision"]["rejected"] == 0 and m["vision"]["reacquired"] == 0, scen


@pytest.mark.parametrize("controller", ["smith+corrector", "modified-smith/interp2+corrector"])
def test_as_built_survives_every_fault_at_once(controller):
    """The issue's figure, emulated: 30 % drops, +-50 ms jitter, 5 % outliers of 200 um and a
    1 s blackout: status ok and the true RMS within 2x the fault-free one; without the gate,
    the outliers get through."""
    from twin.analyses.compare import setup_overrides
    base = load_scenario("as-built", ['sensor.kind="emulated"'])
    s = base.replace(**setup_overrides(controller, base))
    clean = compute_metrics(simulate(s))
    faulty = s.replace(sensor={"drop_probability": 0.3, "delay_jitter_ms": 50.0, "outlier_probability": 0.05,
                               "outlier_um": 200.0, "blackouts": [[10.0, 11.0]]})
    on = compute_metrics(simulate(faulty))
    off = compute_metrics(simulate(faulty.replace(controller={"innovation_gate_um": 0.0})))
    assert on["status"] == "ok" and on["vision"]["lost"] == 10 and on["vision"]["rejected"] > 0
    assert on["rms_planar_error_um"] <= 2.0 * clean["rms_planar_error_um"]
    assert off["rms_planar_error_um"] > 4.0 * on["rms_planar_error_um"]


def test_blackout_falls_back_on_the_model():
    """A 2 s blackout on the as-built circle: the Smith model carries the loop on its held
    residual; the error stays within 2x the fault-free run's worst."""
    over = ['sensor.kind="emulated"', 'controller.kind="smith"', 'controller.path_prediction="zoh"']
    r, m = _run(*over, "sensor.blackouts=[[10.0, 12.0]]", scenario="as-built")
    _, mc = _run(*over, scenario="as-built")
    assert m["status"] == "ok" and m["vision"]["lost"] == 20
    valid = r.measurements[:, 6] > 0.5
    stamps = r.measurements[:, 0] * 0.002
    assert not np.any(valid & (stamps >= 10.0) & (stamps < 12.0)) and np.all(valid[(stamps < 10.0) | (stamps >= 12.0)])
    assert m["max_planar_error_um"] < 2 * mc["max_planar_error_um"]


def test_faults_need_a_vision_sensor():
    from twin.errors import ScenarioError
    with pytest.raises(ScenarioError, match="vision fault"):
        load_scenario("default", ["sensor.drop_probability=0.1"])
    with pytest.raises(ScenarioError, match="t0_s < t1_s"):
        load_scenario("default", ['sensor.kind="emulated"', "sensor.blackouts=[[2.0, 1.0]]"])


@pytest.mark.rendering
def test_camera_gets_the_same_faults():
    s = load_scenario("default", ['sensor.kind="camera"', "sensor.delay_ms=100", "sensor.interval_cycles=25",
                                  'controller.kind="smith"', "run.duration_s=3", "run.warmup_s=0.5",
                                  "sensor.drop_probability=0.3", "sensor.blackouts=[[1.0, 1.5]]"])
    r = simulate(s)
    m = compute_metrics(r)
    v = m["vision"]
    assert m["status"] == "ok" and v["lost"] == 10 and v["dropped"] > 0      # 1.0, 1.05, ... 1.45 s
    assert v["measurements"] + v["dropped"] + v["in_flight_at_end"] == 60
