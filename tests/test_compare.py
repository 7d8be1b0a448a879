"""`qualify compare A B`: two campaign folders side by side, and exit 1 when B regresses.

Real pairs: the shipped case study with two controllers; a small Monte Carlo campaign
against itself run again, with a changed rig parameter, with a tightened limit and with
other run ids. The distribution statistics are checked on constructed samples with known
answers, the regression rule on edited copies of a real results document, the pages in a
browser.
"""

from __future__ import annotations

import copy
import json
import os
import shutil
from pathlib import Path

import numpy as np
import pytest

from qualify.cli import main
from qualify.run.compare import compare_documents, distribution_shift, matrix_point
from qualify.sinks.results import code_sha256
from tests.campaign_files import write_small

ROOT = Path(__file__).resolve().parent.parent
CASE_STUDY = ROOT / "campaigns" / "case_study.yaml"


def _strict(path: Path) -> dict:
    """The JSON document at path, refusing NaN and Infinity."""

    def refuse(constant: str) -> None:
        raise AssertionError(f"{path}: {constant} in strict JSON")

    return json.loads(path.read_text(), parse_constant=refuse)


def _compare(a: Path, b: Path, out: Path, *options: str) -> tuple[int, dict]:
    status = main(["compare", str(a), str(b), "--out", str(out), *options])
    return status, _strict(out / "comparison.json")


def _kinds(comparison: dict) -> set[tuple[str, str | None, str | None]]:
    return {(r["kind"], r["criterion"], r["run"]) for r in comparison["regressions"]}


# ----------------------------------------------------------------------------- real pairs


@pytest.fixture(scope="module")
def case_study(tmp_path_factory) -> tuple[Path, Path]:
    """The shipped case study (AFSMC) and the same campaign with PID + FF as its only
    controller: one run each, id ``nominal``."""
    root = tmp_path_factory.mktemp("case-study")
    text = CASE_STUDY.read_text()
    rig = "from: ../rigs/seed_rig.yaml"
    assert rig in text and "afsmc: {type: afsmc}" in text
    pid = text.replace(rig, f"from: {ROOT / 'rigs' / 'seed_rig.yaml'}")
    (root / "pid.yaml").write_text(pid.replace("afsmc: {type: afsmc}", "pid: {type: pid_ff}"))
    for name, campaign in (("afsmc", CASE_STUDY), ("pid", root / "pid.yaml")):
        argv = ["run", str(campaign), "--out", str(root / name), "--jobs", "1", "--no-rerun"]
        assert main(argv) == 0  # both pass
    return root / "afsmc" / "case-study", root / "pid" / "case-study"


