/* Strapdown mechanization (see ins.h for the equations). */
#include "nav/ins.h"

#include <math.h>

#include "util/ibb_math.h"
#include <stddef.h>
#include <string.h>

/* WGS-84 and the normal gravity field (NIMA TR8350.2). */
#define INS_A 6378137.0f
#define INS_F (1.0f / 298.257223563f)
#define INS_E2 6.69437999014e-3f
#define INS_GAMMA_E 9.7803253359f
#define INS_K_SOMIGLIANA 0.00193185265241f
#define INS_M_RATIO 0.00344978650684f

float ins_normal_gravity(float lat_rad, float h_m)
{
    const float s = ibb_sinf(lat_rad);
    const float s2 = s * s;
    const float g0 = INS_GAMMA_E * (1.0f + INS_K_SOMIGLIANA * s2) / sqrtf(1.0f - INS_E2 * s2);
    return g0 * (1.0f - 2.0f / INS_A * (1.0f + INS_F + INS_M_RATIO - 2.0f * INS_F * s2) * h_m +
                 3.0f * h_m * h_m / (INS_A * INS_A));
}

void ins_earth_update(ins_earth_t *e, float lat_rad, float h_m, const float v[3])
{
    const float s = ibb_sinf(lat_rad);
    const float c = ibb_cosf(lat_rad);
    const float w = sqrtf(1.0f - INS_E2 * s * s);
    e->lat_rad = lat_rad;
    e->h_m = h_m;
    e->rn_h = INS_A / w + h_m;
    e->rm_h = INS_A * (1.0f - INS_E2) / (w * w * w) + h_m;
    e->w_ie[0] = INS_OMEGA_IE * c;
    e->w_ie[1] = 0.0f;
    e->w_ie[2] = -INS_OMEGA_IE * s;
    e->w_en[0] = v[1] / e->rn_h;
    e->w_en[1] = -v[0] / e->rm_h;
    e->w_en[2] = -v[1] * (s / c) / e->rn_h;
    e->g[0] = 0.0f;
    e->g[1] = 0.0f;
    e->g[2] = ins_normal_gravity(lat_rad, h_m);
}

void ins_cross(const float a[3], const float b[3], float out[3])
{
    const float x = a[1] * b[2] - a[2] * b[1];
    const float y = a[2] * b[0] - a[0] * b[2];
    const float z = a[0] * b[1] - a[1] * b[0];
    out[0] = x;
    out[1] = y;
    out[2] = z;
}

void ins_quat_mul(const float a[4], const float b[4], float o[4])
{
    const float w = a[0] * b[0] - a[1] * b[1] - a[2] * b[2] - a[3] * b[3];
    const float x = a[0] * b[1] + a[1] * b[0] + a[2] * b[3] - a[3] * b[2];
    const float y = a[0] * b[2] - a[1] * b[3] + a[2] * b[0] + a[3] * b[1];
    const float z = a[0] * b[3] + a[1] * b[2] - a[2] * b[1] + a[3] * b[0];
    o[0] = w;
    o[1] = x;
    o[2] = y;
    o[3] = z;
}

