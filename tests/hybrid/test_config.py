"""Config loading: the shipped examples load, and every kind of bad config gets one clean line."""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from hybrid.config import ConfigError, load_config, load_config_text
from hybrid.formation import SBC, SSC

ROOT = Path(__file__).resolve().parents[2]
EXAMPLES = sorted((ROOT / "examples").glob("*.yaml"))
THREE = ROOT / "examples" / "three_robots.yaml"


def base() -> dict:
    return yaml.safe_load(THREE.read_text())


def dump(data) -> str:
    return yaml.safe_dump(data, sort_keys=False)


@pytest.mark.parametrize("path", EXAMPLES, ids=lambda p: p.name)
def test_examples_load(path):
    f = load_config(path)
    assert f.robots and f.modes
    assert f.desired_mode in {m.name for m in f.modes}
    # the formation graph of every mode is a DAG whose order puts leaders first
    for m in f.modes:
        order = f.topological_order(m.name)
        for a, b in f.edges(m.name):
            assert order.index(a) < order.index(b)


def test_three_robot_values_match_the_paper():
    f = load_config(THREE)
    r1, r2, r3 = f.robots
    assert (r1.x, r1.y, math.degrees(r1.theta)) == pytest.approx((0, 0, 30))
    assert (r2.x, r2.y, math.degrees(r2.theta)) == pytest.approx((1.5, 0, 0))
    assert (r3.x, r3.y, math.degrees(r3.theta)) == pytest.approx((0.2, 2, 30))
    assert float(f.reference.v) == 0.5
    v, w = f.reference.numeric()
    assert w(3.0) == pytest.approx(0.1 * math.sin(0.6))
    sb12 = f.controller("SB12")
    assert isinstance(sb12, SBC) and sb12.l_d == 1 and math.degrees(sb12.psi_d) == pytest.approx(90)
    ssc = f.controller("S13S23")
    assert isinstance(ssc, SSC) and ssc.l_d == (1.0, 1.0)


def test_six_robot_example_mixes_sbc_and_ssc():
    f = load_config(ROOT / "examples" / "six_robots.yaml")
    assert len(f.robots) >= 6
    kinds = {f.controller(c).kind for _, c in f.mode(f.desired_mode).assignment}
    assert {"SBC", "SSC"} <= kinds


def test_desired_shape_places_ssc_follower_at_both_separations():
    f = load_config(THREE)
    shape = f.desired_shape()
    d = f.robot("R3").d
    p3 = (shape["R3"][0] + d, shape["R3"][1])
    for leader, ld in zip(("R1", "R2"), (1.0, 1.0), strict=True):
        c = shape[leader]
        assert math.hypot(p3[0] - c[0], p3[1] - c[1]) == pytest.approx(ld)


# ---- bad configs: (mutation, expected key path fragment, expected reason fragment) ------------------
def _set(path, value):
    def mutate(d):
        node = d
        for k in path[:-1]:
            node = node[k]
        node[path[-1]] = value
        return d
    return mutate


def _delete(path):
    def mutate(d):
        node = d
        for k in path[:-1]:
            node = node[k]
        del node[path[-1]]
        return d
    return mutate


