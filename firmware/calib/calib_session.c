/* Calibration session: static detection, averaging, coverage, solve. See calib_session.h. */
#include "calib/calib_session.h"

#include <math.h>
#include <string.h>

#include "calib/calib.h"
#include "calib/gravity.h"
#include "hal/err.h"
#include "util/ibb_math.h"

#define DEG2RAD 0.017453292519943295

static const char k_param_names[CALIB_NPAR][4] = {"SFx", "SFy", "SFz", "Mx", "My", "Mz", "Bx", "By", "Bz"};

const char *calib_param_name(int j)
{
    return (j >= 0 && j < CALIB_NPAR) ? k_param_names[j] : "?";
}

void calib_session_default_config(calib_session_config_t *cfg)
{
    cfg->rate_hz = 200.0f;
    cfg->init_static_s = 5.0f;
    cfg->window_s = 0.25f;
    cfg->threshold_k = 3.0f;
    cfg->min_static_s = 2.0f;
    cfg->classify_deg = 15.0f;
    cfg->end_guard_s = 0.2f;
    cfg->lat_rad = 45.0 * DEG2RAD;
    cfg->h_m = 0.0;
    cfg->min_orientations = 12;
    cfg->mag_field_ut = 0.0f;
    cfg->accel_cal = NULL;
}

static void restart_init(calib_session_t *s)
{
    s->phase = CALIB_PHASE_INIT;
    s->init_seen = 0;
    s->init_var_sum = 0.0;
    s->init_var_n = 0;
    s->init_var_min = HUGE_VALF;
    s->init_var_max = 0.0f;
    s->in_run = false;
    s->run_n = 0;
    s->run_mn = 0;
    s->init_g_sq = 0;
    for (int a = 0; a < 3; a++) {
        s->run_a[a] = s->run_g[a] = s->run_m[a] = 0;
        s->init_g_sum[a] = 0;
    }
}

int calib_session_init(calib_session_t *s, const calib_session_config_t *cfg)
{
    memset(s, 0, sizeof(*s));
    if (cfg == NULL || !(cfg->rate_hz >= 1.0f && cfg->rate_hz <= 10000.0f) ||
        !(cfg->threshold_k > 1.0f && cfg->threshold_k < 1000.0f) || !(cfg->min_static_s > 0.0f) ||
        !(cfg->init_static_s > 0.0f) || !(cfg->classify_deg > 0.0f && cfg->classify_deg < 45.0f) ||
        !(fabs(cfg->lat_rad) <= 90.0 * DEG2RAD) || !(cfg->h_m > -1000.0 && cfg->h_m < 20000.0) ||
        cfg->min_orientations < CALIB_NPAR + 1 || cfg->min_orientations > CALIB_MAX_POSES ||
        !(cfg->mag_field_ut >= 0.0f && cfg->mag_field_ut <= 1000.0f)) {
        return IBB_EINVAL;
    }
    const float w = cfg->window_s * cfg->rate_hz;
    if (!(w >= 4.0f && w <= (float)CALIB_WIN_MAX)) {
        return IBB_EINVAL;
    }
    const float gd = cfg->end_guard_s * cfg->rate_hz;
    if (!(gd >= 0.0f && w + gd <= (float)(CALIB_RING - 1))) {
        return IBB_EINVAL;
    }
    s->cfg = *cfg;
    s->win = (uint16_t)ibb_lroundf_u32(w);
    s->guard = (uint16_t)ibb_lroundf_u32(gd);
    s->init_n = ibb_lroundf_u32(cfg->init_static_s * cfg->rate_hz);
    s->min_n = ibb_lroundf_u32(cfg->min_static_s * cfg->rate_hz);
    if (s->init_n < s->win) {
        return IBB_EINVAL;
    }
    s->gravity = calib_normal_gravity(cfg->lat_rad, cfg->h_m);
    gyro_rot_reset(&s->rot);
    restart_init(s);
    return IBB_OK;
}

/* ring index of the j-th oldest sample */
__attribute__((noinline)) static int ring_at(const calib_session_t *s, int j)
{
    return (s->head + CALIB_RING - s->count + j) % CALIB_RING;
}

