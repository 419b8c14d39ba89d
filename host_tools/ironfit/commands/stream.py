"""`ironfit stream [KIND]`: the board's stream lines as CSV, to stdout or a file."""

from __future__ import annotations

import argparse
import math
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from typing import TextIO

from ..device import Board, Line
from ..errors import EXIT_FIT_FAILED, EXIT_OK, InputError, IronfitError
from ..ports import Console, add_port_arguments, connect
from . import Outcome
from .info import board_info

HELP = "stream raw, calibrated, unit or heading lines from the board as CSV"
DESCRIPTION = """\
Ask the board to stream (docs/PROTOCOL.md, "Stream lines") and write one CSV
row per line: to stdout, or to --csv FILE. Stops after --count rows or on
Ctrl-C, and tells the board to stop either way.

Kinds and columns (t_ms: the board's clock, ms since boot):
  raw      mx,my,mz,ax,ay,az,t_ms,saturated,overrun   raw counts (a recording: docs/CSV.md)
  cal      t_ms,bx_uT,by_uT,bz_uT,b_uT                calibrated field, microtesla
  unit     t_ms,hx,hy,hz                              calibrated unit vector
  heading  t_ms,heading_deg,pitch_deg,roll_deg        tilt-compensated compass heading

Exit status: 0 ok (also after Ctrl-C), 1 the board refused or stopped
sending, 2 no usable board or bad options.
"""

KINDS = ("raw", "cal", "unit", "heading")
DEFAULT_RATE_HZ = 10
STALL_S = 3.0  # no stream line for this long: the board stopped sending

# CSV header of each kind, and how many numbers its `s` line carries (T included).
COLUMNS = {
    "raw": ("mx", "my", "mz", "ax", "ay", "az", "t_ms", "saturated", "overrun"),
    "cal": ("t_ms", "bx_uT", "by_uT", "bz_uT", "b_uT"),
    "unit": ("t_ms", "hx", "hy", "hz"),
    "heading": ("t_ms", "heading_deg", "pitch_deg", "roll_deg"),
}
NUMBERS = {"raw": 7, "cal": 5, "unit": 4, "heading": 4}  # raw: then FLAGS


class StreamError(IronfitError):
    """The stream ended on the board's side (it restarted, or stopped sending)."""

    status = "stream_error"
    exit_code = EXIT_FIT_FAILED


@dataclass(frozen=True)
class Row:
    """One stream line as CSV values (raw: its flags too)."""

    values: tuple[str, ...]
    saturated: bool = False
    overrun: bool = False

    @property
    def t_ms(self) -> int:
        return int(self.values[6] if len(self.values) == len(COLUMNS["raw"]) else self.values[0])


def _is_number(word: str) -> bool:
    try:
        return math.isfinite(float(word))
    except ValueError:
        return False


def parse_stream_line(line: Line, kind: str) -> Row | None:
    """The CSV row of an `s KIND T ...` line; None for another line or a malformed one."""
    if line.tag != "s" or line.name != kind:
        return None
    body = line.words[1:]
    numbers = body[: NUMBERS[kind]]
    flags = body[NUMBERS[kind] :]
    if len(numbers) != NUMBERS[kind] or not all(_is_number(w) for w in numbers):
        return None
    if kind != "raw":
        return None if flags else Row(tuple(numbers))
    if len(flags) != 1 or not (flags[0] == "-" or set(flags[0]) <= {"S", "O"}):
        return None
    saturated, overrun = "S" in flags[0], "O" in flags[0]
    t, counts = numbers[0], numbers[1:]
    return Row((*counts, t, str(int(saturated)), str(int(overrun))), saturated, overrun)


# ---- streaming ------------------------------------------------------------------------


@dataclass
class StreamStats:
    rows: int = 0
    malformed: int = 0  # `s` lines of the kind that could not be read
    saturated: int = 0
    overrun: int = 0  # rows after which the board said a sample was lost
    seconds: float = 0.0  # wall time
    interrupted: bool = False  # ended by Ctrl-C

    def note(self, what: str = "rows") -> str:
        rate = self.rows / self.seconds if self.seconds > 0 else 0.0
        text = f"{self.rows} {what} in {self.seconds:.1f} s ({rate:.1f} per second)"
        if self.saturated:
            text += f", {self.saturated} saturated"
        if self.overrun:
            text += f", {self.overrun} after lost samples"
        if self.malformed:
            text += f", {self.malformed} malformed lines skipped"
        return text + (" (stopped by Ctrl-C)" if self.interrupted else "")


