"""The field's calibration methods beside ours, for the accuracy benchmark (docs/ACCURACY.md).

Every method takes raw int16 samples (n x 3 counts, as the board sees them)
and returns either a Calibration (h = A_inv (m - b), |h| about 1) or a
Failure with a short reason. None of them raises on data it cannot fit:
only samples that are not an n x 3 array of finite numbers are a ValueError
(and, for the ironfit rows, samples that are not int16 integers, which the
board cannot produce; more than 65,535 is the board's `overflow` failure).

The methods, each as its source does it (citations in docs/ACCURACY.md):

* ironfit-full / ironfit-auto: the board's collection and solve through
  ctypes (ifit_engine, as for the board's own sensor: its outlier gate, the
  moment sums, the float32 core), exactly the board's numbers.
* ironfit-als: the same collection and solve with the C core built with
  IFIT_ALS (adjusted least squares in float32: the moments corrected for the
  noise variance it estimates from them, then the `full` solve of
  docs/MODELS.md); the board's code, not in the Uno firmware yet (flash).
* ironfit-als-auto: the same with `auto`: what the Mega firmware, built with
  IFIT_ALS by default, returns for a collection.
* ironfit-als+gn: ALS on the same sums in float64 (ironfit.als), refined by
  Gauss-Newton on the normalised residual from the corrected sums
  (ironfit.refine).
* lg-tutorial: Li & Griffiths k = 4 as the 2018 tutorial's script computes it
  (ironfit.tutorial, float64, samples scaled to mgauss as the tutorial did).
* eig10: the unconstrained 10-element eigen fit of NXP's sensor-fusion
  library and MotionCal: mean-offset data, eigenvector of the smallest
  eigenvalue of the 10 x 10 moment matrix, centre and symmetric square root.
* minmax: the per-axis min/max of the Arduino driver examples.
* ml-lm: Levenberg-Marquardt on the radial residual radius - |W (m + o)|, as
  ArduPilot's CompassCalibrator does it (sphere fit, then 9-parameter
  ellipsoid fit at that radius), over all samples in float64.

To add a row, append one Method to METHODS.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Union

import numpy as np

from . import core, prediction, refine, tutorial
from .moments import MAX_N_BOARD
from .status import Status

MGAUSS_PER_COUNT = 0.080  # LSM303D at +-2 gauss: what the tutorial multiplied by


@dataclass(frozen=True)
class Calibration:
    """h = a_inv (m - b): a_inv 3x3 in 1 / count, b in counts."""

    a_inv: np.ndarray
    b: np.ndarray

    @property
    def ok(self) -> bool:
        return True


@dataclass(frozen=True)
class Failure:
    """No calibration; `reason` is a short word (ironfit's status names where they apply)."""

    reason: str

    @property
    def ok(self) -> bool:
        return False


Outcome = Union[Calibration, Failure]


@dataclass(frozen=True)
class Method:
    name: str  # the table's row label
    fit: Callable[[np.ndarray], Outcome]
    summary: str  # one line for the report
    # samples it takes before those every method fits: the board's warm-up (a sensor
    # collection's first samples find the outlier gate's anchor, then are dropped)
    warm_up: int = 0


def checked_samples(samples: np.ndarray) -> np.ndarray:
    """The samples as an n x 3 float64 array; ValueError for another shape or a non-finite value."""
    m = np.asarray(samples, dtype=float)
    if m.ndim != 2 or m.shape[1] != 3:
        raise ValueError(f"samples must be an n x 3 array, got shape {m.shape}")
    if not np.all(np.isfinite(m)):
        raise ValueError("samples must be finite numbers")
    return m


def _finished(a_inv: np.ndarray, b: np.ndarray) -> Outcome:
    """The calibration, or `numeric` if anything in it is not a finite number."""
    if not (np.all(np.isfinite(a_inv)) and np.all(np.isfinite(b))):
        return Failure("numeric")
    return Calibration(np.asarray(a_inv, dtype=float), np.asarray(b, dtype=float))


def _sqrtm_spd(q: np.ndarray) -> np.ndarray | None:
    """Symmetric square root of a symmetric matrix, or None unless it is positive definite."""
    e, vecs = np.linalg.eigh((q + q.T) / 2.0)
    if not np.all(e > 0.0):
        return None
    return (vecs * np.sqrt(e)) @ vecs.T


# ---- ironfit: the C core ------------------------------------------------------------


def _board_collection(
    samples: np.ndarray, model: str, als: bool = False
) -> core.EngineRun | Failure:
    """The board's sensor collection of `samples`: the engine run, or the board's refusal
    (`overflow` past its sums; `coverage` or `uncertain` as the board refuses,
    prediction.board_refusal; `field` outside the record's plausible range);
    `als`: with the IFIT_ALS build of the core."""
    m = checked_samples(samples)
    if len(m) > MAX_N_BOARD:
        return Failure(Status.OVERFLOW.wire_name)  # the board's sums refuse the rest
    run = core.engine_collect(m, model, als=als)  # int16 range and integers checked here
    if run.result.status == Status.OK:
        refusal = prediction.board_refusal(run.result.coverage, run.result.error_deg, als,
                                           len(run.gated), bool(run.result.noise_rejected))
        if refusal is None and not _field_plausible(run.result.field):
            refusal = "field"
        if refusal is not None:
            return Failure(refusal)
    return run


# The record's check 5 (docs/RECORD.md), which the board applies before it uses a fit:
# the field in mgauss at the recording's +-2 gauss (the suite's 6,000 counts: 480 mgauss).
RECORD_FIELD_MGAUSS = (100.0, 1000.0)


def _field_plausible(field_counts: float) -> bool:
    low, high = RECORD_FIELD_MGAUSS
    return low <= field_counts * MGAUSS_PER_COUNT <= high


def ironfit_core(samples: np.ndarray, model: str, als: bool = False) -> Outcome:
    """The board's fit of its sensor's samples: the engine's outlier gate, exact moment
    sums, the float32 solve of lib/ironfit (`als`: built with IFIT_ALS), and the board's
    coverage refusal."""
    run = _board_collection(samples, model, als)
    if isinstance(run, Failure):
        return run
    raw = run.result
    if raw.status != Status.OK:
        return Failure(core.status_name(raw.status))
    return _finished(np.array(raw.a_inv, dtype=float).reshape(3, 3), np.array(raw.b, dtype=float))


def ironfit_als_gn(samples: np.ndarray, model: str = "full") -> Outcome:
    """ALS in float64 from the board's exact sums (of the samples its outlier gate took,
    where the board's coverage would not refuse them), the noise variance its own
    estimate, then Gauss-Newton on the normalised residual from the same corrected sums."""
    run = _board_collection(samples, model)
    if isinstance(run, Failure):
        return run
    result = refine.refine(run.sums, model).result
    if not result.ok:
        return Failure(result.status)
    return _finished(result.a_inv, result.b)


# ---- lg-tutorial: Li-Griffiths k = 4 as the tutorial computes it --------------------


def lg_tutorial(samples: np.ndarray) -> Outcome:
    """ironfit.tutorial on the samples in mgauss, as the tutorial fitted them."""
    m = checked_samples(samples) * MGAUSS_PER_COUNT
    try:
        with np.errstate(all="ignore"):
            a_inv_mg, b_mg = tutorial.calibrate(m)
    except np.linalg.LinAlgError:
        return Failure("singular")  # S22 or Q cannot be inverted
    # The tutorial's sqrt of a negative s gives NaN: its quadric is no ellipsoid.
    if not np.all(np.isfinite(a_inv_mg)):
        return Failure("not_ellipsoid")
    return _finished(a_inv_mg * MGAUSS_PER_COUNT, b_mg / MGAUSS_PER_COUNT)


# ---- eig10: NXP / MotionCal 10-element eigen fit ------------------------------------


def _eig10_design(d: np.ndarray) -> np.ndarray:
    """NXP's measurement vector per row: x^2, 2xy, 2xz, y^2, 2yz, z^2, x, y, z, 1."""
    x, y, z = d.T
    return np.column_stack(
        [x * x, 2 * x * y, 2 * x * z, y * y, 2 * y * z, z * z, x, y, z, np.ones_like(x)]
    )


def eig10(samples: np.ndarray) -> Outcome:
    """Smallest eigenvector of the 10 x 10 moment matrix (|v| = 1), NXP's way.

    As fUpdateMagCalibration10Slice: the rounded integer mean of the samples is
    subtracted and the sums are formed in counts. The unit-norm constraint is
    not scale invariant, so the unit matters: in counts the constant term
    dominates |v| (MotionCal, which scales to units of 50 uT, is a different
    estimator on partial coverage; docs/ACCURACY.md).
    """
    m = checked_samples(samples)
    if len(m) < 10:
        return Failure("too_few")
    mean = np.round(m.mean(axis=0))
    d = m - mean  # counts
    design = _eig10_design(d)
    eigenvalues, vectors = np.linalg.eigh(design.T @ design)
    v = vectors[:, int(np.argmin(eigenvalues))]
    a = np.array([[v[0], v[1], v[2]], [v[1], v[3], v[4]], [v[2], v[4], v[5]]])
    det = float(np.linalg.det(a))
    if det < 0.0:  # NXP negates the whole solution for a negative determinant
        a, v, det = -a, -v, -det
    if det == 0.0:
        return Failure("not_ellipsoid")
    centre = -0.5 * np.linalg.solve(a, v[6:9])
    b_sq = abs(float(centre @ a @ centre - v[9]))  # field^2 for this (unnormalised) A
    # NXP takes sqrt(|eigenvalue|); an A that is not positive definite is no
    # ellipsoid, and we report that instead of a made-up calibration.
    inv_w = _sqrtm_spd(a)
    if inv_w is None or b_sq == 0.0:
        return Failure("not_ellipsoid")
    # |inv_w (d - centre)| = sqrt(b_sq): dividing by it maps to the unit sphere.
    return _finished(inv_w / np.sqrt(b_sq), centre + mean)


# ---- minmax: the Arduino examples' per-axis extremes -------------------------------


def minmax(samples: np.ndarray) -> Outcome:
    """offset = (max + min) / 2; scale_i = mean half-range / half-range_i (per axis)."""
    m = checked_samples(samples)
    if len(m) == 0:
        return Failure("too_few")
    lo, hi = m.min(axis=0), m.max(axis=0)
    half = (hi - lo) / 2.0  # counts
    if np.any(half <= 0.0):
        return Failure("all_alike")  # an axis that never moved has no scale
    avg = float(np.mean(half))
    # scale_i maps each axis to the mean half-range; dividing by it gives |h| ~ 1.
    return _finished(np.diag(avg / half) / avg, (hi + lo) / 2.0)


# ---- ml-lm: geometric (radial) least squares, Levenberg-Marquardt ------------------

LM_MAX_ITERATIONS = 200
LM_TOLERANCE = 1e-12  # relative change of the mean squared residual that counts as converged
# ArduPilot's fit_acceptable() limits on the soft iron, relative to the sphere radius
# (dimensionless, so they hold in any unit): 0.2 < diag < 5, |offdiag| < 1.
AP_DIAG_RANGE = (0.2, 5.0)
AP_OFFDIAG_MAX = 1.0


@dataclass(frozen=True)
class _Ellipsoid:
    """ArduPilot's parameters: residual = radius - |W (m + offset)|, W symmetric."""

    offset: np.ndarray  # 3, same unit as the data
    w: np.ndarray  # 3x3 symmetric, dimensionless
    radius: float

    def residuals(self, m: np.ndarray) -> np.ndarray:
        return self.radius - np.linalg.norm((m + self.offset) @ self.w, axis=1)


def _w_from(diag: np.ndarray, offdiag: np.ndarray) -> np.ndarray:
    """ArduPilot's soft-iron layout: offdiag = (xy, xz, yz)."""
    return np.array(
        [
            [diag[0], offdiag[0], offdiag[1]],
            [offdiag[0], diag[1], offdiag[2]],
            [offdiag[1], offdiag[2], diag[2]],
        ]
    )


def _sphere_params(p: np.ndarray) -> _Ellipsoid:
    return _Ellipsoid(p[1:4], np.eye(3), float(p[0]))


def _sphere_jacobian(p: np.ndarray, m: np.ndarray) -> np.ndarray:
    """d residual / d (radius, offset) for residual = radius - |m + offset|."""
    u = m + p[1:4]
    length = np.linalg.norm(u, axis=1, keepdims=True)
    return np.hstack([np.ones((len(m), 1)), -u / length])


def _ellipsoid_params(p: np.ndarray, radius: float) -> _Ellipsoid:
    return _Ellipsoid(p[0:3], _w_from(p[3:6], p[6:9]), radius)


def _ellipsoid_jacobian(p: np.ndarray, m: np.ndarray) -> np.ndarray:
    """d residual / d (offset, diag, offdiag) at a fixed radius."""
    w = _w_from(p[3:6], p[6:9])
    u = m + p[0:3]
    g = u @ w  # W u (W symmetric), n x 3
    length = np.linalg.norm(g, axis=1, keepdims=True)
    gl = g / length
    d_offset = gl @ w  # d|Wu|/du = W^T g / |g|
    d_diag = gl * u
    d_off = np.column_stack(
        [
            gl[:, 0] * u[:, 1] + gl[:, 1] * u[:, 0],
            gl[:, 0] * u[:, 2] + gl[:, 2] * u[:, 0],
            gl[:, 1] * u[:, 2] + gl[:, 2] * u[:, 1],
        ]
    )
    return -np.hstack([d_offset, d_diag, d_off])


def _levenberg_marquardt(
    p0: np.ndarray,
    residuals: Callable[[np.ndarray], np.ndarray],
    jacobian: Callable[[np.ndarray], np.ndarray],
) -> np.ndarray:
    """Minimise mean(residuals(p)^2) from p0 (Marquardt's diagonal scaling, lambda x/÷ 10)."""
    p = p0.astype(float)
    r = residuals(p)
    cost = float(np.mean(r * r))
    lam = 1e-3
    for _ in range(LM_MAX_ITERATIONS):
        j = jacobian(p)
        jtj, jtr = j.T @ j, j.T @ r
        improved = False
        while lam < 1e12:
            step = np.linalg.solve(jtj + lam * np.diag(np.diag(jtj) + 1e-30), -jtr)
            trial = p + step
            r_trial = residuals(trial)
            trial_cost = float(np.mean(r_trial * r_trial))
            if np.isfinite(trial_cost) and trial_cost <= cost:
                lam = max(lam / 10.0, 1e-12)
                improved = True
                break
            lam *= 10.0
        if not improved:
            break
        converged = cost - trial_cost <= LM_TOLERANCE * cost
        p, r, cost = trial, r_trial, trial_cost
        if converged:
            break
    return p


def _soft_iron_acceptable(diag: np.ndarray, offdiag: np.ndarray) -> bool:
    """ArduPilot's shape limits: without them the radial residual lets W shrink along a
    poorly seen axis while the offset runs away (cheaper residuals, a wrong ellipsoid)."""
    lo, hi = AP_DIAG_RANGE
    return bool(np.all((diag > lo) & (diag < hi)) and np.all(np.abs(offdiag) < AP_OFFDIAG_MAX))


def ml_lm(samples: np.ndarray) -> Outcome:
    """Sphere fit (radius, offset), then the 9-parameter ellipsoid fit at that radius.

    ArduPilot starts the offset at minus the sample mean; the data are scaled by
    their RMS spread only so that the solve is well conditioned (the answer does
    not depend on it).
    """
    m0 = checked_samples(samples)
    if len(m0) < 10:
        return Failure("too_few")
    centre = m0.mean(axis=0)
    spread = float(np.sqrt(np.mean(np.sum((m0 - centre) ** 2, axis=1))))
    if spread == 0.0:
        return Failure("all_alike")
    m = (m0 - centre) / spread
    with np.errstate(all="ignore"):
        try:
            sphere = _levenberg_marquardt(
                np.array([1.0, 0.0, 0.0, 0.0]),
                lambda p: _sphere_params(p).residuals(m),
                lambda p: _sphere_jacobian(p, m),
            )
            radius = float(sphere[0])
            start = np.concatenate([sphere[1:4], np.ones(3), np.zeros(3)])
            fit = _levenberg_marquardt(
                start,
                lambda p: _ellipsoid_params(p, radius).residuals(m),
                lambda p: _ellipsoid_jacobian(p, m),
            )
        except np.linalg.LinAlgError:
            return Failure("singular")
    ell = _ellipsoid_params(fit, radius)
    if not (np.all(np.isfinite(fit)) and radius > 0.0):
        return Failure("numeric")
    if not _soft_iron_acceptable(fit[3:6], fit[6:9]):
        return Failure("soft_iron_limits")
    if np.any(np.linalg.eigvalsh(ell.w) <= 0.0):
        return Failure("not_ellipsoid")
    # h = W (m + offset) / radius in the scaled frame; back to counts.
    return _finished(ell.w / (radius * spread), centre - ell.offset * spread)


WARM_UP = core.ENG_WARM_UP_N
METHODS: tuple[Method, ...] = (
    Method("ironfit-full", lambda s: ironfit_core(s, "full"),
           "ours: board's intake (warm-up, outlier gate), C core, float32, full", WARM_UP),
    Method("ironfit-auto", lambda s: ironfit_core(s, "auto"),
           "ours: board's intake (warm-up, outlier gate), C core, float32, auto", WARM_UP),
    Method("ironfit-als", lambda s: ironfit_core(s, "full", als=True),
           "ours: as ironfit-full, core built with IFIT_ALS (noise-bias correction), float32",
           WARM_UP),
    Method("ironfit-als-auto", lambda s: ironfit_core(s, "auto", als=True),
           "ours: as ironfit-auto, core built with IFIT_ALS: the Mega firmware's default",
           WARM_UP),
    Method("ironfit-als+gn", ironfit_als_gn,
           "ours: ALS on the same sums in f64, then Gauss-Newton from the sums", WARM_UP),
    Method("lg-tutorial", lg_tutorial, "Li-Griffiths k=4 as the 2018 tutorial, float64"),
    Method("eig10", eig10, "NXP / MotionCal 10-element eigen fit, float64"),
    Method("minmax", minmax, "per-axis min/max offset and scale (Arduino examples)"),
    Method("ml-lm", ml_lm, "radial least squares, Levenberg-Marquardt (ArduPilot), float64"),
)


def method(name: str) -> Method:
    """The method called `name`; ValueError naming the known ones otherwise."""
    for m in METHODS:
        if m.name == name:
            return m
    known = ", ".join(m.name for m in METHODS)
    raise ValueError(f"unknown method {name!r}; expected one of {known}")
