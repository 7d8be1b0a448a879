"""HTML reports checked in a real browser: headless Chromium or Chrome, driven by Playwright.

The browser is the one scripts/find_browser.py finds (the system's, else Playwright's cache).

Each page loads from disk with no console errors and no request leaving the file system,
shows its verdict, criterion table and plots, escapes user text, and prints to PDF. Every
shipped campaign's pages hold no Python spelling of a value, and its report printed on A4
and Letter keeps every column on the page; the Monte Carlo review names the parameter a
metric follows. Screenshots and the printed PDFs are kept in test-artifacts/.
"""

from __future__ import annotations

import json
import os
import re
import unicodedata
from html.parser import HTMLParser
from pathlib import Path

import numpy as np
import pytest
from scipy.stats import spearmanr

from qualify.cli import main
from qualify.sinks.report import render_campaign_page
from qualify.sinks.values import number
from scripts.find_browser import find_browser
from tests.campaign_files import SHIPPED, write_small
from tests.large_results import grow, real_campaign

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


# ------------------------------------------------------------------ the shipped campaigns' pages

# a Python spelling in a text node: None, True, nan, a tuple or list repr, an exponent as
# Python writes it (1e-05, 2e+06), a float's repr with all its digits (9 or more decimals)
PYTHON = re.compile(
    r"\b(None|True|False|nan|NaN|inf|n/a)\b|[(\[]\s*-?[\d.]+\s*,|\{'|\['"
    r"|\d[eE][+-]\d|\.0*[1-9]\d{8,}"
)


@pytest.fixture(scope="module")
def shipped(shipped_results: Path) -> Path:
    """Every shipped campaign's results, as ``qualify run`` wrote them (read only here)."""
    return shipped_results


@pytest.fixture(scope="module")
def judged(tmp_path_factory) -> Path:
    """The small campaign judged again with windows edited to end before the run does."""
    folder = tmp_path_factory.mktemp("judged")
    campaign = write_small(folder, runs=2)
    assert (
        main(["run", str(campaign), "--out", str(folder / "out"), "--jobs", "2", "--no-rerun"]) == 1
    )
    text = campaign.read_text()
    edited = folder / "edited.yaml"
    edited.write_text(
        text.replace(
            "0.5 deg, window: {start_s: 0.2}", "0.5 deg, window: {start_s: 0.3, end_s: 0.45}"
        )
    )
    assert main(["judge", str(folder / "out" / "small"), "--campaign", str(edited)]) == 1
    return folder / "out"


class _Text(HTMLParser):
    """The text nodes of a page (SVG labels included), not its scripts or styles."""

    def __init__(self) -> None:
        super().__init__()
        self.nodes: list[str] = []
        self._skip = 0

    def handle_starttag(self, tag, attrs) -> None:
        self._skip += tag in ("script", "style")

    def handle_endtag(self, tag) -> None:
        self._skip -= tag in ("script", "style")

    def handle_data(self, data) -> None:
        if not self._skip and data.strip():
            self.nodes.append(" ".join(data.split()))


def _text_nodes(page: Path) -> list[str]:
    parser = _Text()
    parser.feed(page.read_text())
    return parser.nodes


def test_no_page_spells_a_value_as_python_does(shipped: Path, judged: Path) -> None:
    pages = sorted(shipped.rglob("*.html")) + sorted(judged.rglob("*.html"))
    assert len(pages) > 2 * len(SHIPPED) + 200  # campaign pages, manifests, run pages
    found = [
        (str(page.relative_to(page.parents[2] if "runs" in page.parts else page.parents[1])), node)
        for page in pages
        for node in _text_nodes(page)
        if PYTHON.search(node)
    ]
    assert found == []
    criteria = _text_nodes(judged / "small" / "index.html")
    assert "0.3 s to 0.45 s" in criteria and "0.2 s to the end" in criteria
    assert "≤ 0.5 deg" in criteria


def _headers_and_headings(page) -> tuple[list[str], list[str]]:
    headers = page.evaluate("Array.from(document.querySelectorAll('th'), th => th.textContent)")
    headings = page.evaluate(
        "Array.from(document.querySelectorAll('h1, h2, h3'), h => h.textContent)"
    )
    return [" ".join(h.split()) for h in headers if h.strip()], [
        " ".join(h.split()) for h in headings
    ]


