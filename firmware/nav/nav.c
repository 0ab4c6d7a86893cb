/*
 * Navigation facade (see nav.h): alignment, the INS/EKF epoch, GNSS fusion, vehicle constraints,
 * output. The equations are in ins.h (mechanization) and ekf.h (error model, updates).
 *
 * Epoch (nav_predict, 200 Hz):
 *   standstill detector -> before alignment: tilt from the averaged static specific force and the
 *   gyro bias from the averaged static rate; attitude carried on the gyro until the heading is known
 *   -> after alignment: mechanization every epoch, covariance propagation every cov_decim epochs
 *   (with the mean specific force of the interval), and every aid_decim epochs either ZUPT + ZARU
 *   (standstill) or the non-holonomic constraint (moving), then the health check.
 * GNSS (nav_gnss_update, 1-10 Hz): the first fix sets the origin; the heading comes from the course
 *   over ground once the speed exceeds align_speed_mps with a small yaw rate; then position (GST
 *   sigmas, else HDOP x UERE) and horizontal velocity are fused, each chi-square gated. Before any
 *   of that a fix is refused for an impossible speed or when the last accepted fix cannot reach it;
 *   runs of rejected fixes reset the position only when they agree with each other.
 * IMU lost (NaN from app.c for more than NAV_IMU_LOST_EPOCHS): the INS is dropped and the output is
 *   the receiver alone until valid samples return and the INS re-aligns.
 *
 * Receiver latency: gnss_fix_t.t_us is when the epoch's last sentence arrived, i.e. the fix epoch
 * plus the output delay plus the transmission of every sentence (0.2-0.4 s at 9600 baud, ~0.03 s
 * of transmission at 115200). The measurement is compared with the INS extrapolated back by the
 * latency (p - v tau, v - a tau). The per-fix part of the latency comes from the UTC time of the
 * fix: (arrival - UTC time of day) is the clock offset plus the latency, so its deviation from its
 * slow average is the latency's deviation from its mean. The mean is the receiver's output delay
 * (gnss_out_delay_s) plus the average transmission time of the epoch's sentences, which the driver
 * measures at any baud (gnss_fix_t.burst_us); when it cannot (every sentence in one read, as in an
 * imported log) the configured gnss_latency_s.
 *
 * Geodetic conversions run in double once per fix, per output row and per re-base, never per epoch.
 */
#include "nav/nav.h"

#include <math.h>

#include "util/ibb_math.h"
#include <string.h>

#include "hal/err.h"

#define NAV_PI 3.14159265358979323846
#define WGS84_A 6378137.0
#define WGS84_E2 6.69437999014e-3
#define NAV_FIX_FRESH_US 1500000u
#define NAV_FIX_FRESH_NOVEL_US 500000u /* ... for a frozen fix (no INS, no velocity) */
#define NAV_DEGRADED_SIGMA_M 150.0f
#define NAV_GRAVITY_TAU_S 2.0f
#define NAV_UERE_M 2.5f         /* HDOP to metres when the receiver gives no GST */
#define NAV_DEG (3.14159265f / 180.0f)
#define NAV_G0 9.80665f
#define NAV_STATIC_MIN_EPOCHS 100u /* 0.5 s of standstill before the tilt is taken */
#define NAV_LATENCY_GAIN 0.02f /* the mean latency and the clock offset average over ~50 fixes */
#define NAV_STILL_GRAVITY_TOL 0.2f /* m/s^2 */
#define NAV_ZUPT_CHI2 40.0f
#define NAV_SMOOTH_MIN_M 1.0f        /* a "standstill" whose velocity innovation is this large is motion */
#define NAV_SMOOTH_STATE_M 5.0f /* output offset above which a fresh-fix output is still called DR */
#define NAV_REACH_MARGIN_M 500.0f   /* beyond max_speed x dt + this from the last accepted fix: unreachable */
#define NAV_MAX_ACCEL_MPS2 8.0f     /* a car's acceleration bound for the GNSS-only consistency gate */
#define NAV_RUN_GAP_S 3.0f          /* rejected fixes further apart than this do not form a run */
#define NAV_RUN_MARGIN_M 3.0f       /* consecutive fixes of a run agree with their reported motion within */
#define NAV_RUN_ACCEL_MPS2 4.0f     /* this plus the fix sigma plus a/2 dt^2 */
#define NAV_MOUNT_MIN_SPEED_MPS 5.0f
#define NAV_FIX_VEL_GAP_S 2.0f      /* a velocity from two fixes at most this far apart */
#define NAV_EXTRAP_MAX_S 2.0f       /* the receiver-only output is carried on at most this long */
#define NAV_UNKNOWN_SPEED_MPS 15.0f /* sigma growth without the INS when no velocity is known */
#define NAV_MOUNT_MAX_RATE_RADS 0.05f
/* GNSS velocity sigma (NMEA carries none): this times sigma_h, at least the floor. The receiver's
 * velocity noise follows its position noise: open sky 0.05 m/s against ~2.3 m horizontal (the scenario
 * model; u-blox 7 datasheet 0.1 m/s at 50 %), canyon 0.35 against ~10 m. */
#define NAV_VEL_SIGMA_PER_H 0.03f
#define NAV_VEL_SIGMA_MIN_MPS 0.05f
#define NAV_MOUNT_MAX_RAD 0.1745f   /* 10 deg: a residual beyond that is an installation error to report */

const char *nav_state_str(nav_state_t s)
{
    switch (s) {
    case NAV_STATE_GNSS: return "GNSS";
    case NAV_STATE_DR: return "DR";
    case NAV_STATE_DEGRADED: return "DEGRADED";
    case NAV_STATE_NONE:
    default: return "NONE";
    }
}

/* The defaults as one table (docs/navigation.md has the reasons for each value). */
static const nav_config_t k_nav_config_default = {
    .gnss_latency_s = 0.30f,
    /* the scenario receiver's 30-60 ms before the first byte (tools/ibb/scenario/gnss_model.py; an
     * assumption: no u-blox 7 document gives it); the transmission at 9600 baud adds ~0.31 s */
    .gnss_out_delay_s = 0.045f,
    /* Table 1 densities (accel 220 ug/sqrt(Hz), gyro 0.03 dps/sqrt(Hz)) inflated for quantization,
     * sample-and-hold and the unmodelled scale factors; bias walks cover the temperature drift. */
    .noise.vrw = 0.005f,
    .noise.arw = 5.2e-4f, /* Table 1: 0.03 dps/sqrt(Hz) */
    .noise.gyro_sf = 0.02f,
    .noise.bg_rw = 2.0e-5f, /* 3e-5 took the outages' 30 / 60 s worst tunnel 16.1 / 74.3 -> 14.7 / 66.1 m but the
                             * harsh tunnels 324 -> 414 m summed (seeds 1-4): docs/navigation.md */
    .noise.ba_rw = 1.0e-3f,
    .noise.gp_tau_s = 120.0f,
    .still.tau_s = 0.25f,
    .still.accel_std = 0.15f,
    .still.gyro_std = 0.03f,
    .still.min_still_s = 0.4f,
    .still.accel_drift = 0.08f,
    .still.gyro_drift = 0.01f,
    .zupt_sigma_mps = 0.02f,
    .zaru_sigma_rads = 0.0016f, /* the noise of a 20-sample mean: 0.41 dps per sample / sqrt(20) */
    .nhc_sigma_lat_mps = 0.1f,
    /* vertical NHC: tight while fixes are fresh (more pitch information at the tunnel entry), loose in
     * dead reckoning (there the z accelerometer bias error drives v_D and a tight constraint turns it
     * into pitch: 0.1 m/s throughout made the outages' 60 s worst tunnel 85 m against 74 m). The
     * suspension term keeps the tight constraint from tilting the filter while the car accelerates. */
    .nhc_sigma_vert_mps = 0.1f,
    .nhc_sigma_vert_dr_mps = 0.5f,
    .nhc_susp_rad_per_mps2 = 0.5f * NAV_DEG, /* 2x the scenarios' 0.25 deg per m/s^2 */
    .chi2_pos = 16.27f, /* chi-square 3 dof, 0.999 */
    .chi2_vel = 13.82f, /* 2 dof, 0.999 */
    .chi2_nhc = 25.0f,  /* loose: a gate, not a filter, for skids */
    .pos_reject_reset = 10u,
    .vel_reject_reset = 5u,
    .gnss_h_scale = 1.0f,
    .gnss_v_scale = 1.0f,
    .align_speed_mps = 3.0f,
    .rebase_m = 1000.0f,
    .output_tau_s = 2.0f,
    .estimate_mount = true,
    .mount_tau_s = 300.0f,
    .max_speed_mps = 100.0f,
    .use_temp = true,
    .kt_sigma0 = 0.01f * NAV_DEG, /* L3GD20: +-0.03 dps/degC (datasheet class) as a 3-sigma bound */
    .temp_tau_s = 5.0f,
    .cov_decim = 2u,
    .aid_decim = 20u,
};

