"""twin reproduce: table plumbing, the trend checks, and a short real run."""

from __future__ import annotations

import csv

import pytest

from twin.errors import UsageError
from twin.analyses.reproduce.cases import Case, prototype
from twin.analyses.reproduce import (CORRECTOR_GAIN_V_PER_MM, SIM_TABLES, check_trends, cli_main, format_table,
                            method_overrides, published_rows, reproduce, run_case)


def test_published_rows_cover_every_simulation_table():
    rows = published_rows()
    assert {r["table"] for r in rows} == set(SIM_TABLES)
    assert len(published_rows(["6-9"])) == 12
    cell = [r for r in rows if (r["table"], r["delay_ms"], r["interval_cycles"], r["method"]) ==
            ("5-1", 100, 0, "smith_zoh")]
    assert cell[0]["published_um"] == 11.89


def test_published_rows_match_the_spec_file():
    from pathlib import Path
    spec = Path(__file__).resolve().parents[2] / "shared" / "spec" / "published_tables.csv"
    if not spec.exists():
        pytest.skip("spec folder not beside the checkout")
    with open(spec) as fh:
        theirs = {(r["table"], int(r["delay_ms"]), int(r["interval_cycles"]), r["method"]): float(r["rms_um"])
                  for r in csv.DictReader(fh) if r["source"] == "sim" and r["table"] in SIM_TABLES}
    ours = {(r["table"], r["delay_ms"], r["interval_cycles"], r["method"]): r["published_um"]
            for r in published_rows()}
    assert ours == theirs


def test_method_names_map_onto_one_mechanism():
    assert method_overrides("smith_zoh")["kind"] == "smith"
    assert method_overrides("foh") == {"kind": "modified-smith", "path_prediction": "foh", "corrector_gain": 0.0}
    assert method_overrides("interp2_m")["corrector_gain"] == CORRECTOR_GAIN_V_PER_MM
    with pytest.raises(ValueError):
        method_overrides("bogus")


def test_unknown_table_is_a_usage_error():
    with pytest.raises(UsageError, match="5-1"):
        reproduce(["9-9"], out_dir=None)


def _rows(values):
    out = []
    for (table, d, i, m), v in values.items():
        out.append({"table": table, "delay_ms": d, "interval_cycles": i, "method": m, "published_um": v,
                    "ours_um": v, "within": True})
    return out


def test_trend_checks_catch_a_broken_ordering():
    good = {("6-9", 100, 0, "zoh"): 10.0, ("6-9", 100, 0, "zoh_m"): 8.0,
            ("6-9", 0, 50, "zoh"): 8.0, ("6-9", 0, 50, "zoh_m"): 7.0}
    trends = dict((n, ok) for n, ok, _ in check_trends(_rows(good)))
    assert all(trends.values())
    bad = dict(good)
    bad[("6-9", 0, 50, "zoh_m")] = 9.0
    trends = dict((n, ok) for n, ok, _ in check_trends(_rows(bad)))
    assert not trends["the corrector lowers the error in every case (Table 6-9)"]


def test_recording_noise_sets_the_continuous_floor():
    r = run_case((0, 0, "smith_zoh", 4.0, "recording", 0.0))
    assert 4.0 < r["rms_um"] < 6.5          # the dissertation's 4.67-6.42 um
    assert r["rms_clean_um"] < 2.5          # the deterministic PI tracking error


def test_short_reproduction_of_table_5_1(tmp_path, capsys):
    res = reproduce(["5-1"], out_dir=tmp_path, workers=2, duration_s=4.0, progress=False)
    assert len(res.rows) == 6
    trends = {n: ok for n, ok, _ in res.trends}
    assert trends["error rises with delay (Table 5-1)"]
    for name in ("table_5-1.csv", "table_5-1.png", "reproduce.csv", "trends.json", "report.txt"):
        assert (tmp_path / name).stat().st_size > 0
    text = format_table(res.rows, "5-1")
    assert "published" in text and "500 ms|0" in text
    with open(tmp_path / "table_5-1.csv") as fh:
        assert len(list(csv.DictReader(fh))) == 6


def test_cli_main_prints_ours_beside_published(tmp_path):
    import io
    buf = io.StringIO()
    assert cli_main(["6-9"], tmp_path, workers=2, duration_s=3.0, stream=buf) == 0
    out = buf.getvalue()
    assert "Table 6-9" in out and "Trends" in out


