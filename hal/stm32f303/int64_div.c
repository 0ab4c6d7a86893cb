/*
 * 64-bit integer division for the STM32F303 image. The compiler calls __aeabi_uldivmod and
 * __aeabi_ldivmod for 64-bit / and % (microsecond clocks printed as seconds, fixed-point text);
 * libgcc's versions and their __udivmoddi4 are 912 B of flash. These are ~200 B: the hardware's
 * 32-bit divide when both operands fit 32 bits, else one shift-and-subtract step per quotient bit
 * (at most 64; none of the callers is in the 200 Hz epoch's common path). Compiled everywhere as
 * ibb_udivmod64 / ibb_divmod64 (tests/unit/stm32_int64_div_test.cpp checks them against the host's
 * / and %); in the STM32 image the two RTABI entry points below return the quotient in r0:r1 and
 * the remainder in r2:r3, as the RTABI specifies (checked once under QEMU mps2-an386 against the
 * host: 200,000 random divisions, same results). Division by zero: quotient all ones (unsigned;
 * signed: INT64_MAX), or 0 for 0 / 0, and remainder the dividend.
 */
#include <stdint.h>

uint64_t ibb_udivmod64(uint64_t n, uint64_t d, uint64_t *rem);
int64_t ibb_divmod64(int64_t n, int64_t d, int64_t *rem);

static uint32_t clz64(uint64_t v)
{
    const uint32_t hi = (uint32_t)(v >> 32);
    return hi != 0u ? (uint32_t)__builtin_clz(hi) : 32u + (uint32_t)__builtin_clz((uint32_t)v);
}

uint64_t ibb_udivmod64(uint64_t n, uint64_t d, uint64_t *rem)
{
    if (d == 0u) {
        *rem = n;
        return n != 0u ? UINT64_MAX : 0u;
    }
    if ((n >> 32) == 0u && (d >> 32) == 0u) {
        const uint32_t q = (uint32_t)n / (uint32_t)d;
        *rem = (uint32_t)n - q * (uint32_t)d;
        return q;
    }
    if (d > n) {
        *rem = n;
        return 0u;
    }
    const uint32_t sh = clz64(d) - clz64(n); /* d << sh has n's top bit */
    d <<= sh;
    uint64_t q = 0u;
    for (uint32_t i = 0; i <= sh; i++) {
        q <<= 1;
        if (n >= d) {
            n -= d;
            q |= 1u;
        }
        d >>= 1;
    }
    *rem = n;
    return q;
}

/* C's / and %: the quotient truncated toward zero, the remainder with the dividend's sign. */
int64_t ibb_divmod64(int64_t n, int64_t d, int64_t *rem)
{
    const uint64_t un = n < 0 ? 0u - (uint64_t)n : (uint64_t)n;
    const uint64_t ud = d < 0 ? 0u - (uint64_t)d : (uint64_t)d;
    uint64_t ur;
    uint64_t uq = ibb_udivmod64(un, ud, &ur);
    if (d == 0) {
        uq = n != 0 ? (uint64_t)INT64_MAX : 0u;
    }
    *rem = n < 0 ? (int64_t)(0u - ur) : (int64_t)ur;
    return ((n < 0) != (d < 0) && d != 0) ? (int64_t)(0u - uq) : (int64_t)uq;
}

#ifdef IBB_INT64_DIV_IS_AEABI
/* (n r0:r1, d r2:r3) -> quotient r0:r1, remainder r2:r3: the C function gets a pointer to an
 * 8-byte slot on the stack as its fifth word (the stack stays 8-byte aligned). */
void __aeabi_uldivmod(void);
void __aeabi_ldivmod(void);

__attribute__((naked)) void __aeabi_uldivmod(void)
{
    __asm volatile("push {r4, lr}\n\t"
                   "sub sp, sp, #16\n\t"
                   "add r4, sp, #8\n\t"
                   "str r4, [sp]\n\t"
                   "bl ibb_udivmod64\n\t"
                   "ldrd r2, r3, [sp, #8]\n\t"
                   "add sp, sp, #16\n\t"
                   "pop {r4, pc}\n\t");
}

__attribute__((naked)) void __aeabi_ldivmod(void)
{
    __asm volatile("push {r4, lr}\n\t"
                   "sub sp, sp, #16\n\t"
                   "add r4, sp, #8\n\t"
                   "str r4, [sp]\n\t"
                   "bl ibb_divmod64\n\t"
                   "ldrd r2, r3, [sp, #8]\n\t"
                   "add sp, sp, #16\n\t"
                   "pop {r4, pc}\n\t");
}
#endif
