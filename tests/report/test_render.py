"""The report's document model rendered twice: one document, the same words in Markdown and
HTML."""

from __future__ import annotations

import re
from html.parser import HTMLParser

from inon.report.document import (
    Absent,
    Asset,
    Cell,
    Code,
    Column,
    Emphasis,
    Figure,
    Image,
    Marginal,
    Paragraph,
    Row,
    Section,
    Span,
    Strong,
    Table,
    prose,
)
from inon.report.render import html_section, html_table, markdown_section, markdown_table


class TextParser(HTMLParser):
    def __init__(self) -> None:
        super().__init__()
        self.text: list[str] = []

    def handle_data(self, data: str) -> None:
        self.text.append(data)


def visible_text(page: str) -> str:
    """The words a browser shows (images' alt text aside)."""
    parser = TextParser()
    parser.feed(page)
    return " ".join(parser.text)


def grouped_table() -> Table:
    columns = (
        Column("Fold"),
        Column("Model"),
        Column("ours", "IN", numeric=True),
        Column("paper", "IN", numeric=True, css="paper"),
        Column("ours", "ON", numeric=True),
        Column("paper", "ON", numeric=True, css="paper"),
    )
    rows = (
        Row(
            (
                Cell("test", "fold", rows=2, header=True),
                Cell("Ego", header=True),
                Cell(("0.80", Span(" ± 0.02", "sd"), Marginal("+0.03", "delta")), "num beat"),
                Cell("0.77"),
                Cell("—", span=2),
            )
        ),
        Row((Cell("L|V", header=True), Cell("0.50"), Cell("0.55"), Cell("0.60"), Cell("0.61"))),
    )
    return Table(columns, rows, "results")


def test_markdown_repeats_spanning_cells_and_flattens_column_groups() -> None:
    lines = markdown_table(grouped_table()).split("\n")
    assert lines == [
        "| Fold | Model | IN (ours) | IN (paper) | ON (ours) | ON (paper) |",
        "|---|---|---:|---:|---:|---:|",
        "| test | Ego | 0.80 ± 0.02 | 0.77 | — | — |",  # no superscript in Markdown
        "| test | L\\|V | 0.50 | 0.55 | 0.60 | 0.61 |",
    ]


def test_html_keeps_spans_groups_and_styles() -> None:
    page = html_table(grouped_table())
    assert page.startswith("<table class='results'><thead><tr><th rowspan='2'>Fold</th>")
    assert page.count("<th colspan='2' class='group'>") == 2
    assert "<th class='paper'>paper</th>" in page
    assert "<th class='fold' rowspan='2'>test</th>" in page
    assert "<td colspan='2'>—</td>" in page
    assert "0.80<span class='sd'> ± 0.02</span><sup class='delta'>+0.03</sup>" in page
    assert "<th>L|V</th>" in page and page.count("<tr>") == 4  # two head rows, two body rows


def test_both_renderings_say_the_same_words() -> None:
    asset = Asset("figures/x.png", b"\x89PNG", "image/png")
    section = Section(
        "s",
        "S",
        (
            Paragraph(("Run ", Code("inon reproduce"), " then ", Strong("look"), "."), "note"),
            Paragraph((Emphasis("a <b> tag"), " ", Absent("no photo"))),
            Figure(Image(asset, "a chart"), "the caption"),
        ),
    )
    markdown = markdown_section(section)
    assert markdown == (
        "Run `inon reproduce` then **look**.\n\n_a <b> tag_ _no photo_\n\n"
        "![a chart](figures/x.png)\n\n_the caption_"
    )
    page = html_section(section)
    assert "<p class='note'>Run <code>inon reproduce</code> then <b>look</b>.</p>" in page
    assert "<i>a &lt;b&gt; tag</i> <span class='missing'>no photo</span>" in page
    assert 'alt="a chart"' in page and "data:image/png;base64," in page
    assert "<figcaption>the caption</figcaption>" in page
    words = re.sub(r"!\[[^]]*\]\([^)]*\)|[`*_]", " ", markdown).split()
    assert visible_text(page).split() == words


def test_an_omitted_section_says_why_in_both_with_its_command_as_code() -> None:
    section = Section.missing("t", "T", "no t.json (run `inon experiment t`)")
    assert markdown_section(section) == "_Omitted: no t.json (run `inon experiment t`)._"
    assert html_section(section) == (
        "<p class='omitted'>Omitted: no t.json (run <code>inon experiment t</code>).</p>"
    )
    assert prose("`a` and `b`") == (Code("a"), " and ", Code("b"))