def test_case_study_afsmc_to_pid_regresses_on_the_torque_margins(
    case_study, tmp_path: Path, capsys
) -> None:
    """Both pass, but PID + FF tracks the torque worse: TT-1's and TT-2's margins shrink by
    more than the default 1 % of their limits."""
    afsmc, pid = case_study
    capsys.readouterr()
    status, comparison = _compare(afsmc, pid, tmp_path / "cmp")
    out = capsys.readouterr().out
    assert status == 1
    assert comparison["verdict"] == {"a": "pass", "b": "pass", "changed": False}
    assert _kinds(comparison) == {
        ("criterion_margin", "TT-1", None),
        ("criterion_margin", "TT-2", None),
        ("run_criterion_margin", "TT-1", "nominal"),
        ("run_criterion_margin", "TT-2", "nominal"),
    }
    margins = [
        {c["id"]: c["limit"] - c["worst"] for c in _strict(side / "results.json")["statistics"]}
        for side in (afsmc, pid)
    ]  # both limits are upper limits
    a, b = (m["TT-2"] for m in margins)
    assert f"regression: TT-2: worst margin {a:.4g} % -> {b:.4g} %" in out
    assert "more than the tolerance of 1 % of the limit" in out
    assert "PASS -> PASS, B REGRESSES" in out
    tt2 = next(c for c in comparison["criteria"] if c["id"] == "TT-2")
    assert tt2["margin_delta_pct_of_limit"] == pytest.approx((b - a) / tt2["a"]["limit"] * 100)
    assert tt2["margin_delta_pct_of_limit"] < -1  # beyond the default tolerance
    assert tt2["margin_delta"] == pytest.approx(tt2["b"]["worst_margin"] - tt2["a"]["worst_margin"])
    (run,) = comparison["runs"]["matched_runs"]
    assert (run["id"], run["changed"], run["inputs_changed"]) == ("nominal", True, True)
    assert run["parameters"] == ['controller: "afsmc" -> "pid"']
    definition = comparison["inputs"]["definition"]
    assert any(line.startswith("configuration.controllers.afsmc: removed") for line in definition)
    assert any(line.startswith("configuration.controllers.pid: added") for line in definition)
    assert comparison["inputs"]["criteria"] == [] and comparison["inputs"]["tool"] == []
    assert comparison["distributions"] == []  # not Monte Carlo
    # the run's page overlays A's and B's tracking errors
    assert run["page"] == "runs/nominal.html"
    page = (tmp_path / "cmp" / run["page"]).read_text()
    assert page.count('<svg class="chart"') == 2
    assert page.count('class="series"') == 4  # A and B in each
    assert len(page) < 200_000  # decimated
    # a larger tolerance: no regression; the other way round: an improvement
    status, _ = _compare(afsmc, pid, tmp_path / "loose", "--margin-tolerance", "5")
    assert status == 0
    status, reverse = _compare(pid, afsmc, tmp_path / "reverse")
    assert (status, reverse["regressions"]) == (0, [])


LOOSE = {"limit: 0.3 Nm": "limit: 0.4 Nm", "limit: 0.5 deg": "limit: 1 deg"}  # all pass


def _small_text(tmp: Path, **edits: str) -> str:
    text = write_small(tmp, runs=3).read_text()
    for old, new in {**LOOSE, **edits}.items():
        assert old in text, old
        text = text.replace(old, new)
    return text


@pytest.fixture(scope="module")
def small(tmp_path_factory) -> dict[str, Path]:
    """The small Monte Carlo campaign (2 controllers x 3 draws, all passing) run twice, and
    variants: a rig parameter changed, TT-2's limit tightened, one controller only."""
    root = tmp_path_factory.mktemp("compare-small")
    base = _small_text(root)
    variants = {
        "a": base,
        "again": base,
        "rig": base.replace(
            "seed: 11\n", "seed: 11\nrig: {set: {loading_motor.inertia_kg_m2: 0.05}}\n"
        ),
        "tight": base.replace("limit: 0.4 Nm", "limit: 0.3 Nm"),
        "one": base.replace("  pid: {type: pid_ff}\n", ""),
    }
    assert len(set(variants.values())) == 4
    folders = {}
    for name, text in variants.items():
        campaign = root / f"{name}.yaml"
        campaign.write_text(text)
        argv = ["run", str(campaign), "--out", str(root / name), "--jobs", "1", "--no-rerun"]
        main(argv)
        folders[name] = root / name / "small"
    return folders


def test_a_campaign_run_again_compares_equal(small, tmp_path: Path, capsys) -> None:
    capsys.readouterr()
    status, comparison = _compare(small["a"], small["again"], tmp_path / "cmp")
    assert status == 0
    assert "PASS -> PASS, no regression (0 regression(s); 6 run(s) matched, 0 changed)" in (
        capsys.readouterr().out
    )
    assert comparison["regressions"] == [] and comparison["regressed"] is False
    runs = comparison["runs"]
    assert (runs["matched"], runs["changed"], runs["only_a"], runs["only_b"]) == (6, 0, [], [])
    inputs = comparison["inputs"]
    assert inputs["definition"] == inputs["criteria"] == inputs["tool"] == []
    assert inputs["runs_from_other_inputs"] == 0
    assert [line.split(":")[0] for line in inputs["campaign_file"]] == ["path"]  # same SHA-256
    assert all(not c["verdict_changed"] and c["margin_delta"] == 0 for c in comparison["criteria"])
    # Monte Carlo: each criterion at each controller, the same sample twice
    assert {(d["criterion"], d["point"]) for d in comparison["distributions"]} == {
        (c, p) for c in ("TT-1", "TT-2", "PT-1") for p in ("afsmc", "pid")
    }
    for shift in comparison["distributions"]:
        assert (shift["n_a"], shift["n_b"]) == (3, 3)
        assert shift["mean_shift"] == shift["p95_shift"] == 0.0
        assert shift["ks_p_value"] == shift["mann_whitney_p_value"] == 1.0
    assert not (tmp_path / "cmp" / "runs").exists()  # no run changed: no run pages
    html = (tmp_path / "cmp" / "index.html").read_text()
    assert "NO REGRESSION" in html and html.count('<svg class="chart"') == 6


