"""A calibration report: the pictures of ironfit.plots and a short HTML page (docs/PLOTS.md).

`ironfit fit --report DIR` and `ironfit calibrate --report DIR` write into DIR:

  report.html       model, A_inv, b, field (counts, and uT when the sensitivity is known),
                    residual, coverage, the verdict and its reasons, which way to turn the
                    board when directions are missing
  before_after.png, coverage.png, field_hist.png   (ironfit.plots)

The page is self-contained: inline style, images by relative name, no
scripts or external assets, so DIR can be zipped, mailed or opened offline.
The verdict is the one predicate of `ironfit calibrate` (commands.calibrate.judge).
"""

from __future__ import annotations

import datetime
import html
import re
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from . import __version__, coverage, plots
from .commands.calibrate import EARTH_FIELD_UT, GOOD_COVERAGE, judge
from .errors import InputError
from .exports import UT_PER_MGAUSS
from .result import FitResult

PAGE = "report.html"
HINT_CONE_COS = 0.5  # bins within 60 degrees of an axis count towards it
# Where a mid-latitude northern field (north, dipping steeply down) lies, per sensor axis
# the user should aim along it: what to do with the board.
TURN_EXAMPLES = {
    "+x": "point its +x edge at the floor, a little to the north",
    "-x": "point its -x edge at the floor, a little to the north",
    "+y": "point its +y edge at the floor, a little to the north",
    "-y": "point its -y edge at the floor, a little to the north",
    "+z": "turn it upside down, top face towards the floor",
    "-z": "lay it flat, top face up",
}
SENSOR_AXES = {
    "+x": (1.0, 0.0, 0.0),
    "-x": (-1.0, 0.0, 0.0),
    "+y": (0.0, 1.0, 0.0),
    "-y": (0.0, -1.0, 0.0),
    "+z": (0.0, 0.0, 1.0),
    "-z": (0.0, 0.0, -1.0),
}
_MGAUSS_PER_COUNT = re.compile(r"([0-9]*\.?[0-9]+)\s*mgauss per count")


@dataclass(frozen=True)
class ReportInput:
    """What a report is about."""

    title: str  # e.g. "ironfit fit rec.csv"
    raw: np.ndarray  # the samples pictured, n x 3, input units
    result: FitResult  # the calibration (engine numpy, c or board)
    units: str = "counts"  # name of the input unit
    mgauss_per_unit: float | None = None  # sensitivity of one input unit; None: unknown
    field_ut: float | None = None  # given by the source (the board); else from the sensitivity
    board_coverage: float | None = None  # the board's running estimate, for calibrate
    notes: Sequence[str] = field(default_factory=tuple)  # provenance, caveats


@dataclass(frozen=True)
class ReportFiles:
    page: Path
    pictures: plots.PlotFiles | None  # None: no sample to draw


# ---- what the numbers say ------------------------------------------------------------------


def field_ut(inp: ReportInput) -> float | None:
    if inp.field_ut is not None:
        return inp.field_ut
    if inp.mgauss_per_unit is None or not inp.result.ok:
        return None
    return inp.result.field * inp.mgauss_per_unit * UT_PER_MGAUSS


def host_coverage(inp: ReportInput) -> float:
    """The host's coverage of the pictured samples: each calibrated sample binned."""
    h = plots.directions(inp.raw, inp.result)
    return coverage.coverage_fraction(h, planar=inp.result.model == "planar")


def verdict(
    residual_rms: float, coverage_value: float, field_value_ut: float | None,
    error_deg: float = 0.0,
) -> tuple[str, list[str]]:
    """`ironfit calibrate`'s verdict; with the field unknown, its field check is skipped."""
    if field_value_ut is not None:
        v = judge(residual_rms, coverage_value, field_value_ut, error_deg)
        return v.word, list(v.reasons)
    low, high = EARTH_FIELD_UT
    v = judge(residual_rms, coverage_value, (low + high) / 2, error_deg)  # a field that passes
    return v.word, [*v.reasons, "field strength not judged: the sensitivity is unknown"]


def _bin_centres() -> np.ndarray:
    """Unit vector at the middle of each of the 72 bins, in bin order."""
    band = np.repeat(np.arange(coverage.BANDS), coverage.SECTORS)
    sector = np.tile(np.arange(coverage.SECTORS), coverage.BANDS)
    z = -1.0 + (band + 0.5) * 2.0 / coverage.BANDS
    az = np.radians((sector + 0.5) * 360.0 / coverage.SECTORS)
    r = np.sqrt(1.0 - z * z)
    return np.column_stack([r * np.cos(az), r * np.sin(az), z])


