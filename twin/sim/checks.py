"""Checks a command runs on a scenario before it runs it.

The aliasing warning (dissertation p.115-116): a vision sensor capturing one frame every
P control cycles samples the tool at fs = 1 / (P T); a reference component above fs / 2
cannot be resolved and appears as a false lower frequency.  ``twin aliasing``
(:mod:`twin.analyses.aliasing`) demonstrates it; every command warns about it here.

Examples
--------
>>> from twin.scenario import load_scenario
>>> s = load_scenario("default", ['sensor.kind="emulated"', "sensor.interval_cycles=50",
...                               "trajectory.frequency_hz=7"])
>>> vision_nyquist_hz(s)
5.0
>>> aliasing_message(s).split(":")[0]
'the reference contains 7 Hz, above the vision Nyquist frequency 5 Hz (one frame every 50 cycles)'
"""

from __future__ import annotations

import sys

from ..trajectories import make_trajectory

__all__ = ["vision_sample_rate_hz", "vision_nyquist_hz", "aliasing_message", "warn_aliasing", "warn_program_longer",
           "delay_rounding_message", "warn_delay_rounding"]


def vision_sample_rate_hz(s) -> float | None:
    """Captures per second of the scenario's vision sensor (None for the encoder)."""
    if s.sensor.kind == "encoder":
        return None
    return 1.0 / (s.interval * s.control_period_s)


def vision_nyquist_hz(s) -> float | None:
    fs = vision_sample_rate_hz(s)
    return None if fs is None else 0.5 * fs


def aliasing_message(s) -> str | None:
    """The start-up warning for scenario ``s``, or None when its reference is resolvable."""
    nyquist = vision_nyquist_hz(s)
    if nyquist is None:
        return None
    f = make_trajectory(s.trajectory, seed=s.run.seed).highest_frequency_hz
    if f > nyquist:
        what = " (99 % of its velocity's energy)" if s.trajectory.kind == "file" else ""
        return (f"the reference contains {f:g} Hz{what}, above the vision Nyquist frequency "
                f"{nyquist:g} Hz (one frame every {s.interval} cycles): expect aliasing")
    return None


def warn_aliasing(s, stream=None) -> bool:
    """Print the aliasing warning (``twin: warning: ...``) on stderr; True if it warned."""
    msg = aliasing_message(s)
    if msg:
        print(f"twin: warning: {msg}", file=stream or sys.stderr)
    return msg is not None


def warn_program_longer(s, stream=None) -> bool:
    """Warn when a part program (``trajectory.kind = "file"``) runs past ``run.duration_s``."""
    if s.trajectory.kind != "file":
        return False
    end = make_trajectory(s.trajectory, seed=s.run.seed).end_s or 0.0
    if end <= s.run.duration_s:
        return False
    print(f"twin: warning: the program takes {end:.1f} s and the run ends at {s.run.duration_s:g} s: set "
          f"run.duration_s = {end + 1:.0f} to run all of it", file=stream or sys.stderr)
    return True


def delay_rounding_message(s) -> str | None:
    """The warning for a delay that is not a whole number of control cycles (None if it is).

    The loop releases measurements at control cycles, so a delay is applied rounded to
    whole cycles; ``metrics.json`` reports the applied ``delay_ms`` beside the
    ``requested_delay_ms``.
    """
    if s.sensor.kind == "encoder":
        return None
    applied = s.delay_cycles * s.control_period_s * 1e3
    if abs(applied - s.sensor.delay_ms) <= 1e-9 * max(1.0, s.sensor.delay_ms):
        return None
    return (f"sensor.delay_ms = {s.sensor.delay_ms:g} is applied as {applied:g} ms (whole control cycles of "
            f"{s.control_period_s * 1e3:g} ms)")


def warn_delay_rounding(s, stream=None) -> bool:
    """Print the delay-rounding warning on stderr; True if it warned."""
    msg = delay_rounding_message(s)
    if msg:
        print(f"twin: warning: {msg}", file=stream or sys.stderr)
    return msg is not None
