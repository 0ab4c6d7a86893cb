/* Streaming sliding-window wavelet de-noiser. See wl_stream.h. */
#include "dsp/wl_stream.h"

#include <math.h>
#include <string.h>

#include "hal/err.h"

void wls_default_config(wls_config_t *cfg)
{
    cfg->wavelet = WL_DB4;
    cfg->window = 64;
    cfg->levels = 3;
    cfg->mode = WL_THRESH_HARD;
    cfg->delay = 16;
    cfg->sigma = 0.0f;
}

int wls_init(wls_t *s, const wls_config_t *cfg)
{
    memset(s, 0, sizeof(*s));
    if (cfg == NULL || cfg->window < 2 || cfg->window > WLS_MAX_WINDOW || (cfg->window & (cfg->window - 1u)) != 0 ||
        wl_check(cfg->window, cfg->levels) != IBB_OK || cfg->delay >= cfg->window ||
        (unsigned)cfg->wavelet >= (unsigned)WL_KIND_COUNT || (cfg->mode != WL_THRESH_HARD && cfg->mode != WL_THRESH_SOFT) ||
        !(cfg->sigma >= 0.0f) || !isfinite(cfg->sigma)) {
        return IBB_EINVAL;
    }
    s->cfg = *cfg;
    return IBB_OK;
}

/* ring sample `age` epochs before the newest (age < count) */
static float ring_age(const wls_t *s, uint32_t age)
{
    const uint32_t w = s->cfg.window;
    return s->ring[(s->head + w - 1u - age) % w];
}

int wls_push(wls_t *s, float x, float *out)
{
    const uint32_t w = s->cfg.window;
    if (!isfinite(x)) {
        if (out != NULL) {
            *out = s->count ? ring_age(s, s->count > s->cfg.delay ? s->cfg.delay : s->count - 1u) : 0.0f;
        }
        return IBB_EINVAL;
    }
    s->ring[s->head] = x;
    s->head = (uint16_t)((s->head + 1u) % w);
    if (s->count < w) {
        s->count++;
    }
    if (s->count < w) {
        *out = ring_age(s, s->count > s->cfg.delay ? s->cfg.delay : s->count - 1u);
        return 0;
    }
    for (uint32_t i = 0; i < w; i++) { /* oldest first */
        s->work[i] = s->ring[(s->head + i) % w];
    }
    (void)wl_denoise(s->cfg.wavelet, s->work, w, s->cfg.levels, s->cfg.mode, s->cfg.sigma, s->scratch,
                     &s->last_sigma, &s->last_thr);
    *out = s->work[w - 1u - s->cfg.delay];
    return 1;
}

float wls_delay_s(const wls_t *s, float rate_hz)
{
    return rate_hz > 0.0f ? (float)s->cfg.delay / rate_hz : 0.0f;
}
