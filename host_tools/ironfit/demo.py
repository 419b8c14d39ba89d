"""The demo (`make demo`, docs/DEMO.md): a whole calibration on the simulated board, checked.

    python -m ironfit.demo [--board uno|mega] [--out DIR] [--samples N] [--seed S]

A synthetic distorted field (known hard and soft iron) plays in the virtual
LSM303D; the host starts a calibration on the board and shows its progress;
the board sums the samples' moments (no sample buffer), solves in float32 and
saves to EEPROM; the board is reset and streams calibrated unit vectors. Then
the board's result is compared with the NumPy reference on exactly the
samples it summed (found by its 35 exact moment sums) and with the truth, and
a before/after picture is written. Exit status 0 when every check passes, 1
when one fails, 2 when something is missing (the harness, the firmware).
"""

from __future__ import annotations

import argparse
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from . import metrics, plots, simulator, synth
from .commands.calibrate import BoardFit, collect, judge, one_line
from .commands.info import ActiveCal, active_cal, board_info
from .commands.stream import parse_stream_line
from .commands.verify import board_sums, reference_fit
from .device import Board, Line
from .errors import EXIT_BAD_INPUT, EXIT_FIT_FAILED, EXIT_OK, IronfitError
from .ports import Console, open_serial
from .result import FitResult
from .simulator import SimOptions, Simulator

DEFAULT_OUT = simulator.REPO / "build" / "demo"
DEFAULT_SAMPLES = 1000  # 20 s of the board's clock at 50 Hz
STREAM_LINES = 250  # 5 s at 50 Hz
RECORDING_ROWS = 3000  # the synthetic field plays in a loop
MGAUSS_PER_COUNT = 0.080  # +-2 gauss, the firmware's default full scale
STEPS = 7
# A clearly distorted field: soft-iron axes (relative; random directions) and hard iron
# up to this many counts per axis, well inside the int16 range.
SOFT_IRON_AXES = (1.35, 1.0, 0.8)
MAX_HARD_IRON = 2500.0  # counts

# The checks: a compass error against the truth, and the core's agreement with the
# reference (docs/MODELS.md; the limits `ironfit verify` judges with).
MAX_WORST_DIRECTION_DEG = 0.5
CORE_TOLERANCE = 1e-4  # |db| / field and ||dA_inv||_F / ||A_inv||_F


class DemoError(IronfitError):
    """A check of the demo failed."""

    status = "demo_failed"
    exit_code = EXIT_FIT_FAILED


@dataclass(frozen=True)
class Check:
    name: str
    before: str  # the raw samples, uncalibrated
    board: str
    reference: str
    limit: str
    ok: bool | None  # None: shown, not judged