def test_results_from_another_qualify_of_the_same_format_compare(small, tmp_path: Path) -> None:
    """Across tool versions that wrote results format 2: compared, the version named."""
    b = tmp_path / "b" / "small"
    shutil.copytree(small["again"], b)
    document = json.loads((b / "results.json").read_text())
    document["provenance"]["qualify_version"] = "0.2.0"
    (b / "results.json").write_text(json.dumps(document))
    status, comparison = _compare(small["a"], b, tmp_path / "cmp")
    assert status == 0
    assert comparison["inputs"]["tool"] == ['qualify_version: "0.1.0" -> "0.2.0"']
    assert comparison["b"]["qualify_version"] == "0.2.0"
    assert comparison["a"]["code_sha256"] == comparison["b"]["code_sha256"] == code_sha256()
    # simulated by other code, then judged by this one: the code that simulated them counts
    document["provenance"]["simulated_under"]["code_sha256"] = "0" * 64
    (b / "results.json").write_text(json.dumps(document))
    status, comparison = _compare(small["a"], b, tmp_path / "cmp2")
    assert comparison["b"]["code_sha256"] == "0" * 64
    assert f'code_sha256: "{code_sha256()}" -> "{"0" * 64}"' in comparison["inputs"]["tool"]
    html = (tmp_path / "cmp2" / "index.html").read_text()
    assert f"<code>{code_sha256()[:12]}</code>" in html and f"<code>{'0' * 12}</code>" in html


def test_a_changed_rig_parameter_is_named_and_the_distributions_compared(
    small, tmp_path: Path
) -> None:
    status, comparison = _compare(small["a"], small["rig"], tmp_path / "cmp", "--run-pages", "2")
    assert status == (1 if comparison["regressions"] else 0)
    assert {r["kind"] for r in comparison["regressions"]} <= {
        "criterion_margin",
        "run_criterion_margin",
    }  # every run still passes
    assert comparison["verdict"] == {"a": "pass", "b": "pass", "changed": False}
    definition = comparison["inputs"]["definition"]
    assert "configuration.rig.loading_motor.inertia_kg_m2: 0.04 -> 0.05" in definition
    assert any(line.startswith("configuration.rig_source.set") for line in definition)
    assert comparison["inputs"]["criteria"] == []
    runs = comparison["runs"]
    assert (runs["matched"], runs["changed"], runs["only_a"], runs["only_b"]) == (6, 6, [], [])
    assert comparison["inputs"]["runs_from_other_inputs"] == 6
    assert all(r["parameters"] == [] for r in runs["matched_runs"])  # the same draws
    shifts = comparison["distributions"]
    assert len(shifts) == 6 and all(s["n_a"] == s["n_b"] == 3 for s in shifts)
    assert all(0.0 <= s["ks_p_value"] <= 1.0 for s in shifts)
    # at most --run-pages pages, each with its overlays; the others listed without a link
    pages = [r["page"] for r in runs["matched_runs"] if r["page"]]
    assert len(pages) == runs["pages"] == 2
    assert sorted(p.name for p in (tmp_path / "cmp" / "runs").iterdir()) == sorted(
        Path(p).name for p in pages
    )
    html = (tmp_path / "cmp" / "index.html").read_text()
    assert html.count('<tr data-run="') == 6 and html.count('<svg class="chart"') == 6
    # a comparison written again into the same folder removes the pages it no longer has
    _compare(small["a"], small["rig"], tmp_path / "cmp", "--run-pages", "0")
    assert list((tmp_path / "cmp" / "runs").iterdir()) == []


