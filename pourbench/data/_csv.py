"""Reading a CSV file so that every problem names its cell: :func:`read_csv_checked`.

A problem is reported as :class:`~pourbench.data.PourDataError` with the file, the
trial, the row as a spreadsheet shows it (the header is row 1, blank lines count) and
the column.  The valid path is pandas' own ``read_csv``, unchanged, so that valid files
give exactly the numbers they always gave; the file is scanned line by line only to
explain a problem found.
"""

from __future__ import annotations

import csv
import gzip
import warnings
from pathlib import Path

import numpy as np
import pandas as pd

from ._schema import PourDataError

_MAX_LISTED = 12  # header names quoted in a "missing column" message


class CsvTable:
    """A CSV file read by :func:`read_csv_checked`.

    Attributes
    ----------
    path : Path
    df : pandas.DataFrame
        The data rows, indexed ``0 .. n-1``.
    trial : str or None
        The trial the whole file belongs to (``None`` for an index of trials, where
        ``id_column`` names each row's trial).
    """

    def __init__(self, path: Path, df: pd.DataFrame, trial=None, id_column: str | None = None):
        self.path, self.df, self.trial, self.id_column = path, df, trial, id_column
        self._rows = None

    def row(self, i: int) -> int:
        """The spreadsheet row (header = 1) of data row ``i``."""
        if self._rows is None:
            self._rows = [n for n, _ in _records(self.path)[1:]]
        return self._rows[i]

    def error(self, problem: str, i: int | None = None, field: str | None = None) -> PourDataError:
        """A :class:`PourDataError` naming this file, the trial, data row ``i`` and ``field``."""
        trial = self.trial
        if trial is None and self.id_column is not None and i is not None:
            value = self.df[self.id_column].iloc[i]
            trial = None if pd.isna(value) else value
        return PourDataError(problem, file=self.path, trial=trial, row=None if i is None else self.row(i),
                             field=field)

    def numbers(self, column: str) -> np.ndarray:
        """A checked numeric column as floats."""
        return self.df[column].to_numpy(float)


def _records(path: Path) -> list[tuple[int, list[str]]]:
    """``(spreadsheet row, fields)`` of every non-blank line, as pandas counts them (it
    skips blank lines); the first is the header."""
    opener = gzip.open if path.suffix == ".gz" else open  # pandas reads .gz by its suffix too
    with opener(path, "rt", newline="", encoding="utf-8", errors="replace") as fh:
        return [(n, rec) for n, rec in enumerate(csv.reader(fh), start=1)
                if rec and not (len(rec) == 1 and not rec[0].strip())]


def _first_bad_width(records) -> int | None:
    """Index into ``records`` of the first data row whose number of fields differs from
    the header's, or ``None``."""
    width = len(records[0][1])
    return next((k for k in range(1, len(records)) if len(records[k][1]) != width), None)


def _width_problem(records, k: int) -> tuple[str, str | None]:
    """The problem of data row ``records[k]`` and, for a short row, its first missing column."""
    header, n = records[0][1], len(records[k][1])
    if n > len(header):
        return f"{n} fields where the header has {len(header)}", None
    return f"{n} fields where the header has {len(header)} (a truncated line?)", header[n]


def _cell_problem(raw: str) -> str:
    if not raw.strip():
        return "empty cell where a number is expected"
    try:
        float(raw)
    except ValueError:
        return f"not a number: {raw!r}"
    return f"non-finite value {raw!r}"


