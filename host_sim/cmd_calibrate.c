/*
 * ibb-sim calibrate: the firmware's calibration session (firmware/calib/calib_session.h) run over
 * a native log (static detection, averaging, observability, Powell's dog leg), or the triad fit
 * alone over averaged readings given as text (--poses FILE|-, one "ax ay az" per line), which is
 * how tools/ibb/bench_calibration.py compares the C solver with scipy on identical data.
 *
 *   ibb-sim calibrate LOG [--lat DEG] [--height M] [--field UT] [--init S] [--min-static S] [--k K] [--json]
 *   ibb-sim calibrate --poses FILE|- (--gravity G | --ref R) [--json]
 *
 * With a LOG the magnetometer is calibrated too, from the same orientations (--field: the local
 * field magnitude in uT; without it the magnitude comes from the data with the scale factors'
 * product held at 1, calib_session.h). --ref R fits --poses readings of any triad against the
 * magnitude R (e.g. magnetometer means in uT). The log is read twice when the accelerometer
 * solves, the way the console's `cal gyro` after `cal accel` works: the first pass's
 * accelerometer calibration is in use in the second, whose gyro rotation fit is accumulated turn
 * by turn (the results printed are the second pass's).
 *
 * Exit status: 0 solved, 1 not solvable (too few orientations, unobservable: the output names the
 * missing orientations and undetermined parameters), 2 bad usage or unreadable input.
 */
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "calib/calib_fit.h"
#include "calib/calib_session.h"
#include "commands.h"
#include "drivers/l3gd20.h"
#include "drivers/lsm303dlhc.h"
#include "hal/err.h"
#include "log/ibb_log.h"

#define D2R 0.017453292519943295

typedef struct cal_ctx {
    calib_session_t *s;
    bool have_header;
    float acc_per_count, rads_per_count, mag_ut_per_count[3];
    uint32_t imu, skipped, fed;
    int events_captured;
    bool bad_header;
} cal_ctx_t;

static void on_record(void *user, uint8_t type, const uint8_t *payload, size_t len, uint64_t off)
{
    (void)off;
    cal_ctx_t *c = (cal_ctx_t *)user;
    if (type == IBB_REC_HEADER) {
        ibb_log_header_t h;
        lsm303_accel_fs_t afs;
        l3gd20_fs_t gfs;
        if (ibb_log_decode_header(payload, len, &h) != IBB_OK || lsm303dlhc_accel_fs_from_g(h.accel_fs_g, &afs) != 0 ||
            l3gd20_fs_from_dps(h.gyro_fs_dps, &gfs) != 0) {
            c->bad_header = true;
            return;
        }
        c->acc_per_count = lsm303dlhc_accel_mps2_per_count(afs);
        c->rads_per_count = l3gd20_rads_per_count(gfs);
        lsm303_mag_gain_t mg;
        if (lsm303dlhc_mag_gain_from_code(h.mag_gain_code, &mg) != 0) {
            c->bad_header = true;
            return;
        }
        lsm303dlhc_mag_ut_per_count(mg, c->mag_ut_per_count);
        c->have_header = true;
        return;
    }
    if (type != IBB_REC_IMU || !c->have_header) {
        return;
    }
    ibb_log_imu_t r;
    if (ibb_log_decode_imu(payload, len, &r) != IBB_OK) {
        return;
    }
    c->imu++;
    if (r.flags & (IBB_IMU_ACCEL_ERR | IBB_IMU_GYRO_ERR | IBB_IMU_ACCEL_CLIP | IBB_IMU_GYRO_CLIP)) {
        c->skipped++;
        return;
    }
    float a[3], g[3], m[3];
    for (int i = 0; i < 3; i++) {
        a[i] = (float)r.accel[i] * c->acc_per_count;
        g[i] = (float)r.gyro[i] * c->rads_per_count;
        m[i] = (float)r.mag[i] * c->mag_ut_per_count[i];
    }
    const bool mag_ok = (r.flags & (IBB_IMU_MAG_ERR | IBB_IMU_MAG_CLIP)) == 0u;
    if (calib_session_feed(c->s, a, g, mag_ok ? m : NULL) == CALIB_EV_CAPTURED) {
        c->events_captured++;
    }
    c->fed++;
}

static int parse_num(const char *opt, const char *s, double lo, double hi, double *out)
{
    char *end;
    errno = 0;
    const double v = strtod(s, &end);
    if (end == s || *end != '\0' || errno != 0 || !(v >= lo && v <= hi)) {
        fprintf(stderr, "ibb-sim: calibrate: %s: expected a number in [%g, %g], got '%s'\n", opt, lo, hi, s);
        return -1;
    }
    *out = v;
    return 0;
}

