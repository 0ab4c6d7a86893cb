/*
 * ibb-sim wavelet: the firmware's lifting wavelet code (firmware/dsp) on numbers read from stdin
 * (one per line; blank lines and '#' comments skipped), for comparison with PyWavelets.
 *
 *   ibb-sim wavelet --wavelet NAME --levels L                  coefficients, one line per band in
 *                                                             pywt.wavedec order: cA_L, cD_L, ..., cD_1
 *   ibb-sim wavelet --wavelet NAME --levels L --denoise hard|soft [--sigma S]
 *                                                             the de-noised signal, one number per line
 *   ibb-sim wavelet --wavelet NAME --levels L --denoise M --stream WINDOW [--delay D] [--sigma S]
 *                                                             the streaming de-noiser's output per input
 *   ibb-sim wavelet --wavelet NAME --levels L --inverse      inverse transform of coefficients given in
 *                                                             pywt order (one per line, cA_L first)
 * The input length must be a multiple of 2^L (pywt 'periodization' with even lengths at every level).
 */
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "commands.h"
#include "dsp/denoise.h"
#include "dsp/wavelet.h"
#include "dsp/wl_stream.h"
#include "hal/err.h"

#define WL_CMD_MAX (1u << 20)

static float g_x[WL_CMD_MAX], g_tmp[WL_CMD_MAX];

static int read_numbers(size_t *n_out)
{
    char line[256];
    size_t n = 0;
    unsigned long ln = 0;
    while (fgets(line, sizeof(line), stdin) != NULL) {
        ln++;
        char *p = line;
        while (*p == ' ' || *p == '\t') {
            p++;
        }
        if (*p == '\0' || *p == '\n' || *p == '\r' || *p == '#') {
            continue;
        }
        char *end;
        errno = 0;
        const double v = strtod(p, &end);
        while (*end == ' ' || *end == '\t' || *end == '\r' || *end == '\n') {
            end++;
        }
        if (end == p || *end != '\0' || errno == ERANGE || !isfinite(v) || fabs(v) > 3.0e38) {
            fprintf(stderr, "ibb-sim: wavelet: stdin:%lu: expected one finite number\n", ln);
            return -1;
        }
        if (n >= WL_CMD_MAX) {
            fprintf(stderr, "ibb-sim: wavelet: stdin:%lu: more than %u numbers\n", ln, WL_CMD_MAX);
            return -1;
        }
        g_x[n++] = (float)v;
    }
    *n_out = n;
    return 0;
}

