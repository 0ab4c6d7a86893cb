/* Error-state EKF: covariance propagation by blocks, sparse scalar updates, measurement models
 * (see ekf.h for the model and the conventions). */
#include "nav/ekf.h"

#include <math.h>
#include <stddef.h>
#include <string.h>

#include "hal/err.h"

#define EKF_P_MAX 1e12f
#define EKF_V_MAX 200.0f  /* m/s */
#define EKF_BG_MAX 0.5f   /* rad/s (29 deg/s) */
#define EKF_BA_MAX 3.0f   /* m/s^2 */
#define EKF_KT_MAX 0.01f  /* rad/s per degC (0.57 deg/s/degC, 19x the L3GD20 datasheet class) */
#define EKF_GP_MAX 50.0f  /* receiver error in fix sigmas (a unit process: 50 sigma is a broken filter) */

void ekf_init_diag(ekf_t *k, const float sigma[EKF_N])
{
    memset(k, 0, sizeof(*k));
    for (int i = 0; i < EKF_N; i++) {
        k->P[i][i] = sigma[i] * sigma[i];
    }
}

/* rows [r0, r0+3) of P += a * M * rows [s0, s0+3) of P   (M 3x3 row-major, all EKF_N columns) */
static void rows_add(float P[EKF_N][EKF_N], int r0, const float m[9], int s0, float a)
{
    for (int j = 0; j < EKF_N; j++) {
        const float x = P[s0][j], y = P[s0 + 1][j], z = P[s0 + 2][j];
        for (int i = 0; i < 3; i++) {
            P[r0 + i][j] += a * (m[3 * i] * x + m[3 * i + 1] * y + m[3 * i + 2] * z);
        }
    }
}

/* rows [r0, r0+3) of P += a * rows [s0, s0+3) of P: rows_add with M = I (dp' = dv), a third of the work */
static void rows_axpy(float P[EKF_N][EKF_N], int r0, int s0, float a)
{
    for (int i = 0; i < 3; i++) {
        for (int j = 0; j < EKF_N; j++) {
            P[r0 + i][j] += a * P[s0 + i][j];
        }
    }
}

/* cols [c0, c0+3) of P += a * cols [s0, s0+3) of P */
static void cols_axpy(float P[EKF_N][EKF_N], int c0, int s0, float a)
{
    for (int i = 0; i < EKF_N; i++) {
        for (int j = 0; j < 3; j++) {
            P[i][c0 + j] += a * P[i][s0 + j];
        }
    }
}

/* cols [c0, c0+3) of P += a * cols [s0, s0+3) of P * M^T */
static void cols_add(float P[EKF_N][EKF_N], int c0, const float m[9], int s0, float a)
{
    for (int i = 0; i < EKF_N; i++) {
        const float x = P[i][s0], y = P[i][s0 + 1], z = P[i][s0 + 2];
        for (int j = 0; j < 3; j++) {
            P[i][c0 + j] += a * (m[3 * j] * x + m[3 * j + 1] * y + m[3 * j + 2] * z);
        }
    }
}

static void skew(const float v[3], float m[9])
{
    m[0] = 0.0f;
    m[1] = -v[2];
    m[2] = v[1];
    m[3] = v[2];
    m[4] = 0.0f;
    m[5] = -v[0];
    m[6] = -v[1];
    m[7] = v[0];
    m[8] = 0.0f;
}

static void symmetrize(ekf_t *k)
{
    for (int i = 0; i < EKF_N; i++) {
        if (!(k->P[i][i] >= EKF_P_FLOOR)) {
            if (k->P[i][i] == k->P[i][i]) { /* not NaN: a round-off excursion, floor it */
                k->P[i][i] = EKF_P_FLOOR;
                k->repairs++;
            }
        }
        for (int j = i + 1; j < EKF_N; j++) {
            const float m = 0.5f * (k->P[i][j] + k->P[j][i]);
            k->P[i][j] = m;
            k->P[j][i] = m;
        }
    }
}

/* rows (and then columns) EKF_IBG+EKF_KT_AXIS0+i += a * rows EKF_IKT+i: the dbg' = T' E dk block */
static void kt_rows_add(float P[EKF_N][EKF_N], float a)
{
    for (int i = 0; i < EKF_NKT; i++) {
        float *dst = P[EKF_IBG + EKF_KT_AXIS0 + i];
        const float *src = P[EKF_IKT + i];
        for (int j = 0; j < EKF_N; j++) {
            dst[j] += a * src[j];
        }
    }
}

