"""Regenerate the certificate-regression baselines in ``tests/certificates/``.

One command (from the repository root)::

    .venv/bin/python scripts/regenerate_baselines.py                # every shipped example (~7 min)
    .venv/bin/python scripts/regenerate_baselines.py three_robots   # just one (~1 min)

For each example it runs ``verify check-composition EXAMPLE --no-switched --no-sampled --json ...`` (the same
command the regression test runs) and writes ``tests/certificates/<name>.json``: exactly the
``certificates`` list of that JSON (id, verdict, margin, required) plus ``"tolerance"`` and a
``"comment"`` saying how to regenerate. Regenerate only after a deliberate change that moves a
margin or verdict, and review the diff: a certificate that disappears from CERTIFIED is a regression.
"""

from __future__ import annotations

import json
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
#: every shipped example (six_robots takes ~5 min on one core; its regression test runs only on request)
EXAMPLES = {name: ROOT / "examples" / f"{name}.yaml" for name in ("three_robots", "sbc_experiment", "six_robots",
                                                                  "three_robots_certified")}
OUT = ROOT / "tests" / "certificates"
TOLERANCE = 0.05
COMMENT = ("Certificate-regression baseline: the 'certificates' list of `verify check-composition "
           "examples/{name}.yaml --no-switched --json F`. Regenerate with "
           "`.venv/bin/python scripts/regenerate_baselines.py {name}` (all examples: no argument) and review "
           "the diff. tests/verify/test_certificate_regression.py fails naming every certificate CERTIFIED here that "
           "is not now, or whose margin shrank by more than 'tolerance' (relative).")


def verify_executable() -> list[str]:
    exe = Path(sys.executable).with_name("verify")
    return [str(exe)] if exe.exists() else [sys.executable, "-m", "verify"]


def composition_json(config: Path) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "composition.json"
        proc = subprocess.run([*verify_executable(), "check-composition", str(config), "--no-switched", "--no-sampled",
                               "--quiet", "--json", str(out)], cwd=ROOT, capture_output=True, text=True)
        if proc.returncode not in (0, 1) or not out.exists():
            raise SystemExit(f"check-composition {config} failed (exit {proc.returncode}):\n{proc.stderr}")
        return json.loads(out.read_text())


def baseline(name: str, data: dict) -> dict:
    return {"comment": COMMENT.format(name=name), "example": f"examples/{name}.yaml", "tolerance": TOLERANCE,
            "certificates": data["certificates"]}


def main(argv: list[str]) -> int:
    names = argv or list(EXAMPLES)
    unknown = [n for n in names if n not in EXAMPLES]
    if unknown:
        print(f"unknown example(s) {unknown}; choose from {list(EXAMPLES)}", file=sys.stderr)
        return 2
    OUT.mkdir(parents=True, exist_ok=True)
    for name in names:
        data = composition_json(EXAMPLES[name])
        path = OUT / f"{name}.json"
        path.write_text(json.dumps(baseline(name, data), indent=1) + "\n")
        n = sum(1 for c in data["certificates"] if c["verdict"] == "CERTIFIED")
        print(f"{path.relative_to(ROOT)}: {len(data['certificates'])} certificates, {n} CERTIFIED "
              f"(composition {data['verdict']})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
