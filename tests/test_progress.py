"""Progress everywhere: a line per ~10 % when stderr is not a terminal, a bar on one, nothing when off."""

from __future__ import annotations

import io

import pytest

from twin.progress import cycle_progress, progress_bar, progress_style


class Tty(io.StringIO):
    def isatty(self):
        return True


def test_lines_at_every_tenth_and_where_it_stopped():
    out = io.StringIO()
    bar = progress_bar(1000, "[2/6] smith", "cycle", stream=out, quiet_s=0.0)
    for _ in range(37):
        bar.update(10)          # 370 of 1000, then interrupted
    bar.close()
    lines = out.getvalue().splitlines()
    assert [ln.split(":")[2].split("(")[0].strip() for ln in lines] == ["10 %", "20 %", "30 %", "37 %"]
    assert lines[0].startswith("twin: [2/6] smith: 10 % (100/1000 cycle, ")


def test_a_big_step_prints_one_line_and_a_short_task_none():
    out = io.StringIO()
    bar = progress_bar(10, "sweep", stream=out, quiet_s=0.0)
    bar.update(10)
    bar.close()
    assert out.getvalue().count("\n") == 1 and "100 %" in out.getvalue()
    quiet = io.StringIO()
    bar = progress_bar(10, "sweep", stream=quiet)      # done within a second: nothing to report
    bar.update(10)
    bar.close()
    assert quiet.getvalue() == ""


def test_style_follows_the_stream_and_the_environment(monkeypatch):
    monkeypatch.delenv("TWIN_PROGRESS", raising=False)
    assert progress_style(io.StringIO()) == "lines" and progress_style(Tty()) == "bar"
    monkeypatch.setenv("TWIN_PROGRESS", "off")
    assert progress_style(Tty()) == "off"
    out = io.StringIO()
    bar = progress_bar(4, "x", stream=out, quiet_s=0.0)
    bar.update(4)
    assert out.getvalue() == ""
    monkeypatch.setenv("TWIN_PROGRESS", "bar")
    pytest.importorskip("tqdm")
    assert type(progress_bar(4, "x", stream=io.StringIO())).__name__ == "tqdm"


def test_cycle_progress_takes_the_loops_callback(monkeypatch, capsys):
    monkeypatch.setenv("TWIN_PROGRESS", "lines")
    update = cycle_progress("default", 1000)
    for done in range(500, 1001, 500):
        update(done, 1000)
    assert capsys.readouterr().err == ""               # quick: no lines
