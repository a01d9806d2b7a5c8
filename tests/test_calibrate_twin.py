"""twin calibrate-twin: the parameters' mapping, the fit and its uncertainty, the split, bad input."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from twin.analyses.calibrate_twin import (PARAMETERS, cell_residuals, covariance, fit, from_scenario, start_vector,
                                          to_overrides, to_values, validation_rows)
from twin.analyses.calibrate_twin.parameters import bounds
from twin.analyses.reproduce.cases import DIVERGED_UM, prototype
from twin.analyses.calibrate_twin.fit import fit_rows
from twin.analyses.reproduce.published import HW_TABLES, TRAINING_METHODS, published_rows, training_rows

ROOT = Path(__file__).resolve().parents[1]


def test_every_parameter_is_a_prototype_key_within_its_bounds():
    s = prototype()
    lo, hi = bounds()
    for x in (start_vector(), from_scenario(s)):
        assert np.all(x >= lo) and np.all(x <= hi)
    over = to_overrides(from_scenario(s))
    for p in PARAMETERS:
        assert over[p.section][p.name] == pytest.approx(getattr(getattr(s, p.section), p.name), rel=1e-6)
    # the overrides are valid scenario keys (a typo would be refused here)
    assert prototype(over).machine.actuation_delay_ms == s.machine.actuation_delay_ms


def test_the_training_rule_is_every_plain_smith_cell_and_validation_every_method_cell():
    """The rule fixed in advance: the plain Smith ZOH cells of all nine tables train (39 printed,
    25 distinct: a reprint of the same set-up and value is one run), every method cell validates."""
    train, valid = training_rows(), validation_rows()
    assert len(train) == 39 and len(valid) == 60 and len(train) + len(valid) == 99
    assert {r["method"] for r in train} == set(TRAINING_METHODS)
    assert not {r["method"] for r in valid} & set(TRAINING_METHODS)
    assert {r["table"] for r in train} == set(HW_TABLES)             # both campaigns, every table
    cells = fit_rows()
    assert len(cells) == 25 and len({(r["delay_ms"], r["interval_cycles"]) for r in cells}) == 16
    base = [r for r in cells if (r["delay_ms"], r["interval_cycles"]) == (0, 0)]
    assert sorted((r["published_um"], tuple(r["tables"])) for r in base) == [
        (14.2, ("6-3", "6-7", "6-12", "6-14", "6-15")), (17.03, ("5-1", "5-2", "5-3"))]
    # chapter 6's delayed + intermittent ZOH is a training cell beside chapter 5's
    assert {r["published_um"] for r in cells if (r["delay_ms"], r["interval_cycles"]) == (100, 50)} == {47.62, 57.8}


def test_a_diverged_run_is_a_large_residual_not_its_number():
    rows = published_rows(["5-1"], "hw")[:2]
    results = {(0, 0, "zoh"): {"rms_um": 17.03, "status": "ok"},
               (100, 0, "zoh"): {"rms_um": 5e6, "status": "diverged"}}
    r = cell_residuals(rows, results)
    assert r[0] == pytest.approx(0.0, abs=1e-12)
    assert r[1] == pytest.approx(np.log(DIVERGED_UM / 38.92))


class _Linear:
    """A stand-in for the twin: ln-residuals linear in the fit vector, plus fixed scatter."""

    def __init__(self, x_true, rng):
        self.rows = fit_rows()
        n, p = len(self.rows), len(PARAMETERS)
        self.A = rng.normal(size=(n, p)) * 0.5
        self.noise = rng.normal(scale=0.1, size=n)
        self.x_true = np.asarray(x_true)
        self.n_runs = 0

    def residuals(self, xs, rows=None):
        self.n_runs += len(xs)
        pick = slice(None) if rows is None else [next(i for i, r in enumerate(self.rows) if r is q) for q in rows]
        return [(self.A @ (np.asarray(x) - self.x_true) + self.noise)[pick] for x in xs]

    def results(self, xs):
        return [{} for _ in xs]


def test_the_fit_finds_a_known_optimum_and_its_laplace_covariance(rng):
    x_true = start_vector() + np.array([0.3, 0.2, 0.25, 1.0, 1.5, 0.1])   # inside the bounds
    ev = _Linear(x_true, rng)
    res = fit(evaluator=ev, max_nfev=20)
    # the least-squares answer of a linear problem, and s^2 (A^T A)^-1 around it
    x_ls = x_true + np.linalg.lstsq(ev.A, -ev.noise, rcond=None)[0]
    assert res.x == pytest.approx(x_ls, abs=0.02)
    dof = len(ev.rows) - len(PARAMETERS)
    r = ev.A @ (x_ls - x_true) + ev.noise
    cov = (r @ r / dof) * np.linalg.inv(ev.A.T @ ev.A)
    assert res.sigma_fit == pytest.approx(np.sqrt(np.diag(cov)), rel=0.05)
    # log parameters report their sigma in the key's units by the delta method
    values = to_values(res.x)
    assert res.sigma["coulomb_friction_v"] == pytest.approx(values["coulomb_friction_v"] * res.sigma_fit[0])
    assert res.sigma["noise_um"] == pytest.approx(res.sigma_fit[3])


def test_covariance_of_a_known_jacobian(rng):
    ev = _Linear(start_vector(), rng)
    cov, jac, s, dof = covariance(ev, start_vector())
    assert jac == pytest.approx(ev.A, rel=1e-6, abs=1e-9)
    assert s == pytest.approx(np.sqrt(ev.noise @ ev.noise / dof))


def test_prototype_carries_the_rules_calibration():
    """scenarios/prototype.toml holds the values `twin calibrate-twin --chord` fitted under the
    rule (docs/prototype-calibration-rule.json: 25 distinct plain-Smith ZOH cells of all nine
    tables, nothing held fixed, its cross-validation beside it); an [x, y] key holds the one
    value on both axes; the file's header names that record.  Issue 16's record
    (docs/prototype-calibration.json, Tables 5-1, 5-2 and 6-3) stays as history and is not what
    the file holds."""
    s = prototype()
    rec = json.loads((ROOT / "docs" / "prototype-calibration-rule.json").read_text())
    assert rec["training_cells"] == 25 and rec["fixed"] == {} and len(rec["cross_validation"]["folds"]) == 9
    for name, p in rec["parameters"].items():
        value = getattr(getattr(s, p["section"]), name)
        for v in (value if isinstance(value, list) else [value]):
            assert v == pytest.approx(p["value"], rel=2e-3, abs=1e-9), name
    header = (ROOT / "scenarios" / "prototype.toml").read_text()
    assert "docs/prototype-calibration-rule.json" in header
    old = json.loads((ROOT / "docs" / "prototype-calibration.json").read_text())
    assert old["training_tables"] == ["5-1", "5-2", "6-3"]
    gain = old["parameters"]["axis_gain_scale"]["value"], s.controller.axis_gain_scale[0]
    assert gain[0] != pytest.approx(gain[1], rel=1e-4)      # the file no longer holds issue 16's fit
    assert s.controller.ti_s == 3.0                  # LabVIEW's minutes: 0.05 min


@pytest.mark.parametrize("args, words", [(["--duration-s", "0.5"], "warm-up"), (["--max-nfev", "-1"], "max-nfev")])
def test_bad_arguments_exit_2_before_any_run(args, words, capsys):
    from twin.cli import main
    assert main(["calibrate-twin", *args]) == 2
    assert words in capsys.readouterr().err


def test_leave_one_table_out_holds_each_tables_cells_out_and_refits_on_the_rest(rng):
    """On a linear stand-in the fold's step is the exact refit: the held-out cells are
    predicted worse than in-sample (they no longer pull the fit) and every reprint of a
    held-out cell is held out with it (6-7's 14.2, 57.8, 70.28 are 6-14's and 6-15's too)."""
    from twin.analyses.calibrate_twin.crossval import leave_one_table_out
    x_true = start_vector() + np.array([0.3, 0.2, 0.25, 1.0, 1.5, 0.1])
    ev = _Linear(x_true, rng)
    res = fit(evaluator=ev, max_nfev=20)
    cv = leave_one_table_out(ev, res.x, res.jacobian)
    assert [f["table"] for f in cv["folds"]] == list(HW_TABLES)
    folds = {f["table"]: f for f in cv["folds"]}
    assert folds["5-1"]["cells"] == 6 and folds["6-7"]["cells"] == 3
    assert [h["published_um"] for h in folds["6-7"]["held"]] == [h["published_um"] for h in folds["6-15"]["held"]]
    assert cv["rms_log"] > cv["in_sample_rms_log"]
    # the exact refit on the kept cells of one fold, by least squares on the linear model
    held = np.array([r["table"] in ("5-1",) or ("5-1" in r["tables"]) for r in ev.rows])
    keep = ~held
    x_fold = x_true + np.linalg.lstsq(ev.A[keep], -ev.noise[keep], rcond=None)[0]
    r_fold = ev.A @ (x_fold - x_true) + ev.noise
    assert folds["5-1"]["held_out_rms_log"] == pytest.approx(np.sqrt(np.mean(r_fold[held] ** 2)), rel=0.1)


def test_the_rule_adopts_a_reading_only_if_training_and_cross_validation_both_improve(tmp_path, capsys):
    from twin.analyses.calibrate_twin.readings import MARGIN, choose
    from twin.cli import main

    def cal(train, cv, fixed):
        return {"training": {"rms_log": train}, "cross_validation": {"rms_log": cv}, "fixed": fixed}
    text = cal(0.20, 0.25, {})
    only_training = cal(0.20 - 2 * MARGIN, 0.25, {"machine": {"backlash_um": 20}})
    both = cal(0.20 - MARGIN, 0.25 - MARGIN, {"machine": {"backlash_um": 10}})
    assert choose(text, [only_training]) is text
    assert choose(text, [only_training, both]) is both
    for name, c in (("text", text), ("b20", only_training), ("b10", both)):
        (tmp_path / name).mkdir()
        (tmp_path / name / "calibration.json").write_text(json.dumps(c))
    assert main(["calibrate-twin", "--choose", *(str(tmp_path / n) for n in ("text", "b20", "b10"))]) == 0
    assert "The rule keeps: machine.backlash_um=10" in capsys.readouterr().out
    assert main(["calibrate-twin", "--choose", str(tmp_path / "nothing")]) == 2


def test_a_readings_chord_refit_reaches_the_least_squares_answer_of_a_linear_twin(rng):
    """--step-from: steps with the text reading's Jacobian held; on a linear stand-in whose Jacobian
    it is, the steps reach the least-squares answer (damping slows, never misleads), and a step
    that would raise the training error is not kept."""
    from twin.analyses.calibrate_twin.fit import chord_fit
    x_true = start_vector() + np.array([0.3, 0.2, 0.25, 1.0, 1.5, 0.1])
    ev = _Linear(x_true, rng)
    res = chord_fit(ev, start_vector(), ev.A, steps=30)
    x_ls = x_true + np.linalg.lstsq(ev.A, -ev.noise, rcond=None)[0]
    assert res.x == pytest.approx(x_ls, abs=0.02)
    wrong = chord_fit(ev, x_ls, -ev.A, steps=3)               # a Jacobian pointing the wrong way
    assert wrong.x == pytest.approx(np.clip(x_ls, *bounds())) and "0 of at most 3" in wrong.status
