/*
 * Minimal text formatting for the console, in place of the printf family (which pulls
 * newlib's heap in). A line is built in a fixed buffer; anything past its end is cut and the
 * line marked truncated with a trailing '~'.
 */
#ifndef IBB_STM32F303_FMT_H
#define IBB_STM32F303_FMT_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#define FMT_LINE_MAX 192u

typedef struct fmt_line {
    char buf[FMT_LINE_MAX];
    size_t n;
    bool truncated;
} fmt_line_t;

void fmt_init(fmt_line_t *l);
void fmt_str(fmt_line_t *l, const char *s);
void fmt_char(fmt_line_t *l, char c);
void fmt_u32(fmt_line_t *l, uint32_t v);
void fmt_i32(fmt_line_t *l, int32_t v);
void fmt_hex(fmt_line_t *l, uint32_t v, unsigned digits); /* "0x" + digits (1..8) */
/* Fixed point: v rounded to `decimals` (0..6) places. |v| beyond 2e9 / 10^decimals prints
 * as "ovf" (never undefined float-to-int conversion); NaN prints as "nan". */
void fmt_fix(fmt_line_t *l, float v, unsigned decimals);
/* Signed value in units of 10^-scale (e.g. lat_e7 with scale 7). */
void fmt_scaled(fmt_line_t *l, int32_t v, unsigned scale);
/* Formatted text, one call per line instead of a chain of the calls above: %s string (NULL prints
 * nothing), %u uint32_t, %x uint32_t as 0x and 8 hex digits, %0 .. %6 the float *pointed to* with
 * that many decimals (fmt_fix; a pointer: no promotion to double), %L the double pointed to as
 * degrees with 7 decimals (0 outside +-180), %T the uint64_t pointed to as microseconds printed as
 * seconds.milliseconds; any other character after % is printed as it is. */
void fmt_f(fmt_line_t *l, const char *f, ...);
/* Ends the line with CR LF (room for it is always kept). */
void fmt_end(fmt_line_t *l);

#endif