/* int16 ring value c (0..8: accel, gyro, mag) of ring slot k */
static const float k_q[3] = {CALIB_Q_ACC, CALIB_Q_GYRO, CALIB_Q_MAG};

static float rq(const calib_session_t *s, int k, int c)
{
    return (float)s->ring[k][c] * k_q[c / 3];
}

static int16_t quant(float v, float q)
{
    const float x = v / q;
    if (x >= 32767.0f) {
        return INT16_MAX;
    }
    if (x <= -32767.0f) {
        return -INT16_MAX; /* INT16_MIN marks a missing mag sample */
    }
    return (int16_t)(x >= 0.0f ? x + 0.5f : x - 0.5f); /* nearest (the cast truncates) */
}

/* sum of the three axes' variances over the window (the newest win samples; two passes, float) */
static float window_var(const calib_session_t *s)
{
    float mean[3] = {0.0f, 0.0f, 0.0f};
    const int j0 = s->count - s->win;
    for (int j = j0; j < s->count; j++) {
        const int k = ring_at(s, j);
        for (int a = 0; a < 3; a++) {
            mean[a] += rq(s, k, a);
        }
    }
    const float inv = 1.0f / (float)s->win;
    for (int a = 0; a < 3; a++) {
        mean[a] *= inv;
    }
    float v = 0.0f;
    for (int j = j0; j < s->count; j++) {
        const int k = ring_at(s, j);
        for (int a = 0; a < 3; a++) {
            const float d = rq(s, k, a) - mean[a];
            v += d * d;
        }
    }
    return v / (float)(s->win - 1);
}

/* |window mean gyro - g_ref|^2 */
static float gyro_dev2(const calib_session_t *s)
{
    float mean[3] = {0.0f, 0.0f, 0.0f};
    for (int j = s->count - s->win; j < s->count; j++) {
        const int k = ring_at(s, j);
        for (int a = 0; a < 3; a++) {
            mean[a] += rq(s, k, 3 + a);
        }
    }
    float d2 = 0.0f;
    for (int a = 0; a < 3; a++) {
        const float d = mean[a] / (float)s->win - s->g_ref[a];
        d2 += d * d;
    }
    return d2;
}

static void run_add_ring(calib_session_t *s, int from, int to, int sign)
{
    for (int j = from; j < to; j++) {
        const int16_t *q = s->ring[ring_at(s, j)];
        for (int a = 0; a < 3; a++) {
            s->run_a[a] += sign * q[a];
            s->run_g[a] += sign * q[3 + a];
        }
        if (q[6] != INT16_MIN) {
            for (int a = 0; a < 3; a++) {
                s->run_m[a] += sign * q[6 + a];
            }
            s->run_mn = sign > 0 ? s->run_mn + 1u : s->run_mn - 1u;
        }
    }
}

/* The mean of n samples of component group c (0 accel, 1 gyro, 2 mag) from an integer sum of
 * counts: the same double as the sum of the quantised values divided by n. */
__attribute__((noinline)) static double run_mean(int64_t sum, int c, uint32_t n)
{
    return (double)sum * (double)k_q[c] / (double)n;
}

