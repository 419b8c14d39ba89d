"""The README's heading figure: one misaligned recording, plain fit vs accelerometer-aligned.

Run: .venv/bin/python bench/heading/figure.py [OUT.png]   (make heading-figure; needs
matplotlib). Default OUT: docs/img/heading_alignment.png.

Left: the heading error of the board lying level, turned through 360 degrees
(noise-free readings of the recording's truth, calibrated by each
calibration). Right: every sample of the recording with the body +x within 45
degrees of level (noise included), error against true heading.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
from ironfit import align, frames, metrics, plots, synth
from ironfit.result import FitResult
from run_heading import INCLINATION_DEG, Case, engine_fit

REPO = Path(__file__).resolve().parents[2]
DEFAULT_OUT = REPO / "docs" / "img" / "heading_alignment.png"
CASE = Case("sphere", 0.005, 5.0)  # the plain fit: the NumPy reference (no C core needed)
SEED = 1


def level_errors_deg(cal: FitResult, a_true: np.ndarray, b_true: np.ndarray) -> tuple:
    """(true heading, measured - true) of the level board at every whole degree."""
    heading = np.arange(0.0, 360.0, 1.0)
    rot = frames.axis_angle(np.tile(frames.UP, (len(heading), 1)), np.radians(90.0 - heading))
    h_body = np.transpose(rot, (0, 2, 1)) @ frames.field_direction(INCLINATION_DEG)
    measured = frames.tilt_compensated_heading(
        cal.calibrate(h_body @ a_true.T + b_true), np.tile(frames.UP, (len(heading), 1))
    )
    return heading, metrics.heading_difference_deg(measured, heading)


def sample_errors_deg(
    cal: FitResult, mag: np.ndarray, accel: np.ndarray, true: np.ndarray
) -> tuple:
    """(true heading, measured - true) of the samples with +x within 45 degrees of level."""
    up = accel / np.linalg.norm(accel, axis=1, keepdims=True)
    keep = np.abs(up[:, 0]) <= np.sin(np.radians(metrics.MAX_PITCH_DEG))
    measured = frames.tilt_compensated_heading(cal.calibrate(mag[keep]), accel[keep].astype(float))
    return true[keep], metrics.heading_difference_deg(measured, true[keep])


def draw(out: Path) -> Path:
    s = synth.generate(CASE.options(SEED))
    plain = engine_fit("numpy")(s.mag)
    aligned = align.align_calibration(plain, align.estimate_for(plain, s.mag, s.accel))
    fig = plots.new_figure(10.0, 3.8)
    left, right = fig.subplots(1, 2, sharey=True)
    for cal, label, color in ((plain, "plain fit", "tab:red"), (aligned, "aligned", "tab:blue")):
        x, y = level_errors_deg(cal, s.truth.a, s.truth.b)
        left.plot(x, y, color=color, label=label)
        x, y = sample_errors_deg(cal, s.mag, s.accel, s.heading_deg)
        right.scatter(x, y, s=4, color=color, alpha=0.5, label=label)
    left.set_title("board level, turned through 360 deg")
    right.set_title("the recording's samples (pitch of +x <= 45 deg)")
    for ax in (left, right):
        ax.set_xlabel("true heading, degrees")
        ax.set_xlim(0, 360)
        ax.set_xticks(range(0, 361, 90))
        ax.axhline(0.0, color="grey", lw=0.5)
        ax.grid(alpha=0.3)
    left.set_ylabel("heading error, degrees")
    left.legend(loc="upper right")
    fig.suptitle(
        f"magnetometer chip rotated {CASE.misalignment_deg:g} deg against the accelerometer "
        f"(whole sphere, {CASE.noise * 100:g} % noise, dip {INCLINATION_DEG:g} deg, seed {SEED})"
    )
    fig.tight_layout()
    return plots.save(fig, out)


def main(argv: list[str] | None = None) -> int:
    args = sys.argv[1:] if argv is None else argv
    out = Path(args[0]) if args else DEFAULT_OUT
    print(f"wrote {draw(out)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
