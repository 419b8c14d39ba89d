"""`ironfit fit FILE.csv`: calibrate a recording on the host (NumPy reference or C core)."""

from __future__ import annotations

import argparse
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from .. import align, als, csvio, reference
from ..errors import EXIT_BAD_INPUT, EXIT_FIT_FAILED, EXIT_OK, CoreLibraryError, InputError
from ..result import MODEL_CHOICES, FitResult
from ..status import BAD_INPUT
from . import Outcome

HELP = "fit a recording (CSV) and print the calibration"
DESCRIPTION = """\
Fit a hard-iron / soft-iron calibration to the magnetometer samples of a CSV
recording (format: docs/CSV.md; math: docs/MODELS.md).

Engines: numpy (float64 reference, from the samples) or c (the board's float32
core, from exact moment sums; needs `make core-lib` and integer int16 counts,
at most 65,535 samples). Results are in input units: file values times --scale.
--als removes the noise bias first (adjusted least squares, as the Mega
firmware does; int16 counts with either engine). --gate first keeps out what
the board's sensor collection would (its warm-up and outlier gate: spikes),
then fits the rest (int16 counts; needs `make core-lib`).

Exit status: 0 ok, 1 the fit failed (status says why), 2 bad usage or input.
"""
ENGINES = ("numpy", "c")
NO_ENGINE = "no_engine"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("file", metavar="FILE.csv", help="recording to fit")
    parser.add_argument(
        "--columns",
        metavar="I,J,K",
        help="magnetometer x,y,z columns: 0-based indices or header names "
        "(default: mx,my,mz by name; else 3 columns -> 0,1,2, 9 columns -> 6,7,8)",
    )
    parser.add_argument(
        "--scale",
        type=float,
        default=1.0,
        metavar="S",
        help="multiply the chosen columns by S first, e.g. 0.080 for mgauss (default 1: counts)",
    )
    parser.add_argument("--model", choices=MODEL_CHOICES, default="auto", help="default: auto")
    parser.add_argument("--engine", choices=ENGINES, default="numpy", help="default: numpy")
    parser.add_argument(
        "--als",
        action="store_true",
        help="remove the noise bias first (adjusted least squares: the Mega firmware's fit; "
        "needs int16 counts)",
    )
    parser.add_argument(
        "--gate",
        action="store_true",
        help="keep out the samples the board's sensor collection would (its warm-up and "
        "outlier gate: docs/MODELS.md, 'Outlier gate'), then fit the rest; needs int16 counts",
    )
    parser.add_argument("--json", action="store_true", help="print one JSON object (docs/CLI.md)")
    parser.add_argument(
        "--align",
        action="store_true",
        help="also estimate the rotation between the calibrated field and the accelerometer "
        "(docs/MODELS.md, 'Accelerometer alignment (host)'); needs accelerometer columns",
    )
    parser.add_argument(
        "--accel-columns",
        metavar="I,J,K",
        help="accelerometer x,y,z columns for --align (default: ax,ay,az by name; "
        "9 columns -> 3,4,5)",
    )
    parser.add_argument(
        "--report",
        metavar="DIR",
        help="also write pictures and report.html into DIR (docs/PLOTS.md; needs matplotlib)",
    )


@dataclass(frozen=True)
class Gate:
    """--gate: what the board's sensor collection of the recording kept out."""

    gated: int  # samples its outlier gate refused (spikes)
    dropped: int  # samples its warm-up took first and dropped
    taken: int  # samples fitted

    def to_json(self) -> dict[str, int]:
        return {"gated": self.gated, "dropped": self.dropped, "taken": self.taken}


def fit_file(
    path: str,
    columns: str | None,
    scale: float,
    model: str,
    engine: str,
    noise_bias: bool = False,
    gate: bool = False,
) -> tuple[FitResult, Gate | None]:
    """The fit of one recording, and with `gate` what the board's intake kept out;
    InputError or CoreLibraryError if it cannot be attempted.

    `noise_bias`: remove it first (ALS), as the firmware built with IFIT_ALS does.
    """
    samples = csvio.read_samples(path, columns, scale)
    if gate or engine == "c":
        from .. import core  # loads the shared library only when asked for
    kept: Gate | None = None
    if gate:
        run = core.engine_collect(samples.raw_int16("--gate (the board's engine)"), model,
                                  als=noise_bias)
        kept = Gate(len(run.gated), run.dropped, run.taken)
        samples = samples.subset(list(run.rows))
    if engine == "c":
        return core.fit(samples.raw_int16(), model, samples.scale, als=noise_bias), kept
    if noise_bias:
        raw = samples.raw_int16("--als (exact moment sums)")
        return _scaled(als.board_reference(raw, model), samples.scale), kept
    return reference.fit(samples.values, model), kept


def _scaled(result: FitResult, scale: float) -> FitResult:
    """A fit of raw counts in input units (a uniform scale changes no direction)."""
    if not result.ok or scale == 1.0:
        return result
    return replace(result, a_inv=result.a_inv / scale, b=result.b * scale,
                   field=result.field * scale)


