"""`ironfit calibrate`: the board collects while the user turns it, then solves on the board."""

from __future__ import annotations

import argparse
import contextlib
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..core import ENG_WARM_UP_N  # a constant: the core library is not loaded
from ..coverage import BOARD_COVERAGE_MIN
from ..device import (
    Board,
    DeviceError,
    Line,
    Reply,
    cal_fields,
    describe_error,
    parse_float,
    parse_int,
)
from ..errors import EXIT_FIT_FAILED, EXIT_OK, InputError
from ..ports import Console, add_port_arguments, connect
from ..prediction import BOARD_ERROR_MAX_DEG as ERROR_MAX_DEG
from ..result import MODEL_CHOICES, FitResult
from ..status import Status, status_from_name
from . import Outcome
from .info import active_cal, board_info, settings
from .stream import parse_stream_line

HELP = "calibrate on the board: turn it in every direction while it collects, then solve"
DESCRIPTION = """\
Start a collection on the board, show its progress live (samples, coverage
of the directions, the current residual, the least-covered direction), and
stop after --samples samples (the board stops by itself) or when you press
Enter or Ctrl-C. The board solves the fit; its result and a verdict are
printed. The fit becomes the calibration in use; --save also stores it in
EEPROM (asking first before it replaces a stored one, unless --yes).

Exit status: 0 the board found a calibration, 1 the fit failed (or the
board reported an error), 2 no usable board or bad options.
"""

DEFAULT_SAMPLES = 1000  # 20 s at the default 50 Hz
SOLVE_TIMEOUT_S = 10.0  # the float32 solve takes about 0.1 s on an Uno: ample margin
EVENT_WAIT_S = 5.0  # a `! cal done` that crossed our `cal stop`
ENGINE = "board"

# The verdict: one predicate over named limits (fractions of the field, of the bins).
GOOD_RESIDUAL = 0.02  # residual_rms at most this: good
FAIR_RESIDUAL = 0.05  # at most this: usable
GOOD_COVERAGE = 0.70  # fraction of the 72 direction bins seen
FAIR_COVERAGE = BOARD_COVERAGE_MIN  # the board refuses a sensor collection's fit below this
GOOD_ERROR_DEG = 1.0  # predicted worst-direction error below this: good; the board refuses
# from ERROR_MAX_DEG (3) on
EARTH_FIELD_UT = (20.0, 70.0)  # Earth's field is 25..65 uT; outside: a magnet nearby, or wrong fs


@dataclass(frozen=True)
class BoardFit:
    """A fit solved by the board, with what the board says about it beyond FitResult."""

    result: FitResult  # engine "board"; zeros on failure
    fs: int  # magnetometer full scale of the samples, gauss
    field_ut: float  # microtesla
    saved: bool
    seq: int | None

    @property
    def ok(self) -> bool:
        return self.result.ok


@dataclass(frozen=True)
class Verdict:
    word: str  # good, fair, poor
    reasons: tuple[str, ...]


