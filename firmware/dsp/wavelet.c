/* Lifting wavelet transforms. See wavelet.h. */
#include "dsp/wavelet.h"

#include <string.h>

#include "hal/err.h"

#define WL_MAX_TAPS 2
#define WL_MAX_STEPS 5

typedef enum { WL_PREDICT, WL_UPDATE } wl_step_kind_t;

typedef struct wl_step {
    wl_step_kind_t kind;
    int n;                      /* taps */
    int off[WL_MAX_TAPS];       /* index offsets into the other channel */
    float c[WL_MAX_TAPS];
} wl_step_t;

typedef struct wl_def {
    const char *name;
    int n_steps;
    wl_step_t steps[WL_MAX_STEPS];
    float k_s, k_d;             /* cA = k_s s, cD = k_d d */
} wl_def_t;

static const wl_def_t k_defs[WL_KIND_COUNT] = {
    [WL_HAAR] = {"haar", 2,
                 {{WL_PREDICT, 1, {0}, {-1.0f}}, {WL_UPDATE, 1, {0}, {0.5f}}},
                 1.41421356237309505f, -0.70710678118654752f},
    [WL_DB2] = {"db2", 3,
                {{WL_PREDICT, 1, {1}, {-0.57735026918962576f}},
                 {WL_UPDATE, 2, {-1, 0}, {0.43301270189221932f, 0.20096189432334202f}},
                 {WL_PREDICT, 1, {0}, {-0.33333333333333333f}}},
                1.1153550716504106f, 0.89657547216805356f},
    [WL_DB4] = {"db4", 5,
                {{WL_PREDICT, 1, {1}, {-0.3222758880002811f}},
                 {WL_UPDATE, 2, {-1, 0}, {-0.3001422585491528f, -1.117123605116217f}},
                 {WL_PREDICT, 2, {1, 2}, {1.6889170665560482f, -0.018808352727750045f}},
                 {WL_UPDATE, 2, {-2, -1}, {-0.18999801515916828f, -0.636428270961927f}},
                 {WL_PREDICT, 2, {0, 1}, {-0.2781627786368868f, 1.5712689797525083f}}},
                -2.4590657088903916f, -0.406658511151063f},
    [WL_BIOR22] = {"bior2.2", 2,
                   {{WL_PREDICT, 2, {0, 1}, {-0.5f, -0.5f}}, {WL_UPDATE, 2, {-1, 0}, {0.25f, 0.25f}}},
                   1.41421356237309505f, -0.70710678118654752f},
};

int wl_from_name(const char *name, wl_kind_t *out)
{
    static const struct {
        const char *name;
        wl_kind_t kind;
    } k_names[] = {{"haar", WL_HAAR}, {"db1", WL_HAAR},       {"db2", WL_DB2},         {"d4", WL_DB2},
                   {"db4", WL_DB4},   {"bior2.2", WL_BIOR22}, {"legall53", WL_BIOR22}, {"5/3", WL_BIOR22}};
    if (name == NULL) {
        return IBB_EINVAL;
    }
    for (size_t i = 0; i < sizeof(k_names) / sizeof(k_names[0]); i++) {
        if (strcmp(name, k_names[i].name) == 0) {
            *out = k_names[i].kind;
            return IBB_OK;
        }
    }
    return IBB_EINVAL;
}

const char *wl_name(wl_kind_t w)
{
    return ((unsigned)w < (unsigned)WL_KIND_COUNT) ? k_defs[w].name : "?";
}

int wl_check(size_t n, int levels)
{
    if (levels < 1 || levels > WL_MAX_LEVELS || n == 0) {
        return IBB_EINVAL;
    }
    const size_t block = (size_t)1 << levels;
    return (n % block == 0) ? IBB_OK : IBB_EINVAL;
}

/* index m + off modulo len, for any offset */
static size_t wrap(size_t m, int off, size_t len)
{
    long v = ((long)m + (long)off) % (long)len;
    if (v < 0) {
        v += (long)len;
    }
    return (size_t)v;
}

/* One lifting step on the channel pair of one level: s[m] = x[2 m h], d[m] = x[(2 m + 1) h]
 * (h = stride), len = channel length. sign +1 forward, -1 inverse. The step reads the other
 * channel only, so it is done in place; the target's own old values are never read. */
static void lift(float *x, size_t h, size_t len, const wl_step_t *st, float sign)
{
    const size_t to = (st->kind == WL_PREDICT) ? h : 0;   /* d is at +h, s at 0 */
    const size_t from = (st->kind == WL_PREDICT) ? 0 : h;
    for (size_t m = 0; m < len; m++) {
        float acc = 0.0f;
        for (int j = 0; j < st->n; j++) {
            acc += st->c[j] * x[2 * h * wrap(m, st->off[j], len) + from];
        }
        x[2 * h * m + to] += sign * acc;
    }
}

static void scale(float *x, size_t h, size_t len, float ks, float kd)
{
    for (size_t m = 0; m < len; m++) {
        x[2 * h * m] *= ks;
        x[2 * h * m + h] *= kd;
    }
}

int wl_forward(wl_kind_t w, float *x, size_t n, int levels)
{
    if (x == NULL || (unsigned)w >= (unsigned)WL_KIND_COUNT || wl_check(n, levels) != IBB_OK) {
        return IBB_EINVAL;
    }
    const wl_def_t *d = &k_defs[w];
    for (int l = 0; l < levels; l++) {
        const size_t h = (size_t)1 << l;
        const size_t len = n >> (l + 1);
        for (int i = 0; i < d->n_steps; i++) {
            lift(x, h, len, &d->steps[i], 1.0f);
        }
        scale(x, h, len, d->k_s, d->k_d);
    }
    return IBB_OK;
}

int wl_inverse(wl_kind_t w, float *x, size_t n, int levels)
{
    if (x == NULL || (unsigned)w >= (unsigned)WL_KIND_COUNT || wl_check(n, levels) != IBB_OK) {
        return IBB_EINVAL;
    }
    const wl_def_t *d = &k_defs[w];
    for (int l = levels - 1; l >= 0; l--) {
        const size_t h = (size_t)1 << l;
        const size_t len = n >> (l + 1);
        scale(x, h, len, 1.0f / d->k_s, 1.0f / d->k_d);
        for (int i = d->n_steps - 1; i >= 0; i--) {
            lift(x, h, len, &d->steps[i], -1.0f);
        }
    }
    return IBB_OK;
}

void wl_band(size_t n, int levels, int band, size_t *first, size_t *stride, size_t *count)
{
    if (band <= 0) { /* cA_L */
        *first = 0;
        *stride = (size_t)1 << levels;
    } else {         /* band b is cD_l with l = L + 1 - b */
        const int l = levels + 1 - band;
        *first = (size_t)1 << (l - 1);
        *stride = (size_t)1 << l;
    }
    *count = n / *stride;
}

void wl_pack(const float *x, size_t n, int levels, float *out)
{
    size_t k = 0;
    for (int b = 0; b <= levels; b++) {
        size_t first, stride, count;
        wl_band(n, levels, b, &first, &stride, &count);
        for (size_t i = 0; i < count; i++) {
            out[k++] = x[first + i * stride];
        }
    }
}

void wl_unpack(const float *in, size_t n, int levels, float *x)
{
    size_t k = 0;
    for (int b = 0; b <= levels; b++) {
        size_t first, stride, count;
        wl_band(n, levels, b, &first, &stride, &count);
        for (size_t i = 0; i < count; i++) {
            x[first + i * stride] = in[k++];
        }
    }
}
