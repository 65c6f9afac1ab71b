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
    except UnicodeDecodeError:
        text = raw.decode("latin-1")
        notes.append("not UTF-8: decoded as Latin-1")
    if "\r" in text and "\n" not in text:
        notes.append("CR-only line endings")
    return text.replace("\r\n", "\n").replace("\r", "\n")


def split_table(path: Path, text: str, delimiter: str | None, notes: list[str]):
    """(header line, header fields or None when headerless, data rows as (line, fields),
    delimiter); the delimiter is detected when None (``;``, tab, ``,`` or whitespace)."""
    lines = [(i + 1, ln) for i, ln in enumerate(text.split("\n"))]
    body = [(n, ln) for n, ln in lines if ln.strip() and not ln.lstrip().startswith("#")]
    if not body:
        raise InputError("no table rows, only comments or blank lines", file=path)
    first = body[0][1]
    if delimiter is None:
        # tabs separate only when every line has them and no runs of spaces do (a table
        # aligned with a mix of tabs and spaces is a whitespace table)
        sample = [ln for _, ln in body[:20]]
        tabbed = all("\t" in ln for ln in sample) and not any(
            re.search(r"\S {2,}\S", ln) for ln in sample)
        if ";" in first:
            delimiter = ";"
        elif tabbed:
            delimiter = "\t"
        elif "," in first:
            delimiter = ","
        else:
            delimiter = " "
    if delimiter == " ":
        split = [(n, ln.split()) for n, ln in body]
    else:
        reader = csv.reader(io.StringIO("\n".join(ln for _, ln in body)), delimiter=delimiter)
        split = [(n, fields) for (n, _), fields in zip(body, reader)]
    if delimiter != ",":
        notes.append(f"separator {'whitespace' if delimiter == ' ' else repr(delimiter)}")
    header_line, header = split[0]
    while header and header[-1].strip() == "":
        header = header[:-1]  # trailing separator
    if len(header) < 2:
        raise InputError("not a table: the first row has fewer than two columns", file=path,
                         line=header_line)
    if all(is_number(h) for h in header):
        return header_line, None, split, delimiter  # headerless: map columns by index
    return header_line, [h.strip() for h in header], split[1:], delimiter


def is_number(s: str) -> bool:
    try:
        float(s.replace(",", "."))
        return True
    except ValueError:
        return False
