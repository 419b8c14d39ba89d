/*
 * ifit_fit: the checks of docs/MODELS.md in their order, the exact
 * power-of-two scaling, the Li-Griffiths / Frobenius branch rule, `auto`
 * (coplanar -> planar, else the lowest BIC of sphere, axis, full) and the
 * mapping back to input units. Nothing but zeros leaves on an error.
 *
 * Stack: the exact centring (ifit_mom_centre, 420 bytes of sums) returns
 * before the float solve starts; the solve keeps the centred float moments
 * (on ifit_fit's frame, or in the scratch ifit_fit_work's caller lends),
 * one factored scatter matrix and one quadric (whose bytes double as the
 * eigen-solve's scratch) at a time, and `auto` keeps no second result: it
 * solves the winner again unless that was the last one solved.
 */
#include <math.h>
#include <stddef.h>
#include <string.h>

#include "ifit_fit_int.h"
#include "ifit_pgm.h"

/* Parameters of a model: sphere 4, axis 7, full 10, planar 5. Samples
 * below twice that are too few; the BIC counts them. */
static uint8_t params(ifit_model model) {
  return model == IFIT_MODEL_PLANAR ? 5 : (uint8_t)(3 * model + 1);
}

/* Covariance eigenvalue ratios below this mean a line / a plane. */
#define IFIT_FLAT_RATIO 1.0e-3f

/* The most per-axis noise a noise estimate may claim, squared, as a share
 * of the samples' mean square distance from their centre (0.05^2): above
 * it the spread is spikes or a moving field, not sensor noise (the result
 * says noise_rejected); ALS's fit is then the uncorrected one. */
#define IFIT_NOISE_MAX_REL2 2.5e-3f

#if IFIT_ALS

/* The noise variance bound: a bisection of [0, 2 GRID steps], a GRID step
 * being 1/GRID of trace(cov) / 3 (at least the covariance's smallest
 * eigenvalue, beyond which the linear block is indefinite), in HALVINGS + 1
 * trials (13 Choleskys with the one at 0). Two steps (2/768 of trace(cov))
 * already lie past the plausible 2.5e-3 of it, so nothing plausible is out
 * of reach; the matrix need not stay indefinite beyond a second root, but
 * within one step it does on every bench data set. HALVINGS resolves the
 * variance to 2^-8 of it at 1% noise. */
#define IFIT_BOUND_GRID 256
#define IFIT_BOUND_HALVINGS 11
#endif

typedef char ifit_numbers_in_a_row[offsetof(ifit_result, residual_rms) ==
                                   offsetof(ifit_result, a_inv) + 13 * sizeof(float) ? 1 : -1];

/* The numbers of one model's fit, a_inv .. error_deg, zeroed; `auto` keeps
 * the models' residuals in model_residual across its fits. */
static void zero_numbers(ifit_result *out) {
  memset((char *)out + offsetof(ifit_result, a_inv), 0,
         offsetof(ifit_result, model_residual) - offsetof(ifit_result, a_inv));
}

/* The second moments xx, xy, yy, xz, yz, zz (packed 3 x 3 order) and the
 * means of their factors: canonical sum numbers. */
static const uint8_t COV_SUMS[IFIT_PK_SIZE(3)][3] IFIT_FLASH = {
    {4, 1, 1}, {5, 1, 2}, {7, 2, 2}, {6, 1, 3}, {8, 2, 3}, {9, 3, 3}};

/* The centred second moments xx + yy (+ zz for dim 3), sums 4, 7, 9: the
 * sign rule's trace walk (ifit_sum3) from sum 4. */
IFIT_NEAR_FP IFIT_NOINLINE static float squares(const float *mu, uint8_t dim) {
  return ifit_sum3(mu + 4, 3, dim);
}

/* all_alike, collinear or coplanar from the sample covariance (x-y only
 * for dim 2); IFIT_OK if the data span the dimension. */