int cmd_wavelet(int argc, char **argv)
{
    const char *wname = NULL, *dmode = NULL;
    long levels = 0, window = 0, delay = -1;
    double sigma = 0.0;
    int inverse = 0;
    for (int i = 0; i < argc; i++) {
        const char *a = argv[i];
        const int has = i + 1 < argc;
        char *end;
        if (strcmp(a, "--wavelet") == 0 && has) {
            wname = argv[++i];
        } else if (strcmp(a, "--levels") == 0 && has) {
            levels = strtol(argv[++i], &end, 10);
            if (*end != '\0' || levels < 1 || levels > WL_MAX_LEVELS) {
                fprintf(stderr, "ibb-sim: wavelet: --levels: expected 1..%d, got '%s'\n", WL_MAX_LEVELS, argv[i]);
                return 2;
            }
        } else if (strcmp(a, "--denoise") == 0 && has) {
            dmode = argv[++i];
        } else if (strcmp(a, "--stream") == 0 && has) {
            window = strtol(argv[++i], &end, 10);
            if (*end != '\0' || window < 2 || window > WLS_MAX_WINDOW) {
                fprintf(stderr, "ibb-sim: wavelet: --stream: expected a window of 2..%d samples, got '%s'\n",
                        WLS_MAX_WINDOW, argv[i]);
                return 2;
            }
        } else if (strcmp(a, "--delay") == 0 && has) {
            delay = strtol(argv[++i], &end, 10);
            if (*end != '\0' || delay < 0) {
                fprintf(stderr, "ibb-sim: wavelet: --delay: expected a sample count, got '%s'\n", argv[i]);
                return 2;
            }
        } else if (strcmp(a, "--sigma") == 0 && has) {
            sigma = strtod(argv[++i], &end);
            if (*end != '\0' || !(sigma > 0.0) || !isfinite(sigma)) {
                fprintf(stderr, "ibb-sim: wavelet: --sigma: expected a positive number, got '%s'\n", argv[i]);
                return 2;
            }
        } else if (strcmp(a, "--inverse") == 0) {
            inverse = 1;
        } else {
            fprintf(stderr, "ibb-sim: wavelet: unknown option or missing value '%s'\n", a);
            return 2;
        }
    }
    wl_kind_t w;
    if (wname == NULL || levels == 0) {
        fprintf(stderr, "ibb-sim: wavelet: needs --wavelet NAME and --levels L (ibb-sim --help)\n");
        return 2;
    }
    if (wl_from_name(wname, &w) != IBB_OK) {
        fprintf(stderr, "ibb-sim: wavelet: unknown wavelet '%s' (haar, db2, db4, bior2.2)\n", wname);
        return 2;
    }
    wl_thresh_t mode = WL_THRESH_HARD;
    if (dmode != NULL && wl_thresh_from_name(dmode, &mode) != IBB_OK) {
        fprintf(stderr, "ibb-sim: wavelet: --denoise: expected hard or soft, got '%s'\n", dmode);
        return 2;
    }
    if ((window > 0 || delay >= 0 || sigma > 0.0) && dmode == NULL) {
        fprintf(stderr, "ibb-sim: wavelet: --stream, --delay and --sigma need --denoise hard|soft\n");
        return 2;
    }
    if (inverse && dmode != NULL) {
        fprintf(stderr, "ibb-sim: wavelet: --inverse takes no --denoise\n");
        return 2;
    }
    size_t n = 0;
    if (read_numbers(&n) != 0) {
        return 2;
    }
    if (window > 0) {
        static wls_t s;
        wls_config_t c;
        wls_default_config(&c);
        c.wavelet = w;
        c.window = (uint16_t)window;
        c.levels = (uint8_t)levels;
        c.mode = mode;
        c.delay = (uint16_t)(delay >= 0 ? delay : window / 2);
        c.sigma = (float)sigma;
        if (wls_init(&s, &c) != IBB_OK) {
            fprintf(stderr, "ibb-sim: wavelet: --stream %ld: needs a power-of-two window >= 2^levels and a delay "
                    "below it\n", window);
            return 2;
        }
        for (size_t i = 0; i < n; i++) {
            float y;
            (void)wls_push(&s, g_x[i], &y);
            printf("%.9g\n", (double)y);
        }
        return 0;
    }
    if (wl_check(n, (int)levels) != IBB_OK) {
        fprintf(stderr, "ibb-sim: wavelet: %zu numbers: the length must be a positive multiple of 2^%ld = %lu\n", n,
                levels, 1ul << levels);
        return 2;
    }
    if (inverse) {
        memcpy(g_tmp, g_x, n * sizeof(float));
        wl_unpack(g_tmp, n, (int)levels, g_x);
        (void)wl_inverse(w, g_x, n, (int)levels);
        for (size_t i = 0; i < n; i++) {
            printf("%.9g\n", (double)g_x[i]);
        }
        return 0;
    }
    if (dmode != NULL) {
        float sg = 0.0f, thr = 0.0f;
        (void)wl_denoise(w, g_x, n, (int)levels, mode, (float)sigma, g_tmp, &sg, &thr);
        fprintf(stderr, "ibb-sim: wavelet: %s %ld levels, %s: sigma %.6g, threshold %.6g\n", wl_name(w), levels, dmode,
                (double)sg, (double)thr);
        for (size_t i = 0; i < n; i++) {
            printf("%.9g\n", (double)g_x[i]);
        }
        return 0;
    }
    (void)wl_forward(w, g_x, n, (int)levels);
    for (int b = 0; b <= levels; b++) {
        size_t first, stride, count;
        wl_band(n, (int)levels, b, &first, &stride, &count);
        for (size_t i = 0; i < count; i++) {
            printf(i ? " %.9g" : "%.9g", (double)g_x[first + i * stride]);
        }
        printf("\n");
    }
    return 0;
}
