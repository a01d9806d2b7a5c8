"""One run, from a scenario's name to its result, metrics and files: the Python API.

:func:`run` is what ``twin run`` does, for a notebook or a script::

    >>> import twin
    >>> r = twin.run("default", run={"duration_s": 0.5, "warmup_s": 0.1},
    ...              sensor={"kind": "emulated", "delay_ms": 100, "interval_cycles": 50})
    >>> r.metrics["sensor"], r.n
    ('emulated', 250)
    >>> r.true_m.shape                       # every control cycle, metres
    (250, 2)
"""

from __future__ import annotations

from pathlib import Path

from ..scenario import Scenario, load_scenario
from .checks import warn_aliasing, warn_delay_rounding
from .loop import simulate
from .metrics import compute_metrics, write_outputs
from .result import RunResult

__all__ = ["run"]


def run(scenario: str | Path | Scenario = "default", *, set: list[str] | tuple = (), out: Path | str | None = None,
        rerun: Path | str | None = None, progress=None, warn: bool = True, **sections: dict) -> RunResult:
    """Run a scenario headless; the result carries its metrics (``result.metrics``).

    Parameters
    ----------
    scenario : str, Path or Scenario
        A name from ``twin list``, a ``.toml`` path, or a loaded scenario.
    set : list of str
        ``--set`` style overrides, ``["sensor.delay_ms=100"]``.
    out : path, optional
        Write ``metrics.json``, ``timeseries.csv`` (and ``measurements.csv``) there.
    rerun : path, optional
        Also write a rerun recording.
    progress : callable, optional
        ``progress(k_done, n_total)``, as :func:`twin.sim.loop.simulate` takes it.
    warn : bool
        Print the start-up warnings (aliasing) on stderr.
    **sections : dict
        Keys per section, ``sensor={"delay_ms": 200}``; validated like the TOML file.

    Returns
    -------
    RunResult
        Time series in SI units, with ``metrics`` (the ``metrics.json`` dict) filled in.

    Raises
    ------
    twin.errors.ScenarioError
        An unknown scenario, section or key, or a value of the wrong type or range.
    twin.errors.UsageError
        A reference that leaves the soft travel limits or the LCD (:mod:`twin.sim.safety`),
        refused before anything runs or is written.
    """
    s = scenario if isinstance(scenario, Scenario) else load_scenario(str(scenario), list(set))
    if isinstance(scenario, Scenario) and set:
        s = load_scenario_overrides(s, set)
    if sections:
        s = s.replace(**sections)
    if warn:
        warn_aliasing(s)
        warn_delay_rounding(s)
    result = simulate(s, progress=progress)
    result.metrics = compute_metrics(result)
    if out is not None:
        write_outputs(result, Path(out), result.metrics)
    if rerun is not None:
        from .recording import write_recording  # noqa: PLC0415 - rerun only when asked for
        write_recording(result, Path(rerun), **recording_extras(result))
    return result


def load_scenario_overrides(s: Scenario, overrides) -> Scenario:
    """``--set`` style overrides applied to a loaded scenario."""
    from ..scenario import parse_override  # noqa: PLC0415
    sections: dict = {}
    for text in overrides:
        section, key, value = parse_override(text)
        sections.setdefault(section, {})[key] = value
    return s.replace(**sections)


def recording_extras(result: RunResult) -> dict:
    """What a recording takes beyond the result: the camera frames, when the run kept them."""
    sensor = getattr(result, "sensor", None)
    frames = getattr(sensor, "frames_for_recording", None)
    return {"camera_frames": frames} if frames else {}
