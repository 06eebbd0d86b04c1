"""``verify sweep``: sweep-file validation, design expansion, overrides, resume, executors, outputs.

The real composition check runs only on the one-follower example (``examples/sbc_experiment.yaml``)
with coarse search options (a few seconds a point); tests of the bookkeeping around it (exit codes,
plots, store mismatch) replace the check by a fake report, which is cheap and deterministic.
"""

from __future__ import annotations

import csv
import math
import types
from pathlib import Path

import pytest
import yaml

from verify.campaign import InProcessExecutor
from verify.cli import main
from verify.composition import CertificateRow
from verify.crosscheck.sweep import (
    SweepPayload,
    evaluate_point,
    load_sweep,
    point_config,
    run_sweep,
    write_table,
)
from verify.crosscheck.sweep import run as sweep_module

ROOT = Path(__file__).resolve().parents[3]
SBC = ROOT / "examples" / "sbc_experiment.yaml"
THREE = ROOT / "examples" / "three_robots.yaml"
#: coarse, still sound: the exact checker decides every certificate whatever the search resolution
CHEAP = {"switched": False, "grid": 400, "box_steps": 6}


def write_sweep(path: Path, data: dict | str) -> Path:
    path.write_text(data if isinstance(data, str) else yaml.safe_dump(data, sort_keys=False))
    return path


def tiny_design(**extra) -> dict:
    """Three points on the one-follower example: k1 in {0.8, 1.2} x W_max in {0.2}, plus k1 = 1.6."""
    return {"name": "tiny", "design": "grid",
            "parameters": {"k1": {"path": "controllers.SB12.k1", "values": [0.8, 1.2, 1.6]},
                           "W_max": {"path": "assumptions.W_max", "values": [0.2]}},
            "options": CHEAP} | extra


def read_table(path: Path, drop=("seconds",)) -> list[dict]:
    with open(path, newline="") as fh:
        return [{k: v for k, v in row.items() if k not in drop} for row in csv.DictReader(fh)]


class Counter:
    """Counts the composition checks of this process; optionally raises KeyboardInterrupt at call ``stop_at``."""

    def __init__(self, real, stop_at: int | None = None):
        self.real, self.stop_at, self.calls = real, stop_at, []

    def __call__(self, formation, config, options, progress=None):
        if self.stop_at is not None and len(self.calls) + 1 == self.stop_at:
            raise KeyboardInterrupt("stopped by the test")
        self.calls.append(formation.controller("SB12").k1)
        return self.real(formation, config, options, progress)


def fake_check(formation, config, options, progress=None):
    """A report whose verdicts are a simple function of the parameters (no solver: microseconds)."""
    ctrl = next(c for c in formation.controllers if hasattr(c, "k1"))
    w_max = formation.assumptions.W_max
    rows = (CertificateRow("controller/X/domain", "CERTIFIED", 1.0, True),
            CertificateRow("prepares/R/X>Y", "CERTIFIED" if ctrl.k1 * 0.2 >= w_max else "REFUTED",
                           ctrl.k1 * 0.2 - w_max, True),
            CertificateRow("prepares/R/Y>X", "INCONCLUSIVE", None, False))
    return types.SimpleNamespace(rows=rows, ok=all(r.verdict == "CERTIFIED" for r in rows if r.required),
                                 controllers={})


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """One uninterrupted in-process CLI run of the tiny design with the real check (shared)."""
    base = tmp_path_factory.mktemp("reference")
    sweep = write_sweep(base / "tiny.yaml", tiny_design())
    code = main(["sweep", str(SBC), str(sweep), "--out", str(base / "out"), "--quiet"])
    return code, base / "out", sweep


# ------------------------------------------------------------------------------------------ bad input


