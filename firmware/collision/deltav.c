#include "collision/deltav.h"

#include <math.h>
#include <string.h>

#include "hal/err.h"

#define MPS2_TO_KMH 3.6f

void deltav_config_default(deltav_config_t *c, float epoch_hz)
{
    c->epoch_hz = epoch_hz;
    c->trigger_kmh = 8.0f;
    c->trigger_window_ms = 150.0f;
    c->t0_kmh = 0.8f;
    c->t0_window_ms = 20.0f;
    c->end_kmh = 0.8f;
    c->max_event_ms = 300.0f;
    c->multi_event_s = 5.0f;
    c->resultant = false;
    c->lookback_ms = 0.0f;
    c->baseline_tau_s = 0.0f;
    c->max_gap_ms = 50.0f;
}

__attribute__((noinline)) static uint16_t ms_to_epochs(float ms, float epoch_hz)
{
    float n = ms * 1e-3f * epoch_hz;
    if (n < 1.0f) {
        n = 1.0f;
    }
    return (uint16_t)(n + 0.5f);
}

int deltav_init(deltav_t *d, const deltav_config_t *c)
{
    if (!(c->epoch_hz > 0.0f) || !(c->trigger_kmh > 0.0f) || !(c->t0_kmh > 0.0f) || !(c->end_kmh > 0.0f)) {
        return IBB_EINVAL;
    }
    memset(d, 0, sizeof(*d));
    d->cfg = *c;
    d->win_n = ms_to_epochs(c->trigger_window_ms, c->epoch_hz);
    d->t0_n = ms_to_epochs(c->t0_window_ms, c->epoch_hz);
    d->max_n = ms_to_epochs(c->max_event_ms, c->epoch_hz);
    d->end_n = d->t0_n;
    d->look_n = c->lookback_ms > 0.0f ? ms_to_epochs(c->lookback_ms, c->epoch_hz) : d->t0_n;
    if (d->win_n > DELTAV_MAX_WINDOW || d->t0_n > d->win_n || d->look_n < d->t0_n || d->look_n >= DELTAV_MAX_WINDOW ||
        !(c->baseline_tau_s >= 0.0f) || !(c->max_gap_ms >= 0.0f)) {
        return IBB_EINVAL;
    }
    d->base_alpha = c->baseline_tau_s > 0.0f ? 1.0f / (c->baseline_tau_s * c->epoch_hz) : 0.0f;
    if (d->base_alpha > 1.0f) {
        d->base_alpha = 1.0f;
    }
    d->phase = DELTAV_IDLE;
    return IBB_OK;
}

/* Sum of the last n per-epoch delta-V entries of the ring, minus the baseline (0 when off), per
 * axis (each summed newest first, as before the axes shared one loop). */
static void ring_sum(const deltav_t *d, uint16_t n, float out[3])
{
    float sum[3] = {0.0f, 0.0f, 0.0f};
    uint32_t have = d->filled < n ? d->filled : n;
    for (uint32_t k = 0; k < have; k++) {
        uint16_t i = (uint16_t)((d->head + DELTAV_MAX_WINDOW - 1u - k) % DELTAV_MAX_WINDOW);
        for (int ax = 0; ax < 3; ax++) {
            sum[ax] += d->ring[i][ax];
        }
    }
    for (int ax = 0; ax < 3; ax++) {
        out[ax] = sum[ax] - (float)have * d->base[ax];
    }
}

static float epoch_ms(const deltav_t *d)
{
    return 1000.0f / d->cfg.epoch_hz;
}

static void record_pulse(deltav_t *d)
{
    /* since_t0 counts epochs after t0; the pulse is sampled every 10 ms. */
    float t_ms = (float)d->since_t0 * epoch_ms(d);
    float k = t_ms / 10.0f;
    uint32_t ki = (uint32_t)(k + 0.5f);
    if (fabsf(k - (float)ki) < 0.26f && ki < DELTAV_PULSE_LEN) {
        d->cur.pulse_lon_kmh[ki] = d->cum[0];
        d->cur.pulse_lat_kmh[ki] = d->cum[1];
    }
}

