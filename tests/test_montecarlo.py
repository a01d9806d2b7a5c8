"""twin montecarlo: seeded draws, bad input before any run, stopped runs counted not averaged,
the key that drives the error found, --resume gives the same file."""

import csv
import json

import numpy as np
import pytest

from twin.analyses.montecarlo import build_study, draw, parse_varies, sensitivity, summarize
from twin.analyses.montecarlo.sensitivity import drivers
from twin.cli import main
from twin.errors import UsageError

TF = ["--set", "plant.kind=transfer-function", "--set", "sensor.kind=emulated", "--set", "run.duration_s=2.5",
      "--set", "run.warmup_s=0.5", "--set", "sensor.interval_cycles=50"]
# the linear plant has no as-built geometry: squareness is a key with no effect there
VARY = ["--vary", "sensor.delay_ms=uniform(0,250)", "--vary", "machine.squareness_urad=normal(0,300)"]


def test_draws_are_seeded_per_key_and_a_larger_study_extends_a_smaller_one():
    varies = parse_varies(["machine.backlash_um=uniform(5,40)", "sensor.interval_cycles=uniform(10,60)"])
    a, b = draw(varies, 5, seed=3), draw(varies, 9, seed=3)
    assert a["machine.backlash_um"] == b["machine.backlash_um"][:5]
    assert all(isinstance(v, int) for v in a["sensor.interval_cycles"])       # an integer key stays one
    alone = draw(varies[:1], 5, seed=3)
    assert alone["machine.backlash_um"] == a["machine.backlash_um"]           # other keys do not shift it
    assert draw(varies, 5, seed=4)["machine.backlash_um"] != a["machine.backlash_um"]
    assert all(5 <= v <= 40 for v in b["machine.backlash_um"])


@pytest.mark.parametrize("argv, words", [
    (["--vary", "machine.backlash_um=gamma(1,2)"], "normal(mean,sd), uniform(lo,hi)"),
    (["--vary", "machine.backlash_um=uniform(40,5)"], "lo <= hi"),
    (["--vary", "machine.backlash_um=normal(0,-1)"], "standard deviation"),
    (["--vary", "machine.frobnicate_um=normal(0,1)"], "unknown key machine.frobnicate_um"),
    (["--vary", "machine.friction=normal(0,1)"], "not a number"),
    (["--vary", "machine.backlash_um=normal(5,40)"], "out of range"),                 # a draw below 0
    (["--vary", "sensor.delay_ms=uniform(0,9)", "--controllers", "encoder-pi,lqr"], "unknown controller set-up"),
    ([], "--vary"),
])
def test_bad_study_exits_2_before_any_run_and_writes_nothing(argv, words, tmp_path, capsys):
    out = tmp_path / "mc"
    assert main(["montecarlo", "default", *TF, "--samples", "20", *argv, "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and words in err and "Traceback" not in err
    assert not out.exists()


def test_rank_index_sees_an_effect_of_any_shape_and_not_a_key_without_one():
    rng = np.random.default_rng(7)
    sq = rng.normal(0, 300, 200)                      # error grows with |squareness|: no monotonic trend
    delay = rng.uniform(50, 300, 200)
    dummy = rng.uniform(0, 1, 200)
    y = np.abs(sq) / 100 + delay / 100 + rng.normal(0, 0.1, 200)
    best, table = drivers({"sq": sq, "delay": delay, "dummy": dummy}, y)
    assert best == "sq"
    assert abs(table["sq"]["rho"]) < 0.2              # the rank correlation would have missed it
    assert table["delay"]["p"] < 0.01 and table["dummy"]["p"] > 0.01
    assert sensitivity(dummy, y)["s1"] < 0.15


def test_stopped_and_failed_runs_are_counted_not_averaged():
    def row(j, setup, rms, status="ok", error=""):
        return {"sample": j, "setup": setup, "k": float(j), "status": status, "rms_planar_error_um": rms,
                "max_planar_error_um": 2 * rms if isinstance(rms, float) else rms, "error": error}
    rows = [row(j, "a", float(j + 1)) for j in range(8)]
    rows += [row(8, "a", 5000.0, status="safe-stop"), row(9, "a", "", error="RuntimeError: boom")]
    s = summarize(rows, ["a"], ["k"], samples=12)["a"]
    assert s["status"] == {"failed": 1, "ok": 8, "safe-stop": 1}
    assert (s["ok"], s["finished"], s["machines"]) == (8, 10, 12)
    assert s["rms_planar_error_um"]["max"] == 8.0                                  # the stopped run is not in it
    assert s["rms_planar_error_um"]["p95"] == pytest.approx(np.percentile(np.arange(1, 9), 95))
    assert s["max_planar_error_um"]["p50"] == pytest.approx(9.0)


def test_study_answers_which_key_drives_each_setup_and_resume_gives_the_same_file(tmp_path, capsys):
    argv = ["montecarlo", "default", *TF, "--samples", "24", *VARY, "--controllers", "encoder-pi,smith",
            "--workers", "1"]
    a, b = tmp_path / "a", tmp_path / "b"
    assert main([*argv, "--out", str(a)]) == 0
    out = capsys.readouterr().out
    assert "48 of 48 cases" in out and "P95" in out
    rows = list(csv.DictReader((a / "montecarlo.csv").open()))
    assert [r["setup"] for r in rows[:4]] == ["encoder-pi", "smith", "encoder-pi", "smith"]
    assert rows[0]["sensor.delay_ms"] == rows[1]["sensor.delay_ms"]              # one machine, both set-ups
    summary = json.loads((a / "montecarlo.json").read_text())["summary"]
    assert summary["smith"]["driver"] == "sensor.delay_ms"                       # a late measurement hurts Smith
    assert summary["encoder-pi"]["driver"] is None                               # the encoder never sees vision
    smith = sorted(float(r["rms_planar_error_um"]) for r in rows if r["setup"] == "smith")
    assert summary["smith"]["rms_planar_error_um"]["p95"] == pytest.approx(np.percentile(smith, 95), rel=1e-6)
    assert summary["smith"]["status"] == {"ok": 24}
    assert (a / "montecarlo.png").stat().st_size > 10000
    # cut after 10 machines, then resumed: only the rest is run, the same bytes in the end
    assert main([*argv, "--out", str(b)]) == 0
    lines = (b / "montecarlo.csv").read_text().splitlines(keepends=True)
    (b / "montecarlo.csv").write_text("".join(lines[:21]))
    capsys.readouterr()
    assert main([*argv, "--resume", str(b)]) == 0
    assert "48 of 48 cases: 28 run here, 20 kept from before" in capsys.readouterr().out
    assert (b / "montecarlo.csv").read_bytes() == (a / "montecarlo.csv").read_bytes()
    assert json.loads((b / "montecarlo.json").read_text())["summary"] == summary
    # another seed draws other machines: not the study in b
    assert main([*argv, "--seed", "1", "--resume", str(b)]) == 2
    assert "seed" in capsys.readouterr().err


def test_a_draw_out_of_range_names_the_machine():
    varies = parse_varies(["machine.backlash_um=normal(5,40)"])
    with pytest.raises(UsageError, match=r"machine \d+ draws machine.backlash_um"):
        build_study("default", [], varies, 20, 0, ["encoder-pi"])
