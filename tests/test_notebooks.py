"""Execute every paired text notebook in ``notebooks/`` (jupytext percent format) and let its own
``assert`` cells check the key numbers.

Each notebook is converted with jupytext, executed by nbclient in a fresh temporary directory with a
kernel that runs this interpreter (a kernelspec written into a temporary ``JUPYTER_PATH``, so nothing
needs registering by hand), and fails the test on the first cell that raises. Outputs are never written
back to ``notebooks/``.
"""

from __future__ import annotations

import re
import sys
import time
from pathlib import Path

import pytest

jupytext = pytest.importorskip("jupytext")
nbclient = pytest.importorskip("nbclient")
pytest.importorskip("ipykernel")

NOTEBOOKS = Path(__file__).resolve().parents[1] / "notebooks"
KERNEL = "formcert-test-python"
#: generous per-cell limit on 2 shared cores; 04_composition's single composition check is the longest
CELL_TIMEOUT = 600
#: every notebook CI executes, with its measured run time (nbclient, 2 shared cores): a notebook that is
#: renamed, removed or added without being listed here fails test_every_notebook_is_registered
REGISTERED = {
    "01_derivations": "derivations and the claims table",
    "02_theorem_2_1": "Theorem 2.1 (SBC) bounds and sweep",
    "03_theorem_2_2": "Theorem 2.2 (SSC) bounds, eps1/eps2, counterexample, sweep (64 s at load 3, 155 s at load 6)",
    "04_composition": "sequential composition of the three-robot example",
    "05_figures": "the reproduced figures",
    "06_montecarlo": "certified regions against Monte Carlo, ideal and EKF (31 s at load 3, 46 s at load 6)",
}


@pytest.fixture(scope="session")
def kernel_dir(tmp_path_factory):
    from ipykernel.kernelspec import write_kernel_spec

    root = tmp_path_factory.mktemp("jupyter")
    write_kernel_spec(path=root / "kernels" / KERNEL, overrides={"display_name": "formcert (test)"})
    return root


@pytest.mark.slow
@pytest.mark.parametrize("path", sorted(NOTEBOOKS.glob("[0-9][0-9]_*.py")), ids=lambda p: p.stem)
def test_notebook_executes(path, kernel_dir, tmp_path, monkeypatch):
    monkeypatch.setenv("JUPYTER_PATH", str(kernel_dir))
    monkeypatch.setenv("MPLBACKEND", "module://matplotlib_inline.backend_inline")
    monkeypatch.setenv("PYTHONHASHSEED", "0")
    nb = jupytext.read(path)
    client = nbclient.NotebookClient(nb, kernel_name=KERNEL, timeout=CELL_TIMEOUT,
                                     resources={"metadata": {"path": str(tmp_path)}})
    start = time.perf_counter()
    try:
        client.execute()
    except nbclient.exceptions.CellExecutionError as exc:
        pytest.fail(f"{path.name}: {exc}", pytrace=False)
    seconds = time.perf_counter() - start
    sys.stderr.write(f"{path.name}: executed in {seconds:.1f} s\n")
    errors = [o for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", []) if o.output_type == "error"]
    assert not errors
    assert not list(NOTEBOOKS.glob("*.ipynb")), "executed outputs must not be written into notebooks/"


def test_every_notebook_is_registered():
    found = {p.stem for p in NOTEBOOKS.glob("[0-9][0-9]_*.py")}
    assert found == set(REGISTERED), f"notebooks/ has {sorted(found)}, REGISTERED lists {sorted(REGISTERED)}"


def test_every_notebook_is_a_percent_script():
    paths = sorted(NOTEBOOKS.glob("[0-9][0-9]_*.py"))
    assert paths, "no notebooks found"
    for p in paths:
        text = p.read_text()
        assert "format_name: percent" in text and "# %%" in text, p.name
        assert "assert " in text, f"{p.name} asserts none of its numbers"


def _readme_results():
    import importlib.util

    root = NOTEBOOKS.parent
    spec = importlib.util.spec_from_file_location("readme_results", root / "scripts" / "readme_results.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_readme_results_section_is_generated_and_consistent():
    """README.md's results section sits between the markers, names its generator and inputs, and is exactly
    the text of docs/results.md (both written by one run of scripts/readme_results.py); every figure it
    shows exists. Regenerate: .venv/bin/python scripts/readme_results.py"""
    mod = _readme_results()
    readme = mod.README.read_text()
    section = mod.readme_section(readme)  # raises unless exactly one begin marker followed by one end marker
    assert mod.GENERATED in section and mod.COMMAND in section
    for source in (mod.THREE, mod.SBC_EXPERIMENT, "docs/figures/"):
        assert source in section, f"the section does not name its input {source}"
    assert mod.page_from_readme(section) == mod.PAGE.read_text(), (
        f"README.md's results section and docs/results.md differ: run {mod.COMMAND}")
    assert mod.readme_from_page(mod.PAGE.read_text()) == section
    for heading in ("The paper's claims", "Sequential composition", "Theorem 2.1", "Theorem 2.2", "Reproduced figures"):
        assert f"### {heading}" in section, heading
    assert "```mermaid" in section, "the prepares graph"
    for image in re.findall(r"!\[[^]]*\]\(([^)]+)\)", section):
        assert (mod.ROOT / image).exists(), f"the section shows a missing figure {image}"


def test_results_claims_table_is_current():
    """The cheap part to recompute: the claims table in README.md's results section (and so in
    docs/results.md) must match a fresh derivation. Full check: .venv/bin/python scripts/readme_results.py --check"""
    from hybrid.config import load_config

    mod = _readme_results()
    section = mod.readme_section(mod.README.read_text()).splitlines()
    fresh = mod.readme_from_page("# Results\n" + "\n".join(mod.claims_section(load_config(mod.ROOT / mod.THREE))))
    stale = [line for line in fresh.splitlines() if line not in section]
    assert not stale, f"README.md's results section is stale (run {mod.COMMAND}):\n" + "\n".join(stale)
