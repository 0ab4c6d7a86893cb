/*
 * Foundation navigator (PARTIAL, see nav.h): GNSS fixes plus 2-D dead reckoning.
 *
 * Position is kept as float32 NED offsets from a double-precision origin (float32 latitude has
 * ~1 m steps); the origin is re-based when the offset exceeds NAV_REBASE_M. The geodetic conversions
 * use double: they run once per GNSS fix and once per output row, not per 200 Hz epoch.
 *
 * Dead-reckoning error model (1 sigma, horizontal), from the time t since the last fix:
 *   sigma_h(t)^2 = sigma_fix^2 + (sigma_v t)^2 + (0.5 sigma_a t^2)^2 + (v t sigma_yaw(t))^2
 * with sigma_v = 0.3 m/s, sigma_a = 0.1 m/s^2 (uncompensated accelerometer bias / tilt),
 * sigma_yaw(t) = 0.5 deg/s * t (uncompensated gyro bias of a consumer MEMS gyro).
 */
#include "nav/nav.h"

#include <math.h>
#include <string.h>

#include "hal/err.h"

#define NAV_PI 3.14159265358979323846
#define WGS84_A 6378137.0
#define WGS84_E2 6.69437999014e-3
#define NAV_REBASE_M 20000.0f
#define NAV_FIX_FRESH_US 1500000u
#define NAV_DEGRADED_SIGMA_M 150.0f
#define NAV_GRAVITY_TAU_S 2.0f

#define DR_SIGMA_V_MPS 0.3f
#define DR_SIGMA_A_MPS2 0.1f
#define DR_SIGMA_YAWRATE_RADS (0.5f * 3.14159265f / 180.0f)
#define UERE_M 2.5f /* HDOP to metres when the receiver gives no GST */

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

void nav_init(nav_t *n)
{
    memset(n, 0, sizeof(*n));
    n->state = NAV_STATE_NONE;
}

static void radii(double lat_rad, double *rm, double *rn)
{
    double s = sin(lat_rad);
    double w = sqrt(1.0 - WGS84_E2 * s * s);
    *rn = WGS84_A / w;
    *rm = WGS84_A * (1.0 - WGS84_E2) / (w * w * w);
}

static void ned_to_geodetic(const nav_t *n, double *lat_rad, double *lon_rad, float *h_m)
{
    double rm, rn;
    radii(n->origin_lat_rad, &rm, &rn);
    double h0 = (double)n->origin_h_m;
    *lat_rad = n->origin_lat_rad + (double)n->pos_ned_m[0] / (rm + h0);
    *lon_rad = n->origin_lon_rad + (double)n->pos_ned_m[1] / ((rn + h0) * cos(n->origin_lat_rad));
    *h_m = n->origin_h_m - n->pos_ned_m[2];
}

static void rebase(nav_t *n)
{
    double lat, lon;
    float h;
    ned_to_geodetic(n, &lat, &lon, &h);
    n->origin_lat_rad = lat;
    n->origin_lon_rad = lon;
    n->origin_h_m = h;
    n->pos_ned_m[0] = n->pos_ned_m[1] = n->pos_ned_m[2] = 0.0f;
}

static float wrap_pi(float a)
{
    while (a > 3.14159265f) {
        a -= 6.2831853f;
    }
    while (a < -3.14159265f) {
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
    } else if (!n->hold_gravity) {
        float k = dt_s / (NAV_GRAVITY_TAU_S + dt_s);
        for (int i = 0; i < 3; i++) {
            n->g_lp[i] += k * (f[i] - n->g_lp[i]);
        }
    }
    for (int i = 0; i < 3; i++) {
        n->lin_acc[i] = f[i] - n->g_lp[i];
    }
}

void nav_predict(nav_t *n, uint64_t t_us, const float accel_mps2[3], const float rate_rads[3])
{
    float dt_s = 0.0f;
    if (n->last_update_us != 0 && t_us > n->last_update_us) {
        dt_s = (float)(t_us - n->last_update_us) * 1e-6f;
        if (dt_s > 0.1f) {
            dt_s = 0.1f; /* a clock jump must not throw the position away */
        }
    }
    n->last_update_us = t_us;
    track_gravity(n, dt_s, accel_mps2);
    n->yaw_rate_rads = rate_rads[2];
    if (!n->have_fix) {
        return;
    }
    /* 2-D dead reckoning in the horizontal plane (vehicle z is down: yaw rate about z). */
    n->yaw_rad = wrap_pi(n->yaw_rad + rate_rads[2] * dt_s);
    n->speed_mps += n->lin_acc[0] * dt_s;
    if (n->speed_mps < 0.0f) {
        n->speed_mps = 0.0f;
    }
    n->vel_ned_mps[0] = n->speed_mps * cosf(n->yaw_rad);
    n->vel_ned_mps[1] = n->speed_mps * sinf(n->yaw_rad);
    n->vel_ned_mps[2] = 0.0f;
    for (int i = 0; i < 3; i++) {
        n->pos_ned_m[i] += n->vel_ned_mps[i] * dt_s;
    }
    if (fabsf(n->pos_ned_m[0]) > NAV_REBASE_M || fabsf(n->pos_ned_m[1]) > NAV_REBASE_M) {
        rebase(n);
    }

    uint64_t gap_us = t_us > n->last_fix_us ? t_us - n->last_fix_us : 0;
    if (gap_us > NAV_FIX_FRESH_US) {
        float t = (float)gap_us * 1e-6f;
        float s0 = n->last_fix.gst_valid
                       ? sqrtf(n->last_fix.sigma_lat_m * n->last_fix.sigma_lat_m +
                               n->last_fix.sigma_lon_m * n->last_fix.sigma_lon_m)
                       : UERE_M * (n->last_fix.hdop_valid ? n->last_fix.hdop : 2.0f);
        float sv = DR_SIGMA_V_MPS * t;
        float sa = 0.5f * DR_SIGMA_A_MPS2 * t * t;
        float sy = n->speed_mps * t * (DR_SIGMA_YAWRATE_RADS * t);
        n->sigma_h_m = sqrtf(s0 * s0 + sv * sv + sa * sa + sy * sy);
        n->state = n->sigma_h_m > NAV_DEGRADED_SIGMA_M ? NAV_STATE_DEGRADED : NAV_STATE_DR;
    }
}