def test_a_tightened_limit_regresses_naming_the_criterion_and_the_runs(
    small, tmp_path: Path, capsys
) -> None:
    capsys.readouterr()
    status, comparison = _compare(small["a"], small["tight"], tmp_path / "cmp")
    out = capsys.readouterr().out
    assert status == 1
    assert comparison["verdict"] == {"a": "pass", "b": "fail", "changed": True}
    kinds = _kinds(comparison)
    assert ("campaign_verdict", None, None) in kinds
    assert ("criterion_verdict", "TT-2", None) in kinds
    failed = {f"pid-mc000{i}" for i in range(3)}  # PID's TT-2 is 0.32-0.33 Nm
    assert {r for k, c, r in kinds if k == "run_criterion_verdict"} == failed
    assert all(c == "TT-2" for _, c, _ in kinds if c is not None)
    assert "regression: TT-2: pass -> fail" in out and "limit 0.4 Nm -> 0.3 Nm" in out
    assert "regression: run pid-mc0000 TT-2: pass -> fail" in out
    assert comparison["inputs"]["criteria"] == [
        "TT-2.limit: 0.4 -> 0.3",
        'TT-2.limit_text: "0.4 Nm" -> "0.3 Nm"',
    ]
    assert comparison["inputs"]["definition"] == []  # the same simulations
    assert comparison["inputs"]["runs_from_other_inputs"] == 0
    tt2 = next(c for c in comparison["criteria"] if c["id"] == "TT-2")
    assert (tt2["limit_changed"], tt2["verdict_changed"], tt2["regression"]) == (True, True, True)
    assert tt2["margin_delta"] == pytest.approx(-0.1)  # the same worst value, 0.1 Nm tighter
    # the regressing runs have pages, first
    pages = [r["id"] for r in comparison["runs"]["matched_runs"] if r["page"]]
    assert failed <= set(pages)
    page = (tmp_path / "cmp" / "runs" / "pid-mc0000.html").read_text()
    assert "B regresses" in page and 'class="band"' in page


def test_a_pair_with_other_run_ids_lists_what_could_not_be_matched(
    small, tmp_path: Path, capsys
) -> None:
    """Two controllers (afsmc-mc0000, ...) against one (mc0000, ...): nothing matches."""
    capsys.readouterr()
    status, comparison = _compare(small["a"], small["one"], tmp_path / "cmp")
    out = capsys.readouterr().out
    assert status == 1  # A's runs are not in B: coverage lost
    runs = comparison["runs"]
    assert runs["matched"] == 0
    assert runs["only_a"] == [f"{c}-mc000{i}" for c in ("afsmc", "pid") for i in range(3)]
    assert runs["only_b"] == [f"mc000{i}" for i in range(3)]
    (missing,) = [r for r in comparison["regressions"] if r["kind"] == "runs_missing"]
    assert missing["message"].startswith("6 run(s) of A are not in B: afsmc-mc0000, ")
    assert "unmatched: 6 only in A, 3 only in B" in out
    assert comparison["distributions"] == []  # no matrix point in common
    assert any(
        "configuration.controllers.pid: removed" in x for x in comparison["inputs"]["definition"]
    )
    html = (tmp_path / "cmp" / "index.html").read_text()
    assert 'id="unmatched"' in html and "pid-mc0002" in html and "mc0001" in html
    # the other way round, as unmatched (runs only in B are no regression on their own)
    status, reverse = _compare(small["one"], small["a"], tmp_path / "reverse")
    (missing,) = [r for r in reverse["regressions"] if r["kind"] == "runs_missing"]
    assert status == 1 and missing["message"].startswith("3 run(s) of A are not in B: mc0000")


