#include "fmt.h"

#include <math.h>
#include <stdarg.h>

/* Keep two bytes for CR LF and one for the truncation mark. */
#define FMT_BODY_MAX (FMT_LINE_MAX - 3u)

void fmt_init(fmt_line_t *l)
{
    l->n = 0;
    l->truncated = false;
}

void fmt_char(fmt_line_t *l, char c)
{
    if (l->n < FMT_BODY_MAX) {
        l->buf[l->n++] = c;
    } else {
        l->truncated = true;
    }
}

void fmt_str(fmt_line_t *l, const char *s)
{
    while (s != NULL && *s != '\0') {
        fmt_char(l, *s++);
    }
}

void fmt_u32(fmt_line_t *l, uint32_t v)
{
    char tmp[10];
    unsigned n = 0;
    do {
        tmp[n++] = (char)('0' + v % 10u);
        v /= 10u;
    } while (v != 0u);
    while (n > 0u) {
        fmt_char(l, tmp[--n]);
    }
}

void fmt_i32(fmt_line_t *l, int32_t v)
{
    if (v < 0) {
        fmt_char(l, '-');
        fmt_u32(l, (uint32_t)0 - (uint32_t)v); /* also right for INT32_MIN */
    } else {
        fmt_u32(l, (uint32_t)v);
    }
}

void fmt_hex(fmt_line_t *l, uint32_t v, unsigned digits)
{
    if (digits < 1u || digits > 8u) {
        digits = 8u;
    }
    fmt_str(l, "0x");
    for (unsigned i = digits; i > 0u; i--) {
        const uint32_t d = (v >> (4u * (i - 1u))) & 0xFu;
        fmt_char(l, (char)(d < 10u ? '0' + d : 'a' + (d - 10u)));
    }
}

void fmt_scaled(fmt_line_t *l, int32_t v, unsigned scale)
{
    static const uint32_t k_pow10[10] = {1u, 10u, 100u, 1000u, 10000u, 100000u, 1000000u,
                                         10000000u, 100000000u, 1000000000u};
    if (scale > 9u) {
        scale = 9u;
    }
    uint32_t mag = v < 0 ? (uint32_t)0 - (uint32_t)v : (uint32_t)v;
    if (v < 0) {
        fmt_char(l, '-');
    }
    const uint32_t p = k_pow10[scale];
    fmt_u32(l, mag / p);
    if (scale > 0u) {
        fmt_char(l, '.');
        uint32_t frac = mag % p;
        for (unsigned i = scale; i > 0u; i--) {
            const uint32_t d = frac / k_pow10[i - 1u];
            fmt_char(l, (char)('0' + d));
            frac -= d * k_pow10[i - 1u];
        }
    }
}

void fmt_fix(fmt_line_t *l, float v, unsigned decimals)
{
    static const float k_scale[7] = {1.0f, 10.0f, 100.0f, 1000.0f, 10000.0f, 100000.0f, 1000000.0f};
    if (decimals > 6u) {
        decimals = 6u;
    }
    if (isnan(v)) {
        fmt_str(l, "nan");
        return;
    }
    const float s = v * k_scale[decimals];
    if (!(s < 2.0e9f && s > -2.0e9f)) {
        fmt_str(l, "ovf");
        return;
    }
    const int32_t q = (int32_t)(s < 0.0f ? s - 0.5f : s + 0.5f);
    fmt_scaled(l, q, decimals);
}

/* seconds.milliseconds; 32 bits of seconds last 136 years */
static void fmt_time(fmt_line_t *l, uint64_t t_us)
{
    fmt_u32(l, (uint32_t)(t_us / 1000000u));
    fmt_char(l, '.');
    const uint32_t ms = (uint32_t)((t_us / 1000u) % 1000u);
    fmt_char(l, (char)('0' + ms / 100u));
    fmt_char(l, (char)('0' + (ms / 10u) % 10u));
    fmt_char(l, (char)('0' + ms % 10u));
}

/* Degrees to 1e-7 degrees. double: the navigator hands out double latitude/longitude (float has
 * ~1 m steps there); this runs once a second, the soft-float cost does not matter. */
static int32_t deg_e7(double deg)
{
    if (!(deg >= -180.0 && deg <= 180.0)) {
        return 0;
    }
    const double s = deg * 1e7;
    return (int32_t)(s < 0.0 ? s - 0.5 : s + 0.5);
}

void fmt_f(fmt_line_t *l, const char *f, ...)
{
    va_list ap;
    va_start(ap, f);
    for (; *f != '\0'; f++) {
        if (*f != '%') {
            fmt_char(l, *f);
            continue;
        }
        const char k = *++f;
        if (k >= '0' && k <= '6') {
            fmt_fix(l, *va_arg(ap, const float *), (unsigned)(k - '0'));
        } else if (k == 's') {
            fmt_str(l, va_arg(ap, const char *));
        } else if (k == 'u') {
            fmt_u32(l, va_arg(ap, uint32_t));
        } else if (k == 'x') {
            fmt_hex(l, va_arg(ap, uint32_t), 8u);
        } else if (k == 'L') {
            fmt_scaled(l, deg_e7(*va_arg(ap, const double *)), 7u);
        } else if (k == 'T') {
            fmt_time(l, *va_arg(ap, const uint64_t *));
        } else if (k == '\0') {
            break;
        } else {
            fmt_char(l, k);
        }
    }
    va_end(ap);
}

void fmt_end(fmt_line_t *l)
{
    if (l->truncated) {
        l->buf[l->n++] = '~';
    }
    l->buf[l->n++] = '\r';
    l->buf[l->n++] = '\n';
}