@pytest.mark.parametrize("paper", ["A4", "Letter"])
def test_every_column_of_every_shipped_report_is_on_the_printed_page(
    shipped: Path, browser, paper: str
) -> None:
    """Printed by Chromium: each table's every header is in the PDF's text (a column cut at
    the right edge is not), no heading ends a page, no sort arrow or control is printed."""
    from pypdf import PdfReader

    pages = sorted(shipped.glob("*/index.html"))
    assert len(pages) == len(SHIPPED)
    for path in pages:
        page = browser.new_page()
        page.goto(path.resolve().as_uri())
        headers, headings = _headers_and_headings(page)
        pdf = ARTIFACTS / f"print-{path.parent.name}-{paper}.pdf"
        ARTIFACTS.mkdir(exist_ok=True)
        page.pdf(path=str(pdf), format=paper)
        page.close()
        # NFKC: Chromium sets "fi", "ff" as ligatures, which pypdf reads back as one glyph
        printed = [unicodedata.normalize("NFKC", p.extract_text()) for p in PdfReader(pdf).pages]
        squeezed = re.sub(r"\s+", "", "".join(printed))  # a header may wrap onto lines
        missing = [h for h in headers if re.sub(r"\s+", "", h) not in squeezed]
        assert missing == [], f"{path.parent.name} on {paper}"
        stranded = []
        for sheet, text in enumerate(printed[:-1], 1):
            lines = [" ".join(line.split()) for line in text.splitlines() if line.strip()]
            last = lines[-1] if lines else ""
            if last in headings or (len(last) >= 8 and any(h.endswith(last) for h in headings)):
                stranded.append((sheet, lines[-1]))
        assert stranded == [], f"{path.parent.name} on {paper}: headings ending a page"
        assert "\u2195" not in squeezed  # the sort arrows
        assert "allruns" not in squeezed and "showthe" not in squeezed  # the controls


def test_the_monte_carlo_review(shipped: Path, browser) -> None:
    """The 120-run campaign: run, verdict and criteria first, the dispersed parameters folded
    away; rho as scipy computes it; a scatter per criterion and dispersed parameter."""
    folder = shipped / "monte-carlo-robustness"
    document = json.loads((folder / "results.json").read_text())
    dispersed = sorted(document["configuration"]["monte_carlo"]["dispersions"])
    criteria = [s["id"] for s in document["statistics"]]
    page, problems = _open(browser, folder / "index.html", "report-monte-carlo")
    assert problems == []
    headers = page.locator("table#matrix thead th").all_inner_texts()
    units = {s["id"]: s["unit"] for s in document["statistics"]}
    shown = ["run", "verdict", *(f"{c} [{units[c]}]" for c in criteria)]
    assert [" ".join(h.split()) for h in headers][: len(shown)] == shown
    folded = page.locator("table#matrix thead th.dispersed")
    assert folded.count() == len(dispersed) == 4
    assert not folded.first.is_visible()
    assert page.locator("table#matrix td.dispersed:visible").count() == 0
    assert "In every run: controller afsmc, load spring_10, profile manoeuvre." in (
        page.locator("#common").inner_text()
    )
    page.click("label[for=show-dispersed]")
    assert folded.first.is_visible()
    assert page.locator("table#matrix tbody tr").first.locator("td.dispersed:visible").count() == 4
    # the correlations are Spearman's rho of the stored values (one matrix cell here)
    rows = page.locator("table#rank-correlations tbody tr")
    assert rows.count() == len(dispersed)
    for i, parameter in enumerate(dispersed):
        cells = rows.nth(i).locator("td").all_inner_texts()
        assert "".join(cells[0].split()) == parameter
        x = [r["parameters"][parameter] for r in document["runs"]]
        for cell, criterion in zip(cells[1:], criteria, strict=True):
            y = [
                next(c["value"] for c in r["criteria"] if c["id"] == criterion)
                for r in document["runs"]
            ]
            assert cell.split(",")[0] == f"{spearmanr(x, y).statistic:.2f}", (parameter, criterion)
    sentences = page.locator("#most-sensitive li").all_inner_texts()
    assert [s.split(" ")[0] for s in sentences] == criteria
    # TT-1 is worst when the shaft is off the controller's nominal stiffness either way
    assert sentences[0].startswith(
        "TT-1 rises strongly as rig.shaft.stiffness_Nm_per_rad moves away from its median"
    )
    charts = page.locator(".scatter svg.chart")
    assert charts.count() == len(criteria) * len(dispersed)
    for i in range(charts.count()):  # each with its limit, drawn or said to be off scale
        chart = charts.nth(i)
        assert chart.locator(".limit").count() == 1 or "off scale" in chart.inner_html()
        assert chart.locator("path.points").count() >= 1
    size = (folder / "index.html").stat().st_size
    assert size < 250_000, size


