"""Certificate regression: no certificate of a shipped example may silently disappear.

For each example with a baseline in ``tests/certificates/`` (regenerate with
``.venv/bin/python scripts/regenerate_baselines.py``) this runs, exactly as CI would::

    verify check-composition examples/EXAMPLE.yaml --expect tests/certificates/EXAMPLE.json \\
        --no-switched --no-sampled --certificates DIR

(the baselines hold the idealised loop's certificates; the switched analysis and the sampled-loop
certificates are tested by ``test_check_composition.py``, ``formation/test_switched.py`` and
``formation/test_sampled.py``)

and fails naming every certificate that was CERTIFIED in the baseline and is not now, or whose
margin shrank by more than the baseline's tolerance (the CLI prints one ``LOST`` line per such
certificate and exits 1). Every certificate file written into DIR is then re-checked by
``verify check-certificate`` (in-process, so the interpreter starts once). Finally the regression must
be able to fail: a copy of the three-robot config with SB13's bearing set to eq. (19) as printed
(150 deg, valid only for ``d = 0``), and a copy of the Fig. 8 config with SB12's gain k1 broken
(1 -> 50), must each make it fail, naming every lost certificate.

``check-composition`` takes about 10 s of CPU on three_robots and on six_robots (measured 2026-12-18 on an
idle core, ``benchmarks/bench_composition.py``; several times that on cores shared with other jobs), so
one run per example is shared between the tests (across pytest-xdist workers too, through lock files
in the session's temporary root), and the broken runs are computed by whichever worker is free.
six_robots runs by default (not every one of its required relations is certified, so its expected
exit code is 1, and no certificate may be lost); ``FORMCERT_SKIP_SIX=1`` leaves it out locally.
"""

from __future__ import annotations

import contextlib
import fcntl
import io
import json
import os
import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace

import pytest

from verify.composition import compare_to_baseline

ROOT = Path(__file__).resolve().parents[2]
BASELINES = ROOT / "tests" / "certificates"
FAST = ("three_robots", "sbc_experiment")
SLOW = ("six_robots",)  # ~10 s of CPU: runs by default, FORMCERT_SKIP_SIX=1 skips it
RUN_SLOW = os.environ.get("FORMCERT_SKIP_SIX") != "1"
TIMEOUT = 1800  # seconds; ~1 min for three_robots on an idle core


def _verify() -> list[str]:
    exe = Path(sys.executable).with_name("verify")
    return [str(exe)] if exe.exists() else [sys.executable, "-m", "verify"]


def _check_composition(config: Path, baseline: Path, workdir: Path) -> dict:
    certs, out = workdir / "certificates", workdir / "composition.json"
    cmd = [*_verify(), "check-composition", str(config), "--expect", str(baseline), "--no-switched",
           "--no-sampled", "--certificates", str(certs), "--json", str(out), "--quiet"]
    proc = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=TIMEOUT)
    return {"cmd": " ".join(cmd), "rc": proc.returncode, "stdout": proc.stdout, "stderr": proc.stderr,
            "json": json.loads(out.read_text()) if out.exists() else None,
            "certificates": sorted(str(p) for p in certs.glob("*.json"))}


def _shared_root(tmp_path_factory) -> Path:
    base = tmp_path_factory.getbasetemp()
    return base.parent if os.environ.get("PYTEST_XDIST_WORKER") else base


def _broken_config(root: Path) -> Path:
    """three_robots with SB13's bearing from eq. (19) as printed (150 deg, valid only for d = 0)."""
    text = (ROOT / "examples" / "three_robots.yaml").read_text()
    assert "psi_d: 155.545" in text
    config = root / f"three_robots_psi150.{os.getpid()}.yaml"  # per worker: never rewritten while read
    config.write_text(text.replace("psi_d: 155.545", "psi_d: 150.0"))
    return config


#: the Fig. 8 controller's gain k1 broken: the output error enters the internal dynamics through s = k1 e_l, and at
#: k1 = 50 even the converged outputs leave no band of decrease, so SB12's domain and goal are REFUTED
BROKEN_GAIN = ("k1: 1.0, k2: 1.0", "k1: 50.0, k2: 1.0")


def _broken_gain_config(root: Path) -> Path:
    """sbc_experiment with SB12's k1 = 50 (a mistyped gain)."""
    text = (ROOT / "examples" / "sbc_experiment.yaml").read_text()
    line = next(ln for ln in text.splitlines() if ln.strip().startswith("SB12:"))
    assert BROKEN_GAIN[0] in line, line
    config = root / f"sbc_experiment_k1_50.{os.getpid()}.yaml"
    config.write_text(text.replace(line, line.replace(*BROKEN_GAIN)))
    return config


def _jobs(root: Path) -> dict[str, tuple[Path, Path]]:
    """key -> (config, baseline) of every check-composition run this module needs."""
    jobs = {e: (Path("examples") / f"{e}.yaml", BASELINES / f"{e}.json") for e in (*FAST, *(SLOW if RUN_SLOW else ()))}
    jobs["three_robots_psi150"] = (_broken_config(root), BASELINES / "three_robots.json")
    jobs["sbc_experiment_k1_50"] = (_broken_gain_config(root), BASELINES / "sbc_experiment.json")
    return jobs


