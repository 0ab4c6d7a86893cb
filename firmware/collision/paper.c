#include "collision/paper.h"

#include <math.h>
#include <string.h>

#include "hal/err.h"

#define RAD_TO_DEG 57.29577951f

void paper_config_default(paper_config_t *c, float epoch_hz)
{
    c->epoch_hz = epoch_hz;
    c->accel_mps2 = 3.7f;
    c->curvature_dpm = 15.0f;
    c->confirm_ms = 500.0f;
    c->min_speed_mps = 0.5f;
    c->refractory_s = 2.0f;
}

int paper_init(paper_t *p, const paper_config_t *c)
{
    if (!(c->epoch_hz > 0.0f) || !(c->accel_mps2 > 0.0f) || !(c->curvature_dpm > 0.0f) ||
        !(c->confirm_ms >= 0.0f) || !(c->min_speed_mps > 0.0f) || !(c->refractory_s >= 0.0f)) {
        return IBB_EINVAL;
    }
    memset(p, 0, sizeof(*p));
    p->cfg = *c;
    p->confirm_n = (uint32_t)(c->confirm_ms * 1e-3f * c->epoch_hz + 0.5f);
    p->refractory_n = (uint32_t)(c->refractory_s * c->epoch_hz + 0.5f);
    return IBB_OK;
}

float paper_curvature_dpm(float yaw_rate_rads, float speed_mps, float min_speed_mps)
{
    float v = fabsf(speed_mps);
    if (!(v >= min_speed_mps)) {
        v = min_speed_mps; /* also catches a NaN speed */
    }
    return fabsf(yaw_rate_rads) * RAD_TO_DEG / v;
}

int paper_update(paper_t *p, uint64_t t_us, const float accel_mps2[3], float yaw_rate_rads, float speed_mps,
                 uint64_t *step1_us)
{
    const float an = sqrtf(accel_mps2[0] * accel_mps2[0] + accel_mps2[1] * accel_mps2[1] +
                           accel_mps2[2] * accel_mps2[2]);
    const float beta = paper_curvature_dpm(yaw_rate_rads, speed_mps, p->cfg.min_speed_mps);
    p->last_accel_mps2 = an;
    p->last_curvature_dpm = beta;
    if (p->quiet_left > 0u) {
        p->quiet_left--;
        return 0;
    }
    if (an > p->cfg.accel_mps2) { /* step 1 (NaN compares false) */
        if (p->armed_left == 0u) {
            p->step1_us = t_us;
        }
        p->armed_left = p->confirm_n + 1u;
    }
    if (p->armed_left == 0u) {
        return 0;
    }
    p->armed_left--;
    if (beta > p->cfg.curvature_dpm) { /* step 2 */
        *step1_us = p->step1_us;
        p->armed_left = 0u;
        p->quiet_left = p->refractory_n;
        return 1;
    }
    return 0;
}
