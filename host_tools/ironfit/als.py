"""Adjusted least squares (ALS): the algebraic fit without its noise bias, from the 35 sums.

docs/MODELS.md ("Noise-bias correction") is the specification; this is its
float64 host implementation. In short: an algebraic fit minimises
v^T S v with S = mean(D D^T) made of the mean moments E[x^a y^b z^c],
a + b + c <= 4. With per-axis noise m = m0 + e, e ~ N(0, s2 I), those
moments are biased (E[x^2] = x0^2 + s2, E[x^4] = x0^4 + 6 s2 x0^2 + 3 s2^2,
...), and so is the fit, by an amount that does not fall with more samples.
ALS (Kukush, Markovsky & Van Huffel 2004) replaces every moment by an
unbiased estimate of the clean one: with the scaled Hermite polynomials

    t_0 = 1, t_1 = x, t_2 = x^2 - s2, t_3 = x^3 - 3 s2 x, t_4 = x^4 - 6 s2 x^2 + 3 s2^2

E[t_a(x) t_b(y) t_c(z)] = x0^a y0^b z0^c for independent Gaussian axes, so each
corrected moment is a fixed combination of raw moments of lower degree. The
corrected S goes through the reference's solve unchanged
(`reference.solve_scatter_3d`: reduction, ridge, branch rule, checks).

The noise variance s2 (counts^2, per axis, the same on every axis) is
(a) given (the sensor's noise figure), or (b) ALS's own estimate: the
largest s2 for which the corrected 10 x 10 full-model matrix stays positive
semi-definite (`noise_var_bound`): the clean matrix is singular (the true
quadric is its null vector), so the right s2 is where the corrected one
becomes singular. A given s2 above the bound is clipped to it: beyond it
the corrected matrix is indefinite and the estimator undefined. An estimate
above NOISE_MAX_REL of the field is not believed (spikes or a changing field,
not sensor noise: the correction would be wrong) and the fit is then the
uncorrected one, flagged `noise_plausible = False`. (c) The
board can measure s2 while collecting, from second differences of
consecutive samples (`second_difference_noise_var`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from . import prediction, reference
from .coverage import coverage_fraction
from .moments import EXPONENTS, MomentSums, moment_sums
from .result import REASON_BIC, FitResult, failed
from .status import Status

ENGINE = "numpy"  # float64, as the reference
MODELS = ("sphere", "axis", "full")
MOMENT_INDEX = {e: i for i, e in enumerate(EXPONENTS)}
# Noise-variance bound: steps of 1/BOUND_GRID of trace(cov) / 3 find the first s2 at
# which the corrected matrix is not positive definite (it need not stay so beyond a second
# root), then BOUND_HALVINGS halvings of that step (2^-40 of it). The C core (IFIT_ALS)
# bisects only the first two steps, in 12 trials: the same bound wherever it is plausible
# (two steps lie past NOISE_MAX_REL), while this one also reports implausible bounds.
BOUND_GRID = 256
BOUND_HALVINGS = 40
# The most per-axis noise ALS's own estimate may claim, as a share of sigma (the samples'
# RMS distance from their centre, about the field): above it the spread is not sensor
# noise (1% of spikes reads as 9 to 37% of the field on the accuracy suite, 2.5 to 13%
# with 100 samples; Gaussian noise of 3% as at most 3.3%): no correction.
NOISE_MAX_REL = 0.05
# Second differences: E[d2^2] = (1 + 4 + 1) s2 for white noise (d2 = x[k+1] - 2x[k] + x[k-1]).
D2_VARIANCE_FACTOR = 6.0

# D = [x^2, y^2, z^2, 2yz, 2xz, 2xy, 2x, 2y, 2z, 1] (docs/MODELS.md): coefficient and
# exponents of each column; S[i, j] = c_i c_j mean(w^(e_i + e_j)).
_DESIGN = (
    (1.0, (2, 0, 0)), (1.0, (0, 2, 0)), (1.0, (0, 0, 2)),
    (2.0, (0, 1, 1)), (2.0, (1, 0, 1)), (2.0, (1, 1, 0)),
    (2.0, (1, 0, 0)), (2.0, (0, 1, 0)), (2.0, (0, 0, 1)), (1.0, (0, 0, 0)),
)  # fmt: skip
_SCATTER_INDEX = np.array(
    [[MOMENT_INDEX[tuple(a + b for a, b in zip(ei, ej))] for _, ej in _DESIGN] for _, ei in _DESIGN]
)
_SCATTER_COEF = np.array([[ci * cj for cj, _ in _DESIGN] for ci, _ in _DESIGN])
_DEGREE = np.array([sum(e) for e in EXPONENTS])


# ---- moments of the fit's coordinates ------------------------------------------------


@dataclass(frozen=True)
class ScaledMoments:
    """The 35 mean moments of w = (m - centre) / sigma, the reference's frame.

    `centre` is the mean of the samples and `sigma` their RMS distance from it
    (counts), as in reference.py, so a fit from these moments and the
    reference's fit of the samples are the same computation.
    """

    n: int
    centre: np.ndarray  # counts (3,)
    sigma: float  # counts
    mu: np.ndarray  # (35,) canonical order, dimensionless

    def get(self, a: int, b: int, c: int) -> float:
        return float(self.mu[MOMENT_INDEX[(a, b, c)]])

    def covariance(self) -> np.ndarray:
        """The sample covariance of w (3 x 3); the moments are central, so E[w w^T]."""
        unit = np.eye(3, dtype=int)
        return np.array([[self.get(*(unit[i] + unit[j])) for j in range(3)] for i in range(3)])


def _round_half_away(num: int, den: int) -> int:
    """round(num / den), ties away from zero, in exact integers (den > 0)."""
    q, r = divmod(abs(num), den)
    q += 2 * r >= den
    return q if num >= 0 else -q


def _binomial_terms(a: int, b: int, c: int) -> list[tuple[int, int, int, int, int]]:
    """(coefficient, power of the x, y, z shifts, index of the lower moment) of
    (x - sx)^a (y - sy)^b (z - sz)^c expanded; the shifts enter as (-s)^power."""
    return [
        (math.comb(a, i) * math.comb(b, j) * math.comb(c, k), a - i, b - j, c - k,
         MOMENT_INDEX[(i, j, k)])
        for i in range(a + 1) for j in range(b + 1) for k in range(c + 1)
    ]  # fmt: skip


_SHIFT = tuple(_binomial_terms(*e) for e in EXPONENTS)


def shifted_moments(values: list, shift: tuple) -> list:
    """Moments (or sums) of m - shift from those of m, exactly in the numbers' own type."""
    powers = [[(-s) ** e for e in range(5)] for s in shift]
    px, py, pz = powers
    return [
        sum(coef * px[i] * py[j] * pz[k] * values[low] for coef, i, j, k, low in terms)
        for terms in _SHIFT
    ]


