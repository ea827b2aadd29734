"""The one configuration file: every section validated by pydantic, loaded once and passed down.

Each package owns the model of its section (``planning.config``, ``sim_hw.config``); this module
composes them and turns validation errors into messages that name the key, the expected type or
range, and the value found.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import yaml
from pydantic import Field, ValidationError

from behaviours.config import MissionConfig
from core.config import Strict
from core.yaml_file import read_yaml_file
from perception.config import PerceptionConfig
from perception.rules_config import RulesConfig
from planning.config import PlanningConfig, RobotConfig
from sim_hw.config import SimConfig
from sim_hw.faults import FaultSpecError, parse_fault

DEFAULT_CONFIG_PATH = Path(__file__).resolve().parent.parent / "config" / "default.yaml"


class Config(Strict):
    """Root of ``config/default.yaml``."""

    robot: RobotConfig = RobotConfig()
    planning: PlanningConfig = PlanningConfig()
    perception: PerceptionConfig = PerceptionConfig()
    rules: RulesConfig = RulesConfig()
    mission: MissionConfig = MissionConfig()
    sim: SimConfig = SimConfig()
    report_dir: str | None = Field(None, description="where missions write their report (null: none)")


class ConfigError(ValueError):
    """The configuration is invalid; the message lists each bad key."""


def _format_errors(err: ValidationError, source: str, prefix: str = "") -> str:
    """The message of a validation error: one line for one bad key, else a line per key (``prefix`` leads each key,
    e.g. ``ros2.`` for a section validated on its own)."""
    lines = [f"{source}: invalid configuration"]
    for e in err.errors():
        key = prefix + (".".join(str(p) for p in e["loc"]) or "(root)")
        value = e.get("input")
        shown = repr(value)
        if len(shown) > 60:
            shown = shown[:57] + "..."
        msg = e["msg"].removeprefix("Value error, ")
        if e["type"] == "extra_forbidden":
            msg = "unknown key (check the spelling against config/default.yaml)"
            lines.append(f"  {key}: {msg}")
        else:
            lines.append(f"  {key}: {msg} (got {shown})")
    if len(lines) == 2:  # one bad key: one line
        return f"{lines[0]}: {lines[1].strip()}"
    return "\n".join(lines)


def config_from_dict(data: Any, source: str = "config") -> Config:
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise ConfigError(f"{source}: expected a mapping at the top level, got {type(data).__name__}")
    try:
        cfg = Config.model_validate(data)
    except ValidationError as e:
        raise ConfigError(_format_errors(e, source)) from None
    _check_faults(cfg, source)
    return cfg


def _check_faults(cfg: Config, source: str) -> None:
    """Every ``sim.faults`` entry parses (a bad one is refused with the config, not when the fake first meets it)."""
    for i, text in enumerate(cfg.sim.faults):
        try:
            parse_fault(text)
        except FaultSpecError as e:
            raise ConfigError(f"{source}: invalid configuration: sim.faults[{i}]: {e}") from None


def read_config_data(path: str | Path | None = None,
                     overrides: dict[str, Any] | None = None) -> tuple[dict[str, Any], str]:
    """The raw mapping of a YAML config file (empty when path is None) with dotted-key overrides applied, and
    its source name for error messages. ConfigError (one line naming the file) for a missing, unreadable, binary or
    non-UTF-8 file, a directory, bad YAML or a non-mapping."""
    data: dict[str, Any] = {}
    source = "defaults"
    if path is not None:
        source = str(Path(path))
        loaded = read_yaml_file(path, "config file", ConfigError)
        if loaded is not None and not isinstance(loaded, dict):
            raise ConfigError(f"{source}: expected a mapping at the top level, got {type(loaded).__name__}")
        data = loaded or {}
    for key, value in (overrides or {}).items():
        node = data
        parts = key.split(".")
        for part in parts[:-1]:
            node = node.setdefault(part, {})
            if not isinstance(node, dict):
                raise ConfigError(f"{source}: {key}: {part} is not a section")
        node[parts[-1]] = value
    return data, source


def load_config(path: str | Path | None = None, overrides: dict[str, Any] | None = None) -> Config:
    """Load a YAML config (defaults when path is None) and apply dotted-key overrides."""
    return config_from_dict(*read_config_data(path, overrides))


def default_yaml_text() -> str:
    """The defaults as YAML (used to check that config/default.yaml and the models agree)."""
    return yaml.safe_dump(Config().model_dump(mode="json"), sort_keys=False)


def _yaml_scalar(v: Any) -> str:
    if isinstance(v, list | tuple):
        return "[" + ", ".join(_yaml_scalar(x) for x in v) + "]"
    return yaml.safe_dump(v, default_flow_style=True).strip().removesuffix("...").strip()


def commented_defaults(model: type[Strict] = Config, indent: int = 0, instance: Strict | None = None) -> str:
    """YAML of every default with its description as a comment (the text of config/default.yaml). Nested
    sections are written from the parent's default instance (a field ``x: Sub = Sub(a=2)`` gives ``a: 2``)."""
    out: list[str] = []
    pad = "  " * indent
    if indent == 0:
        out.append("# vineprune configuration: every parameter with its unit. Generated from the pydantic")
        out.append("# models by `vineprune config defaults`; a test keeps this file and the models in step.")
    inst = instance if instance is not None else model()
    for name, field in model.model_fields.items():
        value = getattr(inst, name)
        desc = field.description or ""
        if not desc and isinstance(value, Strict):
            doc = (type(value).__doc__ or "").strip()
            desc = doc.splitlines()[0] if doc else ""
        if isinstance(value, Strict):
            out.append(f"{pad}{name}:" + (f"  # {desc}" if desc else ""))
            out.append(commented_defaults(type(value), indent + 1, value))
        else:
            dumped = inst.model_dump(mode="json")[name]
            if isinstance(dumped, list) and any(isinstance(x, dict) for x in dumped):  # e.g. a decision table
                out.append(f"{pad}{name}:" + (f"  # {desc}" if desc else ""))
                block = yaml.safe_dump(dumped, default_flow_style=None, sort_keys=False, width=110)
                out.extend(f"{pad}  {line}" for line in block.rstrip().splitlines())
            else:
                out.append(f"{pad}{name}: {_yaml_scalar(dumped)}" + (f"  # {desc}" if desc else ""))
    return "\n".join(out) + ("\n" if indent == 0 else "")
