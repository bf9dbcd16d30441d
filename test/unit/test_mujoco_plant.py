"""The biped in MuJoCo (docs/sim2sim.md): the ``mujoco`` section, the MJCF generated from the configuration,
MuJoCo's sensors in the project's conventions, the ``model``-contact plant against the project's plant at the
fixed point, a numerical failure as a fall, and the estimator and layers on MuJoCo through the hardware
interface."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from slip_control.estimation import BipedEstimatorParameters
from slip_sim.closed_loop import registry
from slip_sim.closed_loop.mujoco_runs import run_mujoco_sensed, run_mujoco_truth
from slip_sim.closed_loop.offline import run_layered
from slip_sim.config import ConfigError, load_config
from slip_sim.plants.mujoco.params import MujocoParameters
from slip_sim.runtime.biped_plant import BipedPlant
from slip_sim.runtime.sensors import BipedSensorParameters, BipedSensors

from support import ROOT

pytestmark = pytest.mark.mujoco

CONFIG = "config/biped.yaml"
PERIOD = 1e-3


def biped_and_section(path: str = CONFIG, **overrides: object) -> tuple:
    config = load_config(path, overrides=overrides)
    biped = registry.build(config)
    return config, biped, registry.to_internal(biped, config.guess)


# the section -------------------------------------------------------------------------------------


def test_defaults_without_a_section() -> None:
    config = load_config(CONFIG)
    assert config.mujoco == MujocoParameters()
    assert config.mujoco.contact == "physical"
    assert config.mujoco.substeps(PERIOD) == 4


@pytest.mark.parametrize(("key", "value", "fragment"), [
    ("mujoco.foot_mas", 0.2, "unknown key 'foot_mas' (did you mean 'foot_mass'?)"),
    ("foot_mass", 0.0, "foot_mass=0 is outside the allowed range (0, 100) kg"),
    ("foot_mass", -1.0, "foot_mass=-1 is outside"),
    ("substep", 0.0003, "substep=0.0003: must divide the control period 0.001 s"),
    ("hip_torque_limit", 0.0, "hip_torque_limit=0 is outside the allowed range"),
    ("hip_torque_limit", -5.0, "hip_torque_limit=-5 is outside"),
    ("contact", "rigid", "contact='rigid'; allowed: physical, model"),
    ("contact_time_constant", 0.0004, "contact_time_constant=0.0004: must be >= 2 substeps"),
])
def test_bad_values_name_the_key(key: str, value: object, fragment: str) -> None:
    with pytest.raises(ConfigError) as info:
        load_config(CONFIG, overrides={key: value})
    message = str(info.value)
    assert fragment in message and "[mujoco]" in message and "\n" not in message


def test_a_one_leg_model_has_no_mujoco_section(tmp_path: Path) -> None:
    path = tmp_path / "slip.yaml"
    path.write_text((ROOT / "config/trunk_slip_case_d.yaml").read_text() + "mujoco:\n  foot_mass: 0.2\n")
    with pytest.raises(ConfigError, match="has no 'mujoco' section"):
        load_config(path)


# the MJCF ----------------------------------------------------------------------------------------


def test_the_mjcf_is_the_configuration() -> None:
    from slip_sim.plants.mujoco.plant import MujocoBipedPlant

    config, biped, section = biped_and_section(leg_mass=9.0, stiffness=21000.0, foot_mass=0.3,
                                               hip_torque_limit=250.0)
    plant = MujocoBipedPlant(biped, section, PERIOD, config.mujoco)
    m = plant.model
    p = config.physical
    assert m.body("trunk").mass[0] == p.body_mass and m.body("left_thigh").mass[0] == 9.0
    assert m.body("right_foot").mass[0] == 0.3
    assert m.body("trunk").ipos[2] == p.hip_to_body_com and m.body("left_thigh").ipos[2] == -p.hip_to_leg_com
    assert m.jnt_stiffness[m.joint("left_shank").id] == 21000.0
    assert m.dof_damping[m.joint("right_shank").dofadr[0]] == p.damping
    assert list(m.actuator_ctrlrange[m.actuator("left_hip").id]) == [-250.0, 250.0]
    assert m.opt.timestep == config.mujoco.substep
    assert m.nbody == 6 and m.njnt == 7 and m.nu == 2


def test_the_start_is_the_section_state_and_the_sensors_read_it() -> None:
    """At the start MuJoCo's state is the section's, and MuJoCo's sensors read what the project's ideal
    sensor model reads (the accelerometer aside: MuJoCo's is the instantaneous acceleration, the
    project's the last tick's difference)."""
    from slip_sim.plants.mujoco.plant import MujocoBipedPlant

    _, biped, section = biped_and_section()
    for contact in ("model", "physical"):
        plant = MujocoBipedPlant(biped, section, PERIOD, MujocoParameters(contact=contact))
        reference = BipedPlant(biped, section, PERIOD)
        np.testing.assert_allclose(plant.state, reference.state, atol=1e-12)
        ours = BipedSensors(BipedSensorParameters(), PERIOD).read(0, reference.y, *reference.leg_readings())
        theirs = plant.readings()
        for name in ("hip_angles", "hip_rates", "orientation", "leg_lengths", "leg_rates", "foot_forces"):
            np.testing.assert_allclose(getattr(theirs, name), getattr(ours, name), atol=1e-6, err_msg=name)
        assert theirs.pitch_rate == pytest.approx(ours.pitch_rate, abs=1e-9)


# the model contact against the project's plant ----------------------------------------------------

#: measured (2-core AMD EPYC VM, 2026-12-22), config/biped.yaml's first stride from its fixed point: MuJoCo
#: (defaults: 0.2 kg feet, 2 ms contact, 0.25 ms steps) differs by +1.4 % in stride time, +1.2 % in
#: length, -0.2 % in speed; with 0.01 kg feet, 0.2 ms contact and 0.05 ms steps by -0.3 %, -0.2 %, +0.04 %
DEFAULT_TOLERANCE = {"stride_time": 0.02, "stride_length": 0.02, "mean_speed": 0.005}
LIMIT_TOLERANCE = {"stride_time": 0.005, "stride_length": 0.005, "mean_speed": 0.001}


def first_strides(params: MujocoParameters, strides: int = 1) -> tuple[list, list]:
    config, biped, section = biped_and_section()
    reference = run_layered(biped, config.control.controller(), section, PERIOD, strides)
    result, _ = run_mujoco_truth(biped, config.control.controller(), section, PERIOD, strides, params)
    assert not result.fallen and not reference.fallen
    return reference.strides, result.strides


@pytest.mark.parametrize(("params", "tolerance"), [
    (MujocoParameters(contact="model"), DEFAULT_TOLERANCE),
    (MujocoParameters(contact="model", foot_mass=0.01, substep=5e-5, contact_time_constant=2e-4), LIMIT_TOLERANCE),
], ids=["defaults", "light-foot-stiff-pin"])
def test_model_contact_follows_the_project_plant_at_the_fixed_point(params: MujocoParameters,
                                                                     tolerance: dict[str, float]) -> None:
    """The tolerance closes as the foot's mass and the pin's softness go to the model's zero."""
    reference, mujoco = first_strides(params)
    for name, tol in tolerance.items():
        ours, theirs = getattr(reference[0], name), getattr(mujoco[0], name)
        assert abs(theirs / ours - 1.0) < tol, (name, ours, theirs)


