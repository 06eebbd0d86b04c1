"""The one-home helpers: exact rounding, atomic writes, provenance, the YAML mapping reader."""

from __future__ import annotations

import os
from fractions import Fraction

import pytest
from hypothesis import given
from hypothesis import strategies as st

from hybrid.errors import ConfigError
from hybrid.provenance import versions
from hybrid.yaml_io import parse_yaml_mapping, read_yaml_mapping
from verify.exact_rounding import near, on_grid, outward, significant_below
from verify.files import OutputError, atomic_write_bytes, atomic_write_text

finite = st.floats(allow_nan=False, allow_infinity=False, min_value=-1e6, max_value=1e6)


@given(finite, st.sampled_from([1, 10, 1000, 10**6, 10**9]))
def test_on_grid_is_on_the_requested_side_and_within_one_step(x, den):
    up, down = on_grid(x, den, True), on_grid(x, den, False)
    assert down <= Fraction(x) <= up
    assert up - down <= Fraction(1, den)
    assert (up * den).denominator == 1 and (down * den).denominator == 1


def test_on_grid_uses_the_exact_value_not_the_float_product():
    # 0.1 * 10 == 1.0 in floats, but the binary 0.1 is slightly above 1/10: rounding up must stay above it
    x = 0.1
    assert Fraction(x) > Fraction(1, 10)
    assert on_grid(x, 10, True) == Fraction(2, 10)
    assert on_grid(x, 10, False) == Fraction(1, 10)


@given(finite, st.sampled_from([10**6, 10**7]))
def test_near_is_on_the_requested_side(x, den):
    assert near(x, den, True) >= Fraction(x) >= near(x, den, False)


def test_near_keeps_simple_fractions_short():
    assert near(0.25, 10**6, True) == Fraction(1, 4)
    assert near(0.1, 10**6, False).denominator <= 10**6


@given(st.floats(min_value=1e-12, max_value=1e12))
def test_significant_below(x):
    q = significant_below(x, 3)
    assert 0 < q <= Fraction(x)
    assert Fraction(x) - q <= Fraction(x) / 10**2  # three significant digits: relative loss below 1%


def test_significant_below_nonpositive_and_bad_input():
    assert significant_below(-1.0) == 0 and significant_below(0.0) == 0
    with pytest.raises(ValueError):
        on_grid(float("nan"), 10, True)
    with pytest.raises(ValueError):
        on_grid(1.0, 0, True)


def test_outward_contains_the_padded_interval():
    lo, hi = outward(-0.3, 0.7, 1e-9, 10**9)
    assert lo < Fraction(-0.3) and hi > Fraction(0.7)


def test_atomic_write_replaces_and_refuses_bad_targets(tmp_path):
    target = tmp_path / "out.txt"
    atomic_write_text(target, "old")
    atomic_write_text(target, "new")
    assert target.read_text() == "new"
    assert [p.name for p in tmp_path.iterdir()] == ["out.txt"]  # no temporary left behind
    umask = os.umask(0)
    os.umask(umask)
    assert target.stat().st_mode & 0o777 == 0o666 & ~umask
    atomic_write_bytes(tmp_path / "p.bin", b"x", durable=True, private=True)
    assert (tmp_path / "p.bin").stat().st_mode & 0o777 == 0o600
    with pytest.raises(OutputError, match="is a directory"):
        atomic_write_text(tmp_path, "x")
    with pytest.raises(OutputError, match="does not exist"):
        atomic_write_text(tmp_path / "missing" / "f.txt", "x")


def test_versions_records_the_solver_stack():
    v = versions()
    for key in ("python", "numpy", "sympy", "cvxpy", "clarabel", "formcert"):
        assert key in v and v[key]


def test_yaml_reader_refuses_duplicate_keys_with_the_line():
    with pytest.raises(ConfigError, match=r"duplicate key 'a' \(first at line 1\)") as info:
        parse_yaml_mapping("a: 1\nb:\n  c: 2\na: 3\n", "f.yaml")
    assert str(info.value).startswith("f.yaml: <root>: not valid YAML at line 4")
    with pytest.raises(ConfigError, match="duplicate key 'c'"):
        parse_yaml_mapping("b:\n  c: 2\n  c: 3\n", "f.yaml")
    assert parse_yaml_mapping("base: &b {x: 1}\nd:\n  <<: *b\n  y: 2\n")["d"] == {"x": 1, "y": 2}


@pytest.mark.parametrize(("text", "reason"), [
    ("", "empty file"), ("- 1\n- 2\n", "expected a mapping at the top level, got list"),
    ("a: [1\n", "not valid YAML at line"), ("!!python/object:os.system {}\n", "not valid YAML"),
])
def test_yaml_reader_one_line_errors(text, reason):
    with pytest.raises(ConfigError, match=reason) as info:
        parse_yaml_mapping(text, "f.yaml")
    assert "\n" not in str(info.value)


def test_yaml_file_reader_limits(tmp_path):
    big = tmp_path / "big.yaml"
    big.write_text("a: " + "x" * 100 + "\n")
    with pytest.raises(ConfigError, match="file larger than 50 bytes"):
        read_yaml_mapping(big, max_bytes=50)
    with pytest.raises(ConfigError, match="file not found"):
        read_yaml_mapping(tmp_path / "nope.yaml")
    (tmp_path / "bad.yaml").write_bytes(b"a: \xff\n")
    with pytest.raises(ConfigError, match="not UTF-8"):
        read_yaml_mapping(tmp_path / "bad.yaml")
