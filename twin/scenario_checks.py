"""Cross-key checks of a scenario: keys each valid on their own that contradict one another.

Each check raises :class:`~twin.errors.ScenarioError` with one line naming the keys and the
fix.  Called by :func:`twin.scenario.load_scenario` (and ``Scenario.replace``) once every
key has passed its own type and range check.
"""

from __future__ import annotations

from pathlib import Path

from .errors import ScenarioError
from .toolpath import check_toolpath_file

__all__ = ["check_consistency"]


def check_consistency(s) -> None:
    """Raise ScenarioError where keys that are each valid contradict one another (``s`` a
    :class:`twin.scenario.Scenario`; the part-program and compensation-table paths are made absolute)."""
    if s.trajectory.kind == "file":
        s.trajectory.path = check_toolpath_file(s.trajectory.path)     # made absolute
    c = s.controller
    linear = c.model in ("eq5.1", "eq5.3", "identified-linear") or (
        c.model == "auto" and s.plant.kind == "transfer-function")
    for key, value, neutral in (("model_friction_scale", c.model_friction_scale, 1.0),
                                ("friction_adaptation", c.friction_adaptation, 0.0)):
        if value != neutral and linear:
            raise ScenarioError(f"controller.{key} = {value:g} needs a model with friction, but controller.model = "
                                f"'{c.model}' is linear here: use controller.model = \"identified\" on the MuJoCo "
                                f"plant, or leave it at {neutral:g}")
    if s.sensor.averaging > max(1, s.sensor.interval_cycles):
        raise ScenarioError(f"sensor.averaging = {s.sensor.averaging} frames do not fit in an interval of "
                            f"{s.sensor.interval_cycles} cycles: average at most interval_cycles frames")
    if s.run.warmup_s >= s.run.duration_s:
        raise ScenarioError(f"run.warmup_s = {s.run.warmup_s} must be shorter than run.duration_s = {s.run.duration_s}")
    if s.plant.kind == "transfer-function" and s.sensor.kind == "camera":
        raise ScenarioError("sensor.kind = 'camera' needs plant.kind = 'mujoco' (the transfer-function plant has no table to film)")
    # (fusion ignores the predictors' keys: a Smith scenario runs under fusion with one --set)
    if c.kind == "pi" and (c.path_prediction != "zoh" or c.corrector_gain > 0):
        raise ScenarioError("controller.path_prediction / corrector_gain need controller.kind = 'smith' or 'modified-smith'")
    if c.kind == "fusion" and s.sensor.kind == "encoder":
        raise ScenarioError("controller.kind = 'fusion' learns from vision: set sensor.kind = 'camera' or 'emulated'")
    if c.compensation:
        # a Smith scenario may carry a table for the set-ups that use one (twin compare's
        # encoder-pi+compensation, fusion+compensation); PI on vision would contradict it
        if c.kind == "pi" and s.sensor.kind != "encoder":
            raise ScenarioError(f"controller.compensation applies to the encoder path (controller.kind = 'pi' with "
                                f"sensor.kind = 'encoder') or to controller.kind = 'fusion', not to PI on "
                                f"sensor.kind = '{s.sensor.kind}'")
        if not Path(c.compensation).is_file():
            raise ScenarioError(f"controller.compensation = {c.compensation!r}: file not found (write one with "
                                f"`twin calibrate SCENARIO --out DIR`, then give DIR/compensation.json)")
        c.compensation = str(Path(c.compensation).resolve())     # made absolute: scenario.toml replays anywhere
    t = s.trajectory
    if t.kind != "circle" and (t.direction != "ccw" or t.lead_in_deg != 0.0):
        raise ScenarioError(f"trajectory.direction / lead_in_deg are for trajectory.kind = 'circle' (here '{t.kind}')")
    if s.controller.kind == "smith" and (s.controller.path_prediction != "zoh"):
        raise ScenarioError("controller.kind = 'smith' holds the residual (zoh); use 'modified-smith' for path_prediction")