static void print_params_json(const char *key, const calib_fit_result_t *f)
{
    printf("  \"%s\": {\n    \"ref\": %.17g,\n    \"zeta\": [", key, f->ref);
    for (int j = 0; j < CALIB_NPAR; j++) {
        printf("%s%.17g", j ? ", " : "", f->zeta[j]);
    }
    printf("],\n    \"sigma\": [");
    for (int j = 0; j < CALIB_NPAR; j++) {
        printf("%s%.6g", j ? ", " : "", f->sigma[j]);
    }
    printf("],\n    \"names\": [");
    for (int j = 0; j < CALIB_NPAR; j++) {
        printf("%s\"%s\"", j ? ", " : "", calib_param_name(j));
    }
    printf("],\n    \"rms_before\": %.6g, \"rms_after\": %.6g, \"max_after\": %.6g, \"max_dilution\": %.6g,\n",
           f->rms_before, f->rms_after, f->max_after, (double)f->obs.max_dilution);
    printf("    \"iterations\": %d, \"evaluations\": %d, \"stop\": %d, \"cost0\": %.6g, \"cost\": %.6g,\n",
           f->solver.iterations, f->solver.evaluations, (int)f->solver.stop, f->solver.cost0, f->solver.cost);
    printf("    \"steps\": {\"gauss_newton\": %d, \"steepest\": %d, \"blend\": %d}\n  },\n", f->solver.gn_steps,
           f->solver.sd_steps, f->solver.blend_steps);
}

/* a JSON string literal of s (quotes, backslashes and control characters escaped) */
static void print_json_string(const char *s)
{
    putchar('"');
    for (; *s != '\0'; s++) {
        const unsigned char ch = (unsigned char)*s;
        if (ch == '"' || ch == '\\') {
            printf("\\%c", ch);
        } else if (ch < 0x20u) {
            printf("\\u%04x", ch);
        } else {
            putchar(ch);
        }
    }
    putchar('"');
}

static void print_undetermined_json(const char *key, uint16_t und)
{
    printf("  \"%s\": [", key);
    int k = 0;
    for (int j = 0; j < CALIB_NPAR; j++) {
        if (und & (1u << j)) {
            printf("%s\"%s\"", k++ ? ", " : "", calib_param_name(j));
        }
    }
    printf("],\n");
}

static void print_params_text(const char *what, const char *bunit, const calib_fit_result_t *f)
{
    printf("%s (X = M SF^-1 (raw - B), paper eq. 5; against |X| = %.4f %s):\n", what, f->ref, bunit);
    for (int j = 0; j < CALIB_NPAR; j++) {
        printf("  %-3s = %+.7f +- %.2g %s\n", calib_param_name(j), f->zeta[j], f->sigma[j],
               j < 3 ? "" : (j < 6 ? "rad" : bunit));
    }
    printf("  norm error RMS: before %.4g %s, after %.4g %s (max %.4g)\n", f->rms_before, bunit, f->rms_after, bunit,
           f->max_after);
    printf("  dog leg: %d iterations (%d GN, %d steepest, %d blended), stop %d\n", f->solver.iterations,
           f->solver.gn_steps, f->solver.sd_steps, f->solver.blend_steps, (int)f->solver.stop);
}

