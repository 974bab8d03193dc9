"""The config schema is the one source of defaults: every settings class and config/README.md agree with it."""

from __future__ import annotations

import dataclasses
import re
from pathlib import Path

import pytest
import yaml

from smplxlite.body.anny import AnnyConversionSettings
from smplxlite.body.lite import LiteSettings
from smplxlite.body_fit import BodyFitSettings
from smplxlite.calibration import CalibrationSettings
from smplxlite.keypoints2d import AnnotsSettings, Keypoints2dSettings, OnnxWholeBodySettings, OpenPoseSettings
from smplxlite.lited import LitedSettings
from smplxlite.render import IRSensor
from smplxlite.scan import ScanSettings
from smplxlite.segmentation import SegmentationSettings
from smplxlite.settings import config_schema, schema_defaults, section_schema
from smplxlite.stereo import StereoSettings
from smplxlite.synthetic import SyntheticSettings
from smplxlite.synthetic.detector import DetectorNoise
from smplxlite.texture import TextureSettings
from smplxlite.triangulation import TriangulationSettings

REPO = Path(__file__).resolve().parents[1]
SETTINGS = [
    CalibrationSettings,
    SegmentationSettings,
    StereoSettings,
    ScanSettings,
    Keypoints2dSettings,
    AnnotsSettings,
    OpenPoseSettings,
    OnnxWholeBodySettings,
    TriangulationSettings,
    BodyFitSettings,
    LiteSettings,
    LitedSettings,
    TextureSettings,
    AnnyConversionSettings,
    DetectorNoise,
    IRSensor,
]
# fields that no key of their section holds: they come from the top level of the config
TOP_LEVEL_FIELDS = {"seed", "device"}


def _as_yaml(value):
    """A settings value as YAML writes it (tuples as lists), to compare with the schema's defaults."""
    if dataclasses.is_dataclass(value):
        return {field.name: _as_yaml(getattr(value, field.name)) for field in dataclasses.fields(value)}
    if isinstance(value, tuple):
        return [_as_yaml(item) for item in value]
    if isinstance(value, dict):
        return {key: _as_yaml(item) for key, item in value.items()}
    return value


@pytest.mark.parametrize("cls", SETTINGS, ids=lambda cls: cls.__name__)
def test_settings_fields_are_the_schema_sections_keys_with_its_defaults(cls):
    section = section_schema(cls.config_section)
    fields = {field.name for field in dataclasses.fields(cls)} - TOP_LEVEL_FIELDS
    assert fields == set(section["properties"]), cls.config_section
    defaults = cls()
    for key, default in schema_defaults(cls.config_section).items():
        if (
            isinstance(default, dict)
            and not default
            and key in section["properties"]
            and "properties" in section["properties"][key]
        ):
            assert _as_yaml(getattr(defaults, key)) == schema_defaults(f"{cls.config_section}/{key}"), key
        else:
            assert _as_yaml(getattr(defaults, key)) == default, f"{cls.config_section}.{key}"


def test_synthetic_settings_take_the_schema_defaults():
    settings = SyntheticSettings.from_config({})
    assert settings.preset.name == schema_defaults("synthetic")["preset"]
    assert (settings.rgb_noise, settings.ambient) == (
        schema_defaults("synthetic")["rgb_noise"],
        schema_defaults("synthetic")["ambient"],
    )


def test_from_config_refuses_an_unknown_key_naming_its_section():
    with pytest.raises(ValueError, match=r"config section 'scan': unknown key\(s\) voxels"):
        ScanSettings.from_config({"voxels": 0.01})
    with pytest.raises(ValueError, match=r"'keypoints2d.openpose': unknown key\(s\) weights"):
        Keypoints2dSettings.from_config({"openpose": {"weights": "x"}})


def test_from_config_fills_what_a_section_leaves_out_and_freezes_lists():
    settings = Keypoints2dSettings.from_config({"backend": "onnx", "onnx": {"mean": [0.5, 0.5, 0.5]}})
    assert settings.onnx.mean == (0.5, 0.5, 0.5) and settings.onnx.std == tuple(
        schema_defaults("keypoints2d/onnx")["std"]
    )
    assert settings.openpose == OpenPoseSettings()
    assert BodyFitSettings.from_config({}, device="cpu").iterations == tuple(schema_defaults("body_fit")["iterations"])


def _readme_tables() -> dict[str, dict[str, str]]:
    """{section path: {key: default cell}} of config/README.md's tables, by their `## \\`section\\`` headings."""
    tables, section = {}, None
    for line in (REPO / "config" / "README.md").read_text().splitlines():
        heading = re.match(r"^#+ `([a-z0-9_.]+)`\s*$", line)
        if heading:
            section = heading.group(1).replace(".", "/")
            tables.setdefault(section, {})
        elif line.startswith("## Top level"):
            section = ""
            tables.setdefault(section, {})
        elif line.startswith("#"):
            section = None
        elif section is not None and line.startswith("| `"):
            cells = [cell.strip() for cell in line.strip("|").split("|")]
            tables[section][cells[0].strip("`")] = cells[1]
    return tables


def _schema_sections(schema: dict, path: str = "") -> dict[str, dict]:
    """{section path: its properties} of every object of the schema that has named keys."""
    sections = {path: schema["properties"]}
    for key, prop in schema["properties"].items():
        if prop.get("type") == "object" and "properties" in prop:
            sections.update(_schema_sections(prop, f"{path}/{key}".strip("/")))
    return sections


def test_config_readme_lists_every_key_of_the_schema_with_its_default():
    tables = _readme_tables()
    for section, properties in _schema_sections(config_schema()).items():
        assert section in tables, f"config/README.md has no table of `{section.replace('/', '.')}`"
        nested = {key for key, prop in properties.items() if prop.get("type") == "object" and "properties" in prop}
        assert set(tables[section]) == set(properties) - nested, section
        for key, cell in tables[section].items():
            single = re.fullmatch(r"`([^`]*)`", cell)
            if single and "default" in properties[key]:
                assert yaml.safe_load(single.group(1)) == properties[key]["default"], (
                    f"{section}.{key}: README says {cell}"
                )


def test_the_tiny_run_uses_the_easy_detector():
    tiny = yaml.safe_load((REPO / "config" / "tiny" / "config.yaml").read_text())
    easy = yaml.safe_load((REPO / "config" / "detectors" / "easy.yaml").read_text())
    assert tiny["synthetic"]["detector"] == easy["synthetic"]["detector"]
    assert set(easy) == {"synthetic"} and set(easy["synthetic"]) == {"detector"}
    detector = SyntheticSettings.from_config(easy["synthetic"]).detector
    assert detector.bias == 0 and detector.occluded_error == 0 and detector.limb_swap == 0


def test_the_default_config_file_sets_only_keys_of_the_schema():
    config = yaml.safe_load((REPO / "config" / "config.yaml").read_text())
    properties = config_schema()["properties"]
    assert set(config) <= set(properties)
