"""The twin is calibrated to the dissertation: Eq. 5.1 and the App. F lubrication trend."""

import pytest

from twin.sim.identification import identify
from twin.analyses.lubrication import lubrication_table


@pytest.mark.slow
def test_identified_model_meets_eq51_tolerances():
    rep = identify()
    assert abs(rep.mechanical_pole - 0.8896) <= 0.02
    assert rep.velocity_gain_mm_s_v == pytest.approx(3.46, rel=0.15)
    assert rep.within_tolerance


def test_lubrication_swing_and_drift_grow_from_dry_to_heavy():
    rows = lubrication_table(periods=3)
    pp = [r["pp_mm"] for r in rows]
    drift = [r["drift_mm_per_period"] for r in rows]
    assert [r["friction"] for r in rows] == ["dry", "light", "medium", "heavy"]
    assert pp == sorted(pp) and pp[-1] > 1.5 * pp[0]
    assert drift == sorted(drift) and drift[0] >= 0
