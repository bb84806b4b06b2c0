"""The report as data: sections of paragraphs, tables and figures, rendered to HTML and Markdown alike.

Builders produce these blocks from the store; the renderers (`html`, `markdown`) only lay them out, so both
outputs show the same numbers. The first screen holds the answers (a figure and a sentence per question);
tables follow, each with its units (the provenance is said once, in the appendix) and written as CSV under
tables/.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

DEFAULT_TITLE = "Cross-engine robustness report"


@dataclass(frozen=True)
class Cell:
    """One table cell: its text, and whether it is the strongest attack of its group (shown in bold)."""

    text: str
    bold: bool = False


def cell(x: object, bold: bool = False) -> Cell:
    return x if isinstance(x, Cell) else Cell("" if x is None else str(x), bold)


def cells(rows: Iterable[Iterable[object]]) -> list[list[Cell]]:
    """A table's rows of any values as cells (a Cell stays as it is; see `cell`)."""
    return [[cell(c) for c in r] for r in rows]


@dataclass
class Table:
    """A table: `name` is its CSV file stem; `csv_rows` (default: the shown rows) may hold rawer numbers."""

    name: str
    caption: str
    header: list[str]
    rows: list[list[Cell]]
    note: str = ""
    csv_header: list[str] | None = None
    csv_rows: Sequence[Sequence[object]] | None = None
    group_header: list[tuple[str, int]] | None = None  # optional spanning header: (label, columns)
    hidden: bool = False  # written as CSV only (e.g. all cards' rows in one file)
    csv: bool = True  # False: shown only (its rows are in another table's CSV)

    def __post_init__(self) -> None:
        self.rows = cells(self.rows)


@dataclass
class Figure:
    """A figure saved as figures/<name>.png (embedded in the HTML) and figures/<name>.svg."""

    name: str
    caption: str
    png: Path
    svg: Path | None = None
    min_text_px: float | None = None  # the smallest text in the PNG, px


@dataclass
class Answer:
    """A question of the first screen: its figure and the one-sentence answer beside it; `more` links the
    section with the tables behind it."""

    question: str
    answer: str
    figure: Figure | None
    more: str = ""
    headline: bool = False


@dataclass
class Paragraph:
    text: str


@dataclass
class ListBlock:
    items: list[str]


@dataclass
class Details:
    """A titled block folded in the HTML page (a robustness card); a subsection in Markdown."""

    title: str
    blocks: list[Block]


Block = Paragraph | Table | Figure | ListBlock | Details | Answer


@dataclass
class Section:
    title: str
    anchor: str
    blocks: list[Block] = field(default_factory=list)
    subsections: list[Section] = field(default_factory=list)


@dataclass
class Document:
    title: str
    intro: list[Block]
    sections: list[Section]

    def tables(self) -> list[Table]:
        out: list[Table] = [b for b in self.intro if isinstance(b, Table)]

        def blocks(bs: list[Block]) -> None:
            for b in bs:
                if isinstance(b, Table):
                    out.append(b)
                elif isinstance(b, Details):
                    blocks(b.blocks)

        def walk(s: Section) -> None:
            blocks(s.blocks)
            for sub in s.subsections:
                walk(sub)

        for s in self.sections:
            walk(s)
        return out
