"""A disk cache of controller certifications, re-checked by the trusted checker on every load.

Certifying the controllers of a formation (:func:`verify.formation.domains.certify_controllers`) is the
expensive part of ``verify check-composition`` (a minute on three robots); running the same config again,
or ``verify montecarlo`` after it, repeats the same search. With a cache directory the results of a search
are stored once and loaded on the next run with the same inputs.

**The key** is the SHA-256 of everything the search reads or could read: the whole formation (its ``repr``,
which spells out every robot, controller, obstacle, sensor, rule and assumption; the file name left out),
the :class:`~verify.formation.kit.DomainOptions`, the source of every module of formcert
(:func:`hybrid.disk_cache.source_digest`: any edit to the code is a miss) and the versions of Python and of
every package that can change a result (:func:`hybrid.provenance.versions`). Nothing narrower is attempted:
a key per controller would have to know exactly which parts of the config each certifier reads (the SDoC
certifier reads the bearing of another controller, for instance), and a wrong guess would load another
config's domain.

**Soundness does not rest on the key.** A loaded result is used only if every certificate of every
CERTIFIED controller is accepted again by :func:`proofs.checker.check_certificate`; a certificate that does
not check (a tampered or corrupted file, another checker) makes the whole entry a miss, and the search runs
again. What the key guarantees is only that the loaded domains are the ones this search would find: the
same verdicts and margins as without the cache.

Entries are pickles (they hold the certificates, the sympy-built regions and the scans), written
atomically; point the cache only at a directory you trust, as with any pickle store. Two processes that
miss the same key at once compute it one after the other (a lock file per key), the second loading the
first one's entry.
"""

from __future__ import annotations

import dataclasses
import fcntl
import hashlib
import os
import pickle
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from hybrid.disk_cache import source_digest
from hybrid.errors import InputError
from hybrid.formation import Formation
from hybrid.provenance import versions
from proofs.certificate import certificate_from_json, certificate_to_json
from proofs.checker import check_certificate
from proofs.verdict import Verdict
from verify.files import atomic_write_bytes

from .kit import ControllerResult, DomainOptions

__all__ = ["CertificationCache", "CacheUse"]

#: bump when the entry layout changes (part of the key, so old entries are misses, never misread)
FORMAT = "formcert-certification-cache/1"


@dataclass(frozen=True)
class CacheUse:
    """How a certification was obtained: from the cache (re-checked) or computed (and stored).

    Attributes
    ----------
    directory : str
        The cache directory.
    key : str
        The entry's key (hex SHA-256, see the module docstring).
    hit : bool
        True when the results were loaded and every certificate re-checked.
    rechecked : int
        Certificates re-checked on load (0 on a miss).
    reason : str
        Why a present entry was not used ("" on a hit or a plain miss).
    """

    directory: str
    key: str
    hit: bool
    rechecked: int = 0
    reason: str = ""

    def to_json(self) -> dict:
        return dataclasses.asdict(self)


class CertificationCache:
    """A directory of certification results, keyed by the inputs of the search.

    Parameters
    ----------
    directory : path-like
        Created if missing (its parent must exist).

    Raises
    ------
    hybrid.errors.InputError
        ``directory`` exists and is not a directory, or cannot be created.
    """

    def __init__(self, directory: str | os.PathLike):
        self.directory = Path(directory)
        if self.directory.exists() and not self.directory.is_dir():
            raise InputError(f"{self.directory}: the certification cache is not a directory")
        try:
            self.directory.mkdir(exist_ok=True)
        except OSError as exc:
            raise InputError(f"{self.directory}: cannot create the certification cache: {exc.strerror}") from None

    def key(self, formation: Formation, options: DomainOptions) -> str:
        """The entry key of certifying ``formation`` under ``options`` with this code and these packages."""
        h = hashlib.sha256()
        for part in (FORMAT, repr(dataclasses.replace(formation, source=None)), repr(options), source_digest(),
                     repr(sorted(versions().items()))):
            h.update(part.encode())
            h.update(b"\0")
        return h.hexdigest()

    def certify(self, formation: Formation, options: DomainOptions,
                compute: Callable[[], dict[str, ControllerResult]],
                progress=None) -> tuple[dict[str, ControllerResult], CacheUse]:
        """The results for ``(formation, options)``: loaded and re-checked, or ``compute()``'d and stored."""
        say = progress or (lambda msg: None)
        key = self.key(formation, options)
        entry = self.directory / f"{key}.pickle"
        with open(self.directory / f"{key}.lock", "w") as lock:
            fcntl.flock(lock, fcntl.LOCK_EX)  # a second process missing the same key waits for the first
            try:
                reason = ""
                if entry.exists():
                    loaded, reason = _load(entry, key)
                    if loaded is not None:
                        results, rechecked = loaded
                        say(f"certifications loaded from the cache ({entry.name[:12]}...), "
                            f"{rechecked} certificates re-checked")
                        return results, CacheUse(str(self.directory), key, True, rechecked)
                    say(f"cache entry {entry.name[:12]}... not used ({reason}): certifying again")
                results = compute()
                atomic_write_bytes(entry, pickle.dumps({"format": FORMAT, "key": key, "results": results},
                                                       protocol=pickle.HIGHEST_PROTOCOL))
                return results, CacheUse(str(self.directory), key, False, 0, reason)
            finally:
                fcntl.flock(lock, fcntl.LOCK_UN)


def _load(entry: Path, key: str):
    """``((results, rechecked), "")`` when the entry is readable and every certificate checks, else ``(None, why)``."""
    start = time.perf_counter()
    try:
        data = pickle.loads(entry.read_bytes())
    except Exception as exc:  # a truncated or foreign file is a miss, whatever unpickling raised
        return None, f"unreadable: {type(exc).__name__}"
    if not isinstance(data, dict) or data.get("format") != FORMAT or data.get("key") != key:
        return None, "not an entry of this key"
    results = data.get("results")
    if not isinstance(results, dict) or not all(isinstance(r, ControllerResult) for r in results.values()):
        return None, "not a certification result"
    rechecked = 0
    checked: dict[str, ControllerResult] = {}
    for name, r in results.items():
        if r.verdict is not Verdict.CERTIFIED:
            checked[name] = r
            continue
        if not r.certificates:
            return None, f"{name} is CERTIFIED without certificates"
        certificates = []
        for cert_name, cert in r.certificates:
            # through the file format first: the checker sees exactly what a certificate file could say (the
            # parser's range checks included), and the result carries the parsed certificate it accepted
            try:
                parsed = certificate_from_json(certificate_to_json(cert))
                check = check_certificate(parsed)
            except Exception as exc:  # a forged entry may hold data no file could: never a crash, a miss
                return None, f"{name}: certificate {cert_name} does not check ({type(exc).__name__}: {exc})"
            rechecked += 1
            if not check.valid:
                why = f"{check.failing_identity}: {check.reason}"
                return None, f"{name}: certificate {cert_name} does not check ({why})"
            certificates.append((cert_name, parsed))
        checked[name] = dataclasses.replace(r, certificates=tuple(certificates))
    results = checked
    spent = time.perf_counter() - start
    share = spent / max(len(results), 1)
    # the table's time column: what this run spent on each controller (the load and its re-check), not the search's
    results = {name: dataclasses.replace(r, seconds=share) for name, r in results.items()}
    return (results, rechecked), ""