class Demo:
    """The steps, in order; each prints what it did."""

    def __init__(self, board: str, out: Path, samples: int, seed: int) -> None:
        self.board_name = board
        self.out = out
        self.samples = samples
        self.seed = seed
        self.console = Console()
        self.step_no = 0
        self.als = False  # the board's fits remove the noise bias (read from `info` in run)

    def step(self, text: str) -> None:
        self.step_no += 1
        self.console.data(f"[{self.step_no}/{STEPS}] {text}")

    def detail(self, text: str) -> None:
        self.console.data(f"      {text}")

    # --- 1: the field ---------------------------------------------------------------

    def make_field(self) -> synth.Synthetic:
        options = synth.SynthOptions(
            n=RECORDING_ROWS, seed=self.seed, axes=SOFT_IRON_AXES, max_hard_iron=MAX_HARD_IRON
        )
        field = synth.generate(options)
        self.recording = self.out / "field.csv"
        synth.write(field, self.recording)
        t = field.truth
        axes = np.linalg.svd(t.soft_iron, compute_uv=False)
        self.step(f"a distorted field with a known truth: {self.recording}")
        self.detail(
            f"{RECORDING_ROWS} orientations over the whole sphere, field {t.field:.0f} counts "
            f"({t.field * MGAUSS_PER_COUNT / 10:.1f} uT), hard iron "
            f"[{', '.join(f'{v:.0f}' for v in t.b)}] counts, soft iron axes "
            f"{' : '.join(f'{a:.3f}' for a in axes)}, noise {100 * options.noise:.1f} % per axis"
        )
        return field

    # --- 2: the board ---------------------------------------------------------------

    def start_board(self) -> Simulator:
        eeprom = self.out / "board.eeprom"
        eeprom.unlink(missing_ok=True)  # a board fresh from the factory
        options = SimOptions(
            firmware=simulator.board_firmware(self.board_name),
            data=self.recording,
            loop=True,
            eeprom=eeprom,
        )
        sim = Simulator(options).start()
        self.step(
            f"the simulated board: {sim.info['mcu']} running {simulator.firmware_path(options)}"
        )
        self.detail(f"serial port {sim.port}; its sensor plays {self.recording.name} in a loop")
        return sim

    def connect(self, sim: Simulator) -> Board:
        board = Board(open_serial(sim.port), sim.port)
        board.handshake()
        return board

    # --- 3: calibrate ----------------------------------------------------------------

    def calibrate(self, board: Board) -> BoardFit:
        self.step(
            f"calibrating on the board: {self.samples} samples, summed as exact moments "
            "(no sample buffer), solved in float32"
        )
        fit = collect(board, self.console, "auto", self.samples)
        if not fit.ok:
            raise DemoError(f"the board's fit failed: {fit.result.status}: {fit.result.message}")
        r = fit.result
        self.detail(one_line(fit, judge(r.residual_rms, r.coverage, fit.field_ut, r.error_deg)))
        seq = board.check_command("cal save").fields.get("seq", "?")
        self.detail(f"saved to EEPROM (seq {seq})")
        return fit

    # --- 4: the samples it summed ------------------------------------------------------

    def samples_summed(self, board: Board, rows: np.ndarray) -> np.ndarray:
        sums = board_sums(board)
        taken = simulator.rows_summed(rows, sums)
        if taken is None:
            raise DemoError(
                f"no run of {self.recording.name}'s rows has the board's {sums.n} exact sums "
                "(did the board lose a sample?)"
            )
        self.step(
            f"the samples the board summed: {sums.n} consecutive rows of {self.recording.name}"
        )
        self.detail("found by the board's 35 exact moment sums (`cal sums`), equal to the host's")
        return taken

    # --- 5: reset ----------------------------------------------------------------------

    def reset(self, sim: Simulator, board: Board, saved: ActiveCal) -> None:
        sim.reset()  # the reset button: the firmware starts again, RAM is of no use
        boot = _next_event(board, "boot")
        after = active_cal(board)
        same = np.array_equal(after.a_inv, saved.a_inv) and np.array_equal(after.b, saved.b)
        self.step(f"reset: the board boots with cal={boot.fields.get('cal', '?')}")
        if not (same and boot.fields.get("cal") == "stored"):
            raise DemoError("after the reset the board does not use the calibration it saved")
        self.detail(f"in use: {after.fields.model} from EEPROM, seq {after.fields.seq}")

    # --- 6: stream -----------------------------------------------------------------------

    def stream_unit(self, board: Board) -> np.ndarray:
        board.check_command("stream unit 50")
        vectors = []
        deadline = time.monotonic() + 60
        while len(vectors) < STREAM_LINES and time.monotonic() < deadline:
            line = board.next_async(1.0)
            row = parse_stream_line(line, "unit") if line is not None else None
            if row is not None:
                vectors.append([float(v) for v in row.values[1:]])
        board.check_command("stop")
        h = np.array(vectors).reshape(-1, 3)
        norms = np.linalg.norm(h, axis=1)
        self.step(f"streaming calibrated unit vectors (`stream unit`): {len(h)} lines")
        self.detail(f"|h| = {norms.mean():.4f} +- {norms.std():.4f} (1 = the field)")
        return h

    # --- 7: compare -------------------------------------------------------------------------

    def compare(
        self, fit: BoardFit, taken: np.ndarray, truth: synth.Truth, streamed: np.ndarray
    ) -> list[Check]:
        ref = reference_fit(taken, "auto", self.als)
        board = fit.result
        which = "the NumPy ALS reference" if self.als else "the NumPy reference"
        self.step(f"the board against {which} (same {len(taken)} samples) and truth")
        checks = comparison(board, ref, truth, taken, streamed)
        for line in table(checks):
            self.detail(line)
        return checks

    def picture(self, fit: BoardFit, taken: np.ndarray) -> Path:
        raw = taken.astype(float)
        calibrated = fit.result.calibrate(raw)
        path = plots.before_after(raw, calibrated, fit.result, self.out / "before_after.png")
        plots.field_histogram(
            plots.sphere_normalised(raw),
            plots.calibrated_norms(calibrated),
            self.out / "field_hist.png",
        )
        return path

    # --- all of it --------------------------------------------------------------------------

    def run(self) -> int:
        plots.require()  # before any work: the picture needs matplotlib
        self.out.mkdir(parents=True, exist_ok=True)
        started = time.monotonic()
        self.console.data(
            f"ironfit demo: a calibration on the simulated {self.board_name}, checked against "
            "the NumPy reference and the truth"
        )
        field = self.make_field()
        sim = self.start_board()
        try:
            board = self.connect(sim)
            try:
                self.als = board_info(board).als  # the reference it is judged against
                fit = self.calibrate(board)
                saved = active_cal(board)
                taken = self.samples_summed(board, field.mag)
                self.reset(sim, board, saved)
                streamed = self.stream_unit(board)
            finally:
                board.port.close()  # type: ignore[attr-defined]
        finally:
            sim.stop()
        checks = self.compare(fit, taken, field.truth, streamed)
        path = self.picture(fit, taken)
        self.console.data(f"picture: {path} (raw samples with the fitted ellipsoid | calibrated)")
        self.console.data(f"         {self.out / 'field_hist.png'} (|h| before and after)")
        failed = [c.name for c in checks if c.ok is False]
        took = time.monotonic() - started
        if failed:
            self.console.data(f"FAILED ({took:.0f} s): {', '.join(failed)}")
            return EXIT_FIT_FAILED
        self.console.data(
            f"ok ({took:.0f} s): the board's calibration recovers the truth and agrees with the "
            "reference"
        )
        return EXIT_OK


