"""The fusion controller's claims on short seeded runs (as-built, emulated vision).

One revolution (20 s) to learn and 8 s measured, holding an X reversal (25 s) and a Y
reversal (30 s): the bounds the issue sets for the rendered camera over two revolutions
hold here too, and the comparisons the twin is for (against encoder PI, the Smith
predictor, the calibrated encoder) come out by the margins claimed.
"""

from __future__ import annotations

import numpy as np
import pytest

from twin.analyses.compare import compare, setup_overrides
from twin.analyses.learning import injected_drift_um
from twin.control import EncoderReading, FeedbackEstimator
from twin.scenario import axis_pair, load_scenario
from twin.sim.assembly import assemble
from twin.sim.loop import simulate
from twin.sim.metrics import compute_metrics

LEARN = ["run.duration_s=30", "run.warmup_s=22", "sensor.kind='emulated'"]


def as_built(*overrides):
    return load_scenario("as-built", LEARN + list(overrides))


@pytest.fixture(scope="module")
def table_path(tmp_path_factory):
    return tmp_path_factory.mktemp("table") / "compensation.json"


@pytest.fixture(scope="module")
def runs(table_path):
    """compare's set-ups; encoder-pi+compensation first measures its table (a calibration pass)."""
    rows = compare(as_built(), ["encoder-pi", "smith+corrector", "encoder-pi+compensation", "fusion"],
                   table_path=table_path)
    return {name: (r, m) for name, r, m in rows}


@pytest.fixture(scope="module")
def table(runs, table_path):
    from twin.sim.assembly import load_compensation
    return load_compensation(str(table_path))


# -- every run has its encoders --------------------------------------------------------------

class _Spy(FeedbackEstimator):
    """Records the encoder reading it is handed each cycle and feeds it back (a stable loop
    whatever the sensor: PI on late vision alone would be stopped safely)."""

    def __init__(self):
        self.inner, self.seen = EncoderReading(), []

    def reset(self, position_m):
        self.inner.reset(position_m)
        self.seen.clear()

    def estimate(self, k, released, encoder_m=None):
        self.seen.append(np.array(encoder_m))
        return self.inner.estimate(k, released, encoder_m)


def test_every_controller_gets_the_encoder_reading_of_each_cycle():
    s = load_scenario("default", ["run.duration_s=0.4", "run.warmup_s=0", "sensor.kind='emulated'",
                                  "sensor.delay_ms=100",
                                  "sensor.interval_cycles=50"])
    parts = assemble(s)
    spy = parts.controller.estimator = _Spy()
    r = simulate(s, parts=parts)
    assert r.status == "ok" and len(spy.seen) == r.n
    np.testing.assert_array_equal(np.array(spy.seen), r.encoder_m)


def test_pi_on_the_handed_encoder_is_pi_on_the_encoder_sensor():
    """The reading handed to the controller is the encoder sensor's: the same loop to the bit."""
    s = load_scenario("as-built", ["run.duration_s=2", "run.warmup_s=0", "sensor.kind='encoder'",
                                   "controller.kind='pi'",
                                   "controller.path_prediction='zoh'", "controller.corrector_gain=0"])
    held = simulate(s)
    parts = assemble(s)
    parts.controller.estimator = EncoderReading()
    handed = simulate(s, parts=parts)
    np.testing.assert_array_equal(held.voltage_v, handed.voltage_v)
    np.testing.assert_array_equal(held.true_m, handed.true_m)


# -- the headline ------------------------------------------------------------------------------

def test_fusion_meets_the_bounds_and_beats_encoder_and_smith_on_rms_and_peak(runs):
    fusion = runs["fusion"][1]
    assert fusion["rms_planar_error_um"] <= 1.3 and fusion["max_planar_error_um"] <= 6.0
    for other in ("encoder-pi", "smith+corrector"):
        m = runs[other][1]
        assert fusion["rms_planar_error_um"] < m["rms_planar_error_um"] / 5
        assert fusion["max_planar_error_um"] < m["max_planar_error_um"] / 3   # the reversal spikes are gone


def test_fusion_learns_the_lost_motion_and_counts_frames(runs):
    r, m = runs["fusion"]
    f = m["fusion"]
    assert f["backlash_um"]["x"] == pytest.approx(20.0, abs=1.0)
    assert f["backlash_um"]["y"] == pytest.approx(20.0, abs=1.0)
    assert f["accepted_frames"] + f["rejected"] + f["lost_frames"] == m["vision"]["measurements"]   # delivered
    assert m["vision"]["rejected"] == f["rejected"]


def test_fusion_hardly_cares_about_the_delay():
    """300 ms / 150 cycles against 100 ms / 50, over the issue's two measured revolutions:
    the delay costs nothing but staleness; what is left is a third of the frames to learn from."""
    window = ["run.duration_s=64", "controller.kind='fusion'"]
    fast = compute_metrics(simulate(as_built(*window)))
    slow = compute_metrics(simulate(as_built(*window, "sensor.delay_ms=300", "sensor.interval_cycles=150")))
    assert slow["rms_planar_error_um"] <= 1.5 * fast["rms_planar_error_um"]


