"""Hand-made certificates that used to be accepted (issue 11), and the limits of the file format.

Each hole's file is written by hand here (no formcert writer involved) and fed to ``verify check-certificate``
in-process: exit 1 for a claim the checker can read and refutes, exit 2 (one line) for a file it refuses.
"""

from __future__ import annotations

import json
import time

import pytest

from proofs.certificate import FORMAT, MAX_FILE_BYTES
from verify.cli import main


def _angle_bound(sin: str, cos: str, upper: str = "3/5", level: str = "1") -> dict:
    """"sin e <= upper wherever 1 - cos e <= level" over the recast states (s_e, c_e); p = s_e."""
    return {"format": FORMAT, "claim": {
        "kind": "angle_bound",
        "system": {"states": ["s_e", "c_e"], "parameters": [], "parameter_box": {},
                   "dynamics": [[], []], "equilibrium": ["0", "1"],
                   "angles": [{"angle": "e", "sin": sin, "cos": cos}]},
        "p": [[[1, 0], "1"]], "upper": upper, "level": level}, "identities": []}


def _run(tmp_path, data, name="c.json", capsys=None):
    path = tmp_path / name
    path.write_text(json.dumps(data) if not isinstance(data, str) else data)
    return main(["check-certificate", str(path)])


def _one_line_error(capsys) -> str:
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "Traceback" not in err, err
    return err


# ---------------------------------------------------------------------------------------------- the three holes
def test_aliased_angle_names_are_refused(tmp_path, capsys):
    # the false claim sin e <= 3/5 for |e| <= 90 deg, first with a proper cos name: refuted
    assert _run(tmp_path, _angle_bound("s_e", "c_e")) == 1
    # the same state as sin and cos made the circle s^2 + s^2 = 1 and the claim "true": now unreadable
    assert _run(tmp_path, _angle_bound("s_e", "s_e")) == 2
    assert "distinct names" in _one_line_error(capsys)
    # the true claim (sin e <= 11/10) is still accepted, so the checker did not just get stricter everywhere
    assert _run(tmp_path, _angle_bound("s_e", "c_e", upper="11/10")) == 0


def test_angle_name_shared_with_a_state_is_refused(tmp_path, capsys):
    data = _angle_bound("s_e", "c_e")
    data["claim"]["system"]["angles"][0]["angle"] = "c_e"
    assert _run(tmp_path, data) == 2
    _one_line_error(capsys)


def _inclusion(variables, box) -> dict:
    return {"format": FORMAT, "claim": {
        "kind": "interval_inclusion",
        "system": {"states": ["x"], "parameters": [], "parameter_box": {}, "dynamics": [[]], "equilibrium": ["0"]},
        "variables": variables, "box": box,
        "constraints": [{"name": "small", "expr": "x", "lower": "-1", "upper": "11/10"}], "tree": "leaf"},
        "identities": []}


def test_duplicate_interval_variable_is_refused(tmp_path, capsys):
    # "x in [-100, 100] satisfies -1 <= x <= 1": false; the duplicate kept only the last, narrow copy
    assert _run(tmp_path, _inclusion(["x"], [["-100", "100"]])) == 1
    assert _run(tmp_path, _inclusion(["x", "x"], [["-100", "100"], ["0", "1/2"]])) == 2
    assert "repeated name" in _one_line_error(capsys)
    assert _run(tmp_path, _inclusion(["x"], [["0", "1/2"]])) == 0


def _roa(dynamics, equalities) -> dict:
    """V = x^2 + y^2 <= 1 a region of attraction of x' = -x, y' = x, claimed on the set {y = 0}."""
    return {"format": FORMAT, "claim": {
        "kind": "roa",
        "system": {"states": ["x", "y"], "parameters": [], "parameter_box": {}, "dynamics": dynamics,
                   "equilibrium": ["0", "0"], "equalities": equalities},
        "V": [[[2, 0], "1"], [[0, 2], "1"]], "level": "1", "power": 1},
        "identities": [
            {"name": "V_positive", "epsilon": "1", "sos": [], "free": []},
            # m (V - 1) - m = sigma_0 + 1 * Vdot + lambda * y with sigma_0 = x^4: valid on {y = 0}, where
            # Vdot = -2 x^2 < 0; the identity holds, the restriction to {y = 0} is what was false
            {"name": "decrease", "epsilon": "1", "sos": [
                {"multiplies": "1", "basis": [[2, 0]], "gram": [["1"]]},
                {"multiplies": "Vdot_nonneg", "basis": [[0, 0]], "gram": [["1"]]}],
             "free": [{"multiplies": "on_axis", "polynomial": [[[2, 1], "2"], [[0, 3], "1"], [[0, 1], "-2"],
                                                                [[1, 0], "-2"]]}]},
        ]}