static int finish_run(calib_session_t *s)
{
    s->in_run = false;
    const uint32_t n = s->run_n, nm = s->run_mn;
    double acc[3], gyr[3], mag[3];
    for (int a = 0; a < 3; a++) {
        acc[a] = n ? run_mean(s->run_a[a], 0, n) : 0.0;
        gyr[a] = n ? run_mean(s->run_g[a], 1, n) : 0.0;
        mag[a] = nm ? run_mean(s->run_m[a], 2, nm) : 0.0;
        s->run_a[a] = s->run_g[a] = s->run_m[a] = 0;
    }
    s->run_n = 0;
    s->run_mn = 0;
    if (n < s->min_n) {
        return CALIB_EV_TOO_SHORT;
    }
    const double amag = sqrt(acc[0] * acc[0] + acc[1] * acc[1] + acc[2] * acc[2]);
    if (!(amag > 0.5 * s->gravity && amag < 1.5 * s->gravity)) {
        return CALIB_EV_TOO_SHORT; /* not resting on a table (free fall, a shaker...) */
    }
    if (s->n_poses >= CALIB_MAX_POSES) {
        s->phase = CALIB_PHASE_FULL;
        return CALIB_EV_FULL;
    }
    const int i = s->n_poses++;
    for (int a = 0; a < 3; a++) {
        s->p_acc[i][a] = (float)acc[a];
        s->gb_wsum[a] += gyr[a] * (double)n;
        s->gb_sum[a] += gyr[a];
        s->gb_sq[a] += gyr[a] * gyr[a];
    }
    s->gb_total += n;
    for (int a = 0; a < 3; a++) {
        s->seg_bias[a] = (float)gyr[a];
    }
    s->p_samples[i] = (uint16_t)(n > 65535u ? 65535u : n);
    s->p_mag_idx[i] = -1;
    if (nm >= n / 2u && nm > 0u) { /* mag samples for at least half of the interval */
        for (int a = 0; a < 3; a++) {
            s->p_mag[s->n_mag][a] = (float)mag[a];
        }
        s->p_mag_idx[i] = (int8_t)s->n_mag++;
    }
    s->p_canon[i] = (int8_t)calib_classify(acc, (double)s->cfg.classify_deg * DEG2RAD);
    if (s->p_canon[i] >= 0) {
        s->captured_mask |= 1u << s->p_canon[i];
    }
    if (s->n_poses >= CALIB_MAX_POSES) {
        s->phase = CALIB_PHASE_FULL;
    }
    return CALIB_EV_CAPTURED;
}

/* integrate ring sample j (0 = oldest) into the running rotation, bias-corrected */
static void rot_ring(calib_session_t *s, int j)
{
    const int k = ring_at(s, j);
    const float w[3] = {rq(s, k, 3) - s->seg_bias[0], rq(s, k, 4) - s->seg_bias[1], rq(s, k, 5) - s->seg_bias[2]};
    gyro_rot_step(&s->rot, w, 1.0f / s->cfg.rate_hz);
}

/* a pose was just captured (index n_poses - 1): close the segment that led to it, start the next */
static void rot_captured(calib_session_t *s)
{
    if (s->cfg.accel_cal == NULL) {
        return;
    }
    const int pose = s->n_poses - 1;
    calib_gyro_seg_t seg;
    memcpy(seg.R, s->rot.R, sizeof(seg.R));
    memcpy(seg.G, s->rot.G, sizeof(seg.G));
    seg.from = s->rot_from;
    seg.to = (int8_t)pose;
    seg.cos_angle = 0.5f * (s->rot.R[0] + s->rot.R[4] + s->rot.R[8] - 1.0f);
    float f[3];
    calib_apply(s->cfg.accel_cal, s->p_acc[pose], f);
    const float nf = sqrtf(f[0] * f[0] + f[1] * f[1] + f[2] * f[2]);
    const float ut[3] = {f[0] / nf, f[1] / nf, f[2] / nf};
    if (s->rot_active && nf > 0.0f) {
        (void)gyro_rot_acc_add(&s->gacc, &seg, s->u_prev, ut, 0.98480775f); /* turns of 10 deg and more */
        s->n_segs++;
    }
    memcpy(s->u_prev, ut, sizeof(ut));
    gyro_rot_reset(&s->rot);
    s->rot_active = true;
    s->rot_from = (int8_t)pose;
}