void nav_config_default(nav_config_t *c)
{
    *c = k_nav_config_default;
}

void nav_init_config(nav_t *n, const nav_config_t *cfg)
{
    memset(n, 0, sizeof(*n));
    n->cfg = *cfg;
    if (n->cfg.cov_decim == 0u) {
        n->cfg.cov_decim = 1u;
    }
    if (n->cfg.aid_decim == 0u) {
        n->cfg.aid_decim = 1u;
    }
    n->state = NAV_STATE_NONE;
    n->latency_s = cfg->gnss_latency_s;
    n->healthy = true;
    n->tilt_q[0] = 1.0f;
    n->ins.q[0] = 1.0f;
    nav_still_init(&n->still);
}

void nav_init(nav_t *n)
{
    nav_config_t c;
    nav_config_default(&c);
    nav_init_config(n, &c);
}

/* ---- geodesy (once per fix / output / re-base) ----------------------------------------------------
 * Latitude and longitude are double (float radians have ~0.4 m steps); everything relative to the
 * origin is float: offsets stay below rebase_m (1 km), where a float radius (6e-8 relative) and a float
 * quotient cost 0.1 mm. */

static void radii(double lat_rad, float *rm, float *rn)
{
    const float s = ibb_sinf((float)lat_rad);
    const float w = sqrtf(1.0f - (float)WGS84_E2 * s * s);
    *rn = (float)WGS84_A / w;
    *rm = (float)(WGS84_A * (1.0 - WGS84_E2)) / (w * w * w);
}

/* Longitude difference or value wrapped to [-pi, pi). */
static double wrap_pi(double a)
{
    while (a >= NAV_PI) {
        a -= 2.0 * NAV_PI;
    }
    while (a < -NAV_PI) {
        a += 2.0 * NAV_PI;
    }
    return a;
}

static void ned_to_geodetic(const nav_t *n, const float p[3], double *lat_rad, double *lon_rad, float *h_m)
{
    float rm, rn;
    radii(n->origin_lat_rad, &rm, &rn);
    const float h0 = n->origin_h_m;
    *lat_rad = n->origin_lat_rad + (double)(p[0] / (rm + h0));
    *lon_rad = wrap_pi(n->origin_lon_rad + (double)(p[1] / ((rn + h0) * ibb_cosf((float)n->origin_lat_rad))));
    *h_m = n->origin_h_m - p[2];
}

static void geodetic_to_ned(const nav_t *n, double lat, double lon, float h, float p[3])
{
    float rm, rn;
    radii(n->origin_lat_rad, &rm, &rn);
    const float h0 = n->origin_h_m;
    p[0] = (float)(lat - n->origin_lat_rad) * (rm + h0);
    p[1] = (float)wrap_pi(lon - n->origin_lon_rad) * (rn + h0) * ibb_cosf((float)n->origin_lat_rad);
    p[2] = n->origin_h_m - h;
}

/* Move the origin under the current position; the INS and the last fix are re-expressed. */
static void rebase(nav_t *n, const float p[3])
{
    double lat, lon;
    float h;
    ned_to_geodetic(n, p, &lat, &lon, &h);
    const float d[3] = {p[0], p[1], p[2]};
    n->origin_lat_rad = lat;
    n->origin_lon_rad = lon;
    n->origin_h_m = h;
    for (int i = 0; i < 3; i++) {
        n->ins.p[i] -= d[i];
        n->fix_ned[i] -= d[i];
        n->rej_ned[i] -= d[i];
    }
}

/* ---- helpers ---------------------------------------------------------------------------------- */

static void dcm_t_vec(const float c[9], const float v[3], float o[3])
{
    for (int i = 0; i < 3; i++) {
        o[i] = c[i] * v[0] + c[3 + i] * v[1] + c[6 + i] * v[2];
    }
}

static void dcm_vec(const float c[9], const float v[3], float o[3])
{
    for (int i = 0; i < 3; i++) {
        o[i] = c[3 * i] * v[0] + c[3 * i + 1] * v[1] + c[3 * i + 2] * v[2];
    }
}

static float wrap_2pi(float a)
{
    while (a >= 6.2831853f) {
        a -= 6.2831853f;
    }
    while (a < 0.0f) {
        a += 6.2831853f;
    }
    return a;
}

static void track_gravity(nav_t *n, float dt_s, const float f[3])
{
    if (!n->g_init) {
        for (int i = 0; i < 3; i++) {
            n->g_lp[i] = f[i];
        }
        n->g_init = true;
        n->g_epochs = 0;
    } else if (!n->hold_gravity) {
        float k = dt_s / (NAV_GRAVITY_TAU_S + dt_s);
        for (int i = 0; i < 3; i++) {
            n->g_lp[i] += k * (f[i] - n->g_lp[i]);
        }
    }
    if (n->g_epochs < UINT32_MAX) {
        n->g_epochs++;
    }
}

static float fix_age_s(const nav_t *n, uint64_t t_us)
{
    return t_us > n->last_fix_us ? (float)(t_us - n->last_fix_us) * 1e-6f : 0.0f;
}

static bool fix_fresh(const nav_t *n, uint64_t t_us)
{
    return n->have_fix && (t_us <= n->last_fix_us || t_us - n->last_fix_us <= NAV_FIX_FRESH_US);
}

static float speed_h(const float v[3])
{
    return sqrtf(v[0] * v[0] + v[1] * v[1]);
}

static void lose_alignment(nav_t *n)
{
    /* restart the gravity tracker and the standstill statistics too: whatever threw the filter
     * off may have gone into them */
    n->g_init = false;
    n->g_epochs = 0;
    nav_still_init(&n->still);
    n->aligned = false;
    n->tilt_ready = false;
    n->tilt_static = false;
    n->n_acc = 0;
    n->tilt_q[0] = 1.0f;
    n->tilt_q[1] = n->tilt_q[2] = n->tilt_q[3] = 0.0f;
}

/* At rest with a filter that contradicts it: tilt again from the mean specific force of the quiet
 * IMU (less the bias estimate), heading kept (widened: a pulse may have turned it too), velocity
 * zero, the attitude's and velocity's cross terms cleared. Position and biases stay, so dead
 * reckoning can go on at once if the receiver drops out when the car moves off. */
static void relevel(nav_t *n)
{
    float fm[3], roll, pitch, r0, p0, yaw;
    for (int i = 0; i < 3; i++) {
        fm[i] = n->still.f_mean[i] - n->ins.ba[i];
    }
    if (!nav_align_tilt(fm, &roll, &pitch)) {
        lose_alignment(n);
        return;
    }
    ins_quat_to_euler(n->ins.q, &r0, &p0, &yaw);
    ins_quat_from_euler(roll, pitch, yaw, n->ins.q);
    memset(n->ins.v, 0, sizeof(n->ins.v));
    float (*P)[EKF_N] = n->ekf.P;
    const float dyaw = P[EKF_IA + 2][EKF_IA + 2] + (10.0f * NAV_DEG) * (10.0f * NAV_DEG);
    for (int k = EKF_IV; k < EKF_IA + 3; k++) {
        for (int j = 0; j < EKF_N; j++) {
            P[k][j] = 0.0f;
            P[j][k] = 0.0f;
        }
    }
    for (int i = 0; i < 3; i++) {
        P[EKF_IV + i][EKF_IV + i] = 0.01f;
    }
    P[EKF_IA][EKF_IA] = P[EKF_IA + 1][EKF_IA + 1] = (1.0f * NAV_DEG) * (1.0f * NAV_DEG);
    P[EKF_IA + 2][EKF_IA + 2] = dyaw;
}

/* ---- alignment -------------------------------------------------------------------------------- */

