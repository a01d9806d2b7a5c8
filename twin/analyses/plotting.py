"""Shared matplotlib plumbing: a headless backend and figures saved atomically."""

from __future__ import annotations

import os
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

__all__ = ["plt", "save_figure"]


def save_figure(fig, path: Path, dpi: int = 120) -> None:
    """Write the figure to a temporary name, rename, close: never a half-written PNG."""
    path = Path(path)
    if fig.get_layout_engine() is None:       # a figure made with its own layout keeps it
        fig.tight_layout()
    tmp = path.with_name(path.stem + ".tmp.png")
    fig.savefig(tmp, dpi=dpi)
    plt.close(fig)
    os.replace(tmp, path)
