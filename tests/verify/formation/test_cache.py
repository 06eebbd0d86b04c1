"""The certification cache (verify/formation/cache.py): a hit gives the same results, every certificate
re-checked; a tampered entry is not used; the key follows the config and the options; the CLI records it."""

from __future__ import annotations

import dataclasses
import json
import pickle
from fractions import Fraction
from pathlib import Path

import pytest

from hybrid.config import load_config
from proofs.verdict import Verdict
from verify.cli import main
from verify.formation.cache import CertificationCache
from verify.formation.domains import DomainOptions, certify_controllers

ROOT = Path(__file__).resolve().parents[3]
SBC = ROOT / "examples" / "sbc_experiment.yaml"
FAST = DomainOptions(grid=2000, box_steps=6)


@pytest.fixture(scope="module")
def formation():
    return load_config(SBC)


@pytest.fixture(scope="module")
def stored(formation, tmp_path_factory):
    cache = CertificationCache(tmp_path_factory.mktemp("certifications"))
    calls = []

    def compute():
        calls.append(1)
        return certify_controllers(formation, FAST)

    first, use_first = cache.certify(formation, FAST, compute)
    second, use_second = cache.certify(formation, FAST, compute)
    return cache, compute, calls, first, use_first, second, use_second


def _same(a, b):
    assert a.keys() == b.keys()
    for name in a:
        x, y = a[name], b[name]
        fields = ("verdict", "domain", "goal", "envelope", "reason")
        assert [getattr(x, f) for f in fields] == [getattr(y, f) for f in fields], name
        assert [n for n, _ in x.certificates] == [n for n, _ in y.certificates]


def test_a_hit_equals_the_search_and_rechecks_every_certificate(stored):
    _, _, calls, first, use_first, second, use_second = stored
    assert len(calls) == 1
    assert not use_first.hit and use_second.hit and use_first.key == use_second.key
    certified = [r for r in first.values() if r.verdict is Verdict.CERTIFIED]
    assert certified, "the example must certify something for this test to mean anything"
    assert use_second.rechecked == sum(len(r.certificates) for r in certified)
    _same(first, second)


def test_a_tampered_certificate_makes_the_entry_a_miss(stored, formation):
    cache, compute, calls, first, _, _, use = stored
    entry = cache.directory / f"{use.key}.pickle"
    data = pickle.loads(entry.read_bytes())
    name, result = next((n, r) for n, r in data["results"].items() if r.verdict is Verdict.CERTIFIED)
    cert_name, cert = result.certificates[0]
    claim = cert.claim
    level = getattr(claim.data, "level", None)
    assert level is not None, f"{cert_name}: expected a level claim"
    forged = dataclasses.replace(cert, claim=dataclasses.replace(claim, data=dataclasses.replace(
        claim.data, level=Fraction(level) * 4)))  # claims a four times larger invariant level
    data["results"][name] = dataclasses.replace(result, certificates=((cert_name, forged), *result.certificates[1:]))
    entry.write_bytes(pickle.dumps(data))
    before = len(calls)
    again, use_again = cache.certify(formation, FAST, compute)
    assert not use_again.hit and "does not check" in use_again.reason and name in use_again.reason
    assert len(calls) == before + 1
    _same(first, again)
    _, use_after = cache.certify(formation, FAST, compute)  # the recomputed entry replaced the forged one
    assert use_after.hit


def test_the_key_follows_config_and_options(formation, tmp_path):
    cache = CertificationCache(tmp_path)
    base = cache.key(formation, FAST)
    assert cache.key(formation, dataclasses.replace(FAST, grid=2001)) != base
    robot = formation.robots[1]
    moved = dataclasses.replace(formation, robots=(formation.robots[0], dataclasses.replace(robot, w_max=7.5),
                                                   *formation.robots[2:]))
    assert cache.key(moved, FAST) != base
    assert cache.key(dataclasses.replace(formation, source=Path("elsewhere.yaml")), FAST) == base


def test_cli_records_the_cache_and_refuses_a_file(tmp_path, capsys):
    out = tmp_path / "report.json"
    cache = tmp_path / "cache"
    args = ["check-composition", str(SBC), "--no-switched", "--no-sampled", "--quiet", "--cache", str(cache)]
    assert main([*args, "--json", str(out)]) == 0
    first = json.loads(out.read_text())
    assert main([*args, "--json", str(out)]) == 0
    second = json.loads(out.read_text())
    assert first["certification_cache"]["hit"] is False and second["certification_cache"]["hit"] is True
    assert [r["verdict"] for r in first["certificates"]] == [r["verdict"] for r in second["certificates"]]
    assert [r["margin"] for r in first["certificates"]] == [r["margin"] for r in second["certificates"]]
    capsys.readouterr()
    a_file = tmp_path / "plain"
    a_file.write_text("x")
    assert main(["check-composition", str(SBC), "--cache", str(a_file)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--cache" in err[0] and "not a directory" in err[0]
    assert main(["check-composition", str(SBC), "--cache", str(tmp_path / "no" / "such")]) == 2
    assert "does not exist" in capsys.readouterr().err