BAD = [
    ("unknown top-level key", tiny_design(desing="grid"), "desing", "unknown key"),
    ("design misspelt", tiny_design(design="grd"), "design", "grd"),
    ("value not a number",
     tiny_design(parameters={"k1": {"path": "controllers.SB12.k1", "values": ["fast"]}}), "parameters.k1.values.0",
     "fast"),
    ("path matches nothing",
     tiny_design(parameters={"k1": {"path": "controllers.SB99.k1", "values": [1.0]}}), "parameters.k1.path",
     "SB99"),
    ("key the schema does not know",
     tiny_design(parameters={"n": {"path": "sensors.range_nois", "values": [0.1]}}), "parameters.n",
     "range_nois"),
    ("path and paths",
     tiny_design(parameters={"k1": {"path": "controllers.SB12.k1", "paths": ["controllers.SB12.k2"],
                                    "values": [1.0]}}), "parameters.k1", "exactly one"),
    ("empty range",
     tiny_design(parameters={"k1": {"path": "controllers.SB12.k1", "range": {"min": 2, "max": 1, "steps": 3}}}),
     "parameters.k1.range.max", "must exceed"),
    ("grid range without steps",
     tiny_design(parameters={"k1": {"path": "controllers.SB12.k1", "range": {"min": 1, "max": 2}}}),
     "parameters.k1.range.steps", "steps"),
    ("random without n", tiny_design(design="random"), "n", "number of points"),
    ("one path on two axes",
     tiny_design(parameters={"a": {"path": "controllers.SB12.k1", "values": [1.0]},
                             "b": {"paths": ["controllers.*.k1"], "values": [2.0]}}), "parameters.b.paths.0",
     "axis a"),
    ("axis named like a column",
     tiny_design(parameters={"status": {"path": "controllers.SB12.k1", "values": [1.0]}}), "parameters.status",
     "column"),
    ("not a number in the config",
     tiny_design(parameters={"a": {"path": "controllers.SB12.type", "values": [1.0]}}), "parameters.a.path",
     "not a number"),
]


@pytest.mark.parametrize("data,key,reason", [b[1:] for b in BAD], ids=[b[0] for b in BAD])
def test_bad_sweep_file_is_one_line_exit_2_and_writes_nothing(tmp_path, capsys, data, key, reason):
    sweep = write_sweep(tmp_path / "bad.yaml", data)
    out = tmp_path / "out"
    code = main(["sweep", str(SBC), str(sweep), "--out", str(out)])
    err = capsys.readouterr().err
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith(f"error: {sweep}: {key}:"), err
    assert reason in lines[0]
    assert "Traceback" not in err
    assert not out.exists()


def test_unreadable_files_and_bad_flags_exit_2(tmp_path, capsys):
    sweep = write_sweep(tmp_path / "s.yaml", tiny_design())
    cases = [
        (["sweep", str(SBC), str(tmp_path / "missing.yaml")], "missing.yaml: <root>: file not found"),
        (["sweep", str(SBC), str(write_sweep(tmp_path / "y.yaml", "design: [grid\n"))], "not valid YAML"),
        (["sweep", str(tmp_path / "nope.yaml"), str(sweep)], "nope.yaml: <root>: file not found"),
        (["sweep", str(SBC), str(sweep), "--plot", str(tmp_path / "map.pdf")], ".png or .svg"),
        (["sweep", str(SBC), str(sweep), "--montecarlo", "-3"], "--montecarlo -3"),
        (["sweep", str(SBC), str(sweep), "--workers", "0"], "--workers"),
    ]
    for argv, needle in cases:
        code = main([*argv, "--out", str(tmp_path / "out")])
        err = capsys.readouterr().err
        assert code == 2, argv
        assert len(err.strip().splitlines()) == 1 and needle in err, err
    assert not (tmp_path / "out").exists()


# ------------------------------------------------------------------------------------ design expansion


def test_grid_expands_to_the_product_in_file_order(tmp_path):
    sweep = write_sweep(tmp_path / "g.yaml", {
        "design": "grid",
        "parameters": {"k1": {"path": "controllers.SB12.k1", "values": [0.5, 1.0]},
                       "d": {"path": "robots.R2.d", "range": {"min": 0.05, "max": 0.15, "steps": 3}},
                       "w": {"path": "assumptions.W_max", "range": {"min": 0.01, "max": 1.0, "steps": 3,
                                                                    "scale": "log"}}}})
    design = load_sweep(sweep, SBC)
    assert design.kind == "grid" and len(design.points) == 2 * 3 * 3
    assert design.axes[1].values == (0.05, 0.1, 0.15)  # rounded: no 0.15000000000000002 in the configs
    assert design.axes[2].values == (0.01, 0.1, 1.0)
    assert [p.index for p in design.points] == list(range(18))
    assert design.points[0].values == (("k1", 0.5), ("d", 0.05), ("w", 0.01))
    assert design.points[1].values == (("k1", 0.5), ("d", 0.05), ("w", 0.1))
    assert design.points[-1].values == (("k1", 1.0), ("d", 0.15), ("w", 1.0))
    assert len({p.values for p in design.points}) == 18


