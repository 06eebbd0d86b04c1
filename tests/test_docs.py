"""The user documentation is executable and current: docs/api.md's code runs, docs/config.md and the JSON Schema
are the generator's output, every schema key is documented, and the shipped examples satisfy the JSON Schema."""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from hybrid import schema
from hybrid.kinds import KINDS

ROOT = Path(__file__).resolve().parents[1]


def test_api_page_code_runs(monkeypatch, capsys):
    text = (ROOT / "docs" / "api.md").read_text()
    blocks = re.findall(r"```python\n(.*?)```", text, flags=re.S)
    assert len(blocks) >= 4
    monkeypatch.chdir(ROOT)
    namespace: dict = {"__name__": "api_md"}
    for n, block in enumerate(blocks):
        code = compile(block, f"docs/api.md block {n + 1}", "exec")
        exec(code, namespace)  # noqa: S102 -- our own documentation, the point of the test
    out = capsys.readouterr().out
    assert "controller/SB12/goal" in out and "True" in out


def test_config_reference_is_current():
    proc = subprocess.run([sys.executable, "scripts/config_reference.py", "--check"], cwd=ROOT,
                          capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr


def _models():
    """The schema's models and every registered controller kind's entry model."""
    own = [m for m in vars(schema).values() if isinstance(m, type) and issubclass(m, schema.BaseModel)
           and m.__module__ == schema.__name__ and not m.__name__.startswith("_")]
    return own + [kind.spec for kind in KINDS.values()]


def test_every_key_documented_with_meaning():
    md = (ROOT / "docs" / "config.md").read_text()
    for model in _models():
        for name, field in model.model_fields.items():
            assert field.description, f"{model.__name__}.{name} has no description"
            assert f"| `{name}` |" in md, f"{model.__name__}.{name} missing from docs/config.md"


@pytest.mark.parametrize("path", sorted((ROOT / "examples").glob("*.yaml")), ids=lambda p: p.name)
def test_examples_satisfy_the_json_schema(path):
    jsonschema = pytest.importorskip("jsonschema")
    js = json.loads((ROOT / "docs" / "formcert-config.schema.json").read_text())
    jsonschema.validate(yaml.safe_load(path.read_text()), js)
    bad = yaml.safe_load(path.read_text())
    bad["robots"][0]["dd"] = 1
    with pytest.raises(jsonschema.ValidationError):
        jsonschema.validate(bad, js)
