"""Settings of the stages from the validated config. The config schema (`schemas/config.schema.yaml` in this
package) is the one source of every default: config/config.yaml sets only what differs, Snakemake fills the rest
from the schema when it validates, and each stage's settings class takes its field defaults from the same schema.

A settings class is declared with `@schema_settings("section")` (a path such as "keypoints2d/openpose" for nested
sections): a frozen dataclass whose fields without a default in the class take the schema section's default (lists
become tuples); a field that is no key of the section (seed, device) takes the top-level key of its name. Every
class builds from a config section the same way, `Class.from_config(section, **extra)`, which refuses keys the
class does not know, naming the section.
"""

from __future__ import annotations

import copy
import dataclasses
import inspect
import typing
from functools import lru_cache
from pathlib import Path

import yaml

CONFIG_SCHEMA = Path(__file__).with_name("schemas") / "config.schema.yaml"


@lru_cache(maxsize=1)
def config_schema() -> dict:
    """The config schema (JSON Schema as YAML), read once."""
    return yaml.safe_load(CONFIG_SCHEMA.read_text())


def section_schema(section: str) -> dict:
    """The schema of a config section: `section` is a key path such as 'scan' or 'keypoints2d/openpose'."""
    schema = config_schema()
    for key in section.split("/"):
        try:
            schema = schema["properties"][key]
        except KeyError:
            raise KeyError(f"the config schema has no section '{section}'") from None
    return schema


def schema_defaults(section: str) -> dict:
    """{key: default} of a config section's keys, as the schema gives them (YAML values)."""
    return {
        key: prop["default"] for key, prop in section_schema(section).get("properties", {}).items() if "default" in prop
    }


def schema_settings(section: str, required: tuple[str, ...] = ()):
    """Class decorator: a frozen dataclass whose defaults come from the config schema's `section`, with
    `from_config` unless the class defines its own. Fields that carry a default in the class (nested settings) keep
    it; fields named in `required` get none."""

    def decorate(cls):
        defaults = schema_defaults(section)
        top_level = _top_level_defaults()
        for name in inspect.get_annotations(cls):
            if name in cls.__dict__ or name in required:
                continue
            if name in defaults:
                default = defaults[name]
            elif name in top_level:
                default = top_level[name]
            else:
                raise TypeError(
                    f"{cls.__name__}.{name}: the config schema gives no default in '{section}' or at the top"
                )
            setattr(cls, name, _field_default(_frozen(default)))
        cls = dataclasses.dataclass(frozen=True)(cls)
        cls.config_section = section
        if "from_config" not in cls.__dict__:
            cls.from_config = classmethod(_from_config)
        return cls

    return decorate


def config_values(section: dict) -> dict:
    """A config section as keyword arguments of a settings dataclass: YAML lists become tuples (the frozen
    dataclasses' pair and size fields), everything else is passed as it is."""
    return {key: _frozen(value) for key, value in section.items()}


def _top_level_defaults() -> dict:
    """{key: default} of the config's top-level keys that are plain values (seed, device, ...)."""
    return {
        key: prop["default"]
        for key, prop in config_schema()["properties"].items()
        if "default" in prop and not isinstance(prop["default"], dict)
    }


def _from_config(cls, section: dict | None = None, **extra):
    """Settings from a validated config section (keys left out take the schema's defaults) and `extra` fields."""
    section = dict(section or {})
    names = {field.name for field in dataclasses.fields(cls)}
    unknown = sorted(set(section) - names)
    if unknown:
        raise ValueError(
            f"config section '{cls.config_section.replace('/', '.')}': unknown key(s) {', '.join(unknown)}"
        )
    hints = typing.get_type_hints(cls)
    values = {}
    for key, value in section.items():
        kind = hints.get(key)
        if isinstance(value, dict) and hasattr(kind, "from_config"):
            values[key] = kind.from_config(value)
        else:
            values[key] = _frozen(value)
    return cls(**values, **extra)


def _frozen(value):
    """YAML lists as tuples, also inside dicts (frozen dataclasses hash and compare them)."""
    if isinstance(value, list):
        return tuple(_frozen(item) for item in value)
    if isinstance(value, dict):
        return {key: _frozen(item) for key, item in value.items()}
    return value


def _field_default(value):
    if isinstance(value, dict):
        return dataclasses.field(default_factory=lambda: copy.deepcopy(value))
    return value
