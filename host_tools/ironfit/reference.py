"""The NumPy float64 reference: every model of docs/MODELS.md, from raw samples.

This never uses the moment sums or the C core: it builds the design matrix of
the (centred, scaled) samples directly, so it is an independent check of the
core's float32 arithmetic. The estimator is the one the spec defines (same
centring, ridge, branch rule, checks and error codes); only the arithmetic
differs. Unlike the core it has no sample limit (no `overflow`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from functools import cached_property

import numpy as np

from . import prediction
from .coverage import coverage_fraction
from .moments import mean_moments
from .result import (
    BRANCH_FROBENIUS,
    BRANCH_LG,
    MODEL_CHOICES,
    REASON_BIC,
    REASON_COPLANAR,
    REASON_REQUESTED,
    FitResult,
    failed,
)
from .status import Status

ENGINE = "numpy"

MIN_SAMPLES = {"sphere": 8, "axis": 14, "full": 20, "planar": 10}  # 2 x parameters
PARAMETERS = {"sphere": 4, "axis": 7, "full": 10, "planar": 5}
FLAT_RATIO = 1e-3  # eigenvalue ratio of the covariance below which data are flat
MAX_AXIS_RATIO = 20.0  # longest / shortest ellipsoid axis
RIDGE = 2.0**-22  # delta = RIDGE * trace(M) / p ...
RIDGE_FLOOR = 2.0**-20  # ... or, if M + delta I is not positive definite, RIDGE_FLOOR * trace(S11)
BIC_RMS2_FLOOR = 1e-30  # residual_rms^2 below this counts as this (keeps ln finite)

# The quadratic block of each 3-D model as a map T from its p coefficients to
# the six of `full` (a, b, c, f, g, h): q6 = T v1, so S11 = T^T S_qq T.
_QUAD_MAP = {
    "sphere": np.array([[1.0], [1.0], [1.0], [0.0], [0.0], [0.0]]),
    "axis": np.vstack([np.eye(3), np.zeros((3, 3))]),
    "full": np.eye(6),
}
_C3 = np.array([[-1.0, 1.0, 1.0], [1.0, -1.0, 1.0], [1.0, 1.0, -1.0]])
# Li-Griffiths k = 4 (Fitzgibbon for planar): v1^T C v1 = 4J - I^2 (planar 4(ab - h^2)).
_C_LG = {
    "sphere": np.array([[1.0]]),
    "axis": _C3,
    "full": np.block([[_C3, np.zeros((3, 3))], [np.zeros((3, 3)), -4.0 * np.eye(3)]]),
    "planar": np.array([[0.0, 2.0, 0.0], [2.0, 0.0, 0.0], [0.0, 0.0, -4.0]]),
}
# Frobenius normalisation ||Q||_F = 1, for ellipsoids the k = 4 set cannot reach.
_C_FROBENIUS = {"axis": np.eye(3), "full": np.diag([1.0, 1.0, 1.0, 2.0, 2.0, 2.0])}


class _Failure(Exception):
    """Internal: a check failed with `status`."""

    def __init__(self, status: Status) -> None:
        super().__init__(status.wire_name)
        self.status = status


@dataclass(frozen=True)
class _Frame:
    """w = (m - centre) / sigma: the coordinates every solve works in."""

    centre: np.ndarray  # input units (3,)
    sigma: float  # input units
    w: np.ndarray  # n x dims, dimensionless


@dataclass(frozen=True)
class _Quadric:
    """m^T Q m + 2 u . m + d = 0 in w coordinates (2-D or 3-D)."""

    q: np.ndarray
    u: np.ndarray
    d: float


@dataclass(frozen=True)
class _Calibration:
    a_inv: np.ndarray  # 3x3, 1 / input unit
    b: np.ndarray  # input units
    field: float  # input units


def fit(samples: np.ndarray, model: str = "auto") -> FitResult:
    """Calibrate `samples` (n x 3, input units) with `model` (auto|sphere|axis|full|planar)."""
    m = _checked_samples(samples)
    if model not in MODEL_CHOICES:
        raise ValueError(f"unknown model {model!r}; expected one of {', '.join(MODEL_CHOICES)}")
    # Extreme inputs (say 1e200) may still overflow somewhere: that is `numeric`
    # through the finiteness checks, never a warning or an exception.
    with np.errstate(all="ignore"):
        if model == "auto":
            return _fit_auto(_Data(m))
        return _fit_model(_Data(m), model)


def _checked_samples(samples: np.ndarray) -> np.ndarray:
    m = np.asarray(samples, dtype=float)
    if m.ndim != 2 or m.shape[1] != 3:
        raise ValueError(f"samples must be an n x 3 array, got shape {m.shape}")
    if not np.all(np.isfinite(m)):
        raise ValueError("samples must be finite numbers")
    return m


# ---- the samples and what every model needs of them ---------------------------------


class _Data:
    """The samples, with the work several models share computed once (auto fits three)."""

    def __init__(self, m: np.ndarray) -> None:
        self.m = m
        self.n = len(m)

    def all_alike(self, dims: int) -> bool:
        data = self.m[:, :dims]
        return bool(np.all(data == data[0]))

    @cached_property
    def eigenvalues_3d(self) -> np.ndarray:
        return _covariance_eigenvalues(self.m)

    @cached_property
    def eigenvalues_2d(self) -> np.ndarray:
        return _covariance_eigenvalues(self.m[:, :2])

    @cached_property
    def frame_3d(self) -> _Frame:
        return _frame(self.m, 3)

    @cached_property
    def scatter_3d(self) -> np.ndarray:
        return mean_scatter(self.frame_3d.w)


def _unit_spread(centred: np.ndarray) -> tuple[np.ndarray, float]:
    """centred / t and t = max |centred|: squares can neither overflow nor underflow."""
    t = float(np.max(np.abs(centred))) if centred.size else 0.0
    return (centred / t if t > 0.0 else centred), t


def _covariance_eigenvalues(m: np.ndarray) -> np.ndarray:
    """Eigenvalues of the sample covariance, largest first, in units of max |m - mean|^2
    (only their ratios are used)."""
    centred, _ = _unit_spread(m - m.mean(axis=0))
    return np.linalg.eigvalsh(centred.T @ centred / len(m))[::-1]


def _shape_check(data: _Data, model: str) -> None:
    """too_few, all_alike, collinear, coplanar: the checks before any solve."""
    if data.n < MIN_SAMPLES[model]:
        raise _Failure(Status.TOO_FEW)
    planar = model == "planar"
    if data.all_alike(2 if planar else 3):
        raise _Failure(Status.ALL_ALIKE)
    ev = data.eigenvalues_2d if planar else data.eigenvalues_3d
    if ev[1] <= FLAT_RATIO * ev[0]:
        raise _Failure(Status.COLLINEAR)
    if not planar and ev[2] <= FLAT_RATIO * ev[0]:
        raise _Failure(Status.COPLANAR)


def _is_coplanar(data: _Data) -> bool:
    """3-D data that are neither all alike nor on a line, but flat: auto picks planar."""
    if data.n == 0 or data.all_alike(3):
        return False
    ev = data.eigenvalues_3d
    return bool(ev[1] > FLAT_RATIO * ev[0] and ev[2] <= FLAT_RATIO * ev[0])


# ---- the solve ------------------------------------------------------------------


def _frame(m: np.ndarray, dims: int) -> _Frame:
    """Centroid and RMS radius of the first `dims` axes (3, or 2 for planar)."""
    centre = m.mean(axis=0)
    unit, t = _unit_spread(m[:, :dims] - centre[:dims])
    rms = math.sqrt(float(np.mean(np.einsum("ij,ij->i", unit, unit))))
    return _Frame(centre=centre, sigma=t * rms, w=unit / rms)


def mean_scatter(w: np.ndarray) -> np.ndarray:
    """S / n for D = [quadratic terms..., 2x, 2y, (2z), 1] of the w coordinates."""
    if w.shape[1] == 3:
        x, y, z = w.T
        cols = [x * x, y * y, z * z, 2 * y * z, 2 * x * z, 2 * x * y, 2 * x, 2 * y, 2 * z]
    else:
        x, y = w.T
        cols = [x * x, y * y, 2 * x * y, 2 * x, 2 * y]
    design = np.empty((len(w), len(cols) + 1))
    for i, col in enumerate(cols):
        design[:, i] = col
    design[:, -1] = 1.0
    return design.T @ design / len(w)


def _solve_reduced(
    s11: np.ndarray, s12: np.ndarray, s22: np.ndarray, c: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """The symmetric reduction: v1 (quadratic part) and v2 (linear part) of the best quadric."""
    try:
        s22_inv_s21 = np.linalg.solve(s22, s12.T)
        reduced = s11 - s12 @ s22_inv_s21
        reduced = (reduced + reduced.T) / 2
        chol = _ridged_cholesky(reduced, s11)
        chol_inv = np.linalg.inv(chol)
        k = chol_inv @ c @ chol_inv.T
        mu, vecs = np.linalg.eigh((k + k.T) / 2)
    except np.linalg.LinAlgError as exc:
        raise _Failure(Status.NUMERIC) from exc
    if not np.all(np.isfinite(mu)) or mu[-1] <= 0.0:
        raise _Failure(Status.NUMERIC)
    v1 = chol_inv.T @ vecs[:, -1]
    v2 = -s22_inv_s21 @ v1
    return v1, v2


def _ridged_cholesky(reduced: np.ndarray, s11: np.ndarray) -> np.ndarray:
    """Cholesky factor of M + delta I with the ridge of docs/MODELS.md: first
    delta = RIDGE trace(M) / p, and only if that is not positive definite the
    floor RIDGE_FLOOR trace(S11) (LinAlgError if that is not either). In float64
    the first try practically always succeeds; the floor is for data float32
    cannot resolve, and the C core takes the same steps."""
    p = len(reduced)
    delta = RIDGE * np.trace(reduced) / p
    if delta > 0.0:
        try:
            return np.linalg.cholesky(reduced + delta * np.eye(p))
        except np.linalg.LinAlgError:
            pass
    return np.linalg.cholesky(reduced + RIDGE_FLOOR * np.trace(s11) * np.eye(p))


def _quadric_3d(v1: np.ndarray, v2: np.ndarray, model: str) -> _Quadric:
    a, b, c, f, g, h = _QUAD_MAP[model] @ v1
    q = np.array([[a, h, g], [h, b, f], [g, f, c]])
    return _Quadric(q=q, u=v2[:3], d=float(v2[3]))


def _quadric_planar(v1: np.ndarray, v2: np.ndarray) -> _Quadric:
    a, b, h = v1
    return _Quadric(q=np.array([[a, h], [h, b]]), u=v2[:2], d=float(v2[2]))


def _sign_ruled(quad: _Quadric) -> _Quadric:
    """Negate the quadric if trace(Q) < 0, so an ellipsoid has Q positive definite."""
    if np.trace(quad.q) < 0:
        return _Quadric(q=-quad.q, u=-quad.u, d=-quad.d)
    return quad


def _is_ellipsoid(quad: _Quadric) -> bool:
    return bool(np.linalg.eigvalsh(_sign_ruled(quad).q)[0] > 0.0)


def _outside_k4(quad: _Quadric) -> bool:
    """4J - I^2 <= 0: an ellipsoid the Li-Griffiths k = 4 constraint cannot represent."""
    q = quad.q
    inv_i = np.trace(q)
    inv_j = (
        q[0, 0] * q[1, 1]
        + q[1, 1] * q[2, 2]
        + q[2, 2] * q[0, 0]
        - q[1, 2] ** 2
        - q[0, 2] ** 2
        - q[0, 1] ** 2
    )
    return bool(4.0 * inv_j - inv_i**2 <= 0.0)


def _to_calibration(quad: _Quadric) -> tuple[np.ndarray, np.ndarray, float]:
    """A_inv, b and field in w coordinates; not_ellipsoid if the quadric is none."""
    quad = _sign_ruled(quad)
    e, vecs = np.linalg.eigh(quad.q)
    if not np.all(np.isfinite(e)):
        raise _Failure(Status.NUMERIC)
    if e[0] <= 0.0:
        raise _Failure(Status.NOT_ELLIPSOID)
    b = -np.linalg.solve(quad.q, quad.u)
    s = float(-quad.u @ b - quad.d)  # u^T Q^-1 u - d
    if not s > 0.0 or math.sqrt(e[-1] / e[0]) > MAX_AXIS_RATIO:
        raise _Failure(Status.NOT_ELLIPSOID)
    a_inv = vecs @ np.diag(np.sqrt(e / s)) @ vecs.T
    dims = len(e)
    field = float(np.prod(e) / s**dims) ** (-1.0 / (2 * dims))
    return a_inv, b, field


class SolveError(Exception):
    """The solve of a given scatter matrix gave no calibration; `status` says why."""

    def __init__(self, status: Status) -> None:
        super().__init__(status.wire_name)
        self.status = status


def solve_scatter_3d(
    scatter: np.ndarray, model: str, for_auto: bool = False
) -> tuple[np.ndarray, np.ndarray, float, str]:
    """The 3-D solve of docs/MODELS.md (reduction, ridge, branch rule, ellipsoid checks) on
    a given 10 x 10 mean scatter matrix of w coordinates (D's column order).

    `for_auto`: auto's branch rule (the Frobenius answer whenever it is an ellipsoid).
    Returns A_inv, b and field in w coordinates and the branch; SolveError(status) when
    there is no calibration. ironfit.als uses it on noise-corrected matrices, so both
    share one estimator.
    """
    try:
        return _solve_scatter_3d(scatter, model, for_auto)
    except _Failure as failure:
        raise SolveError(failure.status) from failure


def _solve_scatter_3d(
    scatter: np.ndarray, model: str, for_auto: bool
) -> tuple[np.ndarray, np.ndarray, float, str]:
    t = _QUAD_MAP[model]
    s11 = t.T @ scatter[:6, :6] @ t
    s12 = t.T @ scatter[:6, 6:]
    s22 = scatter[6:, 6:]
    quad = _quadric_3d(*_solve_reduced(s11, s12, s22, _C_LG[model]), model)
    branch = BRANCH_LG
    if model in _C_FROBENIUS:
        frob = _quadric_3d(*_solve_reduced(s11, s12, s22, _C_FROBENIUS[model]), model)
        # asked for by name, k = 4 (the tutorial's) wherever it reaches; auto takes the
        # rotation-invariant normalisation whenever it gives an ellipsoid (docs/MODELS.md)
        if _is_ellipsoid(frob) and (for_auto or _outside_k4(frob)):
            quad, branch = frob, BRANCH_FROBENIUS
    a_inv_w, b_w, field_w = _to_calibration(quad)
    return a_inv_w, b_w, field_w, branch


def _solve_3d(data: _Data, model: str, for_auto: bool) -> tuple[_Calibration, str]:
    frame = data.frame_3d
    a_inv_w, b_w, field_w, branch = _solve_scatter_3d(data.scatter_3d, model, for_auto)
    cal = _Calibration(
        a_inv=a_inv_w / frame.sigma,
        b=frame.centre + frame.sigma * b_w,
        field=frame.sigma * field_w,
    )
    return cal, branch


def _solve_planar(m: np.ndarray) -> _Calibration:
    frame = _frame(m, 2)
    scatter = mean_scatter(frame.w)
    quad = _quadric_planar(
        *_solve_reduced(scatter[:3, :3], scatter[:3, 3:], scatter[3:, 3:], _C_LG["planar"])
    )
    a_inv_w, b_w, field_w = _to_calibration(quad)
    field = frame.sigma * field_w
    a_inv = np.zeros((3, 3))
    a_inv[:2, :2] = a_inv_w / frame.sigma
    a_inv[2, 2] = 1.0 / field  # z is scaled, not offset: a yaw-only board cannot observe b_z
    b = np.array([*(frame.centre[:2] + frame.sigma * b_w), 0.0])
    return _Calibration(a_inv=a_inv, b=b, field=field)


# ---- results ----------------------------------------------------------------------


def _calibrated(m: np.ndarray, cal: _Calibration) -> np.ndarray:
    return (m - cal.b) @ cal.a_inv.T


def _residual(h: np.ndarray, planar: bool) -> float:
    """RMS((|h|^2 - 1) / 2) of calibrated samples (x-y only for planar)."""
    flat = h[:, :2] if planar else h
    radius2 = np.einsum("ij,ij->i", flat, flat)
    return math.sqrt(float(np.mean(((radius2 - 1.0) / 2.0) ** 2)))


def _fit_model(
    data: _Data, model: str, reason: str = REASON_REQUESTED, coverage: bool = True
) -> FitResult:
    """One model; `coverage=False` leaves coverage 0 (auto bins only the model it keeps)."""
    planar = model == "planar"
    try:
        _shape_check(data, model)
        if planar:
            cal, branch = _solve_planar(data.m), BRANCH_LG
        else:
            cal, branch = _solve_3d(data, model, for_auto=reason == REASON_BIC)
    except _Failure as failure:
        return failed(failure.status, model, ENGINE, data.n, reason=reason)
    h = _calibrated(data.m, cal)
    residual = _residual(h, planar)
    error_deg = prediction.predicted_error_deg(data.m, model, cal.a_inv, cal.b)
    numbers = [*cal.a_inv.ravel(), *cal.b, cal.field, residual, error_deg]
    if not all(math.isfinite(v) for v in numbers):
        return failed(Status.NUMERIC, model, ENGINE, data.n, reason=reason)
    return FitResult(
        status=Status.OK.wire_name,
        model=model,
        engine=ENGINE,
        n=data.n,
        a_inv=cal.a_inv,
        b=cal.b,
        field=cal.field,
        residual_rms=residual,
        coverage=coverage_fraction(h, planar=planar) if coverage else 0.0,
        error_deg=error_deg,
        branch=branch,
        reason=reason,
        message=Status.OK.message,
    )


def bic(result: FitResult) -> float:
    """n ln(residual_rms^2) + k ln(n) of a successful 3-D fit (docs/MODELS.md, auto)."""
    # A noise-free fit can have a zero residual: the same floor as the core.
    rms2 = max(result.residual_rms**2, BIC_RMS2_FLOOR)
    return result.n * math.log(rms2) + PARAMETERS[result.model] * math.log(result.n)


def _fit_auto(data: _Data) -> FitResult:
    if data.n < min(MIN_SAMPLES.values()):
        # Too few for any model: the error of full, before any look at the shape.
        return failed(Status.TOO_FEW, "full", ENGINE, data.n, reason=REASON_BIC)
    if _is_coplanar(data):
        return _fit_model(data, "planar", reason=REASON_COPLANAR)
    candidates = [
        _fit_model(data, model, reason=REASON_BIC, coverage=False)
        for model in ("sphere", "axis", "full")
    ]
    residuals = {r.model: (r.residual_rms if r.ok else 0.0) for r in candidates}
    good = [r for r in candidates if r.ok]
    if not good:
        return replace(candidates[-1], model_residuals=residuals)
    chosen = _denoised(data, min(good, key=bic))  # ties keep the simpler model (listed first)
    h = _calibrated(data.m, _Calibration(chosen.a_inv, chosen.b, chosen.field))
    return replace(chosen, coverage=coverage_fraction(h), model_residuals=residuals)


DENOISE_TRIES = 3  # s2, s2/2, s2/4: the C core's denoise_auto


def _denoised(data: _Data, plain: FitResult) -> FitResult:
    """auto's noise correction, as the C core's denoise_auto (docs/MODELS.md, "auto").

    The plain fit's residual has a mean square of about the per-axis noise variance
    s2 ||A_inv||_F^2 / 3, so the chosen model is solved again on the moments corrected
    for that s2 (ironfit.als.correct_moments), or s2/2 or s2/4 where that solve fails;
    the plain fit stays if all do. Residual and predicted error stay the plain fit's.
    """
    from . import als  # als builds on this module

    frame = data.frame_3d
    # in w units (A_inv sigma is the w frame's A_inv): no square of sigma to overflow
    s2_w = 3.0 * plain.residual_rms**2 / float(np.sum((np.asarray(plain.a_inv) * frame.sigma) ** 2))
    mu = mean_moments(frame.w)
    for k in range(DENOISE_TRIES):
        corrected = als.scatter(als.correct_moments(mu, s2_w * 0.5**k))
        try:
            a_inv_w, b_w, field_w, branch = _solve_scatter_3d(corrected, plain.model, True)
        except _Failure:
            continue
        return replace(plain, a_inv=a_inv_w / frame.sigma, b=frame.centre + frame.sigma * b_w,
                       field=frame.sigma * field_w, branch=branch)
    return plain
