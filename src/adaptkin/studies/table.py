r"""The study's results: one Parquet table, one row per run, written in parts.

Layout of a study folder ``DIR``:

* ``DIR/spec.toml``: the study's spec (:meth:`~adaptkin.studies.spec.StudySpec.toml_text`);
* ``DIR/table/part-<ns>.parquet``: the rows, in parts named by the time they were written
  (nanoseconds), each written to a temporary file and renamed, so that a part is whole or absent.
  Together they are one Parquet dataset (``pyarrow.dataset.dataset(DIR / "table")``, or
  ``pandas.read_parquet``, or :func:`read_rows`).

Columns: every input of :class:`~adaptkin.studies.run_spec.RunSpec`, then
:data:`~adaptkin.studies.run_one.RESULT_COLUMNS`. A run that appears in several parts (re-run
with ``retry_failed``) counts once, by its last row. :class:`TableWriter` buffers rows and writes a
part every ``flush_rows`` rows or ``flush_seconds`` seconds, and on :meth:`TableWriter.close`: a
killed runner loses the runs in flight and at most ``flush_seconds`` of finished ones.
"""

from __future__ import annotations

import os
import threading
import time
from dataclasses import fields
from pathlib import Path
from typing import Any

from adaptkin.studies.extras import require_pyarrow
from adaptkin.studies.run_one import RESULT_COLUMNS
from adaptkin.studies.run_spec import RunSpec

__all__ = ["COLUMNS", "TableWriter", "done_ids", "read_rows", "schema", "table_dir", "write_part"]

#: Every column and its Python type, inputs first.
COLUMNS: dict[str, type] = {
    **{f.name: {"str": str, "int": int, "float": float}[str(f.type)] for f in fields(RunSpec)},
    **RESULT_COLUMNS,
}


def table_dir(out: str | Path) -> Path:
    """The folder of the parts of study folder ``out``."""
    return Path(out) / "table"


def schema() -> Any:
    """The table's ``pyarrow.Schema`` (:data:`COLUMNS`)."""
    pa, _ = require_pyarrow()
    kinds = {str: pa.string(), int: pa.int64(), float: pa.float64()}
    return pa.schema([(name, kinds[kind]) for name, kind in COLUMNS.items()])


def write_part(out: str | Path, rows: list[dict[str, Any]]) -> Path | None:
    """Write ``rows`` as a new part of the table of ``out``; None if there are none.

    Raises:
        MissingExtra: pyarrow is not installed.
    """
    if not rows:
        return None
    pa, pq = require_pyarrow()
    folder = table_dir(out)
    folder.mkdir(parents=True, exist_ok=True)
    table = pa.Table.from_pylist([{k: row[k] for k in COLUMNS} for row in rows], schema=schema())
    path = folder / f"part-{time.time_ns():020d}.parquet"
    while path.exists():  # two parts within a nanosecond
        path = folder / f"part-{time.time_ns():020d}.parquet"
    temporary = path.with_suffix(".tmp")
    pq.write_table(table, temporary)
    os.replace(temporary, path)
    return path


def read_rows(out: str | Path) -> list[dict[str, Any]]:
    """Every run's row in the table of ``out`` (its last row if repeated), in part order.

    Raises:
        MissingExtra: pyarrow is not installed.
    """
    _, pq = require_pyarrow()
    by_id: dict[str, dict[str, Any]] = {}
    for part in sorted(table_dir(out).glob("part-*.parquet")):
        for row in pq.read_table(part).to_pylist():
            by_id.pop(row["run_id"], None)
            by_id[row["run_id"]] = row
    return list(by_id.values())


def done_ids(out: str | Path, include_failed: bool = True) -> set[str]:
    """The ``run_id`` of every run in the table (without the failed ones if not
    ``include_failed``; a run's last row counts). Reads two columns of each part."""
    _, pq = require_pyarrow()
    errors: dict[str, str] = {}
    for part in sorted(table_dir(out).glob("part-*.parquet")):
        columns = pq.read_table(part, columns=["run_id", "error"]).to_pydict()
        errors.update(zip(columns["run_id"], columns["error"], strict=True))
    return {run_id for run_id, error in errors.items() if include_failed or not error}


class TableWriter:
    """Rows buffered and written as parts of the table of ``out``.

    A background thread writes the buffer once its oldest row is ``flush_seconds`` old, so that
    a finished row reaches the disk within about that time even when no other row follows.

    Args:
        out: The study folder.
        flush_rows: Write a part when this many rows are buffered.
        flush_seconds: ... or when the oldest buffered row is this old [s].
    """

    def __init__(self, out: str | Path, flush_rows: int = 500, flush_seconds: float = 5.0):
        self.out = Path(out)
        self.flush_rows = flush_rows
        self.flush_seconds = flush_seconds
        self.parts: list[Path] = []
        self._rows: list[dict[str, Any]] = []
        self._since = 0.0
        self._lock = threading.Lock()
        pa, pq = require_pyarrow()  # the first write loads more of pyarrow: not during the study
        pq.write_table(schema().empty_table(), pa.BufferOutputStream())
        self._closed = threading.Event()
        self._thread = threading.Thread(target=self._flusher, name="study-table", daemon=True)
        self._thread.start()

    def _flusher(self) -> None:
        while not self._closed.wait(self.flush_seconds / 4):
            self.flush_if_due()

    def add(self, row: dict[str, Any]) -> None:
        """Buffer a row; write a part if the buffer is full or old."""
        with self._lock:
            if not self._rows:
                self._since = time.monotonic()
            self._rows.append(row)
        self.flush_if_due()

    def flush_if_due(self) -> None:
        """Write the buffered rows if there are ``flush_rows`` or they are ``flush_seconds``
        old."""
        with self._lock:
            due = bool(self._rows) and (
                len(self._rows) >= self.flush_rows
                or time.monotonic() - self._since >= self.flush_seconds
            )
            if due:
                self._flush_locked()

    def flush(self) -> None:
        """Write the buffered rows as a part now."""
        with self._lock:
            self._flush_locked()

    def _flush_locked(self) -> None:
        path = write_part(self.out, self._rows)
        if path is not None:
            self.parts.append(path)
        self._rows = []

    def close(self) -> None:
        """Stop the background thread and write what is buffered."""
        self._closed.set()
        self._thread.join()
        self.flush()
