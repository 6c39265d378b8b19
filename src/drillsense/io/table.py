"""A recorded log's file as columns of numbers: CSV (a header row) or Parquet.

A lab's CSV is read as its software wrote it: notes (``#``) above the header, quoted names, a
spreadsheet's byte-order mark, and the cells separated by commas, semicolons, tabs or blanks
with a decimal point or, where the separator is not a comma, a decimal comma (``log.delimiter``,
``log.decimal``: a spreadsheet or LabVIEW in a German, French or Italian locale writes
``0,125;1,5``). Which separator ``auto`` took is the header's: the one of ``,``, ``;`` and a
tab it holds most of, else blanks where it has several names, else a comma. A table of numbers
alone is read by numpy's C reader; one with a blank cell, a text or a short row by a reader
that finds each and names it.
"""

from __future__ import annotations

import math
import re
import warnings
from pathlib import Path

import numpy as np

from ..errors import DrillsenseError
from ..logformat import DELIMITERS


class LogError(DrillsenseError):
    """A recorded log that cannot be read as it is; the message names the column and the fix."""


class Table(dict):
    """A log's columns as float arrays (a blank cell as NaN), where each was blank, and which
    held text."""

    def __init__(self, columns: dict[str, np.ndarray], blank: dict[str, np.ndarray],
                 text: dict[str, tuple[int, str]] | None = None,
                 booleans: set[str] | None = None) -> None:  # fmt: skip
        super().__init__(columns)
        self.booleans = booleans or set()
        """The Parquet columns of booleans (their values 0 or 1, read as hall states only)."""
        self.blank = blank
        """Per column, the rows whose cell was empty (CSV) or null (Parquet), where any was."""
        self.text = text or {}
        """Per column that is not numbers, its first such cell: (data row from 0, text)."""
        self.delimiter, self.decimal = ",", "."
        """The CSV's separator as read (``log.delimiter``'s name of it) and decimal mark."""


def read_table(path: Path, delimiter: str = "auto", decimal: str = ".") -> Table:
    """Every column of a CSV (header row) or Parquet file, as float arrays; an empty (CSV) or
    null (Parquet) cell is NaN, and :attr:`Table.blank` says where. ``delimiter``: a key of
    :data:`DELIMITERS` or ``auto``; ``decimal``: ``.`` or ``,`` (CSV only)."""
    path = Path(path)
    if not path.is_file():
        raise LogError(f"log: '{path}' is not a file")
    if path.suffix.lower() in (".parquet", ".pq"):
        return _read_parquet(path)
    return _read_csv(path, delimiter, decimal)


def _read_parquet(path: Path) -> Table:
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        raise LogError(
            "log: reading Parquet needs pyarrow: pip install 'drillsense[parquet]'"
        ) from None
    try:
        table = pq.read_table(path)
    except Exception as exc:  # pyarrow raises its own kinds for a damaged file
        raise LogError(f"log: '{path}' is not a readable Parquet file ({exc})") from None
    columns, text, booleans = {}, {}, set()
    for name in table.column_names:
        values = table.column(name).to_numpy(zero_copy_only=False)
        kind = table.column(name).type
        if pa.types.is_boolean(kind):  # a hall sensor's state (a review: refused as text),
            # and no current nor angle in 0/1 (an earlier review: read so): the values for
            # the hall columns, the text for any other
            columns[name] = np.array([math.nan if v is None else float(v) for v in values])
            first = next((k for k, v in enumerate(values) if v is not None), 0)
            text[name] = (first, str(values[first]) if len(values) else "")
            booleans.add(name)
            continue
        # no number in a list or a record (a note's column)
        if pa.types.is_nested(kind):
            first = next((k for k, v in enumerate(values) if v is not None), 0)
            columns[name] = np.full(len(values), math.nan)
            text[name] = (first, str(values[first]) if len(values) else "")
            continue
        try:
            columns[name] = np.asarray(values, float)
        except (TypeError, ValueError):  # text (a note, a label): refused where it is read
            columns[name], text[name] = np.full(len(values), math.nan), _first_text(values)
    blank = {name: np.asarray(table.column(name).is_null(), bool)
             for name in table.column_names if table.column(name).null_count}  # fmt: skip
    return Table(columns, blank, text, booleans)


EXCEL_SEP = re.compile(r'^\s*"?sep=(.)"?\s*$')
"""The line a spreadsheet writes above the header to name its separator."""


def sniffed(header: str) -> str:
    """``log.delimiter = "auto"``'s reading of a header row: the one of ``,``, ``;`` and a
    tab it holds most of, else ``space`` where blanks part several names, else ``,``."""
    counts = {name: header.count(sep) for name, sep in DELIMITERS.items() if sep}
    best = max(counts, key=lambda name: counts[name])
    if counts[best]:
        return best
    return "space" if len(header.split()) > 1 else ","


