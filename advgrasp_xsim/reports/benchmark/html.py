"""Render a Document as one self-contained HTML page: inline CSS, figures as base64 PNG data URIs, no script,
no external resource, so the page opens anywhere without a network."""

from __future__ import annotations

import base64
import re
from html import escape

from advgrasp_xsim.reports.benchmark.document import (Answer, Block, Details, Document, Figure, ListBlock,
                                                      Paragraph, Section, Table)

#: Cells that read as numbers ('12.40', '>50.00', '+0.20', '±0.40', '2/3 (67 %)', '—') are right-aligned.
NUMERIC = re.compile(r"^([<>]?[-+±]?\d[\d.,]*(\*| \(\d+\)|\*? \(\d+\)|/\d+ \(\d+ %\))?|—)$")
CSS = """
body{font-family:system-ui,-apple-system,Segoe UI,Roboto,Helvetica,Arial,sans-serif;margin:.8em auto;
max-width:1220px;padding:0 1em;color:#222;line-height:1.4}
h1{font-size:1.5em;margin:.2em 0}h2{font-size:1.3em;border-bottom:1px solid #ccc;padding-bottom:.2em;margin-top:2em}
.status{margin:.2em 0 .4em;color:#444}
.answer{display:flex;gap:1.2em;align-items:center;border-bottom:1px solid #eee;padding:.3em 0}
.answer figure{margin:0;flex:0 1 auto;max-width:68%}.answer .say{flex:1 1 22em}
.answer h3{margin:.1em 0 .3em;font-size:1.1em}.answer p{margin:.2em 0}
table{border-collapse:collapse;margin:.6em 0;font-size:.85em;max-width:100%}
th,td{border:1px solid #ccc;padding:.2em .45em;text-align:left}th{white-space:nowrap}
td.n{text-align:right;white-space:nowrap}
th{background:#f2f2f2}th[colspan]{border-left:2px solid #999}
caption{caption-side:top;text-align:left;font-weight:600;padding:.3em 0}
.note{font-size:.75em;color:#555;max-width:1100px;margin:.1em 0 1em}
.scroll{overflow-x:auto}
figure{margin:1em 0}figure img{max-width:100%;height:auto}figcaption{font-size:.8em;color:#444}
details{border:1px solid #ddd;border-radius:4px;padding:.3em .7em;margin:.4em 0}
summary{cursor:pointer;font-weight:600}
.missing{background:#fff6e0;border-left:4px solid #e0a000;padding:.4em .8em}
nav ul{columns:2}
"""


def table_html(t: Table) -> str:
    parts = ['<div class="scroll"><table>', f"<caption>{escape(t.caption)}</caption><thead>"]
    if t.group_header:
        parts.append("<tr>" + "".join(f'<th colspan="{span}">{escape(label)}</th>' for label, span in t.group_header)
                     + "</tr>")
    parts.append("<tr>" + "".join(f"<th>{escape(h)}</th>" for h in t.header) + "</tr></thead><tbody>")
    for row in t.rows:
        cells = []
        for c in row:
            cls = ' class="n"' if NUMERIC.match(c.text) else ""
            body = f"<b>{escape(c.text)}</b>" if c.bold and c.text else escape(c.text)
            cells.append(f"<td{cls}>{body}</td>")
        parts.append("<tr>" + "".join(cells) + "</tr>")
    parts.append("</tbody></table></div>")
    if t.note:
        parts.append(f'<p class="note">{escape(t.note)}</p>')
    return "".join(parts)


def figure_html(f: Figure) -> str:
    data = base64.b64encode(f.png.read_bytes()).decode("ascii")
    return (f'<figure><img alt="{escape(f.caption)}" src="data:image/png;base64,{data}">'
            f"<figcaption>{escape(f.caption)}</figcaption></figure>")


def answer_html(a: Answer) -> str:
    fig = figure_html(a.figure) if a.figure is not None else ""
    more = f' <a href="#{escape(a.more)}">The tables behind it.</a>' if a.more else ""
    ident = ' id="headline"' if a.headline else ""
    return (f'<div class="answer"{ident}>{fig}<div class="say"><h3>{escape(a.question)}</h3>'
            f"<p>{escape(a.answer)}{more}</p></div></div>")


def blocks_html(blocks: list[Block]) -> list[str]:
    out: list[str] = []
    for b in blocks:
        if isinstance(b, Answer):
            out.append(answer_html(b))
        elif isinstance(b, Paragraph):
            out.append(f"<p>{escape(b.text)}</p>")
        elif isinstance(b, ListBlock):
            out.append("<ul>" + "".join(f"<li>{escape(x)}</li>" for x in b.items) + "</ul>")
        elif isinstance(b, Table):
            if not b.hidden:
                out.append(table_html(b))
        elif isinstance(b, Figure):
            out.append(figure_html(b))
        elif isinstance(b, Details):
            out.append(f"<details><summary>{escape(b.title)}</summary>" + "".join(blocks_html(b.blocks))
                       + "</details>")
    return out


def section_html(s: Section, level: int = 2) -> str:
    body = "".join(blocks_html(s.blocks)) + "".join(section_html(x, level + 1) for x in s.subsections)
    return f'<section id="{escape(s.anchor)}"><h{level}>{escape(s.title)}</h{level}>{body}</section>'


def render_html(doc: Document, missing_class: bool = True) -> str:
    nav = "<nav><ul>" + "".join(f'<li><a href="#{escape(s.anchor)}">{escape(s.title)}</a></li>'
                                for s in doc.sections) + "</ul></nav>"
    first, rest = doc.intro[:1], doc.intro[1:]
    intro = "".join(f'<p class="status">{escape(b.text)}</p>' if isinstance(b, Paragraph) else "".join(
        blocks_html([b])) for b in first) + "".join(blocks_html(rest))
    return ("<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">"
            f"<title>{escape(doc.title)}</title><style>{CSS}</style></head><body>"
            f"<h1>{escape(doc.title)}</h1>{intro}{nav}"
            + "".join(section_html(s) for s in doc.sections) + "</body></html>\n")
