"""twin drift: the plant changes lubrication mid-run; the residual grows; the corrector lowers it."""

import numpy as np
import pytest

from twin.analyses.drift import ResidualLog, run_drift_case
from twin.scenario import load_scenario


@pytest.fixture(scope="module")
def short():
    # the drifting-plant scenario, shortened: heavy lubrication, dry from 5 s
    return load_scenario("drifting-plant").replace(run={"duration_s": 10.0},
                                                   machine={"friction_schedule": [[5.0, "dry"]]})


def test_scenario_changes_lubrication_during_the_run():
    s = load_scenario("drifting-plant")
    assert s.machine.friction == "heavy"
    assert s.machine.friction_schedule == [[10.0, "dry"]]
    assert s.plant.kind == "mujoco" and s.sensor.kind != "encoder"


def test_residual_grows_after_the_change_and_the_corrector_lowers_it(short):
    off = run_drift_case(short, 0.0).summary
    on = run_drift_case(short, 1.0).summary
    assert off["residual_rms_um"]["after"] > 3.0 * off["residual_rms_um"]["before"]
    assert on["residual_rms_um"]["after"] < 0.8 * off["residual_rms_um"]["after"]
    assert on["model_drift_rms_um"]["after"] < off["model_drift_rms_um"]["after"]
    # the sampled residual is the model drift seen late and intermittently: same size
    assert off["residual_rms_um"]["after"] == pytest.approx(off["model_drift_rms_um"]["after"], rel=0.3)


def test_logging_does_not_change_the_run(short):
    from twin.sim.assembly import assemble
    from twin.sim.loop import simulate
    s = short.replace(run={"duration_s": 2.0})
    plain = simulate(s)
    parts = assemble(s)
    parts.controller.estimator = ResidualLog(parts.controller.estimator, s.n_cycles)
    logged = simulate(s, parts=parts)
    assert np.array_equal(plain.true_m, logged.true_m)
    assert np.isfinite(parts.controller.estimator.model_mm).all()
