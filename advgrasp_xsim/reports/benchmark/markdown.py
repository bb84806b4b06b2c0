"""Render a Document as Markdown (REPORT.md), with figures linked from figures/ beside it."""

from __future__ import annotations

from advgrasp_xsim.reports.benchmark.document import (Answer, Block, Cell, Details, Document, Figure, ListBlock,
                                                      Paragraph, Section, Table)


def _esc(text: str) -> str:
    return text.replace("|", "\\|").replace("\n", " ")


def _cell(c: Cell) -> str:
    t = _esc(c.text)
    return f"**{t}**" if c.bold and t else t


def table_md(t: Table) -> list[str]:
    header = list(t.header)
    if t.group_header:
        i = 0
        for label, span in t.group_header:
            for j in range(span):
                if label:
                    header[i + j] = f"{label} {header[i + j]}"
            i += span
    out = [f"**{_esc(t.caption)}**", ""]
    out.append("| " + " | ".join(_esc(h) for h in header) + " |")
    out.append("|" + "|".join("---" for _ in header) + "|")
    out += ["| " + " | ".join(_cell(c) for c in row) + " |" for row in t.rows]
    if not t.rows:
        out.append("| " + " | ".join("—" for _ in header) + " |")
    if t.note:
        out += ["", f"<sub>{_esc(t.note)}</sub>"]
    return out + [""]


def blocks_md(blocks: list[Block], level: int) -> list[str]:
    out: list[str] = []
    for b in blocks:
        if isinstance(b, Answer):
            more = f" ([the tables behind it](#{b.more}))" if b.more else ""
            out += [f"{'#' * (level + 2)} {b.question}", "", b.answer + more, ""]
            if b.figure is not None:
                out += blocks_md([b.figure], level)
        elif isinstance(b, Paragraph):
            out += [b.text, ""]
        elif isinstance(b, ListBlock):
            out += [f"- {x}" for x in b.items] + [""]
        elif isinstance(b, Table):
            if not b.hidden:
                out += table_md(b)
        elif isinstance(b, Figure):
            out += [f"![{_esc(b.caption)}](figures/{b.png.name})", "", f"*{_esc(b.caption)}*", ""]
        elif isinstance(b, Details):
            out += [f"{'#' * (level + 1)} {b.title}", ""] + blocks_md(b.blocks, level + 1)
    return out


def section_md(s: Section, level: int = 2) -> list[str]:
    out = [f"{'#' * level} {s.title}", ""] + blocks_md(s.blocks, level)
    for sub in s.subsections:
        out += section_md(sub, level + 1)
    return out


def render_markdown(doc: Document) -> str:
    out = [f"# {doc.title}", ""] + blocks_md(doc.intro, 1)
    out += [f"- [{s.title}](#{s.anchor})" for s in doc.sections] + [""]
    for s in doc.sections:
        out += [f'<a id="{s.anchor}"></a>', ""] + section_md(s)
    return "\n".join(out).rstrip() + "\n"