__attribute__((noinline)) int calib_session_feed(calib_session_t *s, const float acc[3], const float gyro[3], const float *mag)
{
    for (int a = 0; a < 3; a++) {
        if (!isfinite(acc[a]) || !isfinite(gyro[a]) || (mag != NULL && !isfinite(mag[a]))) {
            return IBB_EINVAL;
        }
    }
    if (s->phase == CALIB_PHASE_FULL) {
        return CALIB_EV_NONE;
    }
    int16_t *slot = s->ring[s->head];
    for (int a = 0; a < 3; a++) {
        slot[a] = quant(acc[a], CALIB_Q_ACC);
        slot[3 + a] = quant(gyro[a], CALIB_Q_GYRO);
        slot[6 + a] = mag != NULL ? quant(mag[a], CALIB_Q_MAG) : 0;
    }
    if (mag == NULL) {
        slot[6] = INT16_MIN;
    }
    s->head = (uint16_t)((s->head + 1) % CALIB_RING);
    if (s->count < CALIB_RING) {
        s->count++;
    }
    if (s->count < s->win) {
        return CALIB_EV_NONE; /* first window not yet full */
    }
    const float var = window_var(s);
    s->last_var = var;

    if (s->phase == CALIB_PHASE_INIT) {
        /* the whole initial period is one static run (the operator holds the unit still) */
        if (!s->in_run) {
            s->in_run = true;
            run_add_ring(s, s->count - s->win, s->count, 1);
            s->run_n = s->win;
        } else {
            run_add_ring(s, s->count - 1, s->count, 1);
            s->run_n++;
        }
        s->is_static = true;
        {
            const int k = ring_at(s, s->count - 1);
            for (int a = 0; a < 3; a++) {
                const int32_t g = s->ring[k][3 + a];
                s->init_g_sum[a] += g;
                s->init_g_sq += g * g;
            }
        }
        s->init_var_sum += (double)var;
        s->init_var_n++;
        if (var < s->init_var_min) {
            s->init_var_min = var;
        }
        if (var > s->init_var_max) {
            s->init_var_max = var;
        }
        s->init_seen++;
        if (s->init_seen + s->win - 1u >= s->init_n) {
            if (s->init_var_max > 10.0f * s->init_var_min) {
                restart_init(s);
                return CALIB_EV_INIT_RESTART;
            }
            s->threshold = s->cfg.threshold_k * (float)(s->init_var_sum / (double)s->init_var_n);
            /* gyro: total variance over the initial period, scatter of a W-sample mean */
            const double ng = (double)s->init_var_n;
            double mean2 = 0.0;
            for (int a = 0; a < 3; a++) {
                const double m = (double)s->init_g_sum[a] * (double)CALIB_Q_GYRO / ng;
                s->g_ref[a] = (float)m;
                s->seg_bias[a] = (float)m;
                mean2 += m * m;
            }
            double gvar = (double)s->init_g_sq * ((double)CALIB_Q_GYRO * (double)CALIB_Q_GYRO) / ng - mean2;
            if (gvar < 0.0) {
                gvar = 0.0;
            }
            /* (k + 1)^2 times the scatter of a window mean: with k = 3 a still unit crosses it
             * with probability 2e-10 per window (chi-square, 3 dof, > 48), where k^2 (> 27,
             * 6e-6) split about one 10 s hold per session; a turn slower than ~0.4 deg/s (L3GD20
             * noise, 0.25 s window) still passes as static */
            const double k = (double)s->cfg.threshold_k + 1.0;
            /* floor: a gyro quantised to one count would give zero variance */
            s->g_threshold = (float)(k * k * gvar / (double)s->win) + 1e-10f;
            s->phase = CALIB_PHASE_CAPTURE;
            return CALIB_EV_INIT_DONE;
        }
        return CALIB_EV_NONE;
    }

    const bool st = var < s->threshold && gyro_dev2(s) < s->g_threshold;
    s->is_static = st;
    if (st) {
        if (!s->in_run) {
            s->in_run = true;
            run_add_ring(s, s->count - s->win, s->count, 1);
            s->run_n = s->win;
            return CALIB_EV_STATIC;
        }
        run_add_ring(s, s->count - 1, s->count, 1);
        s->run_n++;
        return CALIB_EV_NONE;
    }
    if (s->in_run) {
        /* motion began somewhere in this window, or shortly before it: take the window's older
         * samples and the end guard out again (never more than the run has) */
        uint32_t drop = (uint32_t)(s->win - 1) + s->guard;
        if (drop > s->run_n - 1u) {
            drop = s->run_n - 1u;
        }
        if (drop > (uint32_t)(s->count - 1)) {
            drop = (uint32_t)(s->count - 1);
        }
        run_add_ring(s, s->count - 1 - (int)drop, s->count - 1, -1);
        s->run_n -= drop;
        const int ev = finish_run(s);
        if (ev == CALIB_EV_CAPTURED) {
            rot_captured(s);
        }
        if (s->rot_active) { /* the rotation began in the dropped samples: integrate them first */
            for (int j = s->count - 1 - (int)drop; j < s->count; j++) {
                rot_ring(s, j);
            }
        }
        return ev;
    }
    if (s->rot_active) {
        rot_ring(s, s->count - 1);
    }
    return CALIB_EV_NONE;
}

