"""Reproducible output folders: the resolved scenario as TOML re-runs to the same numbers,
a variant gets its own folder, a replaced folder is said so, and twin run writes a plot."""

from __future__ import annotations

import json

import pytest

from twin.cli import main
from twin.scenario import load_scenario, list_scenarios
from twin.sim.provenance import default_output_dir, scenario_digest

SHORT = ["--set", "run.duration_s=2", "--set", "run.warmup_s=0.5"]
VARIANT = SHORT + ["--set", "sensor.kind='emulated'", "--set", "sensor.delay_ms=100", "--set",
                   "sensor.interval_cycles=50", "--set", "controller.kind='smith'", "--set", "run.seed=3"]
#: what differs between two runs of the same scenario: how long they took
TIMING = ("wall_time_s", "real_time_factor")


def numbers(folder):
    m = json.loads((folder / "metrics.json").read_text())
    return {k: v for k, v in m.items() if k not in TIMING}


@pytest.mark.parametrize("name", [n for n, _ in list_scenarios()])
def test_every_scenario_round_trips_through_its_toml(name, tmp_path):
    s = load_scenario(name, ["sensor.delay_ms=123.25", "machine.friction_schedule=[[2.5, 'dry']]"])
    f = tmp_path / "scenario.toml"
    f.write_text(s.to_toml("a header\nof two lines"))
    back = load_scenario(str(f))
    assert back == s and back.name == name


def test_variant_folder_rerun_from_its_toml_gives_the_same_numbers(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert main(["run", "default", *VARIANT]) == 0
    s = load_scenario("default", [a for a in VARIANT if a != "--set"])
    first = tmp_path / default_output_dir(s)
    assert first.name == f"default-{scenario_digest(s)}"          # a variant: its own folder
    for f in ("metrics.json", "timeseries.csv", "measurements.csv", "run.png", "scenario.toml"):
        assert (first / f).is_file(), f
    toml = (first / "scenario.toml").read_text()
    assert "command: twin run default --set run.duration_s=2" in toml and "# twin 0." in toml
    assert "delay_ms = 100.0" in toml and 'kind = "smith"' in toml
    # the same numbers from the folder's TOML, into the same folder by default (it is the same scenario)
    (first / "metrics.json").rename(first / "first.json")
    capsys.readouterr()
    assert main(["run", str(first / "scenario.toml")]) == 0
    assert "holds the results of another scenario" not in capsys.readouterr().err
    assert numbers(first) == {k: v for k, v in json.loads((first / "first.json").read_text()).items()
                              if k not in TIMING}
    assert (first / "timeseries.csv").read_text().count("\n") == 1001
    # a second variant goes beside the first, not over it; the scenario as its file says to results/default
    assert main(["run", "default", "--set", "run.duration_s=1.5"]) == 0
    second = default_output_dir(load_scenario("default", ["run.duration_s=1.5"])).name
    assert sorted(p.name for p in (tmp_path / "results").iterdir()) == sorted([first.name, second])
    assert default_output_dir(load_scenario("default")).name == "default"


def test_replacing_another_scenarios_folder_is_said(tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["run", "default", *SHORT, "--out", str(out)]) == 0
    capsys.readouterr()
    assert main(["run", "default", *SHORT, "--set", "run.seed=1", "--out", str(out)]) == 0
    assert "holds the results of another scenario" in capsys.readouterr().err


def test_part_program_travels_with_the_folder(tmp_path):
    out = tmp_path / "out"
    assert main(["run", "part-program", "--set", "run.duration_s=3", "--set", "sensor.kind='emulated'",
                 "--out", str(out)]) == 0
    assert (out / "part-program.nc").is_file()
    assert 'path = "part-program.nc"' in (out / "scenario.toml").read_text()
    moved = tmp_path / "moved"
    out.rename(moved)                                   # the folder is self-contained
    again = tmp_path / "again"
    assert main(["run", str(moved / "scenario.toml"), "--out", str(again)]) == 0
    assert numbers(again) == numbers(moved)


def test_compare_writes_its_scenario_and_each_setup(tmp_path):
    out = tmp_path / "cmp"
    setups = "encoder-pi,smith"
    assert main(["compare", "default", *VARIANT, "--controllers", setups, "--out", str(out)]) == 0
    head = (out / "scenario.toml").read_text()
    assert f"re-run:  twin compare {out / 'scenario.toml'} --controllers {setups}" in head
    rows = {r.split(",")[0]: r for r in (out / "compare.csv").read_text().splitlines()[1:]}
    again = tmp_path / "again"
    assert main(["run", str(out / "setups" / "smith" / "scenario.toml"), "--out", str(again)]) == 0
    m = json.loads((again / "metrics.json").read_text())
    assert rows["smith"].split(",")[3] == f"{m['rms_planar_error_um']:.4f}"     # that row, repeated
