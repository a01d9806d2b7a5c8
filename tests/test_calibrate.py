"""``twin calibrate`` and ``controller.compensation`` at the command line; fusion on the rendered camera."""

from __future__ import annotations

import json

import pytest

from twin.cli import main
from twin.control.compensation import CompensationTable


@pytest.mark.parametrize("argv, words", [
    (["calibrate", "no-such-scenario"], "unknown scenario"),
    (["calibrate", "as-built", "--duration-s", "0"], "--duration-s"),
    (["calibrate", "as-built", "--set", "sensor.blackouts=[[1.0]]"], "each entry must be"),
    (["run", "as-built", "--set", "controller.kind='fusion'", "--set", "sensor.kind='encoder'"], "learns from vision"),
    (["run", "default", "--set", "controller.compensation='missing/compensation.json'"], "file not found"),
    (["compare", "as-built", "--controllers", "fusion+table"], "unknown controller set-up"),
])
def test_bad_input_is_one_line_and_exit_2(argv, words, capsys, tmp_path):
    out = tmp_path / "out"
    assert main(argv + ["--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and words in err
    assert not out.exists()


def test_calibrate_writes_a_table_that_run_applies(tmp_path, capsys):
    out = tmp_path / "cal"
    assert main(["calibrate", "as-built", "--set", "sensor.kind='emulated'", "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "squareness" in text and "backlash x" in text
    table = CompensationTable.from_dict(json.loads((out / "compensation.json").read_text()))
    assert table.backlash_m[0] * 1e6 == pytest.approx(20.0, abs=1.5)
    assert (out / "calibration.png").stat().st_size > 0
    run = tmp_path / "run"
    assert main(["run", "as-built", "--set", "run.duration_s=6", "--set", "sensor.kind='encoder'",
                 "--set", "controller.kind='pi'", "--set", "controller.path_prediction='zoh'",
                 "--set", "controller.corrector_gain=0",
                 "--set", f"controller.compensation='{out / 'compensation.json'}'", "--out", str(run)]) == 0
    m = json.loads((run / "metrics.json").read_text())
    assert m["controller"] == "pi+compensation" and m["fusion"]["learns_from_vision"] is False
    # the encoder path no longer carries the machine's geometry and lost motion (13 um without)
    assert m["rms_planar_error_um"] < 3.0


@pytest.mark.rendering
def test_fusion_on_the_rendered_camera():
    """Learned from the camera: once both axes have reversed (x at 5 s, y at 10 s) the tool
    holds the issue's bounds over the next X reversal (15 s)."""
    import twin
    r = twin.run("as-built", run={"duration_s": 16.0, "warmup_s": 12.0}, controller={"kind": "fusion"})
    m = r.metrics
    assert m["sensor"] == "camera" and m["vision"]["lost_frames"] == 0
    assert m["rms_planar_error_um"] <= 1.3 and m["max_planar_error_um"] <= 6.0
    assert m["fusion"]["backlash_um"]["x"] == pytest.approx(20.0, abs=1.5)
