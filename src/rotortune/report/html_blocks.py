"""Summaries in the HTML report: a `Section` as escaped HTML (paragraphs, tables, notes).

The same sections `rotortune.report.terminal` prints; `rotortune.report.html` places them in
the page between the figures. Every piece of text is HTML-escaped here.

Examples
--------
>>> from rotortune.report.summary import Column, Line, Section, Table, mark
>>> print(section_html(Section("roll", [Line("ok: ", mark(False)),
...                                     Table(["loop", Column("GM", numeric=True)],
...                                           [["<in>", "6.1"]])]), level=3))
<h3>roll</h3>
<p>ok: <span class="bad">NO</span></p>
<table><tr><th>loop</th><th>GM</th></tr><tr><td>&lt;in&gt;</td><td class=num>6.1</td></tr></table>
"""
from __future__ import annotations

from html import escape

from rotortune.report.summary import Line, Notes, Section, Table

_TAGS: dict[str | None, tuple[str, str]] = {
    "strong": ("<b>", "</b>"), "code": ("<code>", "</code>"),
    "ok": ('<span class="ok">', "</span>"), "bad": ('<span class="bad">', "</span>"),
    "warn": ('<span class="warn">', "</span>")}


def line_html(value: Line) -> str:
    """A `Line` as escaped HTML with its styles."""
    out = []
    for s in value.spans:
        start, end = _TAGS.get(s.style, ("", ""))
        out.append(f"{start}{escape(s.text)}{end}")
    return "".join(out)


def table_html(t: Table, level: int = 4) -> str:
    """A `Table` (its title as a heading of `level`)."""
    head = "".join(f"<th>{escape(c.name)}</th>" for c in t.columns)
    body = "".join("<tr>" + "".join(
        f'<td{" class=num" if col.numeric else ""}>{line_html(cell)}</td>'
        for col, cell in zip(t.columns, r)) + "</tr>" for r in t.rows)
    title = f"<h{level}>{escape(t.title)}</h{level}>" if t.title else ""
    return f"{title}<table><tr>{head}</tr>{body}</table>"


def notes_html(n: Notes) -> str:
    """Flagged notes as highlighted paragraphs; a list as bullets (folded when asked)."""
    if n.kind in ("note", "warning"):
        prefix = "warning: " if n.kind == "warning" else ""
        return "\n".join(f'<p class="note">{escape(prefix + str(x))}</p>' for x in n.items)
    items = "<ul>" + "".join(f"<li>{escape(str(x))}</li>" for x in n.items) + "</ul>"
    if n.folded:
        return f"<details><summary>{escape(n.title or 'notes')}</summary>{items}</details>"
    return (f"<p>{escape(n.title)}:</p>" if n.title else "") + items


def blocks_html(section: Section, level: int = 3) -> str:
    """The blocks of `section` without its title; table titles are headings of `level`."""
    parts = []
    for b in section.blocks:
        if isinstance(b, Table):
            parts.append(table_html(b, level))
        elif isinstance(b, Notes):
            parts.append(notes_html(b))
        else:
            parts.append(f"<p>{line_html(b)}</p>")
    return "\n".join(parts)


def section_html(section: Section, level: int = 3) -> str:
    """`section` under a heading of `level` (its tables' titles one level below)."""
    return (f"<h{level}>{escape(section.title)}</h{level}>\n"
            + blocks_html(section, level + 1))


__all__ = ["blocks_html", "line_html", "notes_html", "section_html", "table_html"]
