"""Errors raised for problems in the user's input.

Every input problem becomes one `InputError` that names where it is (file, line, column,
the Python parameter of the function called, field path) and what was expected; the command
line prints it without a traceback, naming its own flag where the error names a parameter.

Examples
--------
>>> str(InputError("expected a number", file="kruk.yaml", line=12, field="mass_kg"))
"kruk.yaml:12, field 'mass_kg': expected a number"
>>> raise InputError("no such column", file="bench.csv", column="thrust_N")
Traceback (most recent call last):
    ...
rotortune.core.errors.InputError: bench.csv, column 'thrust_N': no such column
>>> str(InputError("unknown loop 'roll2'", parameter="loops"))
"parameter 'loops': unknown loop 'roll2'"
"""
from __future__ import annotations

from pathlib import Path


class InputError(ValueError):
    """A problem with a file or value the user gave.

    Parameters
    ----------
    message : str
        What is wrong and what was expected.
    file : str or Path, optional
        The file the problem is in.
    line : int, optional
        1-based line number in that file.
    column : str, optional
        Column name (tables) the problem is in.
    field : str, optional
        Dotted field path (YAML/JSON documents), e.g. ``units[2].position_m``; with
        `parameter`, the path inside that argument (``roll.rate.p`` of an override).
    parameter : str, optional
        The Python parameter, of the public function called, whose argument is at fault,
        e.g. ``axis``. The command line names its flag instead (``--axis``): a library
        error never names a flag.
    """

    def __init__(
        self,
        message: str,
        *,
        file: str | Path | None = None,
        line: int | None = None,
        column: str | None = None,
        field: str | None = None,
        parameter: str | None = None,
    ) -> None:
        self.message = message
        self.file = None if file is None else str(file)
        self.line = line
        self.column = column
        self.field = field
        self.parameter = parameter
        super().__init__(str(self))

    def __str__(self) -> str:
        where = []
        if self.file is not None:
            where.append(self.file if self.line is None else f"{self.file}:{self.line}")
        elif self.line is not None:
            where.append(f"line {self.line}")
        if self.column is not None:
            where.append(f"column '{self.column}'")
        if self.parameter is not None:
            where.append(f"parameter '{self.parameter}'")
        if self.field is not None:
            where.append(f"field '{self.field}'")
        return (", ".join(where) + ": " if where else "") + self.message
