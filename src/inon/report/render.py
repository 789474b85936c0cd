"""The two renderings of a report document (`inon.report.document`): Markdown, with figures as
files under figures/, and HTML, with every image inline."""

from __future__ import annotations

import html
from collections.abc import Callable, Iterator
from dataclasses import dataclass

from inon.report.document import (
    Absent,
    Block,
    Break,
    Bullets,
    Cell,
    Code,
    Emphasis,
    Figure,
    Heading,
    Image,
    Inline,
    Marginal,
    Paragraph,
    Section,
    Span,
    Strong,
    Table,
    Text,
    inlines,
    prose,
)


def escape(text: object) -> str:
    return html.escape(str(text), quote=True)


def _css(css: str | None) -> str:
    return f" class='{escape(css)}'" if css else ""


# Markdown ------------------------------------------------------------------------------------


def markdown_text(text: Text) -> str:
    return "".join(_markdown_inline(piece) for piece in inlines(text))


def _markdown_inline(piece: Inline) -> str:
    match piece:
        case str():
            return piece
        case Code(text):
            return f"`{text}`"
        case Strong(text):
            return f"**{markdown_text(text)}**"
        case Emphasis(text) | Absent(text):
            return f"_{markdown_text(text)}_"
        case Span(text, _):
            return text
        case Marginal():
            return ""
        case Image(asset, alt, _):
            return f"![{alt}]({asset.path})"
        case Break():
            return " "
    raise TypeError(f"not an inline piece of a report: {piece!r}")


def _markdown_cell(cell: Cell) -> str:
    return markdown_text(cell.text).replace("|", "\\|").replace("\n", " ")


def _markdown_grid(table: Table) -> Iterator[list[str]]:
    """The table's rows as Markdown cells: a cell `span` wide stands in each of its columns,
    one `rows` high in each of its rows."""
    above: dict[int, tuple[str, int]] = {}  # column -> (text, rows still to fill)
    for row in table.rows:
        texts: list[str] = []
        cells = iter(row.cells)
        while len(texts) < len(table.columns):
            position = len(texts)
            if position in above:
                text, left = above[position]
                texts.append(text)
                if left > 1:
                    above[position] = (text, left - 1)
                else:
                    del above[position]
                continue
            cell = next(cells, None)
            if cell is None:
                texts.append("")
                continue
            text = _markdown_cell(cell)
            for offset in range(cell.span):
                if cell.rows > 1:
                    above[position + offset] = (text, cell.rows - 1)
                texts.append(text)
        yield texts


def markdown_table(table: Table) -> str:
    titles = [f"{c.group} ({c.title})" if c.group else c.title for c in table.columns]
    rules = ["---:" if c.numeric else "---" for c in table.columns]
    lines = ["| " + " | ".join(titles) + " |", "|" + "|".join(rules) + "|"]
    lines += ["| " + " | ".join(cells) + " |" for cells in _markdown_grid(table)]
    return "\n".join(lines)


def markdown_block(block: Block) -> str:
    match block:
        case Paragraph(text, _):
            return markdown_text(text)
        case Heading(text):
            return f"**{markdown_text(text)}**"
        case Bullets(items):
            return "\n".join(f"- {markdown_text(item)}" for item in items)
        case Figure(image, caption):
            shown = _markdown_inline(image)
            return shown if caption is None else f"{shown}\n\n_{markdown_text(caption)}_"
        case Table():
            return markdown_table(block)
    raise TypeError(f"not a block of a report: {block!r}")


def markdown_section(section: Section) -> str:
    """The section's body in Markdown (its heading is the page's)."""
    return _section(section, MARKDOWN)


# HTML ----------------------------------------------------------------------------------------


def html_text(text: Text) -> str:
    return "".join(_html_inline(piece) for piece in inlines(text))