def test_random_design_is_reproducible_from_the_seed(tmp_path):
    data = {"design": "random", "n": 40, "seed": 11,
            "parameters": {"k1": {"path": "controllers.SB12.k1", "range": {"min": 0.5, "max": 2.0}},
                           "w": {"path": "assumptions.W_max", "range": {"min": 0.01, "max": 1.0, "scale": "log"}},
                           "psi": {"path": "controllers.SB12.psi_d", "values": [170.0, 180.0, 190.0]}}}
    sweep = write_sweep(tmp_path / "r.yaml", data)
    first, again = load_sweep(sweep, SBC), load_sweep(sweep, SBC)
    assert first.points == again.points and first.seed == 11 and len(first.points) == 40
    k1 = [p.value("k1") for p in first.points]
    w = [p.value("w") for p in first.points]
    assert all(0.5 <= x <= 2.0 for x in k1) and len(set(k1)) == 40
    assert all(0.01 <= x <= 1.0 for x in w)
    assert sum(x < 0.1 for x in w) > 10  # log-uniform: about half the draws below the geometric middle
    assert {p.value("psi") for p in first.points} == {170.0, 180.0, 190.0}
    # --seed overrides the file's seed; another seed gives other points, the same seed the same ones
    other = load_sweep(sweep, SBC, seed=12)
    assert other.seed == 12 and other.points != first.points
    assert load_sweep(sweep, SBC, seed=11).points == first.points
    # an axis's draws come from its own stream: adding an axis does not move the others
    data["parameters"]["extra"] = {"path": "controllers.SB12.k2", "range": {"min": 1.0, "max": 2.0}}
    wider = load_sweep(write_sweep(tmp_path / "r2.yaml", data), SBC)
    assert [p.value("k1") for p in wider.points] == k1


def test_tied_and_wildcard_paths_resolve_to_the_right_entries(tmp_path):
    sweep = write_sweep(tmp_path / "t.yaml", {
        "design": "grid",
        "parameters": {"k1": {"paths": ["controllers.*.k1"], "values": [0.7]},
                       "d": {"path": "robots.@followers.d", "values": [0.12]},
                       "l_ssc": {"path": "controllers.S13S23.l_d", "values": [1.05]},
                       "psi": {"paths": ["controllers.SB1?.psi_d", "controllers.SB23.psi_d"], "values": [150.0]},
                       "noise": {"path": "sensors.range_noise", "values": [0.02]},
                       "vmax": {"path": "robots.R2.v_max", "values": [1.5]}}})
    design = load_sweep(sweep, THREE)
    labels = {ax.name: ax.labels for ax in design.axes}
    # NAV3 (AutonNavig) has no k1; AVOID3 (SDoC) has one
    assert labels["k1"] == ("controllers.SB12.k1", "controllers.SB13.k1", "controllers.SB23.k1",
                            "controllers.S13S23.k1", "controllers.AVOID3.k1")
    assert labels["d"] == ("robots.R2.d", "robots.R3.d")  # the reference robot R1 is not a follower
    assert design.axes[1].paths == (("robots", 1, "d"), ("robots", 2, "d"))
    assert labels["l_ssc"] == ("controllers.S13S23.l_d.0", "controllers.S13S23.l_d.1")
    assert labels["psi"] == ("controllers.SB12.psi_d", "controllers.SB13.psi_d", "controllers.SB23.psi_d")
    payload = SweepPayload(str(THREE), design.base, design.axes, design.points, design.options)
    formation = point_config(payload, design.points[0])
    assert {c.name: c.k1 for c in formation.controllers if hasattr(c, "k1")} == dict.fromkeys(
        ("SB12", "SB13", "SB23", "S13S23", "AVOID3"), 0.7)
    assert [r.d for r in formation.robots] == [0.1, 0.12, 0.12]
    assert formation.controller("S13S23").l_d == (1.05, 1.05)
    assert formation.controller("SB13").psi_d == pytest.approx(math.radians(150.0))
    assert formation.sensors.range_noise == 0.02 and formation.robot("R2").v_max == 1.5
    # untouched entries keep their values, and the base dict is never modified
    assert formation.controller("SB12").k2 == 1.0 and formation.assumptions.W_max == 0.1
    assert design.base["robots"][1]["d"] == 0.1