def judge(residual_rms: float, coverage: float, field_ut: float, error_deg: float = 0.0) -> Verdict:
    """How far to trust a calibration (limits above; the worst finding decides)."""
    reasons = []
    rank = 0  # 0 good, 1 fair, 2 poor
    if not error_deg < ERROR_MAX_DEG:
        rank = 2
        reasons.append(f"predicted error {error_deg:.2f} degrees (from {ERROR_MAX_DEG:g}: poor)")
    elif error_deg >= GOOD_ERROR_DEG:
        rank = 1
        reasons.append(f"predicted error {error_deg:.2f} degrees (good: < {GOOD_ERROR_DEG:g})")
    if residual_rms > FAIR_RESIDUAL:
        rank = 2
        reasons.append(f"residual {100 * residual_rms:.1f} % (above {100 * FAIR_RESIDUAL:.0f} %)")
    elif residual_rms > GOOD_RESIDUAL:
        rank = max(rank, 1)
        reasons.append(
            f"residual {100 * residual_rms:.1f} % (good: <= {100 * GOOD_RESIDUAL:.0f} %)"
        )
    if coverage < FAIR_COVERAGE:
        rank = 2
        reasons.append(
            f"coverage {100 * coverage:.0f} % (below {100 * FAIR_COVERAGE:.0f} %): "
            "turn the board through more directions"
        )
    elif coverage < GOOD_COVERAGE:
        rank = max(rank, 1)
        reasons.append(f"coverage {100 * coverage:.0f} % (good: >= {100 * GOOD_COVERAGE:.0f} %)")
    low, high = EARTH_FIELD_UT
    if not low <= field_ut <= high:
        rank = max(rank, 1)
        reasons.append(
            f"field {field_ut:.1f} uT, outside Earth's {low:.0f}..{high:.0f} uT "
            "(a magnet or steel nearby?)"
        )
    return Verdict(("good", "fair", "poor")[rank], tuple(reasons))


# ---- reading the board's result ----------------------------------------------------------


def _number(line: Line, key: str) -> float:
    value = line.fields.get(key, "0")
    return 0.0 if value == "-" else parse_float(value, line.text)


def _failed(status: str, model: str, n: int, message: str) -> FitResult:
    return FitResult(status=status, model=model, engine=ENGINE, n=n, message=message)


def _fit_message(code: str, board_message: str, line: Line | None = None) -> str:
    """Why a collection gave no calibration; `line` (`* result` or `! cal failed`) has the
    coverage and the turn hint of a fit the board refused for its coverage."""
    reason = board_message.split()[:1]
    if code == "invalid_cal" and reason == ["coverage"] and line is not None:
        return coverage_refusal(_number(line, "cov"), line.fields.get("hint", "-"))
    if code == "invalid_cal" and reason == ["uncertain"] and line is not None:
        return uncertain_refusal(_number(line, "perr"))
    try:
        return status_from_name(code).message
    except ValueError:
        return describe_error(code, board_message)


def coverage_refusal(coverage: float, hint: str) -> str:
    """The board's refusal of a fit from too few directions, as advice."""
    turn = f"turn the board so that the field points along its {hint} axis" if hint != "-" else (
        "turn the board through more directions"
    )
    return (
        f"the board refused the fit: its samples cover {100 * coverage:.0f} % of the directions, "
        f"it needs {100 * FAIR_COVERAGE:.0f} %; {turn}, then calibrate again"
    )


def uncertain_refusal(error_deg: float) -> str:
    """The board's refusal of a fit predicted too far off, as advice; below that limit the
    refusal was for samples that scatter more than sensor noise (with the noise-bias
    correction: its noise estimate rejected, docs/MODELS.md "When the board refuses")."""
    if error_deg < ERROR_MAX_DEG:
        return (
            "the board refused the fit: its samples scatter more than sensor noise does "
            "(spikes, or a field that changes as it turns); keep the board away from steel, "
            "magnets and motors, then calibrate again"
        )
    return (
        f"the board refused the fit: its predicted error is {error_deg:.2f} degrees, the limit "
        f"{ERROR_MAX_DEG:g}; the samples scatter too much for their number: collect more of "
        "them, turn the board more slowly, and keep it away from steel, magnets and motors"
    )


