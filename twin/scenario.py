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
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

from .errors import ScenarioError
from .scenario_values import FRICTION_PRESETS, check_entry, check_value, entry_parts, parse_override, put_key
from .scenario_values import key_axes as _axes, key_choice as _c, key_range as _f, axis_pair
from .scenario_text import toml_text
from .toolpath import INTERPRETERS, check_toolpath_file

__all__ = ["Scenario", "RunConfig", "TrajectoryConfig", "MachineConfig", "SensorConfig", "ControllerConfig",
           "PlantConfig", "DriveConfig", "AxesConfig", "SCENARIO_DIR", "load_scenario", "list_scenarios",
           "resolve_scenario_path", "parse_override", "VISION_FAULT_KEYS", "no_vision_faults", "axis_pair"]

SCENARIO_DIR = Path(__file__).resolve().parents[1] / "scenarios"

PATH_PREDICTIONS = ("zoh", "foh", "soh", "toh", "interp1", "interp2", "interp3")
#: the ``[sensor]`` keys that inject vision faults (their defaults mean none)
VISION_FAULT_KEYS = ("drop_probability", "delay_jitter_ms", "outlier_probability", "outlier_um", "blackouts")


@dataclass
class RunConfig:
    duration_s: float = _f(10.0, 0.01, 3600.0, "simulated time")
    control_rate_hz: float = _f(500.0, 50.0, 5000.0, "motion control loop rate")
    seed: int = _f(0, 0, 2**32 - 1, "seed of every random stream in the run")
    warmup_s: float = _f(1.0, 0.0, 3600.0, "start-up excluded from the RMS metrics")
    summary: str = field(default="", metadata={"doc": "one line shown by `twin list`"})
    name: str = field(default="", metadata={"doc": "the scenario's name in outputs (empty: the file's name)"})


@dataclass
class TrajectoryConfig:
    kind: str = _c("sine", ("sine", "circle", "ramp", "random", "hold", "file"))
    direction: str = _c("ccw", ("ccw", "cw"), "circle: counter-clockwise or clockwise (seen from +z, y up)")
    lead_in_deg: float = _f(0.0, 0.0, 720.0, "circle: arc run before the start point at the bottom of the "
                            "circle (the ISO 230-4 lead-in; the circle passes the bottom after it)")
    amplitude_mm: float = _f(1.0, 0.0, 50.0, "sine/ramp/random amplitude (half peak-to-peak)")
    frequency_hz: float = _f(0.2, 0.0, 50.0, "sine/ramp frequency, circle revolutions per second")
    radius_mm: float = _f(10.0, 0.0, 50.0, "circle radius")
    axis: str = _c("x", ("x", "y", "xy"), "axis a 1-D trajectory moves along")
    center_mm: list = field(default_factory=lambda: [0.0, 0.0],
                            metadata={"length": 2, "range": (-50.0, 50.0), "doc": "centre [x, y]"})
    bandwidth_hz: float = _f(0.5, 0.01, 50.0, "random: highest frequency present")
    corner_s: float = _f(0.1, 0.0, 10.0, "ramp: rounding of the reversals")
    path: str = field(default="", metadata={
        "doc": "file: a CSV (t_s, x_mm, y_mm) or a G-code program (.nc/.ngc/.gcode/.tap/.cnc; docs/gcode.md); "
               "relative to the scenario file, or to the working folder in --set"})
    interpreter: str = _c("builtin", INTERPRETERS, "file: G-code read by the twin's own reader or by LinuxCNC's "
                          "interpreter rs274 (parameters, O-words, every cycle; needs linuxcnc-uspace)")
    scale: float = _f(1.0, 1e-4, 1e4, "file: the program's XY multiplied by this about its origin (e.g. an "
                      "inch program larger than the table)")
    g28_home_mm: list = field(default_factory=lambda: [0.0, 0.0], metadata={"length": 2, "range": (-1e4, 1e4),
                              "doc": "file: where G28 goes in X Y, machine coordinates (0, 0: where the tool starts)"})
    g30_home_mm: list = field(default_factory=lambda: [0.0, 0.0], metadata={"length": 2, "range": (-1e4, 1e4),
                              "doc": "file: where G30 goes in X Y, machine coordinates"})
    rapid_mm_min: float = _f(1500.0, 1.0, 1e6, "file: G0 traverse rate")
    max_feed_mm_min: float = _f(1500.0, 1.0, 1e6, "file: the axes' feed limit (F above it is clipped)")
    acceleration_mm_s2: float = _f(200.0, 0.1, 1e6, "file: path acceleration limit (also centripetal on arcs)")
    junction_deviation_mm: float = _f(0.01, 0.0, 10.0,
                                      "file: corner blending: how far a corner's arc may cut it (0: exact stop)")
    repeat: int = _f(1, 1, 1000, "file: the path run this many times back to back, a rapid closing a program "
                     "that ends away from its start (a circle's passes are its revolutions)")


