"""One progress bar for every long command: on stderr, only when it is a terminal."""

from __future__ import annotations

import sys

__all__ = ["progress_bar", "cycle_progress"]


def progress_bar(total: int, desc: str, unit: str = "case", **kwargs):
    """A tqdm bar that vanishes when done and stays silent in logs and CI (not a tty)."""
    from tqdm import tqdm  # noqa: PLC0415 - only long commands pay for the import
    options = dict(file=sys.stderr, leave=False, disable=None, mininterval=0.5)
    options.update(kwargs)
    return tqdm(total=total, desc=desc, unit=unit, **options)


def cycle_progress(desc: str, total: int):
    """A ``progress(done, n)`` callback for :func:`twin.sim.loop.simulate`, drawn as a bar."""
    bar = progress_bar(total, desc, "cycle", unit_scale=True)

    def update(done, n):
        bar.update(done - bar.n)
        if done >= n:
            bar.close()
    return update