def test_reversal_compensation_is_what_takes_the_peak_away():
    """Without driving through the lost motion (the bare probe of the design notes) the
    encoder loop's reversal transient stays: the peak is several times larger."""
    on = compute_metrics(simulate(as_built("controller.kind='fusion'")))
    off = compute_metrics(simulate(as_built("controller.kind='fusion'", "controller.reversal_compensation=false")))
    assert off["max_planar_error_um"] > 3 * on["max_planar_error_um"]
    assert off["rms_planar_error_um"] > 2 * on["rms_planar_error_um"]


def test_the_learning_curve_falls(runs):
    per = runs["fusion"][1]["per_period"]
    assert [p["period"] for p in per] == [1, 2]
    assert per[1]["rms_planar_error_um"] < per[0]["rms_planar_error_um"] / 5


# -- the industrial way ----------------------------------------------------------------------

def test_calibration_measures_the_injected_errors(table):
    t = table
    s = as_built()
    assert t.squareness_rad * 1e6 == pytest.approx(s.machine.squareness_urad, rel=0.1)
    assert np.allclose(np.array(t.backlash_m) * 1e6, axis_pair(s.machine.backlash_um), atol=1.0)


def test_calibrated_encoder_beats_encoder_and_fusion_beats_it_under_the_thermal_ramp(runs):
    enc, table, fusion = (runs[n][1]["rms_planar_error_um"]
                          for n in ("encoder-pi", "encoder-pi+compensation", "fusion"))
    assert table < enc / 5
    assert fusion < table / 2          # the screw has grown since the calibration pass


# -- vision lost ---------------------------------------------------------------------------------

def test_vision_lost_falls_back_without_a_jump_and_drifts_with_the_machine():
    t0 = 26.0                           # a second after the X reversal, four before the Y one
    s = as_built("run.duration_s=34", "controller.kind='fusion'", f"sensor.blackouts=[[{t0}, 1e9]]")
    r = simulate(s)
    m = compute_metrics(r)
    lost = np.sum(r.measurements[:, 0] * s.control_period_s >= t0)
    assert m["vision"]["lost_frames"] == lost > 0
    # no jump at the loss: the correction moves no more than an ordinary update moved it
    # before, and once the last frames in flight are in, only with the position (nanometres)
    step = np.r_[0.0, np.linalg.norm(np.diff((r.feedback_m - r.encoder_m) * 1e6, axis=0), axis=1)]
    before_loss = (r.t_s > t0 - 4) & (r.t_s < t0)
    at_loss = (r.t_s >= t0) & (r.t_s < t0 + 1)
    settled = (r.t_s > t0 + s.sensor.delay_ms * 1e-3 + 0.01) & (r.t_s < t0 + 1)
    assert step[at_loss].max() <= step[before_loss].max()
    assert step[settled].max() < 0.01
    e = np.linalg.norm(r.reference_m - r.true_m, axis=1) * 1e6
    before = np.sqrt(np.mean(e[(r.t_s > t0 - 2) & (r.t_s < t0)] ** 2))
    last = (r.t_s > r.t_s[-1] - 2)
    drift = injected_drift_um(r, t0)[last].max()
    assert 0.1 < drift                  # the machine did drift ...
    assert np.sqrt(np.mean(e[last] ** 2)) < before + drift + 0.3               # ... and the error only as much


def test_compare_names_the_new_setups():
    s = as_built()
    assert setup_overrides("fusion", s)["controller"]["kind"] == "fusion"
    over = setup_overrides("encoder-pi+compensation", s)
    assert over["sensor"]["kind"] == "encoder" and over["controller"]["compensation"]


def test_the_fusion_gate_holds_outliers_out_and_innovation_gate_0_turns_it_off():
    """Outliers of 200 um: the gate rejects them and the run tracks; with every gate off
    (``controller.innovation_gate_um = 0``) the fusion takes them in (none rejected) and
    its error is far larger, or the run is stopped safely."""
    faults = ["controller.kind='fusion'", "run.duration_s=8", "run.warmup_s=2", "sensor.outlier_probability=0.2",
              "sensor.outlier_um=200"]
    on = compute_metrics(simulate(as_built(*faults)))
    off = compute_metrics(simulate(as_built(*faults, "controller.innovation_gate_um=0")))
    assert on["status"] == "ok" and on["fusion"]["rejected"] > 0
    assert off["fusion"]["rejected"] == 0
    assert off["status"] == "safe-stop" or off["rms_planar_error_um"] > 3 * on["rms_planar_error_um"]


def test_vision_lost_is_summarised_whichever_set_up_comes_first():
    """An encoder set-up runs without the sensor's faults, so the blackout is read from the
    set-ups with vision, wherever they stand in the list."""
    from twin.analyses.learning import vision_loss_summary
    s = as_built("run.duration_s=6", "run.warmup_s=1", "sensor.blackouts=[[4.0, 5.0]]")
    rows = compare(s, ["encoder-pi", "fusion"])
    assert not rows[0][1].scenario.sensor.blackouts and rows[1][1].scenario.sensor.blackouts
    text = vision_loss_summary(rows)
    assert text is not None and text.startswith("vision lost from 4 s") and "fusion" in text
    assert vision_loss_summary(rows[:1]) is None           # no vision, nothing lost
