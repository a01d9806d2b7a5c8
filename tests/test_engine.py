"""The task engine: SIGTERM ends a sweep's workers and frees the caller's pipes; --resume; bad addresses."""

import csv
import json
import os
import signal
import subprocess
import sys
import time

import psutil
import pytest

from twin.analyses import engine
from twin.analyses.engine import Pool
from twin.analyses.sweep import build_cases, parse_grid, run_sweep
from twin.cli import main

SEEDS = ",".join(str(i) for i in range(40))


def _rows(path):
    return list(csv.DictReader(path.open()))


def _square(x):
    return x * x


def test_the_three_engines_give_the_same_results_in_task_order():
    tasks = list(range(7))
    with Pool(1) as p:
        serial = p.map(_square, tasks)
    with Pool(2) as p:
        local = p.map(_square, tasks)
        assert p.describe() == "2 local Dask workers"
    assert serial == local == [t * t for t in tasks]


def test_a_cluster_closed_behind_its_caller_is_gone_once_waited_for():
    me = psutil.Process()
    with Pool(2, close_behind=True) as p:
        assert p.map(_square, range(4)) == [0, 1, 4, 9]
        assert p.started.is_set()
        workers = [c for c in me.children(recursive=True)            # not multiprocessing's resource tracker
                   if c.is_running() and "resource_tracker" not in " ".join(c.cmdline())]
    assert len(workers) >= 2 and engine._CLOSING            # the block left; the close goes on behind it
    engine.wait_closed()
    assert not engine._CLOSING
    assert not [w for w in workers if w.is_running() and w.status() != psutil.STATUS_ZOMBIE]
    with pytest.raises(ZeroDivisionError):                  # an exception closes at once, as always
        with Pool(2, close_behind=True) as p:
            p.map(_reciprocal, [1, 0])
    assert not engine._CLOSING
    assert signal.getsignal(signal.SIGTERM) is not engine._raise_terminated   # the handler is back


def test_a_pool_has_begun_when_it_runs_its_tasks_here():
    """What waits for a pool to begin (twin compare's figure libraries) must not wait for a
    cluster a pool of several workers never starts for a single task."""
    p = Pool(2)
    with p:
        assert p.map(_square, [3]) == [9]
    assert p.started.is_set()


def test_twin_compare_leaves_no_worker_behind(tmp_path):
    me = psutil.Process()
    assert main(["compare", "default", "--controllers", "encoder-pi,smith", "--set", "run.duration_s=1",
                 "--set", "run.warmup_s=0.2", "--workers", "2", "--out", str(tmp_path)]) == 0
    left = [c for c in me.children(recursive=True)
            if c.is_running() and c.status() != psutil.STATUS_ZOMBIE and "resource_tracker" not in " ".join(c.cmdline())]
    assert not left and not engine._CLOSING


def _reciprocal(x):
    return 1 / x


def test_sigterm_ends_the_workers_and_frees_the_callers_pipes(tmp_path):
    """The defect: SIGTERM on `twin sweep` killed only the parent; its pool's workers went on
    running and held the caller's stdout/stderr open, so the caller never saw EOF."""
    out = tmp_path / "sweep"
    cmd = [sys.executable, "-m", "twin.cli", "sweep", "default", "--set", "run.duration_s=3",
           "--grid", f"run.seed={SEEDS}", "--workers", "2", "--out", str(out)]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, start_new_session=True)
    try:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and proc.poll() is None:
            if (out / "sweep.csv").exists() and len((out / "sweep.csv").read_text().splitlines()) >= 3:
                break
            time.sleep(0.2)
        assert proc.poll() is None, proc.communicate()[1].decode()[-2000:]
        workers = psutil.Process(proc.pid).children(recursive=True)
        assert len(workers) >= 2                       # the engine's worker processes
        proc.send_signal(signal.SIGTERM)
        stdout, stderr = proc.communicate(timeout=60)  # EOF on both pipes: nobody holds them
    finally:
        if proc.poll() is None:                        # only if the fix failed: our own group, by id
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    assert proc.returncode == 130, stderr.decode()[-2000:]
    gone, alive = psutil.wait_procs(workers, timeout=10)
    assert not alive, f"left running: {[p.pid for p in alive]}"
    assert "interrupted" in stderr.decode() and "--resume" in stderr.decode()
    rows = _rows(out / "sweep.csv")
    assert 2 <= len(rows) < 40
    assert [int(r["case"]) for r in rows] == sorted(int(r["case"]) for r in rows)
    assert json.loads((out / "sweep.json").read_text())["state"] == "interrupted"


# -- resume -------------------------------------------------------------------------------------

def _delay_row(s):
    return {"delay": s.sensor.delay_ms, "half": s.sensor.delay_ms / 3.0}


_calls = []


def _counting_row(s):
    _calls.append(s.sensor.delay_ms)
    return _delay_row(s)


def _interrupt_on_fourth(s):
    _calls.append(s.sensor.delay_ms)
    if len(_calls) == 4:
        raise KeyboardInterrupt
    return _delay_row(s)