static void kt_cols_add(float P[EKF_N][EKF_N], float a)
{
    for (int j = 0; j < EKF_N; j++) {
        for (int i = 0; i < EKF_NKT; i++) {
            P[j][EKF_IBG + EKF_KT_AXIS0 + i] += a * P[j][EKF_IKT + i];
        }
    }
}

void ekf_temp_drift(ins_state_t *s, float dtemp_c)
{
    for (int i = 0; i < EKF_NKT; i++) {
        s->bg[EKF_KT_AXIS0 + i] += s->kt[i] * dtemp_c;
    }
}

/* Phi of the receiver error over dt: 1 - dt / tau (1 without a correlation time) */
static float gp_phi(float dt, float tau_s)
{
    return tau_s > 0.0f ? 1.0f - dt / tau_s : 1.0f;
}

void ekf_gp_decay(ins_state_t *s, float dt, float tau_s)
{
    const float phi = gp_phi(dt, tau_s);
    for (int i = 0; i < EKF_NGP; i++) {
        s->gp[i] *= phi;
    }
}

void ekf_gp_restart(ekf_t *k, ins_state_t *s, const float sig[2])
{
    for (int i = 0; i < EKF_NGP; i++) {
        const float sg = EKF_GP_FRAC * sig[i];
        s->gp[i] = 0.0f;
        for (int j = 0; j < EKF_N; j++) {
            k->P[EKF_IGP + i][j] = 0.0f;
            k->P[j][EKF_IGP + i] = 0.0f;
        }
        k->P[EKF_IGP + i][EKF_IGP + i] = 1.0f;
        k->P[EKF_IP + i][EKF_IGP + i] = -sg;
        k->P[EKF_IGP + i][EKF_IP + i] = -sg;
    }
}

void ekf_propagate(ekf_t *k, const float c[9], const float fn[3], float rate_mag, float dt, float dtemp_c,
                   const ekf_noise_t *q)
{
    float fx[9];
    skew(fn, fx);
    /* A = Phi P, rows in dependency order (each block row reads rows not yet changed) */
    rows_axpy(k->P, EKF_IP, EKF_IV, dt);
    rows_add(k->P, EKF_IV, fx, EKF_IA, dt);
    rows_add(k->P, EKF_IV, c, EKF_IBA, -dt);
    rows_add(k->P, EKF_IA, c, EKF_IBG, dt);
    const bool temp = dtemp_c != 0.0f;
    if (temp) {
        kt_rows_add(k->P, dtemp_c); /* after the attitude rows, which read the old bias rows */
    }
    /* P = A Phi^T, columns in the same order */
    cols_axpy(k->P, EKF_IP, EKF_IV, dt);
    cols_add(k->P, EKF_IV, fx, EKF_IA, dt);
    cols_add(k->P, EKF_IV, c, EKF_IBA, -dt);
    cols_add(k->P, EKF_IA, c, EKF_IBG, dt);
    if (temp) {
        kt_cols_add(k->P, dtemp_c);
    }
    /* receiver error: Phi = 1 - dt / tau on its diagonal; Q keeps the unit variance */
    const float phi = gp_phi(dt, q->gp_tau_s);
    for (int g = EKF_IGP; g < EKF_IGP + EKF_NGP; g++) {
        for (int j = 0; j < EKF_N; j++) {
            k->P[g][j] *= phi;
            k->P[j][g] *= phi;
        }
        k->P[g][g] += 1.0f - phi * phi;
    }
    const float qv = q->vrw * q->vrw * dt;
    const float sf = q->gyro_sf * rate_mag;
    const float qa = (q->arw * q->arw + sf * sf) * dt;
    const float qg = q->bg_rw * q->bg_rw * dt;
    const float qb = q->ba_rw * q->ba_rw * dt;
    for (int i = 0; i < 3; i++) {
        k->P[EKF_IV + i][EKF_IV + i] += qv;
        k->P[EKF_IA + i][EKF_IA + i] += qa;
        k->P[EKF_IBG + i][EKF_IBG + i] += qg;
        k->P[EKF_IBA + i][EKF_IBA + i] += qb;
    }
    symmetrize(k);
}