def _compute(root: Path, key: str, config: Path, baseline: Path, block: bool) -> bool:
    """Compute run ``key`` unless it is done; False if another worker holds it and ``block`` is False."""
    with open(root / f"{key}.lock", "w") as lock:
        try:
            fcntl.flock(lock, fcntl.LOCK_EX | (0 if block else fcntl.LOCK_NB))
        except BlockingIOError:
            return False
        try:
            result = root / f"{key}.json"
            if not result.exists():
                workdir = root / key
                workdir.mkdir(exist_ok=True)
                result.write_text(json.dumps(_check_composition(config, baseline, workdir)))
            return True
        finally:
            fcntl.flock(lock, fcntl.LOCK_UN)


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """One run per config per test session, shared by every test and every xdist worker.

    The first worker to get here computes whatever run nobody else is computing (so two workers run
    two different configs at once instead of one waiting for the other), then waits for the rest.
    """
    root = _shared_root(tmp_path_factory) / "formcert-regression"
    root.mkdir(exist_ok=True)
    jobs = _jobs(root)
    pending = list(jobs)
    while pending:
        pending = [k for k in pending if not _compute(root, k, *jobs[k], block=False)]
        if pending:
            _compute(root, pending[0], *jobs[pending[0]], block=True)
            pending = pending[1:]
    return lambda key: json.loads((root / f"{key}.json").read_text())


def _examples():
    return [*FAST, *(pytest.param(e, marks=pytest.mark.skipif(not RUN_SLOW, reason="FORMCERT_SKIP_SIX=1"))
                     for e in SLOW)]


def _lost(run: dict) -> list[str]:
    return [line[len("LOST "):] for line in run["stdout"].splitlines() if line.startswith("LOST ")]


def _is_loss(line: str) -> bool:
    """A LOST line of --expect: the verdict fell from CERTIFIED, or the margin shrank beyond the tolerance."""
    why = line.split(": ", 1)[1]
    return why.startswith("was CERTIFIED, now ") or why.startswith("margin shrank from ")


# ------------------------------------------------------------------------------------------------ baselines
@pytest.mark.parametrize("example", [*FAST, *SLOW])
def test_baseline_file_is_well_formed(example):
    path = BASELINES / f"{example}.json"
    assert path.exists(), f"no baseline for examples/{example}.yaml: run scripts/regenerate_baselines.py"
    data = json.loads(path.read_text())
    assert data["tolerance"] == 0.05
    assert "scripts/regenerate_baselines.py" in data["comment"]
    rows = data["certificates"]
    assert rows and len({r["id"] for r in rows}) == len(rows), "certificate ids must be unique"
    for r in rows:
        assert set(r) == {"id", "verdict", "margin", "required"}, r
        assert r["verdict"] in {"CERTIFIED", "REFUTED", "INCONCLUSIVE"}, r
        assert r["margin"] is None or isinstance(r["margin"], float | int), r
    assert any(r["verdict"] == "CERTIFIED" for r in rows)


def test_every_shipped_example_has_a_baseline():
    shipped = {p.stem for p in (ROOT / "examples").glob("*.yaml")}
    assert shipped <= {p.stem for p in BASELINES.glob("*.json")}, "regenerate: scripts/regenerate_baselines.py"


# ------------------------------------------------------------------------------------------------ regression
@pytest.mark.slow
@pytest.mark.parametrize("example", _examples())
def test_no_certificate_lost(example, runs):
    run = runs(example)
    assert run["json"] is not None, f"{run['cmd']} wrote no JSON (exit {run['rc']}):\n{run['stderr']}"
    lost = _lost(run)
    assert not lost, (f"{len(lost)} certificate(s) of examples/{example}.yaml lost against "
                      f"tests/certificates/{example}.json:\n  " + "\n  ".join(lost)
                      + "\n(if deliberate: .venv/bin/python scripts/regenerate_baselines.py " + example + ")")
    baseline = json.loads((BASELINES / f"{example}.json").read_text())
    was_ok = all(r["verdict"] == "CERTIFIED" for r in baseline["certificates"] if r["required"])
    stale = (f" (more is certified than tests/certificates/{example}.json records: review and regenerate it, "
             f".venv/bin/python scripts/regenerate_baselines.py {example})" if run["rc"] == 0 and not was_ok else "")
    assert run["rc"] == (0 if was_ok else 1), (f"exit {run['rc']}{stale}:\n{run['stdout'][-2000:]}\n"
                                               f"{run['stderr'][-2000:]}")
    now = {r["id"] for r in run["json"]["certificates"]}
    missing = [r["id"] for r in baseline["certificates"] if r["id"] not in now]
    assert not missing, f"certificate ids no longer reported: {missing}"


