"""Text tables as files carry them: decoding, line endings, separators, header and rows.

Shared by the bench-file reader and the log-table reader, which then read their own columns.

Examples
--------
>>> from pathlib import Path
>>> notes = []
>>> text = "# bench run\\nthrottle;thrust_N\\n0,5;3,1\\n1,0;9,8\\n"
>>> split_table(Path("run.csv"), text, None, notes)
(2, ['throttle', 'thrust_N'], [(3, ['0,5', '3,1']), (4, ['1,0', '9,8'])], ';')
>>> notes
["separator ';'"]
>>> split_table(Path("run.csv"), "throttle\\n0.5\\n", None, [])
Traceback (most recent call last):
    ...
rotortune.core.errors.InputError: run.csv:1: not a table: the first row has fewer than two columns
"""
from __future__ import annotations

import csv
import io
import re
from pathlib import Path

from rotortune.core.errors import InputError


def decode_table(path: Path, notes: list[str], what: str = "a text table") -> str:
    """The text of a table file, LF line endings; encoding, BOM and CR-only endings noted.

    Raises InputError for a missing, empty or binary file.
    """
    try:
        raw = path.read_bytes()
    except FileNotFoundError:
        raise InputError("file not found", file=path) from None
    except IsADirectoryError:
        raise InputError(f"is a folder, expected {what}", file=path) from None
    if not raw.strip():
        raise InputError(f"file is empty, expected {what} with a header row", file=path)
    if b"\x00" in raw[:4096]:
        raise InputError("binary file, expected a text table (CSV)", file=path)
    if raw.startswith(b"\xef\xbb\xbf"):
        raw = raw[3:]
        notes.append("UTF-8 with byte-order mark")
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        bad = _byte_at(raw, exc.start)
        try:
            # Windows-1252 is Latin-1 with symbols where Latin-1 has invisible C1 controls
            # (0x89 the per-mille sign, 0x80 the euro); a bench PC writes it
            text = raw.decode("cp1252")
            notes.append(f"not UTF-8 ({bad}): decoded as Windows-1252")
        except UnicodeDecodeError:
            text = raw.decode("latin-1")
            notes.append(f"not UTF-8 ({bad}) nor Windows-1252: decoded as Latin-1; control "
                         "characters in headers are shown as \\x escapes")
    if "\r" in text and "\n" not in text:
        notes.append("CR-only line endings")
    return text.replace("\r\n", "\n").replace("\r", "\n")


def split_table(path: Path, text: str, delimiter: str | None, notes: list[str], *,
                min_columns: int = 2):
    """(header line, header fields or None when headerless, data rows as (line, fields),
    delimiter); the delimiter is detected when None (``;``, tab, ``,`` or whitespace).

    Lines a recording program writes before the table (``Time: 2024-05-01 10:22``, a title)
    are a *preamble*: skipped with a note (`_preamble`). Header fields have control
    characters shown as ``\\xNN`` escapes, so a message quoting a header is readable.
    `min_columns` is 1 for one-column recordings (a load-cell reading).
    """
    lines = [(i + 1, ln) for i, ln in enumerate(text.split("\n"))]
    body = [(n, ln) for n, ln in lines if ln.strip() and not ln.lstrip().startswith("#")]
    if not body:
        raise InputError("no table rows, only comments or blank lines", file=path)
    if delimiter is None:
        delimiter = _detect_delimiter([ln for _, ln in body[:40]])
    if delimiter == " ":
        split = [(n, ln.split()) for n, ln in body]
    else:
        reader = csv.reader(io.StringIO("\n".join(ln for _, ln in body)), delimiter=delimiter)
        split = [(n, fields) for (n, _), fields in zip(body, reader)]
    if delimiter != ",":
        notes.append(f"separator {'whitespace' if delimiter == ' ' else repr(delimiter)}")
    skip = _preamble(split, delimiter, min_columns)
    if skip:
        shown = "; ".join(f"line {n}: '{visible(body[k][1].strip())[:60]}'"
                          for k, (n, _) in enumerate(split[:skip][:3]))
        notes.append(f"preamble: {skip} line{'s' if skip > 1 else ''} before the table "
                     f"skipped ({shown}{'; ...' if skip > 3 else ''})")
        split = split[skip:]
    header_line, header = split[0]
    while header and header[-1].strip() == "":
        header = header[:-1]  # trailing separator
    if len(header) < min_columns:
        raise InputError("not a table: the first row has fewer than two columns", file=path,
                         line=header_line)
    if all(is_number(h) for h in header):
        return header_line, None, split, delimiter  # headerless: map columns by index
    return header_line, [visible(h.strip()) for h in header], split[1:], delimiter