def fit_from_stop(reply: Reply) -> BoardFit:
    """The result of `cal stop`: `* result`, `* A_inv`, `* b`, `* residuals`, final ok/err."""
    head = reply.line("result")
    model = head.fields.get("model", "auto")
    n = parse_int(head.fields.get("n", "0"), head.text)
    fs = parse_int(head.fields.get("fs", "0"), head.text)
    if not reply.ok:
        failed = _failed(reply.code, model, n, _fit_message(reply.code, reply.message, head))
        return BoardFit(failed, fs, 0.0, False, None)
    residuals = {}
    if reply.lines("residuals"):
        extra = reply.line("residuals")
        residuals = {m: _number(extra, m) for m in ("sphere", "axis", "full")}
    result = FitResult(
        status=Status.OK.wire_name,
        model=model,
        engine=ENGINE,
        n=n,
        a_inv=np.array(reply.line("A_inv").floats(9)).reshape(3, 3),
        b=np.array(reply.line("b").floats(3)),
        field=_number(head, "field"),
        residual_rms=_number(head, "res"),
        coverage=_number(head, "cov"),
        error_deg=_number(head, "perr"),
        branch=head.fields.get("branch", "lg"),
        reason=head.fields.get("reason", "requested"),
        model_residuals=residuals,
        message=Status.OK.message,
    )
    seq = reply.fields.get("seq")
    saved = reply.fields.get("saved") == "yes"
    return BoardFit(result, fs, _number(head, "field_uT"), saved, int(seq) if seq else None)


def fit_from_event(board: Board, event: Line, requested: str) -> BoardFit:
    """The result of a collection that reached its target: `! cal done|failed`, then `cal get`."""
    status = event.fields.get("status", "numeric")
    model = event.fields.get("model", requested)
    n = parse_int(event.fields.get("n", "0"), event.text)
    fs = parse_int(event.fields.get("fs", "0"), event.text)
    if event.name != "done" or status != Status.OK.wire_name:
        reason = event.fields.get("reason", "")
        return BoardFit(
            _failed(status, model, n, _fit_message(status, reason, event)), fs, 0.0, False, None
        )
    cal = active_cal(board)
    done = cal_fields(event)
    result = FitResult(
        status=Status.OK.wire_name,
        model=model,
        engine=ENGINE,
        n=n,
        a_inv=cal.a_inv,
        b=cal.b,
        field=done.field,
        residual_rms=done.residual_rms,
        coverage=done.coverage,
        error_deg=done.error_deg or 0.0,
        # `! cal done` does not carry the branch and the reason (docs/CLI.md)
        branch="unknown",
        reason="requested" if requested != "auto" else "unknown",
        message=Status.OK.message,
    )
    return BoardFit(result, fs, done.field_ut, done.saved, done.seq)


# ---- the collection ---------------------------------------------------------------------


WARM_UP_NOTE = (
    f" | warm-up: the count starts over (its first {ENG_WARM_UP_N} samples find the centre)"
)


class ProgressView:
    """The status lines of one collection's `p` lines. A count lower than the last one's is
    the board's warm-up starting its sums over (docs/MODELS.md, "Outlier gate"): said so."""

    def __init__(self, target: int) -> None:
        self.target = target
        self.last_n = -1

    def text(self, p: Line) -> str:
        n = parse_int(p.fields.get("n", "0"), p.text)
        restarted = n < self.last_n
        self.last_n = n
        return progress_text(p, self.target) + (WARM_UP_NOTE if restarted else "")


def progress_text(p: Line, target: int) -> str:
    """`p n=N cov=C res=R hint=DIR [gated=G]` as a status line."""
    n = parse_int(p.fields.get("n", "0"), p.text)
    cov = _number(p, "cov")
    res = p.fields.get("res", "-")
    res_text = "-" if res == "-" else f"{100 * parse_float(res, p.text):.2f} %"
    if target:
        done = min(1.0, n / target)
        bar = "#" * int(20 * done) + "." * (20 - int(20 * done))
        count = f"[{bar}] {n}/{target} samples"
    else:
        count = f"{n} samples (Enter or Ctrl-C to stop)"
    gated = parse_int(p.fields.get("gated", "0"), p.text)
    spikes = f" | {gated} spikes kept out" if gated else ""
    return (
        f"{count} | coverage {100 * cov:3.0f} % | residual {res_text} | "
        f"least covered: {p.fields.get('hint', '?')}{spikes}"
    )