int calib_session_flush(calib_session_t *s)
{
    if (s->phase != CALIB_PHASE_CAPTURE || !s->in_run) {
        return CALIB_EV_NONE;
    }
    const int ev = finish_run(s);
    if (ev == CALIB_EV_CAPTURED) {
        rot_captured(s);
        s->rot_active = false; /* nothing follows a flushed orientation */
    }
    return ev;
}

static bool pending_run(const calib_session_t *s)
{
    return s->phase == CALIB_PHASE_CAPTURE && s->in_run && s->run_n >= s->min_n && s->n_poses < CALIB_MAX_POSES;
}

/* the captured orientations' accel means (p_acc), plus the running static interval in the spare
 * row when it is already long enough (so "ready" and "missing" count the orientation the operator
 * is holding right now). Returns the number of rows. */
static int pose_vectors(calib_session_t *s, bool with_pending)
{
    int n = s->n_poses;
    if (with_pending && pending_run(s)) {
        for (int a = 0; a < 3; a++) {
            s->p_acc[n][a] = (float)run_mean(s->run_a[a], 0, s->run_n);
        }
        n++;
    }
    return n;
}

static uint32_t pending_mask(const calib_session_t *s)
{
    if (!pending_run(s)) {
        return 0;
    }
    double acc[3];
    for (int a = 0; a < 3; a++) {
        acc[a] = run_mean(s->run_a[a], 0, s->run_n);
    }
    const int c = calib_classify(acc, (double)s->cfg.classify_deg * DEG2RAD);
    return c >= 0 ? 1u << c : 0u;
}

void calib_session_progress(calib_session_t *s, calib_progress_t *p)
{
    memset(p, 0, sizeof(*p));
    p->phase = s->phase;
    p->poses = s->n_poses;
    p->pending = pending_run(s);
    p->captured_mask = s->captured_mask | pending_mask(s);
    for (int i = 0; i < CALIB_N_CANONICAL; i++) {
        if (s->captured_mask & (1u << i)) {
            p->canonical_captured++;
        }
    }
    p->is_static = s->is_static;
    p->static_s = s->in_run ? (float)s->run_n / s->cfg.rate_hz : 0.0f;
    if (s->phase == CALIB_PHASE_INIT) {
        const uint32_t done = s->init_seen + (s->count >= s->win ? s->win - 1u : s->count);
        p->init_left_s = done >= s->init_n ? 0.0f : (float)(s->init_n - done) / s->cfg.rate_hz;
    }
    p->threshold = s->threshold;
    p->undetermined = (uint16_t)((1u << CALIB_NPAR) - 1u);
    const int n = pose_vectors(s, true);
    if (n > 0) {
        calib_observability_t o;
        if (calib_check_observability_f((const float(*)[3])s->p_acc, n, CALIB_DILUTION_LIMIT, &s->work.u.obs, &o) ==
            IBB_OK) {
            p->undetermined = o.undetermined;
            p->ready = o.ok && n >= s->cfg.min_orientations;
        }
    }
}

int calib_session_missing(calib_session_t *s, int *out, int max_out)
{
    const int n = pose_vectors(s, true);
    return calib_suggest_f((const float(*)[3])s->p_acc, n, s->captured_mask | pending_mask(s), &s->work.u.obs, out,
                           max_out);
}

int calib_session_uncaptured(const calib_session_t *s)
{
    const uint32_t m = s->captured_mask | pending_mask(s);
    int n = 0;
    for (int i = 0; i < CALIB_N_CANONICAL; i++) {
        n += (m & (1u << i)) ? 0 : 1;
    }
    return n;
}

