"""The layer contract of formcert, checked on the source (AST), not by convention.

Floors, lowest first (a module imports its own floor or the floors it lists):

====================  =====================================================================================
``proofs``            the trusted core: nothing else of formcert
``hybrid``            models: ``proofs`` (its expression grammar, exceptions)
``sim``               the independent witness: ``hybrid``, ``proofs`` (reading certificate files) -- never
                      ``verify``
``verify`` (search)   SOS/LMI search, formation certificates, composition: ``hybrid``, ``proofs`` -- never
                      ``sim``, the cross-checks, the command line
``verify.campaign``   generic campaign execution: only ``hybrid.errors``, ``hybrid.provenance``,
                      ``verify.files`` -- it knows nothing of formations
``verify.crosscheck`` simulation against certificates: ``sim``, search, campaign, ``hybrid``, ``proofs``
``verify.report``,    presentation and the command line: everything
``verify.commands``,
``verify.cli``
====================  =====================================================================================

Besides the floors: no import cycle between files, no private name (``_x``) imported from another module,
no file above 800 lines unless its docstring says why ("above 800 lines because ..."), and no dispatch on
controller kinds (``isinstance(c, SBC)``, ``c.kind == "SSC"``) outside the kinds registries.
"""

from __future__ import annotations

import ast
import warnings
from collections import defaultdict
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("proofs", "hybrid", "sim", "verify")
KIND_NAMES = {"SBC", "SSC", "SDoC", "AutonNavig"}
KIND_HOMES = ("hybrid.kinds", "verify.formation.kinds", "sim.kinds")
FLOORS = {
    "proofs": {"proofs"},
    "hybrid": {"hybrid", "proofs"},
    "sim": {"sim", "hybrid", "proofs"},
    "search": {"search", "hybrid", "proofs", "verify"},
    "campaign": {"campaign", "verify", "hybrid.errors", "hybrid.provenance", "verify.files"},
    "crosscheck": {"crosscheck", "sim", "search", "campaign", "hybrid", "proofs", "verify"},
    "cli": {"cli", "crosscheck", "sim", "search", "campaign", "hybrid", "proofs", "verify"},
}

#: violations still being removed, each with why it is still there (the list only shrinks)
KNOWN: dict[str, set[tuple[str, str]]] = {
    "floor": set(),
    "private": set(),
    "dispatch": set(),
    "size": set(),
}
#: cycles still being removed (the domains <-> ssc/sdoc/navigation one is broken by the kit and the kinds registry)
KNOWN_CYCLES: list[list[str]] = []


def _fixed(entries) -> None:
    """Entries of :data:`KNOWN` that no longer occur: to be deleted from it (a warning while the refactor lands)."""
    if entries:
        warnings.warn(f"fixed, remove from KNOWN: {sorted(entries)}", stacklevel=2)


def _modules() -> dict[str, Path]:
    out = {}
    for pkg in PACKAGES:
        for path in (ROOT / pkg).rglob("*.py"):
            rel = path.relative_to(ROOT).with_suffix("")
            parts = rel.parts[:-1] if rel.name == "__init__" else rel.parts
            out[".".join(parts)] = path
    return out


MODULES = _modules()


def floor(module: str) -> str:
    """The floor a module stands on."""
    top = module.split(".")[0]
    if top != "verify":
        return top
    if module == "verify":
        return "verify"
    second = module.split(".")[1]
    if second == "campaign":
        return "campaign"
    if second == "crosscheck":
        return "crosscheck"
    if second in ("report", "commands", "cli", "__main__"):
        return "cli"
    return "search"


def _resolve(module: str, node: ast.ImportFrom | ast.Import) -> list[tuple[str, str | None]]:
    """``(imported module, imported name or None)`` for every alias of an import statement."""
    if isinstance(node, ast.Import):
        return [(a.name, None) for a in node.names]
    if node.level:
        base = module.split(".")
        if MODULES[module].name != "__init__.py":
            base = base[:-1]
        base = base[: len(base) - (node.level - 1)]
        target = ".".join(base + ([node.module] if node.module else []))
    else:
        target = node.module or ""
    out = []
    for alias in node.names:
        sub = f"{target}.{alias.name}"
        out.append((sub, None) if sub in MODULES else (target, alias.name))
    return out


def _owner(target: str) -> str | None:
    while target and target not in MODULES:
        target = target.rpartition(".")[0]
    return target or None


def _imports() -> dict[str, list[tuple[str, str | None, int]]]:
    out = defaultdict(list)
    for module, path in MODULES.items():
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.Import | ast.ImportFrom):
                for target, name in _resolve(module, node):
                    owner = _owner(target)
                    if owner is not None:
                        out[module].append((owner, name, node.lineno))
    return out


IMPORTS = _imports()


def _allowed(source: str, target: str) -> bool:
    allowed = FLOORS[floor(source)]
    if target in allowed:  # a named module (``hybrid.errors``, ``verify.files``, the ``verify`` package root)
        return True
    if floor(source) == "campaign":
        return floor(target) == "campaign"
    return floor(target) in allowed


def test_floors_run_one_way():
    bad = {(s, t) for s, targets in IMPORTS.items() for t, _, _ in targets if not _allowed(s, t)}
    assert bad - KNOWN["floor"] == set(), "imports against the layer order"
    _fixed(KNOWN["floor"] - bad)