def emptiest_axis(h: np.ndarray) -> tuple[str, int, int] | None:
    """The sensor axis whose neighbourhood (bins within 60 degrees) is emptiest:
    (axis, empty bins, bins there); None when no bin is empty."""
    empty = plots.bin_counts(h).ravel() == 0
    if not empty.any():
        return None
    centres = _bin_centres()
    best: tuple[str, int, int] | None = None
    for name, axis in SENSOR_AXES.items():
        near = centres @ np.array(axis) > HINT_CONE_COS
        score = int(np.count_nonzero(empty & near))
        if best is None or score > best[1]:
            best = (name, score, int(np.count_nonzero(near)))
    return best


def empty_sectors(h: np.ndarray) -> list[int]:
    """Azimuth sectors (30 degrees each) no sample falls in, for planar data."""
    return [int(s) for s in np.flatnonzero(plots.bin_counts(h).sum(axis=0) == 0)]


def turn_hint(inp: ReportInput) -> str:
    """Which way to turn the board to fill the empty directions ('' when enough are seen)."""
    h = plots.directions(inp.raw, inp.result)
    if inp.result.model == "planar":
        missing = empty_sectors(h)
        if not missing:
            return ""
        spans = ", ".join(f"{30 * s}-{30 * s + 30}" for s in missing)
        return (
            f"turn the board further about its z axis: no field direction yet at azimuth {spans} "
            "degrees (from +x towards +y)"
        )
    if inp.result.ok and inp.result.coverage >= GOOD_COVERAGE:
        return ""
    found = emptiest_axis(h)
    if found is None:
        return ""
    axis, empty, near = found
    return (
        f"the field has hardly pointed along the board's {axis} axis ({empty} of the {near} bins "
        f"around it are empty): turn the board so that {axis} points along the Earth's field, "
        "towards magnetic north and down in the northern hemisphere (up in the southern); "
        f"at mid northern latitudes: {TURN_EXAMPLES[axis]}"
    )


# ---- the page --------------------------------------------------------------------------------

STYLE = """
body { font-family: sans-serif; max-width: 60em; margin: 1em auto; padding: 0 1em; color: #222; }
table { border-collapse: collapse; margin: 0.5em 0; }
td, th { border: 1px solid #bbb; padding: 0.2em 0.6em; text-align: left; }
td.num { text-align: right; font-family: monospace; }
.good { color: #176317; } .fair { color: #8a5a00; } .poor, .failed { color: #a11; }
img { max-width: 100%; border: 1px solid #ddd; margin: 0.5em 0; }
"""


def _e(text: object) -> str:
    return html.escape(str(text))


def _sci(v: float) -> str:
    return f"{v:.6e}"


def _matrix(rows: np.ndarray) -> str:
    cells = "".join(
        "<tr>" + "".join(f'<td class="num">{_sci(v)}</td>' for v in row) + "</tr>"
        for row in np.asarray(rows)
    )
    return f"<table>{cells}</table>"


def _row(name: str, value: str) -> str:
    return f"<tr><th>{_e(name)}</th><td>{value}</td></tr>"


def _summary_rows(inp: ReportInput) -> list[str]:
    r = inp.result
    unit = _e(inp.units)
    ut = field_ut(inp)
    field_text = f"{r.field:.4g} {unit}" + (
        f" = {ut:.2f} uT" if ut is not None else " (uT unknown: the sensitivity is not known)"
    )
    rows = [
        _row("model", _e(f"{r.model} (branch {r.branch}, reason {r.reason}), {r.engine} engine")),
        _row("samples", _e(f"{r.n} fitted, {len(inp.raw)} pictured")),
        _row("b (hard iron)", _e(", ".join(f"{v:.4g}" for v in r.b)) + f" {unit}"),
        _row("field", _e(field_text)),
        _row("A_inv", _matrix(r.a_inv) + f"1 / {unit}: h = A_inv (m - b), |h| = 1"),
        _row("residual_rms", _e(f"{100 * r.residual_rms:.3f} % of the field")),
    ]
    cov = f"{100 * host_coverage(inp):.1f} % of the direction bins (host, pictured samples)"
    if inp.board_coverage is not None:
        cov += f"; the board's running estimate: {100 * inp.board_coverage:.1f} %"
    rows.append(_row("coverage", _e(cov)))
    rows.append(_row("predicted error", _e(f"{r.error_deg:.2f} degrees in the worst direction")))
    if r.model_residuals:
        parts = ", ".join(f"{m} {100 * v:.3f} %" for m, v in r.model_residuals.items())
        rows.append(_row("auto: residual per model", _e(parts + " (0 = failed)")))
    return rows


