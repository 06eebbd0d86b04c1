"""The edges a user meets first: start-up imports, output paths checked before any work, strict JSON with a
format and version, trajectories, progress lines, config errors all at once, angles in degrees."""

from __future__ import annotations

import csv
import io
import json
import math
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

from hybrid.config import ConfigError, load_config, load_config_text
from verify.cli import main
from verify.commands._common import Progress, strict

ROOT = Path(__file__).resolve().parents[2]
THREE = ROOT / "examples" / "three_robots.yaml"
SBC = ROOT / "examples" / "sbc_experiment.yaml"
HEAVY = ("sympy", "cvxpy", "casadi", "z3", "scipy", "numpy", "matplotlib", "clarabel", "flint")


def _strict_load(text: str):
    def refuse(token):
        raise AssertionError(f"non-standard JSON token {token}")

    return json.loads(text, parse_constant=refuse)


# ---- start-up ------------------------------------------------------------------------------------
@pytest.mark.parametrize("argv", [["--version"], ["--help"]])
def test_version_and_help_import_nothing_heavy(argv):
    code = ("import sys\nfrom verify.cli import main\n"
            f"try:\n    main({argv!r})\nexcept SystemExit:\n    pass\n"
            "print('MODULES', sorted({m.split('.')[0] for m in sys.modules} | "
            "{m for m in sys.modules if m.startswith('verify.commands')}))")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT)
    line = [x for x in proc.stdout.splitlines() if x.startswith("MODULES")][0]
    loaded = set(eval(line.split(" ", 1)[1]))  # our own repr of a list of strings  # noqa: S307
    assert not loaded & set(HEAVY), loaded & set(HEAVY)
    assert not any(m.startswith("verify.commands") for m in loaded)
    if argv == ["--help"]:
        for verb in ("check-composition", "simulate", "montecarlo"):
            assert verb in proc.stdout


def test_build_parser_for_one_verb_imports_only_that_verb():
    code = ("import sys\nfrom verify.cli import build_parser\nbuild_parser('check-certificate')\n"
            "print(sorted(m for m in sys.modules if m.startswith('verify.commands.')))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT).stdout
    assert "verify.commands.check_certificate" in out
    assert "verify.commands.check_composition" not in out and "verify.commands.simulate" not in out


def test_every_verbs_help_starts_without_the_heavy_libraries():
    """`verify VERB --help` builds only that verb's parser: no sympy, cvxpy, ..."""
    from verify.cli import VERBS

    for verb in VERBS:
        code = (f"import sys\nfrom verify.cli import build_parser\nbuild_parser({verb!r})\n"
                "print('MODULES', sorted({m.split('.')[0] for m in sys.modules}))")
        proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT)
        assert proc.returncode == 0, proc.stderr
        line = [x for x in proc.stdout.splitlines() if x.startswith("MODULES")][0]
        loaded = set(line.split(" ", 1)[1].strip("[]").replace("'", "").split(", "))
        slow = {"sympy", "cvxpy", "casadi", "z3", "scipy", "matplotlib", "clarabel", "numba"}  # numpy is quick
        assert not loaded & slow, (verb, loaded & slow)


# ---- output paths are checked before any work ----------------------------------------------------
def _bad_outputs(tmp_path):
    missing = str(tmp_path / "no_such_dir" / "out")
    a_file = tmp_path / "a_file"
    a_file.write_text("x")
    return [
        (["simulate", str(SBC), "--plot", missing + ".png"], "--plot"),
        (["simulate", str(SBC), "--json", missing + ".json"], "--json"),
        (["simulate", str(SBC), "--trajectory", missing + ".csv"], "--trajectory"),
        (["simulate", str(SBC), "--trajectory", str(tmp_path / "t.txt")], ".csv"),
        (["bounds", str(SBC), "--plot", missing + ".png"], "--plot"),
        (["bounds", str(SBC), "--json", missing + ".json"], "--json"),
        (["check-composition", str(SBC), "--json", missing + ".json"], "--json"),
        (["check-composition", str(SBC), "--certificates", str(a_file)], "not a directory"),
        (["check-composition", str(SBC), "--json", str(tmp_path)], "is a directory"),
        (["montecarlo", str(SBC), "-n", "2", "--json", missing + ".json"], "--json"),
        (["derive", str(SBC), "--json", missing + ".json"], "--json"),
        (["check-guards", str(SBC), "--json", missing + ".json"], "--json"),
    ]