@contextmanager
def streaming(board: Board, kind: str, rate_hz: int) -> Iterator[None]:
    """The board streams while the block runs; `stop` after it, also on Ctrl-C or an error
    (even one while the board is still answering the start)."""
    try:
        board.check_command(f"stream {kind} {rate_hz}")
        yield
    except BaseException:
        try:
            board.command("stop")
        except IronfitError:
            pass  # the first problem is the one to report
        raise
    board.check_command("stop")


def _event(line: Line, console: Console) -> None:
    if line.name == "boot":
        raise StreamError("the board restarted: its stream ended (power, or a reset?)")
    if line.name == "sensor":
        console.note(f"board: {line.text[2:]}")


def _rows(
    board: Board,
    console: Console,
    kind: str,
    sink: Callable[[Row], None],
    limit: int,
    keep: Callable[[Row], bool] | None,
    stats: StreamStats,
) -> None:
    last = time.monotonic()
    while limit == 0 or stats.rows < limit:
        line = board.next_async(0.2)
        now = time.monotonic()
        if line is None:
            if now - last > STALL_S:
                raise StreamError(
                    f"no stream line for {STALL_S:.0f} s: the board stopped sending "
                    "(`ironfit info` shows the sensor's status)"
                )
            continue
        if line.tag == "!":
            _event(line, console)
        row = parse_stream_line(line, kind)
        if row is None:
            stats.malformed += line.tag == "s" and line.name == kind
            continue
        last = now
        if keep is not None and not keep(row):
            return
        stats.rows += 1
        stats.saturated += row.saturated
        stats.overrun += row.overrun
        sink(row)


def run_stream(
    board: Board,
    console: Console,
    kind: str,
    rate_hz: int,
    sink: Callable[[Row], None],
    limit: int = 0,
    keep: Callable[[Row], bool] | None = None,
) -> StreamStats:
    """Stream KIND at RATE and give every row to sink: `limit` rows (0: no limit), until
    keep(row) is False (that row left out), or Ctrl-C; the board is stopped after."""
    stats = StreamStats()
    start = time.monotonic()
    try:
        with streaming(board, kind, rate_hz):
            _rows(board, console, kind, sink, limit, keep, stats)
    except KeyboardInterrupt:
        stats.interrupted = True  # the board was told to stop
    stats.seconds = time.monotonic() - start
    return stats


# ---- the command ----------------------------------------------------------------------


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_port_arguments(parser)
    parser.add_argument("kind", nargs="?", choices=KINDS, default="raw", help="default: raw")
    parser.add_argument(
        "--rate",
        type=int,
        default=DEFAULT_RATE_HZ,
        metavar="HZ",
        help=f"lines per second, 1 up to the magnetometer data rate (default {DEFAULT_RATE_HZ})",
    )
    parser.add_argument("--count", type=int, default=0, metavar="N", help="stop after N rows")
    parser.add_argument("--csv", metavar="FILE", help="write the CSV to FILE instead of stdout")


def check_rate(rate_hz: int, max_hz: int) -> int:
    if not 1 <= rate_hz <= max_hz:
        raise InputError(
            f"--rate: 1..{max_hz} Hz (the board's magnetometer data rate), got {rate_hz}"
        )
    return rate_hz


def _open_csv(path: str) -> TextIO:
    try:
        return open(path, "w", encoding="utf-8")
    except OSError as exc:
        raise InputError(f"--csv: cannot write {path}: {exc.strerror}") from None


def _writer(out: TextIO) -> Callable[[Row], None]:
    def write(row: Row) -> None:
        out.write(",".join(row.values) + "\n")
        out.flush()  # a reader (tail -f, a plot) sees every row at once

    return write


def run(args: argparse.Namespace) -> Outcome:
    if args.count < 0:
        raise InputError(f"--count: must be 0 (no limit) or more, got {args.count}")
    console = Console()
    with connect(args) as board:
        rate = check_rate(args.rate, board_info(board).max_stream_hz)
        out = _open_csv(args.csv) if args.csv else console.out
        try:
            out.write(",".join(COLUMNS[args.kind]) + "\n")
            stats = run_stream(board, console, args.kind, rate, _writer(out), args.count)
        finally:
            if out is not console.out:
                out.close()
    notes = [f"{args.kind}: " + stats.note()]
    return Outcome(data={"status": "ok", "rows": stats.rows}, exit_code=EXIT_OK, notes=notes)
