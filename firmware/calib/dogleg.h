/*
 * Powell's dog leg for non-linear least squares, exactly as the paper's Figure 6, which is
 * Madsen, Nielsen and Tingleff, "Methods for Non-linear Least Squares Problems" (2004),
 * Algorithm 3.21 (Ceres calls it TRADITIONAL_DOGLEG):
 *
 *   x = x0; D = D0; g = J^T f; found = ||f||inf <= e3 or ||g||inf <= e1
 *   while not found and k < kmax:
 *     alpha = ||g||^2 / ||J g||^2; h_sd = -alpha g (the Cauchy point a); h_gn solves J h ~= -f (b)
 *     h_dl = h_gn                          if ||h_gn|| <= D
 *          = (D / ||g||) (-g)              if ||a|| >= D
 *          = a + beta (b - a), ||h_dl|| = D otherwise (eq. 3.20, beta from the stable root)
 *     if ||h_dl|| <= e2 (||x|| + e2): found (step too small)
 *     else rho = (F(x) - F(x + h_dl)) / (L(0) - L(h_dl))
 *          if rho > 0: x = x + h_dl, new J, f, g; found = ||f||inf <= e3 or ||g||inf <= e1
 *          if rho > 3/4: D = max(D, 3 ||h_dl||)
 *          else if rho < 1/4: D = D / 2; found = D <= e2 (||x|| + e2)
 *
 * with F(x) = 1/2 ||f(x)||^2 and the linear model L(h) = 1/2 ||f + J h||^2 (so L(0) - L(h) =
 * -h^T g - 1/2 ||J h||^2, computed directly). The Gauss-Newton step comes from the normal
 * equations by Cholesky; if J^T J is not positive definite the step falls back to steepest descent.
 *
 * The Jacobian is never stored: the residual function is asked for one residual (and its
 * Jacobian row) at a time and the solver keeps only J^T J, J^T f and the residuals (so ||J g||^2 =
 * g^T (J^T J) g and ||J h||^2 likewise): 1.6 KB of workspace for 32 x 9 instead of 3.5 KB.
 * Fixed size (DL_MAX_N residuals, DL_MAX_P parameters), no heap; the caller owns the workspace.
 * Double precision: this runs once per calibration session, never on the 200 Hz path, and the
 * normal equations square the condition number of J (float32 would lose the 1e-6 agreement with
 * the scipy oracle that the bench checks). On the Cortex-M4F double is software-emulated: a
 * 27-orientation, 9-parameter solve is 2.7 M instructions (4 iterations) to 5.1 M (8), counted
 * under QEMU (docs/calibration.md).
 */
#ifndef IBB_CALIB_DOGLEG_H
#define IBB_CALIB_DOGLEG_H

#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

#define DL_MAX_N 32
#define DL_MAX_P 9

/* Residual k (0 <= k < n) at x in *r and, unless J_row is NULL, its Jacobian row J_row[p]
 * (dr_k/dx_j). Returns 0, or a negative IBB_E* (the solver stops and returns it). The trial
 * point of each iteration is evaluated without rows (the gain ratio needs only F). */
typedef int (*dl_residual_fn)(void *ctx, const double *x, int k, double *r, double *J_row);

typedef struct dl_options {
    int max_iter;   /* kmax */
    double eps1;    /* ||g||inf */
    double eps2;    /* relative step / radius */
    double eps3;    /* ||f||inf */
    double delta0;  /* initial trust-region radius */
} dl_options_t;

typedef enum dl_stop {
    DL_STOP_NONE = 0,
    DL_STOP_GRADIENT,  /* ||g||inf <= eps1 */
    DL_STOP_RESIDUAL,  /* ||f||inf <= eps3 */
    DL_STOP_STEP,      /* ||h_dl|| <= eps2 (||x|| + eps2) */
    DL_STOP_RADIUS,    /* trust region shrank below eps2 (||x|| + eps2) */
    DL_STOP_MAX_ITER
} dl_stop_t;

typedef struct dl_result {
    int iterations;
    int evaluations;
    dl_stop_t stop;
    double cost0;   /* F(x0) = 1/2 ||f(x0)||^2 */
    double cost;    /* F(x) at the solution */
    int gn_steps, sd_steps, blend_steps; /* which branch of eq. 3.20 each step took */
} dl_result_t;

typedef struct dl_work {
    double r[DL_MAX_N];             /* residuals at x */
    double A[DL_MAX_P * DL_MAX_P];  /* J^T J at x (p x p, row-major) */
    double L[DL_MAX_P * DL_MAX_P];  /* its Cholesky factor (the Gauss-Newton step) */
    double g[DL_MAX_P];             /* J^T r at x */
} dl_work_t;

/* Defaults: kmax 200, eps1 1e-12, eps2 1e-10, eps3 1e-12, delta0 1. eps2 sits above the
 * rounding floor of the Gauss-Newton step (the normal equations square cond(J)): at 1e-12 a
 * converged 26-orientation fit kept taking ~1e-11 steps for 40 more iterations. */
void dl_default_options(dl_options_t *o);

/* Minimise 1/2 ||f(x)||^2 from x (overwritten with the solution). n >= p, n <= DL_MAX_N,
 * p <= DL_MAX_P. On return w->A and w->r hold J^T J and the residuals at the solution.
 * Returns 0 (also for DL_STOP_MAX_ITER: res->stop says so), IBB_EINVAL for bad sizes or a
 * non-finite start, or the residual function's error. */
int dl_solve(dl_residual_fn fn, void *ctx, int n, int p, double *x, const dl_options_t *opt,
             dl_work_t *w, dl_result_t *res);

/* Dense helpers on p x p row-major matrices (p <= DL_MAX_P), shared with the covariance code. */
/* In-place Cholesky A = L L^T (lower triangle). IBB_ERANGE if A is not positive definite. */
int dl_cholesky(double *A, int p);
/* Solve L L^T x = b with the factor from dl_cholesky (b overwritten by x). */
void dl_cholesky_solve(const double *L, int p, double *b);
/* inv = (L L^T)^-1 from the factor. */
void dl_cholesky_inverse(const double *L, int p, double *inv);

#ifdef __cplusplus
}
#endif
#endif