def test_output_paths_checked_before_the_work(tmp_path, capsys):
    for argv, needle in _bad_outputs(tmp_path):
        start = time.perf_counter()
        code = main(argv)
        out, err = capsys.readouterr()
        assert code == 2, (argv, err)
        assert out == "", (argv, out)  # nothing computed, nothing printed
        lines = err.strip().splitlines()
        assert len(lines) == 1 and needle in lines[0] and "Traceback" not in err, (argv, err)
        assert time.perf_counter() - start >= 0  # (no timing claim; the empty stdout shows no work was done)
    assert not (tmp_path / "no_such_dir").exists()


# ---- strict JSON, header, units, no float noise --------------------------------------------------
def test_strict_replaces_nan_and_numpy():
    from fractions import Fraction

    import numpy as np

    data = strict({"a": float("nan"), "b": [np.float64(1.5), np.inf], "c": np.arange(2), "d": Fraction(1, 3)})
    assert data == {"a": None, "b": [1.5, None], "c": [0, 1], "d": "1/3"}
    json.dumps(data, allow_nan=False)


def test_bounds_json_is_strict_with_format_version_and_clean_sweep(tmp_path, capsys):
    out = tmp_path / "b.json"
    assert main(["bounds", str(SBC), "--sweep", "3", "--json", str(out), "--quiet"]) == 0
    capsys.readouterr()
    text = out.read_text()
    data = _strict_load(text)  # today: NaN for an uncertified sweep point
    assert data["format"] == "formcert-bounds/1" and data["formcert_version"] and "deg" in data["units"]
    sweep = data["sweeps"]["SB12"]
    for v in sweep["V_min"] + sweep["W_max"]:
        assert repr(v) == repr(float(f"{v:.12g}")) and len(repr(v)) < 12, v  # no 0.15000000000000002
    assert any(b is None for row in sweep["bound_deg"] for b in row)  # the uncertified corner is null, not NaN


def test_composition_json_has_format_and_version(tmp_path, capsys):
    out = tmp_path / "c.json"
    assert main(["check-composition", str(SBC), "--json", str(out), "--quiet"]) == 0
    text = capsys.readouterr().out
    data = _strict_load(out.read_text())
    assert data["format"] == "formcert-composition/1" and data["formcert_version"]
    # a single-mode formation never switches: no switched-stability section at all
    assert data["switched"] == {} and "switched stability" not in text and "dwell" not in text
    assert "prepares: none" in text


def test_simulate_json_and_trajectory(tmp_path, capsys):
    js, traj = tmp_path / "s.json", tmp_path / "t.csv"
    code = main(["simulate", str(SBC), "--duration", "2", "--json", str(js), "--trajectory", str(traj)])
    capsys.readouterr()
    assert code == 0
    data = _strict_load(js.read_text())
    assert data["format"] == "formcert-simulation/1" and data["trajectory"] == str(traj)
    rows = list(csv.DictReader(io.StringIO(traj.read_text())))
    assert len(rows) >= 2 * 30  # 30 Hz for 2 s
    assert {"t_s", "mode", "R1_x_m", "R2_theta_rad", "R2_v_mps", "R2_w_radps", "R2_controller"} <= set(rows[0])
    assert float(rows[0]["t_s"]) == 0.0 and float(rows[-1]["t_s"]) == pytest.approx(2.0, abs=0.05)
    assert all(-math.pi <= float(r["R2_theta_rad"]) <= math.pi for r in rows)
    assert {r["R2_controller"] for r in rows} == {"SB12"}
    # the first row is the config's initial pose
    f = load_config(SBC)
    assert float(rows[0]["R2_x_m"]) == pytest.approx(f.robot("R2").x)


# ---- progress ------------------------------------------------------------------------------------
def test_progress_heartbeat_on_a_silent_step_and_quiet():
    buf = io.StringIO()
    with Progress(heartbeat=0.2, stream=buf) as say:
        say("certifying SB12 (SBC) of R2")
        time.sleep(0.75)
    lines = buf.getvalue().splitlines()
    assert lines[0].endswith("certifying SB12 (SBC) of R2")
    still = [x for x in lines if "still certifying SB12" in x]
    assert len(still) >= 2, lines  # a line at least every heartbeat, although the step said nothing
    quiet = io.StringIO()
    with Progress(quiet=True, heartbeat=0.1, stream=quiet) as say:
        say("x")
        time.sleep(0.3)
    assert quiet.getvalue() == ""


# ---- config errors -------------------------------------------------------------------------------
def _three() -> dict:
    return yaml.safe_load(THREE.read_text())


def _load(data) -> ConfigError:
    with pytest.raises(ConfigError) as info:
        load_config_text(yaml.safe_dump(data, sort_keys=False), "c.yaml")
    return info.value


