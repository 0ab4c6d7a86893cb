/*
 * One console output line and its formatter (console_text.c). Shared by the console and the
 * STM32F303 board's own lines (hal/stm32f303/main.c: boot, navigation, event, diagnostic and status
 * lines), so that the image carries one formatter.
 */
#ifndef IBB_CONSOLE_LINE_H
#define IBB_CONSOLE_LINE_H

#include <stdarg.h>
#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "console/console.h"

#ifdef __cplusplus
extern "C" {
#endif

/* One output line being built; text beyond CONSOLE_OUT_LINE - 2 is cut (the line ends in "~"). */
typedef struct con_line {
    char buf[CONSOLE_OUT_LINE];
    uint16_t n;
    bool cut;
} con_line_t;

void cl_init(con_line_t *l);
void cl_str(con_line_t *l, const char *s);
void cl_strn(con_line_t *l, const char *s, size_t n);
void cl_char(con_line_t *l, char ch);
void cl_u32(con_line_t *l, uint32_t v);
void cl_u64(con_line_t *l, uint64_t v);
void cl_i32(con_line_t *l, int32_t v);
void cl_fix(con_line_t *l, float v, unsigned decimals);
void cl_hex(con_line_t *l, const uint8_t *b, size_t n);
void cl_pad(con_line_t *l, uint16_t col); /* spaces up to column col */
/* Formatted text, in place of chains of the calls above (one call and one string per line is
 * what keeps the console small): %s string, %u unsigned, %0 .. %6 the float
 * *pointed to* with that many decimals (a pointer: no promotion to double), %#0 .. %#6 the same
 * with "n/a" for NaN (a statistic not available), %x an unsigned as 0x and 8 hex digits, %T the
 * uint64_t pointed to as microseconds printed as seconds.milliseconds, %L the double pointed to as
 * degrees with 7 decimals (0 outside +-180; the navigator's double latitude/longitude), %% a '%'.
 * Any other character after % is printed as it is and takes no argument (there is no %d or %c:
 * no line needs them). */
void cl_fmt(con_line_t *l, const char *fmt, ...);
void cl_vfmt(con_line_t *l, const char *fmt, va_list ap);

#ifdef __cplusplus
}
#endif

#endif