@dataclass
class MachineConfig:
    squareness_urad: float = _f(0.0, -20000.0, 20000.0, "Y guideway tilt towards -X (Sxy)")
    lead_error_um: float = _axes(0.0, -2000.0, 2000.0, "cumulative lead error over the travel")
    periodic_lead_error_um: float = _f(0.0, 0.0, 100.0, "once-per-revolution lead error, amplitude (screw wobble)")
    straightness_um: float = _axes(0.0, -2000.0, 2000.0, "guideway bow over the travel: x = the X axis' "
                                   "deviation along y, y = the Y axis' deviation along x")
    backlash_um: float = _axes(0.0, 0.0, 2000.0, "screw/nut play, full width")
    thermal_growth_ppm: float = _f(0.0, -1000.0, 1000.0, "screw growth at the start")
    thermal_ramp_ppm_per_s: float = _f(0.0, -100.0, 100.0, "screw growth rate during the run")
    friction: str = _c("light", FRICTION_PRESETS, "lubrication state (App. F)")
    coulomb_friction_v: float = _f(-1.0, 0.0, 10.0, "screw/nut sliding friction as the motor voltage that "
                                   "balances it (-1: the lubrication preset's; a measured or fitted drive), in "
                                   "machine.friction's state (a friction_schedule's other states take their presets)",
                                   unset=-1.0)
    stiction_ratio: float = _f(1.0, 1.0, 20.0, "screw/nut breakaway friction over sliding friction (Stribeck)")
    stribeck_velocity_mm_s: float = _f(0.1, 0.001, 100.0, "velocity over which breakaway decays to sliding friction")
    friction_ripple_pct: float = _f(0.0, 0.0, 90.0, "screw/nut friction variation along the screw, +- percent")
    friction_ripple_period_mm: float = _f(2.0, 0.1, 1000.0, "its period along the screw (2 mm: once per revolution)")
    friction_schedule: list = field(default_factory=list, metadata={
        "doc": "[[t_s, preset], ...]: lubrication changes during the run"})
    drive_offset_v: float = _f(0.0, -2.0, 2.0, "amplifier offset voltage (both axes)")
    actuation_delay_ms: float = _f(0.0, 0.0, 50.0, "drive latency: from the controller's output to the motor "
                                   "voltage (I/O scan, amplifier), beyond the physics' own")
    travel_mm: float = _f(100.0, 10.0, 116.0, "travel of each axis (lead/straightness span); the soft "
                          "limits are +-travel/2, at least 2 mm inside the end stops at +-60 mm")
    # angular error motions of each carriage on its guides, [x carriage, y carriage] (docs/angles.md)
    yaw_urad: float = _axes(0.0, -5000.0, 5000.0, "carriage yaw (about z): its change over 100 mm of travel")
    pitch_urad: float = _axes(0.0, -5000.0, 5000.0, "carriage pitch (X: about y, Y: about x), per 100 mm")
    roll_urad: float = _axes(0.0, -5000.0, 5000.0, "carriage roll (X: about x, Y: about y), per 100 mm")
    yaw_bow_urad: float = _axes(0.0, -5000.0, 5000.0, "yaw's bow: B (2 q / travel)^2")
    pitch_bow_urad: float = _axes(0.0, -5000.0, 5000.0, "pitch's bow")
    roll_bow_urad: float = _axes(0.0, -5000.0, 5000.0, "roll's bow")
    yaw_cyclic_urad: float = _axes(0.0, -1000.0, 1000.0, "yaw's cyclic term: A sin(2 pi q / angle_period_mm)")
    pitch_cyclic_urad: float = _axes(0.0, -1000.0, 1000.0, "pitch's cyclic term")
    roll_cyclic_urad: float = _axes(0.0, -1000.0, 1000.0, "roll's cyclic term")
    angle_period_mm: float = _f(20.0, 1.0, 1000.0, "period of the angles' cyclic term (a rail's bolt pitch)")
    tool_offset_mm: list = field(default_factory=lambda: [0.0, 0.0, 0.0], metadata={
        "length": 3, "range": (-100.0, 100.0), "doc": "[dx, dy, dz] of the tool point from the camera's optical "
        "centre, on the Y carriage: the point the reference is for and the truth is judged at"})