def test_a_constructed_dependence_is_named_with_its_rho(shipped: Path, tmp_path: Path) -> None:
    """The stored values replaced by closed forms of the draws: TT-1 = k^2 / 1000 (monotone:
    rho 1), PT-2 = 1 - (J - median J)^2 (a peak: -1 with the distance), TT-2 constant
    (undefined); the page says so."""
    document = json.loads((shipped / "monte-carlo-robustness" / "results.json").read_text())
    k, j = "rig.shaft.stiffness_Nm_per_rad", "rig.loading_motor.inertia_kg_m2"
    median_j = float(np.median([r["parameters"][j] for r in document["runs"]]))
    for r in document["runs"]:
        for c in r["criteria"]:
            c["value"] = {
                "TT-1": r["parameters"][k] ** 2 / 1000,
                "TT-2": 0.1,
                "PT-2": 1 - (r["parameters"][j] - median_j) ** 2,
            }[c["id"]]
    document["runs"][5]["criteria"][0]["value"] = None  # a run without a value is left out
    folder = tmp_path / "constructed"
    folder.mkdir()
    (folder / "results.json").write_text(json.dumps(document))
    render_campaign_page(folder)
    texts = _text_nodes(folder / "index.html")
    assert [t for t in texts if PYTHON.search(t)] == []
    nodes = " ".join(texts)
    assert f"TT-1 rises strongly with {k} (Spearman rho 1.00);" in nodes
    assert "TT-2: the rank correlation is undefined (the metric is the same in every run)." in nodes
    assert (
        f"PT-2 falls strongly as {j} moves away from its median {number(median_j)} either way "
        "(rank correlation with that distance -1.00;"
    ) in nodes


def test_the_page_of_a_10000_run_campaign_loads_in_2_s_and_pages_filters_and_sorts(
    tmp_path_factory, browser
) -> None:
    """The shipped Monte Carlo campaign's results grown to 10,000 runs (tests/large_results.py):
    the page is loaded (its script has drawn the matrix) in under 2 s; the matrix shows 100 runs
    at a time, pages on, filters by verdict and sorts by a criterion both ways."""
    folder = real_campaign(tmp_path_factory.mktemp("large"))
    document = grow(folder, 10_000)
    render_campaign_page(folder)
    page, problems = _open(browser, folder / "index.html", "report-10000-runs")
    assert problems == []
    loaded_ms = page.evaluate("performance.getEntriesByType('navigation')[0].loadEventEnd")
    assert 0 < loaded_ms < 2000, loaded_ms
    ids = [r["id"] for r in document["runs"]]

    def shown() -> list[str]:
        return page.locator("table#matrix tbody tr td:first-child").all_inner_texts()

    def label() -> str:
        return " ".join(page.locator("#page-label").inner_text().split())

    assert shown() == ids[:100] and label() == "page 1 of 100 (10000 runs)"
    page.click("#next")
    assert shown() == ids[100:200] and label() == "page 2 of 100 (10000 runs)"
    page.click("#prev")
    assert shown() == ids[:100]
    for verdict in ("fail", "error"):
        page.select_option("#filter", verdict)
        chosen = [r["id"] for r in document["runs"] if r["verdict"] == verdict]
        assert 0 < document["counts"][verdict] == len(chosen)
        assert shown() == chosen[:100]
        assert label().endswith(f"({len(chosen)} runs)")
    page.select_option("#filter", "all")
    tt1 = {
        r["id"]: next(c["value"] for c in r["criteria"] if c["id"] == "TT-1")
        for r in document["runs"]
    }
    ascending = sorted((i for i in ids if tt1[i] is not None), key=tt1.get)
    header = page.locator("table#matrix th", has_text="TT-1")
    header.click()
    assert shown() == ascending[:100]
    header.click()
    assert shown() == ascending[::-1][:100]
    page.select_option("#filter", "fail")  # the filter keeps the order
    failing = [i for i in ascending[::-1] if document["runs"][ids.index(i)]["verdict"] == "fail"]
    assert shown() == failing[:100]
    page.select_option("#filter", "all")
    page.fill("#search", ids[4242])
    assert shown() == [ids[4242]]
    assert problems == []
