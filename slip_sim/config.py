"""Model configurations: YAML files in ``config/`` -> validated parameter objects -> simulators.

A configuration file has a ``model`` key and sections::

    model: trunk-slip            # actuated-slip | trunk-slip | biped
    physical: {...}              # the model's physical parameters (Table 4.1, 5.1, ...)
    control: {...}               # gains and references of the control laws
    guess: {...}                 # a fixed-point guess, named section components
    integrator: {step: ..., control_mode: continuous|sampled, control_period: ...}
    sensors: {...}               # biped only, optional: the sensor models (docs/sensing.md)
    estimator: {...}             # biped only, optional: the state estimator's settings
    interface: truth             # biped only: truth (default) | hardware (docs/hardware.md)
    terrain: {positions: [...], heights: [...], slope_deg: ...}   # optional: the ground of a run
    mujoco: {...}                # biped only, optional: the MuJoCo plant's settings (docs/sim2sim.md)

Angles are degrees in files (keys end in ``_deg``), radians in code. ``--set KEY=VALUE`` overrides a key
in whichever section holds it (keys are unique across sections). Every problem raises
:class:`ConfigError` with one line that names the file, the key, the value and what is allowed.
"""

from __future__ import annotations

import copy
import math
import sys
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from slip_sim.closed_loop.registry import MODEL_SPECS
from slip_sim.models.hybrid import ControlMode, IntegratorSettings
from slip_sim.models.terrain import Terrain, terrain_from_section
from slip_sim.shared.errors import ConfigError
from slip_sim.shared.params import ParameterError, from_mapping, specs, unknown_key

MODELS = tuple(MODEL_SPECS)
DEFAULT_CONFIG = {name: spec.default_config for name, spec in MODEL_SPECS.items()}
SECTIONS = ("physical", "control", "guess", "integrator", "sensors", "estimator", "terrain", "mujoco")
#: the optional sections of a run from sensors (the registry's ``sensors`` / ``estimator`` dataclasses)
SENSING_SECTIONS = ("sensors", "estimator")
INTEGRATOR_KEYS = ("step", "control_mode", "control_period", "max_phase_time")
#: what the simulator node publishes to the control layers: the model's state (``truth``), or what a
#: ros2_control robot's sensors give, through the state estimator (``hardware``; the biped)
INTERFACES = ("truth", "hardware")


#: where every command's default output goes (bags, study directories, figures, benchmark tables): one
#: directory of the working directory, ignored by git; an explicit --out (or --bag) path is used as given
OUTPUT_DIR = Path("runs")


def default_output(name: str) -> Path:
    """The default path of a command's output ``name``: :data:`OUTPUT_DIR` / ``name``."""
    return OUTPUT_DIR / name


PACKAGE = "slip_biped"
#: a path inside the package's share directory, wherever it is installed (as in ROS's package:// URIs)
PACKAGE_PREFIX = f"package://{PACKAGE}/"


def share_dir() -> Path:
    """The package's files (``config/``): the checkout's root; else a colcon install's share directory
    (found through ``AMENT_PREFIX_PATH``); else a pip install's ``share/slip_biped``."""
    import os

    here = Path(__file__).resolve().parent.parent
    if (here / "config").is_dir():
        return here
    candidates = [Path(prefix) / "share" / PACKAGE for prefix in os.environ.get("AMENT_PREFIX_PATH", "").split(":")
                  if prefix]
    candidates.append(Path(sys.prefix) / "share" / PACKAGE)
    for candidate in candidates:
        if (candidate / "config").is_dir():
            return candidate
    raise ConfigError(f"cannot find the package's config directory (looked in {here}, "
                      f"{', '.join(str(c) for c in candidates)})")


def config_dir() -> Path:
    """The directory holding the shipped configuration files."""
    return share_dir() / "config"


def resolve_config_path(path: str | Path) -> Path:
    """``package://slip_biped/config/X.yaml`` -> that file of the installed or checked-out package; a bare
    file name that is not in the working directory but is a shipped configuration -> the shipped one;
    anything else unchanged (so a missing file is reported by its own name)."""
    text = str(path)
    if text.startswith(PACKAGE_PREFIX):
        return share_dir() / text[len(PACKAGE_PREFIX):]
    candidate = Path(text)
    if not candidate.exists() and candidate.name == text:
        try:
            shipped = config_dir() / text
        except ConfigError:
            return candidate
        if shipped.is_file():
            return shipped
    return candidate