BAD = {
    "missing key": (_delete(["sensors"]), "sensors", "missing"),
    "missing nested key": (_delete(["controllers", "SB12", "k1"]), "controllers.SB12.k1", "missing"),
    "wrong type": (_set(["sensors", "r1"], "big"), "sensors.r1", "number"),
    "bool for number": (_set(["controllers", "SB12", "k2"], True), "controllers.SB12.k2", ""),
    "negative gain": (_set(["controllers", "SB12", "k1"], -1.0), "controllers.SB12.k1", "greater than 0"),
    "zero offset": (lambda d: (d["robots"][1].update(d=0.0), d)[1], "robots.R2.d", "greater than 0"),
    "r1 >= r2": (_set(["sensors", "r1"], 3.0), "sensors.r1", "smaller than r2"),
    "cyclic graph": (lambda d: (d["controllers"].update(
        X21={"type": "SBC", "robot": "R2", "leader": "R3", "l_d": 1.0, "psi_d": 0, "k1": 1, "k2": 1}), d)[1],
        "controllers", "cycle"),
    "unknown leader": (_set(["controllers", "SB12", "leader"], "R9"), "controllers.SB12.leader", "unknown leader"),
    "triangle violated": (_set(["controllers", "S13S23", "l_d"], [0.3, 0.4]), "controllers.S13S23.l_d", "triangle"),
    "unknown guard name": (lambda d: (d["switching"]["R3"][0].update(when="l19 < r1"), d)[1],
                           "switching.R3.0.when", "unknown name"),
    "guard syntax error": (lambda d: (d["switching"]["R3"][0].update(when="l13 < < r1"), d)[1],
                           "switching.R3.0.when", "syntax error"),
    "guard is not a comparison": (lambda d: (d["switching"]["R3"][0].update(when="l13 + 1"), d)[1],
                                  "switching.R3.0.when", "comparison"),
    "NaN": (_set(["sensors", "r2"], float("nan")), "sensors.r2", "finite"),
    "inf": (_set(["controllers", "SB12", "l_d"], float("inf")), "controllers.SB12.l_d", "finite"),
    "duplicate robot": (lambda d: (d["robots"].append(dict(d["robots"][1])), d)[1], "robots.3.name", "duplicate"),
    "l_d <= d": (_set(["controllers", "SB12", "l_d"], 0.05), "controllers.SB12.l_d", "offset"),
    "l_d beyond r2": (_set(["controllers", "SB12", "l_d"], 3.5), "controllers.SB12.l_d", "sensing range"),
    "unknown key": (_set(["sensors", "radius"], 2.0), "sensors.radius", "unknown key"),
    "unknown controller in mode": (_set(["modes", "q1", "R3"], "NOPE"), "modes.q1.R3", "unknown controller"),
    "controller of another robot": (_set(["modes", "q1", "R3"], "SB12"), "modes.q1.R3", "belongs to"),
    "unknown desired mode": (_set(["desired_mode"], "q9"), "desired_mode", "unknown mode"),
    "follower without controller": (lambda d: (d["modes"]["q1"].pop("R3"), d)[1], "modes.q1", "R3"),
    "bad reference expression": (_set(["reference", "w"], "0.1*sinh(t)"), "reference.w", "unknown function"),
    "reference names x": (_set(["reference", "v"], "x + 1"), "reference.v", "unknown name"),
    "self leader": (_set(["controllers", "SB12", "leader"], "R2"), "controllers.SB12.leader", "itself"),
    "unknown controller type": (_set(["controllers", "SB12", "type"], "PID"), "controllers.SB12", ""),
    "pose of wrong length": (lambda d: (d["robots"][0].update(pose=[0, 0]), d)[1], "robots.R1.pose", "3"),
    "unknown obstacle": (_set(["controllers", "AVOID3", "obstacle"], "tree"), "controllers.AVOID3.obstacle",
                         "unknown obstacle"),
    "V_min above V_max": (_set(["assumptions", "V_min"], 0.9), "assumptions.V_min", "V_max"),
}


@pytest.mark.parametrize("case", sorted(BAD), ids=str)
def test_bad_config_gives_one_clean_line(case, tmp_path):
    mutate, key, reason = BAD[case]
    path = tmp_path / "bad.yaml"
    path.write_text(dump(mutate(base())))
    with pytest.raises(ConfigError) as info:
        load_config(path)
    msg = str(info.value)
    assert "\n" not in msg
    assert msg.startswith(f"{path}: ")
    assert key in info.value.key, (info.value.key, msg)
    assert reason.lower() in msg.lower(), msg


