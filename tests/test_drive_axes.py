"""Your own machine: [drive] and [axes] build the table; the defaults are the model as it was."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from twin.machine.drive import DriveParameters
from twin.machine.table import XYTable
from twin.scenario import AxesConfig, DriveConfig, MachineConfig, load_scenario
from twin.sim.identification import drive_expectation, identify


def test_default_keys_build_the_model_bit_for_bit():
    """The defaults of [drive] and [axes] are the MJCF's and DriveParameters' own numbers."""
    assert DriveParameters.from_config(DriveConfig()) == DriveParameters()
    a, b = XYTable(), XYTable(drive=DriveParameters.from_config(DriveConfig()), axes=AxesConfig())
    for name in ("body_mass", "body_inertia", "body_subtreemass", "dof_damping", "dof_frictionloss", "dof_armature",
                 "dof_invweight0", "actuator_gear", "actuator_ctrlrange", "jnt_range"):
        assert np.array_equal(getattr(a.model, name), getattr(b.model, name)), name


def open_loop_speed(drive: DriveConfig, axes: AxesConfig, volts: float = 4.0, seconds: float = 0.6) -> float:
    table = XYTable(MachineConfig(), drive=DriveParameters.from_config(drive), axes=axes)
    table.remove_end_stops()
    table.reset([0.0, 0.0])
    x = table.open_loop_x(np.full(int(seconds / 0.002), volts), "true")
    return (x[-1] - x[-51]) / (50 * 0.002)


@pytest.mark.parametrize("drive", [DriveConfig(), DriveConfig(lead_mm=5.0, torque_constant_nm_per_a=0.045,
                                                                 resistance_ohm=1.2, rotor_inertia_kg_m2=2e-5)])
def test_steady_speed_is_the_drives_velocity_gain(drive):
    """No Coulomb friction (nut and guideways): the table runs at gain x volts, the gain from the keys."""
    axes = AxesConfig(guideway_friction_n=[0.0, 0.0])
    frictionless = dataclasses.replace(drive, nut_friction_scale=0.0)
    gain, _ = drive_expectation(frictionless, axes)
    assert open_loop_speed(frictionless, axes) * 1e3 == pytest.approx(4.0 * gain, rel=2e-3)


def test_axes_keys_reach_the_physics():
    heavy = AxesConfig(carriage_mass_kg=[40.0, 1.5], guideway_friction_n=[5.0, 2.0],
                       guideway_viscous_n_s_per_m=[20.0, 3.0])
    t = XYTable(axes=heavy)
    mass, damping = t.axis_load("x")
    assert damping == 20.0 and mass == pytest.approx(40.0 + 1.5 + 0.001 + 0.05 + 0.01 + 0.1 + 0.01 + 0.05)
    assert t.axis_load("y")[1] == 3.0
    # a heavier carriage: a slower pole; friction on the guideway: a slower steady speed
    _, pole_light = drive_expectation(DriveConfig(), AxesConfig())
    _, pole_heavy = drive_expectation(DriveConfig(), heavy)
    assert pole_heavy > pole_light
    assert open_loop_speed(DriveConfig(), AxesConfig(guideway_friction_n=[200.0, 1.0])) < \
        open_loop_speed(DriveConfig(), AxesConfig())


def test_voltage_limit_and_lead_reach_the_loop():
    s = load_scenario("default", ["drive.voltage_limit_v=24", "drive.lead_mm=5", "sensor.encoder_lines=500"])
    from twin.sim.assembly import assemble
    parts = assemble(s)
    assert parts.controller.pi.limit == 24.0
    assert parts.plant.model.actuator_ctrlrange[0].tolist() == [-24.0, 24.0]
    assert parts.plant.encoder_count_m == pytest.approx(5e-3 / 2000)


@pytest.mark.slow
def test_identify_fits_another_drive():
    """The ballscrew stage: the fit matches its own parameters, and is not Eq. 5.1."""
    s = load_scenario("ballscrew-stage")
    rep = identify(s.machine, duration_s=60.0, drive=s.drive, axes=s.axes)
    assert not rep.dissertation_drive and rep.matches_drive and rep.ok
    assert not rep.within_tolerance                       # 4.4x the leadscrew's velocity gain
    assert rep.friction_model.coulomb_v == pytest.approx((0.03 * 2 * np.pi / 5e-3 + 3.0) / (0.045 / 1.2 * 2 * np.pi
                                                                                            / 5e-3), rel=0.05)
