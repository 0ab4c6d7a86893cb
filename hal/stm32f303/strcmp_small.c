/*
 * A size-optimised strcmp for the STM32F303 image. newlib-nano's strcmp for ARMv7-M is the speed
 * version (732 bytes of unrolled word compares); the firmware compares only short strings (console
 * command names and parameter names, a few per console line), so a byte loop is enough and saves
 * ~700 bytes of flash. Compiled everywhere as ibb_strcmp_small (tests/unit/key_slot_test.cpp checks
 * it against the C library's strcmp); in the STM32 image it is also `strcmp`, which then takes
 * precedence over the archive member of libc.
 */
#include "stm32f303/strcmp_small.h"

int ibb_strcmp_small(const char *a, const char *b)
{
    const unsigned char *p = (const unsigned char *)a, *q = (const unsigned char *)b;
    while (*p != 0u && *p == *q) {
        p++;
        q++;
    }
    return (int)*p - (int)*q;
}

#ifdef IBB_STRCMP_SMALL_IS_STRCMP
int strcmp(const char *a, const char *b) __attribute__((alias("ibb_strcmp_small")));
#endif