@dataclass
class SensorConfig:
    kind: str = _c("encoder", ("encoder", "camera", "emulated"))
    delay_ms: float = _f(0.0, 0.0, 5000.0, "image processing time: capture to release")
    interval_cycles: int = _f(1, 0, 5000, "control cycles between captures (0 or 1: every cycle)")
    noise_um: float = _f(-1.0, 0.0, 1000.0,
                         "emulated: 1-sigma noise per axis (-1: the camera path's measured accuracy)", unset=-1.0)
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
    target: str = _c("disc", ("disc", "ring", "cross", "star"), "target shape drawn on the LCD (star: shows rotation)")
    target_radius_px: float = _f(6.0, 1.0, 60.0, "target radius in LCD pixels")
    roi_px: int = _f(0, 0, 1280, "region of interest: side of the window read out around the expected target, "
                     "camera pixels (0: the full frame)")
    render_worker: str = _c("auto", ("auto", "process", "thread", "off"),
                            "where camera frames are rendered and measured: beside the loop in a thread or a "
                            "process (auto: a thread, with 2+ cores of its own and a delay; $TWIN_CORES caps the "
                            "count, one in each of the engine's local workers), or in the loop (off); the same "
                            "numbers every way")
    # vision faults (camera and emulated alike; the encoder path has none)
    drop_probability: float = _f(0.0, 0.0, 1.0, "probability that a measurement is lost on its way (never released)")
    delay_jitter_ms: float = _f(0.0, 0.0, 5000.0, "each measurement's delay varies uniformly within +- this "
                                "(then measurements may arrive out of order)")
    outlier_probability: float = _f(0.0, 0.0, 1.0, "probability that a measurement is an outlier")
    outlier_um: float = _f(200.0, 0.0, 100000.0, "an outlier's error: this far off, in a random direction")
    blackouts: list = field(default_factory=list, metadata={
        "doc": "[[t0_s, t1_s], ...]: target lost for every frame captured in [t0, t1)"})


