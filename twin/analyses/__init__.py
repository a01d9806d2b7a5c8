"""The analyses: one module (or small package) per ``twin`` command, each built on runs.

compare, reproduce, identify, lubrication, bode, aliasing, sweep, montecarlo, stability, tradeoff,
drift, accuracy (``python -m twin.analyses.accuracy``); :mod:`~twin.analyses.engine` runs
their cases in parallel and :mod:`~twin.analyses.plotting` is their matplotlib plumbing.

A command module provides ``add_arguments(parser, scenario_args)`` and
``run_command(args)``; :mod:`twin.cli` dispatches to it.  Analyses may use one another;
nothing below this floor imports them.
"""