static void align_epoch(nav_t *n, const float f[3], const float w[3], float dt, bool still)
{
    if (still && !n->hold_gravity) {
        for (int i = 0; i < 3; i++) {
            n->f_acc[i] += f[i];
            n->w_acc[i] += w[i];
        }
        n->n_acc++;
        if (n->n_acc >= NAV_STATIC_MIN_EPOCHS) {
            float fm[3], roll, pitch;
            for (int i = 0; i < 3; i++) {
                fm[i] = n->f_acc[i] / (float)n->n_acc;
            }
            if (nav_align_tilt(fm, &roll, &pitch)) {
                float r0, p0, yaw = 0.0f;
                if (n->tilt_ready) {
                    ins_quat_to_euler(n->tilt_q, &r0, &p0, &yaw);
                }
                ins_quat_from_euler(roll, pitch, yaw, n->tilt_q);
                memcpy(n->tilt_q_static, n->tilt_q, sizeof(n->tilt_q));
                /* bias = mean rate minus the Earth rate seen by the tilted, yaw-unknown body (its
                 * vertical part; the horizontal part, < 0.005 deg/s, is left to the ZARU) */
                float c[9], wie[3] = {0.0f, 0.0f, 0.0f}, wb[3];
                if (n->have_origin) {
                    wie[2] = -INS_OMEGA_IE * ibb_sinf((float)n->origin_lat_rad);
                }
                ins_quat_to_dcm(n->tilt_q, c);
                dcm_t_vec(c, wie, wb);
                for (int i = 0; i < 3; i++) {
                    n->bg0[i] = n->w_acc[i] / (float)n->n_acc - wb[i];
                }
                n->tilt_ready = true;
                n->tilt_static = true;
            }
        }
    } else {
        n->n_acc = 0;
        for (int i = 0; i < 3; i++) {
            n->f_acc[i] = n->w_acc[i] = 0.0f;
        }
        if (!n->tilt_ready && n->g_init && (float)n->g_epochs * dt > 3.0f * NAV_GRAVITY_TAU_S) {
            /* re-alignment while driving: tilt from the low-passed specific force (coarse) */
            float roll, pitch;
            if (nav_align_tilt(n->g_lp, &roll, &pitch)) {
                ins_quat_from_euler(roll, pitch, 0.0f, n->tilt_q);
                memset(n->bg0, 0, sizeof(n->bg0));
                n->tilt_ready = true;
                n->tilt_static = false;
            }
        }
    }
    if (n->tilt_ready) { /* carry the attitude on the gyro until the heading is known */
        float r[3], qb[4], tmp[4];
        for (int i = 0; i < 3; i++) {
            r[i] = (w[i] - n->bg0[i]) * dt;
        }
        ins_quat_from_rotvec(r, qb);
        ins_quat_mul(n->tilt_q, qb, tmp);
        memcpy(n->tilt_q, tmp, sizeof(tmp));
        ins_quat_normalize(n->tilt_q);
    }
}

static void fix_sigmas(const gnss_fix_t *fix, float s[3])
{
    if (fix->gst_valid && fix->sigma_lat_m > 0.0f && fix->sigma_lon_m > 0.0f) {
        s[0] = fix->sigma_lat_m;
        s[1] = fix->sigma_lon_m;
        s[2] = fix->sigma_alt_m > 0.0f ? fix->sigma_alt_m : 2.0f * fix->sigma_lat_m;
    } else {
        const float hd = fix->hdop_valid && fix->hdop > 0.0f ? fix->hdop : 2.0f;
        s[0] = s[1] = NAV_UERE_M * hd / 1.41421356f;
        s[2] = 1.5f * NAV_UERE_M * hd;
    }
    for (int i = 0; i < 3; i++) {
        if (s[i] < 0.3f) {
            s[i] = 0.3f;
        }
    }
}

/* Heading from the course over ground: start the EKF. */
static void align_heading(nav_t *n, const gnss_fix_t *fix, const float z[3], const float sig[3], float tau)
{
    float r0, p0, yaw_ins;
    ins_quat_to_euler(n->tilt_q, &r0, &p0, &yaw_ins);
    const float course = fix->course_deg * NAV_DEG;
    const float dpsi = course - yaw_ins;
    const float qz[4] = {ibb_cosf(0.5f * dpsi), 0.0f, 0.0f, ibb_sinf(0.5f * dpsi)};
    ins_state_t *s = &n->ins;
    memset(s, 0, sizeof(*s));
    ins_quat_mul(qz, n->tilt_q, s->q);
    ins_quat_normalize(s->q);
    s->v[0] = fix->speed_mps * ibb_cosf(course);
    s->v[1] = fix->speed_mps * ibb_sinf(course);
    s->v[2] = 0.0f;
    float c[9], l[3];
    ins_quat_to_dcm(s->q, c);
    dcm_vec(c, n->cfg.lever_b, l);
    for (int i = 0; i < 3; i++) {
        s->p[i] = z[i] + s->v[i] * tau - l[i];
        s->bg[i] = n->bg0[i];
    }
    const float tilt_sig = (n->tilt_static ? 0.3f : 3.0f) * NAV_DEG;
    const float bg_sig = (n->tilt_static ? 0.05f : 0.5f) * NAV_DEG;
    const float sigma[EKF_N] = {sig[0], sig[1], sig[2], 0.3f, 0.3f, 0.3f, tilt_sig, tilt_sig, 5.0f * NAV_DEG,
                                bg_sig, bg_sig, bg_sig, 0.15f, 0.15f, 0.25f, n->cfg.kt_sigma0, n->cfg.kt_sigma0,
                                1.0f, 1.0f};
    ekf_init_diag(&n->ekf, sigma);
    ekf_gp_restart(&n->ekf, &n->ins, sig);
    if (n->tilt_static) {
        /* The static tilt absorbed the horizontal accelerometer bias: the tilt error and the bias are
         * correlated so that [f^n x] phi = C dba at rest, i.e. phi_N = -(C dba)_E / g and
         * phi_E = (C dba)_N / g with the attitude of the static interval. */
        float qs[4], cs[9], a[2][3];
        ins_quat_mul(qz, n->tilt_q_static, qs);
        ins_quat_to_dcm(qs, cs);
        for (int j = 0; j < 3; j++) {
            a[0][j] = -cs[3 + j] / NAV_G0;
            a[1][j] = cs[j] / NAV_G0;
        }
        float (*P)[EKF_N] = n->ekf.P;
        for (int i = 0; i < 2; i++) {
            for (int j = 0; j < 3; j++) {
                const float v = a[i][j] * P[EKF_IBA + j][EKF_IBA + j];
                P[EKF_IA + i][EKF_IBA + j] = v;
                P[EKF_IBA + j][EKF_IA + i] = v;
            }
            for (int m = 0; m < 2; m++) {
                float acc = 0.0f;
                for (int j = 0; j < 3; j++) {
                    acc += a[i][j] * a[m][j] * P[EKF_IBA + j][EKF_IBA + j];
                }
                P[EKF_IA + i][EKF_IA + m] += acc;
            }
        }
    }
    ins_earth_update(&n->earth, (float)n->origin_lat_rad, n->origin_h_m - s->p[2], s->v);
    memset(n->fn_acc, 0, sizeof(n->fn_acc));
    n->rate_acc = 0.0f;
    n->dt_cov = 0.0f;
    n->n_cov = 0;
    n->n_aid = 0;
    n->n_aid_still = 0;
    memset(n->la_sum, 0, sizeof(n->la_sum));
    memset(n->acc_n, 0, sizeof(n->acc_n));
    n->aligned = true;
    n->healthy = true;
    memset(n->out_offset, 0, sizeof(n->out_offset));
    n->pos_rejected_run = 0;
    n->stats.alignments++;
}

/* ---- the epoch -------------------------------------------------------------------------------- */

/* R = C_vb_true C_vb_header^T from the residual mounting pitch and yaw (ZYX, roll 0), row-major. */
#define NAV_MOUNT_PITCH_MIN_RAD 0.0087f /* 0.5 deg: a smaller pitch estimate is not applied (see below) */
static void mount_dcm(const nav_t *n, float r[9])
{
    /* The pitch estimate carries a bias of 0.1-0.2 deg on the bench with the true mounting (the body's
     * suspension pitch lags the acceleration); applied to the vertical NHC, such an offset tilts the
     * dead-reckoned pitch in a tunnel and cost more along-track error than it removed (60 s outage
     * max 80 against 65 m, seed 1). So pitch is applied only beyond NAV_MOUNT_PITCH_MIN_RAD. */
    const float pitch = fabsf(n->mount_pitch_rad) >= NAV_MOUNT_PITCH_MIN_RAD ? n->mount_pitch_rad : 0.0f;
    float q[4];
    ins_quat_from_euler(0.0f, pitch, n->mount_yaw_rad, q);
    ins_quat_to_dcm(q, r);
}

/* Residual mounting. Driving straight, the vehicle accelerates along its own x axis only, so the
 * gravity-compensated acceleration in the filter frame is a_f = R^T (a, 0, 0) = a (cos(psi) cos(theta),
 * -sin(psi), cos(psi) sin(theta)) for R = Rz(psi) Ry(theta): the slopes of a_f,y and a_f,z against
 * a_f,x over accelerations and brakings give -psi and theta. Fitted with an intercept, so a constant
 * tilt error or accelerometer bias (g times the roll error in a_f,y) does not enter; sums forgotten
 * with mount_tau_s of qualifying driving. Used (and reported) once the accelerations spread enough. */