static void row_ph(const ekf_t *k, const ekf_row_t *h, float ph[EKF_N])
{
    for (int i = 0; i < EKF_N; i++) {
        float acc = 0.0f;
        for (int t = 0; t < h->n; t++) {
            acc += k->P[i][h->idx[t]] * h->val[t];
        }
        ph[i] = acc;
    }
}

static float row_dot(const ekf_row_t *h, const float *x)
{
    float acc = 0.0f;
    for (int t = 0; t < h->n; t++) {
        acc += h->val[t] * x[h->idx[t]];
    }
    return acc;
}

float ekf_chi2(const ekf_t *k, const ekf_row_t *rows, const float *y, const float *r, int m)
{
    if (m < 1 || m > 3) {
        return -1.0f;
    }
    float ph[3][EKF_N];
    float s[3][3];
    for (int i = 0; i < m; i++) {
        row_ph(k, &rows[i], ph[i]);
    }
    for (int i = 0; i < m; i++) {
        for (int j = 0; j < m; j++) {
            s[i][j] = row_dot(&rows[i], ph[j]) + (i == j ? r[i] : 0.0f);
        }
    }
    /* Cholesky S = L L^T, then |L^-1 y|^2 */
    float l[3][3] = {{0}};
    for (int i = 0; i < m; i++) {
        for (int j = 0; j <= i; j++) {
            float acc = s[i][j];
            for (int t = 0; t < j; t++) {
                acc -= l[i][t] * l[j][t];
            }
            if (i == j) {
                if (!(acc > 0.0f)) {
                    return -1.0f;
                }
                l[i][i] = sqrtf(acc);
            } else {
                l[i][j] = acc / l[j][j];
            }
        }
    }
    float z[3], chi2 = 0.0f;
    for (int i = 0; i < m; i++) {
        float acc = y[i];
        for (int t = 0; t < i; t++) {
            acc -= l[i][t] * z[t];
        }
        z[i] = acc / l[i][i];
        chi2 += z[i] * z[i];
    }
    return chi2;
}

void ekf_update(ekf_t *k, const ekf_row_t *rows, const float *y, const float *r, int m, float dx[EKF_N])
{
    float ph[EKF_N];
    for (int t = 0; t < m; t++) {
        const ekf_row_t *h = &rows[t];
        row_ph(k, h, ph);
        const float s = row_dot(h, ph) + r[t];
        if (!(s > 0.0f)) {
            continue; /* cannot happen with r > 0 and P >= 0; a NaN is caught by ekf_healthy */
        }
        const float innov = y[t] - row_dot(h, dx);
        const float inv = 1.0f / s;
        for (int i = 0; i < EKF_N; i++) {
            dx[i] += ph[i] * inv * innov;
        }
        for (int i = 0; i < EKF_N; i++) {
            const float ki = ph[i] * inv;
            for (int j = i; j < EKF_N; j++) {
                k->P[i][j] -= ki * ph[j];
            }
        }
        for (int i = 0; i < EKF_N; i++) {
            for (int j = i + 1; j < EKF_N; j++) {
                k->P[j][i] = k->P[i][j];
            }
            if (!(k->P[i][i] >= EKF_P_FLOOR) && k->P[i][i] == k->P[i][i]) {
                k->P[i][i] = EKF_P_FLOOR;
                k->repairs++;
            }
        }
        k->updates++;
    }
}

void ekf_inject(ins_state_t *s, float dx[EKF_N])
{
    for (int i = 0; i < 3; i++) {
        s->p[i] -= dx[EKF_IP + i];
        s->v[i] -= dx[EKF_IV + i];
        s->bg[i] -= dx[EKF_IBG + i];
        s->ba[i] -= dx[EKF_IBA + i];
    }
    for (int i = 0; i < EKF_NKT; i++) {
        s->kt[i] -= dx[EKF_IKT + i];
    }
    for (int i = 0; i < EKF_NGP; i++) {
        s->gp[i] -= dx[EKF_IGP + i];
    }
    /* C_true = (I + [phi x]) C_hat: rotate by +phi in the navigation frame */
    float qphi[4], qn[4];
    ins_quat_from_rotvec(&dx[EKF_IA], qphi);
    ins_quat_mul(qphi, s->q, qn);
    memcpy(s->q, qn, sizeof(qn));
    ins_quat_normalize(s->q);
    memset(dx, 0, sizeof(float) * EKF_N);
}