IFIT_NEAR_FP static ifit_status shape(const ifit_centred *cd, uint8_t dim) {
  const float *mu = cd->mu;
  /* The centred sums of squares (xx, yy, zz: numbers 4, 7, 9) are exact
   * integers rounded once: zero only if every sample sits on the centre. */
  if (!ifit_positive(squares(mu, dim))) {
    return IFIT_E_ALL_ALIKE;
  }
  /* cov = mean(x_i x_j) - mean(x_i) mean(x_j); |mean - c| <= 1/2 */
  float l[IFIT_PK_SIZE(3)];
  const uint8_t *s = COV_SUMS[0];
  for (float *li = l; li < l + IFIT_PK_SIZE(3); li++, s += 3) {
    *li = mu[ifit_flash_u8(&s[0])] - mu[ifit_flash_u8(&s[1])] * mu[ifit_flash_u8(&s[2])];
  }
  if (!ifit_jacobi(l, NULL, dim, IFIT_JACOBI_FULL)) {
    return IFIT_E_NUMERIC;
  }
  /* The eigenvalues on the diagonal of l. Sorted, a line has its second below
   * flat = 10^-3 times the largest, a plane its third: counted without
   * the sort, the ones below flat are the smallest, so dim - 1 of them is
   * a line (and all of them when none is positive). */
  float top = 0.0f;
  const float *d = l;  /* walks the diagonal: IFIT_PK(i, i) */
  for (uint8_t i = 0; i < dim; i++, d += i + 1) {
    top = ifit_max(top, *d);
  }
  const float flat = IFIT_FLAT_RATIO * top;
  uint8_t low = 0;
  d = l;
  for (uint8_t i = 0; i < dim; i++, d += i + 1) {
    low = (uint8_t)(low + (*d <= flat));
  }
  if (low >= dim - 1) {
    return IFIT_E_COLLINEAR;
  }
  return low ? IFIT_E_COPLANAR : IFIT_OK;
}

/* k = round(log2 sigma): sigma^2 in [2^(2k-1), 2^(2k+1)), i.e. k is
 * floor(E / 2) for sigma^2 = f 2^E, f in [1/2, 1): E = B - 126 for the
 * biased exponent B of a normal sigma^2, and a positive one is (exact
 * sums of integers over n <= 65535: at least 2^-16). Out of line where
 * the noise bound calls it too. */
#if IFIT_ALS
IFIT_NOINLINE
#endif
static int8_t scale_exponent(float sigma2) {
  return (int8_t)((ifit_exp_bits(sigma2) >> 1) - 63);  /* floor((B - 126) / 2) */
}

/* The model's quadric in w coordinates, solved by the branch rule of
 * docs/MODELS.md and eigen-decomposed: for axis and full the Frobenius
 * answer stands if it is an ellipsoid, and for a model asked for by name
 * (not auto's, reason bic) only outside the k = 4 set, so that `full` is
 * the tutorial's fit wherever k = 4 reaches; otherwise the Li-Griffiths
 * (or, for planar, Fitzgibbon) answer is solved and stands. */
/* Out of line, as are the stages it calls: inlined into solve_model,
 * their spill slots land past byte 63 of its 400-byte frame, where every
 * access costs the AVR 8 bytes of address arithmetic. */
