"""The Smith / modified Smith predictors and the transfer-function plant: the claims, on short runs."""

from __future__ import annotations

import numpy as np
import pytest

from twin.control.path_prediction import extrapolate, interpolate, lagrange_weights
from twin.control.smith import SmithPredictor
from twin.lti import EQ_5_1, EQ_5_3
from twin.sim.loop import simulate
from twin.sim.metrics import compute_metrics
from twin.plants import TransferFunctionPlant
from twin.scenario import load_scenario
from twin.sensing.timing import Measurement

DUR = 6.0     # s: one full period of the 0.2 Hz sine after the 1 s warm-up


def tf_case(*overrides, duration=DUR):
    base = ["plant.kind='transfer-function'", "sensor.kind='emulated'", "sensor.noise_um=0",
            f"run.duration_s={duration}"]
    return load_scenario("default", base + list(overrides))


def rms(*overrides, duration=DUR) -> float:
    return compute_metrics(simulate(tf_case(*overrides, duration=duration)))["rms_planar_error_um"]


def modified(pp, gain=0.0):
    return ["controller.kind='modified-smith'", f"controller.path_prediction='{pp}'",
            f"controller.corrector_gain={gain}"]


# -- the plant -------------------------------------------------------------------------------

def test_tf_plant_interface_and_velocity_gain():
    p = TransferFunctionPlant(EQ_5_1, dt=0.002)
    p.reset(np.array([2e-3, -1e-3]))
    assert np.allclose(p.true_position_m(), [2e-3, -1e-3])
    for _ in range(1000):
        p.step(np.array([1.0, -2.0]))
    v = (p.true_position_m() - np.array([2e-3, -1e-3])) / 2.0 * 1e3   # mm/s over 2 s
    assert v == pytest.approx([3.46, -6.92], rel=0.05)   # less the start-up lag
    assert np.array_equal(p.true_position_m(), p.encoder_position_m())


def test_tf_plant_refuses_another_rate():
    from twin.errors import UsageError
    with pytest.raises(UsageError):
        TransferFunctionPlant(EQ_5_1, dt=0.001)


def test_tf_plant_starts_at_rest_at_the_reference():
    r = simulate(tf_case("controller.kind='pi'"))
    assert np.allclose(r.true_m[0], r.reference_m[0])


# -- path prediction -------------------------------------------------------------------------

@pytest.mark.parametrize("order", [0, 1, 2, 3])
def test_extrapolation_reproduces_polynomials_of_its_order(order):
    rng = np.random.default_rng(order)
    c = rng.normal(size=order + 1)
    t = np.array([-150.0, -100.0, -50.0, 0.0])[3 - order:]
    for te in (10.0, 25.0, 50.0):
        assert float(extrapolate(t, np.polyval(c, t), te)) == pytest.approx(np.polyval(c, te), rel=1e-10, abs=1e-9)


def test_interpolation_passes_through_the_future_point():
    t = [0.0, 50.0]
    assert float(interpolate(t, [1.0, 2.0], 150.0, 7.0, 150.0)) == pytest.approx(7.0)
    assert float(interpolate(t, [1.0, 2.0], 150.0, 7.0, 50.0)) == pytest.approx(2.0)
    assert lagrange_weights([0, 50, 100], 75).sum() == pytest.approx(1.0)


# -- the estimator mechanics -----------------------------------------------------------------

def test_reset_starts_the_model_at_the_position():
    sp = SmithPredictor(EQ_5_3)
    sp.reset(np.array([1e-3, 2e-3]))
    assert np.allclose(sp.estimate(0, []), [1e-3, 2e-3])


def test_residual_pairs_measurement_with_model_at_capture_time():
    """em = y(c) - ym(c): the model output of the capture cycle, not of the arrival."""
    sp = SmithPredictor(EQ_5_3, delay_cycles=20, interval_cycles=1)
    sp.reset(np.zeros(2))
    ym = []
    for k in range(40):
        y_hat = sp.estimate(k, [])
        ym.append(sp.model_output_mm.copy())
        sp.after_control(k, np.array([1.0, 0.0]))
    meas = Measurement(10, 40, np.array([0.5e-3, 0.0]))
    y_hat = sp.estimate(40, [meas])
    em = 0.5 - ym[10][0]
    assert sp.residual_mm[0] == pytest.approx(em)
    assert y_hat[0] == pytest.approx((sp.model_output_mm[0] + em) * 1e-3)