def run(args: argparse.Namespace) -> Outcome:
    if args.report:
        _report_ready(args.report)
    try:
        # --align: the accelerometer columns are checked before any fit is attempted.
        accel = csvio.read_accel(args.file, args.accel_columns) if args.align else None
        result, kept = fit_file(
            args.file, args.columns, args.scale, args.model, args.engine, args.als, args.gate
        )
    except InputError as exc:
        return _refused(args, BAD_INPUT, str(exc))
    except CoreLibraryError as exc:
        return _refused(args, NO_ENGINE, str(exc))
    data = {**result.to_json(), **_context(args)}
    notes = [] if result.ok else [f"ironfit fit: {result.status}: {result.message}"]
    text = summary(result, args.scale, args.als)
    if kept is not None:
        data["gate"] = kept.to_json()
        text += (
            f"\n  gate: {kept.gated} spikes kept out, the warm-up's {kept.dropped} first samples "
            f"dropped, {kept.taken} fitted (as the board's sensor collection)"
        )
    exit_code = EXIT_OK if result.ok else EXIT_FIT_FAILED
    if accel is not None and result.ok:
        data["alignment"], line = alignment_of(args, result, accel)
        text += "\n" + line
        if data["alignment"]["status"] != "ok":
            notes.append(f"ironfit fit --align: {data['alignment']['message']}")
            exit_code = EXIT_FIT_FAILED
    if args.report:
        data["report"] = write_report(args, result)
        notes.append(f"report: {data['report']}")
    return Outcome(data=data, text=text, exit_code=exit_code, notes=notes)


def alignment_of(
    args: argparse.Namespace, result: FitResult, accel: np.ndarray
) -> tuple[dict[str, Any], str]:
    """--align: the JSON `alignment` object and a summary line (or the refusal)."""
    samples = csvio.read_samples(args.file, args.columns, args.scale)
    try:
        found = align.estimate_for(result, samples.values, accel)
    except align.AlignmentError as exc:
        return {"status": exc.reason, "message": str(exc)}, f"  align: {exc.reason}"
    aligned = align.align_calibration(result, found)
    obj = {"status": "ok", "message": "", **found.to_json()}
    obj["A_inv_aligned"] = aligned.a_inv.tolist()
    line = (
        f"  align: R turns {found.angle_deg:.3f} deg, dip {found.dip_deg:.3f} deg "
        f"(residual {found.residual_deg:.3f} deg, weakest axis +-{found.sigma_deg:.3f} deg); "
        "A_inv_aligned = R A_inv (--json)"
    )
    return obj, line


def _report_ready(out_dir: str) -> None:
    """Fail before fitting if the report cannot be written (no matplotlib, no directory)."""
    from .. import plots, report  # matplotlib is optional: only --report needs it

    plots.require()
    report.prepare_dir(out_dir)


def write_report(args: argparse.Namespace, result: FitResult) -> str:
    """--report: the pictures and report.html of this fit; returns the page's path."""
    from .. import report

    samples = csvio.read_samples(args.file, args.columns, args.scale)
    per_count = report.recorded_mgauss_per_count(args.file)
    unit = "counts" if args.scale == 1.0 else f"counts x {args.scale:g}"
    if per_count is None:
        note = "the recording does not state its sensitivity: the field is shown in counts only"
    else:
        note = f"sensitivity from the recording's comments: {per_count:g} mgauss per count"
    files = report.write(
        args.report,
        report.ReportInput(
            title=f"ironfit fit {args.file} ({args.engine} engine)",
            raw=samples.values,
            result=result,
            units=unit,
            mgauss_per_unit=None if per_count is None else per_count / args.scale,
            notes=(note,),
        ),
    )
    return str(files.page)


def _context(args: argparse.Namespace) -> dict[str, Any]:
    return {
        "file": args.file,
        "scale": args.scale,
        "als": args.als,
        "units": {
            "input_unit": "file value x scale" if args.scale != 1.0 else "file value (raw count)",
            "A_inv": "1 / input unit",
            "b": "input unit",
            "field": "input unit",
            "residual_rms": "fraction of the field",
            "coverage": "fraction of direction bins (72; planar: 12 sectors)",
        },
    }


def _refused(args: argparse.Namespace, status: str, message: str) -> Outcome:
    """No fit was attempted: the full --json object with zeros, and exit 2."""
    empty = FitResult(status=status, model=args.model, engine=args.engine, n=0, message=message)
    return Outcome(
        data={**empty.to_json(), **_context(args)},
        exit_code=EXIT_BAD_INPUT,
        notes=[f"ironfit: error: {message}"],
    )


def _sci(value: float) -> str:
    return f"{value: .6e}"


def summary(result: FitResult, scale: float, noise_bias: bool = False) -> str:
    """A few lines for a person reading the terminal."""
    head = f"{result.status}: model {result.model} ({result.branch}, {result.reason}), "
    head += f"{result.engine} engine{' with ALS' if noise_bias else ''}, {result.n} samples"
    if not result.ok:
        return head  # the message goes to stderr
    unit = "counts" if scale == 1.0 else f"counts x {scale:g}"
    rows = np.array2string(
        result.a_inv, separator=", ", prefix="  A_inv = ", formatter={"float_kind": _sci}
    )
    lines = [
        head,
        f"  b     = {np.array2string(result.b, precision=4, separator=', ')}  ({unit})",
        f"  field = {result.field:.4f}  ({unit})",
        f"  A_inv = {rows}  (1 / ({unit}))",
        f"  residual_rms = {100 * result.residual_rms:.3f} % of the field",
        f"  coverage     = {100 * result.coverage:.1f} % of the direction bins",
        f"  predicted error = {result.error_deg:.2f} degrees in the worst direction",
    ]
    if result.model_residuals:
        parts = ", ".join(f"{m} {100 * r:.3f} %" for m, r in result.model_residuals.items())
        lines.append(f"  auto: residual_rms per model: {parts} (0 = failed)")
    return "\n".join(lines)