@pytest.mark.parametrize("text,reason", [
    ("", "empty file"),
    ("robots: [unclosed", "not valid YAML"),
    ("- just\n- a list\n", "mapping"),
    ("!!python/object:os.system {}", "not valid YAML"),  # safe_load refuses to construct objects
    ("a: &x [*x]", ""),
])
def test_not_a_config(text, reason, tmp_path):
    path = tmp_path / "c.yaml"
    path.write_text(text)
    with pytest.raises(ConfigError) as info:
        load_config(path)
    assert "\n" not in str(info.value) and reason in str(info.value)


def test_missing_file_and_directory(tmp_path):
    with pytest.raises(ConfigError, match="file not found"):
        load_config(tmp_path / "nope.yaml")
    with pytest.raises(ConfigError, match="directory"):
        load_config(tmp_path)


def test_cli_bad_config_exit_2_no_traceback(tmp_path):
    path = tmp_path / "bad.yaml"
    data = base()
    data["controllers"]["SB12"]["k1"] = -2
    path.write_text(dump(data))
    proc = subprocess.run([sys.executable, "-m", "verify", "check-guards", str(path)],
                          capture_output=True, text=True, cwd=ROOT)
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "controllers.SB12.k1" in lines[0] and str(path) in lines[0]


def test_cli_bad_json_path_writes_nothing(tmp_path):
    out = tmp_path / "missing_dir" / "out.json"
    proc = subprocess.run([sys.executable, "-m", "verify", "check-guards", str(THREE), "--json", str(out)],
                          capture_output=True, text=True, cwd=ROOT)
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    assert not out.exists()


# ---- fuzz: whatever the bytes, the loader only ever raises ConfigError --------------------------
_scalars = st.one_of(st.none(), st.booleans(), st.integers(-5, 5), st.floats(allow_nan=True),
                     st.text(max_size=8))
_yamlish = st.recursive(_scalars, lambda inner: st.one_of(
    st.lists(inner, max_size=4), st.dictionaries(st.text(max_size=6), inner, max_size=4)), max_leaves=20)


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(_yamlish)
def test_fuzz_random_documents(doc):
    try:
        text = yaml.safe_dump(doc)
    except yaml.YAMLError:
        return
    try:
        load_config_text(text, "fuzz.yaml")
    except ConfigError as exc:
        assert all(line.startswith("fuzz.yaml: ") for line in str(exc).splitlines())  # one line per problem


_paths = st.sampled_from([
    ["sensors", "r1"], ["sensors", "r2"], ["controllers", "SB12", "k1"], ["controllers", "S13S23", "l_d"],
    ["robots"], ["modes", "q1"], ["switching", "R3"], ["reference", "w"], ["assumptions"], ["desired_mode"],
    ["controllers", "SB13", "leader"], ["obstacles", "rock", "radius"], ["robots", 0, "pose"],
])


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(_paths, _yamlish)
def test_fuzz_mutated_example(path, value):
    data = base()
    node = data
    for k in path[:-1]:
        node = node[k]
    node[path[-1]] = value
    try:
        text = yaml.safe_dump(data)
    except yaml.YAMLError:
        return
    try:
        load_config_text(text, "fuzz.yaml")
    except ConfigError as exc:
        assert all(line.startswith("fuzz.yaml: ") for line in str(exc).splitlines())  # one line per problem


@settings(max_examples=100, deadline=None)
@given(st.text(max_size=60))
def test_fuzz_guard_text(text):
    data = base()
    data["switching"]["R3"][0]["when"] = text
    try:
        load_config_text(yaml.safe_dump(data), "fuzz.yaml")
    except ConfigError as exc:
        assert "\n" not in str(exc)


def test_control_characters_in_keys_stay_on_one_line():
    # a hypothesis find: a robot key holding '\r' broke the message into lines without the file name
    data = base()
    data["robots"][2]["na\rme"] = data["robots"][2].pop("name")
    with pytest.raises(ConfigError) as info:
        load_config_text(yaml.safe_dump(data), "fuzz.yaml")
    lines = str(info.value).splitlines()
    assert lines and all(line.startswith("fuzz.yaml: ") for line in lines)
    assert "\\r" in str(info.value)