static int run_poses(const char *path, double gravity, const char *bunit, bool json)
{
    FILE *in = strcmp(path, "-") == 0 ? stdin : fopen(path, "r");
    if (in == NULL) {
        fprintf(stderr, "ibb-sim: calibrate: %s: cannot open: %s\n", path, strerror(errno));
        return 2;
    }
    static double v[CALIB_MAX_POSES][3];
    int n = 0, line = 0;
    char buf[256];
    while (fgets(buf, sizeof(buf), in) != NULL) {
        line++;
        char *p = buf;
        while (*p == ' ' || *p == '\t') {
            p++;
        }
        if (*p == '\n' || *p == '\0' || *p == '#') {
            continue;
        }
        if (n >= CALIB_MAX_POSES) {
            fprintf(stderr, "ibb-sim: calibrate: %s:%d: more than %d poses\n", path, line, CALIB_MAX_POSES);
            if (in != stdin) fclose(in);
            return 2;
        }
        char *end;
        for (int a = 0; a < 3; a++) {
            v[n][a] = strtod(p, &end);
            if (end == p || !isfinite(v[n][a])) {
                fprintf(stderr, "ibb-sim: calibrate: %s:%d: expected three numbers\n", path, line);
                if (in != stdin) fclose(in);
                return 2;
            }
            p = end;
        }
        while (*p == ' ' || *p == '\t' || *p == '\r' || *p == '\n') {
            p++;
        }
        if (*p != '\0') {
            fprintf(stderr, "ibb-sim: calibrate: %s:%d: trailing text after three numbers\n", path, line);
            if (in != stdin) fclose(in);
            return 2;
        }
        n++;
    }
    if (in != stdin) {
        fclose(in);
    }
    static calib_fit_work_t w;
    static calib_fit_result_t f;
    const int rc = calib_fit_triad((const double(*)[3])v, n, gravity, NULL, &w, &f);
    if (rc == IBB_EINVAL) {
        fprintf(stderr, "ibb-sim: calibrate: %s: need %d..%d finite poses, got %d\n", path, CALIB_NPAR + 1,
                CALIB_MAX_POSES, n);
        return 2;
    }
    if (json) {
        printf("{\n  \"ok\": %s,\n  \"poses\": %d,\n  \"gravity_mps2\": %.17g,\n", rc == 0 ? "true" : "false", n, gravity);
        print_undetermined_json("undetermined", f.obs.undetermined);
        print_params_json("accel", &f);
        printf("  \"max_dilution\": %.6g\n}\n", (double)f.obs.max_dilution);
    } else if (rc == 0) {
        print_params_text("triad", bunit, &f);
    } else {
        printf("not solvable: %s\n", f.obs.ok ? "solution out of range" : "parameters undetermined");
    }
    return rc == 0 ? 0 : 1;
}

/* one pass of the session over the log; 0, or the exit status of a bad input */
static int read_log(const char *log_path, calib_session_t *sp, const calib_session_config_t *cfgp, cal_ctx_t *cp)
{
    if (calib_session_init(sp, cfgp) != IBB_OK) {
        fprintf(stderr, "ibb-sim: calibrate: bad session configuration\n");
        return 2;
    }
    FILE *in = fopen(log_path, "rb");
    if (in == NULL) {
        fprintf(stderr, "ibb-sim: calibrate: %s: cannot open: %s\n", log_path, strerror(errno));
        return 2;
    }
    uint8_t pro[IBB_LOG_FILE_HDR_LEN];
    uint16_t version = 0;
    const size_t got = fread(pro, 1, sizeof(pro), in);
    if (got < IBB_LOG_FILE_HDR_LEN || ibb_log_check_prologue(pro, got, &version) != IBB_OK) {
        fprintf(stderr, "ibb-sim: calibrate: %s: offset 0: not a native log of version %u\n", log_path,
                (unsigned)IBB_LOG_VERSION);
        fclose(in);
        return 2;
    }
    static ibb_log_reader_t reader;
    cal_ctx_t c = {.s = sp};
    ibb_log_reader_init(&reader, IBB_LOG_FILE_HDR_LEN, on_record, &c);
    static uint8_t chunk[1 << 16];
    size_t n;
    while ((n = fread(chunk, 1, sizeof(chunk), in)) > 0) {
        ibb_log_reader_feed(&reader, chunk, n);
    }
    ibb_log_reader_finish(&reader);
    fclose(in);
    if (c.bad_header || !c.have_header) {
        fprintf(stderr, "ibb-sim: calibrate: %s: %s\n", log_path,
                c.bad_header ? "header with unknown accel/gyro/mag ranges" : "no header record");
        return 2;
    }
    *cp = c;
    return 0;
}