def test_invalid_measurements_are_ignored():
    sp = SmithPredictor(EQ_5_3)
    sp.reset(np.zeros(2))
    sp.estimate(0, [Measurement(0, 0, np.array([np.nan, np.nan]), valid=False)])
    assert np.all(sp.residual_mm == 0.0)


def test_two_stream_extrapolation_equals_residual_extrapolation():
    """PA(y) - PM(ym) is the extrapolated residual (the same linear operator)."""
    sp = SmithPredictor(EQ_5_3, "soh", interval_cycles=50)
    sp.reset(np.zeros(2))
    rng = np.random.default_rng(1)
    ems, caps = [], []
    for k in range(200):
        rel = [Measurement(k, k, rng.normal(0, 1e-4, 2))] if k % 50 == 0 else []
        sp.estimate(k, rel)
        if rel:
            caps.append(k)
            ems.append(rel[0].position_m * 1e3 - sp._ym_hist[k])
        sp.after_control(k, rng.normal(0, 1, 2))
    sp.estimate(200, [])
    expect = extrapolate(caps[-3:], np.array(ems[-3:]), 200)
    assert np.allclose(sp.residual_mm, expect)


def _drive(sp, n, every, reference_mm, rng):
    """Run the estimator n cycles with a sample every ``every`` cycles (released at once
    here; the delay only places the future point); returns the residual per cycle."""
    out = []
    for k in range(n):
        rel = [Measurement(k, k, (reference_mm[k] + rng.normal(0, 0.01, 2)) * 1e-3)] if k % every == 0 else []
        sp.estimate(k, rel)
        out.append(sp.residual_mm.copy())
        sp.after_control(k, rng.normal(0, 1, 2))
    return np.array(out)


def _sine_reference_m(n):
    t = np.arange(n + 400) * 0.002
    return np.column_stack([1e-3 * np.sin(2 * np.pi * 0.2 * t), np.zeros_like(t)])


def test_tracking_error_anchor_first_order_is_the_held_residual():
    """Each stream's future point carries its own last tracking error, so the reference
    cancels in the residual and interp1 (one sample + the future point) holds it: ZOH."""
    ref = _sine_reference_m(400)
    kw = dict(reference_m=ref, delay_cycles=50, interval_cycles=50)
    held = _drive(SmithPredictor(EQ_5_3, "zoh", **kw), 400, 50, ref * 1e3, np.random.default_rng(3))
    interp = _drive(SmithPredictor(EQ_5_3, "interp1", interpolation_anchor="tracking-error", **kw),
                    400, 50, ref * 1e3, np.random.default_rng(3))
    assert np.allclose(interp, held, atol=1e-12)
    reference_anchor = _drive(SmithPredictor(EQ_5_3, "interp1", **kw), 400, 50, ref * 1e3,
                              np.random.default_rng(3))
    assert not np.allclose(reference_anchor, held, atol=1e-6)   # the reference does enter there


def test_reference_anchor_future_point_is_the_current_model_tracking_error():
    """'reference': at t+P the residual is r(k) - ym(k), the residual if the plant were on
    the reference now (Eqs. 6.4-6.6 with PM advanced along the reference)."""
    ref = _sine_reference_m(400)
    # the samples are released at capture here: a latency of 0 (the node times go by the
    # capture stamp plus the nominal latency, never by arrival)
    sp = SmithPredictor(EQ_5_3, "interp1", reference_m=ref, delay_cycles=50, interval_cycles=50, latency_cycles=0)
    sp.reset(np.zeros(2))
    _drive(sp, 151, 50, ref * 1e3, np.random.default_rng(4))
    k = 200                                   # = latest release (150) + P: the future node
    sp.estimate(k, [])
    assert sp.residual_mm == pytest.approx(ref[k] * 1e3 - sp.model_output_mm, abs=1e-12)


def test_unknown_anchor_is_refused():
    with pytest.raises(ValueError, match="tracking-error"):
        SmithPredictor(EQ_5_3, "interp2", reference_m=np.zeros((10, 2)), interpolation_anchor="future")


