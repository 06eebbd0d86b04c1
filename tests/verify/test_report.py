"""``verify report``: one computation, an HTML page that a real browser loads cleanly (Playwright driving
Debian's chromium by its executable path), a Markdown twin, and tables whose verdicts equal the JSON."""

from __future__ import annotations

import json
import os
import re
from pathlib import Path
from urllib.parse import unquote, urlparse

import pytest

from verify.cli import main

ROOT = Path(__file__).resolve().parents[2]
SBC = ROOT / "examples" / "sbc_experiment.yaml"
CHROMIUM = os.environ.get("FORMCERT_CHROMIUM", "/usr/bin/chromium")


@pytest.fixture(scope="module")
def report_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("report") / "r"
    code = main(["report", str(SBC), "-o", str(out), "--duration", "15", "--montecarlo", "6",
                 "--montecarlo-duration", "4", "--quiet"])
    assert code == 0  # the example's composition is certified
    return out


def test_files_and_json(report_dir):
    for name in ("report.html", "report.md", "report.json", "composition.json", "figures/formation.png",
                 "figures/prepares.png", "figures/simulation.png", "figures/montecarlo.png"):
        assert (report_dir / name).is_file(), name
    data = json.loads((report_dir / "report.json").read_text(), parse_constant=lambda c: pytest.fail(c))
    assert data["format"] == "formcert-report/1" and data["formcert_version"]
    comp = json.loads((report_dir / "composition.json").read_text())
    assert {c["name"]: c["verdict"] for c in comp["controllers"]} == \
        {c["controller"]: c["verdict"] for c in data["controllers"]}


def test_markdown_links_resolve_and_nothing_is_truncated(report_dir):
    md = (report_dir / "report.md").read_text()
    data = json.loads((report_dir / "report.json").read_text())
    for target in re.findall(r"\]\(([^)]+)\)", md):
        assert (report_dir / target).exists(), target
    for b in data["bounds"]:
        assert " ".join(b["condition"].split()).replace("|", "\\|") in md  # the condition in full
    assert "| controller | robot | kind | verdict |" in md


@pytest.fixture(scope="module")
def browser():
    if not Path(CHROMIUM).exists():
        pytest.fail(f"{CHROMIUM} is missing: `make test` installs it (apt-get install -y chromium)")
    sync_api = pytest.importorskip("playwright.sync_api", reason="playwright is a test extra")
    with sync_api.sync_playwright() as p:
        b = p.chromium.launch(executable_path=CHROMIUM, headless=True,
                              args=["--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage"])
        yield b
        b.close()


def test_page_in_a_real_browser(report_dir, browser):
    page = browser.new_page()
    errors, failed = [], []
    page.on("console", lambda msg: errors.append(msg.text) if msg.type == "error" else None)
    page.on("pageerror", lambda exc: errors.append(str(exc)))
    page.on("requestfailed", lambda req: failed.append(req.url))
    page.goto((report_dir / "report.html").as_uri())
    page.wait_for_load_state("load")
    assert errors == [] and failed == []
    # every figure decoded (embedded PNGs: the page is self-contained)
    images = page.eval_on_selector_all("img", "els => els.map(e => [e.src.slice(0, 22), e.complete, e.naturalWidth])")
    assert len(images) == 4
    assert all(src.startswith("data:image/png;base64") and done and width > 100 for src, done, width in images)
    # every link resolves to a file beside the page (or an anchor on it)
    hrefs = page.eval_on_selector_all("a", "els => els.map(e => e.href)")
    assert any("certificates/" in h for h in hrefs)
    for href in hrefs:
        url = urlparse(href)
        assert url.scheme == "file", href
        assert Path(unquote(url.path)).is_file(), href
    # the tables' verdicts are the JSON's
    data = json.loads((report_dir / "report.json").read_text())
    shown = dict(page.eval_on_selector_all(
        "tr[data-id]", "rows => rows.map(r => [r.dataset.id, (r.querySelector('td.verdict') || {}).textContent])"))
    for c in data["controllers"]:
        assert shown[f"controller/{c['controller']}"] == c["verdict"]
    for p in data["prepares"]:
        assert shown[f"prepares/{p['robot']}/{p['source']}>{p['target']}"] == p["verdict"]
    for b in data["bounds"]:
        assert shown[f"bounds/{b['controller']}"] == b["verdict"]
    assert page.text_content("#composition-verdict") == data["composition"]
    # the backchain and the assumptions are on the page in full
    body = page.text_content("body")
    for c in data["controllers"]:  # each row's own statement of what it assumes (the composition's)
        assert c["assumptions"]["leader_region"] in body and c["assumptions"]["saturation"] in body
    assert "Hz camera" in body
    page.close()


def test_report_refuses_a_file_as_directory(tmp_path, capsys):
    f = tmp_path / "x"
    f.write_text("")
    assert main(["report", str(SBC), "-o", str(f)]) == 2
    assert "not a directory" in capsys.readouterr().err
