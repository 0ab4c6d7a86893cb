/*
 * Text in and out for the console, without printf/strtod: newlib's versions of those reach malloc
 * (dtoa's Balloc), and the firmware links no heap.
 */
#include <math.h>
#include <string.h>

#include "console/console_int.h"
#include "hal/err.h"

/* ---- output lines ---- */

__attribute__((noinline)) void cl_init(con_line_t *l)
{
    l->n = 0;
    l->cut = false;
    l->buf[0] = '\0';
}

void cl_char(con_line_t *l, char ch)
{
    if (l->n + 2u >= CONSOLE_OUT_LINE) { /* room for "~" and the terminator */
        if (!l->cut) {
            l->buf[l->n++] = '~';
            l->cut = true;
        }
        l->buf[l->n] = '\0';
        return;
    }
    l->buf[l->n++] = ch;
    l->buf[l->n] = '\0';
}

void cl_strn(con_line_t *l, const char *s, size_t n)
{
    for (size_t i = 0; i < n && s[i] != '\0'; i++) {
        cl_char(l, s[i]);
    }
}

void cl_str(con_line_t *l, const char *s)
{
    if (s == NULL) {
        s = "(null)";
    }
    while (*s != '\0') {
        cl_char(l, *s++);
    }
}

void cl_u64(con_line_t *l, uint64_t v)
{
    char tmp[21];
    unsigned n = 0;
    do {
        tmp[n++] = (char)('0' + (unsigned)(v % 10u));
        v /= 10u;
    } while (v != 0u);
    while (n > 0u) {
        cl_char(l, tmp[--n]);
    }
}

void cl_u32(con_line_t *l, uint32_t v)
{
    cl_u64(l, v);
}

void cl_i32(con_line_t *l, int32_t v)
{
    if (v < 0) {
        cl_char(l, '-');
        cl_u64(l, (uint64_t)(-(int64_t)v));
    } else {
        cl_u64(l, (uint64_t)v);
    }
}

void cl_fix(con_line_t *l, float v, unsigned decimals)
{
    char tmp[40];
    const size_t n = console_format_fix(tmp, sizeof(tmp), v, decimals);
    cl_strn(l, tmp, n);
}

static const char k_hex_digits[] = "0123456789abcdef";

/* v's decimal digits for the place values p, p / 10, .., 1 (leading zeros kept) */
__attribute__((noinline)) static void cl_digits(con_line_t *l, uint32_t v, uint32_t p)
{
    for (; p != 0u; p /= 10u) {
        cl_char(l, (char)('0' + v / p % 10u));
    }
}

void cl_vfmt(con_line_t *l, const char *f, va_list ap)
{
    for (; *f != '\0'; f++) {
        if (*f != '%') {
            cl_char(l, *f);
            continue;
        }
        char k = *++f;
        const bool opt = k == '#';
        if (opt) {
            k = *++f;
        }
        if (k >= '0' && k <= '6') {
            const float v = *va_arg(ap, const float *);
            if (opt && isnan(v)) {
                cl_str(l, "n/a");
            } else {
                cl_fix(l, v, (unsigned)(k - '0'));
            }
        } else if (k == 's') {
            cl_str(l, va_arg(ap, const char *));
        } else if (k == 'u') {
            cl_u32(l, va_arg(ap, unsigned));
        } else if (k == 'x') {
            const uint32_t v = va_arg(ap, unsigned);
            cl_str(l, "0x");
            for (int sh = 28; sh >= 0; sh -= 4) {
                cl_char(l, k_hex_digits[(v >> sh) & 15u]);
            }
        } else if (k == 'T') {
            const uint64_t t_us = *va_arg(ap, const uint64_t *);
            cl_u32(l, (uint32_t)(t_us / 1000000u)); /* 32 bits of seconds last 136 years */
            cl_char(l, '.');
            cl_digits(l, (uint32_t)(t_us % 1000000u) / 1000u, 100u);
        } else if (k == 'L') {
            /* to 1e-7 degrees, rounded half away from zero (this runs about once a second): the
             * magnitude (the sign bit cleared) and the sign apart, 0 outside +-180 and for NaN */
            uint64_t bits;
            memcpy(&bits, va_arg(ap, const double *), sizeof(bits));
            const bool neg = (bits >> 63) != 0u;
            bits &= ~(1ull << 63);
            double a;
            memcpy(&a, &bits, sizeof(a));
            const uint32_t m = a <= 180.0 ? (uint32_t)(a * 1e7 + 0.5) : 0u;
            cl_str(l, neg && m != 0u ? "-" : "");
            cl_u32(l, m / 10000000u);
            cl_char(l, '.');
            cl_digits(l, m % 10000000u, 1000000u);
        } else if (k == '\0') {
            return;
        } else {
            cl_char(l, k);
        }
    }
}

void cl_fmt(con_line_t *l, const char *f, ...)
{
    va_list ap;
    va_start(ap, f);
    cl_vfmt(l, f, ap);
    va_end(ap);
}

void cl_hex(con_line_t *l, const uint8_t *b, size_t n)
{
    for (size_t i = 0; i < n; i++) {
        cl_char(l, k_hex_digits[b[i] >> 4]);
        cl_char(l, k_hex_digits[b[i] & 15u]);
    }
}

__attribute__((noinline)) void cl_pad(con_line_t *l, uint16_t col)
{
    while (l->n < col && !l->cut) {
        cl_char(l, ' ');
    }
}