IFIT_NOINLINE static ifit_status solve_quadric(const ifit_wmom *w, const ifit_reduced *r,
                                               ifit_model model, ifit_branch_work *work,
                                               float *unexplained, ifit_result *out) {
  uint8_t branch = model == IFIT_MODEL_AXIS || model == IFIT_MODEL_FULL ? IFIT_BRANCH_FROBENIUS
                                                                         : IFIT_BRANCH_LG;
  float v1_norm2;
  for (;;) {
    const ifit_status st = ifit_solve_branch(r, model, branch, work, &v1_norm2);
    if (branch == IFIT_BRANCH_LG) {
      if (st != IFIT_OK) {
        return st;
      }
      break;
    }
    if (st == IFIT_OK &&
        ifit_quadric_frobenius_stands(work->quad.v, out->reason == IFIT_REASON_BIC)) {
      out->branch = IFIT_BRANCH_FROBENIUS;
      break;
    }
    branch = IFIT_BRANCH_LG;
  }
  /* mean (D.v)^2 of the corrected S is 1 - delta |v1|^2 (v1^T M' v1 = 1);
   * with a noise correction the samples' own comes from the raw moments */
  const ifit_centred *cd = IFIT_WMOM_CD(w);
#if IFIT_ALS
  *unexplained = ifit_positive(cd->noise_var)
                     ? ifit_raw_mean_square(w, work->quad.v)
                     : 1.0f - r->delta * v1_norm2;
#else
  *unexplained = 1.0f - r->delta * v1_norm2;
#endif
  /* the running estimate skips it (it needs none, every 32 samples), and
   * so do auto's models that cannot win (with the noise bound, auto has
   * few cycles left to its 4 M) */
  if (cd->error_wanted) {
    out->error_deg = ifit_error_deg(r, work, *unexplained, cd->n);
  }
  return ifit_quadric_eig(work->quad.v, model == IFIT_MODEL_PLANAR ? 2 : 3, &work->quad);
}

/* What one model's solve keeps on the stack, scalars first (see
 * ifit_reduced). */
typedef struct {
  float unexplained, s;
  ifit_wmom w;
  ifit_reduced r;
  ifit_branch_work work;
} solve_frame;

/* The calibration of one model into out, the 3-D models' moments first
 * corrected for cd->noise_est (with IFIT_ALS ALS's estimate; without, 0
 * but in auto's corrected solve, denoise_auto). */
static ifit_status solve_model(ifit_centred *cd, ifit_model model, ifit_result *out) {
  const float *mu = cd->mu;
  solve_frame f;
  f.w.mu = mu;
  f.w.k = scale_exponent(squares(mu, model == IFIT_MODEL_PLANAR ? 2 : 3));
  /* planar starts from raw moments: alone on its data, first after the
   * re-centring (auto solves it only on coplanar data) */
  if (model != IFIT_MODEL_PLANAR) {
    ifit_denoise(cd, cd->noise_est);
  }
  ifit_status st = ifit_reduce(&f.w, model, &f.r);
  if (st == IFIT_OK) {
    st = solve_quadric(&f.w, &f.r, model, &f.work, &f.unexplained, out);
  }
  if (st == IFIT_OK) {
    st = ifit_quadric_calibrate(&f.work.quad, cd->c, f.w.k, out, &f.s);
  }
  if (st != IFIT_OK) {
    return st;
  }
  out->residual_rms = ldexpf(sqrtf(ifit_max(0.0f, f.unexplained)) / f.s, -1);  /* / (2 s), exactly */
  /* a_inv, b, field and residual_rms are 14 consecutive floats (checked above) */
  const float *numbers = (const float *)((const char *)out + offsetof(ifit_result, a_inv));
  return ifit_finite(numbers, 14) ? IFIT_OK : IFIT_E_NUMERIC;
}

/* One model on centred moments whose shape check gave `shape_st`. */
static ifit_status fit_model(ifit_centred *cd, ifit_status shape_st, ifit_model model,
                             uint8_t reason, ifit_result *out) {
  zero_numbers(out);
  out->model = model;
  out->reason = reason;
  out->branch = IFIT_BRANCH_LG;
  ifit_status st = shape_st;
  if (cd->n < 2u * params(model)) {
    st = IFIT_E_TOO_FEW;
  }
  if (st == IFIT_OK) {
    st = solve_model(cd, model, out);
  }
  if (st != IFIT_OK) {
    zero_numbers(out);
    out->branch = IFIT_BRANCH_LG;
  }
  out->status = st;
  return st;
}

/* Whether x^n > n^dk (x the ratio of the best model's rms^2 to the
 * richer one's, dk its extra parameters): x^n by squaring, then dk
 * divisions by n. Out of line: fewer registers for fit_auto's frame. */