def _next_event(board: Board, name: str, timeout: float = 10.0) -> Line:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        line = board.next_async(0.5)
        if line is not None and line.tag == "!" and line.name == name:
            return line
    raise DemoError(f"no `! {name}` line from the board within {timeout:.0f} s")


# ---- the comparison ----------------------------------------------------------------------------


def spread_percent(norms: np.ndarray) -> float:
    """Standard deviation of |h| relative to its mean, percent."""
    return float(100 * np.std(norms) / np.mean(norms))


def comparison(
    board: FitResult, ref: FitResult, truth: synth.Truth, taken: np.ndarray, streamed: np.ndarray
) -> list[Check]:
    """The raw samples, the board's fit and the reference's, against the truth and each
    other, on the samples the board summed (the stream: other samples, after the reset)."""
    if not ref.ok:
        raise DemoError(f"the reference fit failed: {ref.status}: {ref.message}")
    m = taken.astype(float)
    fits = (board, ref)
    raw_worst = metrics.worst_direction_error_deg(np.eye(3), np.zeros(3), truth.a, truth.b)
    worst = [metrics.worst_direction_error_deg(r.a_inv, r.b, truth.a, truth.b) for r in fits]
    b_err = [float(np.linalg.norm(r.b - truth.b)) for r in fits]
    db = float(np.linalg.norm(board.b - ref.b) / ref.field)
    da = float(np.linalg.norm(board.a_inv - ref.a_inv) / np.linalg.norm(ref.a_inv))
    spread = [spread_percent(np.linalg.norm(r.calibrate(m), axis=1)) for r in fits]
    limit = f"<= {CORE_TOLERANCE:g}"
    return [
        Check("model", "-", board.model, ref.model, "same", board.model == ref.model),
        Check(
            "worst-direction error vs truth",
            f"{raw_worst:.1f} deg",
            *(f"{w:.3f} deg" for w in worst),
            f"<= {MAX_WORST_DIRECTION_DEG:g} deg",
            max(worst) <= MAX_WORST_DIRECTION_DEG,
        ),
        Check(
            "b error vs truth (counts)",
            f"{np.linalg.norm(truth.b):.0f}",
            *(f"{e:.1f} ({100 * e / truth.field:.2f} % of field)" for e in b_err),
            "-",
            None,
        ),
        Check("|b - b_ref| / field", "", f"{db:.1e}", "", limit, db <= CORE_TOLERANCE),
        Check("||dA_inv||_F / ||A_ref||_F", "", f"{da:.1e}", "", limit, da <= CORE_TOLERANCE),
        Check(
            "|h| spread (std / mean)",
            f"{spread_percent(np.linalg.norm(m, axis=1)):.1f} %",
            *(f"{v:.2f} %" for v in spread),
            "-",
            None,
        ),
        Check(
            "|h| spread, streamed by the board",
            "",
            f"{spread_percent(np.linalg.norm(streamed, axis=1)):.2f} %",
            "",
            "-",
            None,
        ),
    ]


def table(checks: list[Check]) -> list[str]:
    heads = ("check", "raw samples", "board (float32)", "reference (float64)", "limit", "ok")
    rows = [heads] + [
        (c.name, c.before, c.board, c.reference, c.limit,
         "-" if c.ok is None else "yes" if c.ok else "NO")
        for c in checks
    ]  # fmt: skip
    widths = [max(len(r[i]) for r in rows) for i in range(len(heads))]
    return ["  ".join(v.ljust(w) for v, w in zip(r, widths)).rstrip() for r in rows]


# ---- the command line ------------------------------------------------------------------------


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(
        prog="python -m ironfit.demo",
        description="A calibration on the simulated board, checked against the NumPy "
        "reference and the truth (docs/DEMO.md).",
    )
    add = parser.add_argument
    add("--board", choices=simulator.BOARDS, default=simulator.DEFAULT_BOARD,
        help=f"the simulated board (default {simulator.DEFAULT_BOARD})")  # fmt: skip
    add("--out", type=Path, default=DEFAULT_OUT, help=f"where the files go (default {DEFAULT_OUT})")
    add("--samples", type=int, default=DEFAULT_SAMPLES,
        help=f"samples the board collects (default {DEFAULT_SAMPLES})")  # fmt: skip
    add("--seed", type=int, default=7, help="seed of the synthetic field")
    args = parser.parse_args(argv)
    if not 100 <= args.samples <= 65535:
        parser.error(f"--samples: 100..65535, got {args.samples}")
    return args


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    try:
        return Demo(args.board, args.out, args.samples, args.seed).run()
    except DemoError as exc:
        print(f"ironfit demo: FAILED: {exc}", file=sys.stderr)
        return exc.exit_code
    except IronfitError as exc:
        print(f"ironfit demo: error: {exc}", file=sys.stderr)
        return exc.exit_code or EXIT_BAD_INPUT
    except KeyboardInterrupt:
        print("ironfit demo: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