static void start_event(deltav_t *d, uint64_t t_us)
{
    memset(&d->cur, 0, sizeof(d->cur));
    uint64_t back_us = (uint64_t)((float)(d->t0_n - 1u) * epoch_ms(d) * 1000.0f);
    d->cur.t0_us = t_us > back_us ? t_us - back_us : 0;
    /* The cumulative sum starts look_n epochs back (t0_n by default: the time-zero window). */
    ring_sum(d, d->look_n, d->cum);
    d->since_t0 = (uint32_t)(d->t0_n - 1u);
    d->phase = DELTAV_ARMED;
    for (uint32_t i = 0; i < DELTAV_PULSE_LEN; i++) {
        d->cur.pulse_lon_kmh[i] = NAN;
        d->cur.pulse_lat_kmh[i] = NAN;
    }
    d->cur.pulse_lon_kmh[0] = 0.0f;
    d->cur.pulse_lat_kmh[0] = 0.0f;
}

static void finish_event(deltav_t *d, deltav_event_t *out)
{
    /* Hold the last cumulative value in pulse slots the event did not reach. */
    float last_lon = 0.0f, last_lat = 0.0f;
    for (uint32_t i = 0; i < DELTAV_PULSE_LEN; i++) {
        if (isnan(d->cur.pulse_lon_kmh[i])) {
            d->cur.pulse_lon_kmh[i] = last_lon;
            d->cur.pulse_lat_kmh[i] = last_lat;
        }
        last_lon = d->cur.pulse_lon_kmh[i];
        last_lat = d->cur.pulse_lat_kmh[i];
    }
    d->events++;
    d->cur.event_no = d->events;
    if (d->have_prev) {
        float gap_s = (float)(d->cur.t0_us - d->last_t0_us) * 1e-6f;
        d->cur.since_prev_s = gap_s;
        if (gap_s > d->cfg.multi_event_s) {
            d->crashes++;
        }
    } else {
        d->cur.since_prev_s = -1.0f;
        d->crashes++;
    }
    d->cur.crash_no = d->crashes;
    d->cur.dv_lon_kmh = d->cum[0];
    d->cur.dv_lat_kmh = d->cum[1];
    d->cur.dv_vert_kmh = d->cum[2];
    d->last_t0_us = d->cur.t0_us;
    d->have_prev = true;
    *out = d->cur;
    d->phase = DELTAV_IDLE;
    d->filled = 0; /* the pulse is spent: do not re-arm on its own samples */
}

/* The ring entry i epochs back (0: the newest). */
static uint16_t back_index(const deltav_t *d, uint32_t i)
{
    return (uint16_t)((d->head + DELTAV_MAX_WINDOW - 1u - i) % DELTAV_MAX_WINDOW);
}

__attribute__((noinline)) static float finite_or_zero(float x)
{
    return isfinite(x) ? x : 0.0f;
}

int deltav_update(deltav_t *d, uint64_t t_us, float a_lon_mps2, float a_lat_mps2, bool clipped,
                  bool *triggered_now, deltav_event_t *out)
{
    const float a[3] = {a_lon_mps2, a_lat_mps2, 0.0f};
    return deltav_update3(d, t_us, a, clipped, triggered_now, out);
}

void deltav_current(const deltav_t *d, float *lon_kmh, float *lat_kmh)
{
    const bool active = d->phase != DELTAV_IDLE;
    *lon_kmh = active ? d->cum[0] : 0.0f;
    *lat_kmh = active ? d->cum[1] : 0.0f;
}

/* Seconds this sample stands for: the real interval since the previous sample, or one nominal
 * period for the first sample, a repeated/reversed timestamp, or an interval beyond max_gap_ms
 * (*gap set: a stall or a clock jump is not integrated across). */
static float sample_interval_s(deltav_t *d, uint64_t t_us, bool *gap)
{
    const float nominal_s = 1.0f / d->cfg.epoch_hz;
    float dt_s = nominal_s;
    *gap = false;
    if (d->cfg.max_gap_ms > 0.0f && d->have_t && t_us > d->last_t_us) {
        const uint64_t dt_us = t_us - d->last_t_us;
        if ((float)dt_us > d->cfg.max_gap_ms * 1000.0f) {
            *gap = true;
            d->gaps_total++;
        } else {
            dt_s = (float)dt_us * 1e-6f;
        }
    }
    d->have_t = true;
    d->last_t_us = t_us;
    return dt_s;
}