def test_default_out_and_refusals(small, tmp_path: Path, monkeypatch, capsys) -> None:
    monkeypatch.chdir(tmp_path)
    assert main(["compare", str(small["a"]), str(small["again"])]) == 0
    assert (tmp_path / "compare-small" / "comparison.json").is_file()
    assert (tmp_path / "compare-small" / "index.html").is_file()
    capsys.readouterr()
    # results of another format: exit 2, the file and the version named, no traceback
    old = tmp_path / "old" / "small"
    shutil.copytree(small["again"], old)
    document = json.loads((old / "results.json").read_text())
    document["format_version"] = 1
    (old / "results.json").write_text(json.dumps(document))
    assert main(["compare", str(small["a"]), str(old)]) == 2
    err = capsys.readouterr().err
    assert f"{old / 'results.json'}: results format 1" in err and "Traceback" not in err
    for argv, message in (
        ([str(tmp_path / "nowhere"), str(small["a"])], "no results.json here"),
        ([str(small["a"]), str(small["again"]), "--out", str(small["again"])], "campaign folder"),
        ([str(small["a"]), str(small["again"]), "--out", str(small["a"] / "runs")], "inside"),
        # the folder above A: its index.html is the reports' index, not a comparison's
        ([str(small["a"]), str(small["again"]), "--out", str(small["a"].parent)], "reports"),
        ([str(small["a"]), str(small["again"]), "--margin-tolerance", "-1"], "--margin-tolerance"),
        ([str(small["a"]), str(small["again"]), "--run-pages", "-1"], "--run-pages"),
    ):
        before = sorted(p.relative_to(small["a"]) for p in small["a"].rglob("*"))
        index = (small["a"].parent / "index.html").read_bytes()
        assert main(["compare", *argv]) == 2
        assert message in capsys.readouterr().err
        assert sorted(p.relative_to(small["a"]) for p in small["a"].rglob("*")) == before
        assert (small["a"].parent / "index.html").read_bytes() == index
    document["format_version"] = 2
    del document["statistics"]
    (old / "results.json").write_text(json.dumps(document))
    assert main(["compare", str(small["a"]), str(old)]) == 2
    assert "no 'statistics'" in capsys.readouterr().err


def test_a_damaged_signals_file_is_not_overlaid_and_says_so(small, tmp_path: Path, capsys) -> None:
    b = tmp_path / "b" / "small"
    shutil.copytree(small["tight"], b)
    with (b / "runs" / "pid-mc0000" / "signals.parquet").open("ab") as handle:
        handle.write(b"x")
    capsys.readouterr()
    status, comparison = _compare(small["a"], b, tmp_path / "cmp")
    assert status == 1
    assert "warning: run pid-mc0000: signals of B not shown" in capsys.readouterr().err
    assert any("pid-mc0000" in note for note in comparison["notes"])
    page = (tmp_path / "cmp" / "runs" / "pid-mc0000.html").read_text()
    assert "its size or SHA-256 is not what" in page
    assert page.count('class="series"') == 2  # A's only


# ----------------------------------------------------------------------------- the rule


@pytest.fixture(scope="module")
def document(small) -> dict:
    return json.loads((small["a"] / "results.json").read_text())


def _edit_run(document: dict, run: str, criterion: str, margin_shrink: float) -> dict:
    """A copy with one run's value moved so that its margin shrinks by ``margin_shrink``."""
    edited = copy.deepcopy(document)
    record = next(r for r in edited["runs"] if r["id"] == run)
    result = next(c for c in record["criteria"] if c["id"] == criterion)
    result["value"] += margin_shrink  # all three metrics are upper limits
    result["margin"] -= margin_shrink
    return edited


def test_a_margin_regresses_only_beyond_the_tolerance_in_percent_of_the_limit(document) -> None:
    limit = next(c["limit"] for c in document["criteria"] if c["id"] == "TT-1")  # 1 %
    within = _edit_run(document, "afsmc-mc0001", "TT-1", 0.009 * limit)
    beyond = _edit_run(document, "afsmc-mc0001", "TT-1", 0.011 * limit)
    assert compare_documents(document, within, 1.0)["regressions"] == []
    comparison = compare_documents(document, beyond, 1.0)
    assert _kinds(comparison) == {("run_criterion_margin", "TT-1", "afsmc-mc0001")}
    assert compare_documents(document, beyond, 1.2)["regressions"] == []
    assert compare_documents(document, document, 0.0)["regressions"] == []  # nothing shrank
    improved = _edit_run(document, "afsmc-mc0001", "TT-1", -0.5 * limit)
    assert compare_documents(document, improved, 0.0)["regressions"] == []


