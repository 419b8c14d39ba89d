"""`ironfit verify FILE.csv`: the board's sums and fit of a recording against the reference.

The board is fed the samples (`cal start M 0 host`, one `feed` per sample),
reports its 35 moment sums (`cal sums`) and solves (`cal stop`); the host
computes the same sums exactly (ironfit.moments) and the NumPy reference
fit (for firmware whose fits remove the noise bias, `* fit als=on` in
`info`, the float64 ALS of ironfit.als). A host collection is only
reported by the board (docs/PROTOCOL.md): its calibration in use, saved
state and EEPROM stay as they were, which verify checks with `cal get`
before and after.
"""

from __future__ import annotations

import argparse
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from .. import als, csvio, moments, reference
from ..device import Board, DeviceError, ProtocolError, field_of, parse_int
from ..errors import EXIT_FIT_FAILED, EXIT_OK, InputError
from ..ports import Console, add_port_arguments, connect
from ..result import MODEL_CHOICES, FitResult
from . import Outcome
from .calibrate import SOLVE_TIMEOUT_S, BoardFit, fit_from_stop
from .info import ActiveCal, active_cal, board_info

HELP = "feed a recording to the board and compare its sums and fit with the NumPy reference"
DESCRIPTION = """\
Feed every magnetometer sample of a recording (raw int16 counts) to the
board, then compare, on the same samples:
  * the board's 35 exact moment sums with the host's (must be equal), and
  * the board's float32 fit with the NumPy float64 reference (with the
    noise-bias correction, ALS, when the board's firmware has it): same status
    and model, |b_board - b_ref| <= 1e-4 x field and
    ||A_inv_board - A_inv_ref||_F <= 1e-4 x ||A_inv_ref||_F.
The board only reports a collection fed by the host: its calibration in
use, saved state and EEPROM stay as they were (checked afterwards).

Exit status: 0 the board agrees, 1 a mismatch (or the board reported an
error), 2 bad file or options, or no usable board.
"""

FEED_WINDOW = 2  # feed lines in flight: 2 x 23 bytes stay within an Uno's 64-byte buffer
AGREEMENT = 1e-4  # |db| / field and ||dA||_F / ||A||_F, what the core meets against the reference
# the predicted error: the board sends it to 0.01 degree; float32 against float64 (and for an
# ALS board its own noise bound) moves it by well under 1%
ERROR_AGREEMENT_REL, ERROR_AGREEMENT_DEG = 0.02, 0.006
PROGRESS_EVERY = 50  # samples between progress updates


def read_counts(path: str, columns: str | None) -> np.ndarray:
    """n x 3 int64 raw counts; InputError naming the line of the first value that is not one."""
    samples = csvio.read_samples(path, columns, 1.0)
    raw = samples.raw
    bad = (raw != np.round(raw)) | (raw < moments.INT16_MIN) | (raw > moments.INT16_MAX)
    rows = np.flatnonzero(bad.any(axis=1))
    if len(rows):
        values = ", ".join(f"{v:g}" for v in raw[rows[0]])
        raise InputError(
            f"{path}:{int(samples.lines[rows[0]])}: found {values}: verify feeds raw int16 counts "
            "(-32768..32767) to the board, so a file in other units (one that needs --scale) "
            "cannot be verified"
        )
    if len(raw) > moments.MAX_N_BOARD:
        raise InputError(
            f"{path}: {len(raw)} samples: the board takes at most {moments.MAX_N_BOARD}"
        )
    return raw.astype(np.int64)


# ---- the board's calibration, before and after -------------------------------------------


def _same(a: ActiveCal, b: ActiveCal) -> bool:
    return a.fields == b.fields and np.array_equal(a.a_inv, b.a_inv) and np.array_equal(a.b, b.b)


def unchanged(before: ActiveCal, after: ActiveCal) -> str:
    """What became of the calibration in use, for the user."""
    if _same(before, after):
        return "calibration in use: unchanged (the board only reports a host collection)"
    return (
        "calibration in use: CHANGED by the collection: this firmware predates the rule that a "
        "host collection is only reported (docs/PROTOCOL.md); `cal load` the stored one or "
        "upload yours again"
    )


# ---- on the board -------------------------------------------------------------------------