def _read_csv(path: Path, delimiter: str, decimal: str) -> Table:
    try:
        with open(path, encoding="utf-8-sig") as fh:  # a spreadsheet's BOM is no name
            line, above = fh.readline(), 1
            while line.lstrip().startswith("#"):  # a lab's notes above the header
                line, above = fh.readline(), above + 1
            hint = EXCEL_SEP.match(line)
            if hint:  # a spreadsheet's "sep=," line above the header (a review: read as it)
                line, above = fh.readline(), above + 1
    except (OSError, UnicodeDecodeError) as exc:
        raise LogError(f"log: cannot read '{path}': {exc}") from None
    named = next((k for k, v in DELIMITERS.items() if hint and v == hint[1]), None)
    name = delimiter if delimiter != "auto" else named or sniffed(line)
    sep = DELIMITERS[name]
    if decimal == "," and sep == ",":
        said = "the header's" if delimiter == "auto" else "log.delimiter"
        raise LogError(
            f"log: log.decimal = ',' with cells separated by commas ({said}); allowed: a "
            "decimal comma with log.delimiter = ';', 'tab' or 'space'"
        )
    # the header's own end only (a tab at the end of every row is a last, empty column)
    names = line.rstrip("\r\n").split(sep) if sep else line.split()
    header = [h.strip().strip('"').strip() for h in names]
    if not header or header == [""]:
        raise LogError(f"log: '{path}' is empty; expected a header row and samples")
    twice = sorted({h for h in header if header.count(h) > 1})
    if twice:
        raise LogError(f"log: '{path}': column names {', '.join(twice)} appear twice")
    whole = _numbers_only(path, above, len(header), sep, decimal)
    if whole is not None:  # a plain table of numbers: read in C, a float per cell
        table = Table({h: whole[:, j].copy() for j, h in enumerate(header)}, {}, {})
    else:
        table = _cell_by_cell(path, above, header, sep, decimal)
    table.delimiter, table.decimal = name, decimal
    return table


def _cell_by_cell(path: Path, above: int, header: list[str], sep: str | None,
                  decimal: str) -> Table:  # fmt: skip
    """The reader that finds a blank cell, a text and a short row, and names each."""
    try:
        with open(path, encoding="utf-8-sig") as fh:
            for _ in range(above):
                fh.readline()
            body = fh.read()
    except (OSError, UnicodeDecodeError) as exc:
        raise LogError(f"log: cannot read '{path}': {exc}") from None
    # a note (#) inside the table is skipped as above the header (a DAQ's "# restart"; it had
    # been refused), so a data row's number counts the samples, not the notes
    rows = [r for r in body.splitlines() if r.strip() and not r.lstrip().startswith("#")]
    if not rows:
        raise LogError(f"log: '{path}' has a header and no samples")
    fields = [r.split(sep) for r in rows]
    # a separator at the end of the data rows but not of the header (a review: refused as a
    # truncated file): an empty last cell, no column
    fields = [f[:-1] if len(f) == len(header) + 1 and not f[-1].strip() else f for f in fields]
    for k, f in enumerate(fields):
        if len(f) != len(header):
            why = "a truncated file, or another separator: log.delimiter"
            raise LogError(
                f"log: '{path}': data row {k + 1} has {len(f)} values under a header of "
                f"{len(header)} columns ({why})"
            )
    columns, blank, text = {}, {}, {}
    for j, name in enumerate(header):
        cells = [f[j].strip().strip('"').strip() for f in fields]  # a quoted cell's number
        empty = np.array([not c for c in cells])
        try:
            columns[name] = np.array([_number(c, decimal) if c else math.nan for c in cells])
        except ValueError:  # text (a note, a label): refused only where it is read
            columns[name] = np.full(len(cells), math.nan)
            text[name] = _first_text(cells, decimal)
        if empty.any():
            blank[name] = empty
    return Table(columns, blank, text)


def _numbers_only(path: Path, above: int, width: int, sep: str | None = ",",
                  decimal: str = ".") -> np.ndarray | None:  # fmt: skip
    """The rows below the header as one float array where every cell is a number and every
    row has ``width`` of them (numpy's C reader: a review found a 37 MB log taking 789 MB as
    Python lists); None otherwise (a blank, a text, a short row), for the reader that finds
    and names them. A decimal comma is a point line by line as the reader takes them (a
    whole file's text in memory took 6 times its size)."""
    try:
        with warnings.catch_warnings(), open(path, encoding="utf-8-sig") as fh:
            warnings.simplefilter("ignore", UserWarning)  # an empty table: named below
            for _ in range(above):
                fh.readline()
            lines = (r for r in fh if not r.lstrip().startswith("#"))  # notes: see below
            rows = lines if decimal == "." else _decimal_commas(lines)
            data = np.loadtxt(rows, delimiter=sep, ndmin=2, comments=None, dtype=float,
                              quotechar='"')  # fmt: skip
    except (ValueError, OSError, UnicodeDecodeError):
        return None
    return data if data.shape[0] > 0 and data.shape[1] == width else None


def _decimal_commas(rows):
    """The rows with their decimal commas as points; a row with a point in it goes to the
    cell-by-cell reader (a thousands separator, 1.002 for 1002, read as 1.002 in a review)."""
    for r in rows:
        if "." in r:
            raise ValueError("a point beside decimal commas")
        yield r.replace(",", ".")


def _number(cell: str, decimal: str) -> float:
    """A cell's number with its decimal mark; under a decimal comma, a point is no number."""
    if decimal == ".":
        return float(cell)
    if "." in cell:
        raise ValueError(cell)
    return float(cell.replace(",", "."))


def _first_text(cells, decimal: str = ".") -> tuple[int, str]:
    """The first cell that is neither blank (empty, null) nor a number: (its row from 0, it)."""
    for k, cell in enumerate(cells):
        if cell is None or cell == "":
            continue
        try:
            _number(cell, decimal) if isinstance(cell, str) else float(cell)
        except (TypeError, ValueError):
            return k, str(cell)
    raise AssertionError("a column that failed as numbers holds text")