IFIT_NEAR_FP IFIT_NOINLINE static uint8_t bic_lower(float x, uint16_t n, uint8_t dk) {
  float power = 1.0f;
  for (uint16_t e = n; e; e >>= 1) {
    if (e & 1u) {
      power *= x;
    }
    x *= x;
  }
  for (; dk; dk--) {
    power /= (float)n;
  }
  return power > 1.0f;
}

/* Out of line, so its frame is not under the exact centring's. shape3:
 * shape(cd, 3). */
IFIT_NOINLINE static ifit_status fit_auto(ifit_centred *cd, ifit_status shape3, ifit_result *out) {
  if (shape3 == IFIT_E_COPLANAR) {
    return fit_model(cd, shape(cd, 2), IFIT_MODEL_PLANAR, IFIT_REASON_COPLANAR, out);
  }
  /* BIC = n ln(rms^2) + k ln(n); a perfect fit counts as rms^2 = 1e-30,
   * keeping it finite. Model m beats the best so far, b (dk = k_m - k_b
   * more parameters), iff its BIC is smaller, i.e. without a logarithm iff
   * (rms_b^2 / rms_m^2)^n > n^dk (docs/MODELS.md has the error bound). The
   * richest model last, so that with no success its error is in out (and
   * model_residual still all zero); the winner is solved again (the same
   * numbers) if it was not the last. */
  const uint16_t n = cd->n;
  ifit_model best = 0;
  float best_rms2 = 0.0f;
  const uint8_t wanted = cd->error_wanted;
  for (ifit_model m = IFIT_MODEL_SPHERE; m <= IFIT_MODEL_FULL; m++) {
    cd->error_wanted = wanted && m == IFIT_MODEL_FULL;  /* full may win; the others are solved again */
    if (fit_model(cd, shape3, m, IFIT_REASON_BIC, out) == IFIT_OK) {
      const float rms = out->residual_rms;
      out->model_residual[m - 1] = rms;
      const float rms2 = ifit_max(1.0e-30f, rms * rms);
      /* ties keep the simpler model */
      if (!best || bic_lower(best_rms2 / rms2, n, (uint8_t)(3 * (m - best)))) {
        best = m;
        best_rms2 = rms2;
      }
    }
  }
  if (best && best != IFIT_MODEL_FULL) {
    cd->error_wanted = wanted;
    (void)fit_model(cd, shape3, best, IFIT_REASON_BIC, out);
  }
  return out->status;
}

#if IFIT_ALS
/* Whether the full model's S for the correction s2 is positive definite
 * (a Cholesky factorisation of all of it succeeds). The scatter matrix on
 * this frame: on the bound's, its scalars would sit past the AVR's 63-byte
 * reach of the frame pointer. */
IFIT_NOINLINE static uint8_t definite(const ifit_wmom *w, float s2) {
  ifit_reduced r;
  ifit_denoise(IFIT_WMOM_CD(w), s2);
  ifit_scatter(w, IFIT_MODEL_FULL, &r);
  return ifit_chol(r.f, IFIT_NV);
}
#endif

#if !IFIT_ALS
/* auto's noise correction without ALS's bound (docs/MODELS.md, "auto"):
 * out is auto's plain 3-D fit. Its residual's mean square is about the
 * per-axis noise variance s2 times ||A_inv||_F^2 / 3 (noise isotropic in
 * counts, seen through A_inv from every direction), so the chosen model is
 * solved again on the moments corrected for s2, or for s2/2 or s2/4 where
 * that solve fails (S(s2) not positive definite: the estimate runs high at
 * high noise), else plain again. The residual, predicted error and model
 * residuals stay the plain fit's: what auto chose by. */
/* Inlined into fit_work: its own frame would sit on the deepest stack of a
 * calibration, 6 B over the Uno's budget. */
