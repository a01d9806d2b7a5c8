"""The analyses' matplotlib plumbing: :mod:`twin.sim.plotting` (a run's plot needs it too)."""

from __future__ import annotations

from ..sim.plotting import plt, save_figure

__all__ = ["plt", "save_figure"]