def feed(board: Board, console: Console, samples: np.ndarray) -> None:
    """Every sample with `feed`, a few in flight; ProtocolError if a count goes wrong."""
    lines = (f"feed {x} {y} {z}" for x, y, z in samples)
    start = time.monotonic()
    for i, reply in enumerate(board.pipeline(lines, FEED_WINDOW), start=1):
        if not reply.ok:
            raise DeviceError(reply.command, reply.code, reply.message)
        n = parse_int(field_of(reply.final, "n"), reply.final.text)
        if n != i:
            raise ProtocolError(f"`{reply.command}` answered n={n}, expected n={i}")
        if i % PROGRESS_EVERY == 0 or i == len(samples):
            rate = i / max(time.monotonic() - start, 1e-9)
            left = (len(samples) - i) / rate
            console.status(
                f"feeding: {i}/{len(samples)} samples ({100 * i / len(samples):.0f} %), "
                f"{rate:.0f} per second, {left:.0f} s left",
                force=i == len(samples),
            )
    console.end_status()


def board_sums(board: Board) -> moments.MomentSums:
    """`cal sums`: 35 `* S INDEX VALUE` lines in order, then `ok n=N`."""
    reply = board.check_command("cal sums")
    lines = reply.lines("S")
    values = []
    for i, line in enumerate(lines):
        if len(line.words) != 3 or parse_int(line.words[1], line.text) != i:
            raise ProtocolError(f"sum {i} expected, got {line.text!r}")
        values.append(parse_int(line.words[2], line.text))
    if len(values) != moments.MOM_COUNT:
        raise ProtocolError(f"`cal sums` gave {len(values)} sums, not {moments.MOM_COUNT}")
    return moments.MomentSums(
        parse_int(field_of(reply.final, "n"), reply.final.text), tuple(values)
    )


@dataclass(frozen=True)
class BoardRun:
    sums: moments.MomentSums
    fit: BoardFit
    restored: str


def run_on_board(board: Board, console: Console, samples: np.ndarray, model: str) -> BoardRun:
    """Feed, read the sums, solve; the board's calibration checked unchanged after."""
    before = active_cal(board)
    board.check_command(f"cal start {model} 0 host")
    try:
        feed(board, console, samples)
        sums = board_sums(board)
    finally:
        stop = board.command("cal stop", SOLVE_TIMEOUT_S)  # always ends the collection
    fit = fit_from_stop(stop)
    return BoardRun(sums, fit, unchanged(before, active_cal(board)))


# ---- the comparison ---------------------------------------------------------------------------


@dataclass(frozen=True)
class Check:
    name: str
    board: str
    reference: str
    difference: str
    limit: str
    ok: bool | None  # None: shown, not judged

    def to_json(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "board": self.board,
            "reference": self.reference,
            "difference": self.difference,
            "limit": self.limit,
            "ok": self.ok,
        }


def _vec(v: np.ndarray) -> str:
    return "[" + ", ".join(f"{x:.4f}" for x in v) + "]"


def check_sums(board: moments.MomentSums, host: moments.MomentSums) -> list[Check]:
    differ = [i for i in range(moments.MOM_COUNT) if board.sums[i] != host.sums[i]]
    rows = [
        Check("samples", str(board.n), str(host.n), str(board.n - host.n), "0", board.n == host.n),
        Check(
            "moment sums",
            f"{moments.MOM_COUNT} sums",
            f"{moments.MOM_COUNT} sums",
            f"{len(differ)} differ",
            "0 (exact)",
            not differ,
        ),
    ]
    for i in differ:
        a, b, c = moments.EXPONENTS[i]
        rows.append(
            Check(
                f"  S[{a},{b},{c}] (#{i})",
                str(board.sums[i]),
                str(host.sums[i]),
                str(board.sums[i] - host.sums[i]),
                "0",
                False,
            )
        )
    return rows


