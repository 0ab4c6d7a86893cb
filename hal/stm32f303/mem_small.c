/*
 * memcpy and memset for the STM32F303 image in a few bytes (newlib-nano's ARMv7-M versions are
 * unrolled speed code, 308 + 162 B of flash): whole 32-bit words while both pointers are word
 * aligned, bytes otherwise and for the tail. The epoch copies and clears only small structures
 * (a few hundred bytes per epoch; QEMU counted 262 libc instructions per epoch with newlib's), so
 * speed is not at stake here. Compiled everywhere as ibb_*_small (tests/unit/stm32_mem_small_test.cpp
 * checks them against the C library over every alignment and length up to 64); in the STM32 image
 * they are also memcpy and memset (-fno-tree-loop-distribute-patterns: gcc must not turn the loops
 * back into calls of themselves).
 */
#include <stddef.h>
#include <stdint.h>

typedef uint32_t __attribute__((may_alias)) ibb_word_t;

void *ibb_memcpy_small(void *dst, const void *src, size_t n);
void *ibb_memset_small(void *dst, int c, size_t n);

void *ibb_memcpy_small(void *dst, const void *src, size_t n)
{
    unsigned char *d = (unsigned char *)dst;
    const unsigned char *s = (const unsigned char *)src;
    if ((((uintptr_t)d ^ (uintptr_t)s) & 3u) == 0u) {
        for (; n != 0u && ((uintptr_t)d & 3u) != 0u; n--) {
            *d++ = *s++;
        }
        for (; n >= 4u; n -= 4u, d += 4, s += 4) {
            *(ibb_word_t *)(void *)d = *(const ibb_word_t *)(const void *)s;
        }
    }
    for (; n != 0u; n--) {
        *d++ = *s++;
    }
    return dst;
}

void *ibb_memset_small(void *dst, int c, size_t n)
{
    unsigned char *d = (unsigned char *)dst;
    const unsigned char b = (unsigned char)c;
    for (; n != 0u && ((uintptr_t)d & 3u) != 0u; n--) {
        *d++ = b;
    }
    const uint32_t w = b * 0x01010101u;
    for (; n >= 4u; n -= 4u, d += 4) {
        *(ibb_word_t *)(void *)d = w;
    }
    for (; n != 0u; n--) {
        *d++ = b;
    }
    return dst;
}

#ifdef IBB_MEM_SMALL_IS_LIBC
void *memcpy(void *dst, const void *src, size_t n) __attribute__((alias("ibb_memcpy_small")));
void *memset(void *dst, int c, size_t n) __attribute__((alias("ibb_memset_small")));
#endif