def _is_end(line: Line) -> bool:
    return line.tag == "!" and line.name == "cal" and line.args[1:2] in (("done",), ("failed",))


def _end_event(board: Board) -> Line | None:
    """A `! cal done|failed` among the queued or arriving lines, within EVENT_WAIT_S."""
    while (line := board.next_async(EVENT_WAIT_S)) is not None:
        if _is_end(line):
            return line
    return None


def _cal_event(line: Line) -> Line:
    """`! cal done ...` with the word `cal` dropped, so its name is done/failed."""
    return Line(line.text, line.tag, line.words[1:])


def _stop(board: Board, requested: str) -> BoardFit:
    """`cal stop`; if the board just finished by itself, the event that says so."""
    reply = board.command("cal stop", SOLVE_TIMEOUT_S)
    if reply.ok or reply.code != "not_collecting":
        return fit_from_stop(reply)
    event = _end_event(board)
    if event is None:
        raise DeviceError("cal stop", reply.code, reply.message)
    return fit_from_event(board, _cal_event(event), requested)


def collect(board: Board, console: Console, model: str, target: int) -> BoardFit:
    """Start, show progress until the board or the person ends it, return the board's fit."""
    board.check_command(f"cal start {model} {target}")
    console.note(
        "collecting: turn the board slowly through every direction "
        + (
            f"({target} samples; Enter or Ctrl-C stops early)"
            if target
            else "(Enter or Ctrl-C stops)"
        )
    )
    view = ProgressView(target)
    try:
        while True:
            line = board.next_async(0.1)
            if line is not None:
                if _is_end(line):
                    console.end_status()
                    return fit_from_event(board, _cal_event(line), model)
                if line.tag == "p":
                    console.status(view.text(line))
                elif line.tag == "!":
                    console.note(f"board: {line.text[2:]}")
            if console.enter_pressed():
                break
    except KeyboardInterrupt:
        pass
    console.note("stopping: the board solves what it collected")
    return _stop(board, model)


# ---- saving -----------------------------------------------------------------------------


def save_choice(args: argparse.Namespace, console: Console, fit: BoardFit, stored: bool) -> str:
    """'' to save now, else why not."""
    if not fit.ok:
        return "not saved: the fit failed"
    if fit.saved:
        return f"saved by the board (autosave on), seq {fit.seq}"
    if args.save is False:
        return "not saved (--no-save): in use until the board resets"
    replaces = " (replacing the stored calibration)" if stored else ""
    if args.save or args.yes:
        if stored and not args.yes and console.interactive:
            if not console.ask("The board already stores a calibration. Replace it?"):
                return "not saved: the stored calibration is kept"
        return ""
    if console.interactive and console.ask(f"Save this calibration to EEPROM{replaces}?"):
        return ""
    return "not saved (use --save to store it): in use until the board resets"


def result_json(
    fit: BoardFit, verdict: Verdict | None, port: str, noise_bias: bool = False
) -> dict[str, Any]:
    """The `ironfit fit --json` keys, plus what the board adds (`als`: its fits remove the
    noise bias, `* fit als=on`)."""
    return {
        **fit.result.to_json(),
        "als": noise_bias,
        "field_uT": fit.field_ut,
        "fs": fit.fs,
        "saved": fit.saved,
        "seq": fit.seq,
        "verdict": verdict.word if verdict else "",
        "verdict_reasons": list(verdict.reasons) if verdict else [],
        "port": port,
        "scale": 1.0,
        "units": {
            "A_inv": "1 / count (at fs)",
            "b": "count",
            "field": "count",
            "field_uT": "microtesla",
            "fs": "gauss",
            "residual_rms": "fraction of the field",
            "coverage": "fraction of direction bins (72; planar: 12 sectors)",
            "error_deg": "degrees (predicted worst-direction error)",
        },
    }


