"""CSV recordings: reading magnetometer samples, writing the project's format.

docs/CSV.md is the one description of the format; a test checks this module
against its tables. Every problem with a file is an InputError whose message
names the file and line, never a traceback.
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from .errors import InputError

MAG_NAMES = ("mx", "my", "mz")
# Default magnetometer columns by column count, for files without mx,my,mz names.
DEFAULT_COLUMNS_BY_COUNT = {3: (0, 1, 2), 9: (6, 7, 8)}  # 9: gyro, accel, mag (the seed file)
ACCEL_NAMES = ("ax", "ay", "az")
DEFAULT_ACCEL_COLUMNS_BY_COUNT = {9: (3, 4, 5)}  # the seed file's accelerometer

_NUMBER = re.compile(r"[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?")


@dataclass(frozen=True)
class ColumnSpec:
    """One column of the project's recording format (docs/CSV.md, "Columns")."""

    name: str
    required: bool
    kind: str  # "int16", "uint32" or "float"
    unit: str


RECORDING_COLUMNS = (
    ColumnSpec("mx", True, "int16", "count"),
    ColumnSpec("my", True, "int16", "count"),
    ColumnSpec("mz", True, "int16", "count"),
    ColumnSpec("ax", True, "int16", "count"),
    ColumnSpec("ay", True, "int16", "count"),
    ColumnSpec("az", True, "int16", "count"),
    ColumnSpec("t_ms", False, "uint32", "ms"),
    ColumnSpec("heading_deg", False, "float", "degree"),
)
REQUIRED_COLUMNS = tuple(c.name for c in RECORDING_COLUMNS if c.required)
MAG_MGAUSS_PER_COUNT = 0.080  # LSM303D magnetometer at +-2 gauss
ACCEL_COUNTS_PER_G = 16384  # LSM303D accelerometer at +-2 g (nominal)


@dataclass(frozen=True)
class Table:
    """The numbers of a CSV file: one row per data line."""

    path: str
    names: tuple[str, ...] | None  # header names, if the file has a header row
    values: np.ndarray  # rows x columns, float64
    lines: np.ndarray  # 1-based line number of each row, for messages


@dataclass(frozen=True)
class Samples:
    """Magnetometer samples chosen from a table."""

    path: str
    columns: tuple[int, int, int]  # 0-based column indices used
    raw: np.ndarray  # n x 3, as written in the file
    scale: float  # input units per file unit
    lines: np.ndarray  # 1-based line number of each sample

    @property
    def values(self) -> np.ndarray:
        """n x 3 samples in input units (raw times scale)."""
        return self.raw * self.scale

    def subset(self, rows: list[int]) -> Samples:
        """These samples' rows `rows` (0-based, in that order)."""
        return replace(self, raw=self.raw[rows], lines=self.lines[rows])

    def raw_int16(self, needed_by: str = "the C engine") -> np.ndarray:
        """The raw samples as int64 after checking they are int16 counts (for exact sums)."""
        bad = (self.raw != np.round(self.raw)) | (self.raw < -32768) | (self.raw > 32767)
        rows = np.flatnonzero(bad.any(axis=1))
        if len(rows):
            line = int(self.lines[rows[0]])
            values = ", ".join(f"{v:g}" for v in self.raw[rows[0]])
            raise InputError(
                f"{self.path}:{line}: {needed_by} needs integer int16 counts "
                f"(-32768..32767), found {values}"
            )
        return self.raw.astype(np.int64)


# ---- reading ----------------------------------------------------------------------


def _parse_number(text: str) -> float | None:
    """The value of a decimal number, None if `text` is not one (or overflows, like 1e400)."""
    if not _NUMBER.fullmatch(text):
        return None
    value = float(text)
    return value if math.isfinite(value) else None


def _read_lines(path: Path) -> list[str]:
    try:
        return path.read_text(encoding="utf-8-sig").splitlines()
    except FileNotFoundError:
        raise InputError(f"{path}: no such file") from None
    except UnicodeDecodeError:
        raise InputError(f"{path}: not a UTF-8 text file") from None
    except OSError as exc:
        raise InputError(f"{path}: cannot read: {exc.strerror}") from None


def _header(path: Path, line_no: int, fields: list[str]) -> tuple[str, ...]:
    names = tuple(fields)
    if any(not name for name in names):
        raise InputError(f"{path}:{line_no}: empty column name in the header")
    if len(set(names)) != len(names):
        raise InputError(f"{path}:{line_no}: duplicate column name in the header")
    return names


def _data_row(path: Path, line_no: int, fields: list[str], width: int) -> list[float]:
    if len(fields) != width:
        raise InputError(f"{path}:{line_no}: expected {width} values, found {len(fields)}")
    row = []
    for col, text in enumerate(fields):
        value = _parse_number(text)
        if value is None:
            what = "an empty field" if not text else f"{text!r}, not a number"
            raise InputError(f"{path}:{line_no}: column {col}: {what}")
        row.append(value)
    return row