CAPTIONS = {
    "before_after": "raw samples with the fitted ellipsoid; calibrated ones with the unit sphere",
    "coverage": "direction coverage: the 72 bins, empty ones hatched",
    "field_hist": "|h| before (sphere fit) and after calibration",
}


def _verdict_section(inp: ReportInput) -> list[str]:
    r = inp.result
    if not r.ok:
        return [
            f'<h2>Verdict: <span class="failed">the fit failed ({_e(r.status)})</span></h2>',
            f"<p>{_e(r.message)}</p>",
        ]
    # The source's own coverage (the board's estimate for calibrate), as its verdict used.
    word, reasons = verdict(r.residual_rms, r.coverage, field_ut(inp), r.error_deg)
    why = "".join(f"<li>{_e(reason)}</li>" for reason in reasons)
    return [
        f'<h2>Verdict: <span class="{word}">{_e(word)}</span></h2>',
        f"<ul>{why}</ul>" if why else "<p>Every check passed.</p>",
    ]


def _pictures_section(pictures: plots.PlotFiles | None) -> list[str]:
    if pictures is None:
        return ["<h2>Pictures</h2><p>No raw sample arrived: nothing to draw.</p>"]
    parts = ["<h2>Pictures</h2>"]
    for key, caption in CAPTIONS.items():
        name = getattr(pictures, key).name
        image = f'<img src="{_e(name)}" alt="{_e(caption)}">'
        parts.append(f"<figure>{image}<figcaption>{_e(caption)}</figcaption></figure>")
    return parts


def render(inp: ReportInput, pictures: plots.PlotFiles | None) -> str:
    """The report page's HTML text."""
    made = datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")
    parts = [
        "<!DOCTYPE html>",
        '<html lang="en"><head><meta charset="utf-8">',
        f"<title>{_e(inp.title)}</title><style>{STYLE}</style></head><body>",
        "<h1>ironfit calibration report</h1>",
        f"<p>{_e(inp.title)}; made {_e(made)} by ironfit {_e(__version__)}.</p>",
        *_verdict_section(inp),
    ]
    hint = turn_hint(inp) if len(inp.raw) else ""
    if hint:
        parts.append(f"<h2>Which way to turn the board</h2><p>{_e(hint)}</p>")
    if inp.result.ok:
        parts += ["<h2>Calibration</h2><table>", *_summary_rows(inp), "</table>"]
    if inp.notes:
        items = "".join(f"<li>{_e(n)}</li>" for n in inp.notes)
        parts.append(f"<h2>Notes</h2><ul>{items}</ul>")
    parts += [*_pictures_section(pictures), "</body></html>"]
    return "\n".join(parts) + "\n"


def prepare_dir(path: str | Path) -> Path:
    """The report directory, made if missing and checked writable (before any long work)."""
    out = Path(path)
    try:
        out.mkdir(parents=True, exist_ok=True)
        probe = out / ".ironfit-write-test"
        probe.write_text("")
        probe.unlink()
    except FileExistsError:
        raise InputError(f"--report: {out} exists and is not a directory") from None
    except OSError as exc:
        raise InputError(f"--report: cannot write in {out}: {exc.strerror or exc}") from None
    return out


def write(out_dir: str | Path, inp: ReportInput) -> ReportFiles:
    """Write the pictures and report.html into out_dir; returns their paths."""
    out = prepare_dir(out_dir)
    pictures = plots.write_all(inp.raw, inp.result, out, inp.units) if len(inp.raw) else None
    page = out / PAGE
    try:
        page.write_text(render(inp, pictures), encoding="utf-8")
    except OSError as exc:
        raise InputError(f"--report: cannot write {page}: {exc.strerror or exc}") from None
    return ReportFiles(page, pictures)


# ---- the sensitivity of a recording --------------------------------------------------------------


def recorded_mgauss_per_count(path: str | Path) -> float | None:
    """The sensitivity a recording's comments state (`ironfit record` writes
    "... (0.080 mgauss per count) ..."), None when they do not."""
    try:
        with open(path, encoding="utf-8-sig") as f:
            for line in f:
                text = line.strip()
                if text and not text.startswith("#"):
                    return None  # comments come first in the recording format
                match = _MGAUSS_PER_COUNT.search(text)
                if match:
                    value = float(match.group(1))
                    return value if value > 0 else None
    except (OSError, UnicodeDecodeError):
        return None
    return None