def scaled_moments(sums: MomentSums) -> ScaledMoments:
    """The sums centred exactly on the integer-rounded mean (Python integers), divided by n
    once each (correctly rounded), then moved by the remaining sub-count offset to the
    float mean and scaled by sigma in float64. ValueError for n = 0."""
    if sums.n <= 0:
        raise ValueError("no samples")
    n = sums.n
    c_int = tuple(_round_half_away(sums.sums[i], n) for i in (1, 2, 3))
    exact = shifted_moments(list(sums.sums), c_int)
    mean_int = [s / n for s in exact]  # int / int: correctly rounded
    centre = np.array([sums.sums[i] / n for i in (1, 2, 3)])  # = samples.mean(axis=0)
    offset = tuple(float(centre[i] - c_int[i]) for i in range(3))  # |offset| <= 0.5 count
    central = np.array(shifted_moments(mean_int, offset))
    sigma2 = float(central[4] + central[7] + central[9])
    sigma = math.sqrt(sigma2) if sigma2 > 0.0 else 0.0
    mu = central / sigma**_DEGREE if sigma > 0.0 else central
    return ScaledMoments(n, centre, sigma, mu)


# ---- the noise correction -------------------------------------------------------------


def hermite_terms(k: int) -> tuple[tuple[int, int], ...]:
    """t_k(x) = sum over (j, coef) of coef s2^j x^(k - 2j): He_k scaled to variance s2."""
    return tuple(
        (j, (-1) ** j * math.factorial(k) // (math.factorial(j) * math.factorial(k - 2 * j) * 2**j))
        for j in range(k // 2 + 1)
    )


def _correction_table() -> tuple[tuple[tuple[int, int, int], ...], ...]:
    """Per moment: its (power of s2, integer coefficient, index of the raw moment) terms."""
    table = []
    for a, b, c in EXPONENTS:
        terms = []
        for ja, ca in hermite_terms(a):
            for jb, cb in hermite_terms(b):
                for jc, cc in hermite_terms(c):
                    low = MOMENT_INDEX[(a - 2 * ja, b - 2 * jb, c - 2 * jc)]
                    terms.append((ja + jb + jc, ca * cb * cc, low))
        table.append(tuple(terms))
    return tuple(table)


CORRECTION = _correction_table()
"""CORRECTION[i]: the terms of corrected moment i (docs/MODELS.md lists them)."""


def correct_moments(mu: np.ndarray, s2: float) -> np.ndarray:
    """Mean moments of noisy data -> unbiased estimates of the clean data's moments.

    `s2` is the per-axis noise variance in the moments' own units squared (w units:
    counts^2 / sigma^2). Exact for independent Gaussian noise of equal variance on
    the three axes, at any centre (the correction commutes with a fixed shift).
    """
    powers = (1.0, s2, s2 * s2)
    out = np.empty(len(mu))
    for i, terms in enumerate(CORRECTION):
        out[i] = sum(coef * powers[p] * mu[low] for p, coef, low in terms)
    return out


def scatter(mu: np.ndarray) -> np.ndarray:
    """S = mean(D D^T), 10 x 10, from the 35 mean moments."""
    return mu[_SCATTER_INDEX] * _SCATTER_COEF


def _is_positive_definite(m: np.ndarray) -> bool:
    try:
        np.linalg.cholesky(m)
    except np.linalg.LinAlgError:
        return False
    return bool(np.all(np.isfinite(m)))


def noise_var_bound(mom: ScaledMoments) -> float:
    """ALS's own noise estimate (counts^2): the largest s2 for which the corrected full-model
    scatter matrix is positive definite, i.e. where its smallest eigenvalue reaches 0.

    S(s2) is a quadratic polynomial in s2. It is positive definite at 0 for noisy data,
    and cannot be beyond the smallest eigenvalue of the sample covariance (the
    corrected covariance of the linear block is that minus s2), which is at most
    trace(cov) / 3. The first s2 that fails is found in steps of 1/BOUND_GRID of that,
    then by halving the step (see BOUND_GRID for the C core's shorter search). 0 when even the raw
    matrix is not positive definite (noise-free data: the matrix is singular).
    """
    if mom.sigma <= 0.0:
        return 0.0
    step = float(mom.mu[4] + mom.mu[7] + mom.mu[9]) / (3.0 * BOUND_GRID)  # w units^2
    lo, failed = 0.0, False
    left = BOUND_GRID if _is_positive_definite(scatter(mom.mu)) else 0
    while left:
        if failed:
            step *= 0.5
        trial = lo + step
        if _is_positive_definite(scatter(correct_moments(mom.mu, trial))):
            lo = trial
        elif not failed:
            failed, left = True, BOUND_HALVINGS + 1
        left -= 1
    return lo * mom.sigma**2


def second_difference_noise_var(samples: np.ndarray) -> float:
    """The per-axis noise variance (counts^2) of a recording in time order, from second
    differences of consecutive samples: d2 = m[k+1] - 2 m[k] + m[k-1] has E[d2^2] =
    6 s2 for white noise on a trajectory slow enough that its own d2 is small. The mean
    over the three axes (ALS takes one variance for all of them).

    This is what the board can accumulate while collecting (docs/MODELS.md: three
    integer sums of d2^2 and a count). The trajectory adds its own d2^2 / 6: about
    (field |omega|^2 dt^2)^2 / 6, e.g. 9 counts^2 for 6,000 counts turned at 100
    degrees/s sampled at 50 Hz, against s2 = 900 counts^2 at 0.5 % noise.
    """
    m = np.asarray(samples, dtype=float)
    if m.ndim != 2 or m.shape[1] != 3:
        raise ValueError(f"samples must be an n x 3 array, got shape {m.shape}")
    if len(m) < 3:
        raise ValueError("second differences need at least 3 samples")
    d2 = m[2:] - 2.0 * m[1:-1] + m[:-2]
    return float(np.mean(d2 * d2) / D2_VARIANCE_FACTOR)


# ---- the fit --------------------------------------------------------------------------


@dataclass(frozen=True)
class AlsFit:
    """An ALS fit: `result` as the reference reports one (coverage 0: the sums hold no
    directions), and the noise variances (counts^2, per axis)."""

    result: FitResult
    noise_var: float  # the correction applied
    noise_var_bound: float  # ALS's own estimate (the most the data allow)
    noise_var_given: float | None  # what the caller gave (None: the estimate was used)
    noise_plausible: bool = True  # False: the estimate exceeded NOISE_MAX_REL, not applied


def _shape_status(mom: ScaledMoments, model: str) -> Status | None:
    """too_few, all_alike, collinear, coplanar (docs/MODELS.md), or None."""
    if mom.n < reference.MIN_SAMPLES[model]:
        return Status.TOO_FEW
    if mom.sigma <= 0.0:
        return Status.ALL_ALIKE
    ev = np.linalg.eigvalsh(mom.covariance())[::-1]
    if ev[1] <= reference.FLAT_RATIO * ev[0]:
        return Status.COLLINEAR
    if ev[2] <= reference.FLAT_RATIO * ev[0]:
        return Status.COPLANAR
    return None


def residual_rms_from_moments(mu_raw: np.ndarray, a_inv_w: np.ndarray, b_w: np.ndarray) -> float:
    """RMS((|h|^2 - 1) / 2) over the (noisy) samples, from their raw moments.

    |h|^2 - 1 = D(w) . v with v = [Q's six, -Q b, b^T Q b - 1], Q = A_inv_w^2, so its
    mean square is v^T S v (float64 cancellation: about 1e-8 for noise-free data).
    """
    q = a_inv_w @ a_inv_w
    qb = q @ b_w
    v = np.array([q[0, 0], q[1, 1], q[2, 2], q[1, 2], q[0, 2], q[0, 1], *(-qb), b_w @ qb - 1.0])
    ms = float(v @ scatter(mu_raw) @ v)
    return math.sqrt(max(ms, 0.0)) / 2.0


def fit(sums: MomentSums, model: str = "full", noise_var: float | None = None,
        for_auto: bool = False) -> AlsFit:
    """ALS fit of `model` (sphere, axis, full) from the exact sums.

    `noise_var`: per-axis noise variance in counts^2 (a); None: ALS's own estimate,
    the bound (b), applied only if it is at most (NOISE_MAX_REL sigma)^2. A given
    value above the bound is clipped to it. `for_auto`: auto's branch rule
    (reference.solve_scatter_3d).
    """
    if model not in MODELS:
        raise ValueError(f"unknown model {model!r}; expected one of {', '.join(MODELS)}")
    if noise_var is not None and not (math.isfinite(noise_var) and noise_var >= 0.0):
        raise ValueError(f"noise variance must be a finite number >= 0, got {noise_var!r}")
    if sums.n <= 0:
        return AlsFit(failed(Status.TOO_FEW, model, ENGINE, 0), 0.0, 0.0, noise_var)
    with np.errstate(all="ignore"):
        mom = scaled_moments(sums)
        status = _shape_status(mom, model)
        if status is not None:
            return AlsFit(failed(status, model, ENGINE, mom.n), 0.0, 0.0, noise_var)
        bound = noise_var_bound(mom)
        if noise_var is None and bound > (NOISE_MAX_REL * mom.sigma) ** 2:
            return AlsFit(_solve(mom, model, 0.0, for_auto), 0.0, bound, None,
                          noise_plausible=False)
        s2 = bound if noise_var is None else min(noise_var, bound)
    return AlsFit(_solve(mom, model, s2, for_auto), s2, bound, noise_var)


def _solve(mom: ScaledMoments, model: str, s2: float, for_auto: bool) -> FitResult:
    """The reference's solve of the moments corrected by s2 (counts^2), in counts."""
    corrected = scatter(correct_moments(mom.mu, s2 / mom.sigma**2))
    try:
        a_inv_w, b_w, field_w, branch = reference.solve_scatter_3d(corrected, model, for_auto)
    except reference.SolveError as err:
        return failed(err.status, model, ENGINE, mom.n)
    residual = residual_rms_from_moments(mom.mu, a_inv_w, b_w)
    a_inv = a_inv_w / mom.sigma
    b = mom.centre + mom.sigma * b_w
    field = mom.sigma * field_w
    error_deg = prediction.predicted_error_moments(mom, model, a_inv, b, s2)
    if not all(math.isfinite(x) for x in [*a_inv.ravel(), *b, field, residual, error_deg]):
        return failed(Status.NUMERIC, model, ENGINE, mom.n)
    return FitResult(
        status=Status.OK.wire_name,
        model=model,
        engine=ENGINE,
        n=mom.n,
        a_inv=a_inv,
        b=b,
        field=field,
        residual_rms=residual,
        coverage=0.0,
        error_deg=error_deg,
        branch=branch,
        message=Status.OK.message,
    )


def fit_samples(samples: np.ndarray, model: str = "full",
                noise_var: float | None = None) -> AlsFit:
    """`fit` of the exact sums of integer samples (n x 3 int16 counts)."""
    return fit(moment_sums(samples), model, noise_var)


# Statuses the board finds before any solve (the shape and count checks): the same with
# or without the correction.
_BEFORE_SOLVE = {s.wire_name for s in (Status.TOO_FEW, Status.ALL_ALIKE, Status.COLLINEAR,
                                       Status.COPLANAR)}


def board_reference(samples: np.ndarray, model: str = "auto") -> FitResult:
    """The float64 reference of the firmware built with IFIT_ALS (the Mega's), any model.

    As the board: the count and shape checks and planar fits (asked for, or `auto` on
    coplanar data) are the reference's, uncorrected; sphere, axis and full are ALS fits
    with its own noise estimate (`fit`); `auto` keeps the lowest BIC of those three, ties
    to the simpler. Coverage is counted on the samples calibrated by the result, as the
    reference does. `samples`: n x 3 int16 counts.
    """
    samples = np.asarray(samples)
    plain = reference.fit(samples.astype(float), model)
    if model == "planar" or plain.model == "planar" or plain.status in _BEFORE_SOLVE:
        return plain
    sums = moment_sums(samples)
    if model != "auto":
        return _with_coverage(samples, fit(sums, model).result)
    fits = [fit(sums, m, for_auto=True).result for m in MODELS]
    residuals = {r.model: (r.residual_rms if r.ok else 0.0) for r in fits}
    good = [r for r in fits if r.ok]
    chosen = min(good, key=reference.bic) if good else fits[-1]
    return replace(_with_coverage(samples, chosen), reason=REASON_BIC, model_residuals=residuals)


def _with_coverage(samples: np.ndarray, result: FitResult) -> FitResult:
    if not result.ok:
        return result
    h = (samples.astype(float) - result.b) @ np.asarray(result.a_inv).T
    return replace(result, coverage=coverage_fraction(h))
