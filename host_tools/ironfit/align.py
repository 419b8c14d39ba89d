"""Accelerometer alignment (host): the rotation a magnetometer-only fit cannot see.

Every ironfit fit returns a symmetric A_inv, so h = A_inv (m - b) is the body
field only up to a fixed rotation (a soft iron with a rotation part, or the
magnetometer chip mounted slightly rotated against the accelerometer). With
gravity g_k (accelerometer, body frame, pointing up) the angle between the
field and up is the same at every sample:

    g_k . (R h_k) = -sin(dip)    (dip: the field's angle below the horizon)

which fixes R up to what the orientations leave unobservable: a level,
yaw-only recording keeps g_k along one body axis, and a rotation about that
axis changes no g_k . R h_k. The math and the measured effect on heading:
docs/MODELS.md, "Accelerometer alignment (host)".

Estimate: the 9 entries of N = R (up to scale) by total least squares of
g_k^T N h_k = c (the smallest singular vector of the centred design), the
nearest rotation by SVD, then Gauss-Newton on the rotation (3 angles, body
frame) and c; identity is tried as a second start and the lower cost kept.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from .result import FitResult

MIN_SAMPLES = 12  # 3 x the 4 unknowns (3 angles and the dip)
# Refuse when the orientations turn the rotation about some axis by less
# than this (root-mean-square lever arm of (R h) x g about its weakest axis,
# unit vectors). Measured on ironfit.synth recordings at a dip of 60 degrees:
# level yaw-only 0.0007..0.002 (accelerometer noise only), a 30-degree band
# 0.13, hemisphere and whole sphere 0.28.
MIN_LEVER = 0.02
# ... or when the standard error of the rotation about its worst axis is
# above this many degrees (noise too large for the tilt the data have).
MAX_SIGMA_DEG = 1.0
GN_ITERATIONS = 20
GN_STEP_TOL = 1e-12  # radians: stop when a step is smaller


class AlignmentError(ValueError):
    """The data cannot determine the alignment; `reason` says why."""

    def __init__(self, reason: str, message: str) -> None:
        super().__init__(message)
        self.reason = reason  # "too_few", "bad_input", "unobservable"


@dataclass(frozen=True)
class Alignment:
    """h_body = rotation @ h_calibrated, and the field's dip the data agree on."""

    rotation: np.ndarray  # R, 3x3 proper rotation (calibrated frame -> body frame)
    dip_deg: float  # field angle below the horizon, degrees (north hemisphere > 0)
    residual_deg: float  # RMS over samples of (dip_k - dip), degrees
    n: int  # samples used
    lever: float  # RMS lever arm about the weakest axis (see MIN_LEVER), unit vectors
    weakest_axis: np.ndarray  # that axis, body frame, unit
    sigma_deg: float  # standard error of the rotation about the weakest axis, degrees

    @property
    def angle_deg(self) -> float:
        """Rotation angle of R, degrees."""
        return rotation_angle_deg(self.rotation)

    def to_json(self) -> dict[str, object]:
        return {
            "R": self.rotation.tolist(),
            "angle_deg": self.angle_deg,
            "dip_deg": self.dip_deg,
            "residual_deg": self.residual_deg,
            "n": self.n,
            "lever": self.lever,
            "weakest_axis": self.weakest_axis.tolist(),
            "sigma_deg": self.sigma_deg,
        }


def rotation_angle_deg(r: np.ndarray) -> float:
    """Angle of a rotation matrix, degrees (0..180)."""
    cos = (float(np.trace(r)) - 1.0) / 2.0
    return math.degrees(math.acos(min(1.0, max(-1.0, cos))))


def nearest_rotation(m: np.ndarray) -> np.ndarray:
    """The proper rotation closest to m in the Frobenius norm (polar factor by SVD)."""
    u, _, vt = np.linalg.svd(m)
    flip = np.sign(np.linalg.det(u @ vt)) or 1.0  # never a reflection
    return u @ np.diag([1.0, 1.0, flip]) @ vt


def _skew(w: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])


def _exp_so3(w: np.ndarray) -> np.ndarray:
    """exp([w]x): rotation by |w| radians about w (Rodrigues)."""
    angle = float(np.linalg.norm(w))
    if angle < 1e-15:
        return np.eye(3) + _skew(w)
    k = _skew(w / angle)
    return np.eye(3) + math.sin(angle) * k + (1.0 - math.cos(angle)) * (k @ k)


def _unit_rows(v: np.ndarray, name: str) -> np.ndarray:
    """Rows scaled to unit length: only directions matter (counts or g alike)."""
    v = np.asarray(v, dtype=float)
    if v.ndim != 2 or v.shape[1] != 3:
        raise AlignmentError("bad_input", f"{name} must be n x 3, got shape {v.shape}")
    norms = np.linalg.norm(v, axis=1, keepdims=True)
    if not np.all(np.isfinite(v)) or np.any(norms == 0.0):
        raise AlignmentError("bad_input", f"{name} has a zero or non-finite row")
    return v / norms