void ins_quat_normalize(float q[4])
{
    float n = sqrtf(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
    if (!(n > 1e-6f)) { /* also catches NaN: the caller's health check sees the state */
        q[0] = 1.0f;
        q[1] = q[2] = q[3] = 0.0f;
        return;
    }
    if (q[0] < 0.0f) {
        n = -n; /* keep w >= 0 (same rotation) */
    }
    for (int i = 0; i < 4; i++) {
        q[i] /= n;
    }
}

void ins_quat_from_rotvec(const float r[3], float q[4])
{
    const float a2 = r[0] * r[0] + r[1] * r[1] + r[2] * r[2];
    float c, k;
    if (a2 < 1e-8f) { /* series: cos(a/2) ~ 1 - a^2/8, sin(a/2)/a ~ 1/2 - a^2/48 */
        c = 1.0f - a2 * 0.125f;
        k = 0.5f - a2 / 48.0f;
    } else {
        const float a = sqrtf(a2);
        c = ibb_cosf(0.5f * a);
        k = ibb_sinf(0.5f * a) / a;
    }
    q[0] = c;
    q[1] = k * r[0];
    q[2] = k * r[1];
    q[3] = k * r[2];
}

void ins_quat_to_dcm(const float q[4], float c[9])
{
    const float w = q[0], x = q[1], y = q[2], z = q[3];
    c[0] = 1.0f - 2.0f * (y * y + z * z);
    c[1] = 2.0f * (x * y - w * z);
    c[2] = 2.0f * (x * z + w * y);
    c[3] = 2.0f * (x * y + w * z);
    c[4] = 1.0f - 2.0f * (x * x + z * z);
    c[5] = 2.0f * (y * z - w * x);
    c[6] = 2.0f * (x * z - w * y);
    c[7] = 2.0f * (y * z + w * x);
    c[8] = 1.0f - 2.0f * (x * x + y * y);
}

void ins_quat_to_euler(const float q[4], float *roll, float *pitch, float *yaw)
{
    float c[9];
    ins_quat_to_dcm(q, c);
    /* paper eq. 10-12 */
    *roll = ibb_atan2f(c[7], c[8]);
    *pitch = ibb_atan2f(-c[6], sqrtf(c[7] * c[7] + c[8] * c[8]));
    *yaw = ibb_atan2f(c[3], c[0]);
}

void ins_quat_from_euler(float roll, float pitch, float yaw, float q[4])
{
    const float cr = ibb_cosf(0.5f * roll), sr = ibb_sinf(0.5f * roll);
    const float cp = ibb_cosf(0.5f * pitch), sp = ibb_sinf(0.5f * pitch);
    const float cy = ibb_cosf(0.5f * yaw), sy = ibb_sinf(0.5f * yaw);
    q[0] = cr * cp * cy + sr * sp * sy;
    q[1] = sr * cp * cy - cr * sp * sy;
    q[2] = cr * sp * cy + sr * cp * sy;
    q[3] = cr * cp * sy - sr * sp * cy;
}

static void mat3_vec(const float c[9], const float v[3], float o[3])
{
    o[0] = c[0] * v[0] + c[1] * v[1] + c[2] * v[2];
    o[1] = c[3] * v[0] + c[4] * v[1] + c[5] * v[2];
    o[2] = c[6] * v[0] + c[7] * v[1] + c[8] * v[2];
}

void ins_mechanize(ins_state_t *s, const ins_earth_t *e, const float f_b[3], const float w_b[3], float dt,
                   float fn_out[3], float wb_out[3])
{
    float dth[3], dv[3];
    for (int i = 0; i < 3; i++) {
        dth[i] = (w_b[i] - s->bg[i]) * dt;
        dv[i] = (f_b[i] - s->ba[i]) * dt;
    }
    if (wb_out != NULL) {
        for (int i = 0; i < 3; i++) {
            wb_out[i] = w_b[i] - s->bg[i];
        }
    }
    /* coning and sculling from the previous increments */
    float alpha[3], dvb[3], t1[3], t2[3], t3[3];
    ins_cross(dth, dv, t1);
    for (int i = 0; i < 3; i++) {
        alpha[i] = dth[i];
        dvb[i] = dv[i] + 0.5f * t1[i];
    }
    if (s->have_prev) {
        ins_cross(s->dth_prev, dth, t1);
        ins_cross(s->dth_prev, dv, t2);
        ins_cross(s->dv_prev, dth, t3);
        for (int i = 0; i < 3; i++) {
            alpha[i] += t1[i] / 12.0f;
            dvb[i] += (t2[i] + t3[i]) / 12.0f;
        }
    }
    for (int i = 0; i < 3; i++) {
        s->dth_prev[i] = dth[i];
        s->dv_prev[i] = dv[i];
    }
    s->have_prev = true;

    /* velocity: specific force increment in n (with the half-step n-frame rotation) */
    float c[9], dvn[3], win_dt[3], rot[3];
    ins_quat_to_dcm(s->q, c);
    mat3_vec(c, dvb, dvn);
    for (int i = 0; i < 3; i++) {
        win_dt[i] = (e->w_ie[i] + e->w_en[i]) * dt;
    }
    ins_cross(win_dt, dvn, rot);
    float cor_w[3], cor[3];
    for (int i = 0; i < 3; i++) {
        dvn[i] -= 0.5f * rot[i];
        cor_w[i] = 2.0f * e->w_ie[i] + e->w_en[i];
    }
    ins_cross(cor_w, s->v, cor);
    float v_old[3];
    for (int i = 0; i < 3; i++) {
        v_old[i] = s->v[i];
        s->v[i] += dvn[i] + (e->g[i] - cor[i]) * dt;
        s->p[i] += 0.5f * (v_old[i] + s->v[i]) * dt;
    }
    if (fn_out != NULL) {
        const float inv = dt > 0.0f ? 1.0f / dt : 0.0f;
        for (int i = 0; i < 3; i++) {
            fn_out[i] = dvn[i] * inv;
        }
    }

    /* attitude: q(-w_in dt) * q * q(alpha) = q * q(alpha - C^T w_in dt) to second order. The n-frame
     * rotation is moved into the body increment before it is applied: at 200 Hz the Earth-rate step
     * (4e-7 rad) is below the float32 resolution of the quaternion, and two separately rounded
     * opposite rotations would leave 1e-3 rad after a minute at rest. */
    float qb[4], tmp[4], wb_n[3];
    float ct[9];
    for (int r = 0; r < 3; r++) {
        for (int k = 0; k < 3; k++) {
            ct[3 * r + k] = c[3 * k + r];
        }
    }
    mat3_vec(ct, win_dt, wb_n);
    for (int i = 0; i < 3; i++) {
        alpha[i] -= wb_n[i];
    }
    ins_quat_from_rotvec(alpha, qb);
    ins_quat_mul(s->q, qb, tmp);
    memcpy(s->q, tmp, sizeof(tmp));
    ins_quat_normalize(s->q);
}
