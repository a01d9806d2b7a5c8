"""Rendering beside the physics: the camera's frames measured on another core.

A frame captured at control cycle c is not needed before its release, c + delay (50 cycles
at 100 ms), so it can be rendered and measured on another core while the loop runs on.
:class:`FrameWorker` is that other core, holding its own copy of the model, the LCD, the
camera (with its own GL context and a copy of the camera's noise stream), the detector
and the calibration.  The loop sends it the pose of each capture cycle (``qpos``, the tool
velocity for motion blur, what the panel shows, the encoders' estimate for a region of
interest) and takes the results back in capture order, each at the latest at its release
cycle (waiting there if the worker is behind).  The worker runs the same
:class:`~twin.sensing.camera_sensor.CameraSensor` code on the same inputs, so every
measurement is the same to the bit as in the loop (a test compares whole runs).

Two kinds, one protocol (``benchmarks/bench_camera.py`` measures both in the loop).  With
full frames the thread is the faster (the render, which lets go of the GIL, is most of a
frame); with a 192 px region of interest a started process is (the frame's Python then
weighs more against the GIL: 23-32x real time against 14-23x at 10 Hz), but it takes ~1 s
to start, a run's worth of frames, so ``sensor.render_worker = "auto"`` takes the thread:

``"process"``
    a fresh interpreter started on this module (not a ``multiprocessing`` child, which
    would re-import the caller's ``__main__``: a script without a ``__name__`` guard would
    start itself again), over a socket pair.  Nothing is shared: no lock between the
    physics and the render.
``"thread"``
    a thread of this process, given a pickled copy of its set-up (the same copies the
    process gets).  MuJoCo lets go of the GIL in its rendering and OpenCV in its image
    work, so the render runs beside the loop, but every line of Python on either side
    takes the GIL from the other.

Workers are kept between runs (``twin compare`` builds six sensors one after another):
a sensor that is closed or collected hands its worker back, the next one sends it a new
set-up instead of paying the ~1 s start of a process, and every worker ends when the
interpreter exits.
"""

from __future__ import annotations

import atexit
import os
import pickle
import queue
import signal
import socket
import subprocess
import sys
import threading
import time
from multiprocessing.connection import Connection
from pathlib import Path

__all__ = ["FrameWorker", "WORKER_KINDS", "CORES_ENV", "usable_cores", "main"]

#: what a worker runs in
WORKER_KINDS = ("process", "thread")

_IDLE: list["FrameWorker"] = []
_ALL: list["FrameWorker"] = []


#: the cores this process may count on, when it shares the machine's with others it knows of
#: (the engine's local workers, one per core: a worker that also rendered on a thread
#: of its own would only take that core from its neighbour, and pay the GIL's hand-overs)
CORES_ENV = "TWIN_CORES"


def usable_cores() -> int:
    """Cores this process may run on: its affinity, capped by ``$TWIN_CORES`` where set."""
    try:
        cores = len(os.sched_getaffinity(0))
    except (AttributeError, OSError):  # pragma: no cover - not Linux
        cores = os.cpu_count() or 1
    share = os.environ.get(CORES_ENV, "").strip()
    return max(1, min(cores, int(share))) if share.isdigit() else cores


class _Process:
    """A worker interpreter and our end of its socket."""

    def __init__(self):
        ours, theirs = socket.socketpair()
        # twin importable in the child as it is here, installed or not
        root = str(Path(__file__).resolve().parents[2])
        env = dict(os.environ, PYTHONPATH=os.pathsep.join([root, os.environ.get("PYTHONPATH", "")]).rstrip(os.pathsep))
        self._proc = subprocess.Popen(
            [sys.executable, "-c", f"from twin.sensing.frame_worker import main; main({theirs.fileno()})"],
            pass_fds=(theirs.fileno(),), env=env, stdin=subprocess.DEVNULL)
        theirs.close()
        self.conn = Connection(ours.detach())

    def alive(self) -> bool:
        return self._proc.poll() is None

    def exit_code(self):
        return self._proc.poll()

    def end(self) -> None:
        try:
            self._proc.wait(timeout=5)
        except subprocess.TimeoutExpired:
            self._proc.terminate()          # this worker's own process, by handle
            self._proc.wait(timeout=5)


class _QueueEnd:
    """One end of a pair of queues, used as a Connection is (send, recv, poll, close)."""

    def __init__(self, inbox: queue.SimpleQueue, outbox: queue.SimpleQueue, copy_setups: bool = False):
        self._in, self._out, self._copy = inbox, outbox, copy_setups
        self.closed = False

    def send(self, msg) -> None:
        if self.closed:
            raise OSError("closed")
        self._out.put(msg)

    def recv(self):
        msg = self._in.get()
        if msg is None:
            raise EOFError
        if self._copy and msg[0] == "setup":
            # the thread gets the copies a process would: its own model, noise stream, ...
            msg = pickle.loads(pickle.dumps(msg))
        return msg

    def poll(self) -> bool:
        return not self._in.empty()

    def close(self) -> None:
        if not self.closed:
            self.closed = True
            self._out.put(None)


class _Thread:
    """A worker thread and our end of its queues."""

    def __init__(self):
        to_worker, from_worker = queue.SimpleQueue(), queue.SimpleQueue()
        self.conn = _QueueEnd(from_worker, to_worker)
        self._thread = threading.Thread(target=_serve, args=(_QueueEnd(to_worker, from_worker, copy_setups=True),),
                                        name="twin-frame-worker", daemon=True)
        self._thread.start()

    def alive(self) -> bool:
        return self._thread.is_alive()

    def exit_code(self):
        return None

    def end(self) -> None:
        self._thread.join(timeout=5)