def _linear_start(h: np.ndarray, g: np.ndarray) -> np.ndarray:
    """Nearest rotation to N, the TLS solution of g^T N h = const with ||N||_F fixed.

    The constant is eliminated by centring the rows of vec(g h^T); N's scale
    and sign are free (det N > 0 picks the sign), so the dip need not be
    away from 0 as a fit of g^T M h = 1 would need.
    """
    design = (g[:, :, None] * h[:, None, :]).reshape(len(g), 9)
    design -= design.mean(axis=0)
    n_vec = np.linalg.svd(design, full_matrices=False)[2][-1].reshape(3, 3)
    if np.linalg.det(n_vec) < 0:
        n_vec = -n_vec
    return nearest_rotation(n_vec)


def _lever_arms(r: np.ndarray, h: np.ndarray, g: np.ndarray) -> np.ndarray:
    """d(g . exp([w]x) R h) / dw = (R h) x g: each sample's sensitivity to a body rotation w."""
    return np.cross(h @ r.T, g)


def _refine(r: np.ndarray, h: np.ndarray, g: np.ndarray) -> tuple[np.ndarray, float, float]:
    """Gauss-Newton on R = exp([w]x) R and c in g . R h = c; (R, c, cost)."""
    c = float(np.mean(np.sum(g * (h @ r.T), axis=1)))
    for _ in range(GN_ITERATIONS):
        e = np.sum(g * (h @ r.T), axis=1) - c
        jac = np.column_stack([_lever_arms(r, h, g), -np.ones(len(g))])
        # lstsq: a minimum-norm step where an axis is unobservable (checked after).
        step = np.linalg.lstsq(jac, -e, rcond=1e-10)[0]
        r = nearest_rotation(_exp_so3(step[:3]) @ r)  # re-orthonormalised against drift
        c += float(step[3])
        if float(np.linalg.norm(step[:3])) < GN_STEP_TOL:
            break
    e = np.sum(g * (h @ r.T), axis=1) - c
    return r, c, float(e @ e)


def estimate_alignment(h: np.ndarray, g: np.ndarray) -> Alignment:
    """R and the dip from calibrated field directions h and accelerometer readings g (n x 3 each,
    any scale: rows are normalised). AlignmentError if the data cannot determine R."""
    h = _unit_rows(h, "h")
    g = _unit_rows(g, "g")
    if len(h) != len(g):
        raise AlignmentError("bad_input", f"h has {len(h)} rows, g {len(g)}")
    if len(h) < MIN_SAMPLES:
        raise AlignmentError(
            "too_few", f"alignment needs at least {MIN_SAMPLES} samples, got {len(h)}"
        )
    starts = (_linear_start(h, g), np.eye(3))
    r, c, _ = min((_refine(s, h, g) for s in starts), key=lambda out: out[2])
    return _checked(r, c, h, g)


def _checked(r: np.ndarray, c: float, h: np.ndarray, g: np.ndarray) -> Alignment:
    """The Alignment, or AlignmentError when its weakest axis is not determined."""
    n = len(h)
    arms = _lever_arms(r, h, g)
    arms -= arms.mean(axis=0)  # the dip (c) absorbs a constant
    eigenvalues, eigenvectors = np.linalg.eigh(arms.T @ arms / n)
    lever = math.sqrt(max(float(eigenvalues[0]), 0.0))
    axis = eigenvectors[:, 0]
    dots = np.clip(np.sum(g * (h @ r.T), axis=1), -1.0, 1.0)
    dips = -np.degrees(np.arcsin(dots))
    dip = -math.degrees(math.asin(min(1.0, max(-1.0, c))))
    residual = float(np.sqrt(np.mean((dips - dip) ** 2)))
    e = dots - c
    sigma_e = math.sqrt(float(e @ e) / max(n - 4, 1))
    sigma = math.degrees(sigma_e / (lever * math.sqrt(n))) if lever > 0 else math.inf
    where = f"about the body axis ({axis[0]:.2f}, {axis[1]:.2f}, {axis[2]:.2f})"
    if lever < MIN_LEVER:
        raise AlignmentError(
            "unobservable",
            f"the orientations do not turn the field {where} (lever {lever:.4f} < {MIN_LEVER}):"
            " a level, yaw-only recording cannot show a rotation about gravity; tilt the board",
        )
    if sigma > MAX_SIGMA_DEG:
        raise AlignmentError(
            "unobservable",
            f"the rotation {where} is uncertain by {sigma:.2f} degrees (> {MAX_SIGMA_DEG}):"
            " too much noise for the tilts recorded",
        )
    return Alignment(r, dip, residual, n, lever, axis, sigma)


def align_calibration(result: FitResult, alignment: Alignment) -> FitResult:
    """The calibration with the rotation applied: A_inv -> R A_inv, b unchanged.

    R A_inv is no longer symmetric; |h| and so residual_rms and the field are
    unchanged, only the directions turn into the accelerometer's frame.
    """
    if not result.ok:
        raise ValueError("align_calibration needs a successful fit")
    return replace(result, a_inv=alignment.rotation @ result.a_inv)


def estimate_for(result: FitResult, mag: np.ndarray, accel: np.ndarray) -> Alignment:
    """estimate_alignment of a recording (raw mag and accel rows) calibrated by `result`."""
    return estimate_alignment(result.calibrate(mag), np.asarray(accel, dtype=float))
