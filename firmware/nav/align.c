/* Standstill detection and alignment helpers (see align.h). */
#include "nav/align.h"

#include <math.h>

#include "util/ibb_math.h"
#include <string.h>

void nav_still_init(nav_still_t *d)
{
    memset(d, 0, sizeof(*d));
}

bool nav_still_update(nav_still_t *d, const nav_still_cfg_t *cfg, const float f[3], const float w[3], float dt)
{
    const float f2 = f[0] * f[0] + f[1] * f[1] + f[2] * f[2];
    const float w2 = w[0] * w[0] + w[1] * w[1] + w[2] * w[2];
    if (d->n == 0) {
        for (int i = 0; i < 3; i++) {
            d->f_mean[i] = f[i];
            d->w_mean[i] = w[i];
        }
        d->f_sq = f2;
        d->w_sq = w2;
    } else {
        float a = dt / cfg->tau_s;
        /* start-up: a plain running mean until tau is filled */
        const float a0 = 1.0f / (float)(d->n + 1u);
        if (a0 > a) {
            a = a0;
        }
        for (int i = 0; i < 3; i++) {
            d->f_mean[i] += a * (f[i] - d->f_mean[i]);
            d->w_mean[i] += a * (w[i] - d->w_mean[i]);
        }
        d->f_sq += a * (f2 - d->f_sq);
        d->w_sq += a * (w2 - d->w_sq);
    }
    d->n++;
    const float fm2 = d->f_mean[0] * d->f_mean[0] + d->f_mean[1] * d->f_mean[1] + d->f_mean[2] * d->f_mean[2];
    const float wm2 = d->w_mean[0] * d->w_mean[0] + d->w_mean[1] * d->w_mean[1] + d->w_mean[2] * d->w_mean[2];
    const float fv = d->f_sq - fm2;
    const float wv = d->w_sq - wm2;
    d->accel_std = fv > 0.0f ? sqrtf(fv) : 0.0f;
    d->gyro_std = wv > 0.0f ? sqrtf(wv) : 0.0f;
    /* the instantaneous sample must also sit near the mean (catches a step the average hides) */
    float df2 = 0.0f, dw2 = 0.0f;
    for (int i = 0; i < 3; i++) {
        df2 += (f[i] - d->f_mean[i]) * (f[i] - d->f_mean[i]);
        dw2 += (w[i] - d->w_mean[i]) * (w[i] - d->w_mean[i]);
    }
    const bool quiet = d->accel_std < cfg->accel_std && d->gyro_std < cfg->gyro_std &&
                       df2 < 16.0f * cfg->accel_std * cfg->accel_std && dw2 < 16.0f * cfg->gyro_std * cfg->gyro_std &&
                       (float)d->n * dt >= cfg->tau_s;
    bool steady = true;
    if (quiet && d->still_s > 0.0f) {
        float ef2 = 0.0f, ew2 = 0.0f;
        for (int i = 0; i < 3; i++) {
            ef2 += (d->f_mean[i] - d->f_ref[i]) * (d->f_mean[i] - d->f_ref[i]);
            ew2 += (d->w_mean[i] - d->w_ref[i]) * (d->w_mean[i] - d->w_ref[i]);
        }
        steady = ef2 < cfg->accel_drift * cfg->accel_drift && ew2 < cfg->gyro_drift * cfg->gyro_drift;
    } else if (quiet) {
        for (int i = 0; i < 3; i++) {
            d->f_ref[i] = d->f_mean[i];
            d->w_ref[i] = d->w_mean[i];
        }
    }
    d->still_s = (quiet && steady) ? d->still_s + dt : 0.0f;
    d->still = d->still_s >= cfg->min_still_s;
    return d->still;
}

bool nav_align_tilt(const float f[3], float *roll, float *pitch)
{
    const float n = sqrtf(f[0] * f[0] + f[1] * f[1] + f[2] * f[2]);
    if (!(n > 0.5f * 9.80665f && n < 1.5f * 9.80665f)) {
        return false;
    }
    *roll = ibb_atan2f(-f[1], -f[2]);
    *pitch = ibb_atan2f(f[0], sqrtf(f[1] * f[1] + f[2] * f[2]));
    return true;
}

bool nav_align_mag_heading(const float m[3], float roll, float pitch, float *heading)
{
    const float cr = ibb_cosf(roll), sr = ibb_sinf(roll), cp = ibb_cosf(pitch), sp = ibb_sinf(pitch);
    const float mx = m[0] * cp + m[1] * sr * sp + m[2] * cr * sp; /* eq. 16 */
    const float my = m[1] * cr - m[2] * sr;                       /* eq. 17 */
    const float tot = sqrtf(m[0] * m[0] + m[1] * m[1] + m[2] * m[2]);
    if (!(sqrtf(mx * mx + my * my) > 0.01f * tot)) {
        return false;
    }
    float h = ibb_atan2f(-my, mx); /* eq. 15 */
    if (h < 0.0f) {
        h += 6.28318531f;
    }
    *heading = h;
    return true;
}
