"""Configuration files and validated parameters: every bad value names its key."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from slip_sim.config import ConfigError, load_config
from slip_sim.models.actuated_slip import ActuatedSlipParameters
from slip_sim.shared.params import ParameterError, from_mapping, to_mapping

from support import CONFIG

SHIPPED = sorted(p.name for p in CONFIG.glob("*.yaml"))


def test_every_issue_config_is_shipped() -> None:
    wanted = {"actuated_slip.yaml", "biped.yaml", "biped_table51.yaml"} | {
        f"trunk_slip_case_{c}.yaml" for c in ("a", "b", "c", "d", "combined")
    }
    assert wanted <= set(SHIPPED)


@pytest.mark.parametrize("name", SHIPPED)
def test_shipped_configs_load(name: str) -> None:
    config = load_config(CONFIG / name)
    assert config.model in ("actuated-slip", "trunk-slip", "biped")
    assert config.guess


def test_degrees_in_files_radians_in_code() -> None:
    config = load_config(CONFIG / "actuated_slip.yaml")
    assert config.physical.landing_angle == pytest.approx(math.radians(65.0), abs=1e-15)
    assert to_mapping(config.physical)["landing_angle_deg"] == pytest.approx(65.0, abs=1e-12)


@pytest.mark.parametrize(
    "config, key, value, fragment",
    [
        ("trunk_slip_case_d.yaml", "mass", -80.0, "(0, 100000) kg"),
        ("trunk_slip_case_d.yaml", "stiffness", 0.0, "(0, 1e+08)"),
        ("trunk_slip_case_d.yaml", "damping", float("nan"), "finite"),
        ("trunk_slip_case_d.yaml", "landing_angle_deg", 95.0, "(0, 90)"),
        ("trunk_slip_case_d.yaml", "landing_angle_deg", 0.0, "(0, 90)"),
        ("actuated_slip.yaml", "relative_stiffness", -3.0, "(0, 10000)"),
        ("actuated_slip.yaml", "landing_angle_deg", 90.0, "(0, 90)"),
        ("actuated_slip.yaml", "damping_ratio", "lots", "expected a number"),
        ("biped.yaml", "body_mass", -55.0, ""),
        ("biped.yaml", "stiffness", 0.0, ""),
    ],
)
def test_bad_values_name_the_key_value_and_range(config: str, key: str, value: object, fragment: str) -> None:
    with pytest.raises(ConfigError) as info:
        load_config(CONFIG / config, overrides={key: value})
    message = str(info.value)
    assert key in message
    assert fragment in message
    assert "\n" not in message


def test_unknown_keys(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="--set velocity: unknown actuated-slip key 'velocity'"):
        load_config(CONFIG / "actuated_slip.yaml", overrides={"velocity": 1.0})
    bad = tmp_path / "bad.yaml"
    bad.write_text("model: actuated-slip\nphysical:\n  relative_stiffnes: 10\n")
    with pytest.raises(ConfigError, match="relative_stiffnes"):
        load_config(bad)
    bad.write_text("model: actuated-slip\nextras: {}\n")
    with pytest.raises(ConfigError, match="extras"):
        load_config(bad)


def test_a_typo_lists_every_accepted_key_and_suggests_the_nearest(tmp_path: Path) -> None:
    """The control section's switches (speed_regulator, transition_regulator) are accepted keys, so they are
    listed; the nearest key is suggested, in the file's errors and in --set's."""
    from slip_control.laws.biped import BipedControlParameters
    from slip_sim.shared.params import specs

    bad = tmp_path / "typo.yaml"
    bad.write_text((CONFIG / "biped_speed_regulator.yaml").read_text().replace("speed_regulator:", "speed_regulatr:"))
    with pytest.raises(ConfigError) as info:
        load_config(bad)
    message = str(info.value)
    assert message.startswith(f"{bad} [control]: unknown key 'speed_regulatr' (did you mean 'speed_regulator'?); ")
    listed = message.partition("; allowed: ")[2].split(", ")
    assert listed == sorted([*specs(BipedControlParameters), "speed_regulator", "transition_regulator"])
    with pytest.raises(ConfigError,
                       match=r"--set stifness: unknown biped key 'stifness' \(did you mean 'stiffness'\?\)"):
        load_config(CONFIG / "biped.yaml", overrides={"stifness": 1.0})
    bad.write_text("model: biped\nphysicals: {}\n")
    with pytest.raises(ConfigError, match=r"unknown section 'physicals' \(did you mean 'physical'\?\)"):
        load_config(bad)


@pytest.mark.parametrize(
    "source, section, replaced, fragment",
    [
        ("biped.yaml", "physical", ("stiffness: 22000.0", "stiffness: .nan"), "stiffness=nan: must be a finite number"),
        ("biped.yaml", "control", ("leg_kp: 280.0", "leg_kp: .inf"), "leg_kp=inf: must be a finite number"),
        ("biped.yaml", "control", ("leg_kp: 280.0", "leg_kp: 100000.0"), "leg_kp=100000 is outside"),
        ("trunk_slip_case_d.yaml", "control", ("feedback_case: d", "feedback_case: e"), "feedback_case='e'"),
        ("biped_sensed.yaml", "sensors", ("encoder_noise_deg: ", "encoder_noise_deg: -1 #"), "encoder_noise_deg=-1"),
    ],
)
def test_every_bad_value_in_a_file_names_the_file_and_section(tmp_path: Path, source: str, section: str,
                                                              replaced: tuple[str, str], fragment: str) -> None:
    text = (CONFIG / source).read_text()
    assert replaced[0] in text
    path = tmp_path / source
    path.write_text(text.replace(replaced[0], replaced[1], 1))
    with pytest.raises(ConfigError) as info:
        load_config(path)
    assert str(info.value).startswith(f"{path} [{section}]: {fragment}"), str(info.value)


@pytest.mark.parametrize(
    "text, fragment",
    [
        ("model: [unclosed", "malformed YAML"),
        ("- a list", "mapping"),
        ("model: hopper", "hopper"),
        ("model: actuated-slip\nintegrator: {control_mode: fast, step: 0.001}\n", "control_mode"),
        ("model: actuated-slip\nintegrator: {step: -1}\n", "step"),
        ("model: trunk-slip\ncontrol: {feedback_case: e}\nintegrator: {step: 0.001}\n", "feedback_case"),
    ],
)
def test_malformed_files(tmp_path: Path, text: str, fragment: str) -> None:
    path = tmp_path / "c.yaml"
    path.write_text(text)
    with pytest.raises(ConfigError, match=fragment):
        load_config(path)


def test_dataclass_validates_on_creation() -> None:
    with pytest.raises(ParameterError, match="relative_stiffness"):
        ActuatedSlipParameters(relative_stiffness=float("inf"))
    with pytest.raises(ParameterError, match="landing_angle_deg"):
        from_mapping(ActuatedSlipParameters, {"landing_angle_deg": -5})


def test_a_file_is_parsed_once_and_an_edited_file_again(tmp_path: Path) -> None:
    """read_yaml parses a file's text once (a study builds its model for every trial value from one
    file); a caller changing its copy does not change the next read, and a file rewritten in place, at
    the same size, is read afresh."""
    from slip_sim.config import read_yaml

    path = tmp_path / "a.yaml"
    path.write_text((CONFIG / "actuated_slip.yaml").read_text())
    first = read_yaml(path)
    first["physical"]["relative_stiffness"] = -1.0
    assert read_yaml(path)["physical"]["relative_stiffness"] != -1.0
    assert load_config(path).physical.relative_stiffness > 0
    text = path.read_text()
    value = str(read_yaml(path)["physical"]["relative_stiffness"])
    other = str(float(value) + 1.0)
    edited = text.replace(f"relative_stiffness: {value}", f"relative_stiffness: {other}", 1)
    assert edited != text and len(edited) == len(text)
    path.write_text(edited)
    assert load_config(path).physical.relative_stiffness == float(other)