int cmd_calibrate(int argc, char **argv)
{
    static calib_session_t s;
    calib_session_config_t cfg;
    calib_session_default_config(&cfg);
    const char *log_path = NULL, *poses = NULL;
    double lat = 45.0, h = 0.0, gravity = 0.0, ref = 0.0, field = 0.0, v;
    bool json = false;
    for (int i = 0; i < argc; i++) {
        const char *a = argv[i];
        const bool has = i + 1 < argc;
        if (strcmp(a, "--lat") == 0 && has) {
            if (parse_num(a, argv[++i], -90.0, 90.0, &lat) != 0) return 2;
        } else if (strcmp(a, "--height") == 0 && has) {
            if (parse_num(a, argv[++i], -500.0, 9000.0, &h) != 0) return 2;
        } else if (strcmp(a, "--init") == 0 && has) {
            if (parse_num(a, argv[++i], 0.5, 600.0, &v) != 0) return 2;
            cfg.init_static_s = (float)v;
        } else if (strcmp(a, "--min-static") == 0 && has) {
            if (parse_num(a, argv[++i], 0.1, 600.0, &v) != 0) return 2;
            cfg.min_static_s = (float)v;
        } else if (strcmp(a, "--k") == 0 && has) {
            if (parse_num(a, argv[++i], 1.1, 100.0, &v) != 0) return 2;
            cfg.threshold_k = (float)v;
        } else if (strcmp(a, "--poses") == 0 && has) {
            poses = argv[++i];
        } else if (strcmp(a, "--gravity") == 0 && has) {
            if (parse_num(a, argv[++i], 9.7, 9.9, &gravity) != 0) return 2;
        } else if (strcmp(a, "--ref") == 0 && has) {
            if (parse_num(a, argv[++i], 1e-3, 1e6, &ref) != 0) return 2;
        } else if (strcmp(a, "--field") == 0 && has) {
            if (parse_num(a, argv[++i], 1.0, 1000.0, &field) != 0) return 2;
        } else if (strcmp(a, "--json") == 0) {
            json = true;
        } else if (a[0] == '-' && a[1] != '\0') {
            fprintf(stderr, "ibb-sim: calibrate: unknown option or missing value '%s'\n", a);
            return 2;
        } else if (log_path == NULL) {
            log_path = a;
        } else {
            fprintf(stderr, "ibb-sim: calibrate: unexpected argument '%s'\n", a);
            return 2;
        }
    }
    if (poses != NULL) {
        if (log_path != NULL || (gravity > 0.0) == (ref > 0.0)) {
            fprintf(stderr, "ibb-sim: calibrate: --poses needs one of --gravity G / --ref R, and no LOG\n");
            return 2;
        }
        return run_poses(poses, gravity > 0.0 ? gravity : ref, gravity > 0.0 ? "m/s^2" : "", json);
    }
    if (log_path == NULL) {
        fprintf(stderr, "ibb-sim: calibrate: needs LOG or --poses FILE (ibb-sim --help)\n");
        return 2;
    }
    cfg.lat_rad = lat * D2R;
    cfg.h_m = h;
    cfg.mag_field_ut = (float)field;
    cal_ctx_t c;
    int lrc = read_log(log_path, &s, &cfg, &c);
    if (lrc != 0) {
        return lrc;
    }
    static ibb_triad_cal_t accel_first;
    /* the gyro's scale/misalignment the console's way (`cal gyro` after `cal accel`): the first
     * pass's accelerometer calibration in use in a second pass, whose rotation fit is accumulated
     * turn by turn */
    static calib_session_result_t first;
    if (calib_session_solve(&s, &first) == IBB_OK) {
        accel_first = first.accel.cal;
        cfg.accel_cal = &accel_first;
        lrc = read_log(log_path, &s, &cfg, &c);
        if (lrc != 0) {
            return lrc;
        }
    }
    static calib_session_result_t res;
    struct timespec t0, t1;
    clock_gettime(CLOCK_MONOTONIC, &t0);
    const int rc = calib_session_solve(&s, &res);
    clock_gettime(CLOCK_MONOTONIC, &t1);
    const double solve_us = (double)(t1.tv_sec - t0.tv_sec) * 1e6 + (double)(t1.tv_nsec - t0.tv_nsec) * 1e-3;
    calib_progress_t p;
    calib_session_progress(&s, &p);
    int missing[CALIB_N_CANONICAL];
    const int nm = calib_session_missing(&s, missing, CALIB_N_CANONICAL);
    if (json) {
        printf("{\n  \"ok\": %s,\n  \"log\": ", rc == 0 ? "true" : "false");
        print_json_string(log_path);
        printf(",\n  \"imu_records\": %u, \"skipped\": %u,\n", (unsigned)c.imu, (unsigned)c.skipped);
        printf("  \"solve_host_us\": %.1f,\n", solve_us); /* calib_session_solve on this machine (a proxy) */
        printf("  \"gravity_mps2\": %.17g,\n  \"threshold_mps2sq\": %.6g,\n  \"poses\": %d,\n", res.gravity,
               (double)p.threshold, p.poses);
        printf("  \"orientations\": [");
        for (int k = 0; k < p.poses; k++) {
            calib_pose_t q;
            (void)calib_session_pose(&s, k, &q);
            printf("%s{\"name\": \"%s\", \"samples\": %u, \"acc\": [%.9g, %.9g, %.9g]", k ? ",\n    " : "\n    ",
                   q.canonical >= 0 ? calib_canonical_name(q.canonical) : "other", (unsigned)q.samples, (double)q.acc[0],
                   (double)q.acc[1], (double)q.acc[2]);
            if (q.has_mag) {
                printf(", \"mag\": [%.9g, %.9g, %.9g]", (double)q.mag[0], (double)q.mag[1], (double)q.mag[2]);
            }
            putchar('}');
        }
        printf("],\n  \"missing\": [");
        for (int k = 0; k < nm; k++) {
            printf("%s\"%s\"", k ? ", " : "", calib_canonical_name(missing[k]));
        }
        printf("],\n");
        print_undetermined_json("undetermined", res.accel.obs.undetermined);
        print_params_json("accel", &res.accel);
        printf("  \"mag_ok\": %s, \"mag_poses\": %d, \"mag_field_given\": %s,\n", res.mag_rc == 0 ? "true" : "false",
               res.mag.n, field > 0.0 ? "true" : "false");
        print_undetermined_json("mag_undetermined", res.mag.obs.undetermined);
        print_params_json("mag", &res.mag);
        printf("  \"gyro_bias_rads\": [%.9g, %.9g, %.9g],\n  \"gyro_bias_sigma_rads\": [%.3g, %.3g, %.3g],\n",
               (double)res.gyro.b[0], (double)res.gyro.b[1], (double)res.gyro.b[2], (double)res.gyro_bias_sigma[0],
               (double)res.gyro_bias_sigma[1], (double)res.gyro_bias_sigma[2]);
        const gyro_fit_t *gr = &res.gyro_rot;
        printf("  \"gyro_rot\": {\"ok\": %s, \"segments\": %d, \"sf\": [%.9g, %.9g, %.9g], \"m\": [%.9g, %.9g, %.9g],\n"
               "    \"sigma\": [%.3g, %.3g, %.3g, %.3g, %.3g, %.3g], \"rms_before_rad\": %.6g, \"rms_after_rad\": %.6g}\n}\n",
               gr->ok ? "true" : "false", gr->segments, 1.0 + gr->p[0], 1.0 + gr->p[1], 1.0 + gr->p[2], gr->p[3], gr->p[4],
               gr->p[5], gr->sigma[0], gr->sigma[1], gr->sigma[2], gr->sigma[3], gr->sigma[4], gr->sigma[5], gr->rms_before,
               gr->rms_after);
    } else {
        printf("%s: %u IMU records, %d static orientations (%d of the 26 canonical ones), g = %.6f m/s^2\n",
               log_path, (unsigned)c.imu, p.poses, p.canonical_captured, res.gravity);
        if (rc == 0) {
            print_params_text("accelerometer", "m/s^2", &res.accel);
            printf("gyroscope bias: %+.6f %+.6f %+.6f rad/s (+- %.1g %.1g %.1g)\n", (double)res.gyro.b[0],
                   (double)res.gyro.b[1], (double)res.gyro.b[2], (double)res.gyro_bias_sigma[0],
                   (double)res.gyro_bias_sigma[1], (double)res.gyro_bias_sigma[2]);
            const gyro_fit_t *gr = &res.gyro_rot;
            if (gr->ok) {
                printf("gyroscope from %d rotations: SF %.5f %.5f %.5f (+- %.1g %.1g %.1g), M %+.5f %+.5f %+.5f rad "
                       "(+- %.1g %.1g %.1g); direction error RMS %.2f -> %.2f mrad\n",
                       gr->segments, 1.0 + gr->p[0], 1.0 + gr->p[1], 1.0 + gr->p[2], gr->sigma[0], gr->sigma[1],
                       gr->sigma[2], gr->p[3], gr->p[4], gr->p[5], gr->sigma[3], gr->sigma[4], gr->sigma[5],
                       gr->rms_before * 1e3, gr->rms_after * 1e3);
            } else {
                printf("gyroscope scale/misalignment: not determined by the %d rotations (kept 1 and 0)\n",
                       gr->segments);
            }
            if (res.mag_rc == 0) {
                print_params_text(field > 0.0 ? "magnetometer" : "magnetometer (field magnitude from the data)", "uT",
                                  &res.mag);
            } else {
                printf("magnetometer: not calibrated (%s)\n",
                       res.mag_rc == IBB_ENOENT ? "no samples"
                                                : (res.mag_rc == IBB_EAGAIN ? "too few orientations" : "not determined"));
            }
        } else {
            printf("not solvable: %s\n", rc == IBB_EAGAIN ? "too few orientations" : "parameters undetermined");
            if (res.accel.obs.undetermined) {
                printf("  undetermined:");
                for (int j = 0; j < CALIB_NPAR; j++) {
                    if (res.accel.obs.undetermined & (1u << j)) printf(" %s", calib_param_name(j));
                }
                printf("\n");
            }
        }
        if (nm > 0) {
            printf("missing orientations (most useful first):");
            for (int k = 0; k < nm; k++) {
                printf(" %s", calib_canonical_name(missing[k]));
            }
            printf("\n");
        }
    }
    return rc == 0 ? 0 : 1;
}