def _html_inline(piece: Inline) -> str:
    match piece:
        case str():
            return escape(piece)
        case Code(text):
            return f"<code>{escape(text)}</code>"
        case Strong(text):
            return f"<b>{html_text(text)}</b>"
        case Emphasis(text):
            return f"<i>{html_text(text)}</i>"
        case Span(text, css):
            return f"<span{_css(css)}>{escape(text)}</span>"
        case Marginal(text, css):
            return f"<sup{_css(css)}>{escape(text)}</sup>"
        case Image(asset, alt, css):
            return f'<img class="{escape(css)}" src="{asset.uri}" alt="{escape(alt)}">'
        case Absent(text):
            return f"<span class='missing'>{escape(text)}</span>"
        case Break():
            return "<br>"
    raise TypeError(f"not an inline piece of a report: {piece!r}")


def _html_cell(cell: Cell, tag: str) -> str:
    attributes = _css(cell.css)
    if cell.span > 1:
        attributes += f" colspan='{cell.span}'"
    if cell.rows > 1:
        attributes += f" rowspan='{cell.rows}'"
    if cell.hint:
        attributes += f" title='{escape(cell.hint)}'"
    return f"<{tag}{attributes}>{html_text(cell.text)}</{tag}>"


def _html_head(table: Table) -> str:
    columns = table.columns
    if not any(c.group for c in columns):
        return (
            "<tr>" + "".join(f"<th{_css(c.css)}>{escape(c.title)}</th>" for c in columns) + "</tr>"
        )
    top, below = [], []
    position = 0
    while position < len(columns):
        column = columns[position]
        if column.group is None:
            top.append(f"<th rowspan='2'{_css(column.css)}>{escape(column.title)}</th>")
            position += 1
            continue
        width = 1
        while position + width < len(columns) and columns[position + width].group == column.group:
            width += 1
        top.append(f"<th colspan='{width}' class='group'>{escape(column.group)}</th>")
        below += [
            f"<th{_css(c.css)}>{escape(c.title)}</th>" for c in columns[position : position + width]
        ]
        position += width
    return f"<tr>{''.join(top)}</tr><tr>{''.join(below)}</tr>"


def html_table(table: Table) -> str:
    body = "".join(
        f"<tr{_css(row.css)}>"
        + "".join(_html_cell(cell, "th" if cell.header else "td") for cell in row.cells)
        + "</tr>"
        for row in table.rows
    )
    return (
        f"<table{_css(table.css)}><thead>{_html_head(table)}</thead><tbody>{body}</tbody></table>"
    )


def html_block(block: Block) -> str:
    match block:
        case Paragraph(text, role):
            return f"<p{_css(None if role == 'plain' else role)}>{html_text(text)}</p>"
        case Heading(text):
            return f"<h3>{html_text(text)}</h3>"
        case Bullets(items):
            return (
                "<ul class='facts'>" + "".join(f"<li>{html_text(i)}</li>" for i in items) + "</ul>"
            )
        case Figure(image, caption):
            shown = _html_inline(image)
            if caption is not None:
                shown += f"<figcaption>{html_text(caption)}</figcaption>"
            return f"<figure>{shown}</figure>"
        case Table():
            return html_table(block)
    raise TypeError(f"not a block of a report: {block!r}")


def html_section(section: Section) -> str:
    """The section's body in HTML (its heading is the page's)."""
    return _section(section, HTML)


@dataclass(frozen=True)
class Rendering:
    """How one format writes text, a block, an omitted section's reason, and what stands
    between two blocks."""

    text: Callable[[Text], str]
    block: Callable[[Block], str]
    omitted: str  # a format string of the reason
    between: str


MARKDOWN = Rendering(markdown_text, markdown_block, "_Omitted: {}._", "\n\n")
HTML = Rendering(html_text, html_block, "<p class='omitted'>Omitted: {}.</p>", "")


def _section(section: Section, rendering: Rendering) -> str:
    if section.omitted is not None:
        return rendering.omitted.format(rendering.text(prose(section.omitted)))
    return rendering.between.join(rendering.block(block) for block in section.blocks)