@dataclass
class ControllerConfig:
    kind: str = _c("pi", ("pi", "smith", "modified-smith", "fusion", "python"),
                   "fusion: PI on the encoders + the tool offset learned from vision (twin.control.fusion); "
                   "python: your own (controller.entry; docs/controllers.md)")
    entry: str = field(default="", metadata={"doc": 'python: "package.module:factory" or "path/to/file.py:factory" '
                       "(relative to the scenario file, or to the working folder in --set); factory(context, params)"})
    params: dict = field(default_factory=dict, metadata={"doc": "python: the table handed to the factory as a dict "
                         "([controller.params]; --set controller.params.NAME=VALUE)"})
    path_prediction: str = _c("zoh", PATH_PREDICTIONS)
    corrector_gain: float = _f(0.0, 0.0, 1000.0, "model input corrector Kp2 (V/mm)")
    kc: float = _f(10.0, 0.0, 1000.0, "PI proportional gain (V/mm)")
    ti_s: float = _f(0.05, 1e-4, 100.0, "PI integral time")
    axis_gain_scale: list = field(default_factory=lambda: [1.0, 1.0], metadata={
        "length": 2, "range": (0.01, 100.0),
        "doc": "[x, y] multiplier on each axis' PI gain (Kc and Kc / Ti alike): a servo mismatch; [1, 1] matched"})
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
    model_gain_scale: float = _f(1.0, 0.5, 2.0,
                                 "the Smith model's velocity gain (mm/s per V) over the identified drive's: a "
                                 "model identified in another lubrication state than the run's (App. F: one input "
                                 "moves the leadscrew 1.6-1.75x further at medium than at light lubrication); "
                                 "1 = as identified")
    innovation_gate_um: float = _f(50.0, 0.0, 100000.0,
                                   "vision: a measurement whose innovation (the jump of vision minus the encoder "
                                   "at its capture from the last accepted one) exceeds this is rejected as an "
                                   "outlier; three quarters of 2 s refused is a vision fault: a predictor stops, "
                                   "the fusion runs on its encoders (0 = gate and fault check off)")
    following_error_limit_um: float = _f(1000.0, 0.0, 100000.0,
                                         "|reference - feedback| beyond this stops the run safely (0 = off)")
    disagreement_limit_um: float = _f(1000.0, 0.0, 100000.0,
                                      "vision against encoder + kinematics at the same capture: three valid "
                                      "measurements in a row further apart than this stop the run (0 = off)")
    compensation: str = field(default="", metadata={
        "doc": "a compensation table (compensation.json from `twin calibrate`) applied to the encoder path "
               "(pi on sensor.kind = 'encoder'), or the fusion's starting map (the Smith predictors refuse it); "
               "relative to the scenario file, or to the working folder in --set; '' for none"})
    map_spacing_mm: float = _f(2.5, 0.1, 100.0, "fusion: knot spacing of the learned pitch and cross tables")
    drift_um_per_sqrt_s: float = _f(0.05, 0.0, 100.0, "fusion: random-walk intensity of the offset beyond its "
                                    "learned rate of drift (thermal)")
    gate_sigma: float = _f(5.0, 1.0, 1e6, "fusion: innovation gate, standard deviations (off with "
                           "innovation_gate_um = 0)")
    rotation: str = _c("auto", ("auto", "ignore", "measured"), "the tool offset turned by the camera's yaw (a star "
                       "target's, or a compensation table's on the encoder path), or not; auto: where there is one")
    reversal_compensation: bool = field(default=True, metadata={
        "doc": "fusion / compensation: drive through the lost motion and switch the friction feedforward at each "
               "reversal of the a priori reference"})
    traverse_ms: float = _f(30.0, 2.0, 1000.0, "reversal compensation: time the nut takes to cross the play")
    reversal_learning_v_per_mm: float = _f(2.0, 0.0, 100.0, "reversal compensation: learning gain per pass "
                                           "(0 = off; off under pass_learning, which learns the whole pass)")
    cyclic_harmonics: int = _f(2, 0, 6, "fusion: harmonics of the screws' cyclic error in the map (0 = none)")
    residual_spacing_mm: float = _f(5.0, 0.0, 1000.0, "fusion: knot spacing of the residual surface, what no "
                                    "table of one axis holds (coarser on a large path: six intervals at most; "
                                    "0 = none)")
    play_spread: float = _f(0.3, 0.0, 10.0, "fusion: how far one axis' play may differ from the other's, a "
                            "fraction of it: the first axis to reverse lends its learned play to the other "
                            "until that one reverses (0 = each learns its own)")
    misfit_cap_um: float = _f(10.0, 0.0, 1000.0, "fusion: the largest vision/map misfit counted as noise")
    pass_learning: bool = field(default=False, metadata={"doc": "learn from pass to pass on a repeated path "
                                                                "(fusion or compensation; twin.control.pass_learning)"})
    pass_learning_gain: float = _f(0.5, 0.0, 2.0, "pass learning: the share of a pass's error corrected on the next")
    pass_learning_cutoff_hz: float = _f(5.0, 0.1, 250.0, "pass learning: corner of its zero-phase low-pass Q")


@dataclass
class PlantConfig:
    kind: str = _c("mujoco", ("mujoco", "transfer-function"))


@dataclass
class DriveConfig:
    """Motor + screw of each axis (both alike: the predictors hold one model for both)."""

    lead_mm: float = _f(2.0, 0.1, 100.0, "screw lead, mm per revolution")
    torque_constant_nm_per_a: float = _f(0.064, 1e-4, 10.0, "motor torque constant Kt")
    back_emf_v_s_per_rad: float = _f(-1.0, 0.0, 10.0, "back-EMF constant Ke (-1: equal to Kt, as in SI units)",
                                     unset=-1.0)
    resistance_ohm: float = _f(4.0, 0.01, 1000.0, "armature resistance (inductance neglected)")
    rotor_inertia_kg_m2: float = _f(2.5e-5, 1e-8, 1.0, "rotor + screw + coupling inertia")
    viscous_nm_s_per_rad: float = _f(2.4e-4, 0.0, 1.0, "bearing viscous loss")
    voltage_limit_v: float = _f(10.0, 0.1, 1000.0, "amplifier output limit (the PI clips at it too)")
    nut_friction_scale: float = _f(1.0, 0.0, 100.0, "screw/nut Coulomb friction over the machine.friction "
                                   "preset's (e.g. a preloaded ballscrew nut's drag torque over a greased leadscrew's)")


