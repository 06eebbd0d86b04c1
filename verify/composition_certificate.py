"""Write ``DIR/composition.json`` (``formcert-composition-certificate/1``, see :mod:`proofs.composition`).

Every certificate file a composition report wrote becomes one step, by file name and SHA-256, with the sets
it starts from and ends in; ``verify check-certificate DIR/composition.json`` re-checks the files and the glue
with :mod:`proofs` alone. The step list is generic: an id the glue has no rule for is still hashed and
re-checked (kind ``certificate``).
"""

from __future__ import annotations

import json
import os
from pathlib import Path

from proofs.composition import COMPOSITION_FORMAT, Step, sha256_file, step_kind

__all__ = ["composition_steps", "write_composition_certificate"]

_SETS = {"domain": ("domain", "domain"), "goal": ("domain", "goal"), "limit": ("domain", "domain"),
         "envelope": ("goal", "goal")}


def _branches(files: dict[str, str], has: set) -> dict[str, set[str]]:
    """Controller -> the branches its sets are certified on (SDoC: ``domain_beta0``, ``goal_beta0``, ...).

    A tag is a branch when the controller has no plain domain and goal but both ``domain_<tag>`` and
    ``goal_<tag>`` (SSC's ``domain_nonsingular`` beside its ``domain`` is no branch).
    """
    found: dict[str, dict[str, set[str]]] = {}
    for cid in files:
        head, _, name = cid.partition("/")
        for kind in ("domain", "goal"):
            if name.startswith(kind + "_"):
                found.setdefault(head, {}).setdefault(kind, set()).add(name[len(kind) + 1:])
    return {c: k.get("domain", set()) & k.get("goal", set()) for c, k in found.items()
            if ("domain", c) not in has and ("goal", c) not in has}


def _branch_step(cid: str, tags: set[str]) -> tuple[str, str] | None:
    """``(kind, tag)`` of a branch's file (``goal_beta0``, ``limit_w_max_beta0``), or None."""
    name = cid.partition("/")[2]
    for tag in sorted(tags, key=len, reverse=True):
        for kind in ("domain", "goal"):
            if name == f"{kind}_{tag}":
                return kind, tag
        for kind in ("limit", "envelope"):
            if name.startswith(kind + "_") and name.endswith("_" + tag):
                return kind, tag
    return None


def composition_steps(files: dict[str, str], directory: str | Path,
                      certified: set[str] | None = None) -> tuple[Step, ...]:
    """One :class:`proofs.composition.Step` per certificate file (``id -> path`` as written).

    ``certified``: the controllers whose verdict is CERTIFIED (None: all); the files of the others (a goal
    without a domain, say) are listed as plain ``certificate`` steps, hashed and checked but not glued. A
    controller certified on branches (SDoC's ``beta0``, ``betapi``) has one set per branch, ``domain(C/beta0)``.
    """
    directory = Path(directory)
    steps = []
    kinds = {cid: step_kind(cid) for cid in files}
    has = {(k, c) for k, c in kinds.values()}
    branches = _branches(files, has)
    for cid, path in files.items():
        kind, controller = kinds[cid]
        set_name = controller
        branch = _branch_step(cid, branches.get(controller, set()))
        if branch is not None:
            kind, set_name = branch[0], f"{controller}/{branch[1]}"
        elif kind in _SETS and (_SETS[kind][1], controller) not in has:
            kind = "certificate"  # hashed and checked, no glue rule
        if kind in _SETS and certified is not None and controller not in certified:
            kind = "certificate"
        start = end = None
        if kind in _SETS:
            a, b = _SETS[kind]
            start, end = f"{a}({set_name})", f"{b}({set_name})"
        elif kind == "prepares":
            source, _, target = cid.rsplit("/", 1)[-1].partition(">")
            start, end = f"goal({source})", f"domain({target})"
        rel = os.path.relpath(Path(path), directory)
        steps.append(Step(kind, cid if kind == "prepares" else f"controller/{cid}", rel, sha256_file(path), start, end,
                          controller))
    return tuple(steps)


def write_composition_certificate(files: dict[str, str], directory: str | Path, config: str = "",
                                  certified: set[str] | None = None) -> Path:
    """Write ``directory/composition.json`` atomically; returns its path."""
    directory = Path(directory)
    data = {"format": COMPOSITION_FORMAT, "config": config,
            "comment": "re-check with: verify check-certificate composition.json (proofs/FORMAT.md)",
            "steps": [s.to_json() for s in composition_steps(files, directory, certified)]}
    target = directory / "composition.json"
    tmp = directory / ".composition.json.tmp"
    tmp.write_text(json.dumps(data, indent=1) + "\n", encoding="utf-8")
    tmp.replace(target)
    return target
