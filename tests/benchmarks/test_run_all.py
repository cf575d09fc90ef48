"""The runner end to end on the smallest budget, cheap benchmarks only (no timing is checked)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import run_all

pytestmark = pytest.mark.integration


def test_runner_smoke_writes_json_report_and_page(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    docs = tmp_path / "docs" / "benchmarks.md"
    rc = run_all.main(["--budget", "smoke", "--only", "bus,render", "--out", str(tmp_path / "out"),
                       "--docs", str(docs)])  # fmt: skip
    assert rc == 0
    printed = capsys.readouterr().out
    assert "[1/2] bus" in printed and "[2/2] render" in printed
    combined = json.loads((tmp_path / "out" / "bench.json").read_text())
    assert combined["budget"] == "smoke"
    bus = next(t for t in combined["targets"] if t["name"].startswith("bus overhead"))
    assert bus["measured"] is not None and bus["verdict"] in ("PASS", "FAIL")
    assert "samples_ms" not in json.dumps(combined["results"]["bus"])
    page = docs.read_text()
    assert "## Targets" in page and "## Renderer frame rate" in page
    assert (docs.parent / "benchmarks_bus_cdf.png").is_file()
    assert (tmp_path / "out" / "bus.json").is_file()
    # the page again from the run's files, no benchmark rerun: the same page
    docs.unlink()
    assert run_all.main(["--render", "--out", str(tmp_path / "out"), "--docs", str(docs)]) == 0
    assert docs.read_text() == page


def test_clean_markdown_drops_progress_and_demotes_headings() -> None:
    text = "## Bus\nLoading weights: 100%\n  rep 1/3 done (5 s)\n\n\n\n| a |\nwall time 3 s"
    assert run_all.clean_markdown(text) == "### Bus\n\n| a |"