def test_a_criterion_or_run_that_disappeared_regresses_one_that_appeared_does_not(
    document,
) -> None:
    fewer = copy.deepcopy(document)
    fewer["criteria"] = [c for c in fewer["criteria"] if c["id"] != "PT-1"]
    fewer["statistics"] = [s for s in fewer["statistics"] if s["id"] != "PT-1"]
    for run in fewer["runs"]:
        run["criteria"] = [c for c in run["criteria"] if c["id"] != "PT-1"]
    comparison = compare_documents(document, fewer)
    assert _kinds(comparison) == {("criterion_removed", "PT-1", None)}
    pt1 = next(c for c in comparison["criteria"] if c["id"] == "PT-1")
    assert (pt1["in"], pt1["b"], pt1["regression"]) == ("a", None, True)
    # the other way round PT-1 is new in B: reported, not a regression
    comparison = compare_documents(fewer, document)
    assert comparison["regressions"] == []
    assert next(c for c in comparison["criteria"] if c["id"] == "PT-1")["in"] == "b"
    worst_of = _worst_margin_runs(document)
    best = next(r["id"] for r in document["runs"] if r["id"] not in worst_of.values())
    shorter = copy.deepcopy(document)
    shorter["runs"] = [r for r in document["runs"] if r["id"] != best]
    assert _kinds(compare_documents(document, shorter)) == {("runs_missing", None, None)}
    comparison = compare_documents(shorter, document)
    assert (comparison["runs"]["only_b"], comparison["regressions"]) == ([best], [])
    # a run only in B still counts in B's worst margin: a criterion's worst run missing
    # from A makes exactly the criteria it is worst of regress from A to B (with no
    # tolerance: those whose margin without it is larger, ties excepted)
    worst = worst_of["TT-1"]
    shorter["runs"] = [r for r in document["runs"] if r["id"] != worst]
    without, with_it = _worst_margins(shorter), _worst_margins(document)
    expected = {
        ("criterion_margin", c, None)
        for c, r in worst_of.items()
        if r == worst and without[c] > with_it[c]
    }
    assert ("criterion_margin", "TT-1", None) in expected
    assert _kinds(compare_documents(shorter, document, 0.0)) == expected


def _worst(document: dict) -> dict[str, tuple[float, str]]:
    """Each criterion's smallest margin over the runs and the run it is in (the first of
    equals; all finite in this campaign)."""
    worst: dict[str, tuple[float, str]] = {}
    for run in document["runs"]:
        for c in run["criteria"]:
            if c["id"] not in worst or c["margin"] < worst[c["id"]][0]:
                worst[c["id"]] = (c["margin"], run["id"])
    return worst


def _worst_margins(document: dict) -> dict[str, float]:
    return {cid: margin for cid, (margin, _) in _worst(document).items()}


def _worst_margin_runs(document: dict) -> dict[str, str]:
    return {cid: run for cid, (_, run) in _worst(document).items()}


def test_a_run_that_errors_in_b_regresses(document) -> None:
    broken = copy.deepcopy(document)
    record = broken["runs"][0]
    record.update(verdict="error", error="diverged at t = 0.1 s")
    for c in record["criteria"]:
        c.update(value=None, margin=None, verdict="error", message="not evaluated: diverged")
    comparison = compare_documents(document, broken)
    assert {(k, r) for k, _, r in _kinds(comparison)} == {("run_criterion_verdict", "afsmc-mc0000")}
    assert "not evaluated: diverged" in comparison["regressions"][0]["message"]
    json.dumps(comparison, allow_nan=False)  # strict JSON


# ----------------------------------------------------------------------------- statistics


def test_identical_samples_do_not_shift() -> None:
    sample = np.random.default_rng(7).normal(10.0, 2.0, size=40)
    shift = distribution_shift(sample, sample.copy())
    assert shift["mean_shift"] == shift["p95_shift"] == 0.0
    assert shift["ks_statistic"] == 0.0
    assert shift["ks_p_value"] == shift["mann_whitney_p_value"] == 1.0
    assert (shift["n_a"], shift["n_b"]) == (40, 40)