def test_every_schema_problem_at_once_with_nearest_key_and_robot_ids():
    d = _three()
    d["controllers"]["SB12"]["k_2"] = d["controllers"]["SB12"].pop("k2")
    d["robots"][2]["d"] = -1
    lines = str(_load(d)).splitlines()
    assert "c.yaml: controllers.SB12.k2: required key is missing" in lines
    assert any(x.startswith("c.yaml: controllers.SB12.k_2: unknown key") and "did you mean k2?" in x for x in lines)
    assert any(x.startswith("c.yaml: robots.R3.d: ") for x in lines), lines  # not robots.2.d
    assert all(x.startswith("c.yaml: ") for x in lines)


def test_every_cross_field_problem_at_once():
    d = _three()
    d["controllers"]["SB13"]["leader"] = "R9"
    d["assumptions"]["V_min"] = 0.9
    d["obstacles"]["rock"] = {"type": "polygon", "vertices": [[0, 0], [1, 1], [2, 2]]}
    keys = [k for k, _ in _load(d).problems]
    assert {"controllers.SB13.leader", "assumptions.V_min", "obstacles.rock.vertices"} <= set(keys), keys


def test_cli_prints_one_line_per_problem(tmp_path, capsys):
    d = _three()
    d["sensors"]["rnge_noise"] = 0.1
    d["seed"] = -1
    path = tmp_path / "c.yaml"
    path.write_text(yaml.safe_dump(d))
    assert main(["model", str(path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 2 and all(line.startswith(f"error: {path}: ") for line in err)
    assert any("sensors.rnge_noise: unknown key (did you mean range_noise?)" in line for line in err)


@pytest.mark.parametrize("value", [2.0944, 1.5708, -0.7854, 3.1416])
def test_bearing_that_looks_like_radians_is_refused(value):
    d = _three()
    d["controllers"]["SB13"]["psi_d"] = value
    err = _load(d)
    assert err.key == "controllers.SB13.psi_d" and "looks like radians" in err.reason
    assert f"{math.degrees(value):.4g}" in err.reason


def test_angles_with_explicit_units():
    d = _three()
    d["controllers"]["SB13"]["psi_d"] = "2.0944 rad"
    d["controllers"]["SB23"]["psi_d"] = "215.876 deg"
    d["robots"][0]["pose"] = [0.0, 0.0, "0.5236 rad"]
    f = load_config_text(yaml.safe_dump(d), "c.yaml")
    assert f.controller("SB13").psi_d == pytest.approx(2.0944)
    assert f.controller("SB23").psi_d == pytest.approx(math.radians(215.876))
    assert f.robot("R1").theta == pytest.approx(0.5236)
    d["controllers"]["SB13"]["psi_d"] = "120 grad"
    assert _load(d).key == "controllers.SB13.psi_d"


def test_whole_degrees_and_ordinary_bearings_are_accepted():
    d = _three()
    for v in (2.0, 90.0, 155.545, 0.5, 180):
        d["controllers"]["SB13"]["psi_d"] = v
        f = load_config_text(yaml.safe_dump(d), "c.yaml")
        assert f.controller("SB13").psi_d == pytest.approx(math.radians(v))


def test_montecarlo_progress_lines_when_not_a_terminal_and_quiet(tmp_path, capsys):
    argv = ["montecarlo", str(SBC), "-n", "2", "--default-regions", "--duration", "1"]
    assert main(argv) == 0
    err = capsys.readouterr().err
    assert "Monte Carlo: 2 runs per controller for SB12" in err  # stderr is captured here: not a terminal
    assert main([*argv, "--quiet"]) == 0
    assert "[" not in capsys.readouterr().err


def test_composition_text_wraps_reasons_in_full_and_rounds_the_dwell_time(capsys):
    from dataclasses import replace

    from verify.commands.check_composition import _seconds, format_report
    from verify.composition import CompositionOptions, check_composition

    report = check_composition(load_config(SBC), CompositionOptions(switched=False))
    long_reason = "sqrt(l_SB13**2*sin(psi_SB13)**2 + l_SB13**2*cos(psi_SB13)**2) " * 12
    res = replace(report.controllers["SB12"], reason=long_reason)
    text = format_report(replace(report, controllers={"SB12": res}), width=100)
    assert max(len(line) for line in text.splitlines()) <= 110
    assert " ".join(long_reason.split()) in " ".join(text.split())  # every word, nothing cut
    assert _seconds(1.0001468868344143) == "1.001 s"  # rounded up: a longer dwell time is still certified
    assert _seconds(0.012345) == "0.01235 s"
