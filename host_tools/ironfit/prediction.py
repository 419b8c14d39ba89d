"""The predicted worst-direction error of a fit, as the C core computes it (docs/MODELS.md,
"Predicted error"), in float64 from the samples and the calibration.

The fit's weakest direction is the eigenvector of the second-smallest eigenvalue
lambda2 of the ridged Schur complement M' (the quadratic block once the linear one
is solved for; for a sphere, whose quadratic part is one number, of the whole
ridged scatter matrix S'), on the complement of the fit. The error of the fit
along it goes as sqrt(residual / (n lambda2)) relative to the quadratic part,
which the core turns into degrees with the factor 2 rad. lambda2 comes from the
core's WEAK_ITERS inverse iterations, deflated against the fit, from all ones, in
the core's w coordinates ((m - c) / 2^k: c the rounded mean, 2^k about the RMS
radius), so that both engines give the same figure for the same calibration.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from . import als, reference
from .coverage import BOARD_COVERAGE_MIN
from .moments import EXPONENTS, mean_moments

ERROR_DEG = 2.0 * 180.0 / math.pi  # degrees per unit of sqrt(residual / (n lambda2))
WEAK_ITERS = 3  # lib/ironfit/src/ifit_solve.c, IFIT_WEAK_ITERS
RIDGE = 2.0**-22  # delta = RIDGE trace(M) / p, the core's first try (docs/MODELS.md)

# Quadratic block of numpy's D order [xx, yy, zz, 2yz, 2xz, 2xy]: the model's columns
# (sphere: R2 = xx + yy + zz); the linear block is [2x, 2y, 2z, 1].
_QUAD = {
    "sphere": np.array([[1.0], [1.0], [1.0], [0.0], [0.0], [0.0]]),
    "axis": np.vstack([np.eye(3), np.zeros((3, 3))]),
    "full": np.eye(6),
}
_DEGREE = np.array([sum(e) for e in EXPONENTS])
_QUAD_PLANAR = np.eye(3)  # [xx, yy, 2xy] of the planar D [xx, yy, 2xy, 2x, 2y, 1]


def _round_half_away(x: np.ndarray) -> np.ndarray:
    return np.sign(x) * np.floor(np.abs(x) + 0.5)


def board_frame(m: np.ndarray, dims: int) -> tuple[np.ndarray, int]:
    """The core's centre c (the mean rounded, ties away from zero) and k = round(log2 sigma)
    (sigma^2 the mean square distance from c over `dims` axes): w = (m - c) / 2^k."""
    c = _round_half_away(m.mean(axis=0))
    d = m[:, :dims] - c[:dims]
    t = float(np.max(np.abs(d)))
    return c, _half_exponent(t, lambda t: float(np.mean(np.sum((d / t) ** 2, axis=1))))


def _half_exponent(t: float, scaled_sq: Callable[[float], float]) -> int:
    """floor(E / 2) for sq = f 2^E (f in [1/2, 1), frexp), sq = t^2 scaled_sq(t): without
    forming sq, which over- or underflows for extreme input units."""
    if not t > 0.0:
        return 0
    ft, et = math.frexp(t)
    _, e = math.frexp(ft * ft * scaled_sq(t))
    return math.floor((e + 2 * et) / 2)


Quadric = tuple[np.ndarray, np.ndarray, float]


def _quadric(a_inv: np.ndarray, b_w: np.ndarray, scale: float) -> Quadric:
    """Q, u and d of the calibration's quadric |h|^2 - 1 = w^T Q w + 2 u^T w + d in w
    coordinates (w = m / scale, less the centre: b_w is b there), any dimension."""
    a_w = scale * a_inv
    q = a_w.T @ a_w
    return q, -q @ b_w, float(b_w @ q @ b_w) - 1.0


def _quadric_3d(a_inv: np.ndarray, b_w: np.ndarray, scale: float) -> np.ndarray:
    """The quadric in numpy's D order [xx, yy, zz, 2yz, 2xz, 2xy, 2x, 2y, 2z, 1]."""
    q, u, d = _quadric(a_inv, b_w, scale)
    return np.array([q[0, 0], q[1, 1], q[2, 2], q[1, 2], q[0, 2], q[0, 1], *u, d])