static void denoise_auto(ifit_centred *cd, ifit_result *out) {
  const float res = out->residual_rms, err = out->error_deg;
  float s2 = 3.0f * res * res / ifit_dot(out->a_inv, out->a_inv, 9);
  /* more than sensor noise, as ALS's bound would say (the device refuses it) */
  out->noise_rejected = s2 > IFIT_NOISE_MAX_REL2 * squares(cd->mu, 3);
  cd->error_wanted = 0;
  for (uint8_t t = 0;; t++) {
    cd->noise_est = t < 3 ? s2 : 0.0f;
    if (fit_model(cd, IFIT_OK, out->model, IFIT_REASON_BIC, out) == IFIT_OK || t == 3) {
      break;
    }
    s2 *= 0.5f;
  }
  out->residual_rms = res;
  out->error_deg = err;
}
#endif

#if IFIT_ALS

/* ALS's own noise estimate for the raw centred moments (input units^2):
 * the largest s2 for which the full model's S(s2') is positive definite on
 * all of [0, s2] (0 if even the raw S is not), if plausible, else -1.
 * The moments are left corrected by some s2'. Out of line: its scatter
 * matrix is gone before a solve's frame is made. */
IFIT_NOINLINE float ifit_noise_bound(ifit_centred *cd) {
  ifit_wmom w;
  const float sq = squares(cd->mu, 3);
  w.mu = cd->mu;
  w.k = scale_exponent(sq);
  float step = sq * (2.0f / (3.0f * IFIT_BOUND_GRID));
  float lo = 0.0f;
  /* none if even the raw S is not positive definite (noise-free: 0) */
  if (definite(&w, 0.0f)) {
    for (uint8_t k = 0; k <= IFIT_BOUND_HALVINGS; k++) {
      step *= 0.5f;
      const float t = lo + step;
      if (definite(&w, t)) {
        lo = t;
      }
    }
  }
  return lo > IFIT_NOISE_MAX_REL2 * sq ? -1.0f : lo;
}
#endif

#if IFIT_ENG_ELLIPSOID_GATE
ifit_status ifit_ellipsoid_step(const ifit_moments *m, ifit_ell_stage *s, uint8_t step,
                                ifit_result *out) {
  ifit_centred *cd = &s->cd;
  ifit_status st = IFIT_OK;
  if (step == 0) {
    if (m->refused || m->n < 2u * params(IFIT_MODEL_FULL)) {
      return IFIT_E_TOO_FEW;
    }
    ifit_mom_centre(m, cd);  /* raw moments: noise_var 0 */
    st = shape(cd, 3);
    if (st == IFIT_OK) {
      s->w.mu = cd->mu;
      s->w.k = scale_exponent(squares(cd->mu, 3));
      st = ifit_reduce(&s->w, IFIT_MODEL_FULL, &s->r);
    }
  } else if (step == 1) {
    st = ifit_branch_shift(&s->r, IFIT_MODEL_FULL, IFIT_BRANCH_FROBENIUS, &s->work, &s->bound);
  } else if (step == 2) {
    st = ifit_branch_vector(&s->r, IFIT_MODEL_FULL, IFIT_BRANCH_FROBENIUS, &s->work, s->bound,
                            &s->v1_norm2);
    if (st == IFIT_OK && !ifit_quadric_frobenius_stands(s->work.quad.v, 1)) {
      st = IFIT_E_NOT_ELLIPSOID;
    }
  } else {
    float scale;
    st = ifit_quadric_eig(s->work.quad.v, 3, &s->work.quad);
    if (st == IFIT_OK) {
      st = ifit_quadric_calibrate(&s->work.quad, cd->c, s->w.k, out, &scale);
    }
    if (st == IFIT_OK) {
      const float unexplained = 1.0f - s->r.delta * s->v1_norm2;
      out->residual_rms = ldexpf(sqrtf(ifit_max(0.0f, unexplained)) / scale, -1);
    }
    out->status = st;
  }
  return st;
}
#endif

/* The lent scratch holds the centred moments (ifit_fit_work). */
typedef char ifit_work_fits[sizeof(ifit_centred) <= IFIT_FIT_WORK_BYTES ? 1 : -1];

/* ifit_fit_work; `final`: a calibration, not the running estimate, so with
 * the predicted error and (IFIT_ALS) the noise-bias correction. */
