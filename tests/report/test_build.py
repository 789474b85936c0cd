"""Building the report from a small real results folder: markdown, figures, the HTML page."""

from __future__ import annotations

import json
import re
import shutil
from pathlib import Path

import pytest

from inon.report import ReportError, build_report
from reportcases import decode_image, parse


@pytest.fixture(scope="module")
def built(
    source_results: Path, trials_dir: Path, ycb_root: Path, tmp_path_factory: pytest.TempPathFactory
) -> tuple[Path, Path]:
    """One report the read-only tests share (building takes seconds)."""
    folder = tmp_path_factory.mktemp("built") / "results"
    shutil.copytree(source_results, folder)
    return build_report(folder, trials=trials_dir, data_root=ycb_root)


def test_markdown_holds_every_table_beside_the_papers_figures(built: tuple[Path, Path]) -> None:
    md_path, _ = built
    markdown = md_path.read_text()
    for title in (
        "Table II —",
        "Table A1 —",
        "Table A2 —",
        "Table A2 without egocentric",
        "Table III",
    ):
        assert f"## {title}" in markdown
    # The paper's figures sit beside ours: Ego IN test, All Pairs L IN dev, L+V pre ON test.
    assert re.search(
        r"\| test \| Ego \| [\d.]+ ± [\d.]+ \| [\d.]+ ± [\d.]+ \| 0\.77 ± 0\.05 \|", markdown
    )
    assert re.search(r"\| dev \| L \| .* \| 0\.86 ± 0\.02 \|", markdown)
    assert "| test | L+V pre |" in markdown and "0.55 ± 0.04" in markdown
    # The trials' coverage of the Robot Pairs, read from robotpairs_ego.json's meta.
    assert re.search(r"Robot Pairs with trials: IN train \d+/\d+, IN dev \d+/\d+", markdown)
    # Every figure it references was written.
    figures = re.findall(r"\]\((figures/[^)]+)\)", markdown)
    assert len(figures) >= 8
    for figure in figures:
        assert (md_path.parent / figure).stat().st_size > 1000
    # Every section up to Table III has its input (the analyses after it come from reproduce).
    assert "Omitted" not in markdown.split("## Simulator against the real robot")[0]


def test_html_is_self_contained_with_decodable_images_and_filled_tables(
    built: tuple[Path, Path],
) -> None:
    _, html_path = built
    page = html_path.read_text()
    parser = parse(page)
    assert parser.external == []  # no src/href leaves the page: images inline, links anchors
    assert not re.search(r"url\(\s*['\"]?(?!data:)", page)  # nor does the CSS
    assert "<script" not in page and "<link" not in page
    assert {link[1:] for link in parser.links} <= parser.ids  # every anchor has its target
    assert len(parser.images) >= 8
    for uri in parser.images:
        image = decode_image(uri)
        assert image.width > 10 and image.height > 10
    assert parser.rows_per_table and min(parser.rows_per_table) >= 2
    assert max(parser.rows_per_table) >= 10
    # Four results tables, each with the paper's column beside ours.
    tables = page.split("<table class='results'>")[1:]
    assert len(tables) == 4
    for table in tables:
        table = table.split("</table>")[0]
        assert "<th class='paper'>paper</th>" in table
        assert re.search(r"<td class='num paper'>0\.\d\d<span class='sd'> ± 0\.\d\d", table)


def test_report_json_lists_sources_sections_and_figures(built: tuple[Path, Path]) -> None:
    folder = built[0].parent
    summary = json.loads((folder / "report.json").read_text())
    experiments = {s["experiment"] for s in summary["sources"]}
    assert experiments == {"allpairs", "robotpairs_no_ego", "robotpairs_ego"}
    for figure in summary["figures"]:
        assert (folder / figure).is_file()
    omitted = {s["anchor"]: s["omitted"] for s in summary["sections"]}
    assert omitted["table-ii"] is None and omitted["rgbd"] is None


def test_a_broken_results_file_names_itself_and_keeps_the_last_report(
    results_dir: Path, trials_dir: Path, ycb_root: Path
) -> None:
    md_path, html_path = build_report(results_dir, trials=trials_dir)
    before = md_path.read_bytes(), html_path.read_bytes()
    broken = md_path.parent / "allpairs.json"
    broken.write_text('{"experiment": "allpairs", "records": [')
    with pytest.raises(ReportError, match="not valid JSON") as raised:
        build_report(md_path.parent, trials=trials_dir, data_root=ycb_root)
    assert raised.value.path == broken
    assert (md_path.read_bytes(), html_path.read_bytes()) == before
