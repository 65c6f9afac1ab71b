"""Summaries on the terminal: a `Section` drawn with rich (tables, coloured marks, notes).

The command line prints every human-readable summary through `print_section`; the HTML report
draws the same sections with `rotortune.report.html_blocks`.

Examples
--------
>>> from rich.console import Console
>>> from rotortune.report.summary import Line, Section, Table, mark
>>> console = Console(width=60, color_system=None)
>>> print_section(console, Section("check", [Line("margins ok: ", mark(True)),
...                                          Table(["loop", "PM deg"], [["roll", "61.0"]])]),
...               rule=False)
margins ok: yes
┏━━━━━━┳━━━━━━━━┓
┃ loop ┃ PM deg ┃
┡━━━━━━╇━━━━━━━━┩
│ roll │ 61.0   │
└──────┴────────┘
"""
from __future__ import annotations

from rich.console import Console
from rich.table import Table as RichTable
from rich.text import Text

from rotortune.report.summary import Line, Notes, Section, Table

#: rich style of each `Span` style
STYLES = {None: "", "strong": "bold", "code": "", "ok": "green", "bad": "bold red",
          "warn": "bold yellow"}


def text(value: Line) -> Text:
    """A `Line` as rich text (never parsed as markup: file names may hold brackets)."""
    t = Text()
    for s in value.spans:
        t.append(s.text, style=STYLES[s.style])
    return t


def table(t: Table) -> RichTable:
    """A `Table` as a rich table (titles and headers as plain text: units in brackets)."""
    out = RichTable(title=None if t.title is None else Text(t.title, style="italic"))
    for c in t.columns:
        out.add_column(Text(c.name, style="bold"), justify="right" if c.numeric else "left")
    for r in t.rows:
        out.add_row(*(text(c) for c in r))
    return out


def print_notes(console: Console, notes: Notes) -> None:
    """Notes one a line: flagged ``note:``/``warning:``, or as bullets under a title.

    Examples
    --------
    >>> import io
    >>> console = Console(file=io.StringIO(), width=100)
    >>> print_notes(console, Notes(["gains from the vehicle file"], kind="warning"))
    >>> print_notes(console, Notes(["bench at 25.2 V"], title="assumptions"))
    >>> print(console.file.getvalue(), end="")
    warning: gains from the vehicle file
    assumptions:
      - bench at 25.2 V
    """
    if notes.kind in ("note", "warning"):
        for n in notes.items:
            console.print(Text.assemble((f"{notes.kind}:", "yellow"), " ", str(n)),
                          soft_wrap=True)
        return
    if notes.title:
        console.print(Text(f"{notes.title}:", style="bold"))
    for n in notes.items:
        console.print(Text(f"  - {n}"), soft_wrap=True)


def print_section(console: Console, section: Section, rule: bool = True) -> None:
    """Print `section` on `console`, under a rule with its title when `rule`."""
    if rule:
        console.rule(section.title)
    for b in section.blocks:
        if isinstance(b, Table):
            console.print(table(b))
        elif isinstance(b, Notes):
            print_notes(console, b)
        else:
            console.print(text(b), soft_wrap=True)


__all__ = ["print_notes", "print_section", "table", "text"]