# -- the hardware tables ------------------------------------------------------------------

def test_hardware_rows_match_the_spec_file():
    from pathlib import Path
    spec = Path(__file__).resolve().parents[2] / "shared" / "spec" / "published_tables.csv"
    if not spec.exists():
        pytest.skip("spec folder not beside the checkout")
    with open(spec) as fh:
        theirs = sorted((r["table"], int(r["delay_ms"]), int(r["interval_cycles"]), r["method"], float(r["rms_um"]))
                        for r in csv.DictReader(fh) if r["source"] == "hw")
    ours = sorted((r["table"], r["delay_ms"], r["interval_cycles"], r["method"], r["published_um"])
                  for r in published_rows(source="hw"))
    assert ours == theirs and len(ours) == 99


def test_hardware_tables_are_refused_where_they_do_not_exist():
    with pytest.raises(UsageError, match="hardware tables"):
        reproduce(["6-1"], out_dir=None, source="hw")
    with pytest.raises(UsageError, match="--camera"):
        reproduce(["5-1"], out_dir=None, camera=True)


def test_the_camera_measures_only_cells_with_an_interval():
    from twin.analyses.reproduce import case_scenario
    assert case_scenario(100, 50, "interp2_m", 5.0, source="hw", camera=True).sensor.kind == "camera"
    assert case_scenario(100, 0, "zoh", 5.0, source="hw", camera=True).sensor.kind == "emulated"
    s = case_scenario(100, 50, "interp2_m", 5.0, source="hw")
    assert (s.plant.kind, s.controller.model, s.controller.corrector_gain) == ("mujoco", "identified-linear", 1.0)


def _hw_cells(tables, ours=None):
    """The published hardware rows of ``tables`` with ours = the hardware's own value (or ``ours``)."""
    rows = published_rows(tables, "hw")
    for r in rows:
        key = (r["table"], r["delay_ms"], r["interval_cycles"], r["method"])
        r.update(ours_um=(ours or {}).get(key, r["published_um"]), status="ok", within=True)
    return rows


def test_hardware_scatter_is_read_from_the_set_ups_printed_twice():
    """The seven plain-Smith set-ups printed with different values: 16 values, 9 dof, 0.121 in ln
    (the issue's figure), a ratio of two runs sqrt(2) of it."""
    from twin.analyses.reproduce.scatter import HW_RATIO_LOG_SD, hardware_scatter
    s = hardware_scatter()
    assert (len(s.groups), s.values, s.dof) == (7, 16, 9)
    assert s.log_sd == pytest.approx(0.1206, abs=5e-4) and HW_RATIO_LOG_SD == pytest.approx(0.1705, abs=5e-4)
    assert [v for v, _ in s.groups[(200, 100, "zoh")]] == [53.76, 70.28]
    assert hardware_scatter(methods=None).dof == 11       # with the corrected repeats of 6-9 / 6-12


def test_each_hardware_comparison_is_judged_against_the_hardwares_ratio():
    """Ours equal to the hardware: every comparison holds at 0 sigma.  FOH below ZOH at 100 | 50
    in 6-7 (the hardware: 1.27x above) by the twin's old margin fails at ~2.5 sigma; SOH just
    below ZOH there is within the hardware's scatter; a stopped cell fails with no figure."""
    from twin.analyses.reproduce.orderings import failures, judge_all
    rows = _hw_cells(None)
    judged = judge_all(rows)
    assert {j["verdict"] for j in judged} == {"holds"} and max(j["sigma"] for j in judged) == pytest.approx(0)
    assert {j["table"] for j in judged} == {"5-1", "5-2", "5-3", "5-1/5-2", "6-3", "6-7", "6-9", "6-12", "6-14",
                                            "6-15"}
    assert len([j for j in judged if j["table"] == "6-15"]) == 14
    ours = {("6-7", 100, 50, "foh"): 32.0, ("6-7", 100, 50, "zoh"): 38.5, ("6-7", 100, 50, "soh"): 37.0,
            ("6-7", 100, 50, "toh"): 46.0}
    judged = {j["comparison"]: j for j in judge_all(_hw_cells(["6-7"], ours)) if j["table"] == "6-7"}
    foh, soh, toh = (judged[f"{m} / zoh at 100|50"] for m in ("foh", "soh", "toh"))
    assert foh["verdict"] == "fails" and foh["sigma"] == pytest.approx(2.51, abs=0.02)
    assert foh["ours_ratio"] == pytest.approx(32.0 / 38.5) and foh["hw_ratio"] == pytest.approx(73.67 / 57.8)
    assert soh["verdict"] == "within hardware scatter" and toh["verdict"] == "holds"
    rows = _hw_cells(["6-7"], ours)
    rows[[r["method"] for r in rows].index("toh")]["status"] = "safe-stop"
    bad = failures(judge_all(rows))
    assert bad[0]["comparison"] == "toh / zoh at 100|50" and bad[0]["sigma"] is None   # no figure: first
    assert bad[1]["comparison"] == "foh / zoh at 100|50"