bool ekf_healthy(const ekf_t *k, const ins_state_t *s)
{
    for (int i = 0; i < EKF_N; i++) {
        const float d = k->P[i][i];
        if (!(d >= 0.0f && d < EKF_P_MAX)) {
            return false;
        }
        for (int j = 0; j < EKF_N; j++) {
            if (!isfinite(k->P[i][j])) {
                return false;
            }
        }
    }
    for (int i = 0; i < 3; i++) {
        /* finite, and within what a car and a MEMS unit can do (a diverged filter is unhealthy) */
        if (!(fabsf(s->v[i]) < EKF_V_MAX && fabsf(s->bg[i]) < EKF_BG_MAX && fabsf(s->ba[i]) < EKF_BA_MAX) ||
            !isfinite(s->p[i])) {
            return false;
        }
    }
    for (int i = 0; i < EKF_NKT; i++) {
        if (!(fabsf(s->kt[i]) < EKF_KT_MAX)) {
            return false;
        }
    }
    for (int i = 0; i < EKF_NGP; i++) {
        if (!(fabsf(s->gp[i]) < EKF_GP_MAX)) {
            return false;
        }
    }
    for (int i = 0; i < 4; i++) {
        if (!isfinite(s->q[i])) {
            return false;
        }
    }
    return true;
}

static void row_set(ekf_row_t *h)
{
    h->n = 0;
}

static void row_put(ekf_row_t *h, int idx, float v)
{
    if (v != 0.0f && h->n < EKF_ROW_MAX) {
        h->idx[h->n] = (uint8_t)idx;
        h->val[h->n] = v;
        h->n++;
    }
}

static bool finite3(const float *v, int n)
{
    for (int i = 0; i < n; i++) {
        if (!isfinite(v[i])) {
            return false;
        }
    }
    return true;
}

/* Gate (when chi2_max > 0) with the measurement variances r_gate, update with r, inject. */
static int fuse_gated(ekf_t *k, ins_state_t *s, const ekf_row_t *rows, const float *y, const float *r_gate,
                      const float *r, int m, float chi2_max, float *chi2_out)
{
    float chi2 = ekf_chi2(k, rows, y, r_gate, m);
    if (chi2_out != NULL) {
        *chi2_out = chi2;
    }
    if (chi2 < 0.0f) {
        return IBB_EINVAL;
    }
    if (chi2_max > 0.0f && chi2 > chi2_max) {
        k->rejects++;
        return IBB_ERANGE;
    }
    float dx[EKF_N] = {0};
    ekf_update(k, rows, y, r, m, dx);
    ekf_inject(s, dx);
    return IBB_OK;
}

static int fuse(ekf_t *k, ins_state_t *s, const ekf_row_t *rows, const float *y, const float *r, int m,
                float chi2_max, float *chi2_out)
{
    return fuse_gated(k, s, rows, y, r, r, m, chi2_max, chi2_out);
}

int ekf_fuse_gnss_pos(ekf_t *k, ins_state_t *s, const float z[3], const float sigma[3], const float lever_b[3],
                      float latency_s, float chi2_max, float *chi2_out)
{
    if (!finite3(z, 3) || !finite3(sigma, 3) || !(sigma[0] > 0.0f && sigma[1] > 0.0f && sigma[2] > 0.0f)) {
        return IBB_EINVAL;
    }
    float c[9], l[3];
    ins_quat_to_dcm(s->q, c);
    for (int i = 0; i < 3; i++) {
        l[i] = c[3 * i] * lever_b[0] + c[3 * i + 1] * lever_b[1] + c[3 * i + 2] * lever_b[2];
    }
    float lx[9];
    skew(l, lx);
    ekf_row_t rows[3];
    float y[3], r[3], r_gate[3];
    for (int i = 0; i < 3; i++) {
        row_set(&rows[i]);
        row_put(&rows[i], EKF_IP + i, 1.0f);
        row_put(&rows[i], EKF_IV + i, -latency_s);
        for (int j = 0; j < 3; j++) {
            row_put(&rows[i], EKF_IA + j, lx[3 * i + j]);
        }
        y[i] = s->p[i] + l[i] - s->v[i] * latency_s - z[i];
        r[i] = sigma[i] * sigma[i];
        r_gate[i] = r[i];
        if (i < EKF_NGP) { /* the receiver's correlated error: EKF_GP_FRAC * sigma * x_r */
            row_put(&rows[i], EKF_IGP + i, EKF_GP_FRAC * sigma[i]);
            y[i] += EKF_GP_FRAC * sigma[i] * s->gp[i];
            r[i] *= 1.0f - EKF_GP_FRAC * EKF_GP_FRAC;
        }
    }
    /* The gate takes the fix's whole sigma as white on top of the receiver-error state: a receiver
     * whose errors are white after all (or more so than modelled) is not gated for it; a multipath
     * jump still is. */
    return fuse_gated(k, s, rows, y, r_gate, r, 3, chi2_max, chi2_out);
}