def test_resume_runs_only_the_unfinished_cases_and_gives_the_same_file(tmp_path):
    grid = parse_grid(["sensor.delay_ms=0,50,100,150,200,250"])
    cases, keys = build_cases("default", grid, ["sensor.kind=emulated"]), ["sensor.delay_ms"]
    full = tmp_path / "full.csv"
    run_sweep(cases, keys, full, workers=1, progress=False, case_fn=_delay_row)
    part = tmp_path / "part.csv"
    _calls.clear()
    res = run_sweep(cases, keys, part, workers=1, progress=False, case_fn=_interrupt_on_fourth)
    assert res.interrupted and len(res.rows) == 3
    with open(part, "a") as f:                       # a run killed outright leaves a line cut short
        f.write("3,150,150")
    _calls.clear()
    res = run_sweep(cases, keys, part, workers=1, progress=False, case_fn=_counting_row, resume=True)
    assert _calls == [150.0, 200.0, 250.0]            # the three finished cases were not run again
    assert (res.resumed, res.ran, res.interrupted) == (3, 3, False)
    assert part.read_bytes() == full.read_bytes()
    assert [r["half"] for r in res.rows] == [pytest.approx(d / 3.0, rel=1e-5) for d in (0, 50, 100, 150, 200, 250)]


def test_sweep_resume_on_the_command_line(tmp_path, capsys):
    tf = ["--set", "plant.kind=transfer-function", "--set", "sensor.kind=emulated", "--set", "run.duration_s=1.5",
          "--set", "run.warmup_s=0.5", "--set", "sensor.interval_cycles=50"]
    argv = ["sweep", "default", *tf, "--grid", "sensor.delay_ms=0,100,200", "--workers", "1"]
    a, b = tmp_path / "a", tmp_path / "b"
    assert main([*argv, "--out", str(a)]) == 0
    assert main([*argv, "--out", str(b)]) == 0
    lines = (b / "sweep.csv").read_text().splitlines(keepends=True)
    (b / "sweep.csv").write_text("".join(lines[:2]))                 # as if cut after case 0
    capsys.readouterr()
    assert main([*argv, "--resume", str(b)]) == 0
    assert "3 of 3 cases: 2 run here, 1 kept from before" in capsys.readouterr().out
    assert (b / "sweep.csv").read_bytes() == (a / "sweep.csv").read_bytes()
    # another grid is not that sweep; a folder with no record has nothing to resume
    assert main(["sweep", "default", *tf, "--grid", "sensor.delay_ms=0,100", "--resume", str(b)]) == 2
    assert "not the cases of that run" in capsys.readouterr().err
    assert main([*argv, "--resume", str(tmp_path)]) == 2
    assert "nothing to resume" in capsys.readouterr().err


# -- where the cases go ---------------------------------------------------------------------------

@pytest.mark.parametrize("address, words", [("localhost:8786", "tcp://HOST:PORT"),
                                            ("tcp://127.0.0.1:9", "no Dask scheduler answers")])
def test_a_bad_scheduler_exits_2_before_anything_is_written(address, words, tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(engine, "CONNECT_TIMEOUT_S", 1.0)
    out = tmp_path / "sweep"
    assert main(["sweep", "default", "--grid", "sensor.delay_ms=0,100", "--scheduler", address,
                 "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and words in err and "Traceback" not in err
    assert not out.exists()


def test_the_environment_names_the_cluster(monkeypatch):
    monkeypatch.setenv("DASK_SCHEDULER_ADDRESS", "tcp://10.0.0.1:8786")
    assert Pool(2).describe() == "Dask cluster tcp://10.0.0.1:8786"
    assert Pool(2, "tcp://10.0.0.2:8786").address == "tcp://10.0.0.2:8786"    # the flag wins
    monkeypatch.delenv("DASK_SCHEDULER_ADDRESS")
    assert Pool(1).describe() == "this process" and Pool(4).describe(3) == "3 local Dask workers"


def _dies_on_2(x):
    if x == 2:
        os._exit(3)                                   # the worker process itself dies (a crash, OOM)
    return x


def test_a_case_that_kills_its_worker_is_reported_and_the_others_kept():
    import dask
    # distributed's defaults into dask's config first: a set() of a "distributed." key made
    # before they are there takes the whole "distributed" section away again on its exit,
    # and a later local cluster in this process then finds no "distributed.comm"
    import distributed  # noqa: F401
    with dask.config.set({"distributed.scheduler.allowed-failures": 0}):    # give up at the first death
        with Pool(2) as p:
            tasks = [2, 0, 1, 3]
            got = dict(p.as_completed(_dies_on_2, tasks, failed=lambda t, exc: f"lost {t}"))
    # the fatal case is reported; with no retries a case queued on the same worker may go with
    # it, reported the same way; the other worker's cases come back with their values
    assert sorted(got) == [0, 1, 2, 3] and got[0] == "lost 2"
    assert all(got[i] in (t, f"lost {t}") for i, t in enumerate(tasks))
    assert sum(got[i] == t for i, t in enumerate(tasks)) >= 2
