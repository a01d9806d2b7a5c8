"""The Python API at the package root: twin.run with sections as keyword dicts; the README's lines are valid."""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

import twin
from twin.errors import ScenarioError

README = Path(__file__).resolve().parents[1] / "README.md"


def test_run_with_sections_returns_metrics_and_arrays(tmp_path):
    # a Smith predictor: PI on 40 ms late vision swings off and is stopped safely
    r = twin.run("default", run={"duration_s": 1.0, "warmup_s": 0.2}, sensor={"kind": "emulated", "delay_ms": 40},
                 controller={"kind": "smith"}, out=tmp_path / "o")
    assert r.scenario.sensor.delay_ms == 40.0 and r.metrics["sensor"] == "emulated"
    assert r.true_m.shape == r.reference_m.shape == (500, 2) and r.planar_error_um.shape == (500,)
    keep = r.t_s >= 0.2
    assert r.metrics["max_planar_error_um"] == pytest.approx(r.planar_error_um[keep].max())
    toml = (tmp_path / "o" / "scenario.toml").read_text()
    assert "command: twin.run('default', run={'duration_s': 1.0, 'warmup_s': 0.2}" in toml
    assert (tmp_path / "o" / "run.png").is_file()
    with pytest.raises(ScenarioError, match="unknown key sensor.delay"):
        twin.run("default", sensor={"delay": 1})


def readme_api_block() -> str:
    text = README.read_text()
    section = text.split("## Python API", 1)[1]
    return re.search(r"```python\n(.*?)```", section, re.S).group(1)


def test_readme_shows_the_api_in_three_lines_with_valid_keys():
    code = readme_api_block()
    assert len([ln for ln in code.splitlines() if ln.strip()]) == 3
    calls = [n for n in ast.walk(ast.parse(code)) if isinstance(n, ast.Call) and getattr(n.func, "attr", "") == "run"]
    (call,) = calls
    name = ast.literal_eval(call.args[0])
    sections = {k.arg: ast.literal_eval(k.value) for k in call.keywords}
    s = twin.load_scenario(name).replace(**sections)          # the README's keys exist and are in range
    assert s.sensor.delay_ms == sections["sensor"]["delay_ms"]
    for attr in re.findall(r"r\.(\w+)", code):
        assert hasattr(twin.RunResult, attr) or attr in twin.RunResult.__dataclass_fields__, attr