@dataclass
class ModelConfig:
    """A loaded, validated configuration (everything in internal units except ``raw``)."""

    model: str
    physical: Any
    control: Any
    guess: dict[str, float]
    integrator: IntegratorSettings
    source: str
    raw: dict[str, Any] = field(default_factory=dict)
    #: the sensor models and the estimator when the file has a ``sensors`` or ``estimator`` section
    #: (both are built then, missing keys at their defaults), else None: the layers read the truth
    sensors: Any = None
    estimator: Any = None
    interface: str = "truth"  # one of INTERFACES
    #: the ground of a run (tick plants, ROS runs) in the run's frame: x = 0 at the start's stance foot
    #: (one-leg models) or hip (the biped); flat when the file has no ``terrain`` section. Stride-map
    #: studies are on flat ground.
    terrain: Terrain = field(default_factory=Terrain)
    #: the MuJoCo plant's settings (``slip_sim.plants.mujoco.params.MujocoParameters``; the defaults when the
    #: file has no ``mujoco`` section), None for a model without a MuJoCo plant
    mujoco: Any = None


def _parse_value(text: str) -> object:
    try:
        value = yaml.safe_load(text)
    except yaml.YAMLError:
        return text
    return value


def parse_assignments(items: Iterable[str], flag: str) -> dict[str, object]:
    """``["a=1", "b=x"]`` -> ``{"a": 1, "b": "x"}``; malformed items raise :class:`ConfigError`."""
    out: dict[str, object] = {}
    for item in items:
        if "=" not in item:
            raise ConfigError(f"{flag} {item!r}: expected NAME=VALUE")
        name, _, text = item.partition("=")
        name = name.strip()
        if not name:
            raise ConfigError(f"{flag} {item!r}: empty NAME")
        out[name] = _parse_value(text.strip())
    return out


#: parsed YAML by its text: a study builds its model afresh from one file for every trial value of a free
#: parameter, and parsing that file again was most of a constrained point's time (reading it is cheap)
_PARSED: dict[str, Any] = {}


def read_yaml(path: Path) -> dict[str, Any]:
    """The mapping in a YAML file (a copy the caller may change); the same text is parsed once."""
    try:
        text = path.read_text()
    except FileNotFoundError:
        raise ConfigError(f"{path}: no such file") from None
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read ({exc.strerror})") from None
    if text not in _PARSED:
        try:
            parsed = yaml.safe_load(text)
        except yaml.YAMLError as exc:
            mark = getattr(exc, "problem_mark", None)
            where = f" at line {mark.line + 1}" if mark is not None else ""
            raise ConfigError(f"{path}: malformed YAML{where}") from None
        if len(_PARSED) >= 64:
            _PARSED.clear()
        _PARSED[text] = parsed
    data = copy.deepcopy(_PARSED[text])
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: expected a mapping with a 'model' key at the top level")
    return data