#define NAV_MOUNT_MIN_SPREAD 0.25f /* (m/s^2)^2: variance of a_f,x over the fitted samples */
#define NAV_MOUNT_MIN_S 20.0f      /* seconds of qualifying driving */
#define NAV_CLOCK_STEP_S 0.5f /* arrival - UTC deviating more than this from its average: a clock step */
#define NAV_HALF_DAY_US 43200000000LL
#define NAV_STANDING_MPS 0.3f /* a receiver speed below this: the car stands */
#define NAV_CONTRA_EPOCHS 400u /* 2 s of a quiet IMU and a standing receiver against a moving filter */
#define NAV_RESET_DIVERGED_MPS 5.0f /* filter vs receiver velocity at a persistent-rejection reset */
#define NAV_MOUNT_MAX_DV_MPS 1.0f  /* filter vs receiver horizontal velocity for an update */
static void mount_update(nav_t *n, const float la[3], float dt_aid)
{
    const gnss_fix_t *f = &n->last_fix;
    if (!n->cfg.estimate_mount || !(n->cfg.mount_tau_s > 0.0f) || !fix_fresh(n, n->last_update_us) ||
        !f->vel_valid || f->speed_mps < NAV_MOUNT_MIN_SPEED_MPS || fabsf(n->w_last[2]) > NAV_MOUNT_MAX_RATE_RADS ||
        !isfinite(la[0] + la[1] + la[2])) {
        return;
    }
    /* Only while the filter agrees with the receiver: a filter that is off (just re-aligned, or dead
     * reckoning between sparse, damaged fixes) turns its own tilt and velocity errors into a
     * "mounting" that the NHC then enforces (the fault campaign's i2c-nack + uart-noise drove the yaw
     * to its 10 deg limit and the dead reckoning away by hundreds of metres). The fix's velocity is
     * up to a latency old, hence the margin for accelerations. */
    if (!n->aligned || !n->healthy || !n->fix_v_ok) {
        return;
    }
    const float dvn = n->ins.v[0] - n->fix_v_ne[0], dve = n->ins.v[1] - n->fix_v_ne[1];
    if (!(dvn * dvn + dve * dve <= NAV_MOUNT_MAX_DV_MPS * NAV_MOUNT_MAX_DV_MPS)) {
        return;
    }
    float *m = n->mreg;
    const float keep = 1.0f - dt_aid / (n->cfg.mount_tau_s + dt_aid);
    const float x = la[0], x2 = x * x;
    const float add[10] = {1.0f, x, x2, x2 * x, x2 * x2, la[1], x * la[1], la[2], x * la[2], x2 * la[2]};
    for (int i = 0; i < 10; i++) {
        m[i] = keep * m[i] + add[i];
    }
    n->mount_s += dt_aid;
    n->stats.mount_updates++;
    const float d = m[0] * m[2] - m[1] * m[1];
    if (n->mount_s < NAV_MOUNT_MIN_S || !(d > NAV_MOUNT_MIN_SPREAD * m[0] * m[0])) {
        return;
    }
    /* lateral: a_y = c - psi a (straight line: nothing else is proportional to a) */
    float yaw = -atanf((m[0] * m[6] - m[1] * m[5]) / d);
    /* vertical: a_z = c + theta a + kappa a^2: the body pitches on its suspension in proportion to
     * the acceleration (nose down braking), which adds a term in a^2 that a straight line would
     * turn into a pitch bias (0.24 deg on the bench before it was fitted). Normal equations, Cramer. */
    const float s0 = m[0], s1 = m[1], s2 = m[2], s3 = m[3], s4 = m[4], z0 = m[7], z1 = m[8], z2 = m[9];
    const float det = s0 * (s2 * s4 - s3 * s3) - s1 * (s1 * s4 - s3 * s2) + s2 * (s1 * s3 - s2 * s2);
    if (!(fabsf(det) > 1e-12f * s0 * s0 * s0)) {
        return;
    }
    const float det1 = s0 * (z1 * s4 - s3 * z2) - z0 * (s1 * s4 - s3 * s2) + s2 * (s1 * z2 - z1 * s2);
    float pitch = atanf(det1 / det);
    if (!isfinite(yaw) || !isfinite(pitch)) {
        return;
    }
    n->mount_yaw_rad = fmaxf(-NAV_MOUNT_MAX_RAD, fminf(NAV_MOUNT_MAX_RAD, yaw));
    n->mount_pitch_rad = fmaxf(-NAV_MOUNT_MAX_RAD, fminf(NAV_MOUNT_MAX_RAD, pitch));
}

static void aid(nav_t *n, bool still, float dt_aid)
{
    if (n->hold_gravity) {
        return; /* a collision pulse: the car may slide, do not constrain it */
    }
    if (still && n->n_aid_still >= n->cfg.aid_decim) {
        float wm[3], c[9], wb[3];
        for (int i = 0; i < 3; i++) {
            wm[i] = n->w_aid[i] / (float)n->n_aid_still;
        }
        ins_quat_to_dcm(n->ins.q, c);
        dcm_t_vec(c, n->earth.w_ie, wb);
        if (ekf_fuse_zupt(&n->ekf, &n->ins, n->cfg.zupt_sigma_mps, NAV_ZUPT_CHI2) == IBB_ERANGE) {
            n->stats.zupt_gated++;
            n->still.still_s = 0.0f; /* re-qualify the standstill */
            return;
        }
        (void)ekf_fuse_zaru(&n->ekf, &n->ins, wm, wb, n->cfg.zaru_sigma_rads);
        n->stats.zupts++;
    } else if (!still) {
        float r[9];
        mount_dcm(n, r);
        const float s0 = fix_fresh(n, n->last_update_us) ? n->cfg.nhc_sigma_vert_mps : n->cfg.nhc_sigma_vert_dr_mps;
        const float ss = speed_h(n->ins.v) * n->cfg.nhc_susp_rad_per_mps2 * n->la_sum[0] / (float)n->cfg.aid_decim;
        const float sv = sqrtf(s0 * s0 + ss * ss);
        if (ekf_fuse_nhc(&n->ekf, &n->ins, r, n->cfg.nhc_sigma_lat_mps, sv, n->cfg.chi2_nhc, NULL) == IBB_ERANGE) {
            n->stats.nhc_gated++;
        } else {
            n->stats.nhcs++;
        }
        {
            const float la[3] = {n->la_sum[0] / (float)n->cfg.aid_decim, n->la_sum[1] / (float)n->cfg.aid_decim,
                                 n->la_sum[2] / (float)n->cfg.aid_decim};
            mount_update(n, la, dt_aid);
        }
    }
}

/* Without the INS: how fast the position may be moving away from the last fix. */
static float fix_speed_bound(const nav_t *n)
{
    if (n->fix_v_ok) {
        return sqrtf(n->fix_v_ne[0] * n->fix_v_ne[0] + n->fix_v_ne[1] * n->fix_v_ne[1]);
    }
    return n->last_fix.vel_valid ? n->last_fix.speed_mps : NAV_UNKNOWN_SPEED_MPS;
}

static void update_state(nav_t *n, uint64_t t_us)
{
    if (!n->have_fix) {
        n->state = NAV_STATE_NONE;
    } else if (fix_fresh(n, t_us) &&
               (n->aligned || n->fix_v_ok || t_us <= n->last_fix_us + NAV_FIX_FRESH_NOVEL_US)) {
        /* without the INS and without a velocity the shown position is the fix itself, frozen: it
         * is the receiver's position only for a short while */
        n->state = NAV_STATE_GNSS;
    } else {
        float sh;
        if (n->aligned) {
            sh = sqrtf(n->ekf.P[0][0] + n->ekf.P[1][1]);
        } else {
            sh = n->fix_sigma_h + (fix_speed_bound(n) + 1.0f) * fix_age_s(n, t_us);
        }
        n->state = (sh > NAV_DEGRADED_SIGMA_M || !n->healthy) ? NAV_STATE_DEGRADED : NAV_STATE_DR;
    }
}

void nav_set_temp_c(nav_t *n, float temp_c)
{
    if (!(temp_c > -60.0f && temp_c < 150.0f)) {
        return; /* not finite or not a temperature: ignored (the states are then frozen) */
    }
    n->temp_in_c = temp_c;
    n->temp_new = true;
}

#define NAV_TEMP_MAX_AGE 200u /* epochs (1 s) */

/* Per epoch: low-pass the newest temperature (the sensor is quantised to 1/8 degC). A reading after
 * a gap longer than NAV_TEMP_MAX_AGE restarts the low-pass; the change over the gap is kept. */
