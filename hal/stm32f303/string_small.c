/*
 * Size-optimised strlen, strchr, strcpy and strncmp for the STM32F303 image, as strcmp_small.c is
 * for strcmp: newlib-nano's ARMv7-M versions are speed versions (strlen 220 B, strchr 208 B,
 * strcpy 188 B, strncmp 132 B); the firmware uses them on short strings outside the epoch (console
 * lines, command names, boot lines), so byte loops do (-650 B of flash). Compiled everywhere as
 * ibb_*_small (tests/unit/stm32_string_small_test.cpp checks them against the C library); in the
 * STM32 image they are also the C library's names, which then take precedence over libc's archive
 * members.
 */
#include <stddef.h>

size_t ibb_strlen_small(const char *s);
char *ibb_strchr_small(const char *s, int c);
char *ibb_strcpy_small(char *dst, const char *src);
int ibb_strncmp_small(const char *a, const char *b, size_t n);

size_t ibb_strlen_small(const char *s)
{
    const char *p = s;
    while (*p != '\0') {
        p++;
    }
    return (size_t)(p - s);
}

/* The first c (converted to char) in s, the terminating NUL included; NULL if none. */
char *ibb_strchr_small(const char *s, int c)
{
    for (;; s++) {
        if (*s == (char)c) {
            return (char *)s;
        }
        if (*s == '\0') {
            return NULL;
        }
    }
}

char *ibb_strcpy_small(char *dst, const char *src)
{
    char *d = dst;
    while ((*d++ = *src++) != '\0') {
    }
    return dst;
}

/* The sign of the first differing byte among the first n, as unsigned char. */
int ibb_strncmp_small(const char *a, const char *b, size_t n)
{
    const unsigned char *p = (const unsigned char *)a, *q = (const unsigned char *)b;
    for (; n != 0u; n--, p++, q++) {
        if (*p != *q || *p == 0u) {
            return (int)*p - (int)*q;
        }
    }
    return 0;
}

#ifdef IBB_STRING_SMALL_IS_LIBC
size_t strlen(const char *s) __attribute__((alias("ibb_strlen_small")));
char *strchr(const char *s, int c) __attribute__((alias("ibb_strchr_small")));
char *strcpy(char *dst, const char *src) __attribute__((alias("ibb_strcpy_small")));
int strncmp(const char *a, const char *b, size_t n) __attribute__((alias("ibb_strncmp_small")));
#endif
