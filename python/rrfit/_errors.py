"""The exceptions rrfit raises. Every error of rrfit is an :class:`RrfitError`."""

from __future__ import annotations

import re
from typing import Optional

__all__ = ["RrfitError", "DataError", "InputError", "GpuError"]

#: The source name of data made from arrays (its rows are counted from 0).
ARRAYS = "<arrays>"


class RrfitError(Exception):
    """An error of rrfit: a fit or command that could not run."""


class InputError(RrfitError, ValueError):
    """An argument or option that is not valid (the CLI's exit code 2)."""


class GpuError(RrfitError, RuntimeError):
    """The GPU asked for (``backend="gpu"``) could not be opened or was lost."""


class DataError(RrfitError, ValueError):
    """Data that are not valid, or a scene that is not in the data.

    Attributes:
        file: the file (``"<arrays>"`` for data made from arrays).
        line: the 1-based line of the file, or ``None`` when the error is not at one line.
        row: for data made from arrays, the row, counted from 0 (else ``None``).
        column: the column at fault, or ``None``.
        message: what is wrong and what would be right.
    """

    def __init__(
        self,
        text: str,
        file: str,
        message: str,
        line: Optional[int] = None,
        column: Optional[str] = None,
    ) -> None:
        self.file = file
        self.line = line
        self.column = column
        self.row: Optional[int] = None
        if file == ARRAYS and line is not None:
            # The arrays were checked as the lines of a file whose header is line 1.
            self.row = line - 2
            message = re.sub(r"\b(lines?) (\d+)(?: and (\d+))?", _row_words, message)
            where = f"row {self.row}" + (f", column '{column}'" if column else "")
            text = f"{where}: {message}"
        self.message = message
        super().__init__(text)


def _row_words(m: "re.Match[str]") -> str:
    """'line 5' as 'row 3', 'lines 3 and 5' as 'rows 1 and 3'."""
    word = "rows" if m.group(1) == "lines" else "row"
    text = f"{word} {int(m.group(2)) - 2}"
    if m.group(3):
        text += f" and {int(m.group(3)) - 2}"
    return text