def test_roa_equality_that_the_flow_leaves_is_refused(tmp_path, capsys):
    from proofs.certificate import certificate_from_json
    from proofs.checker import check_certificate
    from proofs.claims import invariance_failures

    leaves = _roa([[[[1, 0], "-1"]], [[[1, 0], "1"]]], [{"name": "on_axis", "polynomial": [[[0, 1], "1"]]}])
    cert = certificate_from_json(leaves)
    assert invariance_failures(cert.claim.system)  # y' = x: the flow leaves y = 0
    result = check_certificate(cert)
    assert not result.valid and "not invariant" in result.reason
    assert _run(tmp_path, leaves) == 1
    # y' = -y keeps y = 0 invariant (y' = -1 * y is in the ideal): the invariance test passes
    stays = _roa([[[[1, 0], "-1"]], [[[0, 1], "-1"]]], [{"name": "on_axis", "polynomial": [[[0, 1], "1"]]}])
    assert not invariance_failures(certificate_from_json(stays).claim.system)


def test_recast_circle_with_wrong_dynamics_is_not_invariant():
    """s' = 1, c' = 0 leaves s^2 + c^2 = 1: a claim on the circle about that field is refused."""
    from proofs.certificate import system_from_json
    from proofs.claims import invariance_failures

    good = system_from_json({"states": ["s", "c"], "dynamics": [[[[0, 1], "1"]], [[[1, 0], "-1"]]],
                             "equilibrium": ["0", "1"], "angles": [{"angle": "t", "sin": "s", "cos": "c"}]})
    assert invariance_failures(good) == []
    bad = system_from_json({"states": ["s", "c"], "dynamics": [[[[0, 0], "1"]], []],
                            "equilibrium": ["0", "1"], "angles": [{"angle": "t", "sin": "s", "cos": "c"}]})
    assert invariance_failures(bad)


# ---------------------------------------------------------------------------------------------- strict format
def test_unknown_keys_are_refused_everywhere(tmp_path, capsys):
    base = _angle_bound("s_e", "c_e", upper="11/10")
    assert _run(tmp_path, base) == 0
    for path in ([], ["claim"], ["claim", "system"], ["claim", "system", "angles", 0]):
        data = json.loads(json.dumps(base))
        node = data
        for k in path:
            node = node[k]
        node["padding"] = "x"
        assert _run(tmp_path, data) == 2, path
        assert "unknown key 'padding'" in _one_line_error(capsys)


def test_duplicate_json_keys_are_refused(tmp_path, capsys):
    text = json.dumps(_angle_bound("s_e", "c_e", upper="11/10"))
    text = text.replace('"upper": "11/10"', '"upper": "1/2", "upper": "11/10"')
    assert _run(tmp_path, text) == 2
    assert "repeated key 'upper'" in _one_line_error(capsys)


@pytest.mark.parametrize("mutate, words", [
    (lambda d: d["claim"].update(p=[[[20000, 0], "1"]]), "degree 20000"),
    (lambda d: d["claim"].update(upper="1" + "0" * 5000), "longer than"),
    (lambda d: d["claim"].update(upper="1e999999999"), "not a rational"),
    (lambda d: d["claim"].update(p=[[[k % 40, k // 40], "1"] for k in range(40 * 600)]), "terms"),
])
def test_limits_refuse_small_hostile_files_fast(tmp_path, capsys, mutate, words):
    data = _angle_bound("s_e", "c_e")
    mutate(data)
    start = time.perf_counter()
    assert _run(tmp_path, data) == 2
    assert time.perf_counter() - start < 5  # generous: the refusal happens before any arithmetic
    assert words in _one_line_error(capsys)


def test_the_2kB_power_file_is_refused(tmp_path, capsys):
    """p = s_e^20000 in a 2 kB file kept the checker busy for more than 30 s."""
    data = _angle_bound("s_e", "c_e")
    data["claim"]["p"] = [[[20000, 0], "1"]]
    text = json.dumps(data, indent=2)
    text += " " * (2048 - len(text))
    assert len(text) == 2048
    assert _run(tmp_path, text) == 2
    assert "above the limit" in _one_line_error(capsys)


def test_oversized_file_is_refused_before_parsing(tmp_path, capsys):
    """A file above the size limit (here a valid certificate padded with blanks) is refused by its size."""
    path = tmp_path / "big.json"
    text = json.dumps(_angle_bound("s_e", "c_e", upper="11/10"))
    with open(path, "w") as fh:
        fh.write(text)
        fh.seek(MAX_FILE_BYTES + 10)  # a sparse file: the checker must not read it to refuse it
        fh.write(" ")
    assert main(["check-certificate", str(path)]) == 2
    assert "above the limit" in _one_line_error(capsys)


def test_deep_nesting_and_huge_integers_are_one_line_errors(tmp_path, capsys):
    assert _run(tmp_path, "[" * 100000 + "]" * 100000) == 2
    _one_line_error(capsys)
    assert _run(tmp_path, '{"format": ' + "9" * 10000 + "}") == 2
    _one_line_error(capsys)
    assert _run(tmp_path, '{"format": NaN}') == 2
    _one_line_error(capsys)


def test_expression_grammar_refuses_huge_constants():
    import sympy as sp

    from proofs.expr import ExpressionError, parse_expression

    x = sp.Symbol("x", real=True)
    for text in ("1e999999999", "2^999999999", "(2^300)^300", "x^100000"):
        with pytest.raises(ExpressionError):
            parse_expression(text, {"x": x})
    assert parse_expression("x^2 + 1e-3", {"x": x}) == x**2 + sp.Rational(1, 1000)
