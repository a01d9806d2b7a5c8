"""A real Dask cluster on the loopback: `dask scheduler` and two `dask worker` processes.

The sweep and the study sent there give the same CSV as run locally, a rendered-camera
case runs on a worker, and the cluster is shut down afterwards whatever the test did
(each process is started in its own session and ended by its group id).
"""

import contextlib
import csv
import json
import os
import signal
import subprocess
import sys
import time

import psutil
import pytest

from twin.cli import main

TF = ["--set", "plant.kind=transfer-function", "--set", "sensor.kind=emulated", "--set", "sensor.noise_um=0.5",
      "--set", "sensor.interval_cycles=50", "--set", "run.duration_s=2.5", "--set", "run.warmup_s=0.5"]


def _dask():
    exe = os.path.join(os.path.dirname(sys.executable), "dask")
    return [exe] if os.path.exists(exe) else [sys.executable, "-m", "dask"]


def _end(procs) -> None:
    """SIGTERM each process group we started, then SIGKILL whatever is left of it."""
    members = []
    for p in procs:
        with contextlib.suppress(psutil.NoSuchProcess):
            members += [psutil.Process(p.pid), *psutil.Process(p.pid).children(recursive=True)]
        with contextlib.suppress(ProcessLookupError):
            os.killpg(p.pid, signal.SIGTERM)
    _, alive = psutil.wait_procs(members, timeout=15)
    for p in procs:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(p.pid, signal.SIGKILL)
    psutil.wait_procs(alive, timeout=5)
    for p in procs:
        with contextlib.suppress(subprocess.TimeoutExpired):
            p.wait(timeout=5)
    assert not [m.pid for m in members if m.is_running() and m.status() != psutil.STATUS_ZOMBIE]


def _scheduler_address(sched_file, deadline: float) -> str:
    """The address in a scheduler file, once the scheduler has written it whole (the file
    appears before its text: read at once it was empty, one run in a few hundred)."""
    while True:
        try:
            return json.loads(sched_file.read_text())["address"]
        except (FileNotFoundError, json.JSONDecodeError, KeyError):
            if time.monotonic() > deadline:
                raise
            time.sleep(0.1)


@contextlib.contextmanager
def loopback_cluster(tmp_path, n_workers=2):
    """``tcp://127.0.0.1:PORT`` of a scheduler with ``n_workers`` single-threaded workers."""
    from distributed import Client
    env = {**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}   # TWIN_CACHE: the test's cache
    sched_file = tmp_path / "scheduler.json"
    procs = []
    logs = tmp_path / "cluster-logs"
    logs.mkdir()

    def start(name, args):
        log = open(logs / f"{name}.log", "w")
        procs.append(subprocess.Popen([*_dask(), *args], env=env, stdout=log, stderr=subprocess.STDOUT,
                                      stdin=subprocess.DEVNULL, start_new_session=True, cwd=tmp_path))
    try:
        # an idle scheduler goes away by itself, and its workers after it, should this process die
        start("scheduler", ["scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard",
                            "--scheduler-file", str(sched_file), "--idle-timeout", "300s"])
        address = _scheduler_address(sched_file, time.monotonic() + 60)
        for i in range(n_workers):
            start(f"worker{i}", ["worker", address, "--nthreads", "1", "--nworkers", "1", "--no-dashboard",
                                 "--name", f"w{i}", "--death-timeout", "60s",
                                 "--local-directory", str(tmp_path / f"w{i}")])
        with Client(address, timeout=30, set_as_default=False) as c:
            c.wait_for_workers(n_workers, timeout=90)
        yield address
    finally:
        _end(procs)


def _pids_of(address):
    from distributed import Client
    with Client(address, timeout=30, set_as_default=False) as c:
        return set(c.run(os.getpid).values())


def test_sweep_and_study_on_a_cluster_equal_the_local_ones(tmp_path, capsys):
    grid = ["--grid", "sensor.delay_ms=0,100,200", "--grid", "controller.kind=smith,modified-smith"]
    study = ["--samples", "4", "--vary", "sensor.delay_ms=uniform(0,250)", "--vary",
             "controller.kc=uniform(5,15)", "--controllers", "encoder-pi,smith+corrector"]
    assert main(["sweep", "default", *TF, *grid, "--workers", "1", "--out", str(tmp_path / "sweep-local")]) == 0
    assert main(["montecarlo", "default", *TF, *study, "--workers", "1", "--out", str(tmp_path / "mc-local")]) == 0
    with loopback_cluster(tmp_path) as address:
        workers = _pids_of(address)
        assert len(workers) == 2
        capsys.readouterr()
        assert main(["sweep", "default", *TF, *grid, "--scheduler", address,
                     "--out", str(tmp_path / "sweep-cluster")]) == 0
        assert f"on Dask cluster {address}" in capsys.readouterr().err
        assert main(["montecarlo", "default", *TF, *study, "--scheduler", address,
                     "--out", str(tmp_path / "mc-cluster")]) == 0
    assert not [p for p in workers if psutil.pid_exists(p) and psutil.Process(p).status() != psutil.STATUS_ZOMBIE]
    for a, b in (("sweep-local/sweep.csv", "sweep-cluster/sweep.csv"),
                 ("mc-local/montecarlo.csv", "mc-cluster/montecarlo.csv")):
        assert (tmp_path / a).read_bytes() == (tmp_path / b).read_bytes(), b
    assert json.loads((tmp_path / "mc-cluster/montecarlo.json").read_text())["engine"].startswith("Dask cluster")


@pytest.mark.rendering
def test_a_rendered_camera_case_runs_on_a_worker(tmp_path):
    cam = ["--set", "sensor.kind=camera", "--set", "sensor.interval_cycles=50", "--set", "sensor.delay_ms=100",
           "--set", "controller.kind=smith", "--set", "run.duration_s=0.6", "--set", "run.warmup_s=0.2"]
    grid = ["--grid", "trajectory.amplitude_mm=0.5,1.0"]
    assert main(["sweep", "default", *cam, *grid, "--workers", "1", "--out", str(tmp_path / "local")]) == 0
    with loopback_cluster(tmp_path, n_workers=1) as address:
        assert main(["sweep", "default", *cam, *grid, "--scheduler", address, "--out", str(tmp_path / "far")]) == 0
    assert (tmp_path / "far/sweep.csv").read_bytes() == (tmp_path / "local/sweep.csv").read_bytes()
    rows = list(csv.DictReader((tmp_path / "far/sweep.csv").open()))
    assert all(r["sensor"] == "camera" and int(r["vision_frames"]) >= 5 and not r["error"] for r in rows)
    assert all(0 < float(r["vision_rms_measurement_error_um"]) < 20 for r in rows)   # measured in the images


def test_a_test_that_fails_inside_leaves_no_cluster_running(tmp_path):
    held = []
    with pytest.raises(RuntimeError, match="the test failed"):
        with loopback_cluster(tmp_path, n_workers=1) as address:
            held += [psutil.Process(p) for p in _pids_of(address)]
            raise RuntimeError("the test failed")
    # the worker processes that ran the cases (the scheduler and the `dask worker` parents: checked in _end)
    assert held and not [p for p in held if p.is_running() and p.status() != psutil.STATUS_ZOMBIE]
