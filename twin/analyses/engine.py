"""The task engine of the multi-run commands: tasks over worker processes, results as they finish.

``twin sweep`` and ``twin bode`` hand it their cases; a task is ``fn(task)`` with a
top-level (picklable) ``fn``.  Workers are *spawned* (not forked), so each starts with its
own MuJoCo and GL state.
"""

from __future__ import annotations

from concurrent.futures import ProcessPoolExecutor, as_completed

__all__ = ["Pool"]


class Pool:
    """Tasks over ``workers`` spawned processes (in this process when 1), results as they finish.

    Leaving the ``with`` block on an exception (Ctrl-C) ends the pool's own workers at
    once instead of letting them finish the tasks they had queued.
    """

    def __init__(self, workers: int):
        self.workers = int(workers)
        self._ex = None

    def __enter__(self):
        return self

    def map_unordered(self, fn, tasks):
        tasks = list(tasks)
        if self.workers <= 1 or len(tasks) <= 1:
            for t in tasks:
                yield fn(t)
            return
        import multiprocessing  # noqa: PLC0415
        self._ex = ProcessPoolExecutor(max_workers=min(self.workers, len(tasks)),
                                       mp_context=multiprocessing.get_context("spawn"))
        for fut in as_completed([self._ex.submit(fn, t) for t in tasks]):
            yield fut.result()

    def __exit__(self, exc_type, exc, tb):
        ex, self._ex = self._ex, None
        if ex is None:
            return False
        if exc_type is None:
            ex.shutdown(wait=True)
            return False
        procs = list((getattr(ex, "_processes", None) or {}).values())
        ex.shutdown(wait=False, cancel_futures=True)
        for p in procs:             # this pool's own workers, by handle
            if p.is_alive():
                p.terminate()
        for p in procs:
            p.join(timeout=5)
        return False
