/* Multi-position triad calibration: eq. 7 residuals, observability, dog-leg solve. See calib_fit.h. */
#include "calib/calib_fit.h"

#include <math.h>

#include "util/ibb_math.h"
#include <string.h>

#include "calib/calib.h"
#include "calib/finite_d.h"
#include "hal/err.h"

/* faces (+X -X +Y -Y +Z -Z), then edges (axis pairs (x,y), (x,z), (y,z), signs ++ +- -+ --), then corners,
 * in the order tools/ibb/scenario/scenarios.py cal_orientations() builds them */
static const int8_t k_canon[CALIB_N_CANONICAL][3] = {
    {1, 0, 0},   {-1, 0, 0},  {0, 1, 0},   {0, -1, 0},  {0, 0, 1},   {0, 0, -1},
    {1, 1, 0},   {1, -1, 0},  {-1, 1, 0},  {-1, -1, 0}, {1, 0, 1},   {1, 0, -1},
    {-1, 0, 1},  {-1, 0, -1}, {0, 1, 1},   {0, 1, -1},  {0, -1, 1},  {0, -1, -1},
    {1, 1, 1},   {1, 1, -1},  {1, -1, 1},  {1, -1, -1}, {-1, 1, 1},  {-1, 1, -1},
    {-1, -1, 1}, {-1, -1, -1},
};
/* names as fixed-size rows: no pointer table (the longest, "+X+Y+Z", and its NUL fill one row) */
static const char k_canon_name[CALIB_N_CANONICAL][7] = {
    "+X",     "-X",     "+Y",     "-Y",     "+Z",     "-Z",     "+X+Y",   "+X-Y",   "-X+Y",
    "-X-Y",   "+X+Z",   "+X-Z",   "-X+Z",   "-X-Z",   "+Y+Z",   "+Y-Z",   "-Y+Z",   "-Y-Z",
    "+X+Y+Z", "+X+Y-Z", "+X-Y+Z", "+X-Y-Z", "-X+Y+Z", "-X+Y-Z", "-X-Y+Z", "-X-Y-Z",
};

/* 1 / sqrt(number of non-zero components) of a canonical direction */
static const float k_inv_norm[4] = {0.0f, 1.0f, 0.70710678f, 0.57735027f};

static int canon_nz(int i)
{
    return (k_canon[i][0] != 0) + (k_canon[i][1] != 0) + (k_canon[i][2] != 0);
}

void calib_canonical_down(int i, double down[3])
{
    if (i < 0 || i >= CALIB_N_CANONICAL) {
        down[0] = down[1] = down[2] = 0.0;
        return;
    }
    const double n = sqrt((double)canon_nz(i));
    for (int a = 0; a < 3; a++) {
        down[a] = (double)k_canon[i][a] / n;
    }
}

/* unit "down" direction of canonical orientation i (0 <= i < 26), float */
static const float *canon_unit(int i)
{
    static float u[3];
    for (int a = 0; a < 3; a++) {
        u[a] = (float)k_canon[i][a] * k_inv_norm[canon_nz(i)];
    }
    return u;
}

__attribute__((noinline)) const char *calib_canonical_name(int i)
{
    return (i >= 0 && i < CALIB_N_CANONICAL) ? k_canon_name[i] : "?";
}

