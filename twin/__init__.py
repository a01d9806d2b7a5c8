"""twin: a physics-based digital twin of a Direct Position Sensing XY table.

The Python API, in one place::

    >>> import twin
    >>> s = twin.load_scenario("default", ["run.duration_s=0.5", "run.warmup_s=0.1"])
    >>> r = twin.simulate(s)                 # the time series of one run, SI units
    >>> m = twin.compute_metrics(r)          # what metrics.json holds
    >>> m["sensor"], m["rms_planar_error_um"] > 0
    ('encoder', True)
    >>> twin.run("default", run={"duration_s": 0.5, "warmup_s": 0.1}).metrics["plant"]   # all in one call
    'mujoco'

The package is built in floors; a floor imports only the floors below it
(``docs/architecture.md``):

- shared leaves: :mod:`twin.errors`, :mod:`twin.paths`, :mod:`twin.progress`,
  :mod:`twin.lti`, :mod:`twin.scenario`, :mod:`twin.trajectories`
- components: :mod:`twin.machine` (the MuJoCo table), :mod:`twin.plants`,
  :mod:`twin.sensing` (display, camera, vision), :mod:`twin.control` (PI, Smith family)
- :mod:`twin.sim`: assembly, the loop, metrics, recording
- :mod:`twin.analyses`: one module per command
- :mod:`twin.cli`: the ``twin`` command line

The names below are imported on first use, so ``import twin`` stays cheap.
"""

__version__ = "0.1.0"

__all__ = [
    "run",
    "load_scenario",
    "simulate",
    "compute_metrics",
    "Scenario",
    "RunResult",
    "TwinError",
    "UsageError",
    "ScenarioError",
    "BackendError",
    "__version__",
]


def __getattr__(name: str):
    # PEP 562: the API's heavy modules (MuJoCo, OpenCV) load when a name is first used
    if name == "run":
        from .sim.run import run
        return run
    if name == "simulate":
        from .sim.loop import simulate
        return simulate
    if name == "compute_metrics":
        from .sim.metrics import compute_metrics
        return compute_metrics
    if name == "RunResult":
        from .sim.result import RunResult
        return RunResult
    if name in ("load_scenario", "Scenario"):
        from . import scenario
        return getattr(scenario, name)
    if name in ("TwinError", "UsageError", "ScenarioError", "BackendError"):
        from . import errors
        return getattr(errors, name)
    raise AttributeError(f"module 'twin' has no attribute {name!r}")


def __dir__():
    return sorted(__all__)
