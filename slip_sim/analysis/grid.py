"""Grids, names and units shared by the sweep, basin and perturbation studies.

- :class:`Axis`: one swept quantity, ``NAME=START:STOP:N`` (N points, both ends included, STOP < START
  runs backwards) or ``NAME=V1,V2,...``.
- Configuration keys (what ``--set`` takes) in user units: :func:`numeric_keys`, :func:`current_values`.
- Section components by name: :func:`resolve_section_name` accepts the exact name or an unambiguous
  prefix (``speed`` for ``speed_mps``), so ``--x speed=...`` works for every model.
- Axis labels with units: :func:`section_label`, :func:`key_label`, :func:`quantity_label`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from slip_sim.closed_loop.registry import MODEL_SPECS
from slip_sim.config import INTEGRATOR_KEYS, ConfigError, ModelConfig, parse_assignments
from slip_sim.shared.params import specs, to_mapping, unknown_key

#: quantities of a stride (and of its fixed point) that a study can target, minimise or report
STRIDE_QUANTITIES = ("mean_speed", "cost_of_transport", "stride_time", "stride_length", "hip_work")
#: quantities that need the Jacobian of the fixed point
STABILITY_QUANTITIES = ("max_abs_eigenvalue", "contraction", "area_ratio")


@dataclass(frozen=True)
class Axis:
    """One grid axis: a name and its values (in the user's units, as given)."""

    name: str
    values: tuple[float, ...]

    @property
    def size(self) -> int:
        return len(self.values)

    def as_json(self) -> dict[str, Any]:
        return {"name": self.name, "values": list(self.values)}

    @property
    def spacing(self) -> float:
        """Distance between neighbouring values (0 for a single value; the mean for a list)."""
        if len(self.values) < 2:
            return 0.0
        return abs(self.values[-1] - self.values[0]) / (len(self.values) - 1)


def _number(text: str, flag: str, item: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise ConfigError(f"{flag} {item!r}: {text!r} is not a number") from None
    if not math.isfinite(value):
        raise ConfigError(f"{flag} {item!r}: {text!r} must be finite")
    return value


def _name_and_spec(item: str, flag: str, usage: str) -> tuple[str, str]:
    """``NAME=SPEC`` -> (NAME, SPEC), both stripped and non-empty (else a one-line :class:`ConfigError`)."""
    name, equals, spec = (part.strip() for part in item.partition("="))
    if not equals or not name or not spec:
        raise ConfigError(f"{flag} {item!r}: {usage}")
    return name, spec


def parse_axis(item: str, flag: str) -> Axis:
    """``NAME=START:STOP:N`` or ``NAME=V1,V2,...`` -> :class:`Axis` (one-line :class:`ConfigError`)."""
    usage = "expected NAME=START:STOP:N (N an integer >= 1) or NAME=V1,V2,..."
    name, spec = _name_and_spec(item, flag, usage)
    if ":" in spec:
        parts = spec.split(":")
        if len(parts) != 3:
            raise ConfigError(f"{flag} {item!r}: {usage}")
        start, stop = _number(parts[0], flag, item), _number(parts[1], flag, item)
        try:
            count = int(parts[2])
        except ValueError:
            raise ConfigError(f"{flag} {item!r}: N={parts[2]!r} must be an integer >= 1") from None
        if count < 1 or count > 1_000_000:
            raise ConfigError(f"{flag} {item!r}: N={count} must be between 1 and 1000000")
        if count == 1:
            return Axis(name, (start,))
        step = (stop - start) / (count - 1)
        values = tuple(stop if i == count - 1 else start + i * step for i in range(count))
        return Axis(name, values)
    values = tuple(_number(part.strip(), flag, item) for part in spec.split(","))
    return Axis(name, values)


def parse_value_or_axis(item: str, flag: str) -> tuple[str, float | None, Axis | None]:
    """``NAME=VALUE`` -> (name, value, None); ``NAME=START:STOP:N`` or a list -> (name, None, axis)."""
    name, spec = _name_and_spec(item, flag, "expected NAME=VALUE or NAME=START:STOP:N")
    if ":" in spec or "," in spec:
        return name, None, parse_axis(item, flag)
    return name, _number(spec, flag, item), None


# configuration keys ------------------------------------------------------------------------------


def current_values(config: ModelConfig) -> dict[str, float]:
    """Every numeric configuration key of a loaded configuration, in user (file) units."""
    out: dict[str, float] = dict(to_mapping(config.physical))
    if config.control is not None:
        out.update(to_mapping(config.control))
    integ = config.integrator
    out.update({"step": integ.step, "control_period": integ.control_period, "max_phase_time": integ.max_phase_time})
    return out


def numeric_keys(config: ModelConfig) -> tuple[str, ...]:
    return tuple(current_values(config))


def check_key(config: ModelConfig, key: str, flag: str) -> str:
    """A numeric configuration key (``section.key`` accepted), or a one-line error naming the allowed ones."""
    bare = key.split(".", 1)[1] if "." in key else key
    allowed = numeric_keys(config)
    if bare not in allowed:
        raise ConfigError(f"{flag} {key}: {unknown_key(bare, sorted(allowed), f'{config.model} numeric key')}")
    return key


def key_unit(config: ModelConfig, key: str) -> str:
    """The unit of a configuration key as the files give it ('' if dimensionless)."""
    bare = key.split(".", 1)[1] if "." in key else key
    for obj in (config.physical, config.control):
        if obj is None:
            continue
        table = specs(type(obj))
        if bare in table:
            return table[bare][1].unit
    if bare in INTEGRATOR_KEYS:
        return "" if MODEL_SPECS[config.model].dimensionless else MODEL_SPECS[config.model].time_unit
    return ""


def key_label(config: ModelConfig, key: str) -> str:
    unit = key_unit(config, key)
    if not unit:
        unit = "dimensionless" if MODEL_SPECS[config.model].dimensionless else "-"
    return f"{key} ({unit})"


# section components --------------------------------------------------------------------------------


def resolve_section_name(names: Sequence[str], name: str, flag: str) -> str:
    """The section component ``name`` (exact, or an unambiguous prefix such as ``speed``)."""
    if name in names:
        return name
    matches = [n for n in names if n.startswith(name + "_")]
    if len(matches) == 1:
        return matches[0]
    raise ConfigError(f"{flag} {name}: {unknown_key(name, names, 'section component')}")


_SUFFIX_UNITS = (("_deg_s", "deg/s"), ("_mps", "m/s"), ("_deg", "deg"), ("_rad", "rad"))


def base_name(name: str) -> str:
    """``trunk_rate_deg_s`` -> ``trunk_rate``: the section component without its unit suffix."""
    for suffix, _ in _SUFFIX_UNITS:
        if name.endswith(suffix):
            return name[: -len(suffix)]
    return name


def section_unit(model: str, name: str) -> str:
    for suffix, unit in _SUFFIX_UNITS:
        if name.endswith(suffix):
            return unit
    return "dimensionless" if MODEL_SPECS[model].dimensionless else "-"


def section_label(model: str, name: str) -> str:
    return f"{base_name(name).replace('_', ' ')} ({section_unit(model, name)})"


def quantity_label(model: str, name: str) -> str:
    si = not MODEL_SPECS[model].dimensionless
    units = {
        "mean_speed": "m/s" if si else "dimensionless",
        "cost_of_transport": "dimensionless",
        "stride_time": MODEL_SPECS[model].time_unit,
        "stride_length": "m" if si else "dimensionless",
        "hip_work": "J" if si else "dimensionless",
        "max_abs_eigenvalue": "-",
        "contraction": "eq 3.4, -",
        "area_ratio": "-",
    }
    pretty = {"max_abs_eigenvalue": "max |eigenvalue|", "cost_of_transport": "mechanical CoT",
              "contraction": "contraction r"}
    return f"{pretty.get(name, name.replace('_', ' '))} ({units.get(name, '-')})"


def user_to_internal(degrees: bool, value: float) -> float:
    return math.radians(value) if degrees else value


def internal_to_user(degrees: bool, value: float) -> float:
    return math.degrees(value) if degrees else value


def parse_named(items: Sequence[str], flag: str) -> dict[str, float]:
    """``["a=1.5", ...]`` -> ``{"a": 1.5}``: finite numbers only."""
    return {name: _number(str(value), flag, f"{name}={value}") for name, value in
            parse_assignments(items, flag).items()}


def merged(*maps: Mapping[str, object]) -> dict[str, object]:
    out: dict[str, object] = {}
    for m in maps:
        out.update(m)
    return out
