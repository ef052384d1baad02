"""Reading measurement CSV files: '#' comment lines, one header row of column names with units, numeric cells.

Every problem raises :class:`maglab.errors.DataError` naming the file, the line, the column and the value.
"""

import csv
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from maglab.errors import DataError


@dataclass(frozen=True)
class Table:
    """Numeric columns of a CSV file; ``lines[k]`` is the file line number of row ``k`` (for messages)."""

    name: str
    columns: dict
    lines: np.ndarray

    def __len__(self):
        return len(self.lines)

    def __getitem__(self, column):
        return self.columns[column]

    def has(self, column):
        """True when the file has ``column``."""
        return column in self.columns

    def where(self, row):
        """'file, line N' for row index ``row``."""
        return f"{self.name}, line {int(self.lines[row])}"

    def subset(self, mask):
        """The rows selected by the boolean or index array ``mask``."""
        return Table(self.name, {k: v[mask] for k, v in self.columns.items()}, self.lines[mask])


def _parse_cell(text, table_name, line, column, may_be_empty):
    text = text.strip()
    if text == "":
        if may_be_empty:
            return math.nan
        raise DataError(f"{table_name}, line {line}, column '{column}': empty cell.")
    try:
        value = float(text)
    except ValueError:
        raise DataError(f"{table_name}, line {line}, column '{column}': {text!r} is not a number.") from None
    if not math.isfinite(value):
        raise DataError(f"{table_name}, line {line}, column '{column}': {text!r} is not a finite number.")
    return value


def read_table(path, required, optional=(), may_be_empty=()):
    """Read the CSV at ``path`` keeping the ``required`` and present ``optional`` columns (floats).

    Cells of the columns in ``may_be_empty`` may be empty (read as NaN); any other empty, non-numeric or
    non-finite cell, a missing required column or a row with the wrong number of cells is a DataError.
    """
    path = Path(path)
    name = path.name
    try:
        text = path.read_text(encoding="utf-8-sig")  # tolerate the BOM spreadsheets write
    except FileNotFoundError:
        raise DataError(f"The measurement file '{path}' does not exist.") from None
    except (OSError, UnicodeDecodeError) as error:
        raise DataError(f"The measurement file '{path}' cannot be read: {error}.") from None
    numbered = [(n, line) for n, line in enumerate(text.splitlines(), start=1)
                if line.strip() and not line.lstrip().startswith("#")]
    if not numbered:
        raise DataError(f"{name}: no header row (the file has only comments or is empty).")
    rows = list(csv.reader([line for _, line in numbered]))
    header = [cell.strip() for cell in rows[0]]
    for column in required:
        if column not in header:
            raise DataError(f"{name}: missing column '{column}' (columns found: {', '.join(header)}).")
    if len(set(header)) != len(header):
        duplicated = sorted({c for c in header if header.count(c) > 1})
        raise DataError(f"{name}: column '{duplicated[0]}' appears more than once in the header.")
    wanted = [c for c in (*required, *optional) if c in header]
    values = {c: [] for c in wanted}
    lines = []
    for (line, _), cells in zip(numbered[1:], rows[1:]):
        if len(cells) != len(header):
            raise DataError(f"{name}, line {line}: {len(cells)} cells, the header has {len(header)}.")
        for column in wanted:
            cell = cells[header.index(column)]
            values[column].append(_parse_cell(cell, name, line, column, column in may_be_empty))
        lines.append(line)
    return Table(name, {c: np.asarray(v, dtype=float) for c, v in values.items()}, np.asarray(lines, dtype=int))


def require_rows(table, minimum, what):
    """Raise a DataError unless ``table`` has at least ``minimum`` rows (``what`` says what they are for)."""
    if len(table) < minimum:
        raise DataError(f"{table.name}: too few points for {what}: need at least {minimum} rows, got {len(table)}.")


def require_sign(table, column, *, strict):
    """Raise a DataError naming the first row where ``column`` is negative (or zero when ``strict``)."""
    values = table[column]
    bad = np.flatnonzero(values <= 0 if strict else values < 0)
    if bad.size:
        row = bad[0]
        need = "> 0" if strict else ">= 0"
        raise DataError(f"{table.where(row)}, column '{column}': must be {need}, got {float(values[row])!r}.")


def require_increasing(table, column):
    """Raise a DataError naming the first row where ``column`` does not increase strictly."""
    values = table[column]
    bad = np.flatnonzero(np.diff(values) <= 0)
    if bad.size:
        row = bad[0] + 1
        raise DataError(f"{table.where(row)}, column '{column}': {float(values[row])!r} does not increase "
                        f"(previous row has {float(values[row - 1])!r}).")