def test_a_point_with_an_invalid_config_is_a_row_not_a_crash(tmp_path):
    sweep = write_sweep(tmp_path / "i.yaml", {
        "design": "grid", "parameters": {"d": {"path": "robots.R2.d", "values": [0.7]}}})  # l_d = 0.6 < d
    design = load_sweep(sweep, SBC)
    payload = SweepPayload(str(SBC), design.base, design.axes, design.points, design.options)
    chunk = types.SimpleNamespace(start=0, index=0)
    result = evaluate_point(chunk, payload)
    assert result.status == "invalid" and result.ok is None
    assert result.reason.startswith("controllers.SB12.l_d:") and "must exceed the offset d = 0.7" in result.reason


# ------------------------------------------------------------------------------ real runs: resume, executors


def test_reference_run_writes_the_table_report_and_map(reference):
    code, out, _ = reference
    assert code == 0
    rows = read_table(out / "table.csv")
    assert [r["k1"] for r in rows] == ["0.8", "1.2", "1.6"]
    assert all(r["status"] == "ok" and r["required_total"] == "2" for r in rows)
    for r in rows:  # the counts and the verdict agree with the per-certificate columns
        verdicts = [r["controller/SB12/domain:verdict"], r["controller/SB12/goal:verdict"]]
        assert int(r["required_certified"]) == verdicts.count("CERTIFIED")
        assert r["ok"] == str(verdicts == ["CERTIFIED", "CERTIFIED"])
        assert set(verdicts) <= {"CERTIFIED", "REFUTED", "INCONCLUSIVE"}
        # a certified region comes with its (positive) margin
        assert all(float(r[f"controller/SB12/{k}:margin"]) > 0 for k, v in zip(("domain", "goal"), verdicts,
                                                                               strict=True) if v == "CERTIFIED")
    report = yaml.safe_load((out / "sweep.json").read_text())
    assert report["seed"] == 0 and report["versions"]["numpy"] and report["options"] == CHEAP
    assert [p["composition_seed"] for p in report["points"]] == [8, 8, 8]  # the config's seed
    assert report["campaign"]["computed"] == 3 and report["campaign"]["resumed"] == 0
    assert (out / "robustness_map.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert len(list((out / "store").glob("chunk-*.pkl"))) == 3


def test_interrupted_sweep_resumes_without_recomputing(reference, tmp_path, monkeypatch, capsys):
    _, ref_out, sweep = reference
    out = tmp_path / "out"
    real = sweep_module.check_composition
    first = Counter(real, stop_at=3)  # two points finish, the third is interrupted
    monkeypatch.setattr(sweep_module, "check_composition", first)
    assert main(["sweep", str(SBC), str(sweep), "--out", str(out), "--quiet"]) == 130  # as after Ctrl-C
    assert "2 of 3 points are stored" in capsys.readouterr().err
    assert first.calls == [0.8, 1.2] and not (out / "table.csv").exists()
    stored = {p.name: p.stat().st_mtime_ns for p in (out / "store").glob("chunk-*.pkl")}
    assert len(stored) == 2

    second = Counter(real)
    monkeypatch.setattr(sweep_module, "check_composition", second)
    assert main(["sweep", str(SBC), str(sweep), "--out", str(out)]) == 0
    captured = capsys.readouterr()
    assert second.calls == [1.6]  # only the missing point was computed
    assert "resuming: 2 of 3 points" in captured.err and "(2 resumed, 1 computed)" in captured.out
    assert all((out / "store" / name).stat().st_mtime_ns == t for name, t in stored.items())
    assert read_table(out / "table.csv") == read_table(ref_out / "table.csv")

    third = Counter(real)
    monkeypatch.setattr(sweep_module, "check_composition", third)
    assert main(["sweep", str(SBC), str(sweep), "--out", str(out), "--quiet"]) == 0
    assert third.calls == []  # a finished sweep computes nothing
    assert read_table(out / "table.csv") == read_table(ref_out / "table.csv")


def test_process_pool_gives_the_same_table(reference, tmp_path):
    _, ref_out, sweep = reference
    out = tmp_path / "pool"
    assert main(["sweep", str(SBC), str(sweep), "--out", str(out), "--workers", "2", "--quiet"]) == 0
    assert read_table(out / "table.csv") == read_table(ref_out / "table.csv")
    report = yaml.safe_load((out / "sweep.json").read_text())
    assert report["campaign"]["executor"].startswith("process pool (2 workers")


def test_montecarlo_cross_check_is_recorded(tmp_path):
    sweep = write_sweep(tmp_path / "mc.yaml", tiny_design(
        parameters={"k1": {"path": "controllers.SB12.k1", "values": [1.0]}}))
    design = load_sweep(sweep, SBC)
    with InProcessExecutor() as executor:
        result = run_sweep(design, executor, None, montecarlo_runs=8, montecarlo_duration=10.0)
    (point,) = result.points
    assert point.status == "ok"
    mc = point.montecarlo
    assert mc["runs"] == 8 and mc["alarms"] == 0
    # Monte Carlo samples the certified domain exactly when the composition certified it
    assert mc["controllers"]["SB12"]["certified"] == point.ok
    assert (mc["success_min"] is None) != point.ok
    # the point's Monte Carlo seed is its campaign chunk's stream: stable across runs and executors
    assert mc["seed"] == int(__import__("numpy").random.SeedSequence(0, spawn_key=(0, 0)).generate_state(1)[0])
    write_table(result, tmp_path)
    (row,) = read_table(tmp_path / "table.csv")
    assert row["mc_runs"] == "8" and row["mc_alarms"] == "0"


# ------------------------------------------------------------------- bookkeeping with a fake (cheap) check


def test_a_point_that_raises_is_an_error_row_exit_1_and_is_retried(tmp_path, monkeypatch, capsys):
    sweep = write_sweep(tmp_path / "e.yaml", tiny_design())
    out = tmp_path / "out"
    calls = []

    def flaky(formation, config, options, progress=None):
        calls.append(formation.controller("SB12").k1)
        if formation.controller("SB12").k1 == 1.2:
            raise RuntimeError("solver exploded")
        return fake_check(formation, config, options)

    monkeypatch.setattr(sweep_module, "check_composition", flaky)
    assert main(["sweep", str(SBC), str(sweep), "--out", str(out)]) == 1
    captured = capsys.readouterr()
    assert "ERROR RuntimeError: solver exploded" in captured.err and "1 failed" in captured.out
    rows = read_table(out / "table.csv")
    assert [r["status"] for r in rows] == ["ok", "error", "ok"]
    assert "solver exploded" in rows[1]["error"] and rows[1]["ok"] == ""
    # the failed point is not stored: the next run tries it again, and only it
    calls.clear()
    monkeypatch.setattr(sweep_module, "check_composition", fake_check)
    assert main(["sweep", str(SBC), str(sweep), "--out", str(out), "--quiet"]) == 0
    assert [r["status"] for r in read_table(out / "table.csv")] == ["ok", "ok", "ok"]


def test_a_store_of_another_sweep_is_refused(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(sweep_module, "check_composition", fake_check)
    out = tmp_path / "out"
    assert main(["sweep", str(SBC), str(write_sweep(tmp_path / "a.yaml", tiny_design())), "--out", str(out),
                 "--quiet"]) == 0
    before = (out / "table.csv").read_bytes()
    other = write_sweep(tmp_path / "b.yaml", tiny_design(
        parameters={"k1": {"path": "controllers.SB12.k1", "values": [0.8, 3.0]}}))
    capsys.readouterr()
    assert main(["sweep", str(SBC), str(other), "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "different parameters" in err
    assert (out / "table.csv").read_bytes() == before


@pytest.mark.parametrize("kind", ["grid", "random"])
def test_robustness_map_of_three_axes(tmp_path, monkeypatch, kind):
    monkeypatch.setattr(sweep_module, "check_composition", fake_check)
    axes = {"k1": {"path": "controllers.SB12.k1"}, "W_max": {"path": "assumptions.W_max"},
            "d": {"path": "robots.R2.d"}}
    if kind == "grid":
        for ax, values in zip(axes.values(), ([0.5, 1.0, 2.0], [0.1, 0.2], [0.05, 0.1, 0.7]), strict=True):
            ax["values"] = values  # d = 0.7 > l_d: invalid configs appear as grey crosses
        data = {"design": "grid", "parameters": axes}
    else:
        for ax, (lo, hi) in zip(axes.values(), ((0.5, 2.0), (0.1, 0.3), (0.05, 0.15)), strict=True):
            ax["range"] = {"min": lo, "max": hi}
        data = {"design": "random", "n": 12, "seed": 3, "parameters": axes}
    sweep = write_sweep(tmp_path / "m.yaml", data)
    plot = tmp_path / "map.svg"
    assert main(["sweep", str(SBC), str(sweep), "--out", str(tmp_path / "out"), "--plot", str(plot),
                 "--quiet"]) == 0
    text = plot.read_text()
    assert text.lstrip().startswith("<?xml") and "<svg" in text
    rows = read_table(tmp_path / "out" / "table.csv")
    assert len(rows) == (18 if kind == "grid" else 12)
    if kind == "grid":
        assert sum(r["status"] == "invalid" for r in rows) == 6
        # the fake certifies X > Y exactly where 0.2 k1 >= W_max
        assert all((r["ok"] == "True") == (0.2 * float(r["k1"]) >= float(r["W_max"]))
                   for r in rows if r["status"] == "ok")
    for panel in ("d = 0.05", "d = 0.1", "d = 0.7") if kind == "grid" else ("d in [",):
        assert panel in text



def test_sampled_option_puts_t_star_and_the_sampled_verdict_in_the_table(tmp_path):
    """``options: {sampled: true}``: every point also certifies the sampled, noisy loop at its own camera rate;
    the table and sweep.json carry each controller's sampled verdict and T*, which no point exceeds its
    period with when CERTIFIED (and at 2 Hz the one SBC follower is not CERTIFIED)."""
    sweep = write_sweep(tmp_path / "rate.yaml", {
        "name": "rate", "design": "grid", "parameters": {"rate": {"path": "sensors.rate", "values": [2.0, 100.0]}},
        "options": CHEAP | {"sampled": True}})
    out = tmp_path / "out"
    assert main(["sweep", str(SBC), str(sweep), "--out", str(out), "--quiet"]) == 0
    rows = read_table(out / "table.csv")
    assert [r["rate"] for r in rows] == ["2.0", "100.0"]
    slow, fast = rows
    assert slow["sampled/SB12:verdict"] in ("INCONCLUSIVE", "REFUTED")
    for r in rows:
        if r["sampled/SB12:verdict"] == "CERTIFIED":
            assert float(r["sampled/SB12:t_star"]) >= 1 / float(r["rate"]) - 1e-12
    report = yaml.safe_load((out / "sweep.json").read_text())
    assert [p["sampled_loop"][0]["controller"] for p in report["points"]] == ["SB12", "SB12"]
    assert [p["sampled_loop"][0]["verdict"] for p in report["points"]] == [r["sampled/SB12:verdict"] for r in rows]
    plain = write_sweep(tmp_path / "plain.yaml", tiny_design(parameters={"k1": {"path": "controllers.SB12.k1",
                                                                                "values": [1.0]}}))
    assert main(["sweep", str(SBC), str(plain), "--out", str(tmp_path / "p"), "--quiet"]) == 0
    assert not any(c.startswith("sampled/") for c in read_table(tmp_path / "p" / "table.csv")[0])
