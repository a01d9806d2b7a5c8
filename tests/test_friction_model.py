"""Coulomb friction in the identified model: found by the fit, and it is what lets the
Smith predictor work on a leadscrew table."""

import numpy as np
import pytest

from twin.analyses.compare import compare
from twin.control.friction_model import CoulombTF, fit_coulomb_arx
from twin.sim.identification import sweep_stimulus
from twin.sim.loop import simulate
from twin.machine.drive import FRICTION_PRESETS, DriveParameters
from twin.sim.metrics import compute_metrics
from twin.scenario import load_scenario


def test_fit_recovers_a_known_friction_model():
    truth = CoulombTF(2.2e-4 * np.array([1.0, 2.0, 1.0]), np.convolve([1, -1], [1, -0.885]), coulomb_v=1.3)
    u = sweep_stimulus(60.0)
    model, fit = fit_coulomb_arx(u, truth.simulate(u), moving_threshold=1e-6)
    assert model.coulomb_v == pytest.approx(1.3, rel=0.02)
    assert float(np.real(model.poles()[-1])) == pytest.approx(0.885, abs=2e-3)
    assert fit.simulation_rms < 0.05  # mm over a sweep that travels metres


def test_identified_friction_matches_the_twins_lubrication():
    from twin.sim.identification import identified_model
    m = identified_model(load_scenario("default"))
    d = DriveParameters()
    volts = FRICTION_PRESETS["light"].coulomb_nm * d.resistance_ohm / d.torque_constant_nm_per_a
    assert m.coulomb_v == pytest.approx(volts, rel=0.15)


SINE = ["sensor.kind=\"emulated\"", "sensor.delay_ms=100", "sensor.interval_cycles=50",
        "run.duration_s=6.0", "controller.friction_feedforward=true"]


def _rms(overrides):
    return compute_metrics(simulate(load_scenario("default", SINE + overrides)))["rms_planar_error_um"]


def test_friction_model_rescues_the_smith_predictor():
    linear = _rms(["controller.kind=\"smith\"", "controller.model=\"identified-linear\"", "controller.friction_feedforward=false"])
    with_friction = _rms(["controller.kind=\"smith\""])
    assert with_friction < linear / 2


def test_smith_with_the_identified_model_is_nearly_continuous_feedback():
    """With friction in the model, a 100 ms late, 10 Hz camera costs the Smith predictor
    little: it stays within 1.5x of the same controller on continuous feedback."""
    delayed = _rms(["controller.kind=\"smith\""])
    continuous = _rms(["controller.kind=\"smith\"", "sensor.delay_ms=0", "sensor.interval_cycles=1"])
    assert delayed <= 1.5 * continuous


@pytest.mark.slow
def test_direct_sensing_beats_the_encoder_path_on_an_as_built_table():
    s = load_scenario("as-built", ["sensor.kind=\"emulated\""])
    rows = {n: m["rms_planar_error_um"] for n, _, m in compare(s, ["encoder-pi", "smith+corrector"])}
    assert rows["smith+corrector"] <= rows["encoder-pi"] / 3


INTERP2_C = ["controller.kind=\"modified-smith\"", "controller.path_prediction=\"interp2\"",
             "controller.corrector_gain=1.0"]
CONTINUOUS = ["sensor.delay_ms=0", "sensor.interval_cycles=1"]
TRACKING = ["controller.interpolation_anchor=\"tracking-error\""]


def test_tracking_error_interpolation_keeps_the_continuous_level():
    """With the identified model the plain Smith predictor already matches continuous
    vision; interpolation whose future points carry the measured tracking error keeps
    that (<= 1.5x continuous, within 10 % of Smith), while the literal reference anchor
    feeds the tracking error back as zero and loses loop gain."""
    smith = _rms(["controller.kind=\"smith\""])
    tracking = _rms(INTERP2_C + TRACKING)
    assert tracking <= 1.5 * _rms(INTERP2_C + TRACKING + CONTINUOUS)
    assert tracking <= 1.1 * smith
    assert _rms(INTERP2_C) > 1.5 * smith


@pytest.mark.parametrize("anchor", ["reference", "tracking-error"])
def test_interpolation_with_corrector_beats_smith_once_the_model_has_drifted(anchor):
    """A model whose friction is 10 % low (the plant drifted since identification): the
    residual now moves between samples and interp2 + corrector beats the plain Smith
    predictor, as on the dissertation's hardware (-58 %)."""
    drifted = ["controller.model_friction_scale=0.9"]
    smith = _rms(drifted + ["controller.kind=\"smith\""])
    assert _rms(drifted + INTERP2_C + [f"controller.interpolation_anchor=\"{anchor}\""]) < 0.7 * smith


def test_with_the_dissertations_linear_model_interpolation_halves_the_smith_error():
    """The dissertation's own model kind (linear ARX, no friction) drifts from the leadscrew
    plant at every reversal; there the reference anchor pays: interp2 + corrector well
    below plain Smith (the dissertation's hardware: -58 %)."""
    linear = ["controller.model=\"identified-linear\"", "controller.friction_feedforward=false"]
    smith = _rms(linear + ["controller.kind=\"smith\""])
    assert _rms(linear + INTERP2_C) < 0.6 * smith


def test_continuous_setup_measures_every_cycle_whatever_the_averaging():
    s = load_scenario("default", ["sensor.kind=\"emulated\"", "sensor.interval_cycles=50", "sensor.averaging=4",
                                  "run.duration_s=1.5"])
    (_, run, metrics), = compare(s, ["smith@continuous"])
    assert metrics["vision"]["frames"] >= 0.9 * s.n_cycles


def test_online_friction_identification_recovers_the_plants_friction():
    """The model's friction 10 % low: plain Smith falls far behind continuous vision; with
    online identification the model's Coulomb term converges on the drive's (the value a
    full identification finds) and plain Smith is back at the continuous level."""
    from twin.sim.assembly import assemble
    from twin.sim.identification import identified_model
    drifted = SINE + ["controller.kind=\"smith\"", "controller.model_friction_scale=0.9", "run.duration_s=10.0"]
    s = load_scenario("default", drifted + ["controller.friction_adaptation=0.3"])
    parts = assemble(s)
    adapted = compute_metrics(simulate(s, parts=parts))["rms_planar_error_um"]
    truth = identified_model(load_scenario("default")).coulomb_v
    assert parts.controller.estimator.models[0].coulomb_v == pytest.approx(truth, rel=0.02)
    assert parts.controller.estimator.models[1].coulomb_v == pytest.approx(0.9 * truth)   # Y never moved
    continuous = _rms(drifted + CONTINUOUS)
    assert adapted <= 1.5 * continuous
    assert _rms(drifted) > 5 * adapted


def test_friction_adaptation_restarts_from_the_identified_friction():
    from twin.control.friction_model import CoulombTF
    from twin.control.smith import SmithPredictor
    model = CoulombTF(2.2e-4 * np.array([1.0, 2.0, 1.0]), np.convolve([1, -1], [1, -0.885]), coulomb_v=1.3)
    sp = SmithPredictor(model, reference_m=np.zeros((10, 2)), friction_adaptation=0.5)
    sp.models[0].coulomb_v = 2.0
    sp.reset(np.zeros(2))
    assert sp.models[0].coulomb_v == 1.3
    with pytest.raises(ValueError, match="friction"):
        SmithPredictor(model.linear(), reference_m=np.zeros((10, 2)), friction_adaptation=0.5)
