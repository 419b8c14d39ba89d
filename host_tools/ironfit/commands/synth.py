"""`ironfit synth OUT.csv`: write a synthetic recording and its truth (OUT.truth.json)."""

from __future__ import annotations

import argparse
from collections.abc import Callable
from dataclasses import fields

from .. import synth
from ..errors import InputError
from . import Outcome

HELP = "write a synthetic recording with a known calibration"
DESCRIPTION = """\
Write a synthetic recording OUT.csv (the recording format of docs/CSV.md:
mx,my,mz,ax,ay,az int16 counts and the true heading_deg) and its truth
OUT.truth.json (A and b with m = A h + b, |h| = 1, in counts; the field; the
soft-iron matrix; every option). Frames and signs: docs/CSV.md.

Soft iron: random axis lengths with ratio up to --max-ratio along random axes,
or --axes (with --rotation none: along the body axes), or a full --soft-iron
matrix. Hard iron: --hard-iron, or random within +-max-hard-iron counts.
A misaligned magnetometer chip: --misalignment DEG (about a random axis, or
--misalignment-axis).
"""
DEFAULTS = synth.SynthOptions()


def _numbers(count: int) -> Callable[[str], tuple[float, ...]]:
    """argparse type: `count` comma-separated numbers."""

    def parse(text: str) -> tuple[float, ...]:
        try:
            values = tuple(float(v) for v in text.split(","))
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected {count} numbers, got {text!r}") from None
        if len(values) != count:
            raise argparse.ArgumentTypeError(f"expected {count} numbers, got {len(values)}")
        return values

    parse.__name__ = f"{count} comma-separated numbers"
    return parse


def add_arguments(parser: argparse.ArgumentParser) -> None:
    d = DEFAULTS
    add = parser.add_argument
    add("out", metavar="OUT.csv", help="recording to write (truth beside it: OUT.truth.json)")
    add("-n", type=int, default=d.n, help=f"samples (default {d.n})")
    add("--seed", type=int, default=d.seed, help=f"random seed (default {d.seed})")
    add(
        "--field",
        type=float,
        default=d.field,
        metavar="COUNTS",
        help=f"field magnitude in counts (default {d.field:g} = 480 mgauss at +-2 gauss)",
    )
    add(
        "--inclination",
        type=float,
        default=d.inclination_deg,
        metavar="DEG",
        help=f"field dip below the horizon, degrees (default {d.inclination_deg:g})",
    )
    add(
        "--max-ratio",
        type=float,
        default=d.max_ratio,
        metavar="R",
        help=f"random soft iron: longest / shortest axis at most R (default {d.max_ratio:g})",
    )
    add(
        "--axes",
        type=_numbers(3),
        metavar="A,B,C",
        help="soft-iron axis lengths (relative; scaled to determinant 1)",
    )
    add(
        "--rotation",
        choices=("random", "none"),
        default=d.rotation,
        help="soft-iron axes: random directions or the body axes (default random)",
    )
    add(
        "--soft-iron",
        type=_numbers(9),
        metavar="M00,...,M22",
        help="soft-iron matrix W (row-major, A = field x W); overrides --axes",
    )
    add("--hard-iron", type=_numbers(3), metavar="X,Y,Z", help="hard iron in counts")
    add(
        "--max-hard-iron",
        type=float,
        default=d.max_hard_iron,
        metavar="COUNTS",
        help=f"random hard iron: each axis within +-COUNTS (default {d.max_hard_iron:g})",
    )
    add(
        "--noise",
        type=float,
        default=d.noise,
        metavar="F",
        help=f"magnetometer noise per axis, fraction of the field (default {d.noise:g})",
    )
    add(
        "--accel-noise",
        type=float,
        default=d.accel_noise,
        metavar="F",
        help=f"accelerometer noise per axis, fraction of 1 g (default {d.accel_noise:g})",
    )
    add(
        "--coverage",
        choices=synth.COVERAGES,
        default=d.coverage,
        help="orientations: sphere (all), hemisphere (tilt <= 90 deg), band (tilt <= 30 deg), "
        "yaw (level, yaw only); default sphere",
    )
    add(
        "--outliers",
        type=float,
        default=d.outliers,
        metavar="F",
        help="fraction of samples with a spike of 1..3 x field added (default 0)",
    )
    add(
        "--misalignment",
        type=float,
        default=d.misalignment_deg,
        metavar="DEG",
        help="magnetometer chip rotated by DEG degrees against the accelerometer / body axes "
        "(default 0)",
    )
    add(
        "--misalignment-axis",
        type=_numbers(3),
        metavar="X,Y,Z",
        help="axis of that rotation in the body frame (default: random)",
    )
    add("--json", action="store_true", help="print the truth as one JSON object")


def options_from(args: argparse.Namespace) -> synth.SynthOptions:
    names = {f.name for f in fields(synth.SynthOptions)}
    given = {k: v for k, v in vars(args).items() if k in names}
    given["inclination_deg"] = args.inclination
    given["misalignment_deg"] = args.misalignment
    return synth.SynthOptions(**given)


def run(args: argparse.Namespace) -> Outcome:
    opts = options_from(args)
    try:
        recording = synth.generate(opts)
    except ValueError as exc:
        raise InputError(f"ironfit synth: {exc}") from None
    try:
        truth_file = synth.write(recording, args.out)
    except OSError as exc:
        raise InputError(f"{args.out}: cannot write: {exc.strerror}") from None
    truth = recording.truth
    notes = [f"wrote {args.out} ({opts.n} samples) and {truth_file}"]
    if truth.clipped_samples:
        notes.append(f"warning: {truth.clipped_samples} samples clipped to the int16 range")
    data = {"status": "ok", "csv": str(args.out), "truth_file": str(truth_file), **truth.to_json()}
    return Outcome(data=data, notes=notes)
