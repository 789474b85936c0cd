"""The report's document model: what a section is made of, written once and rendered twice
(`inon.report.render`: Markdown for report.md, HTML for report.html).

A section is a `Section(anchor, title, blocks)`. Its blocks are `Paragraph`, `Heading` (a
heading inside the section), `Bullets`, `Table` (of `Column`s and `Row`s of `Cell`s) and
`Figure`; their text is a string or a sequence of inline pieces: plain strings, `Code` (a
command, a file or a value, as `inon reproduce`), `Strong`, `Emphasis`, `Span` (text the HTML
page styles, as a chip or a standard deviation), `Marginal` (a remark the HTML page sets
beside a value, as a superscript; Markdown tables cannot set it apart and leave it out),
`Image`, `Absent` (something a cell cannot show, saying why: "no photo") and `Break`. A
section whose input is missing is `Section.missing(anchor, title, reason)`; both renderings
then say "Omitted: reason" (the reason's `backticks` become `Code`, see `prose`).

How to add a section: write a function `(ReportContext) -> Section` in
`inon.report.sections` (or a module of your own) that reads its inputs from the context
(`ctx.results.get(name)`, `ctx.results.other`, `ctx.trials()`, `ctx.objects()`), returns
`Section.missing(...)` naming the command that would produce a missing input, adds each
figure with `ctx.add_asset(name, png)` and puts it in a `Figure`, and builds everything else
from the blocks below, never from Markdown or HTML strings; then list the function in
`SECTIONS` (and, when it reads a results file that is not an experiment, its name in
`OWN_SECTIONS`, so "Other results" does not list it again). Both renderings come from the one
document, so they say the same thing; a look the HTML page needs is a `css` class of a block,
cell or `Span` (styled in `inon.report.page.CSS`).
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

from inon.report.media import data_uri


@dataclass(frozen=True)
class Asset:
    """An image of the report: written under results/figures/, inlined in the HTML."""

    path: str  # relative to the results folder
    data: bytes
    mime: str

    @property
    def uri(self) -> str:
        return data_uri(self.data, self.mime)


# Inline pieces -------------------------------------------------------------------------------


@dataclass(frozen=True)
class Code:
    """A command, file name or value, set in monospace."""

    text: str


@dataclass(frozen=True)
class Strong:
    text: Text


@dataclass(frozen=True)
class Emphasis:
    text: Text


@dataclass(frozen=True)
class Span:
    """Text the HTML page styles with a class (a chip, a standard deviation); plain in
    Markdown."""

    text: str
    css: str


@dataclass(frozen=True)
class Marginal:
    """A remark the HTML page sets beside a value (a superscript, as a cell's difference to
    the paper's figure); Markdown leaves it out, as its tables cannot set it apart."""

    text: str
    css: str


@dataclass(frozen=True)
class Image:
    """An image inside text or a table cell (a figure of its own is a `Figure`)."""

    asset: Asset
    alt: str
    css: str = "figure"


@dataclass(frozen=True)
class Absent:
    """Something that cannot be shown here, in words saying why ("no photo")."""

    text: str


@dataclass(frozen=True)
class Break:
    """A line break inside a paragraph or cell (a space in Markdown)."""


Inline = str | Code | Strong | Emphasis | Span | Marginal | Image | Absent | Break
Text = Inline | Sequence[Inline]

_BACKTICKED = re.compile(r"`([^`]+)`")


def prose(text: str) -> tuple[Inline, ...]:
    """A sentence whose `backticked` parts are `Code` (for messages written as text)."""
    parts: list[Inline] = []
    for number, piece in enumerate(_BACKTICKED.split(text)):
        if piece:
            parts.append(Code(piece) if number % 2 else piece)
    return tuple(parts)


def inlines(text: Text) -> tuple[Inline, ...]:
    """A text as its sequence of inline pieces."""
    if isinstance(text, str | Code | Strong | Emphasis | Span | Marginal | Image | Absent | Break):
        return (text,)
    return tuple(text)


# Blocks --------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Paragraph:
    """A paragraph; `role` "note" is a side remark, "summary" the finding a section leads with
    (the HTML page sets both apart)."""

    text: Text
    role: Literal["plain", "note", "summary"] = "plain"


@dataclass(frozen=True)
class Heading:
    """A heading inside a section (the section's own title is the renderer's)."""

    text: Text


@dataclass(frozen=True)
class Bullets:
    items: tuple[Text, ...]


@dataclass(frozen=True)
class Figure:
    image: Image
    caption: Text | None = None


@dataclass(frozen=True)
class Column:
    """A table column. Columns with the same `group` stand under one heading (HTML: a
    heading row above theirs; Markdown: "group (title)")."""

    title: str
    group: str | None = None
    numeric: bool = False
    css: str | None = None


@dataclass(frozen=True)
class Cell:
    """A table cell: `span` columns wide, `rows` rows high (the rows below it then have no
    cell in its column; Markdown repeats it there), `header` for a row's heading, `hint` a
    tooltip in the HTML page."""

    text: Text
    css: str | None = None
    hint: str | None = None
    span: int = 1
    rows: int = 1
    header: bool = False


@dataclass(frozen=True)
class Row:
    cells: tuple[Cell, ...]
    css: str | None = None


@dataclass(frozen=True)
class Table:
    columns: tuple[Column, ...]
    rows: tuple[Row, ...]
    css: str = "plain"

    @classmethod
    def simple(
        cls, header: Sequence[str], rows: Sequence[Sequence[Text]], css: str = "plain"
    ) -> Table:
        """A table of plain columns and cells."""
        return cls(
            tuple(Column(title) for title in header),
            tuple(Row(tuple(Cell(text) for text in row)) for row in rows),
            css,
        )


Block = Paragraph | Heading | Bullets | Figure | Table


@dataclass(frozen=True)
class Section:
    """One part of the report; `omitted` says why it is absent (it then has no blocks)."""

    anchor: str
    title: str
    blocks: tuple[Block, ...] = ()
    omitted: str | None = None

    @classmethod
    def missing(cls, anchor: str, title: str, reason: str) -> Section:
        return cls(anchor, title, omitted=reason)