bool calib_session_pose(const calib_session_t *s, int i, calib_pose_t *out)
{
    memset(out, 0, sizeof(*out));
    if (i < 0 || i >= s->n_poses) {
        return false;
    }
    memcpy(out->acc, s->p_acc[i], sizeof(out->acc));
    out->samples = s->p_samples[i];
    out->canonical = s->p_canon[i];
    out->has_mag = s->p_mag_idx[i] >= 0;
    if (out->has_mag) {
        memcpy(out->mag, s->p_mag[s->p_mag_idx[i]], sizeof(out->mag));
    }
    return true;
}

/* the magnetometer fit on the orientations' mean fields (see calib_session.h for the magnitude) */
static int solve_mag(calib_session_t *s, calib_session_result_t *r)
{
    r->mag.n = s->n_mag;
    if (s->n_mag == 0) {
        return IBB_ENOENT;
    }
    const float (*v)[3] = (const float(*)[3])s->p_mag;
    if (s->n_mag < s->cfg.min_orientations) {
        (void)calib_check_observability_f(v, s->n_mag, CALIB_DILUTION_LIMIT, &s->work.u.obs, &r->mag.obs);
        return IBB_EAGAIN;
    }
    const bool given = s->cfg.mag_field_ut > 0.0f;
    const double ref = given ? (double)s->cfg.mag_field_ut : calib_rms_norm_f(v, s->n_mag);
    const int rc = calib_fit_triad_f(v, s->n_mag, ref, NULL, &s->work, &r->mag);
    if (rc == IBB_OK && !given) {
        calib_fit_unit_gain(&r->mag);
        if (calib_check(&r->mag.cal) != IBB_OK) {
            return IBB_ERANGE;
        }
    }
    return rc;
}

/* gyro scale/misalignment in use only when the fit beats identity: every sigma below the spread
 * of an uncalibrated part */
static void apply_gyro_rot(calib_session_result_t *r)
{
    const gyro_fit_t *g = &r->gyro_rot;
    if (!g->ok) {
        return;
    }
    for (int j = 0; j < 6; j++) {
        if (!(g->sigma[j] < (j < 3 ? CALIB_GYRO_PRIOR_SF : CALIB_GYRO_PRIOR_M))) {
            return;
        }
    }
    for (int a = 0; a < 3; a++) {
        r->gyro.sf[a] = (float)(1.0 + g->p[a]);
        r->gyro.m[a] = (float)g->p[3 + a];
    }
    r->gyro_rot_applied = true;
}

int calib_session_solve(calib_session_t *s, calib_session_result_t *r)
{
    memset(r, 0, sizeof(*r));
    (void)calib_session_flush(s);
    r->gravity = s->gravity;
    calib_identity(&r->gyro);
    calib_identity(&r->accel.cal);
    calib_identity(&r->mag.cal);
    r->accel.n = s->n_poses;
    /* gyro bias: mean over every static sample; sigma from the spread of the orientation means
     * (sum (m_k - mean)^2 = sum m_k^2 - 2 mean sum m_k + n mean^2) */
    if (s->gb_total > 0) {
        const double np = (double)s->n_poses;
        for (int a = 0; a < 3; a++) {
            const double mean = s->gb_wsum[a] / (double)s->gb_total;
            r->gyro.b[a] = (float)mean;
            double ss = s->gb_sq[a] - 2.0 * mean * s->gb_sum[a] + np * mean * mean;
            ss = ss > 0.0 ? ss : 0.0;
            r->gyro_bias_sigma[a] = s->n_poses > 1 ? (float)sqrt(ss / (np - 1.0) / np) : 0.0f;
        }
    }
    r->mag_rc = solve_mag(s, r);
    const int n = s->n_poses;
    const float (*v)[3] = (const float(*)[3])s->p_acc;
    if (n < s->cfg.min_orientations) {
        if (n > 0) {
            (void)calib_check_observability_f(v, n, CALIB_DILUTION_LIMIT, &s->work.u.obs, &r->accel.obs);
        }
        return IBB_EAGAIN;
    }
    if (s->cfg.accel_cal != NULL) { /* independent of this session's accelerometer fit */
        (void)gyro_rot_acc_solve(&s->gacc, &r->gyro_rot);
        apply_gyro_rot(r);
    }
    return calib_fit_triad_f(v, n, s->gravity, NULL, &s->work, &r->accel);
}