class FrameWorker:
    """One process or thread measuring camera frames; use :meth:`acquire`, not the constructor.

    Attributes
    ----------
    kind : {"process", "thread"}
    wait_s : float
        Time the caller spent blocked on results (the loop waiting for the render).
    """

    def __init__(self, kind: str = "process"):
        if kind not in WORKER_KINDS:
            raise ValueError(f"frame worker kind {kind!r}: allowed {', '.join(WORKER_KINDS)}")
        self.kind = kind
        self._handle = _Process() if kind == "process" else _Thread()
        self._conn = self._handle.conn
        self._owner = os.getpid()          # a forked child inherits the list, not the worker
        self._ready = False
        self.in_flight = 0
        self.wait_s = 0.0
        _ALL.append(self)

    @classmethod
    def acquire(cls, setup: dict, kind: str = "process") -> "FrameWorker":
        """An idle worker of ``kind`` (or a new one) given a new sensor to run:
        ``setup["build"](setup)`` makes it in the worker (see :func:`_serve`)."""
        mine = [w for w in _IDLE if w._owner == os.getpid() and w.kind == kind]
        worker = mine[-1] if mine else cls(kind)
        if mine:
            _IDLE.remove(worker)
        worker._ready = False
        worker.wait_s = 0.0
        worker._conn.send(("setup", setup))
        return worker

    def release(self) -> None:
        """Hand the worker back for the next sensor (results still in flight are dropped)."""
        try:
            self.discard()
        except Exception:  # noqa: BLE001 - a worker that failed is not reused
            self.close()
            return
        if self.alive and self not in _IDLE:
            _IDLE.append(self)

    # -- the protocol ------------------------------------------------------------------
    def _take(self):
        t0 = time.perf_counter()
        try:
            msg = self._conn.recv()
        except (EOFError, OSError):
            raise RuntimeError(f"the camera's render {self.kind} ended (exit code {self._handle.exit_code()})") from None
        finally:
            self.wait_s += time.perf_counter() - t0
        if msg[0] == "error":
            raise msg[1]
        return msg

    def wait_ready(self) -> None:
        """Block until the worker has built its sensor (a fresh process: ~1 s).

        A set-up that failed raises its error here and ends the worker (it has no sensor).
        """
        while not self._ready:
            try:
                self._ready = self._take()[0] == "ready"
            except Exception:
                self.close()
                raise

    def send(self, *msg) -> None:
        self._conn.send(msg)

    def submit(self, job: tuple) -> None:
        """Measure one frame: ``job`` as the worker's ``measure_job`` takes it."""
        self._conn.send(("frame", job))
        self.in_flight += 1

    def result(self):
        """The next frame's result, in submission order (blocks until it is there)."""
        self.wait_ready()
        self.in_flight -= 1                # this frame's answer is taken, a result or an error
        return self._take()[1]

    def has_result(self) -> bool:
        """True when :meth:`result` would not block."""
        return self.in_flight > 0 and self._ready and self._conn.poll()

    def discard(self) -> None:
        """Drop every result still in flight (a run stopped early)."""
        self.wait_ready()
        while self.in_flight:
            try:
                self.result()
            except RuntimeError:
                raise                 # the process is gone
            except Exception:  # noqa: BLE001 - the frame's own error: the run that wanted it is gone
                pass

    def close(self) -> None:
        """End the process."""
        if self in _IDLE:
            _IDLE.remove(self)
        if self in _ALL:
            _ALL.remove(self)
        if self._conn.closed:
            return
        try:
            self._conn.send(("close",))
        except (OSError, ValueError):
            pass
        self._handle.end()
        self._conn.close()

    @property
    def alive(self) -> bool:
        return self._handle.alive()


@atexit.register
def _close_all() -> None:
    for w in list(_ALL):
        if w._owner == os.getpid():
            w.close()


def main(fd: int) -> None:  # pragma: no cover - runs in the worker process
    """The worker process: serve the socket ``fd`` until told to close or the loop goes."""
    _serve(Connection(fd))


def _serve(conn) -> None:
    """The worker's loop (a process's main, or a thread): set-up, reset, frame, close messages, answered in order.

    A set-up names its own builder (``setup["build"]``, a top-level function that pickle
    sends by name), so this module knows nothing of what is measured: the builder returns
    an object with ``reset()``, ``measure_job(job)`` and ``close()``.
    """
    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGINT, signal.SIG_IGN)  # the loop decides what a Ctrl-C stops
    meter = None
    try:
        while True:
            try:
                msg = conn.recv()
            except (EOFError, OSError):
                break
            kind = msg[0]
            if kind == "close":
                break
            try:
                if kind == "setup":
                    if meter is not None:
                        meter.close()
                    meter = None
                    meter = msg[1]["build"](msg[1])
                    conn.send(("ready",))
                elif kind == "reset":
                    meter.reset()
                elif kind == "frame":
                    conn.send(("frame", meter.measure_job(msg[1])))
            except Exception as exc:  # noqa: BLE001 - handed to the loop, which raises it
                conn.send(("error", exc))
    finally:
        if meter is not None:
            meter.close()
        conn.close()