@pytest.mark.slow
@pytest.mark.parametrize("example", _examples())
def test_written_certificates_recheck(example, runs):
    from verify.cli import main

    run = runs(example)
    files = run["certificates"]
    baseline = json.loads((BASELINES / f"{example}.json").read_text())
    # every CERTIFIED row has at least one certificate file (domain/goal: controller.<name>.json)
    assert len(files) >= sum(1 for r in baseline["certificates"] if r["verdict"] == "CERTIFIED")
    bad = []
    for path in files:
        out = io.StringIO()
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(out):
            rc = main(["check-certificate", path])
        if rc != 0 or not out.getvalue().startswith("VALID"):
            bad.append(f"{Path(path).name}: exit {rc}: {out.getvalue().strip()[:300]}")
    assert not bad, "verify check-certificate rejects:\n  " + "\n  ".join(bad)


# ------------------------------------------------------------------------------------------------ it can fail
@pytest.mark.slow
def test_broken_bearing_names_the_lost_certificate(runs):
    """SB13 psi_d = 150 deg (eq. (19) as printed, true only for d = 0): goal(SB13) leaves l23 = 0.915, at or
    beyond the edge of S13S23's certified domain, so 'SB13 prepares S13S23' is refuted or keeps only a sliver
    of its margin, and must be reported lost either way."""
    run = runs("three_robots_psi150")
    lost = _lost(run)
    assert run["rc"] == 1, run["stdout"][-2000:] + run["stderr"][-2000:]
    named = [line for line in lost if line.startswith("prepares/R3/SB13>S13S23: ")]
    assert named and all(_is_loss(line) for line in named), lost
    baseline_ids = {r["id"] for r in json.loads((BASELINES / "three_robots.json").read_text())["certificates"]
                    if r["verdict"] == "CERTIFIED"}
    for line in lost:  # every LOST line names a certificate that the baseline had CERTIFIED
        assert line.split(":", 1)[0] in baseline_ids, line
    if any(": was CERTIFIED, now " in line for line in named):  # a required relation gone: no composition
        assert "composition: NOT CERTIFIED" in run["stdout"]


@pytest.mark.slow
def test_broken_gain_names_the_lost_certificates(runs):
    """SB12's k1 = 50 in examples/sbc_experiment.yaml (a mistyped gain): s = k1 e_l dominates the internal
    dynamics, and --expect must name both of SB12's certificates (domain and goal) as lost: refuted, or with
    a margin far below the baseline's (the domain's |e_l| collapses)."""
    run = runs("sbc_experiment_k1_50")
    assert run["rc"] == 1, run["stdout"][-2000:] + run["stderr"][-2000:]
    lost = _lost(run)
    baseline = json.loads((BASELINES / "sbc_experiment.json").read_text())
    certified = {r["id"] for r in baseline["certificates"] if r["verdict"] == "CERTIFIED"}
    assert {line.split(":", 1)[0] for line in lost} == certified, lost  # every certificate of SB12, by name
    assert all(_is_loss(line) for line in lost), lost


def test_margin_shrink_beyond_tolerance_is_lost():
    """The margin rule of --expect, on the shipped baseline (no solver run): a margin 10% below the
    baseline's is lost, 4% below is within the 5% tolerance."""
    baseline = json.loads((BASELINES / "sbc_experiment.json").read_text())
    rows = baseline["certificates"]

    def report(factor):
        return SimpleNamespace(rows=[SimpleNamespace(id=r["id"], verdict=r["verdict"],
                                                     margin=None if r["margin"] is None else r["margin"] * factor)
                                     for r in rows])

    assert compare_to_baseline(report(1.0), baseline) == []
    assert compare_to_baseline(report(0.96), baseline) == []
    lost = compare_to_baseline(report(0.9), baseline)
    assert {line.split(":", 1)[0] for line in lost} == {r["id"] for r in rows if r["verdict"] == "CERTIFIED"}
    assert all("margin shrank" in line for line in lost)


@pytest.mark.parametrize("example", _examples())
def test_run_verdict_per_follower_chain(example, runs):
    """Every follower of the desired mode has its own chain: the robots it depends on, its steps, its verdict."""
    from hybrid.config import load_config

    data = runs(example)["json"]
    formation = load_config(ROOT / "examples" / f"{example}.yaml")
    run = data["run"]
    followers = {r for r, _ in formation.mode(formation.desired_mode).assignment}
    assert set(run["chains"]) == followers
    by_id = {s["id"]: s for s in run["steps"]}
    for robot, chain in run["chains"].items():
        # the chain is the follower with every robot it follows, down to the reference
        need, todo = {robot}, [robot]
        while todo:
            for c in formation.palette(todo.pop()):
                for lead in c.leaders:
                    if lead not in need:
                        need.add(lead)
                        todo.append(lead)
        assert set(chain["robots"]) == need and chain["robots"][0] == formation.reference.robot
        assert chain["verdict"] in ("CERTIFIED", "NOT CERTIFIED")
        assert all(by_id[f]["verdict"] != "CERTIFIED" for f in chain["failing"])
        assert (chain["verdict"] == "CERTIFIED") == (not chain["failing"])
    certified_chains = all(c["verdict"] == "CERTIFIED" for c in run["chains"].values())
    assert (run["verdict"] == "CERTIFIED") == certified_chains
