"""Reading one YAML file whose top level is a mapping: the model's parameters, scenes, actuator
and config files. One place for the three ways it fails, each raised as the caller's own error
class and naming the file, so every loader's message reads the same."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import yaml

__all__ = ["read_yaml_mapping"]


def read_yaml_mapping(path: Path, error: type[Exception]) -> dict[str, Any]:
    """The file's top-level mapping ({} for an empty file); `error(message)` when it cannot be
    read, is not YAML, or holds something other than a mapping."""
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise error(f"{path}: cannot read: {exc.strerror or exc}") from None
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise error(f"{path}: not valid YAML: {' '.join(str(exc).split())}") from None
    if data is None:
        return {}
    if not isinstance(data, dict):
        raise error(f"{path}: the top level must be a mapping, got {type(data).__name__}")
    return data
