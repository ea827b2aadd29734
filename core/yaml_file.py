"""Reading a YAML file a user names: every way the file can be wrong becomes one line naming it."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import yaml


def _yaml_problem(e: yaml.YAMLError) -> str:
    """One line of a YAML error: where (line, column) and what."""
    mark = getattr(e, "problem_mark", None)
    problem = getattr(e, "problem", None) or str(e).splitlines()[0]
    if mark is not None:
        return f"line {mark.line + 1}, column {mark.column + 1}: {problem}"
    return problem


def read_yaml_file(path: str | Path, what: str, error: type[ValueError]) -> Any:
    """The parsed content of the YAML file ``path`` (``what`` names it in messages, e.g. "config file").

    Raises ``error`` with one line naming the file when it is missing, a directory or other non-regular file,
    unreadable, binary or not UTF-8 text, or not valid YAML. The caller checks the shape of what it gets."""
    p = Path(path)
    if not p.exists():
        raise error(f"{p}: {what} does not exist")
    if p.is_dir():
        raise error(f"{p}: is a directory, expected a {what}")
    if not p.is_file():
        raise error(f"{p}: not a regular file, expected a {what}")
    try:
        raw = p.read_bytes()
    except OSError as e:
        raise error(f"{p}: cannot read the {what}: {e.strerror or e}") from None
    if b"\0" in raw:
        raise error(f"{p}: a binary file, expected a {what} (YAML text)")
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as e:
        raise error(f"{p}: not UTF-8 text (bad byte at offset {e.start}), expected a {what} (YAML text)") from None
    try:
        return yaml.safe_load(text)
    except yaml.YAMLError as e:
        raise error(f"{p}: not valid YAML ({_yaml_problem(e)})") from None