static void temp_epoch(nav_t *n, float dt)
{
    if (n->temp_new) {
        if (!n->have_temp || n->temp_age > NAV_TEMP_MAX_AGE) {
            n->temp_lp_c = n->temp_in_c;
            if (!n->have_temp) {
                n->temp_prop_c = n->temp_in_c;
            }
            n->have_temp = true;
        } else {
            const float dt_t = (float)(n->temp_age + 1u) * dt; /* since the previous reading */
            n->temp_lp_c += dt_t / (n->cfg.temp_tau_s + dt_t) * (n->temp_in_c - n->temp_lp_c);
        }
        n->temp_age = 0;
        n->temp_new = false;
    } else if (n->temp_age < UINT16_MAX) {
        n->temp_age++;
    }
}

/* The low-passed temperature change since the last propagation (0 without a fresh temperature). */
static float temp_step(nav_t *n)
{
    if (!n->cfg.use_temp || !n->have_temp || n->temp_age > NAV_TEMP_MAX_AGE) {
        return 0.0f;
    }
    const float d = n->temp_lp_c - n->temp_prop_c;
    n->temp_prop_c = n->temp_lp_c;
    return d;
}

void nav_predict(nav_t *n, uint64_t t_us, const float f[3], const float w[3])
{
    float dt = 0.0f;
    if (n->last_update_us != 0 && t_us > n->last_update_us) {
        dt = (float)(t_us - n->last_update_us) * 1e-6f;
        if (dt > 0.1f) {
            dt = 0.1f; /* a clock jump must not throw the state away */
        }
    }
    n->last_update_us = t_us;
    if (!(isfinite(f[0]) && isfinite(f[1]) && isfinite(f[2]) && isfinite(w[0]) && isfinite(w[1]) &&
          isfinite(w[2]))) {
        n->stats.bad_samples++; /* a corrupt or missing sample is skipped, never integrated */
        if (n->imu_bad_run < UINT16_MAX) {
            n->imu_bad_run++;
        }
        if (!n->imu_lost && n->imu_bad_run > NAV_IMU_LOST_EPOCHS) {
            /* the IMU is gone (a missing or failed triad): stop dead reckoning on nothing. The output
             * falls back to the receiver alone (GNSS while a fresh accepted fix exists, DR with a
             * growing sigma otherwise); the INS re-aligns once valid samples come back. */
            n->imu_lost = true;
            n->stats.imu_lost++;
            lose_alignment(n);
        }
        update_state(n, t_us);
        return;
    }
    n->imu_bad_run = 0;
    n->imu_lost = false;
    track_gravity(n, dt, f);
    if (dt <= 0.0f) {
        for (int i = 0; i < 3; i++) {
            n->lin_acc[i] = f[i] - n->g_lp[i];
        }
        return;
    }
    temp_epoch(n, dt);
    const bool imu_still = nav_still_update(&n->still, &n->cfg.still, f, w, dt);
    bool still = imu_still;
    if (fix_fresh(n, t_us) && n->last_fix.vel_valid && n->last_fix.speed_mps > 0.3f) {
        still = false;
    }
    if (n->aligned && still) {
        /* a steady acceleration has no variance either: the mean specific force must be gravity
         * as the attitude predicts it (plus the bias estimate) */
        float c[9], gb[3], e2 = 0.0f;
        ins_quat_to_dcm(n->ins.q, c);
        dcm_t_vec(c, n->earth.g, gb);
        for (int i = 0; i < 3; i++) {
            const float d = n->still.f_mean[i] - (n->ins.ba[i] - gb[i]);
            e2 += d * d;
        }
        if (e2 > NAV_STILL_GRAVITY_TOL * NAV_STILL_GRAVITY_TOL || speed_h(n->ins.v) > 1.0f) {
            still = false;
            /* The IMU is quiet and a fresh fix says the car stands, yet the filter moves or its tilt
             * disagrees with gravity: a filter thrown off (e.g. by a collision pulse its attitude
             * absorbed) that no standstill update can reach, since those need it to agree. Past
             * NAV_CONTRA_EPOCHS of this, align again from rest (tilt now, heading from the course). */
            if (!n->hold_gravity && n->rx_standing_us != 0u && t_us >= n->rx_standing_us &&
                t_us - n->rx_standing_us <= NAV_FIX_FRESH_US && ++n->contra_epochs >= NAV_CONTRA_EPOCHS) {
                n->contra_epochs = 0;
                n->stats.standstill_realigns++;
                relevel(n);
            }
        } else {
            n->contra_epochs = 0;
        }
    } else {
        n->contra_epochs = 0;
    }

    if (!n->aligned) {
        n->temp_prop_c = n->temp_lp_c; /* the temperature model starts at the alignment */
        align_epoch(n, f, w, dt, still);
        for (int i = 0; i < 3; i++) {
            n->lin_acc[i] = f[i] - n->g_lp[i];
            n->w_last[i] = w[i] - n->bg0[i];
        }
    } else {
        const float lat = (float)n->origin_lat_rad + n->ins.p[0] / n->earth.rm_h;
        const float h = n->origin_h_m - n->ins.p[2];
        ins_earth_update(&n->earth, lat, h, n->ins.v);
        float fn[3], wb[3];
        ins_mechanize(&n->ins, &n->earth, f, w, dt, fn, wb);
        float c[9], gb[3];
        ins_quat_to_dcm(n->ins.q, c);
        dcm_t_vec(c, n->earth.g, gb);
        const float k = dt / (0.2f + dt);
        for (int i = 0; i < 3; i++) {
            n->lin_acc[i] = f[i] - n->ins.ba[i] + gb[i];
            /* the mounting regression's lateral channel takes the raw specific force: with a yaw
             * misalignment psi it is -sin(psi) a_x plus terms that do not follow a_x (gravity on a
             * banked road, the bias), while the filter's roll and y bias do follow it - they take up
             * the lateral force the wrong mounting leaves (2.31 deg for 3 on demo, 1.3-2.4 on the
             * outages logs; raw: 3.01, 3.05-3.18; docs/navigation.md) */
            n->la_sum[i] += i == 1 ? f[i] : n->lin_acc[i];
            n->w_last[i] = wb[i];
            n->fn_acc[i] += fn[i] * dt;
            n->acc_n[i] += k * (fn[i] + n->earth.g[i] - n->acc_n[i]);
        }
        n->rate_acc += sqrtf(wb[0] * wb[0] + wb[1] * wb[1] + wb[2] * wb[2]) * dt;
        n->dt_cov += dt;
        if (++n->n_cov >= n->cfg.cov_decim) {
            float fm[3];
            for (int i = 0; i < 3; i++) {
                fm[i] = n->fn_acc[i] / n->dt_cov;
                n->fn_acc[i] = 0.0f;
            }
            const float dtemp = temp_step(n);
            ekf_temp_drift(&n->ins, dtemp);
            ekf_gp_decay(&n->ins, n->dt_cov, n->cfg.noise.gp_tau_s);
            ekf_propagate(&n->ekf, c, fm, n->rate_acc / n->dt_cov, n->dt_cov, dtemp, &n->cfg.noise);
            n->rate_acc = 0.0f;
            n->dt_cov = 0.0f;
            n->n_cov = 0;
        }
        if (still) {
            for (int i = 0; i < 3; i++) {
                n->w_aid[i] += w[i];
            }
            n->n_aid_still++;
        } else {
            n->n_aid_still = 0;
            memset(n->w_aid, 0, sizeof(n->w_aid));
        }
        if (++n->n_aid >= n->cfg.aid_decim) {
            n->n_aid = 0;
            aid(n, still, (float)n->cfg.aid_decim * dt);
            memset(n->la_sum, 0, sizeof(n->la_sum));
            if (still) {
                n->n_aid_still = 0;
                memset(n->w_aid, 0, sizeof(n->w_aid));
            }
            if (!ekf_healthy(&n->ekf, &n->ins)) {
                n->healthy = false;
                n->stats.filter_resets++;
                lose_alignment(n);
            }
        }
        if (n->cfg.output_tau_s > 0.0f) {
            const float kd = dt / (n->cfg.output_tau_s + dt);
            for (int i = 0; i < 3; i++) {
                n->out_offset[i] -= kd * n->out_offset[i];
            }
        }
        if (fabsf(n->ins.p[0]) > n->cfg.rebase_m || fabsf(n->ins.p[1]) > n->cfg.rebase_m) {
            rebase(n, n->ins.p);
        }
    }

    update_state(n, t_us);
}

/* Output smoothing: a position correction larger than NAV_SMOOTH_MIN_M (the first fixes after an
 * outage) is not shown as a jump: the output keeps an offset equal to minus the correction, which
 * decays with output_tau_s. The filter state itself is corrected at once. */