def summary(fit: BoardFit, verdict: Verdict | None, noise_bias: bool = False) -> str:
    r = fit.result
    how = "" if r.branch == "unknown" else f" ({r.branch}, {r.reason})"
    where = "solved on the board" + (" with ALS" if noise_bias else "")
    head = f"{r.status}: model {r.model}{how}, {where}, {r.n} samples"
    if not r.ok:
        return head
    rows = np.array2string(
        r.a_inv,
        separator=", ",
        prefix="  A_inv = ",
        formatter={"float_kind": lambda v: f"{v: .6e}"},
    )
    lines = [
        head,
        f"  b     = {np.array2string(r.b, precision=2, separator=', ')}  (counts)",
        f"  field = {r.field:.1f} counts = {fit.field_ut:.2f} uT  (at +-{fit.fs} gauss)",
        f"  A_inv = {rows}  (1 / count)",
        f"  residual_rms = {100 * r.residual_rms:.3f} % of the field",
        f"  coverage     = {100 * r.coverage:.1f} % of the direction bins",
        f"  predicted error = {r.error_deg:.2f} degrees in the worst direction",
    ]
    if verdict is not None:
        why = "; ".join(verdict.reasons)
        lines.append(f"  verdict: {verdict.word}" + (f" ({why})" if why else ""))
    return "\n".join(lines)


def one_line(fit: BoardFit, verdict: Verdict) -> str:
    r = fit.result
    return (
        f"fit {r.status}: {r.model}, field {fit.field_ut:.1f} uT, residual "
        f"{100 * r.residual_rms:.2f} %, coverage {100 * r.coverage:.0f} %: {verdict.word}"
    )


# ---- the command -------------------------------------------------------------------------


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_port_arguments(parser)
    parser.add_argument("--model", choices=MODEL_CHOICES, default="auto", help="default: auto")
    parser.add_argument(
        "--samples",
        type=int,
        default=DEFAULT_SAMPLES,
        metavar="N",
        help=f"stop after N samples (default {DEFAULT_SAMPLES}; 0: until Enter or Ctrl-C)",
    )
    save = parser.add_mutually_exclusive_group()
    save.add_argument(
        "--save", dest="save", action="store_true", default=None, help="store a good fit in EEPROM"
    )
    save.add_argument("--no-save", dest="save", action="store_false", help="never store it")
    parser.add_argument(
        "--yes", action="store_true", help="save without asking, also over a stored calibration"
    )
    parser.add_argument("--output", metavar="FILE", help="write the result as JSON to FILE")
    parser.add_argument("--json", action="store_true", help="print the result as one JSON object")
    parser.add_argument(
        "--report",
        metavar="DIR",
        help="also stream the raw samples while collecting and write pictures and "
        "report.html into DIR (docs/PLOTS.md; needs matplotlib)",
    )


def _check(args: argparse.Namespace) -> None:
    if not 0 <= args.samples <= 65535:
        raise InputError(f"--samples: 0..65535 (the board's limit), got {args.samples}")
    if args.yes and args.save is False:
        raise InputError("--yes and --no-save contradict each other")
    if args.report:
        # Before the collection: a report that cannot be written must not cost a calibration.
        from .. import plots, report  # matplotlib is optional: only --report needs it

        plots.require()
        report.prepare_dir(args.report)


def _write_output(path: str, data: dict[str, Any]) -> None:
    try:
        Path(path).write_text(json.dumps(data, indent=2, allow_nan=False) + "\n", encoding="utf-8")
    except OSError as exc:
        raise InputError(f"--output: cannot write {path}: {exc.strerror}") from None


