"""A directory that keeps each finished chunk, so an interrupted campaign resumes where it stopped.

Layout::

    DIRECTORY/
        manifest.json          campaign parameters and their hash (written once)
        chunk-000000.pkl       one file per finished chunk: {"index", "params_hash", "value", ...}
        ...

Every file is written to a temporary name in the same directory and then renamed with ``os.replace``,
which is atomic: after a crash a chunk file is either complete or absent, never half written. Only
finished chunks are kept; a chunk whose task raised is run again on the next attempt.

Chunk files are pickles, so that results come back with exactly the types and bits they were computed
with; only open stores you (or your campaigns) wrote.
"""

from __future__ import annotations

import hashlib
import json
import os
import pickle
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from verify.files import atomic_write_bytes

from .errors import CampaignInputError

__all__ = ["ChunkStore", "StoreMismatchError", "StoredChunk", "campaign_parameters", "fingerprint"]

_FORMAT = 1
_MANIFEST = "manifest.json"


class StoreMismatchError(CampaignInputError):
    """The store was made by a campaign with different parameters; resuming it would mix campaigns."""


@dataclass(frozen=True)
class StoredChunk:
    """A finished chunk read back from a store: its result and how it was produced."""

    index: int
    value: Any
    seconds: float
    attempts: int
    worker: str


def fingerprint(value: Any) -> str:
    """SHA-256 of a canonical encoding of ``value`` (stable across processes and runs).

    Dicts are encoded with sorted keys, sets sorted, numpy arrays by dtype, shape and bytes, dataclasses
    by their fields; anything else falls back to its pickle. Used to recognise "the same payload".

    Raises
    ------
    TypeError
        If ``value`` contains something that is none of the above and cannot be pickled.
    """
    digest = hashlib.sha256()
    _feed(digest, value)
    return digest.hexdigest()


def _feed(digest: Any, value: Any) -> None:
    import dataclasses

    import numpy as np

    def put(tag: str, data: bytes = b"") -> None:
        digest.update(tag.encode() + len(data).to_bytes(8, "little") + data)

    if value is None or isinstance(value, bool | int | float | complex | str | bytes):
        put(type(value).__name__, repr(value).encode() if not isinstance(value, bytes) else value)
    elif isinstance(value, np.ndarray):
        array = np.ascontiguousarray(value)
        put("ndarray", f"{array.dtype.str}{array.shape}".encode())
        put("data", array.tobytes() if array.dtype != object else pickle.dumps(array.tolist()))
    elif isinstance(value, np.generic):
        put("numpy-scalar", f"{value.dtype.str}".encode() + value.tobytes())
    elif isinstance(value, dict):
        put("dict", str(len(value)).encode())
        for key in sorted(value, key=repr):
            _feed(digest, key)
            _feed(digest, value[key])
    elif isinstance(value, list | tuple):
        put(type(value).__name__, str(len(value)).encode())
        for item in value:
            _feed(digest, item)
    elif isinstance(value, set | frozenset):
        put("set", str(len(value)).encode())
        for item in sorted(value, key=repr):
            _feed(digest, item)
    elif dataclasses.is_dataclass(value) and not isinstance(value, type):
        put("dataclass", f"{type(value).__module__}.{type(value).__qualname__}".encode())
        for field in dataclasses.fields(value):
            _feed(digest, field.name)
            _feed(digest, getattr(value, field.name))
    else:
        try:
            data = pickle.dumps(value, protocol=4)
        except Exception as exc:
            raise TypeError(f"cannot fingerprint a {type(value).__qualname__} (not picklable: {exc})") from exc
        put("pickle", data)


def campaign_parameters(fn: Any, payload: Any, n_items: int, chunk_size: int, seed: int,
                        spawn_prefix: tuple[int, ...] = ()) -> dict[str, Any]:
    """The parameters that identify a campaign (a store only resumes a campaign with the same ones).

    The task is identified by its module and qualified name, not its code: fixing a bug in a task
    does not invalidate a store; changing the payload, counts or seed does.
    """
    return {
        "task": f"{getattr(fn, '__module__', '?')}:{getattr(fn, '__qualname__', repr(fn))}",
        "payload_sha256": fingerprint(payload),
        "n_items": int(n_items),
        "chunk_size": int(chunk_size),
        "seed": int(seed),
        "spawn_prefix": [int(k) for k in spawn_prefix],
    }


def _hash_parameters(parameters: dict[str, Any]) -> str:
    return hashlib.sha256(json.dumps(parameters, sort_keys=True).encode()).hexdigest()


