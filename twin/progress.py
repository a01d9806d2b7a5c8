"""One progress display for every long command, on stderr: a bar on a terminal, lines elsewhere.

On a terminal it is a tqdm bar that vanishes when done.  Where stderr is not a terminal
(a log, CI, a notebook) it prints one line at about every 10 % and at the end, once the
task has taken a second (a shorter one needs no progress)::

    twin: [3/6] smith: 40 % (4800/12000 cycle, 9.1 s)

``TWIN_PROGRESS`` chooses: ``bar``, ``lines``, ``off`` (unset: a bar on a terminal, lines
otherwise).

Examples
--------
>>> import io
>>> out = io.StringIO()
>>> bar = progress_bar(5, "sweep", "case", stream=out, style="lines", quiet_s=0.0)
>>> for _ in range(5):
...     bar.update()
>>> bar.close()
>>> [line.split(" (")[0] for line in out.getvalue().splitlines()]
['twin: sweep: 20 %', 'twin: sweep: 40 %', 'twin: sweep: 60 %', 'twin: sweep: 80 %', 'twin: sweep: 100 %']
"""

from __future__ import annotations

import os
import sys
import time

__all__ = ["progress_bar", "cycle_progress", "progress_style"]

_STYLES = ("bar", "lines", "off")


def progress_style(stream=None) -> str:
    """``bar``, ``lines`` or ``off``: ``$TWIN_PROGRESS``, else a bar on a terminal and lines otherwise."""
    chosen = os.environ.get("TWIN_PROGRESS", "").strip().lower()
    if chosen in _STYLES:
        return chosen
    stream = stream or sys.stderr
    return "bar" if getattr(stream, "isatty", lambda: False)() else "lines"


class _Lines:
    """What a bar reports, as a line at each ``step`` of the total (tqdm's update/close/n)."""

    def __init__(self, total: int, desc: str, unit: str, stream, step: float = 0.1, quiet_s: float = 1.0):
        self.total, self.desc, self.unit, self.n = int(total), desc, unit, 0
        self._stream = stream
        self._quiet_s = quiet_s
        self._step = step
        self._next = step
        self._t0 = time.monotonic()
        self._closed = False

    def update(self, k: int = 1) -> None:
        self.n += k
        if self.total <= 0:
            return
        done = self.n / self.total
        if done + 1e-12 >= self._next:
            # one line for the highest step passed, however many this update crossed
            while self._next <= done + 1e-12:
                self._next += self._step
            if time.monotonic() - self._t0 >= self._quiet_s:
                self._emit(min(done, 1.0))

    def _emit(self, fraction: float) -> None:
        print(f"twin: {self.desc}: {100 * fraction:.0f} % ({self.n}/{self.total} {self.unit}, "
              f"{time.monotonic() - self._t0:.1f} s)", file=self._stream, flush=True)

    def close(self) -> None:
        if not self._closed and 0 < self.n < self.total and time.monotonic() - self._t0 >= self._quiet_s:
            self._emit(self.n / self.total)       # where it stopped (interrupted)
        self._closed = True

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False


class _Off(_Lines):
    def _emit(self, fraction: float) -> None:
        pass


def progress_bar(total: int, desc: str, unit: str = "case", *, stream=None, style: str | None = None,
                 quiet_s: float = 1.0, **kwargs):
    """A progress display of ``total`` steps (``update(k)``, ``close()``, ``n``), see the module doc.

    ``quiet_s``: lines only once the task has run this long.  ``kwargs`` go to tqdm when it is a bar.
    """
    stream = stream or sys.stderr
    style = style or progress_style(stream)
    if style == "bar":
        from tqdm import tqdm  # noqa: PLC0415 - only long commands pay for the import
        options = dict(file=stream, leave=False, mininterval=0.5)
        options.update(kwargs)
        return tqdm(total=total, desc=desc, unit=unit, **options)
    return (_Lines if style == "lines" else _Off)(total, desc, unit, stream, quiet_s=quiet_s)


def cycle_progress(desc: str, total: int):
    """A ``progress(done, n)`` callback for :func:`twin.sim.loop.simulate`, drawn as a bar."""
    bar = progress_bar(total, desc, "cycle", unit_scale=True)

    def update(done, n):
        bar.update(done - bar.n)
        if done >= n:
            bar.close()
    return update