class RawSamples:
    """--report: the board's raw stream while it collects (it keeps no samples itself).

    `stream raw` at the magnetometer's data rate, started just before `cal
    start`, gives about the samples the board sums: the report keeps the first
    n (the stream runs on a little after the collection ends), and the board
    may skip lines when its serial line is busy. Saturated samples, which the
    board does not take, are left out here too.
    """

    def __init__(self, board: Board) -> None:
        self.board = board
        self.rows: list[tuple[float, float, float]] = []
        self.saturated = 0

    def _line(self, line: Line) -> None:
        row = parse_stream_line(line, "raw")
        if row is None:
            return
        if row.saturated:
            self.saturated += 1
        else:
            self.rows.append((float(row.values[0]), float(row.values[1]), float(row.values[2])))

    def __enter__(self) -> RawSamples:
        rate = settings(self.board).get("mag_odr", 50)
        self.board.subscribe("s", self._line)
        self.board.check_command(f"stream raw {rate}")
        return self

    def __exit__(self, *exc: object) -> None:
        self.board.command("stop")
        self.board.subscribe("s", None)

    def array(self, n: int) -> np.ndarray:
        """The first n samples (all of them for a failed fit, n = 0)."""
        rows = self.rows[:n] if n > 0 else self.rows
        return np.array(rows, dtype=float).reshape(-1, 3)


def write_report(args: argparse.Namespace, fit: BoardFit, raw: RawSamples, port: str) -> str:
    """--report: the pictures and report.html of the board's fit; returns the page's path."""
    from .. import exports, report

    r = fit.result
    samples = raw.array(r.n if fit.ok else 0)
    notes = [
        f"pictures: the first {len(samples)} of {len(raw.rows)} raw samples streamed while the "
        f"board collected {r.n} (the board fitted its own exact sums; the stream may skip "
        "samples on a busy line)",
    ]
    if raw.saturated:
        notes.append(f"{raw.saturated} saturated samples left out (the board skips them too)")
    per_count = exports.FS_MGAUSS_PER_COUNT.get(fit.fs)
    files = report.write(
        args.report,
        report.ReportInput(
            title=f"ironfit calibrate on {port}, solved on the board",
            raw=samples,
            result=r,
            units="counts",
            mgauss_per_unit=per_count,
            field_ut=fit.field_ut if fit.ok and fit.field_ut > 0 else None,
            board_coverage=r.coverage if fit.ok else None,
            notes=tuple(notes),
        ),
    )
    return str(files.page)


def calibrate(args: argparse.Namespace, board: Board, console: Console) -> Outcome:
    stored = board_info(board).cal_stored is not None
    progress_off = settings(board).get("progress") == 0
    if progress_off:
        board.check_command("config progress 1")  # the live display needs `p` lines
    raw = RawSamples(board)
    streaming = raw if args.report else contextlib.nullcontext()
    try:
        with streaming:
            fit = collect(board, console, args.model, args.samples)
    finally:
        if progress_off:
            board.command("config progress 0")
    r = fit.result
    verdict = judge(r.residual_rms, r.coverage, fit.field_ut, r.error_deg) if fit.ok else None
    if fit.ok and verdict is not None:
        console.note(one_line(fit, verdict))  # before the save question; the summary goes to stdout
    why_not = save_choice(args, console, fit, stored)
    notes = []
    if not why_not:
        reply = board.check_command("cal save")
        fit = BoardFit(fit.result, fit.fs, fit.field_ut, True, int(reply.fields.get("seq", 0)))
        notes.append(f"saved to EEPROM, seq {fit.seq}")
    else:
        notes.append(why_not)
    noise_bias = board_info(board).als
    data = result_json(fit, verdict, board.name, noise_bias)
    if args.output:
        _write_output(args.output, data)
    if args.report:
        data["report"] = write_report(args, fit, raw, board.name)
        notes.append(f"report: {data['report']}")
    if not fit.ok:
        notes.append(f"ironfit calibrate: {fit.result.status}: {fit.result.message}")
    return Outcome(
        data=data,
        text=summary(fit, verdict, noise_bias),
        exit_code=EXIT_OK if fit.ok else EXIT_FIT_FAILED,
        notes=notes,
    )


def run(args: argparse.Namespace) -> Outcome:
    _check(args)
    with connect(args) as board:
        return calibrate(args, board, Console())