def load_config(
    path: str | Path | None = None,
    *,
    model: str | None = None,
    overrides: Mapping[str, object] | None = None,
    guess_overrides: Mapping[str, object] | None = None,
) -> ModelConfig:
    """Load and validate a configuration; ``model`` alone loads that model's shipped default."""
    if model is not None and model not in MODELS:
        raise ConfigError(f"unknown model {model!r}; choose one of: {', '.join(MODELS)}")
    if path is None:
        if model is None:
            raise ConfigError("give a model or a configuration file")
        path = config_dir() / DEFAULT_CONFIG[model]
    path = resolve_config_path(path)
    data = read_yaml(path)
    where = str(path)
    file_model = data.get("model")
    if file_model not in MODELS:
        raise ConfigError(f"{where}: model={file_model!r} is unknown; choose one of: {', '.join(MODELS)}")
    if model is not None and file_model != model:
        raise ConfigError(f"{where}: is a {file_model} configuration, not {model}")
    for key in data:
        if key not in ("model", "interface") and key not in SECTIONS:
            raise ConfigError(f"{where}: {unknown_key(key, ('model', 'interface', *SECTIONS), 'section')}")
    interface = data.get("interface", "truth")
    if interface not in INTERFACES:
        raise ConfigError(f"{where}: interface={interface!r}; allowed: {', '.join(INTERFACES)}")
    sections: dict[str, dict[str, object]] = {}
    for name in SECTIONS:
        value = data.get(name) or {}
        if not isinstance(value, dict):
            raise ConfigError(f"{where}: section {name!r} must be a mapping")
        sections[name] = dict(value)
    physical_cls, control_cls = MODEL_SPECS[file_model].physical, MODEL_SPECS[file_model].control
    owners: dict[str, str] = {key: "physical" for key in specs(physical_cls)}
    if control_cls is not None:
        owners.update({key: "control" for key in specs(control_cls)})
        owners.update({key: "control" for key in getattr(control_cls, "TEXT_KEYS", ())})
    owners.update({key: "integrator" for key in INTEGRATOR_KEYS})
    spec = MODEL_SPECS[file_model]
    if spec.mujoco is not None:
        owners.update({key: "mujoco" for key in [*specs(spec.mujoco), *getattr(spec.mujoco, "TEXT_KEYS", ())]})
    elif sections["mujoco"]:
        raise ConfigError(f"{where}: {file_model} has no 'mujoco' section (the MuJoCo plant is the biped's)")
    for sensing_section in SENSING_SECTIONS:
        cls = getattr(spec, sensing_section)
        if cls is not None:
            owners.update({key: sensing_section for key in specs(cls)})
        elif sections[sensing_section]:
            raise ConfigError(f"{where}: {file_model} has no {sensing_section!r} section "
                              "(sensing is modelled for the biped)")
    for key, value in (overrides or {}).items():
        section = key.split(".", 1)[0] if "." in key else owners.get(key)
        bare = key.split(".", 1)[1] if "." in key else key
        if section is None or section not in SECTIONS:
            raise ConfigError(f"--set {key}: {unknown_key(key, sorted(owners), f'{file_model} key')}")
        sections[section][bare] = value
    guess_raw = dict(sections["guess"])
    guess_raw.update(guess_overrides or {})
    guess: dict[str, float] = {}
    for key, value in guess_raw.items():
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            raise ConfigError(f"{where}: guess {key}={value!r} must be a finite number")
        guess[key] = float(value)
    try:
        physical: Any = from_mapping(physical_cls, sections["physical"], f"{where} [physical]")
        if control_cls is not None:
            try:
                control: Any = control_cls.from_section(sections["control"], f"{where} [control]")
            except ParameterError as exc:  # (a check after from_mapping, e.g. feedback_case, names no file)
                text = str(exc)
                raise ParameterError(text if text.startswith(where) else f"{where} [control]: {text}") from None
        elif sections["control"]:
            raise ConfigError(f"{where}: {file_model} has no 'control' section (put keys under physical)")
        else:
            control = None
        integrator = _integrator(sections["integrator"], where)
        sensing: list[Any] = [None, None]
        if interface == "hardware" and spec.sensors is None:
            raise ConfigError(f"{where}: interface=hardware: {file_model} has no sensor models (the biped has)")
        if spec.sensors is not None and spec.estimator is not None and (
                interface == "hardware" or any(sections[s] for s in SENSING_SECTIONS)):
            sensing = [from_mapping(spec.sensors, sections["sensors"], f"{where} [sensors]"),
                       from_mapping(spec.estimator, sections["estimator"], f"{where} [estimator]")]
        mujoco = None
        if spec.mujoco is not None:
            mujoco = spec.mujoco.from_section(sections["mujoco"], f"{where} [mujoco]")
            try:
                mujoco.substeps(integrator.control_period)
            except ParameterError as exc:
                raise ParameterError(f"{where} [mujoco]: {exc}") from None
    except ParameterError as exc:  # (each names the file and section)
        raise ConfigError(str(exc)) from None
    terrain = terrain_from_section(sections["terrain"] or None, where, spec.leg_length(physical))
    raw = {"model": file_model, "interface": interface, **{name: sections[name] for name in SECTIONS}}
    return ModelConfig(file_model, physical, control, guess, integrator, where, raw, sensing[0], sensing[1], interface,
                       terrain, mujoco)


def _integrator(section: Mapping[str, object], where: str) -> IntegratorSettings:
    kwargs: dict[str, Any] = {}
    for key, value in section.items():
        if key not in INTEGRATOR_KEYS:
            raise ConfigError(f"{where} [integrator]: {unknown_key(key, INTEGRATOR_KEYS)}")
        if key == "control_mode":
            try:
                kwargs[key] = ControlMode(value)
            except ValueError:
                raise ConfigError(
                    f"{where} [integrator]: control_mode={value!r}; allowed: continuous, sampled"
                ) from None
            continue
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not (math.isfinite(value) and value > 0):
            raise ConfigError(f"{where} [integrator]: {key}={value!r} must be a finite number > 0")
        kwargs[key] = float(value)
    if "step" not in kwargs:
        raise ConfigError(f"{where} [integrator]: 'step' is required")
    return IntegratorSettings(**kwargs)
