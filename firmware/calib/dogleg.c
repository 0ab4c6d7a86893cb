/* Powell's dog leg (Madsen, Nielsen, Tingleff 2004, Algorithm 3.21). See dogleg.h. */
#include "calib/dogleg.h"

#include <math.h>
#include <stdbool.h>
#include <string.h>

#include "calib/finite_d.h"
#include "hal/err.h"

void dl_default_options(dl_options_t *o)
{
    o->max_iter = 200;
    o->eps1 = 1e-12;
    o->eps2 = 1e-10;
    o->eps3 = 1e-12;
    o->delta0 = 1.0;
}

static double dot(const double *a, const double *b, int n)
{
    double s = 0.0;
    for (int i = 0; i < n; i++) {
        s += a[i] * b[i];
    }
    return s;
}

__attribute__((noinline)) static double norm_inf(const double *a, int n)
{
    double m = 0.0;
    for (int i = 0; i < n; i++) {
        const double v = fabs(a[i]);
        if (v > m) {
            m = v;
        }
    }
    return m;
}

/* x^T A x for a symmetric p x p A */
static double quad(const double *A, int p, const double *x)
{
    double s = 0.0;
    for (int i = 0; i < p; i++) {
        s += x[i] * dot(&A[i * p], x, p);
    }
    return s;
}

int dl_cholesky(double *A, int p)
{
    for (int j = 0; j < p; j++) {
        double d = A[j * p + j];
        for (int k = 0; k < j; k++) {
            d -= A[j * p + k] * A[j * p + k];
        }
        /* relative pivot test: a pivot lost to rounding means a rank-deficient J */
        if (!(d > 1e-13 * fabs(A[j * p + j])) || !(d > 0.0)) {
            return IBB_ERANGE;
        }
        const double l = sqrt(d);
        A[j * p + j] = l;
        for (int i = j + 1; i < p; i++) {
            double s = A[i * p + j];
            for (int k = 0; k < j; k++) {
                s -= A[i * p + k] * A[j * p + k];
            }
            A[i * p + j] = s / l;
        }
    }
    for (int i = 0; i < p; i++) {
        for (int j = i + 1; j < p; j++) {
            A[i * p + j] = 0.0;
        }
    }
    return IBB_OK;
}

void dl_cholesky_solve(const double *L, int p, double *b)
{
    for (int i = 0; i < p; i++) { /* L y = b */
        double s = b[i];
        for (int k = 0; k < i; k++) {
            s -= L[i * p + k] * b[k];
        }
        b[i] = s / L[i * p + i];
    }
    for (int i = p - 1; i >= 0; i--) { /* L^T x = y */
        double s = b[i];
        for (int k = i + 1; k < p; k++) {
            s -= L[k * p + i] * b[k];
        }
        b[i] = s / L[i * p + i];
    }
}

void dl_cholesky_inverse(const double *L, int p, double *inv)
{
    double col[DL_MAX_P];
    for (int j = 0; j < p; j++) {
        for (int i = 0; i < p; i++) {
            col[i] = (i == j) ? 1.0 : 0.0;
        }
        dl_cholesky_solve(L, p, col);
        for (int i = 0; i < p; i++) {
            inv[i * p + j] = col[i];
        }
    }
}

/* Gauss-Newton step: (J^T J) h = -g. Returns IBB_ERANGE when J^T J is not positive definite. */
static int gauss_newton(dl_work_t *w, int p, double *h)
{
    memcpy(w->L, w->A, sizeof(double) * (size_t)(p * p));
    const int rc = dl_cholesky(w->L, p);
    if (rc != IBB_OK) {
        return rc;
    }
    for (int j = 0; j < p; j++) {
        h[j] = -w->g[j];
    }
    dl_cholesky_solve(w->L, p, h);
    for (int j = 0; j < p; j++) {
        if (!ibb_finite_d(h[j])) {
            return IBB_ERANGE;
        }
    }
    return IBB_OK;
}

/* residuals, J^T J and J^T r at x, one row at a time. IBB_ERANGE for a non-finite value. */
static int eval_full(dl_residual_fn fn, void *ctx, const double *x, int n, int p, dl_work_t *w)
{
    double row[DL_MAX_P];
    memset(w->A, 0, sizeof(double) * (size_t)(p * p));
    memset(w->g, 0, sizeof(double) * (size_t)p);
    for (int k = 0; k < n; k++) {
        const int rc = fn(ctx, x, k, &w->r[k], row);
        if (rc != IBB_OK) {
            return rc;
        }
        if (!ibb_finite_d(w->r[k])) {
            return IBB_ERANGE;
        }
        for (int a = 0; a < p; a++) {
            if (!ibb_finite_d(row[a])) {
                return IBB_ERANGE;
            }
            w->g[a] += row[a] * w->r[k];
            for (int b = 0; b <= a; b++) {
                w->A[a * p + b] += row[a] * row[b];
            }
        }
    }
    for (int a = 0; a < p; a++) {
        for (int b = a + 1; b < p; b++) {
            w->A[a * p + b] = w->A[b * p + a];
        }
    }
    return IBB_OK;
}

/* the stop test at an accepted point: DL_STOP_RESIDUAL, DL_STOP_GRADIENT, or 0 to go on */
__attribute__((noinline)) static int converged(const dl_work_t *w, int n, int p, const dl_options_t *opt)
{
    if (norm_inf(w->r, n) <= opt->eps3) {
        return DL_STOP_RESIDUAL;
    }
    return norm_inf(w->g, p) <= opt->eps1 ? DL_STOP_GRADIENT : 0;
}

