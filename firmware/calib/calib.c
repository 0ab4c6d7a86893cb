#include "calib/calib.h"

#include <math.h>

#include "hal/err.h"

void calib_identity(ibb_triad_cal_t *c)
{
    for (int i = 0; i < 3; i++) {
        c->sf[i] = 1.0f;
        c->m[i] = 0.0f;
        c->b[i] = 0.0f;
    }
}

int calib_check(const ibb_triad_cal_t *c)
{
    for (int i = 0; i < 3; i++) {
        if (!isfinite(c->sf[i]) || c->sf[i] < 0.5f || c->sf[i] > 2.0f) {
            return IBB_EINVAL;
        }
        if (!isfinite(c->m[i]) || !isfinite(c->b[i]) || fabsf(c->m[i]) > 0.5f) {
            return IBB_EINVAL;
        }
    }
    return IBB_OK;
}

void calib_apply(const ibb_triad_cal_t *c, const float raw[3], float out[3])
{
    const float d0 = (raw[0] - c->b[0]) / c->sf[0];
    const float d1 = (raw[1] - c->b[1]) / c->sf[1];
    const float d2 = (raw[2] - c->b[2]) / c->sf[2];
    /* m = {Mx, My, Mz} */
    out[0] = d0 - c->m[2] * d1 + c->m[1] * d2;
    out[1] = d1 - c->m[0] * d2;
    out[2] = d2;
}
