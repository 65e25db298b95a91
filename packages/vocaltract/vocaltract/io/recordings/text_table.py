"""Numbers from the rows of a delimited text file, every failure naming file, sample and field.

Shared by the text readers (``.tsv`` EMA, XRMB ``.txy``, point tables, palate traces). A
cell that is empty, ``nan``, ``NaN``, ``NA`` or ``-`` is missing (NaN), as is a value equal
to the map's ``missing_code``; anything else that is not a number is an error.
"""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np

from vocaltract.errors import RecordingError

MISSING_TEXT = frozenset({"", "nan", "na", "-", "null"})
"""Cells (lower case, stripped) that mean "no value"."""


def read_text(path: str | Path) -> str:
    """The file's text; :class:`RecordingError` if it cannot be read or is not text."""
    try:
        return Path(path).read_text()
    except (OSError, UnicodeDecodeError) as exc:
        raise RecordingError(path, f"cannot read the file: {exc}") from exc


def split_rows(text: str, delimiter: str | None = None) -> list[list[str]]:
    """Non-blank lines split at ``delimiter`` (``None``: any whitespace; a tab or a comma:
    CSV quoting rules), cells stripped."""
    lines = [line for line in text.splitlines() if line.strip()]
    if delimiter is None:
        return [line.split() for line in lines]
    return [[c.strip() for c in row] for row in csv.reader(lines, delimiter=delimiter)]


def sniff_delimiter(header: str) -> str:
    """Tab if the header line has one, else comma."""
    return "\t" if "\t" in header else ","


def numeric_block(path, rows: list[list[str]], fields: list[str], first_row: int = 0,
                  missing_code: float | None = None, columns: list[int] | None = None
                  ) -> np.ndarray:
    """(N, len(columns)) floats of the ``columns`` (default: all) of ``rows``, NaN where
    missing.

    A row with fewer cells than ``fields`` (a truncated file) or more, or a cell of
    ``columns`` that is not a number, raises :class:`RecordingError` naming the sample
    (0-based data row, counted from ``first_row``) and the field.
    """
    columns = list(range(len(fields))) if columns is None else list(columns)
    out = np.empty((len(rows), len(columns)))
    for i, row in enumerate(rows):
        if len(row) != len(fields):
            where = fields[len(row)] if len(row) < len(fields) else f"{len(row)} (extra)"
            raise RecordingError(path, f"expected {len(fields)} fields, got {len(row)} "
                                 f"(truncated or malformed row)", first_row + i, where)
        for j, cell in enumerate(row[c] for c in columns):
            if cell.lower() in MISSING_TEXT:
                out[i, j] = np.nan
                continue
            try:
                out[i, j] = float(cell)
            except ValueError:
                raise RecordingError(path, f"not a number: {cell!r}", first_row + i,
                                     fields[columns[j]]) from None
    if missing_code is not None:
        out[np.isclose(out, missing_code, rtol=0.0, atol=1e-6 * max(1.0, abs(missing_code)))] \
            = np.nan
    return out


def check_times(path, times: np.ndarray, field: str = "time") -> None:
    """Times finite and strictly increasing, else :class:`RecordingError` at the sample."""
    bad = np.flatnonzero(~np.isfinite(times))
    if bad.size:
        raise RecordingError(path, "missing time", int(bad[0]), field)
    back = np.flatnonzero(np.diff(times) <= 0)
    if back.size:
        raise RecordingError(path, f"time {times[back[0] + 1]!r} does not increase "
                             f"(previous {times[back[0]]!r})", int(back[0]) + 1, field)