def read_table(path: str | Path) -> Table:
    """Every data row of a CSV file; an optional first row of names is the header."""
    path = Path(path)
    names: tuple[str, ...] | None = None
    width: int | None = None
    rows: list[list[float]] = []
    lines: list[int] = []
    for line_no, line in enumerate(_read_lines(path), start=1):
        text = line.strip()
        if not text or text.startswith("#"):
            continue
        fields = [f.strip() for f in text.split(",")]
        if width is None:
            numbers = [_parse_number(f) is not None for f in fields]
            width = len(fields)
            if not any(numbers):
                names = _header(path, line_no, fields)
                continue
            if not all(numbers):
                raise InputError(
                    f"{path}:{line_no}: the first row mixes names and numbers "
                    "(a header row holds names only)"
                )
        rows.append(_data_row(path, line_no, fields, width))
        lines.append(line_no)
    if not rows:
        raise InputError(f"{path}: no data rows")
    return Table(str(path), names, np.array(rows, dtype=float), np.array(lines))


def _column_index(table: Table, token: str, option: str = "--columns") -> int:
    width = table.values.shape[1]
    if token.isdigit():
        index = int(token)
        if index >= width:
            raise InputError(f"{option}: index {index} out of range: the file has {width} columns")
        return index
    if table.names is None or token not in table.names:
        known = ", ".join(table.names) if table.names else "none: the file has no header"
        raise InputError(f"{option}: no column named {token!r} (names: {known})")
    return table.names.index(token)


@dataclass(frozen=True)
class _Sensor:
    """How one sensor's x, y, z columns are found (docs/CSV.md)."""

    what: str  # "magnetometer" or "accelerometer"
    option: str  # the command-line option that names them
    names: tuple[str, str, str]  # header names found without the option
    by_count: dict[int, tuple[int, int, int]]  # columns by the file's width, without names


def _choose(table: Table, columns: str | None, sensor: _Sensor) -> tuple[int, int, int]:
    if columns is not None:
        tokens = [t.strip() for t in columns.split(",")]
        if len(tokens) != 3 or not all(tokens):
            raise InputError(f"{sensor.option}: expected three columns I,J,K, got {columns!r}")
        i, j, k = (_column_index(table, t, sensor.option) for t in tokens)
        return i, j, k
    if table.names is not None and all(n in table.names for n in sensor.names):
        i, j, k = (table.names.index(n) for n in sensor.names)
        return i, j, k
    width = table.values.shape[1]
    if width in sensor.by_count:
        return sensor.by_count[width]
    raise InputError(
        f"{table.path}: {width} columns and no {','.join(sensor.names)} header: say which hold"
        f" the {sensor.what} x, y, z with {sensor.option} I,J,K (0-based indices or header names)"
    )


_MAG = _Sensor("magnetometer", "--columns", MAG_NAMES, DEFAULT_COLUMNS_BY_COUNT)
_ACCEL = _Sensor("accelerometer", "--accel-columns", ACCEL_NAMES, DEFAULT_ACCEL_COLUMNS_BY_COUNT)


def choose_columns(table: Table, columns: str | None) -> tuple[int, int, int]:
    """The magnetometer x, y, z columns: --columns I,J,K, or the default rule of docs/CSV.md."""
    return _choose(table, columns, _MAG)


def choose_accel_columns(table: Table, columns: str | None) -> tuple[int, int, int]:
    """The accelerometer x, y, z columns (fit --align): --accel-columns I,J,K, else
    ax,ay,az by name, else 9 columns -> 3,4,5 (docs/CSV.md)."""
    return _choose(table, columns, _ACCEL)


def read_accel(path: str | Path, columns: str | None = None) -> np.ndarray:
    """Accelerometer rows (n x 3, as in the file: only their directions are used)."""
    table = read_table(path)
    return table.values[:, list(choose_accel_columns(table, columns))]


def check_scale(scale: float) -> float:
    if not np.isfinite(scale) or scale <= 0.0:
        raise InputError(f"--scale: must be a positive number, got {scale:g}")
    return float(scale)


def read_samples(path: str | Path, columns: str | None = None, scale: float = 1.0) -> Samples:
    """Magnetometer samples of a CSV file (docs/CSV.md), scaled by `scale`."""
    scale = check_scale(scale)
    table = read_table(path)
    chosen = choose_columns(table, columns)
    return Samples(table.path, chosen, table.values[:, list(chosen)], scale, table.lines)


# ---- writing ----------------------------------------------------------------------

_KINDS = {c.name: c.kind for c in RECORDING_COLUMNS}


def _format_column(name: str, values: np.ndarray) -> list[str]:
    if _KINDS.get(name, "float") == "float":
        return [f"{v:.3f}" for v in values]
    return [str(int(v)) for v in values]


def write_recording(
    path: str | Path, columns: Mapping[str, np.ndarray], comments: Sequence[str] = ()
) -> None:
    """Write a recording: `# comment` lines, the header, then one row per sample.

    `columns` must start with the required columns in their documented order;
    integer columns are written as integers, float columns with 3 decimals.
    """
    names = list(columns)
    if tuple(names[: len(REQUIRED_COLUMNS)]) != REQUIRED_COLUMNS:
        raise ValueError(f"a recording starts with the columns {','.join(REQUIRED_COLUMNS)}")
    formatted = [_format_column(name, np.asarray(columns[name])) for name in names]
    lines = [f"# {c}" for c in comments]
    lines.append(",".join(names))
    lines.extend(",".join(row) for row in zip(*formatted))
    Path(path).write_text("\n".join(lines) + "\n", encoding="utf-8")