def test_the_twins_seeds_widen_a_comparisons_sigma():
    from twin.analyses.reproduce.orderings import Comparison, judge
    a, b = {"ours_um": 30.0, "published_um": 73.67}, {"ours_um": 38.5, "published_um": 57.8}
    plain = judge(Comparison("6-7", "x", a, b))["sigma"]
    spread = {"ours_sd_um": 6.0, "seeds": 3}
    assert judge(Comparison("6-7", "x", {**a, **spread}, {**b, **spread}))["sigma"] < plain


def test_short_hardware_reproduction_marks_the_sets(tmp_path):
    """Table 5-1 on the prototype, briefly: training cells marked, the CSV's source is hw, every
    delayed cell at least twice the undelayed one (the hardware: 2.3x to 5x).  Six seconds is
    one period after the warm-up; the strict ordering between neighbouring delays is the 20 s
    report's to check."""
    res = reproduce(["5-1"], out_dir=tmp_path, workers=2, duration_s=6.0, progress=False, source="hw")
    assert {r["fit_set"] for r in res.rows} == {"training"}
    ours = {r["delay_ms"]: r["ours_um"] for r in res.rows}
    assert all(ours[d] >= 1.9 * ours[0] for d in (100, 200, 300, 400, 500)), ours
    with open(tmp_path / "reproduce.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert {r["source"] for r in rows} == {"hw"} and {r["fit_set"] for r in rows} == {"training"}
    assert "training" in (tmp_path / "report.txt").read_text()
    import json
    entries = json.loads((tmp_path / "orderings.json").read_text())["orderings"]
    assert len(entries) == 5 and {e["table"] for e in entries} == {"5-1"}
    assert all({"table", "comparison", "ours_ratio", "hw_ratio", "sigma", "verdict"} <= set(e) for e in entries)


# -- the simulation tables' bias (item 4 of issue 16) ---------------------------------------

def test_extra_emulator_delay_is_a_simulation_hypothesis_only():
    with pytest.raises(UsageError, match="--source sim"):
        reproduce(["5-1"], out_dir=None, source="hw", extra_delay_ms=50.0)
    with pytest.raises(UsageError, match="0..1000"):
        reproduce(["5-1"], out_dir=None, extra_delay_ms=-2.0)


def test_extra_emulator_delay_moves_the_delayed_cell_towards_the_table():
    """The hypothesis' evidence in one cell: Table 5-1 at 100 ms is 7.7 um as printed against the
    table's 11.89; 50 ms more latency in the emulator puts it within 20 % of it."""
    from twin.analyses.reproduce import case_scenario
    assert case_scenario(100, 0, "smith_zoh", 4.0, extra_delay_ms=50.0).sensor.delay_ms == 150.0
    as_printed = run_case((100, 0, "smith_zoh", 6.0, "recording", 0.0))["rms_um"]
    later = run_case(Case(100, 0, "smith_zoh", 6.0, "recording", 0.0, extra_delay_ms=50.0))["rms_um"]
    assert as_printed < 0.8 * 11.89 and abs(later / 11.89 - 1) <= 0.2, (as_printed, later)


def test_bias_line_counts_cells_near_the_table():
    from twin.analyses.reproduce.report import bias_line
    rows = [{"diff_pct": p, "status": "ok"} for p in (-30.0, -10.0, 5.0, 19.9)] + [{"diff_pct": float("nan"),
                                                                                    "status": "safe-stop"}]
    assert bias_line(rows).endswith("3/5 cells within +-20%") and "mean difference -3.8%" in bias_line(rows)


def test_the_integral_time_in_labviews_minutes_is_what_lets_extrapolation_beat_zoh():
    """Table 6-3 at 0 | 50 (6 s per run): with the prototype's Ti = 3 s (the text's 0.05 in
    LabVIEW's minutes) ZOH sits above the continuous case and FOH below ZOH, TOH about at it, as
    on the hardware (14.2, 20.2, 16.2, 15.6 um); the same prototype with Ti = 0.05 s has no
    continuous floor (about 5 um) and every cell with an interval far above Ti = 3 s's ZOH: the
    integral action feeds the held or extrapolated samples back (at 20 s ZOH at 0 | 50 is 134 um)."""
    def cells(overrides=()):
        return [run_case(Case(0, i, m, 6.0, "recording", None, "hw", False, overrides))["rms_um"]
                for i, m in ((0, "zoh"), (50, "zoh"), (50, "foh"), (50, "toh"))]
    cont, zoh3, foh, toh = cells()
    assert cont < zoh3 and foh < zoh3 and toh < 1.1 * zoh3, (cont, zoh3, foh, toh)
    cont, zoh, foh, toh = cells((("controller", (("ti_s", 0.05),)),))
    assert cont < 6.0 and zoh > 1.5 * zoh3 and min(foh, toh) > zoh3, (cont, zoh, foh, toh, zoh3)


# -- the seeds' scatter (issue 16: an ordering closer than the runs can tell) ------------------

def test_a_cell_with_a_stopped_seed_has_no_figure():
    from twin.analyses.reproduce.cases import combine_seeds
    ok = {"rms_um": 10.0, "rms_clean_um": 10.0, "rms_x_um": 10.0, "max_um": 20.0, "max_abs_voltage_v": 1.0,
          "status": "ok"}
    both = combine_seeds([ok, {**ok, "rms_um": 12.0}])
    assert (both["rms_um"], both["seeds"], both["status"]) == (11.0, 2, "ok")
    assert abs(both["ours_sd_um"] - 2 ** 0.5) < 1e-12
    stopped = combine_seeds([ok, {**ok, "rms_um": float("nan"), "status": "safe-stop"}])
    assert stopped["status"] == "safe-stop" and stopped["stopped_seeds"] == 1 and stopped["rms_um"] != stopped["rms_um"]


def test_seeds_give_each_hardware_cell_its_spread(tmp_path):
    """Table 5-1 over two seeds, briefly, with a vision noise (the rule's fit has none): each cell
    a mean with a spread, in the CSV too; the noise's realisation moves a cell by more than
    nothing."""
    res = reproduce(["5-1"], out_dir=tmp_path, workers=1, duration_s=3.0, progress=False, source="hw", seeds=2,
                    overrides={"sensor": {"noise_um": 2.5}})
    assert {r["seeds"] for r in res.rows} == {2} and res.settings["seeds"] == 2
    assert all(r["ours_sd_um"] >= 0 for r in res.rows)
    assert any(r["ours_sd_um"] > 0 for r in res.rows)
    with open(tmp_path / "reproduce.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert {r["seeds"] for r in rows} == {"2"} and all(float(r["ours_sd_um"]) >= 0 for r in rows)
    assert "mean of 2 seeds" in (tmp_path / "report.txt").read_text()
    with pytest.raises(UsageError, match="--seeds"):
        reproduce(["5-1"], out_dir=None, source="hw", seeds=0)


def test_the_prototypes_runs_do_not_depend_on_the_seed():
    """At the rule's fit (no vision noise, no breakaway) a run is the same whatever run.seed:
    `--seeds N` repeats one run, and an ordering's sigma is the hardware's scatter alone."""
    s = prototype()
    assert s.sensor.noise_um == 0.0 and s.machine.stiction_ratio == 1.0
    a, b = (run_case(Case(100, 50, "foh", 3.0, "recording", None, "hw", seed=k))["rms_um"] for k in (0, 1))
    assert a == b and a > 0


def test_the_prototype_holds_the_rise_with_delay_and_interval_beyond_its_scatter():
    """Table 5-3 on the prototype over two seeds, briefly (6 s): each step of delay + interval
    raises the error as on the hardware (17 -> 101 um), every ordering [holds] against the
    hardware's scatter (the seeds' is none at the rule's fit: no noise, no breakaway)."""
    res = reproduce(["5-3"], out_dir=None, workers=1, duration_s=6.0, progress=False, source="hw", seeds=2)
    assert [j["verdict"] for j in res.orderings] == ["holds"] * 5
    ours = sorted((r["delay_ms"], r["ours_um"]) for r in res.rows)
    assert ours[-1][1] > 4 * ours[0][1], ours


def test_a_hypothesis_on_the_prototype_is_a_checked_set(tmp_path, capsys):
    """``twin reproduce --source hw --set KEY=VALUE``: the key changes every cell's prototype (and
    shows in the header); a bad key, a simulation source or a bad seed count is exit 2 before any
    run, with nothing written."""
    from twin.analyses.reproduce import case_scenario
    from twin.analyses.reproduce.command import prototype_overrides
    from twin.cli import main
    assert prototype_overrides(["controller.ti_s=3.0"]) == {"controller": {"ti_s": 3.0}}
    for argv in (["--source", "hw", "--set", "controller.ti_z=3"], ["--set", "controller.ti_s=3"],
                 ["--source", "hw", "--seeds", "0"]):
        assert main(["reproduce", "5-1", "--out", str(tmp_path / "x"), *argv]) == 2
    assert not (tmp_path / "x").exists()
    s = case_scenario(0, 50, "zoh", 3.0, source="hw", overrides={"controller": {"ti_s": 3.0}})
    assert s.controller.ti_s == 3.0 and s.sensor.interval_cycles == 50


# -- issue 27: the simulation floor, the anchor the rule cannot choose --------------------------

def test_the_floors_candidates_are_read_off_the_same_run_as_twin_reproduce():
    """floor_case's as-printed figure is twin reproduce's to the last digit (same noise numbers);
    reading the plant output a cycle late raises a lagging cell's RMS; the emulator's hold is a
    cycle (2 ms) of latency beyond the stated delay."""
    from twin.analyses.reproduce.floor import floor_case
    from twin.analyses.reproduce import case_scenario
    _, out = floor_case((100, 0, "smith_zoh", 0, 3.0))
    assert out[(3.3, 0)] == run_case(Case(100, 0, "smith_zoh", 3.0))["rms_um"]
    assert out[(0.0, 1)] > out[(0.0, 0)] == pytest.approx(out["clean"])
    assert case_scenario(0, 0, "zoh", 3.0, extra_delay_ms=2.0).sensor.delay_ms == 2.0


def test_floor_is_a_simulation_examination_only(tmp_path):
    from twin.cli import main
    for argv in (["--source", "hw"], ["5-1"], ["--seeds", "2"]):
        assert main(["reproduce", "--floor", "--out", str(tmp_path / "f"), *argv]) == 2
    assert not (tmp_path / "f").exists()


def test_no_training_cell_reads_the_interpolation_anchor():
    """The rule cannot choose the anchor: the plain Smith predictor (every training cell) runs
    the same to the last digit under both readings; an interpolation cell does not."""
    anchor = (("controller", (("interpolation_anchor", "tracking-error"),)),)
    for method, same in (("zoh", True), ("interp2_m", False)):
        a = run_case(Case(100, 50, method, 2.5, "recording", None, "hw"))["rms_um"]
        b = run_case(Case(100, 50, method, 2.5, "recording", None, "hw", False, anchor))["rms_um"]
        assert (a == b) is same, (method, a, b)


def test_the_cell_cache_reads_back_a_run_and_only_that_run(tmp_path, monkeypatch):
    """TWIN_CELL_CACHE: the second run of a cell is read back (the simulation is not called), a
    cell with one key changed is run; unset, nothing is written."""
    import twin.analyses.reproduce.cases as cases
    monkeypatch.setenv("TWIN_CELL_CACHE", str(tmp_path / "cells"))
    first = run_case(Case(0, 0, "smith_zoh", 1.5))
    real = cases._run_scenario
    monkeypatch.setattr(cases, "_run_scenario", lambda s, c: pytest.fail("ran again"))
    assert run_case(Case(0, 0, "smith_zoh", 1.5)) == first
    monkeypatch.setattr(cases, "_run_scenario", real)
    assert run_case(Case(0, 50, "smith_zoh", 1.5)) != first
    assert len(list((tmp_path / "cells").glob("*.json"))) == 2
    monkeypatch.delenv("TWIN_CELL_CACHE")
    run_case(Case(100, 0, "smith_zoh", 1.5))
    assert len(list((tmp_path / "cells").glob("*.json"))) == 2