def check_fits(board: FitResult, ref: FitResult) -> list[Check]:
    rows = [
        Check("status", board.status, ref.status, "", "same", board.status == ref.status),
        Check("model", board.model, ref.model, "", "same", board.model == ref.model),
    ]
    if not (board.ok and ref.ok):
        return rows
    db = float(np.linalg.norm(board.b - ref.b))
    b_limit = AGREEMENT * ref.field
    da = float(np.linalg.norm(board.a_inv - ref.a_inv))
    a_limit = AGREEMENT * float(np.linalg.norm(ref.a_inv))
    error_limit = ERROR_AGREEMENT_REL * ref.error_deg + ERROR_AGREEMENT_DEG
    rows += [
        Check(
            "b (counts)", _vec(board.b), _vec(ref.b), f"{db:.3g}", f"{b_limit:.3g}", db <= b_limit
        ),
        Check(
            "A_inv (||.||_F)",
            f"{np.linalg.norm(board.a_inv):.6e}",
            f"{np.linalg.norm(ref.a_inv):.6e}",
            f"{da:.3g}",
            f"{a_limit:.3g}",
            da <= a_limit,
        ),
        Check(
            "field (counts)",
            f"{board.field:.3f}",
            f"{ref.field:.3f}",
            f"{board.field - ref.field:.3g}",
            "",
            None,
        ),
        Check(
            "residual_rms",
            f"{board.residual_rms:.6f}",
            f"{ref.residual_rms:.6f}",
            f"{board.residual_rms - ref.residual_rms:.3g}",
            "",
            None,
        ),
        Check(
            "perr (deg)",
            f"{board.error_deg:.2f}",
            f"{ref.error_deg:.4f}",
            f"{board.error_deg - ref.error_deg:.3g}",
            f"{error_limit:.3g}",
            abs(board.error_deg - ref.error_deg) <= error_limit,
        ),
        Check(
            "coverage",
            f"{board.coverage:.4f}",
            f"{ref.coverage:.4f}",
            f"{board.coverage - ref.coverage:.3g}",
            "",
            None,
        ),
    ]
    return rows


def table(checks: list[Check]) -> str:
    head = ("check", "board", "reference", "difference", "limit", "ok")
    cells = [head] + [
        (
            c.name,
            c.board,
            c.reference,
            c.difference,
            c.limit,
            {True: "yes", False: "NO", None: "-"}[c.ok],
        )
        for c in checks
    ]
    widths = [max(len(row[i]) for row in cells) for i in range(len(head))]
    return "\n".join(
        "  ".join(cell.ljust(w) for cell, w in zip(row, widths)).rstrip() for row in cells
    )


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_port_arguments(parser)
    parser.add_argument("file", metavar="FILE.csv", help="recording of raw int16 counts")
    parser.add_argument(
        "--columns",
        metavar="I,J,K",
        help="magnetometer x,y,z columns: 0-based indices or header names "
        "(default: mx,my,mz by name; else 3 columns -> 0,1,2, 9 columns -> 6,7,8)",
    )
    parser.add_argument("--model", choices=MODEL_CHOICES, default="auto", help="default: auto")
    parser.add_argument("--json", action="store_true", help="print one JSON object (docs/CLI.md)")


def verify(
    args: argparse.Namespace, board: Board, console: Console, samples: np.ndarray
) -> Outcome:
    corrected = board_info(board).als
    kind = "the ALS reference (the board removes the noise bias)" if corrected else "the reference"
    console.note(
        f"verify: {len(samples)} samples of {args.file}, model {args.model}, against {kind}"
    )
    run = run_on_board(board, console, samples, args.model)
    ref = reference_fit(samples, args.model, corrected)
    checks = check_sums(run.sums, moments.moment_sums(samples)) + check_fits(run.fit.result, ref)
    agree = all(c.ok is not False for c in checks)
    verdict = (
        "ok: the board agrees with the reference" if agree else "MISMATCH: see the rows marked NO"
    )
    data = {
        "status": "ok" if agree else "mismatch",
        "file": args.file,
        "model": args.model,
        "als": corrected,
        "n": len(samples),
        "checks": [c.to_json() for c in checks],
        "board": run.fit.result.to_json(),
        "reference": ref.to_json(),
        "board_sums": [str(v) for v in run.sums.sums],  # text: beyond a JSON double's 2^53
        "restored": run.restored,
        "port": board.name,
    }
    text = f"{table(checks)}\n{verdict}"
    notes = [run.restored] + (
        [] if agree else ["ironfit verify: the board disagrees with the reference"]
    )
    return Outcome(
        data=data, text=text, exit_code=EXIT_OK if agree else EXIT_FIT_FAILED, notes=notes
    )


def reference_fit(samples: np.ndarray, model: str, corrected: bool) -> FitResult:
    """The float64 fit the board's is judged against: ALS if the board's firmware has it."""
    if corrected:
        return als.board_reference(samples, model)
    return reference.fit(samples.astype(float), model)


def run(args: argparse.Namespace) -> Outcome:
    samples = read_counts(args.file, args.columns)
    with connect(args) as board:
        return verify(args, board, Console(), samples)
