"""Strict JSON reading for the trusted core: limits, duplicate keys, unknown keys (``proofs/FORMAT.md``, "Limits").

Every file the checker reads (certificates, composition files) goes through :func:`read_json`: its size is
refused before it is read, duplicate keys, ``NaN``/``Infinity`` and deep nesting are format errors, and
:func:`require_keys` refuses a key the format does not define.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from proofs.exceptions import CertificateFormatError

__all__ = ["MAX_FILE_BYTES", "MAX_JSON_DEPTH", "require_keys", "require_key", "identifier_list", "loads_json",
           "read_json"]

MAX_FILE_BYTES = 32 * 2**20  # one certificate or composition file
MAX_JSON_DEPTH = 200  # nesting of JSON arrays / objects


def require_keys(data: Any, allowed: set[str] | frozenset[str] | tuple[str, ...], where: str) -> Mapping[str, Any]:
    """``data`` as an object whose keys are all in ``allowed`` (an unknown key is a format error)."""
    if not isinstance(data, Mapping):
        raise CertificateFormatError(f"{where}: expected an object")
    unknown = sorted(k for k in data if k not in allowed)
    if unknown:
        raise CertificateFormatError(f"{where}: unknown key {unknown[0]!r}")
    return data


def _no_duplicates(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, value in pairs:
        if key in out:
            raise CertificateFormatError(f"repeated key {key!r} in one JSON object")
        out[key] = value
    return out


def _no_constant(name: str) -> Any:
    raise CertificateFormatError(f"{name} is not a number of the format")


def _depth_ok(text: str) -> bool:
    depth = top = 0
    for ch in text:  # brackets inside strings only over-count, which is conservative
        if ch in "[{":
            depth += 1
            top = max(top, depth)
        elif ch in "]}":
            depth -= 1
    return top <= MAX_JSON_DEPTH


def loads_json(text: str, where: str = "certificate") -> Any:
    """Strict JSON: duplicate keys, ``NaN``/``Infinity`` and nesting deeper than the limit are errors."""
    if len(text) > MAX_FILE_BYTES:
        raise CertificateFormatError(f"{where}: larger than the limit of {MAX_FILE_BYTES} bytes")
    if not _depth_ok(text):
        raise CertificateFormatError(f"{where}: JSON nested deeper than {MAX_JSON_DEPTH}")
    try:
        return json.loads(text, object_pairs_hook=_no_duplicates, parse_constant=_no_constant)
    except json.JSONDecodeError as exc:
        raise CertificateFormatError(f"{where}: not JSON: {exc}") from None
    except CertificateFormatError as exc:
        raise CertificateFormatError(f"{where}: {exc}") from None
    except (ValueError, RecursionError) as exc:  # e.g. an integer literal above Python's digit limit
        raise CertificateFormatError(f"{where}: not acceptable JSON: {str(exc).splitlines()[0][:120]}") from None


def read_json(path: str | Path) -> Any:
    """Read a JSON file strictly (:func:`loads_json`), refusing it by its size *before* reading it."""
    try:
        size = Path(path).stat().st_size
        if size > MAX_FILE_BYTES:
            raise CertificateFormatError(f"{path}: {size} bytes, above the limit of {MAX_FILE_BYTES} bytes")
        with open(path, "rb") as fh:
            raw = fh.read(MAX_FILE_BYTES + 1)
        text = raw.decode("utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise CertificateFormatError(f"{path}: cannot read: {exc}") from None
    return loads_json(text, str(path))


def require_key(data: Mapping[str, Any], key: str, where: str) -> Any:
    if not isinstance(data, Mapping):
        raise CertificateFormatError(f"{where}: expected an object")
    if key not in data:
        raise CertificateFormatError(f"{where}: missing key '{key}'")
    return data[key]


def identifier_list(value: Any, where: str) -> tuple[str, ...]:
    if not isinstance(value, list) or not all(isinstance(v, str) and v.isidentifier() for v in value):
        raise CertificateFormatError(f"{where}: expected a list of identifier strings")
    if len(set(value)) != len(value):
        raise CertificateFormatError(f"{where}: repeated name")
    return tuple(value)
