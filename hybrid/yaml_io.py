"""The safe YAML reader: the one home of "read a YAML file whose top level is a mapping".

Configs, sweep specifications and system files are all read here. YAML is parsed with PyYAML's
``SafeLoader`` (no object construction) and a mapping may not repeat a key: PyYAML keeps the last copy
silently, which would let a file say two things and mean one. Every problem is a :class:`ConfigError`,
one line ``FILE: KEY: reason``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import yaml

from .errors import ConfigError

__all__ = ["read_yaml_mapping", "parse_yaml_mapping", "DEFAULT_MAX_BYTES"]

#: files larger than this are refused before parsing
DEFAULT_MAX_BYTES = 2_000_000


class _UniqueKeyLoader(yaml.SafeLoader):
    """``SafeLoader`` that refuses a mapping with a repeated key (merge keys ``<<`` excepted)."""

    def construct_mapping(self, node, deep=False):
        if isinstance(node, yaml.MappingNode):
            seen: dict[Any, int] = {}
            for key_node, _ in node.value:
                if key_node.tag == "tag:yaml.org,2002:merge":
                    continue
                key = self.construct_object(key_node, deep=True)
                try:
                    hash(key)
                except TypeError:
                    continue  # SafeLoader reports unhashable keys itself
                if key in seen:
                    raise yaml.constructor.ConstructorError(
                        None, None, f"duplicate key {key!r} (first at line {seen[key] + 1})", key_node.start_mark)
                seen[key] = key_node.start_mark.line
        return super().construct_mapping(node, deep=deep)


def parse_yaml_mapping(text: str, file: str = "<string>", what: str = "config file") -> dict:
    """Parse YAML ``text`` whose top level must be a non-empty mapping.

    Raises
    ------
    ConfigError
        Invalid YAML (with line and column), a repeated key, nesting too deep, an empty file or a top level
        that is not a mapping.
    """
    try:
        data = yaml.load(text, Loader=_UniqueKeyLoader)  # noqa: S506 - a SafeLoader subclass
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        problem = getattr(exc, "problem", None) or "invalid YAML"
        raise ConfigError(file, "", f"not valid YAML{where}: {problem}") from None
    except RecursionError:
        raise ConfigError(file, "", "not valid YAML: nested too deeply") from None
    if data is None:
        raise ConfigError(file, "", "empty file")
    if not isinstance(data, dict):
        raise ConfigError(file, "", f"expected a mapping at the top level, got {type(data).__name__}")
    return data


def read_yaml_mapping(path: str | Path, what: str = "config file", max_bytes: int = DEFAULT_MAX_BYTES) -> dict:
    """Read a UTF-8 YAML file of at most ``max_bytes`` bytes whose top level is a mapping.

    Raises
    ------
    ConfigError
        A missing file, a directory, an unreadable or oversized file, text that is not UTF-8, or any problem
        of :func:`parse_yaml_mapping`.
    """
    path = Path(path)
    try:
        raw = path.read_bytes()
    except FileNotFoundError:
        raise ConfigError(str(path), "", "file not found") from None
    except IsADirectoryError:
        raise ConfigError(str(path), "", f"is a directory, not a {what}") from None
    except OSError as exc:
        raise ConfigError(str(path), "", f"cannot read: {exc.strerror}") from None
    if len(raw) > max_bytes:
        raise ConfigError(str(path), "", f"file larger than {max_bytes} bytes")
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError:
        raise ConfigError(str(path), "", "not UTF-8 text") from None
    return parse_yaml_mapping(text, str(path), what)