int calib_classify(const double f[3], double max_angle_rad)
{
    /* float: a 15 deg test does not need more */
    const float v[3] = {(float)f[0], (float)f[1], (float)f[2]};
    const float n = sqrtf(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
    if (!(n > 0.0f) || !isfinite(n)) {
        return -1;
    }
    int best = -1;
    float best_c = ibb_cosf((float)max_angle_rad);
    for (int i = 0; i < CALIB_N_CANONICAL; i++) {
        const float *d = canon_unit(i);
        /* at rest the accelerometer reads the specific force -g * down */
        const float c = -(v[0] * d[0] + v[1] * d[1] + v[2] * d[2]) / n;
        if (c >= best_c) {
            best_c = c;
            best = i;
        }
    }
    return best;
}

/* The observability check and the suggestions run in float32 on the FPU: they only compare
 * dilutions with a limit of 30 (information matrices of unit directions, entries <= n), and they
 * run while the operator turns the unit (after every captured orientation), where soft double
 * would cost ~20 times the instructions (docs/calibration.md). */

/* normalised information row of an ideal sensor at unit direction u (see calib_fit.h) */
static void info_row(const float u[3], float row[CALIB_NPAR])
{
    row[0] = -u[0] * u[0];
    row[1] = -u[1] * u[1];
    row[2] = -u[2] * u[2];
    row[3] = -u[1] * u[2];
    row[4] = u[0] * u[2];
    row[5] = -u[0] * u[1];
    row[6] = -u[0];
    row[7] = -u[1];
    row[8] = -u[2];
}

static void info_add(float A[CALIB_NPAR * CALIB_NPAR], const float u[3])
{
    float row[CALIB_NPAR];
    info_row(u, row);
    for (int a = 0; a < CALIB_NPAR; a++) {
        for (int b = 0; b < CALIB_NPAR; b++) {
            A[a * CALIB_NPAR + b] += row[a] * row[b];
        }
    }
}

/* sqrt(diag((A + eps I)^-1)) with A = L L^T: (A^-1)_jj = |L^-1 e_j|^2. A is overwritten with L.
 * The small ridge keeps the factorisation defined, so parameters in the null space come out with a
 * large dilution (>= ~1/sqrt(eps), far above the limit) instead of a failed factorisation. */
static float dilutions(float A[CALIB_NPAR * CALIB_NPAR], float dil[CALIB_NPAR])
{
    enum { P = CALIB_NPAR };
    float tr = 0.0f;
    for (int j = 0; j < P; j++) {
        tr += A[j * P + j];
    }
    const float eps = 1e-7f * (tr > 0.0f ? tr : 1.0f);
    bool ok = true;
    for (int j = 0; j < P && ok; j++) {
        A[j * P + j] += eps;
        float d = A[j * P + j];
        for (int k = 0; k < j; k++) {
            d -= A[j * P + k] * A[j * P + k];
        }
        ok = d > 0.0f;
        const float l = ok ? sqrtf(d) : 1.0f;
        A[j * P + j] = l;
        for (int i = j + 1; i < P; i++) {
            float t = A[i * P + j];
            for (int k = 0; k < j; k++) {
                t -= A[i * P + k] * A[j * P + k];
            }
            A[i * P + j] = t / l;
        }
    }
    float worst = 0.0f;
    for (int j = 0; j < P; j++) {
        float y[P], d2 = 0.0f;
        for (int i = j; i < P && ok; i++) { /* L y = e_j: y is zero above j */
            float t = (i == j) ? 1.0f : 0.0f;
            for (int k = j; k < i; k++) {
                t -= A[i * P + k] * y[k];
            }
            y[i] = t / A[i * P + i];
            d2 += y[i] * y[i];
        }
        dil[j] = (ok && d2 < 1e30f) ? sqrtf(d2) : HUGE_VALF;
        if (dil[j] > worst) {
            worst = dil[j];
        }
    }
    return worst;
}

/* n readings, double or float (exactly one of d, f is set) */
typedef struct vsrc {
    const double (*d)[3];
    const float (*f)[3];
} vsrc_t;

static void vat(vsrc_t src, int k, double out[3])
{
    for (int a = 0; a < 3; a++) {
        out[a] = src.d != NULL ? src.d[k][a] : (double)src.f[k][a];
    }
}

static bool unit_of(const double v[3], double u[3])
{
    const double n = sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
    if (!(n > 0.0) || !ibb_finite_d(n)) {
        return false;
    }
    for (int a = 0; a < 3; a++) {
        u[a] = v[a] / n;
    }
    return true;
}

static int build_info(vsrc_t src, int n, float A[CALIB_NPAR * CALIB_NPAR])
{
    memset(A, 0, sizeof(float) * CALIB_NPAR * CALIB_NPAR);
    for (int k = 0; k < n; k++) {
        double v[3], u[3];
        vat(src, k, v);
        if (!unit_of(v, u)) {
            return IBB_EINVAL;
        }
        const float uf[3] = {(float)u[0], (float)u[1], (float)u[2]};
        info_add(A, uf);
    }
    return IBB_OK;
}

static int check_obs(vsrc_t src, int n, double limit, calib_obs_work_t *w, calib_observability_t *o)
{
    memset(o, 0, sizeof(*o));
    if ((src.d == NULL && src.f == NULL) || w == NULL || n < 1 || !(limit > 0.0)) {
        return IBB_EINVAL;
    }
    int rc = build_info(src, n, w->A);
    if (rc != IBB_OK) {
        return rc;
    }
    o->max_dilution = dilutions(w->A, o->dilution);
    o->ok = (n >= CALIB_NPAR + 1) && (double)o->max_dilution <= limit;
    if ((double)o->max_dilution <= limit) {
        return IBB_OK;
    }
    /* Which parameters: fix the worst-determined one (its row and column of the information
     * matrix replaced by the identity's), recompute, until the rest is within the limit. A plain
     * "dilution > limit" would also flag parameters merely correlated with the missing ones: on
     * the six faces the raw vectors' bias tilt couples the biases to the misalignments, which
     * come out fine once the misalignments are fixed. */
    float dil[CALIB_NPAR];
    memcpy(dil, o->dilution, sizeof(dil));
    for (int round = 0; round < CALIB_NPAR; round++) {
        int worst = 0;
        for (int j = 1; j < CALIB_NPAR; j++) {
            if (dil[j] > dil[worst]) {
                worst = j;
            }
        }
        if ((double)dil[worst] <= limit) {
            break;
        }
        o->undetermined |= (uint16_t)(1u << worst);
        (void)build_info(src, n, w->A);
        for (int j = 0; j < CALIB_NPAR; j++) {
            if (o->undetermined & (1u << j)) {
                for (int i = 0; i < CALIB_NPAR; i++) {
                    w->A[j * CALIB_NPAR + i] = w->A[i * CALIB_NPAR + j] = (i == j) ? 1.0f : 0.0f;
                }
            }
        }
        (void)dilutions(w->A, dil);
    }
    return IBB_OK;
}

int calib_check_observability(const double (*v)[3], int n, double limit, calib_obs_work_t *w,
                              calib_observability_t *o)
{
    const vsrc_t src = {v, NULL};
    return check_obs(src, n, limit, w, o);
}

int calib_check_observability_f(const float (*v)[3], int n, double limit, calib_obs_work_t *w,
                                calib_observability_t *o)
{
    const vsrc_t src = {NULL, v};
    return check_obs(src, n, limit, w, o);
}

/* score of an information matrix (destroyed): sum of log dilutions (rewards settling an
 * undetermined parameter first, then balance) */
static double info_score(float A[CALIB_NPAR * CALIB_NPAR])
{
    float dil[CALIB_NPAR];
    (void)dilutions(A, dil);
    /* the ordering of the sum of logs is that of the product: kept as prod * 2^(20 k) with prod in
     * [1, 2^20), and k + prod / 2^20 is increasing in it (no logarithm needed) */
    int k = 0;
    float prod = 1.0f;
    for (int j = 0; j < CALIB_NPAR; j++) {
        prod *= dil[j] < 1e30f ? dil[j] : 1e30f;
        while (prod >= 1048576.0f) {
            prod *= 1.0f / 1048576.0f;
            k++;
        }
        while (prod < 1.0f) {
            prod *= 1048576.0f;
            k--;
        }
    }
    return (double)k + (double)prod / 1048576.0;
}

static int suggest(vsrc_t src, int n, uint32_t captured, calib_obs_work_t *w, int *out, int max_out)
{
    if (out == NULL || w == NULL || max_out < 1 || n < 0 ||
        (n > 0 && ((src.d == NULL && src.f == NULL) || build_info(src, n, w->A) != IBB_OK))) {
        return 0;
    }
    if (n == 0) {
        memset(w->A, 0, sizeof(w->A));
    }
    /* greedy: each pick is the orientation that helps most given the ones picked before it, so
     * the first few together settle what is missing (one corner alone fixes only one
     * combination of the three misalignments, as one edge does) */
    uint32_t taken = captured;
    int k = 0;
    while (k < max_out) {
        int best = -1;
        double best_s = HUGE_VAL;
        for (int i = 0; i < CALIB_N_CANONICAL; i++) {
            if (taken & (1u << i)) {
                continue;
            }
            memcpy(w->B, w->A, sizeof(w->B));
            info_add(w->B, canon_unit(i));
            const double s = info_score(w->B);
            if (s < best_s) {
                best_s = s;
                best = i;
            }
        }
        if (best < 0) {
            break;
        }
        info_add(w->A, canon_unit(best));
        taken |= 1u << best;
        out[k++] = best;
    }
    return k;
}

int calib_suggest(const double (*v)[3], int n, uint32_t captured, calib_obs_work_t *w, int *out, int max_out)
{
    const vsrc_t src = {v, NULL};
    return suggest(src, n, captured, w, out, max_out);
}

int calib_suggest_f(const float (*v)[3], int n, uint32_t captured, calib_obs_work_t *w, int *out, int max_out)
{
    const vsrc_t src = {NULL, v};
    return suggest(src, n, captured, w, out, max_out);
}

/* residual of one reading v and, unless row is NULL, its Jacobian row */
static double resid_row(const double v[3], double ref, const double z[CALIB_NPAR], double *row)
{
    const double mx = z[3], my = z[4], mz = z[5];
    double d[3];
    for (int i = 0; i < 3; i++) {
        d[i] = (v[i] - z[6 + i]) / z[i];
    }
    const double f0 = d[0] - mz * d[1] + my * d[2];
    const double f1 = d[1] - mx * d[2];
    const double f2 = d[2];
    const double r = f0 * f0 + f1 * f1 + f2 * f2 - ref * ref;
    if (row == NULL) {
        return r;
    }
    /* u_i = d r / d d_i = 2 f . d f / d d_i */
    const double u[3] = {2.0 * f0, 2.0 * (-mz * f0 + f1), 2.0 * (my * f0 - mx * f1 + f2)};
    for (int i = 0; i < 3; i++) {
        row[i] = -u[i] * d[i] / z[i]; /* d d_i / d SF_i = -d_i / SF_i */
        row[6 + i] = -u[i] / z[i];    /* d d_i / d B_i = -1 / SF_i */
    }
    row[3] = -2.0 * f1 * d[2]; /* d f1 / d Mx = -d2 */
    row[4] = 2.0 * f0 * d[2];  /* d f0 / d My = d2 */
    row[5] = -2.0 * f0 * d[1]; /* d f0 / d Mz = -d1 */
    return r;
}

void calib_fit_residuals(const double (*v)[3], int n, double ref, const double z[CALIB_NPAR], double *r,
                         double *J)
{
    for (int k = 0; k < n; k++) {
        r[k] = resid_row(v[k], ref, z, J != NULL ? &J[k * CALIB_NPAR] : NULL);
    }
}

static int fit_fn(void *ctx, const double *x, int k, double *r, double *row)
{
    const calib_fit_work_t *w = (const calib_fit_work_t *)ctx;
    for (int i = 0; i < 3; i++) {
        if (!(fabs(x[i]) > 1e-6)) {
            return IBB_ERANGE; /* a scale factor through zero: diverged */
        }
    }
    const vsrc_t src = {w->vd, w->vf};
    double v[3];
    vat(src, k, v);
    *r = resid_row(v, w->ref, x, row);
    return IBB_OK;
}

static double norm_err_rms(vsrc_t src, int n, double ref, const double z[CALIB_NPAR], double *max_abs)
{
    double s = 0.0, m = 0.0;
    for (int k = 0; k < n; k++) {
        double v[3];
        vat(src, k, v);
        const double r = resid_row(v, ref, z, NULL);
        const double e = sqrt(r + ref * ref) - ref;
        s += e * e;
        if (fabs(e) > m) {
            m = fabs(e);
        }
    }
    if (max_abs != NULL) {
        *max_abs = m;
    }
    return sqrt(s / (double)n);
}

double calib_rms_norm_f(const float (*v)[3], int n)
{
    /* float is enough: the unit-gain re-expression that follows does not depend on this start */
    float s = 0.0f;
    for (int k = 0; k < n; k++) {
        s += v[k][0] * v[k][0] + v[k][1] * v[k][1] + v[k][2] * v[k][2];
    }
    return n > 0 ? (double)sqrtf(s / (float)n) : 0.0;
}

static void to_float_cal(calib_fit_result_t *out)
{
    for (int i = 0; i < 3; i++) {
        out->cal.sf[i] = (float)out->zeta[i];
        out->cal.m[i] = (float)out->zeta[3 + i];
        out->cal.b[i] = (float)out->zeta[6 + i];
    }
}

void calib_fit_unit_gain(calib_fit_result_t *r)
{
    const double p = r->zeta[0] * r->zeta[1] * r->zeta[2];
    if (!(p > 0.0) || !ibb_finite_d(p)) {
        return;
    }
    double k = 1.0; /* cube root by Newton (p is within [1/8, 8] for plausible scale factors) */
    for (int it = 0; it < 30; it++) {
        k -= (k * k * k - p) / (3.0 * k * k);
    }
    for (int i = 0; i < 3; i++) {
        r->zeta[i] /= k;
        r->sigma[i] /= k;
    }
    r->ref *= k;
    r->rms_after *= k;
    r->max_after *= k;
    r->residual_sigma *= k * k;
    to_float_cal(r);
}

static int fit_triad(vsrc_t src, int n, double ref, const dl_options_t *opt, calib_fit_work_t *w,
                     calib_fit_result_t *out)
{
    memset(out, 0, sizeof(*out));
    calib_identity(&out->cal);
    out->n = n;
    out->ref = ref;
    if ((src.d == NULL && src.f == NULL) || w == NULL || n < CALIB_NPAR + 1 || n > CALIB_MAX_POSES ||
        !(ref > 0.0) || !ibb_finite_d(ref)) {
        return IBB_EINVAL;
    }
    for (int k = 0; k < n; k++) {
        double v[3];
        vat(src, k, v);
        if (!ibb_finite_d(v[0]) || !ibb_finite_d(v[1]) || !ibb_finite_d(v[2])) {
            return IBB_EINVAL;
        }
    }
    int rc = check_obs(src, n, CALIB_DILUTION_LIMIT, &w->u.obs, &out->obs);
    if (rc != IBB_OK) {
        return rc;
    }
    static const double k_start[CALIB_NPAR] = {1.0, 1.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0};
    memcpy(out->zeta, k_start, sizeof(k_start));
    out->rms_before = norm_err_rms(src, n, ref, out->zeta, NULL);
    if (!out->obs.ok) {
        return IBB_ERANGE;
    }
    dl_options_t o;
    if (opt != NULL) {
        o = *opt;
    } else {
        dl_default_options(&o);
    }
    w->vd = src.d;
    w->vf = src.f;
    w->n_poses = n;
    w->ref = ref;
    rc = dl_solve(fit_fn, w, n, CALIB_NPAR, out->zeta, &o, &w->u.dl, &out->solver);
    if (rc != IBB_OK) {
        return rc;
    }
    out->rms_after = norm_err_rms(src, n, ref, out->zeta, &out->max_after);
    /* covariance s^2 (J^T J)^-1 at the solution (w->u.dl.A is J^T J there): factor in place, the
     * diagonal of the inverse one column at a time */
    double ssr = 0.0;
    for (int k = 0; k < n; k++) {
        ssr += w->u.dl.r[k] * w->u.dl.r[k];
    }
    const double s2 = ssr / (double)(n - CALIB_NPAR);
    out->residual_sigma = sqrt(s2);
    double *A = w->u.dl.A;
    if (dl_cholesky(A, CALIB_NPAR) != IBB_OK) {
        return IBB_ERANGE;
    }
    for (int j = 0; j < CALIB_NPAR; j++) {
        double col[CALIB_NPAR] = {0};
        col[j] = 1.0;
        dl_cholesky_solve(A, CALIB_NPAR, col);
        out->sigma[j] = sqrt(s2 * col[j]);
    }
    to_float_cal(out);
    return calib_check(&out->cal) == IBB_OK ? IBB_OK : IBB_ERANGE;
}

int calib_fit_triad(const double (*v)[3], int n, double ref, const dl_options_t *opt, calib_fit_work_t *w,
                    calib_fit_result_t *out)
{
    const vsrc_t src = {v, NULL};
    return fit_triad(src, n, ref, opt, w, out);
}

int calib_fit_triad_f(const float (*v)[3], int n, double ref, const dl_options_t *opt, calib_fit_work_t *w,
                      calib_fit_result_t *out)
{
    const vsrc_t src = {NULL, v};
    return fit_triad(src, n, ref, opt, w, out);
}