@dataclass
class AxesConfig:
    """What moves on each guideway, [x, y]: X carries the whole Y axis as well."""

    carriage_mass_kg: list = field(default_factory=lambda: [2.0, 1.5], metadata={
        "length": 2, "range": (0.01, 1000.0), "doc": "carriage plate masses [x, y] (the Y stack rides on X)"})
    guideway_friction_n: list = field(default_factory=lambda: [1.0, 1.0], metadata={
        "length": 2, "range": (0.0, 1000.0), "doc": "guideway Coulomb friction [x, y]"})
    guideway_viscous_n_s_per_m: list = field(default_factory=lambda: [2.0, 2.0], metadata={
        "length": 2, "range": (0.0, 1e5), "doc": "guideway viscous friction [x, y]"})


SECTIONS = {"run": RunConfig, "trajectory": TrajectoryConfig, "machine": MachineConfig, "sensor": SensorConfig,
            "controller": ControllerConfig, "plant": PlantConfig, "drive": DriveConfig, "axes": AxesConfig}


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
    drive: DriveConfig = field(default_factory=DriveConfig)
    axes: AxesConfig = field(default_factory=AxesConfig)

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
        table = "+compensation" if c.compensation else ""
        table += "+pass-learning" if c.pass_learning and (c.kind == "fusion" or c.compensation) else ""
        if c.kind == "pi":
            return "pi" + table
        if c.kind == "fusion":
            return "fusion" + table + ("" if c.reversal_compensation else "/no-reversal-compensation")
        if c.kind == "python":                     # its name: the file (not its folder) or module, and factory
            file, module, factory = entry_parts(c.entry)
            return f"python:{Path(file).name if file else module}:{factory}"
        label = f"{c.kind}/{c.path_prediction}"
        return label + ("+corrector" if c.corrector_gain > 0 else "")

    def to_dict(self) -> dict:
        return {k: dataclasses.asdict(getattr(self, k)) for k in SECTIONS}

    def to_toml(self, header: str = "") -> str:
        """The resolved scenario as TOML, every key (overrides applied), ``header`` as comments.

        ``load_scenario`` of the text gives this scenario back, name included.

        >>> s = load_scenario("default", ["sensor.delay_ms=100"])
        >>> "delay_ms = 100.0" in s.to_toml()
        True
        """
        return toml_text(self.to_dict(), header)

    def replace(self, **sections_overrides: dict) -> "Scenario":
        """A copy with some keys changed: ``s.replace(sensor={"delay_ms": 100})``."""
        raw = self.to_dict()
        for sec, values in sections_overrides.items():
            if sec not in SECTIONS:
                raise ScenarioError(f"unknown section [{sec}]: allowed {', '.join(SECTIONS)}")
            for key, value in values.items():
                put_key(raw[sec], key, value)
        return _build(raw, self.name, source="replace()")


def no_vision_faults() -> dict:
    """``[sensor]`` keys that switch every vision fault off (for ``Scenario.replace``)."""
    defaults = SensorConfig()
    return {k: getattr(defaults, k) for k in VISION_FAULT_KEYS}


def list_scenarios() -> list[tuple[str, str]]:
    """(name, summary) of every scenario file under ``scenarios/``."""
    out = []
    for path in sorted(SCENARIO_DIR.glob("*.toml")):
        try:
            data = tomllib.loads(path.read_text())
            summary = data.get("run", {}).get("summary", "")
        except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:  # pragma: no cover - shown, not fatal
            summary = f"(unreadable: {exc})"
        out.append((path.stem, summary))
    return out


def resolve_scenario_path(name_or_path: str) -> Path:
    p = Path(name_or_path)
    if p.is_dir():
        raise ScenarioError(f"scenario {name_or_path} is a folder: give a .toml file in it or a name from `twin list`")
    if p.suffix == ".toml" or p.exists():
        if not p.is_file():
            raise ScenarioError(f"scenario file not found: {name_or_path} (give a .toml path or a name from `twin list`)")
        return p
    candidate = SCENARIO_DIR / f"{name_or_path}.toml"
    if candidate.is_file():
        return candidate
    names = ", ".join(n for n, _ in list_scenarios())
    raise ScenarioError(f"unknown scenario '{name_or_path}': use a .toml path or one of: {names}")