def test_tracking_error_anchor_beats_smith_on_the_tf_plant():
    timing = ["sensor.delay_ms=100", "sensor.interval_cycles=50", "controller.interpolation_anchor='tracking-error'"]
    smith = rms("controller.kind='smith'", *timing)
    assert rms(*modified("interp2", 1.0), *timing) < 0.8 * smith


def test_from_scenario_maps_the_keys():
    s = tf_case(*modified("interp2", 1.5), "sensor.delay_ms=100", "sensor.interval_cycles=50")
    from twin.sim.assembly import assemble
    est = assemble(s).controller.estimator
    assert isinstance(est, SmithPredictor)
    assert (est.path_prediction, est.kp2, est.delay, est.interval) == ("interp2", 1.5, 50, 50)
    assert est.anchor == "reference"
    s = tf_case("controller.kind='smith'")
    assert assemble(s).controller.estimator.path_prediction == "zoh"


# -- the claims --------------------------------------------------------------------------------

def test_smith_with_exact_model_and_no_delay_is_pi():
    """Continuous, undelayed feedback: ym + (y - ym) = y, so the Smith loop is the PI loop."""
    noisy = ["sensor.noise_um=5"]
    pi = simulate(tf_case("controller.kind='pi'", *noisy))
    sm = simulate(tf_case("controller.kind='smith'", "controller.model='eq5.1'", *noisy))
    assert np.allclose(pi.true_m, sm.true_m, atol=1e-12)
    assert np.allclose(pi.voltage_v, sm.voltage_v, atol=1e-9)


def test_smith_with_exact_model_removes_the_delay():
    """Exact model, no noise: the delayed residual is zero, the loop is the undelayed PI loop."""
    pi = simulate(tf_case("controller.kind='pi'"))
    sm = simulate(tf_case("controller.kind='smith'", "controller.model='eq5.1'",
                          "sensor.delay_ms=200", "sensor.interval_cycles=100"))
    assert np.allclose(pi.true_m, sm.true_m, atol=1e-12)


def test_smith_beats_pi_on_delayed_vision():
    # PI on 100 ms late vision swings to millimetres: with the following-error limit on it is
    # stopped safely; with it off, the Smith predictor is far below it
    pi = simulate(tf_case("controller.kind='pi'", "sensor.delay_ms=100"))
    assert pi.status == "safe-stop" and pi.stop_reason == "following-error"
    off = "controller.following_error_limit_um=0"
    smith = rms("controller.kind='smith'", "sensor.delay_ms=100")
    assert smith < 0.5 * rms("controller.kind='pi'", "sensor.delay_ms=100", off)


def test_error_rises_with_delay_and_delay_hurts_more_than_interval():
    d0 = rms("controller.kind='smith'")
    d100 = rms("controller.kind='smith'", "sensor.delay_ms=100")
    d200 = rms("controller.kind='smith'", "sensor.delay_ms=200")
    i100 = rms("controller.kind='smith'", "sensor.interval_cycles=100")      # 200 ms of interval
    assert d0 < d100 < d200
    assert d200 > i100 > d0


def test_extrapolation_beats_zoh_on_intermittent_feedback():
    zoh = rms(*modified("zoh"), "sensor.interval_cycles=100")
    for pp in ("foh", "soh", "toh"):
        assert rms(*modified(pp), "sensor.interval_cycles=100") < 0.6 * zoh, pp


def test_corrector_lowers_error():
    for timing in (["sensor.delay_ms=100"], ["sensor.interval_cycles=100"],
                   ["sensor.delay_ms=100", "sensor.interval_cycles=50"]):
        assert rms(*modified("zoh", 1.0), *timing) < 0.9 * rms(*modified("zoh"), *timing), timing


def test_interpolation_with_corrector_beats_smith_zoh():
    timing = ["sensor.delay_ms=100", "sensor.interval_cycles=50"]
    smith = rms("controller.kind='smith'", *timing)
    # (first order, interp1, only ties Smith ZOH on this plant: 9.0 vs 9.4 um, so not pinned)
    for pp in ("interp2", "interp3"):
        assert rms(*modified(pp, 1.0), *timing) < 0.8 * smith, pp


def test_interpolation_is_exact_with_an_exact_model_on_the_reference():
    """Continuous feedback: interpolation's estimate at the sample time is the sample."""
    a = rms(*modified("interp2", 1.0))
    b = rms(*modified("zoh", 1.0))
    assert a == pytest.approx(b, rel=1e-9)
