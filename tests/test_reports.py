"""HTML reports checked in a real browser: headless Chromium or Chrome, driven by Playwright.

The browser is the one scripts/find_browser.py finds (the system's, else Playwright's cache).

Each page loads from disk with no console errors and no request leaving the file system,
shows its verdict, criterion table and plots, escapes user text, and prints to PDF.
Screenshots are kept in test-artifacts/.
"""

from __future__ import annotations

import json
import os
import re
from pathlib import Path

import pytest

from qualify.cli import main
from scripts.find_browser import find_browser

FOUND = find_browser()
ARTIFACTS = Path(__file__).resolve().parent.parent / "test-artifacts"
# Outside CI a machine without a browser skips these; in CI they must run.
pytestmark = pytest.mark.skipif(
    FOUND is None and not os.environ.get("CI"),
    reason="needs Chromium or Chrome (make test finds or installs one: scripts/find_browser.py)",
)
HOSTILE = '<script>window.pwned = 1</script><b>bold</b> & "quotes"'

CAMPAIGN = f"""\
campaign:
  name: report-check
  description: '{HOSTILE.replace("'", "''")}'
  unit_under_test: {{name: '<img src=x onerror="window.pwned=2">', serial: SN-7}}
seed: 2
simulation: {{duration_s: 0.6}}
logging: {{rate_Hz: 500}}
actuator: coupled
profiles: {{sine: {{type: sine, amplitude_deg: 4, frequency_Hz: 2}}}}
loads: {{spring: {{type: proportional, gradient_Nm_per_deg: 8}}}}
controllers: {{afsmc: {{type: afsmc}}, smc: {{type: smc}}}}
criteria:
  - {{id: TT-1, requirement: '<i>REQ-1</i>', metric: torque_max_Nm, limit: 0.5 Nm, window: {{start_s: 0.1}}}}
  - {{id: PT-2, metric: position_max_deg, limit: 0.05 deg, window: {{start_s: 0.1}}}}
matrix: {{profile.amplitude_deg: [4, 0.01]}}
monte_carlo:
  runs: 1
  dispersions: {{rig.shaft.stiffness_Nm_per_rad: {{distribution: normal, sigma_pct: 5}}}}
"""
# PT-2 fails at 4 deg (0.76 deg of error) and passes at 0.01 deg (0.002 deg): two runs of
# each verdict, a failing run first