int ekf_fuse_gnss_vel(ekf_t *k, ins_state_t *s, const float z[2], float sigma, const float acc_n[3],
                      float latency_s, float chi2_max, float *chi2_out)
{
    if (!finite3(z, 2) || !(sigma > 0.0f)) {
        return IBB_EINVAL;
    }
    ekf_row_t rows[2];
    float y[2], r[2];
    for (int i = 0; i < 2; i++) {
        row_set(&rows[i]);
        row_put(&rows[i], EKF_IV + i, 1.0f);
        y[i] = s->v[i] - acc_n[i] * latency_s - z[i];
        r[i] = sigma * sigma;
    }
    return fuse(k, s, rows, y, r, 2, chi2_max, chi2_out);
}

int ekf_fuse_zupt(ekf_t *k, ins_state_t *s, float sigma, float chi2_max)
{
    ekf_row_t rows[3];
    float y[3], r[3];
    for (int i = 0; i < 3; i++) {
        row_set(&rows[i]);
        row_put(&rows[i], EKF_IV + i, 1.0f);
        y[i] = s->v[i];
        r[i] = sigma * sigma;
    }
    return fuse(k, s, rows, y, r, 3, chi2_max, NULL);
}

int ekf_fuse_zaru(ekf_t *k, ins_state_t *s, const float w_meas_b[3], const float w_true_b[3], float sigma)
{
    if (!finite3(w_meas_b, 3)) {
        return IBB_EINVAL;
    }
    ekf_row_t rows[3];
    float y[3], r[3];
    for (int i = 0; i < 3; i++) {
        row_set(&rows[i]);
        row_put(&rows[i], EKF_IBG + i, -1.0f);
        y[i] = (w_meas_b[i] - s->bg[i]) - w_true_b[i];
        r[i] = sigma * sigma;
    }
    return fuse(k, s, rows, y, r, 3, 0.0f, NULL);
}

int ekf_fuse_nhc(ekf_t *k, ins_state_t *s, const float r_vb[9], float sigma_lat, float sigma_vert, float chi2_max,
                 float *chi2_out)
{
    static const float eye[9] = {1, 0, 0, 0, 1, 0, 0, 0, 1};
    const float *r = r_vb != NULL ? r_vb : eye;
    float c[9], vx[9], hv[3][3], ha[3][3], vb[3];
    ins_quat_to_dcm(s->q, c);
    skew(s->v, vx);
    for (int b = 0; b < 3; b++) { /* body rows: C^T row b (velocity), -(C^T [v x]) row b (attitude) */
        vb[b] = 0.0f;
        for (int j = 0; j < 3; j++) {
            hv[b][j] = c[3 * j + b];
            vb[b] += c[3 * j + b] * s->v[j];
            float acc = 0.0f;
            for (int m = 0; m < 3; m++) {
                acc += c[3 * m + b] * vx[3 * m + j];
            }
            ha[b][j] = -acc;
        }
    }
    ekf_row_t rows[2];
    float y[2], rr[2];
    for (int t = 0; t < 2; t++) {
        const float *rv = &r[3 * (t + 1)]; /* vehicle axis y, z = row t+1 of R_vb times the body rows */
        row_set(&rows[t]);
        for (int j = 0; j < 3; j++) {
            row_put(&rows[t], EKF_IV + j, rv[0] * hv[0][j] + rv[1] * hv[1][j] + rv[2] * hv[2][j]);
        }
        for (int j = 0; j < 3; j++) {
            row_put(&rows[t], EKF_IA + j, rv[0] * ha[0][j] + rv[1] * ha[1][j] + rv[2] * ha[2][j]);
        }
        y[t] = rv[0] * vb[0] + rv[1] * vb[1] + rv[2] * vb[2];
        rr[t] = t == 0 ? sigma_lat * sigma_lat : sigma_vert * sigma_vert;
    }
    return fuse(k, s, rows, y, rr, 2, chi2_max, chi2_out);
}
