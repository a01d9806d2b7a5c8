"""A run: where the machine, the sensing and the control meet, and what comes out of it.

- :mod:`~twin.sim.assembly`        scenario -> parts (plant, sensor, controller, reference): the only
                                   module that knows every kind
- :mod:`~twin.sim.identification`  the drive's ARX fit, the Smith model a run needs (cached)
- :mod:`~twin.sim.loop`            :func:`simulate`, the one control loop
- :mod:`~twin.sim.result`          :class:`RunResult`, what a run produced
- :mod:`~twin.sim.metrics`         ``metrics.json`` and the time-series files
- :mod:`~twin.sim.recording`       the rerun recording
- :mod:`~twin.sim.checks`          warnings a command gives before it runs (aliasing)
- :mod:`~twin.sim.run`             :func:`run`, the Python API of ``twin run``

Imports every floor below it, never an analysis.
"""