static ifit_status fit_work(const ifit_moments *m, ifit_model model, ifit_result *out, void *work,
                            uint8_t final) {
#if IFIT_ALS
  IFIT_SAVES("r12");  /* closes the gap in r10..r17 (see ifit_pgm.h) */
#endif
  if (out == NULL) {
    return IFIT_E_BAD_ARG;
  }
  /* all zero: status ok, branch lg, reason requested, every number 0 */
  memset(out, 0, sizeof *out);
  const uint8_t is_auto = model == IFIT_MODEL_AUTO;
  out->n = m != NULL ? m->n : 0;
  out->model = is_auto || model >= IFIT_MODEL_COUNT ? IFIT_MODEL_FULL : model;
  if (is_auto) {
    out->reason = IFIT_REASON_BIC;
  }
  ifit_status st = IFIT_E_BAD_ARG;
  if (m != NULL && work != NULL && model < IFIT_MODEL_COUNT) {
    st = IFIT_E_OVERFLOW;
    /* The smallest minimum (sphere's 8) before centring, which needs n > 0. */
    if (!m->refused) {
      st = IFIT_E_TOO_FEW;
      if (m->n >= 2u * params(IFIT_MODEL_SPHERE)) {
        ifit_centred *cd = (ifit_centred *)work;
        ifit_mom_centre(m, cd);
        cd->error_wanted = final;
        /* on the raw moments (the bound below leaves them raw again); auto's is the 3-D one */
        const ifit_status shape_st = shape(cd, model == IFIT_MODEL_PLANAR ? 2 : 3);
        cd->noise_est = 0.0f;  /* the running estimate's, and planar's: uncorrected */
#if IFIT_ALS
        /* auto on coplanar data solves planar, uncorrected: no bound (1.3 M cycles) */
        if (final && model != IFIT_MODEL_PLANAR &&
            !(is_auto && shape_st == IFIT_E_COPLANAR)) {
          const float bound = ifit_noise_bound(cd);
          /* implausible: no correction, and the result says so (the
           * device refuses such a fit) */
          out->noise_rejected = bound < 0.0f;
          cd->noise_est = ifit_max(0.0f, bound);
          /* the bound moved the moments: exactly raw again for the checks,
           * the plain fit and the corrected ones' starting point */
          ifit_mom_centre(m, cd);
        }
#endif
        if (is_auto) {
          st = fit_auto(cd, shape_st, out);
#if !IFIT_ALS
          if (final && st == IFIT_OK && out->model != IFIT_MODEL_PLANAR) {
            denoise_auto(cd, out);
          }
#endif
          return out->status;
        }
        return fit_model(cd, shape_st, model, IFIT_REASON_REQUESTED, out);
      }
    }
  }
  out->status = st;
  return st;
}

ifit_status ifit_fit_work(const ifit_moments *m, ifit_model model, ifit_result *out, void *work) {
  return fit_work(m, model, out, work, 1);
}

ifit_status ifit_fit_estimate(const ifit_moments *m, ifit_model model, ifit_result *out) {
  ifit_centred cd;
  return fit_work(m, model, out, &cd, 0);
}

/* The centred moments on this frame: what ifit_fit_work's callers lend. */
ifit_status ifit_fit(const ifit_moments *m, ifit_model model, ifit_result *out) {
  ifit_centred cd;
  return ifit_fit_work(m, model, out, &cd);
}

ifit_status ifit_apply(const ifit_result *r, const float m[3], float h[3]) {
  if (h == NULL) {
    return IFIT_E_BAD_ARG;
  }
  h[0] = h[1] = h[2] = 0.0f;
  if (r == NULL || m == NULL || r->status != IFIT_OK || !ifit_finite(m, 3)) {
    return IFIT_E_BAD_ARG;
  }
  float d[3];
  for (uint8_t i = 0; i < 3; i++) {
    d[i] = m[i] - r->b[i];
  }
  for (uint8_t i = 0; i < 3; i++) {
    h[i] = ifit_dot(&r->a_inv[i * 3], d, 3);
  }
  return IFIT_OK;
}
