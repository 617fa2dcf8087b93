r"""The numeric table of a CSV log, read fast: chunks of rows parsed by numpy's C parser.

:func:`read_numeric_table` reads a file whose first line is a header and whose other lines are
comma-separated numbers (an empty cell reads as NaN), in blocks of about :data:`CHUNK_BYTES`
cut at line ends, each parsed by ``np.loadtxt`` into rows of one preallocated array (K, C). The
time and memory of reading grow with the file and not with Python objects per cell: a
1 000 000-row log (192 MB) is one float array of 80 MB plus one block (docs/performance.md).

Anything else (a cell that is not a number, a row with another number of cells, text that is not
UTF-8, quotes) makes it return None, and :func:`adaptkin.io.logs.read_log` falls back to its
cell-by-cell reader, which reports every problem with its line number.

A file whose last line has no final newline may have been cut while it was written (a recorder
killed mid-row): that line is left out of the table and reported in
:attr:`NumericTable.unterminated`.
"""

from __future__ import annotations

import io
from dataclasses import dataclass
from pathlib import Path

import numpy as np

__all__ = ["CHUNK_BYTES", "NumericTable", "read_numeric_table", "split_unterminated"]

#: Bytes parsed per block (cut at a line end).
CHUNK_BYTES = 8 << 20


@dataclass
class NumericTable:
    """A CSV file's header and numbers.

    Attributes:
        header: Column names (stripped), line 1.
        values: Numbers (K, C), row k from line k + 2; NaN where a cell was empty.
        unterminated: The last line when it had no final newline (left out of ``values``), or
            None.
    """

    header: list[str]
    values: np.ndarray
    unterminated: str | None


def split_unterminated(text: str) -> tuple[str, str | None]:
    """``(text up to its last newline, the rest)``: the rest is a last line without a final
    newline (None when the text ends with one, or is a single line)."""
    if not text or text.endswith("\n"):
        return text, None
    cut = text.rfind("\n")
    if cut < 0:
        return text, None  # a header alone: kept, the header check reports what is missing
    return text[: cut + 1], text[cut + 1 :]


def _numbers(block: bytes, columns: int) -> np.ndarray | None:
    """Rows of ``block`` (whole lines) as floats (R, columns), or None if any cell is not a
    number or a row has another number of cells."""
    block = block.replace(b"\r\n", b"\n")
    # empty cells -> nan (twice: ",,," holds two overlapping ",,")
    block = block.replace(b",,", b",nan,").replace(b",,", b",nan,").replace(b",\n", b",nan\n")
    if block.startswith(b","):
        block = b"nan" + block
    block = block.replace(b"\n,", b"\nnan,")
    try:
        rows = np.loadtxt(io.BytesIO(block), delimiter=",", dtype=float, ndmin=2, comments=None)
    except ValueError:
        return None
    if rows.size and rows.shape[1] != columns:
        return None
    return rows


def read_numeric_table(path: str | Path) -> NumericTable | None:
    """The header and numbers of a CSV log (module docstring), or None when the fast parser
    cannot read it (then read it cell by cell for the problems)."""
    with open(path, "rb") as handle:
        first = handle.readline()
        try:
            header = [h.strip() for h in first.decode("utf-8").rstrip("\r\n").split(",")]
        except UnicodeDecodeError:
            return None
        lines = 0
        last = b"\n"
        for block in iter(lambda: handle.read(CHUNK_BYTES), b""):
            lines += block.count(b"\n")
            last = block[-1:]
        if not first.endswith(b"\n"):
            return None  # no data rows, or a header cut mid-line: the careful reader says
        rows = lines  # complete data lines; an unterminated last line is not counted
        values = np.empty((rows, len(header)))
        handle.seek(len(first))
        filled, rest = 0, b""
        for block in iter(lambda: handle.read(CHUNK_BYTES), b""):
            block = rest + block
            cut = block.rfind(b"\n")
            if cut < 0:
                rest = block
                continue
            rest = block[cut + 1 :]
            body = block[: cut + 1]
            numbers = _numbers(body, len(header))
            if numbers is None or filled + len(numbers) > rows:
                return None
            values[filled : filled + len(numbers)] = numbers
            filled += len(numbers)
    if filled != rows:
        return None  # blank lines (loadtxt skips them) or a count that changed while reading
    unterminated = None
    if last != b"\n" and rest:
        try:
            unterminated = rest.decode("utf-8")
        except UnicodeDecodeError:
            return None
    return NumericTable(header, values, unterminated)
