"""The derivation cache (hybrid/disk_cache.py): a stored result comes back equal, in another process too;
a damaged entry, an unwritable directory or an argument without a stable spelling never changes a result."""

from __future__ import annotations

import os
import subprocess
import sys
from fractions import Fraction
from pathlib import Path

import pytest
import sympy as sp

from hybrid import disk_cache
from hybrid.disk_cache import cache_root, derivation_key, disk_cached

ROOT = Path(__file__).resolve().parents[2]
CALLS: list[tuple] = []


@disk_cached
def _expanded(expr, power):
    CALLS.append((expr, power))
    return sp.expand(expr**power)


def _entries(root: Path) -> list[Path]:
    return sorted((root / "models").glob("*.pickle")) if (root / "models").exists() else []


@pytest.fixture
def root(tmp_path, monkeypatch):
    monkeypatch.setenv("FORMCERT_CACHE_DIR", str(tmp_path / "cache"))
    CALLS.clear()
    return tmp_path / "cache"


def test_second_call_loads_the_stored_result(root):
    x = sp.Symbol("x", real=True)
    first = _expanded(x + 1, 3)
    second = _expanded(x + 1, 3)
    assert first == second == sp.expand((x + 1) ** 3)
    assert len(CALLS) == 1 and len(_entries(root)) == 1
    _expanded(x + 1, 4)  # another argument: another entry
    assert len(CALLS) == 2 and len(_entries(root)) == 2


def test_assumptions_and_values_are_part_of_the_key():
    x_real, x_plain = sp.Symbol("x", real=True), sp.Symbol("x")
    assert derivation_key(_expanded, (x_real, 2)) != derivation_key(_expanded, (x_plain, 2))
    assert derivation_key(_expanded, (Fraction(1, 3),)) != derivation_key(_expanded, (Fraction(1, 4),))
    assert derivation_key(_expanded, (x_real, 2)) == derivation_key(_expanded, (sp.Symbol("x", real=True), 2))


def test_a_code_change_is_a_miss(root, monkeypatch):
    x = sp.Symbol("x")
    _expanded(x, 2)
    monkeypatch.setattr(disk_cache, "source_digest", lambda: "an edited checkout")
    _expanded(x, 2)
    assert len(CALLS) == 2 and len(_entries(root)) == 2


def test_a_damaged_entry_is_recomputed_and_replaced(root):
    x = sp.Symbol("x")
    _expanded(x - 2, 2)
    (entry,) = _entries(root)
    entry.write_bytes(b"\x80\x05not a pickle")
    assert _expanded(x - 2, 2) == sp.expand((x - 2) ** 2)
    assert len(CALLS) == 2
    assert _expanded(x - 2, 2) == sp.expand((x - 2) ** 2) and len(CALLS) == 2  # rewritten whole


def test_off_and_unwritable_leave_results_alone(tmp_path, monkeypatch):
    x = sp.Symbol("x")
    CALLS.clear()
    monkeypatch.setenv("FORMCERT_CACHE_DIR", "off")
    assert cache_root() is None
    assert _expanded(x, 5) == x**5 and _expanded(x, 5) == x**5 and len(CALLS) == 2
    blocker = tmp_path / "a-file"
    blocker.write_text("not a directory")
    monkeypatch.setenv("FORMCERT_CACHE_DIR", str(blocker))
    assert _expanded(x, 6) == x**6 and len(CALLS) == 3


def test_only_unambiguous_arguments_are_keys():
    from dataclasses import dataclass

    @dataclass(frozen=True)
    class Law:
        gain: Fraction
        expr: object

    x_real, x_plain = sp.Symbol("x", real=True), sp.Symbol("x")
    # str() would spell both the same: the dataclass is spelled field by field, sympy with its assumptions
    real_key = derivation_key(_expanded, (Law(Fraction(1), x_real),))
    assert real_key != derivation_key(_expanded, (Law(Fraction(1), x_plain),))
    assert derivation_key(_expanded, (1,)) != derivation_key(_expanded, (1.0,)) != derivation_key(_expanded, ("1",))
    with pytest.raises(TypeError):
        derivation_key(_expanded, ({"a": 1},))  # a dict: not a key
    with pytest.raises(TypeError):
        derivation_key(_expanded, (object(),))


def test_an_argument_spelled_by_its_address_is_never_cached(root):
    calls = []

    @disk_cached
    def apply(f, v):
        calls.append(v)
        return f(v)

    assert apply(lambda t: t + 1, 1) == 2 and apply(lambda t: t * 10, 1) == 10
    assert len(calls) == 2 and _entries(root) == []


def test_default_root_follows_xdg(monkeypatch, tmp_path):
    monkeypatch.delenv("FORMCERT_CACHE_DIR", raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    assert cache_root() == tmp_path / "formcert"


def test_a_real_model_from_another_process_equals_the_derivation(root):
    """The SBC internal dynamics stored by one interpreter and loaded by another equal a fresh derivation."""
    code = ("from fractions import Fraction as F; from verify.formation.internal import _sbc_symbolic as s; "
            "r = s(F(1), F(1), F(1, 10), None, None); print(len(str(r[0])))")
    env = {**os.environ, "FORMCERT_CACHE_DIR": str(root)}
    out = [subprocess.run([sys.executable, "-c", code], cwd=ROOT, env=env, capture_output=True, text=True,
                          check=True).stdout for _ in range(2)]
    assert out[0] == out[1] and int(out[0]) > 50
    assert len(_entries(root)) >= 2  # the law (_derived_sbc_w/_v) and the internal dynamics
    from verify.formation.internal import _sbc_symbolic

    stored = _sbc_symbolic.__wrapped__(Fraction(1), Fraction(1), Fraction(1, 10), None, None)  # disk layer
    fresh = _sbc_symbolic.__wrapped__.uncached(Fraction(1), Fraction(1), Fraction(1, 10), None, None)
    assert all(sp.expand(a - b) == 0 for a, b in zip(stored, fresh, strict=True))