def test_no_import_cycle_between_files():
    graph = {m: {t for t, _, _ in IMPORTS.get(m, ()) if t != m} for m in MODULES}
    index, low, stack, on, cycles, counter = {}, {}, [], set(), [], [0]

    def visit(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in graph[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = set()
            while True:
                w = stack.pop()
                on.discard(w)
                comp.add(w)
                if w == v:
                    break
            if len(comp) > 1:
                cycles.append(sorted(comp))

    for v in graph:
        if v not in index:
            visit(v)
    # a package __init__ re-exporting its submodules is not a cycle between files of different subjects
    cycles = [c for c in cycles if not all(m.startswith(min(c, key=len) + ".") or m == min(c, key=len) for m in c)
              or not any(MODULES[m].name == "__init__.py" for m in c)]
    known = {tuple(c) for c in KNOWN_CYCLES}
    assert {tuple(c) for c in cycles} - known == set()
    _fixed(known - {tuple(c) for c in cycles})


def test_no_private_name_imported_from_another_module():
    bad = {(s, f"{t}.{n}") for s, targets in IMPORTS.items() for t, n, _ in targets
           if n is not None and n.startswith("_") and not n.startswith("__") and t != s}
    assert bad - KNOWN["private"] == set()
    _fixed(KNOWN["private"] - bad)


def _is_kind_test(node: ast.AST) -> bool:
    if isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and node.func.id == "isinstance" \
            and len(node.args) == 2:
        names = {n.id for n in ast.walk(node.args[1]) if isinstance(n, ast.Name)}
        names |= {n.attr for n in ast.walk(node.args[1]) if isinstance(n, ast.Attribute)}
        return bool(names & KIND_NAMES)
    if isinstance(node, ast.Compare):
        sides = [node.left, *node.comparators]
        has_kind = any(isinstance(s, ast.Attribute) and s.attr == "kind" for s in sides)
        literals = {c.value for s in sides for c in ast.walk(s) if isinstance(c, ast.Constant)}
        return has_kind and bool(literals & KIND_NAMES)
    return False


def test_no_dispatch_on_controller_kinds_outside_the_registries():
    bad = set()
    for module, path in MODULES.items():
        if module.startswith(KIND_HOMES):
            continue
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if _is_kind_test(node):
                bad.add((module, str(node.lineno)))
    modules = {m for m, _ in bad}
    assert modules - {m for m, _ in KNOWN["dispatch"]} == set()
    _fixed({m for m, _ in KNOWN["dispatch"]} - modules)


def test_no_file_above_800_lines_without_a_reason():
    bad = set()
    for module, path in MODULES.items():
        text = path.read_text(encoding="utf-8")
        if text.count("\n") > 800:
            doc = ast.get_docstring(ast.parse(text)) or ""
            if "above 800 lines because" not in doc:
                bad.add((module, str(text.count("\n"))))
    assert {m for m, _ in bad} - {m for m, _ in KNOWN["size"]} == set()
    _fixed({m for m, _ in KNOWN["size"]} - {m for m, _ in bad})


@pytest.mark.parametrize(("source", "target", "ok"), [
    ("sim.montecarlo", "verify.campaign", False),
    ("verify.formation.domains", "sim.batch", False),
    ("proofs.checker", "hybrid.expr", False),
    ("hybrid.expr", "proofs.expr", True),
    ("verify.campaign.store", "verify.files", True),
    ("verify.campaign.store", "hybrid.formation", False),
    ("verify.commands.montecarlo", "sim.montecarlo", True),
    ("verify.roa", "verify.commands._common", False),
])
def test_the_contract_itself(source, target, ok):
    """The rules are what the docstring says (a contract that allows everything would pass every test)."""
    MODULES.setdefault(source, ROOT / (source.replace(".", "/") + ".py"))
    assert _allowed(source, target) is ok


@pytest.mark.parametrize(("snippet", "caught"), [
    ("isinstance(c, SBC)", True),
    ("isinstance(c, SBC | SSC)", True),
    ("isinstance(c, (formation.SDoC, int))", True),
    ("c.kind == 'SSC'", True),
    ("ctrl.kind in ('SBC', 'SSC')", True),
    ("'AutonNavig' != r.kind", True),
    ("isinstance(c, str)", False),
    ("design.kind == 'grid'", False),
    ("CERTIFIERS[ctrl.kind]", False),
])
def test_the_dispatch_detector_catches_what_it_should(snippet, caught):
    """A detector that sees nothing would let every dispatch through: it is tested on known snippets."""
    tree = ast.parse(snippet)
    assert any(_is_kind_test(n) for n in ast.walk(tree)) is caught


def test_the_private_import_detector_resolves_relative_imports(tmp_path, monkeypatch):
    """``from .domains import _short`` inside a package is a private cross-import, found through the resolver."""
    monkeypatch.setitem(MODULES, "verify.formation.fake", ROOT / "verify" / "formation" / "fake.py")
    node = ast.parse("from .domains import _short, certify_controllers").body[0]
    assert _resolve("verify.formation.fake", node) == [("verify.formation.domains", "_short"),
                                                       ("verify.formation.domains", "certify_controllers")]


def test_every_controller_kind_has_a_facet_on_every_floor():
    """A kind registered in the model must be certifiable and simulable: the three registries name the same kinds."""
    from hybrid.kinds import KINDS
    from sim.kinds import SIM_KINDS
    from verify.formation.kinds import CERTIFIERS

    assert set(KINDS) == set(CERTIFIERS) == set(SIM_KINDS) == KIND_NAMES