/* a step (or trust radius) v too small for x to move: v <= eps2 (|x| + eps2) */
__attribute__((noinline)) static bool negligible(double v, const double *x, int p, const dl_options_t *opt)
{
    return v <= opt->eps2 * (sqrt(dot(x, x, p)) + opt->eps2);
}

int dl_solve(dl_residual_fn fn, void *ctx, int n, int p, double *x, const dl_options_t *opt,
             dl_work_t *w, dl_result_t *res)
{
    memset(res, 0, sizeof(*res));
    if (fn == NULL || n < p || p < 1 || n > DL_MAX_N || p > DL_MAX_P || !ibb_finite_d(dot(x, x, p))) {
        return IBB_EINVAL;
    }
    double hgn[DL_MAX_P], hdl[DL_MAX_P], xnew[DL_MAX_P];
    const double *g = w->g;

    int rc = eval_full(fn, ctx, x, n, p, w);
    res->evaluations = 1;
    if (rc != IBB_OK) {
        return rc;
    }
    double F = 0.5 * dot(w->r, w->r, n);
    res->cost0 = F;
    double delta = opt->delta0;
    res->stop = converged(w, n, p, opt);
    bool found = res->stop != 0;
    int k = 0;
    while (!found && k < opt->max_iter) {
        k++;
        /* steepest descent: alpha = ||g||^2 / ||J g||^2, a = alpha h_sd with h_sd = -g */
        const double gg = dot(g, g, p);
        const double jg = quad(w->A, p, g);
        const double alpha = (jg > 0.0) ? gg / jg : 0.0;
        const double norm_g = sqrt(gg);
        const bool have_gn = gauss_newton(w, p, hgn) == IBB_OK;
        const double norm_gn = have_gn ? sqrt(dot(hgn, hgn, p)) : HUGE_VAL;
        const double norm_a = alpha * norm_g;

        if (have_gn && norm_gn <= delta) {
            memcpy(hdl, hgn, sizeof(double) * (size_t)p);
            res->gn_steps++;
        } else if (norm_a >= delta || !have_gn) {
            const double s = (norm_a >= delta) ? delta / norm_g : alpha;
            for (int j = 0; j < p; j++) {
                hdl[j] = -s * g[j];
            }
            res->sd_steps++;
        } else {
            /* h_dl = a + beta (b - a) with ||h_dl|| = delta, 0 < beta < 1 (Madsen eq. 3.20);
             * a = -alpha g, b - a = h_gn + alpha g, element by element (no temporaries) */
            double c = 0.0, bb = 0.0;
            for (int j = 0; j < p; j++) {
                const double aj = -alpha * g[j], bj = hgn[j] - aj;
                hdl[j] = aj;
                c += aj * bj;
                bb += bj * bj;
            }
            const double rest = delta * delta - norm_a * norm_a;
            const double root = sqrt(c * c + bb * rest);
            const double beta = (c <= 0.0) ? (-c + root) / bb : rest / (c + root);
            for (int j = 0; j < p; j++) {
                hdl[j] += beta * (hgn[j] - hdl[j]); /* hdl[j] holds a_j */
            }
            res->blend_steps++;
        }

        const double norm_dl = sqrt(dot(hdl, hdl, p));
        if (negligible(norm_dl, x, p, opt)) {
            found = true;
            res->stop = DL_STOP_STEP;
            break;
        }
        for (int j = 0; j < p; j++) {
            xnew[j] = x[j] + hdl[j];
        }
        /* F(x) - F(x_new) as 1/2 sum (r - r_new)(r + r_new): no cancellation of two large sums,
         * so the gain ratio stays meaningful right down to the minimum */
        bool finite = true;
        double dF = 0.0, Fnew = 0.0;
        for (int i = 0; i < n && finite; i++) {
            double rn;
            rc = fn(ctx, xnew, i, &rn, NULL);
            if (rc != IBB_OK) {
                return rc;
            }
            finite = ibb_finite_d(rn);
            dF += (w->r[i] - rn) * (w->r[i] + rn);
            Fnew += rn * rn;
        }
        res->evaluations++;
        dF *= 0.5;
        Fnew = finite ? 0.5 * Fnew : HUGE_VAL;
        const double dL = -dot(hdl, g, p) - 0.5 * quad(w->A, p, hdl); /* L(0) - L(h_dl) */
        const double rho = (dL > 0.0 && finite) ? dF / dL : -1.0;
        if (rho > 0.0) {
            memcpy(x, xnew, sizeof(double) * (size_t)p);
            rc = eval_full(fn, ctx, x, n, p, w); /* the accepted point: residuals, J^T J, J^T r */
            if (rc != IBB_OK) {
                return rc;
            }
            F = Fnew;
            res->stop = converged(w, n, p, opt);
            found = res->stop != 0;
        }
        if (rho > 0.75) {
            const double d3 = 3.0 * norm_dl;
            if (d3 > delta) {
                delta = d3;
            }
        } else if (rho < 0.25) {
            delta *= 0.5;
            if (!found && negligible(delta, x, p, opt)) {
                found = true;
                res->stop = DL_STOP_RADIUS;
            }
        }
    }
    if (!found) {
        res->stop = DL_STOP_MAX_ITER;
    }
    res->iterations = k;
    res->cost = F;
    return IBB_OK;
}
