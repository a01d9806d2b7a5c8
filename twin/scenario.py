"""Typed scenarios: TOML loading, ``--set`` overrides and validation.

This is the only place scenario keys are parsed.  Each section is a dataclass whose
fields carry their allowed range or choices in ``metadata``; :func:`load_scenario` checks
every key against them and raises :class:`~twin.errors.ScenarioError` with a one-line
message naming the key and what is allowed.

Units are in the key names (mm, um, ms, s, Hz, V); everything downstream converts to SI
through the properties of :class:`Scenario`.

Examples
--------
>>> s = load_scenario("default", overrides=["sensor.delay_ms=100"])
>>> s.sensor.delay_ms
100.0
>>> s.control_period_s
0.002
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from .errors import ScenarioError

__all__ = [
    "Scenario",
    "RunConfig",
    "TrajectoryConfig",
    "MachineConfig",
    "SensorConfig",
    "ControllerConfig",
    "PlantConfig",
    "SCENARIO_DIR",
    "load_scenario",
    "list_scenarios",
    "resolve_scenario_path",
    "parse_override",
]

SCENARIO_DIR = Path(__file__).resolve().parents[1] / "scenarios"

FRICTION_PRESETS = ("dry", "light", "medium", "heavy")
PATH_PREDICTIONS = ("zoh", "foh", "soh", "toh", "interp1", "interp2", "interp3")


def _f(default, lo=None, hi=None, doc=""):
    return field(default=default, metadata={"range": (lo, hi), "doc": doc})


def _c(default, choices, doc=""):
    return field(default=default, metadata={"choices": tuple(choices), "doc": doc})


@dataclass
class RunConfig:
    duration_s: float = _f(10.0, 0.01, 3600.0, "simulated time")
    control_rate_hz: float = _f(500.0, 50.0, 5000.0, "motion control loop rate")
    seed: int = _f(0, 0, 2**32 - 1, "seed of every random stream in the run")
    warmup_s: float = _f(1.0, 0.0, 3600.0, "start-up excluded from the RMS metrics")
    summary: str = field(default="", metadata={"doc": "one line shown by `twin list`"})


@dataclass
class TrajectoryConfig:
    kind: str = _c("sine", ("sine", "circle", "ramp", "random", "hold"))
    amplitude_mm: float = _f(1.0, 0.0, 50.0, "sine/ramp/random amplitude (half peak-to-peak)")
    frequency_hz: float = _f(0.2, 0.0, 50.0, "sine/ramp frequency, circle revolutions per second")
    radius_mm: float = _f(10.0, 0.0, 50.0, "circle radius")
    axis: str = _c("x", ("x", "y", "xy"), "axis a 1-D trajectory moves along")
    center_mm: list = field(default_factory=lambda: [0.0, 0.0],
                            metadata={"length": 2, "range": (-50.0, 50.0), "doc": "centre [x, y]"})
    bandwidth_hz: float = _f(0.5, 0.01, 50.0, "random: highest frequency present")
    corner_s: float = _f(0.1, 0.0, 10.0, "ramp: rounding of the reversals")


@dataclass
class MachineConfig:
    squareness_urad: float = _f(0.0, -20000.0, 20000.0, "Y guideway tilt towards -X (Sxy)")
    lead_error_um: float = _f(0.0, -2000.0, 2000.0, "cumulative lead error over the travel")
    periodic_lead_error_um: float = _f(0.0, 0.0, 100.0, "once-per-revolution lead error, amplitude (screw wobble)")
    straightness_um: float = _f(0.0, -2000.0, 2000.0, "guideway bow over the travel (both axes)")
    backlash_um: float = _f(0.0, 0.0, 2000.0, "screw/nut play, full width")
    thermal_growth_ppm: float = _f(0.0, -1000.0, 1000.0, "screw growth at the start")
    thermal_ramp_ppm_per_s: float = _f(0.0, -100.0, 100.0, "screw growth rate during the run")
    friction: str = _c("light", FRICTION_PRESETS, "lubrication state (App. F)")
    coulomb_friction_v: float = _f(-1.0, -1.0, 10.0, "screw/nut sliding friction as the motor voltage that "
                                   "balances it (-1: the lubrication preset's; a measured or fitted drive)")
    stiction_ratio: float = _f(1.0, 1.0, 20.0, "screw/nut breakaway friction over sliding friction (Stribeck)")
    stribeck_velocity_mm_s: float = _f(0.1, 0.001, 100.0, "velocity over which breakaway decays to sliding friction")
    friction_ripple_pct: float = _f(0.0, 0.0, 90.0, "screw/nut friction variation along the screw, +- percent")
    friction_ripple_period_mm: float = _f(2.0, 0.1, 1000.0, "its period along the screw (2 mm: once per revolution)")
    friction_schedule: list = field(default_factory=list, metadata={
        "doc": "[[t_s, preset], ...]: lubrication changes during the run"})
    drive_offset_v: float = _f(0.0, -2.0, 2.0, "amplifier offset voltage (both axes)")
    actuation_delay_ms: float = _f(0.0, 0.0, 50.0, "drive latency: from the controller's output to the motor "
                                   "voltage (I/O scan, amplifier), beyond the physics' own")
    travel_mm: float = _f(100.0, 10.0, 120.0, "travel of each axis (lead/straightness span)")


@dataclass
class SensorConfig:
    kind: str = _c("encoder", ("encoder", "camera", "emulated"))
    delay_ms: float = _f(0.0, 0.0, 5000.0, "image processing time: capture to release")
    interval_cycles: int = _f(1, 0, 5000, "control cycles between captures (0 or 1: every cycle)")
    noise_um: float = _f(-1.0, -1.0, 1000.0,
                         "emulated: 1-sigma noise per axis (-1: the camera path's measured accuracy)")
    averaging: int = _f(1, 1, 64, "frames averaged per measurement")
    encoder_lines: int = _f(2000, 1, 1000000, "encoder lines per revolution (x4 counts)")
    camera_width_px: int = _f(640, 64, 1280, "camera resolution, width")
    camera_height_px: int = _f(480, 48, 960, "camera resolution, height")
    read_noise_dn: float = _f(2.0, 0.0, 50.0, "camera read noise, grey levels (1 sigma)")
    shot_noise: bool = field(default=True, metadata={"doc": "Poisson shot noise on"})
    full_well_e: float = _f(10000.0, 100.0, 1e6, "electrons at full scale (shot noise level)")
    exposure_ms: float = _f(1.0, 0.0, 100.0, "exposure time (motion blur)")
    blur_subframes: int = _f(1, 1, 16, "sub-frames averaged over the exposure (1: no blur)")
    defocus_px: float = _f(0.0, 0.0, 20.0, "Gaussian defocus, sigma in camera pixels")
    distortion_k1: float = _f(0.0, -1.0, 1.0, "radial lens distortion k1")
    display_refresh_hz: float = _f(60.0, 1.0, 1000.0, "LCD refresh rate")
    target: str = _c("disc", ("disc", "ring", "cross"), "target shape drawn on the LCD")
    target_radius_px: float = _f(6.0, 1.0, 60.0, "target radius in LCD pixels")


@dataclass
class ControllerConfig:
    kind: str = _c("pi", ("pi", "smith", "modified-smith"))
    path_prediction: str = _c("zoh", PATH_PREDICTIONS)
    corrector_gain: float = _f(0.0, 0.0, 1000.0, "model input corrector Kp2 (V/mm)")
    kc: float = _f(10.0, 0.0, 1000.0, "PI proportional gain (V/mm)")
    ti_s: float = _f(0.05, 1e-4, 100.0, "PI integral time")
    feedforward: bool = field(default=False, metadata={"doc": "velocity feedforward from the reference"})
    friction_feedforward: bool = field(default=False, metadata={
        "doc": "Coulomb friction feedforward: the model's friction voltage x sign of the reference velocity"})
    model: str = _c("auto", ("auto", "eq5.1", "eq5.3", "identified", "identified-linear"),
                    "Smith model: auto = Eq. 5.3 on the TF plant, the identified twin (with friction) on MuJoCo")
    interpolation_anchor: str = _c("reference", ("reference", "tracking-error"),
                                   "interp1-3 future point: the reference itself (Eqs. 6.4-6.6), or the reference "
                                   "shifted by each stream's last measured tracking error")
    friction_adaptation: float = _f(0.0, 0.0, 1.0, "online identification of the model's friction: gain "
                                    "per vision sample (0 = off; needs a model with friction)")
    model_friction_scale: float = _f(1.0, 0.0, 10.0,
                                     "scale on the identified model's Coulomb friction: a model that has drifted "
                                     "from the plant since identification (1 = as identified)")


@dataclass
class PlantConfig:
    kind: str = _c("mujoco", ("mujoco", "transfer-function"))


SECTIONS = {
    "run": RunConfig,
    "trajectory": TrajectoryConfig,
    "machine": MachineConfig,
    "sensor": SensorConfig,
    "controller": ControllerConfig,
    "plant": PlantConfig,
}


@dataclass
class Scenario:
    """A validated scenario.  Build it with :func:`load_scenario`."""

    name: str = "default"
    run: RunConfig = field(default_factory=RunConfig)
    trajectory: TrajectoryConfig = field(default_factory=TrajectoryConfig)
    machine: MachineConfig = field(default_factory=MachineConfig)
    sensor: SensorConfig = field(default_factory=SensorConfig)
    controller: ControllerConfig = field(default_factory=ControllerConfig)
    plant: PlantConfig = field(default_factory=PlantConfig)

    @property
    def control_period_s(self) -> float:
        return 1.0 / self.run.control_rate_hz

    @property
    def n_cycles(self) -> int:
        return int(round(self.run.duration_s * self.run.control_rate_hz))

    @property
    def delay_cycles(self) -> int:
        return int(round(self.sensor.delay_ms * 1e-3 / self.control_period_s))

    @property
    def interval(self) -> int:
        """Cycles between captures, at least 1 (the dissertation's 0 means continuous)."""
        return max(1, int(self.sensor.interval_cycles))

    @property
    def controller_label(self) -> str:
        c = self.controller
        if c.kind == "pi":
            return "pi"
        label = f"{c.kind}/{c.path_prediction}"
        return label + ("+corrector" if c.corrector_gain > 0 else "")

    def to_dict(self) -> dict:
        return {k: dataclasses.asdict(getattr(self, k)) for k in SECTIONS}

    def replace(self, **sections_overrides: dict) -> "Scenario":
        """A copy with some keys changed: ``s.replace(sensor={"delay_ms": 100})``."""
        raw = self.to_dict()
        for sec, values in sections_overrides.items():
            if sec not in SECTIONS:
                raise ScenarioError(f"unknown section [{sec}]: allowed {', '.join(SECTIONS)}")
            raw[sec].update(values)
        return _build(raw, self.name, source="replace()")


def list_scenarios() -> list[tuple[str, str]]:
    """(name, summary) of every scenario file under ``scenarios/``."""
    out = []
    for path in sorted(SCENARIO_DIR.glob("*.toml")):
        try:
            data = tomllib.loads(path.read_text())
            summary = data.get("run", {}).get("summary", "")
        except (OSError, tomllib.TOMLDecodeError) as exc:  # pragma: no cover - shown, not fatal
            summary = f"(unreadable: {exc})"
        out.append((path.stem, summary))
    return out


def resolve_scenario_path(name_or_path: str) -> Path:
    p = Path(name_or_path)
    if p.suffix == ".toml" or p.exists():
        if not p.is_file():
            raise ScenarioError(f"scenario file not found: {name_or_path} (give a .toml path or a name from `twin list`)")
        return p
    candidate = SCENARIO_DIR / f"{name_or_path}.toml"
    if candidate.is_file():
        return candidate
    names = ", ".join(n for n, _ in list_scenarios())
    raise ScenarioError(f"unknown scenario '{name_or_path}': use a .toml path or one of: {names}")


def parse_override(text: str) -> tuple[str, str, Any]:
    """``"sensor.delay_ms=100"`` -> ``("sensor", "delay_ms", 100)``; the value is TOML."""
    if "=" not in text:
        raise ScenarioError(f"--set '{text}': expected KEY=VALUE, e.g. --set sensor.delay_ms=100")
    key, _, value = text.partition("=")
    key = key.strip()
    if key.count(".") != 1:
        raise ScenarioError(f"--set '{text}': the key must be section.name, e.g. sensor.delay_ms")
    section, name = key.split(".")
    try:
        parsed = tomllib.loads(f"v = {value.strip()}")["v"]
    except tomllib.TOMLDecodeError:
        # a bare word is taken as a string so --set controller.kind=smith works too
        if value.strip().replace("-", "").replace("_", "").replace(".", "").isalnum():
            parsed = value.strip()
        else:
            raise ScenarioError(f"--set '{text}': the value is not TOML (strings need quotes: \"smith\")") from None
    return section, name, parsed


def load_scenario(name_or_path: str = "default", overrides: list[str] | tuple = ()) -> Scenario:
    """Load a scenario by name or path, apply ``--set`` overrides, validate every key."""
    if name_or_path == "default" and not (SCENARIO_DIR / "default.toml").exists():
        raw, name, source = {}, "default", "defaults"
    else:
        path = resolve_scenario_path(name_or_path)
        try:
            raw = tomllib.loads(path.read_text())
        except OSError as exc:
            raise ScenarioError(f"cannot read scenario file {path}: {exc.strerror}") from None
        except tomllib.TOMLDecodeError as exc:
            raise ScenarioError(f"{path}: not valid TOML ({exc})") from None
        name, source = path.stem, path.name
    raw = {k: dict(v) if isinstance(v, dict) else v for k, v in raw.items()}
    for text in overrides:
        section, key, value = parse_override(text)
        if section not in SECTIONS:
            raise ScenarioError(f"--set {section}.{key}: unknown section [{section}]; allowed: {', '.join(SECTIONS)}")
        raw.setdefault(section, {})[key] = value
    return _build(raw, name, source)


def _build(raw: dict, name: str, source: str) -> Scenario:
    sections = {}
    for sec, value in raw.items():
        if sec not in SECTIONS:
            raise ScenarioError(f"{source}: unknown section [{sec}]; allowed: {', '.join(SECTIONS)}")
        if not isinstance(value, dict):
            raise ScenarioError(f"{source}: [{sec}] must be a table of keys")
    for sec, cls in SECTIONS.items():
        values = raw.get(sec, {})
        fields = {f.name: f for f in dataclasses.fields(cls)}
        kwargs = {}
        for key, value in values.items():
            if key not in fields:
                allowed = ", ".join(fields)
                raise ScenarioError(f"unknown key {sec}.{key} ({source}); allowed in [{sec}]: {allowed}")
            kwargs[key] = _check(f"{sec}.{key}", fields[key], value)
        sections[sec] = cls(**kwargs)
    scenario = Scenario(name=name, **sections)
    _check_consistency(scenario)
    return scenario


def _type_name(t) -> str:
    return {float: "a number", int: "an integer", str: "a string", bool: "true or false", list: "a list"}[t]


def _check(key: str, f: dataclasses.Field, value):
    default = f.default if f.default is not dataclasses.MISSING else f.default_factory()
    kind = type(default)
    meta = f.metadata
    if kind is bool:
        if not isinstance(value, bool):
            raise ScenarioError(f"{key} = {value!r}: expected true or false")
        return value
    if kind in (int, float):
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ScenarioError(f"{key} = {value!r}: expected {_type_name(kind)}")
        if kind is int and isinstance(value, float):
            if not value.is_integer():
                raise ScenarioError(f"{key} = {value!r}: expected an integer")
            value = int(value)
        value = kind(value)
        _check_range(key, value, meta.get("range"))
        return value
    if kind is str:
        if not isinstance(value, str):
            raise ScenarioError(f"{key} = {value!r}: expected a string")
        choices = meta.get("choices")
        if choices and value not in choices:
            raise ScenarioError(f"{key} = {value!r}: allowed values are {', '.join(map(repr, choices))}")
        return value
    if kind is list:
        if not isinstance(value, list):
            raise ScenarioError(f"{key} = {value!r}: expected a list")
        if key == "machine.friction_schedule":
            return _check_schedule(key, value)
        n = meta.get("length")
        if n is not None and len(value) != n:
            raise ScenarioError(f"{key} = {value!r}: expected a list of {n} numbers")
        out = []
        for v in value:
            if isinstance(v, bool) or not isinstance(v, (int, float)):
                raise ScenarioError(f"{key} = {value!r}: expected a list of numbers")
            _check_range(key, float(v), meta.get("range"))
            out.append(float(v))
        return out
    raise AssertionError(f"unhandled field type for {key}")  # pragma: no cover


def _check_range(key, value, rng):
    if isinstance(value, float) and not math.isfinite(value):
        raise ScenarioError(f"{key} = {value!r}: expected a finite number")
    if not rng:
        return
    lo, hi = rng
    if (lo is not None and value < lo) or (hi is not None and value > hi):
        raise ScenarioError(f"{key} = {value!r} is out of range: allowed {lo} to {hi}")


def _check_schedule(key, value):
    out = []
    for item in value:
        if (not isinstance(item, list) or len(item) != 2 or isinstance(item[0], bool)
                or not isinstance(item[0], (int, float)) or item[1] not in FRICTION_PRESETS):
            raise ScenarioError(f"{key}: each entry must be [t_s, preset] with preset one of {', '.join(FRICTION_PRESETS)}")
        out.append([float(item[0]), item[1]])
    return sorted(out)


def _check_consistency(s: Scenario):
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
    if s.machine.coulomb_friction_v >= 0 and s.machine.friction_schedule:
        raise ScenarioError("machine.coulomb_friction_v sets the friction of one state, but machine.friction_schedule "
                            "changes presets during the run: use one of them (coulomb_friction_v = -1 for presets)")
    if s.run.warmup_s >= s.run.duration_s:
        raise ScenarioError(f"run.warmup_s = {s.run.warmup_s} must be shorter than run.duration_s = {s.run.duration_s}")
    if s.plant.kind == "transfer-function" and s.sensor.kind == "camera":
        raise ScenarioError("sensor.kind = 'camera' needs plant.kind = 'mujoco' (the transfer-function plant has no table to film)")
    if s.controller.kind == "pi" and (s.controller.path_prediction != "zoh" or s.controller.corrector_gain > 0):
        raise ScenarioError("controller.path_prediction / corrector_gain need controller.kind = 'smith' or 'modified-smith'")
    if s.controller.kind == "smith" and (s.controller.path_prediction != "zoh"):
        raise ScenarioError("controller.kind = 'smith' holds the residual (zoh); use 'modified-smith' for path_prediction")