class ChunkStore:
    """Keep finished chunks of one campaign in ``directory`` (created if missing).

    Parameters
    ----------
    directory : str or os.PathLike
        Where the manifest and chunk files live. One campaign per directory; two campaigns must not
        write to the same store at the same time.
    """

    def __init__(self, directory: str | os.PathLike[str]):
        self.directory = Path(directory)
        self._params_hash: str | None = None

    def __repr__(self) -> str:
        return f"ChunkStore({str(self.directory)!r})"

    @property
    def manifest_path(self) -> Path:
        return self.directory / _MANIFEST

    def chunk_path(self, index: int) -> Path:
        return self.directory / f"chunk-{index:06d}.pkl"

    def open(self, parameters: dict[str, Any]) -> str:
        """Bind the store to a campaign: create its manifest, or check that the existing one matches.

        Returns
        -------
        str
            The hash of ``parameters``.

        Raises
        ------
        StoreMismatchError
            If the store already belongs to a campaign with different parameters, or the directory is
            not a store (no manifest but other files in it).
        """
        params_hash = _hash_parameters(parameters)
        self.directory.mkdir(parents=True, exist_ok=True)
        if self.manifest_path.exists():
            try:
                manifest = json.loads(self.manifest_path.read_text())
                stored_hash, stored = manifest["params_hash"], manifest["parameters"]
            except (OSError, ValueError, KeyError, TypeError) as exc:
                raise StoreMismatchError(f"{self.manifest_path}: not a campaign store manifest ({exc})") from None
            if stored_hash != params_hash:
                changed = sorted(k for k in set(stored) | set(parameters) if stored.get(k) != parameters.get(k))
                details = "; ".join(f"{k}: store has {stored.get(k)!r}, campaign has {parameters.get(k)!r}"
                                    for k in changed)
                raise StoreMismatchError(
                    f"{self.directory}: store was made by a campaign with different parameters ({details}); "
                    "use a new directory or delete this one"
                )
        else:
            strangers = sorted(p.name for p in self.directory.iterdir() if not p.name.startswith("."))
            if strangers:  # never scatter chunk files among someone's own files
                raise StoreMismatchError(f"{self.directory}: not a campaign store (no {_MANIFEST}, but holds "
                                         f"{', '.join(strangers[:3])}{', ...' if len(strangers) > 3 else ''})")
            from verify import __version__

            manifest = {"format": _FORMAT, "params_hash": params_hash, "parameters": parameters,
                        "formcert": __version__}
            atomic_write_bytes(self.manifest_path, (json.dumps(manifest, indent=2, sort_keys=True) + "\n").encode(),
                               durable=True, private=True)
        self._params_hash = params_hash
        return params_hash

    def _require_open(self) -> str:
        if self._params_hash is None:
            raise RuntimeError("ChunkStore.open(parameters) must be called first")
        return self._params_hash

    def load(self, n_chunks: int) -> dict[int, StoredChunk]:
        """Read every finished chunk with index below ``n_chunks``.

        An unreadable chunk file (which atomic writes make unlikely: disk errors, manual edits) is
        skipped with a warning, so its chunk is computed again and the file replaced.
        """
        params_hash = self._require_open()
        found: dict[int, StoredChunk] = {}
        # one directory listing instead of a stat per chunk: campaigns can have 10^5 chunks
        present = {entry.name for entry in os.scandir(self.directory)}
        for index in range(n_chunks):
            path = self.chunk_path(index)
            if path.name not in present:
                continue
            try:
                record = pickle.loads(path.read_bytes())
            except FileNotFoundError:
                continue
            except Exception as exc:
                warnings.warn(f"{path}: unreadable chunk file, recomputing the chunk ({exc})", stacklevel=2)
                continue
            if not isinstance(record, dict) or record.get("params_hash") != params_hash \
                    or record.get("index") != index:
                warnings.warn(f"{path}: chunk file from another campaign, recomputing the chunk", stacklevel=2)
                continue
            found[index] = StoredChunk(index, record["value"], record["seconds"], record["attempts"],
                                       record["worker"])
        return found

    def save(self, index: int, value: Any, seconds: float, attempts: int, worker: str) -> None:
        """Atomically record chunk ``index`` as finished with result ``value``."""
        params_hash = self._require_open()
        record = {"index": index, "params_hash": params_hash, "value": value, "seconds": seconds,
                  "attempts": attempts, "worker": worker}
        atomic_write_bytes(self.chunk_path(index), pickle.dumps(record, protocol=pickle.HIGHEST_PROTOCOL),
                           durable=True, private=True)