def load_scenario(name_or_path: str = "default", overrides: list[str] | tuple = ()) -> Scenario:
    """Load a scenario by name or path, apply ``--set`` overrides, validate every key."""
    if name_or_path == "default" and not (SCENARIO_DIR / "default.toml").exists():
        raw, name, source = {}, "default", "defaults"
    else:
        path = resolve_scenario_path(name_or_path)
        try:
            raw = tomllib.loads(path.read_text(encoding="utf-8"))
        except OSError as exc:
            raise ScenarioError(f"cannot read scenario file {path}: {exc.strerror}") from None
        except UnicodeDecodeError as exc:
            raise ScenarioError(f"{path}: not UTF-8 text (byte {exc.start}); TOML files are UTF-8: "
                                "save it as UTF-8") from None
        except tomllib.TOMLDecodeError as exc:
            raise ScenarioError(f"{path}: not valid TOML ({exc})") from None
        name, source = path.stem, path.name
    raw = {k: dict(v) if isinstance(v, dict) else v for k, v in raw.items()}
    for sec, key in (("trajectory", "path"), ("controller", "compensation")):
        # one rule for a file a scenario names: beside the scenario file when written in it,
        # the working folder when given in --set (an absolute path stays as it is)
        if source != "defaults" and isinstance(raw.get(sec), dict) and isinstance(raw[sec].get(key), str):
            raw[sec][key] = str(path.parent / raw[sec][key]) if raw[sec][key] else ""
    entry = raw.get("controller", {}).get("entry") if source != "defaults" else None
    if isinstance(entry, str) and entry_parts(entry)[0]:          # a plug-in's file sits beside the scenario too
        raw["controller"]["entry"] = str(path.parent / entry)
    for text in overrides:
        section, key, value = parse_override(text)
        if section not in SECTIONS:
            raise ScenarioError(f"--set {section}.{key}: unknown section [{section}]; allowed: {', '.join(SECTIONS)}")
        put_key(raw.setdefault(section, {}), key, value)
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
            kwargs[key] = check_value(f"{sec}.{key}", fields[key], value)
        sections[sec] = cls(**kwargs)
    sections["run"].name = sections["run"].name or name      # the name travels with the keys (to_toml)
    scenario = Scenario(name=sections["run"].name, **sections)
    _check_consistency(scenario)
    return scenario


def _check_consistency(s: Scenario):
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
    if c.kind == "python":
        c.entry = check_entry(c.entry)         # its file made absolute: scenario.toml and the workers find it
    if c.kind == "fusion" and s.sensor.kind == "encoder":
        raise ScenarioError("controller.kind = 'fusion' learns from vision: set sensor.kind = 'camera' or 'emulated'")
    if c.compensation:
        # a Smith scenario may carry a table for the set-ups that use one (twin compare's
        # encoder-pi+compensation, fusion+compensation); PI on vision would contradict it
        if c.kind == "pi" and s.sensor.kind != "encoder" and not c.pass_learning:
            raise ScenarioError(f"controller.compensation applies to the encoder path (controller.kind = 'pi' with "
                                f"sensor.kind = 'encoder'; with vision only to learn from pass to pass, "
                                f"controller.pass_learning) or to controller.kind = 'fusion', not to PI on "
                                f"sensor.kind = '{s.sensor.kind}'")
        if not Path(c.compensation).is_file():
            raise ScenarioError(f"controller.compensation = {c.compensation!r}: file not found (write one with "
                                f"`twin calibrate SCENARIO --out DIR`, then give DIR/compensation.json)")
        c.compensation = str(Path(c.compensation).resolve())     # made absolute: scenario.toml replays anywhere
    faults = [k for k in VISION_FAULT_KEYS if k != "outlier_um" and getattr(s.sensor, k)]
    if s.sensor.kind == "encoder" and faults:
        raise ScenarioError(f"sensor.{faults[0]} is a vision fault, but sensor.kind = 'encoder' has no vision: "
                            "use sensor.kind = \"camera\" or \"emulated\"")
    t = s.trajectory
    if t.kind != "circle" and (t.direction != "ccw" or t.lead_in_deg != 0.0):
        raise ScenarioError(f"trajectory.direction / lead_in_deg are for trajectory.kind = 'circle' (here '{t.kind}')")
    if s.controller.kind == "smith" and (s.controller.path_prediction != "zoh"):
        raise ScenarioError("controller.kind = 'smith' holds the residual (zoh); use 'modified-smith' for path_prediction")