static void smooth_correction(nav_t *n, const float p_before[3])
{
    float d2 = 0.0f;
    for (int i = 0; i < 2; i++) {
        const float d = n->ins.p[i] - p_before[i];
        d2 += d * d;
    }
    if (n->cfg.output_tau_s > 0.0f && d2 > NAV_SMOOTH_MIN_M * NAV_SMOOTH_MIN_M) {
        for (int i = 0; i < 3; i++) {
            n->out_offset[i] -= n->ins.p[i] - p_before[i];
        }
    }
}

static bool fix_vel_ne(const gnss_fix_t *fix, float v[2]);

/* Restart position (and velocity when the fix has one) from the receiver after persistent
 * rejections; attitude and biases are kept, their uncertainty widened, all cross terms cleared. */
static void soft_reset(nav_t *n, const gnss_fix_t *fix, const float z[3], const float sig[3], float tau,
                       const float l[3])
{
    float (*P)[EKF_N] = n->ekf.P;
    float fv[2];
    const bool vel = fix->speed_mps > 1.0f && fix_vel_ne(fix, fv);
    bool diverged = false;
    if (vel) {
        const float dvn = n->ins.v[0] - fv[0], dve = n->ins.v[1] - fv[1];
        /* A velocity this far off was not walked there by noise: a tilt or accelerometer-bias
         * estimate gone wrong (e.g. one that absorbed a collision pulse) drove it. Keeping them would
         * drive it away again (the fault campaign's i2c-nack + uart-noise ran off at 3.7 m/s^2 after
         * each reset): the accelerometer bias restarts from zero with its initial uncertainty. */
        diverged = dvn * dvn + dve * dve > NAV_RESET_DIVERGED_MPS * NAV_RESET_DIVERGED_MPS;
        n->ins.v[0] = fv[0];
        n->ins.v[1] = fv[1];
        n->ins.v[2] = 0.0f;
    }
    for (int i = 0; i < 3; i++) {
        n->ins.p[i] = z[i] + n->ins.v[i] * tau - l[i];
    }
    float d[EKF_N];
    for (int i = 0; i < EKF_N; i++) {
        d[i] = P[i][i];
    }
    memset(P, 0, sizeof(n->ekf.P));
    for (int i = 0; i < 3; i++) {
        d[EKF_IP + i] = sig[i] * sig[i];
        d[EKF_IV + i] = vel ? 0.25f : d[EKF_IV + i] + 1.0f;
        d[EKF_IA + i] += (2.0f * NAV_DEG) * (2.0f * NAV_DEG);
    }
    d[EKF_IA + 2] += (5.0f * NAV_DEG) * (5.0f * NAV_DEG);
    if (diverged) {
        static const float ba_sig0[3] = {0.15f, 0.15f, 0.25f}; /* as at alignment */
        for (int i = 0; i < 3; i++) {
            n->ins.ba[i] = 0.0f;
            d[EKF_IBA + i] = ba_sig0[i] * ba_sig0[i];
            d[EKF_IA + i] += (3.0f * NAV_DEG) * (3.0f * NAV_DEG);
        }
        n->stats.diverged_resets++;
    }
    for (int i = 0; i < EKF_N; i++) {
        P[i][i] = d[i];
    }
    ekf_gp_restart(&n->ekf, &n->ins, sig);
    n->stats.pos_resets++;
    memset(n->out_offset, 0, sizeof(n->out_offset));
    n->pos_rejected_run = 0;
    n->vel_rejected_run = 0;
}

/* Latency of this fix: mean latency plus the deviation of (arrival - UTC) from its slow average. */
static float fix_latency(nav_t *n, const gnss_fix_t *fix)
{
    if (fix->burst_us > 0u) { /* the mean: output delay + the average transmission of the epoch */
        const float m = n->cfg.gnss_out_delay_s + (float)fix->burst_us * 1e-6f;
        n->latency_s = n->have_burst ? n->latency_s + NAV_LATENCY_GAIN * (m - n->latency_s) : m;
        n->have_burst = true;
    }
    if (!fix->utc_time.valid) {
        return n->latency_s;
    }
    /* integer microseconds: a day of them needs more than float's 24 bits, not double arithmetic */
    const int64_t tod_us = ((int64_t)fix->utc_time.hour * 3600 + (int64_t)fix->utc_time.min * 60 +
                            (int64_t)fix->utc_time.sec) * 1000000 + (int64_t)fix->utc_time.ms * 1000;
    int64_t d = (int64_t)fix->t_us - tod_us;
    if (!n->have_tod) {
        n->tod_offset_us = d;
        n->have_tod = true;
        return n->latency_s;
    }
    /* unwrap midnight */
    while (d - n->tod_offset_us > NAV_HALF_DAY_US) {
        d -= 2 * NAV_HALF_DAY_US;
    }
    while (d - n->tod_offset_us < -NAV_HALF_DAY_US) {
        d += 2 * NAV_HALF_DAY_US;
    }
    const float dev = (float)(d - n->tod_offset_us) * 1e-6f;
    if (dev > NAV_CLOCK_STEP_S || dev < -NAV_CLOCK_STEP_S) {
        /* a clock step, not latency (its spread is 0.2 s): start over, or the latency compensation
         * and the output UTC would carry the step for the EMA's ~50 fixes */
        n->tod_offset_us = d;
        return n->latency_s;
    }
    const float step_us = NAV_LATENCY_GAIN * dev * 1e6f; /* |dev| <= 0.5 s: exact enough in float */
    n->tod_offset_us += (int64_t)(step_us + (step_us >= 0.0f ? 0.5f : -0.5f));
    float tau = n->latency_s + dev;
    if (tau < 0.0f) {
        tau = 0.0f;
    }
    return tau;
}

/* Horizontal velocity of a fix (N, E), false when it has none. */
static bool fix_vel_ne(const gnss_fix_t *fix, float v[2])
{
    if (!fix->vel_valid || !fix->course_valid) {
        return false;
    }
    const float cr = fix->course_deg * NAV_DEG;
    v[0] = fix->speed_mps * ibb_cosf(cr);
    v[1] = fix->speed_mps * ibb_sinf(cr);
    return true;
}

/* Does a displacement d (N, E, m) over dt seconds agree with the reported motion of the fix (its
 * velocity, else its speed)? margin_m absorbs the receiver noise and dt the acceleration. */
static bool motion_agrees(const gnss_fix_t *fix, const float d[2], float dt, float margin_m, float accel_mps2)
{
    if (!(dt > 0.0f) || dt > NAV_RUN_GAP_S) {
        return false;
    }
    const float tol = margin_m + 0.5f * accel_mps2 * dt * dt;
    float v[2];
    if (fix_vel_ne(fix, v)) {
        const float en = d[0] - v[0] * dt, ee = d[1] - v[1] * dt;
        return en * en + ee * ee <= tol * tol;
    }
    const float dist = sqrtf(d[0] * d[0] + d[1] * d[1]);
    const float sp = fix->vel_valid ? fix->speed_mps : 0.0f;
    return fabsf(dist - sp * dt) <= tol + (fix->vel_valid ? 0.0f : 4.0f * NAV_MAX_ACCEL_MPS2 * dt * dt);
}

/* A rejected fix: does it continue a run of rejected fixes that agree with each other at the
 * reported speed? (Only such a run may restart the position from the receiver: intermittent
 * corrupted fixes or a frozen far position never do.) Updates the run reference. */
static bool rejected_run_continues(nav_t *n, const gnss_fix_t *fix, const float z[3], float sh)
{
    bool ok = false;
    if (n->rej_us != 0u && fix->t_us > n->rej_us) {
        const float dt = (float)(fix->t_us - n->rej_us) * 1e-6f;
        const float d[2] = {z[0] - n->rej_ned[0], z[1] - n->rej_ned[1]};
        ok = motion_agrees(fix, d, dt, NAV_RUN_MARGIN_M + sh, NAV_RUN_ACCEL_MPS2);
    }
    memcpy(n->rej_ned, z, sizeof(n->rej_ned));
    n->rej_us = fix->t_us;
    return ok;
}

/* A fix (z, NED offset from the origin) is reachable from the last accepted one at max_speed_mps
 * plus NAV_REACH_MARGIN_M. Float offsets: far fixes are thousands of km out, where the flat mapping
 * is distorted, but near the threshold (a few hundred metres) it is exact enough. */
static bool fix_reachable(const nav_t *n, const gnss_fix_t *fix, const float z[3])
{
    if (!n->have_fix) {
        return true;
    }
    const float dn = z[0] - n->fix_ned[0], de = z[1] - n->fix_ned[1];
    const float dt = fix->t_us > n->last_fix_us ? (float)(fix->t_us - n->last_fix_us) * 1e-6f : 0.0f;
    const float reach = n->cfg.max_speed_mps * dt + NAV_REACH_MARGIN_M;
    return dn * dn + de * de <= reach * reach;
}

