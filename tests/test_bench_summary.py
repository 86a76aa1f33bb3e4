"""The benchmark summary (benchmarks/run.py): per workload hosejax's fastest row against the fastest
other tool, the ratio, the goal and whether it is met, written to results/summary.md and into the docs'
performance page between its markers. Records made up here, so the arithmetic is checked by hand."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _runner():
    spec = importlib.util.spec_from_file_location("bench_run", ROOT / "benchmarks" / "run.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _record(workload, unit, rows):
    return {
        "workload": workload,
        "unit": unit,
        "description": workload,
        "machine": {"date": "2026-12-22T01:00:00+0000"},
        "rows": [{"method": m, "rate": r} for m, r in rows],
    }


RECORDS = [
    # ratio goal x50: 3e4 / 1e3 = x30, not met (the slower hosejax row and the slower peer are ignored)
    _record(
        "mpoint", "points/s", [("hosejax a", 3e4), ("hosejax b", 1e4), ("scipy", 1e3), ("x", 5)]
    ),
    # rate goal 1e7 points/s: met by 1.2e7, whatever the ratio
    _record("equilibria", "points/s", [("hosejax kernel", 1.2e7), ("numpy", 2.4e6)]),
    # no goal
    _record("pack", "MB/s", [("hosejax pack", 10.0)]),
]


def test_each_workload_gets_its_best_rows_ratio_goal_and_verdict():
    table = _runner().summary_table(RECORDS).splitlines()
    rows = {
        line.split("|")[1].strip(): [c.strip() for c in line.split("|")[1:-1]]
        for line in table[2:]
        if line.startswith("|")
    }
    assert rows["mpoint"][1:] == [
        "hosejax a",
        "3e+04 points/s",
        "scipy",
        "1,000",
        "x30",
        "x50 the other tool",
        "**no**",
    ]
    assert rows["equilibria"][5:] == ["x5", "1e+07 points/s", "yes"]
    assert rows["pack"][3:] == ["(none)", "", "", "(none)", ""]
    assert table[-1] == "Measured 2026-12-22; each row from benchmarks/results/<workload>.json."


def test_the_table_goes_to_results_and_between_the_docs_markers(tmp_path):
    run = _runner()
    out = tmp_path / "results"
    out.mkdir()
    for record in RECORDS:
        (out / f"{record['workload']}.json").write_text(json.dumps(record))
    (out / "broken.json").write_text("{not json")  # skipped, not fatal
    start, end = run.DOCS_MARKERS
    page = tmp_path / "performance.md"
    page.write_text(f"# Performance\n\nintro\n\n{start}\nold table\n{end}\n\nafter\n")
    run.write_summary(out, page)
    table = run.summary_table(RECORDS)
    assert (out / "summary.md").read_text() == "# Benchmark summary\n\n" + table
    assert page.read_text() == f"# Performance\n\nintro\n\n{start}\n{table}{end}\n\nafter\n"
    run.write_summary(out, page)  # again: the same page (the markers stay, nothing piles up)
    assert page.read_text() == f"# Performance\n\nintro\n\n{start}\n{table}{end}\n\nafter\n"
    plain = tmp_path / "plain.md"
    plain.write_text("no markers here\n")
    run.write_summary(out, plain)
    assert plain.read_text() == "no markers here\n"


def test_the_docs_page_has_the_markers():
    start, end = _runner().DOCS_MARKERS
    text = (ROOT / "docs" / "performance.md").read_text()
    assert text.count(start) == 1 and text.count(end) == 1 and text.index(start) < text.index(end)