@pytest.fixture(scope="module")
def reports(tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("reports")
    (folder / "c.yaml").write_text(CAMPAIGN)
    main(["run", str(folder / "c.yaml"), "--out", str(folder / "out"), "--jobs", "2"])
    return folder / "out"


@pytest.fixture(scope="module")
def browser():
    from playwright.sync_api import sync_playwright

    assert FOUND is not None, "no Chromium or Chrome: run python scripts/find_browser.py"
    args = [
        "--no-sandbox",
        "--disable-gpu",
        "--disable-background-networking",
        "--disable-component-update",
        "--disable-sync",
        "--no-first-run",
        "--disable-quic",
    ]
    with sync_playwright() as p:
        instance = p.chromium.launch(executable_path=FOUND[0], headless=True, args=args)
        yield instance
        instance.close()


def _open(browser, path: Path, shot: str):
    page = browser.new_page(viewport={"width": 1200, "height": 900})
    problems: list[str] = []
    page.on(
        "console",
        lambda m: problems.append(f"console {m.type}: {m.text}") if m.type == "error" else None,
    )
    page.on("pageerror", lambda e: problems.append(f"page error: {e}"))
    page.on("requestfailed", lambda r: problems.append(f"failed request: {r.url}"))
    page.on(
        "request",
        lambda r: (
            None if r.url.startswith(("file://", "data:")) else problems.append(f"network: {r.url}")
        ),
    )
    page.goto(path.resolve().as_uri())
    page.wait_for_load_state("load")
    ARTIFACTS.mkdir(exist_ok=True)
    page.screenshot(path=str(ARTIFACTS / f"{shot}.png"), full_page=True)
    return page, problems


def test_campaign_page(reports: Path, browser) -> None:
    page, problems = _open(browser, reports / "report-check" / "index.html", "report-campaign")
    assert problems == []
    document = json.loads((reports / "report-check" / "results.json").read_text())
    assert page.locator("#verdict").inner_text().startswith(document["verdict"].upper())
    assert page.locator("table#criteria tbody tr").count() == 2
    assert page.locator("table#matrix tbody tr").count() == 4
    assert page.locator("svg.chart").count() >= 2  # a histogram per criterion
    for heading in (
        "Requirements and criteria",
        "Run matrix",
        "Deviations",
        "Test configuration",
        "Provenance",
        "Artifact manifest",
        "Sign-off",
    ):
        assert page.get_by_role("heading", name=heading, level=2).count() == 1, heading
    # user text is text: nothing injected runs, the markup shows literally
    assert page.evaluate("window.pwned") is None
    assert "<script>window.pwned = 1</script>" in page.locator("#cover").inner_text()
    assert page.locator("#cover b, #cover img, #criteria i").count() == 0
    # filtering by verdict shows exactly those runs
    verdicts = {r["id"]: r["verdict"] for r in document["runs"]}
    assert sorted(verdicts.values()) == ["fail", "fail", "pass", "pass"]
    for choice in ("fail", "pass", "all"):
        page.select_option("#filter", choice)
        shown = page.locator("table#matrix tbody tr:visible td:first-child").all_inner_texts()
        assert sorted(shown) == sorted(i for i, v in verdicts.items() if choice in ("all", v))
    pdf = page.pdf(path=str(ARTIFACTS / "report-campaign.pdf"))
    assert len(pdf) > 10_000


def test_the_run_matrix_sorts_a_numeric_column_both_ways(reports: Path, browser) -> None:
    page, problems = _open(browser, reports / "report-check" / "index.html", "report-sorted")
    document = json.loads((reports / "report-check" / "results.json").read_text())
    value = {
        r["id"]: next(c["value"] for c in r["criteria"] if c["id"] == "TT-1")
        for r in document["runs"]
    }
    ascending = sorted(value, key=value.get)
    assert len(set(value.values())) == len(value) == 4  # a strict order to check
    header = page.locator("table#matrix th", has_text="TT-1")
    for expected in (ascending, ascending[::-1], ascending):
        header.click()
        order = page.locator("table#matrix tbody tr td:first-child").all_inner_texts()
        assert order == expected
    assert problems == []


def test_run_page_and_index(reports: Path, browser) -> None:
    run = json.loads((reports / "report-check" / "results.json").read_text())["runs"][0]
    page, problems = _open(
        browser, reports / "report-check" / "runs" / run["id"] / "index.html", "report-run"
    )
    assert problems == []
    assert page.locator("#verdict").inner_text() == run["verdict"].upper()
    assert page.locator("table#criteria tbody tr").count() == 2
    assert page.locator("svg.chart").count() == 5
    assert page.locator("svg.chart .band").count() >= 2  # the torque and position limit bands
    if run["verdict"] == "fail":
        assert "was worst at t =" in page.locator("body").inner_text()
        assert page.locator("svg.chart .marker").count() >= 1
    assert (
        f"qualify view {reports / 'report-check'} --run {run['id']}"
        in page.locator("body").inner_text()
    )
    page, problems = _open(browser, reports / "index.html", "report-index")
    assert problems == []
    assert page.locator("table#campaigns tbody tr").count() == 1
    assert (
        page.locator("a", has_text="report-check").get_attribute("href")
        == "report-check/index.html"
    )


def test_report_re_renders_from_stored_results(reports: Path) -> None:
    page = reports / "report-check" / "index.html"
    page.unlink()
    assert main(["report", str(reports / "report-check")]) == 0
    assert page.is_file() and "Run matrix" in page.read_text()


def test_run_page_from_the_worker_equals_the_page_rendered_from_stored_signals(
    reports: Path,
) -> None:
    folder = reports / "report-check"
    pages = sorted(folder.glob("runs/*/index.html"))
    from_worker = [page.read_text() for page in pages]
    for page in pages:
        page.unlink()
    assert main(["report", str(folder)]) == 0

    def without_date(html: str) -> str:
        return re.sub(r"generated [0-9T:+-]+", "", html)

    runs = json.loads((folder / "results.json").read_text())["runs"]
    assert len(pages) == len(runs) > 1 and all(page.is_file() for page in pages)
    assert "<svg" in from_worker[0]
    for page, html in zip(pages, from_worker, strict=True):
        assert without_date(page.read_text()) == without_date(html)
