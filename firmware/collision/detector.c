#include "collision/detector.h"

#include <math.h>
#include <string.h>

#include "hal/err.h"

const char *detector_mode_str(detector_mode_t m)
{
    return m == DETECTOR_PAPER ? "paper" : "delta_v";
}

int detector_mode_parse(const char *s, detector_mode_t *m)
{
    if (s != NULL && strcmp(s, "paper") == 0) {
        *m = DETECTOR_PAPER;
        return IBB_OK;
    }
    if (s != NULL && (strcmp(s, "delta_v") == 0 || strcmp(s, "delta-v") == 0)) {
        *m = DETECTOR_DELTA_V;
        return IBB_OK;
    }
    return IBB_EINVAL;
}

void detector_config_default(detector_config_t *c, float epoch_hz)
{
    memset(c, 0, sizeof(*c));
    c->mode = DETECTOR_DELTA_V;
    deltav_config_default(&c->deltav, epoch_hz);
    c->deltav.resultant = true;      /* an oblique 8 km/h impact is 5.7 km/h per axis */
    c->deltav.lookback_ms = 40.0f;   /* a low pulse arms late: count its rise */
    c->deltav.baseline_tau_s = 0.5f;
    c->deltav.trigger_kmh = 4.5f;    /* low-speed setting: 5 km/h less a 10 % scale-factor margin */
    c->tier_kmh = 8.0f;              /* Part 563 */
    paper_config_default(&c->paper, epoch_hz);
    c->freefall_mps2 = 3.0f;
    c->freefall_ms = 60.0f;
    c->veto_s = 1.0f;
}

int detector_init(detector_t *d, const detector_config_t *c, deltav_t *engine)
{
    if (engine == NULL || (c->mode != DETECTOR_DELTA_V && c->mode != DETECTOR_PAPER) || !(c->tier_kmh >= 0.0f) ||
        !(c->freefall_ms >= 0.0f) || !(c->veto_s >= 0.0f) || !(c->freefall_mps2 >= 0.0f)) {
        return IBB_EINVAL;
    }
    memset(d, 0, sizeof(*d));
    d->cfg = *c;
    const deltav_config_t dc = c->deltav;
    d->dv = engine;
    int rc = deltav_init(d->dv, &dc);
    if (rc != IBB_OK) {
        return rc;
    }
    rc = paper_init(&d->paper, &c->paper);
    if (rc != IBB_OK) {
        return rc;
    }
    d->ff_n = (uint32_t)(c->freefall_ms * 1e-3f * dc.epoch_hz + 0.5f);
    d->veto_n = (uint32_t)(c->veto_s * dc.epoch_hz + 0.5f);
    return IBB_OK;
}

void detector_number_preview(const detector_t *d, deltav_event_t *ev)
{
    ev->event_no = d->events + 1u;
    ev->crash_no = d->crashes + 1u;
    ev->since_prev_s = -1.0f;
    if (d->have_prev) {
        ev->since_prev_s = (float)(ev->t0_us - d->last_t0_us) * 1e-6f;
        if (ev->since_prev_s <= d->dv->cfg.multi_event_s) {
            ev->crash_no = d->crashes; /* within multi_event_s of the previous one: the same crash */
        }
    }
}

/* Event numbering across both modes (the delta-V engine numbers only its own events). */
static void number_event(detector_t *d, deltav_event_t *ev)
{
    detector_number_preview(d, ev);
    d->events = ev->event_no;
    d->crashes = ev->crash_no;
    d->last_t0_us = ev->t0_us;
    d->have_prev = true;
}

static void update_freefall(detector_t *d, float f)
{
    if (d->veto_left > 0u) {
        d->veto_left--;
    }
    if (d->ff_n == 0u) {
        return;
    }
    if (f < d->cfg.freefall_mps2) { /* NaN compares false */
        d->ff_count++;
        if (d->ff_count >= d->ff_n) {
            d->veto_left = d->veto_n;
        }
    } else {
        d->ff_count = 0u;
    }
}

int detector_update(detector_t *d, const detector_input_t *in, detector_status_t *st, deltav_event_t *out)
{
    memset(st, 0, sizeof(*st));
    update_freefall(d, in->specific_force_mps2);

    const deltav_phase_t before = d->dv->phase;
    bool trig = false;
    deltav_event_t ev;
    const int done = deltav_update3(d->dv, in->t_us, in->lin_acc_mps2, in->clipped, &trig, &ev);
    st->measuring = d->dv->phase != DELTAV_IDLE;

    uint64_t step1_us = 0;
    const int paper_hit = paper_update(&d->paper, in->t_us, in->lin_acc_mps2, in->yaw_rate_rads, in->speed_mps,
                                       &step1_us);

    if (d->cfg.mode == DETECTOR_PAPER) {
        /* step1_us is set only when step 1 starts (armed, or confirmed on the same epoch) */
        st->t0_now = d->paper.step1_us == in->t_us && (d->paper.armed_left > 0u || paper_hit == 1);
        if (paper_hit != 1) {
            return 0;
        }
        memset(out, 0, sizeof(*out));
        out->mode = DETECTOR_PAPER;
        out->t0_us = step1_us;
        out->trigger_us = in->t_us;
        out->end_us = in->t_us;
        /* The delta-V engine's measurement when it is measuring this pulse, else 0. */
        deltav_current(d->dv, &out->dv_lon_kmh, &out->dv_lat_kmh);
        out->max_dv_kmh = sqrtf(out->dv_lon_kmh * out->dv_lon_kmh + out->dv_lat_kmh * out->dv_lat_kmh);
        out->clipped_samples = d->dv->phase != DELTAV_IDLE ? d->dv->cur.clipped_samples : 0u;
        number_event(d, out);
        st->triggered_now = true;
        return 1;
    }

    st->t0_now = before == DELTAV_IDLE && d->dv->phase != DELTAV_IDLE;
    if (trig) {
        d->veto_cur = d->veto_left > 0u;
        if (d->veto_cur) {
            d->vetoed++;
        } else {
            st->triggered_now = true;
        }
    }
    if (done != 1) {
        return 0;
    }
    if (d->veto_cur) {
        d->veto_cur = false;
        return 0;
    }
    *out = ev;
    out->mode = DETECTOR_DELTA_V;
    out->tier = ev.max_dv_kmh >= d->cfg.tier_kmh ? 0u : 1u;
    number_event(d, out);
    return 1;
}