/* An unreachable fix (no INS): counts towards a run of mutually consistent unreachable fixes (in
 * geodetic coordinates: they may be anywhere on the Earth); returns true when the run is long enough
 * to be believed (the receiver, not the navigator, is right: e.g. a first fix that was wrong). */
static bool far_run_believed(nav_t *n, const gnss_fix_t *fix, double lat, double lon, float sh)
{
    bool ok = false;
    if (n->far_run > 0u && fix->t_us > n->far_us) {
        float rm, rn;
        radii(n->far_lat_rad, &rm, &rn);
        const float d[2] = {(float)(lat - n->far_lat_rad) * rm,
                            (float)wrap_pi(lon - n->far_lon_rad) * rn * ibb_cosf((float)n->far_lat_rad)};
        ok = motion_agrees(fix, d, (float)(fix->t_us - n->far_us) * 1e-6f, NAV_RUN_MARGIN_M + sh, NAV_RUN_ACCEL_MPS2);
    }
    n->far_run = ok ? (uint16_t)(n->far_run + 1u) : 1u;
    n->far_lat_rad = lat;
    n->far_lon_rad = lon;
    n->far_us = fix->t_us;
    return n->far_run >= n->cfg.pos_reject_reset;
}

static int refuse(nav_t *n, int rc)
{
    n->stats.fixes_rejected++;
    n->fixes_rejected = n->stats.fixes_rejected;
    return rc;
}

int nav_gnss_update(nav_t *n, const gnss_fix_t *fix)
{
    if (fix->fix_quality == 0) {
        return IBB_EAGAIN; /* receiver alive, no fix (tunnel): keep dead reckoning */
    }
    if (fix->lat_e7 > 900000000 || fix->lat_e7 < -900000000 || fix->lon_e7 > 1800000000 ||
        fix->lon_e7 < -1800000000 || fix->alt_msl_mm > 20000000 || fix->alt_msl_mm < -1000000 ||
        (fix->lat_e7 == 0 && fix->lon_e7 == 0)) {
        return refuse(n, IBB_EINVAL);
    }
    if (fix->vel_valid && !(fix->speed_mps >= 0.0f && fix->speed_mps <= n->cfg.max_speed_mps)) {
        n->stats.speed_rejected++; /* 9999 kn is a broken receiver or a corrupted sentence, not a car */
        return refuse(n, IBB_EINVAL);
    }
    if (fix->course_valid && !isfinite(fix->course_deg)) {
        return refuse(n, IBB_EINVAL);
    }
    if (fix->vel_valid && fix->speed_mps < NAV_STANDING_MPS) {
        n->rx_standing_us = fix->t_us; /* accepted or not below: what the receiver says of the car */
    }
    const double lat = (double)fix->lat_e7 * (1e-7 * NAV_PI / 180.0);
    const double lon = (double)fix->lon_e7 * (1e-7 * NAV_PI / 180.0);
    const float h = (float)(fix->alt_msl_mm + fix->geoid_sep_mm) * 1e-3f;
    float sig[3];
    fix_sigmas(fix, sig);
    const float sh = sqrtf(sig[0] * sig[0] + sig[1] * sig[1]);
    if (!n->have_origin) {
        n->origin_lat_rad = lat;
        n->origin_lon_rad = lon;
        n->origin_h_m = h;
        n->have_origin = true;
    }
    float z[3];
    geodetic_to_ned(n, lat, lon, h, z);
    if (!fix_reachable(n, fix, z)) {
        /* While aligned, the INS has followed every accepted fix: a position it cannot reach is the
         * receiver's error, always. Without the INS (before alignment, IMU lost) a consistent run
         * of such fixes means the earlier fix was the wrong one. */
        if (n->aligned || !far_run_believed(n, fix, lat, lon, sh)) {
            n->stats.jump_rejected++;
            return refuse(n, IBB_ERANGE);
        }
        /* a long consistent run far away: start over there (origin, alignment) */
        n->stats.far_resets++;
        n->far_run = 0;
        n->origin_lat_rad = lat;
        n->origin_lon_rad = lon;
        n->origin_h_m = h;
        geodetic_to_ned(n, lat, lon, h, z);
        n->have_fix = false;
        n->rej_us = 0;
        n->pos_rejected_run = 0;
        n->vel_rejected_run = 0;
        memset(n->out_offset, 0, sizeof(n->out_offset));
        if (n->aligned) {
            lose_alignment(n);
        }
    } else {
        n->far_run = 0;
    }
    sig[0] *= n->cfg.gnss_h_scale;
    sig[1] *= n->cfg.gnss_h_scale;
    sig[2] *= n->cfg.gnss_v_scale;
    const float tau = fix_latency(n, fix);
    int rc = IBB_OK;

    if (n->aligned) {
        float c[9], l[3];
        ins_quat_to_dcm(n->ins.q, c);
        dcm_vec(c, n->cfg.lever_b, l);
        float p_before[3];
        memcpy(p_before, n->ins.p, sizeof(p_before));
        rc = ekf_fuse_gnss_pos(&n->ekf, &n->ins, z, sig, n->cfg.lever_b, tau, n->cfg.chi2_pos, NULL);
        if (rc == IBB_OK) {
            smooth_correction(n, p_before);
        }
        if (rc == IBB_ERANGE) {
            n->stats.pos_gated++;
            n->stats.fixes_rejected++;
            /* only rejected fixes that agree with each other at the reported speed build the run */
            n->pos_rejected_run = rejected_run_continues(n, fix, z, sh) ? (uint16_t)(n->pos_rejected_run + 1u) : 1u;
            if (n->pos_rejected_run >= n->cfg.pos_reject_reset) {
                /* the filter, not the receiver, is wrong: restart position and velocity from the
                 * receiver, keep attitude and biases with a wider attitude uncertainty */
                soft_reset(n, fix, z, sig, tau, l);
                rc = IBB_OK;
            }
        } else if (rc == IBB_OK) {
            n->pos_rejected_run = 0;
            n->rej_us = 0;
        }
        float zv[2];
        if (fix_vel_ne(fix, zv) && fix->speed_mps > 1.0f && n->aligned) {
            float sv = NAV_VEL_SIGMA_PER_H * sh;
            if (sv < NAV_VEL_SIGMA_MIN_MPS) {
                sv = NAV_VEL_SIGMA_MIN_MPS;
            }
            if (ekf_fuse_gnss_vel(&n->ekf, &n->ins, zv, sv, n->acc_n, tau, n->cfg.chi2_vel, NULL) == IBB_ERANGE) {
                n->stats.vel_gated++;
                /* a run of rejected velocities that agree with each other (within 2 m/s) */
                const float dvn = zv[0] - n->rej_v[0], dve = zv[1] - n->rej_v[1];
                const bool same = n->vel_rejected_run > 0u && dvn * dvn + dve * dve <= 4.0f;
                n->vel_rejected_run = same ? (uint16_t)(n->vel_rejected_run + 1u) : 1u;
                n->rej_v[0] = zv[0];
                n->rej_v[1] = zv[1];
                if (n->vel_rejected_run >= n->cfg.vel_reject_reset) {
                    soft_reset(n, fix, z, sig, tau, l); /* the lever arm of this epoch's attitude */
                }
            } else {
                n->vel_rejected_run = 0;
            }
        }
        if (!ekf_healthy(&n->ekf, &n->ins)) {
            n->healthy = false;
            n->stats.filter_resets++;
            lose_alignment(n);
        }
    } else {
        /* no INS (not yet aligned, or the IMU is lost): the receiver alone, but a fix must agree
         * with the last accepted one at the reported motion, or be part of a consistent run */
        if (n->have_fix) {
            const float dt = fix->t_us > n->last_fix_us ? (float)(fix->t_us - n->last_fix_us) * 1e-6f : 0.0f;
            const float d[2] = {z[0] - n->fix_ned[0], z[1] - n->fix_ned[1]};
            const float margin = 10.0f + 3.0f * (sh + n->fix_sigma_h);
            /* beyond the run gap the last fix says little: only reachability (checked above) */
            const bool agrees = dt > NAV_RUN_GAP_S || motion_agrees(&n->last_fix, d, dt, margin, NAV_MAX_ACCEL_MPS2) ||
                                motion_agrees(fix, d, dt, margin, NAV_MAX_ACCEL_MPS2);
            if (!agrees) {
                n->stats.pos_gated++;
                n->pos_rejected_run = rejected_run_continues(n, fix, z, sh) ? (uint16_t)(n->pos_rejected_run + 1u) : 1u;
                if (n->pos_rejected_run < n->cfg.pos_reject_reset) {
                    return refuse(n, IBB_ERANGE);
                }
                n->stats.pos_resets++;
            }
        }
        n->pos_rejected_run = 0;
        n->rej_us = 0;
        if (n->tilt_ready && fix->vel_valid && fix->course_valid && fix->speed_mps >= n->cfg.align_speed_mps &&
            fabsf(n->w_last[2]) < 0.1f && !n->hold_gravity && !n->imu_lost) {
            align_heading(n, fix, z, sig, tau);
        }
    }
    if (rc != IBB_OK) {
        return rc;
    }
    /* the fix's velocity: its own, else from the previous accepted fix when close in time */
    n->fix_v_ok = fix_vel_ne(fix, n->fix_v_ne);
    if (!n->fix_v_ok && n->have_fix && fix->t_us > n->last_fix_us &&
        (float)(fix->t_us - n->last_fix_us) * 1e-6f <= NAV_FIX_VEL_GAP_S) {
        const float dtf = (float)(fix->t_us - n->last_fix_us) * 1e-6f;
        n->fix_v_ne[0] = (z[0] - n->fix_ned[0]) / dtf;
        n->fix_v_ne[1] = (z[1] - n->fix_ned[1]) / dtf;
        n->fix_v_ok = n->fix_v_ne[0] * n->fix_v_ne[0] + n->fix_v_ne[1] * n->fix_v_ne[1] <=
                      n->cfg.max_speed_mps * n->cfg.max_speed_mps;
    }
    memcpy(n->fix_ned, z, sizeof(z));
    n->fix_sigma_h = sh;
    n->fix_sigma_v = sig[2];
    n->last_fix = *fix;
    n->last_fix_us = fix->t_us;
    n->last_fix_tau_s = tau;
    n->have_fix = true;
    n->state = NAV_STATE_GNSS;
    n->stats.fixes_used++;
    n->fixes_used = n->stats.fixes_used;
    n->fixes_rejected = n->stats.fixes_rejected;
    return IBB_OK;
}