def _planar(m: np.ndarray, a_inv: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Raw S of the planar D [xx, yy, 2xy, 2x, 2y, 1] and the fit's quadric, both in w."""
    c, k = board_frame(m, 2)
    q, u, d = _quadric(a_inv[:2, :2], (b[:2] - c[:2]) / 2.0**k, 2.0**k)
    scatter = reference.mean_scatter((m[:, :2] - c[:2]) / 2.0**k)
    return scatter, np.array([q[0, 0], q[1, 1], q[0, 1], *u, d])


def _weak_norm(matrix: np.ndarray, y: np.ndarray) -> float:
    """|M'^-1 z| for the unit z of the core's last iteration: about 1 / lambda2."""
    chol = np.linalg.cholesky(matrix)
    z = np.ones(len(y))
    y2 = float(y @ y)
    norm = 0.0
    for it in range(WEAK_ITERS + 1):
        z = z - (z @ y) / y2 * y
        norm = float(np.sqrt(z @ z))
        if it == WEAK_ITERS:
            break
        z = np.linalg.solve(chol.T, np.linalg.solve(chol, z / norm))
    return norm


def predicted_error_deg(
    samples: np.ndarray, model: str, a_inv: np.ndarray, b: np.ndarray, noise_var: float = 0.0
) -> float:
    """The core's predicted worst-direction error (degrees) of the calibration (a_inv, b)
    of `model` fitted to `samples` (n x 3, the units a_inv and b are in); `noise_var`: the
    per-axis noise variance (those units^2) an ALS fit removed from the moments, whose
    residual stays the raw samples'. NaN where the core's would be (a degenerate fit)."""
    m = np.asarray(samples, dtype=float)
    with np.errstate(all="ignore"):
        if model == "planar":
            raw, v = _planar(m, np.asarray(a_inv, dtype=float), np.asarray(b, dtype=float))
            return _error_deg(raw, raw, v, _QUAD_PLANAR, 3, len(m))
        c, k = board_frame(m, 3)
        return _error_3d(mean_moments((m - c) / 2.0**k), c, k, len(m), model, a_inv, b, noise_var)


def predicted_error_moments(
    mom: als.ScaledMoments, model: str, a_inv: np.ndarray, b: np.ndarray, noise_var: float = 0.0
) -> float:
    """predicted_error_deg from the moments of the samples (ironfit.als's frame), for the
    3-D models."""
    with np.errstate(all="ignore"):
        c = _round_half_away(mom.centre)
        shift = tuple(float(x) for x in (c - mom.centre) / mom.sigma)
        about_c = np.array(als.shifted_moments(list(mom.mu), shift))  # of w_ref - shift
        k = _half_exponent(mom.sigma, lambda _: float(about_c[4] + about_c[7] + about_c[9]))
        mu = about_c * (mom.sigma / 2.0**k) ** _DEGREE
        return _error_3d(mu, c, k, mom.n, model, a_inv, b, noise_var)


def _error_3d(
    mu: np.ndarray, c: np.ndarray, k: int, n: int, model: str, a_inv: np.ndarray,
    b: np.ndarray, noise_var: float,
) -> float:
    """The 3-D models' prediction from the mean moments of w = (m - c) / 2^k."""
    raw = als.scatter(mu)
    s2_w = noise_var / 2.0**k / 2.0**k
    corrected = als.scatter(als.correct_moments(mu, s2_w)) if noise_var else raw
    b_w = (np.asarray(b, dtype=float) - c) / 2.0**k
    v = _quadric_3d(np.asarray(a_inv, dtype=float), b_w, 2.0**k)
    return _error_deg(raw, corrected, v, _QUAD[model], 4, n)


def _error_deg(
    raw: np.ndarray, corrected: np.ndarray, v: np.ndarray, quad: np.ndarray, n_lin: int, n: int
) -> float:
    nq = quad.shape[0]
    t = np.zeros((len(v), quad.shape[1] + n_lin))  # the model's columns: quadratic, linear
    t[:nq, : quad.shape[1]] = quad
    t[nq:, quad.shape[1] :] = np.eye(n_lin)
    s = t.T @ corrected @ t
    p = quad.shape[1]
    v1 = np.linalg.lstsq(quad, v[:nq], rcond=None)[0]
    s11, s12, s22 = s[:p, :p], s[:p, p:], s[p:, p:]
    reduced = s11 - s12 @ np.linalg.solve(s22, s12.T)
    delta = RIDGE * float(np.trace(reduced)) / p
    if p > 1:
        y = v1
        norm = _weak_norm(reduced + delta * np.eye(p), y)
    else:  # a sphere: all of S', its ridge on the quadratic diagonal
        y = np.concatenate([v1, v[nq:]])
        norm = _weak_norm(s + np.diag([delta] + [0.0] * n_lin), y)
    # residual / |y|^2 is the same in any scaling of v (the core's: v1^T M' v1 = 1)
    y2 = float(y @ y)
    if not y2 > 0.0:
        return math.nan
    return ERROR_DEG * math.sqrt(abs(float(v @ raw @ v)) * norm / (y2 * n))


# ---- the board's trust rule (lib/ironfit/src/ifit_dev_cal.c, distrust) -----------------

# IFIT_DEV_ERR_PARTIAL_DEG: with ALS, a coverage below BOARD_COVERAGE_MIN passes below it
BOARD_ERROR_PARTIAL_DEG = 0.3125
BOARD_ERROR_MAX_DEG = 3.0  # IFIT_DEV_ERR_MAX_DEG: refused at or above, any coverage
# IFIT_DEV_PARTIAL_GATED_MAX: with ALS, partial coverage only if the gate kept at most this
# many samples out
BOARD_PARTIAL_GATED_MAX = 4


def board_refusal(coverage: float, error_deg: float, als: bool, gated: int = 0,
                  noise_rejected: bool = False) -> str | None:
    """Why the board refuses a good fit of a sensor collection (docs/MODELS.md, "When the
    board refuses"): "coverage", "uncertain", or None when it takes it. Without ALS a
    coverage below BOARD_COVERAGE_MIN is never enough (the plain fit's noise bias, which the
    prediction leaves out, grows as coverage shrinks); with ALS it is not after its outlier
    gate kept more than BOARD_PARTIAL_GATED_MAX samples (`gated`) out. No fit whose noise
    estimate was rejected as implausible (`noise_rejected`: spikes, or a field that changes;
    ALS's own, or without ALS auto's from its residual) is taken at any coverage."""
    partial = coverage < BOARD_COVERAGE_MIN
    limit = BOARD_ERROR_PARTIAL_DEG if partial else BOARD_ERROR_MAX_DEG
    if (noise_rejected or (partial and (not als or gated > BOARD_PARTIAL_GATED_MAX))
            or not error_deg < limit):
        return "coverage" if partial else "uncertain"
    return None