def read_csv_checked(path, columns, *, numeric=(), text=(), trial=None, id_column=None, dtype=None) -> CsvTable:
    """Read a CSV file, raising :class:`PourDataError` that names the bad cell.

    Parameters
    ----------
    path : path-like
    columns : sequence of str
        Columns that must be present (others are kept).
    numeric : sequence of str
        Columns whose every cell must be a finite number.
    text : sequence of str
        Columns whose every cell must be non-empty.
    trial : str, optional
        The trial the file belongs to.
    id_column : str, optional
        The column naming each row's trial (an index of trials such as ``trials.csv``).
    dtype : dict, optional
        Passed to :func:`pandas.read_csv` (e.g. ``{"trial_id": str}``).

    Raises
    ------
    PourDataError
        For a missing or empty (0-byte) file, a file pandas cannot parse, a row with
        more or fewer fields than the header, a missing column, a header without
        data rows, an empty cell in a ``text`` column, or a cell of a ``numeric``
        column that is empty, not a number or not finite (the value is quoted).
    """
    path = Path(path)
    if not path.is_file():
        raise PourDataError("file not found", file=path, trial=trial)
    if path.stat().st_size == 0:
        raise PourDataError(f"empty file (0 bytes); expected a header row {', '.join(columns)} and data rows",
                            file=path, trial=trial)
    with warnings.catch_warnings():
        # pandas only warns when the first data row is wider than the header (and drops
        # its extra fields under index_col=False): that is a malformed row, not a warning
        warnings.simplefilter("error", pd.errors.ParserWarning)
        try:
            # index_col=False: without it a wider first row silently becomes an index
            df = pd.read_csv(path, index_col=False, dtype=dtype)
        except pd.errors.EmptyDataError:
            raise PourDataError("no header row (the file holds only blank lines)", file=path, trial=trial) from None
        except UnicodeDecodeError as exc:
            raise PourDataError(f"not a UTF-8 text file ({exc.reason} at byte {exc.start})", file=path,
                                trial=trial) from None
        except (OSError, EOFError) as exc:  # a damaged or truncated .gz
            raise PourDataError(f"cannot be read ({type(exc).__name__}: {exc})", file=path, trial=trial) from None
        except (pd.errors.ParserError, pd.errors.ParserWarning) as exc:
            records = _records(path)
            k = _first_bad_width(records)
            if k is not None:
                problem, field = _width_problem(records, k)
                header, fields_ = records[0][1], records[k][1]
                if trial is None and id_column in header and header.index(id_column) < len(fields_):
                    trial = fields_[header.index(id_column)] or None  # the row's own trial
                raise PourDataError(problem, file=path, trial=trial, row=records[k][0], field=field) from None
            # pandas' message spans lines; the CLI prints one
            raise PourDataError(f"cannot be parsed as CSV ({' '.join(str(exc).split())})", file=path,
                                trial=trial) from None
    for col in columns:
        if col not in df.columns:
            header = list(map(str, df.columns))
            listed = ", ".join(header[:_MAX_LISTED]) + (", ..." if len(header) > _MAX_LISTED else "")
            raise PourDataError(f"missing column (expected {', '.join(columns)}; the header has {listed})",
                                file=path, trial=trial, field=col)
    if len(df) == 0:
        raise PourDataError("no data rows (the file holds only its header)", file=path, trial=trial)
    table = CsvTable(path, df, trial, id_column)
    bad = np.column_stack([_not_finite(df[col]) for col in numeric]) if numeric else np.zeros((len(df), 0), bool)
    others = [c for c in df.columns if c not in numeric]
    if bad.any() or df[others].isna().to_numpy().any():
        # a short row reads as empty cells: name it as what it is
        records = _records(path)
        k = _first_bad_width(records)
        if k is not None:
            problem, field = _width_problem(records, k)
            raise table.error(problem, k - 1, field)
    for col in text:
        empty = np.flatnonzero(df[col].isna().to_numpy())
        if empty.size:
            raise table.error("empty cell", int(empty[0]), col)
    if bad.any():
        i, j = np.argwhere(bad)[0]
        col = numeric[j]
        value = df[col].iloc[i]
        raw = value if isinstance(value, str) else _records(path)[i + 1][1][list(df.columns).index(col)]
        raise table.error(_cell_problem(raw), int(i), col)
    return table


def _not_finite(column: pd.Series) -> np.ndarray:
    """Cells that are not finite numbers (pandas reads a column with any text as text)."""
    if column.dtype.kind in "iuf":
        return ~np.isfinite(column.to_numpy(float))
    if column.dtype.kind == "b":  # True / False are not measurements
        return np.ones(len(column), bool)
    return ~np.isfinite(pd.to_numeric(column, errors="coerce").to_numpy(float))