void nav_linear_accel(const nav_t *n, float out[3])
{
    for (int i = 0; i < 3; i++) {
        out[i] = n->lin_acc[i];
    }
}

void nav_hold_gravity(nav_t *n, bool hold)
{
    n->hold_gravity = hold;
}

void nav_get_output(const nav_t *n, uint64_t t_us, nav_output_t *out)
{
    memset(out, 0, sizeof(*out));
    out->t_us = t_us;
    out->state = n->have_fix ? n->state : NAV_STATE_NONE;
    out->aligned = n->aligned;
    out->healthy = n->healthy;
    out->imu_ok = !n->imu_lost;
    out->mount_pitch_deg = n->mount_pitch_rad / NAV_DEG;
    out->mount_yaw_deg = n->mount_yaw_rad / NAV_DEG;
    out->mount_s = n->mount_s;
    float po[3]; /* the position shown, NED from the origin */
    if (n->aligned) {
        for (int i = 0; i < 3; i++) {
            po[i] = n->ins.p[i] + n->out_offset[i];
        }
        for (int i = 0; i < 3; i++) {
            out->vel_ned_mps[i] = n->ins.v[i];
        }
        out->speed_mps = speed_h(n->ins.v);
        float r, p, y;
        ins_quat_to_euler(n->ins.q, &r, &p, &y);
        out->roll_deg = r / NAV_DEG;
        out->pitch_deg = p / NAV_DEG;
        out->yaw_deg = wrap_2pi(y) / NAV_DEG;
        /* The reported sigma keeps the last fix's sigma as a floor on top of the filter's own P
         * (conservative: the receiver-error states model the correlated part, docs/navigation.md). */
        const float fh2 = 0.5f * n->fix_sigma_h * n->fix_sigma_h;
        const float fv2 = n->fix_sigma_v * n->fix_sigma_v;
        /* ... and the smoothing offset still shown */
        const float on2 = n->out_offset[0] * n->out_offset[0], oe2 = n->out_offset[1] * n->out_offset[1];
        const float od2 = n->out_offset[2] * n->out_offset[2];
        out->sigma_n_m = sqrtf(n->ekf.P[0][0] + fh2 + on2);
        out->sigma_e_m = sqrtf(n->ekf.P[1][1] + fh2 + oe2);
        out->sigma_d_m = sqrtf(n->ekf.P[2][2] + fv2 + od2);
        out->sigma_h_m = sqrtf(n->ekf.P[0][0] + n->ekf.P[1][1] + 2.0f * fh2 + on2 + oe2);
        out->sigma_v_m = out->sigma_d_m;
        if (out->state == NAV_STATE_NONE) {
            out->state = NAV_STATE_DR; /* aligned without a fresh fix cannot be NONE */
        }
        /* While the output still shows most of a dead-reckoning error that the filter has already
         * corrected (the smoothing offset after an outage), the position shown is not the GNSS one:
         * call it DR until the offset has decayed below NAV_SMOOTH_STATE_M. */
        if (out->state == NAV_STATE_GNSS && on2 + oe2 > NAV_SMOOTH_STATE_M * NAV_SMOOTH_STATE_M) {
            out->state = NAV_STATE_DR;
        }
    } else if (n->have_fix) {
        /* the receiver alone: the last fix, carried on with its velocity over the latency and the
         * age of the fix (at most NAV_EXTRAP_MAX_S) */
        const float age = fix_age_s(n, t_us);
        const float ax = n->fix_v_ok ? fminf(age + n->latency_s, NAV_EXTRAP_MAX_S) : 0.0f;
        memcpy(po, n->fix_ned, sizeof(po));
        if (n->fix_v_ok) {
            po[0] += n->fix_v_ne[0] * ax;
            po[1] += n->fix_v_ne[1] * ax;
        }
        const gnss_fix_t *f = &n->last_fix;
        if (n->fix_v_ok) {
            out->vel_ned_mps[0] = n->fix_v_ne[0];
            out->vel_ned_mps[1] = n->fix_v_ne[1];
            out->speed_mps = speed_h(out->vel_ned_mps);
        } else {
            out->speed_mps = f->vel_valid ? f->speed_mps : 0.0f;
        }
        const float cr = f->course_valid ? f->course_deg * NAV_DEG
                                         : ibb_atan2f(out->vel_ned_mps[1], out->vel_ned_mps[0]);
        out->yaw_deg = f->course_valid || n->fix_v_ok ? wrap_2pi(cr) / NAV_DEG : 0.0f;
        const float grow = out->state == NAV_STATE_GNSS ? 0.0f : (fix_speed_bound(n) + 1.0f) * age;
        out->sigma_h_m = n->fix_sigma_h + grow;
        out->sigma_n_m = out->sigma_e_m = out->sigma_h_m / 1.41421356f;
        out->sigma_v_m = out->sigma_d_m = n->fix_sigma_v + grow;
    }
    if (n->aligned || n->have_fix) {
        double lat, lon;
        ned_to_geodetic(n, po, &lat, &lon, &out->h_m);
        out->lat_deg = lat * (180.0 / NAV_PI);
        out->lon_deg = lon * (180.0 / NAV_PI);
    }
    if (!n->aligned) {
        float roll = 0.0f, pitch = 0.0f, yaw;
        if (n->tilt_ready) {
            ins_quat_to_euler(n->tilt_q, &roll, &pitch, &yaw);
        } else if (n->g_init) {
            (void)nav_align_tilt(n->g_lp, &roll, &pitch);
        }
        out->roll_deg = roll / NAV_DEG;
        out->pitch_deg = pitch / NAV_DEG;
    }
    const gnss_fix_t *f = &n->last_fix;
    if (n->have_fix && f->utc_time.valid && f->utc_date.valid) {
        out->utc_valid = true;
        out->utc_year = f->utc_date.year;
        out->utc_month = f->utc_date.month;
        out->utc_day = f->utc_date.day;
        out->utc_hour = f->utc_time.hour;
        out->utc_min = f->utc_time.min;
        /* the fix's UTC is its time of validity, tau (its latency: the mean plus this fix's deviation
         * of arrival - UTC from the slow average) before it arrived at f->t_us; so UTC now = fix UTC +
         * tau + (t_us - arrival) = t_us - smoothed offset + mean latency, without the sentence
         * timing's jitter. Seconds beyond 59 are carried into minutes by the writer. */
        out->utc_sec = (float)f->utc_time.sec + (float)f->utc_time.ms * 1e-3f + n->last_fix_tau_s +
                       (float)(t_us > f->t_us ? t_us - f->t_us : 0) * 1e-6f;
    }
}
