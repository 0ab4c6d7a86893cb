/* Gyro scale factors and misalignments from rotations between static orientations. See gyro_rot.h. */
#include "calib/gyro_rot.h"

#include <math.h>

#include "util/ibb_math.h"
#include <string.h>

#include "calib/dogleg.h"
#include "hal/err.h"

void gyro_rot_reset(gyro_rot_t *g)
{
    memset(g, 0, sizeof(*g));
    g->R[0] = g->R[4] = g->R[8] = 1.0f;
}

/* Rodrigues: exp([a]x) */
static void expm(const float a[3], float E[9])
{
    const float th2 = a[0] * a[0] + a[1] * a[1] + a[2] * a[2];
    float s, c;
    if (th2 < 1e-12f) {
        s = 1.0f - th2 / 6.0f;
        c = 0.5f - th2 / 24.0f;
    } else {
        const float th = sqrtf(th2);
        s = ibb_sinf(th) / th;
        c = (1.0f - ibb_cosf(th)) / th2;
    }
    const float K[9] = {0.0f, -a[2], a[1], a[2], 0.0f, -a[0], -a[1], a[0], 0.0f};
    for (int i = 0; i < 3; i++) {
        for (int j = 0; j < 3; j++) {
            float k2 = 0.0f;
            for (int m = 0; m < 3; m++) {
                k2 += K[3 * i + m] * K[3 * m + j];
            }
            E[3 * i + j] = (i == j ? 1.0f : 0.0f) + s * K[3 * i + j] + c * k2;
        }
    }
}

void gyro_rot_step(gyro_rot_t *g, const float w[3], float dt)
{
    const float a[3] = {w[0] * dt, w[1] * dt, w[2] * dt};
    float E[9], R[9];
    expm(a, E);
    for (int i = 0; i < 3; i++) {
        for (int j = 0; j < 3; j++) {
            R[3 * i + j] = g->R[3 * i] * E[j] + g->R[3 * i + 1] * E[3 + j] + g->R[3 * i + 2] * E[6 + j];
        }
    }
    memcpy(g->R, R, sizeof(R));
    /* A(a): E a = A p, p = [sx sy sz Mx My Mz] */
    const float A[18] = {-a[0], 0.0f, 0.0f, 0.0f,  a[2], -a[1], /* row 0 */
                         0.0f, -a[1], 0.0f, -a[2], 0.0f, 0.0f,  /* row 1 */
                         0.0f, 0.0f, -a[2], 0.0f,  0.0f, 0.0f}; /* row 2 */
    for (int i = 0; i < 3; i++) {
        for (int j = 0; j < 6; j++) {
            g->G[6 * i + j] += R[3 * i] * A[j] + R[3 * i + 1] * A[6 + j] + R[3 * i + 2] * A[12 + j];
        }
    }
}

/* rows of one segment: M (3 x 6) and y (3) with M p = y; w = R' u_to */
static void seg_rows(const calib_gyro_seg_t *s, const float uf[3], const float ut[3], float M[18], float y[3])
{
    /* float: y = R' u_to - u_from is ~1e-2, its float error ~1e-7 (the turns' noise is ~1e-3) */
    float w[3];
    for (int i = 0; i < 3; i++) {
        w[i] = s->R[3 * i] * ut[0] + s->R[3 * i + 1] * ut[1] + s->R[3 * i + 2] * ut[2];
    }
    const float W[9] = {0.0f, -w[2], w[1], w[2], 0.0f, -w[0], -w[1], w[0], 0.0f};
    for (int i = 0; i < 3; i++) {
        y[i] = w[i] - uf[i];
        for (int j = 0; j < 6; j++) {
            M[6 * i + j] = W[3 * i] * s->G[j] + W[3 * i + 1] * s->G[6 + j] + W[3 * i + 2] * s->G[12 + j];
        }
    }
}

void gyro_rot_acc_reset(gyro_rot_acc_t *a)
{
    memset(a, 0, sizeof(*a));
}

bool gyro_rot_acc_add(gyro_rot_acc_t *a, const calib_gyro_seg_t *s, const float uf[3], const float ut[3],
                      float max_cos)
{
    if (!(s->cos_angle <= max_cos)) {
        return false;
    }
    float M[18], y[3];
    seg_rows(s, uf, ut, M, y);
    /* products in float, sums in double (the SSR is y'y - 2 p'b + p'A p: cancellation) */
    for (int i = 0; i < 3; i++) {
        a->yy += (double)(y[i] * y[i]);
        for (int r = 0; r < 6; r++) {
            a->b[r] += (double)(M[6 * i + r] * y[i]);
            for (int c = 0; c < 6; c++) {
                a->A[6 * r + c] += (double)(M[6 * i + r] * M[6 * i + c]);
            }
        }
    }
    a->used++;
    return true;
}

int gyro_rot_acc_solve(const gyro_rot_acc_t *a, gyro_fit_t *out)
{
    memset(out, 0, sizeof(*out));
    out->segments = a->used;
    if (a->used > 0) {
        out->rms_before = sqrt(a->yy / (double)a->used);
    }
    if (a->used < 3) {
        return IBB_ERANGE;
    }
    double L[36];
    memcpy(L, a->A, sizeof(L));
    if (dl_cholesky(L, 6) != IBB_OK) {
        return IBB_ERANGE;
    }
    memcpy(out->p, a->b, sizeof(a->b));
    dl_cholesky_solve(L, 6, out->p);
    /* SSR = y'y - 2 p'b + p'A p */
    double after = a->yy;
    for (int r = 0; r < 6; r++) {
        after -= 2.0 * out->p[r] * a->b[r];
        for (int c = 0; c < 6; c++) {
            after += out->p[r] * a->A[6 * r + c] * out->p[c];
        }
    }
    after = after > 0.0 ? after : 0.0;
    out->rms_after = sqrt(after / (double)a->used);
    /* 2 independent rows per segment (the component along w is second order) */
    const int dof = 2 * a->used - 6;
    const double s2 = dof > 0 ? after / (double)dof : 0.0;
    for (int j = 0; j < 6; j++) {
        double col[6] = {0};
        col[j] = 1.0;
        dl_cholesky_solve(L, 6, col);
        out->sigma[j] = sqrt(s2 * col[j]);
        if (!(out->sigma[j] < 0.05)) { /* a parameter the rotations do not pin down */
            return IBB_ERANGE;
        }
    }
    out->ok = true;
    return IBB_OK;
}
