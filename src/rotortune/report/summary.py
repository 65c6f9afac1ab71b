"""What a summary says, apart from how it is drawn: sections of text lines, tables and notes.

Builders turn a command's JSON-able dict into a `Section`; `terminal` and `html_blocks` draw
it, so the terminal and the HTML report show the same numbers, formatted once, here.

Examples
--------
>>> s = Section("margins", [Line("loop ", mark(True, "ok")),
...                         Table([Column("loop"), Column("GM dB", numeric=True)],
...                               [["roll inner", num(12.34, ".1f")]])])
>>> s.blocks[0].plain(), s.blocks[1].rows[0][1].plain()
('loop ok', '12.3')
"""
from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field


@dataclass(frozen=True)
class Span:
    """A piece of text with a style: None, ``"strong"``, ``"code"``, ``"ok"`` or ``"bad"``
    (a pass/fail mark: green, or bold red), or ``"warn"`` (neither: not checked, or worth a
    look; yellow)."""

    text: str
    style: str | None = None


def strong(text: object) -> Span:
    """Text to stand out (a name)."""
    return Span(str(text), "strong")


def code(text: object) -> Span:
    """A file name or a command."""
    return Span(str(text), "code")


def mark(ok: bool, yes: str = "yes", no: str = "NO") -> Span:
    """A pass/fail mark: `yes` when `ok`, else `no`, styled so either stands out."""
    return Span(yes if ok else no, "ok" if ok else "bad")


def check_mark(ok: bool | None, yes: str = "yes", no: str = "NO",
               unknown: str = "not checked") -> Span:
    """A check's result: `mark` for True or False, and `unknown` (never a pass) for None."""
    return Span(unknown, "warn") if ok is None else mark(ok, yes, no)


def warn(text: object) -> Span:
    """Text to look at: not a failure, not a pass."""
    return Span(str(text), "warn")


class Line:
    """One line of text, made of strings and `Span` pieces.

    Parameters
    ----------
    *parts : str or Span
    """

    def __init__(self, *parts: str | Span):
        self.spans = tuple(p if isinstance(p, Span) else Span(str(p)) for p in parts if p != "")

    def plain(self) -> str:
        """The text without styles."""
        return "".join(s.text for s in self.spans)

    def __repr__(self) -> str:
        return f"Line({self.plain()!r})"


def line(value: str | Span | Line) -> Line:
    """`value` as a `Line` (a table cell or a text line)."""
    return value if isinstance(value, Line) else Line(value)


@dataclass(frozen=True)
class Column:
    """A table column; numbers are right-aligned."""

    name: str
    numeric: bool = False


class Table:
    """Rows of cells (str, `Span` or `Line`) under named columns, with an optional title."""

    def __init__(self, columns: Sequence[Column | str], rows: Sequence[Sequence],
                 title: str | None = None):
        self.columns = [c if isinstance(c, Column) else Column(c) for c in columns]
        self.rows = [[line(c) for c in r] for r in rows]
        self.title = title

    def __repr__(self) -> str:
        return f"Table({self.title!r}, {len(self.rows)} rows)"


@dataclass
class Notes:
    """Notes, assumptions or warnings, one item a line.

    ``kind`` says how they read: ``"list"`` (bullets under `title`, folded away in the
    HTML when `folded`), ``"note"`` or ``"warning"`` (each item flagged as such).
    """

    items: list
    kind: str = "list"
    title: str | None = None
    folded: bool = False


Block = Line | Table | Notes


@dataclass
class Section:
    """A titled part of a summary: lines, tables and notes, in order."""

    title: str
    blocks: list = field(default_factory=list)

    def add(self, *blocks: Block | None) -> Section:
        """Append blocks (None and empty notes are skipped); returns the section."""
        self.blocks += [b for b in blocks if b is not None
                        and not (isinstance(b, Notes) and not b.items)]
        return self


# ------------------------------------------------------------------------ number formats
def num(value, spec: str = ".4g", none: str = "-") -> str:
    """A number as the summaries show it: `spec` formatted, `none` for a missing value,
    yes/no for a flag, any other value as its text."""
    if value is None:
        return none
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, (int, float)):
        return format(value, spec)
    return str(value)


def quantity(value, unit: str, spec: str = ".4g") -> str:
    """A number with its unit (``"0.123 N"``), or ``"-"`` when missing."""
    return "-" if value is None else f"{format(value, spec)} {unit}"


def ise_unit(axis: str) -> str:
    """Unit of the integral of squared error on `axis`: altitude in m, angles in rad."""
    return "m²·s" if axis == "vertical" else "rad²·s"


def stability(stable: bool, status: str | None = None) -> Span:
    """A simulation's verdict as a mark: stable, or what failed (diverged when no `status`
    says otherwise: oscillating, not tracking; `rotortune.sim.verdict`)."""
    failed = "UNSTABLE: diverged, stopped early" if status in (None, "diverged") else \
        f"UNSTABLE: {status}"
    return mark(stable, "stable", failed)


__all__ = ["Block", "Column", "Line", "Notes", "Section", "Span", "Table", "check_mark", "code",
           "ise_unit", "line", "mark", "num", "quantity", "stability", "strong", "warn"]