def _detect_delimiter(sample: list[str]) -> str:
    """``;``, tab, ``,`` or whitespace: the first that more than half the lines carry (a
    preamble line need not), tabs only where no tabbed line aligns with runs of spaces."""
    def most(char: str) -> bool:
        return sum(char in ln for ln in sample) * 2 > len(sample)

    tabbed = [ln for ln in sample if "\t" in ln]
    if most(";"):
        return ";"
    if most("\t") and not any(re.search(r"\S {2,}\S", ln) for ln in tabbed):
        return "\t"
    if most(","):
        return ","
    return " "


# "Name: value" (a date, a serial number, a firmware version) before the table
_KEY_VALUE = re.compile(r"^\s*[^\W\d][\w .#/()-]{0,40}:\s*\S")
_MAX_PREAMBLE = 50


def _preamble(split: list[tuple[int, list[str]]], delimiter: str, min_columns: int) -> int:
    """How many leading lines are a preamble rather than the header or data.

    A leading line is preamble when it has fewer fields than `min_columns`, or fewer than
    the table's width (the most common number of fields over the first 200 lines, trailing
    empty fields not counted) and is not all numbers, or it reads ``Name: value`` while the
    line after it does not (a one-column or whitespace table, where field counts cannot
    tell). At most 50 lines, and never all of them: otherwise nothing is skipped and the
    first line is read as the header (whose errors then name it).
    """
    def width(fields: list[str]) -> int:
        n = len(fields)
        while n and not fields[n - 1].strip():
            n -= 1
        return n

    def key_value(fields: list[str]) -> bool:
        text = (delimiter if delimiter != " " else " ").join(fields)
        return bool(_KEY_VALUE.match(text)) and not all(is_number(f) for f in fields)

    widths = [width(f) for _, f in split[:200]]
    table_width = max(set(widths), key=widths.count)
    k = 0
    while k + 1 < len(split) and k < _MAX_PREAMBLE:
        here, after = split[k][1], split[k + 1][1]
        numeric = all(is_number(f) for f in here if f.strip())
        if width(here) < min_columns or (width(here) < table_width and not numeric):
            k += 1
        elif key_value(here) and not key_value(after):
            k += 1
        else:
            break
    if k >= _MAX_PREAMBLE or k + 1 >= len(split):
        return 0  # a preamble is followed by a header and rows
    return k


def visible(text: str) -> str:
    """`text` with control and other invisible characters as ``\\xNN``/``\\uNNNN``
    escapes (a header decoded from a byte Windows-1252 leaves undefined, e.g. 0x81).

    >>> visible("Throttle (\x81)"), visible("Thrust (‰)")
    ('Throttle (\\\\x81)', 'Thrust (‰)')
    """
    if text.isprintable():
        return text
    return "".join(c if c.isprintable() else c.encode("unicode_escape").decode("ascii")
                   for c in text)


def _byte_at(raw: bytes, i: int) -> str:
    """Where the first byte that is not UTF-8 is, for the note: ``byte 0x89 on line 3``."""
    line = raw.count(b"\n", 0, i) + 1
    return f"byte 0x{raw[i]:02X} on line {line}"


def is_number(s: str) -> bool:
    try:
        float(s.replace(",", "."))
        return True
    except ValueError:
        return False