int deltav_update3(deltav_t *d, uint64_t t_us, const float a_mps2[3], bool clipped, bool *triggered_now,
                   deltav_event_t *out)
{
    bool gap;
    const float k = MPS2_TO_KMH * sample_interval_s(d, t_us, &gap);
    *triggered_now = false;
    if (gap && d->phase != DELTAV_IDLE && d->cur.gaps < UINT8_MAX) {
        d->cur.gaps++;
    }

    for (int ax = 0; ax < 3; ax++) {
        d->ring[d->head][ax] = finite_or_zero(a_mps2[ax] * k);
    }
    d->head = (uint16_t)((d->head + 1u) % DELTAV_MAX_WINDOW);
    d->filled++;

    /* Baseline: EMA of the samples that have left the look-back window, only while idle, so the
     * pulse itself never leaks into it. */
    if (d->base_alpha > 0.0f && d->phase == DELTAV_IDLE && d->filled > d->look_n) {
        const uint16_t j = back_index(d, d->look_n);
        for (int ax = 0; ax < 3; ax++) {
            d->base[ax] += d->base_alpha * (d->ring[j][ax] - d->base[ax]);
        }
    }

    float w[3];
    ring_sum(d, d->t0_n, w);
    const float w_res = sqrtf(w[0] * w[0] + w[1] * w[1]);

    if (d->phase == DELTAV_IDLE) {
        if (d->filled >= d->t0_n && w_res > d->cfg.t0_kmh) {
            start_event(d, t_us);
            if (clipped) {
                d->cur.clipped_samples++;
            }
        }
        return 0;
    }

    d->since_t0++;
    const uint16_t n0 = back_index(d, 0);
    for (int ax = 0; ax < 3; ax++) {
        d->cum[ax] += d->ring[n0][ax] - d->base[ax];
    }
    if (clipped) {
        d->cur.clipped_samples++;
    }
    record_pulse(d);
    const float res = sqrtf(d->cum[0] * d->cum[0] + d->cum[1] * d->cum[1]);
    if (res > d->cur.max_dv_kmh && d->since_t0 <= d->max_n) {
        d->cur.max_dv_kmh = res;
        d->cur.max_dv_ms = (float)d->since_t0 * epoch_ms(d);
    }
    if (fabsf(d->cum[2]) > d->cur.max_dv_vert_kmh && d->since_t0 <= d->max_n) {
        d->cur.max_dv_vert_kmh = fabsf(d->cum[2]);
    }
    const bool quiet = w_res <= d->cfg.end_kmh;

    if (d->phase == DELTAV_ARMED) {
        const bool over = d->cfg.resultant ? res >= d->cfg.trigger_kmh
                                           : (fabsf(d->cum[0]) >= d->cfg.trigger_kmh ||
                                              fabsf(d->cum[1]) >= d->cfg.trigger_kmh);
        if (d->since_t0 < d->win_n && over) {
            d->phase = DELTAV_TRIGGERED;
            d->cur.trigger_us = t_us;
            *triggered_now = true;
        } else if (d->since_t0 >= d->win_n || (quiet && d->since_t0 >= 2u * d->t0_n)) {
            d->phase = DELTAV_IDLE; /* below the trigger: not an event */
        }
        return 0;
    }
    /* TRIGGERED: wait for the end of the event and for the recording span. */
    if (quiet && d->cur.end_us == 0 && d->since_t0 >= 2u * d->t0_n) {
        d->cur.end_us = t_us;
    }
    const uint32_t hard_cap = 2u * (uint32_t)d->cfg.epoch_hz; /* 2 s */
    if ((d->cur.end_us != 0 && d->since_t0 >= d->max_n) || d->since_t0 >= hard_cap) {
        if (d->cur.end_us == 0) {
            d->cur.end_us = t_us;
        }
        finish_event(d, out);
        return 1;
    }
    return 0;
}