size_t console_format_fix(char *buf, size_t cap, float v, unsigned decimals)
{
    static const float k_scale[7] = {1.0f, 10.0f, 100.0f, 1000.0f, 10000.0f, 100000.0f, 1000000.0f};
    char tmp[32];
    char *p = tmp + sizeof(tmp); /* written backwards */
    if (cap == 0u) {
        return 0;
    }
    if (decimals > 6u) {
        decimals = 6u;
    }
    const bool neg = v < 0.0f; /* false for NaN */
    const float a = (neg ? -v : v) * k_scale[decimals] + 0.5f;
    bool nonzero = true;
    if (isnan(v) || isinf(v) || a >= 1.8e19f) {
        const char *w = isnan(v) ? "nan" : (isinf(v) ? "inf" : "big");
        p -= 3;
        memcpy(p, w, 3);
    } else {
        /* "-0.00" for tiny negatives would read oddly: the sign only when a digit is non-zero */
        nonzero = false;
        uint64_t r = (uint64_t)a;
        unsigned d = 0;
        do {
            if (d == decimals && decimals > 0u) {
                *--p = '.';
            }
            const char ch = (char)('0' + (unsigned)(r % 10u));
            nonzero = nonzero || ch != '0';
            *--p = ch;
            r /= 10u;
            d++;
        } while (r != 0u || d <= decimals);
    }
    if (neg && nonzero) {
        *--p = '-';
    }
    size_t n = (size_t)(tmp + sizeof(tmp) - p);
    if (n >= cap) {
        n = cap - 1u;
    }
    memcpy(buf, p, n);
    buf[n] = '\0';
    return n;
}

/* ---- parsing ---- */

int console_tokenize(char *line, char **argv, int max)
{
    int argc = 0;
    char *p = line;
    for (;;) {
        while (*p == ' ' || *p == '\t') {
            p++;
        }
        if (*p == '\0') {
            return argc;
        }
        if (argc >= max) {
            return IBB_ERANGE;
        }
        argv[argc++] = p;
        while (*p != '\0' && *p != ' ' && *p != '\t') {
            p++;
        }
        if (*p != '\0') {
            *p++ = '\0';
        }
    }
}

static bool is_digit(char ch)
{
    return ch >= '0' && ch <= '9';
}

int console_parse_u32(const char *s, uint32_t *out)
{
    if (s == NULL || !is_digit(*s)) {
        return IBB_EINVAL;
    }
    uint64_t v = 0;
    for (; *s != '\0'; s++) {
        if (!is_digit(*s)) {
            return IBB_EINVAL;
        }
        v = v * 10u + (uint64_t)(*s - '0');
        if (v > 0xFFFFFFFFu) {
            return IBB_ERANGE;
        }
    }
    *out = (uint32_t)v;
    return IBB_OK;
}

int console_parse_float(const char *s, float *out)
{
    if (s == NULL) {
        return IBB_EINVAL;
    }
    bool neg = false;
    if (*s == '+' || *s == '-') {
        neg = *s == '-';
        s++;
    }
    uint64_t mant = 0;
    int exp10 = 0;
    unsigned digits = 0, sig = 0;
    while (is_digit(*s)) {
        if (sig < 18u) {
            mant = mant * 10u + (uint64_t)(*s - '0');
            if (mant != 0u) {
                sig++;
            }
        } else {
            exp10++; /* digits beyond 18 significant ones only scale */
        }
        digits++;
        s++;
    }
    if (*s == '.') {
        s++;
        while (is_digit(*s)) {
            if (sig < 18u) {
                mant = mant * 10u + (uint64_t)(*s - '0');
                if (mant != 0u) {
                    sig++;
                }
                exp10--;
            }
            digits++;
            s++;
        }
    }
    if (digits == 0u) {
        return IBB_EINVAL;
    }
    if (*s == 'e' || *s == 'E') {
        s++;
        bool eneg = false;
        if (*s == '+' || *s == '-') {
            eneg = *s == '-';
            s++;
        }
        if (!is_digit(*s)) {
            return IBB_EINVAL;
        }
        int e = 0;
        while (is_digit(*s)) {
            if (e < 1000) {
                e = e * 10 + (*s - '0');
            }
            s++;
        }
        exp10 += eneg ? -e : e;
    }
    if (*s != '\0') {
        return IBB_EINVAL;
    }
    /* double: the decimal-to-binary step needs more than float's 24 bits so that the final
     * rounding to float is the only one that matters (the console's parameters are typed once). */
    double v = (double)mant;
    if (mant != 0u) {
        if (exp10 > 60) {
            return IBB_ERANGE;
        }
        while (exp10 > 0) {
            v *= 10.0;
            exp10--;
        }
        while (exp10 < 0 && v != 0.0) {
            v /= 10.0;
            exp10++;
        }
    }
    if (v > 3.4028234663852886e38) {
        return IBB_ERANGE;
    }
    *out = (float)(neg ? -v : v);
    return IBB_OK;
}

static int hex_val(char ch)
{
    if (ch >= '0' && ch <= '9') {
        return ch - '0';
    }
    if (ch >= 'a' && ch <= 'f') {
        return ch - 'a' + 10;
    }
    if (ch >= 'A' && ch <= 'F') {
        return ch - 'A' + 10;
    }
    return -1;
}

int console_parse_hex(const char *s, uint8_t *out, size_t n)
{
    if (s == NULL || strlen(s) != 2u * n) {
        return IBB_EINVAL;
    }
    for (size_t i = 0; i < n; i++) {
        const int hi = hex_val(s[2u * i]);
        const int lo = hex_val(s[2u * i + 1u]);
        if (hi < 0 || lo < 0) {
            return IBB_EINVAL;
        }
        out[i] = (uint8_t)((hi << 4) | lo);
    }
    return IBB_OK;
}