def test_the_model_contact_pins_the_foot() -> None:
    """A pinned foot stays put over its stance (under 0.2 mm), and its touchdown needs a pull (the
    horizontal impulse backwards, as the model's plastic impact)."""
    config, biped, section = biped_and_section(contact="model")
    _, plant = run_mujoco_truth(biped, config.control.controller(), section, PERIOD, 1, config.mujoco)
    assert len(plant.stats.slips) == 2 and max(abs(s) for s in plant.stats.slips) < 2e-4
    assert plant.stats.impulses[0][0] < -4.0


# failures ------------------------------------------------------------------------------------------


def test_a_non_finite_state_is_a_numerical_fall(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    from slip_sim.plants.mujoco.plant import MujocoBipedPlant

    config, biped, section = biped_and_section()
    monkeypatch.chdir(tmp_path)  # MuJoCo writes its warning to MUJOCO_LOG.TXT here
    plant = MujocoBipedPlant(biped, section, PERIOD, config.mujoco)
    plant.step((0.0, 0.0))
    plant.data.qvel[0] = math.nan
    events = plant.step((0.0, 0.0))
    assert [e.kind for e in events][-1] == "fall"
    assert plant.fallen.endswith("numerical")
    assert np.all(np.isfinite(events[-1].state)) and events[-1].state[0] > 0  # the last good state, not MuJoCo's reset
    with pytest.raises(RuntimeError, match="fallen"):
        plant.step((0.0, 0.0))
    assert "Nan, Inf or huge value" in (tmp_path / "MUJOCO_LOG.TXT").read_text()


def test_a_command_is_clipped_to_the_torque_limit() -> None:
    from slip_sim.plants.mujoco.plant import MujocoBipedPlant

    config, biped, section = biped_and_section(hip_torque_limit=100.0)
    plant = MujocoBipedPlant(biped, section, PERIOD, config.mujoco)
    plant.step((500.0, -math.inf))
    assert plant.applied == (100.0, 0.0)  # a non-finite command: no torque
    assert plant.readings().hip_efforts == pytest.approx((100.0, 0.0))


# the hardware interface -----------------------------------------------------------------------------


def test_the_estimator_and_layers_run_on_mujoco_through_the_hardware_interface() -> None:
    """config/biped_hardware.yaml's layers, fed by the estimator from MuJoCo's sensors (model contact),
    run 3 strides; the estimator sees every stride, its mean speeds within 0.02 m/s of MuJoCo's."""
    config, biped, section = biped_and_section("config/biped_hardware.yaml", contact="model")
    run, _ = run_mujoco_sensed(biped, config.control.controller(), section, PERIOD, 3, config.mujoco,
                               config.estimator or BipedEstimatorParameters())
    assert not run.result.fallen
    truth = [e.mean_speed for e in run.result.strides]
    estimated = [e.mean_speed for e in run.estimated_events if e.kind == "stride"]
    assert len(truth) == 3 and len(estimated) >= 2
    np.testing.assert_allclose(estimated[:2], truth[:2], atol=0.02)


# sim-to-sim ---------------------------------------------------------------------------------------------


def test_sim2sim_rows_and_the_physical_contacts_finding() -> None:
    """The table's rows for config/biped_hardware.yaml, 6 strides: the project's plant and MuJoCo's pinned
    contact run them; in one-sided contact the foot skids at the touchdowns (> 5 mm) and the run falls
    within them (stride 3 from ideal sensors with sub-tick events; docs/sim2sim.md)."""
    from slip_sim.analysis.sim2sim import PLANTS, Sim2SimTable, markdown_rows, run_one

    rows = [run_one("biped_hardware.yaml", plant, 6) for plant in PLANTS]
    project, model, physical = rows
    assert project.survived and model.survived and not physical.survived
    assert project.max_slip == 0.0 and model.max_slip < 5e-4 and physical.max_slip > 5e-3
    assert physical.strides < 6 and physical.fall.endswith("hip too low") and physical.contact_breaks > 10
    assert abs(np.mean(model.speeds[:2]) - np.mean(project.speeds[:2])) < 0.15  # (then it runs faster: the table)
    lines = markdown_rows(Sim2SimTable(rows))
    assert len(lines) == 5 and f"falls in stride {physical.strides}" in lines[-1]


@pytest.mark.slow
def test_stability_columns_on_the_projects_plant_and_a_fall_in_one_sided_contact() -> None:
    """From ideal sensors on the project's plant the empirical max |eig| of config/biped_speed_feedback.yaml
    is the model's 0.758 to within the fit's spread, and a -0.2 m/s drop is recovered from; in one-sided
    contact the runs fall and the row says so instead of a number."""
    from slip_sim.analysis.sim2sim import stability_markdown, stability_one

    project = stability_one("biped_speed_feedback.yaml", "project", 60)
    assert project.pairs >= 50 and abs(project.max_abs_eigenvalue - 0.758) < 0.05 + 2 * project.eigenvalue_std
    assert project.recovery is not None and 1 <= project.recovery <= 15 and not project.recovery_fall
    physical = stability_one("biped_speed_feedback.yaml", "mujoco physical", 60)
    assert physical.excited_fall and physical.recovery is None and physical.recovery_fall.endswith("hip too low")
    lines = stability_markdown([project, physical])
    assert len(lines) == 4 and "- (falls: " in lines[-1] and f"| {project.recovery} |" in lines[2]


def test_swing_retraction_moves_the_swing_legs_reference_back_before_the_expected_touchdown() -> None:
    from slip_control.laws.retraction import SwingRetraction
    from slip_sim.shared.signals import BipedObservation

    retraction = SwingRetraction(rate=2.0, window=0.01, period=1e-3, leg_kp=100.0, leg_kd=10.0, first_flight=0.02)
    torques = retraction.wrap(lambda obs: (0.0, 0.0))
    stance = BipedObservation("left", 0.0, 0.0, 2.0, 0.0, 1.8, 0.0, 3.0)
    flight = BipedObservation(None, 0.0, 0.0, 2.0, 0.0, 1.8, 0.0, 3.0)
    assert torques(stance) == (0.0, 0.0)
    early = [torques(flight) for _ in range(10)]  # 10 ms before the expected touchdown: held 20 mrad ahead
    assert all(u == (0.0, pytest.approx(-100.0 * 0.02)) for u in early[:-1])
    late = [torques(flight)[1] for _ in range(10)]  # then the reference moves back at 2 rad/s
    assert late[-1] == pytest.approx(-100.0 * 0.0 + 10.0 * 2.0)
    assert np.all(np.diff(late) > 0)


@pytest.mark.slow
def test_a_light_foot_runs_the_speed_regulator_100_strides_in_one_sided_contact() -> None:
    """docs/sim2sim.md's smallest change: with a 0.02 kg foot the layers of config/biped_hardware.yaml on
    MuJoCo's truth run 100 strides in physical contact at the commanded speed, the foot skidding."""
    config, biped, section = biped_and_section("config/biped_hardware.yaml", contact="physical", foot_mass=0.02)
    result, plant = run_mujoco_truth(biped, config.control.controller(), section, PERIOD, 100, config.mujoco)
    assert not result.fallen and len(result.strides) == 100
    speeds = [e.mean_speed for e in result.strides[-20:]]
    assert abs(float(np.mean(speeds)) - config.control.commanded_speed) < 0.02
    assert 0.02 < float(np.mean(np.abs(plant.stats.slips))) < 0.05 and plant.stats.contact_breaks > 100


@pytest.mark.slow
def test_the_shipped_mujoco_configuration_runs_one_sided_contact_through_the_estimator() -> None:
    """config/biped_mujoco.yaml (a 0.02 kg foot and the estimator's touchdown slip window): the unchanged
    layers, fed by the estimator from MuJoCo's sensors, run physical contact at the commanded speed; without
    the window the touchdown's speed comes from the skidding foot's odometry (about 3 m/s low) and the
    transition and speed regulators answer it: the run falls within a few strides (docs/sim2sim.md)."""
    from slip_sim.analysis.sim2sim import run_one

    shipped = run_one("config/biped_mujoco.yaml", "mujoco physical", 25)
    # (3.70 by stride 100)
    assert shipped.survived and abs(np.mean(shipped.speeds[-10:]) - 3.70) < 0.1 and shipped.max_slip > 0.01
    without = run_one("config/biped_mujoco.yaml", "mujoco physical", 25, {"touchdown_slip_window": 0.0})
    assert not without.survived and without.strides <= 5 and without.fall.endswith("hip too low")