int nav_gnss_update(nav_t *n, const gnss_fix_t *fix)
{
    if (fix->fix_quality == 0) {
        return IBB_EAGAIN; /* receiver alive, no fix (tunnel): keep dead reckoning */
    }
    if (fix->lat_e7 > 900000000 || fix->lat_e7 < -900000000 || fix->lon_e7 > 1800000000 ||
        fix->lon_e7 < -1800000000 || fix->alt_msl_mm > 20000000 || fix->alt_msl_mm < -1000000) {
        n->fixes_rejected++;
        return IBB_EINVAL;
    }
    const double lat = (double)fix->lat_e7 * 1e-7 * NAV_PI / 180.0;
    const double lon = (double)fix->lon_e7 * 1e-7 * NAV_PI / 180.0;
    const float h = (float)(fix->alt_msl_mm + fix->geoid_sep_mm) * 1e-3f;
    if (!n->have_origin) {
        n->origin_lat_rad = lat;
        n->origin_lon_rad = lon;
        n->origin_h_m = h;
        n->have_origin = true;
    }
    double rm, rn;
    radii(n->origin_lat_rad, &rm, &rn);
    double h0 = (double)n->origin_h_m;
    n->pos_ned_m[0] = (float)((lat - n->origin_lat_rad) * (rm + h0));
    n->pos_ned_m[1] = (float)((lon - n->origin_lon_rad) * (rn + h0) * cos(n->origin_lat_rad));
    n->pos_ned_m[2] = n->origin_h_m - h;
    if (fabsf(n->pos_ned_m[0]) > NAV_REBASE_M || fabsf(n->pos_ned_m[1]) > NAV_REBASE_M) {
        n->origin_lat_rad = lat;
        n->origin_lon_rad = lon;
        n->origin_h_m = h;
        n->pos_ned_m[0] = n->pos_ned_m[1] = n->pos_ned_m[2] = 0.0f;
    }
    if (fix->vel_valid) {
        n->speed_mps = fix->speed_mps;
        if (fix->speed_mps > 1.0f) {
            n->yaw_rad = wrap_pi(fix->course_deg * 3.14159265f / 180.0f);
        }
    }
    n->vel_ned_mps[0] = n->speed_mps * cosf(n->yaw_rad);
    n->vel_ned_mps[1] = n->speed_mps * sinf(n->yaw_rad);
    n->vel_ned_mps[2] = 0.0f;
    if (fix->gst_valid) {
        n->sigma_h_m = sqrtf(fix->sigma_lat_m * fix->sigma_lat_m + fix->sigma_lon_m * fix->sigma_lon_m);
        n->sigma_v_m = fix->sigma_alt_m;
    } else {
        float hd = fix->hdop_valid ? fix->hdop : 2.0f;
        n->sigma_h_m = UERE_M * hd;
        n->sigma_v_m = 1.5f * UERE_M * hd;
    }
    n->last_fix = *fix;
    n->last_fix_us = fix->t_us;
    n->have_fix = true;
    n->state = NAV_STATE_GNSS;
    n->fixes_used++;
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
    if (n->have_fix) {
        double lat, lon;
        float h;
        ned_to_geodetic(n, &lat, &lon, &h);
        out->lat_deg = lat * 180.0 / NAV_PI;
        out->lon_deg = lon * 180.0 / NAV_PI;
        out->h_m = h;
        for (int i = 0; i < 3; i++) {
            out->vel_ned_mps[i] = n->vel_ned_mps[i];
        }
        out->speed_mps = n->speed_mps;
        out->sigma_h_m = n->sigma_h_m;
        out->sigma_v_m = n->sigma_v_m;
        out->yaw_deg = n->yaw_rad * 180.0f / 3.14159265f;
        if (out->yaw_deg < 0.0f) {
            out->yaw_deg += 360.0f;
        }
    }
    /* Tilt from the gravity estimate (paper eq. 13-14, with f = -g at rest, z down). */
    if (n->g_init) {
        const float *g = n->g_lp;
        out->roll_deg = atan2f(-g[1], -g[2]) * 180.0f / 3.14159265f;
        out->pitch_deg = atan2f(g[0], sqrtf(g[1] * g[1] + g[2] * g[2])) * 180.0f / 3.14159265f;
    }
    const gnss_fix_t *f = &n->last_fix;
    if (n->have_fix && f->utc_time.valid && f->utc_date.valid) {
        out->utc_valid = true;
        out->utc_year = f->utc_date.year;
        out->utc_month = f->utc_date.month;
        out->utc_day = f->utc_date.day;
        out->utc_hour = f->utc_time.hour;
        out->utc_min = f->utc_time.min;
        /* seconds since that fix are added by the writer from t_us - fix t_us */
        out->utc_sec = (float)f->utc_time.sec + (float)f->utc_time.ms * 1e-3f +
                       (float)(t_us > f->t_us ? t_us - f->t_us : 0) * 1e-6f;
    }
}
