"""How good a calibration is: against a known truth, or against another result."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from . import frames
from .result import FitResult

# Heading is scored where the body +x axis is within this many degrees of
# horizontal (a compass held like one): its error grows as 1 / cos(pitch) and
# means nothing with +x pointing up or down.
MAX_PITCH_DEG = 45.0


def fibonacci_directions(n: int = 10_000) -> np.ndarray:
    """n unit vectors spread evenly over the sphere (golden-angle spiral), n x 3."""
    i = np.arange(n) + 0.5
    z = 1.0 - 2.0 * i / n
    r = np.sqrt(1.0 - z * z)
    phi = i * math.pi * (3.0 - math.sqrt(5.0))
    return np.column_stack([r * np.cos(phi), r * np.sin(phi), z])


def best_rotation(source: np.ndarray, target: np.ndarray) -> np.ndarray:
    """The rotation R minimising sum |R source_i - target_i|^2 (orthogonal Procrustes)."""
    u, _, vt = np.linalg.svd(target.T @ source)
    flip = np.sign(np.linalg.det(u @ vt))  # a proper rotation, never a reflection
    return u @ np.diag([1.0, 1.0, flip]) @ vt


def worst_direction_error_deg(
    a_inv: np.ndarray, b: np.ndarray, a_true: np.ndarray, b_true: np.ndarray, n: int = 10_000
) -> float:
    """Largest angle (degrees) between calibrated and true field directions.

    Over `n` true directions h: the sensor reads m = A_true h + b_true, the
    calibration gives g = A_inv (m - b). A fixed rotation between g and h is
    unobservable by a magnetometer alone (docs/MODELS.md), so the best one is
    removed first; what remains is the error a compass would show.
    """
    h = fibonacci_directions(n)
    m = h @ np.asarray(a_true).T + b_true
    g = (m - b) @ np.asarray(a_inv).T
    g /= np.linalg.norm(g, axis=1, keepdims=True)
    g = g @ best_rotation(g, h).T
    cos = np.sum(g * h, axis=1)
    sin = np.linalg.norm(np.cross(g, h), axis=1)
    return float(np.degrees(np.max(np.arctan2(sin, cos))))


def b_error_relative(b: np.ndarray, b_true: np.ndarray, field_true: float) -> float:
    """|b - b_true| as a fraction of the field."""
    return float(np.linalg.norm(np.asarray(b) - b_true) / field_true)


@dataclass(frozen=True)
class Agreement:
    """How far result 1 is from result 2 (the reference), as fractions."""

    b: float  # |b1 - b2| / field2
    a_inv: float  # ||A_inv1 - A_inv2||_F / ||A_inv2||_F
    field: float  # |field1 - field2| / field2

    def within(self, tolerance: float) -> bool:
        return max(self.b, self.a_inv, self.field) <= tolerance


def agreement(result: FitResult, reference: FitResult) -> Agreement:
    """Agreement of two successful fits of the same samples."""
    if not (result.ok and reference.ok):
        raise ValueError("agreement needs two successful fits")
    return Agreement(
        b=float(np.linalg.norm(result.b - reference.b) / reference.field),
        a_inv=float(
            np.linalg.norm(result.a_inv - reference.a_inv) / np.linalg.norm(reference.a_inv)
        ),
        field=abs(result.field - reference.field) / reference.field,
    )


def heading_difference_deg(measured_deg: np.ndarray, true_deg: np.ndarray) -> np.ndarray:
    """measured - true, wrapped into [-180, 180) degrees."""
    return np.mod(np.asarray(measured_deg) - np.asarray(true_deg) + 180.0, 360.0) - 180.0


@dataclass(frozen=True)
class HeadingError:
    """Tilt-compensated heading error of a calibration over a recording, degrees."""

    worst_deg: float  # largest |measured - true|
    rms_deg: float  # root mean square of measured - true
    samples: int  # samples scored (body +x within MAX_PITCH_DEG of horizontal)


def heading_error(
    result: FitResult,
    mag: np.ndarray,
    accel: np.ndarray,
    true_heading_deg: np.ndarray,
    max_pitch_deg: float = MAX_PITCH_DEG,
) -> HeadingError:
    """Heading of every sample from the calibrated field and the accelerometer
    (frames.tilt_compensated_heading, as the firmware computes it) against the truth."""
    accel = np.asarray(accel, dtype=float)
    up = accel / np.linalg.norm(accel, axis=1, keepdims=True)
    scored = np.abs(up[:, 0]) <= np.sin(np.radians(max_pitch_deg))  # sin(pitch) = x . up
    if not np.any(scored):
        raise ValueError(f"no sample has the body x axis within {max_pitch_deg:g} deg of level")
    measured = frames.tilt_compensated_heading(result.calibrate(mag)[scored], accel[scored])
    err = heading_difference_deg(measured, np.asarray(true_heading_deg)[scored])
    return HeadingError(
        worst_deg=float(np.max(np.abs(err))),
        rms_deg=float(np.sqrt(np.mean(err**2))),
        samples=int(np.count_nonzero(scored)),
    )


def level_turn_error_deg(
    a_inv: np.ndarray,
    b: np.ndarray,
    a_true: np.ndarray,
    b_true: np.ndarray,
    inclination_deg: float,
    turn_deg: float = 90.0,
    step_deg: float = 1.0,
) -> float:
    """Worst error (degrees) of a turn of `turn_deg` on a level table, over every start heading.

    The tutorial's complaint ("a 90 degree turn reads as 80") is this number
    at 10: noise-free readings m = A_true h + b_true of the board lying level
    at headings 0, step, ..., calibrated by (a_inv, b), tilt compensated with
    an exact accelerometer (+z up), measured turn minus turn_deg.
    """
    start = np.arange(0.0, 360.0, step_deg)
    yaw = np.radians(np.concatenate([start, start + turn_deg]))
    # Body -> world for a level board whose +x points at heading psi (clockwise
    # from north = +y): a rotation about up by -(psi - 90 degrees).
    rot = frames.axis_angle(np.tile(frames.UP, (len(yaw), 1)), np.pi / 2 - yaw)
    h_body = np.transpose(rot, (0, 2, 1)) @ frames.field_direction(inclination_deg)
    m = h_body @ np.asarray(a_true).T + b_true
    h = (m - b) @ np.asarray(a_inv).T
    heading = frames.tilt_compensated_heading(h, np.tile(frames.UP, (len(yaw), 1)))
    first, second = heading[: len(start)], heading[len(start) :]
    turn = np.mod(second - first, 360.0)
    return float(np.max(np.abs(turn - turn_deg)))