def test_a_shifted_sample_shifts_by_the_known_amount() -> None:
    rng = np.random.default_rng(8)
    sample = rng.normal(0.0, 1.0, size=60)
    shift = distribution_shift(sample, sample + 3.0)
    assert shift["mean_shift"] == pytest.approx(3.0)
    assert shift["p95_shift"] == pytest.approx(3.0)
    assert shift["ks_statistic"] > 0.8
    assert shift["ks_p_value"] < 1e-12 and shift["mann_whitney_p_value"] < 1e-12
    # independent draws of one distribution: no evidence of a shift
    same = distribution_shift(rng.normal(size=200), rng.normal(size=200))
    assert same["ks_p_value"] > 0.01 and abs(same["mean_shift"]) < 0.3


def test_non_finite_values_are_left_out_and_nothing_is_nan() -> None:
    shift = distribution_shift(np.array([1.0, np.nan, 2.0]), np.array([np.inf]))
    assert (shift["n_a"], shift["n_b"]) == (2, 0)
    assert shift["mean_b"] is None and shift["ks_p_value"] is None
    json.dumps(shift, allow_nan=False)


def test_matrix_points() -> None:
    assert matrix_point("afsmc-mc0003") == "afsmc"
    assert matrix_point("mc0012") == ""
    assert matrix_point("afsmc-amplitude_deg=4-mc10000") == "afsmc-amplitude_deg=4"
    assert matrix_point("nominal") == "nominal"


# ----------------------------------------------------------------------------- in a browser


def _open(browser, path: Path):
    """The page at path, and the console errors and network requests it makes."""
    page = browser.new_page(viewport={"width": 1200, "height": 900})
    problems: list[str] = []
    page.on("console", lambda m: problems.append(m.text) if m.type == "error" else None)
    page.on("pageerror", lambda e: problems.append(str(e)))
    page.on(
        "request",
        lambda r: (
            None if r.url.startswith(("file://", "data:")) else problems.append(f"network: {r.url}")
        ),
    )
    page.goto(path.resolve().as_uri())
    page.wait_for_load_state("load")
    return page, problems


def test_comparison_pages_in_a_browser(small, tmp_path: Path) -> None:
    """Offline (no request leaves the file system), no console error, and prints."""
    from scripts.find_browser import find_browser

    found = find_browser()
    if found is None:
        if os.environ.get("CI"):
            pytest.fail("no Chromium or Chrome: run python scripts/find_browser.py")
        pytest.skip("needs Chromium or Chrome (scripts/find_browser.py)")
    from playwright.sync_api import sync_playwright

    out = tmp_path / "cmp"
    assert main(["compare", str(small["a"]), str(small["tight"]), "--out", str(out)]) == 1
    artifacts = ROOT / "test-artifacts"
    artifacts.mkdir(exist_ok=True)
    with sync_playwright() as p:
        browser = p.chromium.launch(
            executable_path=found[0], headless=True, args=["--no-sandbox", "--disable-gpu"]
        )
        try:
            for path, shot in (
                (out / "index.html", "compare-index"),
                (out / "runs" / "pid-mc0000.html", "compare-run"),
            ):
                page, problems = _open(browser, path)
                page.screenshot(path=str(artifacts / f"{shot}.png"), full_page=True)
                assert problems == []
                assert len(page.pdf(path=str(artifacts / f"{shot}.pdf"))) > 10_000
                if shot == "compare-index":
                    assert page.locator("#outcome").inner_text() == "B REGRESSES"
                    assert page.locator("table#criteria tbody tr").count() == 3
                    assert page.locator("table#criteria tr.regression").count() == 1
                    assert page.locator("table#changed-runs tbody tr").count() == 6  # TT-2's limit
                    assert page.locator("svg.chart").count() == 6
                else:
                    assert page.locator("#verdict-b").inner_text() == "FAIL"
                    assert page.locator("svg.chart").count() == 2
        finally:
            browser.close()
