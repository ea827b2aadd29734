from __future__ import annotations

from pathlib import Path

import pytest

from mission.config import DEFAULT_CONFIG_PATH, Config, ConfigError, commented_defaults, load_config


def test_default_yaml_is_generated_from_the_models() -> None:
    assert DEFAULT_CONFIG_PATH.read_text() == commented_defaults(), (
        "config/default.yaml is out of date: run `vineprune config defaults > config/default.yaml`"
    )
    assert load_config(DEFAULT_CONFIG_PATH) == Config()


def test_every_parameter_has_a_comment() -> None:
    lines = commented_defaults().splitlines()
    block = None  # indentation of a key whose value is a list of mappings (a table): its rows are data
    for i, line in enumerate(lines):
        if line.startswith("#") or not line.strip():
            continue
        indent = len(line) - len(line.lstrip())
        if block is not None and indent > block:
            continue
        block = None
        assert "#" in line, f"parameter without a description: {line!r}"
        nxt = lines[i + 1] if i + 1 < len(lines) else ""
        if line.split("#")[0].rstrip().endswith(":") and nxt.lstrip().startswith("- "):
            block = indent


def _write(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "c.yaml"
    p.write_text(text)
    return p


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("sim:\n  camera:\n    width: abc\n", ["sim.camera.width", "integer", "'abc'"]),
        ("sim:\n  camera:\n    width: 2\n", ["sim.camera.width", "greater than or equal to 16"]),
        ("sim:\n  depth_noise:\n    flying_p: 1.5\n", ["sim.depth_noise.flying_p", "less than or equal to 1"]),
        ("robot:\n  shears:\n    tcp_ofset_m: 0.2\n", ["robot.shears.tcp_ofset_m", "unknown key"]),
        ("sim:\n  procedural:\n    cane_diameter_mm: [20, 4]\n", ["cane_diameter_mm", "lower bound 20.0 is above"]),
        ("robot:\n  named:\n    detect: [0, 0, 0]\n", ["robot.named.detect"]),
        ("- a\n- b\n", ["expected a mapping"]),
        ("sim: [1, 2\n", ["not valid YAML"]),
    ],
)
def test_bad_values_name_the_key(tmp_path: Path, text: str, expected: list[str]) -> None:
    with pytest.raises(ConfigError) as e:
        load_config(_write(tmp_path, text))
    for part in expected:
        assert part in str(e.value), str(e.value)


def test_missing_file_and_overrides(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="does not exist"):
        load_config(tmp_path / "nope.yaml")
    cfg = load_config(None, {"sim.seed": 5, "sim.camera.width": 320})
    assert cfg.sim.seed == 5 and cfg.sim.camera.width == 320
    with pytest.raises(ConfigError, match="sim.seed"):
        load_config(None, {"sim.seed": -1})
