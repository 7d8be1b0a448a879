"""The campaign page of a 10,000-run campaign: under 2 MB, and every run in its run matrix.

The results are the shipped Monte Carlo campaign's grown to 10,000 records
(tests/large_results.py); the page is rendered by :func:`render_campaign_page` from them.
The browser checks (load time, paging, filter, sort) are in tests/test_reports.py.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest

from qualify.sinks.report import render_campaign_page
from tests.large_results import grow, real_campaign

RUNS = 10_000


@pytest.fixture(scope="module")
def large(tmp_path_factory) -> tuple[Path, dict]:
    folder = real_campaign(tmp_path_factory.mktemp("large"))
    document = grow(folder, RUNS)
    render_campaign_page(folder)
    return folder, document


def _matrix(page: str) -> dict:
    found = re.search(r'<script type="application/json" id="matrix-data">(.*?)</script>', page)
    assert found is not None
    return json.loads(found.group(1))


def test_the_page_of_10000_runs_is_under_2_MB(large) -> None:
    folder, document = large
    assert len(document["runs"]) == RUNS
    assert document["counts"]["fail"] > 0 and document["counts"]["error"] > 0
    assert (folder / "index.html").stat().st_size < 2_000_000


def test_the_matrix_holds_every_run_with_its_verdict_and_values(large) -> None:
    folder, document = large
    data = _matrix((folder / "index.html").read_text())
    runs = document["runs"]
    assert [row[2] for row in data["rows"]] == [r["id"] for r in runs]
    assert [row[0] for row in data["rows"]] == [r["verdict"][0] for r in runs]
    assert sum(row[1] for row in data["rows"]) == sum(r["detail"] == "full" for r in runs)
    # each criterion's column sorts the runs with a value by that value, exactly
    headers = re.findall(
        r'<th class="sortable[^"]*">(.*?)</th>', (folder / "index.html").read_text()
    )
    for s in document["statistics"]:
        column = next(k for k, h in enumerate(headers) if h.startswith(f"{s['id']} "))
        values = [next(c["value"] for c in r["criteria"] if c["id"] == s["id"]) for r in runs]
        valued = [i for i, v in enumerate(values) if v is not None]
        expected = [valued[i] for i in np.argsort([values[i] for i in valued], kind="stable")]
        assert data["orders"][str(column)] == expected
        assert len(valued) == RUNS - document["counts"]["error"]


def test_the_envelopes_are_drawn_with_the_worst_runs_over_them(large) -> None:
    folder, document = large
    page = (folder / "index.html").read_text()
    section = page[page.index('id="envelopes"') : page.index('id="runs"')]
    assert section.count("<svg") == 5
    worst = {s["worst_run"] for s in document["statistics"]}
    for run in worst:
        assert section.count(f"{run} (worst") == 5, run
