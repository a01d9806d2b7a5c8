"""The injected machine errors appear in the truth and not in the encoder."""

import numpy as np
import pytest

from twin.sim.loop import simulate
from twin.machine.as_built import predicted_true_position
from twin.sim.metrics import compute_metrics
from twin.scenario import load_scenario

CIRCLE = ["trajectory.kind=\"circle\"", "trajectory.radius_mm=10.0", "trajectory.frequency_hz=0.25",
          "run.duration_s=4.5", "run.warmup_s=0.5"]
SINE_10MM = ["trajectory.amplitude_mm=10.0", "trajectory.frequency_hz=0.2", "run.duration_s=4.0", "run.warmup_s=0.5"]


def _run(overrides):
    r = simulate(load_scenario("default", overrides))
    keep = r.t_s >= r.scenario.run.warmup_s
    return r, keep


def _rms(x):
    return float(np.sqrt(np.mean(np.square(x))))


def _check_error_is_unseen(overrides, machine_keys):
    """Truth - encoder equals what geometry predicts; the encoder's error stays the servo's."""
    perfect, keep = _run(overrides)
    r, _ = _run(overrides + machine_keys)
    gap = (r.true_m - r.encoder_m)[keep]
    predicted = (predicted_true_position(r.scenario.machine, r.encoder_m, r.t_s)
                 - r.encoder_m)[keep]
    # the truth moved by what the geometry predicts (to a fraction of a micrometre)
    assert _rms(gap - predicted) < 0.1 * _rms(predicted) + 0.3e-6
    # and the encoder did not see it: its believed error is the perfect machine's servo error
    enc = np.linalg.norm((r.reference_m - r.encoder_m)[keep], axis=1)
    enc_perfect = np.linalg.norm((perfect.reference_m - perfect.encoder_m)[keep], axis=1)
    assert abs(_rms(enc) - _rms(enc_perfect)) < 0.05 * _rms(enc_perfect) + 0.5e-6
    return r, gap


def test_squareness_on_a_circle_matches_geometry():
    r, gap = _check_error_is_unseen(CIRCLE, ["machine.squareness_urad=1000.0"])
    # 1000 urad on a 10 mm radius: |x error| = S |y| up to 10 um
    assert np.max(np.linalg.norm(gap, axis=1)) == pytest.approx(10e-6, rel=0.1)
    m = compute_metrics(r)
    assert m["rms_true_minus_encoder_um"] == pytest.approx(10 / np.sqrt(2), rel=0.15)


def test_lead_error_matches_geometry():
    _, gap = _check_error_is_unseen(SINE_10MM, ["machine.lead_error_um=50.0"])
    # 50 um over 100 mm: 5 um at 10 mm from home
    assert np.max(np.abs(gap[:, 0])) == pytest.approx(5e-6, rel=0.1)


def test_thermal_growth_matches_geometry():
    _, gap = _check_error_is_unseen(SINE_10MM, ["machine.thermal_growth_ppm=100.0"])
    # fixed bearing at the motor end, 50 mm from home: 5 um at home, 4..6 um over +-10 mm
    assert np.mean(gap[:, 0]) == pytest.approx(5e-6, rel=0.05)
    assert np.ptp(gap[:, 0]) == pytest.approx(2e-6, abs=0.4e-6)  # + one encoder count


def test_thermal_ramp_grows_during_the_run():
    r, keep = _run(SINE_10MM + ["machine.thermal_ramp_ppm_per_s=20.0"])
    gap = (r.true_m - r.encoder_m)[:, 0]
    early, late = gap[r.t_s < 1.0].mean(), gap[r.t_s > 3.0].mean()
    # 20 ppm/s x ~2.5 s x 50 mm lever = ~2.5 um more
    assert late - early == pytest.approx(20e-6 * 2.5 * 0.05, rel=0.25)


def test_straightness_bows_the_perpendicular_axis():
    _, gap = _check_error_is_unseen(SINE_10MM, ["machine.straightness_um=25.0"])
    # S (2x/T)^2 at x = 10 mm, T = 100 mm: 1 um in y
    assert np.max(gap[:, 1]) == pytest.approx(1e-6, rel=0.15)


def test_backlash_reversal_error_in_truth_not_encoder():
    perfect, keep = _run(SINE_10MM)
    r, _ = _run(SINE_10MM + ["machine.backlash_um=20.0"])
    gap = (r.true_m - r.encoder_m)[keep, 0]
    # the carriage lags the nut by half the play on each side of a reversal
    assert np.ptp(gap) == pytest.approx(20e-6, rel=0.15)
    assert np.mean(gap[np.diff(r.encoder_m[keep, 0], prepend=np.nan) > 0]) < -5e-6
    # the encoder servo error barely changes (the loop cannot see the play)
    enc = _rms((r.reference_m - r.encoder_m)[keep, 0])
    enc_perfect = _rms((perfect.reference_m - perfect.encoder_m)[keep, 0])
    assert enc == pytest.approx(enc_perfect, rel=0.3)


def test_couplings_stay_below_a_tenth_of_a_micrometre():
    r = simulate(load_scenario("default", ["run.duration_s=3.0", "machine.backlash_um=20.0",
                                           "machine.lead_error_um=50.0", "machine.squareness_urad=1000.0"]))
    m = compute_metrics(r)
    assert max(m["coupling_violation_rms_um"].values()) < 0.1


def test_same_seed_same_metrics():
    s = ["run.duration_s=2.0", "run.warmup_s=0.5", "sensor.kind=\"emulated\"", "sensor.noise_um=2.0",
         "sensor.interval_cycles=10", "run.seed=7"]
    a = compute_metrics(simulate(load_scenario("default", s)))
    b = compute_metrics(simulate(load_scenario("default", s)))
    for key in ("rms_planar_error_um", "max_planar_error_um", "encoder_believed_rms_error_um"):
        assert a[key] == b[key]
    c = compute_metrics(simulate(load_scenario("default", s[:-1] + ["run.seed=8"])))
    assert c["vision"]["rms_measurement_error_um"] != a["vision"]["rms_measurement_error_um"]


def test_periodic_lead_error_matches_geometry_once_per_revolution():
    """A 3 um once-per-revolution error on a 2 mm lead: the truth carries it, the encoder
    does not, its period along the screw is the lead, and re-expanding the coupling every
    control period keeps MuJoCo's coupling exact."""
    r, gap = _check_error_is_unseen(SINE_10MM, ["machine.periodic_lead_error_um=3.0"])
    assert np.max(np.abs(gap[:, 0])) == pytest.approx(3e-6, rel=0.1)
    keep = r.t_s >= r.scenario.run.warmup_s
    screw = r.encoder_m[keep, 0]
    # project the gap on sin/cos of the screw angle for a few candidate periods
    def amplitude(period_m):
        phase = 2 * np.pi * screw / period_m
        basis = np.column_stack([np.sin(phase), np.cos(phase), np.ones_like(phase)])
        coef, *_ = np.linalg.lstsq(basis, gap[:, 0], rcond=None)
        return float(np.hypot(coef[0], coef[1]))
    assert amplitude(2e-3) == pytest.approx(3e-6, rel=0.05)
    # (the sine dwells at its ends, so other periods are not orthogonal: some leakage)
    assert amplitude(2e-3) > 3 * max(amplitude(1.5e-3), amplitude(3e-3))
    assert max(compute_metrics(r)["coupling_violation_rms_um"].values()) < 0.1
